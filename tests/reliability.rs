//! No result is lost, written over or left half-written: merges that check
//! what they merge, outputs that are never overwritten by accident, a
//! write path that leaves nothing behind when it fails, interrupted sweeps
//! that resume to the same bits, and bad input that gets a message instead
//! of a panic or a hang.

mod common;

use arrow_array::RecordBatch;
use common::{describe as text, files, ok, refused, rled, run, run_env, s, tmpdir};
use rled::ArmRange;
use rled::ResultsFile;
use std::path::Path;
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

fn rows(path: &Path) -> RecordBatch {
    let f = ResultsFile::read(path).unwrap_or_else(|e| panic!("{e}"));
    arrow_select::concat::concat_batches(&f.batches[0].schema(), &f.batches).unwrap()
}

const SMALL: [&str; 8] = ["mc_robust_box50", "--t-end", "0.2", "--check-dt", "0", "--quiet", "--batch-size", "4"];

fn sweep(extra: &[&str]) -> Output {
    run(&[&["sweep"][..], &SMALL, extra].concat())
}

// ---------------------------------------------------------------- merge

#[test]
fn merge_refuses_incomplete_inputs_unless_asked_and_then_records_the_gaps() {
    let d = tmpdir("merge-incomplete");
    let (a, b) = (d.join("a.arrow"), d.join("b.arrow"));
    ok(&sweep(&["--arms", "16", "--shard", "0/2", "--out", s(&a)]));
    // The second shard's backend is lost at its second batch: its first
    // batch is kept in b.incomplete.arrow.
    let failed =
        run_env(&[&["sweep"][..], &SMALL, &["--arms", "16", "--shard", "1/2", "--out", s(&b)]].concat(), &[("RLED_FAULT", "batch@1")]);
    assert_eq!(failed.status.code(), Some(1), "{}", text(&failed));
    let inc = d.join("b.incomplete.arrow");
    assert!(inc.exists(), "{:?}\n{}", files(&d), text(&failed));
    let kept = ResultsFile::read(&inc).unwrap();
    let missing = kept.incomplete().unwrap().missing.clone();
    assert_eq!(missing.len(), 1);
    assert_eq!(missing, [ArmRange { first: 12, end: 16 }]);

    let m = d.join("m.arrow");
    refused(&run(&["merge", s(&m), s(&a), s(&inc)]), "are missing");
    assert!(!m.exists());
    ok(&run(&["merge", s(&m), s(&a), s(&inc), "--allow-incomplete"]));
    let merged = ResultsFile::read(&m).unwrap();
    assert_eq!(merged.incomplete().unwrap().missing, missing);
    assert_eq!(merged.run.arm_range, Some(ArmRange { first: 0, end: 16 }));
    // The report says so in its first lines.
    let report = run(&["report", s(&m), "--no-plots"]);
    ok(&report);
    let head: String = String::from_utf8_lossy(&report.stdout).lines().take(4).collect::<Vec<_>>().join("\n");
    assert!(head.contains("INCOMPLETE") && head.contains(&format!("{}..16", missing[0].first)), "{head}");

    // Resuming the failed shard completes it; then the merge is whole and
    // equals one run of all 16 arms.
    ok(&sweep(&["--arms", "16", "--shard", "1/2", "--out", s(&b), "--resume"]));
    assert!(!inc.exists(), "the incomplete file is folded into the resumed shard");
    let full = d.join("full.arrow");
    ok(&sweep(&["--arms", "16", "--out", s(&full)]));
    let whole = d.join("whole.arrow");
    ok(&run(&["merge", s(&whole), s(&b), s(&a)]));
    assert_eq!(rows(&whole).columns(), rows(&full).columns());
    assert!(ResultsFile::read(&whole).unwrap().incomplete().is_none());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn merged_files_merge_again_and_overlaps_and_damage_are_refused() {
    let d = tmpdir("merge-again");
    let mut parts = Vec::new();
    for k in 0..4 {
        let p = d.join(format!("p{k}.arrow"));
        ok(&sweep(&["--arms", "20", "--shard", &format!("{k}/4"), "--out", s(&p)]));
        parts.push(p);
    }
    let (left, right) = (d.join("left.arrow"), d.join("right.arrow"));
    // Halves of the sweep: incomplete on their own, so only with the flag.
    refused(&run(&["merge", s(&left), s(&parts[0]), s(&parts[1])]), "are missing");
    ok(&run(&["merge", s(&left), s(&parts[1]), s(&parts[0]), "--allow-incomplete"]));
    ok(&run(&["merge", s(&right), s(&parts[3]), s(&parts[2]), "--allow-incomplete"]));
    assert_eq!(ResultsFile::read(&left).unwrap().run.arm_range, Some(ArmRange { first: 0, end: 10 }));
    let whole = d.join("whole.arrow");
    ok(&run(&["merge", s(&whole), s(&right), s(&left)]));
    let full = d.join("full.arrow");
    ok(&sweep(&["--arms", "20", "--out", s(&full)]));
    assert_eq!(rows(&whole).columns(), rows(&full).columns(), "merge of merges = one run");
    assert_eq!(ResultsFile::read(&whole).unwrap().run.arm_range, Some(ArmRange { first: 0, end: 20 }));
    // A shard and a merge that holds it overlap.
    let again = d.join("again.arrow");
    refused(&run(&["merge", s(&again), s(&left), s(&parts[0]), s(&right)]), "overlap");
    // A shard with a row removed: the merge sees that it is damaged.
    let f = ResultsFile::read(&parts[2]).unwrap();
    let b = &f.batches[0];
    let cut = b.slice(1, b.num_rows() - 1);
    let forged = d.join("forged.arrow");
    let mut w = rled::internals::ArrowFileWriter::create(&forged, b.schema(), false).unwrap();
    w.write(&cut).unwrap();
    for rest in &f.batches[1..] {
        w.write(rest).unwrap();
    }
    w.finish().unwrap();
    refused(&run(&["merge", s(&again), s(&parts[0]), s(&parts[1]), s(&forged), s(&parts[3])]), "damaged");
    assert!(!again.exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn merge_never_writes_over_an_input_or_an_existing_file() {
    let d = tmpdir("merge-overwrite");
    let (a, b) = (d.join("x.shard-0.arrow"), d.join("x.shard-1.arrow"));
    ok(&sweep(&["--arms", "8", "--shard", "0/2", "--out", s(&a)]));
    ok(&sweep(&["--arms", "8", "--shard", "1/2", "--out", s(&b)]));
    let before = std::fs::read(&a).unwrap();
    // The forgotten output argument: `rled merge results/x-shard-*.arrow`.
    refused(&run(&["merge", s(&a), s(&b)]), "already exists");
    refused(&run(&["merge", s(&a), s(&a), s(&b), "--force"]), "also an input");
    assert_eq!(std::fs::read(&a).unwrap(), before, "an input was changed");
    let out = d.join("m.arrow");
    ok(&run(&["merge", s(&out), s(&a), s(&b)]));
    refused(&run(&["merge", s(&out), s(&a), s(&b)]), "already exists");
    ok(&run(&["merge", s(&out), s(&a), s(&b), "--force"]));
    let _ = std::fs::remove_dir_all(&d);
}

// ------------------------------------------------------------ overwrites

#[test]
fn sweep_never_writes_over_an_existing_file_unless_forced_and_never_over_its_scenario() {
    let d = tmpdir("overwrite");
    let notes = d.join("notes.txt");
    std::fs::write(&notes, "my notes").unwrap();
    refused(&sweep(&["--arms", "4", "--out", s(&notes)]), "already exists");
    assert_eq!(std::fs::read_to_string(&notes).unwrap(), "my notes");
    let scenario = d.join("s.toml");
    std::fs::write(&scenario, common::scenario_text("mc_robust_box50")).unwrap();
    let r = run(&["sweep", s(&scenario), "--arms", "2", "--t-end", "0.1", "--check-dt", "0", "-q", "--out", s(&scenario), "--force"]);
    refused(&r, "scenario file being run");
    assert_eq!(std::fs::read_to_string(&scenario).unwrap(), common::scenario_text("mc_robust_box50"));
    let out = d.join("r.arrow");
    ok(&sweep(&["--arms", "4", "--out", s(&out)]));
    refused(&sweep(&["--arms", "4", "--out", s(&out)]), "already exists");
    ok(&sweep(&["--arms", "4", "--out", s(&out), "--force"]));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn default_output_names_say_what_was_overridden() {
    let d = tmpdir("names");
    let scenario = d.join("s.toml");
    std::fs::write(&scenario, common::scenario_text("mc_robust_box50")).unwrap();
    let base = ["sweep", s(&scenario), "--check-dt", "0", "-q", "--arms", "4"];
    // Run from inside `d`, so that results/ lands there.
    let in_d = |extra: &[&str]| rled().current_dir(&d).args([&base[..], extra].concat()).output().unwrap();
    ok(&in_d(&["--t-end", "0.1"]));
    ok(&in_d(&["--t-end", "0.1", "--seed", "9"]));
    ok(&in_d(&["--t-end", "0.1", "--precision", "f32"]));
    let names = files(&d.join("results"));
    assert_eq!(
        names,
        ["mc_robust_box50-arms4-T0.1-f32.arrow", "mc_robust_box50-arms4-T0.1.arrow", "mc_robust_box50-arms4-seed9-T0.1.arrow"],
        "three runs, three names"
    );
    let _ = std::fs::remove_dir_all(&d);
}

// --------------------------------------------------------- write faults

/// What a failed run must leave: no file under the final name, no
/// temporary file; at most the announced checkpoint or incomplete file.
fn leaves_nothing_half_written(d: &Path, name: &str, o: &Output) {
    let left = files(d);
    assert!(!left.contains(&name.to_string()), "{name} exists after a failure: {left:?}\n{}", text(o));
    assert!(!left.iter().any(|f| f.contains(".tmp-")), "temporary files left: {left:?}");
    for f in &left {
        if f.ends_with(".partial") || f.ends_with(".incomplete.arrow") {
            assert!(String::from_utf8_lossy(&o.stderr).contains(f), "{f} is left but the message does not name it:\n{}", text(o));
        }
    }
    assert!(!String::from_utf8_lossy(&o.stderr).contains("panicked"), "{}", text(o));
}

#[test]
fn a_failing_write_path_leaves_nothing_half_written_and_resumes_to_the_same_bits() {
    let d = tmpdir("faults");
    let reference = d.join("ref.arrow");
    ok(&sweep(&["--arms", "12", "--out", s(&reference)]));
    let want = rows(&reference);
    for (k, fault) in ["create", "fsync", "rename", "write@100", "write@5000", "write@12000"].iter().enumerate() {
        let name = format!("f{k}.arrow");
        let out = d.join(&name);
        let o = run_env(&[&["sweep"][..], &SMALL, &["--arms", "12", "--out", s(&out)]].concat(), &[("RLED_FAULT", fault)]);
        assert_eq!(o.status.code(), Some(1), "{fault}: {}", text(&o));
        leaves_nothing_half_written(&d, &name, &o);
        // Without the fault, --resume finishes the job, to the same rows.
        ok(&sweep(&["--arms", "12", "--out", s(&out), "--resume"]));
        assert_eq!(rows(&out).columns(), want.columns(), "{fault}: resumed rows differ");
        let left = files(&d);
        assert!(!left.iter().any(|f| f.starts_with(&format!(".{name}")) || f == &format!("f{k}.incomplete.arrow")), "{left:?}");
    }
    // The atomic files of report and merge: a failing rename leaves no temporary.
    let r = run_env(&["report", s(&reference), "--no-plots"], &[("RLED_FAULT", "rename")]);
    assert_eq!(r.status.code(), Some(1), "{}", text(&r));
    assert!(!files(&d.join("ref_report")).iter().any(|f| f.contains(".tmp-")));
    let m = d.join("m.arrow");
    let r = run_env(&["merge", s(&m), s(&reference)], &[("RLED_FAULT", "write@3000")]);
    assert_ne!(r.status.code(), Some(0));
    leaves_nothing_half_written(&d, "m.arrow", &r);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_leftover_checkpoint_is_never_ignored_silently() {
    let d = tmpdir("leftover");
    let out = d.join("r.arrow");
    let o = run_env(&[&["sweep"][..], &SMALL, &["--arms", "12", "--out", s(&out)]].concat(), &[("RLED_FAULT", "rename")]);
    assert_eq!(o.status.code(), Some(1));
    refused(&sweep(&["--arms", "12", "--out", s(&out)]), "--resume");
    // A different run cannot resume from it.
    refused(&sweep(&["--arms", "12", "--seed", "5", "--out", s(&out), "--resume"]), "different run");
    // --force starts over and removes it.
    ok(&sweep(&["--arms", "12", "--out", s(&out), "--force"]));
    assert_eq!(files(&d), ["r.arrow"]);
    // Resuming a complete run does nothing.
    let again = sweep(&["--arms", "12", "--out", s(&out), "--resume"]);
    ok(&again);
    assert!(String::from_utf8_lossy(&again.stdout).contains("complete already"));
    let _ = std::fs::remove_dir_all(&d);
}

// ---------------------------------------------------------------- resume

/// SplitMix64, for the kill times.
fn next(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[test]
fn a_sweep_killed_at_random_points_resumes_to_the_bits_of_an_uninterrupted_run() {
    let d = tmpdir("sigkill");
    let args =
        ["sweep", "mc_robust_box50", "--arms", "96", "--t-end", "0.5", "--check-dt", "0", "-q", "--batch-size", "8", "--threads", "1"];
    let reference = d.join("ref.arrow");
    let t0 = Instant::now();
    ok(&run(&[&args[..], &["--out", s(&reference)]].concat()));
    let full = t0.elapsed();
    let out = d.join("killed.arrow");
    let mut rng = 20261214u64;
    let mut kills = 0;
    for round in 0..12 {
        let mut child = rled().args(args).args(["--out", s(&out), "--resume"]).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
        // A random point of the run (the process starts, resumes, writes).
        let wait = Duration::from_secs_f64(full.as_secs_f64() * (next(&mut rng) % 1000) as f64 / 1000.0 * 0.4);
        std::thread::sleep(wait);
        match child.try_wait().unwrap() {
            Some(status) => {
                assert!(status.success(), "round {round}: {status:?}");
                break;
            }
            None => {
                child.kill().unwrap(); // SIGKILL: no handler runs.
                child.wait().unwrap();
                kills += 1;
            }
        }
    }
    eprintln!("{kills} SIGKILLs before the sweep finished");
    assert!(kills >= 3, "only {kills} kills landed: the test tested little");
    // Whatever the kills left, resuming finishes the sweep.
    ok(&run(&[&args[..], &["--out", s(&out), "--resume"]].concat()));
    assert_eq!(rows(&out).columns(), rows(&reference).columns(), "resumed after {kills} SIGKILLs: rows differ");
    assert_eq!(files(&d), ["killed.arrow", "ref.arrow"], "nothing else is left");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn sigterm_and_sigint_keep_the_checkpoint_say_how_to_resume_and_exit_128_plus_the_signal() {
    let d = tmpdir("sigterm");
    for (sig, code) in [(libc_sig::TERM, 143), (libc_sig::INT, 130)] {
        let out = d.join(format!("r{code}.arrow"));
        let child = rled()
            .args([
                "sweep",
                "mc_robust_box50",
                "--arms",
                "64",
                "--t-end",
                "1",
                "--check-dt",
                "0",
                "-q",
                "--batch-size",
                "8",
                "--out",
                s(&out),
            ])
            .stderr(Stdio::piped())
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        // Wait for the first batch on disk.
        let checkpoint = d.join(format!(".r{code}.arrow.partial"));
        let t0 = Instant::now();
        while std::fs::metadata(&checkpoint).map_or(0, |m| m.len()) < 20_000 && t0.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(20));
        }
        // SAFETY: kill(2) of our own child.
        unsafe { kill(child.id() as i32, sig) };
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(code), "{}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("--resume") && err.contains(".partial"), "{err}");
        assert!(!out.exists());
        ok(&run(&["sweep", "mc_robust_box50", "--arms", "64", "--t-end", "1", "--check-dt", "0", "-q", "--out", s(&out), "--resume"]));
        assert_eq!(rows(&out).num_rows(), 64);
    }
    let _ = std::fs::remove_dir_all(&d);
}

mod libc_sig {
    pub const INT: i32 = 2;
    pub const TERM: i32 = 15;
}

extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}

// ---------------------------------------------------------- bad input

#[test]
fn bounds_are_checked_before_anything_runs() {
    let d = tmpdir("bounds");
    let out = d.join("x.arrow");
    let o = s(&out);
    refused(&run(&["sweep", "--threads", "5000", "--out", o]), "--threads");
    refused(&run(&["sweep", "--arms", "9223372036854775807", "--out", o]), "--arms");
    refused(&run(&["sweep", "--arms", "1099511627776", "--out", o]), "years");
    refused(&run(&["sweep", "--batch-size", "0", "--out", o]), "--batch-size");
    refused(&run(&["sweep", "--steps-per-dispatch", "100000", "--out", o]), "--steps-per-dispatch");
    // Halving dt for --check-dt would pass the step limit: a message, not a panic.
    refused(&run(&["sweep", "--arms", "1", "--dt", "1e-9", "--t-end", "9", "--out", o]), "--check-dt");
    let lhs =
        common::edited("mc_robust_box50", &[("method = \"uniform\"", "method = \"lhs\""), ("arms = 1000", "arms = 4611686018427387905")]);
    let f = d.join("lhs.toml");
    std::fs::write(&f, lhs).unwrap();
    let t0 = Instant::now();
    refused(&run(&["sweep", s(&f), "--out", o]), "sampling.arms");
    assert!(t0.elapsed() < Duration::from_secs(10), "refusing took {:?}", t0.elapsed());
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_closed_pipe_and_a_full_device_end_with_a_status_not_a_panic() {
    let d = tmpdir("pipes");
    let out = d.join("r.arrow");
    ok(&sweep(&["--arms", "4", "--out", s(&out)]));
    // The reader of stdout goes away at once, as `| head -0` would.
    let mut child = rled().args(["report", s(&out), "--no-plots"]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(141), "{}", text(&o));
    assert!(!String::from_utf8_lossy(&o.stderr).contains("panicked"), "{}", text(&o));
    if Path::new("/dev/full").exists() {
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        let o = rled().args(["report", s(&out), "--no-plots"]).stdout(full).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("standard output") && !err.contains("panicked"), "{err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn forged_results_files_get_a_message() {
    let d = tmpdir("forged");
    let out = d.join("r.arrow");
    ok(&sweep(&["--arms", "4", "--out", s(&out)]));
    let f = ResultsFile::read(&out).unwrap();
    // p_l1 as int64.
    let b = &f.batches[0];
    let i = b.schema().index_of("p_l1").unwrap();
    let mut fields: Vec<arrow_schema::Field> = b.schema().fields().iter().map(|f| f.as_ref().clone()).collect();
    fields[i] = arrow_schema::Field::new("p_l1", arrow_schema::DataType::Int64, true);
    let schema = std::sync::Arc::new(arrow_schema::Schema::new_with_metadata(fields, b.schema().metadata().clone()));
    let mut cols = b.columns().to_vec();
    cols[i] = std::sync::Arc::new(arrow_array::Int64Array::from(vec![1i64; b.num_rows()]));
    let forged = d.join("forged.arrow");
    let mut w = rled::internals::ArrowFileWriter::create(&forged, schema.clone(), false).unwrap();
    w.write(&RecordBatch::try_new(schema, cols).unwrap()).unwrap();
    w.finish().unwrap();
    refused(&run(&["report", s(&forged)]), "p_l1");
    // Truncated.
    let bytes = std::fs::read(&out).unwrap();
    let cut = d.join("cut.arrow");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    refused(&run(&["report", s(&cut)]), "cut.arrow");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn names_become_paths_only_after_a_check_and_long_names_work() {
    let d = tmpdir("names-paths");
    for bad in ["..", ".hidden", "a/b", "tab\there"] {
        let text = common::edited("paper_fig2", &[("name = \"paper_fig2\"", &format!("name = {bad:?}"))]);
        let f = d.join("s.toml");
        std::fs::write(&f, text).unwrap();
        let o = rled().current_dir(&d).args(["simulate", s(&f), "--t-end", "0.01", "--no-plots"]).output().unwrap();
        refused(&o, "name");
    }
    assert_eq!(files(&d), ["s.toml"], "nothing was written");
    // A valid 250-character output name.
    let long = d.join(format!("{}.arrow", "x".repeat(244)));
    ok(&sweep(&["--arms", "2", "--out", s(&long)]));
    assert!(long.exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_scenario_text_is_stored_once() {
    let d = tmpdir("size");
    let description = "d".repeat(400_000);
    let text = common::edited(
        "mc_robust_box50",
        &[("description = \"Monte Carlo: robust controller", &format!("description = \"{description} Monte Carlo: robust controller"))],
    );
    let f = d.join("big.toml");
    std::fs::write(&f, &text).unwrap();
    let out = d.join("r.arrow");
    ok(&run(&["sweep", s(&f), "--arms", "4", "--t-end", "0.1", "--check-dt", "0", "-q", "--out", s(&out)]));
    let size = std::fs::metadata(&out).unwrap().len() as usize;
    // Arrow keeps the schema, and so its metadata, at the start and in the
    // footer: two copies, not six.
    assert!(size < 2 * text.len() + 200_000, "{size} bytes for a {}-byte scenario", text.len());
    let huge = d.join("huge.toml");
    std::fs::write(&huge, common::edited("mc_robust_box50", &[("description = \"", &format!("description = \"{}", "d".repeat(2 << 20)))]))
        .unwrap();
    refused(&run(&["sweep", s(&huge), "--arms", "1", "--out", s(&d.join("h.arrow"))]), "at most");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_diverged_single_run_draws_no_empty_figures() {
    let d = tmpdir("diverged-simulate");
    let o = run(&["simulate", "paper_fig1", "--dt", "4e-3", "--t-end", "4", "--out", s(&d)]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let left = files(&d);
    assert_eq!(left, ["trajectory.arrow"], "{left:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn cli_gpu_backend_without_an_adapter_explains_how_to_get_one() {
    // No adapter for a backend this build does not include.
    let out = rled()
        .args(["sweep", "--backend", "gpu", "--arms", "2", "--t-end", "0.1", "--out"])
        .arg(std::env::temp_dir().join(format!("rled-noadapter-{}.arrow", std::process::id())))
        .env("WGPU_BACKEND", "dx12")
        .output()
        .unwrap();
    refused(&out, "mesa-vulkan-drivers");
    assert!(String::from_utf8_lossy(&out.stderr).contains("--backend cpu"));
}
