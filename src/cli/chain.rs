//! `rled simulate` and `rled sweep` on an n-link arm's scenario (one with
//! an `[arm]` table, docs/scenarios.md "n-link arms"), and `simulate
//! --from` on its sweep's file; `rled worst` is `super::chain_worst`'s,
//! `rled slurm` `super::slurm`'s. `rled report`, `verify` and `merge` read
//! an n-link arm's files through their run record (`RunScenario`);
//! `validate` runs the paper's arm only so far: its scenario loader
//! refuses an n-link scenario with a message that says so.

use super::args::{BackendArg, PrecisionArg, SimulateArgs, SweepArgs};
use super::output::{error, line, print};
use super::progress::Progress;
use super::rerun::{compare_with_row, rerun_tolerance, SweepRow};
use super::scenarios::BUILTIN_SCENARIOS;
use super::sweep::worker_pool;
use super::sweep::{nothing_to_resume, resume_error};
use super::usage;
use crate::backend::cpu_adapter;
use crate::gpu::ChainGpu;
use crate::montecarlo::chain::{
    chain_results_schema, simulate_chain_single, write_chain_sweep, ChainArmSummary, ChainRunner, ChainSampler, CpuChainRunner,
};
use crate::montecarlo::dt_check::{check_chain_dt, dt_check_line, dt_check_rows, DtTolerance};
use crate::montecarlo::results::ResultsFile;
use crate::montecarlo::resume::{open_checkpoint, resume_sweep};
use crate::montecarlo::run_info::{ArmRange, Command, RunInfo, RUN_KEY};
use crate::numeric::SimdPath;
use crate::output::chain_report::{chain_run_plots, chain_run_summary, chain_sweep_summary};
use crate::scenario::chain::ChainScenario;
use crate::scenario::is_chain_text;
use crate::scenario::MAX_ARMS;
use crate::storage::io::{check_new_output, write_f64_table};
use anyhow::{Context, Result};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicU64;
use std::sync::Arc;
use std::time::Instant;

/// The n-link scenario `arg` names (a file or a built-in name), None where
/// it names the paper arm's scenario (or nothing: the paper's loader then
/// says what is wrong).
pub(super) fn chain_scenario(arg: &str, horizon: &super::args::Horizon) -> Result<Option<ChainScenario>> {
    let path = Path::new(arg);
    let parsed = if path.is_file() {
        let Ok(text) = crate::storage::io::read_input(path).map(|b| String::from_utf8_lossy(&b).into_owned()) else { return Ok(None) };
        if !is_chain_text(&text) {
            return Ok(None);
        }
        ChainScenario::load(path).inspect(|s| super::scenarios::warn_if_builtin_name(path, s.name()))
    } else if let Some((name, text)) = BUILTIN_SCENARIOS.iter().find(|(n, _)| *n == arg) {
        if !is_chain_text(text) {
            return Ok(None);
        }
        ChainScenario::parse(text, &format!("built-in scenario {name}"), None)
    } else {
        return Ok(None);
    };
    let s = parsed.map_err(|e| super::UsageError(e.to_string()))?;
    if horizon.box_scale.is_some() {
        return usage(format!(
            "--box-scale: {} is an n-link arm, whose box is scaled in its file so far ([arm.box] and [sampling.box] scale = [lo, hi]); --box-scale takes the paper's two-link arm",
            s.name()
        ));
    }
    Ok(Some(s.with_overrides(horizon.dt, horizon.t_end).map_err(|e| super::UsageError(e.to_string()))?))
}

/// `rled simulate` of an n-link scenario: `trajectory.arrow`, the summary
/// with the theorem check, the figures.
pub(super) fn simulate(s: &ChainScenario, args: &SimulateArgs, sweep_row: Option<&SweepRow>) -> Result<ExitCode> {
    if args.save_every == Some(0) {
        return usage("--save-every must be at least 1");
    }
    if args.scenario.len() > 1 {
        return usage(format!("{}: an n-link scenario runs alone (several scenarios compare the paper arm's runs)", s.name()));
    }
    let integ = s.integration();
    let save_every = args.save_every.unwrap_or_else(|| (integ.steps / 4000).max(1));
    let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("results").join(s.name()));
    if dir.is_file() {
        return usage(format!("--out {} is a file; give a folder", dir.display()));
    }
    std::fs::create_dir_all(&dir).map_err(|e| super::folder_error(format!("cannot create output directory {}", dir.display()), e))?;
    let traj = dir.join("trajectory.arrow");
    check_new_output(&traj, true)?;
    if traj.exists() && !ours(&traj) {
        return usage(format!("{} exists and is not an rled trajectory: refusing to write over it; choose another --out", traj.display()));
    }
    let run = simulate_chain_single(s, save_every);
    let mut info = RunInfo::for_chain(Command::Simulate, s, "scalar f64");
    info.save_every = Some(save_every);
    let mut metadata = vec![(RUN_KEY.to_string(), info.to_json()), ("rled.version".to_string(), info.version.clone())];
    if let Some(stats) = run.outcome.ok() {
        metadata.push(crate::montecarlo::results::stats_metadata(stats));
    }
    let names: Vec<&str> = run.recording.names.iter().map(String::as_str).collect();
    write_f64_table(&traj, &names, &run.recording.columns, &metadata, true).with_context(|| "writing the trajectory")?;
    print(&chain_run_summary(s, &run))?;
    let mismatch = match sweep_row {
        Some(row) => compare_with_row(row, run.outcome.ok())?,
        None => false,
    };
    line(&format!("wrote {} ({} rows)", traj.display(), run.recording.rows()))?;
    if run.outcome.ok().is_none() {
        error(&format!(
            "rled: {}: the arm diverged: no figures are drawn (the trajectory up to the divergence is in trajectory.arrow)",
            s.name()
        ));
        return Ok(ExitCode::from(1));
    }
    if !args.no_plots {
        for p in chain_run_plots(s, &run, &dir)? {
            line(&format!("wrote {}", p.display()))?;
        }
    }
    // A violated theorem is a failed run.
    let violated = run.theorem_2_1_ratio().is_some_and(|r| r > 1.0);
    Ok(ExitCode::from(if violated || mismatch { 1 } else { 0 }))
}

/// Arm `arm` of the n-link sweep `s` that wrote `file` (at `path`, already
/// checked), as a single-arm scenario, with the file's row for it. The
/// step and horizon are the file's unless `horizon` overrides them.
pub(super) fn arm_of_sweep(
    path: &Path,
    file: &ResultsFile,
    s: ChainScenario,
    arm: u64,
    horizon: &super::args::Horizon,
) -> Result<(ChainScenario, SweepRow)> {
    let run = &file.run;
    let arms = run.arms.expect("ResultsFile::read checks it");
    if arm >= arms {
        return usage(format!("--arm {arm}: the sweep of {} has arms 0..{arms}", path.display()));
    }
    let sampling = s.sampling().ok_or_else(|| super::UsageError(format!("--from {}: its scenario has no [sampling]", path.display())))?;
    let sample = ChainSampler::new(&s, sampling, run.seed.unwrap_or(sampling.seed), arms).sample(arm);
    let name = format!("{}_arm{arm}", s.name());
    let header = format!("# Arm {arm} of the sweep in {}.\n", path.display());
    let a = &sample.arm;
    let n = s.joints();
    let text = s
        .single_arm_text(&sample.values, &a.disturbance, &a.e0.0[..n], &a.edot0.0[..n], a.stream, &name, &header)
        .map_err(|e| super::UsageError(format!("--arm {arm}: {e}")))?;
    let single = ChainScenario::parse_recorded(&text, &format!("arm {arm} of {}", path.display()), run.arm_files.as_ref())
        .map_err(|e| super::UsageError(format!("--arm {arm} cannot be run alone: {e}")))?;
    let single = single.with_overrides(horizon.dt, horizon.t_end).map_err(|e| super::UsageError(e.to_string()))?;
    // The text carries the sampled values as values, so the arm read back
    // is the sampled one bit for bit; were it not, the comparison with its
    // row would be loosened to what one rounding of a parameter can move.
    let exact = single.true_values() == &sample.values && single.single_arm().1 == sample.arm;
    let row = file.row_ids().iter().position(|&r| r == arm);
    let same_run = single.dt() == run.dt && single.t_end() == run.t_end;
    let (mut e_tail_max, mut diverged) = (None, false);
    if let Some(i) = row.filter(|_| same_run) {
        e_tail_max = file.f64_column("e_tail_max").map(|c| c[i]).filter(|v| !v.is_nan());
        diverged = file.str_column("status").is_some_and(|c| c[i] == "diverged");
    }
    let tolerance = rerun_tolerance(&run.precision, &run.backend).max(if exact { 0.0 } else { 1e-9 });
    let computed_by = format!("{} {} at dt = {} s, T = {} s", run.backend, run.precision, run.dt, run.t_end);
    Ok((single, SweepRow { arm, design: None, e_tail_max, diverged, computed_by, tolerance }))
}

/// Whether `path` holds an earlier n-link `rled simulate`'s trajectory.
fn ours(path: &Path) -> bool {
    let run = crate::storage::io::read_arrow_file(path).ok().and_then(|(_, _, m)| m.get(RUN_KEY).and_then(|r| RunInfo::from_json(r).ok()));
    run.is_some_and(|r| r.command == Command::Simulate)
}

/// Arms per batch of an n-link sweep without `--batch-size`: about
/// [`BATCH_ARM_STEPS`] arm-steps (some 20 s of 6-axis arms on 2 threads at
/// 10⁶ arm-steps/s), so that an interruption loses little; at least four
/// lane groups per thread, so that every thread has work; at most the
/// paper arm's CPU batch.
fn default_chain_batch(steps: u64, threads: usize, lanes: usize) -> u64 {
    let fill = (lanes * threads * 4) as u64;
    ((BATCH_ARM_STEPS / steps.max(1) as f64) as u64).clamp(fill.min(4096), 4096)
}

/// The work of one default n-link batch, in arm-steps.
pub(super) const BATCH_ARM_STEPS: f64 = 2e7;

/// `rled sweep` of an n-link scenario: every arm on the CPU in f64, batch
/// by batch into the results file's checkpoint (`--resume` continues an
/// interrupted one), put in place when complete.
pub(super) fn sweep(s: &ChainScenario, a: &SweepArgs) -> Result<ExitCode> {
    let sampling = sweep_sampling(s, &a.rows)?;
    super::sweep::check_threads(a.threads)?;
    let seed = a.seed.unwrap_or(sampling.seed);
    let arms = a.arms.unwrap_or(sampling.default_arms());
    if arms == 0 || arms > MAX_ARMS {
        return usage(format!("--arms must be between 1 and 2^40 = {MAX_ARMS}, got {arms}"));
    }
    let shard = a.shard.as_deref().map(super::sweep::parse_shard).transpose()?;
    let range = shard.unwrap_or(crate::montecarlo::shard::Shard::WHOLE).range(arms);
    let computed = range.end - range.start;
    let work = computed as f64 * s.integration().steps as f64;
    if work > super::sweep::MAX_ARM_STEPS {
        return usage(format!(
            "{computed} arms × {} steps = {work:.2e} arm-steps: too long to finish; use fewer --arms, more shards or a shorter --t-end",
            s.integration().steps
        ));
    }
    if a.rows.check_dt > 0 {
        if let Err(e) = s.clone().with_overrides(Some(s.dt() / 2.0), None) {
            return usage(format!("--check-dt reruns arms at dt/2, which this scenario cannot take ({e}); pass --check-dt 0"));
        }
    }
    // The backend first: what it refuses, it refuses before any output exists.
    let pool = worker_pool(a.threads)?;
    let simd = SimdPath::current();
    let mut backend = pool.install(|| ChainBackend::open(s, &a.run, simd))?;
    let path = super::sweep::resolve_output(a, shard, || {
        super::sweep::results_path(super::sweep::output_stem(s.name(), a, (arms, sampling.default_arms()), (seed, sampling.seed)), shard)
    })?;
    let mut run = RunInfo::for_chain(Command::Sweep, s, &backend.adapter());
    run.backend = backend.name().to_string();
    run.precision = backend.precision().name().to_string();
    run.arms = Some(arms);
    run.seed = Some(seed);
    run.method = Some(sampling.method.name().to_string());
    run.arm_range = Some(ArmRange { first: range.start, end: range.end });
    let metadata = super::sweep::sweep_metadata(&run, s.box_theory().as_ref());
    let schema = chain_results_schema(s, &metadata);
    if let Some(code) = super::sweep::earlier_output(&path, a, &run)? {
        return Ok(code);
    }
    let batch_size = a.rows.batch_size.map_or_else(|| backend.default_batch(s, pool.current_num_threads()), |b| b as u64);
    let mut summaries: Vec<ChainArmSummary> = Vec::new();
    let mut unreadable = None;
    let checkpoint = open_checkpoint(&path, &schema, a.rerun.resume, a.rerun.force, "sweep", nothing_to_resume("sweep", &path), |old| {
        resume_sweep(&path, old, &schema, &run, |b| match ChainArmSummary::of_batch(b) {
            Ok(rows) => summaries.extend(rows),
            Err(e) => unreadable = Some(e),
        })
    })
    .map_err(resume_error)?;
    if let Some(e) = unreadable {
        return usage(format!("cannot resume from the checkpoint of {}: {e}; pass --force to start over", path.display()));
    }
    let done = checkpoint.rows();
    if done > 0 {
        error(&format!("rled: resuming: {done} of {computed} arms are done already"));
    }
    let counter = Arc::new(AtomicU64::new(0));
    let progress = Progress::start(counter.clone(), computed, done, !a.quiet && std::io::stderr().is_terminal());
    let t0 = Instant::now();
    let result = pool.install(|| {
        write_chain_sweep(s, seed, arms, range.clone(), batch_size, backend.runner(), &counter, &schema, checkpoint, &metadata, |records| {
            summaries.extend(records.iter().map(ChainArmSummary::of))
        })
    });
    progress.finish();
    let checkpoint = result.map_err(|failure| super::sweep::failed_part_way(failure, |e| anyhow::anyhow!(e)))?;
    let seconds = t0.elapsed().as_secs_f64();
    // The step-size check on the sweep's own backend, before the file is put
    // in place, so that its record is in the file.
    let checks = if a.rows.check_dt > 0 {
        let rows = dt_check_rows(range.clone(), a.rows.check_dt);
        pool.install(|| check_chain_dt(s, seed, arms, &rows, backend.runner())).map_err(|e| super::sweep::check_failed(&checkpoint, e))?
    } else {
        Vec::new()
    };
    let tolerance = DtTolerance::of_precision(backend.precision());
    let footer = super::sweep::sweep_footer(pool.current_num_threads(), &checks, tolerance, seconds);
    let written = super::sweep::finish_checkpoint(checkpoint, &footer, a.rerun.force, "computed")?;
    print(&chain_sweep_summary(s, &summaries))?;
    let computed = computed - done;
    let steps = computed as f64 * s.integration().steps as f64;
    let resumed = if done > 0 { format!(" ({done} arms resumed)") } else { String::new() };
    let of_shard =
        shard.map_or(String::new(), |k| format!(" (shard {}/{} of {arms}: arms {}..{})", k.index, k.count, range.start, range.end));
    line(&format!(
        "{computed} arms{of_shard} × {} steps in {seconds:.1} s ({:.3e} arm-steps/s, {}){resumed}; wrote {}",
        s.integration().steps,
        steps / seconds,
        backend.describe(),
        written.display()
    ))?;
    if !checks.is_empty() {
        line(&dt_check_line(&checks, tolerance, s.dt()))?;
    }
    super::sweep::unconverged_exit(&checks, tolerance, s.dt(), a.rows.allow_unconverged)
}

/// The sampling of a sweep of `s` (`rled sweep`, `rled slurm`), after
/// refusing what an n-link sweep cannot do yet: no `[sampling]` table,
/// design grids. (The backend is the caller's to check.)
pub(super) fn sweep_sampling<'a>(
    s: &'a ChainScenario,
    rows: &super::args::RowOptions,
) -> Result<&'a crate::scenario::chain::ChainSampling> {
    let Some(sampling) = s.sampling() else {
        return usage(format!("scenario {} has no [sampling] table: a sweep needs one (see docs/scenarios.md)", s.name()));
    };
    if !rows.design.is_empty() {
        return usage("--design: not implemented for an n-link arm's sweep yet");
    }
    Ok(sampling)
}

/// `--backend gpu` and `--precision f32` on an n-link arm where only
/// `rled sweep` runs them (`simulate`, `worst`, `slurm`): refused, saying why.
pub(super) fn refuse_gpu_and_f32(s: &ChainScenario, run: &super::args::BackendOptions) -> Result<()> {
    if matches!(run.backend, BackendArg::Gpu) {
        return usage(format!(
            "--backend gpu: of the commands on an n-link arm ({}, {} joints), only rled sweep runs the kernel so far: use --backend cpu (or auto)",
            s.name(),
            s.joints()
        ));
    }
    if matches!(run.precision, Some(PrecisionArg::F32)) {
        return usage("--precision f32: an n-link arm runs in f32 only in rled sweep's kernel (--backend gpu) so far");
    }
    Ok(())
}

/// Where an n-link sweep's arms run: the CPU's f64 lanes, or the n-link
/// kernel on a GPU adapter.
enum ChainBackend {
    Cpu(CpuChainRunner),
    Gpu(Box<ChainGpu>),
}

impl ChainBackend {
    /// The backend `run` asks for: `cpu` (f64 only), `gpu` (the robust law,
    /// f32 by default, as for the paper arm), or `auto`, which takes a
    /// hardware GPU where there is one and the law runs on it, else the CPU.
    fn open(s: &ChainScenario, run: &super::args::BackendOptions, simd: SimdPath) -> Result<ChainBackend> {
        run.check_adapter()?;
        let gpu_options = run.gpu.clone().checked()?;
        let precision: Option<crate::sim::Precision> = run.precision.map(Into::into);
        let open_gpu = |precision: crate::sim::Precision| -> Result<ChainBackend> {
            let gpu = crate::gpu::Gpu::select(&gpu_options.selection(), precision).map_err(super::NoAdapterError::or_usage)?;
            if let Some(why) = crate::gpu::chain::beyond_limits(&gpu.adapter, s.joints(), precision) {
                return usage(format!("--backend gpu: {} cannot run {}: {why}", gpu.adapter.name, s.name()));
            }
            let settings = crate::gpu::DispatchSettings { steps_per_dispatch: gpu_options.steps_per_dispatch, ..Default::default() };
            Ok(ChainBackend::Gpu(Box::new(ChainGpu::new(gpu, settings))))
        };
        let cpu = || -> Result<ChainBackend> {
            if precision == Some(crate::sim::Precision::F32) {
                return usage("--precision f32: an n-link arm runs in f32 on the GPU only (--backend gpu); the CPU runs it in f64");
            }
            Ok(ChainBackend::Cpu(CpuChainRunner(simd)))
        };
        match run.backend {
            BackendArg::Cpu => cpu(),
            BackendArg::Gpu => {
                if let Some(why) = crate::gpu::chain::unsupported(s) {
                    return usage(format!("--backend gpu: {why}"));
                }
                open_gpu(precision.unwrap_or(crate::sim::Precision::F32))
            }
            BackendArg::Auto => {
                let hardware = crate::gpu::list_adapters().iter().any(|a| a.device_type != "Cpu");
                match (hardware && crate::gpu::chain::unsupported(s).is_none())
                    .then(|| open_gpu(precision.unwrap_or(crate::sim::Precision::F32)).ok())
                    .flatten()
                {
                    Some(b) => {
                        error(&format!("rled: --backend auto: using the GPU ({})", b.adapter()));
                        Ok(b)
                    }
                    None => {
                        error("rled: --backend auto: no hardware GPU for this arm, using the CPU");
                        cpu()
                    }
                }
            }
        }
    }

    fn runner(&mut self) -> &mut dyn ChainRunner {
        match self {
            ChainBackend::Cpu(c) => c,
            ChainBackend::Gpu(g) => g.as_mut(),
        }
    }

    fn name(&self) -> &'static str {
        match self {
            ChainBackend::Cpu(_) => "cpu",
            ChainBackend::Gpu(_) => "gpu",
        }
    }

    fn adapter(&self) -> String {
        match self {
            ChainBackend::Cpu(c) => cpu_adapter(c.0),
            ChainBackend::Gpu(g) => g.adapter(),
        }
    }

    fn precision(&self) -> crate::sim::Precision {
        match self {
            ChainBackend::Cpu(_) => crate::sim::Precision::F64,
            ChainBackend::Gpu(g) => g.gpu.precision,
        }
    }

    /// Where the arms ran, for the sweep's last line.
    fn describe(&self) -> String {
        match self {
            ChainBackend::Cpu(c) => format!("CPU f64 on {} lanes", c.0.name()),
            ChainBackend::Gpu(g) => format!("GPU {} on {}", g.gpu.precision.name(), g.gpu.adapter.name),
        }
    }

    /// Arms per batch without `--batch-size`: about [`BATCH_ARM_STEPS`]
    /// arm-steps on the CPU; on the GPU, as many as one submission takes
    /// (the paper arm's GPU batch), within that work's bound times 8.
    fn default_batch(&self, s: &ChainScenario, threads: usize) -> u64 {
        let steps = s.integration().steps;
        match self {
            ChainBackend::Cpu(c) => default_chain_batch(steps, threads, crate::sim::chunk_width(crate::sim::Precision::F64, c.0)),
            ChainBackend::Gpu(g) => ((8.0 * BATCH_ARM_STEPS / steps.max(1) as f64) as u64).clamp(64, g.gpu.max_batch.min(1 << 18) as u64),
        }
    }
}
