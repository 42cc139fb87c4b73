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
//! - [`bench`] — throughput measurement.
//!
//! The command line (`src/main.rs`, `src/cli/`) is a thin shell over them.

pub mod backend;
pub mod bench;
pub mod control;
pub mod gpu;
pub mod montecarlo;
pub mod numeric;
pub mod output;
pub mod plant;
pub mod scenario;
pub mod sim;
pub mod storage;
