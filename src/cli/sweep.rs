//! `rled sweep`: a Monte Carlo sweep into a results file that is never lost,
//! never half-written and never written over by accident (docs/sweeps.md).

use super::args::SweepArgs;
use super::output::{error, line};
use super::progress::Progress;
use super::{usage, UsageError};
use crate::backend::Runner;
use crate::control::theory::Theory;
use crate::montecarlo::dt_check::{
    check_dt, dt_check_line, dt_check_record, dt_check_rows, unconverged_text, unconverged_warning, DtCheck, DtTolerance, StoredDtCheck,
    DT_CHECK_KEY,
};
use crate::montecarlo::results::{write_sweep, ResultsFile, ResultsLayout, SweepFailure};
use crate::montecarlo::resume::{open_checkpoint, resume_sweep, ResumeError};
use crate::montecarlo::run_info::{ArmRange, Command, DesignInfo, RunInfo, RUN_KEY};
use crate::montecarlo::shard::Shard;
use crate::montecarlo::sweep::{ArmRecord, SweepSettings};
use crate::scenario::{Scenario, MAX_ARMS};
use crate::storage::io::{self, Checkpoint};
use anyhow::{Context, Result};
use arrow_array::{Array, BooleanArray, Float64Array, RecordBatch, StringArray};
use std::collections::HashMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicU64;
use std::sync::Arc;
use std::time::Instant;

/// The most arm-steps a sweep takes: a year at 10^10 arm-steps/s, beyond
/// the fastest backend measured (docs/benchmarks.md).
pub(super) const MAX_ARM_STEPS: f64 = 3.15e17;
pub(super) const REFERENCE_RATE: f64 = 1e10;

/// Largest `--batch-size`.
const MAX_BATCH: usize = 1 << 22;

/// `NAME=V1,V2,…` of `--design`.
fn parse_design(text: &str) -> Result<(String, Vec<f64>)> {
    let bad = || UsageError(format!("--design must be NAME=V1,V2,… (e.g. eps_l=0.1,1,10), got {text}"));
    let (name, values) = text.split_once('=').ok_or_else(bad)?;
    let values = values.split(',').map(|v| v.trim().parse::<f64>().map_err(|_| bad())).collect::<Result<Vec<_>, _>>()?;
    Ok((name.trim().to_string(), values))
}

impl super::args::RowOptions {
    /// `scenario` with the `--design` grid, if one is given.
    pub(super) fn with_design(&self, scenario: Scenario) -> Result<Scenario> {
        if !self.design.is_empty() {
            let values = self.design.iter().map(|d| parse_design(d)).collect::<Result<Vec<_>>>()?;
            return scenario.with_design_grid(&values, self.design_zip).map_err(|e| UsageError(e.to_string()).into());
        }
        if self.design_zip {
            return usage("--design-zip needs --design lists");
        }
        Ok(scenario)
    }
}

/// `--shard`: K/N, or from the Slurm job array the task runs in.
pub(super) fn parse_shard(text: &str) -> Result<Shard> {
    if text == "slurm" || text.starts_with("slurm/") {
        return crate::montecarlo::slurm::array_shard(text, |k| std::env::var(k).ok()).map_err(|e| UsageError(e.to_string()).into());
    }
    Shard::parse(text).map_err(|e| UsageError(e.to_string()).into())
}

/// The scenario's name with the sweep's overrides of its arm count (arms,
/// the scenario's), seed (seed, the scenario's), horizon and step: the
/// start of every sweep's default output name (both arm kinds).
pub(super) fn output_stem(scenario: &str, a: &SweepArgs, (arms, default_arms): (u64, u64), (seed, default_seed): (u64, u64)) -> String {
    let mut name = scenario.to_string();
    if a.arms.is_some() && arms != default_arms {
        name.push_str(&format!("-arms{arms}"));
    }
    if a.seed.is_some() && seed != default_seed {
        name.push_str(&format!("-seed{seed}"));
    }
    if let Some(t) = a.horizon.t_end {
        name.push_str(&format!("-T{t}"));
    }
    if let Some(dt) = a.horizon.dt {
        name.push_str(&format!("-dt{dt}"));
    }
    name
}

/// `results/<name>.arrow`, with every setting that differs from the
/// scenario's own in the name, so that runs with overrides never collide
/// with the scenario's default run (or with each other).
fn default_output(scenario: &Scenario, a: &SweepArgs, runner: &Runner, shard: Option<Shard>, arms: u64, seed: u64) -> PathBuf {
    let sampling = scenario.sampling().expect("a sweep scenario");
    let mut name = output_stem(scenario.name(), a, (arms, sampling.default_arms()), (seed, sampling.seed));
    if runner.backend() != "cpu" {
        name.push_str(&format!("-{}", runner.backend()));
    }
    let default_precision = crate::backend::BackendChoice::Cpu.default_precision(runner.backend() == "gpu");
    if runner.precision() != default_precision {
        name.push_str(&format!("-{}", runner.precision().name()));
    }
    if !a.rows.design.is_empty() {
        // The lists' names, and a hash of the whole grid: another grid gets another name.
        let grid = format!("{:?}{}", a.rows.design, a.rows.design_zip);
        let h = grid.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
        let names: Vec<&str> = a.rows.design.iter().filter_map(|d| d.split_once('=').map(|(n, _)| n)).collect();
        name.push_str(&format!("-design-{}-{:08x}", names.join("+"), h as u32));
    }
    results_path(name, shard)
}

/// `results/<name>.arrow`, or the shard's `results/<name>.shard-K-of-N.arrow`.
pub(super) fn results_path(mut name: String, shard: Option<Shard>) -> PathBuf {
    if let Some(s) = shard {
        name.push_str(&format!(".shard-{:04}-of-{:04}", s.index, s.count));
    }
    PathBuf::from("results").join(format!("{name}.arrow"))
}

/// Whether two paths name the same file (the second may not exist yet).
pub(super) fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Counts printed after a sweep.
#[derive(Default)]
struct SweepCounts {
    ok: u64,
    diverged: u64,
    in_box: u64,
    bounding_held: u64,
    /// Arms with a hypothesis window: (47) held from some t_hyp to the end.
    with_window: u64,
}

impl SweepCounts {
    fn add(&mut self, records: &[ArmRecord]) {
        for r in records {
            if r.stats().is_some() {
                self.ok += 1;
            } else {
                self.diverged += 1;
            }
            self.in_box += r.sample.in_box as u64;
            self.bounding_held += (r.bounding_held() == Some(true)) as u64;
            self.with_window += r.stats().is_some_and(|s| s.t_hyp.is_finite()) as u64;
        }
    }

    /// The same counts from a batch read back (a resumed sweep's earlier batches).
    fn add_batch(&mut self, b: &RecordBatch) {
        let col = |n: &str| b.column_by_name(n);
        if let Some(s) = col("status").and_then(|c| c.as_any().downcast_ref::<StringArray>().cloned()) {
            let ok = s.iter().filter(|v| *v == Some("ok")).count() as u64;
            self.ok += ok;
            self.diverged += s.len() as u64 - ok;
        }
        let count_true = |n: &str| {
            col(n).and_then(|c| c.as_any().downcast_ref::<BooleanArray>().map(|a| a.iter().filter(|v| *v == Some(true)).count() as u64))
        };
        self.in_box += count_true("in_box").unwrap_or(0);
        self.bounding_held += count_true("bounding_held").unwrap_or(0);
        if let Some(t_hyp) = col("t_hyp").and_then(|c| c.as_any().downcast_ref::<Float64Array>().cloned()) {
            self.with_window += t_hyp.iter().filter(|t| t.is_some_and(f64::is_finite)).count() as u64;
        }
    }
}

/// `--threads`: at least 1, at most 8 per core.
pub(super) fn check_threads(threads: Option<usize>) -> Result<()> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    match threads {
        Some(t) if t == 0 || t > 8 * cores => {
            usage(format!("--threads must be between 1 and {} (8 per core of this machine), got {t}", 8 * cores))
        }
        _ => Ok(()),
    }
}

/// The flags checked before the scenario is read: threads, batch size and
/// the GPU's settings.
pub(super) fn check_flags(a: &SweepArgs) -> Result<()> {
    check_threads(a.threads)?;
    if let Some(b) = a.rows.batch_size {
        if b == 0 || b > MAX_BATCH {
            return usage(format!("--batch-size must be between 1 and {MAX_BATCH}, got {b}"));
        }
    }
    a.run.gpu.clone().checked()?;
    Ok(())
}

/// Refuses a sweep too long to finish (more than [`MAX_ARM_STEPS`]), and a
/// `--check-dt` the scenario cannot take at dt/2.
fn check_size(a: &SweepArgs, scenario: &Scenario, range: &std::ops::Range<u64>) -> Result<()> {
    let steps = scenario.integration().steps;
    let work = (range.end - range.start) as f64 * steps as f64;
    if work > MAX_ARM_STEPS {
        let years = work / REFERENCE_RATE / 3.15e7;
        return usage(format!(
            "{} arms × {} steps = {work:.2e} arm-steps: {years:.0} years even at {REFERENCE_RATE:e} arm-steps/s. Shard it (--shard K/N) or shorten it (--arms, --t-end)",
            range.end - range.start,
            steps
        ));
    }
    if a.rows.check_dt > 0 {
        if let Err(e) = scenario.clone().with_overrides(Some(scenario.dt() / 2.0), None) {
            return usage(format!("--check-dt reruns arms at dt/2, which this scenario cannot take ({e}); pass --check-dt 0"));
        }
    }
    Ok(())
}

/// The pool of `--threads` worker threads (0: one per core).
pub(super) fn worker_pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .stack_size(WORKER_STACK_BYTES)
        .build()
        .context("starting the worker threads")
}

/// A worker thread's stack: a lane group of 6-axis arms keeps its
/// state on the stack, which an unoptimized (debug) build copies from
/// frame to frame beyond the 2 MiB default. Reserved address space, not
/// memory: only the pages touched are.
const WORKER_STACK_BYTES: usize = 32 << 20;

/// Refuses an output that is the scenario file being run.
pub(super) fn refuse_input(path: &Path, scenario: &str) -> Result<()> {
    if same_file(path, Path::new(scenario)) {
        return usage(format!("--out {} is the scenario file being run: refusing to write over an input", path.display()));
    }
    Ok(())
}

/// Creates the folder `path` goes into, where it has one.
pub(super) fn create_parent(path: &Path) -> Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| super::folder_error(format!("cannot create the folder of {}", path.display()), e))?;
    }
    Ok(())
}

/// The results file: `--out` (with a Slurm task's shard in its name) or
/// the default name; refused where it is a folder or the scenario itself.
/// Its folder is created.
fn output_path(a: &SweepArgs, scenario: &Scenario, runner: &Runner, shard: Option<Shard>, arms: u64, seed: u64) -> Result<PathBuf> {
    resolve_output(a, shard, || default_output(scenario, a, runner, shard, arms, seed))
}

/// `--out`, or `default` where it is not given, checked as
/// [`output_path`] says (both arm kinds).
pub(super) fn resolve_output(a: &SweepArgs, shard: Option<Shard>, default: impl FnOnce() -> PathBuf) -> Result<PathBuf> {
    // Before the shard goes into the name, which would hide a trailing slash.
    if let Some(out) = &a.out {
        if let Some(why) = crate::storage::paths::unusable_output(out) {
            return usage(format!("--out {}: {why}", out.display()));
        }
    }
    let path = a.out.clone().unwrap_or_else(default);
    // A Slurm task's shard goes into the name it was given.
    let path = match (shard, a.out.is_some() && a.shard.as_deref().is_some_and(|s| s.starts_with("slurm"))) {
        (Some(s), true) => s.path(&path),
        _ => path,
    };
    if path.is_dir() || path.as_os_str().to_string_lossy().ends_with('/') {
        return usage(format!("--out {} is a folder; give a file name", path.display()));
    }
    refuse_input(&path, &a.scenario)?;
    create_parent(&path)?;
    Ok(path)
}

/// The schema's metadata, known up front, so in the schema, where every
/// reader sees it (Arrow repeats the schema in the footer). The scenario
/// text is stored once, in rled.run.
pub(super) fn sweep_metadata(run: &RunInfo, box_theory: Option<&Theory>) -> Vec<(String, String)> {
    let mut metadata: Vec<(String, String)> = vec![
        (RUN_KEY.to_string(), run.to_json()),
        ("rled.version".to_string(), run.version.clone()),
        ("rled.backend".to_string(), run.backend.clone()),
        ("rled.adapter".to_string(), run.adapter.clone()),
        ("rled.precision".to_string(), run.precision.clone()),
        ("rled.dt".to_string(), run.dt.to_string()),
        ("rled.t_end".to_string(), run.t_end.to_string()),
        ("rled.t_tail".to_string(), run.t_tail.to_string()),
    ];
    if let Some(seed) = run.seed {
        metadata.insert(2, ("rled.seed".to_string(), seed.to_string()));
    }
    if let Some(bt) = box_theory {
        metadata.push(("rled.A_box".to_string(), bt.a.to_string()));
        metadata.push((
            "rled.box_theory".to_string(),
            serde_json::json!({"A": bt.a, "sqrt_A": bt.r_ult_pred, "e_ult_pred": bt.e_ult_pred, "lambda1": bt.lambda1, "lambda2": bt.lambda2, "lambda3": bt.lambda3, "lambda": bt.lambda, "m1": bt.m1, "m2": bt.m2}).to_string(),
        ));
    }
    metadata
}

/// What an earlier run left under `path`: with `--resume`, `Some` where it
/// is this sweep complete (exit 0, or 3 where its stored step-size check
/// failed: a resubmitted Slurm task ends as the first run did), refused
/// where it is not this sweep; else refused unless `--force`. `None`: go on.
pub(super) fn earlier_output(path: &Path, a: &SweepArgs, run: &RunInfo) -> Result<Option<ExitCode>> {
    if !path.exists() {
        return Ok(None);
    }
    if a.rerun.resume {
        if let Ok(done) = ResultsFile::read(path) {
            if done.run.differences(run).is_empty() && done.run.arm_range == run.arm_range && done.incomplete().is_none() {
                line(&format!("{} is complete already: nothing to resume", path.display()))?;
                let stored = done.metadata.get(DT_CHECK_KEY).and_then(|t| StoredDtCheck::parse(t));
                let Some(check) = stored.filter(|c| !c.failing.is_empty()) else { return Ok(Some(ExitCode::SUCCESS)) };
                let failing: Vec<String> = check.failing.into_iter().map(|f| f.0).collect();
                return Ok(Some(unconverged_end(&unconverged_text(&failing, check.rows, run.dt), a.rows.allow_unconverged)));
            }
        }
        if let Some(old) = io::leftover(path) {
            // A `--force` run over another sweep's file, interrupted: its
            // checkpoint is this run's, but finishing it would replace the
            // file, which a plain `--resume` must not do.
            return usage(format!(
                "{} exists and is not a run of this sweep, and {} beside it holds an earlier run's arms: move {0} away, then the same command with --resume continues from them (or pass --force to start over)",
                path.display(),
                old.display()
            ));
        }
        return usage(format!("{} exists and is not a run of this sweep: choose another --out", path.display()));
    }
    io::check_new_output(path, a.rerun.force).map_err(|e| UsageError(e.to_string()))?;
    Ok(None)
}

/// Puts the finished checkpoint in place with `footer`; where that fails
/// with the checkpoint still this run's, says where the `what` (computed,
/// evaluated) arms are and that `--resume` finishes.
pub(super) fn finish_checkpoint(checkpoint: Checkpoint, footer: &[(String, String)], force: bool, what: &str) -> Result<PathBuf> {
    let checkpoint_path = checkpoint.path().to_path_buf();
    let written = checkpoint.finish(footer, force).inspect_err(|e| {
        // Not where the checkpoint is no longer this run's file.
        if checkpoint_path.exists() && !matches!(e, io::IoError::Invalid { path, .. } if *path == checkpoint_path.display().to_string()) {
            error(&format!(
                "rled: every arm is {what}, but the results could not be put in place; they are in {}: the same command with --resume finishes",
                checkpoint_path.display()
            ));
        }
    })?;
    Ok(written)
}

/// A step-size check that could not run (a lost GPU, a failed lane
/// group) as its error, saying where the sweep's computed arms are kept.
pub(super) fn check_failed(checkpoint: &Checkpoint, e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!(
        "the step-size check (--check-dt) failed: {e}; every arm of the sweep is computed and kept in {}: the same command with --resume finishes the file (add --check-dt 0 to skip the check)",
        checkpoint.path().display()
    )
}

/// The footer, known at the end: the threads, the step-size checks with
/// their tolerance, the elapsed time.
pub(super) fn sweep_footer(threads: usize, checks: &[DtCheck], tolerance: DtTolerance, elapsed: f64) -> Vec<(String, String)> {
    vec![
        ("rled.threads".to_string(), threads.to_string()),
        dt_check_record(checks, tolerance),
        ("rled.elapsed_s".to_string(), format!("{elapsed:.3}")),
    ]
}

/// What a finished sweep did and how fast.
struct Summary<'a> {
    scenario: &'a Scenario,
    shard: Option<Shard>,
    range: std::ops::Range<u64>,
    settings: &'a SweepSettings,
    adapter: &'a str,
    counts: &'a SweepCounts,
    elapsed: f64,
    checks: &'a [DtCheck],
}

impl Summary<'_> {
    /// The lines printed after the sweep, up to `wrote FILE`.
    fn text(&self, written: &Path) -> String {
        let (scenario, counts, settings) = (self.scenario, self.counts, self.settings);
        let total = self.range.end - self.range.start;
        let computed = total - settings.done;
        let shard_ = self.shard.unwrap_or(Shard::WHOLE);
        let mut out = format!(
            "sweep {}: {} arms ({}), {} controller, {} on {}, dt = {} s, T = {} s\n",
            scenario.name(),
            total,
            if self.shard.is_some() {
                format!("shard {}/{}, arms {}..{}", shard_.index, shard_.count, self.range.start, self.range.end)
            } else {
                "all".into()
            },
            scenario.kind().name(),
            settings.precision.name(),
            self.adapter,
            scenario.dt(),
            scenario.t_end()
        );
        out += &format!("  {} ok, {} diverged, {} inside the design box", counts.ok, counts.diverged, counts.in_box);
        if scenario.kind() == crate::scenario::ControllerKind::Robust {
            out += &format!(
                "; (47) held at every step on {}, from some t_hyp to the end on {} (Theorem 3.1 is checked there: rled report)",
                counts.bounding_held, counts.with_window
            );
        }
        out += "\n";
        let resumed = if settings.done > 0 { format!(" ({computed} arms computed now, {} resumed)", settings.done) } else { String::new() };
        let steps = scenario.integration().steps;
        out += &format!("  {:.1} s, {:.3e} arm-steps/s{resumed}\n", self.elapsed, computed as f64 * steps as f64 / self.elapsed.max(1e-9));
        if !self.checks.is_empty() {
            out += &format!("  {}\n", dt_check_line(self.checks, DtTolerance::of_precision(settings.precision), scenario.dt()));
        }
        out += &format!("wrote {}", written.display());
        out
    }
}

pub(super) fn run(a: SweepArgs) -> Result<ExitCode> {
    check_flags(&a)?;
    let shard = a.shard.as_deref().map(parse_shard).transpose()?;
    let scenario = a.rows.with_design(a.horizon.load_sweep(&a.scenario)?)?;
    let designs = scenario.designs();
    let sampling = scenario.sampling().cloned().expect("load_sweep checks it");
    let seed = a.seed.unwrap_or(sampling.seed);
    let arms = a.arms.unwrap_or(sampling.default_arms());
    if arms == 0 || arms > MAX_ARMS {
        return usage(format!("--arms must be between 1 and 2^40 = {MAX_ARMS}, got {arms}"));
    }
    let shard_ = shard.unwrap_or(Shard::WHOLE);
    let range = shard_.range(arms * designs.len() as u64);
    check_size(&a, &scenario, &range)?;

    let pool = worker_pool(a.threads)?;
    let mut runner = a.run.open(&pool, &scenario)?;
    let path = output_path(&a, &scenario, &runner, shard, arms, seed)?;

    let precision = runner.precision();
    let batch_size = a.rows.batch_size.unwrap_or_else(|| runner.default_batch());
    let settings = SweepSettings { arms, seed, shard: shard_, precision, batch_size, done: 0, designs: designs.len() };
    let (backend, adapter) = (runner.backend(), runner.adapter());
    let mut run = RunInfo::new(Command::Sweep, &scenario, precision, backend, &adapter);
    run.arms = Some(arms);
    run.seed = Some(seed);
    run.method = Some(sampling.method.name().to_string());
    run.arm_range = Some(ArmRange { first: range.start, end: range.end });
    run.design = scenario.design().map(DesignInfo::new);
    let metadata = sweep_metadata(&run, scenario.box_theory().as_ref());
    let layout = ResultsLayout::for_scenario(&scenario);
    let schema = layout.schema(metadata.iter().cloned().collect::<HashMap<_, _>>());

    if let Some(code) = earlier_output(&path, &a, &run)? {
        return Ok(code);
    }
    let mut counts = SweepCounts::default();
    let checkpoint = open_checkpoint(&path, &schema, a.rerun.resume, a.rerun.force, "sweep", nothing_to_resume("sweep", &path), |old| {
        resume_sweep(&path, old, &schema, &run, |b| counts.add_batch(b))
    })
    .map_err(resume_error)?;
    let settings = SweepSettings { done: checkpoint.rows(), ..settings };
    let total = range.end - range.start;
    if settings.done > 0 {
        error(&format!("rled: resuming: {} of {} arms are done already", settings.done, total));
    }

    let counter = Arc::new(AtomicU64::new(0));
    let progress = Progress::start(counter.clone(), total, settings.done, !a.quiet && std::io::stderr().is_terminal());
    let t0 = Instant::now();
    let result = pool.install(|| {
        write_sweep::<_, anyhow::Error>(
            &designs,
            &sampling,
            &settings,
            &mut runner,
            &counter,
            &layout,
            &schema,
            checkpoint,
            &[],
            |records| counts.add(records),
        )
    });
    progress.finish();
    let checkpoint = result.map_err(|failure| failed_part_way(failure, anyhow::Error::from))?;
    let elapsed = t0.elapsed().as_secs_f64();

    let checks = if a.rows.check_dt > 0 {
        let arms_to_check = dt_check_rows(range.clone(), a.rows.check_dt);
        pool.install(|| check_dt::<_, anyhow::Error>(&designs, &sampling, &settings, &arms_to_check, &mut runner))
            .map_err(|e| check_failed(&checkpoint, e))?
    } else {
        Vec::new()
    };
    let tolerance = DtTolerance::of_precision(precision);
    let footer = sweep_footer(pool.current_num_threads(), &checks, tolerance, elapsed);
    let written = finish_checkpoint(checkpoint, &footer, a.rerun.force, "computed")?;

    let summary =
        Summary { scenario: &scenario, shard, range, settings: &settings, adapter: &adapter, counts: &counts, elapsed, checks: &checks };
    line(&summary.text(&written))?;
    unconverged_exit(&checks, tolerance, scenario.dt(), a.rows.allow_unconverged)
}

/// After a sweep whose file is written: exit 3 where its step-size check
/// found rows beyond tolerance (a warning that says so and what to try),
/// unless `--allow-unconverged` was given (then the warning only).
pub(super) fn unconverged_exit(checks: &[DtCheck], tolerance: DtTolerance, dt: f64, allowed: bool) -> Result<ExitCode> {
    let Some(warning) = unconverged_warning(checks, tolerance, dt) else { return Ok(ExitCode::SUCCESS) };
    Ok(unconverged_end(&warning, allowed))
}

/// The warning of an unconverged sweep, and its exit status.
fn unconverged_end(warning: &str, allowed: bool) -> ExitCode {
    if allowed {
        error(&format!("rled: warning: {warning} (--allow-unconverged: exit 0)"));
        ExitCode::SUCCESS
    } else {
        error(&format!(
            "rled: {warning}. The file is written and `rled report` says so at its top; exit {UNCONVERGED_EXIT} (--allow-unconverged: 0)"
        ));
        ExitCode::from(UNCONVERGED_EXIT)
    }
}

/// The exit status of a sweep whose file is written but whose step-size
/// check failed.
pub(super) const UNCONVERGED_EXIT: u8 = 3;

/// A sweep's failure as its error, once it has said where the arms it
/// completed are (if any) and that `--resume` continues from them.
pub(super) fn failed_part_way<E>(failure: SweepFailure<E>, into: impl FnOnce(E) -> anyhow::Error) -> anyhow::Error {
    if let Some(p) = &failure.kept {
        error(&format!(
            "rled: the {} arms completed before the failure are in {}; once the cause is fixed, the same command with --resume continues from them",
            failure.rows_kept,
            p.display()
        ));
    }
    into(failure.error)
}

/// A checkpoint that could not be opened or continued, as the error it is:
/// the user's (exit 2) where it was refused, else the file's own error.
pub(super) fn resume_error(e: ResumeError) -> anyhow::Error {
    match e {
        ResumeError::Refused(why) => UsageError(why).into(),
        ResumeError::Io(e) => e.into(),
    }
}

/// `rled: --resume: no earlier run of this …`, said where --resume finds nothing.
pub(super) fn nothing_to_resume<'a>(what: &'a str, path: &'a Path) -> impl FnOnce() + 'a {
    move || error(&format!("rled: --resume: no earlier run of this {what} was found beside {}; starting it", path.display()))
}
