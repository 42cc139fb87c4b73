//! `rled bench`: measures and prints Markdown (copied into docs/benchmarks.md).

use super::args::BenchArgs;
use super::usage;
use crate::bench::{arm_steps_per_second, bench_arms, flops_per_arm_step, fma_peak_one_thread, Measured, OperationCount};
use crate::gpu::{DispatchSettings, Gpu, GpuRunner};
use crate::montecarlo::sweep::{BatchRunner, CpuRunner};
use crate::scenario::Scenario;
use crate::sim::{chunk_width, Precision};
use anyhow::{Context, Result};
use std::process::ExitCode;
use std::sync::atomic::AtomicU64;

/// `println!` that ends the program quietly on a closed pipe instead of panicking.
macro_rules! say {
    () => {
        super::output::line("")?
    };
    ($($t:tt)*) => {
        super::output::line(&format!($($t)*))?
    };
}

pub(super) fn run(a: BenchArgs) -> Result<ExitCode> {
    if a.forward_dynamics.is_some_and(|n| n == 0 || n > 10_000_000) {
        return usage("--forward-dynamics must be between 1 and 10^7 states");
    }
    if a.steps == 0 || a.repeats == 0 || a.max_arms < 100 || a.steps > 1_000_000 || a.repeats > 100 || a.max_arms > 100_000_000 {
        return usage("--steps must be between 1 and 10^6, --repeats between 1 and 100, --max-arms between 100 and 10^8");
    }
    let scenarios = [super::scenarios::load("mc_robust_box50")?, super::scenarios::load("mc_corrective_box50")?];
    bench(&a, &scenarios)
}

fn fmt(m: &Measured) -> String {
    format!("{:.3e} ({:.2e}–{:.2e})", m.median, m.min, m.max)
}

fn pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().context("starting threads")
}

/// Peak resident memory of a child `rled sweep` of 10^6 arms (2 steps each).
fn sweep_peak_rss(scenario: &Scenario) -> Result<(f64, f64)> {
    let dir = std::env::temp_dir().join(format!("rled-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let out = dir.join("million.arrow");
    let t_end = format!("{}", scenario.dt() * 2.0);
    let status = std::process::Command::new(std::env::current_exe()?)
        .args(["sweep", "mc_robust_box50", "--arms", "1000000", "--t-end", &t_end, "--check-dt", "0", "-q", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .status()?;
    anyhow::ensure!(status.success(), "the 10^6-arm sweep failed");
    let size = std::fs::metadata(&out)?.len() as f64;
    let _ = std::fs::remove_dir_all(&dir);
    // SAFETY: getrusage only writes into the struct we pass.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) };
    Ok((usage.ru_maxrss as f64 / 1024.0, size / 1e6))
}

/// The title and the machine: the CPU, its threads, the SIMD path.
fn header(a: &BenchArgs, cores: usize) -> Result<()> {
    let cpu_name = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| c.lines().find(|l| l.starts_with("model name")).map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string()))
        .unwrap_or_else(|| "unknown CPU".into());
    say!("# rled bench\n");
    say!("CPU: {cpu_name}, {cores} threads. Steps per run: {}, repeats: {} (median, and min–max).\n", a.steps, a.repeats);
    let simd = crate::numeric::SimdPath::current();
    say!(
        "The CPU paths run on {} (`src/numeric/lanes/`; path `{}`{}; this CPU has: {}).\n",
        simd.describe(),
        simd.name(),
        if simd == crate::numeric::SimdPath::best() { ", the widest" } else { ", forced by RLED_SIMD" },
        crate::numeric::SimdPath::available().iter().map(|p| p.name()).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}

/// The Memory section: the peak resident memory of a 10^6-arm sweep.
fn memory_section(scenario: &Scenario) -> Result<()> {
    let (rss, size) = sweep_peak_rss(scenario)?;
    say!("## Memory\n");
    say!(
        "`rled sweep mc_robust_box50 --arms 1000000 --t-end {} --check-dt 0`: peak resident memory {rss:.0} MiB (batches of 4096 arms), results file {size:.0} MB.\n",
        scenario.dt() * 2.0
    );
    Ok(())
}

/// The Floating-point peak section, the machine's limit: the f64 and f32
/// FMA peaks of all `cores` threads.
fn peak_section(cores: usize) -> Result<(f64, f64)> {
    let (p64, p32, width) = fma_peak_one_thread();
    let both = pool(cores)?.install(|| {
        use rayon::prelude::*;
        (0..cores).into_par_iter().map(|_| fma_peak_one_thread()).collect::<Vec<_>>()
    });
    let (p64_all, p32_all) = (both.iter().map(|p| p.0).sum::<f64>(), both.iter().map(|p| p.1).sum::<f64>());
    say!("## Floating-point peak\n");
    say!("| | 1 thread | {cores} threads |\n|---|---|---|");
    say!("| f64 FMA GFLOP/s | {p64:.1} | {p64_all:.1} |\n| f32 FMA GFLOP/s | {p32:.1} | {p32_all:.1} |\n");
    say!("Vector width: {width}.\n");
    Ok((p64_all, p32_all))
}

/// The work per arm-step section: each scenario's f64 and f32 operations
/// per arm-step.
fn flops_section(scenarios: &[Scenario; 2]) -> Result<Vec<[f64; 2]>> {
    let simd = crate::numeric::SimdPath::current();
    let counts: Vec<OperationCount> = scenarios.iter().map(|s| flops_per_arm_step(s, 200)).collect();
    say!("## Floating-point operations per arm-step\n");
    say!(
        "Counted by running 200 steps of each scenario's first arm on a counting f64 type (`rled::bench::Counted`); \
         the trajectory and stage shifts, shared by every arm, are counted once per step and divided among the arms of a thread's lockstep chunk of lane groups.\n"
    );
    // The shared work is done once per step for a thread's lockstep chunk of lane groups.
    let (w64, w32) = (chunk_width(Precision::F64, simd), chunk_width(Precision::F32, simd));
    for (s, c) in scenarios.iter().zip(&counts) {
        say!(
            "- {} ({}): {:.0} per arm ({:.0} divisions, {:.0} square roots; {:.0} in the statistics, with {:.0} ÷ and {:.0} √) + {:.0} shared per step: {:.0} per arm-step in chunks of {w64} f64 arms, {:.0} of {w32} f32 arms",
            s.name(),
            s.kind().name(),
            c.per_arm,
            c.divisions,
            c.square_roots,
            c.statistics,
            c.statistics_divisions,
            c.statistics_square_roots,
            c.shared_per_step,
            c.per_arm_step(w64),
            c.per_arm_step(w32)
        );
        say!("  - of one arm's own work: the control law {:.0} and the plant {:.0} (3 per step each; 4 plants for the corrective law), the monitoring {:.0} (1 per step)", c.control, c.plant, c.monitoring);
    }
    say!();
    Ok(counts.iter().map(|c| [c.per_arm_step(w64), c.per_arm_step(w32)]).collect())
}

/// The Arm-steps per second section: every backend at 10^2, 10^3, … arms;
/// the best CPU median per scenario and precision (f64, f32).
fn rates_section(
    a: &BenchArgs,
    scenarios: &[Scenario; 2],
    gpus: &mut [(Precision, GpuRunner)],
    all: &rayon::ThreadPool,
    progress: &AtomicU64,
) -> Result<[[f64; 2]; 2]> {
    say!("## Arm-steps per second\n");
    say!("| controller | arms | CPU f64 | CPU f32 | GPU f32 | GPU f64 |\n|---|---|---|---|---|---|");
    // Best median per scenario and CPU precision (f64, f32).
    let mut best_cpu = [[0.0f64; 2]; 2];
    for (ci, s) in scenarios.iter().enumerate() {
        let s = s.clone().with_overrides(None, Some(s.dt() * a.steps as f64)).map_err(|e| anyhow::anyhow!("{e}"))?;
        for (gp, g) in gpus.iter_mut() {
            // Warm-up: the driver compiles the kernel on first use.
            let warm = bench_arms(&s, 64);
            g.run_batch(&s, 0, &warm, progress)?;
            let _ = gp;
        }
        let mut n = 100u64;
        while n <= a.max_arms {
            let arms = bench_arms(&s, n);
            let work = (n * a.steps) as f64;
            let mut cells = Vec::new();
            for p in [Precision::F64, Precision::F32] {
                let m = all.install(|| {
                    arm_steps_per_second(work, a.repeats, || {
                        CpuRunner::new(p).run_batch(&s, 0, &arms, progress).unwrap_or_else(|e| match e {});
                    })
                });
                let pi = usize::from(p == Precision::F32);
                best_cpu[ci][pi] = best_cpu[ci][pi].max(m.median);
                cells.push(fmt(&m));
            }
            cells.extend(gpu_cells(gpus, &s, &arms, work, a.repeats, progress)?);
            say!("| {} | {n} | {} |", s.kind().name(), cells.join(" | "));
            n *= 10;
        }
    }
    say!();
    Ok(best_cpu)
}

/// The Thread scaling section: `arms` of `s` on 1, 2, 4, … and `cores`
/// threads.
fn thread_scaling_section(
    a: &BenchArgs,
    s: &Scenario,
    arms: &[crate::montecarlo::sampling::ArmSample],
    cores: usize,
    progress: &AtomicU64,
) -> Result<()> {
    let n = arms.len() as u64;
    say!("## Thread scaling (robust, CPU, {n} arms)\n\n| threads | f64 arm-steps/s | f32 arm-steps/s |\n|---|---|---|");
    let mut one = [0.0; 2];
    let counts: Vec<usize> = std::iter::successors(Some(1usize), |t| Some(t * 2)).take_while(|t| *t < cores).chain([cores]).collect();
    for t in counts {
        let mut cells = Vec::new();
        for (pi, p) in [Precision::F64, Precision::F32].into_iter().enumerate() {
            let m = pool(t)?.install(|| {
                arm_steps_per_second((n * a.steps) as f64, a.repeats, || {
                    CpuRunner::new(p).run_batch(s, 0, arms, progress).unwrap_or_else(|e| match e {});
                })
            });
            if t == 1 {
                one[pi] = m.median;
            }
            cells.push(format!("{} (×{:.2})", fmt(&m), m.median / one[pi]));
        }
        say!("| {t} | {} |", cells.join(" | "));
    }
    say!();
    Ok(())
}

/// The SIMD paths section: every SIMD path of this CPU on the same arms,
/// repeats interleaved so that a noisy neighbour slows each path alike.
fn simd_section(
    a: &BenchArgs,
    s: &Scenario,
    arms: &[crate::montecarlo::sampling::ArmSample],
    cores: usize,
    all: &rayon::ThreadPool,
    progress: &AtomicU64,
) -> Result<()> {
    let n = arms.len() as u64;
    let paths = crate::numeric::SimdPath::available();
    say!("## SIMD paths (robust, CPU, {cores} threads, {n} arms, runs interleaved)\n");
    say!("| path | f64 arm-steps/s | f32 arm-steps/s |\n|---|---|---|");
    let mut runs = vec![[Vec::new(), Vec::new()]; paths.len()];
    for _ in 0..a.repeats {
        for (k, path) in paths.iter().enumerate() {
            for (pi, p) in [Precision::F64, Precision::F32].into_iter().enumerate() {
                let m = all.install(|| {
                    arm_steps_per_second((n * a.steps) as f64, 1, || {
                        CpuRunner { precision: p, simd: *path }.run_batch(s, 0, arms, progress).unwrap_or_else(|e| match e {});
                    })
                });
                runs[k][pi].push(m.median);
            }
        }
    }
    let scalar = [Measured::of(runs[0][0].clone()).median, Measured::of(runs[0][1].clone()).median];
    for (path, r) in paths.iter().zip(&runs) {
        let cell = |pi: usize| {
            let m = Measured::of(r[pi].clone());
            format!("{} (×{:.2} of scalar)", fmt(&m), m.median / scalar[pi])
        };
        say!("| {} | {} | {} |", path.name(), cell(0), cell(1));
    }
    say!();
    Ok(())
}

/// The Fraction of peak section: each scenario's best CPU rate in GFLOP/s
/// against the FMA peaks (f64, f32).
fn fraction_section(
    scenarios: &[Scenario; 2],
    flops: &[[f64; 2]],
    best_cpu: &[[f64; 2]; 2],
    peaks: (f64, f64),
    cores: usize,
) -> Result<()> {
    say!("## Fraction of peak (CPU, {cores} threads, best median above)\n");
    for (ci, s) in scenarios.iter().enumerate() {
        for (pi, (name, peak)) in [("f64", peaks.0), ("f32", peaks.1)].into_iter().enumerate() {
            let gflops = flops[ci][pi] * best_cpu[ci][pi] / 1e9;
            say!("- {} {name}: {gflops:.2} GFLOP/s = {:.1}% of the {name} FMA peak ({peak:.1} GFLOP/s)", s.name(), 100.0 * gflops / peak);
        }
    }
    say!();
    Ok(())
}

fn bench(a: &BenchArgs, scenarios: &[Scenario; 2]) -> Result<ExitCode> {
    let progress = AtomicU64::new(0);
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    header(a, cores)?;
    // First, while this process is small: a forked child's peak memory
    // counts the parent's pages until it execs.
    if !a.no_memory && !a.gpu_only && !a.n_link_only && a.forward_dynamics.is_none() {
        memory_section(&scenarios[0])?;
    }
    if a.gpu_only {
        return gpu_only(a, scenarios, &progress);
    }
    if let Some(states) = a.forward_dynamics {
        forward_dynamics_section(a, cores, states)?;
        return Ok(ExitCode::SUCCESS);
    }
    if a.n_link_only {
        return n_link_only(a, cores);
    }
    let peaks = peak_section(cores)?;
    let flops = flops_section(scenarios)?;
    let mut gpus: Vec<(Precision, GpuRunner)> = if a.no_gpu { Vec::new() } else { open_gpus(a)? };
    let all = pool(cores)?;
    let best_cpu = rates_section(a, scenarios, &mut gpus, &all, &progress)?;
    let s = scenarios[0].clone().with_overrides(None, Some(scenarios[0].dt() * a.steps as f64)).map_err(|e| anyhow::anyhow!("{e}"))?;
    let arms = bench_arms(&s, a.max_arms.min(10_000));
    thread_scaling_section(a, &s, &arms, cores, &progress)?;
    simd_section(a, &s, &arms, cores, &all, &progress)?;
    fraction_section(scenarios, &flops, &best_cpu, peaks, cores)?;
    chain_section(a, cores, Some(best_cpu[0][0]))?;
    Ok(ExitCode::SUCCESS)
}

/// Batched forward dynamics of the 6-axis Puma 560 (nominal arm, armature
/// J_m N² on M's diagonal) at `states` states drawn uniformly in q ∈ [−π,
/// π], q̇ ∈ [−2, 2] rad/s, τ ∈ [−50, 50] N·m (a fixed seed): q̈ per second
/// by the ABA and by the CRBA with an LDLᵀ solve, on the CPU's f64 lanes,
/// one thread and every thread.
fn forward_dynamics_section(a: &BenchArgs, cores: usize, states: usize) -> Result<()> {
    use crate::plant::chain::{ChainArm, MAX_JOINTS};
    use crate::sim::batch_dynamics::{forward_dynamics_batch, ForwardDynamics, JointState};
    let spec = crate::scenario::arm::builtin("puma560").context("the built-in Puma 560")?;
    let arm = ChainArm::from_spec(&spec);
    let n = spec.links.len();
    let batch: Vec<JointState> = (0..states)
        .map(|k| {
            let stream = crate::montecarlo::sampling::ArmStream::new(7, k as u64);
            let v = |quantity: usize, half_width: f64| -> [f64; MAX_JOINTS] {
                std::array::from_fn(
                    |j| if j < n { half_width * (2.0 * stream.uniform((quantity * MAX_JOINTS + j) as u32) - 1.0) } else { 0.0 },
                )
            };
            JointState { q: v(0, std::f64::consts::PI), qd: v(1, 2.0), tau: v(2, 50.0) }
        })
        .collect();
    let simd = crate::numeric::SimdPath::current();
    say!("## Batched forward dynamics (6-axis Puma 560, {states} random states, CPU f64 on `{}` lanes)\n", simd.name());
    say!("| algorithm | 1 thread: q̈/s | {cores} threads: q̈/s |\n|---|---|---|");
    for (label, algorithm) in [("ABA (Featherstone Table 7.1)", ForwardDynamics::Aba), ("CRBA + RNEA bias + LDLᵀ", ForwardDynamics::Crba)]
    {
        let mut cells = Vec::new();
        for threads in [1, cores] {
            let p = pool(threads)?;
            let m = arm_steps_per_second(states as f64, a.repeats, || {
                std::hint::black_box(p.install(|| forward_dynamics_batch(simd, &arm, algorithm, &batch)));
            });
            cells.push(fmt(&m));
        }
        say!("| {label} | {} | {} |", cells[0], cells[1]);
    }
    say!();
    Ok(())
}

/// `--n-link-only`: the n-link section, with the paper arm's robust sweep
/// on the same 64-arm batches as its peer in the same run.
fn n_link_only(a: &BenchArgs, cores: usize) -> Result<ExitCode> {
    let s = super::scenarios::load("mc_robust_box50")?;
    let s = s.clone().with_overrides(None, Some(s.dt() * a.steps as f64)).map_err(|e| anyhow::anyhow!("{e}"))?;
    let arms = bench_arms(&s, 64);
    let progress = AtomicU64::new(0);
    let all = pool(cores)?;
    let m = all.install(|| {
        arm_steps_per_second((64 * a.steps) as f64, a.repeats, || {
            CpuRunner::new(Precision::F64).run_batch(&s, 0, &arms, &progress).unwrap_or_else(|e| match e {});
        })
    });
    chain_section(a, cores, Some(m.median))?;
    Ok(ExitCode::SUCCESS)
}

/// The n-link section: `mc_puma560_box30`'s robust controller with full
/// monitoring on the 6-axis Puma and on its first three axes, 256 sampled
/// arms of `steps` steps, CPU f64 lanes on one thread and every thread, and
/// (without `--no-gpu`) the n-link kernel in f32 and f64 on the same arms,
/// each timed after a first run that compiles it; beside the paper arm's
/// best rate of this same run.
fn chain_section(a: &BenchArgs, cores: usize, paper_robust_f64: Option<f64>) -> Result<()> {
    use crate::gpu::ChainGpu;
    use crate::montecarlo::chain::{run_chain_sweep, ChainRunner};
    use crate::scenario::chain::ChainScenario;
    let text = super::scenarios::BUILTIN_SCENARIOS.iter().find(|(n, _)| *n == "mc_puma560_box30").map(|(_, t)| *t).context("built-in")?;
    let three_axis: String = text
        .replace("builtin = \"puma560\"", "builtin = \"puma560_3axis\"")
        .lines()
        .filter(|l| !["joint4", "joint5", "joint6"].iter().any(|j| l.starts_with(j)))
        .collect::<Vec<_>>()
        .join("\n");
    let simd = crate::numeric::SimdPath::current();
    let mut kernels: Vec<(Precision, ChainGpu)> = Vec::new();
    if !a.no_gpu {
        for p in [Precision::F32, Precision::F64] {
            match Gpu::open(a.adapter.as_deref(), p) {
                Ok(g) => kernels.push((p, ChainGpu::new(g, DispatchSettings::default()))),
                Err(e) => say!("n-link kernel, GPU {}: not measured — {e}\n", p.name()),
            }
        }
    }
    let arms = 256u64;
    say!("## n-link arms (robust controller with full monitoring, {arms} arms)\n");
    if let Some((_, g)) = kernels.first() {
        say!("CPU f64 on `{}` lanes; GPU: {}.\n", simd.name(), g.adapter());
    }
    say!("| arm | joints | CPU f64, 1 thread: arm-steps/s | CPU f64, {cores} threads | GPU f32 | GPU f64 |\n|---|---|---|---|---|---|");
    for (label, scenario_text) in [("puma560_3axis", three_axis.as_str()), ("puma560", text)] {
        let s = ChainScenario::parse(scenario_text, label, None).map_err(|e| anyhow::anyhow!("{e}"))?;
        let s = s.clone().with_overrides(None, Some(s.dt() * a.steps as f64)).map_err(|e| anyhow::anyhow!("{e}"))?;
        let work = (arms * a.steps) as f64;
        let progress = AtomicU64::new(0);
        let mut cells = Vec::new();
        for threads in [1, cores] {
            let p = pool(threads)?;
            let m = arm_steps_per_second(work, a.repeats, || {
                p.install(|| run_chain_sweep(&s, 1, arms, 0..arms, simd, &progress));
            });
            cells.push(fmt(&m));
        }
        for want in [Precision::F32, Precision::F64] {
            let Some((_, g)) = kernels.iter_mut().find(|(p, _)| *p == want) else {
                cells.push("–".into());
                continue;
            };
            // The first run compiles the kernel (minutes on lavapipe at six joints).
            let mut failed = g.run_range(&s, 1, arms, 0..arms, &progress).err();
            let m = arm_steps_per_second(work, a.repeats, || {
                if let Err(e) = g.run_range(&s, 1, arms, 0..arms, &progress) {
                    failed = Some(e);
                }
            });
            cells.push(match failed {
                Some(e) => format!("failed: {e}"),
                None => fmt(&m),
            });
        }
        say!("| {label} | {} | {} |", s.joints(), cells.join(" | "));
    }
    if let Some(paper) = paper_robust_f64 {
        say!("\nThe paper's two-link arm, robust (`mc_robust_box50`), CPU f64, {cores} threads, in this run: {paper:.3e} arm-steps/s.");
    }
    say!();
    Ok(())
}

fn open_gpus(a: &BenchArgs) -> Result<Vec<(Precision, GpuRunner)>> {
    let mut gpus = Vec::new();
    for p in [Precision::F32, Precision::F64] {
        match Gpu::open(a.adapter.as_deref(), p) {
            Ok(g) => gpus.push((p, GpuRunner { gpu: g, settings: DispatchSettings::default() })),
            Err(e) => say!("GPU {}: not measured — {e}\n", p.name()),
        }
    }
    if let Some((_, g)) = gpus.first() {
        say!("GPU adapter: {} ({}, {} {}).\n", g.gpu.adapter.name, g.gpu.adapter.backend, g.gpu.adapter.driver, g.gpu.adapter.driver_info);
    }
    Ok(gpus)
}

/// `--gpu-only`: arm-steps per second of the GPU backends alone, up to
/// `--max-arms` (a large GPU needs 10^6 and more arms to fill).
fn gpu_only(a: &BenchArgs, scenarios: &[Scenario; 2], progress: &AtomicU64) -> Result<ExitCode> {
    let mut gpus = open_gpus(a)?;
    if gpus.is_empty() {
        return usage("--gpu-only: no GPU adapter opened (see above and `rled adapters`)");
    }
    say!("## Arm-steps per second (GPU)\n");
    say!("| controller | arms | GPU f32 | GPU f64 |\n|---|---|---|---|");
    for s in scenarios {
        let s = s.clone().with_overrides(None, Some(s.dt() * a.steps as f64)).map_err(|e| anyhow::anyhow!("{e}"))?;
        for (_, g) in gpus.iter_mut() {
            g.run_batch(&s, 0, &bench_arms(&s, 64), progress)?;
        }
        let mut n = 100u64;
        while n <= a.max_arms {
            let cells = gpu_cells(&mut gpus, &s, &bench_arms(&s, n), (n * a.steps) as f64, a.repeats, progress)?;
            say!("| {} | {n} | {} |", s.kind().name(), cells.join(" | "));
            n *= 10;
        }
    }
    say!();
    Ok(ExitCode::SUCCESS)
}

/// The GPU f32 and f64 cells of a row of the table: arm-steps per second
/// of `arms` on each opened GPU backend ("–" where it did not open).
fn gpu_cells(
    gpus: &mut [(Precision, GpuRunner)],
    s: &Scenario,
    arms: &[crate::montecarlo::sampling::ArmSample],
    work: f64,
    repeats: usize,
    progress: &AtomicU64,
) -> Result<Vec<String>> {
    let mut cells = Vec::new();
    for want in [Precision::F32, Precision::F64] {
        match gpus.iter_mut().find(|(p, _)| *p == want) {
            Some((_, g)) => {
                let mut err = None;
                let m = arm_steps_per_second(work, repeats, || {
                    if let Err(e) = g.run_batch(s, 0, arms, progress) {
                        err = Some(e);
                    }
                });
                if let Some(e) = err {
                    return Err(e.into());
                }
                cells.push(fmt(&m));
            }
            None => cells.push("–".into()),
        }
    }
    Ok(cells)
}
