//! Monte Carlo sweeps: sampled arms, run in batches by a [`BatchRunner`]
//! (the CPU reference here, the GPU kernel in `crate::gpu`), one
//! [`ArmRecord`] per arm handed to the sink batch by batch, in arm order.

use super::sampling::{ArmSample, Sampler};
use super::shard::Shard;
use crate::control::theory::Theory;
use crate::numeric::SimdPath;
use crate::scenario::{Sampling, Scenario};
use crate::sim::{chunk_width, run_group, ArmStats, Integration, Outcome, Precision};
use std::sync::atomic::{AtomicU64, Ordering};

/// Resolved settings of a sweep (after defaults and overrides).
///
/// A design sweep runs the same `arms` sampled arms under each of `designs`
/// designs (model.md §12): its rows are numbered design by design, row
/// `d·arms + i` being arm i under design d, and shards and checkpoints count
/// rows. A plain sweep has one design, and its rows are its arms.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSettings {
    /// Arms per design.
    pub arms: u64,
    /// Seed of the arms' random streams.
    pub seed: u64,
    /// The part of the sweep's rows this run computes.
    pub shard: Shard,
    /// The precision the arms are simulated in.
    pub precision: Precision,
    /// Arms per batch held in memory at once (and written at once).
    pub batch_size: usize,
    /// Rows of the shard already in the results (a resumed sweep): the run
    /// starts after them.
    pub done: u64,
    /// Designs (1 for a plain sweep).
    pub designs: usize,
}

impl SweepSettings {
    /// Rows of the whole sweep: arms × designs.
    pub fn rows(&self) -> u64 {
        self.arms * self.designs.max(1) as u64
    }

    /// The rows this shard computes.
    pub fn row_range(&self) -> std::ops::Range<u64> {
        self.shard.range(self.rows())
    }
}

/// The result of one arm: its sample, outcome and (robust only) theory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmRecord {
    /// The design it ran under (0 in a plain sweep).
    pub design: u32,
    /// The sampled arm.
    pub sample: ArmSample,
    /// Its statistics, or the step after which it diverged.
    pub outcome: Outcome<ArmStats>,
    /// The arm's Theorem 3.1 prediction (robust only).
    pub theory: Option<Theory>,
}

impl ArmRecord {
    /// The statistics, None if the arm diverged.
    pub fn stats(&self) -> Option<&ArmStats> {
        self.outcome.ok()
    }

    /// Bounding condition (47) held along the whole run (robust, not diverged).
    pub fn bounding_held(&self) -> Option<bool> {
        let s = self.stats()?;
        self.theory.map(|_| s.ratio_l_max <= 1.0 && s.ratio_e_max <= 1.0)
    }
}

/// Runs one batch of sampled arms of a scenario: [`CpuRunner`] and the GPU
/// runner of `crate::gpu` are the two implementations.
pub trait BatchRunner {
    /// Why a batch could not run.
    type Error;
    /// Simulates `samples`, batch `batch` of the sweep, in the order given,
    /// under design `design` of a design sweep (`scenario` being that
    /// design's; 0 in a plain sweep), adding to `progress` as arms complete.
    /// The records carry the design (the GPU kernel carries it through).
    fn run_design_batch(
        &mut self,
        scenario: &Scenario,
        design: u32,
        batch: usize,
        samples: &[ArmSample],
        progress: &AtomicU64,
    ) -> Result<Vec<ArmRecord>, Self::Error>;

    /// [`Self::run_design_batch`] of a plain sweep (design 0).
    fn run_batch(
        &mut self,
        scenario: &Scenario,
        batch: usize,
        samples: &[ArmSample],
        progress: &AtomicU64,
    ) -> Result<Vec<ArmRecord>, Self::Error> {
        self.run_design_batch(scenario, 0, batch, samples, progress)
    }
}

/// The CPU reference: every arm of the batch on the current rayon pool, in
/// lane groups of the SIMD path `simd` (2 to 16 arms per instruction; bit
/// for bit the one-arm results on every path), or one by one on
/// [`SimdPath::Scalar`].
pub struct CpuRunner {
    /// The precision the arms are simulated in.
    pub precision: Precision,
    /// The SIMD path of the lane groups.
    pub simd: SimdPath,
}

impl CpuRunner {
    /// The default: the widest path the CPU has, or the one `RLED_SIMD` forces.
    pub fn new(precision: Precision) -> Self {
        Self { precision, simd: SimdPath::current() }
    }
}

impl BatchRunner for CpuRunner {
    type Error = std::convert::Infallible;
    fn run_design_batch(
        &mut self,
        scenario: &Scenario,
        design: u32,
        _batch: usize,
        samples: &[ArmSample],
        progress: &AtomicU64,
    ) -> Result<Vec<ArmRecord>, Self::Error> {
        use rayon::prelude::*;
        let integ = scenario.integration();
        Ok(samples
            .par_chunks(chunk_width(self.precision, self.simd))
            .flat_map_iter(|group| {
                let mut records = run_arms(scenario, &integ, self.precision, self.simd, group);
                progress.fetch_add(group.len() as u64, Ordering::Relaxed);
                records.iter_mut().for_each(|r| r.design = design);
                records
            })
            .collect())
    }
}

/// Up to [`chunk_width`] sampled arms of a scenario, run together.
pub(crate) fn run_arms(
    scenario: &Scenario,
    integ: &Integration,
    precision: Precision,
    simd: SimdPath,
    samples: &[ArmSample],
) -> Vec<ArmRecord> {
    let controllers: Vec<_> = samples.iter().map(|s| scenario.controller_for(&s.arm)).collect();
    let arms: Vec<_> = samples.iter().map(|s| s.arm).collect();
    let theories: Vec<_> = samples.iter().map(|s| scenario.arm_theory(&s.arm)).collect();
    run_group(precision, simd, &controllers, &arms, integ, &theories)
        .into_iter()
        .zip(samples.iter().zip(theories))
        .map(|(outcome, (sample, theory))| ArmRecord { design: 0, sample: *sample, outcome, theory })
        .collect()
}

/// Runs the sweep: the shard's rows in batches of `batch_size` (a batch
/// never spans two designs), sampled in parallel, run by `runner` under
/// their design's scenario (`scenarios[d]`, one per design), handed in row
/// order to `sink`.
pub fn run_sweep<R: BatchRunner, E: From<R::Error>>(
    scenarios: &[Scenario],
    sampling: &Sampling,
    settings: &SweepSettings,
    runner: &mut R,
    progress: &AtomicU64,
    mut sink: impl FnMut(&[ArmRecord]) -> Result<(), E>,
) -> Result<(), E> {
    use rayon::prelude::*;
    assert_eq!(scenarios.len(), settings.designs.max(1), "one scenario per design");
    let sampler = Sampler::new(&scenarios[0], sampling, settings.seed, settings.arms);
    let range = settings.row_range();
    let batch = settings.batch_size.max(1) as u64;
    let mut start = (range.start + settings.done).min(range.end);
    let mut index = 0;
    while start < range.end {
        let design = start / settings.arms;
        let end = (start + batch).min(range.end).min((design + 1) * settings.arms);
        let first_arm = start - design * settings.arms;
        let samples: Vec<ArmSample> = (first_arm..first_arm + (end - start)).into_par_iter().map(|i| sampler.sample(i)).collect();
        let records = runner.run_design_batch(&scenarios[design as usize], design as u32, index, &samples, progress)?;
        sink(&records)?;
        start = end;
        index += 1;
    }
    Ok(())
}

/// Relative change of the step-size-sensitive statistics under dt → dt/2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct DtCheck {
    /// The design (0 in a plain sweep) and the arm.
    pub design: u32,
    pub arm: u64,
    pub e_tail_max: f64,
    pub r_tail_max: f64,
    pub u_e_abs_max: f64,
    /// One of the two runs diverged and the other did not.
    pub divergence_differs: bool,
}

impl DtCheck {
    /// Whether every statistic changed by less than its tolerance.
    pub(crate) fn converged(&self, precision: Precision) -> bool {
        let t = dt_check_tolerance(precision);
        !self.divergence_differs && self.e_tail_max <= t.tail && self.r_tail_max <= t.tail && self.u_e_abs_max <= t.peak
    }
}

/// Relative changes above which `--check-dt` warns (docs/sweeps.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct DtTolerance {
    /// For the tail statistics e_tail_max, r_tail_max: integration error proper.
    pub tail: f64,
    /// For the peak voltage uE_abs_max: the maximum of the fast initial
    /// transient is sampled at step ends, so it moves by O(dt) in time even
    /// when the trajectory is converged.
    pub peak: f64,
}

/// In f64; in f32 (error coordinates: the tail statistics keep ~6 digits,
/// docs/validation.md) the tail tolerance is `rled validate`'s f32 one, 1e-4.
pub(crate) fn dt_check_tolerance(precision: Precision) -> DtTolerance {
    match precision {
        Precision::F64 => DtTolerance { tail: 1e-5, peak: 5e-2 },
        Precision::F32 => DtTolerance { tail: 1e-4, peak: 5e-2 },
    }
}

/// The largest relative change of each statistic over the checked arms
/// (e_tail_max, r_tail_max, uE_abs_max); infinite where divergence differed.
pub(crate) fn dt_check_worst(checks: &[DtCheck]) -> [f64; 3] {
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
pub(crate) fn dt_check_arms(range: std::ops::Range<u64>, k: u64) -> Vec<u64> {
    let n = range.end - range.start;
    let k = k.min(n);
    (0..k).map(|j| range.start + ((j as u128 * n as u128) / k as u128) as u64).collect()
}

/// Reruns the given rows at dt and dt/2 with `runner` and compares, each
/// under its design's scenario (`scenarios[d]`).
pub(crate) fn check_dt<R: BatchRunner, E: From<R::Error> + From<crate::scenario::ScenarioError>>(
    scenarios: &[Scenario],
    sampling: &Sampling,
    settings: &SweepSettings,
    rows: &[u64],
    runner: &mut R,
) -> Result<Vec<DtCheck>, E> {
    let sampler = Sampler::new(&scenarios[0], sampling, settings.seed, settings.arms);
    let rel = |a: f64, b: f64| if a == b { 0.0 } else { (a - b).abs() / a.abs().max(b.abs()) };
    let progress = AtomicU64::new(0);
    let mut out = Vec::new();
    for (d, scenario) in scenarios.iter().enumerate() {
        let arms: Vec<u64> = rows.iter().filter(|r| **r / settings.arms == d as u64).map(|r| r % settings.arms).collect();
        if arms.is_empty() {
            continue;
        }
        // dt/2 doubles the steps, which may pass the step limit: an error, not a panic.
        let half = scenario.clone().with_overrides(Some(scenario.dt() / 2.0), None)?;
        let samples: Vec<ArmSample> = arms.iter().map(|&i| sampler.sample(i)).collect();
        let coarse = runner.run_batch(scenario, 0, &samples, &progress)?;
        let fine = runner.run_batch(&half, 0, &samples, &progress)?;
        out.extend(coarse.iter().zip(&fine).map(|(c, f)| {
            let i = c.sample.index;
            match (c.stats(), f.stats()) {
                (Some(a), Some(b)) => DtCheck {
                    design: d as u32,
                    arm: i,
                    e_tail_max: rel(a.e_tail_max, b.e_tail_max),
                    r_tail_max: rel(a.r_tail_max, b.r_tail_max),
                    u_e_abs_max: rel(a.u_e_abs_max, b.u_e_abs_max),
                    divergence_differs: false,
                },
                (None, None) => {
                    DtCheck { design: d as u32, arm: i, e_tail_max: 0.0, r_tail_max: 0.0, u_e_abs_max: 0.0, divergence_differs: false }
                }
                _ => DtCheck {
                    design: d as u32,
                    arm: i,
                    e_tail_max: f64::NAN,
                    r_tail_max: f64::NAN,
                    u_e_abs_max: f64::NAN,
                    divergence_differs: true,
                },
            }
        }));
    }
    Ok(out)
}
