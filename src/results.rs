//! The per-arm results table of a sweep (SPEC §9 columns plus `in_box`):
//! its schema, the conversion of [`ArmRecord`]s to Arrow batches, and reading
//! a results file back for `merge` and `report`.

use crate::io::{read_arrow_file, ArrowFileWriter, IoError};
use crate::model::PARAM_NAMES;
use crate::scenario::{Sampling, Scenario};
use crate::signal::JointSines;
use crate::sweep::{run_sweep, ArmRecord, BatchRunner, SweepSettings};
use arrow_array::{Array, ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt64Array};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicU64;
use std::sync::Arc;

/// Metadata key holding the fully resolved run as JSON.
pub const RUN_KEY: &str = "rled.run";

/// Number of harmonics a signal carries.
pub fn harmonic_count(s: &JointSines<f64>) -> usize {
    s.harmonics
}

type Getter = Box<dyn Fn(&ArmRecord) -> Option<f64> + Send + Sync>;

/// The layout of a results table: which disturbance harmonics it records.
pub struct ResultsLayout {
    pub torque_harmonics: usize,
    pub voltage_harmonics: usize,
    f64_columns: Vec<(String, Getter)>,
}

fn stat(f: fn(&crate::integration::ArmStats) -> f64) -> Getter {
    Box::new(move |r| r.stats().map(f).filter(|v| !v.is_nan()))
}

fn theory(f: fn(&crate::theory::Theory) -> f64) -> Getter {
    Box::new(move |r| r.theory.as_ref().map(f))
}

impl ResultsLayout {
    pub fn new(torque_harmonics: usize, voltage_harmonics: usize) -> Self {
        let mut cols: Vec<(String, Getter)> = Vec::new();
        for (i, name) in PARAM_NAMES.iter().enumerate() {
            cols.push((format!("p_{name}"), Box::new(move |r| Some(r.sample.arm.params.to_array()[i]))));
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
        cols.push(("r_tail_max".into(), stat(|s| s.r_tail_max)));
        cols.push(("e_tail_max".into(), stat(|s| s.e_tail_max)));
        cols.push(("edot_tail_max".into(), stat(|s| s.edot_tail_max)));
        cols.push(("e_tail_rms".into(), stat(|s| s.e_tail_rms)));
        cols.push(("uE_abs_max".into(), stat(|s| s.u_e_abs_max)));
        cols.push(("I_abs_max".into(), stat(|s| s.i_abs_max)));
        cols.push(("tau_abs_max".into(), stat(|s| s.tau_abs_max)));
        cols.push(("ratio_L_max".into(), stat(|s| s.ratio_l_max)));
        cols.push(("ratio_E_max".into(), stat(|s| s.ratio_e_max)));
        Self { torque_harmonics, voltage_harmonics, f64_columns: cols }
    }

    fn tail_columns() -> Vec<(String, Getter)> {
        let mut cols: Vec<(String, Getter)> = Vec::new();
        cols.push(("envelope_ratio_max".into(), stat(|s| s.envelope_ratio_max)));
        cols.push(("m1".into(), theory(|t| t.m1)));
        cols.push(("m2".into(), theory(|t| t.m2)));
        cols.push(("lambda1".into(), theory(|t| t.lambda1)));
        cols.push(("lambda2".into(), theory(|t| t.lambda2)));
        cols.push(("lambda3".into(), theory(|t| t.lambda3)));
        cols.push(("lambda".into(), theory(|t| t.lambda)));
        cols.push(("A".into(), theory(|t| t.a)));
        cols.push(("B".into(), theory(|t| t.b)));
        cols.push(("r_ult_pred".into(), theory(|t| t.r_ult_pred)));
        cols.push(("e_ult_pred".into(), theory(|t| t.e_ult_pred)));
        cols.push(("r_ult_tight".into(), theory(|t| t.r_ult_tight)));
        cols.push(("r_ratio".into(), Box::new(|r| Some(r.stats()?.r_tail_max / r.theory?.r_ult_pred))));
        cols.push(("e_ratio".into(), Box::new(|r| Some(r.stats()?.e_tail_max / r.theory?.e_ult_pred))));
        cols
    }

    /// The Arrow schema, in SPEC §9 order, with `in_box` last.
    pub fn schema(&self, metadata: HashMap<String, String>) -> SchemaRef {
        let mut fields = vec![Field::new("arm", DataType::UInt64, false), Field::new("status", DataType::Utf8, false)];
        fields.extend(self.f64_columns.iter().map(|(n, _)| Field::new(n, DataType::Float64, true)));
        fields.push(Field::new("bounding_held", DataType::Boolean, true));
        fields.extend(Self::tail_columns().iter().map(|(n, _)| Field::new(n, DataType::Float64, true)));
        fields.push(Field::new("in_box", DataType::Boolean, false));
        Arc::new(Schema::new_with_metadata(fields, metadata))
    }

    /// One Arrow batch from records.
    pub fn batch(&self, schema: &SchemaRef, records: &[ArmRecord]) -> Result<RecordBatch, arrow_schema::ArrowError> {
        let mut cols: Vec<ArrayRef> = vec![
            Arc::new(UInt64Array::from_iter_values(records.iter().map(|r| r.sample.index))),
            Arc::new(StringArray::from_iter_values(records.iter().map(|r| if r.stats().is_some() { "ok" } else { "diverged" }))),
        ];
        let f64_col = |g: &Getter| Arc::new(Float64Array::from_iter(records.iter().map(|r| g(r)))) as ArrayRef;
        cols.extend(self.f64_columns.iter().map(|(_, g)| f64_col(g)));
        cols.push(Arc::new(BooleanArray::from_iter(records.iter().map(|r| r.bounding_held()))));
        cols.extend(Self::tail_columns().iter().map(|(_, g)| f64_col(g)));
        cols.push(Arc::new(BooleanArray::from_iter(records.iter().map(|r| Some(r.sample.in_box)))));
        RecordBatch::try_new(schema.clone(), cols)
    }
}

/// A sweep that failed part-way.
#[derive(Debug)]
pub struct SweepFailure<E> {
    pub error: E,
    /// The file the completed batches were kept in: none when no batch had
    /// completed (or keeping them failed as well).
    pub kept: Option<PathBuf>,
    pub rows_kept: u64,
}

/// Runs a sweep ([`run_sweep`]) into a results file, each batch written as
/// it completes and then shown to `observe`. On success the writer comes back
/// unfinished: the caller adds the footer it computes afterwards, then
/// finishes it. If the run fails part-way (a lost GPU, a full disk) the
/// completed batches are neither lost nor taken for the whole run: they are
/// kept in `NAME.incomplete.arrow`, never under `NAME`, with `metadata` and
/// `rled.incomplete` (how many arms, from which, and the error) in its footer.
#[allow(clippy::too_many_arguments)]
pub fn write_sweep<R, E>(
    scenario: &Scenario,
    sampling: &Sampling,
    settings: &SweepSettings,
    runner: &mut R,
    progress: &AtomicU64,
    layout: &ResultsLayout,
    mut writer: ArrowFileWriter,
    metadata: &HashMap<String, String>,
    mut observe: impl FnMut(&[ArmRecord]),
) -> Result<ArrowFileWriter, SweepFailure<E>>
where
    R: BatchRunner,
    E: From<R::Error> + From<IoError> + std::fmt::Display,
{
    let schema = writer.schema().clone();
    let path = writer.path().to_path_buf();
    let mut rows = 0u64;
    let result = run_sweep(scenario, sampling, settings, runner, progress, |records| -> Result<(), E> {
        let batch = layout.batch(&schema, records).map_err(|e| IoError::arrow(&path, e))?;
        writer.write(&batch)?;
        rows += records.len() as u64;
        observe(records);
        Ok(())
    });
    let Err(error) = result else { return Ok(writer) };
    let kept = (rows > 0)
        .then(|| {
            let range = settings.shard.range(settings.arms);
            for (k, v) in metadata {
                writer.write_metadata(k, v);
            }
            let reason = format!("{rows} of {} arms, from arm {}: {error:#}", range.end - range.start, range.start);
            writer.write_metadata("rled.incomplete", &reason);
            writer.finish_as(&path.with_extension("incomplete.arrow")).ok()
        })
        .flatten();
    Err(SweepFailure { error, rows_kept: if kept.is_some() { rows } else { 0 }, kept })
}

/// A results file read back: batches, metadata, and columns by name.
pub struct ResultsFile {
    pub schema: SchemaRef,
    pub batches: Vec<RecordBatch>,
    pub metadata: HashMap<String, String>,
    pub run: serde_json::Value,
}

impl ResultsFile {
    /// Reads a sweep results file, refusing files that are not ours.
    pub fn read(path: &Path) -> Result<ResultsFile, IoError> {
        let (schema, batches, metadata) = read_arrow_file(path)?;
        let run_text = metadata
            .get(RUN_KEY)
            .ok_or_else(|| IoError::invalid(path, format!("not an rled sweep results file (no `{RUN_KEY}` metadata)")))?;
        let run: serde_json::Value =
            serde_json::from_str(run_text).map_err(|e| IoError::invalid(path, format!("`{RUN_KEY}` metadata is not valid JSON: {e}")))?;
        if run.get("command").and_then(|c| c.as_str()) != Some("sweep") {
            return Err(IoError::invalid(path, "not an rled sweep results file (it was not written by `rled sweep`)"));
        }
        for required in ["arm", "status", "e_tail_max", "in_box"] {
            if schema.field_with_name(required).is_err() {
                return Err(IoError::invalid(path, format!("results file lacks the column `{required}`")));
            }
        }
        Ok(ResultsFile { schema, batches, metadata, run })
    }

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

    pub fn u64_column(&self, name: &str) -> Option<Vec<u64>> {
        let mut out = Vec::with_capacity(self.rows());
        for b in &self.batches {
            let a = b.column_by_name(name)?.as_any().downcast_ref::<UInt64Array>()?;
            out.extend(a.values().iter().copied());
        }
        Some(out)
    }

    pub fn bool_column(&self, name: &str) -> Option<Vec<Option<bool>>> {
        let mut out = Vec::with_capacity(self.rows());
        for b in &self.batches {
            let a = b.column_by_name(name)?.as_any().downcast_ref::<BooleanArray>()?;
            out.extend(a.iter());
        }
        Some(out)
    }

    pub fn str_column(&self, name: &str) -> Option<Vec<String>> {
        let mut out = Vec::with_capacity(self.rows());
        for b in &self.batches {
            let a = b.column_by_name(name)?.as_any().downcast_ref::<StringArray>()?;
            out.extend(a.iter().map(|s| s.unwrap_or("").to_string()));
        }
        Some(out)
    }
}
