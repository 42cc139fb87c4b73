//! Design sweeps (one population under several controller designs): common
//! random numbers, the design columns, shards, merge and resume as for
//! plain sweeps, and the report's design table, trade-off plots and fits.

mod common;

use arrow_array::{Array, Float64Array, RecordBatch};
use common::{describe as text, ok, refused, s, tmpdir};
use rled::ResultsFile;
use std::path::Path;
use std::process::Output;

fn run(args: &[&str], env: &[(&str, &str)]) -> Output {
    common::rled_with(args, env)
}

fn rows(path: &Path) -> RecordBatch {
    let f = ResultsFile::read(path).unwrap_or_else(|e| panic!("{e}"));
    arrow_select::concat::concat_batches(&f.batches[0].schema(), &f.batches).unwrap()
}

fn f64s(b: &RecordBatch, name: &str) -> Vec<f64> {
    let c = b.column_by_name(name).unwrap_or_else(|| panic!("no column {name}"));
    let c = c.as_any().downcast_ref::<Float64Array>().unwrap();
    (0..c.len()).map(|i| if c.is_null(i) { f64::NAN } else { c.value(i) }).collect()
}

const QUICK: [&str; 6] = ["mc_robust_box50", "--t-end", "0.3", "--check-dt", "0", "--quiet"];

fn sweep(extra: &[&str], env: &[(&str, &str)]) -> Output {
    run(&[&["sweep"][..], &QUICK, extra].concat(), env)
}

/// Columns that describe the sampled arm, not the design or the outcome.
fn is_sample_column(name: &str) -> bool {
    ["p_", "tl", "te", "e0_", "ed0_"].iter().any(|p| name.starts_with(p)) || name == "arm" || name == "seed"
}

#[test]
fn every_design_runs_the_same_arms() {
    let d = tmpdir("crn");
    let (plain, designs) = (d.join("plain.arrow"), d.join("designs.arrow"));
    ok(&sweep(&["--arms", "6", "--out", s(&plain)], &[]));
    // eps_l = 1 is the scenario's own value: that design is the plain sweep.
    ok(&sweep(&["--arms", "6", "--design", "eps_l=0.5,1,2", "--out", s(&designs)], &[]));
    let (p, dz) = (rows(&plain), rows(&designs));
    assert_eq!(dz.num_rows(), 18);
    let design = dz.column_by_name("design").expect("a design column");
    let design = design.as_any().downcast_ref::<arrow_array::UInt32Array>().map(|a| a.values().to_vec()).unwrap_or_else(|| {
        let a = design.as_any().downcast_ref::<arrow_array::UInt64Array>().unwrap();
        a.values().iter().map(|v| *v as u32).collect()
    });
    let eps_l = f64s(&dz, "d_eps_l");
    for (row, (&k, &e)) in design.iter().zip(&eps_l).enumerate() {
        assert_eq!(k as usize, row / 6, "rows are design-major");
        assert_eq!(e, [0.5, 1.0, 2.0][row / 6], "row {row}: d_eps_l");
    }
    for field in p.schema().fields() {
        let name = field.name();
        let (plain_col, design_col) = (p.column_by_name(name).unwrap(), dz.column_by_name(name).unwrap());
        for k in 0..3 {
            let slice = design_col.slice(6 * k, 6);
            if is_sample_column(name) {
                assert_eq!(&slice, plain_col, "design {k}: column {name} is not the same arm's");
            } else if k == 1 {
                assert_eq!(&slice, plain_col, "the scenario's own design differs from the plain sweep in {name}");
            }
        }
    }
    // The designs are different designs: ε_L moves the tail error.
    let e = f64s(&dz, "e_tail_max");
    for arm in 0..6 {
        assert!(e[arm] < e[6 + arm] && e[6 + arm] < e[12 + arm], "arm {arm}: {} {} {}", e[arm], e[6 + arm], e[12 + arm]);
    }
    // The theory is per design: A grows with ε.
    let a = f64s(&dz, "A");
    assert!(a[0] < a[6] && a[6] < a[12], "{a:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn design_sweeps_shard_merge_and_resume_like_plain_ones() {
    let d = tmpdir("shards");
    let grid = ["--design", "eps_l=0.5,2", "--design", "eps_e=5,20", "--design-zip", "--arms", "5", "--batch-size", "2"];
    let full = d.join("full.arrow");
    ok(&sweep(&[&grid[..], &["--out", s(&full)]].concat(), &[]));
    let reference = rows(&full);
    assert_eq!(reference.num_rows(), 10);

    // Three shards of the 10 rows, merged in any order.
    let mut parts = Vec::new();
    for k in [2, 0, 1] {
        let p = d.join(format!("part-{k}.arrow"));
        let shard = format!("{k}/3");
        ok(&sweep(&[&grid[..], &["--shard", &shard, "--threads", "1", "--out", s(&p)]].concat(), &[]));
        parts.push(p);
    }
    let merged = d.join("merged.arrow");
    let mut args = vec!["merge", s(&merged)];
    args.extend(parts.iter().map(|p| s(p)));
    ok(&run(&args, &[]));
    assert_eq!(rows(&merged).columns(), reference.columns(), "merged shards differ from one run");

    // A shard of another design grid does not merge with these.
    let other = d.join("other.arrow");
    ok(&sweep(&["--design", "eps_l=0.5,3", "--arms", "5", "--shard", "1/3", "--out", s(&other)], &[]));
    let bad = d.join("bad.arrow");
    refused(&run(&["merge", s(&bad), s(&parts[1]), s(&other), s(&parts[0])], &[]), "different runs");
    assert!(!bad.exists());

    // Interrupted at its third batch, then resumed: the same bits.
    let resumed = d.join("resumed.arrow");
    let failed = sweep(&[&grid[..], &["--out", s(&resumed)]].concat(), &[("RLED_FAULT", "batch@2")]);
    assert_eq!(failed.status.code(), Some(1), "{}", text(&failed));
    ok(&sweep(&[&grid[..], &["--out", s(&resumed), "--resume"]].concat(), &[]));
    assert_eq!(rows(&resumed).columns(), reference.columns(), "a resumed design sweep differs from one run");
    // Resuming under other designs is refused.
    let again = sweep(&["--design", "eps_l=0.5,3", "--arms", "5", "--out", s(&resumed), "--resume"], &[]);
    assert_ne!(again.status.code(), Some(0), "{}", text(&again));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_design_sweep_report_has_the_design_table_tradeoffs_and_fitted_exponents() {
    let d = tmpdir("report");
    let out = d.join("eps.arrow");
    let args = ["sweep", "mc_robust_box50", "--t-end", "1", "--check-dt", "0", "-q", "--arms", "8", "--design", "eps_l=0.5,1,2,4"];
    ok(&run(&[&args[..], &["--out", s(&out)]].concat(), &[]));
    let report_dir = d.join("eps_report");
    std::fs::create_dir_all(&report_dir).unwrap();
    // An earlier report's plot that this one does not draw, and a user's file.
    std::fs::write(report_dir.join("tradeoff_7_cost.png"), b"stale").unwrap();
    std::fs::write(report_dir.join("notes.txt"), b"mine").unwrap();
    let report = run(&["report", s(&out)], &[]);
    ok(&report);
    let md = String::from_utf8_lossy(&report.stdout);
    for needle in ["4 designs of 8 arms each", "## Designs", "| 0: eps_l = 0.5 |", "### Fitted exponents", "| eps_l | e_tail_max worst |"] {
        assert!(md.contains(needle), "report lacks {needle:?}:\n{md}");
    }
    // The theory's exponent against ε_L alone: A is affine in ε = ε_L + ε_E,
    // so it is below ½ while ε_E = 10 stays fixed.
    let line = md.lines().find(|l| l.starts_with("| eps_l | e_tail_max worst |")).unwrap();
    let theory: f64 = line.trim_end_matches(" |").rsplit("| ").next().unwrap().parse().unwrap();
    assert!(theory > 0.0 && theory < 0.5, "{line}");
    for f in ["report.md", "tradeoff_0_bounds.png", "tradeoff_0_cost.png", "notes.txt"] {
        assert!(report_dir.join(f).exists(), "{f} missing");
    }
    assert!(!report_dir.join("tradeoff_7_cost.png").exists(), "a stale plot was left beside the new report");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_built_in_design_sweep_runs_its_grid() {
    let d = tmpdir("builtin");
    let out = d.join("b.arrow");
    ok(&run(&["sweep", "mc_design_eps", "--arms", "2", "--t-end", "0.05", "--check-dt", "0", "-q", "--out", s(&out)], &[]));
    let b = rows(&out);
    assert_eq!(b.num_rows(), 10, "five designs of two arms");
    let (l, e) = (f64s(&b, "d_eps_l"), f64s(&b, "d_eps_e"));
    for i in 0..10 {
        assert!((e[i] / l[i] - 10.0).abs() < 1e-12, "ε_E = 10 ε_L in every design: {} {}", l[i], e[i]);
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_design_flags_get_a_message() {
    let d = tmpdir("flags");
    let out = d.join("x.arrow");
    let o = |extra: &[&str]| sweep(&[extra, &["--arms", "2", "--out", s(&out)]].concat(), &[]);
    refused(&o(&["--design", "gamma=1,2"]), "unknown design parameter");
    refused(&o(&["--design", "eps_l=1,2", "--design", "eps_e=1", "--design-zip"]), "zip");
    refused(&o(&["--design", "eps_l=1,-2"]), "eps_l");
    refused(&o(&["--design", "eps_l"]), "eps_l");
    let corrective = run(&["sweep", "mc_corrective_box50", "--design", "eps_l=1,2", "--arms", "2", "--out", s(&out)], &[]);
    refused(&corrective, "robust");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}
