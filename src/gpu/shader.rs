//! WGSL source of the kernel, assembled for a precision: the precision's
//! `real` library (`shaders/real_f32.wgsl` or `shaders/real_f64.wgsl`)
//! followed by one file per Rust module it mirrors; and of the f64 math
//! probe (`shaders/probe_f64.wgsl`).

use crate::sim::Precision;

pub(crate) const REAL_F32: &str = include_str!("../../shaders/real_f32.wgsl");
pub(crate) const REAL_F64: &str = include_str!("../../shaders/real_f64.wgsl");

/// The kernel's files after `real`, each with the Rust module it mirrors.
pub(crate) const MODULES: [(&str, &str); 7] = [
    ("dual.wgsl", include_str!("../../shaders/dual.wgsl")),
    ("model.wgsl", include_str!("../../shaders/model.wgsl")),
    ("signal.wgsl", include_str!("../../shaders/signal.wgsl")),
    ("control.wgsl", include_str!("../../shaders/control.wgsl")),
    ("rk4.wgsl", include_str!("../../shaders/rk4.wgsl")),
    ("stats.wgsl", include_str!("../../shaders/stats.wgsl")),
    ("engine.wgsl", include_str!("../../shaders/engine.wgsl")),
];

/// Workgroup size of `main` (`@workgroup_size(64)` in the kernel).
pub(crate) const WORKGROUP_SIZE: u32 = 64;

/// The `real` library of a precision.
pub(crate) fn real_library(precision: Precision) -> &'static str {
    match precision {
        Precision::F32 => REAL_F32,
        Precision::F64 => REAL_F64,
    }
}

/// The f64 `real` library with the probe's entry point after it.
pub(crate) fn probe_source() -> String {
    format!("{REAL_F64}\n{}", include_str!("../../shaders/probe_f64.wgsl"))
}

/// The complete WGSL module for a precision.
pub fn kernel_source(precision: Precision) -> String {
    let mut src = real_library(precision).to_string();
    for (_, text) in MODULES {
        src.push('\n');
        src.push_str(text);
    }
    src
}
