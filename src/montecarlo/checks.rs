//! What every reader of a results file checks beyond its checksums
//! (`crate::storage::integrity`): that its rows are exactly the arms its run
//! record (`rled.run`) says, in order, without duplicates; that every
//! status is one rled writes and every statistic a value it can take; and
//! that every row's sampled inputs are the ones its (seed, arm) resample
//! to. `merge`, `report`, `simulate --from`, `sweep --resume` and
//! `rled verify` run them; a file that fails one is refused, named, with
//! what is wrong.

use super::chain::{chain_input_columns, ChainSampler, InputColumn};
use super::results::{ResultsFile, ResultsLayout};
use super::run_info::{ArmRange, Command, RunInfo, RunScenario};
use super::sampling::Sampler;
use super::sweep::ArmRecord;
use crate::scenario::chain::ChainScenario;
use crate::scenario::{DesignGrid, Scenario};
use crate::sim::{Outcome, STATISTICS};
use arrow_array::{Array, BooleanArray, Float64Array, RecordBatch, StringArray, UInt64Array};
use std::path::Path;

/// Statistics that are state norms or maxima of absolute values: finite
/// and ≥ 0 in any arm that did not diverge. (The ratios to bounds may be
/// infinite where a bound is 0; all are ≥ 0.)
const FINITE: [&str; 7] = ["r_tail_max", "e_tail_max", "edot_tail_max", "e_tail_rms", "uE_abs_max", "I_abs_max", "tau_abs_max"];

/// The rows a file holds must be the arms of `range` without `missing`, in
/// order: none missing, none twice, none out of place.
pub(crate) fn check_rows(path: &Path, file: &ResultsFile, range: ArmRange, missing: &[ArmRange]) -> Result<(), String> {
    let arms = file.row_ids();
    let expected_count = range.len().saturating_sub(missing.iter().map(|m| m.len()).sum());
    let mut expected = (range.first..range.end).filter(|a| !missing.iter().any(|m| m.contains(*a)));
    for (row, &arm) in arms.iter().enumerate() {
        match expected.next() {
            Some(want) if want == arm => {}
            Some(want) => {
                return Err(format!(
                    "{}: row {row} holds arm {arm} where arm {want} belongs (counting rows design by design): the file does not hold exactly its {range}; it is damaged",
                    path.display()
                ))
            }
            None => return Err(format!("{}: row {row} holds arm {arm}, beyond its {range}; it is damaged", path.display())),
        }
    }
    if (arms.len() as u64) < expected_count {
        let want = expected.next().unwrap_or(range.end);
        let count = expected_count - arms.len() as u64;
        return Err(format!(
            "{}: {count} arms from arm {want} are missing, but the file does not say so (no `{}`): it is damaged",
            path.display(),
            super::results::INCOMPLETE_KEY
        ));
    }
    Ok(())
}

/// Every status is `ok` or `diverged`; a diverged row has no statistics;
/// an ok row's statistics are values they can take.
pub(crate) fn check_values(path: &Path, file: &ResultsFile) -> Result<(), String> {
    let mut row0 = 0;
    for (k, b) in file.batches.iter().enumerate() {
        check_batch_values(b).map_err(|(i, e)| format!("{}: batch {k}, row {} (arm {}): {e}", path.display(), row0 + i, arm_of(b, i)))?;
        row0 += b.num_rows();
    }
    Ok(())
}

/// [`check_values`] of one batch (a checkpoint's, on resume).
pub(crate) fn check_batch(b: &RecordBatch) -> Result<(), String> {
    check_batch_values(b).map_err(|(i, e)| format!("row {i} (arm {}): {e}", arm_of(b, i)))
}

fn arm_of(b: &RecordBatch, i: usize) -> String {
    b.column_by_name("arm")
        .and_then(|c| c.as_any().downcast_ref::<UInt64Array>())
        .filter(|a| i < a.len())
        .map_or("?".into(), |a| a.value(i).to_string())
}

fn check_batch_values(b: &RecordBatch) -> Result<(), (usize, String)> {
    let status = b.column_by_name("status").and_then(|c| c.as_any().downcast_ref::<StringArray>()).ok_or((0, "no status column".into()))?;
    let stats: Vec<(&str, &Float64Array)> =
        STATISTICS.iter().filter_map(|s| Some((s.column, b.column_by_name(s.column)?.as_any().downcast_ref::<Float64Array>()?))).collect();
    for i in 0..b.num_rows() {
        if status.is_null(i) {
            return Err((i, "its status is null".into()));
        }
        match status.value(i) {
            "ok" => {
                for (name, c) in &stats {
                    if c.is_null(i) {
                        continue;
                    }
                    let v = c.value(i);
                    let bad = v.is_nan() || v < 0.0 || (v.is_infinite() && FINITE.contains(name)) || (*name == "hyp_fraction" && v > 1.0);
                    if bad {
                        return Err((i, format!("`{name}` = {v}, which no arm that ran to the end can have: the file is damaged")));
                    }
                }
            }
            "diverged" => {
                if let Some((name, _)) = stats.iter().find(|(_, c)| c.is_valid(i)) {
                    return Err((i, format!("the arm diverged, yet it has a `{name}`: the file is damaged")));
                }
            }
            other => return Err((i, format!("its status is {other:?}, which rled never writes (ok or diverged): the file is damaged"))),
        }
    }
    Ok(())
}

/// Re-derives the sampled inputs of a sweep's rows from (seed, arm), for
/// either arm kind (one per file read: the size of its variants does not
/// matter).
#[allow(clippy::large_enum_variant)]
pub(crate) enum InputCheck {
    Paper(PaperInputCheck),
    Chain(ChainInputCheck),
}

impl InputCheck {
    /// The check for files of `run` (None for a run whose rows are not
    /// sampled by (seed, arm): a worst-case search's).
    pub(crate) fn new(run: &RunInfo) -> Result<Option<InputCheck>, String> {
        if run.command != Command::Sweep {
            return Ok(None);
        }
        let scenario = run.run_scenario().map_err(|e| format!("its run record's scenario does not load: {e}"))?;
        match scenario {
            RunScenario::Paper(s) => PaperInputCheck::new(run, s).map(|c| Some(InputCheck::Paper(c))),
            RunScenario::Chain(s) => ChainInputCheck::new(run, s).map(|c| Some(InputCheck::Chain(c))),
        }
    }

    /// Checks every row of `batch`: its inputs, `in_box` and design columns
    /// must be what its arm resamples to, bit for bit.
    pub(crate) fn check_batch(&self, batch: &RecordBatch) -> Result<(), String> {
        match self {
            InputCheck::Paper(c) => c.check_batch(batch),
            InputCheck::Chain(c) => c.check_batch(batch),
        }
    }
}

/// A value as a message shows it (`null` for none).
fn shown(v: Option<f64>) -> String {
    v.map_or("null".into(), |v| format!("{v:e}"))
}

/// [`InputCheck`] of an n-link arm's sweep: the inputs of
/// `super::chain::chain_input_columns`, resampled by `ChainSampler`.
pub(crate) struct ChainInputCheck {
    scenario: ChainScenario,
    seed: u64,
    arms: u64,
    columns: Vec<InputColumn>,
}

impl ChainInputCheck {
    fn new(run: &RunInfo, scenario: ChainScenario) -> Result<ChainInputCheck, String> {
        let sampling = scenario.sampling().ok_or("its scenario has no [sampling]")?;
        if let Some(m) = &run.method {
            if m != sampling.method.name() {
                return Err(format!("its run record says method {m:?}, but its scenario samples by {:?}", sampling.method.name()));
            }
        }
        let arms = run.arms.ok_or("its run record has no arm count")?;
        let seed = run.seed.unwrap_or(sampling.seed);
        let columns = chain_input_columns(&scenario);
        Ok(ChainInputCheck { scenario, seed, arms, columns })
    }

    fn check_batch(&self, batch: &RecordBatch) -> Result<(), String> {
        let sampling = self.scenario.sampling().ok_or("its scenario has no [sampling]")?;
        let sampler = ChainSampler::new(&self.scenario, sampling, self.seed, self.arms);
        let arms = batch.column_by_name("arm").and_then(|c| c.as_any().downcast_ref::<UInt64Array>()).ok_or("no `arm` column")?;
        let in_box = batch.column_by_name("in_box").and_then(|c| c.as_any().downcast_ref::<BooleanArray>());
        let cols: Vec<Option<&Float64Array>> =
            self.columns.iter().map(|(n, _)| batch.column_by_name(n).and_then(|c| c.as_any().downcast_ref::<Float64Array>())).collect();
        for i in 0..batch.num_rows() {
            let arm = arms.value(i);
            if arm >= self.arms {
                return Err(format!("row {i} is arm {arm}, beyond the sweep's {} arms", self.arms));
            }
            let sample = sampler.sample(arm);
            for ((name, get), col) in self.columns.iter().zip(&cols) {
                let want = get(&sample);
                let got = col.and_then(|c| c.is_valid(i).then(|| c.value(i)));
                if got.map(f64::to_bits) != Some(want.to_bits()) {
                    return Err(format!(
                        "row {i} (arm {arm}) has {name} = {}, but the arm resamples to {want:e}: the row's inputs are not its arm's",
                        shown(got)
                    ));
                }
            }
            check_in_box(in_box, i, arm, sample.in_box)?;
        }
        Ok(())
    }
}

/// [`InputCheck`] of the paper arm's sweep.
pub(crate) struct PaperInputCheck {
    /// Every design's scenario: each samples its arms in its own box.
    designs: Vec<Scenario>,
    seed: u64,
    arms: u64,
    grid: Option<DesignGrid>,
    layout: ResultsLayout,
    inputs: usize,
}

impl PaperInputCheck {
    fn new(run: &RunInfo, scenario: Scenario) -> Result<PaperInputCheck, String> {
        let grid = match &run.design {
            Some(info) => Some(info.grid().ok_or("its design grid names a parameter this rled does not know")?),
            None => None,
        };
        let scenario = scenario.with_grid(grid).map_err(|e| format!("its run record's scenario does not load: {e}"))?;
        let layout = ResultsLayout::for_scenario(&scenario);
        let grid = scenario.design().cloned();
        let designs = scenario.designs();
        let sampling = designs.first().ok_or("its scenario has no design")?.sampling().cloned().ok_or("its scenario has no [sampling]")?;
        if let Some(m) = &run.method {
            if m != sampling.method.name() {
                return Err(format!("its run record says method {m:?}, but its scenario samples by {:?}", sampling.method.name()));
            }
        }
        let arms = run.arms.ok_or("its run record has no arm count")?;
        let inputs = layout.input_columns();
        Ok(PaperInputCheck { seed: run.seed.unwrap_or(sampling.seed), designs, arms, grid, layout, inputs })
    }

    fn check_batch(&self, batch: &RecordBatch) -> Result<(), String> {
        let samplers: Vec<Sampler> =
            self.designs.iter().filter_map(|d| d.sampling().map(|sm| Sampler::new(d, sm, self.seed, self.arms))).collect();
        let u64_col = |n: &str| batch.column_by_name(n).and_then(|c| c.as_any().downcast_ref::<UInt64Array>());
        let arms = u64_col("arm").ok_or("no `arm` column")?;
        let designs = u64_col("design");
        let in_box = batch.column_by_name("in_box").and_then(|c| c.as_any().downcast_ref::<BooleanArray>());
        let names = self.layout.input_names();
        let cols: Vec<Option<&Float64Array>> =
            names.iter().map(|n| batch.column_by_name(n).and_then(|c| c.as_any().downcast_ref::<Float64Array>())).collect();
        for i in 0..batch.num_rows() {
            let arm = arms.value(i);
            if arm >= self.arms {
                return Err(format!("row {i} is arm {arm}, beyond the sweep's {} arms", self.arms));
            }
            let design = designs.map_or(0, |d| d.value(i));
            let sampler = samplers
                .get(design as usize)
                .ok_or_else(|| format!("row {i} is under design {design}, beyond the sweep's {}", samplers.len()))?;
            let sample = sampler.sample(arm);
            let record = ArmRecord { design: design as u32, sample, outcome: Outcome::Diverged { step: 0 }, theory: None };
            for (k, name) in names.iter().enumerate().take(self.inputs) {
                let want = self.layout.input_value(k, &record);
                let got = cols[k].map(|c| if c.is_null(i) { None } else { Some(c.value(i)) });
                if got.map(|g| g.map(f64::to_bits)) != Some(want.map(f64::to_bits)) {
                    return Err(format!(
                        "row {i} (arm {arm}) has {name} = {}, but the arm resamples to {}: the row's inputs are not its arm's",
                        got.flatten().map_or("null".into(), |v| format!("{v:e}")),
                        want.map_or("null".into(), |v| format!("{v:e}"))
                    ));
                }
            }
            check_in_box(in_box, i, arm, sample.in_box)?;
            if let Some(grid) = &self.grid {
                let d = grid
                    .designs
                    .get(design as usize)
                    .ok_or_else(|| format!("row {i} (arm {arm}) has design {design}, beyond the grid's {}", grid.designs.len()))?;
                for (j, p) in grid.params.iter().enumerate() {
                    let name = format!("d_{}", p.name());
                    let got = batch.column_by_name(&name).and_then(|c| c.as_any().downcast_ref::<Float64Array>()).map(|c| c.value(i));
                    if got.map(f64::to_bits) != Some(d[j].to_bits()) {
                        return Err(format!("row {i} (arm {arm}) has {name} = {got:?}, but its design {design} has {}", d[j]));
                    }
                }
            }
        }
        Ok(())
    }
}

/// The run record (`rled.run`) is one this rled can rerun and agrees with
/// the copies of its fields in the schema's metadata (`rled.dt`, …) and
/// with its own scenario: a field changed in one place is refused, where
/// it would change what a rerun computes.
pub(crate) fn check_run_record(file: &ResultsFile) -> Result<(), String> {
    let run = &file.run;
    if !matches!(run.precision.as_str(), "f64" | "f32") {
        return Err(format!("its run record's precision {:?} is neither f64 nor f32: it is damaged", run.precision));
    }
    let ours = env!("CARGO_PKG_VERSION");
    if run.version != ours {
        return Err(format!(
            "it was written by rled {}, this is rled {ours}: its rows cannot be checked or rerun here; regenerate it",
            run.version
        ));
    }
    let m = &file.metadata;
    let text = |key: &str, want: &str| match m.get(key) {
        Some(v) if v != want => Err(format!("its `{key}` is {v:?} where its run record says {want:?}: it is damaged")),
        _ => Ok(()),
    };
    text("rled.version", &run.version)?;
    text("rled.precision", &run.precision)?;
    text("rled.backend", &run.backend)?;
    text("rled.adapter", &run.adapter)?;
    if let Some(seed) = run.seed {
        text("rled.seed", &seed.to_string())?;
    }
    for (key, want) in [("rled.dt", run.dt), ("rled.t_end", run.t_end), ("rled.t_tail", run.t_tail)] {
        if let Some(v) = m.get(key) {
            if v.parse::<f64>().map(f64::to_bits) != Ok(want.to_bits()) {
                return Err(format!("its `{key}` is {v} where its run record says {want}: it is damaged"));
            }
        }
    }
    let scenario = run.run_scenario().map_err(|e| format!("its run record's scenario does not load: {e}"))?;
    // (The scenario's t_tail is rescaled with t_end, which may round.)
    if (scenario.t_tail() - run.t_tail).abs() > 1e-12 * run.t_end.abs() || !run.t_tail.is_finite() {
        return Err(format!("its run record says t_tail = {}, but its scenario gives {}: it is damaged", run.t_tail, scenario.t_tail()));
    }
    Ok(())
}

/// Everything a reader checks of a results file read by
/// [`ResultsFile::read`]: rows, values and (for a sweep) inputs.
pub(crate) fn check_file(path: &Path, file: &ResultsFile) -> Result<(), String> {
    crate::storage::integrity::guarded(|| check_file_unguarded(path, file))
        .unwrap_or_else(|p| Err(format!("{}: it is damaged: checking it failed ({p})", path.display())))
}

fn check_file_unguarded(path: &Path, file: &ResultsFile) -> Result<(), String> {
    if file.run.command == Command::Sweep {
        let range = file.run.arm_range.ok_or_else(|| format!("{}: its run record has no arm range", path.display()))?;
        let total = file.run.rows().unwrap_or(0);
        if range.first > range.end || range.end > total {
            return Err(format!("{}: its run record's {range} is not inside the sweep's {total} rows: it is damaged", path.display()));
        }
        let missing = file.incomplete().map_or_else(Vec::new, |i| i.missing.clone());
        check_rows(path, file, range, &missing)?;
    }
    check_run_record(file).map_err(|e| format!("{}: {e}", path.display()))?;
    check_values(path, file)?;
    if let Some(check) = InputCheck::new(&file.run).map_err(|e| format!("{}: {e}", path.display()))? {
        for (k, b) in file.batches.iter().enumerate() {
            check.check_batch(b).map_err(|e| format!("{}: batch {k}: {e}", path.display()))?;
        }
    }
    Ok(())
}

/// What `rled verify` finds in one file: a line saying what it holds, or
/// what is damaged (the path first in both).
pub fn verify(path: &Path) -> Result<String, String> {
    crate::storage::integrity::guarded(|| verify_unguarded(path))
        .unwrap_or_else(|p| Err(format!("{}: it is damaged: checking it failed ({p})", path.display())))
}

fn verify_unguarded(path: &Path) -> Result<String, String> {
    use crate::storage::io;
    let bytes = std::fs::metadata(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if !bytes.is_file() {
        return Err(format!("{}: not a regular file", path.display()));
    }
    let finished = {
        use std::io::{Read, Seek, SeekFrom};
        let mut f = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut tail = [0u8; 6];
        bytes.len() >= 6 && f.seek(SeekFrom::End(-6)).is_ok() && f.read_exact(&mut tail).is_ok() && &tail == b"ARROW1"
    };
    if finished {
        let (_, batches, metadata) = io::read_arrow_file(path).map_err(|e| e.to_string())?;
        let rows: usize = batches.iter().map(|b| b.num_rows()).sum();
        let run = metadata.get(super::run_info::RUN_KEY).and_then(|r| RunInfo::from_json(r).ok());
        let what = match run.as_ref().map(|r| (r.command, r.arms.is_some())) {
            Some((Command::Simulate, _)) => "a trajectory",
            Some((Command::Worst, true)) => "a worst-case search",
            Some((Command::Margin, true)) => "a robustness-margin search",
            Some((Command::Sweep, true)) => "a sweep",
            _ => "an Arrow file rled wrote",
        };
        if run.as_ref().is_some_and(|r| r.arms.is_some()) {
            let file = ResultsFile::read(path).map_err(|e| e.to_string())?;
            check_file(path, &file)?;
        }
        Ok(format!("{}: OK ({what}: {} batches, {rows} rows, every checksum and row checked)", path.display(), batches.len()))
    } else {
        // Only a checkpoint (`.NAME.partial`, growing batch by batch) ends
        // without a footer; any other file without one is cut or damaged.
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if !(name.starts_with('.') && name.ends_with(".partial")) {
            return Err(format!(
                "{}: not a complete Arrow IPC file (no ARROW1 at its end): it is truncated or damaged (only a checkpoint, .NAME.partial, ends without one)",
                path.display()
            ));
        }
        // A checkpoint: its complete batches.
        let batches = io::read_batches(path).map_err(|e| e.to_string())?;
        let run = batches.schema.metadata().get(super::run_info::RUN_KEY).and_then(|r| RunInfo::from_json(r).ok());
        let run = run.ok_or_else(|| format!("{}: not a checkpoint of an rled run (no readable `rled.run`)", path.display()))?;
        let inputs = InputCheck::new(&run).map_err(|e| format!("{}: {e}", path.display()))?;
        let per_design = run.arms.unwrap_or(0);
        let mut next = run.arm_range.map_or(0, |r| r.first);
        let (mut n, mut rows) = (0, 0);
        for (k, b) in batches.enumerate() {
            check_batch(&b).map_err(|e| format!("{}: batch {k}: {e}", path.display()))?;
            if let Some(c) = &inputs {
                c.check_batch(&b).map_err(|e| format!("{}: batch {k}: {e}", path.display()))?;
                let arms = b.column_by_name("arm").and_then(|c| c.as_any().downcast_ref::<UInt64Array>().cloned());
                let designs = b.column_by_name("design").and_then(|c| c.as_any().downcast_ref::<UInt64Array>().cloned());
                for i in 0..b.num_rows() {
                    let row = designs
                        .as_ref()
                        .map_or(0, |d| d.value(i))
                        .wrapping_mul(per_design)
                        .wrapping_add(arms.as_ref().map_or(0, |a| a.value(i)));
                    if row != next {
                        return Err(format!(
                            "{}: batch {k}, row {i} is row {row} of the sweep where row {next} belongs: it is damaged",
                            path.display()
                        ));
                    }
                    next += 1;
                }
            }
            n += 1;
            rows += b.num_rows();
        }
        Ok(format!("{}: OK (a checkpoint: {n} complete batches, {rows} rows, every checksum and row checked)", path.display()))
    }
}

/// Row `i` (arm `arm`)'s `in_box` against the resampled arm's (both arm
/// kinds); a file without the column passes.
fn check_in_box(column: Option<&BooleanArray>, i: usize, arm: u64, resampled: bool) -> Result<(), String> {
    match column {
        Some(b) if b.is_null(i) || b.value(i) != resampled => {
            Err(format!("row {i} (arm {arm}) has in_box = {:?}, but the arm resamples to {resampled}", b.is_valid(i).then(|| b.value(i))))
        }
        _ => Ok(()),
    }
}
