//! The report of a worst-case search (`rled worst`): what the search found
//! against plain Monte Carlo at the same budget, the worst arm against its
//! ranges (which bounds are active), against its own prediction and the
//! designer's, and whether Theorem 3.1's hypothesis held on it.

use super::plot::{render, Mark, Panel, PlotError, Series, PALETTE};
use super::sweep_report::tidy;
use crate::control::theory::Theory;
use crate::montecarlo::sampling::SearchSpace;
use crate::montecarlo::worst::{best_so_far, worst, Evaluated, Origin};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// A coordinate this close to 0 or 1 of its range has its bound active.
pub(crate) const ACTIVE_BOUND: f64 = 1e-3;

/// What the report needs besides the evaluated arms.
pub(crate) struct WorstContext<'a> {
    pub scenario: &'a str,
    /// The design searched, in a design sweep's scenario.
    pub design: Option<String>,
    pub controller: &'a str,
    pub precision: &'a str,
    pub objective: &'a str,
    pub budget: u64,
    pub seed: u64,
    pub population: usize,
    pub dt: f64,
    pub t_end: f64,
    pub t_tail: f64,
    pub box_theory: Option<Theory>,
    /// The worst arm's scenario file, if one could be written (else why not).
    pub scenario_file: Result<PathBuf, String>,
}

fn fmt(v: f64) -> String {
    if v.is_infinite() && v > 0.0 {
        "+∞ (diverged)".into()
    } else if v.is_nan() {
        "–".into()
    } else {
        format!("{v:.4e}")
    }
}

/// A coordinate's value: six decimals, or five significant digits where
/// decimals would hide it (a rotor inertia of 2·10⁻⁴ kg·m²).
fn coordinate(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-2 || v.abs() >= 1e6) {
        format!("{v:.4e}")
    } else {
        format!("{v:.6}")
    }
}

/// The report as Markdown.
pub(crate) fn markdown(rows: &[Evaluated], space: &SearchSpace, c: &WorstContext, images: &[PathBuf]) -> String {
    let mut w = String::new();
    write_heading(&mut w, space.dimensions().len(), c);
    let (Some(found), Some(mc)) = (worst(rows, Origin::Search), worst(rows, Origin::MonteCarlo)) else {
        let _ = writeln!(w, "No arm has a value of `{}`: nothing to report.", c.objective);
        return w;
    };
    let searched = rows.iter().filter(|r| r.origin == Origin::Search).map(|r| (r.generation, r.restart));
    write_verdict(&mut w, searched, found.objective, mc.objective, c);
    let r = &found.record;
    let u = space.coordinates_of(&r.sample.arm);
    let coordinates = space.dimensions().iter().zip(&u).map(|(d, u)| (d.name.as_str(), space.arm_value(&r.sample.arm, d), d.range, *u));
    write_worst_arm(&mut w, r.sample.index, coordinates, c);
    write_theory(&mut w, r.stats(), r.theory, r.sample.in_box, c);
    write_images(&mut w, images);
    w
}

/// The report's images, one line each.
pub(crate) fn write_images(w: &mut String, images: &[PathBuf]) {
    let _ = writeln!(w);
    for p in images {
        let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let _ = writeln!(w, "![{name}]({name})");
    }
}

/// The title and the line of settings: objective, dimensions, budgets,
/// seed, step, horizon, tail window and precision.
pub(crate) fn write_heading(w: &mut String, dimensions: usize, c: &WorstContext) {
    match &c.design {
        None => {
            let _ = writeln!(w, "# Worst-case search: {} ({} controller)\n", c.scenario, c.controller);
        }
        Some(d) => {
            let _ = writeln!(w, "# Worst-case search: {}, {d} ({} controller)\n", c.scenario, c.controller);
        }
    }
    let _ = writeln!(
        w,
        "Objective `{}`, maximized over the {} dimensions the scenario's sweep samples; {} arms searched by CMA-ES and {} by plain Monte Carlo (seed {}), dt = {} s, T = {} s, tail window t ≥ {} s, {}.\n",
        c.objective,
        dimensions,
        c.budget,
        c.budget,
        c.seed,
        tidy(c.dt),
        tidy(c.t_end),
        tidy(c.t_tail),
        c.precision
    );
}

/// Whether the search's worst `f` beat plain Monte Carlo's `m` at the same
/// budget, and how the CMA-ES run went (its rows' generations and
/// restarts, the population).
pub(crate) fn write_verdict(w: &mut String, searched: impl Iterator<Item = (u64, u32)>, f: f64, m: f64, c: &WorstContext) {
    let (generations, restarts) = searched.fold((0, 0), |(g, r), (g1, r1)| (g.max(g1), r.max(r1)));
    let generations = generations + 1;
    if f > m {
        let _ = writeln!(
            w,
            "**The search found `{}` = {}, {:.3}× the plain Monte Carlo maximum ({}) at the same number of arms.**\n",
            c.objective,
            fmt(f),
            f / m,
            fmt(m)
        );
    } else {
        let _ = writeln!(
            w,
            "**The search did not exceed plain Monte Carlo**: its maximum `{}` = {} against Monte Carlo's {}. A found worst case is a lower bound on the true one; a larger budget or another seed may find more.\n",
            c.objective,
            fmt(f),
            fmt(m)
        );
    }
    let _ = writeln!(
        w,
        "CMA-ES ran {generations} generations (the first: Monte Carlo's first {} arms, whose worst was the first mean) with population {}{}. What it finds is a lower bound on the worst case over the ranges, never a proof of it.\n",
        c.population,
        c.population,
        match restarts {
            0 => " and no restart".to_string(),
            1 => ", doubled at its one restart (IPOP)".to_string(),
            n => format!(", doubled at each of its {n} restarts (IPOP)"),
        }
    );
}

/// The worst arm (row `row` of the search): its scenario file (or why
/// there is none) and its coordinates (name, value, range, position in the
/// range) against their ranges, marking the active bounds.
pub(crate) fn write_worst_arm<'n>(
    w: &mut String,
    row: u64,
    coordinates: impl Iterator<Item = (&'n str, f64, [f64; 2], f64)>,
    c: &WorstContext,
) {
    let _ = writeln!(w, "## The worst arm (row {row} of the search)\n");
    match &c.scenario_file {
        Ok(p) => {
            let _ = writeln!(w, "Its scenario: `{}`; `rled simulate {}` reruns it and draws its trajectory.\n", p.display(), p.display());
        }
        Err(why) => {
            let _ = writeln!(w, "No scenario file for it: {why}.\n");
        }
    }
    let _ = writeln!(w, "| dimension | value | range | position in the range | bound |\n|---|---|---|---|---|");
    let (mut active, mut count) = (0, 0);
    for (name, value, range, u) in coordinates {
        count += 1;
        let u = &u;
        let bound = if *u <= ACTIVE_BOUND {
            "lower"
        } else if *u >= 1.0 - ACTIVE_BOUND {
            "upper"
        } else {
            ""
        };
        active += !bound.is_empty() as usize;
        let _ =
            writeln!(w, "| `{name}` | {} | [{}, {}] | {u:.3} | {bound} |", coordinate(value), coordinate(range[0]), coordinate(range[1]));
    }
    let _ = writeln!(w, "\n{active} of {count} coordinates sit at a bound of their range (within {ACTIVE_BOUND:e} of it).\n");
}

/// The worst arm against the theory: its own ultimate-bound prediction,
/// the designer's box bound, the hypothesis (47)'s window and its peaks.
/// `in_box`: whether it lies in the design box, as Theorem 3.1 assumes
/// (outside it, the figures are shown for reference, without a verdict).
pub(crate) fn write_theory(w: &mut String, stats: Option<&crate::sim::ArmStats>, theory: Option<Theory>, in_box: bool, c: &WorstContext) {
    let _ = writeln!(w, "## Against the theory\n");
    if !in_box && stats.is_some() && theory.is_some() {
        let _ = writeln!(
            w,
            "The worst arm lies outside the design box: Theorem 3.1 assumes the arm inside the box the controller was designed for and does not cover it. Its figures are for reference, no verdict.\n"
        );
    }
    match (stats, theory) {
        (None, _) => {
            let _ = writeln!(w, "The arm diverged: the objective counts it as +∞. Nothing of the theory can be checked on it.");
        }
        (Some(s), Some(t)) => {
            let _ = writeln!(
                w,
                "- tail max ‖e‖ = {} rad against its own prediction n√A/α = {} (ratio {:.3e}); tail max ‖r‖ = {} against √A = {}",
                fmt(s.e_tail_max),
                fmt(t.e_ult_pred),
                s.e_tail_max / t.e_ult_pred,
                fmt(s.r_tail_max),
                fmt(t.r_ult_pred)
            );
            if let Some(b) = c.box_theory {
                let _ = writeln!(
                    w,
                    "- the designer's bound from the box: n√A_box/α = {}, {:.3e}× the worst arm's tail error{}",
                    fmt(b.e_ult_pred),
                    b.e_ult_pred / s.e_tail_max,
                    if b.e_ult_pred > std::f64::consts::PI { " (above π: vacuous for the position error)" } else { "" }
                );
            }
            if s.t_hyp.is_finite() {
                let _ = writeln!(
                    w,
                    "- (47) held from t_hyp = {:.4e} s to the end{}: max V/V_bound = {}, max ‖r‖/envelope = {}",
                    s.t_hyp,
                    if s.t_hyp <= c.t_tail { ", through the whole tail" } else { ", only after failing inside the tail" },
                    fmt(s.lyap_ratio_max),
                    fmt(s.envelope_hyp_ratio_max)
                );
            } else {
                let _ = writeln!(
                    w,
                    "- (47) fails at the end of the run (tail max of ‖w_L‖/ρ_L = {}, of ‖w_E‖/ρ_E = {}): the theorem says nothing about this arm",
                    fmt(s.ratio_l_tail_max),
                    fmt(s.ratio_e_tail_max)
                );
            }
            let _ = writeln!(w, "- peak |u_E| = {} V, peak |I| = {} A", fmt(s.u_e_abs_max), fmt(s.i_abs_max));
        }
        (Some(s), None) => {
            let _ = writeln!(
                w,
                "The corrective controller has no ultimate bound to compare with. Tail max ‖e‖ = {} rad, peak |u_E| = {} V.",
                fmt(s.e_tail_max),
                fmt(s.u_e_abs_max)
            );
        }
    }
}

/// The plot at `path` (`search_vs_monte_carlo.png`): the best-so-far
/// objective of both against the arms simulated.
pub(crate) fn plots(rows: &[(Origin, f64)], objective: &str, path: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let curve = |origin| {
        let points: Vec<(f64, f64)> =
            best_so_far(rows, origin).into_iter().filter(|(_, v)| v.is_finite()).map(|(k, v)| (k as f64, v)).collect();
        (points.iter().map(|p| p.0).collect::<Vec<_>>(), points.iter().map(|p| p.1).collect::<Vec<_>>())
    };
    let (sx, sy) = curve(Origin::Search);
    let (mx, my) = curve(Origin::MonteCarlo);
    let positive = sy.iter().chain(&my).all(|v| *v > 0.0);
    render(
        path,
        1000,
        650,
        &[Panel {
            title: format!("worst {objective} found, against the arms simulated"),
            x_label: "arms simulated (log)".into(),
            y_label: format!("best {objective} so far{}", if positive { " (log)" } else { "" }),
            series: vec![
                Series::new("CMA-ES search", sx, sy, PALETTE[1], Mark::Line),
                Series::new("plain Monte Carlo", mx, my, PALETTE[0], Mark::Line),
            ],
            log_x: true,
            log_y: positive,
            ..Default::default()
        }],
    )?;
    Ok(vec![path.to_path_buf()])
}
