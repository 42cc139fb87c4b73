//! `rled validate`: the same arms on CPU f64 (the reference), CPU f32,
//! GPU f32 and GPU f64, compared statistic by statistic.

use super::args::ValidateArgs;
use super::output::{error, print};
use super::usage;
use crate::gpu::{DispatchSettings, Gpu, GpuRunner};
use crate::montecarlo::sampling::{ArmSample, Sampler};
use crate::montecarlo::sweep::{ArmRecord, BatchRunner, CpuRunner};
use crate::montecarlo::validation::{compare, marginal_arms, CHECKS};
use crate::sim::{Precision, STATISTICS};
use anyhow::Result;
use std::process::ExitCode;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

pub(super) fn run(a: ValidateArgs) -> Result<ExitCode> {
    if a.arms == 0 || a.arms > 1 << 20 {
        return usage(format!("--arms must be between 1 and 2^20, got {}", a.arms));
    }
    let gpu_options = a.gpu.checked()?;
    let scenario = a.horizon.load_sweep(&a.scenario)?;
    let sampling = scenario.sampling().expect("load_sweep checks it");
    let seed = a.seed.unwrap_or(sampling.seed);
    let sampler = Sampler::new(&scenario, sampling, seed, a.arms);
    let samples: Vec<ArmSample> = (0..a.arms).map(|i| sampler.sample(i)).collect();
    let progress = AtomicU64::new(0);
    let mut out = format!(
        "validate {}: {} arms, {} controller, dt = {} s, T = {} s, {} steps\n",
        scenario.name(),
        a.arms,
        scenario.kind().name(),
        scenario.dt(),
        scenario.t_end(),
        scenario.integration().steps
    );
    let mut runs: Vec<(&str, Vec<ArmRecord>, f64)> = Vec::new();
    for (name, p) in [("cpu-f64", Precision::F64), ("cpu-f32", Precision::F32)] {
        let t0 = Instant::now();
        let r = CpuRunner::new(p).run_batch(&scenario, 0, &samples, &progress).unwrap_or_else(|e| match e {});
        runs.push((name, r, t0.elapsed().as_secs_f64()));
    }
    let mut skipped = Vec::new();
    for (name, p) in [("gpu-f32", Precision::F32), ("gpu-f64", Precision::F64)] {
        if scenario.drive().is_some() {
            out += &format!("{name}: SKIPPED — the scenario's [drive] runs on the CPU only so far (docs/drive.md)\n");
            skipped.push(name);
            continue;
        }
        match Gpu::select(&gpu_options.selection(), p) {
            Ok(gpu) => {
                out += &format!(
                    "{name}: {} ({}, {} {})\n",
                    gpu.adapter.name, gpu.adapter.backend, gpu.adapter.driver, gpu.adapter.driver_info
                );
                let settings = DispatchSettings { steps_per_dispatch: gpu_options.steps_per_dispatch, ..Default::default() };
                let mut runner = GpuRunner { gpu, settings };
                let t0 = Instant::now();
                let r = runner.run_batch(&scenario, 0, &samples, &progress)?;
                runs.push((name, r, t0.elapsed().as_secs_f64()));
            }
            Err(e) => {
                out += &format!("{name}: SKIPPED — {e}\n");
                skipped.push(name);
            }
        }
    }
    let steps = scenario.integration().steps as f64 * a.arms as f64;
    for (name, _, secs) in &runs {
        out += &format!("  {name}: {secs:.2} s, {:.3e} arm-steps/s\n", steps / secs);
    }
    let get = |n: &str| runs.iter().find(|r| r.0 == n).map(|r| &r.1);
    let mut failed = false;
    for check in CHECKS {
        let (Some(run), Some(reference)) = (get(check.run), get(check.against)) else { continue };
        let cmp = compare(reference, run);
        let exceeded = check.exceeded(&cmp);
        let verdict = exceeded.is_empty();
        out += &format!("\n{} against {}: {}\n", check.run, check.against, if verdict { "ok" } else { "EXCEEDED" });
        out += &format!("  {:<24} {:>12} {:>12} {:>10} {:>10}\n", "statistic", "max", "median", "worst arm", "tolerance");
        for (c, s) in cmp.columns.iter().zip(&STATISTICS) {
            let tol = check.tolerance_of(s.class).map_or("(reported)".to_string(), |t| format!("{t:e}"));
            let mark = if exceeded.iter().any(|e| e.0 == c.column) { "  EXCEEDED" } else { "" };
            out += &format!("  {:<24} {:>12.3e} {:>12.3e} {:>10} {:>10}{mark}\n", c.column, c.max, c.median, c.worst_arm, tol);
        }
        failed |= !verdict;
        if !cmp.status_mismatches.is_empty() {
            let marginal = marginal_arms(&scenario, &samples, &cmp.status_mismatches).map_err(|e| anyhow::anyhow!("{e}"))?;
            let real: Vec<u64> = cmp.status_mismatches.iter().copied().filter(|i| !marginal.contains(i)).collect();
            out += &format!(
                "  diverged status differs on arms {:?}; marginal (the CPU reference's status changes under dt/2): {marginal:?}\n",
                cmp.status_mismatches
            );
            if !real.is_empty() {
                out += &format!("  status mismatch on non-marginal arms {real:?}: FAILED\n");
                failed = true;
            }
        }
    }
    if !skipped.is_empty() {
        let why = if scenario.drive().is_some() { "the drive runs on the CPU only" } else { "no usable adapter" };
        out += &format!("\nnot checked ({why}): {}\n", skipped.join(", "));
    }
    print(&out)?;
    if failed {
        error("rled: validation FAILED: a backend differs from the CPU f64 reference beyond tolerance");
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
