//! `rled report`: what a sweep's results say about Theorem 3.1, in words
//! that follow from the numbers, with plots. For a design sweep, the same
//! per design, and the trade-offs between the designs.
//!
//! Data flows one way: the results file's columns (`columns.rs`, each
//! reached through the one place that names it) → the model of the report
//! (`model.rs`: counts, violations, correlations, design axes) → its text
//! (`text.rs`, `theorem_text.rs`, `design_text.rs`, `drive_text.rs`) and its plots
//! (`plots.rs`), with the statistics they share in `statistics.rs`.

mod columns;
mod design_text;
mod drive_text;
mod model;
mod plots;
mod statistics;
mod text;
mod theorem_text;

pub(crate) use columns::is_input;
pub use model::SweepReport;
pub(crate) use model::THEOREM_SLACK;
pub(crate) use text::{short, tidy};
