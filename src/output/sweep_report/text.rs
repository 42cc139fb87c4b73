//! The report's text: Markdown whose every number comes from the model
//! ([`super::model`]), the sections in the order a reader asks: did the
//! theorem hold, on how many arms, where does (47) fail, what the
//! prediction says against the measurement, the designs, the
//! distributions, the worst arms, what drives the error. The theorem's
//! sections are in [`super::theorem_text`], the designs' in
//! [`super::design_text`].

use super::columns::Column;
use super::model::{DesignReport, SweepReport};
use super::statistics::quantiles;
use std::fmt::Write as _;
use std::path::PathBuf;

pub(super) fn fmt_q(q: Option<[f64; 5]>, pick: &[usize]) -> String {
    match q {
        Some(q) => pick.iter().map(|&i| format!("{:.3e}", q[i])).collect::<Vec<_>>().join(" | "),
        None => vec!["–"; pick.len()].join(" | "),
    }
}

impl SweepReport {
    pub(super) fn label(&self, d: &DesignReport) -> String {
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
        if let Some(c) = self.dt_check.as_ref().filter(|c| !c.failing.is_empty()) {
            let rows: Vec<String> = c
                .failing
                .iter()
                .take(8)
                .map(|(row, column, change, tolerance)| {
                    if *column == "status" {
                        format!("{row} (diverged at one step size only)")
                    } else {
                        format!("{row} ({column} moved by {change:.2e}, tolerance {tolerance:e})")
                    }
                })
                .collect();
            let more = if c.failing.len() > 8 { format!(" and {} more", c.failing.len() - 8) } else { String::new() };
            let _ = writeln!(
                w,
                "> **NOT CONVERGED IN dt**: the sweep's step-size check reran {} arms at dt/2 = {} s, and {} of them changed beyond tolerance: {}{more}. The statistics below carry integration error of that size, and a theorem check on them is not a check of the theorem; rerun with `--dt {}`.\n",
                c.rows,
                tidy(self.dt / 2.0),
                c.failing.len(),
                rows.join(", "),
                tidy(self.dt / 2.0)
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
            tidy(self.dt),
            tidy(self.t_end),
            tidy(self.t_tail)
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
        self.drive_section(w);
        self.target_section(w);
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

    pub(super) fn counts(&self, w: &mut String) {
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

    /// The columns of the distribution table, in its order.
    fn distribution_columns(&self) -> [&Column; 9] {
        let (s, t) = (self.stats(), &self.columns.theory);
        [
            &s.r_tail_max,
            &s.e_tail_max,
            &t.r_ratio,
            &t.e_ratio,
            &t.v_ratio,
            &s.lyap_ratio_max,
            &s.envelope_hyp_ratio_max,
            &s.u_e_abs_max,
            &s.i_abs_max,
        ]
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
            for c in self.distribution_columns() {
                let _ = writeln!(w, "| `{}` | {} |", c.name, fmt_q(quantiles(&self.of(d, c)), &[0, 1, 2, 3, 4]));
            }
            let _ = writeln!(w);
        }
    }

    fn worst_arms(&self, w: &mut String) {
        let e_tail = &self.stats().e_tail_max.name;
        let _ = writeln!(w, "## Worst arms by {e_tail}\n");
        if let Some((_, _, _, params)) = self.worst.first() {
            let shown = self.shown_params();
            if shown.len() < params.len() {
                let _ = writeln!(
                    w,
                    "Of the arm's {} parameters, the table shows the {} most correlated with {e_tail} (below); the file's row holds every one.\n",
                    params.len(),
                    shown.len()
                );
            }
            let designs = self.designs.len() > 1;
            let mut header: Vec<&str> = Vec::new();
            if designs {
                header.push("design");
            }
            header.extend(["arm", e_tail.as_str()]);
            if self.source.is_some() {
                header.push("rerun it");
            }
            header.extend(shown.iter().map(|&k| params[k].0.as_str()));
            let _ = writeln!(w, "| {} |\n|{}", header.join(" | "), "---|".repeat(header.len()));
            for (d, arm, e, params) in &self.worst {
                let mut cells: Vec<String> = Vec::new();
                if designs {
                    cells.push(d.to_string());
                }
                cells.extend([arm.to_string(), format!("{e:.3e}")]);
                match &self.source {
                    Some(file) if !designs => cells.push(format!("`rled simulate --from {file} --arm {arm}`")),
                    Some(file) => cells.push(format!("`rled simulate --from {file} --arm {arm} --design {d}`")),
                    None => {}
                }
                cells.extend(shown.iter().map(|&k| parameter_value(params[k].1)));
                let _ = writeln!(w, "| {} |", cells.join(" | "));
            }
            let _ = writeln!(w);
        }
    }

    fn correlations_section(&self, w: &mut String) {
        let _ = writeln!(w, "## What drives the error (Spearman rank correlation)\n");
        let shown = self.shown_correlations();
        if shown.len() < self.correlations.len() {
            let _ = writeln!(w, "The {} strongest of {} sampled inputs that vary.", shown.len(), self.correlations.len());
        }
        let _ = writeln!(
            w,
            "Over {} arms, a |ρ| below {:.3} is indistinguishable from no correlation at the 95% level (1.96/√(n − 1)).\n",
            self.designs[0].rows.len(),
            self.correlation_noise()
        );
        let s = self.stats();
        let _ = writeln!(w, "| sampled input | with {} | with {} |\n|---|---|---|", s.e_tail_max.name, s.u_e_abs_max.name);
        let f = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:+.3}"));
        for (n, a, b) in shown {
            let _ = writeln!(w, "| `{n}` | {} | {} |", f(*a), f(*b));
        }
        let _ = writeln!(w);
    }
}

/// A parameter's value in the worst-arm table: four decimals, or four
/// significant digits where decimals would hide it (a rotor inertia of
/// 2·10⁻⁴ kg·m²).
fn parameter_value(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-2 || v.abs() >= 1e5) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

/// `v` to 12 significant digits, as short as it then reads: a time that
/// arithmetic left at 0.15000000000000002 prints as 0.15, a step of
/// 1.2345e-5 as 0.000012345.
pub(crate) fn tidy(v: f64) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    format!("{v:.11e}").parse::<f64>().map_or_else(|_| v.to_string(), |r| r.to_string())
}

/// A design value as a label: four significant digits, no trailing zeros.
pub(crate) fn short(v: f64) -> String {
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
    fn tidy_drops_the_last_bits_of_arithmetic_only() {
        assert_eq!((0.1 + 0.05).to_string(), "0.15000000000000002");
        assert_eq!(tidy(0.1 + 0.05), "0.15");
        assert_eq!(tidy(1.2345e-5), "0.000012345");
        assert_eq!(tidy(10.0), "10");
        assert_eq!(tidy(1.0 / 3.0), "0.333333333333");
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
}
