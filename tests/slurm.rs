//! A real one-node Slurm: munged, slurmctld and slurmd started by this test
//! on localhost (a private slurm.conf, key, ports and state folder), then
//! `rled slurm … --submit` runs a sharded sweep as a job array whose task 2
//! loses its backend half-way; the merge job names the missing task; the
//! task resubmitted alone resumes from its checkpoint; the merged file
//! equals one process's `rled sweep` of the same arms, bit for bit apart
//! from the run's timing metadata. The daemons are stopped by the PIDs the
//! test started.
//!
//! Needs root and Debian's slurm-wlm and munge. Without them the test is
//! reported as ignored, with the reason; with `RLED_REQUIRE_SLURM=1` (set by
//! `.ci/run`, which installs them) it fails instead.

mod common;

use common::{describe, s, tmpdir};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const DAEMONS: [&str; 3] = ["/usr/sbin/munged", "/usr/sbin/slurmctld", "/usr/sbin/slurmd"];

fn missing() -> Option<String> {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        return Some("not root: slurmd must run as root".into());
    }
    for tool in DAEMONS.iter().copied().chain(["/usr/bin/sbatch", "/usr/bin/squeue", "/usr/bin/sinfo"]) {
        if !Path::new(tool).exists() {
            return Some(format!("no {tool} (apt-get install slurm-wlm munge)"));
        }
    }
    None
}

/// The daemons of a one-node cluster, stopped when dropped.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    pids: Vec<i32>,
}

impl Cluster {
    fn start(dir: &Path) -> Result<Cluster, String> {
        let host = run(Command::new("hostname").arg("-s"))?.trim().to_string();
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        // Ports of this test only, so that it never talks to another cluster.
        let port = 20000 + (std::process::id() % 20000) as u16;
        for sub in ["state", "spool", "log"] {
            std::fs::create_dir_all(dir.join(sub)).map_err(|e| e.to_string())?;
        }
        let key = dir.join("munge.key");
        // A key of this cluster's own.
        let mut bytes = vec![0u8; 1024];
        {
            use std::io::Read;
            std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut bytes)).map_err(|e| e.to_string())?;
        }
        std::fs::write(&key, &bytes).map_err(|e| e.to_string())?;
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).map_err(|e| e.to_string())?;
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755)).map_err(|e| e.to_string())?;
        let d = dir.display();
        let conf = dir.join("slurm.conf");
        let text = format!(
            "ClusterName=rledtest
SlurmctldHost={host}(127.0.0.1)
SlurmUser=root
SlurmdUser=root
SlurmctldPort={port}
SlurmdPort={}
AuthType=auth/munge
AuthInfo=socket={d}/munge.socket
CredType=cred/munge
StateSaveLocation={d}/state
SlurmdSpoolDir={d}/spool
SlurmctldPidFile={d}/slurmctld.pid
SlurmdPidFile={d}/slurmd.pid
SlurmctldLogFile={d}/log/slurmctld.log
SlurmdLogFile={d}/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} State=UNKNOWN
PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP
MaxArraySize=8
",
            port + 1
        );
        std::fs::write(&conf, text).map_err(|e| e.to_string())?;
        let mut cluster = Cluster { dir: dir.to_path_buf(), conf, pids: Vec::new() };
        let munged = [
            "-f".to_string(),
            format!("--key-file={}", key.display()),
            format!("--socket={d}/munge.socket"),
            format!("--pid-file={d}/munged.pid"),
            format!("--log-file={d}/log/munged.log"),
            format!("--seed-file={d}/munged.seed"),
        ];
        cluster.daemon(DAEMONS[0], &munged, "munged.pid")?;
        cluster.daemon(DAEMONS[1], &[], "slurmctld.pid")?;
        cluster.daemon(DAEMONS[2], &[], "slurmd.pid")?;
        // The node up and idle.
        let t0 = Instant::now();
        loop {
            let state = cluster.command("sinfo").args(["-h", "-o", "%T"]).output().map(|o| String::from_utf8_lossy(&o.stdout).to_string());
            if state.as_deref().is_ok_and(|s| s.trim() == "idle") {
                return Ok(cluster);
            }
            if t0.elapsed() > Duration::from_secs(120) {
                return Err(format!("the node did not come up in 120 s (sinfo: {state:?}); logs in {}", cluster.dir.join("log").display()));
            }
            std::thread::sleep(Duration::from_millis(500));
        }
    }

    /// Starts a daemon (it forks) and records the PID it writes.
    fn daemon(&mut self, path: &str, args: &[String], pid_file: &str) -> Result<(), String> {
        let o = self.command(path).args(args).output().map_err(|e| format!("{path}: {e}"))?;
        if !o.status.success() {
            return Err(format!("{path} did not start: {}", describe(&o)));
        }
        let file = self.dir.join(pid_file);
        let t0 = Instant::now();
        loop {
            if let Some(pid) = std::fs::read_to_string(&file).ok().and_then(|t| t.trim().parse().ok()) {
                self.pids.push(pid);
                return Ok(());
            }
            if t0.elapsed() > Duration::from_secs(30) {
                return Err(format!("{path} wrote no {}", file.display()));
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf).env_remove("RLED_FAULT");
        c
    }

    /// Waits until no job of this cluster is queued or running.
    fn wait_idle(&self, limit: Duration) -> Result<(), String> {
        let t0 = Instant::now();
        loop {
            let queue = run(self.command("squeue").args(["-h", "-o", "%i %T"]))?;
            if queue.trim().is_empty() {
                return Ok(());
            }
            if t0.elapsed() > limit {
                return Err(format!("jobs still queued after {} s:\n{queue}", limit.as_secs()));
            }
            std::thread::sleep(Duration::from_millis(500));
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // slurmd, slurmctld, then munged: by the PIDs this test started.
        for &pid in self.pids.iter().rev() {
            // SAFETY: signalling a process this test started.
            unsafe { libc::kill(pid, libc::SIGTERM) };
        }
        let t0 = Instant::now();
        // SAFETY: signal 0 only asks whether the process exists.
        while self.pids.iter().any(|&p| unsafe { libc::kill(p, 0) } == 0) && t0.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

fn run(c: &mut Command) -> Result<String, String> {
    let o = c.output().map_err(|e| e.to_string())?;
    if !o.status.success() {
        return Err(format!("{c:?}: {}", describe(&o)));
    }
    Ok(String::from_utf8_lossy(&o.stdout).into_owned())
}

fn rled(cluster: &Cluster, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = cluster.command(env!("CARGO_BIN_EXE_rled"));
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run rled")
}

/// The rows of an Arrow file as one batch, and its schema's metadata
/// without what says how long or on how many threads a run took.
fn contents(path: &Path) -> Result<(arrow_array::RecordBatch, Vec<(String, String)>), String> {
    let (schema, batches, _) = rled::internals::read_arrow_file(path).map_err(|e| e.to_string())?;
    let rows = arrow_select::concat::concat_batches(&schema, &batches).map_err(|e| e.to_string())?;
    let mut metadata: Vec<(String, String)> = schema
        .metadata()
        .iter()
        .filter(|(k, _)| !["rled.threads", "rled.elapsed_s", "rled.check_dt"].contains(&k.as_str()))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    metadata.sort();
    Ok((rows, metadata))
}

fn a_sharded_sweep_on_slurm_equals_one_process_and_recovers_a_failed_task() -> Result<(), String> {
    let dir = tmpdir("slurm");
    let cluster = Cluster::start(&dir.join("cluster"))?;
    let out = dir.join("run");
    let sweep = ["--arms", "32", "--t-end", "0.2", "--check-dt", "2", "--batch-size", "4"];
    let mut args = vec!["slurm", "mc_robust_box50", "--tasks", "4", "--out", s(&out), "--submit"];
    args.extend(sweep);
    // Task 2 loses its backend at its second batch: its first 4 arms are kept.
    let submitted = rled(&cluster, &args, &[("RLED_FAULT", "task@2")]);
    if !submitted.status.success() {
        return Err(format!("rled slurm --submit: {}", describe(&submitted)));
    }
    cluster.wait_idle(Duration::from_secs(240))?;
    let merged = out.join("mc_robust_box50.arrow");
    if merged.exists() {
        return Err("the merge ran with a task missing".into());
    }
    let logs = out.join("logs");
    let log_text = |needle: &str| -> Option<String> {
        std::fs::read_dir(&logs).ok()?.flatten().map(|e| std::fs::read_to_string(e.path()).unwrap_or_default()).find(|t| t.contains(needle))
    };
    let merge_log = log_text("did not finish").ok_or("the merge job did not name the missing task")?;
    if !merge_log.contains("array tasks 2 of 4 did not finish") || !merge_log.contains("--array=2") {
        return Err(format!("the merge job's message: {merge_log}"));
    }
    // The failed task alone, then the merge again, as the message says.
    let array = out.join("mc_robust_box50.sbatch");
    let jid = run(cluster.command("sbatch").args(["--parsable", "--array=2"]).arg(&array))?;
    let dependency = format!("--dependency=afterany:{}", jid.trim().split(';').next().unwrap_or_default());
    run(cluster.command("sbatch").arg(dependency).arg(out.join("mc_robust_box50-merge.sbatch")))?;
    cluster.wait_idle(Duration::from_secs(240))?;
    if log_text("resuming: 4 of 8 arms are done already").is_none() {
        return Err("the resubmitted task did not resume from its checkpoint".into());
    }
    if !merged.exists() {
        return Err(format!("no merged file after the recovery; logs in {}", logs.display()));
    }
    if !out.join("mc_robust_box50_report").join("report.md").exists() {
        return Err("the merge job wrote no report".into());
    }
    // The merge job runs again after a success, and makes the file anew.
    let before = std::fs::metadata(&merged).and_then(|m| m.modified()).map_err(|e| e.to_string())?;
    run(cluster.command("sbatch").arg(out.join("mc_robust_box50-merge.sbatch")))?;
    cluster.wait_idle(Duration::from_secs(240))?;
    let after = std::fs::metadata(&merged).and_then(|m| m.modified()).map_err(|e| e.to_string())?;
    if after <= before {
        return Err(format!("the merge job did not run again after a success; logs in {}", logs.display()));
    }
    // One process, the same arms.
    let single = dir.join("single.arrow");
    let mut args = vec!["sweep", "mc_robust_box50", "-q", "--out", s(&single)];
    args.extend(sweep);
    let o = rled(&cluster, &args, &[]);
    if !o.status.success() {
        return Err(format!("the single-process sweep: {}", describe(&o)));
    }
    let (a, b) = (contents(&merged)?, contents(&single)?);
    if a.0.columns() != b.0.columns() || a.0.schema().fields() != b.0.schema().fields() {
        return Err("the merged rows differ from one process's".into());
    }
    if a.1 != b.1 {
        return Err(format!("the merged metadata differs:\n{:?}\n{:?}", a.1, b.1));
    }
    // The cluster's MaxArraySize (8 here, from scontrol) bounds --tasks.
    let o = rled(&cluster, &["slurm", "mc_robust_box50", "--tasks", "9", "--arms", "32", "--out", s(&dir.join("nine"))], &[]);
    if o.status.code() != Some(2) || !String::from_utf8_lossy(&o.stderr).contains("MaxArraySize is 8") {
        return Err(format!("--tasks 9 on a cluster of MaxArraySize 8: {}", describe(&o)));
    }
    // --force starts over: the earlier job's shards and merged file go, so
    // that the new tasks neither resume nor are refused by them.
    let mut args = vec!["slurm", "mc_robust_box50", "--tasks", "4", "--out", s(&out), "--force"];
    args.extend(["--arms", "16", "--t-end", "0.2"]);
    let o = rled(&cluster, &args, &[]);
    if !o.status.success() || !String::from_utf8_lossy(&o.stdout).contains("removed") {
        return Err(format!("rled slurm --force over an earlier job: {}", describe(&o)));
    }
    let left: Vec<String> = std::fs::read_dir(out.join("parts"))
        .map_err(|e| e.to_string())?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|f| f.contains(".shard-"))
        .collect();
    if !left.is_empty() || merged.exists() {
        return Err(format!("--force left the earlier job's files: {left:?}, merged file {}", merged.exists()));
    }
    drop(cluster);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

fn main() -> std::process::ExitCode {
    common::run_requiring(
        missing(),
        "RLED_REQUIRE_SLURM",
        vec![(
            "a_sharded_sweep_on_slurm_equals_one_process_and_recovers_a_failed_task",
            a_sharded_sweep_on_slurm_equals_one_process_and_recovers_a_failed_task,
        )],
    )
}
