//! The GPU path: the WGSL kernel of `shaders/` run with wgpu, one
//! invocation per arm, long horizons split into dispatches of a bounded
//! number of steps with the state kept in GPU buffers between them.
//!
//! The CPU reference (`plant`, `control`, `sim`) mirrors the kernel
//! function for function; `rled validate` and `tests/gpu.rs` hold the
//! two against each other.

pub mod layout;
pub mod shader;

use crate::control::theory::Theory;
use crate::control::{Law, RhoL};
use crate::montecarlo::sampling::ArmSample;
use crate::montecarlo::sweep::{ArmRecord, BatchRunner};
use crate::plant::{JointSines, MAX_HARMONICS};
use crate::scenario::Scenario;
use crate::sim::{ArmStats, Outcome, Precision};
use layout::*;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Why the GPU path could not run.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no usable GPU adapter{detail}. Install a GPU driver, or Mesa's software Vulkan driver lavapipe (Debian/Ubuntu: `apt-get install mesa-vulkan-drivers`), or run with --backend cpu")]
    NoAdapter { detail: String },
    #[error("adapter \"{adapter}\" has no SHADER_F64 support: use --precision f32, or an adapter with f64. Vulkan on NVIDIA, AMD and lavapipe has it, DX12 where the device reports double-precision shader ops; Metal (Apple) and GL never do (docs/validation.md)")]
    NoF64 { adapter: String },
    #[error("could not open adapter \"{adapter}\": {reason}")]
    Device { adapter: String, reason: String },
    #[error("the {precision} kernel did not compile on \"{adapter}\": {reason}")]
    Shader { adapter: String, precision: &'static str, reason: String },
    #[error("GPU failure in batch {batch} (arms {first}..{end}): {reason}; the batches before it are complete")]
    Batch { batch: usize, first: u64, end: u64, reason: String },
    #[error("{0}")]
    Unsupported(String),
}

/// What `rled adapters` lists about an adapter.
#[derive(Clone, Debug)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub driver_info: String,
    pub shader_f64: bool,
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
    pub max_compute_workgroups_per_dimension: u32,
    pub max_storage_buffers_per_shader_stage: u32,
    /// The kernel's step table needs 64 KiB ([`layout::TABLE_BYTES`]).
    pub max_uniform_buffer_binding_size: u64,
}

/// Points `XDG_RUNTIME_DIR` at the temporary folder when it is unset, as on
/// CI and in containers, where Mesa's Vulkan loader otherwise complains on
/// stderr ("XDG_RUNTIME_DIR is invalid"); compute needs no display.
///
/// # Safety
/// Changes the environment: call it while the process has one thread
/// (first thing in `main`), as `std::env::set_var` requires.
pub unsafe fn quiet_vulkan_loader() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // SAFETY: the caller guarantees no other thread exists.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir()) };
    }
}

fn instance() -> wgpu::Instance {
    // Honours WGPU_BACKEND (and the other instance variables wgpu reads).
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

fn summarize(a: &wgpu::Adapter) -> AdapterSummary {
    let info = a.get_info();
    let limits = a.limits();
    AdapterSummary {
        name: info.name,
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver: info.driver,
        driver_info: info.driver_info,
        shader_f64: a.features().contains(wgpu::Features::SHADER_F64),
        max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
        max_buffer_size: limits.max_buffer_size,
        max_compute_workgroups_per_dimension: limits.max_compute_workgroups_per_dimension,
        max_storage_buffers_per_shader_stage: limits.max_storage_buffers_per_shader_stage,
        max_uniform_buffer_binding_size: limits.max_uniform_buffer_binding_size,
    }
}

/// Every adapter wgpu finds (after `WGPU_BACKEND`).
pub fn list_adapters() -> Vec<AdapterSummary> {
    let inst = instance();
    pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all())).iter().map(summarize).collect()
}

/// Which adapter to open.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum AdapterSelection {
    /// The best there is ([`Gpu::open`]'s order), or `WGPU_ADAPTER_NAME`'s.
    #[default]
    Best,
    /// The first whose name contains this (case-insensitive).
    Named(String),
    /// The one at this index of [`list_adapters`] (`rled adapters`).
    Index(usize),
}

/// The adapter a task of a Slurm job should use, as an index of
/// [`list_adapters`]: one of the GPUs Slurm gave the job
/// (`SLURM_STEP_GPUS`, else `SLURM_JOB_GPUS`: the node's GPU indices), the
/// one for this task on the node (`SLURM_LOCALID`, modulo their count).
/// `hardware` are the indices of the hardware adapters the process sees. If
/// it sees no more of them than Slurm gave (device cgroups hide the
/// others), the task takes its place among the visible ones; else the GPU
/// of that node index, on the assumption (true for Vulkan on NVIDIA and AMD
/// drivers, which enumerate by PCI bus) that adapters come in the node's
/// GPU order. None outside a job with GPUs.
pub fn slurm_adapter_index(env: impl Fn(&str) -> Option<String>, hardware: &[usize]) -> Option<usize> {
    let list = env("SLURM_STEP_GPUS").or_else(|| env("SLURM_JOB_GPUS"))?;
    let gpus: Vec<usize> = list.split(',').filter_map(|g| g.trim().parse().ok()).collect();
    if gpus.is_empty() || hardware.is_empty() {
        return None;
    }
    let local: usize = env("SLURM_LOCALID").and_then(|v| v.trim().parse().ok()).unwrap_or(0);
    let mine = local % gpus.len();
    if hardware.len() <= gpus.len() {
        hardware.get(mine % hardware.len()).copied()
    } else {
        hardware.get(gpus[mine]).copied()
    }
}

fn type_rank(t: wgpu::DeviceType, low_power: bool) -> u32 {
    use wgpu::DeviceType::*;
    match (t, low_power) {
        (DiscreteGpu, false) | (IntegratedGpu, true) => 0,
        (IntegratedGpu, false) | (DiscreteGpu, true) => 1,
        (VirtualGpu, _) => 2,
        (Cpu, _) => 3,
        (Other, _) => 4,
    }
}

/// An opened adapter with the kernel compiled for one precision.
pub struct Gpu {
    pub adapter: AdapterSummary,
    pub precision: Precision,
    device: wgpu::Device,
    queue: wgpu::Queue,
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    /// The kernel compiled per [`Specialization`], on first use.
    pipelines: Mutex<HashMap<Specialization, wgpu::ComputePipeline>>,
    bind_layout: wgpu::BindGroupLayout,
    lost: Arc<AtomicBool>,
    errors: Arc<Mutex<Vec<String>>>,
    /// Arms per batch that fit the adapter's buffer and dispatch limits.
    pub max_batch: usize,
    /// Bytes between the per-dispatch configs of a submission (the config's
    /// size rounded up to the adapter's storage offset alignment).
    config_stride: u64,
}

impl Gpu {
    /// Picks an adapter: `name_filter` (or `WGPU_ADAPTER_NAME`) as a
    /// case-insensitive substring of its name, with SHADER_F64 when the
    /// precision is f64, preferring discrete GPUs (integrated with
    /// `WGPU_POWER_PREF=low`), then virtual, then CPU (software) adapters.
    pub fn open(name_filter: Option<&str>, precision: Precision) -> Result<Gpu, GpuError> {
        let inst = instance();
        let adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
        let env_name = std::env::var("WGPU_ADAPTER_NAME").ok();
        let filter = name_filter.map(str::to_string).or(env_name).map(|f| f.to_lowercase());
        let low_power = wgpu::PowerPreference::from_env() == Some(wgpu::PowerPreference::LowPower);
        let named: Vec<&wgpu::Adapter> =
            adapters.iter().filter(|a| filter.as_ref().is_none_or(|f| a.get_info().name.to_lowercase().contains(f))).collect();
        if named.is_empty() {
            let found: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
            let detail = match (&filter, found.is_empty()) {
                (_, true) => String::new(),
                (Some(f), false) => format!(" matching \"{f}\" (found: {})", found.join(", ")),
                (None, false) => String::new(),
            };
            return Err(GpuError::NoAdapter { detail });
        }
        let wants_f64 = precision == Precision::F64;
        let mut usable: Vec<&wgpu::Adapter> =
            named.iter().copied().filter(|a| !wants_f64 || a.features().contains(wgpu::Features::SHADER_F64)).collect();
        if usable.is_empty() {
            return Err(GpuError::NoF64 { adapter: named[0].get_info().name });
        }
        usable.sort_by_key(|a| type_rank(a.get_info().device_type, low_power));
        Self::open_adapter(usable[0], precision)
    }

    /// Opens the adapter `selection` names, for `precision`.
    pub fn select(selection: &AdapterSelection, precision: Precision) -> Result<Gpu, GpuError> {
        match selection {
            AdapterSelection::Best => Self::open(None, precision),
            AdapterSelection::Named(name) => Self::open(Some(name), precision),
            AdapterSelection::Index(i) => {
                let adapters = pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()));
                let Some(adapter) = adapters.get(*i) else {
                    return Err(GpuError::NoAdapter { detail: format!(" at index {i} (`rled adapters` lists {})", adapters.len()) });
                };
                if precision == Precision::F64 && !adapter.features().contains(wgpu::Features::SHADER_F64) {
                    return Err(GpuError::NoF64 { adapter: adapter.get_info().name });
                }
                Self::open_adapter(adapter, precision)
            }
        }
    }

    fn open_adapter(adapter: &wgpu::Adapter, precision: Precision) -> Result<Gpu, GpuError> {
        let summary = summarize(adapter);
        let mut features = wgpu::Features::empty();
        if precision == Precision::F64 {
            features |= wgpu::Features::SHADER_F64;
        }
        let limits = adapter.limits();
        let desc = wgpu::DeviceDescriptor {
            label: Some("rled"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::default(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc))
            .map_err(|e| GpuError::Device { adapter: summary.name.clone(), reason: e.to_string() })?;
        let lost = Arc::new(AtomicBool::new(false));
        let errors = Arc::new(Mutex::new(Vec::new()));
        {
            let lost = lost.clone();
            let errors = errors.clone();
            device.set_device_lost_callback(move |reason, msg| {
                lost.store(true, Ordering::SeqCst);
                if let Ok(mut e) = errors.lock() {
                    e.push(format!("device lost ({reason:?}): {msg}"));
                }
            });
        }
        {
            let errors = errors.clone();
            // Without a handler wgpu panics on an uncaptured error.
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                if let Ok(mut v) = errors.lock() {
                    v.push(e.to_string());
                }
            }));
        }
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("rled.wgsl"),
            source: wgpu::ShaderSource::Wgsl(shader::kernel_source(precision).into()),
        });
        if limits.max_uniform_buffer_binding_size < layout::TABLE_BYTES as u64 {
            return Err(GpuError::Device {
                adapter: summary.name.clone(),
                reason: format!(
                    "its uniform bindings hold {} bytes, and the kernel's step table needs {} (WebGPU guarantees that many)",
                    limits.max_uniform_buffer_binding_size,
                    layout::TABLE_BYTES
                ),
            });
        }
        // The config (0) and the step table (3) are bound at a dynamic offset:
        // one window of each per dispatch of a submission.
        let buffer = |binding: u32, ty: wgpu::BufferBindingType, has_dynamic_offset: bool| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset, min_binding_size: None },
            count: None,
        };
        let storage = |read_only| wgpu::BufferBindingType::Storage { read_only };
        let bind_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("rled bindings"),
            entries: &[
                buffer(0, storage(true), true),
                buffer(1, storage(true), false),
                buffer(2, storage(false), false),
                buffer(3, wgpu::BufferBindingType::Uniform, true),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("rled"),
            bind_group_layouts: &[Some(&bind_layout)],
            immediate_size: 0,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader { adapter: summary.name.clone(), precision: precision.name(), reason: e.to_string() });
        }
        let (arm_size, state_size, config_size) = match precision {
            Precision::F32 => (std::mem::size_of::<GpuArmF32>(), std::mem::size_of::<GpuStateF32>(), std::mem::size_of::<GpuConfigF32>()),
            Precision::F64 => (std::mem::size_of::<GpuArmF64>(), std::mem::size_of::<GpuStateF64>(), std::mem::size_of::<GpuConfigF64>()),
        };
        let config_stride = (config_size as u64).next_multiple_of(limits.min_storage_buffer_offset_alignment.max(1) as u64);
        let binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let by_buffer = binding / arm_size.max(state_size) as u64;
        let by_dispatch = limits.max_compute_workgroups_per_dimension as u64 * shader::WORKGROUP_SIZE as u64;
        let max_batch = by_buffer.min(by_dispatch).min(1 << 22) as usize;
        let pipelines = Mutex::new(HashMap::new());
        Ok(Gpu {
            adapter: summary,
            precision,
            device,
            queue,
            module,
            pipeline_layout,
            pipelines,
            bind_layout,
            lost,
            errors,
            max_batch,
            config_stride,
        })
    }

    /// The kernel compiled for `spec` (compiled on first use, then kept).
    fn pipeline(&self, spec: Specialization) -> Result<wgpu::ComputePipeline, GpuError> {
        let mut cache = self.pipelines.lock().map_err(|_| GpuError::Unsupported("the pipeline cache was poisoned".into()))?;
        if let Some(p) = cache.get(&spec) {
            return Ok(p.clone());
        }
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let constants = spec.constants();
        let pipeline = self.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("rled main"),
            layout: Some(&self.pipeline_layout),
            module: &self.module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions { constants: &constants, ..Default::default() },
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            let reason = format!("{e} (pipeline constants {spec:?})");
            return Err(GpuError::Shader { adapter: self.adapter.name.clone(), precision: self.precision.name(), reason });
        }
        cache.insert(spec, pipeline.clone());
        Ok(pipeline)
    }

    fn failure(&self) -> Option<String> {
        let errs = self.errors.lock().ok()?;
        if errs.is_empty() && !self.lost.load(Ordering::SeqCst) {
            None
        } else {
            Some(errs.join("; "))
        }
    }
}

/// The kernel's pipeline constants (its WGSL `override`s): the settings that
/// decide its branches and loop trip counts, fixed when a pipeline is
/// compiled, so that the driver compiles only the code that runs (lavapipe
/// runs both sides of a branch on a uniform run-time value).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Specialization {
    pub robust: bool,
    /// ρ_L in the polynomial form of model.md §5 (else the box form).
    pub rho_l_poly: bool,
    /// The corrective law models the disturbances.
    pub knows_disturbance: bool,
    /// An arm of the batch, or the corrective law's model, has Coulomb friction.
    pub has_coulomb: bool,
    /// ρ_E is the constant ζE0 (ζE1 = ζE2 = 0).
    pub rho_e_constant: bool,
    /// Active harmonics of the disturbances.
    pub n_torque: u32,
    pub n_voltage: u32,
}

impl Specialization {
    /// The kernel a batch of a scenario's arms needs.
    pub fn for_batch(scenario: &Scenario, samples: &[ArmSample]) -> Specialization {
        let c = scenario.controller_for(&scenario.single_arm());
        let (robust, rho_l_poly, rho_e_constant) = match &c.law {
            Law::Robust(r) => (true, matches!(r.rho_l, RhoL::Poly(_)), r.rho_e_constant),
            Law::Corrective { .. } => (false, false, false),
        };
        let harmonics = |f: fn(&ArmSample) -> usize| samples.iter().map(f).max().unwrap_or(0) as u32;
        Specialization {
            robust,
            rho_l_poly,
            knows_disturbance: scenario.corrective().is_some_and(|c| c.knows_disturbance),
            has_coulomb: samples.iter().any(|s| scenario.controller_for(&s.arm).coulomb),
            rho_e_constant,
            // Every arm of a sweep carries the same number of harmonics.
            n_torque: harmonics(|s| s.arm.disturbance.torque.harmonics),
            n_voltage: harmonics(|s| s.arm.disturbance.voltage.harmonics),
        }
    }

    /// The values of the kernel's `override`s, by name.
    pub fn constants(&self) -> [(&'static str, f64); 7] {
        [
            ("KIND", self.robust as u32 as f64),
            ("RHO_L_FORM", self.rho_l_poly as u32 as f64),
            ("KNOWS_DISTURBANCE", self.knows_disturbance as u32 as f64),
            ("HAS_COULOMB", self.has_coulomb as u32 as f64),
            ("RHO_E_CONSTANT", self.rho_e_constant as u32 as f64),
            ("N_TORQUE", self.n_torque as f64),
            ("N_VOLTAGE", self.n_voltage as f64),
        ]
    }
}

/// Kernel settings of a scenario, in f64 (converted for the f32 kernel).
pub fn kernel_config(scenario: &Scenario) -> GpuConfigF64 {
    let integ = scenario.integration();
    // The controller's arm-independent part (the corrective law's disturbance
    // model is per arm and read from the arm's own disturbance in the kernel).
    let c = scenario.controller_for(&scenario.single_arm());
    let mut cfg = GpuConfigF64 {
        n_arms: 0,
        step_begin: 0,
        step_count: 0,
        steps_total: integ.steps as u32,
        tail_start: integ.tail_start as u32,
        _pad0: 0,
        anchor_time: 0.0,
        dt: integ.dt,
        divergence_limit: integ.divergence_limit,
        alpha: c.alpha,
        k_l: c.k_l,
        k_e: c.k_e,
        inv_vs: c.inv_vs,
        inv_k_lower: 1.0,
        eps_l: 1.0,
        eps_e: 1.0,
        unit: 1.0,
        rho_l: [0.0; 6],
        rho_e: [0.0; 3],
        model: [0.0; 16],
    };
    match &c.law {
        Law::Robust(r) => {
            cfg.inv_k_lower = r.inv_k_lower;
            cfg.eps_l = r.eps_l;
            cfg.eps_e = r.eps_e;
            match r.rho_l {
                RhoL::Box(b) => cfg.rho_l = [b.m_bar, b.c_bar, b.g_bar, b.f_bar, b.fs_bar, b.tl_bar],
                RhoL::Poly(z) => cfg.rho_l[..3].copy_from_slice(&z),
            }
            cfg.rho_e = r.rho_e;
        }
        Law::Corrective { model, .. } => cfg.model[..15].copy_from_slice(&model.to_array()),
    }
    cfg
}

/// The kernel's step table for steps `begin` … `begin + count` (one entry per
/// step and one more, whose start is the last step's end; layout at
/// [`STEP_ENTRY_LEN`]): what every arm shares, computed once per dispatch in
/// f64 at the times and with the functions of the CPU's step loop.
pub fn step_table(trajectory: &JointSines<f64>, integ: &crate::sim::Integration, begin: u64, count: u64) -> Vec<[f64; STEP_ENTRY_LEN]> {
    let reference = |t: f64| trajectory.reference(t, |v| v);
    (begin..=begin + count)
        .map(|k| {
            let [t0, t_mid, t_end] = integ.stage_times(k);
            let (start, mid, end) = (reference(t0), reference(t_mid), reference(t_end));
            let shifts = crate::sim::rk4::StageShifts::new(&start, &mid, &end, integ.dt);
            let mut entry = [0.0; STEP_ENTRY_LEN];
            entry[0] = t0;
            entry[1] = t_mid;
            let flat = |r: &crate::plant::Reference<f64>| {
                [
                    r.q.x,
                    r.q.y,
                    r.qd.x,
                    r.qd.y,
                    r.qdd.x,
                    r.qdd.y,
                    r.qddd.x,
                    r.qddd.y,
                    r.sin_q.x,
                    r.sin_q.y,
                    r.cos_q.x,
                    r.cos_q.y,
                    r.qdd_norm,
                    r.qdd_norm_rate,
                ]
            };
            entry[ENTRY_REFERENCE..ENTRY_REFERENCE + REFERENCE_LEN].copy_from_slice(&flat(&start));
            entry[ENTRY_REFERENCE + REFERENCE_LEN..ENTRY_SHIFTS].copy_from_slice(&flat(&mid));
            for (j, v) in shifts.e.iter().chain(&shifts.edot).enumerate() {
                entry[ENTRY_SHIFTS + 2 * j] = v.x;
                entry[ENTRY_SHIFTS + 2 * j + 1] = v.y;
            }
            entry
        })
        .collect()
}

/// [bias_1, bias_2, then per joint and harmonic: amp, freq, phase].
pub fn signal_array(s: &JointSines<f64>) -> [f64; SIGNAL_LEN] {
    let mut a = [0.0; SIGNAL_LEN];
    a[0] = s.joint[0].bias;
    a[1] = s.joint[1].bias;
    for (j, sines) in s.joint.iter().enumerate() {
        for h in 0..MAX_HARMONICS {
            let base = 2 + (j * MAX_HARMONICS + h) * 3;
            a[base] = sines.amp[h];
            a[base + 1] = sines.freq[h];
            a[base + 2] = sines.phase[h];
        }
    }
    a
}

/// One arm's kernel input.
pub fn kernel_arm(sample: &ArmSample, theory: Option<&Theory>) -> GpuArmF64 {
    let a = &sample.arm;
    let mut params = [0.0; 16];
    params[..15].copy_from_slice(&a.params.to_array());
    GpuArmF64 {
        params,
        torque: signal_array(&a.disturbance.torque),
        voltage: signal_array(&a.disturbance.voltage),
        init: [a.e0.x, a.e0.y, a.edot0.x, a.edot0.y],
        theory: theory.map_or([0.0; 6], |t| [t.a, t.b, t.lambda, t.v_ult_pred, t.lambda2 / t.lambda1, 0.0]),
    }
}

fn f32s<const N: usize>(a: [f64; N]) -> [f32; N] {
    a.map(|v| v as f32)
}

fn config_f32(c: &GpuConfigF64) -> GpuConfigF32 {
    GpuConfigF32 {
        n_arms: c.n_arms,
        step_begin: c.step_begin,
        step_count: c.step_count,
        steps_total: c.steps_total,
        tail_start: c.tail_start,
        _pad0: 0,
        anchor_time: c.anchor_time as f32,
        dt: c.dt as f32,
        divergence_limit: c.divergence_limit as f32,
        alpha: c.alpha as f32,
        k_l: c.k_l as f32,
        k_e: c.k_e as f32,
        inv_vs: c.inv_vs as f32,
        inv_k_lower: c.inv_k_lower as f32,
        eps_l: c.eps_l as f32,
        eps_e: c.eps_e as f32,
        unit: c.unit as f32,
        rho_l: f32s(c.rho_l),
        rho_e: f32s(c.rho_e),
        model: f32s(c.model),
    }
}

fn arm_f32(a: &GpuArmF64) -> GpuArmF32 {
    GpuArmF32 { params: f32s(a.params), torque: f32s(a.torque), voltage: f32s(a.voltage), init: f32s(a.init), theory: f32s(a.theory) }
}

/// A kernel state read back, in f64.
struct StateOut {
    stats: [f64; STATS_LEN],
    status: u32,
    step: u32,
    /// The hypothesis window: its start, the steps held, whether none is open.
    window: (u64, u64, bool),
}

/// Upper bound of `steps_per_dispatch`, the steps of one submission: its
/// step tables take 64 KiB per [`steps_per_table`] steps (11 MiB at most in
/// f64), and it runs unchecked by the host for as long.
pub const MAX_STEPS_PER_DISPATCH: u32 = 32768;

/// Settings of a GPU batch run.
#[derive(Clone, Copy, Debug)]
pub struct DispatchSettings {
    /// RK4 steps per submission (bounds how long the GPU runs between the
    /// host's checks). A submission is split into dispatches of at most
    /// [`steps_per_table`] steps (371 in f32, 185 in f64), each with its
    /// window of the step table, so a dispatch's step loop stays far below
    /// lavapipe's loop limiter (65535 iterations).
    pub steps_per_dispatch: u32,
    /// Longest wait for one submission before the run is declared hung.
    pub timeout: Duration,
}

impl Default for DispatchSettings {
    fn default() -> Self {
        Self { steps_per_dispatch: 2000, timeout: Duration::from_secs(600) }
    }
}

impl Gpu {
    /// Runs one batch of sampled arms to the end of the horizon.
    /// `batch` numbers the batch in error messages; `on_dispatch(done_steps)`
    /// reports progress after each dispatch.
    pub fn run_batch(
        &self,
        scenario: &Scenario,
        samples: &[ArmSample],
        theories: &[Option<Theory>],
        batch: usize,
        settings: &DispatchSettings,
        mut on_dispatch: impl FnMut(u32),
    ) -> Result<Vec<ArmRecord>, GpuError> {
        let fail = |reason: String| GpuError::Batch {
            batch,
            first: samples.first().map_or(0, |s| s.index),
            end: samples.last().map_or(0, |s| s.index + 1),
            reason,
        };
        if samples.is_empty() {
            return Ok(Vec::new());
        }
        if samples.len() > self.max_batch {
            return Err(fail(format!("{} arms exceed this adapter's batch limit of {}", samples.len(), self.max_batch)));
        }
        let integ = scenario.integration();
        if settings.steps_per_dispatch > MAX_STEPS_PER_DISPATCH {
            return Err(GpuError::Unsupported(format!(
                "--steps-per-dispatch {} exceeds {MAX_STEPS_PER_DISPATCH} (the step tables of one submission would pass 11 MiB)",
                settings.steps_per_dispatch
            )));
        }
        if integ.steps > u32::MAX as u64 - settings.steps_per_dispatch as u64 {
            return Err(GpuError::Unsupported(format!("{} steps are more than the GPU kernel counts (2^32)", integ.steps)));
        }
        let spec = Specialization::for_batch(scenario, samples);
        let pipeline = self.pipeline(spec)?;
        let mut cfg = kernel_config(scenario);
        cfg.n_arms = samples.len() as u32;
        cfg.step_count = settings.steps_per_dispatch.max(1);
        let arms64: Vec<GpuArmF64> = samples.iter().zip(theories).map(|(s, t)| kernel_arm(s, t.as_ref())).collect();
        let (arm_bytes, state_size): (Vec<u8>, usize) = match self.precision {
            Precision::F64 => (bytemuck::cast_slice(&arms64).to_vec(), std::mem::size_of::<GpuStateF64>()),
            Precision::F32 => {
                let a: Vec<GpuArmF32> = arms64.iter().map(arm_f32).collect();
                (bytemuck::cast_slice(&a).to_vec(), std::mem::size_of::<GpuStateF32>())
            }
        };
        let config_bytes = |c: &GpuConfigF64| -> Vec<u8> {
            match self.precision {
                Precision::F64 => bytemuck::bytes_of(c).to_vec(),
                Precision::F32 => bytemuck::bytes_of(&config_f32(c)).to_vec(),
            }
        };
        let dev = &self.device;
        let make = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            dev.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        let su = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        // A submission of `step_count` steps is split into dispatches of at
        // most `slice_steps`, each with its own config and step table at a
        // dynamic offset (the table's uniform window bounds a dispatch).
        let submission_steps = cfg.step_count;
        let slice_steps = steps_per_table(self.precision.bytes());
        let slices = submission_steps.div_ceil(slice_steps) as u64;
        let config_size = config_bytes(&cfg).len() as u64;
        let config_buf = make("config", self.config_stride * slices, su);
        let table_buf = make("steps", TABLE_BYTES as u64 * slices, wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST);
        let arms_buf = make("arms", arm_bytes.len() as u64, su);
        let states_len = (state_size * samples.len()) as u64;
        let states_buf = make("states", states_len, su | wgpu::BufferUsages::COPY_SRC);
        let readback = make("readback", states_len, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);
        let trajectory = scenario.controller_for(&scenario.single_arm()).trajectory;
        self.queue.write_buffer(&arms_buf, 0, &arm_bytes);
        self.queue.write_buffer(&states_buf, 0, &vec![0u8; states_len as usize]);
        let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("rled"),
            layout: &self.bind_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &config_buf,
                        offset: 0,
                        size: std::num::NonZeroU64::new(config_size),
                    }),
                },
                wgpu::BindGroupEntry { binding: 1, resource: arms_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: states_buf.as_entire_binding() },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &table_buf,
                        offset: 0,
                        size: std::num::NonZeroU64::new(TABLE_BYTES as u64),
                    }),
                },
            ],
        });
        let groups = (samples.len() as u32).div_ceil(shader::WORKGROUP_SIZE);
        let mut step = 0u32;
        let anchor_period = crate::sim::harmonics::anchor_period(self.precision.epsilon());
        loop {
            let submission_end = (step as u64 + submission_steps as u64).min(cfg.steps_total as u64) as u32;
            let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("rled steps") });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("rled steps"), timestamp_writes: None });
                pass.set_pipeline(&pipeline);
                let mut begin = step;
                let mut slice = 0u64;
                // At least one dispatch: a horizon of no steps still records step 0.
                while begin < submission_end || (slice == 0 && begin == submission_end) {
                    cfg.step_begin = begin;
                    cfg.step_count = slice_steps.min(submission_end - begin).max(1);
                    cfg.anchor_time = integ.stage_times(begin as u64 - begin as u64 % anchor_period)[0];
                    let table = step_table(&trajectory, &integ, begin as u64, cfg.step_count as u64);
                    let table_bytes: Vec<u8> = match self.precision {
                        Precision::F64 => bytemuck::cast_slice(&table).to_vec(),
                        Precision::F32 => bytemuck::cast_slice(&table.iter().map(|e| f32s(*e)).collect::<Vec<_>>()).to_vec(),
                    };
                    debug_assert!(table_bytes.len() <= TABLE_BYTES, "a dispatch's step table overflows its window");
                    let (config_offset, table_offset) = (slice * self.config_stride, slice * TABLE_BYTES as u64);
                    self.queue.write_buffer(&config_buf, config_offset, &config_bytes(&cfg));
                    self.queue.write_buffer(&table_buf, table_offset, &table_bytes);
                    pass.set_bind_group(0, &bind, &[config_offset as u32, table_offset as u32]);
                    pass.dispatch_workgroups(groups, 1, 1);
                    begin += cfg.step_count;
                    slice += 1;
                }
            }
            let last = submission_end >= cfg.steps_total;
            if last {
                enc.copy_buffer_to_buffer(&states_buf, 0, &readback, 0, states_len);
            }
            let index = self.queue.submit([enc.finish()]);
            dev.poll(wgpu::PollType::Wait { submission_index: Some(index), timeout: Some(settings.timeout) })
                .map_err(|e| fail(format!("waiting for the submission at step {step}: {e}")))?;
            if let Some(e) = self.failure() {
                return Err(fail(e));
            }
            step = submission_end;
            on_dispatch(step);
            if last {
                break;
            }
        }
        let slice = readback.slice(..);
        let mapped = Arc::new(Mutex::new(None));
        {
            let mapped = mapped.clone();
            slice.map_async(wgpu::MapMode::Read, move |r| {
                if let Ok(mut m) = mapped.lock() {
                    *m = Some(r);
                }
            });
        }
        dev.poll(wgpu::PollType::Wait { submission_index: None, timeout: Some(settings.timeout) })
            .map_err(|e| fail(format!("reading the results back: {e}")))?;
        match mapped.lock().ok().and_then(|m| m.clone()) {
            Some(Ok(())) => {}
            Some(Err(e)) => return Err(fail(format!("mapping the results: {e}"))),
            None => return Err(fail("the results buffer was never mapped".into())),
        }
        let view = slice.get_mapped_range().map_err(|e| fail(format!("reading the results: {e}")))?;
        let states: Vec<StateOut> = match self.precision {
            Precision::F64 => bytemuck::cast_slice::<u8, GpuStateF64>(&view)
                .iter()
                .map(|s| StateOut {
                    stats: s.stats,
                    status: s.status,
                    step: s.diverged_step,
                    window: (s.hyp_start as u64, s.held_count as u64, s.pending != 0),
                })
                .collect(),
            Precision::F32 => bytemuck::cast_slice::<u8, GpuStateF32>(&view)
                .iter()
                .map(|s| StateOut {
                    stats: s.stats.map(f64::from),
                    status: s.status,
                    step: s.diverged_step,
                    window: (s.hyp_start as u64, s.held_count as u64, s.pending != 0),
                })
                .collect(),
        };
        drop(view);
        readback.unmap();
        // Every arm still running must have done every step: a driver that
        // ends a shader early (lavapipe's loop limiter stops a dispatch after
        // 65535 loop iterations) would otherwise return short statistics.
        if let Some((i, st)) = states.iter().enumerate().find(|(_, s)| s.status == 0 && s.step != cfg.steps_total) {
            return Err(fail(format!(
                "arm {} stopped at step {} of {} without diverging: the driver ended the shader early (try a smaller --steps-per-dispatch)",
                samples[i].index, st.step, cfg.steps_total
            )));
        }
        let robust = spec.robust;
        let tail_samples = integ.steps + 1 - integ.tail_start;
        Ok(samples
            .iter()
            .zip(theories)
            .zip(states)
            .map(|((sample, theory), st)| ArmRecord {
                design: 0,
                sample: *sample,
                outcome: if st.status == 0 {
                    let mut stats = ArmStats::from_accumulated(st.stats, tail_samples, robust);
                    if robust {
                        let (start, held, pending) = st.window;
                        crate::sim::hypothesis::window_results(start, held, pending, integ.steps, integ.dt, &mut stats);
                    }
                    Outcome::Ok(stats)
                } else {
                    Outcome::Diverged { step: st.step as u64 }
                },
                theory: *theory,
            })
            .collect())
    }
}

/// The GPU backend of a sweep: batches split to the adapter's limits.
pub struct GpuRunner {
    pub gpu: Gpu,
    pub settings: DispatchSettings,
}

impl BatchRunner for GpuRunner {
    type Error = GpuError;
    fn run_batch(
        &mut self,
        scenario: &Scenario,
        batch: usize,
        samples: &[ArmSample],
        progress: &std::sync::atomic::AtomicU64,
    ) -> Result<Vec<ArmRecord>, GpuError> {
        let steps = scenario.integration().steps.max(1);
        let mut out = Vec::with_capacity(samples.len());
        for chunk in samples.chunks(self.gpu.max_batch.max(1)) {
            let theories: Vec<Option<Theory>> = chunk.iter().map(|s| scenario.arm_theory(&s.arm)).collect();
            let mut reported = 0u64;
            let records = self.gpu.run_batch(scenario, chunk, &theories, batch, &self.settings, |step| {
                let done = chunk.len() as u64 * step as u64 / steps;
                progress.fetch_add(done - reported, Ordering::Relaxed);
                reported = done;
            })?;
            out.extend(records);
        }
        Ok(out)
    }
}

/// What `probe_f64_math` returns: per input, [r_sin, r_cos, r_exp, r_tanh] of
/// the f64 WGSL library, and the builtin `sin` for comparison.
pub struct F64MathProbe {
    pub ours: Vec<[f64; 4]>,
    pub builtin_sin: Vec<f64>,
}

const PROBE_KERNEL: &str = r#"
@group(0) @binding(0) var<storage, read> xs: array<f64>;
@group(0) @binding(1) var<storage, read_write> out: array<f64>;
@compute @workgroup_size(64)
fn probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&xs) { return; }
    let x = xs[i];
    out[5u * i] = r_sin(x);
    out[5u * i + 1u] = r_cos(x);
    out[5u * i + 2u] = r_exp(x);
    out[5u * i + 3u] = r_tanh(x);
    out[5u * i + 4u] = sin(x);
}
"#;

/// Runs the f64 math library of the kernel (and the builtin sin) on inputs;
/// the probe behind the test that catches NaN-returning f64 builtins.
pub fn probe_f64_math(gpu: &Gpu, xs: &[f64]) -> Result<F64MathProbe, GpuError> {
    let dev = &gpu.device;
    let fail = |r: String| GpuError::Batch { batch: 0, first: 0, end: xs.len() as u64, reason: r };
    let scope = dev.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("f64 probe"),
        source: wgpu::ShaderSource::Wgsl(format!("{}\n{PROBE_KERNEL}", shader::REAL_F64).into()),
    });
    let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("f64 probe"),
        layout: None,
        module: &module,
        entry_point: Some("probe"),
        compilation_options: Default::default(),
        cache: None,
    });
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(GpuError::Shader { adapter: gpu.adapter.name.clone(), precision: "f64 probe", reason: e.to_string() });
    }
    let make = |size: u64, usage: wgpu::BufferUsages| {
        dev.create_buffer(&wgpu::BufferDescriptor { label: None, size, usage, mapped_at_creation: false })
    };
    let input = make((xs.len() * 8) as u64, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST);
    let out_len = (xs.len() * 5 * 8) as u64;
    let output = make(out_len, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC);
    let readback = make(out_len, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);
    gpu.queue.write_buffer(&input, 0, bytemuck::cast_slice(xs));
    let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: input.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: output.as_entire_binding() },
        ],
    });
    let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
    {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: None, timestamp_writes: None });
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups((xs.len() as u32).div_ceil(64), 1, 1);
    }
    enc.copy_buffer_to_buffer(&output, 0, &readback, 0, out_len);
    gpu.queue.submit([enc.finish()]);
    let slice = readback.slice(..);
    slice.map_async(wgpu::MapMode::Read, |_| {});
    dev.poll(wgpu::PollType::Wait { submission_index: None, timeout: Some(Duration::from_secs(60)) }).map_err(|e| fail(e.to_string()))?;
    let view = slice.get_mapped_range().map_err(|e| fail(e.to_string()))?;
    let v: &[f64] = bytemuck::cast_slice(&view);
    let ours = (0..xs.len()).map(|i| [v[5 * i], v[5 * i + 1], v[5 * i + 2], v[5 * i + 3]]).collect();
    let builtin_sin = (0..xs.len()).map(|i| v[5 * i + 4]).collect();
    Ok(F64MathProbe { ours, builtin_sin })
}

#[cfg(test)]
mod slurm_tests {
    use super::slurm_adapter_index;

    fn pick(vars: &[(&str, &str)], hardware: &[usize]) -> Option<usize> {
        slurm_adapter_index(|k| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string()), hardware)
    }

    #[test]
    fn each_task_takes_the_gpu_slurm_gave_it() {
        // All four GPUs of the node visible (adapter 0 is lavapipe, 1..=4 the GPUs):
        // the task takes the GPU of its node index.
        let all = [1, 2, 3, 4];
        assert_eq!(pick(&[("SLURM_STEP_GPUS", "2")], &all), Some(3));
        assert_eq!(pick(&[("SLURM_JOB_GPUS", "1,3"), ("SLURM_LOCALID", "1")], &all), Some(4));
        // The step's GPUs win over the job's.
        assert_eq!(pick(&[("SLURM_JOB_GPUS", "0,1,2,3"), ("SLURM_STEP_GPUS", "3")], &all), Some(4));
        // Device cgroups show only the allocated GPU: it is the one, whatever its node index.
        assert_eq!(pick(&[("SLURM_STEP_GPUS", "2")], &[1]), Some(1));
        assert_eq!(pick(&[("SLURM_STEP_GPUS", "2,3"), ("SLURM_LOCALID", "1")], &[1, 2]), Some(2));
        // Outside a job with GPUs, or with none visible: no choice.
        assert_eq!(pick(&[], &all), None);
        assert_eq!(pick(&[("SLURM_STEP_GPUS", "")], &all), None);
        assert_eq!(pick(&[("SLURM_STEP_GPUS", "0")], &[]), None);
        // An index past the visible adapters is no choice either.
        assert_eq!(pick(&[("SLURM_STEP_GPUS", "7")], &all), None);
    }
}
