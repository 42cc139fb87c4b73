//! The adapters wgpu finds, what `rled adapters` says of them, and which
//! one a run takes: the best, one by name or index, or a Slurm task's GPU.

use super::GpuError;
use crate::sim::Precision;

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
    /// The kernel's step table needs 64 KiB ([`super::layout::TABLE_BYTES`]).
    pub max_uniform_buffer_binding_size: u64,
}

pub(crate) fn instance() -> wgpu::Instance {
    // Honours WGPU_BACKEND (and the other instance variables wgpu reads).
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

fn enumerate() -> Vec<wgpu::Adapter> {
    pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()))
}

pub(crate) fn summarize(a: &wgpu::Adapter) -> AdapterSummary {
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
pub(crate) fn list_adapters() -> Vec<AdapterSummary> {
    enumerate().iter().map(summarize).collect()
}

/// Which adapter to open.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum AdapterSelection {
    /// The best there is ([`super::Gpu::open`]'s order), or `WGPU_ADAPTER_NAME`'s.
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
pub(crate) fn slurm_adapter_index(env: impl Fn(&str) -> Option<String>, hardware: &[usize]) -> Option<usize> {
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

fn has_f64(a: &wgpu::Adapter) -> bool {
    a.features().contains(wgpu::Features::SHADER_F64)
}

/// The adapter [`super::Gpu::open`] takes: `name_filter` (or
/// `WGPU_ADAPTER_NAME`) as a case-insensitive substring of its name, with
/// SHADER_F64 when the precision is f64, preferring discrete GPUs
/// (integrated with `WGPU_POWER_PREF=low`), then virtual, then CPU
/// (software) adapters.
pub(crate) fn best(name_filter: Option<&str>, precision: Precision) -> Result<wgpu::Adapter, GpuError> {
    let adapters = enumerate();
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
    let mut usable: Vec<&wgpu::Adapter> = named.iter().copied().filter(|a| !wants_f64 || has_f64(a)).collect();
    if usable.is_empty() {
        return Err(GpuError::NoF64 { adapter: named[0].get_info().name });
    }
    usable.sort_by_key(|a| type_rank(a.get_info().device_type, low_power));
    Ok(usable[0].clone())
}

/// The adapter at index `i` of [`list_adapters`], if it can run `precision`.
pub(crate) fn at_index(i: usize, precision: Precision) -> Result<wgpu::Adapter, GpuError> {
    let adapters = enumerate();
    let Some(adapter) = adapters.get(i) else {
        return Err(GpuError::NoAdapter { detail: format!(" at index {i} (`rled adapters` lists {})", adapters.len()) });
    };
    if precision == Precision::F64 && !has_f64(adapter) {
        return Err(GpuError::NoF64 { adapter: adapter.get_info().name });
    }
    Ok(adapter.clone())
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
