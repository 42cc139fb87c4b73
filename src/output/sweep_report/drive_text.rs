//! The report's section on the drive (model.md §14, docs/drive.md): what
//! its limits did per design, which arms the drive took out of Theorem
//! 3.1's hypotheses and why, and, over a design sweep of the drive, the
//! slowest and lowest-voltage drives that still meet a tail-error target.

use super::model::{DesignReport, SweepReport, Target};
use super::statistics::quantiles;
use super::text::short;
use crate::scenario::DesignParam;
use std::fmt::Write as _;

/// Why the drive took an arm out of Theorem 3.1's hypotheses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum DriveBreak {
    /// The bus or the current limit acted on the arm.
    Saturation,
    /// No limit acted: the held, delayed, quantized, noisy loop's error.
    Measurement,
}

impl SweepReport {
    /// Whether the run had a drive (in any design).
    pub(crate) fn has_drive(&self) -> bool {
        self.drives.iter().any(Option::is_some)
    }

    /// Whether the drive broke (47) on row `i`, and why: in steady state
    /// ‖w_E‖/ρ_E exceeds 1 with the drive's error counted and not without
    /// it, while ‖w_L‖/ρ_L holds — the ideal loop's hypotheses, broken by
    /// the drive alone (robust controller only).
    pub(crate) fn drive_break(&self, i: usize) -> Option<DriveBreak> {
        let s = self.stats();
        let bound = 1.0 + super::THEOREM_SLACK;
        let (with, without, link) = (s.ratio_e_tail_max.values[i], s.ratio_e_ideal_tail_max.values[i], s.ratio_l_tail_max.values[i]);
        if !(self.robust && with > bound && without <= bound && link <= bound) {
            return None;
        }
        let saturated = s.v_sat_fraction.values[i] > 0.0 || s.i_sat_fraction.values[i] > 0.0;
        Some(if saturated { DriveBreak::Saturation } else { DriveBreak::Measurement })
    }

    /// The fraction of a design's arms that meet the target.
    fn fraction_within(&self, target: &Target, d: &DesignReport) -> f64 {
        d.rows.iter().filter(|&&i| target.within[i]).count() as f64 / d.rows.len().max(1) as f64
    }

    /// The drive section of the report.
    pub(super) fn drive_section(&self, w: &mut String) {
        if !self.has_drive() {
            return;
        }
        let s = self.stats();
        let _ = writeln!(w, "## The drive\n");
        let described: Vec<String> = self.drives.iter().map(|d| d.as_ref().map_or("the ideal loop".into(), |d| d.describe())).collect();
        if described.iter().all(|d| *d == described[0]) {
            let _ = writeln!(w, "Between the law and the motor: {} (docs/drive.md).\n", described[0]);
        }
        let _ = writeln!(
            w,
            "| design | arms at the bus | time at the bus: median, max | arms at the current limit | peak applied \\|u_E\\| | max \\|u_applied − u_E\\| | (47) broken by saturation | by measurement and sampling |"
        );
        let _ = writeln!(w, "|---|---|---|---|---|---|---|---|");
        let (mut saturation, mut measurement) = (0, 0);
        for (k, d) in self.designs.iter().enumerate() {
            let v_sat = self.of(d, &s.v_sat_fraction);
            let i_sat = self.of(d, &s.i_sat_fraction);
            let count = |v: &[f64]| v.iter().filter(|x| **x > 0.0).count();
            let breaks: Vec<DriveBreak> = d.rows.iter().filter_map(|&i| self.drive_break(i)).collect();
            let (sat, meas) = (
                breaks.iter().filter(|b| **b == DriveBreak::Saturation).count(),
                breaks.iter().filter(|b| **b == DriveBreak::Measurement).count(),
            );
            saturation += sat;
            measurement += meas;
            let q = quantiles(&v_sat);
            let peak = |c| quantiles(&self.of(d, c)).map_or("–".into(), |v| format!("{:.3e}", v[4]));
            let theorem = |n: usize| if self.robust { n.to_string() } else { "–".into() };
            let label = if self.designs.len() > 1 { format!("{k}: {}", self.label(d)) } else { described[k].clone() };
            let _ = writeln!(
                w,
                "| {label} | {} of {} | {} | {} | {} | {} | {} | {} |",
                count(&v_sat),
                d.rows.len(),
                q.map_or("–".into(), |v| format!("{:.1}%, {:.1}%", 100.0 * v[1], 100.0 * v[4])),
                count(&i_sat),
                peak(&s.u_e_abs_max),
                peak(&s.drive_error_max),
                theorem(sat),
                theorem(meas),
            );
        }
        let _ = writeln!(w);
        if self.robust {
            let _ = writeln!(
                w,
                "The drive applies u_applied where the law asks for u_E: to the loop it is a voltage disturbance d = u_applied − u_E, which w_E carries (model.md §14), so (47) and the bounds of Theorem 3.1 are checked on the loop as it runs. Where d breaks (47) in steady state — ‖w_E‖/ρ_E above 1 with it and not without it, ‖w_L‖/ρ_L holding — **Theorem 3.1 does not apply to that arm**: its hypotheses are the drive's casualty, not the theorem's. {saturation} arms are out by saturation (the bus or the current limit acted), {measurement} by measurement and sampling error alone. Neither is counted as a violation.\n"
            );
        }
    }

    /// The fraction of arms within the target per design, and over a
    /// design sweep of the drive the slowest, lowest-voltage drives that
    /// meet it at every arm.
    pub(super) fn target_section(&self, w: &mut String) {
        let Some(target) = &self.target else { return };
        let _ = writeln!(w, "### Against the target {}\n", target.text);
        let s = self.stats();
        let _ = writeln!(w, "| design | within the target | worst {} | time at the bus: max |", s.e_tail_max.name);
        let _ = writeln!(w, "|---|---|---|---|");
        let mut meeting = Vec::new();
        for (k, d) in self.designs.iter().enumerate() {
            let fraction = self.fraction_within(target, d);
            if fraction == 1.0 {
                meeting.push(k);
            }
            let worst = |c| quantiles(&self.of(d, c)).map_or("–".into(), |v| format!("{:.3e}", v[4]));
            let time = quantiles(&self.of(d, &s.v_sat_fraction)).map_or("–".into(), |v| format!("{:.1}%", 100.0 * v[4]));
            let mark = if fraction == 1.0 { " ✓" } else { "" };
            let _ = writeln!(w, "| {k}: {} | {:.1}%{mark} | {} | {time} |", self.label(d), 100.0 * fraction, worst(&s.e_tail_max));
        }
        let _ = writeln!(w);
        for (axis, unit) in [(DesignParam::SampleHz, "Hz"), (DesignParam::VMax, "V")] {
            let name = axis.name();
            let Some(j) = self.design_params.iter().position(|p| p == name) else { continue };
            let others: Vec<usize> = (0..self.design_params.len()).filter(|&i| i != j).collect();
            let value = |k: usize| self.designs[k].values[j].1;
            match meeting.iter().copied().min_by(|a, b| value(*a).total_cmp(&value(*b))) {
                Some(k) => {
                    let at: Vec<String> =
                        others.iter().map(|&i| format!("{} = {}", self.design_params[i], short(self.designs[k].values[i].1))).collect();
                    let at = if at.is_empty() { String::new() } else { format!(" (at {})", at.join(", ")) };
                    let _ = writeln!(
                        w,
                        "- The smallest `{name}` at which every arm meets the target: **{} {unit}**{at}, design {k}.",
                        short(value(k))
                    );
                }
                None => {
                    let _ = writeln!(w, "- No design meets the target at every arm: no `{name}` in this sweep is enough.");
                }
            }
        }
        let _ = writeln!(w);
    }
}
