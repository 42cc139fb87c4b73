//! Cross-validation of backends and precisions (`rled validate`): the same
//! arms on CPU f64 (the reference), CPU f32, GPU f32 and GPU f64, compared
//! statistic by statistic. Tolerances and their reasoning: docs/validation.md.

use crate::integration::ArmStats;
use crate::sweep::ArmRecord;

/// The compared statistics (SPEC §9), with accessors.
pub const COLUMNS: [(&str, fn(&ArmStats) -> f64); 10] = [
    ("r_tail_max", |s| s.r_tail_max),
    ("e_tail_max", |s| s.e_tail_max),
    ("edot_tail_max", |s| s.edot_tail_max),
    ("e_tail_rms", |s| s.e_tail_rms),
    ("uE_abs_max", |s| s.u_e_abs_max),
    ("I_abs_max", |s| s.i_abs_max),
    ("tau_abs_max", |s| s.tau_abs_max),
    ("ratio_L_max", |s| s.ratio_l_max),
    ("ratio_E_max", |s| s.ratio_e_max),
    ("envelope_ratio_max", |s| s.envelope_ratio_max),
];

/// |a − b| / |b|, 0 when equal (both NaN included), ∞ when only one is NaN.
pub fn relative_difference(a: f64, b: f64) -> f64 {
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
    pub columns: Vec<ColumnDiff>,
    /// Arms that diverged in one run and not in the other.
    pub status_mismatches: Vec<u64>,
}

impl Comparison {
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
    let columns = COLUMNS
        .iter()
        .map(|(name, get)| {
            let mut d: Vec<(f64, u64)> = both.iter().map(|(i, a, b)| (relative_difference(get(b), get(a)), *i)).collect();
            d.sort_by(|x, y| x.0.total_cmp(&y.0));
            let (max, worst_arm) = d.last().copied().unwrap_or((0.0, 0));
            let median = if d.is_empty() { 0.0 } else { d[d.len() / 2].0 };
            ColumnDiff { column: name, max, median, worst_arm }
        })
        .collect();
    Comparison { columns, status_mismatches }
}

/// A backend/precision pair checked by `rled validate`, and the largest
/// relative difference of any statistic it tolerates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Check {
    pub run: &'static str,
    pub against: &'static str,
    pub tolerance: f64,
}

/// The checks and their tolerances (measured and argued in docs/validation.md).
pub const CHECKS: [Check; 4] = [
    Check { run: "gpu-f64", against: "cpu-f64", tolerance: 1e-9 },
    Check { run: "cpu-f32", against: "cpu-f64", tolerance: 5e-2 },
    Check { run: "gpu-f32", against: "cpu-f64", tolerance: 5e-2 },
    Check { run: "gpu-f32", against: "cpu-f32", tolerance: 1e-2 },
];
