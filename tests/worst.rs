//! `rled worst`: the search beats plain Monte Carlo at the same budget on
//! the main job's box, its worst arm reproduces through `rled simulate`,
//! the same seed gives the same file bit for bit on any thread count, and
//! bad input is refused with exit 2.

mod common;

use arrow_array::RecordBatch;
use arrow_array::{Array, Float64Array, StringArray};
use common::{edited, ok, s, tmpdir};
use rled::{RunCommand, RunInfo, RUN_KEY};
use std::path::{Path, PathBuf};
use std::process::Output;

fn rled(args: &[&str]) -> Output {
    common::rled_with(args, &[])
}

fn batches(path: &Path) -> (Vec<RecordBatch>, std::collections::HashMap<String, String>) {
    let file = std::fs::File::open(path).unwrap();
    let reader = arrow_ipc::reader::FileReader::try_new(file, None).unwrap();
    let metadata = reader.schema().metadata().clone();
    (reader.map(|b| b.unwrap()).collect(), metadata)
}

fn column<'a, T: 'static>(b: &'a RecordBatch, name: &str) -> &'a T {
    b.column_by_name(name).unwrap_or_else(|| panic!("no column {name}")).as_any().downcast_ref::<T>().unwrap()
}

/// (origin, objective) of every row.
fn objectives(path: &Path) -> Vec<(String, f64)> {
    let (bs, _) = batches(path);
    let mut out = Vec::new();
    for b in &bs {
        let (origin, objective) = (column::<StringArray>(b, "origin"), column::<Float64Array>(b, "objective"));
        for i in 0..b.num_rows() {
            out.push((origin.value(i).to_string(), if objective.is_null(i) { f64::NAN } else { objective.value(i) }));
        }
    }
    out
}

/// `rled simulate` of a scenario file into `out`: the run's e_tail_max, as
/// its trajectory's `rled.stats` records it.
fn simulated_e_tail_max(scenario: &Path, out: &Path) -> f64 {
    ok(&rled(&["simulate", s(scenario), "--out", s(out), "--no-plots"]));
    let (_, metadata) = batches(&out.join("trajectory.arrow"));
    let stats: serde_json::Value = serde_json::from_str(&metadata["rled.stats"]).unwrap();
    stats["e_tail_max"].as_f64().unwrap()
}

fn search(dir: &Path, name: &str, budget: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut args = vec!["worst", "mc_robust_box50", "--budget", budget, "--t-end", "0.5", "-q", "--out", s(&out)];
    args.extend_from_slice(extra);
    ok(&rled(&args));
    out
}

#[test]
fn the_search_beats_monte_carlo_and_its_worst_arm_reproduces() {
    let d = tmpdir("worst-reproduce");
    let out = search(&d, "w.arrow", "256", &[]);
    let rows = objectives(&out);
    let max = |origin: &str| rows.iter().filter(|(o, _)| o == origin).map(|(_, v)| *v).fold(f64::NEG_INFINITY, f64::max);
    let (found, mc) = (max("search"), max("monte_carlo"));
    assert_eq!(rows.iter().filter(|(o, _)| o == "search").count(), 256);
    assert_eq!(rows.iter().filter(|(o, _)| o == "monte_carlo").count(), 256);
    // e_tail_max grows towards weak motors on heavy, long links: a corner
    // that uniform sampling rarely comes near.
    assert!(found > 1.3 * mc, "the search found {found}, Monte Carlo {mc}");
    let report = std::fs::read_to_string(d.join("w_report").join("report.md")).unwrap();
    assert!(report.contains(&format!("{:.3}× the plain Monte Carlo maximum", found / mc)), "{report}");
    assert!(d.join("w_report").join("search_vs_monte_carlo.png").exists());
    // The worst arm's scenario, run by `rled simulate`, gives the same objective.
    let reproduced = simulated_e_tail_max(&d.join("w.toml"), &d.join("sim"));
    assert!(((reproduced - found) / found).abs() < 1e-9, "simulate gives {reproduced}, the search {found}");
    // `rled verify` reads the file as one rled wrote (its `origin` and
    // `restart` columns were once taken for damage).
    let verify = rled(&["verify", s(&out)]);
    assert!(verify.status.success(), "{}", String::from_utf8_lossy(&verify.stderr));
    assert!(String::from_utf8_lossy(&verify.stdout).contains("OK (a worst-case search"), "{}", String::from_utf8_lossy(&verify.stdout));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_same_seed_gives_the_same_file_on_any_thread_count() {
    let d = tmpdir("worst-determinism");
    let a = search(&d, "a.arrow", "128", &["--threads", "1"]);
    let b = search(&d, "b.arrow", "128", &["--threads", "2", "--objective", "e_tail_max"]);
    let c = search(&d, "c.arrow", "128", &["--seed", "2"]);
    let ((ba, ma), (bb, mb)) = (batches(&a), batches(&b));
    assert_eq!(ba, bb, "the same seed and budget gave different rows");
    assert_eq!(ma, mb);
    assert_ne!(batches(&c).0, ba, "another seed gave the same rows");
    // The run is recorded as a sweep's is.
    let run = RunInfo::from_json(&ma[RUN_KEY]).unwrap();
    assert_eq!((run.command, run.seed, run.method.as_deref()), (RunCommand::Worst, Some(1), Some("cma-es")));
    assert_eq!(ma["rled.objective"], "e_tail_max");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn other_objectives_and_existing_outputs() {
    let d = tmpdir("worst-objective");
    let out = search(&d, "u.arrow", "64", &["--objective", "uE_abs_max"]);
    assert!(objectives(&out).iter().all(|(_, v)| *v > 0.0));
    // A second run does not overwrite the first without --force.
    let again =
        rled(&["worst", "mc_robust_box50", "--budget", "64", "--t-end", "0.5", "-q", "--out", s(&out), "--objective", "uE_abs_max"]);
    assert_eq!(again.status.code(), Some(2), "{}", String::from_utf8_lossy(&again.stderr));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    let _ = std::fs::remove_dir_all(&d);
}

/// A design sweep's scenario: one search per design, on the same Monte
/// Carlo arms, each design's worst arm a scenario that reruns under that
/// design's controller.
#[test]
fn a_design_sweep_gets_one_search_per_design() {
    let d = tmpdir("worst-designs");
    let out = d.join("w.arrow");
    ok(&rled(&["worst", "mc_design_eps", "--budget", "32", "--t-end", "0.1", "-q", "--out", s(&out)]));
    let (bs, _) = batches(&out);
    let designs: Vec<u64> = bs.iter().flat_map(|b| column::<arrow_array::UInt64Array>(b, "design").values().to_vec()).collect();
    assert_eq!(designs.len(), 5 * 64, "five designs of 32 searched and 32 Monte Carlo arms");
    for k in 0..5u64 {
        assert_eq!(designs.iter().filter(|x| **x == k).count(), 64);
    }
    let rows = objectives(&out);
    let report = std::fs::read_to_string(d.join("w_report").join("report.md")).unwrap();
    for k in [0usize, 4] {
        assert!(report.contains(&format!("design {k}: eps_l = ")), "{report}");
        // The design's worst searched arm, rerun from its scenario file.
        let worst = (0..rows.len())
            .filter(|&i| designs[i] == k as u64 && rows[i].0 == "search")
            .map(|i| rows[i].1)
            .fold(f64::NEG_INFINITY, f64::max);
        let reproduced = simulated_e_tail_max(&d.join(format!("w-design{k}.toml")), &d.join(format!("sim{k}")));
        assert!(((reproduced - worst) / worst).abs() < 1e-9, "design {k}: simulate gives {reproduced}, the search {worst}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_input_is_refused_with_exit_2() {
    let d = tmpdir("worst-bad");
    // Every range a single value: nothing for the search to vary.
    let nothing = d.join("nothing.toml");
    let text = edited("mc_robust_box50", &[("scale = [0.5, 1.5]               # every", "scale = [1.0, 1.0]               # every")]);
    std::fs::write(&nothing, text.split("[sampling.torque]").next().unwrap()).unwrap();
    let out = s(&d.join("x.arrow")).to_string();
    for (args, message) in [
        (vec!["worst", "--objective", "no_such_column", "--out", &out], "unknown objective \"no_such_column\""),
        (vec!["worst", "--budget", "10", "--out", &out], "less than two generations"),
        (vec!["worst", "--population", "2", "--out", &out], "--population must be at least 4"),
        (vec!["worst", "paper_fig2", "--out", &out], "no [sampling] table"),
        (vec!["worst", s(&nothing), "--out", &out], "vary nothing"),
    ] {
        let r = rled(&args);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&r.stderr));
        assert!(String::from_utf8_lossy(&r.stderr).contains(message), "{args:?}: {}", String::from_utf8_lossy(&r.stderr));
        assert!(!d.join("x.arrow").exists());
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// An interrupted search (here its backend fails at a given batch, as a lost
/// GPU does) keeps what it evaluated; `--resume` replays it and finishes with
/// the file an uninterrupted run writes, bit for bit. A checkpoint is never
/// taken for another run's, nor removed without --force.
#[test]
fn an_interrupted_search_resumes_to_the_same_file() {
    let d = tmpdir("worst-resume");
    for (scenario, budget, t_end, fail_at) in [("mc_robust_box50", "128", "0.5", "batch@5"), ("mc_design_eps", "32", "0.1", "batch@2")] {
        let whole = d.join(format!("{scenario}-whole.arrow"));
        let cut = d.join(format!("{scenario}-cut.arrow"));
        let args = |out: &Path, extra: &[&'static str]| {
            let mut v: Vec<String> = ["worst", scenario, "--budget", budget, "--t-end", t_end, "-q", "--no-plots", "--out", s(out)]
                .iter()
                .map(|a| a.to_string())
                .collect();
            v.extend(extra.iter().map(|a| a.to_string()));
            v
        };
        let run = |args: Vec<String>, env: &[(&str, &str)]| {
            let refs: Vec<&str> = args.iter().map(String::as_str).collect();
            common::rled_with(&refs, env)
        };
        ok(&run(args(&whole, &[]), &[]));
        let failed = run(args(&cut, &[]), &[("RLED_FAULT", fail_at)]);
        let stderr = String::from_utf8_lossy(&failed.stderr);
        assert_eq!(failed.status.code(), Some(1), "{stderr}");
        assert!(stderr.contains("--resume continues"), "{stderr}");
        assert!(!cut.exists(), "a failed search left its results under the final name");
        // Without --resume the checkpoint is kept, and the user told how to go on.
        let again = run(args(&cut, &[]), &[]);
        assert_eq!(again.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"));
        // Another objective is another search: its checkpoint is not this one's.
        let other = run(args(&cut, &["--resume", "--objective", "uE_abs_max"]), &[]);
        assert_eq!(other.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&other.stderr).contains("differs in rled.objective"), "{}", String::from_utf8_lossy(&other.stderr));
        let resumed = run(args(&cut, &["--resume"]), &[]);
        ok(&resumed);
        assert!(String::from_utf8_lossy(&resumed.stderr).contains("rows are done already"));
        assert_eq!(std::fs::read(&whole).unwrap(), std::fs::read(&cut).unwrap(), "{scenario}: the resumed search wrote another file");
        let toml = |p: &Path| std::fs::read_to_string(p.with_extension("toml")).unwrap_or_default().replace(s(p), "");
        if scenario == "mc_robust_box50" {
            let (w, c) = (toml(&whole), toml(&cut));
            assert_eq!(w.lines().skip(2).collect::<Vec<_>>(), c.lines().skip(2).collect::<Vec<_>>(), "another worst arm");
        }
        let done = run(args(&cut, &["--resume"]), &[]);
        ok(&done);
        assert!(String::from_utf8_lossy(&done.stdout).contains("complete already"));
    }
    let _ = std::fs::remove_dir_all(&d);
}
