//! Monte Carlo sweeps: reproducibility across threads and shards, sampling
//! ranges, the results file, theorem checks, divergence, bad flags, a
//! backend lost mid-sweep.

mod common;

use arrow_array::RecordBatch;
use arrow_schema::DataType;
use common::{edited, ok, parse, s, scenario_text, tmpdir};
use rled::internals::{ArrowFileWriter, Checkpoint};
use rled::internals::{N_PARAMS, PARAM_NAMES};
use rled::Precision;
use rled::Shard;
use rled::{write_sweep, ResultsFile, ResultsLayout, SweepFailure};
use rled::{ArmRange, RunCommand, RunInfo, RUN_KEY};
use rled::{ArmRecord, BatchRunner, CpuRunner, SweepSettings};
use rled::{ArmSample, Sampler};
use rled::{SamplingMethod, Scenario};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::AtomicU64;

fn rled(args: &[&str]) -> Output {
    common::rled_with(args, &[])
}

fn rows(path: &Path) -> RecordBatch {
    let f = ResultsFile::read(path).unwrap_or_else(|e| panic!("{e}"));
    arrow_select::concat::concat_batches(&f.batches[0].schema(), &f.batches).unwrap()
}

const QUICK: [&str; 6] = ["--t-end", "0.5", "--check-dt", "0", "--quiet", "--batch-size"];

#[test]
fn rows_do_not_depend_on_threads_batches_or_shards() {
    let d = tmpdir("repro");
    let one = d.join("one.arrow");
    let two = d.join("two.arrow");
    ok(&rled(&[&["sweep", "mc_robust_box50", "--arms", "12", "--threads", "1", "--out", s(&one)][..], &QUICK, &["5"]].concat()));
    ok(&rled(&[&["sweep", "mc_robust_box50", "--arms", "12", "--threads", "2", "--out", s(&two)][..], &QUICK, &["3"]].concat()));
    let a = rows(&one);
    assert_eq!(a.num_rows(), 12);
    assert_eq!(a.columns(), rows(&two).columns(), "threads 1 vs 2 differ");

    let mut parts = Vec::new();
    for k in [2, 0, 3, 1] {
        let p = d.join(format!("part-{k}.arrow"));
        // Shards may run with any thread count (here 1 or 2) and still merge.
        let threads = if k % 2 == 0 { "1" } else { "2" };
        let shard = format!("{k}/4");
        let args = ["sweep", "mc_robust_box50", "--arms", "12", "--threads", threads, "--shard", &shard, "--out", s(&p)];
        ok(&rled(&[&args[..], &QUICK, &["2"]].concat()));
        parts.push(p);
    }
    let merged = d.join("merged.arrow");
    let mut args = vec!["merge".to_string(), s(&merged).to_string()];
    args.extend(parts.iter().map(|p| s(p).to_string()));
    ok(&Command::new(env!("CARGO_BIN_EXE_rled")).args(&args).output().unwrap());
    assert_eq!(a.columns(), rows(&merged).columns(), "one run vs 4 shards merged differ");
    let f = ResultsFile::read(&merged).unwrap();
    assert_eq!(f.run.arm_range, Some(ArmRange { first: 0, end: 12 }), "a complete merge is the whole sweep");
    assert!(f.incomplete().is_none());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn every_sampled_value_lies_in_its_range() {
    for method in ["uniform", "loguniform", "lhs"] {
        let text = edited("mc_robust_box50", &[("method = \"uniform\"", &format!("method = \"{method}\""))]);
        let sc = parse(&text);
        let sampling = sc.sampling().cloned().unwrap();
        let arms = 500;
        let sampler = Sampler::new(&sc, &sampling, 9, arms);
        let mut strata = vec![HashSet::new(); N_PARAMS];
        for i in 0..arms {
            let a = sampler.sample(i).arm;
            let p = a.params.to_array();
            for k in 0..N_PARAMS {
                let r = sampling.ranges[k];
                assert!(r[0] <= p[k] && p[k] <= r[1], "{method}: arm {i}: {} = {} outside {r:?}", PARAM_NAMES[k], p[k]);
                if r[0] < r[1] {
                    strata[k].insert(((p[k] - r[0]) / (r[1] - r[0]) * arms as f64) as u64);
                }
            }
            let tq = sampling.torque.unwrap();
            for j in 0..2 {
                let sig = a.disturbance.torque.joint[j];
                assert!(tq.amp[0] <= sig.amp[0] && sig.amp[0] <= tq.amp[1]);
                assert!(tq.freq[0] <= sig.freq[0] && sig.freq[0] <= tq.freq[1]);
                assert!(tq.phase[0] <= sig.phase[0] && sig.phase[0] <= tq.phase[1]);
                assert_eq!(sig.amp[1], 0.0, "only one harmonic is sampled");
            }
        }
        if method == "lhs" {
            // A Latin hypercube puts exactly one arm in each of the N strata of every varied parameter.
            for k in sampling.varied_params() {
                assert_eq!(strata[k].len() as u64, arms, "{}: strata not all hit", PARAM_NAMES[k]);
            }
        }
    }
}

#[test]
fn corners_yield_every_vertex_once() {
    let text = edited("mc_robust_box50", &[("method = \"uniform\"", "method = \"corners\"")]);
    let sc = parse(&text);
    let sampling = sc.sampling().cloned().unwrap();
    assert_eq!(sampling.method, SamplingMethod::Corners);
    let k = sampling.varied_params().len();
    assert_eq!(k, 12, "l, m, fd, L, R, K of both joints vary; fs and g do not");
    let sampler = Sampler::new(&sc, &sampling, 1, 1 << k);
    let mut seen = HashSet::new();
    for i in 0..(1u64 << k) {
        let p = sampler.sample(i).arm.params.to_array();
        for (v, r) in p.iter().zip(&sampling.ranges) {
            assert!(*v == r[0] || *v == r[1], "not a vertex");
        }
        seen.insert(p.map(f64::to_bits));
    }
    assert_eq!(seen.len(), 1 << k);
    // And --arms defaults to their count.
    let d = tmpdir("corners");
    let file = d.join("c.toml");
    std::fs::write(
        &file,
        text.replace("scale = [0.5, 1.5]               # every", "ranges = { m2 = [0.5, 1.5], K1 = [0.5, 1.5] }\n# every"),
    )
    .unwrap();
    let out_file = d.join("c.arrow");
    ok(&rled(&["sweep", s(&file), "--t-end", "0.1", "--check-dt", "0", "-q", "--out", s(&out_file)]));
    assert_eq!(rows(&out_file).num_rows(), 4);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn results_file_has_the_spec_columns_types_and_metadata() {
    let d = tmpdir("schema");
    let out = d.join("r.arrow");
    ok(&rled(&["sweep", "mc_robust_box50", "--arms", "4", "--t-end", "0.2", "--check-dt", "1", "-q", "--out", s(&out)]));
    let f = ResultsFile::read(&out).unwrap();
    let ty = |n: &str| f.schema.field_with_name(n).unwrap_or_else(|_| panic!("no column {n}")).data_type().clone();
    assert_eq!(ty("arm"), DataType::UInt64);
    assert_eq!(ty("status"), DataType::Utf8);
    assert_eq!(ty("bounding_held"), DataType::Boolean);
    assert_eq!(ty("in_box"), DataType::Boolean);
    let mut f64_cols: Vec<String> = PARAM_NAMES.iter().map(|n| format!("p_{n}")).collect();
    for p in ["tl", "te"] {
        for j in 1..=2 {
            for q in ["amp", "freq", "phase"] {
                f64_cols.push(format!("{p}{j}_{q}0"));
            }
        }
    }
    for c in [
        "e0_1",
        "e0_2",
        "ed0_1",
        "ed0_2",
        "r_tail_max",
        "e_tail_max",
        "edot_tail_max",
        "e_tail_rms",
        "uE_abs_max",
        "I_abs_max",
        "tau_abs_max",
        "ratio_L_max",
        "ratio_E_max",
        "envelope_ratio_max",
        "V_tail_max",
        "t_hyp",
        "hyp_fraction",
        "lyap_ratio_max",
        "envelope_hyp_ratio_max",
        "ratio_L_tail_max",
        "ratio_E_tail_max",
        // The drive's statistics (null without a drive, docs/drive.md).
        "v_sat_fraction",
        "i_sat_fraction",
        "uE_drive_error_max",
        "ratio_E_ideal_tail_max",
        "m1",
        "m2",
        "lambda1",
        "lambda2",
        "lambda3",
        "lambda",
        "A",
        "B",
        "r_ult_pred",
        "e_ult_pred",
        "r_ult_tight",
        "V_ult_pred",
        "r_ratio",
        "e_ratio",
        "V_ratio",
    ] {
        f64_cols.push(c.to_string());
    }
    for c in &f64_cols {
        assert_eq!(ty(c), DataType::Float64, "{c}");
    }
    assert_eq!(f.schema.fields().len(), f64_cols.len() + 4);
    for key in [
        "rled.seed",
        "rled.backend",
        "rled.adapter",
        "rled.precision",
        "rled.dt",
        "rled.t_end",
        "rled.t_tail",
        "rled.A_box",
        "rled.version",
        "rled.check_dt",
    ] {
        assert!(f.metadata.contains_key(key), "metadata lacks {key}");
    }
    // rled.run alone reproduces the run: its scenario text parses to the same scenario.
    let sc = parse(&f.run.scenario_text);
    assert_eq!(sc.name(), "mc_robust_box50");
    assert_eq!(f.run.arms, Some(4));
    assert_eq!(f.run.t_end, 0.2);
    let a_box: f64 = f.metadata["rled.A_box"].parse().unwrap();
    assert!(a_box > 0.0 && a_box.is_finite());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn merge_refuses_files_from_different_runs() {
    let d = tmpdir("merge");
    let a = d.join("a.arrow");
    let b = d.join("b.arrow");
    ok(&rled(&["sweep", "mc_robust_box50", "--arms", "4", "--shard", "0/2", "--t-end", "0.1", "--check-dt", "0", "-q", "--out", s(&a)]));
    ok(&rled(&[
        "sweep",
        "mc_robust_box50",
        "--arms",
        "4",
        "--shard",
        "1/2",
        "--seed",
        "99",
        "--t-end",
        "0.1",
        "--check-dt",
        "0",
        "-q",
        "--out",
        s(&b),
    ]));
    let m = d.join("m.arrow");
    let out = rled(&["merge", s(&m), s(&a), s(&b)]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("different runs") && err.contains("seed"), "{err}");
    assert!(!m.exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// A robust sweep on which the bounding condition holds for some arms (the
/// horizontal, gently driven arm of the Theorem 3.1 test, parameters ±20%).
fn bounded_sweep_text() -> String {
    let edits =
        [&common::BOUNDED_ROBUST_EDITS[..], &[("scale = [0.5, 1.5]               # every", "scale = [0.8, 1.2]               # every")]]
            .concat();
    edited("mc_robust_box50", &edits)
}

#[test]
fn no_theorem_violations_where_the_bounding_condition_held() {
    let d = tmpdir("theorem");
    let file = d.join("bounded.toml");
    std::fs::write(&file, bounded_sweep_text()).unwrap();
    let out = d.join("b.arrow");
    ok(&rled(&["sweep", s(&file), "--arms", "16", "--t-end", "3", "--check-dt", "0", "-q", "--out", s(&out)]));
    let f = ResultsFile::read(&out).unwrap();
    let held = f.bool_column("bounding_held").unwrap();
    let env = f.f64_column("envelope_ratio_max").unwrap();
    let t_hyp = f.f64_column("t_hyp").unwrap();
    let (lyap, env_hyp) = (f.f64_column("lyap_ratio_max").unwrap(), f.f64_column("envelope_hyp_ratio_max").unwrap());
    let n_held = held.iter().filter(|h| **h == Some(true)).count();
    assert!(n_held >= 8, "only {n_held} of 16 arms kept the bounding condition: the test would test little");
    for (i, h) in held.iter().enumerate() {
        if *h == Some(true) {
            assert!(env[i] <= 1.0, "envelope ratio {} with the bounding condition held", env[i]);
            // Held throughout: the window is the whole run, and its envelope the theorem's.
            assert_eq!(t_hyp[i], 0.0);
            assert_eq!(env_hyp[i].to_bits(), env[i].to_bits(), "arm {i}: the window's envelope is (48) itself");
        }
        if t_hyp[i].is_finite() {
            assert!(lyap[i] <= 1.0 + 1e-6 && env_hyp[i] <= 1.0 + 1e-6, "arm {i}: {} {}", lyap[i], env_hyp[i]);
        }
    }
    let report = rled(&["report", s(&out)]);
    ok(&report);
    let text = String::from_utf8_lossy(&report.stdout);
    assert!(text.contains("## Theorem 3.1, checked over the window") && text.contains("no violation"), "{text}");
    let report_dir = d.join("b_report");
    for f in
        ["report.md", "e_ratio_histogram.png", "e_tail_vs_prediction.png", "theorem_check.png", "ratio_E_vs_e_tail.png", "spearman.png"]
    {
        assert!(report_dir.join(f).exists(), "report did not write {f}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The main job's first arms reach all three outcomes of the window: (47)
/// from early on through the tail, from a t_hyp inside the tail (it failed
/// now and then in steady state), and failing at the end. The report's
/// counts are those of the t_hyp column, and a window that opens inside the
/// tail always comes with a bounding function failing there.
#[test]
fn the_report_tells_windows_that_cover_the_tail_from_late_ones() {
    let d = tmpdir("late-windows");
    let out = d.join("m.arrow");
    ok(&rled(&["sweep", "mc_robust_box50", "--arms", "8", "--check-dt", "0", "-q", "--out", s(&out)]));
    let f = ResultsFile::read(&out).unwrap();
    let (t_hyp, t_tail) = (f.f64_column("t_hyp").unwrap(), f.run.t_tail);
    let (l_tail, e_tail) = (f.f64_column("ratio_L_tail_max").unwrap(), f.f64_column("ratio_E_tail_max").unwrap());
    let early = t_hyp.iter().filter(|t| t.is_finite() && **t <= t_tail).count();
    let late = t_hyp.iter().filter(|t| t.is_finite() && **t > t_tail).count();
    let never = t_hyp.iter().filter(|t| !t.is_finite()).count();
    assert!(early > 0 && late > 0 && never > 0, "the test needs all three: {early} {late} {never}");
    for i in 0..t_hyp.len() {
        let fails_in_tail = l_tail[i] > 1.0 || e_tail[i] > 1.0;
        // No window, or one that opens inside the tail: a failure in the tail.
        let covers_the_tail = t_hyp[i].is_finite() && t_hyp[i] <= t_tail;
        assert_eq!(fails_in_tail, !covers_the_tail, "arm {i}: t_hyp {} tail ratios {} {}", t_hyp[i], l_tail[i], e_tail[i]);
    }
    let report = rled(&["report", s(&out)]);
    ok(&report);
    let text = String::from_utf8_lossy(&report.stdout);
    assert!(text.contains(&format!("| 8 | 0 | 8 | 0 | {early} | {late} | {never} |")), "{text}");
    assert!(text.contains(&format!("**Theorem 3.1 was checked on {} of 8 arms**", early + late)), "{text}");
    assert!(text.contains(&format!("On {early} of them the window covers the whole tail window")), "{text}");
    assert!(text.contains(&format!("on the other {late}, (47) failed now and then in steady state")), "{text}");
    assert!(text.contains("## Where (47) fails in steady state"), "{text}");
    assert!(text.contains(&format!("| {} | {never} |", late + never)), "{text}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn report_fails_loudly_on_a_theorem_violation() {
    use rled::{ArmStats, Outcome};
    // A doctored record: (47) held from t_hyp on, the restarted envelope exceeded.
    let sc = parse(&scenario_text("mc_robust_box50"));
    let sampling = sc.sampling().cloned().unwrap();
    let sample = Sampler::new(&sc, &sampling, 1, 1).sample(0);
    let stats = ArmStats {
        ratio_l_max: 0.5,
        ratio_e_max: 5.0,
        envelope_ratio_max: 0.5,
        e_tail_max: 1e-3,
        t_hyp: 0.01,
        hyp_fraction: 0.99,
        lyap_ratio_max: 0.9,
        envelope_hyp_ratio_max: 1.01,
        ..Default::default()
    };
    let theory = sc.arm_theory(&sample.arm).unwrap();
    let record = ArmRecord { design: 0, sample, outcome: Outcome::Ok(stats), theory: Some(theory) };
    let layout = ResultsLayout::new(1, 1);
    let d = tmpdir("violation");
    let write = |precision: Precision, name: &str| {
        let mut run = sweep_run(&sc, 1, 1);
        run.precision = precision.name().to_string();
        let run = run.to_json();
        let schema = layout.schema([(RUN_KEY.to_string(), run.clone())].into());
        let path = d.join(name);
        let mut w = ArrowFileWriter::create(&path, schema.clone(), false).unwrap();
        w.write(&layout.batch(&schema, &[record]).unwrap()).unwrap();
        w.write_metadata(RUN_KEY, &run);
        w.finish().unwrap();
        path
    };
    let out = rled(&["report", s(&write(Precision::F64, "v.arrow")), "--no-plots"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("THEOREM 3.1 VIOLATED on 1 arms"));
    assert!(String::from_utf8_lossy(&out.stdout).contains("ARMS VIOLATE THEOREM 3.1"));
    // The same record from an f32 run: f32's rounding alone exceeds the
    // slack, so the report shows the excess and passes no verdict.
    let out = rled(&["report", s(&write(Precision::F32, "v32.arrow")), "--no-plots"]);
    ok(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("These arms ran in f32: Theorem 3.1 is not checked") && !text.contains("VIOLATE"), "{text}");
    assert!(text.contains("and 1 of them exceed a window bound by more than the slack"), "{text}");
    assert!(!String::from_utf8_lossy(&out.stderr).contains("VIOLATED"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn diverging_arms_are_recorded_and_the_sweep_goes_on() {
    // At dt = 2e-3 the exact-model loop's electrical mode is unstable under RK4
    // for arms with small inductance, and stable for the others.
    let d = tmpdir("diverge");
    let out = d.join("d.arrow");
    let run =
        rled(&["sweep", "mc_corrective_box50", "--arms", "24", "--dt", "2e-3", "--t-end", "3", "--check-dt", "0", "-q", "--out", s(&out)]);
    ok(&run);
    let f = ResultsFile::read(&out).unwrap();
    let status = f.str_column("status").unwrap();
    let e = f.f64_column("e_tail_max").unwrap();
    let diverged = status.iter().filter(|s| *s == "diverged").count();
    assert!(diverged > 0 && diverged < 24, "{diverged} of 24 diverged");
    for (st, e) in status.iter().zip(&e) {
        assert_eq!(st == "diverged", e.is_nan(), "statistics must be null exactly for diverged arms");
    }
    assert!(String::from_utf8_lossy(&run.stdout).contains(&format!("{diverged} diverged")));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_flags_exit_2_and_leave_no_file() {
    let d = tmpdir("flags");
    let out = d.join("x.arrow");
    for args in [
        vec!["sweep", "--arms", "0", "--out", s(&out)],
        vec!["sweep", "--shard", "5/4", "--out", s(&out)],
        vec!["sweep", "--shard", "1-4", "--out", s(&out)],
        vec!["sweep", "--threads", "0", "--out", s(&out)],
        vec!["sweep", "--dt", "nan", "--out", s(&out)],
        vec!["sweep", "paper_fig2", "--out", s(&out)],
        vec!["sweep", "--precision", "f16", "--out", s(&out)],
    ] {
        let r = rled(&args);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&r.stderr));
        assert!(!String::from_utf8_lossy(&r.stderr).contains("panicked"));
        assert!(!out.exists(), "{args:?} left {out:?}");
    }
    // An unwritable output path (a file where a folder should be).
    let blocker = d.join("file");
    std::fs::write(&blocker, "x").unwrap();
    let r = rled(&["sweep", "--arms", "2", "--t-end", "0.1", "--out", s(&blocker.join("out.arrow"))]);
    assert_eq!(r.status.code(), Some(2), "{}", String::from_utf8_lossy(&r.stderr));
    // A results file that is not ours.
    let foreign = d.join("foreign.arrow");
    rled::internals::write_f64_table(&foreign, &["x"], &[vec![1.0]], &[], false).unwrap();
    let r = rled(&["report", s(&foreign)]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("not an rled results file"), "{}", String::from_utf8_lossy(&r.stderr));
    let junk = d.join("junk.arrow");
    std::fs::write(&junk, "not arrow at all").unwrap();
    assert_eq!(rled(&["report", s(&junk)]).status.code(), Some(2));
    // Nothing half-written anywhere.
    let left: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name())
        .filter(|n| n.to_string_lossy().contains("partial"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A backend lost at batch `fail_at`, as a GPU can be mid-sweep; the batches
/// before it run on the CPU reference.
struct LostAtBatch {
    cpu: CpuRunner,
    fail_at: usize,
}

impl BatchRunner for LostAtBatch {
    type Error = anyhow::Error;
    fn run_design_batch(
        &mut self,
        scenario: &Scenario,
        design: u32,
        batch: usize,
        samples: &[ArmSample],
        progress: &AtomicU64,
    ) -> anyhow::Result<Vec<ArmRecord>> {
        anyhow::ensure!(batch != self.fail_at, "device lost (injected at batch {batch})");
        Ok(self.cpu.run_design_batch(scenario, design, batch, samples, progress).unwrap_or_else(|e| match e {}))
    }
}

/// Runs 10 arms in batches of 4 into `path` on `runner`.
fn write_ten_arms<R: BatchRunner>(path: &Path, runner: &mut R) -> Result<PathBuf, SweepFailure<anyhow::Error>>
where
    anyhow::Error: From<R::Error>,
{
    let scenario =
        parse(&scenario_text("mc_robust_box50")).with_values(&[("integration.t_end", 0.3), ("integration.t_tail", 0.1)]).unwrap();
    let sampling = scenario.sampling().cloned().unwrap();
    let settings = SweepSettings { arms: 10, seed: 7, shard: Shard::WHOLE, precision: Precision::F64, batch_size: 4, done: 0, designs: 1 };
    let layout = ResultsLayout::new(1, 1);
    let metadata = vec![(RUN_KEY.to_string(), sweep_run(&scenario, 10, 7).to_json())];
    let schema = layout.schema(metadata.iter().cloned().collect());
    let checkpoint = Checkpoint::create(path, &schema).unwrap();
    let mut seen = 0;
    let written = write_sweep(
        std::slice::from_ref(&scenario),
        &sampling,
        &settings,
        runner,
        &AtomicU64::new(0),
        &layout,
        &schema,
        checkpoint,
        &metadata,
        |r| seen += r.len(),
    )?;
    assert_eq!(seen, 10);
    Ok(written.finish(&metadata, false).unwrap())
}

/// The run description of a whole sweep of `arms` arms of `s`.
fn sweep_run(s: &Scenario, arms: u64, seed: u64) -> RunInfo {
    let mut run = RunInfo::new(RunCommand::Sweep, s, Precision::F64, "cpu", "test");
    run.arms = Some(arms);
    run.seed = Some(seed);
    run.method = Some("uniform".into());
    run.arm_range = Some(ArmRange { first: 0, end: arms });
    run
}

fn metadata_of(path: &Path) -> HashMap<String, String> {
    ResultsFile::read(path).unwrap().metadata
}

fn file_names(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn a_backend_lost_mid_sweep_keeps_the_completed_batches_under_an_incomplete_name() {
    let d = tmpdir("lost");
    let whole = write_ten_arms(&d.join("whole.arrow"), &mut CpuRunner::new(Precision::F64)).unwrap();
    let reference = rows(&whole);

    let lost = d.join("lost.arrow");
    let failure = write_ten_arms(&lost, &mut LostAtBatch { cpu: CpuRunner::new(Precision::F64), fail_at: 2 }).unwrap_err();
    assert!(failure.error.to_string().contains("device lost"), "{}", failure.error);
    let kept = d.join("lost.incomplete.arrow");
    assert_eq!(failure.kept.as_deref(), Some(kept.as_path()));
    assert_eq!(failure.rows_kept, 8, "two batches of 4 completed");
    // Never under the final name, and no temporary file left behind.
    assert_eq!(file_names(&d), ["lost.incomplete.arrow", "whole.arrow"]);
    let footer = ResultsFile::read(&kept).unwrap().metadata;
    assert_eq!(footer[RUN_KEY], metadata_of(&whole)[RUN_KEY]);
    let incomplete = ResultsFile::read(&kept).unwrap().incomplete().cloned().unwrap();
    assert_eq!(incomplete.missing, [ArmRange { first: 8, end: 10 }]);
    assert!(incomplete.reason.starts_with("device lost"), "{incomplete:?}");
    // The kept rows are the complete run's first eight, bit for bit.
    assert_eq!(rows(&kept).columns(), reference.slice(0, 8).columns());

    // Lost before any batch completed: nothing is written at all.
    let early = d.join("early.arrow");
    let failure = write_ten_arms(&early, &mut LostAtBatch { cpu: CpuRunner::new(Precision::F64), fail_at: 0 }).unwrap_err();
    assert_eq!((failure.kept, failure.rows_kept), (None, 0));
    assert_eq!(file_names(&d), ["lost.incomplete.arrow", "whole.arrow"]);
    let _ = std::fs::remove_dir_all(&d);
}

/// `--shard slurm/N` as a Slurm array task runs it (the task's id in the
/// environment): the shard goes into the output name, a merge with a task
/// missing names it, and the full set merges into the rows of one process.
#[test]
fn slurm_array_tasks_shard_name_and_merge() {
    let d = tmpdir("slurm-shards");
    let out = d.join("big.arrow");
    let task = |k: &str| {
        let args =
            ["sweep", "mc_robust_box50", "--arms", "10", "--t-end", "0.1", "--check-dt", "0", "-q", "--shard", "slurm/4", "--out", s(&out)];
        ok(&common::rled_with(&args, &[("SLURM_ARRAY_TASK_ID", k)]));
    };
    for k in ["0", "1", "3"] {
        task(k);
    }
    let part = |k: u64| d.join(format!("big.shard-{k:04}-of-0004.arrow"));
    assert!(part(3).exists() && !out.exists(), "the shard is not in the output name");
    let merged = d.join("merged.arrow");
    let parts = |ks: &[u64]| ks.iter().map(|k| part(*k).display().to_string()).collect::<Vec<_>>();
    let mut args = vec!["merge".to_string(), merged.display().to_string()];
    args.extend(parts(&[0, 1, 3]));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    common::refused(&rled(&refs), "the Slurm array tasks to resubmit: --array=2");
    task("2");
    args.push(part(2).display().to_string());
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    ok(&rled(&refs));
    let single = d.join("single.arrow");
    ok(&rled(&["sweep", "mc_robust_box50", "--arms", "10", "--t-end", "0.1", "--check-dt", "0", "-q", "--out", s(&single)]));
    assert_eq!(rows(&merged).columns(), rows(&single).columns());
    let _ = std::fs::remove_dir_all(&d);
}

/// A sweep whose step-size check fails — the paper's ±50% box at dt = 1e-4,
/// where the small-inertia arms chatter (model.md §8) — still writes its
/// file, with the check's record, but exits 3 and says which arms moved and
/// what to try; its report says so at its top and no longer calls the steps
/// converged; `--allow-unconverged` makes it exit 0 with a warning.
#[test]
fn an_unconverged_sweep_exits_3_and_its_report_says_so() {
    let d = tmpdir("unconverged");
    let out = d.join("u.arrow");
    let args = ["sweep", "mc_robust_box50", "--arms", "16", "--t-end", "0.5", "--dt", "1e-4", "--check-dt", "16", "-q", "--out", s(&out)];
    let o = rled(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("the run is not converged in dt; try --dt 0.00005") && err.contains("of the 16 rechecked arms"), "{err}");
    let f = ResultsFile::read(&out).expect("the file is written");
    let record: serde_json::Value = serde_json::from_str(&f.metadata["rled.check_dt"]).unwrap();
    assert_eq!(record["arms"].as_array().unwrap().len(), 16);
    assert!(record["tolerance"]["amplified"].as_f64().is_some());
    let report = rled(&["report", s(&out)]);
    let md = String::from_utf8_lossy(&report.stdout);
    let warning = md.find("**NOT CONVERGED IN dt**").unwrap_or_else(|| panic!("{md}"));
    assert!(warning < md.find("## Counts").unwrap(), "the warning is not at the top: {md}");
    assert!(md.contains("converged RK4 steps, and this run's steps are not converged"), "{md}");
    // Resumed (as a resubmitted Slurm task is), the complete file ends as
    // the first run did: 3, or 0 with --allow-unconverged.
    let resumed = rled(&[&args[..], &["--resume"]].concat());
    let err = String::from_utf8_lossy(&resumed.stderr);
    assert_eq!(resumed.status.code(), Some(3), "{err}");
    assert!(err.contains("the run is not converged in dt; try --dt 0.00005"), "{err}");
    assert_eq!(rled(&[&args[..], &["--resume", "--allow-unconverged"]].concat()).status.code(), Some(0));
    let allowed = rled(&[&args[..], &["--force", "--allow-unconverged"]].concat());
    let err = String::from_utf8_lossy(&allowed.stderr);
    assert_eq!(allowed.status.code(), Some(0), "{err}");
    assert!(err.contains("warning: halving dt changed the statistics"), "{err}");
    // At the scenario's own step, the same arms are converged: exit 0, no warning.
    let fine = rled(&["sweep", "mc_robust_box50", "--arms", "16", "--t-end", "0.5", "--check-dt", "16", "-q", "--force", "--out", s(&out)]);
    assert_eq!(fine.status.code(), Some(0), "{}", String::from_utf8_lossy(&fine.stderr));
    let md = String::from_utf8_lossy(&rled(&["report", s(&out)]).stdout).into_owned();
    assert!(!md.contains("NOT CONVERGED"), "{md}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A copy of a built-in scenario, edited but not renamed, writes where the
/// built-in does: rled says so, once, and names where; an unedited copy,
/// which is the built-in, gets no warning.
#[test]
fn a_scenario_named_as_a_built_in_gets_a_warning_saying_where_outputs_go() {
    let d = tmpdir("builtin-name");
    let edited_copy = d.join("mine.toml");
    std::fs::write(
        &edited_copy,
        scenario_text("mc_robust_box50").replace("scale = [0.5, 1.5]               # every", "scale = [0.3, 1.7]               # every"),
    )
    .unwrap();
    let same = d.join("same.toml");
    std::fs::write(&same, scenario_text("mc_robust_box50")).unwrap();
    for (file, warned) in [(&edited_copy, true), (&same, false)] {
        let o =
            rled(&["sweep", s(file), "--arms", "2", "--t-end", "0.01", "--check-dt", "0", "-q", "--out", s(&d.join("x.arrow")), "--force"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        let warnings = err.matches("is named \"mc_robust_box50\", as the built-in scenario is").count();
        assert_eq!(warnings, usize::from(warned), "{}: {err}", file.display());
        if warned {
            assert!(err.contains("results/mc_robust_box50.arrow") && err.contains("give it a name of its own"), "{err}");
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// A step the scenario takes but whose half it does not (dt/2 passes the
/// step limit) is refused before anything runs when the step-size check
/// would need it, for both arm kinds; `--check-dt 0` is what the message
/// names.
#[test]
fn a_step_whose_half_passes_the_step_limit_is_refused_before_the_sweep() {
    let d = tmpdir("half-step");
    for scenario in ["mc_robust_box50", "mc_puma560_box30"] {
        let out = d.join(format!("{scenario}.arrow"));
        let o = rled(&["sweep", scenario, "--arms", "1", "--t-end", "1", "--dt", "1.5e-10", "-q", "--out", s(&out)]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{scenario}: {err}");
        assert!(
            err.contains("--check-dt reruns arms at dt/2, which this scenario cannot take") && err.contains("--check-dt 0"),
            "{scenario}: {err}"
        );
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0, "{scenario}: a refused sweep writes nothing");
    }
    let _ = std::fs::remove_dir_all(&d);
}
