//! The WGSL kernel on a real adapter (Mesa's lavapipe in CI) against its CPU
//! twin: both controllers, both precisions, a small sweep. Where no adapter
//! exists these tests print that they were skipped and why; with
//! `RLED_REQUIRE_GPU=1` (set by `.ci/run`, which installs lavapipe) a missing
//! adapter is a failure instead.

mod common;

use common::{edited, parse};
use rled::gpu::{DispatchSettings, Gpu, GpuRunner};
use rled::sampling::{ArmSample, Sampler};
use rled::scenario::Scenario;
use rled::sweep::{BatchRunner, CpuRunner, Precision};
use rled::validation::compare;
use std::sync::atomic::AtomicU64;

fn gpu_or_skip(test: &str, precision: Precision) -> Option<Gpu> {
    match Gpu::open(None, precision) {
        Ok(g) => Some(g),
        Err(e) => {
            if std::env::var("RLED_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("{test}: RLED_REQUIRE_GPU=1 but no usable adapter: {e}");
            }
            eprintln!("SKIPPED {test}: no usable GPU adapter ({e})");
            None
        }
    }
}

fn samples(s: &Scenario, n: u64) -> Vec<ArmSample> {
    let sampling = s.sampling.clone().unwrap();
    let sampler = Sampler::new(s, &sampling, 5, n);
    (0..n).map(|i| sampler.sample(i)).collect()
}

/// The robust scenario on a short horizon; `steps_per_dispatch` smaller than
/// the step count so the state crosses dispatch boundaries.
fn robust() -> Scenario {
    parse(&common::scenario_text("mc_robust_box50")).with_overrides(None, Some(0.3)).unwrap()
}

fn corrective(knows: bool) -> Scenario {
    let text = if knows {
        edited("mc_corrective_box50", &[("knows_disturbance = false", "knows_disturbance = true")])
    } else {
        common::scenario_text("mc_corrective_box50")
    };
    parse(&text).with_overrides(None, Some(0.5)).unwrap()
}

fn parity(test: &str, s: &Scenario, precision: Precision, tolerance: f64) {
    let Some(gpu) = gpu_or_skip(test, precision) else { return };
    let arms = samples(s, 24);
    let progress = AtomicU64::new(0);
    let cpu = CpuRunner::new(precision).run_batch(s, 0, &arms, &progress).unwrap();
    let mut runner = GpuRunner { gpu, settings: DispatchSettings { steps_per_dispatch: 1500, ..Default::default() } };
    let gpu = runner.run_batch(s, 0, &arms, &progress).unwrap();
    let cmp = compare(&cpu, &gpu);
    assert!(cmp.status_mismatches.is_empty(), "{test}: diverged status differs on {:?}", cmp.status_mismatches);
    for c in &cmp.columns {
        assert!(c.max <= tolerance, "{test}: {} differs by {:e} (arm {}) > {tolerance:e}", c.column, c.max, c.worst_arm);
    }
    // Same arms, same indices, same theory.
    for (a, b) in cpu.iter().zip(&gpu) {
        assert_eq!(a.sample, b.sample);
        assert_eq!(a.theory, b.theory);
    }
}

#[test]
fn robust_f64_kernel_matches_the_cpu_reference() {
    parity("robust_f64", &robust(), Precision::F64, 1e-9);
}

#[test]
fn robust_f64_kernel_with_the_polynomial_rho_l_matches_the_cpu_reference() {
    // The other ρ_L form of SPEC §5: a different pipeline constant, so a
    // different compiled kernel.
    let text = edited("mc_robust_box50", &[(r#"rho_l = { form = "box" }"#, r#"rho_l = { form = "poly", zeta = [5.0, 20.0, 10.0] }"#)]);
    parity("robust_f64_rho_l_poly", &parse(&text).with_overrides(None, Some(0.3)).unwrap(), Precision::F64, 1e-9);
}

#[test]
fn robust_f32_kernel_matches_the_cpu_f32_twin() {
    parity("robust_f32", &robust(), Precision::F32, 1e-2);
}

#[test]
fn corrective_f64_kernel_matches_the_cpu_reference() {
    parity("corrective_f64", &corrective(false), Precision::F64, 1e-9);
    parity("corrective_f64_knows_disturbance", &corrective(true), Precision::F64, 1e-9);
}

#[test]
fn corrective_f32_kernel_matches_the_cpu_f32_twin() {
    parity("corrective_f32", &corrective(false), Precision::F32, 1e-3);
}

#[test]
fn diverging_arms_agree_between_gpu_and_cpu() {
    // dt = 2e-3 makes the exact-model loop unstable for small inductances.
    let s = parse(&common::scenario_text("mc_corrective_box50")).with_overrides(Some(2e-3), Some(3.0)).unwrap();
    let Some(gpu) = gpu_or_skip("diverging", Precision::F64) else { return };
    let arms = samples(&s, 24);
    let progress = AtomicU64::new(0);
    let cpu = CpuRunner::new(Precision::F64).run_batch(&s, 0, &arms, &progress).unwrap();
    let gpu = GpuRunner { gpu, settings: DispatchSettings { steps_per_dispatch: 300, ..Default::default() } }
        .run_batch(&s, 0, &arms, &progress)
        .unwrap();
    let diverged = cpu.iter().filter(|r| r.stats().is_none()).count();
    assert!(diverged > 0 && diverged < arms.len(), "{diverged} diverged");
    for (a, b) in cpu.iter().zip(&gpu) {
        assert_eq!(a.outcome.clone_status(), b.outcome.clone_status(), "arm {}", a.sample.index);
    }
}

trait Status {
    fn clone_status(&self) -> Option<u64>;
}

impl<S> Status for rled::integration::Outcome<S> {
    /// None when ok, the divergence step otherwise.
    fn clone_status(&self) -> Option<u64> {
        match self {
            rled::integration::Outcome::Ok(_) => None,
            rled::integration::Outcome::Diverged { step } => Some(*step),
        }
    }
}

/// The trap the f64 kernel avoids: Vulkan defines sin/cos/tanh/exp only for
/// 16/32-bit floats, and lavapipe returns NaN for f64. The kernel's own
/// r_sin/r_cos/r_exp/r_tanh must agree with their CPU twins to rounding:
/// within 2 ε of max(|f|, 1). (The CPU twins evaluate the polynomials with
/// fused multiply-adds; the kernel writes a·b + c, because Vulkan does not
/// promise `fma` fused: with it, lavapipe's f64 sin was 22 ε off.)
#[test]
fn f64_math_on_the_gpu_matches_soft_math_and_builtins_are_nan() {
    let Some(gpu) = gpu_or_skip("f64_math", Precision::F64) else { return };
    let inputs: Vec<f64> = (0..256).map(|i| -40.0 + i as f64 * 0.3137).collect();
    let out = rled::gpu::probe_f64_math(&gpu, &inputs).unwrap();
    let mut worst = [0.0f64; 4];
    for (k, x) in inputs.iter().enumerate() {
        let ours =
            [rled::soft_math::soft_sin(*x), rled::soft_math::soft_cos(*x), rled::soft_math::soft_exp(*x), rled::soft_math::soft_tanh(*x)];
        for (j, want) in ours.iter().enumerate() {
            let got = out.ours[k][j];
            let ulps = (got - want).abs() / (f64::EPSILON * want.abs().max(1.0));
            worst[j] = worst[j].max(ulps);
        }
    }
    eprintln!("GPU against CPU, in ε of max(|f|, 1), for sin cos exp tanh: {worst:?}");
    assert!(worst.iter().all(|w| *w <= 2.0), "GPU against CPU, in ε of max(|f|, 1), for sin cos exp tanh: {worst:?}");
    // What the builtin does on this adapter: on lavapipe, NaN or denormal garbage.
    let wrong = out.builtin_sin.iter().zip(&inputs).filter(|(b, x)| !((**b - x.sin()).abs() < 1e-6)).count();
    eprintln!("builtin sin on f64 ({}): {wrong} of {} results wrong (NaN or off by > 1e-6)", gpu.adapter.name, inputs.len());
    if gpu.adapter.name.contains("llvmpipe") {
        assert!(
            wrong > inputs.len() * 9 / 10,
            "lavapipe's f64 sin was expected to be broken; if it is fixed, docs/validation.md needs updating"
        );
    }
}

#[test]
fn cli_gpu_backend_without_an_adapter_explains_how_to_get_one() {
    // No adapter for a backend this build does not include.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rled"))
        .args(["sweep", "--backend", "gpu", "--arms", "2", "--t-end", "0.1", "--out"])
        .arg(std::env::temp_dir().join(format!("rled-noadapter-{}.arrow", std::process::id())))
        .env("WGPU_BACKEND", "dx12")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("mesa-vulkan-drivers") && err.contains("--backend cpu"), "{err}");
}
