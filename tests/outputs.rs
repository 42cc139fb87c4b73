//! Outputs that cannot destroy and inputs that cannot run away (issue 24,
//! §1, §3 and §4): only regular files are ever replaced, even with
//! `--force`; a live run's checkpoint is never taken; two writers of one
//! name never both win; reads are bounded; every failure gets the right
//! exit status and leaves nothing behind.

mod common;

use common::{describe as text, files, ok, refused, rled, run, run_env, s, tmpdir};
use rled::ResultsFile;
use std::os::unix::fs::FileTypeExt;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const SMALL: [&str; 8] = ["mc_robust_box50", "--t-end", "0.1", "--check-dt", "0", "--quiet", "--batch-size", "4"];

fn sweep(extra: &[&str]) -> Output {
    run(&[&["sweep"][..], &SMALL, extra].concat())
}

fn mkfifo(path: &Path) {
    let o = Command::new("mkfifo").arg(path).output().expect("mkfifo");
    assert!(o.status.success(), "mkfifo: {}", text(&o));
}

/// Refused as not a regular file: exit 2, the path named, no `--force` hint.
fn not_a_file(o: &Output, path: &Path) {
    refused(o, "not a regular file");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(s(path)), "the message does not name {}:\n{}", path.display(), text(o));
    assert!(!err.contains("pass --force"), "--force is offered for a {}:\n{}", path.display(), text(o));
}

/// `child` to its end, killed after `limit` (a hang fails the test, not the suite).
fn wait_at_most(mut child: std::process::Child, limit: Duration) -> Output {
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > limit {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!("still running after {limit:?}: {}", text(&o));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

// ------------------------------------------------------------ §1 outputs

#[test]
fn devices_fifos_sockets_and_folders_are_never_outputs_even_with_force() {
    let d = tmpdir("not-files");
    let fifo = d.join("fifo.arrow");
    mkfifo(&fifo);
    let socket = d.join("socket.arrow");
    let _listener = std::os::unix::net::UnixListener::bind(&socket).unwrap();
    let folder = d.join("folder.arrow");
    std::fs::create_dir(&folder).unwrap();
    let mut targets = vec![fifo.clone(), socket.clone(), folder.clone()];
    for dev in ["/dev/null", "/dev/full"] {
        if Path::new(dev).exists() {
            targets.push(dev.into());
        }
    }
    let input = d.join("in.arrow");
    ok(&sweep(&["--arms", "4", "--out", s(&input)]));
    for t in &targets {
        for force in [&[][..], &["--force"][..]] {
            not_a_file(&sweep(&[&["--arms", "4", "--out", s(t)][..], force].concat()), t);
            not_a_file(&run(&[&["merge", s(t), s(&input)][..], force].concat()), t);
            let worst = [&["worst", "mc_robust_box50", "--budget", "32", "--t-end", "0.05", "-q", "--out", s(t)][..], force].concat();
            not_a_file(&run(&worst), t);
        }
    }
    // The files rled writes inside its folders: a report's, a trajectory.
    let report_dir = d.join("in_report");
    std::fs::create_dir(&report_dir).unwrap();
    let page = report_dir.join("report.md");
    mkfifo(&page);
    not_a_file(&run(&["report", s(&input), "--no-plots"]), &page);
    let sim = d.join("sim");
    std::fs::create_dir(&sim).unwrap();
    let trajectory = sim.join("trajectory.arrow");
    mkfifo(&trajectory);
    let child = rled()
        .args(["simulate", "paper_fig2", "--t-end", "0.01", "--no-plots", "--out", s(&sim)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    not_a_file(&wait_at_most(child, Duration::from_secs(30)), &trajectory);
    let plots = d.join("plots");
    std::fs::create_dir(&plots).unwrap();
    let figure = plots.join("fig_transient.png");
    mkfifo(&figure);
    not_a_file(&run(&["simulate", "paper_fig2", "--t-end", "0.01", "--out", s(&plots)]), &figure);
    // All of them are what they were.
    for f in [&fifo, &page, &trajectory, &figure] {
        assert!(f.symlink_metadata().unwrap().file_type().is_fifo(), "{} is no longer a FIFO", f.display());
    }
    assert!(socket.symlink_metadata().unwrap().file_type().is_socket());
    assert!(folder.is_dir() && files(&folder).is_empty());
    if Path::new("/dev/null").exists() {
        assert!(Path::new("/dev/null").symlink_metadata().unwrap().file_type().is_char_device(), "/dev/null was replaced");
    }
    assert!(!files(&d).iter().any(|f| f.contains(".tmp-") || f.ends_with(".partial")), "{:?}", files(&d));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn force_never_takes_the_checkpoint_of_a_live_sweep() {
    let d = tmpdir("live-force");
    let out = d.join("o.arrow");
    // Long enough that the second command runs while it does (~100 batches).
    let args =
        ["sweep", "mc_robust_box50", "--arms", "400", "--t-end", "0.2", "--check-dt", "0", "-q", "--batch-size", "4", "--threads", "1"];
    let first = rled().args(args).args(["--out", s(&out)]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let checkpoint = d.join(".o.arrow.partial");
    let t0 = Instant::now();
    while !checkpoint.exists() {
        assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint appeared");
        std::thread::sleep(Duration::from_millis(10));
    }
    let second = run(&[&args[..], &["--out", s(&out), "--force"]].concat());
    refused(&second, "being written now");
    assert!(String::from_utf8_lossy(&second.stderr).contains(".o.arrow.partial"), "{}", text(&second));
    // So is --resume, which would otherwise go on from the same rows.
    refused(&run(&[&args[..], &["--out", s(&out), "--resume"]].concat()), "being written now");
    let first = wait_at_most(first, Duration::from_secs(600));
    ok(&first);
    let f = ResultsFile::read(&out).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(f.row_ids(), (0..400).collect::<Vec<u64>>(), "the first run's file is not whole");
    assert_eq!(files(&d), ["o.arrow"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_sweep_puts_in_place_only_the_checkpoint_it_wrote() {
    let d = tmpdir("identity");
    let out = d.join("o.arrow");
    let args =
        ["sweep", "mc_robust_box50", "--arms", "200", "--t-end", "0.2", "--check-dt", "0", "-q", "--batch-size", "4", "--threads", "1"];
    let first = rled().args(args).args(["--out", s(&out)]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let checkpoint = d.join(".o.arrow.partial");
    let t0 = Instant::now();
    while !checkpoint.exists() {
        assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint appeared");
        std::thread::sleep(Duration::from_millis(10));
    }
    // Another file takes the checkpoint's name while the sweep runs.
    let foreign = d.join("foreign");
    std::fs::write(&foreign, "not this sweep's").unwrap();
    std::fs::rename(&foreign, &checkpoint).unwrap();
    let o = wait_at_most(first, Duration::from_secs(600));
    refused(&o, "no longer the file this run wrote");
    assert!(!String::from_utf8_lossy(&o.stderr).contains("--resume finishes"), "{}", text(&o));
    assert!(!out.exists(), "the sweep put a file it did not write in place");
    assert_eq!(std::fs::read_to_string(&checkpoint).unwrap(), "not this sweep's");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn two_merges_into_one_name_never_both_win() {
    let d = tmpdir("merge-race");
    let (a, b) = (d.join("a.arrow"), d.join("b.arrow"));
    ok(&sweep(&["--arms", "8", "--shard", "0/2", "--out", s(&a)]));
    ok(&sweep(&["--arms", "8", "--shard", "1/2", "--out", s(&b)]));
    let m = d.join("mm.arrow");
    for round in 0..3 {
        let _ = std::fs::remove_file(&m);
        let children: Vec<_> = (0..6)
            .map(|_| rled().args(["merge", s(&m), s(&a), s(&b)]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap())
            .collect();
        let outputs: Vec<Output> = children.into_iter().map(|c| c.wait_with_output().unwrap()).collect();
        let won = outputs.iter().filter(|o| o.status.success()).count();
        assert_eq!(won, 1, "round {round}: {won} merges reported writing mm.arrow");
        for o in outputs.iter().filter(|o| !o.status.success()) {
            refused(o, "already exists");
        }
        assert_eq!(ResultsFile::read(&m).unwrap().row_ids(), (0..8).collect::<Vec<u64>>());
        assert_eq!(files(&d), ["a.arrow", "b.arrow", "mm.arrow"], "round {round}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

// ------------------------------------------------------------- §3 input

#[test]
fn endless_scenario_files_end_at_once() {
    let d = tmpdir("endless");
    for dev in ["/dev/zero", "/dev/urandom"] {
        if !Path::new(dev).exists() {
            continue;
        }
        let t0 = Instant::now();
        let child = rled()
            .args(["sweep", dev, "--arms", "1", "--out", s(&d.join("x.arrow"))])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Killed after 10 s: an unbounded read grows by gigabytes a second.
        let o = wait_at_most(child, Duration::from_secs(10));
        refused(&o, "at most 1048576");
        assert!(String::from_utf8_lossy(&o.stderr).contains(dev), "{}", text(&o));
        assert!(t0.elapsed() < Duration::from_secs(10), "{dev} took {:?}", t0.elapsed());
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Inputs too must be regular files: a device or a FIFO given to a reader
/// (report, merge, simulate --from, verify, sweep --resume's checkpoint is
/// the same reader) is refused at once, never read without end or waited on.
#[test]
fn inputs_that_are_not_files_are_refused_at_once() {
    let d = tmpdir("inputs");
    let fifo = d.join("in.arrow");
    mkfifo(&fifo);
    let out = d.join("merged.arrow");
    for input in ["/dev/zero", fifo.to_str().unwrap()] {
        if !Path::new(input).exists() {
            continue;
        }
        for args in [
            vec!["report", input, "--no-plots"],
            vec!["merge", s(&out), input],
            vec!["simulate", "--from", input, "--arm", "0", "--no-plots", "--out", s(&d.join("sim"))],
            vec!["verify", input],
        ] {
            let t0 = Instant::now();
            let child = rled().args(&args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
            let o = wait_at_most(child, Duration::from_secs(10));
            assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
            let err = String::from_utf8_lossy(&o.stderr).to_string() + &String::from_utf8_lossy(&o.stdout);
            assert!(err.contains(input) && err.contains("not a regular file"), "{args:?}: {err}");
            assert!(t0.elapsed() < Duration::from_secs(10), "{args:?} took {:?}", t0.elapsed());
        }
    }
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn huge_phases_are_refused_not_a_false_divergence() {
    let d = tmpdir("phases");
    let fixed =
        common::edited("paper_fig2", &[("joint1 = [{ amp = 0.1, freq = 1.0 }]", "joint1 = [{ amp = 0.1, freq = 1.0, phase = 1e18 }]")]);
    let f = d.join("fixed.toml");
    std::fs::write(&f, fixed).unwrap();
    let o = run(&["simulate", s(&f), "--t-end", "0.01", "--no-plots", "--out", s(&d.join("sim"))]);
    refused(&o, "disturbance.torque.joint1[0].phase");
    assert!(!String::from_utf8_lossy(&o.stderr).contains("DIVERGED"), "{}", text(&o));
    let sampled = common::edited("mc_robust_box50", &[("phase = [0.0, 6.283185307179586]", "phase = [-1e308, 1e308]")]);
    let f = d.join("sampled.toml");
    std::fs::write(&f, sampled).unwrap();
    refused(&run(&["sweep", s(&f), "--arms", "2", "--t-end", "0.01", "-q", "--out", s(&d.join("x.arrow"))]), "sampling.torque.phase");
    // Within the bound, and beyond 2π, a phase is used as given.
    let fine =
        common::edited("paper_fig2", &[("joint1 = [{ amp = 0.1, freq = 1.0 }]", "joint1 = [{ amp = 0.1, freq = 1.0, phase = 999.0 }]")]);
    std::fs::write(d.join("fine.toml"), fine).unwrap();
    ok(&run(&["simulate", s(&d.join("fine.toml")), "--t-end", "0.01", "--no-plots", "--out", s(&d.join("fine"))]));
    let _ = std::fs::remove_dir_all(&d);
}

// --------------------------------------------------------------- §4 rest

#[test]
fn slurm_values_with_control_characters_are_refused() {
    let d = tmpdir("slurm-inject");
    let base = ["slurm", "mc_robust_box50", "--arms", "8", "--tasks", "2", "--time", "10", "--out", s(&d)];
    for (flag, value) in
        [("--partition", "x\n#SBATCH --wrap=evil"), ("--design", "eps_l=0.1,1\n#SBATCH --wrap=evil"), ("--partition", "x\ry")]
    {
        let o = run(&[&base[..], &[flag, value]].concat());
        refused(&o, flag);
        assert!(String::from_utf8_lossy(&o.stderr).contains("control character"), "{}", text(&o));
    }
    assert!(!files(&d).iter().any(|f| f.ends_with(".sbatch")), "{:?}", files(&d));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_output_with_a_trailing_slash_is_refused() {
    let d = tmpdir("slash");
    let sub = format!("{}/sub/", s(&d));
    let o =
        run_env(&[&["sweep"][..], &SMALL, &["--arms", "8", "--shard", "slurm/4", "--out", &sub]].concat(), &[("SLURM_ARRAY_TASK_ID", "1")]);
    refused(&o, "slash");
    refused(&sweep(&["--arms", "8", "--out", &sub]), "slash");
    assert!(files(&d).is_empty(), "{:?}", files(&d));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_closed_or_full_stdout_is_an_exit_status_never_a_panic() {
    let d = tmpdir("stdout");
    let slurm = |dir: &str| {
        vec!["slurm", "mc_robust_box50", "--arms", "8", "--tasks", "2", "--time", "10", "--out"]
            .into_iter()
            .chain([dir])
            .map(String::from)
            .collect::<Vec<_>>()
    };
    if Path::new("/dev/full").exists() {
        let full = || std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        for args in [
            vec!["--help".to_string()],
            vec!["--version".to_string()],
            vec!["sweep".to_string(), "--help".to_string()],
            slurm(s(&d.join("a"))),
        ] {
            let o = rled().args(&args).stdout(full()).output().unwrap();
            assert_eq!(o.status.code(), Some(1), "{args:?}: {}", text(&o));
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(err.contains("standard output") && !err.contains("panicked"), "{args:?}: {err}");
        }
    }
    let mut child = rled().args(slurm(s(&d.join("b")))).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(141), "{}", text(&o));
    assert!(!String::from_utf8_lossy(&o.stderr).contains("panicked"), "{}", text(&o));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn write_failures_exit_1_and_name_what_is_kept() {
    let d = tmpdir("exit-codes");
    let input = d.join("in.arrow");
    ok(&sweep(&["--arms", "8", "--out", s(&input)]));
    for fault in ["write@3000", "fsync", "rename"] {
        let m = d.join("m.arrow");
        let o = run_env(&["merge", s(&m), s(&input)], &[("RLED_FAULT", fault)]);
        assert_eq!(o.status.code(), Some(1), "merge with {fault}: {}", text(&o));
        assert!(!m.exists());
    }
    // A search on a full disk: exit 1, and whatever it keeps it names.
    for limit in ["100", "20000", "100000"] {
        let out = d.join(format!("w{limit}.arrow"));
        let o = run_env(
            &["worst", "mc_robust_box50", "--budget", "64", "--t-end", "0.1", "-q", "--threads", "1", "--out", s(&out)],
            &[("RLED_FAULT", &format!("write@{limit}"))],
        );
        assert_eq!(o.status.code(), Some(1), "worst with write@{limit}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        for f in files(&d).iter().filter(|f| f.contains(&format!("w{limit}."))) {
            assert!(err.contains(f.as_str()), "{f} is left but not named: {}", text(&o));
            let rows: u64 = rled::internals::read_batches(&d.join(f)).unwrap().map(|b| b.num_rows() as u64).sum();
            assert!(rows > 0, "{f} holds no rows");
        }
    }
    // A single run on a full disk leaves no folder it created.
    let sim = d.join("new").join("sim");
    let o = run_env(&["simulate", "paper_fig2", "--t-end", "0.05", "--no-plots", "--out", s(&sim)], &[("RLED_FAULT", "write@100")]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(!d.join("new").exists(), "{:?}", files(&d));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_adapter_without_a_gpu_backend_is_refused() {
    let out = std::env::temp_dir().join(format!("rled-cpu-adapter-{}.arrow", std::process::id()));
    refused(&sweep(&["--arms", "2", "--backend", "cpu", "--adapter", "bogus", "--out", s(&out)]), "--adapter");
    refused(&sweep(&["--arms", "2", "--backend", "cpu", "--adapter-index", "0", "--out", s(&out)]), "--adapter-index");
    assert!(!out.exists());
}

/// `rled report --out DIR` writes there, and nothing beside the file; an
/// `--out` that is a file is refused, and left as it was.
#[test]
fn a_report_goes_where_out_says() {
    let d = tmpdir("report-out");
    let file = d.join("r.arrow");
    ok(&sweep(&["--arms", "8", "--out", s(&file)]));
    let dir = d.join("elsewhere").join("mine");
    ok(&run(&["report", s(&file), "--no-plots", "--out", s(&dir)]));
    assert!(std::fs::read_to_string(dir.join("report.md")).unwrap().starts_with("# Sweep report: mc_robust_box50"));
    assert!(dir.join("report.html").is_file());
    assert!(!d.join("r_report").exists(), "a report beside the file too: {:?}", files(&d));
    let taken = d.join("taken");
    std::fs::write(&taken, "mine").unwrap();
    refused(&run(&["report", s(&file), "--no-plots", "--out", s(&taken)]), "is not a folder");
    assert_eq!(std::fs::read_to_string(&taken).unwrap(), "mine");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_failed_report_leaves_the_earlier_one_as_it_was() {
    let d = tmpdir("report-fail");
    let file = d.join("r.arrow");
    ok(&sweep(&["--arms", "16", "--out", s(&file)]));
    ok(&run(&["report", s(&file)]));
    let dir = d.join("r_report");
    let before: Vec<(String, Vec<u8>)> = files(&dir).into_iter().map(|f| (f.clone(), std::fs::read(dir.join(&f)).unwrap())).collect();
    let largest_plot = before.iter().filter(|(f, _)| f.ends_with(".png")).map(|(_, b)| b.len()).max().expect("plots");
    // Other data, and a disk that fills up once the plots are drawn, in
    // the page that embeds them all.
    ok(&sweep(&["--arms", "16", "--seed", "99", "--out", s(&file), "--force"]));
    let o = run_env(&["report", s(&file)], &[("RLED_FAULT", &format!("write@{}", largest_plot * 6 / 5))]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("report.html"), "{}", text(&o));
    let after: Vec<(String, Vec<u8>)> = files(&dir).into_iter().map(|f| (f.clone(), std::fs::read(dir.join(&f)).unwrap())).collect();
    assert_eq!(after.iter().map(|f| &f.0).collect::<Vec<_>>(), before.iter().map(|f| &f.0).collect::<Vec<_>>());
    for ((name, a), (_, b)) in after.iter().zip(&before) {
        assert!(a == b, "{name} changed although the report failed");
    }
    // The same for the report of a worst-case search.
    let search = d.join("w.arrow");
    let worst = |seed: &str, env: &[(&str, &str)]| {
        let args = ["worst", "mc_robust_box50", "--budget", "64", "--t-end", "0.1", "-q", "--seed", seed, "--force", "--out", s(&search)];
        run_env(&args, env)
    };
    ok(&worst("1", &[]));
    let dir = d.join("w_report");
    let before: Vec<(String, Vec<u8>)> = files(&dir).into_iter().map(|f| (f.clone(), std::fs::read(dir.join(&f)).unwrap())).collect();
    let plot = before.iter().find(|(f, _)| f.ends_with(".png")).map(|(_, b)| b.len()).expect("a plot");
    let o = worst("2", &[("RLED_FAULT", &format!("write@{}", plot * 6 / 5))]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("report.html"), "{}", text(&o));
    let after: Vec<(String, Vec<u8>)> = files(&dir).into_iter().map(|f| (f.clone(), std::fs::read(dir.join(&f)).unwrap())).collect();
    assert!(after == before, "the search's report changed although it failed: {:?}", files(&dir));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn temporary_files_of_dead_processes_are_removed_by_the_next_run() {
    let d = tmpdir("stale");
    let file = d.join("r.arrow");
    ok(&sweep(&["--arms", "4", "--out", s(&file)]));
    let dir = d.join("r_report");
    std::fs::create_dir(&dir).unwrap();
    // A PID that was alive and is no more.
    let mut gone = Command::new("true").spawn().unwrap();
    let dead = gone.id();
    gone.wait().unwrap();
    let stale = [format!(".report.html.tmp-{dead}"), format!(".spearman.png.tmp-{dead}")];
    let live = format!(".report.md.tmp-{}", std::process::id());
    for f in stale.iter().chain([&live]) {
        std::fs::write(dir.join(f), "left by a killed report").unwrap();
    }
    std::fs::write(dir.join("notes.tmp-1"), "not rled's").unwrap();
    ok(&run(&["report", s(&file), "--no-plots"]));
    let left = files(&dir);
    for f in &stale {
        assert!(!left.contains(f), "{f} is still there: {left:?}");
    }
    assert!(left.contains(&live), "the temporary file of a live process was removed: {left:?}");
    assert!(left.contains(&"notes.tmp-1".to_string()), "{left:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_interrupt_counts_the_arms_in_the_checkpoint_itself() {
    let d = tmpdir("interrupt-count");
    let out = d.join("r.arrow");
    let child = rled()
        .args([
            "sweep",
            "mc_robust_box50",
            "--arms",
            "400",
            "--t-end",
            "0.2",
            "--check-dt",
            "0",
            "-q",
            "--batch-size",
            "4",
            "--threads",
            "1",
            "--out",
            s(&out),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let checkpoint = d.join(".r.arrow.partial");
    let t0 = Instant::now();
    while std::fs::metadata(&checkpoint).map_or(0, |m| m.len()) < 30_000 && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    // SAFETY: kill(2) of our own child.
    unsafe { kill(child.id() as i32, 15) };
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(143), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    let said = arms_said(&err).unwrap_or_else(|| panic!("no count in: {err}"));
    let rows: u64 = rled::internals::read_batches(&checkpoint).unwrap().map(|b| b.num_rows() as u64).sum();
    assert_eq!(said, rows, "the message says {said} arms, the checkpoint holds {rows}: {err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// The `N` of "N arms of … are saved in …".
fn arms_said(err: &str) -> Option<u64> {
    err.split("; ").find_map(|part| {
        let (n, rest) = part.split_once(" arms of ")?;
        rest.contains("are saved in").then_some(())?;
        n.trim().parse().ok()
    })
}

extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}

/// The help says what the program does: `--design` lists the names it
/// takes (from the table of design parameters), and `rled report` says
/// where its outputs go.
#[test]
fn the_help_names_what_the_flags_take_and_where_outputs_go() {
    let help = |args: &[&str]| String::from_utf8_lossy(&rled().args(args).output().unwrap().stdout).into_owned();
    let sweep = help(&["sweep", "--help"]);
    for p in rled::internals::DesignParam::ALL {
        assert!(sweep.contains(&format!(" {},", p.name())) || sweep.contains(&format!(" {}\n", p.name())), "{}: {sweep}", p.name());
    }
    assert!(sweep.contains(" box_scale ") && sweep.contains(" range.<parameter> "), "{sweep}");
    assert!(sweep.contains("--allow-unconverged"), "{sweep}");
    let report = help(&["report", "--help"]);
    assert!(report.contains("<stem>_report/") && report.contains("report.html"), "{report}");
}
