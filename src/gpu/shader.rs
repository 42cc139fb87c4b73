//! WGSL source of the kernel, assembled for a precision: the precision's
//! `real` library (`shaders/real_f32.wgsl` or `shaders/real_f64.wgsl`)
//! followed by `shaders/rled.wgsl`.

use crate::sweep::Precision;

pub const KERNEL: &str = include_str!("../../shaders/rled.wgsl");
pub const REAL_F32: &str = include_str!("../../shaders/real_f32.wgsl");
pub const REAL_F64: &str = include_str!("../../shaders/real_f64.wgsl");

/// Workgroup size of `main` (`@workgroup_size(64)` in the kernel).
pub const WORKGROUP_SIZE: u32 = 64;

/// The complete WGSL module for a precision.
pub fn kernel_source(precision: Precision) -> String {
    let real = match precision {
        Precision::F32 => REAL_F32,
        Precision::F64 => REAL_F64,
    };
    format!("{real}\n{KERNEL}")
}
