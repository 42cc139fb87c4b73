//! `rled slurm`: a sweep as a Slurm job array, one shard per task, and the
//! job that merges the shards and reports on them (docs/cluster.md). The
//! shard of each task and the words of the scripts are the library's
//! (`crate::montecarlo::slurm`).

use super::args::SlurmArgs;
use super::output::{line, print};
use super::{usage, UsageError};
use crate::montecarlo::slurm::{is_slurm_time, sh, slurm_time};
use crate::montecarlo::sweep::CpuRunner;
use crate::scenario::chain::{ChainSampling, ChainScenario};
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

/// The pilot's length: at most this many steps of one lane group.
const PILOT_STEPS: u64 = 4000;

/// Measures this machine on a short piece of the sweep (one thread, one
/// lane group of arms, at most [`PILOT_STEPS`] steps): arm-steps per second
/// per thread, and how it was measured.
fn pilot(scenario: &Scenario, sampling: &Sampling, seed: u64) -> Result<(f64, String)> {
    use crate::montecarlo::sampling::Sampler;
    use crate::montecarlo::sweep::BatchRunner;
    let steps = scenario.integration().steps.min(PILOT_STEPS);
    let short = scenario.clone().with_overrides(None, Some(scenario.dt() * steps as f64)).map_err(|e| UsageError(e.to_string()))?;
    let width = crate::sim::group_width(crate::sim::Precision::F64, crate::numeric::SimdPath::current());
    let sampler = Sampler::new(scenario, sampling, seed, width as u64);
    let samples: Vec<_> = (0..width as u64).map(|i| sampler.sample(i)).collect();
    timed_on_one_thread(width, short.integration().steps, |progress| {
        CpuRunner::new(crate::sim::Precision::F64).run_batch(&short, 0, &samples, progress).unwrap_or_else(|e| match e {});
    })
}

/// [`pilot`] for an n-link sweep, each arm's bounds included.
fn chain_pilot(scenario: &ChainScenario, sampling: &ChainSampling, seed: u64) -> Result<(f64, String)> {
    use crate::montecarlo::chain::{run_chain_samples, ChainSampler};
    let steps = scenario.integration().steps.min(PILOT_STEPS);
    let short = scenario.clone().with_overrides(None, Some(scenario.dt() * steps as f64)).map_err(|e| UsageError(e.to_string()))?;
    let path = crate::numeric::SimdPath::current();
    let width = crate::sim::group_width(crate::sim::Precision::F64, path);
    let sampler = ChainSampler::new(&short, sampling, seed, width as u64);
    let samples: Vec<_> = (0..width as u64).map(|i| sampler.sample(i)).collect();
    timed_on_one_thread(width, short.integration().steps, |progress| {
        run_chain_samples(&short, samples, path, progress);
    })
}

/// Times `run` of `width` arms × `steps` steps on a pool of one thread:
/// the arm-steps per second, and how they were measured.
fn timed_on_one_thread(width: usize, steps: u64, run: impl FnOnce(&std::sync::atomic::AtomicU64) + Send) -> Result<(f64, String)> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().context("starting the pilot's thread")?;
    let progress = std::sync::atomic::AtomicU64::new(0);
    let t0 = Instant::now();
    pool.install(|| run(&progress));
    let elapsed = t0.elapsed().as_secs_f64().max(1e-6);
    let rate = (width as u64 * steps) as f64 / elapsed;
    Ok((rate, format!("a pilot of {width} arms × {steps} steps on one CPU thread of this machine ran at {rate:.3e} arm-steps/s")))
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
    /// An n-link arm's URDF and motor table, copied beside the scenario
    /// (None: the paper's arm, or a built-in n-link arm).
    arm_files: Option<(PathBuf, PathBuf)>,
    array_script: PathBuf,
    merge_script: PathBuf,
    rled: String,
}

/// The longest name a job's files may derive from, in bytes: a shard's
/// checkpoint, `.NAME.shard-KKKK-of-NNNN.arrow.partial.copy`, must stay
/// within the 255 bytes of a file name.
const MAX_JOB_NAME_BYTES: usize = 200;

/// Names the job's files in the output folder (`inputs`: the scenario
/// file run and, for a URDF arm, its URDF and motor table, which the job's
/// copies must not replace), then creates it with `parts/` and `logs/`:
/// refuses earlier scripts without `--force`, an input in their place, and
/// paths that would break a script, before anything is created.
fn job_files(a: &SlurmArgs, name: &str, inputs: &[&Path]) -> Result<JobFiles> {
    if name.len() > MAX_JOB_NAME_BYTES {
        return usage(format!(
            "the scenario's name is {} bytes long: the job's file names derive from it and would pass the 255 bytes a file name may have; give it a name of at most {MAX_JOB_NAME_BYTES} bytes",
            name.len()
        ));
    }
    let dir = a.out.clone().unwrap_or_else(|| PathBuf::from("results").join(format!("{name}-slurm")));
    if dir.to_str().is_none() {
        return usage(format!("--out {}: the folder's name is not UTF-8, and the job's scripts name it as text", dir.display()));
    }
    // The tasks run on other nodes, in other folders: every path absolute.
    let dir = std::path::absolute(&dir).with_context(|| format!("resolving {}", dir.display()))?;
    check_script_value("the output folder", &dir.display().to_string())?;
    let scenario_file = dir.join(format!("{name}.toml"));
    let array_script = dir.join(format!("{name}.sbatch"));
    let merge_script = dir.join(format!("{name}-merge.sbatch"));
    let arm_files = (inputs.len() > 1).then(|| (dir.join(format!("{name}.urdf")), dir.join(format!("{name}.motors.toml"))));
    let written: Vec<&PathBuf> =
        [&scenario_file, &array_script, &merge_script].into_iter().chain(arm_files.iter().flat_map(|(u, m)| [u, m])).collect();
    for p in &written {
        if let Some(input) = inputs.iter().find(|i| super::sweep::same_file(p, i)) {
            return usage(format!("{} is an input of this job ({}): choose another --out", p.display(), input.display()));
        }
        check_new_output(p, a.force).map_err(|e| UsageError(e.to_string()))?;
    }
    let rled = std::env::current_exe().and_then(|p| p.canonicalize()).context("finding this rled's path")?;
    let rled = rled.display().to_string();
    check_script_value("this rled's path", &rled)?;
    for sub in ["parts", "logs"] {
        std::fs::create_dir_all(dir.join(sub)).map_err(|e| super::folder_error(format!("cannot create {}", dir.display()), e))?;
    }
    Ok(JobFiles { dir, scenario_file, arm_files, array_script, merge_script, rled })
}

/// The scenario's name as a Slurm job name: letters, digits, `-`, `_` and
/// `.` kept, anything else `_` (an `#SBATCH` line takes no quoting).
fn job_name(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || "-_.".contains(c) { c } else { '_' }).collect()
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
    if a.rows.allow_unconverged {
        sweep_flags.push("--allow-unconverged".into());
    }
    if let Some(b) = a.rows.batch_size {
        sweep_flags.extend(["--batch-size".into(), b.to_string()]);
    }
    sweep_flags.iter().map(|f| sh(f)).collect::<Vec<_>>().join(" ")
}

/// The time limit per task of `steps` steps per arm and how it was
/// chosen: given, or 2 × the estimate from the `pilot`'s rate + 5 minutes.
fn time_limit(a: &SlurmArgs, steps: u64, per_task: u64, pilot: impl FnOnce() -> Result<(f64, String)>) -> Result<(String, String)> {
    Ok(match &a.time {
        Some(t) => (t.clone(), "given with --time".to_string()),
        None => {
            let (rate, how) = pilot()?;
            let arm_steps = per_task as f64 * steps as f64 + a.rows.check_dt as f64 * 3.0 * steps as f64;
            let estimate = arm_steps / (rate * a.cpus_per_task as f64);
            let limit = 2.0 * estimate + 300.0;
            let gpu = if backend_name(a) == "cpu" { "" } else { " (on a GPU a task runs faster: the limit is generous)" };
            (
                slurm_time(limit),
                format!(
                    "estimated: {how}; at {} CPUs per task that is {:.3e} arm-steps/s, so a task's {per_task} rows × {steps} steps (and {} step-size rechecks, each at dt and at dt/2) take about {estimate:.1} s; the limit is twice that plus 5 minutes{gpu}",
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
#SBATCH --job-name=rled-{job}
#SBATCH --array=0-{last}
#SBATCH --cpus-per-task={cpus}
#SBATCH --time={time}
#SBATCH --output={logs}/%x-%A_%a.out
{common}{gpus}set -euo pipefail
exec {rled} sweep {scenario_file} --shard slurm/{tasks} --resume --threads \"${{SLURM_CPUS_PER_TASK:-{cpus}}}\" -q --out {parts} {flags}
",
        designs = if plan.designs > 1 { format!(" × {} designs", plan.designs) } else { String::new() },
        job = job_name(name),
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
    // The name quoted, the glob not: bash joins the words.
    let part_glob = format!("{}/{}.shard-*-of-{count}.arrow", sh(&files.dir.join("parts").display().to_string()), sh(name));
    format!(
        "#!/bin/bash
# Merges the {tasks} shards of {array_script} into {merged} and reports on it; runs after the array, however its tasks ended.
#SBATCH --job-name=rled-{job}-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=1:00:00
#SBATCH --output={logs}/%x-%j.out
{common}set -euo pipefail
missing=()
for k in $(seq 0 {last}); do
  [ -f \"$(printf '%s/%s.shard-%04d-of-{count}.arrow' {parts_dir} {quoted_name} \"$k\")\" ] || missing+=(\"$k\")
done
if [ ${{#missing[@]}} -gt 0 ]; then
  list=$(IFS=,; echo \"${{missing[*]}}\")
  echo \"rled: array tasks $list of {tasks} did not finish (see {logs}). Resubmit them, then this job:\" >&2
  echo \"  jid=\\$(sbatch --parsable --array=$list {array_script}) && sbatch --dependency=afterany:\\$jid {merge_script}\" >&2
  exit 1
fi
# --force: the merged file is made from the shards alone, so that this job
# runs again (after resubmitted tasks, or once more) and makes it anew.
{rled} merge --force {merged} {part_glob}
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
        job = job_name(name),
        quoted_name = sh(name),
    )
}

/// Says what was written and, without `--submit`, how to submit it; with
/// it, submits the array and the merge after it.
fn report_and_submit(a: &SlurmArgs, files: &JobFiles, per_task: u64, time: &str, merged: &Path) -> Result<ExitCode> {
    let mut out = String::new();
    if let Some((urdf, motors)) = &files.arm_files {
        out += &format!("wrote {}\nwrote {}\n", urdf.display(), motors.display());
    }
    out += &format!(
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

/// The sweep a job runs, of either arm kind.
struct JobSweep {
    name: String,
    arms: u64,
    seed: u64,
    designs: usize,
    steps: u64,
}

pub(super) fn run(a: SlurmArgs) -> Result<ExitCode> {
    check_script_values(&a)?;
    check_flags(&a)?;
    if let Some(s) = super::chain::chain_scenario(&a.scenario, &a.horizon)? {
        return run_chain(&a, &s);
    }
    let scenario = a.rows.with_design(a.horizon.load_sweep(&a.scenario)?)?;
    let sampling = scenario.sampling().cloned().expect("load_sweep checks it");
    let sweep = JobSweep {
        name: scenario.name().to_string(),
        arms: a.arms.unwrap_or(sampling.default_arms()),
        seed: a.seed.unwrap_or(sampling.seed),
        designs: scenario.designs().len(),
        steps: scenario.integration().steps,
    };
    let seed = sweep.seed;
    let write_inputs = |files: &JobFiles| -> Result<()> {
        write_atomic(&files.scenario_file, scenario.source_text().as_bytes(), a.force)?;
        Ok(())
    };
    write_job(&a, &sweep, &[Path::new(&a.scenario)], write_inputs, || pilot(&scenario, &sampling, seed))
}

/// `rled slurm` of an n-link scenario: a URDF arm's files are copied into
/// the job's folder beside the scenario, which names them there, so that
/// the tasks read what was checked here wherever they run.
fn run_chain(a: &SlurmArgs, s: &ChainScenario) -> Result<ExitCode> {
    super::chain::refuse_gpu_and_f32(s, &a.run)?;
    let sampling = super::chain::sweep_sampling(s, &a.rows)?;
    if a.gpus_per_task.is_some() {
        return usage("--gpus-per-task: an n-link arm's sweep runs on the CPU only so far");
    }
    let sweep = JobSweep {
        name: s.name().to_string(),
        arms: a.arms.unwrap_or(sampling.default_arms()),
        seed: a.seed.unwrap_or(sampling.seed),
        designs: 1,
        steps: s.integration().steps,
    };
    let write_inputs = |files: &JobFiles| -> Result<()> {
        let text = match (&files.arm_files, s.arm_files()) {
            (Some((urdf, motors)), Some(texts)) => {
                write_atomic(urdf, texts.urdf.as_bytes(), a.force)?;
                write_atomic(motors, texts.motors.as_bytes(), a.force)?;
                let name = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                // Paths as quoted strings, a control character escaped: a
                // newline in a folder's name must not end the comment.
                let header = format!(
                    "# {} for the Slurm job beside it: its [arm] names the copies of {} here.\n",
                    s.name(),
                    texts.paths.as_ref().map_or_else(
                        || format!("{:?}", s.arm_source()),
                        |(u, m)| format!("{:?} and {:?}", u.display().to_string(), m.display().to_string())
                    )
                );
                s.text_with_arm_files_beside(&name(urdf), &name(motors), &header).map_err(|e| anyhow::anyhow!("{}: {e}", s.name()))?
            }
            _ => s.source_text().to_string(),
        };
        write_atomic(&files.scenario_file, text.as_bytes(), a.force)?;
        Ok(())
    };
    let mut inputs = vec![Path::new(&a.scenario)];
    if let Some((urdf, motors)) = s.arm_files().and_then(|f| f.paths.as_ref()) {
        inputs.extend([urdf.as_path(), motors.as_path()]);
    }
    write_job(a, &sweep, &inputs, write_inputs, || chain_pilot(s, sampling, sweep.seed))
}

/// Plans the job array of `sweep` and writes its files: the copies of its
/// `inputs` (by `write_inputs`: the scenario file run, and a URDF arm's
/// URDF and motor table where `inputs` has them), the array's script and
/// the merge's; then reports or submits them. `pilot` measures this
/// machine where no `--time` is given.
fn write_job(
    a: &SlurmArgs,
    sweep: &JobSweep,
    inputs: &[&Path],
    write_inputs: impl FnOnce(&JobFiles) -> Result<()>,
    pilot: impl FnOnce() -> Result<(f64, String)>,
) -> Result<ExitCode> {
    let JobSweep { name, arms, seed, designs, steps } = sweep;
    if *arms == 0 || *arms > crate::scenario::MAX_ARMS {
        return usage(format!("--arms must be between 1 and 2^40, got {arms}"));
    }
    let rows = arms * *designs as u64;
    if a.tasks > rows {
        return usage(format!("--tasks {} is more than the sweep's {rows} rows: each task needs at least one arm", a.tasks));
    }
    check_script_value("the scenario's name", name)?;
    let array_note = check_array_size(a.tasks, max_array_size())?;
    let files = job_files(a, name, inputs)?;
    let flags = sweep_flags(a, *arms, *seed);
    let per_task = rows.div_ceil(a.tasks);
    let (time, time_note) = time_limit(a, *steps, per_task, pilot)?;
    let merged = files.dir.join(format!("{name}.arrow"));
    let plan = Plan { name: name.clone(), arms: *arms, rows, designs: *designs, per_task, time, time_note, flags };
    let array = array_text(a, &files, &plan);
    let merge = merge_text(a, &files, &plan.name, &merged);
    if a.force {
        let removed = remove_earlier_job(&files, name, &merged)?;
        if removed > 0 {
            line(&format!(
                "removed {removed} files of the earlier job {name} (its shards, checkpoints and merged file: --force starts over)"
            ))?;
        }
    }
    if let Some(note) = array_note {
        super::output::error(&note);
    }
    write_inputs(&files)?;
    write_atomic(&files.array_script, array.as_bytes(), a.force)?;
    write_atomic(&files.merge_script, merge.as_bytes(), a.force)?;
    report_and_submit(a, &files, plan.per_task, &plan.time, &merged)
}

/// Slurm's own default MaxArraySize (slurm.conf(5)): the largest array
/// index is one less.
const DEFAULT_MAX_ARRAY_SIZE: u64 = 1001;

/// How long `scontrol show config` may take before the cluster is taken
/// not to answer.
const SCONTROL_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// This cluster's MaxArraySize, as `scontrol show config` says it; None
/// where scontrol is missing, fails or does not answer within
/// [`SCONTROL_TIMEOUT`].
fn max_array_size() -> Option<u64> {
    use std::process::{Command, Stdio};
    let mut child =
        Command::new("scontrol").args(["show", "config"]).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::null()).spawn().ok()?;
    // Read beside the wait, so that no output is ever held in a full pipe.
    let mut stdout = child.stdout.take()?;
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut text).ok().map(|_| text)
    });
    let start = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(status)) if status.success() => break,
            Ok(None) if start.elapsed() < SCONTROL_TIMEOUT => std::thread::sleep(std::time::Duration::from_millis(20)),
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                return None;
            }
        }
    }
    parse_max_array_size(&reader.join().ok()??)
}

/// `MaxArraySize = N` from `scontrol show config`'s text.
fn parse_max_array_size(text: &str) -> Option<u64> {
    text.lines().find_map(|l| {
        let (key, value) = l.split_once('=')?;
        if key.trim() == "MaxArraySize" {
            value.trim().parse().ok()
        } else {
            None
        }
    })
}

/// Holds `--tasks` to the cluster's MaxArraySize (indices 0 … N − 1 must
/// be below it), where scontrol says it; where it does not, a note when
/// the array is beyond Slurm's default, which sbatch would then refuse.
fn check_array_size(tasks: u64, max: Option<u64>) -> Result<Option<String>> {
    match max {
        Some(max) if tasks > max => usage(format!(
            "--tasks {tasks}: this cluster's MaxArraySize is {max} (scontrol show config), so an array holds at most {max} tasks; give --tasks {max} or fewer (each task then takes more arms)"
        )),
        None if tasks > DEFAULT_MAX_ARRAY_SIZE => Ok(Some(format!(
            "rled slurm: --tasks {tasks} is beyond Slurm's default MaxArraySize of {DEFAULT_MAX_ARRAY_SIZE}, and scontrol did not say this cluster's; sbatch refuses the array where the cluster keeps the default"
        ))),
        _ => Ok(None),
    }
}

/// Whether `file` is a shard of job `name`, or a checkpoint, copy or
/// incomplete file beside one: `NAME.shard-KKKK-of-NNNN.arrow…`, or
/// hidden, `.NAME.shard-…`.
fn is_shard_file(file: &str, name: &str) -> bool {
    let rest = file.strip_prefix('.').unwrap_or(file);
    let Some(rest) = rest.strip_prefix(name).and_then(|r| r.strip_prefix(".shard-")) else {
        return false;
    };
    let digits = |t: &str| !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit());
    match rest.split_once("-of-") {
        Some((k, tail)) => digits(k) && tail.split_once('.').is_some_and(|(n, _)| digits(n)),
        None => false,
    }
}

/// What an earlier job of this name left, removed for `--force` so that
/// the new job's tasks start over instead of resuming the old shards (or
/// being refused by them): its shards in `parts/` with their checkpoints
/// and incomplete files, and its merged file. Nothing is removed where a
/// running task holds one of them; returns how many files went.
fn remove_earlier_job(files: &JobFiles, name: &str, merged: &Path) -> Result<usize> {
    use crate::storage::io::{checkpoint_path, incomplete_path, is_locked, remove_leftover};
    let parts = files.dir.join("parts");
    let entries = std::fs::read_dir(&parts).map_err(|e| super::folder_error(format!("cannot read {}", parts.display()), e))?;
    let mut earlier: Vec<PathBuf> = Vec::new();
    for entry in entries.flatten() {
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if is_file && entry.file_name().to_str().is_some_and(|f| is_shard_file(f, name)) {
            earlier.push(entry.path());
        }
    }
    // A long name's checkpoints are hashed (storage::io): found from their shard.
    let derived: Vec<PathBuf> =
        earlier.iter().flat_map(|p| [checkpoint_path(p), incomplete_path(p)]).filter(|p| p.is_file() && !earlier.contains(p)).collect();
    earlier.extend(derived);
    if merged.is_file() {
        earlier.push(merged.to_path_buf());
    }
    if let Some(live) = earlier.iter().find(|p| is_locked(p)) {
        return usage(format!(
            "{} is being written now by a running task of the earlier job: --force never takes a live run's files; cancel that job (scancel) or let it finish, then run this again",
            live.display()
        ));
    }
    for p in &earlier {
        remove_leftover(p).map_err(|e| UsageError(e.to_string()))?;
    }
    Ok(earlier.len())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_array_size_is_read_from_scontrol_and_held_to() {
        let text = "Configuration data as of 2026-12-25T10:00:00\nMaxArraySize            = 8\nMaxJobCount             = 10000\n";
        assert_eq!(parse_max_array_size(text), Some(8));
        assert_eq!(parse_max_array_size("MaxJobCount = 10000\n"), None);
        assert_eq!(check_array_size(8, Some(8)).unwrap(), None);
        let refused = check_array_size(9, Some(8)).unwrap_err().to_string();
        assert!(refused.contains("--tasks 9") && refused.contains("MaxArraySize is 8"), "{refused}");
        // Unknown: a note beyond Slurm's default, nothing within it.
        assert_eq!(check_array_size(DEFAULT_MAX_ARRAY_SIZE, None).unwrap(), None);
        assert!(check_array_size(DEFAULT_MAX_ARRAY_SIZE + 1, None).unwrap().is_some_and(|n| n.contains("default MaxArraySize")));
    }

    #[test]
    fn a_jobs_shard_files_are_told_from_others() {
        for f in [
            "big.shard-0007-of-0032.arrow",
            ".big.shard-0007-of-0032.arrow.partial",
            ".big.shard-0007-of-0032.arrow.partial.copy",
            "big.shard-0007-of-0032.incomplete.arrow",
        ] {
            assert!(is_shard_file(f, "big"), "{f}");
        }
        for f in ["big.arrow", "bigger.shard-0007-of-0032.arrow", "big.shard-x-of-0032.arrow", "big.shard-0007.arrow", "other.toml"] {
            assert!(!is_shard_file(f, "big"), "{f}");
        }
    }
}
