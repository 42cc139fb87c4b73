//! The report's section on the designs of a design sweep: one row per
//! design, and the exponents fitted over them.

use super::columns::Column;
use super::model::SweepReport;
use super::statistics::quantiles;
use std::fmt::Write as _;

impl SweepReport {
    /// The design table and the fitted exponents of a design sweep.
    pub(super) fn tradeoffs(&self, w: &mut String) {
        let _ = writeln!(w, "## Designs\n");
        let _ = writeln!(
            w,
            "| design | A_box | median A | {} worst | p99 | {} worst | p99 | peak \\|u_E\\| | peak \\|I\\| | with a window | {} |",
            self.stats().e_tail_max.name,
            self.stats().r_tail_max.name,
            if self.checks_the_theorem() { "violations" } else { "above the slack (not a verdict)" }
        );
        let _ = writeln!(w, "|---|---|---|---|---|---|---|---|---|---|---|");
        let s = self.stats();
        for (i, d) in self.designs.iter().enumerate() {
            let q = |c: &Column| quantiles(&self.of(d, c));
            let worst = |c: &Column| q(c).map_or("–".into(), |v| format!("{:.3e}", v[4]));
            let p99 = |c: &Column| q(c).map_or("–".into(), |v| format!("{:.3e}", v[3]));
            let _ = writeln!(
                w,
                "| {i}: {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                self.label(d),
                d.box_theory.map_or("–".into(), |t| format!("{:.3e}", t.a)),
                q(&self.columns.theory.a).map_or("–".into(), |v| format!("{:.3e}", v[1])),
                worst(&s.e_tail_max),
                p99(&s.e_tail_max),
                worst(&s.r_tail_max),
                p99(&s.r_tail_max),
                worst(&s.u_e_abs_max),
                worst(&s.i_abs_max),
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
            let e_worst = format!("{} worst", s.e_tail_max.name);
            for (x, _, (p, ci), theory) in fits.iter().filter(|f| f.1 == e_worst) {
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
}
