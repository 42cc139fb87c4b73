//! Every SIMD lane path of the CPU (AVX-512: 8 f64 / 16 f32 arms per
//! instruction, AVX2: 4 / 8, NEON: 2 / 4) against the one-arm path in the
//! same precision, in one process: every lane operation bit for bit its
//! scalar twin, and so the same statistics, divergence steps and theory,
//! bit for bit. A path this CPU lacks is reported as ignored, with the
//! reason; with `RLED_REQUIRE_AVX512=1` (`RLED_REQUIRE_AVX2`,
//! `RLED_REQUIRE_NEON`) its tests fail instead. `RLED_SIMD` (which path a
//! sweep takes) does not matter here: each test names its path.

mod common;

use libtest_mimic::{Arguments, Failed, Trial};
use rled::Sampler;
use rled::Scenario;
use rled::SimdPath;
use rled::{ArmRecord, BatchRunner, CpuRunner};
use rled::{ArmStats, Outcome, Precision};
use std::sync::atomic::AtomicU64;

type PathTest = fn(SimdPath) -> Result<(), String>;

const TESTS: [(&str, PathTest); 4] = [
    ("every_lane_operation_is_its_scalar_twin_bit_for_bit", every_lane_operation_is_its_scalar_twin_bit_for_bit),
    ("robust_lanes_are_bit_for_bit_the_scalar_reference", robust_lanes_are_bit_for_bit_the_scalar_reference),
    ("corrective_lanes_are_bit_for_bit_the_scalar_reference", corrective_lanes_are_bit_for_bit_the_scalar_reference),
    ("lanes_record_divergence_at_the_scalar_step_and_keep_the_others", lanes_record_divergence_at_the_scalar_step_and_keep_the_others),
];

fn main() -> std::process::ExitCode {
    let args = Arguments::from_args();
    let mut trials = Vec::new();
    for path in SimdPath::ALL.into_iter().filter(|p| *p != SimdPath::Scalar) {
        let require_var = format!("RLED_REQUIRE_{}", path.name().to_uppercase());
        let required = std::env::var(&require_var).is_ok_and(|v| v == "1");
        let missing = (!path.supported()).then(|| format!("this CPU lacks {}, so the {} path is not run", path.needs(), path.name()));
        if let Some(why) = &missing {
            eprintln!("{}: {why}{}", path.name(), if required { format!(", but {require_var}=1: its tests fail") } else { String::new() });
        }
        for (name, test) in TESTS {
            let missing = missing.clone();
            let ignore = missing.is_some() && !required;
            let var = require_var.clone();
            trials.push(
                Trial::test(format!("{}::{name}", path.name()), move || match missing {
                    Some(why) => Err(Failed::from(format!("{var}=1 but {why}"))),
                    None => test(path).map_err(Failed::from),
                })
                .with_ignored_flag(ignore),
            );
        }
    }
    trials.push(Trial::test("rled_refuses_an_unknown_or_missing_simd_path", || {
        rled_refuses_an_unknown_or_missing_simd_path().map_err(Failed::from)
    }));
    libtest_mimic::run(&args, trials).exit_code()
}

/// `RLED_SIMD` that names no path, or a path this CPU lacks, is bad input
/// (exit 2, the variable and the reason named) before anything runs; a
/// path the CPU has is taken and named by `rled adapters`.
fn rled_refuses_an_unknown_or_missing_simd_path() -> Result<(), String> {
    let sweep = ["sweep", "--arms", "2", "--t-end", "0.001", "--check-dt", "0", "--out", "/nonexistent/never-written.arrow"];
    let mut refused = vec![("sse9".to_string(), "is not a SIMD path".to_string())];
    for p in SimdPath::ALL.into_iter().filter(|p| !p.supported()) {
        refused.push((p.name().to_string(), format!("this CPU lacks {}", p.needs())));
    }
    for (value, why) in refused {
        let o = common::rled_with(&sweep, &[("RLED_SIMD", &value)]);
        let err = String::from_utf8_lossy(&o.stderr);
        if o.status.code() != Some(2) || !err.contains("RLED_SIMD") || !err.contains(&why) {
            return Err(format!("RLED_SIMD={value}: {:?}, stderr {err}", o.status));
        }
    }
    for p in SimdPath::available() {
        let o = common::rled_with(&["adapters"], &[("RLED_SIMD", p.name())]);
        let out = String::from_utf8_lossy(&o.stdout);
        if !o.status.success() || !out.contains(&p.describe()) {
            return Err(format!("RLED_SIMD={}: rled adapters: {:?}\n{out}", p.name(), o.status));
        }
    }
    Ok(())
}

fn every_lane_operation_is_its_scalar_twin_bit_for_bit(path: SimdPath) -> Result<(), String> {
    match rled::internals::check_lane_operations(path)? {
        true => Ok(()),
        false => Err(format!("no {} lanes on this CPU", path.name())),
    }
}

fn bits(s: &ArmStats) -> Vec<u64> {
    s.to_array().iter().map(|v| v.to_bits()).collect()
}

fn run(s: &Scenario, n: u64, precision: Precision, simd: SimdPath) -> Vec<ArmRecord> {
    let sampling = s.sampling().cloned().unwrap();
    let sampler = Sampler::new(s, &sampling, 3, n);
    let arms: Vec<_> = (0..n).map(|i| sampler.sample(i)).collect();
    CpuRunner { precision, simd }.run_batch(s, 0, &arms, &AtomicU64::new(0)).unwrap()
}

/// The lane path's records against the scalar path's, bit for bit; the
/// number of diverged arms.
fn same(s: &Scenario, n: u64, precision: Precision, path: SimdPath) -> Result<usize, String> {
    let scalar = run(s, n, precision, SimdPath::Scalar);
    let lanes = run(s, n, precision, path);
    assert_eq!(scalar.len(), lanes.len());
    let mut diverged = 0;
    for (a, b) in scalar.iter().zip(&lanes) {
        let arm = a.sample.index;
        if a.sample != b.sample || a.theory != b.theory {
            return Err(format!("{} {precision:?} on {path:?}: arm {arm}: the sample or the theory differs", s.name()));
        }
        match (&a.outcome, &b.outcome) {
            (Outcome::Ok(x), Outcome::Ok(y)) if bits(x) == bits(y) => {}
            (Outcome::Diverged { step: x }, Outcome::Diverged { step: y }) if x == y => diverged += 1,
            (x, y) => return Err(format!("{} {precision:?} on {path:?}: arm {arm}: scalar {x:?}, lanes {y:?}", s.name())),
        }
    }
    Ok(diverged)
}

/// Arms for one full and one padded lane group of `path` in `precision`.
fn arms(path: SimdPath, precision: Precision) -> u64 {
    let (f64s, f32s) = path.widths();
    let w = if precision == Precision::F64 { f64s } else { f32s };
    (w + w / 2 + 1) as u64
}

fn robust_lanes_are_bit_for_bit_the_scalar_reference(path: SimdPath) -> Result<(), String> {
    let s = common::parse(&common::scenario_text("mc_robust_box50")).with_overrides(None, Some(0.2)).unwrap();
    for precision in [Precision::F64, Precision::F32] {
        same(&s, arms(path, precision), precision, path)?;
    }
    Ok(())
}

fn corrective_lanes_are_bit_for_bit_the_scalar_reference(path: SimdPath) -> Result<(), String> {
    let s = common::parse(&common::scenario_text("mc_corrective_box50")).with_overrides(None, Some(0.2)).unwrap();
    for precision in [Precision::F64, Precision::F32] {
        same(&s, arms(path, precision), precision, path)?;
    }
    Ok(())
}

fn lanes_record_divergence_at_the_scalar_step_and_keep_the_others(path: SimdPath) -> Result<(), String> {
    let s = common::parse(&common::scenario_text("mc_corrective_box50")).with_overrides(Some(2e-3), Some(3.0)).unwrap();
    for precision in [Precision::F64, Precision::F32] {
        let diverged = same(&s, 24, precision, path)?;
        if diverged == 0 || diverged == 24 {
            return Err(format!("{precision:?} on {path:?}: {diverged} of 24 diverged; the test needs some of each"));
        }
    }
    Ok(())
}
