//! `rled slurm`: a sweep as a Slurm job array, one shard per task, and the
//! job that merges the shards and reports on them (docs/cluster.md). The
//! shard of each task and the words of the scripts are the library's
//! (`crate::montecarlo::slurm`).

use super::args::SlurmArgs;
use super::output::{line, print};
use super::{usage, UsageError};
use crate::montecarlo::slurm::{is_slurm_time, sh, slurm_time};
use crate::montecarlo::sweep::CpuRunner;
use crate::scenario::{Sampling, Scenario};
use crate::storage::io::{check_new_output, write_atomic};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// A time limit as Slurm takes it ([`is_slurm_time`]).
fn check_time(t: &str) -> Result<()> {
    if !is_slurm_time(t) {
        return usage(format!("--time {t}: give the time limit as Slurm takes it (MINUTES, HH:MM:SS or D-HH:MM:SS)"));
    }
    Ok(())
}

/// Measures this machine on a short piece of the sweep (one thread, one
/// lane group of arms, at most 4000 steps): arm-steps per second per
/// thread, and how it was measured.
fn pilot(scenario: &Scenario, sampling: &Sampling, seed: u64) -> Result<(f64, String)> {
    use crate::montecarlo::sampling::Sampler;
    use crate::montecarlo::sweep::BatchRunner;
    let steps = scenario.integration().steps.min(4000);
    let short = scenario.clone().with_overrides(None, Some(scenario.dt() * steps as f64)).map_err(|e| UsageError(e.to_string()))?;
    let width = crate::sim::group_width(crate::sim::Precision::F64, crate::numeric::SimdPath::current());
    let sampler = Sampler::new(scenario, sampling, seed, width as u64);
    let samples: Vec<_> = (0..width as u64).map(|i| sampler.sample(i)).collect();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().context("starting the pilot's thread")?;
    let progress = std::sync::atomic::AtomicU64::new(0);
    let t0 = Instant::now();
    let runs = short.integration().steps;
    pool.install(|| CpuRunner::new(crate::sim::Precision::F64).run_batch(&short, 0, &samples, &progress)).unwrap_or_else(|e| match e {});
    let elapsed = t0.elapsed().as_secs_f64().max(1e-6);
    let rate = (width as u64 * runs) as f64 / elapsed;
    Ok((rate, format!("a pilot of {width} arms × {runs} steps on one CPU thread of this machine ran at {rate:.3e} arm-steps/s")))
}

/// Refuses a value that goes into a job script with a control character
/// in it: a newline would end the `#SBATCH` line or the command and start
/// another (`--partition $'x\n#SBATCH --wrap=…'`), which no quoting stops.
fn check_script_value(what: &str, value: &str) -> Result<()> {
    match value.chars().find(|c| c.is_control()) {
        Some(c) => usage(format!(
            "{what} {value:?} holds the control character {:?} (U+{:04X}): it would break the job script, whose lines Slurm reads; refused",
            c, c as u32
        )),
        None => Ok(()),
    }
}

/// Refuses a flag, the scenario or a word of the command line that would
/// break the job script ([`check_script_value`]).
fn check_script_values(a: &SlurmArgs) -> Result<()> {
    if let Some(p) = &a.partition {
        check_script_value("--partition", p)?;
    }
    if let Some(t) = &a.time {
        check_script_value("--time", t)?;
    }
    if let Some(adapter) = &a.run.gpu.adapter {
        check_script_value("--adapter", adapter)?;
    }
    for d in &a.rows.design {
        check_script_value("--design", d)?;
    }
    if let Some(out) = &a.out {
        check_script_value("--out", &out.display().to_string())?;
    }
    check_script_value("the scenario", &a.scenario)?;
    // Every word of the command line goes into the script's comment.
    for w in std::env::args_os() {
        check_script_value("an argument", &w.to_string_lossy())?;
    }
    Ok(())
}

/// The flags checked before the scenario is read: the adapter, the task
/// and CPU counts, the time limit.
fn check_flags(a: &SlurmArgs) -> Result<()> {
    a.run.check_adapter()?;
    if a.tasks == 0 {
        return usage("--tasks must be at least 1");
    }
    if a.cpus_per_task == 0 {
        return usage("--cpus-per-task must be at least 1");
    }
    if let Some(t) = &a.time {
        check_time(t)?;
    }
    Ok(())
}

/// Where the job's files go, every path absolute (the tasks run on other
/// nodes, in other folders), and the rled the scripts run.
struct JobFiles {
    dir: PathBuf,
    scenario_file: PathBuf,
    array_script: PathBuf,
    merge_script: PathBuf,
    rled: String,
}

/// Creates the output folder (with `parts/` and `logs/`) and names the
/// job's files in it; refuses earlier scripts without `--force`, and paths
/// that would break a script.
fn job_files(a: &SlurmArgs, name: &str) -> Result<JobFiles> {
    let dir = a.out.clone().unwrap_or_else(|| PathBuf::from("results").join(format!("{name}-slurm")));
    std::fs::create_dir_all(dir.join("parts")).map_err(|e| super::folder_error(format!("cannot create {}", dir.display()), e))?;
    std::fs::create_dir_all(dir.join("logs")).map_err(|e| super::folder_error(format!("cannot create {}", dir.display()), e))?;
    // The tasks run on other nodes, in other folders: every path absolute.
    let dir = dir.canonicalize().with_context(|| format!("resolving {}", dir.display()))?;
    let scenario_file = dir.join(format!("{name}.toml"));
    let array_script = dir.join(format!("{name}.sbatch"));
    let merge_script = dir.join(format!("{name}-merge.sbatch"));
    for p in [&scenario_file, &array_script, &merge_script] {
        check_new_output(p, a.force).map_err(|e| UsageError(e.to_string()))?;
    }
    let rled = std::env::current_exe().and_then(|p| p.canonicalize()).context("finding this rled's path")?;
    let rled = rled.display().to_string();
    check_script_value("this rled's path", &rled)?;
    check_script_value("the output folder", &dir.display().to_string())?;
    Ok(JobFiles { dir, scenario_file, array_script, merge_script, rled })
}

/// The `--backend` every task passes on, as its word.
fn backend_name(a: &SlurmArgs) -> &'static str {
    match a.run.backend {
        super::args::BackendArg::Cpu => "cpu",
        super::args::BackendArg::Gpu => "gpu",
        super::args::BackendArg::Auto => "auto",
    }
}

/// What every task passes to `rled sweep`: the sweep's settings, resolved,
/// quoted for the shell.
fn sweep_flags(a: &SlurmArgs, arms: u64, seed: u64) -> String {
    let mut sweep_flags: Vec<String> = vec!["--arms".into(), arms.to_string(), "--seed".into(), seed.to_string()];
    if let Some(dt) = a.horizon.dt {
        sweep_flags.extend(["--dt".into(), dt.to_string()]);
    }
    if let Some(t) = a.horizon.t_end {
        sweep_flags.extend(["--t-end".into(), t.to_string()]);
    }
    sweep_flags.extend(["--backend".into(), backend_name(a).into()]);
    if let Some(p) = a.run.precision {
        sweep_flags.extend(["--precision".into(), crate::sim::Precision::from(p).name().into()]);
    }
    if let Some(adapter) = &a.run.gpu.adapter {
        sweep_flags.extend(["--adapter".into(), adapter.clone()]);
    }
    if let Some(i) = a.run.gpu.adapter_index {
        sweep_flags.extend(["--adapter-index".into(), i.to_string()]);
    }
    sweep_flags.extend(["--steps-per-dispatch".into(), a.run.gpu.steps_per_dispatch.to_string()]);
    for d in &a.rows.design {
        sweep_flags.extend(["--design".into(), d.clone()]);
    }
    if a.rows.design_zip {
        sweep_flags.push("--design-zip".into());
    }
    sweep_flags.extend(["--check-dt".into(), a.rows.check_dt.to_string()]);
    if let Some(b) = a.rows.batch_size {
        sweep_flags.extend(["--batch-size".into(), b.to_string()]);
    }
    sweep_flags.iter().map(|f| sh(f)).collect::<Vec<_>>().join(" ")
}

/// The time limit per task and how it was chosen: given, or 2 × the
/// pilot's estimate + 5 minutes.
fn time_limit(a: &SlurmArgs, scenario: &Scenario, sampling: &Sampling, seed: u64, per_task: u64) -> Result<(String, String)> {
    let steps = scenario.integration().steps;
    Ok(match &a.time {
        Some(t) => (t.clone(), "given with --time".to_string()),
        None => {
            let (rate, how) = pilot(scenario, sampling, seed)?;
            let arm_steps = per_task as f64 * steps as f64 + a.rows.check_dt as f64 * 2.0 * steps as f64;
            let estimate = arm_steps / (rate * a.cpus_per_task as f64);
            let limit = 2.0 * estimate + 300.0;
            let gpu = if backend_name(a) == "cpu" { "" } else { " (on a GPU a task runs faster: the limit is generous)" };
            (
                slurm_time(limit),
                format!(
                    "estimated: {how}; at {} CPUs per task that is {:.3e} arm-steps/s, so a task's {per_task} rows × {steps} steps (and {} dt/2 rechecks) take about {estimate:.1} s; the limit is twice that plus 5 minutes{gpu}",
                    a.cpus_per_task,
                    rate * a.cpus_per_task as f64,
                    a.rows.check_dt
                ),
            )
        }
    })
}

/// The sweep the array runs: its size, how it is split, its time limit
/// and the flags of every task.
struct Plan {
    name: String,
    arms: u64,
    rows: u64,
    designs: usize,
    per_task: u64,
    time: String,
    time_note: String,
    flags: String,
}

/// The `#SBATCH` lines both scripts share: the partition, where given.
fn common_lines(a: &SlurmArgs) -> String {
    let mut common = String::new();
    if let Some(p) = &a.partition {
        common += &format!("#SBATCH --partition={}\n", sh(p));
    }
    common
}

/// The text of the array's script: one shard of the sweep per task.
fn array_text(a: &SlurmArgs, files: &JobFiles, plan: &Plan) -> String {
    let Plan { name, arms, rows, per_task, time, time_note, flags, .. } = plan;
    let parts = files.dir.join("parts").join(format!("{name}.arrow"));
    let logs = files.dir.join("logs");
    let common = common_lines(a);
    // args_os: a word that is not UTF-8 is shown, not a panic.
    let command_line: Vec<String> = std::env::args_os().map(|w| sh(&w.to_string_lossy())).collect();
    format!(
        "#!/bin/bash
# A sweep of {name} as a Slurm job array: {rows} rows ({arms} arms{designs}) in {tasks} shards of at most {per_task} rows, one per task.
# Written by: {command}
# Time limit per task {time}: {time_note}.
# Each task resumes from its checkpoint when it is run again, and does nothing when its shard is complete:
# resubmit a failed or preempted task alone with  sbatch --array=K {array_script}
#SBATCH --job-name=rled-{name}
#SBATCH --array=0-{last}
#SBATCH --cpus-per-task={cpus}
#SBATCH --time={time}
#SBATCH --output={logs}/%x-%A_%a.out
{common}{gpus}set -euo pipefail
exec {rled} sweep {scenario_file} --shard slurm/{tasks} --resume --threads \"${{SLURM_CPUS_PER_TASK:-{cpus}}}\" -q --out {parts} {flags}
",
        designs = if plan.designs > 1 { format!(" × {} designs", plan.designs) } else { String::new() },
        tasks = a.tasks,
        command = command_line.join(" "),
        array_script = sh(&files.array_script.display().to_string()),
        last = a.tasks - 1,
        cpus = a.cpus_per_task,
        logs = sh(&logs.display().to_string()),
        gpus = a.gpus_per_task.map_or(String::new(), |g| format!("#SBATCH --gpus-per-task={g}\n")),
        rled = sh(&files.rled),
        scenario_file = sh(&files.scenario_file.display().to_string()),
        parts = sh(&parts.display().to_string()),
    )
}

/// The text of the merge job's script: checks every shard is there, then
/// merges them into `merged` and reports on it.
fn merge_text(a: &SlurmArgs, files: &JobFiles, name: &str, merged: &Path) -> String {
    let count = format!("{:04}", a.tasks);
    let logs = files.dir.join("logs");
    let common = common_lines(a);
    let part_glob = format!("{}/{name}.shard-*-of-{count}.arrow", sh(&files.dir.join("parts").display().to_string()));
    format!(
        "#!/bin/bash
# Merges the {tasks} shards of {array_script} into {merged} and reports on it; runs after the array, however its tasks ended.
#SBATCH --job-name=rled-{name}-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=1:00:00
#SBATCH --output={logs}/%x-%j.out
{common}set -euo pipefail
missing=()
for k in $(seq 0 {last}); do
  [ -f \"$(printf '%s/{name}.shard-%04d-of-{count}.arrow' {parts_dir} \"$k\")\" ] || missing+=(\"$k\")
done
if [ ${{#missing[@]}} -gt 0 ]; then
  list=$(IFS=,; echo \"${{missing[*]}}\")
  echo \"rled: array tasks $list of {tasks} did not finish (see {logs}). Resubmit them, then this job:\" >&2
  echo \"  jid=\\$(sbatch --parsable --array=$list {array_script}) && sbatch --dependency=afterany:\\$jid {merge_script}\" >&2
  exit 1
fi
{rled} merge {merged} {part_glob}
exec {rled} report {merged}
",
        tasks = a.tasks,
        array_script = sh(&files.array_script.display().to_string()),
        merge_script = sh(&files.merge_script.display().to_string()),
        merged = sh(&merged.display().to_string()),
        logs = sh(&logs.display().to_string()),
        last = a.tasks - 1,
        parts_dir = sh(&files.dir.join("parts").display().to_string()),
        rled = sh(&files.rled),
    )
}

/// Says what was written and, without `--submit`, how to submit it; with
/// it, submits the array and the merge after it.
fn report_and_submit(a: &SlurmArgs, files: &JobFiles, per_task: u64, time: &str, merged: &Path) -> Result<ExitCode> {
    let mut out = format!(
        "wrote {}\nwrote {} ({} tasks of at most {per_task} rows, --time {time})\nwrote {}\n",
        files.scenario_file.display(),
        files.array_script.display(),
        a.tasks,
        files.merge_script.display()
    );
    if !a.submit {
        out += &format!(
            "submit with:\n  jid=$(sbatch --parsable {}) && sbatch --dependency=afterany:$jid {}\n",
            sh(&files.array_script.display().to_string()),
            sh(&files.merge_script.display().to_string())
        );
        print(&out)?;
        return Ok(ExitCode::SUCCESS);
    }
    print(&out)?;
    let array_id = sbatch(&[files.array_script.as_os_str()])?;
    let dependency = format!("--dependency=afterany:{array_id}");
    let merge_id = sbatch(&[std::ffi::OsStr::new(&dependency), files.merge_script.as_os_str()])?;
    line(&format!("submitted the array as job {array_id} and the merge as job {merge_id}; the merged file will be {}", merged.display()))?;
    Ok(ExitCode::SUCCESS)
}

pub(super) fn run(a: SlurmArgs) -> Result<ExitCode> {
    check_script_values(&a)?;
    check_flags(&a)?;
    let scenario = a.rows.with_design(a.horizon.load_sweep(&a.scenario)?)?;
    let sampling = scenario.sampling().cloned().expect("load_sweep checks it");
    let arms = a.arms.unwrap_or(sampling.default_arms());
    if arms == 0 || arms > crate::scenario::MAX_ARMS {
        return usage(format!("--arms must be between 1 and 2^40, got {arms}"));
    }
    let seed = a.seed.unwrap_or(sampling.seed);
    let rows = arms * scenario.designs().len() as u64;
    if a.tasks > rows {
        return usage(format!("--tasks {} is more than the sweep's {rows} rows: each task needs at least one arm", a.tasks));
    }
    let name = scenario.name().to_string();
    let files = job_files(&a, &name)?;
    let flags = sweep_flags(&a, arms, seed);
    let per_task = rows.div_ceil(a.tasks);
    let (time, time_note) = time_limit(&a, &scenario, &sampling, seed, per_task)?;
    let merged = files.dir.join(format!("{name}.arrow"));
    let plan = Plan { name, arms, rows, designs: scenario.designs().len(), per_task, time, time_note, flags };
    let array = array_text(&a, &files, &plan);
    let merge = merge_text(&a, &files, &plan.name, &merged);
    write_atomic(&files.scenario_file, scenario.source_text().as_bytes(), a.force)?;
    write_atomic(&files.array_script, array.as_bytes(), a.force)?;
    write_atomic(&files.merge_script, merge.as_bytes(), a.force)?;
    report_and_submit(&a, &files, plan.per_task, &plan.time, &merged)
}

/// `sbatch --parsable ARGS`: the job id.
fn sbatch(args: &[&std::ffi::OsStr]) -> Result<String> {
    let o = match std::process::Command::new("sbatch").arg("--parsable").args(args).output() {
        Ok(o) => o,
        Err(e) => {
            return usage(format!(
            "cannot run sbatch ({e}): is this a Slurm login node? The scripts are written; submit them by hand as printed without --submit"
        ))
        }
    };
    if !o.status.success() {
        return Err(anyhow::anyhow!("sbatch failed: {}", String::from_utf8_lossy(&o.stderr).trim()));
    }
    let text = String::from_utf8_lossy(&o.stdout);
    // --parsable prints "ID" or "ID;CLUSTER".
    Ok(text.trim().split(';').next().unwrap_or_default().to_string())
}
