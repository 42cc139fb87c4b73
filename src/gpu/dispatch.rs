//! One batch on the GPU: its buffers, then submissions of
//! `steps_per_dispatch` steps, each a series of dispatches of at most
//! [`steps_per_table`] steps with their own config and step-table window;
//! and the sweep's [`BatchRunner`] over it.

use super::device::Gpu;
use super::layout::{steps_per_table, GpuConfigF64, KernelLayout, LayoutF32, LayoutF64, StateOut, STEP_ENTRY_LEN, TABLE_BYTES};
use super::pack::{kernel_arm, kernel_config, step_table, Batch};
use super::specialize::Specialization;
use super::{readback, shader, GpuError};
use crate::control::theory::Theory;
use crate::montecarlo::sampling::ArmSample;
use crate::montecarlo::sweep::{ArmRecord, BatchRunner};
use crate::scenario::Scenario;
use crate::sim::Precision;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Upper bound of `steps_per_dispatch`, the steps of one submission: its
/// step tables take 64 KiB per [`steps_per_table`] steps (11 MiB at most in
/// f64), and it runs unchecked by the host for as long.
pub(crate) const MAX_STEPS_PER_DISPATCH: u32 = 32768;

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

/// The buffers of one batch, in the kernel's `@binding` order, and the
/// readback copy of the states.
struct Buffers {
    config: wgpu::Buffer,
    arms: wgpu::Buffer,
    states: wgpu::Buffer,
    table: wgpu::Buffer,
    readback: wgpu::Buffer,
    states_len: u64,
}

impl Gpu {
    /// Runs one batch of sampled arms to the end of the horizon;
    /// `on_dispatch(done_steps)` reports progress after each submission.
    pub(crate) fn run_batch(
        &self,
        b: &Batch,
        settings: &DispatchSettings,
        on_dispatch: impl FnMut(u32),
    ) -> Result<Vec<ArmRecord>, GpuError> {
        if b.samples.is_empty() {
            return Ok(Vec::new());
        }
        if b.samples.len() > self.max_batch {
            return Err(b.fail(format!("{} arms exceed this adapter's batch limit of {}", b.samples.len(), self.max_batch)));
        }
        let integ = b.scenario.integration();
        if settings.steps_per_dispatch > MAX_STEPS_PER_DISPATCH {
            return Err(GpuError::Unsupported(format!(
                "--steps-per-dispatch {} exceeds {MAX_STEPS_PER_DISPATCH} (the step tables of one submission would pass 11 MiB)",
                settings.steps_per_dispatch
            )));
        }
        if integ.steps > u32::MAX as u64 - settings.steps_per_dispatch as u64 {
            return Err(GpuError::Unsupported(format!("{} steps are more than the GPU kernel counts (2^32)", integ.steps)));
        }
        let states = match self.precision {
            Precision::F32 => self.run_steps::<LayoutF32>(b, settings, on_dispatch)?,
            Precision::F64 => self.run_steps::<LayoutF64>(b, settings, on_dispatch)?,
        };
        readback::records(b, &integ, states)
    }

    /// The batch's arms through every step, in the structs of `L`; their
    /// final states.
    fn run_steps<L: KernelLayout>(
        &self,
        b: &Batch,
        settings: &DispatchSettings,
        mut on_dispatch: impl FnMut(u32),
    ) -> Result<Vec<StateOut>, GpuError> {
        let pipeline = self.pipeline(Specialization::for_batch(b.scenario, b.samples))?;
        let integ = b.scenario.integration();
        let mut cfg = kernel_config(b.scenario, b.design);
        cfg.n_arms = b.samples.len() as u32;
        let submission_steps = settings.steps_per_dispatch.max(1);
        let slice_steps = steps_per_table(L::PRECISION.bytes());
        let buffers = self.buffers::<L>(b, submission_steps.div_ceil(slice_steps) as u64);
        let bind = self.bind_group::<L>(&buffers);
        let trajectory = b.scenario.controller_for(&b.scenario.single_arm()).trajectory;
        let groups = (b.samples.len() as u32).div_ceil(shader::WORKGROUP_SIZE);
        let anchor_period = crate::sim::harmonics::anchor_period(L::PRECISION.epsilon());
        let mut step = 0u32;
        loop {
            // Between submissions: the GPU holds no work of ours here.
            crate::sim::cancel::check();
            let submission_end = (step as u64 + submission_steps as u64).min(cfg.steps_total as u64) as u32;
            let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("rled steps") });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("rled steps"), timestamp_writes: None });
                pass.set_pipeline(&pipeline);
                let (mut begin, mut slice) = (step, 0u64);
                // At least one dispatch: a horizon of no steps still records step 0.
                while begin < submission_end || (slice == 0 && begin == submission_end) {
                    cfg.step_begin = begin;
                    cfg.step_count = slice_steps.min(submission_end - begin).max(1);
                    cfg.anchor_time = integ.stage_times(begin as u64 - begin as u64 % anchor_period)[0];
                    let table = step_table(&trajectory, &integ, begin as u64, cfg.step_count as u64);
                    self.write_slice::<L>(&buffers, slice, &cfg, &table);
                    pass.set_bind_group(0, &bind, &[(slice * self.config_stride) as u32, (slice * TABLE_BYTES as u64) as u32]);
                    pass.dispatch_workgroups(groups, 1, 1);
                    begin += cfg.step_count;
                    slice += 1;
                }
            }
            let last = submission_end >= cfg.steps_total;
            if last {
                enc.copy_buffer_to_buffer(&buffers.states, 0, &buffers.readback, 0, buffers.states_len);
            }
            let index = self.queue.submit([enc.finish()]);
            self.device
                .poll(wgpu::PollType::Wait { submission_index: Some(index), timeout: Some(settings.timeout) })
                .map_err(|e| b.fail(format!("waiting for the submission at step {step}: {e}")))?;
            if let Some(e) = self.failure() {
                return Err(b.fail(e));
            }
            step = submission_end;
            on_dispatch(step);
            if last {
                break;
            }
        }
        readback::states::<L>(self, &buffers.readback, settings.timeout, |r| b.fail(r))
    }

    /// The batch's buffers, for `slices` dispatches per submission; the
    /// arms written, the states zeroed.
    fn buffers<L: KernelLayout>(&self, b: &Batch, slices: u64) -> Buffers {
        let make = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            self.device.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        let su = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let arms: Vec<L::Arm> = b.samples.iter().zip(b.theories).map(|(s, t)| L::arm(&kernel_arm(s, t.as_ref()))).collect();
        let arm_bytes: &[u8] = bytemuck::cast_slice(&arms);
        let states_len = (size_of::<L::State>() * b.samples.len()) as u64;
        let buffers = Buffers {
            config: make("config", self.config_stride * slices, su),
            arms: make("arms", arm_bytes.len() as u64, su),
            states: make("states", states_len, su | wgpu::BufferUsages::COPY_SRC),
            table: make("steps", TABLE_BYTES as u64 * slices, wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST),
            readback: make("readback", states_len, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST),
            states_len,
        };
        self.queue.write_buffer(&buffers.arms, 0, arm_bytes);
        self.queue.write_buffer(&buffers.states, 0, &vec![0u8; states_len as usize]);
        buffers
    }

    /// The bind group of the kernel's four `@binding`s; the config's and the
    /// table's windows move by dynamic offset.
    fn bind_group<L: KernelLayout>(&self, buffers: &Buffers) -> wgpu::BindGroup {
        let window = |buffer, size: usize| {
            wgpu::BindingResource::Buffer(wgpu::BufferBinding { buffer, offset: 0, size: std::num::NonZeroU64::new(size as u64) })
        };
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("rled"),
            layout: &self.bind_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: window(&buffers.config, size_of::<L::Config>()) },
                wgpu::BindGroupEntry { binding: 1, resource: buffers.arms.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: buffers.states.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: window(&buffers.table, TABLE_BYTES) },
            ],
        })
    }

    /// Dispatch `slice` of a submission: its config and its step table, at
    /// their windows' offsets.
    fn write_slice<L: KernelLayout>(&self, buffers: &Buffers, slice: u64, cfg: &GpuConfigF64, table: &[[f64; STEP_ENTRY_LEN]]) {
        let table: Vec<[L::Real; STEP_ENTRY_LEN]> = table.iter().map(|e| e.map(L::real)).collect();
        let table_bytes: &[u8] = bytemuck::cast_slice(&table);
        debug_assert!(table_bytes.len() <= TABLE_BYTES, "a dispatch's step table overflows its window");
        self.queue.write_buffer(&buffers.config, slice * self.config_stride, bytemuck::bytes_of(&L::config(cfg)));
        self.queue.write_buffer(&buffers.table, slice * TABLE_BYTES as u64, table_bytes);
    }
}

/// The GPU backend of a sweep: batches split to the adapter's limits.
pub struct GpuRunner {
    /// The opened adapter and its compiled kernel.
    pub gpu: Gpu,
    /// How batches are split into submissions and dispatches.
    pub settings: DispatchSettings,
}

impl BatchRunner for GpuRunner {
    type Error = GpuError;

    /// The kernel carries `design` and the records read it back.
    fn run_design_batch(
        &mut self,
        scenario: &Scenario,
        design: u32,
        batch: usize,
        samples: &[ArmSample],
        progress: &AtomicU64,
    ) -> Result<Vec<ArmRecord>, GpuError> {
        let steps = scenario.integration().steps.max(1);
        let mut out = Vec::with_capacity(samples.len());
        for chunk in samples.chunks(self.gpu.max_batch.max(1)) {
            let theories: Vec<Option<Theory>> = chunk.iter().map(|s| scenario.arm_theory(&s.arm)).collect();
            let mut reported = 0u64;
            let b = Batch { scenario, design, index: batch, samples: chunk, theories: &theories };
            let records = self.gpu.run_batch(&b, &self.settings, |step| {
                let done = chunk.len() as u64 * step as u64 / steps;
                progress.fetch_add(done - reported, Ordering::Relaxed);
                reported = done;
            })?;
            out.extend(records);
        }
        Ok(out)
    }
}
