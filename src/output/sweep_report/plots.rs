//! The report's plots: per arm, the tail error against its prediction and
//! Theorem 3.1 over the window; the drivers of the error; on a design
//! sweep, the trade-offs between the designs.

use super::columns::Column;
use super::model::{Prediction, SweepReport};
use super::statistics::quantiles;
use super::text::short;
use crate::output::plot::{render, render_categories, Mark, Panel, PlotError, Series, PALETTE};
use std::path::{Path, PathBuf};

impl SweepReport {
    /// Whether `name` is a file [`SweepReport::plots`] may write: what a
    /// new report in the same folder replaces or, not drawn this time, removes.
    pub fn is_plot_name(name: &str) -> bool {
        const FIXED: [&str; 5] =
            ["e_ratio_histogram.png", "e_tail_vs_prediction.png", "theorem_check.png", "ratio_E_vs_e_tail.png", "spearman.png"];
        let tradeoff = name
            .strip_prefix("tradeoff_")
            .and_then(|r| r.strip_suffix("_bounds.png").or_else(|| r.strip_suffix("_cost.png")).or_else(|| r.strip_suffix("_drive.png")));
        FIXED.contains(&name) || tradeoff.is_some_and(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
    }

    /// The report's plots, written into `dir`.
    pub fn plots(&self, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
        let mut out = Vec::new();
        self.prediction_plots(dir, &mut out)?;
        self.theorem_plot(dir, &mut out)?;
        self.ratio_e_plot(dir, &mut out)?;
        self.spearman_plot(dir, &mut out)?;
        if self.designs.len() > 1 {
            out.extend(self.tradeoff_plots(dir)?);
        }
        Ok(out)
    }

    /// A plot's title: the scenario (and, in a design sweep, design 0, which
    /// the per-arm plots show), then `what`.
    fn plot_title(&self, what: &str) -> String {
        if self.designs.len() > 1 {
            format!("{} (design 0: {}): {what}", self.scenario, self.label(&self.designs[0]))
        } else {
            format!("{}: {what}", self.scenario)
        }
    }

    /// The histogram of e_ratio, and e_tail_max against e_ult_pred per arm.
    fn prediction_plots(&self, dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), PlotError> {
        let first = &self.designs[0];
        let e_tail = self.of(first, &self.stats().e_tail_max);
        let e_ratio = self.of(first, &self.columns.theory.e_ratio);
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
                    title: self.plot_title("e_tail_max / e_ult_pred per arm"),
                    x_label: "e_ratio = measured / predicted (log scale)".into(),
                    y_label: "arms".into(),
                    series: vec![Series::new("", centres, counts, PALETTE[0], Mark::Bars(width * 0.9))],
                    log_x: true,
                    vlines: vec![(1.0, "ratio = 1: the bound".into())],
                    ..Default::default()
                }],
            )?;
            out.push(path);
            let pred = self.of(first, &self.columns.theory.e_ult_pred);
            let path = dir.join("e_tail_vs_prediction.png");
            let span: Vec<f64> = pred.iter().chain(&e_tail).copied().filter(|v| v.is_finite() && *v > 0.0).collect();
            let (lo, hi) = (span.iter().cloned().fold(f64::INFINITY, f64::min), span.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
            render(
                &path,
                900,
                700,
                &[Panel {
                    title: self.plot_title("measured tail max |e| against n√A/α"),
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
        Ok(())
    }

    /// V/V_bound and ‖r‖/envelope over the window, against t_hyp.
    fn theorem_plot(&self, dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), PlotError> {
        let first = &self.designs[0];
        let t_hyp = self.of(first, &self.stats().t_hyp);
        if t_hyp.iter().any(|v| v.is_finite()) {
            let (lyap, env) = (self.of(first, &self.stats().lyap_ratio_max), self.of(first, &self.stats().envelope_hyp_ratio_max));
            // t_hyp = 0 (held throughout) on a log axis: drawn at half a step.
            let x: Vec<f64> = t_hyp.iter().map(|t| if *t == 0.0 { self.dt / 2.0 } else { *t }).collect();
            let path = dir.join("theorem_check.png");
            render(
                &path,
                1000,
                600,
                &[Panel {
                    title: self.plot_title("Theorem 3.1 over the hypothesis window, per arm"),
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
        Ok(())
    }

    /// The tail window's worst ‖w_E‖/ρ_E against the tail error (the
    /// whole run's maximum is the t = 0 kick, which would hide the split
    /// by (47) at the end that the colours show).
    fn ratio_e_plot(&self, dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), PlotError> {
        let first = &self.designs[0];
        let e_tail = self.of(first, &self.stats().e_tail_max);
        let ratio_e = self.of(first, &self.stats().ratio_e_tail_max);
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
                    title: self.plot_title("the steady-state |w_E|/ρ_E (tail window) and the tail error"),
                    x_label: "e_tail_max [rad] (log)".into(),
                    y_label: "ratio_E_tail_max: max over the tail window of |w_E|/ρ_E (log)".into(),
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
        Ok(())
    }

    /// The Spearman correlations of the sampled inputs.
    fn spearman_plot(&self, dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), PlotError> {
        let shown = self.shown_correlations();
        if !shown.is_empty() {
            let a: Vec<f64> = shown.iter().map(|c| c.1.unwrap_or(0.0)).collect();
            let b: Vec<f64> = shown.iter().map(|c| c.2.unwrap_or(0.0)).collect();
            let names: Vec<String> = shown.iter().map(|c| c.0.clone()).collect();
            let s = self.stats();
            let (with_e, with_u) = (format!("with {}", s.e_tail_max.name), format!("with {}", s.u_e_abs_max.name));
            let path = dir.join("spearman.png");
            render_categories(
                &path,
                1000,
                &self.plot_title(&format!("Spearman rank correlation of each sampled input, by |ρ| with {} first", s.e_tail_max.name)),
                &names,
                &[(with_e.as_str(), a), (with_u.as_str(), b)],
            )?;
            out.push(path);
        }
        Ok(())
    }

    /// Per varied design value: the empirical worst and p99 tail errors
    /// against the predicted bounds, and what they cost in peak voltage and
    /// current.
    fn tradeoff_plots(&self, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
        let mut out = Vec::new();
        let axes = self.design_axes();
        let s = self.stats();
        let q = |i: usize, c: &Column, k: usize| quantiles(&self.of(&self.designs[i], c)).map_or(f64::NAN, |q| q[k]);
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
            let lines = |col: &Column, what: &str, prediction: Prediction, second: (usize, &str)| {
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
                    lines(&s.e_tail_max, &s.e_tail_max.name, Prediction::E, (3, "p99")),
                ),
                panel(
                    format!("{}: tail |r| against {name}", self.scenario),
                    "|r| (log)",
                    lines(&s.r_tail_max, &s.r_tail_max.name, Prediction::R, (3, "p99")),
                ),
            ];
            render(&path, 1000, 900, &bounds)?;
            out.push(path);
            let path = dir.join(format!("tradeoff_{k}_cost.png"));
            let cost = [
                panel(
                    format!("{}: peak voltage against {name}", self.scenario),
                    "max |u_E| [V] (log)",
                    lines(&s.u_e_abs_max, "arm", Prediction::None, (1, "median")),
                ),
                panel(
                    format!("{}: peak current against {name}", self.scenario),
                    "max |I| [A] (log)",
                    lines(&s.i_abs_max, "arm", Prediction::None, (1, "median")),
                ),
            ];
            render(&path, 1000, 900, &cost)?;
            out.push(path);
            if self.has_drive() {
                // The drive's trade-off: the arms within the target, and
                // the time the bus was saturated, per design along this axis.
                let per_design = |value: &dyn Fn(usize) -> f64, what: &str| {
                    groups
                        .iter()
                        .take(shown)
                        .enumerate()
                        .map(|(c, (key, ds))| {
                            let label = if single { what.to_string() } else { format!("{what}, {key}") };
                            Series::new(
                                label,
                                ds.iter().map(|&i| xs[i]).collect(),
                                ds.iter().map(|&i| value(i)).collect(),
                                PALETTE[c],
                                Mark::LinePoints,
                            )
                        })
                        .collect::<Vec<Series>>()
                };
                let mut panels = Vec::new();
                if let Some(target) = &self.target {
                    let within = |i: usize| {
                        let rows = &self.designs[i].rows;
                        100.0 * rows.iter().filter(|&&r| target.within[r]).count() as f64 / rows.len().max(1) as f64
                    };
                    panels.push(Panel {
                        y_range: Some((0.0, 100.0)),
                        log_y: false,
                        ..panel(
                            format!("{}: arms within {} against {name}", self.scenario, target.text.trim_matches('`')),
                            "arms within the target [%]",
                            per_design(&within, "within"),
                        )
                    });
                }
                // The median arm: the worst of tens of arms sits at the bus
                // from the first sample on wherever the bus is below the
                // law's first peak, and its line says nothing.
                let saturated = |i: usize| 100.0 * q(i, &s.v_sat_fraction, 1);
                panels.push(Panel {
                    y_range: Some((0.0, 100.0)),
                    log_y: false,
                    ..panel(
                        format!("{}: time at the bus against {name}", self.scenario),
                        "time at ±v_max, median arm [%]",
                        per_design(&saturated, "median arm"),
                    )
                });
                let path = dir.join(format!("tradeoff_{k}_drive.png"));
                render(&path, 1000, 450 * panels.len() as u32, &panels)?;
                out.push(path);
            }
        }
        Ok(out)
    }
}
