//! The printed summaries and figures of an n-link arm's runs: its single
//! run (the paper's figure layout, one line per joint) and its sweep.

use super::plot::{render, Mark, Panel, PlotError, Series, PALETTE};
use super::report::{bounding_window_text, joints_panel, outside_box_text};
use super::sweep_report::THEOREM_SLACK;
use crate::montecarlo::chain::{ChainArmSummary, ChainRun};
use crate::montecarlo::chain_worst::{chain_worst, ChainEvaluated, ChainSpace};
use crate::montecarlo::worst::Origin;
use crate::scenario::chain::{bound_method_text, ArmTheorem, ChainScenario};
use crate::scenario::ControllerKind;
use crate::sim::Outcome;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The arm's bounds and how m1 was found, one line.
fn bounds_line(label: &str, t: &ArmTheorem) -> String {
    let b = &t.bounds;
    format!("{label}: m1 = {:.4e} ({}), m2 = {:.4e}, c̄ = {:.4e}, ḡ = {:.4e}", b.m1, bound_method_text(b.m1_method), b.m2, b.c_bar, b.g_bar)
}

/// The printed summary of an n-link arm's single run.
pub(crate) fn chain_run_summary(s: &ChainScenario, run: &ChainRun) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "scenario {} — {} controller on {} ({} joints, {:.3} kg), dt = {} s, T = {} s",
        s.name(),
        s.kind().name(),
        s.arm_source(),
        s.joints(),
        run.spec.links.iter().map(|l| l.mass).sum::<f64>(),
        s.dt(),
        s.t_end()
    );
    let _ = writeln!(out, "{}", bounds_line("bounds of this arm over every q (docs/theory.md)", &run.theorem));
    let st = match &run.outcome {
        Outcome::Diverged { step } => {
            let _ = writeln!(
                out,
                "DIVERGED after step {step} (t = {} s): a state component left the divergence limit or became non-finite",
                *step as f64 * s.dt()
            );
            return out;
        }
        Outcome::Ok(st) => st,
    };
    let _ = writeln!(
        out,
        "tail max ‖e‖ = {:.4e} rad, ‖ė‖ = {:.4e} rad/s, ‖r‖ = {:.4e}; tail RMS ‖e‖ = {:.4e} rad",
        st.e_tail_max, st.edot_tail_max, st.r_tail_max, st.e_tail_rms
    );
    let _ = writeln!(out, "peak |u_E| = {:.4} V, |I| = {:.4} A, |K I| = {:.4} N·m", st.u_e_abs_max, st.i_abs_max, st.tau_abs_max);
    let Some(th) = run.theorem.theory else {
        let _ = writeln!(out, "no theorem check: the m1 bound is degenerate (no positive lower bound on λ_min M was found)");
        return out;
    };
    let _ = writeln!(
        out,
        "theory (true arm): λ1 = {:.4e}, λ2 = {:.4e}, λ3 = {:.4}, λ = {:.4e}, A = {:.4e}, B = {:.4e}",
        th.lambda1, th.lambda2, th.lambda3, th.lambda, th.a, th.b
    );
    match s.kind() {
        ControllerKind::Corrective => match run.theorem_2_1_ratio() {
            Some(ratio) => {
                let verdict = if ratio <= 1.0 { "holds" } else { "VIOLATED" };
                let _ = writeln!(
                    out,
                    "Theorem 2.1 (exact model): max ‖r(t)‖ / (√B e^(−λt/2)) over the saved rows = {ratio:.4e}: the exponential bound {verdict}"
                );
            }
            None if !run.exact_model => {
                let _ = writeln!(out, "(Theorem 2.1 needs the exact model: this controller's model or disturbance model is not the arm's)");
            }
            None => {
                let _ = writeln!(out, "Theorem 2.1: x(0) = 0, so its claim is r ≡ 0: tail max ‖r‖ = {:.4e}", st.r_tail_max);
            }
        },
        ControllerKind::Robust => {
            if let Some(outside) = s.true_arm_outside_box() {
                let _ = writeln!(out, "{}", outside_box_text(&outside));
            }
            let _ = writeln!(
                out,
                "bounding functions: max ‖w_L‖/ρ_L = {:.4}, max ‖w_E‖/ρ_E = {:.4} over the run; condition (47) {}",
                st.ratio_l_max,
                st.ratio_e_max,
                bounding_window_text(st)
            );
            let _ = writeln!(
                out,
                "Theorem 3.1: √A = {:.4e}, e_ult_pred = n√A/α = {:.4e} rad; r_tail_max/√A = {:.3e}, e_tail_max/e_ult_pred = {:.3e}, max ‖r‖/envelope = {:.3e}",
                th.r_ult_pred,
                th.e_ult_pred,
                st.r_tail_max / th.r_ult_pred,
                st.e_tail_max / th.e_ult_pred,
                st.envelope_ratio_max
            );
            if let Some(bt) = &run.box_theory {
                let _ = writeln!(out, "  designer's A_box = {:.4e} (n√A_box/α = {:.4e} rad)", bt.a, bt.e_ult_pred);
            }
        }
    }
    out
}

/// The figures of an n-link arm's single run: (a) link position and
/// velocity errors, (b) motor torques and voltages, one line per joint;
/// and ‖r(t)‖ against its theorem's bound (Theorem 3.1's envelope, or
/// Theorem 2.1's exponential with an exact model). Returns the files written.
pub(crate) fn chain_run_plots(s: &ChainScenario, run: &ChainRun, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let rec = &run.recording;
    let n = s.joints();
    let names = |q: &str| (1..=n).map(|j| format!("{q}{j}")).collect::<Vec<_>>();
    let panel = |what: &str, unit: &str, q: &str, label: &str| {
        let (cols, labels) = (names(q), names(label));
        let cols: Vec<&str> = cols.iter().map(String::as_str).collect();
        let labels: Vec<&str> = labels.iter().map(String::as_str).collect();
        joints_panel(s.name(), rec, what, unit, &cols, &labels)
    };
    let mut written = Vec::new();
    let errors = dir.join("fig_a_tracking_errors.png");
    render(
        &errors,
        1000,
        800,
        &[
            panel("(a) link position tracking errors", "e [rad]", "e", "e"),
            panel("(a) link velocity tracking errors", "ė [rad/s]", "edot", "ė"),
        ],
    )?;
    written.push(errors);
    let torques = dir.join("fig_b_torques_voltages.png");
    render(
        &torques,
        1000,
        800,
        &[panel("(b) motor torques K I", "τ [N·m]", "tau", "τ"), panel("(b) motor terminal voltages", "u_E [V]", "uE", "u_E")],
    )?;
    written.push(torques);
    let bound = match (s.kind(), run.theorem.theory) {
        (ControllerKind::Robust, Some(th)) => Some((th, "the Theorem 3.1 envelope (48)")),
        (ControllerKind::Corrective, Some(th)) if run.exact_model && th.b > 0.0 => Some((th, "Theorem 2.1: √B e^(−λt/2)")),
        _ => None,
    };
    if let Some((th, what)) = bound {
        let t = rec.column("t").to_vec();
        let envelope: Vec<f64> = t.iter().map(|t| th.envelope_r(*t)).collect();
        let mut hlines = Vec::new();
        if th.a > 0.0 {
            hlines.push((th.r_ult_pred, "√A: the ultimate bound".to_string()));
        }
        let panel = Panel {
            title: format!("{} — |r(t)| against {what}", s.name()),
            x_label: "t [s]".into(),
            y_label: "|r| [rad/s] (log)".into(),
            series: vec![
                Series::new("|r(t)|", t.clone(), rec.column("r_norm").to_vec(), PALETTE[0], Mark::Line),
                Series::new("bound", t, envelope, PALETTE[1], Mark::Dashed),
            ],
            log_y: true,
            hlines,
            ..Default::default()
        };
        let env = dir.join("envelope_r.png");
        render(&env, 1000, 500, &[panel])?;
        written.push(env);
    }
    Ok(written)
}

/// The printed summary of an n-link arm's sweep, from its arms' rows (the
/// records computed now and the rows of a resumed checkpoint alike).
pub(crate) fn chain_sweep_summary(s: &ChainScenario, arms: &[ChainArmSummary]) -> String {
    let mut out = String::new();
    let finished: Vec<_> = arms.iter().filter_map(|r| r.stats.as_ref().map(|st| (r, st))).collect();
    let diverged = arms.len() - finished.len();
    let in_box = arms.iter().filter(|r| r.in_box).count();
    let degenerate = arms.iter().filter(|r| r.e_ult_pred.is_none()).count();
    let _ = writeln!(
        out,
        "{} arms of {} ({} joints, {} controller): {} finished, {diverged} diverged; {in_box} in the design box",
        arms.len(),
        s.arm_source(),
        s.joints(),
        s.kind().name(),
        finished.len()
    );
    let max = |f: &dyn Fn(&crate::sim::ArmStats) -> f64| finished.iter().map(|(_, st)| f(st)).fold(f64::NEG_INFINITY, f64::max);
    if !finished.is_empty() {
        let _ = writeln!(
            out,
            "tail max ‖e‖ over the arms: largest {:.4e} rad; peak |u_E| {:.4} V, |K I| {:.4} N·m",
            max(&|st| st.e_tail_max),
            max(&|st| st.u_e_abs_max),
            max(&|st| st.tau_abs_max)
        );
    }
    if degenerate > 0 {
        let _ = writeln!(out, "{degenerate} arms have a degenerate m1 bound: no theorem check for them");
    }
    if s.kind() == ControllerKind::Robust {
        // As the paper arm's report counts them (sweep_report/model.rs):
        // Theorem 3.1 is checked from t_hyp on, where (47) held to the end.
        let robust: Vec<_> = finished.iter().filter(|(r, _)| r.e_ult_pred.is_some()).collect();
        let throughout = robust.iter().filter(|(r, _)| r.bounding_held == Some(true)).count();
        let windows: Vec<_> = robust.iter().filter(|(_, st)| st.t_hyp.is_finite()).collect();
        let exceeded = |v: f64| v > 1.0 + THEOREM_SLACK;
        // An arm outside the design box is not covered by the theorem (its
        // hypothesis is that the arm lies in the box the controller was
        // designed for): its exceedances are counted apart, as the report does.
        let (violations, outside_box) = windows
            .iter()
            .filter(|(_, st)| exceeded(st.lyap_ratio_max) || exceeded(st.envelope_hyp_ratio_max))
            .fold((0, 0), |(inside, outside), (r, _)| if r.in_box { (inside + 1, outside) } else { (inside, outside + 1) });
        let latest = windows.iter().map(|(_, st)| st.t_hyp).fold(0.0, f64::max);
        let _ = writeln!(
            out,
            "condition (47): held at every step on {throughout} arms, from some t_hyp to the end on {} (latest t_hyp {latest:.3e} s), never to the end on {}",
            windows.len() - throughout.min(windows.len()),
            robust.len() - windows.len()
        );
        let worst =
            |f: &dyn Fn(&crate::sim::ArmStats) -> f64| windows.iter().filter(|(r, _)| r.in_box).map(|(_, st)| f(st)).fold(0.0, f64::max);
        let _ = writeln!(
            out,
            "Theorem 3.1 over the windows: {violations} violations in the design box (max V/V_bound = {:.4}, max ‖r‖/envelope = {:.3e}); largest e_tail_max/e_ult_pred in it = {:.3e}",
            worst(&|st| st.lyap_ratio_max),
            worst(&|st| st.envelope_hyp_ratio_max),
            robust.iter().filter(|(r, _)| r.in_box).filter_map(|(r, st)| r.e_ult_pred.map(|e| st.e_tail_max / e)).fold(0.0, f64::max)
        );
        if outside_box > 0 {
            let _ = writeln!(out, "{outside_box} arms outside the design box exceed a bound; the theorem does not cover them");
        }
    }
    out
}

/// The report of a worst-case search on an n-link arm, as the paper arm's
/// (`super::worst_report`): the search against plain Monte Carlo, the worst
/// arm's coordinates against their ranges, and the worst arm against the
/// theory.
pub(crate) fn chain_worst_markdown(
    rows: &[ChainEvaluated],
    space: &ChainSpace,
    c: &super::worst_report::WorstContext,
    images: &[PathBuf],
) -> String {
    use super::worst_report::{write_heading, write_images, write_theory, write_verdict, write_worst_arm};
    let mut w = String::new();
    write_heading(&mut w, space.dimensions().len(), c);
    let (Some(found), Some(mc)) = (chain_worst(rows, Origin::Search), chain_worst(rows, Origin::MonteCarlo)) else {
        let _ = writeln!(w, "No arm has a value of `{}`: nothing to report.", c.objective);
        return w;
    };
    let searched = rows.iter().filter(|r| r.origin == Origin::Search).map(|r| (r.generation, r.restart));
    write_verdict(&mut w, searched, found.objective, mc.objective, c);
    let sample = &found.record.sample;
    let u = space.coordinates_of(sample);
    let values = space.values_of(sample);
    let coordinates = space.dimensions().iter().zip(u).zip(values).map(|((d, u), v)| (d.name.as_str(), v, d.range, u));
    write_worst_arm(&mut w, sample.index, coordinates, c);
    let robust = found.record.theorem.theory.filter(|_| c.controller == ControllerKind::Robust.name());
    write_theory(&mut w, found.record.outcome.ok(), robust, found.record.sample.in_box, c);
    write_images(&mut w, images);
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::montecarlo::chain::{run_chain_sweep, ChainRecord};
    use crate::numeric::SimdPath;
    use std::sync::atomic::AtomicU64;

    /// Arms of `mc_puma560_box30` over a short horizon, as a sweep computes them.
    fn records(arms: u64) -> (ChainScenario, Vec<ChainRecord>) {
        let text = include_str!("../../scenarios/mc_puma560_box30.toml");
        let s = ChainScenario::parse(text, "mc_puma560_box30.toml", None).unwrap().with_overrides(None, Some(0.01)).unwrap();
        let records = run_chain_sweep(&s, 7, arms, 0..arms, SimdPath::Scalar, &AtomicU64::new(0));
        (s, records)
    }

    /// A bound exceeded in an arm outside the design box is no violation of
    /// Theorem 3.1 (the arm breaks its hypothesis): the summary counts it
    /// apart, and the same exceedance inside the box is a violation.
    #[test]
    fn exceedances_outside_the_design_box_are_not_violations() {
        let (s, mut records) = records(3);
        assert!(records.iter().all(|r| r.theorem.theory.is_some() && r.outcome.ok().is_some()));
        if let Outcome::Ok(st) = &mut records[1].outcome {
            (st.t_hyp, st.lyap_ratio_max) = (0.0, 2.0);
        }
        records[1].sample.in_box = false;
        let rows = |records: &[ChainRecord]| records.iter().map(ChainArmSummary::of).collect::<Vec<_>>();
        let outside = chain_sweep_summary(&s, &rows(&records));
        assert!(outside.contains("0 violations in the design box"), "{outside}");
        assert!(outside.contains("1 arms outside the design box exceed a bound"), "{outside}");
        assert!(!outside.contains("max V/V_bound = 2."), "{outside}");
        records[1].sample.in_box = true;
        let inside = chain_sweep_summary(&s, &rows(&records));
        assert!(inside.contains("1 violations in the design box (max V/V_bound = 2.0000"), "{inside}");
        assert!(!inside.contains("outside the design box exceed"), "{inside}");
    }
}
