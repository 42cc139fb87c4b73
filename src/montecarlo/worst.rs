//! The worst-case search (model.md §13): CMA-ES ([`super::cmaes`]) over the
//! dimensions a sweep of the scenario samples ([`SearchSpace`]), each
//! generation run as one batch on a sweep backend, next to plain Monte
//! Carlo at the same number of arms.
//!
//! The search is seeded by Monte Carlo: its first generation is the first
//! arms of the sweep (the same arms, not simulated twice), and its first
//! mean the worst of them. What it finds is a lower bound on the true
//! worst case over the ranges, never a proof of it.

use super::cmaes::{self, CmaSettings};
use super::results::ResultsLayout;
use super::sampling::{ArmSample, Sampler, SearchSpace};
use super::sweep::{ArmRecord, BatchRunner};
use crate::scenario::{Sampling, Scenario};
use std::sync::atomic::AtomicU64;

/// The statistic maximized by default.
pub(crate) const DEFAULT_OBJECTIVE: &str = "e_tail_max";

/// Where an evaluated arm comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Origin {
    /// Plain Monte Carlo: arm i of the sweep of the same seed.
    MonteCarlo,
    /// The search (its first generation: the first Monte Carlo arms).
    Search,
}

impl Origin {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Origin::MonteCarlo => "monte_carlo",
            Origin::Search => "search",
        }
    }
}

/// One evaluated arm.
#[derive(Clone, Debug)]
pub(crate) struct Evaluated {
    pub record: ArmRecord,
    pub origin: Origin,
    /// The search's generation (over restarts); for Monte Carlo, the
    /// generation of the search that had then used as many arms.
    pub generation: u64,
    /// The search's run: 0, then each IPOP restart.
    pub restart: u32,
    /// The objective: +∞ where the arm diverged, NaN where it has no value.
    pub objective: f64,
}

/// Settings of `rled worst`.
#[derive(Clone, Debug)]
pub(crate) struct WorstSettings {
    pub seed: u64,
    /// Arms the search simulates, and Monte Carlo too.
    pub budget: u64,
    pub objective: String,
    /// The search's first population [default: from the dimension count,
    /// a multiple of the backend's group width].
    pub population: usize,
    /// Monte Carlo arms per backend batch.
    pub batch: usize,
}

/// Why a search cannot run.
#[derive(Debug, thiserror::Error)]
pub(crate) enum WorstError<E> {
    #[error("unknown objective {0:?}; expected one of: {1}")]
    UnknownObjective(String, String),
    #[error("the scenario's [sampling] ranges vary nothing: there is nothing to search")]
    NothingToVary,
    #[error("a budget of {budget} arms is less than two generations of {population}: give --budget at least {}", 2 * population)]
    BudgetTooSmall { budget: u64, population: usize },
    #[error(transparent)]
    Backend(E),
    /// The journal failed: a checkpoint could not be written, or a stored
    /// batch is not what this run computes.
    #[error("{0}")]
    Journal(String),
}

/// Where the evaluated arms go while the search runs, one batch at a time
/// in the order of the results file, and where a resumed search finds the
/// batches an earlier run of it stored. The search is a pure function of
/// the objectives it is shown, so replaying the stored ones brings it back
/// to where it stopped.
pub(crate) trait Journal {
    /// The records of the next batch, if an earlier run stored it;
    /// `samples` are the arms this run puts in it.
    fn replay(&mut self, scenario: &Scenario, samples: &[ArmSample]) -> Result<Option<Vec<ArmRecord>>, String>;
    /// The next batch of evaluated arms. A stored batch must equal them.
    fn commit(&mut self, rows: &[Evaluated]) -> Result<(), String>;
}

/// Batch `batch` of arms: from the journal where it has them, else run.
fn evaluate<R: BatchRunner>(
    scenario: &Scenario,
    runner: &mut R,
    journal: &mut impl Journal,
    batch: usize,
    samples: &[ArmSample],
    progress: &AtomicU64,
) -> Result<Vec<ArmRecord>, WorstError<R::Error>> {
    match journal.replay(scenario, samples).map_err(WorstError::Journal)? {
        Some(records) => Ok(records),
        None => runner.run_batch(scenario, batch, samples, progress).map_err(WorstError::Backend),
    }
}

/// The objective of a record: +∞ where it diverged, NaN where null.
pub(crate) fn objective_of(layout: &ResultsLayout, name: &str, record: &ArmRecord) -> f64 {
    if record.stats().is_none() {
        return f64::INFINITY;
    }
    layout.value_of(name, record).flatten().unwrap_or(f64::NAN)
}

/// Checks the settings against the scenario before anything runs.
pub(crate) fn check<E>(scenario: &Scenario, sampling: &Sampling, settings: &WorstSettings) -> Result<(), WorstError<E>> {
    if !ResultsLayout::objective_names().contains(&settings.objective) {
        return Err(WorstError::UnknownObjective(settings.objective.clone(), ResultsLayout::objective_names().join(", ")));
    }
    if SearchSpace::new(scenario, sampling).dimensions().is_empty() {
        return Err(WorstError::NothingToVary);
    }
    if settings.budget < 2 * settings.population as u64 {
        return Err(WorstError::BudgetTooSmall { budget: settings.budget, population: settings.population });
    }
    Ok(())
}

/// Runs Monte Carlo and the search, `budget` arms each, on `runner`;
/// `progress` counts simulated arms, and `journal` is given each batch of
/// evaluated arms as it completes. Every evaluated arm, Monte Carlo's
/// first, in order.
pub(crate) fn search<R: BatchRunner>(
    scenario: &Scenario,
    sampling: &Sampling,
    settings: &WorstSettings,
    runner: &mut R,
    journal: &mut impl Journal,
    progress: &AtomicU64,
) -> Result<Vec<Evaluated>, WorstError<R::Error>> {
    check(scenario, sampling, settings)?;
    let layout = ResultsLayout::for_scenario(scenario);
    search_by(scenario, sampling, settings, &|r| objective_of(&layout, &settings.objective, r), runner, journal, progress)
}

/// [`search`] maximizing `objective` (+∞ where an arm diverged, NaN where
/// it has no value) rather than a column: `settings.objective` only names it.
pub(crate) fn search_by<R: BatchRunner>(
    scenario: &Scenario,
    sampling: &Sampling,
    settings: &WorstSettings,
    objective: &dyn Fn(&ArmRecord) -> f64,
    runner: &mut R,
    journal: &mut impl Journal,
    progress: &AtomicU64,
) -> Result<Vec<Evaluated>, WorstError<R::Error>> {
    let space = SearchSpace::new(scenario, sampling);
    if space.dimensions().is_empty() {
        return Err(WorstError::NothingToVary);
    }
    if settings.budget < 2 * settings.population as u64 {
        return Err(WorstError::BudgetTooSmall { budget: settings.budget, population: settings.population });
    }
    let lambda = settings.population as u64;
    let mut out = Vec::new();
    // Plain Monte Carlo: arms 0..budget of the sweep with this seed.
    let sampler = Sampler::new(scenario, sampling, settings.seed, settings.budget);
    let mut batch = 0;
    let mut first = 0;
    while first < settings.budget {
        let end = (first + settings.batch.max(1) as u64).min(settings.budget);
        let samples: Vec<ArmSample> = (first..end).map(|i| sampler.sample(i)).collect();
        let records = evaluate(scenario, runner, journal, batch, &samples, progress)?;
        let rows: Vec<Evaluated> = records
            .into_iter()
            .map(|r| {
                let generation = r.sample.index / lambda;
                Evaluated { objective: objective(&r), record: r, origin: Origin::MonteCarlo, generation, restart: 0 }
            })
            .collect();
        journal.commit(&rows).map_err(WorstError::Journal)?;
        out.extend(rows);
        batch += 1;
        first = end;
    }
    // The search's first generation: Monte Carlo's first λ arms; its mean
    // the worst of them.
    let seed_rows: Vec<Evaluated> =
        out.iter().take(settings.population).map(|e| Evaluated { origin: Origin::Search, ..e.clone() }).collect();
    let start = cmaes::best_index(&seed_rows.iter().map(|e| e.objective).collect::<Vec<_>>()).unwrap_or(0);
    let mean = space.coordinates_of(&seed_rows[start].record.sample.arm);
    journal.commit(&seed_rows).map_err(WorstError::Journal)?;
    out.extend(seed_rows);
    let cma = CmaSettings { seed: settings.seed, budget: settings.budget - lambda, population: settings.population, sigma0: 0.3 };
    let mut next_index = settings.budget;
    cmaes::maximize(&mean, &cma, |generation, restart, points| {
        let samples: Vec<ArmSample> = points.iter().enumerate().map(|(k, u)| space.arm_at(next_index + k as u64, u)).collect();
        next_index += samples.len() as u64;
        batch += 1;
        let records = evaluate(scenario, runner, journal, batch, &samples, progress)?;
        let rows: Vec<Evaluated> = records
            .into_iter()
            .map(|r| Evaluated { objective: objective(&r), record: r, origin: Origin::Search, generation: generation + 1, restart })
            .collect();
        journal.commit(&rows).map_err(WorstError::Journal)?;
        let values = rows.iter().map(|r| r.objective).collect();
        out.extend(rows);
        Ok(values)
    })?;
    Ok(out)
}

/// The running maximum of the objective over the arms of `origin`, in
/// order, of rows given as (origin, objective): (arms simulated so far,
/// best so far).
pub(crate) fn best_so_far(rows: &[(Origin, f64)], origin: Origin) -> Vec<(u64, f64)> {
    let mut best = f64::NEG_INFINITY;
    rows.iter()
        .filter(|r| r.0 == origin)
        .enumerate()
        .map(|(k, &(_, objective))| {
            if !objective.is_nan() {
                best = best.max(objective);
            }
            (k as u64 + 1, best)
        })
        .collect()
}

/// The worst arm of `origin`: the first of the largest objective.
pub(crate) fn worst(rows: &[Evaluated], origin: Origin) -> Option<&Evaluated> {
    let of: Vec<&Evaluated> = rows.iter().filter(|r| r.origin == origin).collect();
    cmaes::best_index(&of.iter().map(|r| r.objective).collect::<Vec<_>>()).map(|k| of[k])
}
