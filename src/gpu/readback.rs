//! The batch's states mapped back to the host, and the sweep's records made
//! from them: the design, the outcome and the statistics as the kernel
//! left them.

use super::device::Gpu;
use super::layout::{KernelLayout, StateOut};
use super::pack::Batch;
use super::GpuError;
use crate::montecarlo::sweep::ArmRecord;
use crate::sim::{ArmStats, Integration, Outcome};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The states in `readback` (a copy of the kernel's `states`), in f64.
pub(crate) fn states<L: KernelLayout>(
    gpu: &Gpu,
    readback: &wgpu::Buffer,
    timeout: Duration,
    fail: impl Fn(String) -> GpuError,
) -> Result<Vec<StateOut>, GpuError> {
    let bytes = mapped_bytes(gpu, readback, timeout, fail)?;
    Ok(bytemuck::pod_collect_to_vec::<u8, L::State>(&bytes).iter().map(L::state_out).collect())
}

/// The contents of a `MAP_READ` buffer, once the queue's work is done.
pub(crate) fn mapped_bytes(
    gpu: &Gpu,
    readback: &wgpu::Buffer,
    timeout: Duration,
    fail: impl Fn(String) -> GpuError,
) -> Result<Vec<u8>, GpuError> {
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
    gpu.device
        .poll(wgpu::PollType::Wait { submission_index: None, timeout: Some(timeout) })
        .map_err(|e| fail(format!("reading the results back: {e}")))?;
    match mapped.lock().ok().and_then(|m| m.clone()) {
        Some(Ok(())) => {}
        Some(Err(e)) => return Err(fail(format!("mapping the results: {e}"))),
        None => return Err(fail("the results buffer was never mapped".into())),
    }
    let view = slice.get_mapped_range().map_err(|e| fail(format!("reading the results: {e}")))?;
    let bytes = view.to_vec();
    drop(view);
    readback.unmap();
    Ok(bytes)
}

/// The batch's records from its arms' final states. Every arm still running
/// must have done every step: a driver that ends a shader early (lavapipe's
/// loop limiter stops a dispatch after 65535 loop iterations) would
/// otherwise return short statistics. The design is the kernel's (the
/// config's, written into each state), and must be the batch's: a state the
/// kernel never wrote reads 0.
pub(crate) fn records(b: &Batch, integ: &Integration, states: Vec<StateOut>) -> Result<Vec<ArmRecord>, GpuError> {
    let steps_total = integ.steps as u32;
    if let Some((i, st)) = states.iter().enumerate().find(|(_, s)| s.status == 0 && s.step != steps_total) {
        return Err(b.fail(format!(
            "arm {} stopped at step {} of {} without diverging: the driver ended the shader early (try a smaller --steps-per-dispatch)",
            b.samples[i].index, st.step, steps_total
        )));
    }
    if let Some((i, st)) = states.iter().enumerate().find(|(_, s)| s.design != b.design) {
        return Err(b.fail(format!("arm {} came back under design {}, not the batch's {}", b.samples[i].index, st.design, b.design)));
    }
    let robust = super::specialize::Specialization::for_batch(b.scenario, b.samples).robust;
    let tail_samples = integ.steps + 1 - integ.tail_start;
    Ok(b.samples
        .iter()
        .zip(b.theories)
        .zip(states)
        .map(|((sample, theory), st)| ArmRecord {
            design: st.design,
            sample: *sample,
            outcome: if st.status == 0 {
                let mut stats =
                    ArmStats::from_accumulated(st.stats, tail_samples, integ.steps, crate::sim::RunScope { robust, drive: false });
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
