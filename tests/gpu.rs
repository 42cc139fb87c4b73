//! The WGSL kernel on a real adapter (Mesa's lavapipe in CI) against its CPU
//! twin: both controllers, both precisions, a small sweep. Without an
//! adapter with f64 these tests are reported as ignored, with the reason;
//! with `RLED_REQUIRE_GPU=1` (set by `.ci/run`, which installs lavapipe)
//! they fail instead.

mod common;

use common::{edited, parse};
use rled::Precision;
use rled::Scenario;
use rled::{compare, CHECKS};
use rled::{ArmSample, Sampler};
use rled::{BatchRunner, CpuRunner};
use rled::{DispatchSettings, Gpu, GpuRunner};
use std::sync::atomic::AtomicU64;

fn main() -> std::process::ExitCode {
    // SAFETY: before the harness starts its threads.
    unsafe { rled::internals::quiet_vulkan_loader() };
    let missing = Gpu::open(None, Precision::F64).err().map(|e| format!("no usable GPU adapter with f64 ({e})"));
    common::run_requiring(
        missing,
        "RLED_REQUIRE_GPU",
        vec![
            ("robust_f64_kernel_matches_the_cpu_reference", robust_f64_kernel_matches_the_cpu_reference),
            (
                "robust_f64_kernel_with_the_polynomial_rho_l_matches_the_cpu_reference",
                robust_f64_kernel_with_the_polynomial_rho_l_matches_the_cpu_reference,
            ),
            ("robust_f32_kernel_matches_the_cpu_f32_twin", robust_f32_kernel_matches_the_cpu_f32_twin),
            ("corrective_f64_kernel_matches_the_cpu_reference", corrective_f64_kernel_matches_the_cpu_reference),
            ("corrective_f32_kernel_matches_the_cpu_f32_twin", corrective_f32_kernel_matches_the_cpu_f32_twin),
            ("diverging_arms_agree_between_gpu_and_cpu", diverging_arms_agree_between_gpu_and_cpu),
            ("dispatch_boundaries_change_no_bit", dispatch_boundaries_change_no_bit),
            ("a_design_sweep_on_the_gpu_matches_the_cpu", a_design_sweep_on_the_gpu_matches_the_cpu),
            ("the_box_and_the_margin_on_the_gpu_match_the_cpu", the_box_and_the_margin_on_the_gpu_match_the_cpu),
            ("f64_math_on_the_gpu_matches_soft_math_and_builtins_are_nan", f64_math_on_the_gpu_matches_soft_math_and_builtins_are_nan),
            ("adapters_list_the_uniform_binding_the_kernel_needs", adapters_list_the_uniform_binding_the_kernel_needs),
        ],
    )
}

fn open(precision: Precision) -> Gpu {
    Gpu::open(None, precision).unwrap_or_else(|e| panic!("{e}"))
}

fn samples(s: &Scenario, n: u64) -> Vec<ArmSample> {
    let sampling = s.sampling().cloned().unwrap();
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

/// The GPU against the CPU in the same precision, within the tolerances
/// `rled validate` holds that pair to (per class of statistic).
fn parity(test: &str, s: &Scenario, precision: Precision) -> rled::Comparison {
    let check =
        CHECKS.iter().find(|c| c.against == format!("cpu-{}", precision.name()) && c.run == format!("gpu-{}", precision.name())).unwrap();
    let gpu = open(precision);
    let arms = samples(s, 24);
    let progress = AtomicU64::new(0);
    let cpu = CpuRunner::new(precision).run_batch(s, 0, &arms, &progress).unwrap();
    let mut runner = GpuRunner { gpu, settings: DispatchSettings { steps_per_dispatch: 1500, ..Default::default() } };
    let gpu = runner.run_batch(s, 0, &arms, &progress).unwrap();
    let cmp = compare(&cpu, &gpu);
    assert!(cmp.status_mismatches.is_empty(), "{test}: diverged status differs on {:?}", cmp.status_mismatches);
    let exceeded = check.exceeded(&cmp);
    assert!(exceeded.is_empty(), "{test}: (statistic, difference, tolerance) beyond tolerance: {exceeded:?}");
    // Same arms, same indices, same theory.
    for (a, b) in cpu.iter().zip(&gpu) {
        assert_eq!(a.sample, b.sample);
        assert_eq!(a.theory, b.theory);
    }
    cmp
}

/// `rled sweep --design … --backend gpu` against the CPU: every design's
/// batches reach the kernel with that design's constants and index, row by
/// row. (The designs are
/// converged at this dt: on one that is not, such as ρ_E = 80 V with
/// ε_L = 0.3, the numerical chatter amplifies rounding to 1e-4 between any
/// two implementations, and `--check-dt` says so.)
fn a_design_sweep_on_the_gpu_matches_the_cpu() -> Result<(), String> {
    use rled::ResultsFile;
    let d = common::TempDir::new("gpu-design");
    let mut files = Vec::new();
    for backend in ["cpu", "gpu"] {
        let out = d.join(format!("{backend}.arrow"));
        let args = ["sweep", "mc_robust_box50", "--arms", "4", "--t-end", "0.2", "--check-dt", "0", "-q", "--precision", "f64"];
        let design = ["--design", "eps_l=0.5,2", "--design", "zeta_e0=30,40", "--backend", backend, "--force", "--out"];
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_rled")).args(args).args(design).arg(&out).output().unwrap();
        assert!(o.status.success(), "{backend}: {}", String::from_utf8_lossy(&o.stderr));
        files.push(ResultsFile::read(&out).unwrap());
    }
    let (cpu, gpu) = (&files[0], &files[1]);
    // The GPU's design column is the kernel's (the config's design, written
    // into each arm's state and read back), row for row the CPU's.
    let designs = [cpu, gpu].map(|f| f.u64_column("design").expect("a design column"));
    assert_eq!(designs[0], (0..16).map(|row| row / 4).collect::<Vec<u64>>(), "the CPU's rows are design-major");
    assert_eq!(designs[1], designs[0], "the GPU's design column");
    let mut compared = 0;
    for field in cpu.schema.fields() {
        let (Some(a), Some(b)) = (cpu.f64_column(field.name()), gpu.f64_column(field.name())) else { continue };
        assert_eq!(a.len(), 16, "four designs of four arms");
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            // The loosest of the f64 tolerances of docs/validation.md.
            let close = x.to_bits() == y.to_bits() || (x - y).abs() <= 1e-7 * x.abs().max(y.abs()).max(1e-300);
            assert!(close, "{} row {i}: cpu {x} gpu {y}", field.name());
        }
        compared += 1;
    }
    assert!(compared > 40, "only {compared} columns compared");
    let _ = std::fs::remove_dir_all(&d);
    Ok(())
}

/// The box's design axis on the GPU: each design's own box (its ρ_L
/// constants, k̲, theory) and arms, as the CPU has them; and a margin
/// search on the GPU brackets a known margin where the CPU does.
fn the_box_and_the_margin_on_the_gpu_match_the_cpu() -> Result<(), String> {
    use rled::ResultsFile;
    let d = common::TempDir::new("gpu-box");
    let rled = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_rled")).args(args).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        o
    };
    let mut files = Vec::new();
    for backend in ["cpu", "gpu"] {
        let out = d.join(format!("{backend}.arrow"));
        let out = out.to_str().unwrap();
        rled(&[
            "sweep",
            "mc_robust_box50",
            "--arms",
            "4",
            "--t-end",
            "0.2",
            "--check-dt",
            "0",
            "-q",
            "--precision",
            "f64",
            "--design",
            "box_scale=0.6,1.3",
            "--backend",
            backend,
            "--out",
            out,
        ]);
        files.push(ResultsFile::read(std::path::Path::new(out)).unwrap());
    }
    let mut compared = 0;
    for field in files[0].schema.fields() {
        let (Some(a), Some(b)) = (files[0].f64_column(field.name()), files[1].f64_column(field.name())) else { continue };
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            let close = x.to_bits() == y.to_bits() || (x - y).abs() <= 1e-7 * x.abs().max(y.abs()).max(1e-300);
            assert!(close, "{} row {i}: cpu {x} gpu {y}", field.name());
        }
        compared += 1;
    }
    assert!(compared > 40, "only {compared} columns compared");
    let bracket = |backend: &str| {
        let out = d.join(format!("margin-{backend}.arrow"));
        let args = ["margin", "mc_robust_box50", "--spec", "p_m1>=0.3", "--budget", "32", "--t-end", "0.005", "--tolerance", "0.05"];
        rled(&[&args[..], &["--precision", "f64", "--backend", backend, "-q", "--no-plots", "--out", out.to_str().unwrap()]].concat());
        let m: serde_json::Value = serde_json::from_str(&ResultsFile::read(&out).unwrap().metadata["rled.margin"]).unwrap();
        (m["lower"].as_f64().unwrap(), m["upper"].as_f64().unwrap())
    };
    let (cpu, gpu) = (bracket("cpu"), bracket("gpu"));
    // The spec reads a sampled input only: the search sees the same
    // objectives on both backends, and so brackets the same way.
    assert_eq!(cpu, gpu);
    assert!(gpu.0 <= 1.4 && 1.4 < gpu.1, "{gpu:?}");
    let _ = std::fs::remove_dir_all(&d);
    Ok(())
}

fn robust_f64_kernel_matches_the_cpu_reference() -> Result<(), String> {
    let _ = parity("robust_f64", &robust(), Precision::F64);
    Ok(())
}

fn robust_f64_kernel_with_the_polynomial_rho_l_matches_the_cpu_reference() -> Result<(), String> {
    // The other ρ_L form of model.md §5: a different pipeline constant, so a
    // different compiled kernel.
    let text = edited("mc_robust_box50", &[(r#"rho_l = { form = "box" }"#, r#"rho_l = { form = "poly", zeta = [5.0, 20.0, 10.0] }"#)]);
    let _ = parity("robust_f64_rho_l_poly", &parse(&text).with_overrides(None, Some(0.3)).unwrap(), Precision::F64);
    Ok(())
}

fn robust_f32_kernel_matches_the_cpu_f32_twin() -> Result<(), String> {
    let _ = parity("robust_f32", &robust(), Precision::F32);
    Ok(())
}

fn corrective_f64_kernel_matches_the_cpu_reference() -> Result<(), String> {
    let _ = parity("corrective_f64", &corrective(false), Precision::F64);
    let _ = parity("corrective_f64_knows_disturbance", &corrective(true), Precision::F64);
    Ok(())
}

fn corrective_f32_kernel_matches_the_cpu_f32_twin() -> Result<(), String> {
    // The corrective law has no boundary layer to amplify rounding: closer still.
    let cmp = parity("corrective_f32", &corrective(false), Precision::F32);
    assert!(cmp.max() <= 1e-3, "corrective f32: {:e}", cmp.max());
    Ok(())
}

fn diverging_arms_agree_between_gpu_and_cpu() -> Result<(), String> {
    // dt = 2e-3 makes the exact-model loop unstable for small inductances.
    let s = parse(&common::scenario_text("mc_corrective_box50")).with_overrides(Some(2e-3), Some(3.0)).unwrap();
    let gpu = open(Precision::F64);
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
    Ok(())
}

/// A run cut into dispatches of 1500, 77 or all 12000 steps gives the same
/// bits: the state, the statistics and the disturbances' phases continue
/// across a boundary exactly (1500 and 77 are no multiple of either
/// precision's anchor period, so the kernel resumes its harmonics between
/// two anchors, as `HarmonicClock::at_step` does).
fn dispatch_boundaries_change_no_bit() -> Result<(), String> {
    let s = robust();
    let arms = samples(&s, 8);
    let progress = AtomicU64::new(0);
    for precision in [Precision::F64, Precision::F32] {
        let mut runs = Vec::new();
        for steps_per_dispatch in [12000, 1500, 77] {
            let mut runner = GpuRunner { gpu: open(precision), settings: DispatchSettings { steps_per_dispatch, ..Default::default() } };
            runs.push(runner.run_batch(&s, 0, &arms, &progress).unwrap());
        }
        for run in &runs[1..] {
            for (a, b) in runs[0].iter().zip(run) {
                let (x, y) = (a.stats().expect("converges").to_array(), b.stats().expect("converges").to_array());
                let same = x.iter().zip(&y).all(|(p, q)| p.to_bits() == q.to_bits() || (p.is_nan() && q.is_nan()));
                assert!(same, "{precision:?} arm {}: {x:?} against {y:?}", a.sample.index);
            }
        }
    }
    Ok(())
}

trait Status {
    fn clone_status(&self) -> Option<u64>;
}

impl<S> Status for rled::Outcome<S> {
    /// None when ok, the divergence step otherwise.
    fn clone_status(&self) -> Option<u64> {
        match self {
            rled::Outcome::Ok(_) => None,
            rled::Outcome::Diverged { step } => Some(*step),
        }
    }
}

/// The trap the f64 kernel avoids: Vulkan defines sin/cos/tanh/exp only for
/// 16/32-bit floats, and lavapipe returns NaN for f64. The kernel's own
/// r_sin/r_cos/r_exp/r_tanh must agree with their CPU twins to rounding:
/// within 2 ε of max(|f|, 1). (The CPU twins evaluate the polynomials with
/// fused multiply-adds; the kernel writes a·b + c, because Vulkan does not
/// promise `fma` fused: with it, lavapipe's f64 sin was 22 ε off.)
fn f64_math_on_the_gpu_matches_soft_math_and_builtins_are_nan() -> Result<(), String> {
    let gpu = open(Precision::F64);
    let inputs: Vec<f64> = (0..256).map(|i| -40.0 + i as f64 * 0.3137).collect();
    let out = rled::internals::probe_f64_math(&gpu, &inputs).unwrap();
    let mut worst = [0.0f64; 4];
    for (k, x) in inputs.iter().enumerate() {
        let ours = [
            rled::internals::soft_math::soft_sin(*x),
            rled::internals::soft_math::soft_cos(*x),
            rled::internals::soft_math::soft_exp(*x),
            rled::internals::soft_math::soft_tanh(*x),
        ];
        for (j, want) in ours.iter().enumerate() {
            let got = out.ours[k][j];
            let ulps = (got - want).abs() / (f64::EPSILON * want.abs().max(1.0));
            worst[j] = worst[j].max(ulps);
        }
    }
    eprintln!("GPU against CPU, in ε of max(|f|, 1), for sin cos exp tanh: {worst:?}");
    assert!(worst.iter().all(|w| *w <= 2.0), "GPU against CPU, in ε of max(|f|, 1), for sin cos exp tanh: {worst:?}");
    // What the builtin does on this adapter: on lavapipe, NaN or denormal garbage.
    let wrong = out
        .builtin_sin
        .iter()
        .zip(&inputs)
        .filter(|(b, x)| (**b - x.sin()).abs().partial_cmp(&1e-6) != Some(std::cmp::Ordering::Less))
        .count();
    eprintln!("builtin sin on f64 ({}): {wrong} of {} results wrong (NaN or off by > 1e-6)", gpu.adapter.name, inputs.len());
    if gpu.adapter.name.contains("llvmpipe") {
        assert!(
            wrong > inputs.len() * 9 / 10,
            "lavapipe's f64 sin was expected to be broken; if it is fixed, docs/validation.md needs updating"
        );
    }
    Ok(())
}

/// `rled adapters` gives every adapter's uniform binding size, and flags it
/// exactly when it is below the step table's 64 KiB: the adapter that opens
/// is listed without the flag.
fn adapters_list_the_uniform_binding_the_kernel_needs() -> Result<(), String> {
    let opened = open(Precision::F64).adapter.name;
    let o = common::rled_with(&["adapters"], &[]);
    common::ok(&o);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    let mut seen = false;
    // The adapters' blocks, after the CPU's line.
    for block in text.split("\n[").filter(|b| b.lines().any(|l| l.trim_start().starts_with("backend "))) {
        let limits = block.lines().find(|l| l.trim_start().starts_with("limits:")).ok_or(format!("no limits line in {block}"))?;
        let kib: u64 = limits
            .split("uniform binding ")
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|n| n.parse().ok())
            .ok_or(format!("no uniform binding size in {limits}"))?;
        let flagged = limits.contains("too small");
        assert_eq!(flagged, kib < rled::internals::TABLE_BYTES as u64 >> 10, "{limits}");
        if block.lines().next().is_some_and(|l| l.ends_with(&opened)) {
            assert!(!flagged, "the adapter that opened is flagged: {limits}");
            seen = true;
        }
    }
    assert!(seen, "the adapter that opened ({opened}) is not listed:\n{text}");
    Ok(())
}
