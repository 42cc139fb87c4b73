//! Human-facing output: printed summaries and the PNG figures.

use super::plot::{render, Mark, Panel, PlotError, Series, PALETTE};
use crate::montecarlo::single::SingleRun;
use crate::scenario::{ControllerKind, Scenario};
use crate::sim::Outcome;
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
