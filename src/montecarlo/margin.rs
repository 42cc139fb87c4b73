//! The robustness margin (docs/margin.md): the largest box scale s* at
//! which every arm of the scaled box (`Scenario::with_box_scale`) meets a
//! spec, bracketed by bisection on s. At each s, Monte Carlo and the
//! CMA-ES worst-case search ([`super::worst::search_by`]) look for an arm
//! that fails the spec, maximizing its violation ([`Spec::violation`]).
//!
//! What it finds is a bracket: a lower bound (the largest s at which no
//! arm was found failing: found by search, not a certificate) and an upper
//! bound (the smallest s at which an arm fails: a witness, which a single
//! run reproduces).

use super::results::ResultsLayout;
use super::sweep::{ArmRecord, BatchRunner};
use super::worst::{self, Evaluated, Journal, Origin, WorstError, WorstSettings};
use crate::plant::model::PARAMS;
use crate::scenario::{Scenario, ScenarioError};
use std::sync::atomic::AtomicU64;

use crate::control::theory::THEOREM_SLACK;

/// How a statistic is held to its limit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Comparison {
    AtMost,
    AtLeast,
}

/// One per-arm condition of a spec.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Condition {
    /// A column of the results (a statistic, a theory column, a sampled
    /// input) at most or at least `limit`.
    Bound { column: String, comparison: Comparison, limit: f64 },
    /// Theorem 3.1 observed: the hypothesis window (47) holds from some
    /// t_hyp to the end, and in it V and ‖r‖ stay within the theorem's
    /// bounds (lyap_ratio_max and envelope_hyp_ratio_max at most 1, with
    /// the report's slack).
    Theorem,
}

impl Condition {
    /// As `--spec` takes it.
    pub(crate) fn text(&self) -> String {
        match self {
            Condition::Bound { column, comparison, limit } => {
                format!("{column}{}{limit:e}", if *comparison == Comparison::AtMost { "<=" } else { ">=" })
            }
            Condition::Theorem => "theorem".into(),
        }
    }

    /// The statistic the condition holds, as the plots and tables name it.
    pub(crate) fn statistic(&self) -> String {
        match self {
            Condition::Bound { column, .. } => column.clone(),
            Condition::Theorem => "max(lyap_ratio_max, envelope_hyp_ratio_max)".into(),
        }
    }

    /// The line the statistic must stay on the right side of.
    pub(crate) fn limit(&self) -> f64 {
        match self {
            Condition::Bound { limit, .. } => *limit,
            Condition::Theorem => 1.0 + THEOREM_SLACK,
        }
    }

    /// The statistic of a record: +∞ where the arm diverged (or, for the
    /// theorem, has no hypothesis window), NaN where it has no value.
    pub(crate) fn value(&self, layout: &ResultsLayout, record: &ArmRecord) -> f64 {
        let column = |name: &str| layout.value_of(name, record).flatten().unwrap_or(f64::NAN);
        let Some(stats) = record.stats() else {
            return if matches!(self, Condition::Bound { comparison: Comparison::AtLeast, .. }) {
                f64::NEG_INFINITY
            } else {
                f64::INFINITY
            };
        };
        match self {
            Condition::Bound { column: name, .. } => column(name),
            Condition::Theorem if !stats.t_hyp.is_finite() => f64::INFINITY,
            Condition::Theorem => stats.lyap_ratio_max.max(stats.envelope_hyp_ratio_max),
        }
    }

    /// How far a record is beyond the condition: > 0 where it fails, the
    /// distance relative to the limit (absolute where the limit is 0); +∞
    /// where the arm diverged; NaN, a failure, where it has no value.
    pub(crate) fn violation(&self, layout: &ResultsLayout, record: &ArmRecord) -> f64 {
        if record.stats().is_none() {
            return f64::INFINITY;
        }
        let v = self.value(layout, record);
        let limit = self.limit();
        let over = match self {
            Condition::Bound { comparison: Comparison::AtLeast, .. } => limit - v,
            _ => v - limit,
        };
        if limit == 0.0 {
            over
        } else {
            over / limit.abs()
        }
    }
}

/// A conjunction of per-arm conditions: an arm meets it where it meets
/// every one.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Spec {
    pub conditions: Vec<Condition>,
}

impl Spec {
    /// The spec of `--spec` texts (`COLUMN<=V`, `COLUMN>=V`, `theorem`),
    /// for a scenario whose results have `layout`'s columns (`robust`:
    /// whether its controller is the robust one, which alone has theory
    /// columns and the theorem).
    pub(crate) fn parse(texts: &[String], layout: &ResultsLayout, robust: bool) -> Result<Spec, String> {
        if texts.is_empty() {
            return Err("give at least one --spec (e.g. --spec 'e_tail_max<=1e-3', --spec theorem)".into());
        }
        let mut columns = ResultsLayout::objective_names();
        columns.extend(layout.input_names());
        let theory: Vec<String> = ResultsLayout::objective_names().into_iter().skip(crate::sim::STATISTICS.len()).collect();
        let mut conditions = Vec::new();
        for text in texts {
            let t = text.trim();
            let condition = if t == "theorem" {
                if !robust {
                    return Err(format!("--spec {t}: Theorem 3.1 is the robust controller's; this scenario's is corrective"));
                }
                Condition::Theorem
            } else {
                let (column, comparison, limit) = match (t.split_once("<="), t.split_once(">=")) {
                    (Some((c, v)), None) => (c, Comparison::AtMost, v),
                    (None, Some((c, v))) => (c, Comparison::AtLeast, v),
                    _ => return Err(format!("--spec {t:?}: expected COLUMN<=VALUE, COLUMN>=VALUE or theorem")),
                };
                let column = column.trim();
                if !columns.iter().any(|c| c == column) {
                    return Err(format!(
                        "--spec {t:?}: no column {column:?} in this scenario's results; expected one of {}",
                        columns.join(", ")
                    ));
                }
                if !robust && theory.iter().any(|c| c == column) {
                    return Err(format!(
                        "--spec {t:?}: {column} is a column of the robust controller's theory; this scenario's is corrective"
                    ));
                }
                let limit: f64 = limit.trim().parse().map_err(|_| format!("--spec {t:?}: {:?} is not a number", limit.trim()))?;
                if !limit.is_finite() {
                    return Err(format!("--spec {t:?}: the limit must be a finite number"));
                }
                Condition::Bound { column: column.to_string(), comparison, limit }
            };
            if conditions.contains(&condition) {
                return Err(format!("--spec {t:?} is given twice"));
            }
            conditions.push(condition);
        }
        Ok(Spec { conditions })
    }

    /// The spec as one line: its conditions joined by ` and `.
    pub(crate) fn text(&self) -> String {
        self.conditions.iter().map(Condition::text).collect::<Vec<_>>().join(" and ")
    }

    /// The largest of the conditions' violations: the arm fails the spec
    /// where it is > 0 (or NaN); what the search maximizes.
    pub(crate) fn violation(&self, layout: &ResultsLayout, record: &ArmRecord) -> f64 {
        let each: Vec<f64> = self.conditions.iter().map(|c| c.violation(layout, record)).collect();
        if each.iter().any(|v| v.is_nan()) {
            return f64::NAN;
        }
        each.into_iter().fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Whether a violation fails the spec.
pub(crate) fn fails(violation: f64) -> bool {
    violation.is_nan() || violation > 0.0
}

/// The largest box scale the scenario can take: where a parameter's range
/// (design box or sampled) would reach 0 from its nominal value (its lower
/// bound must stay positive, or for a non-negative parameter not go below
/// 0), or `limit` where that is smaller. Also which range stops it.
pub(crate) fn largest_scale(base: &Scenario, limit: f64) -> (f64, Option<String>) {
    let nominal = base.nominal().to_array();
    let lo = base.design_box().lo.to_array();
    let mut out = (limit, None);
    let sampled = base.sampling().map(|s| s.ranges);
    for (i, p) in PARAMS.iter().enumerate() {
        let mut lows = vec![("design_box", lo[i])];
        if let Some(r) = &sampled {
            if r[i][0] < r[i][1] {
                lows.push(("sampling", r[i][0]));
            }
        }
        for (table, low) in lows {
            if low < nominal[i] && low >= 0.0 {
                let reach = nominal[i] / (nominal[i] - low);
                if reach < out.0 {
                    out = (reach, Some(format!("{table}.ranges.{}'s lower bound reaches 0 at s = {reach}", p.name)));
                }
            }
        }
    }
    out
}

/// Settings of a margin search.
#[derive(Clone, Debug)]
pub(crate) struct MarginSettings {
    /// Each level's Monte Carlo and search: its budget is arms of each.
    pub search: WorstSettings,
    /// The bracket is closed when (upper − lower) ≤ tolerance × upper.
    pub tolerance: f64,
    /// The smallest scale tried before the spec is said to fail at every scale.
    pub min_scale: f64,
    /// The largest scale tried ([`largest_scale`] and `--max-scale`).
    pub max_scale: f64,
}

/// One box scale evaluated: its rows in the evaluated arms, and what they found.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Level {
    pub scale: f64,
    /// Its rows in the search's evaluated arms.
    pub rows: std::ops::Range<usize>,
    /// Arms simulated: Monte Carlo's, then the search's.
    pub monte_carlo: u64,
    pub searched: u64,
    /// The search's IPOP restarts.
    pub restarts: u32,
    /// Arms found failing the spec (of those simulated).
    pub failing: u64,
    /// The row (into the evaluated arms) of the largest violation.
    pub worst_row: usize,
    pub worst_violation: f64,
    /// The worst value of each condition's statistic (the largest of an
    /// at-most condition, the smallest of an at-least one).
    pub worst_values: Vec<f64>,
}

impl Level {
    pub(crate) fn passed(&self) -> bool {
        self.failing == 0
    }
}

/// What the search found.
#[derive(Clone, Debug)]
pub(crate) struct Margin {
    pub levels: Vec<Level>,
    /// Every evaluated arm of every level, in order.
    pub rows: Vec<Evaluated>,
    /// The largest scale at which no arm was found failing, if any.
    pub lower: Option<f64>,
    /// The smallest scale at which an arm failed, if any, and its level.
    pub upper: Option<(f64, usize)>,
    /// The largest scale tried, and what stops the box there (None: `--max-scale`).
    pub max_scale: (f64, Option<String>),
}

/// Why a margin search cannot run.
#[derive(Debug, thiserror::Error)]
pub(crate) enum MarginError<E> {
    #[error(transparent)]
    Search(WorstError<E>),
    #[error(transparent)]
    Scenario(ScenarioError),
}

/// Where the evaluated arms of each level go: a [`Journal`] that is told
/// the scale of the arms it is given next.
pub(crate) trait LevelJournal: Journal {
    fn set_scale(&mut self, scale: f64);
}

/// The scales to evaluate: given whether each evaluated scale passed, the
/// next one, or None where the bracket is closed. Starts at 1 (the design's
/// own box); doubles while the spec holds, up to `max`; halves while it
/// fails, down to `min`; then bisects until (upper − lower) ≤ tol × upper.
pub(crate) fn next_scale(tried: &[(f64, bool)], min: f64, max: f64, tol: f64) -> Option<f64> {
    let lower = tried.iter().filter(|t| t.1).map(|t| t.0).fold(None, |a: Option<f64>, s| Some(a.map_or(s, |a| a.max(s))));
    let upper = tried.iter().filter(|t| !t.1).map(|t| t.0).fold(None, |a: Option<f64>, s| Some(a.map_or(s, |a| a.min(s))));
    match (lower, upper) {
        (None, None) => Some(1f64.clamp(min, max)),
        (Some(lo), None) => (lo < max).then(|| (2.0 * lo).min(max)),
        (None, Some(hi)) => (hi > min).then(|| (hi / 2.0).max(min)),
        (Some(lo), Some(hi)) => (hi - lo > tol * hi).then_some(0.5 * (lo + hi)),
    }
}

/// Brackets the margin of `spec` over the box of `base` scaled by s, on
/// `runner`, each level's arms given to `journal` as they are evaluated.
pub(crate) fn search<R: BatchRunner, J: LevelJournal>(
    base: &Scenario,
    spec: &Spec,
    settings: &MarginSettings,
    runner: &mut R,
    journal: &mut J,
    progress: &AtomicU64,
) -> Result<Margin, MarginError<R::Error>> {
    let layout = ResultsLayout::for_scenario(base);
    let max_scale = largest_scale(base, settings.max_scale);
    // Strictly inside the range that keeps every lower bound positive, and
    // back towards 1 while the scaled box is not one the scenario can take
    // (near a zero lower bound the theory's A_box overflows).
    let (mut max, mut why) = if max_scale.1.is_some() { (max_scale.0 * (1.0 - 1e-3), max_scale.1) } else { max_scale };
    for _ in 0..60 {
        match base.with_box_scale(max) {
            Ok(_) => break,
            Err(e) => {
                why = Some(format!("at s = {max}, {}: {}", e.key, e.reason));
                max = if max > 1.0 { 1.0 + 0.5 * (max - 1.0) } else { 0.5 * max };
            }
        }
    }
    let mut tried: Vec<(f64, bool)> = Vec::new();
    let mut levels = Vec::new();
    let mut rows: Vec<Evaluated> = Vec::new();
    while let Some(scale) = next_scale(&tried, settings.min_scale, max, settings.tolerance) {
        let scaled = base.with_box_scale(scale).map_err(MarginError::Scenario)?;
        let sampling = scaled.sampling().cloned().expect("a margin scenario samples");
        journal.set_scale(scale);
        let violation = |r: &ArmRecord| spec.violation(&layout, r);
        let found =
            worst::search_by(&scaled, &sampling, &settings.search, &violation, runner, journal, progress).map_err(MarginError::Search)?;
        let first = rows.len();
        let level = summarize(scale, first, &found, spec, &layout);
        tried.push((scale, level.passed()));
        rows.extend(found);
        levels.push(level);
    }
    let lower = tried.iter().filter(|t| t.1).map(|t| t.0).reduce(f64::max);
    let upper =
        levels.iter().enumerate().filter(|(_, l)| !l.passed()).map(|(i, l)| (l.scale, i)).reduce(|a, b| if b.0 < a.0 { b } else { a });
    Ok(Margin { levels, rows, lower, upper, max_scale: (max, why) })
}

/// A level's counts and worst values, of its evaluated arms `found` (rows
/// from `first` on); the search's first generation is Monte Carlo's first
/// arms again, counted once.
fn summarize(scale: f64, first: usize, found: &[Evaluated], spec: &Spec, layout: &ResultsLayout) -> Level {
    let simulated: Vec<&Evaluated> = found.iter().filter(|e| !(e.origin == Origin::Search && e.generation == 0)).collect();
    let monte_carlo = simulated.iter().filter(|e| e.origin == Origin::MonteCarlo).count() as u64;
    let searched = simulated.len() as u64 - monte_carlo;
    let failing = simulated.iter().filter(|e| fails(e.objective)).count() as u64;
    let worst = found
        .iter()
        .enumerate()
        .max_by(|a, b| {
            let key = |v: f64| if v.is_nan() { f64::INFINITY } else { v };
            key(a.1.objective).total_cmp(&key(b.1.objective))
        })
        .map_or((first, f64::NAN), |(k, e)| (first + k, e.objective));
    let worst_values = spec
        .conditions
        .iter()
        .map(|c| {
            let values = found.iter().map(|e| c.value(layout, &e.record)).filter(|v| !v.is_nan());
            match c {
                Condition::Bound { comparison: Comparison::AtLeast, .. } => values.fold(f64::INFINITY, f64::min),
                _ => values.fold(f64::NEG_INFINITY, f64::max),
            }
        })
        .collect();
    Level {
        scale,
        rows: first..first + found.len(),
        monte_carlo,
        searched,
        restarts: found.iter().map(|e| e.restart).max().unwrap_or(0),
        failing,
        worst_row: worst.0,
        worst_violation: worst.1,
        worst_values,
    }
}

/// Where the theorem's own predicted bound crosses a tail-bound spec
/// (`e_tail_max<=V` against n√A_box/α, `r_tail_max<=V` against √A_box,
/// both for zero initial errors): the box scale at which the designer's
/// prediction from the scaled box equals V, found by bisection on s (the
/// prediction grows with the box). None where the condition is not such a
/// bound or the controller has no theorem.
pub(crate) fn theory_crossing(base: &Scenario, condition: &Condition, max: f64) -> Option<TheoryCrossing> {
    let Condition::Bound { column, comparison: Comparison::AtMost, limit } = condition else { return None };
    let predicted = |s: f64| -> Option<f64> {
        let t = base.with_box_scale(s).ok()?.box_theory()?;
        match column.as_str() {
            "e_tail_max" => Some(t.e_ult_pred),
            "r_tail_max" => Some(t.r_ult_pred),
            _ => None,
        }
    };
    let (small, large) = (max * 1e-6, max);
    let (at_small, at_large) = (predicted(small)?, predicted(large)?);
    if at_small > *limit {
        return Some(TheoryCrossing::AboveEverywhere { at_smallest: at_small, smallest: small });
    }
    if at_large <= *limit {
        return Some(TheoryCrossing::BelowEverywhere { at_largest: at_large, largest: large });
    }
    let (mut lo, mut hi) = (small, large);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if hi - lo <= 1e-12 * hi {
            break;
        }
        match predicted(mid) {
            Some(v) if v <= *limit => lo = mid,
            _ => hi = mid,
        }
    }
    Some(TheoryCrossing::At(0.5 * (lo + hi)))
}

/// Where the theory's predicted bound meets the spec, in box scales.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum TheoryCrossing {
    /// The prediction equals the spec's limit at this scale.
    At(f64),
    /// Above the limit even at the smallest scale tried.
    AboveEverywhere { at_smallest: f64, smallest: f64 },
    /// Below the limit up to the largest scale the box takes.
    BelowEverywhere { at_largest: f64, largest: f64 },
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bracket of a spec that holds exactly up to `threshold`.
    fn bracket(threshold: f64, min: f64, max: f64, tol: f64) -> (Option<f64>, Option<f64>, usize) {
        let mut tried = Vec::new();
        while let Some(s) = next_scale(&tried, min, max, tol) {
            assert!((min..=max).contains(&s), "{s} outside [{min}, {max}]");
            assert!(!tried.iter().any(|t: &(f64, bool)| t.0 == s), "{s} tried twice");
            tried.push((s, s <= threshold));
            assert!(tried.len() < 200, "the bracket does not close");
        }
        let lower = tried.iter().filter(|t| t.1).map(|t| t.0).reduce(f64::max);
        let upper = tried.iter().filter(|t| !t.1).map(|t| t.0).reduce(f64::min);
        (lower, upper, tried.len())
    }

    #[test]
    fn the_bracket_closes_around_a_known_threshold_within_its_tolerance() {
        for threshold in [0.013, 0.3, 0.999, 1.0, 1.4, 1.77, 3.9] {
            for tol in [0.1, 0.02, 1e-3] {
                let (lo, hi, _) = bracket(threshold, 1e-3, 4.0, tol);
                let (lo, hi) = (lo.unwrap(), hi.unwrap());
                assert!(lo <= threshold && threshold < hi, "{threshold}: [{lo}, {hi}]");
                assert!(hi - lo <= tol * hi, "{threshold}, tol {tol}: [{lo}, {hi}] is wider");
            }
        }
    }

    #[test]
    fn a_spec_that_holds_up_to_the_largest_scale_has_no_upper_bound() {
        let (lo, hi, n) = bracket(10.0, 1e-3, 1.999, 0.01);
        assert_eq!((lo, hi), (Some(1.999), None));
        assert_eq!(n, 2, "1, then the largest scale");
    }

    fn main_job() -> Scenario {
        Scenario::parse(include_str!("../../scenarios/mc_robust_box50.toml"), "mc_robust_box50").unwrap()
    }

    #[test]
    fn the_theory_crossing_is_where_the_scaled_boxs_prediction_meets_the_limit() {
        let base = main_job();
        let (max, _) = largest_scale(&base, 4.0);
        for s in [0.3, 1.0, 1.7] {
            let limit = base.with_box_scale(s).unwrap().box_theory().unwrap().e_ult_pred;
            let c = Condition::Bound { column: "e_tail_max".into(), comparison: Comparison::AtMost, limit };
            match theory_crossing(&base, &c, max * (1.0 - 1e-3)) {
                Some(TheoryCrossing::At(found)) => assert!((found - s).abs() < 1e-6 * s, "{found} vs {s}"),
                other => panic!("{other:?}"),
            }
        }
        let c = Condition::Bound { column: "uE_abs_max".into(), comparison: Comparison::AtMost, limit: 1.0 };
        assert_eq!(theory_crossing(&base, &c, 1.9), None, "no theory of u_E");
    }

    #[test]
    fn the_largest_scale_is_where_a_lower_bound_reaches_zero() {
        let base = main_job();
        let (max, why) = largest_scale(&base, 4.0);
        // ±50% boxes: a lower bound n/2 reaches 0 at s = 2.
        assert_eq!(max, 2.0);
        assert!(why.unwrap().contains("lower bound reaches 0"));
        // Just short of it the box is one the scenario takes (closer still,
        // A_box overflows, which the search backs off from).
        assert!(base.with_box_scale(max * (1.0 - 1e-3)).is_ok());
        assert!(base.with_box_scale(max).is_err());
        assert_eq!(largest_scale(&base, 1.5).0, 1.5);
    }

    #[test]
    fn a_spec_that_fails_at_every_scale_has_no_lower_bound() {
        let (lo, hi, _) = bracket(1e-9, 1e-3, 4.0, 0.01);
        assert_eq!(lo, None);
        assert_eq!(hi, Some(1e-3));
    }
}
