//! A sweep's row rerun alone (`rled simulate --from FILE --arm I`), of
//! either arm kind: what the file recorded for the arm, and the rerun's
//! comparison with it.

use super::output::{error, line};
use anyhow::Result;

/// A sweep's row, rerun: the arm and what the sweep recorded for it.
pub(super) struct SweepRow {
    pub(super) arm: u64,
    pub(super) design: Option<u64>,
    /// The row's e_tail_max (None where the file does not hold the row, or
    /// the arm diverged), and how it was computed.
    pub(super) e_tail_max: Option<f64>,
    /// Whether the file's row says the arm diverged.
    pub(super) diverged: bool,
    pub(super) computed_by: String,
    /// The largest relative difference of e_tail_max a CPU f64 rerun may
    /// show: 0 for a row computed on the CPU in f64 (the same arithmetic,
    /// bit for bit), 1e-9 for another backend's f64 (another order of
    /// operations), 1e-2 for f32 (its rounding over a whole run).
    pub(super) tolerance: f64,
}

/// The largest relative difference of e_tail_max a CPU f64 rerun of a row
/// computed on `backend` in `precision` may show ([`SweepRow::tolerance`]).
pub(super) fn rerun_tolerance(precision: &str, backend: &str) -> f64 {
    match (precision, backend) {
        ("f64", "cpu") => 0.0,
        ("f64", _) => 1e-9,
        _ => 1e-2,
    }
}

/// A rerun's statistics (None: it diverged) against the sweep's row it
/// reruns, said on stdout, a mismatch on stderr: whether they mismatch.
pub(super) fn compare_with_row(row: &SweepRow, now: Option<&crate::sim::ArmStats>) -> Result<bool> {
    let mut mismatch = false;
    let of = row.design.map_or(String::new(), |d| format!(" under design {d}"));
    match (row.e_tail_max, now) {
        (Some(then), Some(now)) => {
            let rel = if now.e_tail_max == then { 0.0 } else { ((now.e_tail_max - then) / then).abs() };
            line(&format!(
                "arm {}{of}: the sweep's row has e_tail_max = {then:e} ({}); this rerun (CPU f64) {:e}, relative difference {rel:.1e}",
                row.arm, row.computed_by, now.e_tail_max,
            ))?;
            if rel.is_nan() || rel > row.tolerance {
                mismatch = true;
                error(&format!(
                    "rled: arm {}{of}: the rerun does not match the sweep's row: e_tail_max differs by {rel:.1e} (relative), more than the {:e} a {} row allows; the file's row or its run record is not what this arm computes",
                    row.arm, row.tolerance, row.computed_by
                ));
            }
        }
        (None, Some(now)) if row.diverged => {
            mismatch = true;
            error(&format!(
                "rled: arm {}{of}: the sweep's row says the arm diverged, but this rerun (CPU f64) ran to the end (e_tail_max = {:e}): they do not match",
                row.arm, now.e_tail_max
            ));
        }
        (None, _) => line(&format!(
            "arm {}{of}: nothing to compare with (the file holds no finished row of it, or --dt/--t-end changed the run)",
            row.arm
        ))?,
        (Some(then), None) => {
            mismatch = true;
            error(&format!(
                "rled: arm {}{of}: the sweep's row has e_tail_max = {then:e}, but this rerun diverged: they do not match",
                row.arm
            ))
        }
    }
    Ok(mismatch)
}
