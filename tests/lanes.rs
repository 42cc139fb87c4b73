//! The SIMD lane paths (eight f64 or sixteen f32 arms per instruction)
//! against the one-arm path in the same precision: every lane operation bit
//! for bit its scalar twin, and so the same statistics, divergence steps and
//! theory, bit for bit. Without AVX-512 these tests are reported as
//! ignored; with `RLED_REQUIRE_AVX512=1` they fail instead.

mod common;

use rled::montecarlo::sampling::Sampler;
use rled::montecarlo::sweep::{ArmRecord, BatchRunner, CpuRunner};
use rled::scenario::Scenario;
use rled::sim::{ArmStats, Outcome, Precision};
use std::sync::atomic::AtomicU64;

fn main() -> std::process::ExitCode {
    let missing = (!rled::numeric::lanes_available()).then(|| "this CPU has no AVX-512, so the lane path is not used".to_string());
    common::run_requiring(
        missing,
        "RLED_REQUIRE_AVX512",
        vec![
            ("every_lane_operation_is_its_scalar_twin_bit_for_bit", every_lane_operation_is_its_scalar_twin_bit_for_bit),
            ("robust_lanes_are_bit_for_bit_the_scalar_reference", robust_lanes_are_bit_for_bit_the_scalar_reference),
            ("corrective_lanes_are_bit_for_bit_the_scalar_reference", corrective_lanes_are_bit_for_bit_the_scalar_reference),
            (
                "lanes_record_divergence_at_the_scalar_step_and_keep_the_others",
                lanes_record_divergence_at_the_scalar_step_and_keep_the_others,
            ),
        ],
    )
}

fn every_lane_operation_is_its_scalar_twin_bit_for_bit() -> Result<(), String> {
    match rled::numeric::lanes::check_lane_operations()? {
        true => Ok(()),
        false => Err("no wide lanes on this CPU".into()),
    }
}

fn bits(s: &ArmStats) -> Vec<u64> {
    s.to_array().iter().map(|v| v.to_bits()).collect()
}

fn run(s: &Scenario, n: u64, precision: Precision, lanes: bool) -> Vec<ArmRecord> {
    let sampling = s.sampling.clone().unwrap();
    let sampler = Sampler::new(s, &sampling, 3, n);
    let arms: Vec<_> = (0..n).map(|i| sampler.sample(i)).collect();
    CpuRunner { precision, lanes }.run_batch(s, 0, &arms, &AtomicU64::new(0)).unwrap()
}

fn same(s: &Scenario, n: u64, precision: Precision) -> usize {
    let scalar = run(s, n, precision, false);
    let lanes = run(s, n, precision, true);
    assert_eq!(scalar.len(), lanes.len());
    let mut diverged = 0;
    for (a, b) in scalar.iter().zip(&lanes) {
        assert_eq!(a.sample, b.sample);
        assert_eq!(a.theory, b.theory);
        match (&a.outcome, &b.outcome) {
            (Outcome::Ok(x), Outcome::Ok(y)) => {
                assert_eq!(bits(x), bits(y), "{} {precision:?}: arm {}: {x:?} vs {y:?}", s.name, a.sample.index)
            }
            (Outcome::Diverged { step: x }, Outcome::Diverged { step: y }) => {
                assert_eq!(x, y, "arm {}", a.sample.index);
                diverged += 1;
            }
            (x, y) => panic!("{} {precision:?}: arm {}: scalar {x:?}, lanes {y:?}", s.name, a.sample.index),
        }
    }
    diverged
}

fn robust_lanes_are_bit_for_bit_the_scalar_reference() -> Result<(), String> {
    // 13 arms: one full f64 group and one padded; 21: one full f32 group and one padded.
    let s = common::parse(&common::scenario_text("mc_robust_box50")).with_overrides(None, Some(0.2)).unwrap();
    same(&s, 13, Precision::F64);
    same(&s, 21, Precision::F32);
    Ok(())
}

fn corrective_lanes_are_bit_for_bit_the_scalar_reference() -> Result<(), String> {
    let s = common::parse(&common::scenario_text("mc_corrective_box50")).with_overrides(None, Some(0.2)).unwrap();
    same(&s, 11, Precision::F64);
    same(&s, 19, Precision::F32);
    Ok(())
}

fn lanes_record_divergence_at_the_scalar_step_and_keep_the_others() -> Result<(), String> {
    let s = common::parse(&common::scenario_text("mc_corrective_box50")).with_overrides(Some(2e-3), Some(3.0)).unwrap();
    for precision in [Precision::F64, Precision::F32] {
        let diverged = same(&s, 24, precision);
        assert!(diverged > 0 && diverged < 24, "{precision:?}: {diverged} of 24 diverged");
    }
    Ok(())
}
