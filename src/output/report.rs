//! Human-facing output: printed summaries and the PNG figures.

use super::plot::{render, Mark, Panel, PlotError, Series, PALETTE};
use crate::montecarlo::results::ResultsFile;
use crate::montecarlo::single::SingleRun;
use crate::scenario::{ControllerKind, Scenario};
use crate::sim::Outcome;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The printed summary of a single run.
pub fn single_run_summary(s: &Scenario, run: &SingleRun) -> String {
    let mut out = String::new();
    let _ =
        writeln!(out, "scenario {} — {} controller, dt = {} s, T = {} s, tail t ≥ {} s", s.name, s.kind().name(), s.dt, s.t_end, s.t_tail);
    match &run.outcome {
        Outcome::Diverged { step } => {
            let _ = writeln!(
                out,
                "DIVERGED after step {step} (t = {} s): a state component left ±{} or became non-finite",
                *step as f64 * s.dt,
                s.divergence_limit
            );
        }
        Outcome::Ok(st) => {
            let _ = writeln!(
                out,
                "tail max ‖e‖ = {:.4e} rad, ‖ė‖ = {:.4e} rad/s, ‖r‖ = {:.4e}; tail RMS ‖e‖ = {:.4e} rad",
                st.e_tail_max, st.edot_tail_max, st.r_tail_max, st.e_tail_rms
            );
            let _ = writeln!(out, "peak |u_E| = {:.4} V, |I| = {:.4} A, |K I| = {:.4} N·m", st.u_e_abs_max, st.i_abs_max, st.tau_abs_max);
            if s.kind() == ControllerKind::Robust {
                let th = &run.theory;
                let held = st.ratio_l_max <= 1.0 && st.ratio_e_max <= 1.0;
                let _ = writeln!(
                    out,
                    "bounding functions: max ‖w_L‖/ρ_L = {:.4}, max ‖w_E‖/ρ_E = {:.4} → condition (47) {}",
                    st.ratio_l_max,
                    st.ratio_e_max,
                    if held { "held" } else { "FAILED (Theorem 3.1 does not apply)" }
                );
                let _ = writeln!(
                    out,
                    "theory (Theorem 3.1, true parameters): m1 = {:.4}, m2 = {:.4}, λ1 = {:.4e}, λ2 = {:.4}, λ3 = {:.4}, λ = {:.4}",
                    th.m1, th.m2, th.lambda1, th.lambda2, th.lambda3, th.lambda
                );
                let _ = writeln!(
                    out,
                    "  A = {:.4e}, B = {:.4e}, √A = {:.4e}, e_ult_pred = n√A/α = {:.4e} rad, r_ult_tight = {:.4e}",
                    th.a, th.b, th.r_ult_pred, th.e_ult_pred, th.r_ult_tight
                );
                let _ = writeln!(
                    out,
                    "  empirical/predicted: r_tail_max/√A = {:.3e}, e_tail_max/e_ult_pred = {:.3e}, max ‖r‖/envelope = {:.3e}",
                    st.r_tail_max / th.r_ult_pred,
                    st.e_tail_max / th.e_ult_pred,
                    st.envelope_ratio_max
                );
                if let Some(bt) = &run.box_theory {
                    let _ = writeln!(
                        out,
                        "  designer's A_box = {:.4e} (√A_box = {:.4e}, n√A_box/α = {:.4e} rad)",
                        bt.a, bt.r_ult_pred, bt.e_ult_pred
                    );
                }
            } else {
                let _ = writeln!(out, "(no Theorem 3.1 for the corrective controller; Theorem 2.1 holds only with an exact model)");
            }
        }
    }
    out
}

/// The paper's figure layout: (a) link position and velocity tracking errors,
/// (b) motor torques and voltages; plus, for the robust controller, ‖r(t)‖
/// against the Theorem 3.1 envelope on a log axis. Returns the files written.
pub fn single_run_plots(s: &Scenario, run: &SingleRun, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let rec = &run.recording;
    let t = rec.column("t").to_vec();
    let series = |label: &str, col: &str, i: usize| Series::new(label, t.clone(), rec.column(col).to_vec(), PALETTE[i], Mark::Line);
    let title = |what: &str| format!("{} — {}", s.name, what);
    let mut written = Vec::new();

    let errors = dir.join("fig_a_tracking_errors.png");
    render(
        &errors,
        1000,
        800,
        &[
            Panel {
                title: title("(a) link position tracking errors"),
                x_label: "t [s]".into(),
                y_label: "e [rad]".into(),
                series: vec![series("e1", "e1", 0), series("e2", "e2", 1)],
                ..Default::default()
            },
            Panel {
                title: title("(a) link velocity tracking errors"),
                x_label: "t [s]".into(),
                y_label: "ė [rad/s]".into(),
                series: vec![series("ė1", "edot1", 0), series("ė2", "edot2", 1)],
                ..Default::default()
            },
        ],
    )?;
    written.push(errors);

    let torques = dir.join("fig_b_torques_voltages.png");
    render(
        &torques,
        1000,
        800,
        &[
            Panel {
                title: title("(b) motor torques K I"),
                x_label: "t [s]".into(),
                y_label: "τ [N·m]".into(),
                series: vec![series("τ1", "tau1", 0), series("τ2", "tau2", 1)],
                ..Default::default()
            },
            Panel {
                title: title("(b) motor terminal voltages"),
                x_label: "t [s]".into(),
                y_label: "u_E [V]".into(),
                series: vec![series("u_E1", "uE1", 0), series("u_E2", "uE2", 1)],
                ..Default::default()
            },
        ],
    )?;
    written.push(torques);

    if s.kind() == ControllerKind::Robust {
        let env = dir.join("envelope_r.png");
        render(
            &env,
            1000,
            500,
            &[Panel {
                title: title("||r(t)|| against the Theorem 3.1 envelope (A + B exp(-λt))^(1/2)"),
                x_label: "t [s]".into(),
                y_label: "||r||".into(),
                series: vec![
                    series("‖r(t)‖", "r_norm", 0),
                    Series::new("envelope", t.clone(), rec.column("envelope_r").to_vec(), PALETTE[1], Mark::Dashed),
                ],
                log_y: true,
                hlines: vec![(run.theory.r_ult_pred, "√A".into())],
                ..Default::default()
            }],
        )?;
        written.push(env);
    }
    Ok(written)
}

// ------------------------------------------------------------------ sweeps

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

/// One of the worst arms: its index, its e_tail_max, its parameters by name.
pub type WorstArm = (u64, f64, Vec<(String, f64)>);

/// Everything `rled report` says about a sweep.
pub struct SweepReport {
    pub scenario: String,
    pub controller: String,
    /// What the file is missing, if it is incomplete.
    pub incomplete: Option<crate::montecarlo::results::Incomplete>,
    /// The arms the file covers (incomplete: some of them are missing).
    pub arm_range: Option<crate::montecarlo::run_info::ArmRange>,
    pub arms: usize,
    pub diverged: usize,
    pub in_box: usize,
    pub bounding_held: usize,
    /// Arms with the bounding condition held and envelope_ratio_max > 1.
    pub violations: usize,
    pub violating_arms: Vec<u64>,
    pub quantiles: Vec<(String, Option<[f64; 5]>)>,
    pub box_theory: Option<serde_json::Value>,
    pub alpha: f64,
    /// (column, Spearman with e_tail_max, Spearman with uE_abs_max)
    pub correlations: Vec<(String, Option<f64>, Option<f64>)>,
    /// Worst arms by e_tail_max.
    pub worst: Vec<WorstArm>,
    columns: HashMap<String, Vec<f64>>,
    bounding: Vec<Option<bool>>,
}

const QUANTILE_COLUMNS: [&str; 6] = ["r_tail_max", "e_tail_max", "r_ratio", "e_ratio", "uE_abs_max", "I_abs_max"];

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
        let status = f.str_column("status").unwrap_or_default();
        let in_box = f.bool_column("in_box").unwrap_or_default();
        let bounding = f.bool_column("bounding_held").unwrap_or_default();
        let col = |n: &str| columns.get(n).cloned().unwrap_or_else(|| vec![f64::NAN; arm.len()]);
        let envelope = col("envelope_ratio_max");
        let violating_arms: Vec<u64> =
            (0..arm.len()).filter(|&i| bounding.get(i).copied().flatten() == Some(true) && envelope[i] > 1.0).map(|i| arm[i]).collect();
        let quantiles = QUANTILE_COLUMNS.iter().map(|c| (c.to_string(), quantiles(&col(c)))).collect();
        let e_tail = col("e_tail_max");
        let u_e = col("uE_abs_max");
        // Sampled inputs that actually vary.
        let mut correlations = Vec::new();
        for field in f.schema.fields() {
            let n = field.name();
            let sampled =
                n.starts_with("p_") || n.starts_with("tl") || n.starts_with("te") || n.starts_with("e0_") || n.starts_with("ed0_");
            if let (true, Some(v)) = (sampled, columns.get(n)) {
                let varies = v.iter().any(|x| *x != v[0]);
                if varies {
                    correlations.push((n.clone(), spearman(v, &e_tail), spearman(v, &u_e)));
                }
            }
        }
        let mut order: Vec<usize> = (0..arm.len()).filter(|&i| e_tail[i].is_finite()).collect();
        order.sort_by(|&a, &b| e_tail[b].total_cmp(&e_tail[a]));
        let param_cols: Vec<String> = f.schema.fields().iter().map(|f| f.name().clone()).filter(|n| n.starts_with("p_")).collect();
        let worst = order
            .iter()
            .take(5)
            .map(|&i| (arm[i], e_tail[i], param_cols.iter().map(|p| (p.trim_start_matches("p_").to_string(), columns[p][i])).collect()))
            .collect();
        let alpha = f.run.scenario().map(|s| s.alpha).unwrap_or(f64::NAN);
        SweepReport {
            incomplete: f.incomplete().cloned(),
            arm_range: f.run.arm_range,
            scenario: f.run.scenario.clone(),
            controller: f.run.controller.clone(),
            arms: arm.len(),
            diverged: status.iter().filter(|s| *s == "diverged").count(),
            in_box: in_box.iter().filter(|b| **b == Some(true)).count(),
            bounding_held: bounding.iter().filter(|b| **b == Some(true)).count(),
            violations: violating_arms.len(),
            violating_arms,
            quantiles,
            box_theory: f.metadata.get("rled.box_theory").and_then(|t| serde_json::from_str(t).ok()),
            alpha,
            correlations,
            worst,
            columns,
            bounding,
        }
    }

    fn column(&self, name: &str) -> Vec<f64> {
        self.columns.get(name).cloned().unwrap_or_default()
    }

    /// The report as Markdown (also what is printed).
    pub fn markdown(&self, images: &[PathBuf]) -> String {
        let mut o = String::new();
        let _ = writeln!(o, "# Sweep report: {} ({} controller)\n", self.scenario, self.controller);
        if let Some(inc) = &self.incomplete {
            let ranges: Vec<String> = inc.missing.iter().take(6).map(|r| format!("{}..{}", r.first, r.end)).collect();
            let more = if inc.missing.len() > 6 { format!(" and {} more ranges", inc.missing.len() - 6) } else { String::new() };
            let covered = self.arm_range.map_or(String::new(), |r| format!(" of the {} it covers", r));
            let _ = writeln!(
                o,
                "> **INCOMPLETE RESULTS**: {} arms{covered} are missing (arms {}{more}): {}. Every number below is over the {} arms present only.\n",
                inc.count(),
                ranges.join(", "),
                inc.reason,
                self.arms
            );
        }
        let _ = writeln!(o, "## Counts\n");
        let _ = writeln!(o, "| arms | diverged | inside the box | bounding condition held |\n|---|---|---|---|");
        let _ = writeln!(o, "| {} | {} | {} | {} |\n", self.arms, self.diverged, self.in_box, self.bounding_held);
        let _ = writeln!(o, "## Distributions (arms that did not diverge)\n");
        let _ = writeln!(o, "| column | min | p50 | p90 | p99 | max |\n|---|---|---|---|---|---|");
        for (name, q) in &self.quantiles {
            match q {
                Some(q) => {
                    let _ = writeln!(o, "| `{name}` | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.3e} |", q[0], q[1], q[2], q[3], q[4]);
                }
                None => {
                    let _ = writeln!(o, "| `{name}` | – | – | – | – | – |");
                }
            }
        }
        let _ = writeln!(o);
        let _ = writeln!(o, "## Theory against measurement\n");
        let e_worst = self.quantiles.iter().find(|(n, _)| n == "e_tail_max").and_then(|(_, q)| *q).map(|q| q[4]);
        let r_worst = self.quantiles.iter().find(|(n, _)| n == "r_tail_max").and_then(|(_, q)| *q).map(|q| q[4]);
        match (&self.box_theory, e_worst) {
            (Some(bt), Some(e_worst)) => {
                let a = bt["A"].as_f64().unwrap_or(f64::NAN);
                let sqrt_a = a.sqrt();
                let e_box = crate::plant::N_JOINTS as f64 * sqrt_a / self.alpha;
                let e_pred = quantiles(&self.column("e_ult_pred"));
                let e_ratio = self.quantiles.iter().find(|(n, _)| n == "e_ratio").and_then(|(_, q)| *q);
                let _ = writeln!(
                    o,
                    "- designer's prediction from the box: A_box = {a:.4e}, √A_box = {sqrt_a:.4e}, n√A_box/α = {e_box:.4e} rad"
                );
                if let Some(p) = e_pred {
                    let _ = writeln!(
                        o,
                        "- per-arm predictions e_ult_pred = n√A/α: min {:.4e}, median {:.4e}, max {:.4e} rad",
                        p[0], p[1], p[4]
                    );
                }
                let _ = writeln!(
                    o,
                    "- empirical worst case: max e_tail_max = {e_worst:.4e} rad, max r_tail_max = {:.4e}",
                    r_worst.unwrap_or(f64::NAN)
                );
                if let Some(q) = e_ratio {
                    let _ = writeln!(
                        o,
                        "\nThe theory is conservative: the worst arm's tail error {e_worst:.3e} rad is {:.2e}× below the designer's bound n√A_box/α = {e_box:.3e} rad, and per arm the measured tail error is at most {:.2e} (median {:.2e}) of its own prediction.\n",
                        e_box / e_worst,
                        q[4],
                        q[1]
                    );
                }
            }
            _ => {
                let _ = writeln!(o, "No Theorem 3.1 for this controller (or no arm finished): no predicted bound to compare with.\n");
            }
        }
        let _ = writeln!(o, "## Theorem violations\n");
        if self.violations == 0 {
            let _ = writeln!(
                o,
                "None: every arm on which the bounding condition (47) held stayed inside its Theorem 3.1 envelope ({} such arms).\n",
                self.bounding_held
            );
        } else {
            let _ = writeln!(
                o,
                "**{} ARMS VIOLATE THEOREM 3.1**: the bounding condition held, yet ‖r(t)‖ left the envelope. This is a defect of the implementation or an integration error, never a result. Arms: {:?}\n",
                self.violations,
                &self.violating_arms[..self.violating_arms.len().min(50)]
            );
        }
        let _ = writeln!(o, "## Worst arms by e_tail_max\n");
        if let Some((_, _, params)) = self.worst.first() {
            let _ = writeln!(o, "| arm | e_tail_max | {} |", params.iter().map(|p| p.0.as_str()).collect::<Vec<_>>().join(" | "));
            let _ = writeln!(o, "|---|---|{}", "---|".repeat(params.len()));
            for (arm, e, params) in &self.worst {
                let _ =
                    writeln!(o, "| {arm} | {e:.3e} | {} |", params.iter().map(|p| format!("{:.4}", p.1)).collect::<Vec<_>>().join(" | "));
            }
            let _ = writeln!(o);
        }
        let _ = writeln!(o, "## What drives the error (Spearman rank correlation)\n");
        let _ = writeln!(o, "| sampled input | with e_tail_max | with uE_abs_max |\n|---|---|---|");
        let mut corr = self.correlations.clone();
        corr.sort_by(|a, b| b.1.unwrap_or(0.0).abs().total_cmp(&a.1.unwrap_or(0.0).abs()));
        let f = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:+.3}"));
        for (n, a, b) in &corr {
            let _ = writeln!(o, "| `{n}` | {} | {} |", f(*a), f(*b));
        }
        if !images.is_empty() {
            let _ = writeln!(o, "\n## Plots\n");
            for p in images {
                let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                let _ = writeln!(o, "![{name}]({name})");
            }
        }
        o
    }

    /// The report's plots, written into `dir`.
    pub fn plots(&self, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
        let mut out = Vec::new();
        let e_tail = self.column("e_tail_max");
        let e_ratio = self.column("e_ratio");
        if e_ratio.iter().any(|v| v.is_finite() && *v > 0.0) {
            let logs: Vec<f64> = e_ratio.iter().filter(|v| v.is_finite() && **v > 0.0).map(|v| v.log10()).collect();
            let (lo, hi) = (logs.iter().cloned().fold(f64::INFINITY, f64::min), logs.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
            let bins = 40usize;
            let width = ((hi - lo) / bins as f64).max(1e-3);
            let mut counts = vec![0.0; bins];
            for v in &logs {
                counts[(((v - lo) / width) as usize).min(bins - 1)] += 1.0;
            }
            // Bars at bin centres on a log10 x axis: centres are 10^(lo + (k+½)w).
            let centres: Vec<f64> = (0..bins).map(|k| 10f64.powf(lo + (k as f64 + 0.5) * width)).collect();
            let path = dir.join("e_ratio_histogram.png");
            render(
                &path,
                1000,
                500,
                &[Panel {
                    title: format!("{}: e_tail_max / e_ult_pred per arm", self.scenario),
                    x_label: "e_ratio (log scale)".into(),
                    y_label: "arms".into(),
                    series: vec![Series::new("", centres, counts, PALETTE[0], Mark::Bars(width * 0.9))],
                    log_x: true,
                    ..Default::default()
                }],
            )?;
            out.push(path);
            let path = dir.join("e_tail_vs_prediction.png");
            let pred = self.column("e_ult_pred");
            render(
                &path,
                900,
                700,
                &[Panel {
                    title: format!("{}: measured tail max ||e|| against n√A/α", self.scenario),
                    x_label: "e_ult_pred [rad] (log)".into(),
                    y_label: "e_tail_max [rad] (log)".into(),
                    series: vec![Series::new("arms", pred, e_tail.clone(), PALETTE[0], Mark::Points)],
                    log_x: true,
                    log_y: true,
                    ..Default::default()
                }],
            )?;
            out.push(path);
        }
        let ratio_e = self.column("ratio_E_max");
        if ratio_e.iter().any(|v| v.is_finite()) {
            let (mut held_x, mut held_y, mut failed_x, mut failed_y) = (vec![], vec![], vec![], vec![]);
            for i in 0..ratio_e.len() {
                match self.bounding.get(i).copied().flatten() {
                    Some(true) => {
                        held_x.push(e_tail[i]);
                        held_y.push(ratio_e[i]);
                    }
                    Some(false) => {
                        failed_x.push(e_tail[i]);
                        failed_y.push(ratio_e[i]);
                    }
                    None => {}
                }
            }
            let path = dir.join("ratio_E_vs_e_tail.png");
            render(
                &path,
                900,
                700,
                &[Panel {
                    title: format!("{}: where the bounding condition fails, and what it costs", self.scenario),
                    x_label: "e_tail_max [rad] (log)".into(),
                    y_label: "max ||w_E||/ρ_E (log)".into(),
                    series: vec![
                        Series::new("bounding condition held", held_x, held_y, PALETTE[2], Mark::Points),
                        Series::new("bounding condition failed", failed_x, failed_y, PALETTE[1], Mark::Points),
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
            super::plot::render_categories(
                &path,
                1000,
                &format!("{}: Spearman rank correlation of each sampled input", self.scenario),
                &names,
                &[("with e_tail_max", a), ("with uE_abs_max", b)],
            )?;
            out.push(path);
        }
        Ok(out)
    }
}
