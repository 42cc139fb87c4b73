//! Which backend runs a sweep: the CPU reference or the WGSL kernel on a
//! GPU adapter, chosen once and then driven through one [`BatchRunner`].

use crate::gpu::{AdapterSelection, DispatchSettings, Gpu, GpuError, GpuRunner};
use crate::montecarlo::sampling::ArmSample;
use crate::montecarlo::sweep::{ArmRecord, BatchRunner, CpuRunner};
use crate::scenario::Scenario;
use crate::sim::Precision;
use std::sync::atomic::AtomicU64;

/// Where the arms run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendChoice {
    /// The CPU reference (rayon threads, SIMD lanes where the CPU has them).
    Cpu,
    /// The WGSL kernel on a GPU adapter.
    Gpu,
    /// A hardware GPU if one is found, else the CPU.
    Auto,
}

impl BackendChoice {
    /// The precision a backend runs in by default: f64 on the CPU, f32 on
    /// the GPU (where f64 is 1/32 to 1/64 as fast, or absent).
    pub fn default_precision(self, gpu: bool) -> Precision {
        if gpu {
            Precision::F32
        } else {
            Precision::F64
        }
    }
}

/// A sweep's backend, opened.
pub enum Runner {
    /// The CPU reference ([`CpuRunner`]).
    Cpu(CpuRunner),
    /// A GPU adapter (boxed: the runner holds the device and its pipelines).
    Gpu(Box<GpuRunner>),
}

impl Runner {
    /// Opens the requested backend; `auto` takes a hardware GPU if there is
    /// one (software adapters such as lavapipe are not taken), else the CPU,
    /// and says which on stderr.
    pub fn open(
        choice: BackendChoice,
        adapter: &AdapterSelection,
        precision: Option<Precision>,
        steps_per_dispatch: u32,
    ) -> Result<Runner, GpuError> {
        let gpu = |p: Precision| -> Result<Runner, GpuError> {
            let gpu = Gpu::select(adapter, p)?;
            Ok(Runner::Gpu(Box::new(GpuRunner { gpu, settings: DispatchSettings { steps_per_dispatch, ..Default::default() } })))
        };
        let cpu = || Runner::Cpu(CpuRunner::new(precision.unwrap_or(Precision::F64)));
        match choice {
            BackendChoice::Cpu => Ok(cpu()),
            BackendChoice::Gpu => gpu(precision.unwrap_or(Precision::F32)),
            BackendChoice::Auto => {
                let hardware = crate::gpu::list_adapters().into_iter().enumerate().any(|(i, a)| {
                    a.device_type != "Cpu"
                        && match adapter {
                            AdapterSelection::Best => true,
                            AdapterSelection::Named(f) => a.name.to_lowercase().contains(&f.to_lowercase()),
                            AdapterSelection::Index(k) => i == *k,
                        }
                });
                match hardware.then(|| gpu(precision.unwrap_or(Precision::F32)).ok()).flatten() {
                    Some(r) => {
                        eprintln!("rled: --backend auto: using the GPU ({})", r.adapter());
                        Ok(r)
                    }
                    None => {
                        eprintln!("rled: --backend auto: no hardware GPU found, using the CPU");
                        Ok(cpu())
                    }
                }
            }
        }
    }

    /// `"cpu"` or `"gpu"`, as results files record the backend.
    pub fn backend(&self) -> &'static str {
        match self {
            Runner::Cpu(_) => "cpu",
            Runner::Gpu(_) => "gpu",
        }
    }

    /// The adapter, as results files record it. No thread count here: it is
    /// not part of `rled.run`, which shards computed with different
    /// `--threads` must share to be merged.
    pub fn adapter(&self) -> String {
        match self {
            Runner::Cpu(c) => cpu_adapter(c.simd),
            Runner::Gpu(g) => {
                format!("{} ({}, {} {})", g.gpu.adapter.name, g.gpu.adapter.backend, g.gpu.adapter.driver, g.gpu.adapter.driver_info)
            }
        }
    }

    /// The precision the backend computes in.
    pub fn precision(&self) -> Precision {
        match self {
            Runner::Cpu(c) => c.precision,
            Runner::Gpu(g) => g.gpu.precision,
        }
    }

    /// Arms per batch when the user does not say: enough to fill the
    /// backend, few enough to bound the memory and the work lost to a crash.
    pub fn default_batch(&self) -> usize {
        match self {
            Runner::Cpu(_) => 4096,
            Runner::Gpu(g) => g.gpu.max_batch.min(1 << 18),
        }
    }
}

impl BatchRunner for Runner {
    type Error = GpuError;
    fn run_design_batch(
        &mut self,
        scenario: &Scenario,
        design: u32,
        batch: usize,
        samples: &[ArmSample],
        progress: &AtomicU64,
    ) -> Result<Vec<ArmRecord>, GpuError> {
        match self {
            Runner::Gpu(g) => g.run_design_batch(scenario, design, batch, samples, progress),
            Runner::Cpu(c) => Ok(c.run_design_batch(scenario, design, batch, samples, progress).unwrap_or_else(|e| match e {})),
        }
    }
}

/// The CPU reference on `simd` lanes (the scalar body where the CPU lacks
/// them), as results files record the adapter.
pub(crate) fn cpu_adapter(simd: crate::numeric::SimdPath) -> String {
    let path = if simd.supported() { simd } else { crate::numeric::SimdPath::Scalar };
    match path {
        crate::numeric::SimdPath::Scalar => "rayon (CPU reference)".to_string(),
        p => format!("rayon (CPU reference, on {} lanes)", p.label()),
    }
}
