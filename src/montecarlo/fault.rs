//! A backend lost on purpose, so that tests can check what a sweep or a
//! search leaves behind when its GPU goes away mid-run: `RLED_FAULT=batch@N`
//! makes batch N fail, `task@K` the second batch of Slurm array task K.
//! (The variable's write faults, `write@N`, `fsync`, … are the storage
//! layer's: `crate::storage::io`.)
//!
//! No backend knows of it: the command line wraps whichever one it opened
//! in a [`LosesBatch`], which passes every batch through unless the
//! variable names one.

use super::sampling::ArmSample;
use super::sweep::{ArmRecord, BatchRunner};
use crate::scenario::Scenario;
use std::sync::atomic::AtomicU64;
use std::sync::OnceLock;

/// The batch that `RLED_FAULT` says the backend is lost at (read once).
pub(crate) fn lost_batch() -> Option<usize> {
    static AT: OnceLock<Option<usize>> = OnceLock::new();
    *AT.get_or_init(|| parse(&std::env::var("RLED_FAULT").ok()?, std::env::var("SLURM_ARRAY_TASK_ID").ok().as_deref()))
}

/// `batch@N` → N; `task@K` → 1 where `task` (the Slurm array task id) is K;
/// anything else (a write fault, nothing) → None.
fn parse(fault: &str, task: Option<&str>) -> Option<usize> {
    match fault.split_once('@')? {
        ("batch", n) => n.parse().ok(),
        ("task", k) => (task? == k).then_some(1),
        _ => None,
    }
}

/// Where an injected loss happened, for the wrapped backend's own error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Lost {
    pub batch: usize,
    /// The batch's first arm and the one after its last.
    pub first: u64,
    pub end: u64,
}

/// `runner`, except that batch `at` fails with the error `lost` makes of
/// it, as a lost backend's would; everything else is `runner`'s own
/// (through `Deref`).
pub(crate) struct LosesBatch<R: BatchRunner> {
    runner: R,
    at: Option<usize>,
    lost: fn(Lost) -> R::Error,
}

impl<R: BatchRunner> LosesBatch<R> {
    /// Fails where `RLED_FAULT` says ([`lost_batch`]), nowhere if it is unset.
    pub(crate) fn from_env(runner: R, lost: fn(Lost) -> R::Error) -> Self {
        Self::at(runner, lost_batch(), lost)
    }

    pub(crate) fn at(runner: R, at: Option<usize>, lost: fn(Lost) -> R::Error) -> Self {
        LosesBatch { runner, at, lost }
    }
}

impl<R: BatchRunner> std::ops::Deref for LosesBatch<R> {
    type Target = R;
    fn deref(&self) -> &R {
        &self.runner
    }
}

impl<R: BatchRunner> std::ops::DerefMut for LosesBatch<R> {
    fn deref_mut(&mut self) -> &mut R {
        &mut self.runner
    }
}

impl<R: BatchRunner> BatchRunner for LosesBatch<R> {
    type Error = R::Error;
    fn run_design_batch(
        &mut self,
        scenario: &Scenario,
        design: u32,
        batch: usize,
        samples: &[ArmSample],
        progress: &AtomicU64,
    ) -> Result<Vec<ArmRecord>, R::Error> {
        if self.at == Some(batch) {
            let (first, end) = (samples.first().map_or(0, |s| s.index), samples.last().map_or(0, |s| s.index + 1));
            return Err((self.lost)(Lost { batch, first, end }));
        }
        self.runner.run_design_batch(scenario, design, batch, samples, progress)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_batch_or_a_task_fault_loses_a_batch() {
        assert_eq!(parse("batch@3", None), Some(3));
        assert_eq!(parse("task@2", Some("2")), Some(1), "task K loses its second batch");
        assert_eq!(parse("task@2", Some("5")), None);
        assert_eq!(parse("task@2", None), None);
        for other in ["write@100", "fsync", "rename", "create", "batch@x", ""] {
            assert_eq!(parse(other, None), None, "{other}");
        }
    }

    /// Counts the batches it runs, and runs no arm.
    struct Counting(usize);

    impl BatchRunner for Counting {
        type Error = Lost;
        fn run_design_batch(&mut self, _: &Scenario, _: u32, _: usize, _: &[ArmSample], _: &AtomicU64) -> Result<Vec<ArmRecord>, Lost> {
            self.0 += 1;
            Ok(Vec::new())
        }
    }

    #[test]
    fn the_named_batch_fails_with_its_arms_and_the_others_reach_the_backend() {
        let scenario = Scenario::parse(include_str!("../../scenarios/mc_robust_box50.toml"), "test").unwrap();
        let sampling = scenario.sampling().cloned().unwrap();
        let sampler = super::super::sampling::Sampler::new(&scenario, &sampling, 1, 1);
        let samples: Vec<ArmSample> = (8..12).map(|i| sampler.sample(i)).collect();
        let mut runner = LosesBatch::at(Counting(0), Some(2), |l| l);
        let progress = AtomicU64::new(0);
        for batch in [0, 1, 3] {
            assert!(runner.run_batch(&scenario, batch, &samples, &progress).is_ok());
        }
        assert_eq!(runner.run_batch(&scenario, 2, &samples, &progress).unwrap_err(), Lost { batch: 2, first: 8, end: 12 });
        assert_eq!(runner.0, 3, "the lost batch never reached the backend");
    }
}
