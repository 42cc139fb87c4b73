//! An opened adapter: its device and queue, the kernel's module for one
//! precision, the bind group layout of the kernel's `@binding`s, and the
//! batch size the adapter's limits allow.

use super::adapters::{self, AdapterSelection, AdapterSummary};
use super::layout::{KernelLayout, LayoutF32, LayoutF64, TABLE_BYTES};
use super::shader;
use super::specialize::Specialization;
use super::GpuError;
use crate::sim::Precision;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// An opened adapter with the kernel compiled for one precision.
pub struct Gpu {
    /// The adapter, as `rled adapters` lists it.
    pub adapter: AdapterSummary,
    /// The precision the kernel was compiled for.
    pub precision: Precision,
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    pub(crate) module: wgpu::ShaderModule,
    pub(crate) pipeline_layout: wgpu::PipelineLayout,
    /// The kernel compiled per [`Specialization`], on first use.
    pub(crate) pipelines: Mutex<HashMap<Specialization, wgpu::ComputePipeline>>,
    pub(crate) bind_layout: wgpu::BindGroupLayout,
    lost: Arc<AtomicBool>,
    errors: Arc<Mutex<Vec<String>>>,
    /// Arms per batch that fit the adapter's buffer and dispatch limits.
    pub max_batch: usize,
    /// Bytes between the per-dispatch configs of a submission (the config's
    /// size rounded up to the adapter's storage offset alignment).
    pub(crate) config_stride: u64,
}

/// Bytes of one precision's (arm input, arm state, config).
fn struct_sizes<L: KernelLayout>() -> (usize, usize, usize) {
    (size_of::<L::Arm>(), size_of::<L::State>(), size_of::<L::Config>())
}

impl Gpu {
    /// Opens the best adapter ([`adapters::best`]'s order) for `precision`,
    /// or the first whose name contains `name_filter` (or `WGPU_ADAPTER_NAME`).
    pub fn open(name_filter: Option<&str>, precision: Precision) -> Result<Gpu, GpuError> {
        Self::open_adapter(&adapters::best(name_filter, precision)?, precision)
    }

    /// Opens the adapter `selection` names, for `precision`.
    pub fn select(selection: &AdapterSelection, precision: Precision) -> Result<Gpu, GpuError> {
        match selection {
            AdapterSelection::Best => Self::open(None, precision),
            AdapterSelection::Named(name) => Self::open(Some(name), precision),
            AdapterSelection::Index(i) => Self::open_adapter(&adapters::at_index(*i, precision)?, precision),
        }
    }

    fn open_adapter(adapter: &wgpu::Adapter, precision: Precision) -> Result<Gpu, GpuError> {
        let summary = adapters::summarize(adapter);
        let limits = adapter.limits();
        let (device, queue) = request_device(adapter, &summary, precision)?;
        let (lost, errors) = watch_errors(&device);
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("rled.wgsl"),
            source: wgpu::ShaderSource::Wgsl(shader::kernel_source(precision).into()),
        });
        if limits.max_uniform_buffer_binding_size < TABLE_BYTES as u64 {
            return Err(GpuError::Device {
                adapter: summary.name.clone(),
                reason: format!(
                    "its uniform bindings hold {} bytes, and the kernel's step table needs {} (WebGPU guarantees that many)",
                    limits.max_uniform_buffer_binding_size, TABLE_BYTES
                ),
            });
        }
        let bind_layout = bind_group_layout(&device);
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("rled"),
            bind_group_layouts: &[Some(&bind_layout)],
            immediate_size: 0,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader { adapter: summary.name.clone(), precision: precision.name(), reason: e.to_string() });
        }
        let (arm_size, state_size, config_size) = match precision {
            Precision::F32 => struct_sizes::<LayoutF32>(),
            Precision::F64 => struct_sizes::<LayoutF64>(),
        };
        let config_stride = (config_size as u64).next_multiple_of(limits.min_storage_buffer_offset_alignment.max(1) as u64);
        let binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let by_buffer = binding / arm_size.max(state_size) as u64;
        let by_dispatch = limits.max_compute_workgroups_per_dimension as u64 * shader::WORKGROUP_SIZE as u64;
        let max_batch = by_buffer.min(by_dispatch).min(1 << 22) as usize;
        Ok(Gpu {
            adapter: summary,
            precision,
            device,
            queue,
            module,
            pipeline_layout,
            pipelines: Mutex::new(HashMap::new()),
            bind_layout,
            lost,
            errors,
            max_batch,
            config_stride,
        })
    }

    /// What went wrong on the device since it opened, if anything.
    pub(crate) fn failure(&self) -> Option<String> {
        let errs = self.errors.lock().ok()?;
        if errs.is_empty() && !self.lost.load(Ordering::SeqCst) {
            None
        } else {
            Some(errs.join("; "))
        }
    }
}

fn request_device(
    adapter: &wgpu::Adapter,
    summary: &AdapterSummary,
    precision: Precision,
) -> Result<(wgpu::Device, wgpu::Queue), GpuError> {
    let mut features = wgpu::Features::empty();
    if precision == Precision::F64 {
        features |= wgpu::Features::SHADER_F64;
    }
    let desc = wgpu::DeviceDescriptor {
        label: Some("rled"),
        required_features: features,
        required_limits: adapter.limits(),
        experimental_features: wgpu::ExperimentalFeatures::default(),
        memory_hints: wgpu::MemoryHints::Performance,
        trace: wgpu::Trace::Off,
    };
    pollster::block_on(adapter.request_device(&desc)).map_err(|e| GpuError::Device { adapter: summary.name.clone(), reason: e.to_string() })
}

/// The device's loss and its uncaptured errors, collected for
/// [`Gpu::failure`] (without a handler wgpu panics on an uncaptured error).
fn watch_errors(device: &wgpu::Device) -> (Arc<AtomicBool>, Arc<Mutex<Vec<String>>>) {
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
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut v) = errors.lock() {
                v.push(e.to_string());
            }
        }));
    }
    (lost, errors)
}

/// The kernel's `@binding`s: the config (0) and the step table (3) are
/// bound at a dynamic offset, one window of each per dispatch of a
/// submission; the arms (1) and their states (2) whole.
fn bind_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let buffer = |binding: u32, ty: wgpu::BufferBindingType, has_dynamic_offset: bool| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset, min_binding_size: None },
        count: None,
    };
    let storage = |read_only| wgpu::BufferBindingType::Storage { read_only };
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("rled bindings"),
        entries: &[
            buffer(0, storage(true), true),
            buffer(1, storage(true), false),
            buffer(2, storage(false), false),
            buffer(3, wgpu::BufferBindingType::Uniform, true),
        ],
    })
}

impl Gpu {
    /// The kernel compiled for `spec` (compiled on first use, then kept).
    pub(crate) fn pipeline(&self, spec: Specialization) -> Result<wgpu::ComputePipeline, GpuError> {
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
}
