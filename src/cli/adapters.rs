//! `rled adapters`: the CPU's SIMD paths and every wgpu adapter, with what
//! each can run.

use super::output::print;
use anyhow::Result;
use std::process::ExitCode;

pub(super) fn run() -> Result<ExitCode> {
    use crate::numeric::SimdPath;
    let current = SimdPath::current();
    let names: Vec<&str> = SimdPath::available().iter().map(|p| p.name()).collect();
    print(&format!(
        "CPU (--backend cpu): {}; paths this CPU has: {} (RLED_SIMD forces one{})\n\n",
        current.describe(),
        names.join(", "),
        if current == SimdPath::best() { "" } else { "; it does now" }
    ))?;
    let list = crate::gpu::list_adapters();
    if list.is_empty() {
        print("no adapters found. For a software Vulkan adapter install Mesa's lavapipe (apt-get install mesa-vulkan-drivers).\n")?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut out = String::new();
    for (i, a) in list.iter().enumerate() {
        out += &format!("[{i}] {}\n", a.name);
        out += &format!("    backend {}, type {}, driver {} ({})\n", a.backend, a.device_type, a.driver, a.driver_info);
        out += &format!("    SHADER_F64: {}\n", if a.shader_f64 { "yes (--precision f64 available)" } else { "no (f32 only)" });
        out += &format!(
            "    limits: storage binding {} MiB, uniform binding {} KiB{}, buffer {} MiB, {} workgroups per dimension, {} storage buffers per stage\n",
            a.max_storage_buffer_binding_size >> 20,
            a.max_uniform_buffer_binding_size >> 10,
            if a.max_uniform_buffer_binding_size < crate::gpu::layout::TABLE_BYTES as u64 { " (too small: the kernel needs 64)" } else { "" },
            a.max_buffer_size >> 20,
            a.max_compute_workgroups_per_dimension,
            a.max_storage_buffers_per_shader_stage
        );
        let joints = |p| crate::gpu::chain::max_joints(a, p);
        out += &format!(
            "    n-link kernel (an [arm] scenario's rled sweep): up to {} joints in f32, {} in f64, by its bindings\n",
            joints(crate::sim::Precision::F32),
            if a.shader_f64 { joints(crate::sim::Precision::F64).to_string() } else { "none".to_string() }
        );
    }
    print(&out)?;
    Ok(ExitCode::SUCCESS)
}
