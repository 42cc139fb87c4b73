//! The report's sections on Theorem 3.1: the verdict, where (47) fails in
//! steady state, the hypothesis window, the theorem over the window, and
//! the designer's predicted bound against the measurement.

use super::columns::Column;
use super::model::{SweepReport, THEOREM_SLACK};
use super::statistics::{quantiles, spearman};
use super::text::fmt_q;
use std::fmt::Write as _;

impl SweepReport {
    /// The answer first: on how many arms the theorem could be checked, and
    /// whether it held.
    pub(super) fn verdict(&self, w: &mut String) {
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
                "On every one of them V stayed below its comparison bound and ‖r‖ inside the envelope restarted at t_hyp: no violation{}.\n",
                if self.unconverged() { " — of the trajectories of steps that are not converged (see the top), which is not yet the arms'" } else { "" }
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
    pub(super) fn failing_at_the_end(&self, w: &mut String) {
        let failing_in_tail: usize = self.designs.iter().map(|d| d.counts.never + d.counts.held_late).sum();
        if failing_in_tail == 0 {
            return;
        }
        let _ = writeln!(w, "## Where (47) fails in steady state\n");
        let _ = writeln!(
            w,
            "(47) asks ‖w_L‖ ≤ ρ_L and ‖w_E‖ ≤ ρ_E at every step. Where it fails at the last step, or where the window starts only inside the tail window t ≥ {} s, at least one of them fails in that tail window, and `{}`, `{}` say which and by how much. Scaling every coefficient of a bounding function by its largest tail ratio would make it bound in the tail of every arm here (to first order: the loop itself changes with ρ_E).\n",
            self.t_tail,
            self.stats().ratio_l_tail_max.name,
            self.stats().ratio_e_tail_max.name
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
            let (l_tail, e_tail) = (self.of(d, &self.stats().ratio_l_tail_max), self.of(d, &self.stats().ratio_e_tail_max));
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
                self.sampled().filter_map(|c| spearman(&self.of(d, c), &tail).map(|rho| (c.name.clone(), rho))).collect();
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

    pub(super) fn window_section(&self, w: &mut String) {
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
            let t = quantiles(&self.of(d, &self.stats().t_hyp));
            let f = quantiles(&self.of(d, &self.stats().hyp_fraction));
            let lead = if multi { format!("| {i} ") } else { String::new() };
            let frac = f.map_or("– | –".to_string(), |q| format!("{:.2}% | {:.2}%", 100.0 * q[0], 100.0 * q[1]));
            let _ = writeln!(w, "{lead}| {} | {frac} |", fmt_q(t, &[1, 3, 4]));
        }
        let _ = writeln!(w);
    }

    pub(super) fn theorem_section(&self, w: &mut String) {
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
            "From t_hyp on, V = ½ rᵀM r + ½ ηᵀL η must stay below V(t_hyp) e^(−λτ) + (ε/λ)(1 − e^(−λτ)), and ‖r‖ below the envelope (48) restarted at t_hyp (τ = t − t_hyp). An arm violates the theorem when either ratio exceeds 1 + {THEOREM_SLACK:e}: the slack covers rounding and the error of converged RK4 steps{}.\n",
            if self.unconverged() { ", and this run's steps are not converged (see the top)" } else { "" }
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
                fmt_q(quantiles(&self.of(d, &self.stats().lyap_ratio_max)), &[1, 3, 4]),
                fmt_q(quantiles(&self.of(d, &self.stats().envelope_hyp_ratio_max)), &[1, 3, 4]),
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
        let v_ratio = &self.columns.theory.v_ratio.name;
        let _ = writeln!(
            w,
            "\nHow much of the Lyapunov budget the arms with a window use: `{v_ratio}`, the tail's max V over the ultimate level ε/λ the comparison bound decays to.\n"
        );
        let _ = writeln!(w, "{}| {v_ratio} p50 | p99 | max |", if multi { "| design " } else { "" });
        let _ = writeln!(w, "{}|---|---|---|", if multi { "|---" } else { "" });
        for (i, d) in self.designs.iter().enumerate() {
            let ratio = self.of(d, &self.columns.theory.v_ratio);
            let v: Vec<f64> = d.rows.iter().zip(ratio).filter(|(&r, _)| self.held_at_the_end[r]).map(|(_, v)| v).collect();
            let lead = if multi { format!("| {i} ") } else { String::new() };
            let _ = writeln!(w, "{lead}| {} |", fmt_q(quantiles(&v), &[1, 3, 4]));
        }
        let _ = writeln!(w);
    }

    pub(super) fn prediction_section(&self, w: &mut String) {
        let _ = writeln!(w, "## The predicted bound against the measurement\n");
        if self.designs.len() > 1 {
            return self.prediction_table(w);
        }
        for d in &self.designs {
            let Some(bt) = d.box_theory else { continue };
            let e_box = bt.e_ult_pred;
            let e_worst = quantiles(&self.of(d, &self.stats().e_tail_max)).map(|q| q[4]);
            let r_worst = quantiles(&self.of(d, &self.stats().r_tail_max)).map(|q| q[4]);
            let e_ratio = quantiles(&self.of(d, &self.columns.theory.e_ratio));
            let _ = writeln!(
                w,
                "- the designer's prediction from the box: A_box = {:.4e}, so ‖r‖ ≤ √A_box = {:.4e} and ‖e‖ ≤ n√A_box/α = {e_box:.4e} rad in the limit",
                bt.a, bt.r_ult_pred
            );
            if let Some(p) = quantiles(&self.of(d, &self.columns.theory.e_ult_pred)) {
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
                    let over = self.of(d, &self.columns.theory.e_ratio).iter().filter(|v| **v > 1.0).count();
                    let _ = write!(paragraph, " Per arm, {over} arms exceed their own prediction n√A/α (at most by {:.2}×).", q[4]);
                }
            }
            let _ = writeln!(w, "\n{paragraph}\n");
        }
    }

    /// The prediction of a design sweep: one row per design, and what the
    /// rows say together.
    fn prediction_table(&self, w: &mut String) {
        let e_ratio = &self.columns.theory.e_ratio.name;
        let _ = writeln!(w, "The designer's bounds from the box, √A_box for ‖r‖ and n√A_box/α for ‖e‖ [rad], against the worst arm's tail maxima; `{e_ratio}` is each arm's tail ‖e‖ over its own n√A/α.\n");
        let _ = writeln!(w, "| design | A_box | √A_box | worst ‖r‖ / √A_box | n√A_box/α | worst ‖e‖ / n√A_box/α | max {e_ratio} |\n|---|---|---|---|---|---|---|");
        let (mut vacuous, mut exceeded, mut room) = (Vec::new(), Vec::new(), Vec::new());
        for (i, d) in self.designs.iter().enumerate() {
            let worst = |c: &Column| quantiles(&self.of(d, c)).map(|q| q[4]);
            let s = self.stats();
            let (e, r, ratio) = (worst(&s.e_tail_max), worst(&s.r_tail_max), worst(&self.columns.theory.e_ratio));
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
}
