//! The drive as built (`[drive]`, docs/drive.md, model.md §14): an ideal
//! drive is the ideal loop bit for bit; the held voltage is piecewise
//! constant on the sample grid and within the bus; the zero-order hold's
//! error is first order in the sample period; the noise is a function of
//! (seed, arm) whatever the threads, batches or SIMD path, and a rerun of
//! an arm draws it again; the drive's error enters w_E, so that a drive
//! that breaks (47) takes the arm out of Theorem 3.1 instead of into its
//! violations; bad drives are refused naming the key.

mod common;

use arrow_array::{Array, Float64Array, RecordBatch};
use common::{ok, refused, s, tmpdir};
use rled::internals::simulate_single;
use rled::Scenario;
use std::path::Path;

/// The main job's scenario with `drive` as its `[drive]` table (and
/// `edits` applied), named `name`.
fn driven_text(name: &str, drive: &str, edits: &[(&str, &str)]) -> String {
    let mut text = common::edited("mc_robust_box50", edits);
    text = text.replacen("name = \"mc_robust_box50\"", &format!("name = \"{name}\""), 1);
    format!("{text}\n[drive]\n{drive}\n")
}

/// A short horizon: what the drive does to a step needs no long run.
const SHORT: [(&str, &str); 2] = [("t_end = 10.0", "t_end = 0.2"), ("t_tail = 5.0", "t_tail = 0.1")];

fn batches(path: &Path) -> Vec<RecordBatch> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    arrow_ipc::reader::FileReader::try_new(file, None).unwrap().map(|b| b.unwrap()).collect()
}

/// Column `name` of every row (NaN for null).
fn f64s(path: &Path, name: &str) -> Vec<f64> {
    batches(path)
        .iter()
        .flat_map(|b| {
            let c = b.column_by_name(name).unwrap_or_else(|| panic!("no column {name}"));
            let f = c.as_any().downcast_ref::<Float64Array>().unwrap();
            (0..f.len()).map(|i| if f.is_null(i) { f64::NAN } else { f.value(i) }).collect::<Vec<_>>()
        })
        .collect()
}

/// A `[drive]` with nothing that acts takes the driven code path (the law
/// through the limits at every stage) and is the ideal loop bit for bit.
#[test]
fn a_drive_that_does_nothing_is_the_ideal_loop_bit_for_bit() {
    let short = [("t_end = 10.0", "t_end = 0.5"), ("t_tail = 5.0", "t_tail = 0.25")];
    let ideal = common::parse(&common::edited("paper_fig2", &short));
    let text = format!("{}\n[drive]\nvelocity = \"exact\"\n", common::edited("paper_fig2", &short));
    let nothing = common::parse(&text);
    assert!(nothing.drive().is_some());
    let (a, b) = (simulate_single(&ideal, 1), simulate_single(&nothing, 1));
    let bits =
        |r: &rled::SingleRun| r.recording.columns.iter().map(|c| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>()).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b), "every saved value, bit for bit");
    let (sa, sb) = (a.outcome.ok().unwrap(), b.outcome.ok().unwrap());
    for (k, stat) in rled::STATISTICS.iter().enumerate() {
        let (x, y) = (sa.to_array()[k], sb.to_array()[k]);
        match stat.column {
            "v_sat_fraction" | "i_sat_fraction" | "uE_drive_error_max" => {
                assert!(x.is_nan(), "{}: no drive, no value", stat.column);
                assert_eq!(y, 0.0, "{}: the drive did nothing", stat.column);
            }
            "ratio_E_ideal_tail_max" => {
                assert!(x.is_nan());
                assert_eq!(y.to_bits(), sb.ratio_e_tail_max.to_bits(), "without a drive error both ratios are one");
            }
            _ => assert_eq!(x.to_bits(), y.to_bits(), "{}", stat.column),
        }
    }
}

/// The trajectory's column `name`.
fn column<'a>(run: &'a rled::SingleRun, name: &str) -> &'a [f64] {
    let i = rled::internals::TRAJECTORY_COLUMNS.iter().position(|c| *c == name).unwrap();
    &run.recording.columns[i]
}

/// paper_fig1 (the exact-model controller, whose loop a kHz drive holds)
/// over `t_end` with `drive` as its `[drive]` table.
fn fig1(t_end: &str, drive: &str) -> Scenario {
    let text = common::edited("paper_fig1", &[("t_end = 10.0", &format!("t_end = {t_end}")), ("t_tail = 5.0", "t_tail = 0.25")]);
    common::parse(&if drive.is_empty() { text } else { format!("{text}\n[drive]\n{drive}\n") })
}

/// The applied u_E, saved at every step, changes only at the samples
/// (every m = 1/(sample_hz·dt) steps) and stays within ±v_max, which acts
/// in the first transient and not after.
#[test]
fn the_applied_voltage_is_held_between_samples_and_within_the_bus() {
    let scenario = fig1("0.5", "sample_hz = 2000.0\nv_max = 60.0");
    let m = (1.0 / (2000.0 * scenario.dt())).round() as usize;
    assert_eq!(m, 10);
    let run = simulate_single(&scenario, 1);
    let stats = *run.outcome.ok().expect("a bounded run");
    for joint in ["uE1", "uE2"] {
        let u = column(&run, joint);
        assert_eq!(u.len() as u64, scenario.integration().steps + 1);
        for (k, pair) in u.windows(2).enumerate() {
            let next = k + 1;
            if next % m != 0 {
                assert_eq!(pair[0].to_bits(), pair[1].to_bits(), "{joint}: u_E moved at step {next}, between samples");
            }
        }
        let changes = u.windows(2).filter(|p| p[0] != p[1]).count();
        assert!(changes > u.len() / m / 2, "{joint}: the drive samples ({changes} changes)");
        assert!(u.iter().all(|v| v.abs() <= 60.0), "{joint}: |u_E| ≤ v_max at every step");
    }
    assert!(stats.v_sat_fraction > 0.0 && stats.v_sat_fraction < 0.5, "the bus acts in the transient: {}", stats.v_sat_fraction);
    assert!(stats.u_e_abs_max == 60.0, "the peak applied voltage is the bus: {}", stats.u_e_abs_max);
    assert!(stats.drive_error_max > 0.0);
    assert!(simulate_single(&fig1("0.5", ""), 1).outcome.ok().unwrap().u_e_abs_max > 60.0, "without the bus the law asks for more");
}

/// The zero-order hold is first order: halving the sample period halves
/// the largest deviation of the error from the ideal loop's (measured
/// orders 0.96 and 0.98 at 1, 2 and 4 kHz; within 0.1 of 1).
#[test]
fn the_hold_error_is_first_order_in_the_sample_period() {
    let ideal = simulate_single(&fig1("0.5", ""), 1);
    let deviation = |hz: f64| {
        let run = simulate_single(&fig1("0.5", &format!("sample_hz = {hz:?}")), 1);
        ["e1", "e2"]
            .iter()
            .map(|c| column(&run, c).iter().zip(column(&ideal, c)).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max)
    };
    let d: Vec<f64> = [1000.0, 2000.0, 4000.0].into_iter().map(deviation).collect();
    for pair in d.windows(2) {
        let order = (pair[0] / pair[1]).log2();
        assert!((order - 1.0).abs() < 0.1, "deviations {d:?}: order {order}");
    }
}

/// The same sweep with current noise, quantizers and a delay gives the
/// same file on 1 and 2 threads, in batches of 5 and of 64, and on the
/// scalar path; `simulate --from` reruns an arm of it and agrees.
#[test]
fn the_noise_is_the_arms_own_whatever_the_threads_batches_and_lanes() {
    let d = tmpdir("drive-noise");
    let drive = "sample_hz = 5000.0\nv_max = 48.0\nencoder_counts = 4096\ngear_ratio = 50.0\nvelocity = \"filtered\"\nvelocity_cutoff_hz = 1000.0\ncurrent_noise = 0.05\ncurrent_bits = 12\ncurrent_range = 20.0\ndelay_samples = 1";
    let path = d.join("noisy.toml");
    std::fs::write(&path, driven_text("noisy", drive, &SHORT)).unwrap();
    let run = |name: &str, extra: &[&str], env: &[(&str, &str)]| {
        let out = d.join(name);
        let mut args = vec!["sweep", s(&path), "--arms", "24", "--check-dt", "0", "--quiet", "--backend", "cpu", "--out", s(&out)];
        args.extend_from_slice(extra);
        ok(&common::rled_with(&args, env));
        out
    };
    let base = run("a.arrow", &["--threads", "1"], &[]);
    let others = [
        run("b.arrow", &["--threads", "2", "--batch-size", "5"], &[]),
        run("c.arrow", &["--threads", "2", "--batch-size", "64"], &[("RLED_SIMD", "scalar")]),
    ];
    for stat in rled::STATISTICS.iter().map(|s| s.column) {
        let want: Vec<u64> = f64s(&base, stat).iter().map(|v| v.to_bits()).collect();
        for other in &others {
            let got: Vec<u64> = f64s(other, stat).iter().map(|v| v.to_bits()).collect();
            assert_eq!(got, want, "{stat} of {}", other.display());
        }
    }
    let noise_matters = f64s(&base, "e_tail_max");
    let quiet = d.join("quiet.toml");
    std::fs::write(&quiet, driven_text("quiet", &drive.replace("current_noise = 0.05", "current_noise = 0.0"), &SHORT)).unwrap();
    let q = d.join("q.arrow");
    ok(&common::run(&["sweep", s(&quiet), "--arms", "24", "--check-dt", "0", "--quiet", "--backend", "cpu", "--out", s(&q)]));
    assert_ne!(f64s(&q, "e_tail_max"), noise_matters, "the noise moves the arms");
    // The rerun of arm 7 compares itself with the file's row: exit 0 when they agree.
    let out = d.join("arm7");
    let rerun = common::run(&["simulate", "--from", s(&base), "--arm", "7", "--out", s(&out), "--no-plots"]);
    ok(&rerun);
    assert!(String::from_utf8_lossy(&rerun.stdout).contains("relative difference 0.0e0"), "bit for bit: {}", common::describe(&rerun));
}

/// A bus too small for the law breaks (47) through the drive's error: the
/// report says that Theorem 3.1 does not apply to those arms, and why,
/// and counts no violation.
#[test]
fn a_drive_that_breaks_the_hypotheses_takes_the_arm_out_of_the_theorem() {
    let d = tmpdir("drive-theorem");
    let edits: Vec<(&str, &str)> =
        common::BOUNDED_ROBUST_EDITS.iter().copied().chain([("t_end = 10.0", "t_end = 1.0"), ("t_tail = 5.0", "t_tail = 0.5")]).collect();
    let path = d.join("weak.toml");
    std::fs::write(&path, driven_text("weak", "v_max = 1.0", &edits)).unwrap();
    let out = d.join("weak.arrow");
    ok(&common::run(&["sweep", s(&path), "--arms", "8", "--check-dt", "0", "--quiet", "--backend", "cpu", "--out", s(&out)]));
    let (with, without) = (f64s(&out, "ratio_E_tail_max"), f64s(&out, "ratio_E_ideal_tail_max"));
    assert!(with.iter().zip(&without).any(|(a, b)| *a > 1.0 && *b <= 1.0), "the bus breaks (47): {with:?} against {without:?}");
    ok(&common::run(&["report", s(&out), "--no-plots"]));
    let report = std::fs::read_to_string(d.join("weak_report/report.md")).unwrap();
    assert!(report.contains("## The drive"), "{report}");
    assert!(report.contains("Theorem 3.1 does not apply to that arm"), "{report}");
    assert!(report.contains("are out by saturation"), "{report}");
}

/// A design sweep over the sample rate and the bus: one column per axis,
/// every design's drive in its own box of checks, and a report that names
/// the smallest rate and voltage meeting its target.
#[test]
fn a_design_sweep_of_the_drive_finds_the_smallest_rate_and_bus() {
    let d = tmpdir("drive-design");
    let path = d.join("design.toml");
    std::fs::write(&path, driven_text("design", "sample_hz = 10000.0\nencoder_counts = 4096\ngear_ratio = 50.0", &SHORT)).unwrap();
    let out = d.join("design.arrow");
    ok(&common::run(&[
        "sweep",
        s(&path),
        "--arms",
        "6",
        "--check-dt",
        "0",
        "--quiet",
        "--backend",
        "cpu",
        "--out",
        s(&out),
        "--design",
        "sample_hz=2000,10000",
        "--design",
        "v_max=10,100",
    ]));
    assert_eq!(f64s(&out, "d_sample_hz").len(), 24);
    ok(&common::run(&["report", s(&out), "--no-plots", "--target", "e_tail_max<=1"]));
    let report = std::fs::read_to_string(d.join("design_report/report.md")).unwrap();
    assert!(report.contains("### Against the target `e_tail_max ≤ 1`"), "{report}");
    assert!(report.contains("The smallest `sample_hz` at which every arm meets the target"), "{report}");
    // A rate whose period dt does not divide is refused, naming the design.
    let bad = common::run(&[
        "sweep",
        s(&path),
        "--arms",
        "2",
        "--quiet",
        "--backend",
        "cpu",
        "--out",
        s(&d.join("bad.arrow")),
        "--design",
        "sample_hz=2000,3000",
    ]);
    refused(&bad, "must divide the sample period");
    assert!(common::describe(&bad).contains("sample_hz = 3000"), "{}", common::describe(&bad));
}

/// Bad drives are refused with exit 2, naming the key and the reason.
#[test]
fn bad_drives_are_refused_naming_the_key() {
    let d = tmpdir("drive-errors");
    let cases = [
        ("sample_hz = 3000.0", "drive.sample_hz", "must divide the sample period"),
        ("encoder_counts = 4096", "drive.encoder_counts", "acts at the drive's samples"),
        ("sample_hz = 5000.0\nvelocity = \"filtered\"", "drive.velocity_cutoff_hz", "needs its low-pass cutoff"),
        ("sample_hz = 5000.0\nvelocity = \"guessed\"", "drive.velocity", "must be \"exact\", \"difference\" or \"filtered\""),
        ("sample_hz = 5000.0\nvelocity = \"filtered\"\nvelocity_cutoff_hz = 4000.0", "drive.velocity_cutoff_hz", "Nyquist"),
        ("sample_hz = 5000.0\ncurrent_bits = 12", "drive.current_range", "needs its full-scale range"),
        ("v_max = -5.0", "drive.v_max", "must be positive"),
        ("sample_hz = 5000.0\ndelay_samples = 1.5", "drive.delay_samples", "whole number"),
        ("gear_ratio = [1.0, 2.0, 3.0]", "drive.gear_ratio", "one per joint"),
        ("bus = 48.0", "drive", "unknown field"),
    ];
    for (i, (drive, key, reason)) in cases.iter().enumerate() {
        let path = d.join(format!("bad{i}.toml"));
        std::fs::write(&path, driven_text("bad", drive, &SHORT)).unwrap();
        let out = common::run(&["sweep", s(&path), "--arms", "2", "--quiet", "--backend", "cpu", "--out", s(&d.join("x.arrow"))]);
        refused(&out, reason);
        assert!(common::describe(&out).contains(key), "{drive}: {}", common::describe(&out));
        assert!(!d.join("x.arrow").exists(), "no results file for a refused scenario");
    }
    // The GPU does not run the drive yet: refused, and auto takes the CPU.
    let path = d.join("good.toml");
    std::fs::write(&path, driven_text("good", "sample_hz = 5000.0", &SHORT)).unwrap();
    refused(
        &common::run(&["sweep", s(&path), "--arms", "2", "--quiet", "--backend", "gpu", "--out", s(&d.join("g.arrow"))]),
        "runs on the CPU only",
    );
    ok(&common::run(&[
        "sweep",
        s(&path),
        "--arms",
        "2",
        "--check-dt",
        "0",
        "--quiet",
        "--backend",
        "auto",
        "--out",
        s(&d.join("a.arrow")),
    ]));
}

/// The n-link arms run through the same drive: the Puma's sweep keeps its
/// applied voltage within the bus, and the GPU refuses it.
#[test]
fn an_n_link_arm_runs_through_the_drive() {
    let d = tmpdir("drive-chain");
    let text = common::edited("mc_puma560_box30", &[("t_end = 5.0", "t_end = 0.05"), ("t_tail = 2.5", "t_tail = 0.025")]);
    let text = text.replacen("name = \"mc_puma560_box30\"", "name = \"puma_drive\"", 1);
    let path = d.join("puma_drive.toml");
    // dt = 1.25e-5 s: 8 steps per 10 kHz sample; the motors' own gear ratios.
    std::fs::write(
        &path,
        format!("{text}\n[drive]\nsample_hz = 10000.0\nv_max = 30.0\nencoder_counts = 4096\nvelocity = \"difference\"\n"),
    )
    .unwrap();
    let out = d.join("puma.arrow");
    ok(&common::run(&["sweep", s(&path), "--arms", "4", "--check-dt", "0", "--quiet", "--backend", "cpu", "--out", s(&out)]));
    let peak = f64s(&out, "uE_abs_max");
    assert!(peak.iter().all(|u| *u <= 30.0), "{peak:?}");
    assert!(f64s(&out, "v_sat_fraction").iter().all(|f| f.is_finite()), "the drive's statistics exist");
    refused(
        &common::run(&["sweep", s(&path), "--arms", "4", "--quiet", "--backend", "gpu", "--out", s(&d.join("g.arrow"))]),
        "runs on the CPU only",
    );
}
