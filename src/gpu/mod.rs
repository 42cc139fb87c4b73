//! The GPU path: the WGSL kernel of `shaders/` run with wgpu, one
//! invocation per arm, long horizons split into dispatches of a bounded
//! number of steps with the state kept in GPU buffers between them.
//!
//! The CPU reference (`plant`, `control`, `sim`) mirrors the kernel
//! function for function; `rled validate` and `tests/gpu.rs` hold the
//! two against each other. One file per job, in the order a batch meets
//! them:
//!
//! - [`adapters`] — which adapters there are, which one to take (also for
//!   a Slurm task);
//! - [`device`] — opening it: the device, the kernel's module, the batch limits;
//! - [`specialize`] — the kernel's pipeline constants, one pipeline per set;
//! - [`pack`] — a scenario and its arms as the kernel's inputs, in f64;
//! - [`layout`] — the structs shared with WGSL, one type per precision
//!   behind [`layout::KernelLayout`];
//! - [`dispatch`] — a batch's buffers and its submissions of dispatches;
//! - [`readback`] — the states mapped back into the sweep's records;
//! - [`probe`] — the f64 math library run alone (`shaders/probe_f64.wgsl`);
//! - [`chain`] — the n-link kernel (`shaders/chain/`): its source, inputs,
//!   dispatches and readback, beside the paper arm's above.

pub(crate) mod adapters;
pub(crate) mod chain;
pub(crate) mod device;
pub(crate) mod dispatch;
pub(crate) mod layout;
pub(crate) mod pack;
pub(crate) mod probe;
pub(crate) mod readback;
pub(crate) mod shader;
pub(crate) mod specialize;

pub use adapters::AdapterSelection;
pub(crate) use adapters::{list_adapters, slurm_adapter_index};
pub use chain::ChainGpu;
pub use device::Gpu;
pub(crate) use dispatch::MAX_STEPS_PER_DISPATCH;
pub use dispatch::{DispatchSettings, GpuRunner};
pub use probe::probe_f64_math;
pub use specialize::Specialization;

/// Why the GPU path could not run.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No usable adapter: none at all, or none at the index asked for.
    #[error("no usable GPU adapter{detail}. Install a GPU driver, or Mesa's software Vulkan driver lavapipe (Debian/Ubuntu: `apt-get install mesa-vulkan-drivers`), or run with --backend cpu")]
    NoAdapter {
        /// Why, as a clause appended to the message (empty where none is known).
        detail: String,
    },
    /// f64 was asked for on an adapter without `SHADER_F64`.
    #[error("adapter \"{adapter}\" has no SHADER_F64 support: use --precision f32, or an adapter with f64. Vulkan on NVIDIA, AMD and lavapipe has it, DX12 where the device reports double-precision shader ops; Metal (Apple) and GL never do (docs/validation.md)")]
    NoF64 {
        /// The adapter's name.
        adapter: String,
    },
    /// The adapter's device could not be opened, or lacks a limit the kernel needs.
    #[error("could not open adapter \"{adapter}\": {reason}")]
    Device {
        /// The adapter's name.
        adapter: String,
        /// wgpu's error, or the limit that falls short.
        reason: String,
    },
    /// The kernel failed to compile or validate.
    #[error("the {precision} kernel did not compile on \"{adapter}\": {reason}")]
    Shader {
        /// The adapter's name.
        adapter: String,
        /// The kernel's precision (`"f32"`, `"f64"`, or `"f64 probe"`).
        precision: &'static str,
        /// The compiler's or validator's message.
        reason: String,
    },
    /// A batch failed on the device (lost, hung past the timeout, or a readback error).
    #[error("GPU failure in batch {batch} (arms {first}..{end}): {reason}; the batches before it are complete")]
    Batch {
        /// The batch's index in the run.
        batch: usize,
        /// Its first arm.
        first: u64,
        /// One past its last arm.
        end: u64,
        /// What failed.
        reason: String,
    },
    /// Anything else the GPU path cannot do: a run it does not support, a poisoned pipeline cache (the message says which).
    #[error("{0}")]
    Unsupported(String),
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
