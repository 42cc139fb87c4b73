//! Cross-validation of backends and precisions (`rled validate`): the same
//! arms on CPU f64 (the reference), CPU f32, GPU f32 and GPU f64, compared
//! statistic by statistic. Tolerances and their reasoning: docs/validation.md.

use super::sweep::ArmRecord;
use crate::sim::stats::Class;
use crate::sim::STATISTICS;

/// |a − b| / |b|, 0 when equal (both NaN included), ∞ when only one is NaN.
pub(crate) fn relative_difference(a: f64, b: f64) -> f64 {
    if a == b || (a.is_nan() && b.is_nan()) {
        0.0
    } else if a.is_nan() || b.is_nan() {
        f64::INFINITY
    } else {
        (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
    }
}

/// How one statistic differs between two runs of the same arms.
#[derive(Clone, Debug, PartialEq)]
pub struct ColumnDiff {
    pub column: &'static str,
    pub max: f64,
    pub median: f64,
    /// The arm of the largest difference.
    pub worst_arm: u64,
}

/// The comparison of one run against the reference.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// One entry per compared statistic.
    pub columns: Vec<ColumnDiff>,
    /// Arms that diverged in one run and not in the other.
    pub status_mismatches: Vec<u64>,
}

impl Comparison {
    /// The largest difference over all columns.
    pub fn max(&self) -> f64 {
        self.columns.iter().map(|c| c.max).fold(0.0, f64::max)
    }
}

/// Compares `other` with `reference`, arm by arm (same arms, same order).
pub fn compare(reference: &[ArmRecord], other: &[ArmRecord]) -> Comparison {
    assert_eq!(reference.len(), other.len(), "compare the same arms");
    let mut status_mismatches = Vec::new();
    let mut both = Vec::new();
    for (r, o) in reference.iter().zip(other) {
        debug_assert_eq!(r.sample.index, o.sample.index);
        match (r.stats(), o.stats()) {
            (Some(a), Some(b)) => both.push((r.sample.index, *a, *b)),
            (None, None) => {}
            _ => status_mismatches.push(r.sample.index),
        }
    }
    let columns = STATISTICS
        .iter()
        .enumerate()
        .map(|(k, stat)| {
            let name = stat.column;
            let mut d: Vec<(f64, u64)> = both.iter().map(|(i, a, b)| (relative_difference(b.to_array()[k], a.to_array()[k]), *i)).collect();
            d.sort_by(|x, y| x.0.total_cmp(&y.0));
            let (max, worst_arm) = d.last().copied().unwrap_or((0.0, 0));
            let median = if d.is_empty() { 0.0 } else { d[d.len() / 2].0 };
            ColumnDiff { column: name, max, median, worst_arm }
        })
        .collect();
    Comparison { columns, status_mismatches }
}

/// A backend/precision pair checked by `rled validate`, and the largest
/// relative difference it tolerates on the statistics of each class of the
/// table (None: reported, not held to a bound).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Check {
    pub run: &'static str,
    pub against: &'static str,
    /// Per [`Class`], in [`Class::ALL`] order: Tail, Peak, Ratio, Amplified, Window.
    pub tolerance: [Option<f64>; 5],
}

impl Check {
    pub fn tolerance_of(&self, class: Class) -> Option<f64> {
        self.tolerance[Class::ALL.iter().position(|c| *c == class).expect("every class is in ALL")]
    }

    /// The statistics whose largest difference exceeds their class's
    /// tolerance: (column, difference, tolerance).
    pub fn exceeded(&self, cmp: &Comparison) -> Vec<(&'static str, f64, f64)> {
        cmp.columns
            .iter()
            .zip(&STATISTICS)
            .filter_map(|(c, s)| self.tolerance_of(s.class).filter(|t| c.max > *t).map(|t| (c.column, c.max, t)))
            .collect()
    }
}

/// The checks and their tolerances (measured and argued in docs/validation.md).
/// f32 is integrated in error coordinates, so it keeps the digits of the
/// small quantities: its tail statistics agree with f64 to 10⁻⁶ on the full
/// horizon of the default sweep (measured), held here to 10⁻⁴. The window
/// statistics are held to a bound only between f64 implementations: a
/// marginal (47) moves t_hyp by whole stretches; they are reported in f32.
pub const CHECKS: [Check; 4] = [
    Check { run: "gpu-f64", against: "cpu-f64", tolerance: [Some(1e-9), Some(1e-9), Some(1e-9), Some(1e-7), Some(1e-9)] },
    Check { run: "cpu-f32", against: "cpu-f64", tolerance: [Some(1e-4), Some(1e-4), Some(1e-3), Some(1e-3), None] },
    Check { run: "gpu-f32", against: "cpu-f64", tolerance: [Some(1e-4), Some(1e-4), Some(1e-3), Some(1e-3), None] },
    Check { run: "gpu-f32", against: "cpu-f32", tolerance: [Some(1e-4), Some(1e-4), Some(1e-3), Some(1e-3), None] },
];

/// Arms whose diverged status the CPU f64 reference itself cannot decide:
/// it changes when dt is halved. A backend that disagrees with the
/// reference on such an arm is not wrong (docs/validation.md).
pub(crate) fn marginal_arms(
    scenario: &crate::scenario::Scenario,
    samples: &[super::sampling::ArmSample],
    arms: &[u64],
) -> Result<Vec<u64>, crate::scenario::ScenarioError> {
    use super::sweep::{BatchRunner, CpuRunner};
    let half = scenario.clone().with_overrides(Some(scenario.dt() / 2.0), None)?;
    let subset: Vec<_> = samples.iter().filter(|s| arms.contains(&s.index)).copied().collect();
    let progress = std::sync::atomic::AtomicU64::new(0);
    let mut cpu = CpuRunner::new(crate::sim::Precision::F64);
    let a = cpu.run_batch(scenario, 0, &subset, &progress).unwrap_or_else(|e| match e {});
    let b = cpu.run_batch(&half, 0, &subset, &progress).unwrap_or_else(|e| match e {});
    Ok(a.iter().zip(&b).filter(|(x, y)| x.stats().is_some() != y.stats().is_some()).map(|(x, _)| x.sample.index).collect())
}
