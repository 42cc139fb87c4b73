//! The n-link kernel (`shaders/chain/`): an n-joint arm per invocation, the
//! robust controller with its full monitoring, one module per joint count
//! n = 1 … 7 (the WGSL is written over `const N`, which the host writes in
//! front of it), compiled per [`ChainSpecialization`] on first use.
//!
//! The host side, in the order a batch meets it: the kernel's source
//! ([`chain_kernel_source`]), its inputs packed as flat arrays of reals
//! ([`arm_input`], [`step_table`]; their WGSL twins are the structs of
//! `shaders/chain/engine.wgsl`, and a test holds the offsets to naga's
//! reflection of them), the submissions of dispatches, and the states read
//! back into the sweep's records. The config is the paper arm's kernel's
//! (`shaders/config.wgsl`, [`GpuConfigF64`]).

use super::adapters::AdapterSummary;
use super::device::Gpu;
use super::layout::{GpuConfigF64, KernelLayout, LayoutF32, LayoutF64, STATS_LEN, TABLE_BYTES};
use super::pack::controller_config;
use super::readback::mapped_bytes;
use super::{shader, DispatchSettings, GpuError};
use crate::control::{Law, RhoL};
use crate::montecarlo::chain::{chain_records, envelopes, ChainRecord, ChainRunner, ChainSample, ChainSampler};
use crate::plant::chain::{ChainArm, MAX_JOINTS};
use crate::plant::{Chain, JointSines, Reference, MAX_HARMONICS};
use crate::scenario::chain::{ArmTheorem, ChainScenario};
use crate::scenario::ControllerKind;
use crate::sim::{ArmStats, Integration, Outcome, Precision};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};

/// The files of `shaders/chain/` after the shared ones, in assembly order.
pub(crate) const CHAIN_MODULES: [(&str, &str); 7] = [
    ("chain/joints.wgsl", include_str!("../../shaders/chain/joints.wgsl")),
    ("chain/dynamics.wgsl", include_str!("../../shaders/chain/dynamics.wgsl")),
    ("chain/signal.wgsl", include_str!("../../shaders/chain/signal.wgsl")),
    ("chain/control.wgsl", include_str!("../../shaders/chain/control.wgsl")),
    ("chain/rk4.wgsl", include_str!("../../shaders/chain/rk4.wgsl")),
    ("chain/stats.wgsl", include_str!("../../shaders/chain/stats.wgsl")),
    ("chain/engine.wgsl", include_str!("../../shaders/chain/engine.wgsl")),
];

/// The n-link kernel's WGSL for `joints` joints in `precision`.
pub fn chain_kernel_source(joints: usize, precision: Precision) -> String {
    let mut src = format!("const N: u32 = {joints}u;\n");
    for part in [shader::real_library(precision), shader::MODULES[0].1, shader::CONFIG, shader::STATS_SLOTS] {
        src.push_str(part);
        src.push('\n');
    }
    for (_, text) in CHAIN_MODULES {
        src.push_str(text);
        src.push('\n');
    }
    src
}

/// Reals per joint in `ArmInput.joints` (WGSL `JOINT_LEN`): rotation (9, by
/// rows), translation (3), mass, first moment (3), rotational inertia (9, by
/// rows), armature, R, L, K, viscous and Coulomb friction, one pad.
pub(crate) const JOINT_LEN: usize = 32;
/// Reals per joint of a disturbance (WGSL `JOINT_SIGNAL_LEN`): its bias, then
/// (amp, freq, phase) per harmonic.
const JOINT_SIGNAL_LEN: usize = 1 + 3 * MAX_HARMONICS;
/// Reals of an arm's theory (A, B, λ, ε/λ, λ2/λ1, a pad).
const THEORY_LEN: usize = 6;

/// The sizes, in reals, of the n-link kernel's per-arm structs for `n` joints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct ChainLayout {
    pub joints: usize,
}

impl ChainLayout {
    /// WGSL `ArmInput`: joints, gravity (4), torque and voltage signals, e(0)
    /// and ė(0), the theory.
    pub(crate) fn arm_len(self) -> usize {
        self.joints * JOINT_LEN + 4 + 2 * self.signal_len() + 2 * self.joints + THEORY_LEN
    }
    /// WGSL `SIGNAL_LEN`.
    pub(crate) fn signal_len(self) -> usize {
        self.joints * JOINT_SIGNAL_LEN
    }
    /// WGSL `ArmState`: x and its compensation (3n each), the statistics,
    /// the window (2), the e_tail_rms compensation.
    pub(crate) fn state_len(self) -> usize {
        6 * self.joints + STATS_LEN + 3
    }
    /// Where `ArmState.stats` starts.
    fn stats_at(self) -> usize {
        6 * self.joints
    }
    /// WGSL `REFERENCE_LEN`: q, q̇, q̈, q⃛ per joint, ‖q̈_d‖ and its rate.
    fn reference_len(self) -> usize {
        4 * self.joints + 2
    }
    /// WGSL `ENTRY_SHIFTS`.
    fn entry_shifts(self) -> usize {
        2 + 2 * self.reference_len()
    }
    /// WGSL `STEP_ENTRY_LEN`: one step of the table, padded to whole vec4s.
    pub(crate) fn step_entry_len(self) -> usize {
        (self.entry_shifts() + 6 * self.joints).next_multiple_of(4)
    }
    /// The most steps one dispatch runs: its table (one entry per step and
    /// one more) fills at most [`TABLE_BYTES`].
    pub(crate) fn steps_per_table(self, real_bytes: usize) -> u32 {
        (TABLE_BYTES / (self.step_entry_len() * real_bytes) - 1) as u32
    }
}

/// u32s per arm of WGSL `ArmCounters`: status, the last step, the window's
/// start, steps held, pending, the design.
const COUNTERS_LEN: usize = 6;

/// One row of `ArmInput.joints` (WGSL `JOINT_LEN` layout) for joint `i`.
fn joint_row(arm: &ChainArm<f64>, i: usize) -> [f64; JOINT_LEN] {
    let j = &arm.joints[i];
    let m = &arm.motors;
    let mut row = [0.0; JOINT_LEN];
    for k in 0..3 {
        row[3 * k..3 * k + 3].copy_from_slice(&j.rotation[k]);
        row[16 + 3 * k..16 + 3 * k + 3].copy_from_slice(&j.body.rotational[k]);
    }
    row[9..12].copy_from_slice(&j.translation);
    row[12] = j.body.mass;
    row[13..16].copy_from_slice(&j.body.first_moment);
    row[25] = j.armature;
    row[26..31].copy_from_slice(&[m.resistance[i], m.inductance[i], m.torque_constant[i], m.viscous[i], m.coulomb[i]]);
    row
}

/// One joint signal per joint: bias, then (amp, freq, phase) per harmonic.
fn signal_rows(s: &JointSines<f64, Chain>, n: usize, out: &mut Vec<f64>) {
    for sines in &s.joint[..n] {
        out.push(sines.bias);
        for h in 0..MAX_HARMONICS {
            out.extend([sines.amp[h], sines.freq[h], sines.phase[h]]);
        }
    }
}

/// One arm's kernel input (WGSL `ArmInput`), in f64.
pub(crate) fn arm_input(layout: ChainLayout, sample: &ChainSample, theorem: Option<&crate::control::theory::Theory>) -> Vec<f64> {
    let n = layout.joints;
    let a = &sample.arm;
    let mut out = Vec::with_capacity(layout.arm_len());
    for i in 0..n {
        out.extend(joint_row(&a.params, i));
    }
    out.extend(a.params.gravity);
    out.push(n as f64);
    signal_rows(&a.disturbance.torque, n, &mut out);
    signal_rows(&a.disturbance.voltage, n, &mut out);
    out.extend(&a.e0.0[..n]);
    out.extend(&a.edot0.0[..n]);
    out.extend(theorem.map_or([0.0; THEORY_LEN], |t| [t.a, t.b, t.lambda, t.v_ult_pred, t.lambda2 / t.lambda1, 0.0]));
    debug_assert_eq!(out.len(), layout.arm_len());
    out
}

/// A reference's first `n` joints in the step table's order.
fn push_reference(r: &Reference<f64, Chain>, n: usize, out: &mut Vec<f64>) {
    for v in [&r.q, &r.qd, &r.qdd, &r.qddd] {
        out.extend(&v.0[..n]);
    }
    out.extend([r.qdd_norm, r.qdd_norm_rate]);
}

/// The kernel's step table for steps `begin` … `begin + count` (one entry
/// per step and one more), flat: what every arm shares, computed in f64 at
/// the times and with the functions of the CPU's step loop.
pub(crate) fn step_table(
    layout: ChainLayout,
    trajectory: &JointSines<f64, Chain>,
    integ: &Integration,
    begin: u64,
    count: u64,
) -> Vec<f64> {
    let n = layout.joints;
    let entry = layout.step_entry_len();
    let reference = |t: f64| trajectory.reference(t, |v| v);
    let mut out = Vec::with_capacity(entry * (count as usize + 1));
    for k in begin..=begin + count {
        let [t0, t_mid, t_end] = integ.stage_times(k);
        let (start, mid, end) = (reference(t0), reference(t_mid), reference(t_end));
        let shifts = crate::sim::rk4::StageShifts::new(&start, &mid, &end, integ.dt);
        let first = out.len();
        out.extend([t0, t_mid]);
        push_reference(&start, n, &mut out);
        push_reference(&mid, n, &mut out);
        for v in shifts.e.iter().chain(&shifts.edot) {
            out.extend(&v.0[..n]);
        }
        out.resize(first + entry, 0.0);
    }
    out
}

/// The n-link kernel's pipeline constants (its WGSL `override`s) and its
/// module, the joint count.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ChainSpecialization {
    /// The joint count: the module's `const N`.
    pub joints: usize,
    /// `RHO_L_FORM`: ρ_L the polynomial of model.md §5 (else the box's constant).
    pub rho_l_poly: bool,
    /// `HAS_COULOMB`: some arm of the batch has Coulomb friction.
    pub has_coulomb: bool,
    /// `RHO_E_CONSTANT`: ρ_E's polynomial is its constant term alone.
    pub rho_e_constant: bool,
    /// `N_TORQUE`: the most harmonics of a torque disturbance in the batch.
    pub n_torque: u32,
    /// `N_VOLTAGE`: the most harmonics of a voltage disturbance in the batch.
    pub n_voltage: u32,
}

impl ChainSpecialization {
    /// The kernel a batch of `s`'s arms needs; an error where it has none
    /// (the corrective law).
    pub(crate) fn for_batch(s: &ChainScenario, samples: &[ChainSample]) -> Result<ChainSpecialization, GpuError> {
        let Some(first) = samples.first() else { return Err(GpuError::Unsupported("an empty batch".into())) };
        let c = s.controller_for(&first.arm);
        let Law::Robust(law) = &c.law else {
            return Err(GpuError::Unsupported(format!(
                "{}: the n-link kernel runs the robust controller only so far, and this scenario's is the corrective one: use --backend cpu",
                s.name()
            )));
        };
        let harmonics = |f: fn(&ChainSample) -> usize| samples.iter().map(f).max().unwrap_or(0) as u32;
        Ok(ChainSpecialization {
            joints: s.joints(),
            rho_l_poly: matches!(law.rho_l, RhoL::Poly(_)),
            has_coulomb: samples.iter().any(|x| s.controller_for(&x.arm).coulomb),
            rho_e_constant: law.rho_e_constant,
            n_torque: harmonics(|x| x.arm.disturbance.torque.harmonics),
            n_voltage: harmonics(|x| x.arm.disturbance.voltage.harmonics),
        })
    }

    /// The values of the kernel's `override`s, by name.
    pub fn constants(&self) -> [(&'static str, f64); 5] {
        [
            ("RHO_L_FORM", self.rho_l_poly as u32 as f64),
            ("HAS_COULOMB", self.has_coulomb as u32 as f64),
            ("RHO_E_CONSTANT", self.rho_e_constant as u32 as f64),
            ("N_TORQUE", self.n_torque as f64),
            ("N_VOLTAGE", self.n_voltage as f64),
        ]
    }
}

/// The n-link kernel on an opened adapter: its bindings, and its modules
/// and pipelines as batches need them.
pub struct ChainGpu {
    /// The adapter, opened for one precision.
    pub gpu: Gpu,
    /// How a batch is split into submissions.
    pub settings: DispatchSettings,
    bind_layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    modules: HashMap<usize, wgpu::ShaderModule>,
    pipelines: HashMap<ChainSpecialization, wgpu::ComputePipeline>,
    /// The most steps one dispatch of a specialization runs, as
    /// [`ChainGpu::calibrate`] found the driver lets an invocation finish.
    dispatch_steps: HashMap<ChainSpecialization, u32>,
    /// The entry of `dispatch_steps` the batch being run uses (None: the
    /// step table's length).
    slice_cap: Option<u32>,
    /// Batches run so far, for error messages.
    batches: usize,
}

/// The states of a batch read back: per arm its statistics' slots, status,
/// last step, (window start, held, pending) and design.
struct ChainStateOut {
    stats: [f64; STATS_LEN],
    counters: [u32; COUNTERS_LEN],
}

impl ChainGpu {
    /// The n-link kernel on `gpu`.
    pub fn new(gpu: Gpu, settings: DispatchSettings) -> ChainGpu {
        let buffer = |binding: u32, ty: wgpu::BufferBindingType, has_dynamic_offset: bool| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset, min_binding_size: None },
            count: None,
        };
        let storage = |read_only| wgpu::BufferBindingType::Storage { read_only };
        let bind_layout = gpu.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("rled chain bindings"),
            entries: &[
                buffer(0, storage(true), true),
                buffer(1, storage(true), false),
                buffer(2, storage(false), false),
                buffer(3, storage(true), true),
                buffer(4, storage(false), false),
            ],
        });
        let pipeline_layout = gpu.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("rled chain"),
            bind_group_layouts: &[Some(&bind_layout)],
            immediate_size: 0,
        });
        ChainGpu {
            gpu,
            settings,
            bind_layout,
            pipeline_layout,
            modules: HashMap::new(),
            pipelines: HashMap::new(),
            dispatch_steps: HashMap::new(),
            slice_cap: None,
            batches: 0,
        }
    }

    /// The adapter as results files record it.
    pub fn adapter(&self) -> String {
        let a = &self.gpu.adapter;
        format!("{} ({}, {} {})", a.name, a.backend, a.driver, a.driver_info)
    }

    fn shader_error(&self, reason: String) -> GpuError {
        GpuError::Shader { adapter: self.gpu.adapter.name.clone(), precision: self.gpu.precision.name(), reason }
    }

    /// The kernel for `spec`, compiled on first use.
    fn pipeline(&mut self, spec: ChainSpecialization) -> Result<wgpu::ComputePipeline, GpuError> {
        if let Some(p) = self.pipelines.get(&spec) {
            return Ok(p.clone());
        }
        let device = &self.gpu.device;
        if !self.modules.contains_key(&spec.joints) {
            let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("rled chain.wgsl"),
                source: wgpu::ShaderSource::Wgsl(chain_kernel_source(spec.joints, self.gpu.precision).into()),
            });
            if let Some(e) = pollster::block_on(scope.pop()) {
                return Err(self.shader_error(format!("the {}-joint kernel: {e}", spec.joints)));
            }
            self.modules.insert(spec.joints, module);
        }
        let module = &self.modules[&spec.joints];
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let constants = spec.constants();
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("rled chain main"),
            layout: Some(&self.pipeline_layout),
            module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions { constants: &constants, ..Default::default() },
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(self.shader_error(format!("{e} (pipeline constants {spec:?})")));
        }
        self.pipelines.insert(spec, pipeline.clone());
        Ok(pipeline)
    }

    /// Arms per batch that fit the adapter's binding and dispatch limits.
    fn max_batch(&self, layout: ChainLayout) -> usize {
        let limits = self.gpu.device.limits();
        let bytes = self.gpu.precision.bytes();
        let largest = (layout.arm_len().max(layout.state_len()) * bytes) as u64;
        let binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let by_dispatch = limits.max_compute_workgroups_per_dimension as u64 * shader::WORKGROUP_SIZE as u64;
        (binding / largest).min(by_dispatch).clamp(1, 1 << 22) as usize
    }

    /// Runs `samples` (one sweep's, in order) to the end of the horizon.
    fn run_on_gpu(&mut self, s: &ChainScenario, samples: Vec<ChainSample>, progress: &AtomicU64) -> Result<Vec<ChainRecord>, GpuError> {
        let theorems: Vec<ArmTheorem> = samples.par_iter().map(|x| s.theorem(&x.spec, s.initial_x_norm(&x.arm))).collect();
        let layout = ChainLayout { joints: s.joints() };
        let mut outcomes = Vec::with_capacity(samples.len());
        let max_batch = self.max_batch(layout);
        let steps = s.integration().steps as u32;
        for (chunk, theorems) in samples.chunks(max_batch).zip(theorems.chunks(max_batch)) {
            let spec = ChainSpecialization::for_batch(s, chunk)?;
            if !self.dispatch_steps.contains_key(&spec) {
                let first = chunk.len().min(shader::WORKGROUP_SIZE as usize);
                let found = self.calibrate(s, layout, &chunk[..first], &theorems[..first])?;
                self.dispatch_steps.insert(spec, found);
            }
            self.slice_cap = self.dispatch_steps.get(&spec).copied();
            let states = match self.gpu.precision {
                Precision::F32 => self.run_batch::<LayoutF32>(s, layout, chunk, theorems, progress, steps)?,
                Precision::F64 => self.run_batch::<LayoutF64>(s, layout, chunk, theorems, progress, steps)?,
            };
            outcomes.extend(self.outcomes(s, chunk, states)?);
            self.batches += 1;
        }
        Ok(chain_records(samples, outcomes, theorems))
    }

    /// Finds the most steps a dispatch may run on this driver, from the
    /// step table's capacity down by halves: lavapipe ends an invocation
    /// after 65535 loop iterations in all, silently (docs/validation.md),
    /// and the kernel's loops over the joints count against that, some
    /// 10³ iterations per step at six joints. A workgroup of the first arms
    /// runs two dispatches of each candidate; the kernel leaves an arm whose
    /// previous dispatch was cut where it was, so a cut shows as an arm
    /// short of its last step.
    fn calibrate(
        &mut self,
        s: &ChainScenario,
        layout: ChainLayout,
        samples: &[ChainSample],
        theorems: &[ArmTheorem],
    ) -> Result<u32, GpuError> {
        let total = s.integration().steps as u32;
        let mut slice = layout.steps_per_table(self.gpu.precision.bytes());
        let unseen = AtomicU64::new(0);
        loop {
            self.slice_cap = Some(slice);
            let until = (2 * slice).min(total);
            let states = match self.gpu.precision {
                Precision::F32 => self.run_batch::<LayoutF32>(s, layout, samples, theorems, &unseen, until)?,
                Precision::F64 => self.run_batch::<LayoutF64>(s, layout, samples, theorems, &unseen, until)?,
            };
            let cut = states.iter().any(|st| st.counters[0] == 0 && st.counters[1] != until);
            if !cut || slice == 1 {
                // An eighth in hand: a later dispatch starts further from
                // its phase anchor, whose catch-up loop is up to 63 steps long.
                return Ok((slice - slice / 8).max(1));
            }
            slice /= 2;
        }
    }

    fn fail(&self, samples: &[ChainSample], reason: String) -> GpuError {
        GpuError::Batch {
            batch: self.batches,
            first: samples.first().map_or(0, |x| x.index),
            end: samples.last().map_or(0, |x| x.index + 1),
            reason,
        }
    }

    /// One batch through its first `until` steps (all of them, but for
    /// [`ChainGpu::calibrate`]), in the reals of `L`; its final states.
    fn run_batch<L: KernelLayout>(
        &mut self,
        s: &ChainScenario,
        layout: ChainLayout,
        samples: &[ChainSample],
        theorems: &[ArmTheorem],
        progress: &AtomicU64,
        until: u32,
    ) -> Result<Vec<ChainStateOut>, GpuError> {
        let pipeline = self.pipeline(ChainSpecialization::for_batch(s, samples)?)?;
        let integ = s.integration();
        if integ.steps > u32::MAX as u64 - self.settings.steps_per_dispatch as u64 {
            return Err(GpuError::Unsupported(format!("{} steps are more than the GPU kernel counts (2^32)", integ.steps)));
        }
        let controller = s.controller_for(&samples[0].arm);
        let mut cfg: GpuConfigF64 = controller_config(&controller, &integ, 0);
        cfg.n_arms = samples.len() as u32;
        let gpu = &self.gpu;
        let reals = |values: &[f64]| -> Vec<u8> {
            let converted: Vec<L::Real> = values.iter().map(|v| L::real(*v)).collect();
            bytemuck::cast_slice(&converted).to_vec()
        };
        let envelopes = envelopes(s, theorems);
        let arm_values: Vec<f64> = samples.iter().zip(&envelopes).flat_map(|(x, t)| arm_input(layout, x, t.as_ref())).collect();
        let arm_bytes = reals(&arm_values);
        let bytes = L::PRECISION.bytes() as u64;
        let states_len = (layout.state_len() as u64 * bytes) * samples.len() as u64;
        let counters_len = (COUNTERS_LEN * 4 * samples.len()) as u64;
        let submission_steps = self.settings.steps_per_dispatch.max(1);
        let slice_steps = layout.steps_per_table(L::PRECISION.bytes()).min(self.slice_cap.unwrap_or(u32::MAX)).max(1);
        let slices = submission_steps.div_ceil(slice_steps) as u64;
        let make = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            gpu.device.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        let su = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let config = make("chain config", gpu.config_stride * slices, su);
        let arms = make("chain arms", arm_bytes.len() as u64, su);
        let states = make("chain states", states_len, su | wgpu::BufferUsages::COPY_SRC);
        let counters = make("chain counters", counters_len, su | wgpu::BufferUsages::COPY_SRC);
        let table = make("chain steps", TABLE_BYTES as u64 * slices, su);
        let read_states = make("chain states readback", states_len, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);
        let read_counters = make("chain counters readback", counters_len, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);
        gpu.queue.write_buffer(&arms, 0, &arm_bytes);
        gpu.queue.write_buffer(&states, 0, &vec![0u8; states_len as usize]);
        gpu.queue.write_buffer(&counters, 0, &vec![0u8; counters_len as usize]);
        let window = |buffer, size: u64| {
            wgpu::BindingResource::Buffer(wgpu::BufferBinding { buffer, offset: 0, size: std::num::NonZeroU64::new(size) })
        };
        let bind = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("rled chain"),
            layout: &self.bind_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: window(&config, size_of::<L::Config>() as u64) },
                wgpu::BindGroupEntry { binding: 1, resource: arms.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: states.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: window(&table, TABLE_BYTES as u64) },
                wgpu::BindGroupEntry { binding: 4, resource: counters.as_entire_binding() },
            ],
        });
        let groups = (samples.len() as u32).div_ceil(shader::WORKGROUP_SIZE);
        let anchor_period = crate::sim::harmonics::anchor_period(L::PRECISION.epsilon());
        let steps = integ.steps.max(1);
        let mut reported = 0u64;
        let mut step = 0u32;
        loop {
            // Between submissions: the GPU holds no work of ours here.
            crate::sim::cancel::check();
            let submission_end = (step as u64 + submission_steps as u64).min(until as u64) as u32;
            let mut enc = gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("rled chain steps") });
            {
                let mut pass =
                    enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("rled chain steps"), timestamp_writes: None });
                pass.set_pipeline(&pipeline);
                let (mut begin, mut slice) = (step, 0u64);
                // At least one dispatch: a horizon of no steps still records step 0.
                while begin < submission_end || (slice == 0 && begin == submission_end) {
                    cfg.step_begin = begin;
                    cfg.step_count = slice_steps.min(submission_end - begin).max(1);
                    cfg.anchor_time = integ.stage_times(begin as u64 - begin as u64 % anchor_period)[0];
                    let rows = step_table(layout, &controller.trajectory, &integ, begin as u64, cfg.step_count as u64);
                    let table_bytes = reals(&rows);
                    debug_assert!(table_bytes.len() <= TABLE_BYTES, "a dispatch's step table overflows its window");
                    gpu.queue.write_buffer(&config, slice * gpu.config_stride, bytemuck::bytes_of(&L::config(&cfg)));
                    gpu.queue.write_buffer(&table, slice * TABLE_BYTES as u64, &table_bytes);
                    pass.set_bind_group(0, &bind, &[(slice * gpu.config_stride) as u32, (slice * TABLE_BYTES as u64) as u32]);
                    pass.dispatch_workgroups(groups, 1, 1);
                    begin += cfg.step_count;
                    slice += 1;
                }
            }
            let last = submission_end >= until;
            if last {
                enc.copy_buffer_to_buffer(&states, 0, &read_states, 0, states_len);
                enc.copy_buffer_to_buffer(&counters, 0, &read_counters, 0, counters_len);
            }
            let index = gpu.queue.submit([enc.finish()]);
            gpu.device
                .poll(wgpu::PollType::Wait { submission_index: Some(index), timeout: Some(self.settings.timeout) })
                .map_err(|e| self.fail(samples, format!("waiting for the submission at step {step}: {e}")))?;
            if let Some(e) = gpu.failure() {
                return Err(self.fail(samples, e));
            }
            step = submission_end;
            let done = samples.len() as u64 * step as u64 / steps;
            progress.fetch_add(done - reported, Ordering::Relaxed);
            reported = done;
            if last {
                break;
            }
        }
        let fail = |r| self.fail(samples, r);
        let state_bytes = mapped_bytes(gpu, &read_states, self.settings.timeout, fail)?;
        let counter_bytes = mapped_bytes(gpu, &read_counters, self.settings.timeout, |r| self.fail(samples, r))?;
        let reals: Vec<L::Real> = bytemuck::pod_collect_to_vec(&state_bytes);
        let counts: Vec<u32> = bytemuck::pod_collect_to_vec(&counter_bytes);
        let stats_at = layout.stats_at();
        Ok(reals
            .chunks_exact(layout.state_len())
            .zip(counts.chunks_exact(COUNTERS_LEN))
            .map(|(state, c)| ChainStateOut {
                stats: std::array::from_fn(|k| L::wide(state[stats_at + k])),
                counters: std::array::from_fn(|k| c[k]),
            })
            .collect())
    }

    /// The batch's outcomes from its final states; every arm still running
    /// must have done every step (readback::records says why).
    fn outcomes(&self, s: &ChainScenario, samples: &[ChainSample], states: Vec<ChainStateOut>) -> Result<Vec<Outcome<ArmStats>>, GpuError> {
        let integ = s.integration();
        let steps_total = integ.steps as u32;
        if let Some((i, st)) = states.iter().enumerate().find(|(_, st)| st.counters[0] == 0 && st.counters[1] != steps_total) {
            return Err(self.fail(
                samples,
                format!(
                    "arm {} stopped at step {} of {steps_total} without diverging: the driver ended the shader early, at {} steps per dispatch (a driver's loop limiter: docs/validation.md)",
                    samples[i].index,
                    st.counters[1],
                    self.slice_cap.unwrap_or(0)
                ),
            ));
        }
        let tail_samples = integ.steps + 1 - integ.tail_start;
        Ok(states
            .into_iter()
            .map(|st| {
                let [status, last, start, held, pending, _design] = st.counters;
                if status != 0 {
                    return Outcome::Diverged { step: last as u64 };
                }
                let mut stats =
                    ArmStats::from_accumulated(st.stats, tail_samples, integ.steps, crate::sim::RunScope { robust: true, drive: false });
                crate::sim::hypothesis::window_results(start as u64, held as u64, pending != 0, integ.steps, integ.dt, &mut stats);
                Outcome::Ok(stats)
            })
            .collect())
    }
}

impl ChainRunner for ChainGpu {
    fn run_range(
        &mut self,
        s: &ChainScenario,
        seed: u64,
        arms: u64,
        range: std::ops::Range<u64>,
        progress: &AtomicU64,
    ) -> Result<Vec<ChainRecord>, String> {
        let sampling = s.sampling().ok_or_else(|| format!("scenario {} has no [sampling] table", s.name()))?;
        let sampler = ChainSampler::new(s, sampling, seed, arms);
        let samples: Vec<ChainSample> = range.into_par_iter().map(|i| sampler.sample(i)).collect();
        self.run_on_gpu(s, samples, progress).map_err(|e| e.to_string())
    }

    fn run_samples(&mut self, s: &ChainScenario, samples: Vec<ChainSample>, progress: &AtomicU64) -> Result<Vec<ChainRecord>, String> {
        self.run_on_gpu(s, samples, progress).map_err(|e| e.to_string())
    }
}

/// Why an n-link scenario cannot run on the GPU, if it cannot: its law, or
/// more joints than the kernel is written for.
pub(crate) fn unsupported(s: &ChainScenario) -> Option<String> {
    if s.kind() != ControllerKind::Robust {
        return Some(format!(
            "{}: the n-link kernel runs the robust controller only so far, and this scenario's is the corrective one: use --backend cpu",
            s.name()
        ));
    }
    if s.drive().is_some() {
        return Some(format!(
            "{}: the scenario has a [drive], which runs on the CPU only so far (docs/drive.md): use --backend cpu",
            s.name()
        ));
    }
    (s.joints() > MAX_JOINTS).then(|| format!("{}: {} joints, and the n-link kernel takes at most {MAX_JOINTS}", s.name(), s.joints()))
}

/// Why an adapter with these limits cannot run the `joints`-joint kernel in
/// `precision`, naming the limit; None where it can. The per-invocation
/// state (registers, private memory) has no limit that wgpu reports: a
/// driver spills it, so only the bindings bound the joint count.
pub(crate) fn beyond_limits(a: &AdapterSummary, joints: usize, precision: Precision) -> Option<String> {
    let layout = ChainLayout { joints };
    let bytes = precision.bytes();
    let binding = a.max_storage_buffer_binding_size.min(a.max_buffer_size);
    let arm = (layout.arm_len().max(layout.state_len()) * bytes) as u64;
    if joints > MAX_JOINTS {
        Some(format!("{joints} joints, and the n-link kernel takes at most {MAX_JOINTS}"))
    } else if (TABLE_BYTES as u64) > binding {
        Some(format!("its storage binding limit, {binding} bytes, is below the step table's window of {TABLE_BYTES}"))
    } else if 2 * layout.step_entry_len() * bytes > TABLE_BYTES {
        Some(format!("a step of {joints} joints in {} does not fit the step table's window of {TABLE_BYTES} bytes", precision.name()))
    } else if arm > binding {
        Some(format!("one arm of {joints} joints takes {arm} bytes, above its storage binding limit of {binding}"))
    } else {
        None
    }
}

/// The most joints the n-link kernel runs on an adapter in `precision`
/// (0: none), as `rled adapters` lists it.
pub(crate) fn max_joints(a: &AdapterSummary, precision: Precision) -> usize {
    (1..=MAX_JOINTS).take_while(|&n| beyond_limits(a, n, precision).is_none()).last().unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn adapter(binding: u64) -> AdapterSummary {
        AdapterSummary {
            name: "test".into(),
            backend: "Vulkan".into(),
            device_type: "Cpu".into(),
            driver: String::new(),
            driver_info: String::new(),
            shader_f64: true,
            max_storage_buffer_binding_size: binding,
            max_buffer_size: binding,
            max_compute_workgroups_per_dimension: 65535,
            max_storage_buffers_per_shader_stage: 8,
            max_uniform_buffer_binding_size: 65536,
        }
    }

    /// WebGPU's least storage binding (128 MiB) holds every joint count in
    /// both precisions; a binding below the step table's window holds none,
    /// and the refusal names that limit; one arm's bytes bound the rest.
    #[test]
    fn the_joint_count_is_bounded_by_the_limit_that_binds() {
        for precision in [Precision::F32, Precision::F64] {
            assert_eq!(max_joints(&adapter(128 << 20), precision), MAX_JOINTS);
            assert_eq!(max_joints(&adapter(TABLE_BYTES as u64 - 1), precision), 0);
            let why = beyond_limits(&adapter(1024), 3, precision).unwrap();
            assert!(why.contains("storage binding limit, 1024 bytes"), "{why}");
            assert!(beyond_limits(&adapter(128 << 20), MAX_JOINTS + 1, precision).unwrap().contains(&format!("at most {MAX_JOINTS}")));
        }
        // Just above the window: the joint counts whose arm still fits.
        let binding = TABLE_BYTES as u64;
        let fits = |n: usize| ((ChainLayout { joints: n }.arm_len() * 8) as u64) <= binding;
        assert_eq!(max_joints(&adapter(binding), Precision::F64), (1..=MAX_JOINTS).take_while(|&n| fits(n)).last().unwrap_or(0));
    }

    /// The WGSL structs of every joint count, as naga lays them out: each
    /// member where the host's flat arrays put it.
    #[test]
    fn the_kernel_structs_are_where_the_host_writes_them() {
        for joints in 1..=MAX_JOINTS {
            for precision in [Precision::F32, Precision::F64] {
                let src = chain_kernel_source(joints, precision);
                let module = naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{joints} joints: {}", e.emit_to_string(&src)));
                let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
                    .validate(&module)
                    .unwrap_or_else(|e| panic!("{joints} joints, {precision:?}: {e:?}"));
                drop(info);
                let real = precision.bytes();
                let layout = ChainLayout { joints };
                let members = |name: &str| -> (Vec<(String, u32)>, u32) {
                    let ty = module.types.iter().find(|(_, t)| t.name.as_deref() == Some(name)).unwrap_or_else(|| panic!("no {name}")).1;
                    match &ty.inner {
                        naga::TypeInner::Struct { members, span } => {
                            (members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset)).collect(), *span)
                        }
                        _ => panic!("{name} is not a struct"),
                    }
                };
                let signal = layout.signal_len();
                let (arm, arm_span) = members("ArmInput");
                let at = |k: usize| (k * real) as u32;
                let expected_arm = [
                    ("joints", 0),
                    ("gravity", at(joints * JOINT_LEN)),
                    ("torque", at(joints * JOINT_LEN + 4)),
                    ("voltage", at(joints * JOINT_LEN + 4 + signal)),
                    ("init", at(joints * JOINT_LEN + 4 + 2 * signal)),
                    ("theory", at(joints * JOINT_LEN + 4 + 2 * signal + 2 * joints)),
                ];
                assert_eq!(arm, expected_arm.map(|(n, o)| (n.to_string(), o)).to_vec(), "{joints} joints, {precision:?}");
                assert_eq!(arm_span, at(layout.arm_len()), "{joints} joints, {precision:?}: ArmInput's size");
                let (state, state_span) = members("ArmState");
                let expected_state = [
                    ("x", 0),
                    ("comp", at(3 * joints)),
                    ("stats", at(6 * joints)),
                    ("window", at(6 * joints + STATS_LEN)),
                    ("rms_comp", at(6 * joints + STATS_LEN + 2)),
                ];
                assert_eq!(state, expected_state.map(|(n, o)| (n.to_string(), o)).to_vec(), "{joints} joints, {precision:?}");
                assert_eq!(state_span, at(layout.state_len()), "{joints} joints, {precision:?}: ArmState's size");
                let (_, counters_span) = members("ArmCounters");
                assert_eq!(counters_span as usize, COUNTERS_LEN * 4);
                // The config is the paper kernel's, byte for byte.
                let config = members("Config");
                let paper = naga::front::wgsl::parse_str(&shader::kernel_source(precision)).unwrap();
                let ty = paper.types.iter().find(|(_, t)| t.name.as_deref() == Some("Config")).unwrap().1;
                let naga::TypeInner::Struct { members: pm, span } = &ty.inner else { panic!() };
                assert_eq!(config, (pm.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset)).collect(), *span));
                // The table's constants as the host computes them.
                let constant = |name: &str| -> u32 {
                    let c = module.constants.iter().find(|(_, c)| c.name.as_deref() == Some(name)).unwrap_or_else(|| panic!("no {name}")).1;
                    match module.global_expressions[c.init] {
                        naga::Expression::Literal(naga::Literal::U32(v)) => v,
                        ref e => panic!("{name} = {e:?}"),
                    }
                };
                assert_eq!(constant("STEP_ENTRY_LEN") as usize, layout.step_entry_len(), "{joints} joints");
                assert_eq!(constant("SIGNAL_LEN") as usize, layout.signal_len(), "{joints} joints");
                assert_eq!(constant("JOINT_LEN") as usize, JOINT_LEN);
                assert_eq!(constant("STATS_LEN") as usize, STATS_LEN);
            }
        }
    }

    /// The step table's entries are where the kernel reads them: the
    /// reference at the start, its middle, the shifts, and the padding.
    #[test]
    fn a_step_table_entry_holds_the_reference_and_the_shifts() {
        let layout = ChainLayout { joints: 3 };
        assert_eq!(layout.step_entry_len(), (2 + 2 * 14 + 18usize).next_multiple_of(4));
        let mut trajectory = JointSines::<f64, Chain>::zero();
        trajectory.harmonics = 1;
        for (j, sines) in trajectory.joint.iter_mut().enumerate().take(3) {
            sines.amp[0] = 1.0 + j as f64;
            sines.freq[0] = 2.0;
        }
        let integ = Integration { dt: 1e-3, steps: 10, tail_start: 5, divergence_limit: 1e3 };
        let table = step_table(layout, &trajectory, &integ, 4, 2);
        assert_eq!(table.len(), 3 * layout.step_entry_len());
        let entry = &table[layout.step_entry_len()..2 * layout.step_entry_len()];
        let [t0, t_mid, _] = integ.stage_times(5);
        assert_eq!((entry[0], entry[1]), (t0, t_mid));
        let start = trajectory.reference(t0, |v| v);
        let mid = trajectory.reference(t_mid, |v| v);
        assert_eq!(&entry[2..5], &start.q.0[..3]);
        assert_eq!(&entry[11..14], &start.qddd.0[..3]);
        assert_eq!(entry[14], start.qdd_norm);
        assert_eq!(&entry[16..19], &mid.q.0[..3]);
        assert_eq!(entry[29], mid.qdd_norm_rate);
        let shifts = crate::sim::rk4::StageShifts::new(&start, &mid, &trajectory.reference(integ.stage_times(5)[2], |v| v), integ.dt);
        assert_eq!(&entry[30..33], &shifts.e[0].0[..3]);
        assert_eq!(&entry[45..48], &shifts.edot[2].0[..3]);
        assert!(entry[48..].iter().all(|v| *v == 0.0));
    }
}
