//! The step-size check of a sweep (`--check-dt K`, docs/sweeps.md): K rows
//! spread evenly over the sweep's (or the shard's) rows are rerun at dt and
//! at dt/2 on the sweep's own backend and precision, and the relative
//! change of each statistic the step size moves is held to its tolerance.
//! One table of those statistics ([`DT_CHECKED`]) serves both arm kinds —
//! the paper arm's sweep ([`check_dt`]) and an n-link arm's
//! ([`check_chain_dt`]) — the results file's `rled.check_dt` record, the
//! printed line and `rled report`'s reading of the record.

use super::chain::{ChainRunner, ChainSample, ChainSampler};
use super::sampling::{ArmSample, Sampler};
use super::sweep::{BatchRunner, SweepSettings};
use crate::scenario::chain::ChainScenario;
use crate::scenario::{Sampling, Scenario};
use crate::sim::{ArmStats, Precision};
use std::sync::atomic::AtomicU64;

/// Which tolerance a checked statistic is held to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum DtClass {
    /// Tail statistics of the mechanical error: integration error proper.
    Tail,
    /// The peak voltage: the maximum of the fast initial transient, sampled
    /// at step ends, moves by O(dt) in time even on a converged trajectory.
    Peak,
    /// Statistics of the current error η (V holds ½ηᵀLη): rounding is
    /// amplified there (docs/validation.md), but a step at the edge of
    /// RK4's stability for the electrical loop moves them by orders more.
    Amplified,
}

/// A statistic the check compares: its results column, its class, and its
/// value in an arm's statistics.
pub(crate) struct DtChecked {
    pub column: &'static str,
    pub class: DtClass,
    pub value: fn(&ArmStats) -> f64,
}

/// The statistics the check compares, in the order of [`DtCheck::change`].
pub(crate) const DT_CHECKED: [DtChecked; 5] = [
    DtChecked { column: "e_tail_max", class: DtClass::Tail, value: |s| s.e_tail_max },
    DtChecked { column: "r_tail_max", class: DtClass::Tail, value: |s| s.r_tail_max },
    DtChecked { column: "uE_abs_max", class: DtClass::Peak, value: |s| s.u_e_abs_max },
    DtChecked { column: "V_tail_max", class: DtClass::Amplified, value: |s| s.v_tail_max },
    DtChecked { column: "ratio_E_tail_max", class: DtClass::Amplified, value: |s| s.ratio_e_tail_max },
];

/// One rerun row: the relative change of each [`DT_CHECKED`] statistic
/// under dt → dt/2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct DtCheck {
    /// The design (0 in a plain sweep and in an n-link sweep) and the arm.
    pub design: u32,
    pub arm: u64,
    pub change: [f64; DT_CHECKED.len()],
    /// One of the two runs diverged and the other did not.
    pub divergence_differs: bool,
}

impl DtCheck {
    /// The row's changes from its statistics at dt (`coarse`) and at dt/2
    /// (`fine`), None where that run diverged.
    pub(crate) fn compare(design: u32, arm: u64, coarse: Option<&ArmStats>, fine: Option<&ArmStats>) -> DtCheck {
        match (coarse, fine) {
            (Some(a), Some(b)) => {
                DtCheck { design, arm, change: DT_CHECKED.map(|c| relative_change((c.value)(a), (c.value)(b))), divergence_differs: false }
            }
            (None, None) => DtCheck { design, arm, change: [0.0; DT_CHECKED.len()], divergence_differs: false },
            _ => DtCheck { design, arm, change: [f64::NAN; DT_CHECKED.len()], divergence_differs: true },
        }
    }

    /// Whether every statistic changed by at most its tolerance.
    pub(crate) fn converged(&self, tolerance: DtTolerance) -> bool {
        !self.divergence_differs && DT_CHECKED.iter().zip(self.change).all(|(c, x)| x <= tolerance.of(c.class))
    }
}

/// |a − b| / max(|a|, |b|); 0 where both are equal or both not a number
/// (a statistic the law does not have: V under the corrective law),
/// infinite where only one is, or where they differ and one is infinite.
fn relative_change(a: f64, b: f64) -> f64 {
    if a == b || (a.is_nan() && b.is_nan()) {
        0.0
    } else if a.is_nan() || b.is_nan() || a.is_infinite() || b.is_infinite() {
        f64::INFINITY
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

/// Relative changes above which `--check-dt` finds the run unconverged
/// (docs/sweeps.md, where they are measured).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct DtTolerance {
    pub tail: f64,
    pub peak: f64,
    pub amplified: f64,
}

impl DtTolerance {
    /// In f64; in f32 (error coordinates: the tail statistics keep about six
    /// digits, docs/validation.md) the tail tolerance is `rled validate`'s
    /// f32 one, 1e-4, and the amplified one ten times its f64 value.
    pub(crate) fn of_precision(precision: Precision) -> DtTolerance {
        match precision {
            Precision::F64 => DtTolerance { tail: 1e-5, peak: 5e-2, amplified: 1e-3 },
            Precision::F32 => DtTolerance { tail: 1e-4, peak: 5e-2, amplified: 1e-2 },
        }
    }

    pub(crate) fn of(self, class: DtClass) -> f64 {
        match class {
            DtClass::Tail => self.tail,
            DtClass::Peak => self.peak,
            DtClass::Amplified => self.amplified,
        }
    }
}

/// The largest change of each statistic over `checks`; infinite where a
/// row's divergence differed.
pub(crate) fn worst_changes(checks: &[DtCheck]) -> [f64; DT_CHECKED.len()] {
    checks.iter().fold([0.0; DT_CHECKED.len()], |mut w, c| {
        for (w, x) in w.iter_mut().zip(c.change) {
            *w = if c.divergence_differs { f64::INFINITY } else { w.max(x) };
        }
        w
    })
}

/// The rows `--check-dt K` reruns: K indices spread evenly over `range`.
pub(crate) fn dt_check_rows(range: std::ops::Range<u64>, k: u64) -> Vec<u64> {
    let n = range.end - range.start;
    let k = k.min(n);
    (0..k).map(|j| range.start + ((j as u128 * n as u128) / k as u128) as u64).collect()
}

/// The `rled.check_dt` metadata record: the tolerances and every row's changes.
pub(crate) fn dt_check_record(checks: &[DtCheck], tolerance: DtTolerance) -> (String, String) {
    let arms: Vec<serde_json::Value> = checks
        .iter()
        .map(|c| {
            let mut row = serde_json::Map::new();
            row.insert("design".into(), c.design.into());
            row.insert("arm".into(), c.arm.into());
            for (s, x) in DT_CHECKED.iter().zip(c.change) {
                row.insert(s.column.into(), x.into());
            }
            row.insert("divergence_differs".into(), c.divergence_differs.into());
            row.into()
        })
        .collect();
    let tolerance = serde_json::json!({"tail": tolerance.tail, "peak": tolerance.peak, "amplified": tolerance.amplified});
    (DT_CHECK_KEY.to_string(), serde_json::json!({"tolerance": tolerance, "arms": arms}).to_string())
}

/// The metadata key of the check's record.
pub(crate) const DT_CHECK_KEY: &str = "rled.check_dt";

/// The line a sweep prints after its check.
pub(crate) fn dt_check_line(checks: &[DtCheck], tolerance: DtTolerance, dt: f64) -> String {
    let worst = worst_changes(checks);
    let changes: Vec<String> =
        DT_CHECKED.iter().zip(worst).map(|(c, w)| format!("{} {w:.2e} (tolerance {:e})", c.column, tolerance.of(c.class))).collect();
    format!("step-size check: {} arms rerun at dt/2 = {} s; largest relative change: {}", checks.len(), dt / 2.0, changes.join(", "))
}

/// The warning for rows beyond tolerance, None where there are none.
pub(crate) fn unconverged_warning(checks: &[DtCheck], tolerance: DtTolerance, dt: f64) -> Option<String> {
    let designs = checks.iter().any(|c| c.design > 0);
    let failing: Vec<String> = checks.iter().filter(|c| !c.converged(tolerance)).map(|c| row_name(c.design, c.arm, designs)).collect();
    (!failing.is_empty()).then(|| unconverged_text(&failing, checks.len(), dt))
}

/// What a sweep says of `failing` rows of `rows` rechecked at dt/2, when it
/// ran the check and when a resumed file's record holds it.
pub(crate) fn unconverged_text(failing: &[String], rows: usize, dt: f64) -> String {
    format!(
        "halving dt changed the statistics of {} of the {rows} rechecked arms beyond tolerance ({}): the run is not converged in dt; try --dt {}",
        failing.len(),
        failing.join(", "),
        dt / 2.0
    )
}

/// A rerun row's name: its arm, and its design where the rows span more
/// than one (`designs`).
fn row_name(design: u32, arm: u64, designs: bool) -> String {
    if designs {
        format!("design {design} arm {arm}")
    } else {
        format!("arm {arm}")
    }
}

/// What `rled report` reads of a file's `rled.check_dt` record: the rows
/// beyond tolerance, with the statistic that moved most, and the number of
/// rows rerun. Statistics and tolerances the record lacks (files of older
/// versions) are not judged; a change stored as null (infinite: one of the
/// two runs lacked the statistic) is beyond tolerance.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct StoredDtCheck {
    pub rows: usize,
    /// (row, statistic, change, tolerance) for each failing row.
    pub failing: Vec<(String, &'static str, f64, f64)>,
}

impl StoredDtCheck {
    pub(crate) fn parse(text: &str) -> Option<StoredDtCheck> {
        let record: serde_json::Value = serde_json::from_str(text).ok()?;
        let tolerance = |c: DtClass| {
            let key = match c {
                DtClass::Tail => "tail",
                DtClass::Peak => "peak",
                DtClass::Amplified => "amplified",
            };
            record["tolerance"][key].as_f64()
        };
        let rows = record["arms"].as_array()?;
        let design_of = |row: &serde_json::Value| row["design"].as_u64().unwrap_or(0) as u32;
        let designs = rows.iter().any(|row| design_of(row) > 0);
        let mut failing = Vec::new();
        for row in rows {
            let name = row_name(design_of(row), row["arm"].as_u64().unwrap_or(0), designs);
            if row["divergence_differs"].as_bool() == Some(true) {
                failing.push((name, "status", f64::INFINITY, 0.0));
                continue;
            }
            // The statistic beyond its tolerance by the largest factor; a
            // change stored as null (infinite: one run lacked it) is beyond.
            let worst = DT_CHECKED
                .iter()
                .filter_map(|c| Some((c.column, row.get(c.column)?.as_f64().unwrap_or(f64::INFINITY), tolerance(c.class)?)))
                .filter(|(_, x, t)| x > t)
                .max_by(|a, b| (a.1 / a.2).total_cmp(&(b.1 / b.2)));
            if let Some((column, x, t)) = worst {
                failing.push((name, column, x, t));
            }
        }
        Some(StoredDtCheck { rows: rows.len(), failing })
    }
}

/// Reruns `rows` of a paper-arm sweep at dt and dt/2 with `runner` and
/// compares them, each under its design's scenario (`scenarios[d]`).
pub(crate) fn check_dt<R: BatchRunner, E: From<R::Error> + From<crate::scenario::ScenarioError>>(
    scenarios: &[Scenario],
    sampling: &Sampling,
    settings: &SweepSettings,
    rows: &[u64],
    runner: &mut R,
) -> Result<Vec<DtCheck>, E> {
    let progress = AtomicU64::new(0);
    let mut out = Vec::new();
    for (d, scenario) in scenarios.iter().enumerate() {
        // The design's own box (its box axes), the same random numbers.
        let sampler = Sampler::new(scenario, scenario.sampling().unwrap_or(sampling), settings.seed, settings.arms);
        let arms: Vec<u64> = rows.iter().filter(|r| **r / settings.arms == d as u64).map(|r| r % settings.arms).collect();
        if arms.is_empty() {
            continue;
        }
        // dt/2 doubles the steps, which may pass the step limit: an error, not a panic.
        let half = scenario.clone().with_overrides(Some(scenario.dt() / 2.0), None)?;
        let samples: Vec<ArmSample> = arms.iter().map(|&i| sampler.sample(i)).collect();
        let coarse = runner.run_batch(scenario, 0, &samples, &progress)?;
        let fine = runner.run_batch(&half, 0, &samples, &progress)?;
        out.extend(coarse.iter().zip(&fine).map(|(c, f)| DtCheck::compare(d as u32, c.sample.index, c.stats(), f.stats())));
    }
    Ok(out)
}

/// Reruns arms `rows` of the n-link sweep of `arms` arms of `s` with `seed`
/// at dt and dt/2 on `runner` and compares them.
pub(crate) fn check_chain_dt(
    s: &ChainScenario,
    seed: u64,
    arms: u64,
    rows: &[u64],
    runner: &mut dyn ChainRunner,
) -> Result<Vec<DtCheck>, String> {
    let sampling = s.sampling().ok_or_else(|| format!("scenario {} has no [sampling] table", s.name()))?;
    let half = s.clone().with_overrides(Some(s.dt() / 2.0), None).map_err(|e| format!("--check-dt: dt/2: {e}"))?;
    let sampler = ChainSampler::new(s, sampling, seed, arms);
    let samples: Vec<ChainSample> = rows.iter().map(|&i| sampler.sample(i)).collect();
    let progress = AtomicU64::new(0);
    let coarse = runner.run_samples(s, samples.clone(), &progress)?;
    let fine = runner.run_samples(&half, samples, &progress)?;
    Ok(coarse.iter().zip(&fine).map(|(c, f)| DtCheck::compare(0, c.sample.index, c.outcome.ok(), f.outcome.ok())).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(change: [f64; 5]) -> DtCheck {
        DtCheck { design: 0, arm: 3, change, divergence_differs: false }
    }

    #[test]
    fn each_statistic_is_held_to_its_own_class() {
        let t = DtTolerance::of_precision(Precision::F64);
        for (i, c) in DT_CHECKED.iter().enumerate() {
            let mut change = [0.0; 5];
            change[i] = t.of(c.class);
            assert!(check(change).converged(t), "{} at its tolerance", c.column);
            change[i] = t.of(c.class) * 1.01;
            assert!(!check(change).converged(t), "{} beyond its tolerance", c.column);
        }
    }

    #[test]
    fn a_statistic_the_law_lacks_is_no_change_and_one_run_lacking_it_is() {
        assert_eq!(relative_change(f64::NAN, f64::NAN), 0.0);
        assert_eq!(relative_change(1.0, f64::NAN), f64::INFINITY);
        assert_eq!(relative_change(2.0, 1.0), 0.5);
        // (∞ − 1)/∞ would be NaN, which a maximum drops: it is infinite.
        assert_eq!(relative_change(f64::INFINITY, 1.0), f64::INFINITY);
        assert_eq!(worst_changes(&[check([0.0, 0.0, relative_change(1.0, f64::INFINITY), 0.0, 0.0])])[2], f64::INFINITY);
    }

    #[test]
    fn the_record_read_back_names_the_failing_rows() {
        let t = DtTolerance::of_precision(Precision::F64);
        let checks = [
            check([0.0; 5]),
            DtCheck { arm: 7, change: [2e-5, 0.0, 0.0, 5e-1, 0.0], ..check([0.0; 5]) },
            DtCheck { design: 1, arm: 2, divergence_differs: true, ..check([f64::NAN; 5]) },
        ];
        let (key, text) = dt_check_record(&checks, t);
        assert_eq!(key, DT_CHECK_KEY);
        let stored = StoredDtCheck::parse(&text).unwrap();
        assert_eq!(stored.rows, 3);
        assert_eq!(stored.failing.len(), 2);
        // V_tail_max is 500× its tolerance, e_tail_max 2×: V is named.
        assert_eq!((stored.failing[0].0.as_str(), stored.failing[0].1), ("design 0 arm 7", "V_tail_max"));
        assert_eq!((stored.failing[1].0.as_str(), stored.failing[1].1), ("design 1 arm 2", "status"));
        assert!(unconverged_warning(&checks, t, 1e-5)
            .unwrap()
            .contains("2 of the 3 rechecked arms beyond tolerance (design 0 arm 7, design 1 arm 2)"));
        assert!(unconverged_warning(&checks[..1], t, 1e-5).is_none());
    }

    #[test]
    fn a_record_without_the_amplified_statistics_judges_the_others() {
        let old = r#"{"tolerance":{"tail":1e-5,"peak":0.05},"arms":[{"design":0,"arm":1,"e_tail_max":1e-7,"r_tail_max":1e-7,"uE_abs_max":1e-3,"divergence_differs":false},{"design":0,"arm":2,"e_tail_max":1e-3,"r_tail_max":1e-7,"uE_abs_max":1e-3,"divergence_differs":false}]}"#;
        let stored = StoredDtCheck::parse(old).unwrap();
        assert_eq!(stored.failing, vec![("arm 2".to_string(), "e_tail_max", 1e-3, 1e-5)]);
        // With the amplified tolerance but a row lacking V_tail_max: not
        // judged on it; a null (infinite) change is judged beyond.
        let partial = r#"{"tolerance":{"tail":1e-5,"peak":0.05,"amplified":1e-3},"arms":[{"design":0,"arm":1,"e_tail_max":0,"r_tail_max":0,"uE_abs_max":0,"ratio_E_tail_max":0},{"design":0,"arm":2,"e_tail_max":0,"r_tail_max":0,"uE_abs_max":0,"ratio_E_tail_max":null}]}"#;
        let stored = StoredDtCheck::parse(partial).unwrap();
        assert_eq!(stored.failing, vec![("arm 2".to_string(), "ratio_E_tail_max", f64::INFINITY, 1e-3)]);
    }
}
