//! `rled sweep`, `rled merge`, `rled report`: the command-line side.

use crate::cli::UsageError;
use anyhow::{Context, Result};
use rled::gpu::{DispatchSettings, Gpu, GpuRunner};
use rled::io::ArrowFileWriter;
use rled::results::{harmonic_count, write_sweep, ResultsFile, ResultsLayout, RUN_KEY};
use rled::sampling::ArmSample;
use rled::scenario::{SamplingMethod, Scenario};
use rled::sweep::{
    check_dt, dt_check_arms, dt_check_tolerance, dt_check_worst, sweep_box_theory, ArmRecord, BatchRunner, CpuRunner, Precision, Shard,
    SweepSettings,
};
use std::collections::HashMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Where the arms run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendChoice {
    Cpu,
    Gpu,
    /// A hardware GPU if one is found, else the CPU.
    Auto,
}

/// A validated `rled sweep` request.
pub struct SweepRequest {
    pub scenario: Scenario,
    pub arms: Option<u64>,
    pub seed: Option<u64>,
    pub threads: Option<usize>,
    pub shard: Option<Shard>,
    pub out: Option<PathBuf>,
    pub backend: BackendChoice,
    pub adapter: Option<String>,
    /// None: f32 on the GPU, f64 on the CPU.
    pub precision: Option<Precision>,
    pub check_dt: u64,
    pub batch_size: Option<usize>,
    pub steps_per_dispatch: u32,
    pub quiet: bool,
}

/// A sweep's backend, opened.
pub enum Runner {
    Cpu(CpuRunner),
    Gpu(Box<GpuRunner>),
}

impl Runner {
    /// Opens the requested backend; `auto` takes a hardware GPU if there is
    /// one (software adapters such as lavapipe are not taken), else the CPU.
    pub fn open(choice: BackendChoice, adapter: Option<&str>, precision: Option<Precision>, steps_per_dispatch: u32) -> Result<Runner> {
        let gpu = |p: Precision| -> Result<Runner> {
            let gpu = Gpu::open(adapter, p).map_err(|e| UsageError(e.to_string()))?;
            Ok(Runner::Gpu(Box::new(GpuRunner { gpu, settings: DispatchSettings { steps_per_dispatch, ..Default::default() } })))
        };
        match choice {
            BackendChoice::Cpu => Ok(Runner::Cpu(CpuRunner::new(precision.unwrap_or(Precision::F64)))),
            BackendChoice::Gpu => gpu(precision.unwrap_or(Precision::F32)),
            BackendChoice::Auto => {
                let hardware = rled::gpu::list_adapters()
                    .into_iter()
                    .any(|a| a.device_type != "Cpu" && adapter.is_none_or(|f| a.name.to_lowercase().contains(&f.to_lowercase())));
                let picked = if hardware { gpu(precision.unwrap_or(Precision::F32)).ok() } else { None };
                match picked {
                    Some(r) => {
                        eprintln!("rled: --backend auto: using the GPU ({})", r.adapter());
                        Ok(r)
                    }
                    None => {
                        eprintln!("rled: --backend auto: no hardware GPU found, using the CPU");
                        Ok(Runner::Cpu(CpuRunner::new(precision.unwrap_or(Precision::F64))))
                    }
                }
            }
        }
    }

    pub fn backend(&self) -> &'static str {
        match self {
            Runner::Cpu(_) => "cpu",
            Runner::Gpu(_) => "gpu",
        }
    }

    pub fn adapter(&self) -> String {
        match self {
            // No thread count here: it is part of `rled.run`, which shards
            // computed with different --threads must share to be merged.
            Runner::Cpu(c) => {
                format!("rayon (CPU reference{})", if c.lanes { ", on AVX-512 lanes" } else { "" })
            }
            Runner::Gpu(g) => {
                format!("{} ({}, {} {})", g.gpu.adapter.name, g.gpu.adapter.backend, g.gpu.adapter.driver, g.gpu.adapter.driver_info)
            }
        }
    }

    pub fn precision(&self) -> Precision {
        match self {
            Runner::Cpu(c) => c.precision,
            Runner::Gpu(g) => g.gpu.precision,
        }
    }

    fn default_batch(&self) -> usize {
        match self {
            Runner::Cpu(_) => 4096,
            Runner::Gpu(g) => g.gpu.max_batch.min(1 << 18),
        }
    }
}

impl BatchRunner for Runner {
    type Error = anyhow::Error;
    fn run_batch(&mut self, scenario: &Scenario, batch: usize, samples: &[ArmSample], progress: &AtomicU64) -> Result<Vec<ArmRecord>> {
        match self {
            Runner::Cpu(c) => Ok(c.run_batch(scenario, batch, samples, progress).unwrap_or_else(|e| match e {})),
            Runner::Gpu(g) => Ok(g.run_batch(scenario, batch, samples, progress)?),
        }
    }
}

/// Prepares the output path: its folder must exist or be creatable, and
/// the file must be creatable (checked by opening the writer up front).
fn output_path(req: &SweepRequest, name: &str) -> Result<PathBuf> {
    let path = match (&req.out, req.shard) {
        (Some(p), _) => p.clone(),
        (None, Some(s)) => PathBuf::from("results").join(format!("{name}-shard-{:03}-of-{:03}.arrow", s.index, s.count)),
        (None, None) => PathBuf::from("results").join(format!("{name}.arrow")),
    };
    if path.is_dir() {
        return Err(UsageError(format!("--out {} is a directory; give a file name", path.display())).into());
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| UsageError(format!("cannot create the folder of {}: {e}", path.display())))?;
    }
    Ok(path)
}

fn format_duration(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    let s = s.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, s / 60 % 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

/// A progress line on stderr, redrawn by its own thread.
struct Progress {
    done: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Progress {
    fn start(counter: Arc<AtomicU64>, total: u64, visible: bool) -> Progress {
        let done = Arc::new(AtomicBool::new(false));
        if !visible {
            return Progress { done, handle: None };
        }
        let flag = done.clone();
        let handle = std::thread::spawn(move || {
            let t0 = Instant::now();
            loop {
                let finished = flag.load(Ordering::Relaxed);
                let n = counter.load(Ordering::Relaxed);
                let el = t0.elapsed().as_secs_f64();
                let rate = n as f64 / el.max(1e-9);
                let eta = (total - n.min(total)) as f64 / rate;
                let width = 30;
                let filled = ((n as f64 / total.max(1) as f64) * width as f64) as usize;
                eprint!(
                    "\\r[{}{}] {n}/{total} arms  {rate:.1} arms/s  ETA {}   ",
                    "#".repeat(filled.min(width)),
                    ".".repeat(width - filled.min(width)),
                    format_duration(eta)
                );
                if finished {
                    eprintln!();
                    break;
                }
                std::thread::sleep(Duration::from_millis(250));
            }
        });
        Progress { done, handle: Some(handle) }
    }
    fn finish(mut self) {
        self.done.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

pub fn sweep(req: SweepRequest) -> Result<ExitCode> {
    let scenario = &req.scenario;
    let sampling = scenario.sampling.as_ref().expect("checked by the CLI");
    let seed = req.seed.unwrap_or(sampling.seed);
    let corners = 1u64.checked_shl(sampling.varied_params().len() as u32).unwrap_or(u64::MAX);
    let arms = req.arms.unwrap_or(if sampling.method == SamplingMethod::Corners { corners } else { sampling.arms });
    let shard = req.shard.unwrap_or(Shard::WHOLE);
    let path = output_path(&req, &scenario.name)?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(req.threads.unwrap_or(0)).build().context("starting the worker threads")?;
    let mut runner = pool.install(|| Runner::open(req.backend, req.adapter.as_deref(), req.precision, req.steps_per_dispatch))?;
    let precision = runner.precision();
    let settings = SweepSettings { arms, seed, shard, precision, batch_size: req.batch_size.unwrap_or_else(|| runner.default_batch()) };
    let (backend, adapter) = (runner.backend(), runner.adapter());

    let box_theory = sweep_box_theory(scenario);
    let layout = ResultsLayout::new(
        sampling.torque.map_or_else(|| harmonic_count(&scenario.disturbance.torque), |r| r.harmonics),
        sampling.voltage.map_or_else(|| harmonic_count(&scenario.disturbance.voltage), |r| r.harmonics),
    );
    let run = serde_json::json!({
        "command": "sweep",
        "version": env!("CARGO_PKG_VERSION"),
        "scenario": scenario.name,
        "scenario_text": scenario.source_text,
        "controller": scenario.kind.name(),
        "arms": arms,
        "seed": seed,
        "method": sampling.method.name(),
        "shard": { "index": shard.index, "count": shard.count },
        "dt": scenario.dt,
        "t_end": scenario.t_end,
        "t_tail": scenario.t_tail,
        "divergence_limit": scenario.divergence_limit,
        "precision": precision.name(),
        "backend": backend,
        "adapter": adapter,
    });
    // Known up front: in the schema (what most readers show) and the footer.
    let mut metadata = HashMap::new();
    metadata.insert(RUN_KEY.to_string(), run.to_string());
    metadata.insert("rled.scenario".to_string(), scenario.source_text.clone());
    metadata.insert("rled.version".to_string(), env!("CARGO_PKG_VERSION").to_string());
    metadata.insert("rled.seed".to_string(), seed.to_string());
    metadata.insert("rled.backend".to_string(), backend.to_string());
    metadata.insert("rled.adapter".to_string(), adapter.clone());
    metadata.insert("rled.threads".to_string(), pool.current_num_threads().to_string());
    metadata.insert("rled.precision".to_string(), precision.name().to_string());
    metadata.insert("rled.dt".to_string(), scenario.dt.to_string());
    metadata.insert("rled.t_end".to_string(), scenario.t_end.to_string());
    metadata.insert("rled.t_tail".to_string(), scenario.t_tail.to_string());
    if let Some(bt) = &box_theory {
        metadata.insert("rled.A_box".to_string(), bt.a.to_string());
        metadata.insert(
            "rled.box_theory".to_string(),
            serde_json::json!({"A": bt.a, "sqrt_A": bt.r_ult_pred, "e_ult_pred": bt.e_ult_pred, "lambda1": bt.lambda1, "lambda2": bt.lambda2, "lambda3": bt.lambda3, "lambda": bt.lambda, "m1": bt.m1, "m2": bt.m2}).to_string(),
        );
    }
    let schema = layout.schema(metadata.clone());
    let writer = ArrowFileWriter::create(&path, schema.clone()).map_err(|e| UsageError(format!("cannot write the output: {e}")))?;

    let range = shard.range(arms);
    let total = range.end - range.start;
    let counter = Arc::new(AtomicU64::new(0));
    let progress = Progress::start(counter.clone(), total, !req.quiet && std::io::stderr().is_terminal());
    let t0 = Instant::now();
    let mut summary = SweepCounts::default();
    let result = pool.install(|| {
        write_sweep::<_, anyhow::Error>(scenario, sampling, &settings, &mut runner, &counter, &layout, writer, &metadata, |records| {
            summary.add(records)
        })
    });
    progress.finish();
    let mut writer = match result {
        Ok(w) => w,
        Err(failure) => {
            if let Some(p) = &failure.kept {
                eprintln!("rled: the {} arms completed before the failure are in {}", failure.rows_kept, p.display());
            }
            return Err(failure.error);
        }
    };
    let elapsed = t0.elapsed().as_secs_f64();

    let checks = if req.check_dt > 0 {
        let arms_to_check = dt_check_arms(range.clone(), req.check_dt);
        pool.install(|| check_dt(scenario, sampling, &settings, &arms_to_check, &mut runner))?
    } else {
        Vec::new()
    };
    let worst = dt_check_worst(&checks);
    let tol = dt_check_tolerance(precision);
    let tolerance = serde_json::json!({"tail": tol.tail, "peak": tol.peak});

    for (k, v) in &metadata {
        writer.write_metadata(k, v);
    }
    let check_json: Vec<_> = checks
        .iter()
        .map(|c| serde_json::json!({"arm": c.arm, "e_tail_max": c.e_tail_max, "r_tail_max": c.r_tail_max, "uE_abs_max": c.u_e_abs_max, "divergence_differs": c.divergence_differs}))
        .collect();
    writer.write_metadata("rled.check_dt", &serde_json::json!({"tolerance": tolerance, "arms": check_json}).to_string());
    writer.write_metadata("rled.elapsed_s", &format!("{elapsed:.3}"));
    let written = writer.finish()?;

    let steps = scenario.integration().steps;
    println!(
        "sweep {}: {} arms (shard {}/{}), {} controller, {} on {}, dt = {} s, T = {} s",
        scenario.name,
        total,
        shard.index,
        shard.count,
        scenario.kind.name(),
        precision.name(),
        adapter,
        scenario.dt,
        scenario.t_end
    );
    println!(
        "  {} ok, {} diverged, {} inside the design box, bounding condition held on {}",
        summary.ok, summary.diverged, summary.in_box, summary.bounding_held
    );
    println!("  {elapsed:.1} s, {:.3e} arm-steps/s", total as f64 * steps as f64 / elapsed);
    if !checks.is_empty() {
        println!(
            "  step-size check: {} arms rerun at dt/2; largest relative change: e_tail_max {:.2e}, r_tail_max {:.2e} (tolerance {:e}), uE_abs_max {:.2e} (tolerance {:e})",
            checks.len(),
            worst[0],
            worst[1],
            tol.tail,
            worst[2],
            tol.peak
        );
        let failing: Vec<u64> = checks.iter().filter(|c| !c.converged(precision)).map(|c| c.arm).collect();
        if !failing.is_empty() {
            eprintln!("rled: warning: halving dt changed the statistics beyond tolerance: the run is not converged in dt (arms {failing:?}); try --dt {}", scenario.dt / 2.0);
        }
    }
    println!("wrote {}", written.display());
    Ok(ExitCode::SUCCESS)
}

#[derive(Default)]
struct SweepCounts {
    ok: u64,
    diverged: u64,
    in_box: u64,
    bounding_held: u64,
}

impl SweepCounts {
    fn add(&mut self, records: &[rled::sweep::ArmRecord]) {
        for r in records {
            if r.stats().is_some() {
                self.ok += 1;
            } else {
                self.diverged += 1;
            }
            self.in_box += r.sample.in_box as u64;
            self.bounding_held += (r.bounding_held() == Some(true)) as u64;
        }
    }
}

/// The run description with the shard removed: what must agree for files to merge.
fn run_without_shard(run: &serde_json::Value) -> serde_json::Value {
    let mut v = run.clone();
    if let Some(o) = v.as_object_mut() {
        o.remove("shard");
    }
    v
}

pub fn merge(out: &Path, inputs: &[PathBuf]) -> Result<ExitCode> {
    let mut files = Vec::new();
    for p in inputs {
        if p.canonicalize().ok().is_some_and(|c| out.canonicalize().ok() == Some(c)) {
            return Err(UsageError(format!("the output {} is also an input", out.display())).into());
        }
        files.push((p.clone(), ResultsFile::read(p).map_err(|e| UsageError(e.to_string()))?));
    }
    let (first_path, first) = &files[0];
    let reference = run_without_shard(&first.run);
    let count = first.run["shard"]["count"].as_u64().unwrap_or(1);
    for (p, f) in &files[1..] {
        if run_without_shard(&f.run) != reference {
            let keys: Vec<String> = reference
                .as_object()
                .map(|o| o.keys().filter(|k| reference.get(*k) != run_without_shard(&f.run).get(*k)).cloned().collect())
                .unwrap_or_default();
            return Err(UsageError(format!(
                "{} and {} come from different runs (they differ in {}): refusing to merge",
                first_path.display(),
                p.display(),
                keys.join(", ")
            ))
            .into());
        }
        if f.schema.fields() != first.schema.fields() {
            return Err(UsageError(format!("{} and {} have different columns", first_path.display(), p.display())).into());
        }
        if f.run["shard"]["count"].as_u64().unwrap_or(1) != count {
            return Err(
                UsageError(format!("{} and {} split the sweep into different shard counts", first_path.display(), p.display())).into()
            );
        }
    }
    files.sort_by_key(|(_, f)| f.run["shard"]["index"].as_u64().unwrap_or(0));
    let first = &files[0].1;
    let indices: Vec<u64> = files.iter().map(|(_, f)| f.run["shard"]["index"].as_u64().unwrap_or(0)).collect();
    if let Some(w) = indices.windows(2).find(|w| w[0] == w[1]) {
        return Err(UsageError(format!("shard {} is given twice", w[0])).into());
    }
    let mut run = first.run.clone();
    let complete = indices.len() as u64 == count;
    run["shard"] =
        if complete { serde_json::json!({"index": 0, "count": 1}) } else { serde_json::json!({"merged": indices, "count": count}) };
    let mut metadata = first.metadata.clone();
    metadata.insert(RUN_KEY.to_string(), run.to_string());
    let schema = Arc::new(arrow_schema::Schema::new_with_metadata(first.schema.fields().clone(), {
        let mut m = first.schema.metadata().clone();
        m.insert(RUN_KEY.to_string(), run.to_string());
        m
    }));
    let mut writer = ArrowFileWriter::create(out, schema.clone()).map_err(|e| UsageError(format!("cannot write the output: {e}")))?;
    let mut rows = 0;
    for (_, f) in &files {
        for b in &f.batches {
            let b = arrow_array::RecordBatch::try_new(schema.clone(), b.columns().to_vec()).context("re-batching")?;
            rows += b.num_rows();
            writer.write(&b)?;
        }
    }
    let checks: Vec<serde_json::Value> = files
        .iter()
        .filter_map(|(_, f)| f.metadata.get("rled.check_dt").and_then(|c| serde_json::from_str::<serde_json::Value>(c).ok()))
        .flat_map(|c| c["arms"].as_array().cloned().unwrap_or_default())
        .collect();
    for (k, v) in &metadata {
        if k != "rled.check_dt" && k != "rled.elapsed_s" {
            writer.write_metadata(k, v);
        }
    }
    writer.write_metadata("rled.check_dt", &serde_json::json!({"arms": checks}).to_string());
    let written = writer.finish()?;
    println!("merged {} files ({rows} arms) into {}", files.len(), written.display());
    if !complete {
        eprintln!("rled: warning: only shards {indices:?} of {count} were given: the merged sweep is incomplete");
    }
    Ok(ExitCode::SUCCESS)
}

pub fn report(file: &Path, plots: bool) -> Result<ExitCode> {
    let results = ResultsFile::read(file).map_err(|e| UsageError(e.to_string()))?;
    let report = rled::report::SweepReport::from_results(&results);
    // Beside the file: <stem>_report/report.md and its PNGs.
    let parent = file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let stem = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sweep".into());
    let dir = parent.join(format!("{stem}_report"));
    std::fs::create_dir_all(&dir).map_err(|e| UsageError(format!("cannot create {}: {e}", dir.display())))?;
    let images = if plots { report.plots(&dir)? } else { Vec::new() };
    let md = report.markdown(&images);
    let md_path = dir.join("report.md");
    std::fs::write(&md_path, &md).with_context(|| format!("writing {}", md_path.display()))?;
    print!("{md}");
    println!("\nwrote {}", md_path.display());
    for p in &images {
        println!("wrote {}", p.display());
    }
    if report.violations > 0 {
        eprintln!(
            "rled: THEOREM 3.1 VIOLATED on {} arms: the bounding condition held but ‖r(t)‖ left the envelope. This is a defect of the implementation or an integration error, never a result.",
            report.violations
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

pub fn adapters() -> Result<ExitCode> {
    let list = rled::gpu::list_adapters();
    if list.is_empty() {
        println!("no adapters found. For a software Vulkan adapter install Mesa's lavapipe (apt-get install mesa-vulkan-drivers).");
        return Ok(ExitCode::SUCCESS);
    }
    for (i, a) in list.iter().enumerate() {
        println!("[{i}] {}", a.name);
        println!("    backend {}, type {}, driver {} ({})", a.backend, a.device_type, a.driver, a.driver_info);
        println!("    SHADER_F64: {}", if a.shader_f64 { "yes (--precision f64 available)" } else { "no (f32 only)" });
        println!(
            "    limits: storage binding {} MiB, buffer {} MiB, {} workgroups per dimension, {} storage buffers per stage",
            a.max_storage_buffer_binding_size >> 20,
            a.max_buffer_size >> 20,
            a.max_compute_workgroups_per_dimension,
            a.max_storage_buffers_per_shader_stage
        );
    }
    Ok(ExitCode::SUCCESS)
}

pub fn validate(scenario: &Scenario, arms: u64, seed: Option<u64>, adapter: Option<&str>, steps_per_dispatch: u32) -> Result<ExitCode> {
    use rled::validation::{compare, CHECKS};
    let sampling = scenario.sampling.as_ref().expect("checked by the CLI");
    let seed = seed.unwrap_or(sampling.seed);
    let sampler = rled::sampling::Sampler::new(scenario, sampling, seed, arms);
    let samples: Vec<ArmSample> = (0..arms).map(|i| sampler.sample(i)).collect();
    let progress = AtomicU64::new(0);
    println!(
        "validate {}: {arms} arms, {} controller, dt = {} s, T = {} s, {} steps",
        scenario.name,
        scenario.kind.name(),
        scenario.dt,
        scenario.t_end,
        scenario.integration().steps
    );
    let mut runs: Vec<(&str, Vec<ArmRecord>, f64)> = Vec::new();
    for p in [Precision::F64, Precision::F32] {
        let t0 = Instant::now();
        let mut cpu = CpuRunner::new(p);
        let r = cpu.run_batch(scenario, 0, &samples, &progress).unwrap_or_else(|e| match e {});
        runs.push((if p == Precision::F64 { "cpu-f64" } else { "cpu-f32" }, r, t0.elapsed().as_secs_f64()));
    }
    let mut skipped = Vec::new();
    for p in [Precision::F32, Precision::F64] {
        let name = if p == Precision::F64 { "gpu-f64" } else { "gpu-f32" };
        match Gpu::open(adapter, p) {
            Ok(gpu) => {
                println!("{name}: {} ({}, {} {})", gpu.adapter.name, gpu.adapter.backend, gpu.adapter.driver, gpu.adapter.driver_info);
                let mut runner = GpuRunner { gpu, settings: DispatchSettings { steps_per_dispatch, ..Default::default() } };
                let t0 = Instant::now();
                let r = runner.run_batch(scenario, 0, &samples, &progress)?;
                runs.push((name, r, t0.elapsed().as_secs_f64()));
            }
            Err(e) => {
                println!("{name}: SKIPPED — {e}");
                skipped.push(name);
            }
        }
    }
    let steps = scenario.integration().steps as f64 * arms as f64;
    for (name, _, secs) in &runs {
        println!("  {name}: {secs:.2} s, {:.3e} arm-steps/s", steps / secs);
    }
    let get = |n: &str| runs.iter().find(|r| r.0 == n).map(|r| &r.1);
    let mut failed = false;
    for check in CHECKS {
        let (Some(run), Some(reference)) = (get(check.run), get(check.against)) else { continue };
        let cmp = compare(reference, run);
        let verdict = cmp.max() <= check.tolerance;
        println!(
            "\n{} against {} (tolerance {:e} relative): {}",
            check.run,
            check.against,
            check.tolerance,
            if verdict { "ok" } else { "EXCEEDED" }
        );
        println!("  {:<20} {:>12} {:>12} {:>10}", "statistic", "max", "median", "worst arm");
        for c in &cmp.columns {
            println!("  {:<20} {:>12.3e} {:>12.3e} {:>10}", c.column, c.max, c.median, c.worst_arm);
        }
        failed |= !verdict;
        if !cmp.status_mismatches.is_empty() {
            // A mismatch is tolerated only for arms whose divergence the CPU
            // reference itself cannot decide: its status changes under dt/2.
            let half = scenario.clone().with_overrides(Some(scenario.dt / 2.0), None).map_err(|e| anyhow::anyhow!("{e}"))?;
            let mut cpu = CpuRunner::new(Precision::F64);
            let subset: Vec<ArmSample> = samples.iter().filter(|s| cmp.status_mismatches.contains(&s.index)).copied().collect();
            let a = cpu.run_batch(scenario, 0, &subset, &progress).unwrap_or_else(|e| match e {});
            let b = cpu.run_batch(&half, 0, &subset, &progress).unwrap_or_else(|e| match e {});
            let marginal: Vec<u64> =
                a.iter().zip(&b).filter(|(x, y)| x.stats().is_some() != y.stats().is_some()).map(|(x, _)| x.sample.index).collect();
            let real: Vec<u64> = cmp.status_mismatches.iter().copied().filter(|i| !marginal.contains(i)).collect();
            println!(
                "  diverged status differs on arms {:?}; marginal (the CPU reference's status changes under dt/2): {marginal:?}",
                cmp.status_mismatches
            );
            if !real.is_empty() {
                println!("  status mismatch on non-marginal arms {real:?}: FAILED");
                failed = true;
            }
        }
    }
    if !skipped.is_empty() {
        println!("\nnot checked (no usable adapter): {}", skipped.join(", "));
    }
    if failed {
        eprintln!("rled: validation FAILED: a backend differs from the CPU f64 reference beyond tolerance");
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
