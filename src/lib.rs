//! rled: how robust is a tracking controller for a rigid-link
//! electrically-driven robot arm, over its whole uncertainty box?
//!
//! Data flows one way: `scenario` (validated input) → `sampling` (one arm per
//! index) → `model` + `control` + `integration` (the simulation, CPU) or
//! `gpu` (the same kernel in WGSL) → `theory` (Theorem 3.1 per arm) →
//! `io` (Arrow files) → `report` (summaries and plots).

pub mod bench;
pub mod control;
pub mod dual;
pub mod gpu;
pub mod integration;
pub mod io;
pub mod lanes;
pub mod model;
pub mod plot;
pub mod report;
pub mod results;
pub mod sampling;
pub mod scalar;
pub mod scenario;
pub mod signal;
pub mod soft_math;
pub mod sweep;
pub mod theory;
pub mod trajectory;
pub mod validation;
