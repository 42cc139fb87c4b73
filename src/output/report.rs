//! Human-facing output: printed summaries and the PNG figures.

use super::plot::{render, Mark, Panel, PlotError, Series, PALETTE};
use crate::montecarlo::single::SingleRun;
use crate::plant::ArmKind;
use crate::scenario::{ControllerKind, Scenario};
use crate::sim::trajectory::{Recording, TRANSIENT};
use crate::sim::{ArmStats, Outcome};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The printed summary of a single run.
pub(crate) fn single_run_summary(s: &Scenario, run: &SingleRun) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "scenario {} — {} controller, dt = {} s, T = {} s, tail t ≥ {} s",
        s.name(),
        s.kind().name(),
        s.dt(),
        s.t_end(),
        s.t_tail()
    );
    match &run.outcome {
        Outcome::Diverged { step } => {
            let _ = writeln!(
                out,
                "DIVERGED after step {step} (t = {} s): a state component left ±{} or became non-finite",
                *step as f64 * s.dt(),
                s.divergence_limit()
            );
        }
        Outcome::Ok(st) => {
            let _ = writeln!(
                out,
                "tail max ‖e‖ = {:.4e} rad, ‖ė‖ = {:.4e} rad/s, ‖r‖ = {:.4e}; tail RMS ‖e‖ = {:.4e} rad",
                st.e_tail_max, st.edot_tail_max, st.r_tail_max, st.e_tail_rms
            );
            let _ = writeln!(out, "peak |u_E| = {:.4} V, |I| = {:.4} A, |K I| = {:.4} N·m", st.u_e_abs_max, st.i_abs_max, st.tau_abs_max);
            if let Some(d) = s.drive() {
                let _ = writeln!(
                    out,
                    "drive: {}; the bus clamped u_E at {:.2}% of the steps, the current limit cut it at {:.2}%; max |u_applied − u_E| = {:.4e} V (model.md §14)",
                    d.describe(),
                    100.0 * st.v_sat_fraction,
                    100.0 * st.i_sat_fraction,
                    st.drive_error_max
                );
                if s.kind() == ControllerKind::Robust
                    && st.ratio_e_tail_max > 1.0 + crate::control::theory::THEOREM_SLACK
                    && st.ratio_e_ideal_tail_max <= 1.0 + crate::control::theory::THEOREM_SLACK
                {
                    let why =
                        if st.v_sat_fraction > 0.0 || st.i_sat_fraction > 0.0 { "saturation" } else { "measurement and sampling error" };
                    let _ = writeln!(
                        out,
                        "  Theorem 3.1 does not apply to this run: the drive's error breaks (47) in steady state (max ‖w_E‖/ρ_E over the tail {:.4} with it, {:.4} without it), by {why}",
                        st.ratio_e_tail_max, st.ratio_e_ideal_tail_max
                    );
                }
            }
            if s.kind() == ControllerKind::Robust {
                let th = &run.theory;
                if let Some(outside) = s.true_arm_outside_box() {
                    let _ = writeln!(out, "{}", outside_box_text(&outside));
                }
                let window = bounding_window_text(st);
                let _ = writeln!(
                    out,
                    "bounding functions: max ‖w_L‖/ρ_L = {:.4}, max ‖w_E‖/ρ_E = {:.4} over the run; condition (47) {window}",
                    st.ratio_l_max, st.ratio_e_max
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

/// The line of a single run whose true arm lies outside the design box
/// (`outside` says where): Theorem 3.1 gives it no verdict.
pub(super) fn outside_box_text(outside: &str) -> String {
    format!(
        "the true arm lies outside the design box ({outside}): Theorem 3.1 assumes it inside and does not cover this run; the figures below are for reference, no verdict"
    )
}

/// Where the bounding condition (47) held along a run, and Theorem 3.1's
/// check from there (the statistics of the hypothesis window).
pub(super) fn bounding_window_text(st: &ArmStats) -> String {
    let held = st.ratio_l_max <= 1.0 && st.ratio_e_max <= 1.0;
    if held {
        format!(
            "held at every step; Theorem 3.1 over the run: max V/V_bound = {:.4}, max ‖r‖/envelope = {:.3e}",
            st.lyap_ratio_max, st.envelope_hyp_ratio_max
        )
    } else if st.t_hyp.is_finite() {
        format!(
            "held from t_hyp = {:.4e} s to the end ({:.2}% of the steps); Theorem 3.1 from there: max V/V_bound = {:.4}, max ‖r‖/envelope = {:.3e}",
            st.t_hyp,
            100.0 * st.hyp_fraction,
            st.lyap_ratio_max,
            st.envelope_hyp_ratio_max
        )
    } else {
        format!(
            "fails at the end of the run (tail max ‖w_L‖/ρ_L = {:.4}, ‖w_E‖/ρ_E = {:.4}): Theorem 3.1 does not apply",
            st.ratio_l_tail_max, st.ratio_e_tail_max
        )
    }
}

/// A quantity of the recording as its extrema per saved interval, drawn as
/// a line through (t, min) and (t, max) of each row: every peak a step
/// reached is on the figure, however the rows were decimated.
pub(super) fn band<K: ArmKind>(rec: &Recording<K>, col: &str, label: &str, color: usize) -> Series {
    let (t, lo, hi) = (rec.column("t"), rec.column(&format!("{col}_min")), rec.column(&format!("{col}_max")));
    let mut x = Vec::with_capacity(2 * t.len());
    let mut y = Vec::with_capacity(2 * t.len());
    for i in 0..t.len() {
        x.extend([t[i], t[i]]);
        y.extend([lo[i], hi[i]]);
    }
    Series::new(label, x, y, PALETTE[color % PALETTE.len()], Mark::Line)
}

/// The y range of `series` after the initial transient (t ≥ `after`), so
/// that the transient's peaks do not squash the rest of the figure; None
/// when the transient is not what sets the range.
fn range_after(series: &[&Series], after: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi, mut all_lo, mut all_hi) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for (x, y) in s.x.iter().zip(&s.y) {
            if !y.is_finite() {
                continue;
            }
            (all_lo, all_hi) = (all_lo.min(*y), all_hi.max(*y));
            if *x >= after {
                (lo, hi) = (lo.min(*y), hi.max(*y));
            }
        }
    }
    let pad = 0.08 * (hi - lo).max(1e-12);
    // Only when the transient reaches more than twice as far as the rest.
    (hi > lo && (all_hi - all_lo) > 2.0 * (hi - lo)).then_some((lo - pad, hi + pad))
}

/// The paper's figure layout: (a) link position and velocity tracking errors,
/// (b) motor torques and voltages, with the first 50 ms in a figure of their
/// own; plus, for the robust controller, ‖r(t)‖ against the Theorem 3.1
/// envelope and the envelope restarted at t_hyp, on a log axis. Returns the
/// files written.
pub(crate) fn single_run_plots(s: &Scenario, run: &SingleRun, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let rec = &run.recording;
    let mut written = Vec::new();

    let errors = dir.join("fig_a_tracking_errors.png");
    render(
        &errors,
        1000,
        800,
        &[
            two_joints(s, rec, "(a) link position tracking errors", "e [rad]", ["e1", "e2"], ["e1", "e2"]),
            two_joints(s, rec, "(a) link velocity tracking errors", "ė [rad/s]", ["edot1", "edot2"], ["ė1", "ė2"]),
        ],
    )?;
    written.push(errors);

    let torques = dir.join("fig_b_torques_voltages.png");
    render(
        &torques,
        1000,
        800,
        &[
            two_joints(s, rec, "(b) motor torques K I", "τ [N·m]", ["tau1", "tau2"], ["τ1", "τ2"]),
            two_joints(s, rec, "(b) motor terminal voltages", "u_E [V]", ["uE1", "uE2"], ["u_E1", "u_E2"]),
        ],
    )?;
    written.push(torques);

    let panels = transient_panels(s, rec);
    let transient = dir.join("fig_transient.png");
    render(&transient, 1000, 300 * panels.len() as u32, &panels)?;
    written.push(transient);

    if s.kind() == ControllerKind::Robust {
        let env = dir.join("envelope_r.png");
        render(&env, 1000, 500, &[envelope_panel(s, run)])?;
        written.push(env);
    }
    Ok(written)
}

/// A panel title: the scenario's name, then what the panel shows.
fn plot_title(s: &Scenario, what: &str) -> String {
    format!("{} — {}", s.name(), what)
}

/// One panel of two recorded columns (a quantity's two joints) against t,
/// its y axis fitted to the time after the transient where the transient
/// would squash the rest (said in the title).
fn two_joints(s: &Scenario, rec: &Recording, what: &str, unit: &str, cols: [&str; 2], labels: [&str; 2]) -> Panel {
    joints_panel(s.name(), rec, what, unit, &cols, &labels)
}

/// One panel of recorded columns (a quantity's joints) against t, its y
/// axis fitted to the time after the transient where the transient would
/// squash the rest (said in the title); `name` heads the title.
pub(super) fn joints_panel<K: ArmKind>(name: &str, rec: &Recording<K>, what: &str, unit: &str, cols: &[&str], labels: &[&str]) -> Panel {
    let series: Vec<Series> = cols.iter().zip(labels).enumerate().map(|(j, (c, l))| band(rec, c, l, j)).collect();
    let y_range = range_after(&series.iter().collect::<Vec<_>>(), TRANSIENT);
    let note = if y_range.is_some() {
        format!(" (axis fitted to t ≥ {} ms: the first ones in fig_transient)", TRANSIENT * 1e3)
    } else {
        String::new()
    };
    Panel {
        title: format!("{name} — {what}{note}"), x_label: "t [s]".into(), y_label: unit.into(), series, y_range, ..Default::default()
    }
}

/// The first 50 ms, where η(0) = 0 and the voltage's first kick decide
/// the peaks: every step, from the run's own transient record. Voltages
/// and currents, and for the robust controller the ratio of (47) on the
/// motor side.
fn transient_panels(s: &Scenario, rec: &Recording) -> Vec<Panel> {
    let title = |what: &str| plot_title(s, what);
    let tr = &rec.transient;
    let col = |i: usize| tr.iter().map(|r| r[i]).collect::<Vec<f64>>();
    let ms: Vec<f64> = col(0).iter().map(|t| t * 1e3).collect();
    let line = |label: &str, i: usize, c: usize| Series::new(label, ms.clone(), col(i), PALETTE[c], Mark::Line);
    let mut panels = vec![
        Panel {
            title: title("the first 50 ms: terminal voltages"),
            x_label: "t [ms]".into(),
            y_label: "u_E [V]".into(),
            series: vec![line("u_E1", 1, 0), line("u_E2", 2, 1)],
            ..Default::default()
        },
        Panel {
            title: title("the first 50 ms: armature currents"),
            x_label: "t [ms]".into(),
            y_label: "I [A]".into(),
            series: vec![line("I1", 3, 0), line("I2", 4, 1)],
            ..Default::default()
        },
    ];
    if s.kind() == ControllerKind::Robust {
        panels.push(Panel {
            title: title("the first 50 ms: |w_E|/ρ_E, the bounding condition (47) on the motor side"),
            x_label: "t [ms]".into(),
            y_label: "|w_E|/ρ_E (log)".into(),
            series: vec![line("ratio_E", 5, 3)],
            log_y: true,
            hlines: vec![(1.0, "ratio = 1".into())],
            ..Default::default()
        });
    }
    panels
}

/// ‖r(t)‖ against the Theorem 3.1 envelope from t = 0 and, where (47)
/// holds from some t_hyp to the end, the envelope restarted there; log y,
/// with √A marked.
fn envelope_panel(s: &Scenario, run: &SingleRun) -> Panel {
    let rec = &run.recording;
    let t = rec.column("t").to_vec();
    let mut series = vec![
        Series::new("|r(t)|", t.clone(), rec.column("r_norm").to_vec(), PALETTE[0], Mark::Line),
        // Wide and light, under the restarted envelope that often runs on it.
        Series::new("envelope (48) from t = 0", t.clone(), rec.column("envelope_r").to_vec(), PALETTE[1], Mark::Wide),
    ];
    let mut vlines = Vec::new();
    let t_hyp = rec.t_hyp();
    if let Some(t_h) = t_hyp {
        series.push(Series::new("envelope restarted at t_hyp", t.clone(), rec.column("envelope_hyp").to_vec(), PALETTE[2], Mark::Dashed));
        vlines.push((t_h, format!("t_hyp = {t_h:.4} s: (47) holds from here to the end")));
    }
    let what = match t_hyp {
        Some(_) => "|r(t)| against the Theorem 3.1 envelopes",
        None => "|r(t)| against the Theorem 3.1 envelope ((47) fails at the end: no window)",
    };
    Panel {
        title: plot_title(s, what),
        x_label: "t [s]".into(),
        y_label: "|r| [rad/s] (log)".into(),
        series,
        log_y: true,
        hlines: vec![(run.theory.r_ult_pred, "√A: the ultimate bound".into())],
        vlines,
        ..Default::default()
    }
}

/// The tracking errors of several runs on common axes (the paper's Fig. 1
/// and Fig. 2 side by side, say): ‖e‖ and ‖ė‖ against t, one line per run,
/// on log axes shared by all, so that the controllers compare at a glance.
pub(crate) fn compared_error_plot(runs: &[(&Scenario, &SingleRun)], path: &Path) -> Result<(), PlotError> {
    let panel = |column: &str, what: &str, unit: &str| {
        let series = runs
            .iter()
            .enumerate()
            .map(|(k, (s, run))| {
                let (t, v): (Vec<f64>, Vec<f64>) = run
                    .recording
                    .column("t")
                    .iter()
                    .zip(run.recording.column(column))
                    .filter(|(_, v)| v.is_finite() && **v > 0.0)
                    .map(|(t, v)| (*t, *v))
                    .unzip();
                Series::new(format!("{} ({})", s.name(), s.kind().name()), t, v, PALETTE[k % PALETTE.len()], Mark::Line)
            })
            .collect();
        Panel {
            title: format!("{what}, every run on the same axes"),
            x_label: "t [s]".into(),
            y_label: format!("{unit} (log)"),
            series,
            log_y: true,
            ..Default::default()
        }
    };
    render(
        path,
        1000,
        800,
        &[
            panel("e_norm", "|e|, link position tracking error", "|e| [rad]"),
            panel("edot_norm", "|ė|, link velocity tracking error", "|ė| [rad/s]"),
        ],
    )
}
