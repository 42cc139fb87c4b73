//! The AVX-512 registers: [`F64x8`] carries eight f64 arms and [`F32x16`]
//! sixteen f32 arms, with the statistics of the f32 arms in f64 lanes of
//! the same width (`Pair<F64x8>`). Each function is one AVX-512F/DQ
//! intrinsic, or a compare into a mask register and a masked blend.

use super::{same32, same64, Lanes, Pair, Register, Simd, MAX_WIDTH};
use crate::numeric::real::Real;
use crate::numeric::soft_math::SimdFloat;
use std::arch::x86_64::*;

/// Eight f64 lanes (one AVX-512 register).
pub(crate) type F64x8 = Simd<__m512d>;
/// Sixteen f32 lanes (one AVX-512 register).
pub(crate) type F32x16 = Simd<__m512>;

/// floor and trunc for `_mm512_roundscale_*`: rounding mode, exceptions suppressed.
const FLOOR: i32 = _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC;
const TRUNC: i32 = _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC;

impl Register for __m512d {
    type Elem = f64;
    type Mask = __mmask8;
    type Wide = F64x8;
    const WIDTH: usize = 8;
    #[inline(always)]
    unsafe fn splat(v: f64) -> Self {
        _mm512_set1_pd(v)
    }
    #[inline(always)]
    unsafe fn load(a: &[f64; MAX_WIDTH]) -> Self {
        _mm512_loadu_pd(a.as_ptr())
    }
    #[inline(always)]
    unsafe fn store(self, out: &mut [f64; MAX_WIDTH]) {
        _mm512_storeu_pd(out.as_mut_ptr(), self)
    }
    #[inline(always)]
    unsafe fn add(self, o: Self) -> Self {
        _mm512_add_pd(self, o)
    }
    #[inline(always)]
    unsafe fn sub(self, o: Self) -> Self {
        _mm512_sub_pd(self, o)
    }
    #[inline(always)]
    unsafe fn mul(self, o: Self) -> Self {
        _mm512_mul_pd(self, o)
    }
    #[inline(always)]
    unsafe fn div(self, o: Self) -> Self {
        _mm512_div_pd(self, o)
    }
    #[inline(always)]
    unsafe fn mul_add(self, a: Self, b: Self) -> Self {
        _mm512_fmadd_pd(self, a, b)
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        _mm512_xor_pd(self, _mm512_set1_pd(-0.0))
    }
    #[inline(always)]
    unsafe fn abs(self) -> Self {
        _mm512_abs_pd(self)
    }
    #[inline(always)]
    unsafe fn sqrt(self) -> Self {
        _mm512_sqrt_pd(self)
    }
    #[inline(always)]
    unsafe fn floor(self) -> Self {
        _mm512_roundscale_pd::<FLOOR>(self)
    }
    #[inline(always)]
    unsafe fn trunc(self) -> Self {
        _mm512_roundscale_pd::<TRUNC>(self)
    }
    // vmaxpd gives its second operand where either is NaN: `self` where
    // `o` is NaN is blended in, `o` where `self` is NaN comes from vmaxpd.
    #[inline(always)]
    unsafe fn max(self, o: Self) -> Self {
        _mm512_mask_blend_pd(_mm512_cmp_pd_mask::<_CMP_UNORD_Q>(o, o), _mm512_max_pd(self, o), self)
    }
    #[inline(always)]
    unsafe fn min(self, o: Self) -> Self {
        _mm512_mask_blend_pd(_mm512_cmp_pd_mask::<_CMP_UNORD_Q>(o, o), _mm512_min_pd(self, o), self)
    }
    #[inline(always)]
    unsafe fn lt(self, o: Self) -> __mmask8 {
        _mm512_cmp_pd_mask::<_CMP_LT_OQ>(self, o)
    }
    #[inline(always)]
    unsafe fn gt(self, o: Self) -> __mmask8 {
        _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self, o)
    }
    #[inline(always)]
    unsafe fn blend(m: __mmask8, a: Self, b: Self) -> Self {
        _mm512_mask_blend_pd(m, a, b)
    }
    #[inline(always)]
    unsafe fn all(m: __mmask8) -> bool {
        m == 0xff
    }
    #[inline(always)]
    unsafe fn exponent_from(self, shift: Self) -> Self {
        let bits = _mm512_sub_epi64(_mm512_castpd_si512(self), _mm512_castpd_si512(shift));
        _mm512_castsi512_pd(_mm512_slli_epi64::<52>(bits))
    }
    #[inline(always)]
    unsafe fn widen(self) -> F64x8 {
        Simd(self)
    }
}

impl Register for __m512 {
    type Elem = f32;
    type Mask = __mmask16;
    type Wide = Pair<F64x8>;
    const WIDTH: usize = 16;
    #[inline(always)]
    unsafe fn splat(v: f32) -> Self {
        _mm512_set1_ps(v)
    }
    #[inline(always)]
    unsafe fn load(a: &[f32; MAX_WIDTH]) -> Self {
        _mm512_loadu_ps(a.as_ptr())
    }
    #[inline(always)]
    unsafe fn store(self, out: &mut [f32; MAX_WIDTH]) {
        _mm512_storeu_ps(out.as_mut_ptr(), self)
    }
    #[inline(always)]
    unsafe fn add(self, o: Self) -> Self {
        _mm512_add_ps(self, o)
    }
    #[inline(always)]
    unsafe fn sub(self, o: Self) -> Self {
        _mm512_sub_ps(self, o)
    }
    #[inline(always)]
    unsafe fn mul(self, o: Self) -> Self {
        _mm512_mul_ps(self, o)
    }
    #[inline(always)]
    unsafe fn div(self, o: Self) -> Self {
        _mm512_div_ps(self, o)
    }
    #[inline(always)]
    unsafe fn mul_add(self, a: Self, b: Self) -> Self {
        _mm512_fmadd_ps(self, a, b)
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        _mm512_xor_ps(self, _mm512_set1_ps(-0.0))
    }
    #[inline(always)]
    unsafe fn abs(self) -> Self {
        _mm512_abs_ps(self)
    }
    #[inline(always)]
    unsafe fn sqrt(self) -> Self {
        _mm512_sqrt_ps(self)
    }
    #[inline(always)]
    unsafe fn floor(self) -> Self {
        _mm512_roundscale_ps::<FLOOR>(self)
    }
    #[inline(always)]
    unsafe fn trunc(self) -> Self {
        _mm512_roundscale_ps::<TRUNC>(self)
    }
    #[inline(always)]
    unsafe fn max(self, o: Self) -> Self {
        _mm512_mask_blend_ps(_mm512_cmp_ps_mask::<_CMP_UNORD_Q>(o, o), _mm512_max_ps(self, o), self)
    }
    #[inline(always)]
    unsafe fn min(self, o: Self) -> Self {
        _mm512_mask_blend_ps(_mm512_cmp_ps_mask::<_CMP_UNORD_Q>(o, o), _mm512_min_ps(self, o), self)
    }
    #[inline(always)]
    unsafe fn lt(self, o: Self) -> __mmask16 {
        _mm512_cmp_ps_mask::<_CMP_LT_OQ>(self, o)
    }
    #[inline(always)]
    unsafe fn gt(self, o: Self) -> __mmask16 {
        _mm512_cmp_ps_mask::<_CMP_GT_OQ>(self, o)
    }
    #[inline(always)]
    unsafe fn blend(m: __mmask16, a: Self, b: Self) -> Self {
        _mm512_mask_blend_ps(m, a, b)
    }
    #[inline(always)]
    unsafe fn all(m: __mmask16) -> bool {
        m == 0xffff
    }
    #[inline(always)]
    unsafe fn exponent_from(self, shift: Self) -> Self {
        let bits = _mm512_sub_epi32(_mm512_castps_si512(self), _mm512_castps_si512(shift));
        _mm512_castsi512_ps(_mm512_slli_epi32::<23>(bits))
    }
    #[inline(always)]
    unsafe fn widen(self) -> Pair<F64x8> {
        let low = _mm512_cvtps_pd(_mm512_castps512_ps256(self));
        let high = _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(self))));
        Pair(Simd(low), Simd(high))
    }
}

/// The checks of [`super::check_lane_operations`] for this path, compiled
/// with its instructions.
#[target_feature(enable = "avx512f,avx512dq,avx2,fma")]
pub(super) fn check_all() -> Result<(), String> {
    check_path!(F64x8, F32x16)
}
