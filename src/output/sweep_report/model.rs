//! The data the report shows, computed once from a results file: per
//! design, its rows, its counts and its violations of Theorem 3.1; over
//! the sweep, the correlations, the worst arms and the design axes. The
//! text and the plots read this and nothing of the file.

use super::columns::{Column, MissingColumn, ReportColumns};
use super::statistics::{power_law_multi, quantiles, spearman};
use crate::control::theory::Theory;
use crate::montecarlo::dt_check::{StoredDtCheck, DT_CHECK_KEY};
use crate::montecarlo::results::columns as names;
use crate::montecarlo::results::{Incomplete, ResultsFile};
use crate::montecarlo::run_info::ArmRange;
use crate::montecarlo::run_info::RunScenario;
use crate::plant::chain::params::chain_columns;
use crate::plant::PARAM_NAMES;
use crate::scenario::DesignGrid;
use crate::sim::stats::Stats;

/// The slack of the theorem check (model.md §11).
pub(crate) const THEOREM_SLACK: f64 = crate::control::theory::THEOREM_SLACK;

/// At most this many sampled inputs' correlations are listed and drawn.
pub(crate) const SHOWN_CORRELATIONS: usize = 30;
/// An arm with at most this many parameters (the paper arm's 15) shows all
/// of them beside its worst arms; one with more, the
/// [`SHOWN_PARAMS_OF_MANY`] most correlated with the tail error.
const SHOWN_PARAMS: usize = 16;
const SHOWN_PARAMS_OF_MANY: usize = 8;

/// Which of the designer's bounds predicts a trade-off statistic.
#[derive(Clone, Copy)]
pub(crate) enum Prediction {
    /// n√A_box/α, for ‖e‖.
    E,
    /// √A_box, for ‖r‖.
    R,
    None,
}

impl Prediction {
    pub(crate) fn of(self, d: &DesignReport) -> f64 {
        match (self, d.box_theory) {
            (Prediction::E, Some(t)) => t.e_ult_pred,
            (Prediction::R, Some(t)) => t.r_ult_pred,
            _ => f64::NAN,
        }
    }
}

/// Counts of what happened on the arms of one design.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct Counts {
    pub(crate) arms: usize,
    pub(crate) diverged: usize,
    pub(crate) in_box: usize,
    /// (47) held at every step, t = 0 included.
    pub(crate) held_throughout: usize,
    /// (47) held from some t_hyp in (0, t_tail] to the end: the window
    /// covers the whole tail.
    pub(crate) held_from: usize,
    /// (47) held from some t_hyp > t_tail to the end: it failed now and then
    /// in steady state, and the window is the run's last stretch only.
    pub(crate) held_late: usize,
    /// (47) failed at the last step: no window, the theorem says nothing.
    pub(crate) never: usize,
}

impl Counts {
    /// The arms with a window, on which Theorem 3.1 is checked.
    pub(crate) fn checked(&self) -> usize {
        self.held_throughout + self.held_from + self.held_late
    }
}

/// An arm named in the report: its design, index and e_tail_max, and its
/// parameters by name.
pub(crate) type WorstArm = (usize, u64, f64, Vec<(String, f64)>);

/// What the report says about one design (the only one, in a plain sweep).
pub(crate) struct DesignReport {
    /// The design's values by parameter name (empty in a plain sweep).
    pub(crate) values: Vec<(String, f64)>,
    /// Its rows in the file.
    pub(crate) rows: Vec<usize>,
    pub(crate) counts: Counts,
    /// The designer's prediction from the box for this design.
    pub(crate) box_theory: Option<Theory>,
    /// Arms (by index) that violate Theorem 3.1 over their window.
    pub(crate) violations: Vec<u64>,
    /// Arms outside the design box, where the theorem does not apply.
    pub(crate) outside_box: usize,
}

/// Everything `rled report` says about a sweep.
pub struct SweepReport {
    pub(crate) scenario: String,
    pub(crate) controller: String,
    pub(crate) robust: bool,
    /// The precision the arms ran in: the theorem is checked in f64 only.
    pub(crate) precision: String,
    /// What the file is missing, if it is incomplete.
    pub(crate) incomplete: Option<Incomplete>,
    /// The sweep's step-size check (`rled.check_dt`), where it ran.
    pub(crate) dt_check: Option<StoredDtCheck>,
    /// The rows the file covers, and the rows of the whole sweep.
    pub(crate) arm_range: Option<ArmRange>,
    pub(crate) sweep_rows: u64,
    pub(crate) dt: f64,
    pub(crate) t_end: f64,
    pub(crate) t_tail: f64,
    pub(crate) designs: Vec<DesignReport>,
    /// The names of the varied design parameters (empty in a plain sweep).
    pub(crate) design_params: Vec<String>,
    /// (column, Spearman with e_tail_max, Spearman with uE_abs_max) over the first design.
    pub(crate) correlations: Vec<(String, Option<f64>, Option<f64>)>,
    /// The worst arms by e_tail_max, over every design.
    pub(crate) worst: Vec<WorstArm>,
    /// The results file as the user named it: the worst arms get the
    /// command that reruns them (`rled simulate --from FILE --arm I`).
    pub source: Option<String>,
    /// The columns of the file, row by row.
    pub(crate) columns: ReportColumns,
    /// The sampled inputs that vary (indices into `columns.inputs`).
    pub(crate) sampled: Vec<usize>,
    /// Per row: (47) held at the last step (t_hyp is finite).
    pub(crate) held_at_the_end: Vec<bool>,
    /// Each design's drive (`[drive]`, model.md §14), None for the ideal loop.
    pub(crate) drives: Vec<Option<crate::scenario::DriveSpec>>,
    /// The target the designs are held to (`rled report --target`).
    pub(crate) target: Option<Target>,
}

/// A per-arm target, `COLUMN<=V` or `COLUMN>=V` on a statistic.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Target {
    /// As the report writes it.
    pub(crate) text: String,
    /// Per row: whether the arm meets it (a diverged arm does not).
    pub(crate) within: Vec<bool>,
}

impl SweepReport {
    /// The report of a results file; an error names a column the file
    /// lacks that the report needs.
    pub fn from_results(f: &ResultsFile) -> Result<SweepReport, MissingColumn> {
        let robust = f.run.controller == "robust";
        let fields = f.schema.fields().iter().map(|field| field.name().as_str());
        let scenario = f.run.run_scenario().ok();
        let param_names: Vec<String> = match &scenario {
            Some(RunScenario::Chain(s)) => {
                chain_columns(s.joints()).iter().map(|c| c.strip_prefix(names::PARAM_PREFIX).unwrap_or(c).to_string()).collect()
            }
            _ => PARAM_NAMES.iter().map(|p| p.to_string()).collect(),
        };
        let columns = ReportColumns::read(fields, &f.batches, robust, f.run.design.is_some(), &param_names)?;
        let held_at_the_end: Vec<bool> = columns.stats.t_hyp.values.iter().map(|t| t.is_finite()).collect();
        // The grid that ran: the run record has it, --design overrides included.
        let grid = f.run.design.as_ref().and_then(|d| d.grid());
        let design_count = f.run.design.as_ref().map_or(1, |d| d.designs.len());
        let box_theory = |d: usize| match &scenario {
            Some(RunScenario::Paper(s)) => match &grid {
                Some(g) => s.with_design(g, d).box_theory(),
                None => s.box_theory(),
            },
            Some(RunScenario::Chain(s)) => s.box_theory(),
            None => None,
        };
        let designs = (0..design_count).map(|d| design_report(&columns, d, box_theory(d), grid.as_ref(), robust, f.run.t_tail)).collect();
        let mut report = SweepReport {
            scenario: f.run.scenario.clone(),
            controller: f.run.controller.clone(),
            robust,
            precision: f.run.precision.clone(),
            incomplete: f.incomplete().cloned(),
            dt_check: f.metadata.get(DT_CHECK_KEY).and_then(|t| StoredDtCheck::parse(t)).filter(|c| c.rows > 0),
            arm_range: f.run.arm_range,
            sweep_rows: f.run.rows().unwrap_or(columns.arm.len() as u64),
            dt: f.run.dt,
            t_end: f.run.t_end,
            t_tail: f.run.t_tail,
            designs,
            design_params: f.run.design.as_ref().map_or_else(Vec::new, |d| d.params.clone()),
            correlations: Vec::new(),
            worst: worst_arms(&columns),
            source: None,
            columns,
            sampled: Vec::new(),
            held_at_the_end,
            drives: (0..design_count)
                .map(|d| match &scenario {
                    Some(RunScenario::Paper(s)) => match &grid {
                        Some(g) => s.with_design(g, d).drive().cloned(),
                        None => s.drive().cloned(),
                    },
                    Some(RunScenario::Chain(s)) => s.drive().cloned(),
                    None => None,
                })
                .collect(),
            target: None,
        };
        report.correlate();
        Ok(report)
    }

    /// The sampled inputs that actually vary over the first design's rows
    /// (every design runs the same arms), and their rank correlations with
    /// the tail error and the peak voltage, strongest first.
    fn correlate(&mut self) {
        let first = &self.designs[0];
        let s = &self.columns.stats;
        let (e, u) = (self.of(first, &s.e_tail_max), self.of(first, &s.u_e_abs_max));
        for (k, input) in self.columns.inputs.iter().enumerate() {
            let v = self.of(first, input);
            if v.iter().any(|x| *x != v[0]) {
                self.correlations.push((input.name.clone(), spearman(&v, &e), spearman(&v, &u)));
                self.sampled.push(k);
            }
        }
        self.correlations.sort_by(|a, b| b.1.unwrap_or(0.0).abs().total_cmp(&a.1.unwrap_or(0.0).abs()));
    }

    /// The correlations shown, strongest first: all of them, or the
    /// [`SHOWN_CORRELATIONS`] strongest of an arm with many inputs.
    pub(crate) fn shown_correlations(&self) -> &[(String, Option<f64>, Option<f64>)] {
        &self.correlations[..self.correlations.len().min(SHOWN_CORRELATIONS)]
    }

    /// The |ρ| below which a Spearman correlation over the first design's
    /// arms is indistinguishable from none at the 95% level:
    /// 1.96/√(n − 1), from the variance 1/(n − 1) of ρ between independent
    /// samples and its large-sample normality.
    pub(crate) fn correlation_noise(&self) -> f64 {
        let n = self.designs[0].rows.len() as f64;
        if n > 1.0 {
            1.96 / (n - 1.0).sqrt()
        } else {
            f64::INFINITY
        }
    }

    /// The parameters the worst-arm table shows: all of them, or, for an
    /// arm with more than [`SHOWN_PARAMS`], those among the inputs most
    /// correlated with the tail error (indices into a worst arm's list).
    pub(crate) fn shown_params(&self) -> Vec<usize> {
        let Some((_, _, _, params)) = self.worst.first() else { return Vec::new() };
        if params.len() <= SHOWN_PARAMS {
            return (0..params.len()).collect();
        }
        let name = |c: &str| c.strip_prefix(names::PARAM_PREFIX).map(str::to_string);
        self.correlations
            .iter()
            .filter_map(|c| name(&c.0))
            .filter_map(|n| params.iter().position(|p| p.0 == n))
            .take(SHOWN_PARAMS_OF_MANY)
            .collect()
    }

    /// Whether the sweep's step-size check found rows beyond tolerance.
    pub(crate) fn unconverged(&self) -> bool {
        self.dt_check.as_ref().is_some_and(|c| !c.failing.is_empty())
    }

    /// Whether the file's arms can be held to Theorem 3.1: robust, and in
    /// f64. In f32, V and the steady-state ‖w_E‖/ρ_E are formed from the
    /// small error state, of which f32 keeps few digits, and rounding moves
    /// the window and its ratios by far more than [`THEOREM_SLACK`]
    /// (docs/validation.md).
    pub fn checks_the_theorem(&self) -> bool {
        self.robust && self.precision != "f32"
    }

    /// Arms that violate Theorem 3.1 (model.md §11), over every design; in
    /// f32 ([`SweepReport::checks_the_theorem`] false) arms whose window
    /// ratios exceed the slack, which are not a verdict.
    pub fn violations(&self) -> usize {
        self.designs.iter().map(|d| d.violations.len()).sum()
    }

    /// Sets the target of `text`, `COLUMN<=V` or `COLUMN>=V` on a
    /// statistic; an error says what is wrong with it.
    pub fn set_target(&mut self, text: &str) -> Result<(), String> {
        let t = text.trim();
        let (column, upper, limit) = match (t.split_once("<="), t.split_once(">=")) {
            (Some((c, v)), None) => (c.trim(), true, v.trim()),
            (None, Some((c, v))) => (c.trim(), false, v.trim()),
            _ => return Err(format!("--target {text:?}: expected COLUMN<=VALUE or COLUMN>=VALUE, e.g. 'e_tail_max<=2e-3'")),
        };
        let limit: f64 = limit
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| format!("--target {text:?}: {limit:?} is not a finite number"))?;
        let k = crate::sim::STATISTICS.iter().position(|s| s.column == column).ok_or_else(|| {
            let names: Vec<&str> = crate::sim::STATISTICS.iter().map(|s| s.column).collect();
            format!("--target {text:?}: {column:?} is not a statistic; one of {}", names.join(", "))
        })?;
        let values = &self.stats().as_refs()[k].values;
        let within = values.iter().map(|&v| if upper { v <= limit } else { v >= limit }).collect();
        self.target = Some(Target { text: format!("`{column} {} {}`", if upper { "≤" } else { "≥" }, limit), within });
        Ok(())
    }

    /// The statistics, row by row.
    pub(crate) fn stats(&self) -> &Stats<Column> {
        &self.columns.stats
    }

    /// A column's values on one design's rows.
    pub(crate) fn of(&self, d: &DesignReport, c: &Column) -> Vec<f64> {
        d.rows.iter().map(|&i| c.values[i]).collect()
    }

    /// The sampled inputs that vary.
    pub(crate) fn sampled(&self) -> impl Iterator<Item = &Column> {
        self.sampled.iter().map(|&k| &self.columns.inputs[k])
    }

    /// A quantile (by index into [`quantiles`]) of a column on each design's rows.
    pub(crate) fn per_design(&self, c: &Column, k: usize) -> Vec<f64> {
        self.designs.iter().map(|d| quantiles(&self.of(d, c)).map_or(f64::NAN, |q| q[k])).collect()
    }

    /// The regressors of the trade-off fits and plots: the varied design
    /// parameters, each with its value per design; a parameter that moves
    /// in proportion to an earlier one (a zip of scaled lists) joins it, and
    /// ε = ε_L + ε_E, which A is linear in, joins ε_L when ε_E moves with it.
    pub(crate) fn design_axes(&self) -> Vec<(String, Vec<f64>)> {
        let proportional = |a: &[f64], b: &[f64]| {
            let ratio = b[0] / a[0];
            a.iter().chain(b).all(|v| *v > 0.0) && a.iter().zip(b).all(|(x, y)| ((y / x) / ratio - 1.0).abs() < 1e-9)
        };
        let mut axes: Vec<(String, Vec<f64>)> = Vec::new();
        let mut names: Vec<Vec<String>> = Vec::new();
        let mut add = |name: String, xs: Vec<f64>| {
            if xs.iter().all(|x| *x == xs[0]) {
                return;
            }
            match axes.iter().position(|(_, a)| proportional(a, &xs)) {
                Some(k) => names[k].push(name),
                None => {
                    axes.push((name.clone(), xs));
                    names.push(vec![name]);
                }
            }
        };
        for (k, name) in self.design_params.iter().enumerate() {
            add(name.clone(), self.designs.iter().map(|d| d.values[k].1).collect());
        }
        if self.design_params.iter().any(|p| p.starts_with("eps")) {
            add("ε = ε_L + ε_E".to_string(), self.designs.iter().map(|d| self.eps_of(d)).collect());
        }
        // ε alone (not proportional to any parameter) is a sum, not a regressor of its own.
        let keep: Vec<bool> = names.iter().map(|n| n[0] != "ε = ε_L + ε_E").collect();
        axes.into_iter()
            .zip(names)
            .zip(keep)
            .filter(|(_, k)| *k)
            .map(|(((_, xs), n), _)| {
                (if n.len() > 1 { format!("{} (with {} in proportion)", n[0], n[1..].join(", ")) } else { n[0].clone() }, xs)
            })
            .collect()
    }

    /// ε of a design: ε_L + ε_E, from the scenario's and the design's values.
    fn eps_of(&self, d: &DesignReport) -> f64 {
        // V_ult_pred = ε/λ and λ are both columns: ε is their product.
        let v = self.of(d, &self.columns.theory.v_ult_pred);
        let l = self.of(d, &self.columns.theory.lambda);
        v.iter().zip(&l).find(|(a, b)| a.is_finite() && b.is_finite()).map_or(f64::NAN, |(a, b)| a * b)
    }

    /// The statistics the trade-off fits and plots follow: (the column, a
    /// label for the quantile, its index, the theory's prediction of it if any).
    pub(crate) fn tradeoff_statistics(&self) -> [(&Column, &'static str, usize, Prediction); 5] {
        let s = self.stats();
        [
            (&s.e_tail_max, "worst", 4, Prediction::E),
            (&s.e_tail_max, "p99", 3, Prediction::E),
            (&s.r_tail_max, "worst", 4, Prediction::R),
            (&s.u_e_abs_max, "worst", 4, Prediction::None),
            (&s.i_abs_max, "worst", 4, Prediction::None),
        ]
    }

    /// The fitted exponents of a design sweep: (axis, `column quantile`,
    /// the measured exponent with its confidence half-width, the theory's).
    #[allow(clippy::type_complexity)]
    pub(crate) fn exponents(&self) -> Vec<(String, String, (f64, Option<f64>), Option<f64>)> {
        let axes = self.design_axes();
        let xs: Vec<Vec<f64>> = axes.iter().map(|a| a.1.clone()).collect();
        let mut out = Vec::new();
        for (column, quantile, idx, prediction) in self.tradeoff_statistics() {
            let ys = self.per_design(column, idx);
            let pred: Vec<f64> = self.designs.iter().map(|d| prediction.of(d)).collect();
            let (Some(measured), theory) = (power_law_multi(&xs, &ys), power_law_multi(&xs, &pred)) else { continue };
            for (k, (name, _)) in axes.iter().enumerate() {
                out.push((name.clone(), format!("{} {quantile}", column.name), measured[k], theory.as_ref().map(|t| t[k].0)));
            }
        }
        out.sort_by_key(|(name, ..)| axes.iter().position(|a| &a.0 == name));
        out
    }
}

/// Design `d` of the file: its rows, counts and violations.
fn design_report(
    c: &ReportColumns,
    d: usize,
    box_theory: Option<Theory>,
    grid: Option<&DesignGrid>,
    robust: bool,
    t_tail: f64,
) -> DesignReport {
    let rows: Vec<usize> = (0..c.arm.len()).filter(|&i| c.design[i] as usize == d).collect();
    let (t_hyp, lyap, env_hyp) = (&c.stats.t_hyp.values, &c.stats.lyap_ratio_max.values, &c.stats.envelope_hyp_ratio_max.values);
    let mut counts = Counts { arms: rows.len(), ..Default::default() };
    let mut violations = Vec::new();
    let mut outside_box = 0;
    for &i in &rows {
        if c.status[i] == "diverged" {
            counts.diverged += 1;
            continue;
        }
        let inside = c.in_box[i] == Some(true);
        counts.in_box += inside as usize;
        if !robust {
            continue;
        }
        if c.bounding_held[i] == Some(true) {
            counts.held_throughout += 1;
        } else if t_hyp[i] > t_tail {
            counts.held_late += 1;
        } else if t_hyp[i].is_finite() {
            counts.held_from += 1;
        } else {
            counts.never += 1;
        }
        let exceeded = |v: f64| v > 1.0 + THEOREM_SLACK;
        if t_hyp[i].is_finite() && (exceeded(lyap[i]) || exceeded(env_hyp[i])) {
            if inside {
                violations.push(c.arm[i]);
            } else {
                outside_box += 1;
            }
        }
    }
    let values = grid.map_or_else(Vec::new, |g| g.params.iter().zip(&g.designs[d]).map(|(p, v)| (p.name().to_string(), *v)).collect());
    DesignReport { values, rows, counts, box_theory, violations, outside_box }
}

/// The five worst arms by e_tail_max, over every design.
fn worst_arms(c: &ReportColumns) -> Vec<WorstArm> {
    let e_tail = &c.stats.e_tail_max.values;
    let mut order: Vec<usize> = (0..e_tail.len()).filter(|&i| e_tail[i].is_finite()).collect();
    order.sort_by(|&a, &b| e_tail[b].total_cmp(&e_tail[a]));
    let param = |p: &Column| p.name.strip_prefix(names::PARAM_PREFIX).unwrap_or(&p.name).to_string();
    order
        .iter()
        .take(5)
        .map(|&i| (c.design[i] as usize, c.arm[i], e_tail[i], c.params.iter().map(|p| (param(p), p.values[i])).collect()))
        .collect()
}
