//! Monte Carlo sweeps on the CPU: sampled arms, run in batches on rayon
//! threads, one [`ArmRecord`] per arm streamed to the sink batch by batch.

use crate::integration::{simulate, ArmStats, Integration, Outcome, StatsAccumulator};
use crate::sampling::{ArmSample, Sampler};
use crate::scalar::Real;
use crate::scenario::{ControllerKind, Sampling, Scenario};
use crate::theory::{arm_theory, box_theory, Theory};
use crate::trajectory::{initial_x_norm, theory_inputs};
use std::sync::atomic::{AtomicU64, Ordering};

/// Floating-point precision of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    F32,
    F64,
}

impl Precision {
    pub fn name(&self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

/// Which part of a sweep this run computes: shard `index` of `count`
/// (0-based), the contiguous arm range `[index·N/count, (index+1)·N/count)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    pub fn range(&self, arms: u64) -> std::ops::Range<u64> {
        let bound = |k: u64| ((k as u128 * arms as u128) / self.count as u128) as u64;
        bound(self.index)..bound(self.index + 1)
    }
}

/// Resolved settings of a sweep (after defaults and overrides).
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSettings {
    pub arms: u64,
    pub seed: u64,
    pub shard: Shard,
    pub precision: Precision,
    /// Arms per batch held in memory at once.
    pub batch_size: usize,
}

/// The result of one arm: its sample, outcome and (robust only) theory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmRecord {
    pub sample: ArmSample,
    pub outcome: Outcome<ArmStats>,
    pub theory: Option<Theory>,
}

impl ArmRecord {
    pub fn stats(&self) -> Option<&ArmStats> {
        match &self.outcome {
            Outcome::Ok(s) => Some(s),
            Outcome::Diverged { .. } => None,
        }
    }
    /// Bounding condition (47) held along the whole run (robust, not diverged).
    pub fn bounding_held(&self) -> Option<bool> {
        let s = self.stats()?;
        self.theory.map(|_| s.ratio_l_max <= 1.0 && s.ratio_e_max <= 1.0)
    }
}

/// Simulates one sampled arm in the given precision (SPEC §6–9).
pub fn run_arm(scenario: &Scenario, integ: &Integration, precision: Precision, sample: &ArmSample) -> ArmRecord {
    let arm = &sample.arm;
    let p = &arm.params;
    let robust = scenario.kind == ControllerKind::Robust;
    let theory = robust.then(|| arm_theory(p, &theory_inputs(scenario, initial_x_norm(scenario, arm.e0, arm.edot0), 0.0)));
    let controller = scenario.controller_for(arm);
    let mut acc = StatsAccumulator::new(integ, p, theory);
    let outcome = match precision {
        Precision::F64 => simulate(&controller, arm, integ, &mut acc),
        Precision::F32 => simulate(&controller.map(f32::from_f64), &arm.map(f32::from_f64), integ, &mut acc),
    };
    let outcome = match outcome {
        Outcome::Ok(()) => Outcome::Ok(acc.finish()),
        Outcome::Diverged { step } => Outcome::Diverged { step },
    };
    ArmRecord { sample: *sample, outcome, theory }
}

/// The designer's prediction from the box (robust only), for zero initial
/// errors (x(0) = 0).
pub fn sweep_box_theory(scenario: &Scenario) -> Option<Theory> {
    (scenario.kind == ControllerKind::Robust).then(|| box_theory(&scenario.design_box, &theory_inputs(scenario, 0.0, 0.0)))
}

/// Runs the sweep: arms of the shard in batches of `batch_size`, each batch
/// in parallel on the current rayon pool, handed in index order to `sink`.
/// `progress` counts finished arms. Stops early if `sink` fails.
pub fn run_sweep<E>(
    scenario: &Scenario,
    sampling: &Sampling,
    settings: &SweepSettings,
    progress: &AtomicU64,
    mut sink: impl FnMut(&[ArmRecord]) -> Result<(), E>,
) -> Result<(), E> {
    use rayon::prelude::*;
    let integ = scenario.integration();
    let sampler = Sampler::new(scenario, sampling, settings.seed, settings.arms);
    let range = settings.shard.range(settings.arms);
    let batch = settings.batch_size.max(1) as u64;
    let mut start = range.start;
    while start < range.end {
        let end = (start + batch).min(range.end);
        let records: Vec<ArmRecord> = (start..end)
            .into_par_iter()
            .map(|i| {
                let r = run_arm(scenario, &integ, settings.precision, &sampler.sample(i));
                progress.fetch_add(1, Ordering::Relaxed);
                r
            })
            .collect();
        sink(&records)?;
        start = end;
    }
    Ok(())
}

/// Relative change of the step-size-sensitive statistics under dt → dt/2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DtCheck {
    pub arm: u64,
    pub e_tail_max: f64,
    pub r_tail_max: f64,
    pub u_e_abs_max: f64,
    /// One of the two runs diverged and the other did not.
    pub divergence_differs: bool,
}

impl DtCheck {
    /// Whether every statistic changed by less than its tolerance.
    pub fn converged(&self) -> bool {
        let t = DT_CHECK_TOLERANCE;
        !self.divergence_differs && self.e_tail_max <= t.tail && self.r_tail_max <= t.tail && self.u_e_abs_max <= t.peak
    }
}

/// Relative changes above which `--check-dt` warns (docs/sweeps.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DtTolerance {
    /// For the tail statistics e_tail_max, r_tail_max: integration error proper.
    pub tail: f64,
    /// For the peak voltage uE_abs_max: the maximum of the fast initial
    /// transient is sampled at step ends, so it moves by O(dt) in time even
    /// when the trajectory is converged.
    pub peak: f64,
}

pub const DT_CHECK_TOLERANCE: DtTolerance = DtTolerance { tail: 1e-5, peak: 5e-2 };

/// The largest relative change of each statistic over the checked arms
/// (e_tail_max, r_tail_max, uE_abs_max); infinite where divergence differed.
pub fn dt_check_worst(checks: &[DtCheck]) -> [f64; 3] {
    let mut w = [0.0f64; 3];
    for c in checks {
        if c.divergence_differs {
            return [f64::INFINITY; 3];
        }
        w = [w[0].max(c.e_tail_max), w[1].max(c.r_tail_max), w[2].max(c.u_e_abs_max)];
    }
    w
}

/// The arms `--check-dt K` reruns: K indices spread evenly over the shard.
pub fn dt_check_arms(range: std::ops::Range<u64>, k: u64) -> Vec<u64> {
    let n = range.end - range.start;
    let k = k.min(n);
    (0..k).map(|j| range.start + ((j as u128 * n as u128) / k as u128) as u64).collect()
}

/// Reruns the given arms at dt and dt/2 and compares.
pub fn check_dt(scenario: &Scenario, sampling: &Sampling, settings: &SweepSettings, arms: &[u64]) -> Vec<DtCheck> {
    use rayon::prelude::*;
    let integ = scenario.integration();
    let half = Integration::new(scenario.dt / 2.0, scenario.t_end, scenario.t_tail, scenario.divergence_limit);
    let sampler = Sampler::new(scenario, sampling, settings.seed, settings.arms);
    let rel = |a: f64, b: f64| if a == b { 0.0 } else { (a - b).abs() / a.abs().max(b.abs()) };
    arms.par_iter()
        .map(|&i| {
            let sample = sampler.sample(i);
            let coarse = run_arm(scenario, &integ, settings.precision, &sample);
            let fine = run_arm(scenario, &half, settings.precision, &sample);
            match (coarse.stats(), fine.stats()) {
                (Some(a), Some(b)) => DtCheck {
                    arm: i,
                    e_tail_max: rel(a.e_tail_max, b.e_tail_max),
                    r_tail_max: rel(a.r_tail_max, b.r_tail_max),
                    u_e_abs_max: rel(a.u_e_abs_max, b.u_e_abs_max),
                    divergence_differs: false,
                },
                (None, None) => DtCheck { arm: i, e_tail_max: 0.0, r_tail_max: 0.0, u_e_abs_max: 0.0, divergence_differs: false },
                _ => DtCheck { arm: i, e_tail_max: f64::NAN, r_tail_max: f64::NAN, u_e_abs_max: f64::NAN, divergence_differs: true },
            }
        })
        .collect()
}
