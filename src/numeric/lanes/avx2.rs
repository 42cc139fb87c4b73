//! The AVX2 registers: [`F64x4`] carries four f64 arms and [`F32x8`] eight
//! f32 arms, with the statistics of the f32 arms in f64 lanes of the same
//! width (`Pair<F64x4>`). Each function is one AVX2 or FMA intrinsic, or a
//! compare into a vector mask and a blend on its sign bits (AVX2 has no
//! mask registers).

use super::{same32, same64, Lanes, Pair, Register, Simd, MAX_WIDTH};
use crate::numeric::real::Real;
use crate::numeric::soft_math::SimdFloat;
use std::arch::x86_64::*;

/// Four f64 lanes (one AVX2 register).
pub(crate) type F64x4 = Simd<__m256d>;
/// Eight f32 lanes (one AVX2 register).
pub(crate) type F32x8 = Simd<__m256>;

/// floor and trunc for `_mm256_round_*`: rounding mode, exceptions suppressed.
const FLOOR: i32 = _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC;
const TRUNC: i32 = _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC;

impl Register for __m256d {
    type Elem = f64;
    type Mask = __m256d;
    type Wide = F64x4;
    const WIDTH: usize = 4;
    #[inline(always)]
    unsafe fn splat(v: f64) -> Self {
        _mm256_set1_pd(v)
    }
    #[inline(always)]
    unsafe fn load(a: &[f64; MAX_WIDTH]) -> Self {
        _mm256_loadu_pd(a.as_ptr())
    }
    #[inline(always)]
    unsafe fn store(self, out: &mut [f64; MAX_WIDTH]) {
        _mm256_storeu_pd(out.as_mut_ptr(), self)
    }
    #[inline(always)]
    unsafe fn add(self, o: Self) -> Self {
        _mm256_add_pd(self, o)
    }
    #[inline(always)]
    unsafe fn sub(self, o: Self) -> Self {
        _mm256_sub_pd(self, o)
    }
    #[inline(always)]
    unsafe fn mul(self, o: Self) -> Self {
        _mm256_mul_pd(self, o)
    }
    #[inline(always)]
    unsafe fn div(self, o: Self) -> Self {
        _mm256_div_pd(self, o)
    }
    #[inline(always)]
    unsafe fn mul_add(self, a: Self, b: Self) -> Self {
        _mm256_fmadd_pd(self, a, b)
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        _mm256_xor_pd(self, _mm256_set1_pd(-0.0))
    }
    #[inline(always)]
    unsafe fn abs(self) -> Self {
        _mm256_andnot_pd(_mm256_set1_pd(-0.0), self)
    }
    #[inline(always)]
    unsafe fn sqrt(self) -> Self {
        _mm256_sqrt_pd(self)
    }
    #[inline(always)]
    unsafe fn floor(self) -> Self {
        _mm256_round_pd::<FLOOR>(self)
    }
    #[inline(always)]
    unsafe fn trunc(self) -> Self {
        _mm256_round_pd::<TRUNC>(self)
    }
    // vmaxpd gives its second operand where either is NaN: `self` where
    // `o` is NaN is blended in, `o` where `self` is NaN comes from vmaxpd.
    #[inline(always)]
    unsafe fn max(self, o: Self) -> Self {
        _mm256_blendv_pd(_mm256_max_pd(self, o), self, _mm256_cmp_pd::<_CMP_UNORD_Q>(o, o))
    }
    #[inline(always)]
    unsafe fn min(self, o: Self) -> Self {
        _mm256_blendv_pd(_mm256_min_pd(self, o), self, _mm256_cmp_pd::<_CMP_UNORD_Q>(o, o))
    }
    #[inline(always)]
    unsafe fn lt(self, o: Self) -> __m256d {
        _mm256_cmp_pd::<_CMP_LT_OQ>(self, o)
    }
    #[inline(always)]
    unsafe fn gt(self, o: Self) -> __m256d {
        _mm256_cmp_pd::<_CMP_GT_OQ>(self, o)
    }
    #[inline(always)]
    unsafe fn blend(m: __m256d, a: Self, b: Self) -> Self {
        _mm256_blendv_pd(a, b, m)
    }
    #[inline(always)]
    unsafe fn all(m: __m256d) -> bool {
        _mm256_movemask_pd(m) == 0xf
    }
    #[inline(always)]
    unsafe fn exponent_from(self, shift: Self) -> Self {
        let bits = _mm256_sub_epi64(_mm256_castpd_si256(self), _mm256_castpd_si256(shift));
        _mm256_castsi256_pd(_mm256_slli_epi64::<52>(bits))
    }
    #[inline(always)]
    unsafe fn widen(self) -> F64x4 {
        Simd(self)
    }
}

impl Register for __m256 {
    type Elem = f32;
    type Mask = __m256;
    type Wide = Pair<F64x4>;
    const WIDTH: usize = 8;
    #[inline(always)]
    unsafe fn splat(v: f32) -> Self {
        _mm256_set1_ps(v)
    }
    #[inline(always)]
    unsafe fn load(a: &[f32; MAX_WIDTH]) -> Self {
        _mm256_loadu_ps(a.as_ptr())
    }
    #[inline(always)]
    unsafe fn store(self, out: &mut [f32; MAX_WIDTH]) {
        _mm256_storeu_ps(out.as_mut_ptr(), self)
    }
    #[inline(always)]
    unsafe fn add(self, o: Self) -> Self {
        _mm256_add_ps(self, o)
    }
    #[inline(always)]
    unsafe fn sub(self, o: Self) -> Self {
        _mm256_sub_ps(self, o)
    }
    #[inline(always)]
    unsafe fn mul(self, o: Self) -> Self {
        _mm256_mul_ps(self, o)
    }
    #[inline(always)]
    unsafe fn div(self, o: Self) -> Self {
        _mm256_div_ps(self, o)
    }
    #[inline(always)]
    unsafe fn mul_add(self, a: Self, b: Self) -> Self {
        _mm256_fmadd_ps(self, a, b)
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        _mm256_xor_ps(self, _mm256_set1_ps(-0.0))
    }
    #[inline(always)]
    unsafe fn abs(self) -> Self {
        _mm256_andnot_ps(_mm256_set1_ps(-0.0), self)
    }
    #[inline(always)]
    unsafe fn sqrt(self) -> Self {
        _mm256_sqrt_ps(self)
    }
    #[inline(always)]
    unsafe fn floor(self) -> Self {
        _mm256_round_ps::<FLOOR>(self)
    }
    #[inline(always)]
    unsafe fn trunc(self) -> Self {
        _mm256_round_ps::<TRUNC>(self)
    }
    #[inline(always)]
    unsafe fn max(self, o: Self) -> Self {
        _mm256_blendv_ps(_mm256_max_ps(self, o), self, _mm256_cmp_ps::<_CMP_UNORD_Q>(o, o))
    }
    #[inline(always)]
    unsafe fn min(self, o: Self) -> Self {
        _mm256_blendv_ps(_mm256_min_ps(self, o), self, _mm256_cmp_ps::<_CMP_UNORD_Q>(o, o))
    }
    #[inline(always)]
    unsafe fn lt(self, o: Self) -> __m256 {
        _mm256_cmp_ps::<_CMP_LT_OQ>(self, o)
    }
    #[inline(always)]
    unsafe fn gt(self, o: Self) -> __m256 {
        _mm256_cmp_ps::<_CMP_GT_OQ>(self, o)
    }
    #[inline(always)]
    unsafe fn blend(m: __m256, a: Self, b: Self) -> Self {
        _mm256_blendv_ps(a, b, m)
    }
    #[inline(always)]
    unsafe fn all(m: __m256) -> bool {
        _mm256_movemask_ps(m) == 0xff
    }
    #[inline(always)]
    unsafe fn exponent_from(self, shift: Self) -> Self {
        let bits = _mm256_sub_epi32(_mm256_castps_si256(self), _mm256_castps_si256(shift));
        _mm256_castsi256_ps(_mm256_slli_epi32::<23>(bits))
    }
    #[inline(always)]
    unsafe fn widen(self) -> Pair<F64x4> {
        let low = _mm256_cvtps_pd(_mm256_castps256_ps128(self));
        let high = _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(self));
        Pair(Simd(low), Simd(high))
    }
}

/// The checks of [`super::check_lane_operations`] for this path, compiled
/// with its instructions.
#[target_feature(enable = "avx2,fma")]
pub(super) fn check_all() -> Result<(), String> {
    check_path!(F64x4, F32x8)
}
