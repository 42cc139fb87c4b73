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
                crate::sim::cancel::check();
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
    // Each design's own sampler: its box axes may scale the ranges (the
    // same random numbers in each: common random numbers).
    let samplers: Vec<Sampler> =
        scenarios.iter().map(|s| Sampler::new(s, s.sampling().unwrap_or(sampling), settings.seed, settings.arms)).collect();
    let range = settings.row_range();
    let batch = settings.batch_size.max(1) as u64;
    let mut start = (range.start + settings.done).min(range.end);
    let mut index = 0;
    while start < range.end {
        crate::sim::cancel::check();
        let design = start / settings.arms;
        let end = (start + batch).min(range.end).min((design + 1) * settings.arms);
        let first_arm = start - design * settings.arms;
        let sampler = &samplers[design as usize];
        let samples: Vec<ArmSample> = (first_arm..first_arm + (end - start)).into_par_iter().map(|i| sampler.sample(i)).collect();
        let records = runner.run_design_batch(&scenarios[design as usize], design as u32, index, &samples, progress)?;
        sink(&records)?;
        start = end;
        index += 1;
    }
    Ok(())
}
