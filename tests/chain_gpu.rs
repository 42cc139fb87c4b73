//! The n-link kernel (shaders/chain/) on a real adapter (Mesa's lavapipe in
//! CI) against the CPU's f64 lanes, through `rled sweep` as a user runs it:
//! the Puma's 3-axis positioner and the 6-axis arm, f64 and f32, every
//! statistic of the results file held to the tolerance `rled validate`
//! holds the paper arm's kernel to (docs/validation.md). Without an adapter
//! with f64 these tests are reported as ignored, with the reason; with
//! `RLED_REQUIRE_GPU=1` (set by `.ci/run`, which installs lavapipe) they
//! fail instead.

mod common;

use common::{edited, rled, TempDir};
use rled::internals::Class;
use rled::{Gpu, Precision, ResultsFile, CHECKS, STATISTICS};
use std::path::{Path, PathBuf};

fn main() -> std::process::ExitCode {
    // SAFETY: before the harness starts its threads.
    unsafe { rled::internals::quiet_vulkan_loader() };
    let missing = Gpu::open(None, Precision::F64).err().map(|e| format!("no usable GPU adapter with f64 ({e})"));
    common::run_requiring(
        missing,
        "RLED_REQUIRE_GPU",
        vec![
            ("three_axis_f64_kernel_matches_the_cpu", three_axis_f64_kernel_matches_the_cpu),
            ("three_axis_f32_kernel_matches_the_cpu_f64", three_axis_f32_kernel_matches_the_cpu_f64),
            ("six_axis_f64_kernel_matches_the_cpu", six_axis_f64_kernel_matches_the_cpu),
            ("six_axis_f32_kernel_matches_the_cpu_f64", six_axis_f32_kernel_matches_the_cpu_f64),
            ("the_kernel_refuses_what_it_cannot_run", the_kernel_refuses_what_it_cannot_run),
        ],
    )
}

/// mc_puma560_box30 on the Puma's first three joints (the built-in
/// `puma560_3axis`), with their signals.
fn three_axis(dir: &Path) -> PathBuf {
    let text = edited(
        "mc_puma560_box30",
        &[
            ("builtin = \"puma560\"", "builtin = \"puma560_3axis\""),
            ("joint4 = [{ amp = 0.5, freq = 1.5 }]\n", ""),
            ("joint5 = [{ amp = 0.5, freq = 1.5 }]\n", ""),
            ("joint6 = [{ amp = 0.5, freq = 1.5 }]\n", ""),
        ],
    );
    let path = dir.join("puma560_3axis_box30.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// `rled sweep` of `scenario` on `backend` in `precision`: its results file.
fn sweep(dir: &Path, scenario: &Path, backend: &str, precision: &str, arms: u32, t_end: f64) -> Result<ResultsFile, String> {
    let out = dir.join(format!("{backend}-{precision}.arrow"));
    let o = rled()
        .arg("sweep")
        .arg(scenario)
        .args(["--arms", &arms.to_string(), "--t-end", &t_end.to_string(), "--check-dt", "0", "-q", "--force"])
        .args(["--backend", backend, "--precision", precision, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    if !o.status.success() {
        return Err(format!("rled sweep --backend {backend} --precision {precision}: {}", String::from_utf8_lossy(&o.stderr)));
    }
    ResultsFile::read(&out).map_err(|e| e.to_string())
}

/// Every statistic of `run` against `reference`, row by row, within the
/// tolerance of `check`'s class (relative, as `rled validate` measures it);
/// the statuses equal. Err names each column beyond its tolerance.
fn agree(reference: &ResultsFile, run: &ResultsFile, check: (&str, &str)) -> Result<(), String> {
    let check = CHECKS.iter().find(|c| (c.run, c.against) == check).expect("a check of docs/validation.md");
    let statuses = [reference, run].map(|f| f.str_column("status").expect("a status column"));
    if statuses[0] != statuses[1] {
        return Err(format!("the statuses differ: {:?} against {:?}", statuses[1], statuses[0]));
    }
    if statuses[0].iter().any(|s| s != "ok") {
        return Err(format!("an arm diverged: {:?}", statuses[0]));
    }
    let mut beyond = Vec::new();
    let mut compared = 0;
    for stat in STATISTICS.iter() {
        let Some(tolerance) = check.tolerance_of(stat.class) else { continue };
        let (Some(a), Some(b)) = (reference.f64_column(stat.column), run.f64_column(stat.column)) else {
            return Err(format!("no column {}", stat.column));
        };
        let worst = a.iter().zip(&b).map(|(x, y)| relative(*y, *x)).fold(0.0, f64::max);
        if worst > tolerance {
            beyond.push(format!("{} ({:?}): {worst:.3e} > {tolerance:e}", stat.column, stat.class));
        }
        compared += 1;
    }
    assert!(compared >= STATISTICS.iter().filter(|s| s.class == Class::Tail).count(), "only {compared} statistics compared");
    if beyond.is_empty() {
        Ok(())
    } else {
        Err(format!("{} against {}: {}", check.run, check.against, beyond.join("; ")))
    }
}

/// |a − b| / |b|, 0 for equal values (both NaN included).
fn relative(a: f64, b: f64) -> f64 {
    if a == b || (a.is_nan() && b.is_nan()) {
        0.0
    } else {
        (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
    }
}

/// The kernel in `precision` against the CPU in f64 on `scenario`.
fn parity(name: &str, scenario: impl Fn(&Path) -> PathBuf, precision: &str, arms: u32, t_end: f64) -> Result<(), String> {
    let dir = TempDir::new(name);
    let path = scenario(&dir);
    let cpu = sweep(&dir, &path, "cpu", "f64", arms, t_end)?;
    let gpu = sweep(&dir, &path, "gpu", precision, arms, t_end)?;
    agree(&cpu, &gpu, (&format!("gpu-{precision}"), "cpu-f64"))?;
    // Same arms, same theory: the columns the host computes are equal.
    for column in ["e_ult_pred", "rho_l_bound"] {
        if let (Some(a), Some(b)) = (cpu.f64_column(column), gpu.f64_column(column)) {
            if a != b {
                return Err(format!("{column} differs between the backends"));
            }
        }
    }
    Ok(())
}

fn six_axis(_: &Path) -> PathBuf {
    common::root().join("scenarios/mc_puma560_box30.toml")
}

// Horizons: long enough for every statistic's window and for tens of
// dispatch boundaries (a dispatch runs what ChainGpu::calibrate found the
// driver lets it: some 40–80 steps at six joints on lavapipe), short of the
// scenario's 5 s because lavapipe compiles the six-joint kernel for some
// 230 s on a cold shader cache (docs/validation.md). The six-joint pairs run
// 0.1 s (8,000 steps at the scenario's dt): at the step it had before,
// twice as long, one of these eight arms sat at the edge of RK4's stability
// and the two backends' rounding parted there by 2.5e-6 in V_tail_max — as
// a 4e-11 change of dt parts the CPU from itself (docs/validation.md).

fn three_axis_f64_kernel_matches_the_cpu() -> Result<(), String> {
    parity("chain-gpu-3-f64", three_axis, "f64", 16, 0.1)
}

fn three_axis_f32_kernel_matches_the_cpu_f64() -> Result<(), String> {
    parity("chain-gpu-3-f32", three_axis, "f32", 16, 1.0)
}

fn six_axis_f64_kernel_matches_the_cpu() -> Result<(), String> {
    parity("chain-gpu-6-f64", six_axis, "f64", 8, 0.1)
}

fn six_axis_f32_kernel_matches_the_cpu_f64() -> Result<(), String> {
    parity("chain-gpu-6-f32", six_axis, "f32", 8, 0.1)
}

/// The corrective law's kernel is not written yet: `--backend gpu` on a
/// corrective sweep says so and writes nothing.
fn the_kernel_refuses_what_it_cannot_run() -> Result<(), String> {
    let dir = TempDir::new("chain-gpu-refuse");
    let text = common::scenario_text("mc_puma560_box30").replace("kind = \"robust\"", "kind = \"corrective\"");
    let robust = text.find("[controller.robust]").expect("a [controller.robust] table");
    let end = robust + text[robust..].find("\n\n").expect("a blank line after it");
    let path = dir.join("corrective.toml");
    std::fs::write(&path, format!("{}{}", &text[..robust], &text[end + 2..])).unwrap();
    let out = dir.join("r.arrow");
    let o = rled().arg("sweep").arg(&path).args(["--backend", "gpu", "--arms", "2", "--out"]).arg(&out).output().unwrap();
    let text = String::from_utf8_lossy(&o.stderr);
    if o.status.code() != Some(2) || !text.contains("the n-link kernel runs the robust controller only so far") || out.exists() {
        return Err(format!("exit {:?}, {text}", o.status.code()));
    }
    Ok(())
}
