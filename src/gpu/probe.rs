//! The f64 math library of the kernel run on its own
//! (`shaders/probe_f64.wgsl`): the probe behind the test that catches
//! NaN-returning f64 builtins.

use super::device::Gpu;
use super::{shader, GpuError};
use std::time::Duration;

/// What [`probe_f64_math`] returns: per input, [r_sin, r_cos, r_exp, r_tanh]
/// of the f64 WGSL library, and the builtin `sin` for comparison.
pub struct F64MathProbe {
    pub ours: Vec<[f64; 4]>,
    pub builtin_sin: Vec<f64>,
}

/// Reals the probe writes per input (`shaders/probe_f64.wgsl`).
const OUTPUTS: usize = 5;

/// Runs the f64 math library of the kernel (and the builtin sin) on inputs.
pub fn probe_f64_math(gpu: &Gpu, xs: &[f64]) -> Result<F64MathProbe, GpuError> {
    let dev = &gpu.device;
    let fail = |r: String| GpuError::Batch { batch: 0, first: 0, end: xs.len() as u64, reason: r };
    let pipeline = probe_pipeline(gpu)?;
    let make = |size: u64, usage: wgpu::BufferUsages| {
        dev.create_buffer(&wgpu::BufferDescriptor { label: None, size, usage, mapped_at_creation: false })
    };
    let input = make((xs.len() * 8) as u64, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST);
    let out_len = (xs.len() * OUTPUTS * 8) as u64;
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
    let ours = v.chunks_exact(OUTPUTS).map(|o| [o[0], o[1], o[2], o[3]]).collect();
    let builtin_sin = v.chunks_exact(OUTPUTS).map(|o| o[4]).collect();
    Ok(F64MathProbe { ours, builtin_sin })
}

fn probe_pipeline(gpu: &Gpu) -> Result<wgpu::ComputePipeline, GpuError> {
    let dev = &gpu.device;
    let scope = dev.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("f64 probe"),
        source: wgpu::ShaderSource::Wgsl(shader::probe_source().into()),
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
    Ok(pipeline)
}
