//! The box as a variable: `--box-scale` (sweep, worst, simulate --from),
//! the box's design axes (`box_scale`, `range.<name>`) and `rled margin`:
//! a spec with a known margin is bracketed within the tolerance, its
//! witness reproduces, the same seed gives the same file, bad specs are
//! refused with exit 2.

mod common;

use arrow_array::{Array, Float64Array, RecordBatch, UInt64Array};
use common::{ok, refused, s, tmpdir};
use std::path::Path;
use std::process::Output;

fn rled(args: &[&str]) -> Output {
    common::rled_with(args, &[])
}

fn rled_in(dir: &Path, args: &[&str]) -> Output {
    common::rled().args(args).current_dir(dir).output().unwrap()
}

fn batches(path: &Path) -> Vec<RecordBatch> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    arrow_ipc::reader::FileReader::try_new(file, None).unwrap().map(|b| b.unwrap()).collect()
}

/// Column `name` of every row, as f64.
fn f64s(path: &Path, name: &str) -> Vec<f64> {
    batches(path)
        .iter()
        .flat_map(|b| {
            let c = b.column_by_name(name).unwrap_or_else(|| panic!("no column {name}"));
            if let Some(f) = c.as_any().downcast_ref::<Float64Array>() {
                f.iter().map(|v| v.unwrap_or(f64::NAN)).collect::<Vec<_>>()
            } else {
                c.as_any().downcast_ref::<UInt64Array>().unwrap().iter().map(|v| v.unwrap() as f64).collect()
            }
        })
        .collect()
}

/// A short sweep of the main job's scenario: what the box does to the
/// sampled arms needs no long run.
const SHORT: &[&str] = &["--arms", "24", "--t-end", "0.01", "--check-dt", "0", "--quiet"];

fn sweep(dir: &Path, name: &str, extra: &[&str]) -> std::path::PathBuf {
    let out = dir.join(name);
    let mut args = vec!["sweep", "mc_robust_box50", "--out", s(&out)];
    args.extend_from_slice(SHORT);
    args.extend_from_slice(extra);
    ok(&rled(&args));
    out
}

/// Every sampled parameter of a scaled sweep is the unscaled sweep's,
/// moved s times as far from the nominal value: the same random numbers
/// in a box scaled about the nominal arm.
#[test]
fn box_scale_scales_every_sampled_range_about_the_nominal_arm() {
    let d = tmpdir("margin-box-scale");
    let plain = sweep(&d, "plain.arrow", &[]);
    let scaled = sweep(&d, "scaled.arrow", &["--box-scale", "1.4"]);
    // Nominal values of mc_robust_box50: every varied parameter's is 1 but
    // fd1, fd2 (0.1) and L1, L2 (0.01).
    for (name, nominal) in [("m1", 1.0), ("l2", 1.0), ("K1", 1.0), ("fd1", 0.1), ("L2", 0.01)] {
        let (p, q) = (f64s(&plain, &format!("p_{name}")), f64s(&scaled, &format!("p_{name}")));
        assert_eq!(p.len(), q.len());
        for (a, b) in p.iter().zip(&q) {
            let want = nominal + 1.4 * (a - nominal);
            assert!((b - want).abs() <= 1e-13 * nominal, "{name}: {b} vs {want}");
        }
        // The box is ±70% now, and the draws use it: some arm lies beyond ±50%.
        assert!(q.iter().any(|v| (v - nominal).abs() > 0.5 * nominal), "{name}: {q:?}");
        assert!(q.iter().all(|v| (v - nominal).abs() <= 0.7 * nominal * (1.0 + 1e-12)), "{name}");
    }
    // Every arm lies in the scaled design box.
    let in_box = batches(&scaled);
    let col = in_box[0].column_by_name("in_box").unwrap().as_any().downcast_ref::<arrow_array::BooleanArray>().unwrap();
    assert!(col.iter().all(|v| v == Some(true)));
}

/// The scaled scenario is a scenario of its own: its name, in the default
/// output name, so that it never collides with the built-in's run.
#[test]
fn a_scaled_scenario_is_named_for_its_scale() {
    let d = tmpdir("margin-box-name");
    let mut args = vec!["sweep", "mc_robust_box50", "--box-scale", "0.5"];
    args.extend_from_slice(SHORT);
    let o = rled_in(&d, &args);
    ok(&o);
    assert!(d.join("results").join("mc_robust_box50-box0.5-arms24-T0.01.arrow").exists(), "{:?}", common::files(&d.join("results")));
}

/// A scaled sweep's arm reruns alone from its file as the row it is; and
/// the unscaled file's arm, rerun with --box-scale, is that same arm.
#[test]
fn simulate_from_reruns_a_scaled_arm() {
    let d = tmpdir("margin-box-simulate");
    let scaled = sweep(&d, "scaled.arrow", &["--box-scale", "1.4"]);
    let plain = sweep(&d, "plain.arrow", &[]);
    let a = d.join("a");
    let o = rled(&["simulate", "--from", s(&scaled), "--arm", "5", "--out", s(&a), "--no-plots"]);
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("relative difference 0.0e0"), "{}", common::describe(&o));
    let b = d.join("b");
    ok(&rled(&["simulate", "--from", s(&plain), "--arm", "5", "--box-scale", "1.4", "--out", s(&b), "--no-plots"]));
    // The true arm of each rerun, from its trajectory's run record.
    let text = |dir: &Path| {
        let file = std::fs::File::open(dir.join("trajectory.arrow")).unwrap();
        let reader = arrow_ipc::reader::FileReader::try_new(file, None).unwrap();
        let run: serde_json::Value = serde_json::from_str(&reader.schema().metadata()[rled::RUN_KEY]).unwrap();
        let t: toml::Table = run["scenario_text"].as_str().unwrap().parse().unwrap();
        t["plant"]["true"].clone()
    };
    assert_eq!(text(&a), text(&b), "the same arm, drawn in the same scaled box");
}

#[test]
fn a_box_scale_the_box_cannot_take_is_refused() {
    let d = tmpdir("margin-box-bad");
    let out = d.join("x.arrow");
    for (scale, needle) in [
        ("0", "--box-scale must be a positive number"),
        ("-1", "--box-scale"),
        ("nan", "--box-scale"),
        ("2.5", "lower bound must be positive"),
    ] {
        let mut args = vec!["sweep", "mc_robust_box50", "--out", s(&out), "--box-scale", scale];
        args.extend_from_slice(SHORT);
        refused(&rled(&args), needle);
        assert!(!out.exists());
    }
}

/// The box's design axes: each design draws its arms in its own box, from
/// the same random numbers (common random numbers), as --box-scale would.
#[test]
fn box_design_axes_scale_each_designs_box() {
    let d = tmpdir("margin-box-design");
    let grid = sweep(&d, "grid.arrow", &["--design", "box_scale=0.5,1.4", "--design", "range.L1=0.9"]);
    let scaled = sweep(&d, "scaled.arrow", &["--box-scale", "1.4"]);
    let design = f64s(&grid, "design");
    let m1 = f64s(&grid, "p_m1");
    let l1 = f64s(&grid, "p_L1");
    let one = f64s(&scaled, "p_m1");
    assert_eq!(design.len(), 48);
    assert_eq!(f64s(&grid, "d_box_scale")[24], 1.4);
    for i in 0..24 {
        assert_eq!(design[24 + i], 1.0);
        // Design 1's m1 is the --box-scale 1.4 sweep's, bit for bit.
        assert_eq!(m1[24 + i].to_bits(), one[i].to_bits(), "arm {i}");
        // Design 0's is the same draw, 0.5/1.4 as far from nominal.
        assert!(((m1[i] - 1.0) - (m1[24 + i] - 1.0) * 0.5 / 1.4).abs() < 1e-12);
        // range.L1 = 0.9: L1 in 0.01 × [0.1, 1.9] under both designs.
        for v in [l1[i], l1[24 + i]] {
            assert!((0.001 * (1.0 - 1e-12)..=0.019 * (1.0 + 1e-12)).contains(&v), "{v}");
        }
    }
    assert!(l1.iter().any(|v| (v - 0.01).abs() > 0.005), "L1 drawn beyond ±50%");
    // The file checks, and its rows rerun from it.
    ok(&rled(&["verify", s(&grid)]));
    ok(&rled(&["simulate", "--from", s(&grid), "--arm", "3", "--design", "1", "--out", s(&d.join("rerun")), "--no-plots"]));
}

#[test]
fn bad_box_design_axes_are_refused() {
    let d = tmpdir("margin-box-design-bad");
    let out = d.join("x.arrow");
    for (design, needle) in [
        ("range.fs1=0.1", "the nominal fs1 is 0"),
        ("box_scale=1,3", "lower bound must be positive"),
        ("range.m1=1.5", "lower bound must be positive"),
        ("range.nope=0.1", "unknown design parameter"),
        ("box_scale=-1", "design"),
    ] {
        let mut args = vec!["sweep", "mc_robust_box50", "--out", s(&out), "--design", design];
        args.extend_from_slice(SHORT);
        refused(&rled(&args), needle);
    }
}

/// The file's `rled.margin` record: the bracket and its levels.
fn margin_record(path: &Path) -> serde_json::Value {
    serde_json::from_str(&rled::ResultsFile::read(path).unwrap().metadata["rled.margin"]).unwrap()
}

const MARGIN_SHORT: &[&str] = &["--t-end", "0.01", "--budget", "64", "--quiet", "--no-plots"];

/// `p_m1>=0.3` fails exactly beyond s = 1.4 (m1's range 1 ± 0.5·s reaches
/// below 0.3 there): the bracket holds 1.4 and is within its tolerance.
#[test]
fn a_known_margin_is_bracketed_and_its_witness_reproduces() {
    let d = tmpdir("margin-known");
    let out = d.join("m.arrow");
    let mut args = vec!["margin", "mc_robust_box50", "--spec", "p_m1>=0.3", "--tolerance", "0.02", "--out", s(&out)];
    args.extend_from_slice(MARGIN_SHORT);
    let o = rled(&args);
    ok(&o);
    let m = margin_record(&out);
    let (lower, upper) = (m["lower"].as_f64().unwrap(), m["upper"].as_f64().unwrap());
    // m1's lower bound 1 − 0.5·s reaches 0.3 at s = (1 − 0.3)/0.5.
    let exact = (1.0 - 0.3) / 0.5;
    assert!(lower <= exact && exact < upper, "[{lower}, {upper}] does not hold {exact}");
    assert!(upper - lower <= 0.02 * upper, "[{lower}, {upper}] is wider than the tolerance");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("fails again"), "{stdout}");
    // The witness: its m1 below 0.3, in a box scaled beyond 1.4; it runs alone.
    let witness = d.join("m_witness.toml");
    let t: toml::Table = std::fs::read_to_string(&witness).unwrap().parse().unwrap();
    let m1 = t["plant"]["true"]["m1"].as_float().unwrap();
    assert!(m1 < 0.3, "{m1}");
    assert_eq!(t["design_box"]["ranges"]["m1"][0].as_float().unwrap(), 1.0 - 0.5 * upper);
    ok(&rled(&["simulate", s(&witness), "--out", s(&d.join("w")), "--no-plots"]));
    // Every evaluated arm is in the file, with its box scale, and checks.
    let scales = f64s(&out, "box_scale");
    assert!(scales.contains(&1.0) && scales.contains(&upper) && scales.contains(&lower));
    ok(&rled(&["verify", s(&out)]));
    assert!(d.join("m_report").join("report.md").exists() && d.join("m_report").join("report.html").exists());
    // Its rows are the search's, not a sample of the box: no sweep report, no rerun by row.
    refused(&rled(&["report", s(&out), "--no-plots"]), "robustness-margin search's file");
    refused(&rled(&["simulate", "--from", s(&out), "--arm", "0", "--out", s(&d.join("x"))]), "_witness.toml");
    refused(&rled(&["compare", s(&out), s(&out)]), "robustness-margin search's file");
}

#[test]
fn the_same_seed_gives_the_same_file() {
    let d = tmpdir("margin-seed");
    let run = |name: &str, threads: &str| {
        let out = d.join(name);
        let mut args = vec!["margin", "mc_robust_box50", "--spec", "e_tail_max<=2e-3", "--spec", "uE_abs_max<=800", "--tolerance", "0.1"];
        args.extend_from_slice(&["--out", s(&out), "--threads", threads, "--seed", "7"]);
        args.extend_from_slice(MARGIN_SHORT);
        ok(&rled(&args));
        std::fs::read(&out).unwrap()
    };
    assert!(run("a.arrow", "1") == run("b.arrow", "2"), "two runs of one seed differ");
}

#[test]
fn the_done_when_specs_give_a_bracket_a_witness_and_a_plot() {
    let d = tmpdir("margin-done");
    let out = d.join("m.arrow");
    let o = rled(&[
        "margin",
        "mc_robust_box50",
        "--spec",
        "e_tail_max<=1e-3",
        "--spec",
        "uE_abs_max<=800",
        "--t-end",
        "0.05",
        "--budget",
        "32",
        "--tolerance",
        "0.2",
        "--quiet",
        "--out",
        s(&out),
    ]);
    ok(&o);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("margin s*"), "{stdout}");
    assert!(stdout.contains("The theory beside it"), "{stdout}");
    assert!(d.join("m_report").join("margin.png").exists());
}

#[test]
fn bad_specs_are_refused() {
    let d = tmpdir("margin-bad");
    let out = d.join("m.arrow");
    for (spec, needle) in [
        ("nope<=1", "no column \"nope\""),
        ("e_tail_max<1", "expected COLUMN<=VALUE"),
        ("e_tail_max<=abc", "is not a number"),
        ("e_tail_max<=inf", "finite"),
        ("Theorem", "expected COLUMN<=VALUE"),
    ] {
        let mut args = vec!["margin", "mc_robust_box50", "--spec", spec, "--out", s(&out)];
        args.extend_from_slice(MARGIN_SHORT);
        refused(&rled(&args), needle);
        assert!(!out.exists());
    }
    let corrective = ["margin", "mc_corrective_box50", "--spec", "theorem", "--out", s(&out), "--t-end", "0.01"];
    refused(&rled(&corrective), "robust controller");
    refused(&rled(&["margin", "mc_robust_box50", "--spec", "e_ratio<=1", "--spec", "e_ratio<=1", "--out", s(&out)]), "given twice");
    refused(&rled(&["margin", "mc_robust_box50", "--spec", "theorem", "--tolerance", "0", "--out", s(&out)]), "--tolerance");
    let o = rled(&["margin", "mc_robust_box50"]);
    assert_eq!(o.status.code(), Some(2), "{}", common::describe(&o));
}

/// The box's axes in a file's `[design]`: `box_scale` as a list,
/// `range.<name>` as `[design.range]`.
#[test]
fn a_files_design_table_takes_the_box_axes() {
    let d = tmpdir("margin-box-file");
    let text = common::scenario_text("mc_robust_box50").replace("name = \"mc_robust_box50\"", "name = \"box_axes\"");
    let file = d.join("box_axes.toml");
    std::fs::write(&file, format!("{text}\n[design]\nbox_scale = [0.5, 1.5]\n\n[design.range]\nL1 = [0.2]\n")).unwrap();
    let out = d.join("x.arrow");
    let mut args = vec!["sweep", s(&file), "--out", s(&out)];
    args.extend_from_slice(SHORT);
    ok(&rled(&args));
    assert_eq!(f64s(&out, "d_box_scale")[24], 1.5);
    assert!(f64s(&out, "d_range.L1").iter().all(|w| *w == 0.2));
    std::fs::write(&file, format!("{text}\n[design.range]\nnope = [0.2]\n")).unwrap();
    refused(&rled(&args), "design.range.nope: unknown parameter");
}

/// A margin search whose backend fails part-way (as a lost GPU does) keeps
/// what it evaluated; `--resume` replays it and finishes with the file an
/// uninterrupted run writes, bit for bit; another spec is another search.
#[test]
fn an_interrupted_margin_search_resumes_to_the_same_file() {
    let d = tmpdir("margin-resume");
    let (whole, cut) = (d.join("whole.arrow"), d.join("cut.arrow"));
    let args = |out: &Path, spec: &'static str, extra: &[&'static str]| {
        let mut v: Vec<String> =
            ["margin", "mc_robust_box50", "--spec", spec, "--tolerance", "0.1", "--out", s(out)].iter().map(|a| a.to_string()).collect();
        v.extend(MARGIN_SHORT.iter().chain(extra).map(|a| a.to_string()));
        v
    };
    let run = |args: Vec<String>, env: &[(&str, &str)]| {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        common::rled_with(&refs, env)
    };
    ok(&run(args(&whole, "p_m1>=0.3", &[]), &[]));
    let failed = run(args(&cut, "p_m1>=0.3", &[]), &[("RLED_FAULT", "batch@2")]);
    assert_eq!(failed.status.code(), Some(1), "{}", common::describe(&failed));
    assert!(String::from_utf8_lossy(&failed.stderr).contains("--resume continues"), "{}", common::describe(&failed));
    assert!(!cut.exists());
    let other = run(args(&cut, "p_m1>=0.4", &["--resume"]), &[]);
    assert_eq!(other.status.code(), Some(2), "{}", common::describe(&other));
    assert!(String::from_utf8_lossy(&other.stderr).contains("rled.spec"), "{}", common::describe(&other));
    let resumed = run(args(&cut, "p_m1>=0.3", &["--resume"]), &[]);
    ok(&resumed);
    assert!(String::from_utf8_lossy(&resumed.stderr).contains("rows are done already"));
    assert_eq!(std::fs::read(&whole).unwrap(), std::fs::read(&cut).unwrap(), "the resumed search wrote another file");
    let done = run(args(&cut, "p_m1>=0.3", &["--resume"]), &[]);
    ok(&done);
    assert!(String::from_utf8_lossy(&done.stdout).contains("complete already"));
}
