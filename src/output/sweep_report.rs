//! `rled report`: what a sweep's results say about Theorem 3.1, in words
//! that follow from the numbers, with plots. For a design sweep, the same
//! per design, and the trade-offs between the designs.

use super::plot::{render, render_categories, Mark, Panel, PlotError, Series, PALETTE};
use crate::control::theory::Theory;
use crate::montecarlo::results::{Incomplete, ResultsFile};
use crate::montecarlo::run_info::ArmRange;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The slack of the theorem check (model.md §11): rounding and the
/// converged RK4 error, relative to the bound.
pub const THEOREM_SLACK: f64 = 1e-6;

/// min, p50, p90, p99, max of the finite values (None if there are none).
pub fn quantiles(values: &[f64]) -> Option<[f64; 5]> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    // Nearest-rank quantile.
    let q = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    Some([v[0], q(0.5), q(0.9), q(0.99), v[v.len() - 1]])
}

/// Ranks 1..n with ties given their average rank.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0;
        for k in i..=j {
            r[idx[k]] = avg;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation over the rows where both are finite; None
/// when fewer than 3 such rows or either side is constant.
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    let (a, b): (Vec<f64>, Vec<f64>) = x.iter().zip(y).filter(|(p, q)| p.is_finite() && q.is_finite()).map(|(p, q)| (*p, *q)).unzip();
    if a.len() < 3 {
        return None;
    }
    let (ra, rb) = (ranks(&a), ranks(&b));
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let cov: f64 = ra.iter().zip(&rb).map(|(p, q)| (p - ma) * (q - mb)).sum();
    let va: f64 = ra.iter().map(|p| (p - ma).powi(2)).sum();
    let vb: f64 = rb.iter().map(|q| (q - mb).powi(2)).sum();
    (va > 0.0 && vb > 0.0).then(|| cov / (va * vb).sqrt())
}

/// The p quantile (p > ½) of Student's t with `dof` degrees of freedom:
/// exact for 1 and 2, else the Cornish–Fisher expansion about the normal
/// quantile (within 4e-3 at dof 3 and 1e-3 from dof 5 at p = 0.975).
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    if dof == 1.0 {
        return (std::f64::consts::PI * (p - 0.5)).tan();
    }
    if dof == 2.0 {
        return (2.0 * p - 1.0) / (2.0 * p * (1.0 - p)).sqrt();
    }
    // The normal quantile by Acklam's rational approximation.
    let z = {
        let (a, b, c, d) = (
            [-3.969683028665376e1, 2.209460984245205e2, -2.759285104469687e2, 1.38357751867269e2, -3.066479806614716e1, 2.506628277459239],
            [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1],
            [-7.784894002430293e-3, -3.223964580411365e-1, -2.400758277161838, -2.549732539343734, 4.374664141464968, 2.938163982698783],
            [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416],
        );
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        if p > 0.97575 {
            -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
        } else {
            let q = p - 0.5;
            let r = q * q;
            (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
                / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
        }
    };
    // Cornish–Fisher expansion of t in terms of z.
    let (z2, n) = (z * z, dof);
    let g1 = (z2 + 1.0) * z / 4.0;
    let g2 = ((5.0 * z2 + 16.0) * z2 + 3.0) * z / 96.0;
    let g3 = (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) * z / 384.0;
    let g4 = ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) * z / 92160.0;
    z + g1 / n + g2 / (n * n) + g3 / (n * n * n) + g4 / (n * n * n * n)
}

/// A least-squares power law y ∝ x^p fitted in log-log: the exponent and its
/// 95% confidence half-width (Student's t, n − 2 degrees of freedom; None
/// with fewer than three points).
pub fn power_law(x: &[f64], y: &[f64]) -> Option<(f64, Option<f64>)> {
    power_law_multi(&[x.to_vec()], y).map(|fit| fit[0])
}

/// A least-squares power law y ∝ x₁^p₁ ⋯ x_k^p_k, fitted as a linear model
/// of ln y in the ln x_j: each exponent with its 95% confidence half-width
/// (Student's t with n − k − 1 degrees of freedom, from the residual
/// variance and (XᵀX)⁻¹; None when n = k + 1). Points where y or an x is
/// not positive are left out; None when the rest cannot determine the
/// exponents (too few points, or regressors that move together).
pub fn power_law_multi(xs: &[Vec<f64>], y: &[f64]) -> Option<Vec<(f64, Option<f64>)>> {
    use nalgebra::{DMatrix, DVector};
    let k = xs.len();
    let rows: Vec<usize> = (0..y.len()).filter(|&i| y[i] > 0.0 && xs.iter().all(|x| x.get(i).is_some_and(|v| *v > 0.0))).collect();
    let n = rows.len();
    if k == 0 || n < k + 1 {
        return None;
    }
    // Centred columns: the intercept drops out, and XᵀX is better conditioned.
    let mean = |f: &dyn Fn(usize) -> f64| rows.iter().map(|&i| f(i)).sum::<f64>() / n as f64;
    let x_means: Vec<f64> = xs.iter().map(|x| mean(&|i| x[i].ln())).collect();
    let y_mean = mean(&|i| y[i].ln());
    let design = DMatrix::from_fn(n, k, |r, j| xs[j][rows[r]].ln() - x_means[j]);
    let target = DVector::from_fn(n, |r, _| y[rows[r]].ln() - y_mean);
    let gram = design.transpose() * &design;
    // Regressors that move together leave XᵀX singular: no fit, not a wild one.
    let scale = gram.diagonal().max();
    let inverse = gram.clone().try_inverse().filter(|_| gram.determinant().abs() > 1e-12 * scale.powi(k as i32))?;
    let slopes = &inverse * design.transpose() * &target;
    let dof = n - k - 1;
    let ci = |j: usize| {
        (dof > 0).then(|| {
            let residual = (&target - &design * &slopes).norm_squared();
            student_t_quantile(0.975, dof as f64) * (residual / dof as f64 * inverse[(j, j)]).sqrt()
        })
    };
    Some((0..k).map(|j| (slopes[j], ci(j))).collect())
}

/// Which of the designer's bounds predicts a trade-off statistic.
#[derive(Clone, Copy)]
enum Prediction {
    /// n√A_box/α, for ‖e‖.
    E,
    /// √A_box, for ‖r‖.
    R,
    None,
}

impl Prediction {
    fn of(self, d: &DesignReport) -> f64 {
        match (self, d.box_theory) {
            (Prediction::E, Some(t)) => t.e_ult_pred,
            (Prediction::R, Some(t)) => t.r_ult_pred,
            _ => f64::NAN,
        }
    }
}

/// Counts of what happened on the arms of one design.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Counts {
    pub arms: usize,
    pub diverged: usize,
    pub in_box: usize,
    /// (47) held at every step, t = 0 included.
    pub held_throughout: usize,
    /// (47) held from some t_hyp in (0, t_tail] to the end: the window
    /// covers the whole tail.
    pub held_from: usize,
    /// (47) held from some t_hyp > t_tail to the end: it failed now and then
    /// in steady state, and the window is the run's last stretch only.
    pub held_late: usize,
    /// (47) failed at the last step: no window, the theorem says nothing.
    pub never: usize,
}

impl Counts {
    /// The arms with a window, on which Theorem 3.1 is checked.
    pub fn checked(&self) -> usize {
        self.held_throughout + self.held_from + self.held_late
    }
}

/// An arm named in the report: its design, index and e_tail_max, and its
/// parameters by name.
pub type WorstArm = (usize, u64, f64, Vec<(String, f64)>);

/// What the report says about one design (the only one, in a plain sweep).
pub struct DesignReport {
    /// The design's values by parameter name (empty in a plain sweep).
    pub values: Vec<(String, f64)>,
    /// Its rows in the file.
    rows: Vec<usize>,
    pub counts: Counts,
    /// The designer's prediction from the box for this design.
    pub box_theory: Option<Theory>,
    pub alpha: f64,
    /// Arms (by index) that violate Theorem 3.1 over their window.
    pub violations: Vec<u64>,
    /// Arms outside the design box, where the theorem does not apply.
    pub outside_box: usize,
}

/// Everything `rled report` says about a sweep.
pub struct SweepReport {
    pub scenario: String,
    pub controller: String,
    pub robust: bool,
    /// The precision the arms ran in: the theorem is checked in f64 only.
    pub precision: String,
    /// What the file is missing, if it is incomplete.
    pub incomplete: Option<Incomplete>,
    /// The rows the file covers, and the rows of the whole sweep.
    pub arm_range: Option<ArmRange>,
    pub sweep_rows: u64,
    pub dt: f64,
    pub t_end: f64,
    pub t_tail: f64,
    pub designs: Vec<DesignReport>,
    /// The names of the varied design parameters (empty in a plain sweep).
    pub design_params: Vec<String>,
    /// (column, Spearman with e_tail_max, Spearman with uE_abs_max) over the first design.
    pub correlations: Vec<(String, Option<f64>, Option<f64>)>,
    /// The worst arms by e_tail_max, over every design.
    pub worst: Vec<WorstArm>,
    /// The results file as the user named it: the worst arms get the
    /// command that reruns them (`rled simulate --from FILE --arm I`).
    pub source: Option<String>,
    /// The sampled inputs that vary, by column name.
    sampled: Vec<String>,
    columns: HashMap<String, Vec<f64>>,
    held_at_the_end: Vec<bool>,
}

const DISTRIBUTION_COLUMNS: [&str; 9] =
    ["r_tail_max", "e_tail_max", "r_ratio", "e_ratio", "V_ratio", "lyap_ratio_max", "envelope_hyp_ratio_max", "uE_abs_max", "I_abs_max"];

fn fmt_q(q: Option<[f64; 5]>, pick: &[usize]) -> String {
    match q {
        Some(q) => pick.iter().map(|&i| format!("{:.3e}", q[i])).collect::<Vec<_>>().join(" | "),
        None => vec!["–"; pick.len()].join(" | "),
    }
}

impl SweepReport {
    pub fn from_results(f: &ResultsFile) -> SweepReport {
        let mut columns = HashMap::new();
        for field in f.schema.fields() {
            if field.data_type() == &arrow_schema::DataType::Float64 {
                if let Some(c) = f.f64_column(field.name()) {
                    columns.insert(field.name().clone(), c);
                }
            }
        }
        let arm = f.u64_column("arm").unwrap_or_default();
        let n = arm.len();
        let design_of = f.u64_column("design").unwrap_or_else(|| vec![0; n]);
        let status = f.str_column("status").unwrap_or_default();
        let in_box = f.bool_column("in_box").unwrap_or_default();
        let bounding = f.bool_column("bounding_held").unwrap_or_default();
        let col = |name: &str| columns.get(name).cloned().unwrap_or_else(|| vec![f64::NAN; n]);
        let (t_hyp, lyap, env_hyp, e_tail) = (col("t_hyp"), col("lyap_ratio_max"), col("envelope_hyp_ratio_max"), col("e_tail_max"));
        let scenario = f.run.scenario().ok();
        let robust = f.run.controller == "robust";
        let design_params: Vec<String> = f.run.design.as_ref().map_or_else(Vec::new, |d| d.params.clone());
        let design_count = f.run.design.as_ref().map_or(1, |d| d.designs.len());
        // The grid that ran: the run record has it, --design overrides included.
        let grid = f.run.design.as_ref().and_then(|d| d.grid());
        let held_at_the_end: Vec<bool> = t_hyp.iter().map(|t| t.is_finite()).collect();
        let designs = (0..design_count)
            .map(|d| {
                let rows: Vec<usize> = (0..n).filter(|&i| design_of[i] as usize == d).collect();
                let scenario_d = scenario.as_ref().map(|s| match &grid {
                    Some(g) => s.with_design(g, d),
                    None => s.clone(),
                });
                let mut c = Counts { arms: rows.len(), ..Default::default() };
                let mut violations = Vec::new();
                let mut outside_box = 0;
                for &i in &rows {
                    if status.get(i).is_some_and(|s| s == "diverged") {
                        c.diverged += 1;
                        continue;
                    }
                    let inside = in_box.get(i).copied().flatten() == Some(true);
                    c.in_box += inside as usize;
                    if !robust {
                        continue;
                    }
                    if bounding.get(i).copied().flatten() == Some(true) {
                        c.held_throughout += 1;
                    } else if t_hyp[i] > f.run.t_tail {
                        c.held_late += 1;
                    } else if t_hyp[i].is_finite() {
                        c.held_from += 1;
                    } else {
                        c.never += 1;
                    }
                    let exceeded = |v: f64| v > 1.0 + THEOREM_SLACK;
                    if t_hyp[i].is_finite() && (exceeded(lyap[i]) || exceeded(env_hyp[i])) {
                        if inside {
                            violations.push(arm[i]);
                        } else {
                            outside_box += 1;
                        }
                    }
                }
                let values = grid
                    .as_ref()
                    .map_or_else(Vec::new, |g| g.params.iter().zip(&g.designs[d]).map(|(p, v)| (p.name().to_string(), *v)).collect());
                DesignReport {
                    values,
                    rows,
                    counts: c,
                    box_theory: scenario_d.as_ref().and_then(|s| s.box_theory()),
                    alpha: scenario_d.as_ref().map_or(f64::NAN, |s| s.alpha()),
                    violations,
                    outside_box,
                }
            })
            .collect::<Vec<_>>();
        // Sampled inputs that actually vary, over the first design's rows
        // (every design runs the same arms).
        let first: &[usize] = designs.first().map_or(&[], |d| &d.rows);
        let pick = |v: &[f64]| first.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        let (e_first, u_first) = (pick(&e_tail), pick(&col("uE_abs_max")));
        let mut correlations = Vec::new();
        let mut sampled_inputs = Vec::new();
        for field in f.schema.fields() {
            let name = field.name();
            let sampled = name.starts_with("p_")
                || name.starts_with("tl")
                || name.starts_with("te")
                || name.starts_with("e0_")
                || name.starts_with("ed0_");
            if let (true, Some(v)) = (sampled, columns.get(name)) {
                let v = pick(v);
                if v.iter().any(|x| *x != v[0]) {
                    correlations.push((name.clone(), spearman(&v, &e_first), spearman(&v, &u_first)));
                    sampled_inputs.push(name.clone());
                }
            }
        }
        correlations.sort_by(|a, b| b.1.unwrap_or(0.0).abs().total_cmp(&a.1.unwrap_or(0.0).abs()));
        let mut order: Vec<usize> = (0..n).filter(|&i| e_tail[i].is_finite()).collect();
        order.sort_by(|&a, &b| e_tail[b].total_cmp(&e_tail[a]));
        let param_cols: Vec<String> = f.schema.fields().iter().map(|f| f.name().clone()).filter(|n| n.starts_with("p_")).collect();
        let worst = order
            .iter()
            .take(5)
            .map(|&i| {
                let params = param_cols.iter().map(|p| (p.trim_start_matches("p_").to_string(), columns[p][i])).collect();
                (design_of[i] as usize, arm[i], e_tail[i], params)
            })
            .collect();
        SweepReport {
            scenario: f.run.scenario.clone(),
            controller: f.run.controller.clone(),
            robust,
            precision: f.run.precision.clone(),
            incomplete: f.incomplete().cloned(),
            arm_range: f.run.arm_range,
            sweep_rows: f.run.rows().unwrap_or(n as u64),
            dt: f.run.dt,
            t_end: f.run.t_end,
            t_tail: f.run.t_tail,
            designs,
            design_params,
            correlations,
            worst,
            source: None,
            sampled: sampled_inputs,
            columns,
            held_at_the_end,
        }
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

    fn column(&self, name: &str) -> &[f64] {
        self.columns.get(name).map_or(&[], |v| v.as_slice())
    }

    /// A column's values on one design's rows (NaN where the file has no
    /// such column: it was written before the column existed).
    fn of(&self, d: &DesignReport, name: &str) -> Vec<f64> {
        let c = self.column(name);
        d.rows.iter().map(|&i| c.get(i).copied().unwrap_or(f64::NAN)).collect()
    }

    fn label(&self, d: &DesignReport) -> String {
        d.values.iter().map(|(n, v)| format!("{n} = {}", short(*v))).collect::<Vec<_>>().join(", ")
    }

    /// The report as Markdown (also what is printed).
    pub fn markdown(&self, images: &[PathBuf]) -> String {
        let mut o = String::new();
        let w = &mut o;
        let _ = writeln!(w, "# Sweep report: {} ({} controller)\n", self.scenario, self.controller);
        if let Some(inc) = &self.incomplete {
            let ranges: Vec<String> = inc.missing.iter().take(6).map(|r| format!("{}..{}", r.first, r.end)).collect();
            let more = if inc.missing.len() > 6 { format!(" and {} more ranges", inc.missing.len() - 6) } else { String::new() };
            let covered = self.arm_range.map_or(String::new(), |r| format!(" of the {r} it covers"));
            let _ = writeln!(
                w,
                "> **INCOMPLETE RESULTS**: {} arms{covered} are missing (arms {}{more}): {}. Every number below is over the arms present only.\n",
                inc.count(),
                ranges.join(", "),
                inc.reason,
            );
        }
        if let Some(r) = self.arm_range {
            if r.first != 0 || r.end != self.sweep_rows {
                let _ =
                    writeln!(w, "> This file holds part of a sweep: rows {r} of 0..{}. `rled merge` joins the parts.\n", self.sweep_rows);
            }
        }
        let total: usize = self.designs.iter().map(|d| d.counts.arms).sum();
        let _ = writeln!(
            w,
            "{total} arms{}, dt = {} s, T = {} s, tail window t ≥ {} s.\n",
            if self.designs.len() > 1 {
                format!(" ({} designs of {} arms each)", self.designs.len(), self.designs[0].counts.arms)
            } else {
                String::new()
            },
            self.dt,
            self.t_end,
            self.t_tail
        );
        if self.robust {
            self.verdict(w);
        }
        self.counts(w);
        if self.robust {
            self.failing_at_the_end(w);
            self.window_section(w);
            self.theorem_section(w);
            self.prediction_section(w);
        } else {
            let _ =
                writeln!(w, "The corrective controller has no bounding functions and no Theorem 3.1: there is no prediction to check.\n");
        }
        if self.designs.len() > 1 {
            self.tradeoffs(w);
        }
        self.distributions(w);
        self.worst_arms(w);
        self.correlations_section(w);
        if !images.is_empty() {
            let _ = writeln!(w, "## Plots\n");
            for p in images {
                let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                let _ = writeln!(w, "![{name}]({name})");
            }
        }
        o
    }

    /// The answer first: on how many arms the theorem could be checked, and
    /// whether it held.
    fn verdict(&self, w: &mut String) {
        let checked: usize = self.designs.iter().map(|d| d.counts.checked()).sum();
        let late: usize = self.designs.iter().map(|d| d.counts.held_late).sum();
        let finished: usize = self.designs.iter().map(|d| d.counts.arms - d.counts.diverged).sum();
        let violations = self.violations();
        if !self.checks_the_theorem() {
            let _ = writeln!(
                w,
                "**These arms ran in {}: Theorem 3.1 is not checked.** V and the steady-state ratio ‖w_E‖/ρ_E are formed from the small error state η, of which {} keeps few digits, so rounding moves t_hyp and the window's ratios by far more than the slack of {THEOREM_SLACK:e} (docs/validation.md measures by how much). Rerun with `--precision f64` for the verdict. The window figures below are {}'s, indicative only: (47) held from some t_hyp to the end on {checked} of {finished} arms, and {violations} of them exceed a window bound by more than the slack, which is not counted as a violation.\n",
                self.precision, self.precision, self.precision
            );
            return;
        }
        let _ = write!(w, "**Theorem 3.1 was checked on {checked} of {finished} arms** that finished: those on which the bounding condition (47) held from some time t_hyp to the end of the run. ");
        if violations == 0 {
            let _ = writeln!(
                w,
                "On every one of them V stayed below its comparison bound and ‖r‖ inside the envelope restarted at t_hyp: no violation.\n"
            );
        } else {
            let _ = writeln!(
                w,
                "**{violations} ARMS VIOLATE THEOREM 3.1**: (47) held from t_hyp on, yet V or ‖r‖ left its bound by more than the slack of {THEOREM_SLACK:e}. That is a defect of the implementation or an integration error, never a result.\n"
            );
        }
        let never: usize = self.designs.iter().map(|d| d.counts.never).sum();
        if late > 0 {
            let _ = writeln!(
                w,
                "On {} of them the window covers the whole tail window t ≥ {} s; on the other {late}, (47) failed now and then in steady state, so their window is only the last stretch of the run, after the last failure (why: below).\n",
                checked - late,
                self.t_tail
            );
        }
        if never > 0 {
            let _ = writeln!(
                w,
                "On {never} arms (47) was failing at the end of the run: the theorem's hypothesis does not hold there, and nothing is checked on them (why: below).\n"
            );
        }
    }

    /// Why (47) fails at the end where it does: which bounding function
    /// fails to bound in the tail window, by how much, and on which arms.
    fn failing_at_the_end(&self, w: &mut String) {
        let failing_in_tail: usize = self.designs.iter().map(|d| d.counts.never + d.counts.held_late).sum();
        if failing_in_tail == 0 {
            return;
        }
        let _ = writeln!(w, "## Where (47) fails in steady state\n");
        let _ = writeln!(
            w,
            "(47) asks ‖w_L‖ ≤ ρ_L and ‖w_E‖ ≤ ρ_E at every step. Where it fails at the last step, or where the window starts only inside the tail window t ≥ {} s, at least one of them fails in that tail window, and `ratio_L_tail_max`, `ratio_E_tail_max` say which and by how much. Scaling every coefficient of a bounding function by its largest tail ratio would make it bound in the tail of every arm here (to first order: the loop itself changes with ρ_E).\n",
            self.t_tail
        );
        let multi = self.designs.len() > 1;
        let _ = writeln!(
            w,
            "{}| failing in the tail | of them at the end | ρ_E fails there on | its tail ratio, median | max | ρ_L fails there on | its tail ratio, max |",
            if multi { "| design " } else { "" }
        );
        let _ = writeln!(w, "{}|---|---|---|---|---|---|---|", if multi { "|---" } else { "" });
        let mut drivers_of = None;
        for (i, d) in self.designs.iter().enumerate() {
            let (l_tail, e_tail) = (self.of(d, "ratio_L_tail_max"), self.of(d, "ratio_E_tail_max"));
            let failing: Vec<usize> = (0..d.rows.len()).filter(|&k| l_tail[k] > 1.0 || e_tail[k] > 1.0).collect();
            let at_the_end = failing.iter().filter(|&&k| !self.held_at_the_end[d.rows[k]]).count();
            let on = |v: &[f64]| failing.iter().map(|&k| v[k]).collect::<Vec<f64>>();
            let over = |v: &[f64]| on(v).iter().filter(|r| **r > 1.0).count();
            let (n_l, n_e) = (over(&l_tail), over(&e_tail));
            let (lq, eq) = (quantiles(&on(&l_tail)), quantiles(&on(&e_tail)));
            let f = |q: Option<[f64; 5]>, k: usize| q.map_or("–".to_string(), |q| format!("{:.3}", q[k]));
            let lead = if multi { format!("| {i} ") } else { String::new() };
            let _ = writeln!(w, "{lead}| {} | {at_the_end} | {n_e} | {} | {} | {n_l} | {} |", failing.len(), f(eq, 1), f(eq, 4), f(lq, 4));
            if drivers_of.is_none() && (n_e > 0 || n_l > 0) {
                drivers_of = Some((i, if n_e >= n_l { ("ρ_E", e_tail) } else { ("ρ_L", l_tail) }));
            }
        }
        let _ = writeln!(w);
        // What drives it: rank correlations over every arm of the design.
        if let Some((i, (name, tail))) = drivers_of {
            let d = &self.designs[i];
            let mut drivers: Vec<(String, f64)> =
                self.sampled.iter().filter_map(|c| spearman(&self.of(d, c), &tail).map(|rho| (c.clone(), rho))).collect();
            drivers.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
            let top: Vec<String> = drivers.iter().take(3).map(|(c, rho)| format!("`{c}` ({rho:+.2})")).collect();
            if !top.is_empty() {
                let _ = writeln!(
                    w,
                    "The {name} tail ratio ranks most strongly with {} (Spearman over the arms{}).{}\n",
                    top.join(", "),
                    if multi { format!(" of design {i}") } else { String::new() },
                    if name == "ρ_E" {
                        " A design sweep over `zeta_e0` shows what a larger ρ_E costs in voltage and in step size (the boundary layer's gain grows as ρ_E²/ε_E)."
                    } else {
                        ""
                    }
                );
            }
        }
    }

    fn counts(&self, w: &mut String) {
        let _ = writeln!(w, "## Counts\n");
        let multi = self.designs.len() > 1;
        let head = if multi { "| design | " } else { "| " };
        let _ = writeln!(
            w,
            "{head}arms | diverged | inside the box | (47) at every step | (47) from t_hyp ≤ {} s on | (47) from t_hyp in the tail on | (47) failing at the end |",
            self.t_tail
        );
        let _ = writeln!(w, "{}|---|---|---|---|---|---|---|", if multi { "|---" } else { "" });
        for (i, d) in self.designs.iter().enumerate() {
            let c = &d.counts;
            let lead = if multi { format!("| {i}: {} | ", self.label(d)) } else { "| ".into() };
            if self.robust {
                let _ = writeln!(
                    w,
                    "{lead}{} | {} | {} | {} | {} | {} | {} |",
                    c.arms, c.diverged, c.in_box, c.held_throughout, c.held_from, c.held_late, c.never
                );
            } else {
                let _ = writeln!(w, "{lead}{} | {} | {} | – | – | – | – |", c.arms, c.diverged, c.in_box);
            }
        }
        let _ = writeln!(w);
    }

    fn window_section(&self, w: &mut String) {
        let _ = writeln!(w, "## The hypothesis window\n");
        let _ = writeln!(
            w,
            "The proof of Theorem 3.1 needs (47) only from some time on. Per arm, t_hyp is the start of the last stretch in which (47) held at every step to the end of the run; the theorem is checked from there (model.md §11).\n"
        );
        let multi = self.designs.len() > 1;
        let _ = writeln!(
            w,
            "{}| t_hyp median [s] | t_hyp p99 [s] | t_hyp max [s] | steps with (47), min | median |",
            if multi { "| design " } else { "" }
        );
        let _ = writeln!(w, "{}|---|---|---|---|---|", if multi { "|---" } else { "" });
        for (i, d) in self.designs.iter().enumerate() {
            let t = quantiles(&self.of(d, "t_hyp"));
            let f = quantiles(&self.of(d, "hyp_fraction"));
            let lead = if multi { format!("| {i} ") } else { String::new() };
            let frac = f.map_or("– | –".to_string(), |q| format!("{:.2}% | {:.2}%", 100.0 * q[0], 100.0 * q[1]));
            let _ = writeln!(w, "{lead}| {} | {frac} |", fmt_q(t, &[1, 3, 4]));
        }
        let _ = writeln!(w);
    }

    fn theorem_section(&self, w: &mut String) {
        let checked = self.checks_the_theorem();
        let _ = writeln!(w, "## Theorem 3.1, {} over the window\n", if checked { "checked" } else { "not checked" });
        if !checked {
            let _ = writeln!(
                w,
                "In {} these ratios carry rounding far above the slack: they are shown, not judged (see the top).\n",
                self.precision
            );
        }
        let _ = writeln!(
            w,
            "From t_hyp on, V = ½ rᵀM r + ½ ηᵀL η must stay below V(t_hyp) e^(−λτ) + (ε/λ)(1 − e^(−λτ)), and ‖r‖ below the envelope (48) restarted at t_hyp (τ = t − t_hyp). An arm violates the theorem when either ratio exceeds 1 + {THEOREM_SLACK:e}: the slack covers rounding and the error of the converged RK4 steps.\n"
        );
        let multi = self.designs.len() > 1;
        let _ = writeln!(
            w,
            "{}| max V/V_bound, p50 | p99 | max | max ‖r‖/envelope, p50 | p99 | max | {} |",
            if multi { "| design " } else { "" },
            if checked { "violations".to_string() } else { format!("above 1 + slack ({}: not a verdict)", self.precision) }
        );
        let _ = writeln!(w, "{}|---|---|---|---|---|---|---|", if multi { "|---" } else { "" });
        for (i, d) in self.designs.iter().enumerate() {
            let lead = if multi { format!("| {i} ") } else { String::new() };
            let _ = writeln!(
                w,
                "{lead}| {} | {} | {} |",
                fmt_q(quantiles(&self.of(d, "lyap_ratio_max")), &[1, 3, 4]),
                fmt_q(quantiles(&self.of(d, "envelope_hyp_ratio_max")), &[1, 3, 4]),
                d.violations.len()
            );
        }
        let _ = writeln!(w);
        for (i, d) in self.designs.iter().enumerate() {
            if !d.violations.is_empty() && checked {
                let shown = &d.violations[..d.violations.len().min(50)];
                let _ = writeln!(w, "- design {i}: **violating arms** {shown:?}");
            }
            if d.outside_box > 0 {
                let _ = writeln!(
                    w,
                    "- design {i}: {} arms outside the design box exceed a bound; the theorem does not cover them",
                    d.outside_box
                );
            }
        }
        let _ = writeln!(
            w,
            "\nHow much of the Lyapunov budget the arms with a window use: `V_ratio`, the tail's max V over the ultimate level ε/λ the comparison bound decays to.\n"
        );
        let _ = writeln!(w, "{}| V_ratio p50 | p99 | max |", if multi { "| design " } else { "" });
        let _ = writeln!(w, "{}|---|---|---|", if multi { "|---" } else { "" });
        for (i, d) in self.designs.iter().enumerate() {
            let ratio = self.of(d, "V_ratio");
            let v: Vec<f64> = d.rows.iter().zip(ratio).filter(|(&r, _)| self.held_at_the_end[r]).map(|(_, v)| v).collect();
            let lead = if multi { format!("| {i} ") } else { String::new() };
            let _ = writeln!(w, "{lead}| {} |", fmt_q(quantiles(&v), &[1, 3, 4]));
        }
        let _ = writeln!(w);
    }

    fn prediction_section(&self, w: &mut String) {
        let _ = writeln!(w, "## The predicted bound against the measurement\n");
        if self.designs.len() > 1 {
            return self.prediction_table(w);
        }
        for d in &self.designs {
            let Some(bt) = d.box_theory else { continue };
            let e_box = bt.e_ult_pred;
            let e_worst = quantiles(&self.of(d, "e_tail_max")).map(|q| q[4]);
            let r_worst = quantiles(&self.of(d, "r_tail_max")).map(|q| q[4]);
            let e_ratio = quantiles(&self.of(d, "e_ratio"));
            let _ = writeln!(
                w,
                "- the designer's prediction from the box: A_box = {:.4e}, so ‖r‖ ≤ √A_box = {:.4e} and ‖e‖ ≤ n√A_box/α = {e_box:.4e} rad in the limit",
                bt.a, bt.r_ult_pred
            );
            if let Some(p) = quantiles(&self.of(d, "e_ult_pred")) {
                let _ =
                    writeln!(w, "- per arm, with its true parameters: n√A/α from {:.4e} to {:.4e} rad (median {:.4e})", p[0], p[4], p[1]);
            }
            let (Some(e_worst), Some(r_worst)) = (e_worst, r_worst) else {
                let _ = writeln!(w, "- no arm finished: nothing to compare\n");
                continue;
            };
            let _ = writeln!(w, "- measured: the worst arm's tail max ‖e‖ = {e_worst:.4e} rad, ‖r‖ = {r_worst:.4e}");
            let mut paragraph = if e_box > std::f64::consts::PI {
                format!(
                    "The designer's position bound n√A_box/α = {e_box:.3e} rad exceeds π: it is vacuous for the position error, since no joint error needs to be larger than π to be bounded by it. Only the ‖r‖ bound √A_box = {:.3e} says something here (the worst ‖r‖ is {:.2e} of it).",
                    bt.r_ult_pred,
                    r_worst / bt.r_ult_pred
                )
            } else if e_worst <= e_box {
                format!(
                    "The bound holds with room: the worst tail error is {:.2e}× below n√A_box/α (the theory is conservative by that factor on this sample).",
                    e_box / e_worst
                )
            } else {
                format!(
                    "**The measured tail error exceeds the designer's bound** n√A_box/α by {:.2}× — where (47) fails at the end of the run the theorem promises nothing, so look at those arms first.",
                    e_worst / e_box
                )
            };
            if let Some(q) = e_ratio {
                if q[4] <= 1.0 {
                    let _ = write!(
                        paragraph,
                        " Per arm, the tail error stays within its own prediction n√A/α: at most {:.2e} of it (median {:.2e}).",
                        q[4], q[1]
                    );
                } else {
                    let over = self.of(d, "e_ratio").iter().filter(|v| **v > 1.0).count();
                    let _ = write!(paragraph, " Per arm, {over} arms exceed their own prediction n√A/α (at most by {:.2}×).", q[4]);
                }
            }
            let _ = writeln!(w, "\n{paragraph}\n");
        }
    }

    /// The prediction of a design sweep: one row per design, and what the
    /// rows say together.
    fn prediction_table(&self, w: &mut String) {
        let _ = writeln!(w, "The designer's bounds from the box, √A_box for ‖r‖ and n√A_box/α for ‖e‖ [rad], against the worst arm's tail maxima; `e_ratio` is each arm's tail ‖e‖ over its own n√A/α.\n");
        let _ = writeln!(w, "| design | A_box | √A_box | worst ‖r‖ / √A_box | n√A_box/α | worst ‖e‖ / n√A_box/α | max e_ratio |\n|---|---|---|---|---|---|---|");
        let (mut vacuous, mut exceeded, mut room) = (Vec::new(), Vec::new(), Vec::new());
        for (i, d) in self.designs.iter().enumerate() {
            let worst = |c: &str| quantiles(&self.of(d, c)).map(|q| q[4]);
            let (e, r, ratio) = (worst("e_tail_max"), worst("r_tail_max"), worst("e_ratio"));
            let f = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.3e}"));
            let Some(bt) = d.box_theory else {
                let _ = writeln!(w, "| {i}: {} | – | – | – | – | – | {} |", self.label(d), f(ratio));
                continue;
            };
            let (re, rr) = (e.map(|e| e / bt.e_ult_pred), r.map(|r| r / bt.r_ult_pred));
            let _ = writeln!(
                w,
                "| {i}: {} | {:.3e} | {:.3e} | {} | {:.3e} | {} | {} |",
                self.label(d),
                bt.a,
                bt.r_ult_pred,
                f(rr),
                bt.e_ult_pred,
                f(re),
                f(ratio)
            );
            if bt.e_ult_pred > std::f64::consts::PI {
                vacuous.push(i);
            }
            match re {
                Some(x) if x > 1.0 => exceeded.push(i),
                Some(x) => room.push(x),
                None => {}
            }
        }
        let _ = writeln!(w);
        if !vacuous.is_empty() {
            let _ = writeln!(
                w,
                "On design{} {vacuous:?} the position bound n√A_box/α exceeds π rad: it is vacuous for the position error there, and only the ‖r‖ bound says something.",
                if vacuous.len() > 1 { "s" } else { "" }
            );
        }
        if !exceeded.is_empty() {
            let _ = writeln!(w, "**On designs {exceeded:?} the measured tail error exceeds the designer's bound n√A_box/α**: where (47) fails at the end the theorem promises nothing, so look at those arms first.");
        } else if let Some(q) = quantiles(&room) {
            let _ = writeln!(
                w,
                "On every design the worst tail error stays below n√A_box/α, by factors from {:.2e} to {:.2e}.",
                1.0 / q[4],
                1.0 / q[0]
            );
        }
        let _ = writeln!(w);
    }

    /// The design table and the fitted exponents of a design sweep.
    fn tradeoffs(&self, w: &mut String) {
        let _ = writeln!(w, "## Designs\n");
        let _ = writeln!(
            w,
            "| design | A_box | median A | e_tail_max worst | p99 | r_tail_max worst | p99 | peak \\|u_E\\| | peak \\|I\\| | with a window | {} |",
            if self.checks_the_theorem() { "violations" } else { "above the slack (not a verdict)" }
        );
        let _ = writeln!(w, "|---|---|---|---|---|---|---|---|---|---|---|");
        for (i, d) in self.designs.iter().enumerate() {
            let q = |c: &str| quantiles(&self.of(d, c));
            let worst = |c: &str| q(c).map_or("–".into(), |v| format!("{:.3e}", v[4]));
            let p99 = |c: &str| q(c).map_or("–".into(), |v| format!("{:.3e}", v[3]));
            let _ = writeln!(
                w,
                "| {i}: {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                self.label(d),
                d.box_theory.map_or("–".into(), |t| format!("{:.3e}", t.a)),
                q("A").map_or("–".into(), |v| format!("{:.3e}", v[1])),
                worst("e_tail_max"),
                p99("e_tail_max"),
                worst("r_tail_max"),
                p99("r_tail_max"),
                worst("uE_abs_max"),
                worst("I_abs_max"),
                d.counts.checked(),
                d.violations.len()
            );
        }
        let _ = writeln!(w);
        let fits = self.exponents();
        if !fits.is_empty() {
            let _ = writeln!(w, "### Fitted exponents\n");
            let _ = writeln!(
                w,
                "Each statistic fitted over the designs as a power law of the varied parameters, by least squares in log-log (95% confidence intervals from Student's t; with several parameters, one exponent each, the others held fixed). Parameters that move in proportion are one regressor. The theory's exponent is the same fit of its own prediction, n√A_box/α for ‖e‖ and √A_box for ‖r‖; the peaks are what a tighter bound costs.\n"
            );
            let _ = writeln!(w, "| against | statistic | measured exponent | theory's exponent |\n|---|---|---|---|");
            for (x, stat, measured, theory) in &fits {
                let m = match measured {
                    (p, Some(ci)) => format!("{p:.3} ± {ci:.3}"),
                    (p, None) => format!("{p:.3}"),
                };
                let _ = writeln!(w, "| {x} | {stat} | {m} | {} |", theory.map_or("–".into(), |t| format!("{t:.3}")));
            }
            let _ = writeln!(w);
            // What the worst tail error's exponent says against the theory's.
            for (x, _, (p, ci), theory) in fits.iter().filter(|f| f.1 == "e_tail_max worst") {
                let (Some(t), Some(ci)) = (theory, ci) else { continue };
                let name = x.split(" (").next().unwrap_or(x);
                let verdict = if (p - t).abs() <= *ci {
                    format!(
                        "agrees with the theory's {t:.2} within its confidence interval: the bound is about equally tight over the range"
                    )
                } else if p > t {
                    format!("is larger than the theory's {t:.2}: the measured error falls faster than the bound as {name} shrinks, so the bound grows more conservative there, and tighter as {name} grows")
                } else {
                    format!("is smaller than the theory's {t:.2}: the measured error falls more slowly than the bound as {name} shrinks, so the bound grows tighter there")
                };
                let _ = writeln!(w, "Against {x}, the worst tail error's exponent {p:.2} ± {ci:.2} {verdict}.\n");
            }
        }
    }

    /// The regressors of the trade-off fits and plots: the varied design
    /// parameters, each with its value per design; a parameter that moves
    /// in proportion to an earlier one (a zip of scaled lists) joins it, and
    /// ε = ε_L + ε_E, which A is linear in, joins ε_L when ε_E moves with it.
    fn design_axes(&self) -> Vec<(String, Vec<f64>)> {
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
        let v = self.of(d, "V_ult_pred");
        let l = self.of(d, "lambda");
        v.iter().zip(&l).find(|(a, b)| a.is_finite() && b.is_finite()).map_or(f64::NAN, |(a, b)| a * b)
    }

    /// The statistics the trade-off fits and plots follow: (label, column,
    /// quantile index, the theory's prediction of it if any).
    const TRADEOFF_STATISTICS: [(&'static str, &'static str, usize, Prediction); 5] = [
        ("e_tail_max worst", "e_tail_max", 4, Prediction::E),
        ("e_tail_max p99", "e_tail_max", 3, Prediction::E),
        ("r_tail_max worst", "r_tail_max", 4, Prediction::R),
        ("uE_abs_max worst", "uE_abs_max", 4, Prediction::None),
        ("I_abs_max worst", "I_abs_max", 4, Prediction::None),
    ];

    #[allow(clippy::type_complexity)]
    fn exponents(&self) -> Vec<(String, &'static str, (f64, Option<f64>), Option<f64>)> {
        let axes = self.design_axes();
        let xs: Vec<Vec<f64>> = axes.iter().map(|a| a.1.clone()).collect();
        let mut out = Vec::new();
        for (stat, col, idx, prediction) in Self::TRADEOFF_STATISTICS {
            let ys: Vec<f64> = self.designs.iter().map(|d| quantiles(&self.of(d, col)).map_or(f64::NAN, |q| q[idx])).collect();
            let pred: Vec<f64> = self.designs.iter().map(|d| prediction.of(d)).collect();
            let (Some(measured), theory) = (power_law_multi(&xs, &ys), power_law_multi(&xs, &pred)) else { continue };
            for (k, (name, _)) in axes.iter().enumerate() {
                out.push((name.clone(), stat, measured[k], theory.as_ref().map(|t| t[k].0)));
            }
        }
        out.sort_by_key(|(name, ..)| axes.iter().position(|a| &a.0 == name));
        out
    }

    fn distributions(&self, w: &mut String) {
        let _ = writeln!(w, "## Distributions (arms that did not diverge)\n");
        for (i, d) in self.designs.iter().enumerate() {
            if self.designs.len() > 1 {
                if i > 0 {
                    continue; // the design table above has the rest
                }
                let _ = writeln!(w, "Design 0 ({}); the others are summarized in the design table.\n", self.label(d));
            }
            let _ = writeln!(w, "| column | min | p50 | p90 | p99 | max |\n|---|---|---|---|---|---|");
            for c in DISTRIBUTION_COLUMNS {
                if self.column(c).is_empty() {
                    continue;
                }
                let _ = writeln!(w, "| `{c}` | {} |", fmt_q(quantiles(&self.of(d, c)), &[0, 1, 2, 3, 4]));
            }
            let _ = writeln!(w);
        }
    }

    fn worst_arms(&self, w: &mut String) {
        let _ = writeln!(w, "## Worst arms by e_tail_max\n");
        if let Some((_, _, _, params)) = self.worst.first() {
            let design = if self.designs.len() > 1 { "design | " } else { "" };
            let rerun = if self.source.is_some() { " rerun it |" } else { "" };
            let _ = writeln!(
                w,
                "| {design}arm | e_tail_max |{rerun} {} |",
                params.iter().map(|p| p.0.as_str()).collect::<Vec<_>>().join(" | ")
            );
            let _ = writeln!(
                w,
                "|{}---|---|{}{}",
                if design.is_empty() { "" } else { "---|" },
                "---|".repeat(params.len()),
                if rerun.is_empty() { "" } else { "---|" }
            );
            for (d, arm, e, params) in &self.worst {
                let lead = if design.is_empty() { String::new() } else { format!("{d} | ") };
                let vals = params.iter().map(|p| format!("{:.4}", p.1)).collect::<Vec<_>>().join(" | ");
                let command = match &self.source {
                    Some(file) if design.is_empty() => format!(" `rled simulate --from {file} --arm {arm}` |"),
                    Some(file) => format!(" `rled simulate --from {file} --arm {arm} --design {d}` |"),
                    None => String::new(),
                };
                let _ = writeln!(w, "| {lead}{arm} | {e:.3e} |{command} {vals} |");
            }
            let _ = writeln!(w);
        }
    }

    fn correlations_section(&self, w: &mut String) {
        let _ = writeln!(w, "## What drives the error (Spearman rank correlation)\n");
        let _ = writeln!(w, "| sampled input | with e_tail_max | with uE_abs_max |\n|---|---|---|");
        let f = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:+.3}"));
        for (n, a, b) in &self.correlations {
            let _ = writeln!(w, "| `{n}` | {} | {} |", f(*a), f(*b));
        }
        let _ = writeln!(w);
    }

    /// Whether `name` is a file [`SweepReport::plots`] may write: what a
    /// new report in the same folder replaces or, not drawn this time, removes.
    pub fn is_plot_name(name: &str) -> bool {
        const FIXED: [&str; 5] =
            ["e_ratio_histogram.png", "e_tail_vs_prediction.png", "theorem_check.png", "ratio_E_vs_e_tail.png", "spearman.png"];
        let tradeoff = name.strip_prefix("tradeoff_").and_then(|r| r.strip_suffix("_bounds.png").or_else(|| r.strip_suffix("_cost.png")));
        FIXED.contains(&name) || tradeoff.is_some_and(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
    }

    /// The report's plots, written into `dir`.
    pub fn plots(&self, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
        let mut out = Vec::new();
        let first = &self.designs[0];
        let e_tail = self.of(first, "e_tail_max");
        let e_ratio = self.of(first, "e_ratio");
        let title = |what: &str| {
            if self.designs.len() > 1 {
                format!("{} (design 0: {}): {what}", self.scenario, self.label(first))
            } else {
                format!("{}: {what}", self.scenario)
            }
        };
        if e_ratio.iter().any(|v| v.is_finite() && *v > 0.0) {
            let logs: Vec<f64> = e_ratio.iter().filter(|v| v.is_finite() && **v > 0.0).map(|v| v.log10()).collect();
            let (lo, hi) = (logs.iter().cloned().fold(f64::INFINITY, f64::min), logs.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
            let bins = 40usize;
            let width = ((hi - lo) / bins as f64).max(1e-3);
            let mut counts = vec![0.0; bins];
            for v in &logs {
                counts[(((v - lo) / width) as usize).min(bins - 1)] += 1.0;
            }
            let centres: Vec<f64> = (0..bins).map(|k| 10f64.powf(lo + (k as f64 + 0.5) * width)).collect();
            let path = dir.join("e_ratio_histogram.png");
            render(
                &path,
                1000,
                500,
                &[Panel {
                    title: title("e_tail_max / e_ult_pred per arm"),
                    x_label: "e_ratio = measured / predicted (log scale)".into(),
                    y_label: "arms".into(),
                    series: vec![Series::new("", centres, counts, PALETTE[0], Mark::Bars(width * 0.9))],
                    log_x: true,
                    vlines: vec![(1.0, "ratio = 1: the bound".into())],
                    ..Default::default()
                }],
            )?;
            out.push(path);
            let pred = self.of(first, "e_ult_pred");
            let path = dir.join("e_tail_vs_prediction.png");
            let span: Vec<f64> = pred.iter().chain(&e_tail).copied().filter(|v| v.is_finite() && *v > 0.0).collect();
            let (lo, hi) = (span.iter().cloned().fold(f64::INFINITY, f64::min), span.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
            render(
                &path,
                900,
                700,
                &[Panel {
                    title: title("measured tail max |e| against n√A/α"),
                    x_label: "e_ult_pred = n√A/α [rad] (log)".into(),
                    y_label: "e_tail_max [rad] (log)".into(),
                    series: vec![
                        Series::new("arms", pred, e_tail.clone(), PALETTE[0], Mark::Points),
                        Series::new("y = x: the bound", vec![lo, hi], vec![lo, hi], PALETTE[5], Mark::Dashed),
                    ],
                    log_x: true,
                    log_y: true,
                    ..Default::default()
                }],
            )?;
            out.push(path);
        }
        let t_hyp = self.of(first, "t_hyp");
        if t_hyp.iter().any(|v| v.is_finite()) {
            let (lyap, env) = (self.of(first, "lyap_ratio_max"), self.of(first, "envelope_hyp_ratio_max"));
            // t_hyp = 0 (held throughout) on a log axis: drawn at half a step.
            let x: Vec<f64> = t_hyp.iter().map(|t| if *t == 0.0 { self.dt / 2.0 } else { *t }).collect();
            let path = dir.join("theorem_check.png");
            render(
                &path,
                1000,
                600,
                &[Panel {
                    title: title("Theorem 3.1 over the hypothesis window, per arm"),
                    x_label: "t_hyp: start of the window where (47) holds to the end [s] (log; 0 drawn at dt/2)".into(),
                    y_label: "max ratio to its bound (log)".into(),
                    series: vec![
                        Series::new("V / V_bound", x.clone(), lyap, PALETTE[0], Mark::Points),
                        Series::new("|r| / envelope from t_hyp", x, env, PALETTE[3], Mark::Points),
                    ],
                    log_x: true,
                    log_y: true,
                    hlines: vec![(1.0, "ratio = 1: the bound".into())],
                    ..Default::default()
                }],
            )?;
            out.push(path);
        }
        let ratio_e = self.of(first, "ratio_E_max");
        if ratio_e.iter().any(|v| v.is_finite()) {
            let (mut hx, mut hy, mut nx, mut ny) = (vec![], vec![], vec![], vec![]);
            for (k, &i) in first.rows.iter().enumerate() {
                if !(ratio_e[k].is_finite() && e_tail[k].is_finite()) {
                    continue;
                }
                if self.held_at_the_end[i] {
                    hx.push(e_tail[k]);
                    hy.push(ratio_e[k]);
                } else {
                    nx.push(e_tail[k]);
                    ny.push(ratio_e[k]);
                }
            }
            let path = dir.join("ratio_E_vs_e_tail.png");
            render(
                &path,
                900,
                700,
                &[Panel {
                    title: title("the worst |w_E|/ρ_E of the run (t = 0 included) and the tail error"),
                    x_label: "e_tail_max [rad] (log)".into(),
                    y_label: "max over the run of |w_E|/ρ_E (log)".into(),
                    series: vec![
                        Series::new("(47) holds from some t_hyp to the end", hx, hy, PALETTE[2], Mark::Points),
                        Series::new("(47) fails at the end", nx, ny, PALETTE[1], Mark::Points),
                    ],
                    log_x: true,
                    log_y: true,
                    hlines: vec![(1.0, "ratio = 1".into())],
                    ..Default::default()
                }],
            )?;
            out.push(path);
        }
        if !self.correlations.is_empty() {
            let a: Vec<f64> = self.correlations.iter().map(|c| c.1.unwrap_or(0.0)).collect();
            let b: Vec<f64> = self.correlations.iter().map(|c| c.2.unwrap_or(0.0)).collect();
            let names: Vec<String> = self.correlations.iter().map(|c| c.0.clone()).collect();
            let path = dir.join("spearman.png");
            render_categories(
                &path,
                1000,
                &title("Spearman rank correlation of each sampled input, strongest first"),
                &names,
                &[("with e_tail_max", a), ("with uE_abs_max", b)],
            )?;
            out.push(path);
        }
        if self.designs.len() > 1 {
            out.extend(self.tradeoff_plots(dir)?);
        }
        Ok(out)
    }

    /// Per varied design value: the empirical worst and p99 tail errors
    /// against the predicted bounds, and what they cost in peak voltage and
    /// current.
    fn tradeoff_plots(&self, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
        let mut out = Vec::new();
        let axes = self.design_axes();
        let q = |i: usize, c: &str, k: usize| quantiles(&self.of(&self.designs[i], c)).map_or(f64::NAN, |q| q[k]);
        for (k, (name, xs)) in axes.iter().enumerate() {
            // One line per setting of the other parameters (a factorial grid
            // has several), its designs in the order of this parameter.
            let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
            for i in 0..self.designs.len() {
                let key: Vec<String> =
                    axes.iter().enumerate().filter(|(j, _)| *j != k).map(|(_, (n, v))| format!("{n} = {}", short(v[i]))).collect();
                let key = key.join(", ");
                match groups.iter_mut().find(|g| g.0 == key) {
                    Some(g) => g.1.push(i),
                    None => groups.push((key, vec![i])),
                }
            }
            let shown = groups.len().min(PALETTE.len());
            for g in &mut groups {
                g.1.sort_by(|a, b| xs[*a].total_cmp(&xs[*b]));
            }
            let single = groups.len() == 1;
            let lines = |col: &str, what: &str, prediction: Prediction, second: (usize, &str)| {
                let mut series = Vec::new();
                for (c, (key, ds)) in groups.iter().take(shown).enumerate() {
                    let x: Vec<f64> = ds.iter().map(|&i| xs[i]).collect();
                    let at = |k: usize| ds.iter().map(|&i| q(i, col, k)).collect::<Vec<f64>>();
                    let (suffix, color) = if single { (String::new(), PALETTE[1]) } else { (format!(", {key}"), PALETTE[c]) };
                    // The worst drawn after the quantile: on top where they coincide.
                    if single {
                        series.push(Series::new(format!("{} {what}", second.1), x.clone(), at(second.0), PALETTE[0], Mark::LinePoints));
                    }
                    series.push(Series::new(format!("worst {what}{suffix}"), x.clone(), at(4), color, Mark::LinePoints));
                    if !matches!(prediction, Prediction::None) {
                        let label = if matches!(prediction, Prediction::E) { "predicted n√A_box/α" } else { "predicted √A_box" };
                        let y = ds.iter().map(|&i| prediction.of(&self.designs[i])).collect();
                        series.push(Series::new(format!("{label}{suffix}"), x, y, if single { PALETTE[5] } else { color }, Mark::Dashed));
                    }
                }
                series
            };
            let log_x = xs.iter().all(|x| *x > 0.0);
            let x_label = if log_x { format!("{name} (log)") } else { name.clone() };
            let more = if shown < groups.len() { format!(" (first {shown} of {} settings)", groups.len()) } else { String::new() };
            let panel = |title: String, y_label: &str, series: Vec<Series>| Panel {
                title: format!("{title}{more}"),
                x_label: x_label.clone(),
                y_label: y_label.into(),
                series,
                log_x,
                log_y: true,
                ..Default::default()
            };
            let path = dir.join(format!("tradeoff_{k}_bounds.png"));
            let bounds = [
                panel(
                    format!("{}: tail |e| against {name}", self.scenario),
                    "|e| [rad] (log)",
                    lines("e_tail_max", "e_tail_max", Prediction::E, (3, "p99")),
                ),
                panel(
                    format!("{}: tail |r| against {name}", self.scenario),
                    "|r| (log)",
                    lines("r_tail_max", "r_tail_max", Prediction::R, (3, "p99")),
                ),
            ];
            render(&path, 1000, 900, &bounds)?;
            out.push(path);
            let path = dir.join(format!("tradeoff_{k}_cost.png"));
            let cost = [
                panel(
                    format!("{}: peak voltage against {name}", self.scenario),
                    "max |u_E| [V] (log)",
                    lines("uE_abs_max", "arm", Prediction::None, (1, "median")),
                ),
                panel(
                    format!("{}: peak current against {name}", self.scenario),
                    "max |I| [A] (log)",
                    lines("I_abs_max", "arm", Prediction::None, (1, "median")),
                ),
            ];
            render(&path, 1000, 900, &cost)?;
            out.push(path);
        }
        Ok(out)
    }
}

/// A design value as a label: four significant digits, no trailing zeros.
pub fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return v.to_string();
    }
    let decimals = (3 - v.abs().log10().floor() as i32).clamp(0, 12) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn student_t_quantiles_match_the_tables() {
        // t_{0.975} for 1, 2, 3, 5, 10, 30 degrees of freedom (standard tables).
        for (dof, want) in [(1.0, 12.706), (2.0, 4.303), (3.0, 3.182), (5.0, 2.571), (10.0, 2.228), (30.0, 2.042)] {
            let got = student_t_quantile(0.975, dof);
            let tol = if dof == 3.0 { 5e-3 } else { 1e-3 };
            assert!((got - want).abs() < tol, "dof {dof}: {got} vs {want}");
        }
        assert!((student_t_quantile(0.975, 1e9) - 1.95996).abs() < 1e-4);
    }

    #[test]
    fn a_power_law_is_recovered_with_a_confidence_interval_that_covers_it() {
        let x: Vec<f64> = (1..=6).map(|k| 10f64.powf(k as f64 / 2.0)).collect();
        let exact: Vec<f64> = x.iter().map(|v| 3.0 * v.powf(0.5)).collect();
        let (p, ci) = power_law(&x, &exact).unwrap();
        assert!((p - 0.5).abs() < 1e-12 && ci.unwrap() < 1e-9, "{p} ± {ci:?}");
        // With multiplicative noise the interval is wider and still covers ½.
        let noisy: Vec<f64> = exact.iter().zip([1.1, 0.93, 1.05, 0.97, 1.08, 0.95]).map(|(y, f)| y * f).collect();
        let (p, ci) = power_law(&x, &noisy).unwrap();
        let ci = ci.unwrap();
        assert!(ci > 0.0 && (p - 0.5).abs() < ci, "{p} ± {ci}");
        assert_eq!(power_law(&[1.0, 1.0], &[2.0, 3.0]), None, "no spread in x");
    }

    #[test]
    fn design_values_are_labelled_with_four_significant_digits() {
        assert_eq!(short(0.31622776601683794), "0.3162");
        assert_eq!(short(316.22776601683796), "316.2");
        assert_eq!(short(10.0), "10");
        assert_eq!(short(1.5e-5), "0.000015");
        assert_eq!(short(-2.5), "-2.5");
        assert_eq!(short(123456.7), "123457");
    }

    #[test]
    fn a_factorial_grid_gives_each_parameter_its_own_exponent() {
        // y = 2 a^0.5 b^−1 on a 3 × 3 grid: a fit against a alone would mix b in.
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for i in 0..3 {
            for j in 0..3 {
                a.push(10f64.powi(i));
                b.push(2f64.powi(j));
            }
        }
        let y: Vec<f64> = a.iter().zip(&b).map(|(a, b)| 2.0 * a.sqrt() / b).collect();
        let fit = power_law_multi(&[a.clone(), b.clone()], &y).unwrap();
        assert!((fit[0].0 - 0.5).abs() < 1e-12 && (fit[1].0 + 1.0).abs() < 1e-12, "{fit:?}");
        assert!(fit.iter().all(|(_, ci)| ci.unwrap() < 1e-9));
        // One regressor: the same as the one-dimensional fit.
        let one = power_law_multi(&[a.clone()], &y).unwrap()[0];
        let (p, ci) = power_law(&a, &y).unwrap();
        assert!((one.0 - p).abs() < 1e-15 && (one.1.unwrap() - ci.unwrap()).abs() < 1e-15);
        // Two regressors that move together cannot be told apart.
        let twice: Vec<f64> = a.iter().map(|v| v * v).collect();
        assert_eq!(power_law_multi(&[a, twice], &y), None);
    }

    #[test]
    fn quantiles_are_nearest_rank_and_ignore_non_finite_values() {
        let v: Vec<f64> = (1..=100).map(|i| i as f64).chain([f64::NAN, f64::INFINITY]).collect();
        assert_eq!(quantiles(&v), Some([1.0, 50.0, 90.0, 99.0, 100.0]));
        assert_eq!(quantiles(&[f64::NAN]), None);
    }
}
