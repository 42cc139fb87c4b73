//! n-link arms: the scenario's single arm recorded, and Monte Carlo sweeps
//! over the box of the parameter table (`plant::chain::params`), each arm's
//! Theorem 3.1 (or 2.1) from its own bounds (`plant::chain::bounds`) beside
//! its statistics, in a results file of their own (`docs/results.md`,
//! "n-link results").
//!
//! Arm i's parameters, disturbances and initial errors are a function of
//! (seed, i) alone, drawn from the same Philox streams as the paper arm's
//! sweeps (`super::sampling`), at draw numbers of their own.

use super::results::columns as names;
use super::results::{outcomes_of_batch, Incomplete, SweepFailure, INCOMPLETE_KEY};
use super::run_info::ArmRange;
use super::sampling::{lerp, log_lerp, permute_index, signal_from, ArmStream};
use crate::control::theory::Theory;
use crate::numeric::SimdPath;
use crate::plant::chain::params::{chain_columns, spec_with, ChainValues, N_CHAIN_PARAMS};
use crate::plant::chain::{ArmSpec, MAX_JOINTS};
use crate::plant::{Chain, Disturbance, MAX_HARMONICS};
use crate::scenario::chain::{ArmTheorem, ChainSampling, ChainScenario};
use crate::scenario::SamplingMethod;
use crate::sim::trajectory::{record, Recording};
use crate::sim::{chunk_width, run_group_f64, Arm, ArmStats, Outcome, Precision, STATISTICS};
use crate::storage::io::{Checkpoint, IoError};
use arrow_array::{Array, ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt64Array};
use arrow_schema::{ArrowError, DataType, Field, Schema, SchemaRef};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Draw numbers of an n-link arm's sweep: its parameters (joint-major, one
/// block of [`N_CHAIN_PARAMS`] per joint), disturbances and initial errors,
/// each block far from the others and from the paper arm's.
const DRAW_CHAIN_PARAMS: u32 = 1 << 20;
const DRAW_CHAIN_TORQUE: u32 = 2 << 20;
const DRAW_CHAIN_VOLTAGE: u32 = 3 << 20;
const DRAW_CHAIN_INITIAL: u32 = 4 << 20;
/// Per-parameter permutation streams of the Latin hypercube.
const DRAW_CHAIN_LHS: u32 = 5 << 20;

/// One sampled n-link arm.
#[derive(Clone, Debug)]
pub(crate) struct ChainSample {
    pub index: u64,
    /// Every joint's value of every row of the parameter table.
    pub values: ChainValues,
    /// The arm those values make.
    pub spec: ArmSpec,
    pub arm: Arm<f64, Chain>,
    /// Whether every value lies in the design box.
    pub in_box: bool,
}

/// Draws arm `index` of a sweep of an n-link scenario.
pub(crate) struct ChainSampler<'a> {
    scenario: &'a ChainScenario,
    sampling: &'a ChainSampling,
    seed: u64,
    arms: u64,
}

impl<'a> ChainSampler<'a> {
    /// `arms` matters only to the Latin hypercube (its strata).
    pub(crate) fn new(scenario: &'a ChainScenario, sampling: &'a ChainSampling, seed: u64, arms: u64) -> Self {
        Self { scenario, sampling, seed, arms }
    }

    pub(crate) fn sample(&self, index: u64) -> ChainSample {
        let s = ArmStream::new(self.seed, index);
        let n = self.scenario.joints();
        let mut values = vec![[0.0; N_CHAIN_PARAMS]; n];
        for (j, rows) in self.sampling.ranges.iter().enumerate() {
            for (i, range) in rows.iter().enumerate() {
                let draw = (j * N_CHAIN_PARAMS + i) as u32;
                let u = s.uniform(DRAW_CHAIN_PARAMS + draw);
                values[j][i] = match self.sampling.method {
                    SamplingMethod::Uniform => lerp(*range, u),
                    SamplingMethod::LogUniform => log_lerp(*range, u),
                    SamplingMethod::LatinHypercube => {
                        let stratum = permute_index(index % self.arms, self.arms, self.seed, DRAW_CHAIN_LHS + draw);
                        lerp(*range, (stratum as f64 + u) / self.arms as f64)
                    }
                    SamplingMethod::Corners => range[0],
                };
            }
        }
        if self.sampling.method == SamplingMethod::Corners {
            // Vertex `index mod 2^k`: bit b of it selects the upper end of
            // the b-th varied value, joint by joint (as the paper arm's).
            let varied = self.sampling.varied();
            let vertex = index % 1u64.checked_shl(varied.len() as u32).unwrap_or(u64::MAX);
            for (b, (j, i)) in varied.into_iter().enumerate() {
                let range = self.sampling.ranges[j][i];
                values[j][i] = if vertex >> b & 1 == 1 { range[1] } else { range[0] };
            }
        }
        let sc = self.scenario;
        let signal = |ranges: &Option<crate::scenario::SignalRanges>, base: u32, fixed| match ranges {
            Some(r) => signal_from::<Chain>(r, n, |offset, range| lerp(range, s.uniform(base + offset as u32))),
            None => fixed,
        };
        let torque = signal(&self.sampling.torque, DRAW_CHAIN_TORQUE, sc.disturbance().torque);
        let voltage = signal(&self.sampling.voltage, DRAW_CHAIN_VOLTAGE, sc.disturbance().voltage);
        let pick = |range: Option<[f64; 2]>, fixed: &[f64], base: u32| -> Vec<f64> {
            match range {
                Some(r) => (0..n).map(|j| lerp(r, s.uniform(base + j as u32))).collect(),
                None => fixed.to_vec(),
            }
        };
        let e0 = pick(self.sampling.e0, sc.e0(), DRAW_CHAIN_INITIAL);
        let edot0 = pick(self.sampling.edot0, sc.edot0(), DRAW_CHAIN_INITIAL + MAX_JOINTS as u32);
        let mut sample = ChainSample::new(sc, index, values, Disturbance { torque, voltage }, &e0, &edot0);
        sample.arm.stream = (self.seed, index);
        sample
    }
}

impl ChainSample {
    /// Arm `index` of scenario `s` with these values, disturbances and
    /// initial errors.
    pub(crate) fn new(
        s: &ChainScenario,
        index: u64,
        values: ChainValues,
        disturbance: Disturbance<f64, Chain>,
        e0: &[f64],
        edot0: &[f64],
    ) -> ChainSample {
        let spec = spec_with(s.nominal(), &values);
        let arm = s.arm_for(&spec, disturbance, e0, edot0);
        let in_box = s.in_design_box(&values);
        ChainSample { index, values, spec, arm, in_box }
    }
}

/// The single arm of an n-link scenario, recorded.
pub struct ChainRun {
    /// The arm that ran.
    pub spec: ArmSpec,
    /// Its saved rows.
    pub recording: Recording<Chain>,
    /// Its statistics, or where it diverged.
    pub outcome: Outcome<ArmStats>,
    /// The arm's bounds and theorem.
    pub theorem: ArmTheorem,
    /// The designer's prediction from the box (robust only).
    pub box_theory: Option<Theory>,
    /// Whether the controller's model is the arm exactly (Theorem 2.1's
    /// hypothesis).
    pub exact_model: bool,
}

impl ChainRun {
    /// Theorem 2.1 on the saved rows: the largest ‖r(t)‖ / (√B e^{−λt/2})
    /// over t > 0, B = (λ2/λ1)‖x(0)‖² (A = 0: ε = 0). None where the
    /// theorem does not apply (robust law, inexact model, no m1 bound, a
    /// diverged run) or x(0) = 0 (then r ≡ 0 is its whole claim).
    pub fn theorem_2_1_ratio(&self) -> Option<f64> {
        let th = self.theorem.theory.filter(|_| self.exact_model && self.outcome.ok().is_some())?;
        (th.b > 0.0).then(|| {
            let (t, r) = (self.recording.column("t"), self.recording.column("r_norm"));
            t.iter().zip(r).filter(|(t, _)| **t > 0.0).map(|(t, r)| r / th.envelope_r(*t)).fold(0.0, f64::max)
        })
    }
}

/// Runs the scenario's single arm in f64, saving every `save_every`-th step.
pub fn simulate_chain_single(s: &ChainScenario, save_every: u64) -> ChainRun {
    let (spec, arm) = s.single_arm();
    let theorem = s.theorem(&spec, s.initial_x_norm(&arm));
    let envelope = if s.kind() == crate::scenario::ControllerKind::Robust { theorem.theory } else { None };
    let run = record(&s.controller_for(&arm), &arm, s.joints(), &s.integration(), envelope, save_every);
    let exact_model = s.exact_model(&spec, &arm.disturbance);
    ChainRun { spec, recording: run.recording, outcome: run.outcome, theorem, box_theory: s.box_theory(), exact_model }
}

/// One arm of a sweep: its sample, outcome and theorem.
#[derive(Clone, Debug)]
pub(crate) struct ChainRecord {
    pub sample: ChainSample,
    pub outcome: Outcome<ArmStats>,
    pub theorem: ArmTheorem,
}

impl ChainRecord {
    /// Bounding condition (47) held along the whole run (robust, not
    /// diverged), as the paper arm's results say it.
    pub(crate) fn bounding_held(&self) -> Option<bool> {
        let s = self.outcome.ok()?;
        self.theorem.theory.is_some().then_some(s.ratio_l_max <= 1.0 && s.ratio_e_max <= 1.0)
    }
}

/// Runs arms `range` of the sweep of `arms` arms of `s` (all of them, or a
/// shard's) on the CPU, in lane groups of `path` on the current rayon pool;
/// `progress` counts finished arms. Arm i is a function of (seed, i) alone.
pub(crate) fn run_chain_sweep(
    s: &ChainScenario,
    seed: u64,
    arms: u64,
    range: std::ops::Range<u64>,
    path: SimdPath,
    progress: &AtomicU64,
) -> Vec<ChainRecord> {
    let sampling = s.sampling().expect("a sweep scenario");
    let sampler = ChainSampler::new(s, sampling, seed, arms);
    let integ = s.integration();
    let width = chunk_width(Precision::F64, path) as u64;
    let chunks: Vec<(u64, u64)> =
        (range.start..range.end).step_by(width as usize).map(|start| (start, (start + width).min(range.end))).collect();
    chunks
        .into_par_iter()
        .flat_map_iter(|(start, end)| {
            crate::sim::cancel::check();
            let records = run_chain_group(s, (start..end).map(|i| sampler.sample(i)).collect(), &integ, path);
            progress.fetch_add(end - start, Ordering::Relaxed);
            records
        })
        .collect()
}

/// Arms `range` of the sweep of `arms` arms of `s` (all of them, or a
/// shard's) after the `checkpoint`'s rows (a resumed run's), in batches of
/// `batch_size` arms on `runner`, each batch durable in the checkpoint once
/// computed and then shown to `observe`: an interrupted or failed run keeps
/// what it finished, and `--resume` continues from it. On success the
/// checkpoint comes back unfinished, for the caller's footer. On failure (a
/// write error, a backend's failure, or the batch that `RLED_FAULT=batch@N` loses) the
/// completed batches are finished as `NAME.incomplete.arrow`, with
/// `metadata` and what is missing (`super::results::write_sweep`'s rule).
#[allow(clippy::too_many_arguments)]
pub(crate) fn write_chain_sweep(
    s: &ChainScenario,
    seed: u64,
    arms: u64,
    range: std::ops::Range<u64>,
    batch_size: u64,
    runner: &mut dyn ChainRunner,
    progress: &AtomicU64,
    schema: &SchemaRef,
    mut checkpoint: Checkpoint,
    metadata: &[(String, String)],
    mut observe: impl FnMut(&[ChainRecord]),
) -> Result<Checkpoint, SweepFailure<String>> {
    let lost = super::fault::lost_batch();
    let first = range.start + checkpoint.rows();
    let mut result = Ok(());
    for (batch, start) in (first..range.end).step_by(batch_size.max(1) as usize).enumerate() {
        let end = (start + batch_size).min(range.end);
        if lost == Some(batch) {
            result = Err(format!("batch {batch} (arms {start}..{end}) failed: the backend was lost (injected by RLED_FAULT)"));
            break;
        }
        let records = match runner.run_range(s, seed, arms, start..end, progress) {
            Ok(r) => r,
            Err(e) => {
                result = Err(e);
                break;
            }
        };
        let written =
            chain_results_batch(schema, s, &records).map_err(|e| IoError::arrow(checkpoint.path(), e)).and_then(|b| checkpoint.write(&b));
        if let Err(e) = written {
            result = Err(e.to_string());
            break;
        }
        observe(&records);
    }
    let Err(error) = result else { return Ok(checkpoint) };
    let rows = checkpoint.rows();
    let missing = ArmRange { first: range.start + rows, end: range.end };
    let mut footer = metadata.to_vec();
    footer.push((INCOMPLETE_KEY.to_string(), Incomplete { missing: vec![missing], reason: error.clone() }.to_json()));
    let kept = checkpoint.abandon(&footer);
    Err(SweepFailure { error, rows_kept: if kept.is_some() { rows } else { 0 }, kept })
}

/// Runs `samples` of `s` (at most one lane group of `path`) into records.
fn run_chain_group(s: &ChainScenario, samples: Vec<ChainSample>, integ: &crate::sim::Integration, path: SimdPath) -> Vec<ChainRecord> {
    let controllers: Vec<_> = samples.iter().map(|x| s.controller_for(&x.arm)).collect();
    let arms: Vec<_> = samples.iter().map(|x| x.arm).collect();
    let theorems: Vec<ArmTheorem> = samples.iter().map(|x| s.theorem(&x.spec, s.initial_x_norm(&x.arm))).collect();
    let outcomes = run_group_f64(path, &controllers, &arms, integ, &envelopes(s, &theorems));
    chain_records(samples, outcomes, theorems)
}

/// Each arm's Theorem 3.1 envelope for the step loop: its theorem's
/// constants under the robust law, none under the corrective one.
pub(crate) fn envelopes(s: &ChainScenario, theorems: &[ArmTheorem]) -> Vec<Option<Theory>> {
    let robust = s.kind() == crate::scenario::ControllerKind::Robust;
    theorems.iter().map(|t| if robust { t.theory } else { None }).collect()
}

/// The records of `samples` from their outcomes and theorems, in order.
pub(crate) fn chain_records(samples: Vec<ChainSample>, outcomes: Vec<Outcome<ArmStats>>, theorems: Vec<ArmTheorem>) -> Vec<ChainRecord> {
    samples.into_iter().zip(outcomes).zip(theorems).map(|((sample, outcome), theorem)| ChainRecord { sample, outcome, theorem }).collect()
}

/// What runs the arms of an n-link sweep, batch by batch: the CPU's lanes
/// ([`CpuChainRunner`]) or the GPU kernel (`crate::gpu::chain::ChainGpu`).
pub(crate) trait ChainRunner {
    /// Arms `range` of the sweep of `arms` arms of `s` with `seed`, in
    /// order; `progress` counts finished arms.
    fn run_range(
        &mut self,
        s: &ChainScenario,
        seed: u64,
        arms: u64,
        range: std::ops::Range<u64>,
        progress: &AtomicU64,
    ) -> Result<Vec<ChainRecord>, String>;

    /// `samples` of `s` (the step-size check's arms, rerun at dt and dt/2),
    /// in order.
    fn run_samples(&mut self, s: &ChainScenario, samples: Vec<ChainSample>, progress: &AtomicU64) -> Result<Vec<ChainRecord>, String>;
}

/// The CPU in f64 on `path`'s lane groups, on the current rayon pool.
pub(crate) struct CpuChainRunner(pub SimdPath);

impl ChainRunner for CpuChainRunner {
    fn run_range(
        &mut self,
        s: &ChainScenario,
        seed: u64,
        arms: u64,
        range: std::ops::Range<u64>,
        progress: &AtomicU64,
    ) -> Result<Vec<ChainRecord>, String> {
        Ok(run_chain_sweep(s, seed, arms, range, self.0, progress))
    }

    fn run_samples(&mut self, s: &ChainScenario, samples: Vec<ChainSample>, progress: &AtomicU64) -> Result<Vec<ChainRecord>, String> {
        Ok(run_chain_samples(s, samples, self.0, progress))
    }
}

/// Runs `samples` of `s` on the CPU, in lane groups of `path` on the
/// current rayon pool, in order; `progress` counts finished arms.
pub(crate) fn run_chain_samples(s: &ChainScenario, samples: Vec<ChainSample>, path: SimdPath, progress: &AtomicU64) -> Vec<ChainRecord> {
    let integ = s.integration();
    let width = chunk_width(Precision::F64, path);
    let mut groups: Vec<Vec<ChainSample>> = Vec::new();
    let mut samples = samples.into_iter().peekable();
    while samples.peek().is_some() {
        groups.push(samples.by_ref().take(width).collect());
    }
    groups
        .into_par_iter()
        .flat_map_iter(|group| {
            crate::sim::cancel::check();
            let count = group.len() as u64;
            let records = run_chain_group(s, group, &integ, path);
            progress.fetch_add(count, Ordering::Relaxed);
            records
        })
        .collect()
}

/// A sampled-input column of an n-link results file: its name, and its
/// value for an arm's sample.
pub(crate) type InputColumn = (String, Box<dyn Fn(&ChainSample) -> f64 + Sync>);

/// The sampled-input columns of an n-link results file, in file order: the
/// parameter table's `p_<column><joint>`, the disturbance harmonics
/// `tl<j>_…`/`te<j>_…`, the initial errors `e0_<j>`/`ed0_<j>`. The writer
/// and the input check (`super::checks`) both read this one list.
pub(crate) fn chain_input_columns(s: &ChainScenario) -> Vec<InputColumn> {
    let n = s.joints();
    let mut out: Vec<InputColumn> = Vec::new();
    for (k, name) in chain_columns(n).into_iter().enumerate() {
        let (j, i) = (k / N_CHAIN_PARAMS, k % N_CHAIN_PARAMS);
        out.push((name, Box::new(move |x: &ChainSample| x.values[j][i])));
    }
    let sampling = s.sampling();
    for (prefix, harmonics, voltage) in [
        ("tl", sampling.and_then(|x| x.torque).map_or(s.disturbance().torque.harmonics, |r| r.harmonics), false),
        ("te", sampling.and_then(|x| x.voltage).map_or(s.disturbance().voltage.harmonics, |r| r.harmonics), true),
    ] {
        let signal = move |x: &ChainSample, j: usize| {
            let d = &x.arm.disturbance;
            if voltage {
                d.voltage.joint[j]
            } else {
                d.torque.joint[j]
            }
        };
        for j in 0..n {
            for h in 0..harmonics.min(MAX_HARMONICS) {
                out.push((format!("{prefix}{}_amp{h}", j + 1), Box::new(move |x: &ChainSample| signal(x, j).amp[h])));
                out.push((format!("{prefix}{}_freq{h}", j + 1), Box::new(move |x: &ChainSample| signal(x, j).freq[h])));
                out.push((format!("{prefix}{}_phase{h}", j + 1), Box::new(move |x: &ChainSample| signal(x, j).phase[h])));
            }
        }
    }
    for j in 0..n {
        out.push((format!("e0_{}", j + 1), Box::new(move |x: &ChainSample| x.arm.e0[j])));
    }
    for j in 0..n {
        out.push((format!("ed0_{}", j + 1), Box::new(move |x: &ChainSample| x.arm.edot0[j])));
    }
    out
}

/// A named column and how to read it from `T`.
type Column<T> = (&'static str, fn(&T) -> f64);

/// The theory columns of an n-link results file, and how to read them.
const THEORY_COLUMNS: [Column<Theory>; 10] = [
    ("lambda1", |t| t.lambda1),
    ("lambda2", |t| t.lambda2),
    ("lambda3", |t| t.lambda3),
    ("lambda", |t| t.lambda),
    ("A", |t| t.a),
    ("B", |t| t.b),
    ("r_ult_pred", |t| t.r_ult_pred),
    ("e_ult_pred", |t| t.e_ult_pred),
    ("r_ult_tight", |t| t.r_ult_tight),
    ("V_ult_pred", |t| t.v_ult_pred),
];

/// The schema of an n-link sweep's results file (`docs/results.md`,
/// "n-link results"), with `metadata`: what [`chain_results_batch`] fills.
pub(crate) fn chain_results_schema(s: &ChainScenario, metadata: &[(String, String)]) -> SchemaRef {
    let fields: Vec<Field> = chain_result_columns(s, &[]).into_iter().map(|(f, _)| f).collect();
    Arc::new(Schema::new_with_metadata(fields, metadata.iter().cloned().collect()))
}

/// The records of a sweep of `s` as one batch of `schema` (from
/// [`chain_results_schema`]).
pub(crate) fn chain_results_batch(schema: &SchemaRef, s: &ChainScenario, records: &[ChainRecord]) -> Result<RecordBatch, ArrowError> {
    RecordBatch::try_new(schema.clone(), chain_result_columns(s, records).into_iter().map(|(_, c)| c).collect())
}

/// The columns of an n-link results file, each with its field, for `records`.
fn chain_result_columns(s: &ChainScenario, records: &[ChainRecord]) -> Vec<(Field, ArrayRef)> {
    let mut out: Vec<(Field, ArrayRef)> = vec![
        (Field::new("arm", DataType::UInt64, false), Arc::new(UInt64Array::from_iter_values(records.iter().map(|r| r.sample.index)))),
        (
            Field::new("status", DataType::Utf8, false),
            Arc::new(StringArray::from_iter_values(records.iter().map(|r| match r.outcome {
                Outcome::Ok(_) => "ok",
                Outcome::Diverged { .. } => "diverged",
            }))),
        ),
        (Field::new("in_box", DataType::Boolean, false), Arc::new(BooleanArray::from_iter(records.iter().map(|r| Some(r.sample.in_box))))),
    ];
    let mut f64s: Vec<(String, Vec<Option<f64>>)> = Vec::new();
    let finite = |v: f64| (!v.is_nan()).then_some(v);
    for (name, get) in chain_input_columns(s) {
        f64s.push((name, records.iter().map(|r| Some(get(&r.sample))).collect()));
    }
    for (k, stat) in STATISTICS.iter().enumerate() {
        f64s.push((stat.column.to_string(), records.iter().map(|r| r.outcome.ok().and_then(|x| finite(x.to_array()[k]))).collect()));
    }
    let bounds: [Column<ArmTheorem>; 4] =
        [("m1", |t| t.bounds.m1), ("m2", |t| t.bounds.m2), ("c_bar", |t| t.bounds.c_bar), ("g_bar", |t| t.bounds.g_bar)];
    for (name, get) in bounds {
        f64s.push((name.to_string(), records.iter().map(|r| Some(get(&r.theorem))).collect()));
    }
    for (name, get) in THEORY_COLUMNS {
        f64s.push((name.to_string(), records.iter().map(|r| r.theorem.theory.as_ref().map(get)).collect()));
    }
    // The tail statistics against the arm's own ultimate bounds, as in the
    // paper arm's files.
    let ratios: [Column<(ArmStats, Theory)>; 3] = [
        (names::R_RATIO, |(s, t)| s.r_tail_max / t.r_ult_pred),
        (names::E_RATIO, |(s, t)| s.e_tail_max / t.e_ult_pred),
        (names::V_RATIO, |(s, t)| s.v_tail_max / t.v_ult_pred),
    ];
    let robust = s.kind() == crate::scenario::ControllerKind::Robust;
    for (name, ratio) in ratios {
        let value = |r: &ChainRecord| Some(ratio(&(*r.outcome.ok()?, r.theorem.theory.filter(|_| robust)?)));
        f64s.push((name.to_string(), records.iter().map(value).collect()));
    }
    for (name, values) in f64s {
        out.push((Field::new(name, DataType::Float64, true), Arc::new(Float64Array::from(values))));
    }
    out.push((
        Field::new("bounding_held", DataType::Boolean, true),
        Arc::new(BooleanArray::from_iter(records.iter().map(ChainRecord::bounding_held))),
    ));
    out
}

/// What an n-link sweep's summary reads of one arm: a record computed now,
/// or a row of a resumed checkpoint read back.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ChainArmSummary {
    pub in_box: bool,
    /// The statistics, None for a diverged arm.
    pub stats: Option<ArmStats>,
    /// The arm's predicted ultimate bound on ‖e‖, None where its m1 bound
    /// is degenerate (no theorem check).
    pub e_ult_pred: Option<f64>,
    /// Condition (47) held along the whole run (robust, not diverged).
    pub bounding_held: Option<bool>,
}

impl ChainArmSummary {
    pub(crate) fn of(r: &ChainRecord) -> Self {
        ChainArmSummary {
            in_box: r.sample.in_box,
            stats: r.outcome.ok().copied(),
            e_ult_pred: r.theorem.theory.map(|t| t.e_ult_pred),
            bounding_held: r.bounding_held(),
        }
    }

    /// The rows of a batch of an n-link results file (one [`chain_results_batch`]
    /// wrote, its checksums checked), their statistics read as a resumed
    /// search's are ([`outcomes_of_batch`]).
    pub(crate) fn of_batch(b: &RecordBatch) -> Result<Vec<Self>, String> {
        let column = |name: &str| b.column_by_name(name).ok_or_else(|| format!("a stored batch has no column `{name}`"));
        let bools = |name: &str| {
            column(name)?.as_any().downcast_ref::<BooleanArray>().cloned().ok_or_else(|| format!("its `{name}` column is not boolean"))
        };
        let e_ult = column("e_ult_pred")?.as_any().downcast_ref::<Float64Array>().cloned().ok_or("its `e_ult_pred` column is not f64")?;
        let (in_box, held) = (bools("in_box")?, bools("bounding_held")?);
        Ok(outcomes_of_batch(b)?
            .into_iter()
            .enumerate()
            .map(|(i, outcome)| ChainArmSummary {
                in_box: in_box.value(i),
                stats: outcome.ok().copied(),
                e_ult_pred: (!e_ult.is_null(i)).then(|| e_ult.value(i)),
                bounding_held: (!held.is_null(i)).then(|| held.value(i)),
            })
            .collect())
    }
}
