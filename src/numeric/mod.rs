//! Numbers: the [`Real`] trait every numerical body is written against, and
//! its implementations — `f64`, `f32`, forward-mode [`Dual`] numbers (exact
//! time derivatives), and SIMD [`lanes`] of several arms — with the soft
//! transcendental functions the GPU kernel shares ([`soft_math`]).

pub(crate) mod dual;
pub(crate) mod lanes;
mod philox;
pub(crate) mod real;
pub mod soft_math;
pub(crate) mod vector;

pub use dual::Dual;
pub use lanes::{Lanes, SimdPath};
pub(crate) use philox::philox4x32;
pub use real::{Real, M2, V2};
pub(crate) use vector::{build_array, map_array};
pub use vector::{JointMatrix, JointVector, MatN, VecN};

/// SplitMix64 (Steele, Lea & Flood, OOPSLA 2014): the next number of the
/// small deterministic generator the unit tests draw their random arms from.
#[cfg(test)]
pub(crate) fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
