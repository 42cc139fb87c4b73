//! rled: how robust is a tracking controller for a rigid-link
//! electrically-driven robot arm, over its whole uncertainty box?
//!
//! The modules are layers, and data flows one way through them; no module
//! uses one below it in this list:
//!
//! - [`numeric`] — the [`numeric::Real`] scalar every body is generic over
//!   (f64, f32, dual numbers, SIMD lanes), the soft math the GPU shares;
//! - [`plant`] — the arm: M(q), Vm, G, F, the motors (paper eq. 8, 9, 62),
//!   trajectories and disturbances as sums of sines;
//! - [`control`] — both controllers (§2, §3), the monitoring of the bounding
//!   condition (47), and the theory of Theorems 2.1 and 3.1;
//! - [`sim`] — RK4 of the closed loop, the step loop, the per-arm statistics;
//! - [`scenario`] — TOML in, a validated [`scenario::Scenario`] out;
//! - [`storage`] — files written atomically, checkpoints and their locks,
//!   Arrow IPC with a checksum in every message;
//! - [`montecarlo`] — sampled arms, sweeps, results files, validation;
//! - [`gpu`] — the same step loop as a WGSL kernel on wgpu;
//! - [`backend`] — which of the two runs a sweep;
//! - [`output`] — plots, reports;
//! - [`bench`](mod@bench) — throughput measurement;
//! - [`cli`] — the command line: flags in, calls of the layers below,
//!   messages and exit statuses out (`src/main.rs` only calls [`cli::main`]).
//!
//! Only what a program driving rled needs is public, re-exported here:
//! scenarios, the sampled arms, backends and sweeps, results files and
//! reports, one arm's run (`tests/library_api.rs` drives a sweep and its
//! report through nothing else). Everything else is `pub(crate)`; the
//! module list above names the layers for a reader of the source (`cargo
//! doc --document-private-items` shows them).

#![warn(missing_docs)]
// The layer list above names private modules, on purpose.
#![allow(rustdoc::private_intra_doc_links)]

mod backend;
mod bench;
pub mod cli;
mod control;
mod gpu;
mod montecarlo;
mod numeric;
mod output;
mod plant;
mod scenario;
mod sim;
mod storage;

// A scenario: the arm, its design box, the controller, the run.
pub use scenario::{ControllerKind, SamplingMethod, Scenario, ScenarioError};

// The arms of a sweep, each drawn from (seed, index) alone.
pub use montecarlo::sampling::{ArmSample, Sampler};

// Running a sweep on a backend.
pub use backend::{BackendChoice, Runner};
pub use gpu::{AdapterSelection, DispatchSettings, Gpu, GpuError, GpuRunner};
pub use montecarlo::shard::Shard;
pub use montecarlo::sweep::{run_sweep, ArmRecord, BatchRunner, CpuRunner, SweepSettings};
pub use numeric::SimdPath;
pub use sim::{ArmStats, Outcome, Precision, STATISTICS};

// Results files: written, read, merged, verified, compared; the report.
pub use montecarlo::checks::verify;
pub use montecarlo::merge::merge;
pub use montecarlo::results::{write_sweep, ResultsFile, ResultsLayout, SweepFailure};
pub use montecarlo::run_info::{ArmRange, Command as RunCommand, RunInfo, RUN_KEY};
pub use montecarlo::validation::{compare, Comparison, CHECKS};
pub use output::sweep_report::SweepReport;

// One arm, simulated with its time series.
pub use montecarlo::single::{simulate_single, SingleRun};

// The arm's dynamics (model.md §1).
pub use plant::{ArmParams, State};

/// Not API: what this workspace's own integration tests, criterion
/// benchmarks (`bench-kernels`) and shader checks (`shader-targets`) reach
/// inside the library for. Nothing here is stable or meant for users.
#[doc(hidden)]
pub mod internals {
    pub use crate::control::laws::{control, monitor, monitor_applied, tracking};
    pub use crate::control::theory::arm_theory;
    pub use crate::control::{fictitious_current_with_rate, Controller, ErrorState, Law, Signals, Tracking};
    pub use crate::control::{Drive, VelocityEstimate};
    pub use crate::gpu::chain::{chain_kernel_source, ChainSpecialization};
    pub use crate::gpu::layout::TABLE_BYTES;
    pub use crate::gpu::shader::kernel_source;
    pub use crate::gpu::{probe_f64_math, quiet_vulkan_loader, Specialization};
    pub use crate::montecarlo::chain::{simulate_chain_single, ChainRun};
    pub use crate::montecarlo::single::simulate_single;
    pub use crate::numeric::lanes::check_lane_operations;
    pub use crate::numeric::soft_math;
    pub use crate::numeric::{Real, M2, V2};
    pub use crate::plant::chain::dynamics::{chain_terms, ChainTerms};
    pub use crate::plant::chain::paper::paper_arm_spec;
    pub use crate::plant::chain::{ArmSpec, LinkSpec, MotorSpec, MAX_JOINTS};
    pub use crate::plant::{
        coriolis_matrix, gravity, link_acceleration, mass_matrix, mechanical_energy, plant_derivative, potential_energy, MAX_HARMONICS,
        N_PARAMS, PARAM_NAMES,
    };
    pub use crate::plant::{Chain, PaperArm};
    pub use crate::scenario::chain::ChainScenario;
    pub use crate::scenario::key_tables_in;
    pub use crate::scenario::DesignParam;
    pub use crate::sim::rk4::{initial_state, rk4, rk4_step, signals_at, step_start_derivative, StageShifts, StepSignals};
    pub use crate::sim::stats::Class;
    pub use crate::sim::trajectory::TRAJECTORY_COLUMNS;
    pub use crate::sim::twin::{arm_on_chain, controller_on_chain};
    pub use crate::sim::{group_width, run_group, run_scalar_f64, simulate, Arm, DriveFlags, Integration, Observer, RunScope, Step};
    pub use crate::storage::integrity::{panics_caught, read_file, read_stream};
    pub use crate::storage::io::{read_arrow_file, read_batches, write_f64_table, ArrowFileWriter, Checkpoint};
}
