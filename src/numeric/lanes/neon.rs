//! The NEON registers of aarch64: [`F64x2`] carries two f64 arms and
//! [`F32x4`] four f32 arms, with the statistics of the f32 arms in f64 lanes
//! of the same width (`Pair<F64x2>`). Each function is one Advanced SIMD
//! intrinsic; max and min are FMAXNM and FMINNM, which give the other
//! argument where one is NaN, as `f64::max` does (and what it compiles to
//! on aarch64).

use super::{same32, same64, Lanes, Pair, Register, Simd, MAX_WIDTH};
use crate::numeric::real::Real;
use crate::numeric::soft_math::SimdFloat;
use std::arch::aarch64::*;

/// Two f64 lanes (one NEON register).
pub(crate) type F64x2 = Simd<float64x2_t>;
/// Four f32 lanes (one NEON register).
pub(crate) type F32x4 = Simd<float32x4_t>;

impl Register for float64x2_t {
    type Elem = f64;
    type Mask = uint64x2_t;
    type Wide = F64x2;
    const WIDTH: usize = 2;
    #[inline(always)]
    unsafe fn splat(v: f64) -> Self {
        vdupq_n_f64(v)
    }
    #[inline(always)]
    unsafe fn load(a: &[f64; MAX_WIDTH]) -> Self {
        vld1q_f64(a.as_ptr())
    }
    #[inline(always)]
    unsafe fn store(self, out: &mut [f64; MAX_WIDTH]) {
        vst1q_f64(out.as_mut_ptr(), self)
    }
    #[inline(always)]
    unsafe fn add(self, o: Self) -> Self {
        vaddq_f64(self, o)
    }
    #[inline(always)]
    unsafe fn sub(self, o: Self) -> Self {
        vsubq_f64(self, o)
    }
    #[inline(always)]
    unsafe fn mul(self, o: Self) -> Self {
        vmulq_f64(self, o)
    }
    #[inline(always)]
    unsafe fn div(self, o: Self) -> Self {
        vdivq_f64(self, o)
    }
    /// vfmaq(b, self, a) = b + self · a, rounded once.
    #[inline(always)]
    unsafe fn mul_add(self, a: Self, b: Self) -> Self {
        vfmaq_f64(b, self, a)
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        vnegq_f64(self)
    }
    #[inline(always)]
    unsafe fn abs(self) -> Self {
        vabsq_f64(self)
    }
    #[inline(always)]
    unsafe fn sqrt(self) -> Self {
        vsqrtq_f64(self)
    }
    #[inline(always)]
    unsafe fn floor(self) -> Self {
        vrndmq_f64(self)
    }
    #[inline(always)]
    unsafe fn trunc(self) -> Self {
        vrndq_f64(self)
    }
    #[inline(always)]
    unsafe fn max(self, o: Self) -> Self {
        vmaxnmq_f64(self, o)
    }
    #[inline(always)]
    unsafe fn min(self, o: Self) -> Self {
        vminnmq_f64(self, o)
    }
    #[inline(always)]
    unsafe fn lt(self, o: Self) -> uint64x2_t {
        vcltq_f64(self, o)
    }
    #[inline(always)]
    unsafe fn gt(self, o: Self) -> uint64x2_t {
        vcgtq_f64(self, o)
    }
    #[inline(always)]
    unsafe fn blend(m: uint64x2_t, a: Self, b: Self) -> Self {
        vbslq_f64(m, b, a)
    }
    #[inline(always)]
    unsafe fn all(m: uint64x2_t) -> bool {
        vminvq_u32(vreinterpretq_u32_u64(m)) == u32::MAX
    }
    #[inline(always)]
    unsafe fn exponent_from(self, shift: Self) -> Self {
        let bits = vsubq_u64(vreinterpretq_u64_f64(self), vreinterpretq_u64_f64(shift));
        vreinterpretq_f64_u64(vshlq_n_u64::<52>(bits))
    }
    #[inline(always)]
    unsafe fn widen(self) -> F64x2 {
        Simd(self)
    }
}

impl Register for float32x4_t {
    type Elem = f32;
    type Mask = uint32x4_t;
    type Wide = Pair<F64x2>;
    const WIDTH: usize = 4;
    #[inline(always)]
    unsafe fn splat(v: f32) -> Self {
        vdupq_n_f32(v)
    }
    #[inline(always)]
    unsafe fn load(a: &[f32; MAX_WIDTH]) -> Self {
        vld1q_f32(a.as_ptr())
    }
    #[inline(always)]
    unsafe fn store(self, out: &mut [f32; MAX_WIDTH]) {
        vst1q_f32(out.as_mut_ptr(), self)
    }
    #[inline(always)]
    unsafe fn add(self, o: Self) -> Self {
        vaddq_f32(self, o)
    }
    #[inline(always)]
    unsafe fn sub(self, o: Self) -> Self {
        vsubq_f32(self, o)
    }
    #[inline(always)]
    unsafe fn mul(self, o: Self) -> Self {
        vmulq_f32(self, o)
    }
    #[inline(always)]
    unsafe fn div(self, o: Self) -> Self {
        vdivq_f32(self, o)
    }
    /// vfmaq(b, self, a) = b + self · a, rounded once.
    #[inline(always)]
    unsafe fn mul_add(self, a: Self, b: Self) -> Self {
        vfmaq_f32(b, self, a)
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        vnegq_f32(self)
    }
    #[inline(always)]
    unsafe fn abs(self) -> Self {
        vabsq_f32(self)
    }
    #[inline(always)]
    unsafe fn sqrt(self) -> Self {
        vsqrtq_f32(self)
    }
    #[inline(always)]
    unsafe fn floor(self) -> Self {
        vrndmq_f32(self)
    }
    #[inline(always)]
    unsafe fn trunc(self) -> Self {
        vrndq_f32(self)
    }
    #[inline(always)]
    unsafe fn max(self, o: Self) -> Self {
        vmaxnmq_f32(self, o)
    }
    #[inline(always)]
    unsafe fn min(self, o: Self) -> Self {
        vminnmq_f32(self, o)
    }
    #[inline(always)]
    unsafe fn lt(self, o: Self) -> uint32x4_t {
        vcltq_f32(self, o)
    }
    #[inline(always)]
    unsafe fn gt(self, o: Self) -> uint32x4_t {
        vcgtq_f32(self, o)
    }
    #[inline(always)]
    unsafe fn blend(m: uint32x4_t, a: Self, b: Self) -> Self {
        vbslq_f32(m, b, a)
    }
    #[inline(always)]
    unsafe fn all(m: uint32x4_t) -> bool {
        vminvq_u32(m) == u32::MAX
    }
    #[inline(always)]
    unsafe fn exponent_from(self, shift: Self) -> Self {
        let bits = vsubq_u32(vreinterpretq_u32_f32(self), vreinterpretq_u32_f32(shift));
        vreinterpretq_f32_u32(vshlq_n_u32::<23>(bits))
    }
    #[inline(always)]
    unsafe fn widen(self) -> Pair<F64x2> {
        Pair(Simd(vcvt_f64_f32(vget_low_f32(self))), Simd(vcvt_high_f64_f32(self)))
    }
}

/// The checks of [`super::check_lane_operations`] for this path, compiled
/// with its instructions.
#[target_feature(enable = "neon")]
pub(super) fn check_all() -> Result<(), String> {
    check_path!(F64x2, F32x4)
}
