//! The worst-case search on an n-link arm (model.md §13, as
//! [`super::worst`] does it for the paper's arm): CMA-ES
//! ([`super::cmaes`]) over the unit cube of every range a sweep of the
//! scenario samples ([`ChainSpace`]), each generation one batch of lane
//! groups, beside plain Monte Carlo at the same number of arms. The
//! search's first generation is Monte Carlo's first arms (not simulated
//! twice), its first mean the worst of them. What it finds is a lower bound
//! on the worst case over the ranges, never a proof of it.

use super::chain::{run_chain_samples, ChainRecord, ChainSample, ChainSampler};
use super::cmaes::{self, CmaSettings};
use super::results::columns as names;
use super::sampling::{lerp, log_lerp};
use super::worst::{Origin, WorstSettings};
use crate::numeric::SimdPath;
use crate::plant::chain::params::CHAIN_PARAMS;
use crate::plant::{Chain, Disturbance, JointSines, MAX_HARMONICS};
use crate::scenario::chain::{ChainSampling, ChainScenario};
use crate::scenario::{SamplingMethod, SignalRanges};
use crate::sim::STATISTICS;
use std::sync::atomic::AtomicU64;

/// What one coordinate of the search sets.
#[derive(Clone, Copy, Debug, PartialEq)]
enum ChainTarget {
    /// Row `row` of the parameter table at joint `joint`.
    Param {
        joint: usize,
        row: usize,
    },
    /// A torque (false) or voltage (true) disturbance of `joint`: harmonic
    /// `harmonic`'s amplitude (0), frequency (1) or phase (2).
    Signal {
        voltage: bool,
        joint: usize,
        harmonic: usize,
        part: usize,
    },
    E0(usize),
    Edot0(usize),
}

/// One coordinate of the search: its column name, its range, what it sets.
#[derive(Clone, Debug)]
pub(crate) struct ChainDimension {
    pub name: String,
    pub range: [f64; 2],
    /// Searched on a log scale (the link and motor values of a `loguniform` sweep).
    log: bool,
    target: ChainTarget,
}

/// The search space of an n-link scenario's sweep: one coordinate in
/// [0, 1] per sampled range that is not a single value.
pub(crate) struct ChainSpace<'a> {
    scenario: &'a ChainScenario,
    sampling: &'a ChainSampling,
    dims: Vec<ChainDimension>,
}

impl<'a> ChainSpace<'a> {
    pub(crate) fn new(scenario: &'a ChainScenario, sampling: &'a ChainSampling) -> Self {
        let n = scenario.joints();
        let mut dims = Vec::new();
        let log = sampling.method == SamplingMethod::LogUniform;
        for (joint, rows) in sampling.ranges.iter().enumerate() {
            for (row, range) in rows.iter().enumerate() {
                if range[0] < range[1] {
                    let name = format!("{}{}{}", names::PARAM_PREFIX, CHAIN_PARAMS[row].column, joint + 1);
                    dims.push(ChainDimension { name, range: *range, log, target: ChainTarget::Param { joint, row } });
                }
            }
        }
        for (prefix, voltage, ranges) in [("tl", false, &sampling.torque), ("te", true, &sampling.voltage)] {
            let Some(r) = ranges else { continue };
            for joint in 0..n {
                for harmonic in 0..r.harmonics.min(MAX_HARMONICS) {
                    for (part, (what, range)) in [("amp", r.amp), ("freq", r.freq), ("phase", r.phase)].into_iter().enumerate() {
                        if range[0] < range[1] {
                            let name = format!("{prefix}{}_{what}{harmonic}", joint + 1);
                            dims.push(ChainDimension {
                                name,
                                range,
                                log: false,
                                target: ChainTarget::Signal { voltage, joint, harmonic, part },
                            });
                        }
                    }
                }
            }
        }
        for (prefix, range, initial) in [("e0", sampling.e0, true), ("ed0", sampling.edot0, false)] {
            let Some(range) = range.filter(|r| r[0] < r[1]) else { continue };
            for j in 0..n {
                let target = if initial { ChainTarget::E0(j) } else { ChainTarget::Edot0(j) };
                dims.push(ChainDimension { name: format!("{prefix}_{}", j + 1), range, log: false, target });
            }
        }
        ChainSpace { scenario, sampling, dims }
    }

    pub(crate) fn dimensions(&self) -> &[ChainDimension] {
        &self.dims
    }

    /// The arm at point `u` of the cube (one coordinate per dimension,
    /// clamped to [0, 1]), numbered `index`; what is not a dimension keeps
    /// its single value.
    pub(crate) fn arm_at(&self, index: u64, u: &[f64]) -> ChainSample {
        assert_eq!(u.len(), self.dims.len(), "one coordinate per dimension");
        let (s, sampling) = (self.scenario, self.sampling);
        let n = s.joints();
        let value = |k: usize| {
            let (d, u) = (&self.dims[k], u[k].clamp(0.0, 1.0));
            if d.log {
                log_lerp(d.range, u)
            } else {
                lerp(d.range, u)
            }
        };
        let find = |t: ChainTarget| self.dims.iter().position(|d| d.target == t).map(value);
        let mut values: Vec<[f64; crate::plant::chain::params::N_CHAIN_PARAMS]> =
            sampling.ranges.iter().map(|rows| rows.map(|r| r[0])).collect();
        for (k, d) in self.dims.iter().enumerate() {
            if let ChainTarget::Param { joint, row } = d.target {
                values[joint][row] = value(k);
            }
        }
        let signal = |voltage: bool, ranges: &Option<SignalRanges>, fixed: JointSines<f64, Chain>| match ranges {
            Some(r) => super::sampling::signal_from::<Chain>(r, n, |offset, range| {
                let (joint, harmonic, part) = (offset / 3 / MAX_HARMONICS, offset / 3 % MAX_HARMONICS, offset % 3);
                find(ChainTarget::Signal { voltage, joint, harmonic, part }).unwrap_or(range[0])
            }),
            None => fixed,
        };
        let torque = signal(false, &sampling.torque, s.disturbance().torque);
        let voltage = signal(true, &sampling.voltage, s.disturbance().voltage);
        let initial = |range: Option<[f64; 2]>, fixed: &[f64], t: fn(usize) -> ChainTarget| -> Vec<f64> {
            match range {
                Some(r) => (0..n).map(|j| find(t(j)).unwrap_or(r[0])).collect(),
                None => fixed.to_vec(),
            }
        };
        let e0 = initial(sampling.e0, s.e0(), ChainTarget::E0);
        let edot0 = initial(sampling.edot0, s.edot0(), ChainTarget::Edot0);
        ChainSample::new(s, index, values, Disturbance { torque, voltage }, &e0, &edot0)
    }

    /// The value of every dimension in `sample`.
    pub(crate) fn values_of(&self, sample: &ChainSample) -> Vec<f64> {
        let d = &sample.arm.disturbance;
        self.dims
            .iter()
            .map(|dim| match dim.target {
                ChainTarget::Param { joint, row } => sample.values[joint][row],
                ChainTarget::Signal { voltage, joint, harmonic, part } => {
                    let s = if voltage { &d.voltage.joint[joint] } else { &d.torque.joint[joint] };
                    [s.amp, s.freq, s.phase][part][harmonic]
                }
                ChainTarget::E0(j) => sample.arm.e0[j],
                ChainTarget::Edot0(j) => sample.arm.edot0[j],
            })
            .collect()
    }

    /// The point of the cube at which [`ChainSpace::arm_at`] gives `sample`
    /// (to rounding).
    pub(crate) fn coordinates_of(&self, sample: &ChainSample) -> Vec<f64> {
        self.dims
            .iter()
            .zip(self.values_of(sample))
            .map(|(dim, v)| {
                let [lo, hi] = dim.range;
                let u = if dim.log { (v.ln() - lo.ln()) / (hi.ln() - lo.ln()) } else { (v - lo) / (hi - lo) };
                u.clamp(0.0, 1.0)
            })
            .collect()
    }
}

/// One evaluated arm of the search.
#[derive(Clone, Debug)]
pub(crate) struct ChainEvaluated {
    pub record: ChainRecord,
    pub origin: Origin,
    /// The search's generation (over restarts); for Monte Carlo, the
    /// generation of the search that had then used as many arms.
    pub generation: u64,
    /// The search's run: 0, then each IPOP restart.
    pub restart: u32,
    /// The objective: +∞ where the arm diverged, NaN where it has no value.
    pub objective: f64,
}

/// The statistics and ratios a search can maximize on an n-link arm.
pub(crate) fn chain_objective_names() -> Vec<String> {
    let mut out: Vec<String> = STATISTICS.iter().map(|s| s.column.to_string()).collect();
    out.extend([names::R_RATIO, names::E_RATIO, names::V_RATIO].map(String::from));
    out
}

/// The objective `name` of a record of a run of the robust controller or
/// not: +∞ where it diverged, NaN where it has no value (a robust-only
/// statistic, or a ratio to an ultimate bound, of a corrective run: the
/// results file leaves those null).
pub(crate) fn chain_objective(name: &str, record: &ChainRecord, robust: bool) -> f64 {
    let Some(stats) = record.outcome.ok() else { return f64::INFINITY };
    if let Some(k) = STATISTICS.iter().position(|s| s.column == name) {
        return stats.to_array()[k];
    }
    let Some(t) = record.theorem.theory.filter(|_| robust) else { return f64::NAN };
    match name {
        n if n == names::R_RATIO => stats.r_tail_max / t.r_ult_pred,
        n if n == names::E_RATIO => stats.e_tail_max / t.e_ult_pred,
        n if n == names::V_RATIO => stats.v_tail_max / t.v_ult_pred,
        _ => f64::NAN,
    }
}

/// Where an n-link search's evaluated arms go, batch by batch, and from
/// which an interrupted search resumes (the paper arm's
/// [`super::worst::Journal`]).
pub(crate) trait ChainJournal {
    /// The stored records of the next batch, for `samples`, where an earlier
    /// run stored it (a resumed search); `None`: simulate them.
    fn replay(&mut self, samples: &[ChainSample]) -> Result<Option<Vec<ChainRecord>>, String>;
    /// Keeps a batch of evaluated arms (a replayed one is checked instead).
    fn commit(&mut self, rows: &[ChainEvaluated]) -> Result<(), String>;
}

/// Monte Carlo and the search, `settings.budget` arms each, on the CPU's
/// `path` lanes on the current rayon pool, each batch (of Monte Carlo, then
/// per generation) replayed from or kept in `journal`; `progress` counts
/// simulated arms. Every evaluated arm, Monte Carlo's first, in order. The
/// caller has checked the objective's name, that the space has a
/// dimension, and that the budget holds two generations.
pub(crate) fn chain_search(
    s: &ChainScenario,
    sampling: &ChainSampling,
    settings: &WorstSettings,
    path: SimdPath,
    journal: &mut impl ChainJournal,
    progress: &AtomicU64,
) -> Result<Vec<ChainEvaluated>, String> {
    let space = ChainSpace::new(s, sampling);
    let robust = s.kind() == crate::scenario::ControllerKind::Robust;
    let objective = |r: &ChainRecord| chain_objective(&settings.objective, r, robust);
    let lambda = settings.population as u64;
    let mut out: Vec<ChainEvaluated> = Vec::new();
    let evaluate = |journal: &mut dyn ChainJournal, samples: Vec<ChainSample>| -> Result<Vec<ChainRecord>, String> {
        match journal.replay(&samples)? {
            Some(records) => Ok(records),
            None => Ok(run_chain_samples(s, samples, path, progress)),
        }
    };
    // Plain Monte Carlo: arms 0..budget of the sweep with this seed.
    let sampler = ChainSampler::new(s, sampling, settings.seed, settings.budget);
    let mut first = 0;
    while first < settings.budget {
        let end = (first + settings.batch.max(1) as u64).min(settings.budget);
        let records = evaluate(journal, (first..end).map(|i| sampler.sample(i)).collect())?;
        let rows: Vec<ChainEvaluated> = records
            .into_iter()
            .map(|r| {
                let generation = r.sample.index / lambda;
                ChainEvaluated { objective: objective(&r), record: r, origin: Origin::MonteCarlo, generation, restart: 0 }
            })
            .collect();
        journal.commit(&rows)?;
        out.extend(rows);
        first = end;
    }
    // The search's first generation: Monte Carlo's first λ arms; its mean
    // the worst of them.
    let seed_rows: Vec<ChainEvaluated> =
        out.iter().take(settings.population).map(|e| ChainEvaluated { origin: Origin::Search, ..e.clone() }).collect();
    let start = cmaes::best_index(&seed_rows.iter().map(|e| e.objective).collect::<Vec<_>>()).unwrap_or(0);
    let mean = space.coordinates_of(&seed_rows[start].record.sample);
    journal.commit(&seed_rows)?;
    out.extend(seed_rows);
    let cma = CmaSettings { seed: settings.seed, budget: settings.budget - lambda, population: settings.population, sigma0: 0.3 };
    let mut next_index = settings.budget;
    cmaes::maximize(&mean, &cma, |generation, restart, points| -> Result<Vec<f64>, String> {
        let samples: Vec<ChainSample> = points.iter().enumerate().map(|(k, u)| space.arm_at(next_index + k as u64, u)).collect();
        next_index += samples.len() as u64;
        let rows: Vec<ChainEvaluated> = evaluate(journal, samples)?
            .into_iter()
            .map(|r| ChainEvaluated { objective: objective(&r), record: r, origin: Origin::Search, generation: generation + 1, restart })
            .collect();
        journal.commit(&rows)?;
        let values = rows.iter().map(|r| r.objective).collect();
        out.extend(rows);
        Ok(values)
    })?;
    Ok(out)
}

/// The worst arm of `origin`: the first of the largest objective.
pub(crate) fn chain_worst(rows: &[ChainEvaluated], origin: Origin) -> Option<&ChainEvaluated> {
    let of: Vec<&ChainEvaluated> = rows.iter().filter(|r| r.origin == origin).collect();
    cmaes::best_index(&of.iter().map(|r| r.objective).collect::<Vec<_>>()).map(|k| of[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The point of a sampled arm gives that arm back: its values,
    /// disturbances and initial errors, to rounding.
    #[test]
    fn an_arm_s_coordinates_give_it_back() {
        let uniform = include_str!("../../scenarios/mc_puma560_box30.toml");
        // And on a log scale: a loguniform sweep's values are searched in ln.
        let log = uniform.replace("method = \"uniform\"", "method = \"loguniform\"");
        assert_ne!(uniform, log);
        for text in [uniform, &log] {
            coordinates_give_the_arm_back(text);
        }
    }

    fn coordinates_give_the_arm_back(text: &str) {
        let s = ChainScenario::parse(text, "mc_puma560_box30", None).expect("the built-in parses");
        let sampling = s.sampling().expect("a sweep");
        let space = ChainSpace::new(&s, sampling);
        assert!(space.dimensions().len() > 60, "{} dimensions", space.dimensions().len());
        let sampler = ChainSampler::new(&s, sampling, 3, 10);
        for i in 0..10 {
            let a = sampler.sample(i);
            let b = space.arm_at(i, &space.coordinates_of(&a));
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * (1.0 + x.abs());
            for (va, vb) in a.values.iter().flatten().zip(b.values.iter().flatten()) {
                assert!(close(*va, *vb), "arm {i}: {va} against {vb}");
            }
            for j in 0..s.joints() {
                let (ta, tb) = (a.arm.disturbance.torque.joint[j], b.arm.disturbance.torque.joint[j]);
                assert!(close(ta.amp[0], tb.amp[0]) && close(ta.freq[0], tb.freq[0]) && close(ta.phase[0], tb.phase[0]));
                assert!(close(a.arm.e0[j], b.arm.e0[j]) && close(a.arm.edot0[j], b.arm.edot0[j]));
            }
            assert_eq!(a.in_box, b.in_box);
        }
    }
}
