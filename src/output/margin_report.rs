//! The report of a robustness-margin search (`rled margin`, docs/margin.md):
//! the bracket in words, the theory's crossing, the levels and a plot of
//! each spec statistic's worst value against the box scale.

use super::plot::{render, Mark, Panel, PlotError, Series, PALETTE};
use super::sweep_report::short;
use crate::montecarlo::margin::{Condition, Margin, Spec, TheoryCrossing};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// What the report says besides the search's own results.
pub(crate) struct MarginContext<'a> {
    pub scenario: &'a str,
    pub controller: &'a str,
    pub backend: &'a str,
    pub precision: &'a str,
    pub seed: u64,
    pub budget: u64,
    pub population: usize,
    pub tolerance: f64,
    pub dt: f64,
    pub t_end: f64,
    /// The witness's scenario file, or why there is none.
    pub witness: Option<Result<PathBuf, String>>,
    /// The witness rerun alone on the CPU in f64: its violation.
    pub witness_rerun: Option<f64>,
    /// For each condition, the theory's crossing, where it has one.
    pub crossings: Vec<Option<TheoryCrossing>>,
}

/// The margin in one line, as the summary prints it.
pub(crate) fn margin_line(m: &Margin) -> String {
    match (m.lower, m.upper) {
        (Some(lo), Some((hi, _))) => format!(
            "margin s* in [{}, {}]: {}",
            short(lo),
            short(hi),
            if lo >= 1.0 {
                "> 1, the design meets the spec over its own box"
            } else if hi <= 1.0 {
                "< 1, the design does not meet the spec over its own box"
            } else {
                "the bracket contains 1"
            }
        ),
        (Some(lo), None) => format!("margin s* >= {}: no failing arm found up to the largest scale the box takes", short(lo)),
        (None, Some((hi, _))) => format!("margin s* < {}: an arm fails even at the smallest scale tried", short(hi)),
        (None, None) => "no scale evaluated".into(),
    }
}

/// The report's Markdown.
pub(crate) fn markdown(m: &Margin, spec: &Spec, c: &MarginContext, images: &[PathBuf]) -> String {
    let mut w = String::new();
    let _ = writeln!(w, "# Robustness margin: {}\n", c.scenario);
    let _ = writeln!(
        w,
        "Spec, per arm: `{}`. The box scale s scales every sampled parameter range and the design box about the nominal arm (s = 1 is the scenario's own box; ±50% becomes ±50·s%). The {} controller, {} on {}, dt = {} s, T = {} s, seed {}.\n",
        spec.text(),
        c.controller,
        c.precision,
        c.backend,
        c.dt,
        c.t_end,
        c.seed
    );
    let _ = writeln!(w, "**{}** (bisection on s until the bracket is within {} of its upper end)\n", margin_line(m), c.tolerance);
    if let Some(lo) = m.lower {
        let level = m.levels.iter().find(|l| l.scale == lo).expect("the lower bound is a level");
        let _ = writeln!(
            w,
            "- **Lower bound s = {}**: no arm found failing among {} arms ({} Monte Carlo, {} by the CMA-ES search, {} restart(s)). It is a lower bound found by search, not a certificate: an arm that fails may exist in this box that neither found.",
            short(lo),
            level.monte_carlo + level.searched,
            level.monte_carlo,
            level.searched,
            level.restarts
        );
    }
    if let Some((hi, i)) = m.upper {
        let level = &m.levels[i];
        let worst = &m.rows[level.worst_row];
        let values: Vec<String> = spec
            .conditions
            .iter()
            .zip(&level.worst_values)
            .map(|(cond, v)| format!("worst {} = {}", cond.statistic(), short(*v)))
            .collect();
        let _ = writeln!(
            w,
            "- **Upper bound s = {}**: {} of {} arms fail; the witness (arm {}, found by {}) has violation {} ({}).",
            short(hi),
            level.failing,
            level.monte_carlo + level.searched,
            worst.record.sample.index,
            worst.origin.name().replace('_', " "),
            short(level.worst_violation),
            values.join(", ")
        );
        match &c.witness {
            Some(Ok(p)) => {
                let rerun = match c.witness_rerun {
                    Some(v) if crate::montecarlo::margin::fails(v) => format!("rerun alone on the CPU in f64 it fails again (violation {})", short(v)),
                    Some(v) => format!("**rerun alone on the CPU in f64 it meets the spec (violation {})**: the search's backend and the CPU's f64 disagree on it", short(v)),
                    None => "it was not rerun".into(),
                };
                let _ = writeln!(
                    w,
                    "  Its parameters, disturbances and initial errors are in `{}`: `rled simulate {0}` reruns it; {rerun}.",
                    p.display()
                );
            }
            Some(Err(why)) => {
                let _ = writeln!(w, "  Its scenario could not be written: {why}.");
            }
            None => {}
        }
    }
    match &m.max_scale {
        (s, Some(why)) => {
            let _ = writeln!(w, "- The box cannot grow past s = {} ({why}).", short(*s));
        }
        (s, None) => {
            let _ = writeln!(w, "- The largest scale tried is s = {} (`--max-scale`).", short(*s));
        }
    }
    let _ = writeln!(w);
    if c.crossings.iter().any(Option::is_some) {
        let _ = writeln!(w, "## The theory beside it\n");
        for (cond, crossing) in spec.conditions.iter().zip(&c.crossings) {
            let Some(crossing) = crossing else { continue };
            let bound = if cond.statistic() == "e_tail_max" { "n√A_box/α" } else { "√A_box" };
            let text = match crossing {
                TheoryCrossing::At(s) => {
                    let found = m.lower.map_or(String::new(), |lo| {
                        format!(" The search finds the spec holding up to s = {}: the theory is conservative by {}× in box units.", short(lo), short(lo / s))
                    });
                    format!("the theorem's predicted bound {bound} (zero initial errors) equals the limit at s = {}: it certifies the spec up to that scale.{found}", short(*s))
                }
                TheoryCrossing::AboveEverywhere { at_smallest, smallest } => format!(
                    "the theorem's predicted bound {bound} is {} at s = {}, above the limit already: the theory certifies the spec at no scale (ε of the boundary layers keeps it up).",
                    short(*at_smallest),
                    short(*smallest)
                ),
                TheoryCrossing::BelowEverywhere { at_largest, largest } => format!(
                    "the theorem's predicted bound {bound} stays below the limit up to s = {} ({} there): the theory certifies the spec over every scale tried.",
                    short(*largest),
                    short(*at_largest)
                ),
            };
            let _ = writeln!(w, "- `{}`: {text}", cond.text());
        }
        let _ = writeln!(w);
    }
    let _ = writeln!(w, "## The box scales evaluated\n");
    let _ = writeln!(w, "In the order evaluated; each level is {} Monte Carlo arms (seed {}, the same random numbers at every scale) and a CMA-ES search of {} more (population {}) maximizing the spec's violation, the largest over its conditions of (value − limit)/|limit|.\n", c.budget, c.seed, c.budget, c.population);
    let stats: Vec<String> = spec.conditions.iter().map(|cond| format!("worst {}", cond.statistic())).collect();
    let _ = writeln!(w, "| s | arms | restarts | failing | worst violation | {} | meets the spec |", stats.join(" | "));
    let _ = writeln!(w, "|---|---|---|---|---|{}---|", "---|".repeat(stats.len()));
    for l in &m.levels {
        let values: Vec<String> = l.worst_values.iter().map(|v| short(*v)).collect();
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {} |",
            short(l.scale),
            l.monte_carlo + l.searched,
            l.restarts,
            l.failing,
            short(l.worst_violation),
            values.join(" | "),
            if l.passed() { "yes" } else { "no" }
        );
    }
    let _ = writeln!(w);
    for img in images {
        let name = img.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let _ = writeln!(w, "![{name}]({name})\n");
    }
    w
}

/// `margin.png`: for each condition, the worst value of its statistic
/// against the box scale, with the spec's limit and the bracket.
pub(crate) fn plot(m: &Margin, spec: &Spec, path: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let mut order: Vec<usize> = (0..m.levels.len()).collect();
    order.sort_by(|a, b| m.levels[*a].scale.total_cmp(&m.levels[*b].scale));
    let panels: Vec<Panel> = spec
        .conditions
        .iter()
        .enumerate()
        .map(|(k, cond)| {
            let points: Vec<(f64, f64)> =
                order.iter().map(|&i| (m.levels[i].scale, m.levels[i].worst_values[k])).filter(|p| p.1.is_finite()).collect();
            let positive = points.iter().all(|p| p.1 > 0.0) && cond.limit() > 0.0;
            let mut vlines = Vec::new();
            if let Some(lo) = m.lower {
                vlines.push((lo, format!("lower bound s = {}", short(lo))));
            }
            if let Some((hi, _)) = m.upper {
                vlines.push((hi, format!("upper bound s = {}", short(hi))));
            }
            Panel {
                title: format!("worst {} found, against the box scale", cond.statistic()),
                x_label: "box scale s".into(),
                y_label: format!("worst {}{}", cond.statistic(), if positive { " (log)" } else { "" }),
                series: vec![Series::new(
                    "worst arm found (Monte Carlo + CMA-ES)",
                    points.iter().map(|p| p.0).collect(),
                    points.iter().map(|p| p.1).collect(),
                    PALETTE[1],
                    Mark::LinePoints,
                )],
                log_y: positive,
                hlines: vec![(cond.limit(), format!("spec: {}", limit_text(cond)))],
                vlines,
                ..Default::default()
            }
        })
        .collect();
    render(path, 1000, 420 * panels.len() as u32, &panels)?;
    Ok(vec![path.to_path_buf()])
}

fn limit_text(cond: &Condition) -> String {
    match cond {
        Condition::Theorem => "ratio 1 (the theorem's bound)".into(),
        other => other.text(),
    }
}
