//! The per-arm results table of a sweep (model.md §9 columns plus `in_box`):
//! its schema, the conversion of [`ArmRecord`]s to Arrow batches, and reading
//! a results file back for `merge` and `report`.

use super::run_info::{ArmRange, RunInfo, RUN_KEY};
use super::sampling::ArmSample;
use super::sweep::{run_sweep, ArmRecord, BatchRunner, SweepSettings};
use crate::control::theory::Theory;
use crate::plant::PARAM_NAMES;
use crate::scenario::{DesignGrid, Sampling, Scenario};
use crate::sim::{ArmStats, Outcome, STATISTICS};
use crate::storage::io::{read_arrow_file, Checkpoint, IoError};
use arrow_array::{Array, ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt64Array};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicU64;
use std::sync::Arc;

type Getter = Box<dyn Fn(&ArmRecord) -> Option<f64> + Send + Sync>;

/// The layout of a results table: which disturbance harmonics it records,
/// and, for a design sweep, its designs.
pub struct ResultsLayout {
    /// Harmonics per joint of the torque disturbance T_L the table records.
    pub torque_harmonics: usize,
    /// Harmonics per joint of the voltage disturbance T_E the table records.
    pub voltage_harmonics: usize,
    /// The designs of a design sweep: a `design` column and a `d_<name>`
    /// column per varied parameter.
    design: Option<DesignGrid>,
    /// The sampled inputs, then the statistics.
    f64_columns: Vec<(String, Getter)>,
}

/// The names of the results columns that are not statistics (those are
/// `crate::sim::stats::STATISTIC_COLUMNS`), for the writer here and for the
/// readers: a reader that names a column by its constant stops compiling
/// when the column is renamed.
pub(crate) mod columns {
    pub(crate) const ARM: &str = "arm";
    pub(crate) const STATUS: &str = "status";
    pub(crate) const DESIGN: &str = "design";
    pub(crate) const BOUNDING_HELD: &str = "bounding_held";
    pub(crate) const IN_BOX: &str = "in_box";
    /// The prefix of a sampled plant parameter's column, `p_<name>`.
    pub(crate) const PARAM_PREFIX: &str = "p_";
    pub(crate) const M1: &str = "m1";
    pub(crate) const M2: &str = "m2";
    pub(crate) const LAMBDA1: &str = "lambda1";
    pub(crate) const LAMBDA2: &str = "lambda2";
    pub(crate) const LAMBDA3: &str = "lambda3";
    pub(crate) const LAMBDA: &str = "lambda";
    pub(crate) const A: &str = "A";
    pub(crate) const B: &str = "B";
    pub(crate) const R_ULT_PRED: &str = "r_ult_pred";
    pub(crate) const E_ULT_PRED: &str = "e_ult_pred";
    pub(crate) const R_ULT_TIGHT: &str = "r_ult_tight";
    pub(crate) const V_ULT_PRED: &str = "V_ult_pred";
    pub(crate) const R_RATIO: &str = "r_ratio";
    pub(crate) const E_RATIO: &str = "e_ratio";
    pub(crate) const V_RATIO: &str = "V_ratio";
}

fn theory(f: fn(&Theory) -> f64) -> Getter {
    Box::new(move |r| r.theory.as_ref().map(f))
}

impl ResultsLayout {
    /// The layout of a sweep of `scenario` (with its design grid, if any).
    pub fn for_scenario(scenario: &Scenario) -> Self {
        let sampling = scenario.sampling();
        let mut layout = Self::new(
            sampling.and_then(|s| s.torque).map_or(scenario.disturbance().torque.harmonics, |r| r.harmonics),
            sampling.and_then(|s| s.voltage).map_or(scenario.disturbance().voltage.harmonics, |r| r.harmonics),
        );
        layout.design = scenario.design().cloned();
        layout
    }

    /// The columns of a plain sweep with these disturbance harmonics (no design columns).
    pub fn new(torque_harmonics: usize, voltage_harmonics: usize) -> Self {
        let mut cols: Vec<(String, Getter)> = Vec::new();
        for (i, name) in PARAM_NAMES.iter().enumerate() {
            cols.push((format!("{}{name}", columns::PARAM_PREFIX), Box::new(move |r| Some(r.sample.arm.params.to_array()[i]))));
        }
        for (prefix, harmonics, voltage) in [("tl", torque_harmonics, false), ("te", voltage_harmonics, true)] {
            for j in 0..2 {
                for h in 0..harmonics {
                    let sig = move |r: &ArmRecord| {
                        let d = &r.sample.arm.disturbance;
                        if voltage {
                            d.voltage.joint[j]
                        } else {
                            d.torque.joint[j]
                        }
                    };
                    cols.push((format!("{prefix}{}_amp{h}", j + 1), Box::new(move |r| Some(sig(r).amp[h]))));
                    cols.push((format!("{prefix}{}_freq{h}", j + 1), Box::new(move |r| Some(sig(r).freq[h]))));
                    cols.push((format!("{prefix}{}_phase{h}", j + 1), Box::new(move |r| Some(sig(r).phase[h]))));
                }
            }
        }
        cols.push(("e0_1".into(), Box::new(|r| Some(r.sample.arm.e0.x))));
        cols.push(("e0_2".into(), Box::new(|r| Some(r.sample.arm.e0.y))));
        cols.push(("ed0_1".into(), Box::new(|r| Some(r.sample.arm.edot0.x))));
        cols.push(("ed0_2".into(), Box::new(|r| Some(r.sample.arm.edot0.y))));
        // The statistics table (crate::sim::stats), in its order; null where
        // the arm diverged or the controller has no such statistic (NaN).
        for (i, stat) in STATISTICS.iter().enumerate() {
            cols.push((stat.column.to_string(), Box::new(move |r| r.stats().map(|s| s.to_array()[i]).filter(|v| !v.is_nan()))));
        }
        Self { torque_harmonics, voltage_harmonics, design: None, f64_columns: cols }
    }

    /// How many of the f64 columns are sampled inputs (the statistics follow them).
    pub fn input_columns(&self) -> usize {
        self.f64_columns.len() - STATISTICS.len()
    }

    /// The names of the sampled-input columns, in order.
    pub fn input_names(&self) -> Vec<String> {
        self.f64_columns[..self.input_columns()].iter().map(|(n, _)| n.clone()).collect()
    }

    /// Sampled-input column `k` of a record.
    pub fn input_value(&self, k: usize, record: &ArmRecord) -> Option<f64> {
        (self.f64_columns[k].1)(record)
    }

    /// The theory columns (model.md §7) and the empirical-to-predicted ratios.
    fn theory_columns() -> Vec<(String, Getter)> {
        use columns::*;
        vec![
            (M1.into(), theory(|t| t.m1)),
            (M2.into(), theory(|t| t.m2)),
            (LAMBDA1.into(), theory(|t| t.lambda1)),
            (LAMBDA2.into(), theory(|t| t.lambda2)),
            (LAMBDA3.into(), theory(|t| t.lambda3)),
            (LAMBDA.into(), theory(|t| t.lambda)),
            (A.into(), theory(|t| t.a)),
            (B.into(), theory(|t| t.b)),
            (R_ULT_PRED.into(), theory(|t| t.r_ult_pred)),
            (E_ULT_PRED.into(), theory(|t| t.e_ult_pred)),
            (R_ULT_TIGHT.into(), theory(|t| t.r_ult_tight)),
            (V_ULT_PRED.into(), theory(|t| t.v_ult_pred)),
            (R_RATIO.into(), Box::new(|r| Some(r.stats()?.r_tail_max / r.theory?.r_ult_pred))),
            (E_RATIO.into(), Box::new(|r| Some(r.stats()?.e_tail_max / r.theory?.e_ult_pred))),
            (V_RATIO.into(), Box::new(|r| Some(r.stats()?.v_tail_max / r.theory?.v_ult_pred))),
        ]
    }

    /// The f64 statistic and theory columns, by name: what an objective of
    /// the worst-case search may be (model.md §13).
    pub fn objective_names() -> Vec<String> {
        let mut names: Vec<String> = STATISTICS.iter().map(|s| s.column.to_string()).collect();
        names.extend(Self::theory_columns().into_iter().map(|(n, _)| n));
        names
    }

    /// Column `name` of a record (one of [`ResultsLayout::objective_names`]):
    /// None for an unknown name, Some(None) where the value is null.
    pub fn value_of(&self, name: &str, record: &ArmRecord) -> Option<Option<f64>> {
        let theory = Self::theory_columns();
        let value = self.f64_columns.iter().chain(&theory).find(|(n, _)| n == name).map(|(_, g)| g(record));
        value
    }

    /// The Arrow schema: `arm`, `status`, the sampled inputs, the statistics,
    /// `bounding_held`, the theory, `in_box`.
    pub fn schema(&self, metadata: HashMap<String, String>) -> SchemaRef {
        let mut fields = vec![Field::new(columns::ARM, DataType::UInt64, false), Field::new(columns::STATUS, DataType::Utf8, false)];
        if let Some(grid) = &self.design {
            fields.push(Field::new(columns::DESIGN, DataType::UInt64, false));
            fields.extend(grid.params.iter().map(|p| Field::new(format!("d_{}", p.name()), DataType::Float64, false)));
        }
        fields.extend(self.f64_columns.iter().map(|(n, _)| Field::new(n, DataType::Float64, true)));
        fields.push(Field::new(columns::BOUNDING_HELD, DataType::Boolean, true));
        fields.extend(Self::theory_columns().iter().map(|(n, _)| Field::new(n, DataType::Float64, true)));
        fields.push(Field::new(columns::IN_BOX, DataType::Boolean, false));
        Arc::new(Schema::new_with_metadata(fields, metadata))
    }

    /// One Arrow batch from records.
    pub fn batch(&self, schema: &SchemaRef, records: &[ArmRecord]) -> Result<RecordBatch, arrow_schema::ArrowError> {
        let mut cols: Vec<ArrayRef> = vec![
            Arc::new(UInt64Array::from_iter_values(records.iter().map(|r| r.sample.index))),
            Arc::new(StringArray::from_iter_values(records.iter().map(|r| if r.stats().is_some() { "ok" } else { "diverged" }))),
        ];
        if let Some(grid) = &self.design {
            cols.push(Arc::new(UInt64Array::from_iter_values(records.iter().map(|r| r.design as u64))));
            for j in 0..grid.params.len() {
                cols.push(Arc::new(Float64Array::from_iter_values(records.iter().map(|r| grid.designs[r.design as usize][j]))));
            }
        }
        let f64_col = |g: &Getter| Arc::new(Float64Array::from_iter(records.iter().map(g))) as ArrayRef;
        cols.extend(self.f64_columns.iter().map(|(_, g)| f64_col(g)));
        cols.push(Arc::new(BooleanArray::from_iter(records.iter().map(|r| r.bounding_held()))));
        cols.extend(Self::theory_columns().iter().map(|(_, g)| f64_col(g)));
        cols.push(Arc::new(BooleanArray::from_iter(records.iter().map(|r| Some(r.sample.in_box)))));
        RecordBatch::try_new(schema.clone(), cols)
    }
}

impl ResultsLayout {
    /// The records of a batch this layout wrote for `samples`, read back (a
    /// resumed worst-case search replays what it stored): the statistics
    /// from their columns, the theory recomputed from the scenario. Only
    /// the step at which a diverged arm diverged is not in the file, so it
    /// reads back as step 0. The caller holds the records to the batch by
    /// writing them again and comparing ([`ResultsLayout::batch`]).
    pub fn records_from_batch(&self, batch: &RecordBatch, scenario: &Scenario, samples: &[ArmSample]) -> Result<Vec<ArmRecord>, String> {
        if batch.num_rows() != samples.len() {
            return Err(format!("a stored batch has {} rows where the run has {} arms", batch.num_rows(), samples.len()));
        }
        let arms = stored_column(batch, "arm")?.as_any().downcast_ref::<UInt64Array>().ok_or("its `arm` column is not u64")?;
        samples
            .iter()
            .zip(outcomes_of_batch(batch)?)
            .enumerate()
            .map(|(i, (sample, outcome))| {
                if arms.value(i) != sample.index {
                    return Err(format!("a stored row is arm {} where the run has arm {}", arms.value(i), sample.index));
                }
                Ok(ArmRecord { design: 0, sample: *sample, outcome, theory: scenario.arm_theory(&sample.arm) })
            })
            .collect()
    }
}

fn stored_column<'a>(batch: &'a RecordBatch, name: &str) -> Result<&'a ArrayRef, String> {
    batch.column_by_name(name).ok_or_else(|| format!("a stored batch has no column `{name}`"))
}

/// The outcome of each row of a batch of results (either arm kind's):
/// the statistics from their columns, a null (a NaN written) NaN again,
/// where its status is `ok`. Only the step at which a diverged arm
/// diverged is not in the file, so it reads back as step 0.
pub(crate) fn outcomes_of_batch(batch: &RecordBatch) -> Result<Vec<Outcome<ArmStats>>, String> {
    let status = stored_column(batch, "status")?.as_any().downcast_ref::<StringArray>().ok_or("its `status` column is not text")?;
    let stats: Vec<&Float64Array> = STATISTICS
        .iter()
        .map(|s| {
            stored_column(batch, s.column)?
                .as_any()
                .downcast_ref::<Float64Array>()
                .ok_or_else(|| format!("its `{}` column is not f64", s.column))
        })
        .collect::<Result<_, _>>()?;
    (0..batch.num_rows())
        .map(|i| match status.value(i) {
            "ok" => {
                let mut values = [f64::NAN; STATISTICS.len()];
                for (v, c) in values.iter_mut().zip(&stats) {
                    if c.is_valid(i) {
                        *v = c.value(i);
                    }
                }
                Ok(Outcome::Ok(ArmStats::from_array(values)))
            }
            "diverged" => Ok(Outcome::Diverged { step: 0 }),
            other => Err(format!("a stored row has status {other:?}")),
        })
        .collect()
}

/// A sweep that failed part-way.
#[derive(Debug)]
pub struct SweepFailure<E> {
    /// Why the sweep stopped.
    pub error: E,
    /// Where the completed batches are: `NAME.incomplete.arrow`, or the
    /// checkpoint where finishing that failed too; none when no batch had
    /// completed (then nothing is left behind).
    pub kept: Option<PathBuf>,
    /// Rows in the file at `kept` (0 when there is none).
    pub rows_kept: u64,
}

/// Runs a sweep ([`run_sweep`]) into its checkpoint, each batch durable on
/// disk once written, then shown to `observe`. On success the checkpoint
/// comes back unfinished: the caller adds the footer it computes
/// afterwards, then finishes it. If the run fails part-way (a lost GPU, a
/// full disk) the completed batches are neither lost nor taken for the
/// whole run: they are kept in `NAME.incomplete.arrow` (or, if even that
/// cannot be written, in the checkpoint), never under `NAME`, with
/// `metadata` and `rled.incomplete` (which arms are missing, and why).
#[allow(clippy::too_many_arguments)]
pub fn write_sweep<R, E>(
    scenarios: &[Scenario],
    sampling: &Sampling,
    settings: &SweepSettings,
    runner: &mut R,
    progress: &AtomicU64,
    layout: &ResultsLayout,
    schema: &SchemaRef,
    mut checkpoint: Checkpoint,
    metadata: &[(String, String)],
    mut observe: impl FnMut(&[ArmRecord]),
) -> Result<Checkpoint, SweepFailure<E>>
where
    R: BatchRunner,
    E: From<R::Error> + From<IoError> + std::fmt::Display,
{
    let path = checkpoint.path().to_path_buf();
    let result = run_sweep(scenarios, sampling, settings, runner, progress, |records| -> Result<(), E> {
        let batch = layout.batch(schema, records).map_err(|e| IoError::arrow(&path, e))?;
        checkpoint.write(&batch)?;
        observe(records);
        Ok(())
    });
    let Err(error) = result else { return Ok(checkpoint) };
    let range = settings.row_range();
    let rows = checkpoint.rows();
    let missing = ArmRange { first: range.start + rows, end: range.end };
    let mut footer = metadata.to_vec();
    footer.push((INCOMPLETE_KEY.to_string(), Incomplete { missing: vec![missing], reason: format!("{error:#}") }.to_json()));
    let kept = checkpoint.abandon(&footer);
    Err(SweepFailure { error, rows_kept: if kept.is_some() { rows } else { 0 }, kept })
}

/// Metadata key of a file that does not hold every arm of its range: why,
/// and which arms are missing ([`Incomplete`] as JSON).
pub(crate) const INCOMPLETE_KEY: &str = "rled.incomplete";

/// What a file that does not hold every arm of its range is missing.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Incomplete {
    /// The missing arms, as sorted disjoint ranges inside the file's `arm_range`.
    pub missing: Vec<ArmRange>,
    /// Why they are missing (the error that stopped the run, say).
    pub reason: String,
}

impl Incomplete {
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("an Incomplete is always JSON")
    }

    /// How many arms are missing.
    pub fn count(&self) -> u64 {
        self.missing.iter().map(|r| r.len()).sum()
    }
}

/// A trajectory's metadata key holding its run's statistics (JSON).
pub(crate) const STATS_KEY: &str = "rled.stats";

/// The `rled.stats` entry of a single run's trajectory: its statistics as a
/// sweep row would hold them (null where they do not exist), at full
/// precision.
pub(crate) fn stats_metadata(stats: &crate::sim::ArmStats) -> (String, String) {
    let values: serde_json::Map<String, serde_json::Value> = crate::sim::STATISTICS
        .iter()
        .zip(stats.to_array())
        .map(|(s, v)| (s.column.to_string(), serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, serde_json::Value::Number)))
        .collect();
    (STATS_KEY.to_string(), serde_json::Value::Object(values).to_string())
}

/// The Arrow type every column of a results file must have, by name.
pub(crate) fn column_type(name: &str) -> DataType {
    match name {
        // A worst-case search's file adds `origin`, `generation` and `restart`.
        "arm" | "design" | "generation" | "restart" => DataType::UInt64,
        "status" | "origin" => DataType::Utf8,
        "bounding_held" | "in_box" => DataType::Boolean,
        _ => DataType::Float64,
    }
}

/// A results file read back: batches, metadata, and columns by name.
pub struct ResultsFile {
    /// The Arrow schema of the file.
    pub schema: SchemaRef,
    /// Its record batches, in file order.
    pub batches: Vec<RecordBatch>,
    /// The schema's key–value metadata.
    pub metadata: HashMap<String, String>,
    /// The run behind the file, parsed from its `rled.run` metadata.
    pub run: RunInfo,
    incomplete: Option<Incomplete>,
}

impl ResultsFile {
    /// Reads a sweep results file, refusing files that are not ours or whose
    /// columns do not have the types rled writes.
    pub fn read(path: &Path) -> Result<ResultsFile, IoError> {
        let (schema, batches, metadata) = read_arrow_file(path)?;
        let run_text =
            metadata.get(RUN_KEY).ok_or_else(|| IoError::invalid(path, format!("not an rled results file (no `{RUN_KEY}` metadata)")))?;
        let run = RunInfo::from_json(run_text)
            .map_err(|e| IoError::invalid(path, format!("`{RUN_KEY}` metadata is not an rled run description: {e}")))?;
        if run.arm_range.is_none() || run.arms.is_none() {
            return Err(IoError::invalid(path, "not an rled sweep results file (its run has no arms)"));
        }
        for required in ["arm", "status", "e_tail_max", "in_box"] {
            if schema.field_with_name(required).is_err() {
                return Err(IoError::invalid(path, format!("results file lacks the column `{required}`")));
            }
        }
        for field in schema.fields() {
            let want = column_type(field.name());
            if field.data_type() != &want {
                return Err(IoError::invalid(
                    path,
                    format!("column `{}` is {}, not {want} as rled writes it", field.name(), field.data_type()),
                ));
            }
        }
        let incomplete = match metadata.get(INCOMPLETE_KEY) {
            None => None,
            Some(text) => Some(
                serde_json::from_str::<Incomplete>(text)
                    .map_err(|e| IoError::invalid(path, format!("`{INCOMPLETE_KEY}` metadata is not readable: {e}")))?,
            ),
        };
        Ok(ResultsFile { schema, batches, metadata, run, incomplete })
    }

    /// What the file is missing, if it is incomplete.
    pub fn incomplete(&self) -> Option<&Incomplete> {
        self.incomplete.as_ref()
    }

    /// The row index of each row: design·arms + arm (the arm, in a plain
    /// sweep). Shards, merges and checkpoints count these.
    pub fn row_ids(&self) -> Vec<u64> {
        let arms = self.u64_column("arm").unwrap_or_default();
        let per_design = self.run.arms.unwrap_or(0);
        match self.u64_column("design") {
            Some(d) => arms.iter().zip(d).map(|(a, d)| d * per_design + a).collect(),
            None => arms,
        }
    }

    /// Rows in all batches.
    pub fn rows(&self) -> usize {
        self.batches.iter().map(|b| b.num_rows()).sum()
    }

    /// A Float64 column as values with NaN for nulls.
    pub fn f64_column(&self, name: &str) -> Option<Vec<f64>> {
        let mut out = Vec::with_capacity(self.rows());
        for b in &self.batches {
            let a = b.column_by_name(name)?.as_any().downcast_ref::<Float64Array>()?;
            out.extend((0..a.len()).map(|i| if a.is_null(i) { f64::NAN } else { a.value(i) }));
        }
        Some(out)
    }

    /// A UInt64 column, or None if there is no such column of that type.
    pub fn u64_column(&self, name: &str) -> Option<Vec<u64>> {
        let mut out = Vec::with_capacity(self.rows());
        for b in &self.batches {
            let a = b.column_by_name(name)?.as_any().downcast_ref::<UInt64Array>()?;
            out.extend(a.values().iter().copied());
        }
        Some(out)
    }

    /// A Boolean column with its nulls, or None if there is no such column of that type.
    pub fn bool_column(&self, name: &str) -> Option<Vec<Option<bool>>> {
        let mut out = Vec::with_capacity(self.rows());
        for b in &self.batches {
            let a = b.column_by_name(name)?.as_any().downcast_ref::<BooleanArray>()?;
            out.extend(a.iter());
        }
        Some(out)
    }

    /// A Utf8 column with nulls as "", or None if there is no such column of that type.
    pub fn str_column(&self, name: &str) -> Option<Vec<String>> {
        let mut out = Vec::with_capacity(self.rows());
        for b in &self.batches {
            let a = b.column_by_name(name)?.as_any().downcast_ref::<StringArray>()?;
            out.extend(a.iter().map(|s| s.unwrap_or("").to_string()));
        }
        Some(out)
    }
}
