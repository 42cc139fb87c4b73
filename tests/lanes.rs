//! The SIMD lane paths (eight f64 or sixteen f32 arms per instruction)
//! against the scalar reference in the same precision: bit-for-bit the same
//! statistics, divergence steps and theory.

mod common;

use rled::integration::{ArmStats, Outcome};
use rled::sampling::Sampler;
use rled::scenario::Scenario;
use rled::sweep::{ArmRecord, BatchRunner, CpuRunner, Precision};
use std::sync::atomic::AtomicU64;

fn bits(s: &ArmStats) -> [u64; 10] {
    [
        s.r_tail_max,
        s.e_tail_max,
        s.edot_tail_max,
        s.e_tail_rms,
        s.u_e_abs_max,
        s.i_abs_max,
        s.tau_abs_max,
        s.ratio_l_max,
        s.ratio_e_max,
        s.envelope_ratio_max,
    ]
    .map(f64::to_bits)
}

fn run(s: &Scenario, n: u64, precision: Precision, lanes: bool) -> Vec<ArmRecord> {
    let sampling = s.sampling.clone().unwrap();
    let sampler = Sampler::new(s, &sampling, 3, n);
    let arms: Vec<_> = (0..n).map(|i| sampler.sample(i)).collect();
    CpuRunner { precision, lanes }.run_batch(s, 0, &arms, &AtomicU64::new(0)).unwrap()
}

fn same(s: &Scenario, n: u64, precision: Precision) -> usize {
    if !rled::lanes::lanes_available() {
        eprintln!("SKIPPED {}: this CPU has no AVX-512, so the lane path is not used", s.name);
        return usize::MAX;
    }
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

#[test]
fn robust_lanes_are_bit_for_bit_the_scalar_reference() {
    // 13 arms: one full f64 group and one padded; 21: one full f32 group and one padded.
    let s = common::parse(&common::scenario_text("mc_robust_box50")).with_overrides(None, Some(0.2)).unwrap();
    same(&s, 13, Precision::F64);
    same(&s, 21, Precision::F32);
}

#[test]
fn corrective_lanes_are_bit_for_bit_the_scalar_reference() {
    let s = common::parse(&common::scenario_text("mc_corrective_box50")).with_overrides(None, Some(0.2)).unwrap();
    same(&s, 11, Precision::F64);
    same(&s, 19, Precision::F32);
}

#[test]
fn lanes_record_divergence_at_the_scalar_step_and_keep_the_others() {
    let s = common::parse(&common::scenario_text("mc_corrective_box50")).with_overrides(Some(2e-3), Some(3.0)).unwrap();
    for precision in [Precision::F64, Precision::F32] {
        let diverged = same(&s, 24, precision);
        assert!(diverged == usize::MAX || (diverged > 0 && diverged < 24), "{precision:?}: {diverged} of 24 diverged");
    }
}
