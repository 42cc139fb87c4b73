//! Lanes: several arms per instruction through the same generic bodies as
//! one. [`Lanes`] is a [`Real`] that carries `WIDTH` independent arms, one
//! per lane; `f64` and `f32` are lanes of width 1 (simba's `SimdValue` for
//! plain floats), so the scalar reference *is* the lane code at width 1.
//! On x86-64 with AVX-512, [`F64x8`] carries eight f64 arms and [`F32x16`]
//! sixteen f32 arms in one register, with their statistics in f64 lanes of
//! the same width ([`F64x16`] under `F32x16`).
//!
//! Every lane operation is the scalar one, IEEE-exact and in the same
//! order (the soft math is one generic text, `super::soft_math`), so a
//! lane's results are bit for bit those of the scalar run of its arm
//! (`tests/lanes.rs`).
//!
//! The wide types wrap `std::arch` AVX-512 vectors. Each operation is one
//! intrinsic, so the compiler sees one vector instruction where an array of
//! sixteen scalars would have to be re-vectorized (that made the lane loop
//! the longest compile of the crate, about 7 minutes). The intrinsics need
//! AVX-512F/DQ: values of these types are made only inside functions
//! compiled with those features (`#[target_feature]`, `crate::sim::engine`),
//! reached only after [`lanes_available`]. That is the safety contract of
//! every `unsafe` block in this file; the types are crate-private so that
//! nothing else can make one.

use super::real::Real;

/// A SIMD vector of arms: [`Real`] lane by lane.
pub trait Lanes: Real {
    /// Arms per vector.
    const WIDTH: usize;
    /// f64 lanes of the same width, for the statistics.
    type Wide: Lanes<Wide = Self::Wide>;
    /// Lane i from `f(i)`, rounded as [`Real::from_f64`] rounds.
    fn from_lanes(f: impl FnMut(usize) -> f64) -> Self;
    /// Lane i, as f64.
    fn lane(self, i: usize) -> f64;
    /// Every lane as f64 (exact).
    fn widen(self) -> Self::Wide;
}

impl Lanes for f64 {
    const WIDTH: usize = 1;
    type Wide = f64;
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> f64 {
        f(0)
    }
    #[inline(always)]
    fn lane(self, _: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn widen(self) -> f64 {
        self
    }
}

impl Lanes for f32 {
    const WIDTH: usize = 1;
    type Wide = f64;
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> f32 {
        f(0) as f32
    }
    #[inline(always)]
    fn lane(self, _: usize) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn widen(self) -> f64 {
        self as f64
    }
}

/// Whether this CPU runs the wide lanes (AVX-512 F and DQ).
pub fn lanes_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512dq")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use x86::{F32x16, F64x8};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Lanes;
    use crate::numeric::real::Real;
    use crate::numeric::soft_math::{self, SimdFloat};
    use std::arch::x86_64::*;
    use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

    /// floor and trunc for `_mm512_roundscale_*`: rounding mode, exceptions suppressed.
    const FLOOR: i32 = _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC;
    const TRUNC: i32 = _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC;

    /// Eight f64 lanes (one AVX-512 register).
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub(crate) struct F64x8(__m512d);

    /// Sixteen f32 lanes (one AVX-512 register).
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub(crate) struct F32x16(__m512);

    /// Sixteen f64 lanes in two registers: the statistics of an [`F32x16`].
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct F64x16(F64x8, F64x8);

    /// The arithmetic operators of a lane type, from a binary function.
    macro_rules! operators {
        ($name:ident, $add:expr, $sub:expr, $mul:expr, $div:expr) => {
            operators!(@op $name, Add, add, AddAssign, add_assign, $add);
            operators!(@op $name, Sub, sub, SubAssign, sub_assign, $sub);
            operators!(@op $name, Mul, mul, MulAssign, mul_assign, $mul);
            impl Div for $name {
                type Output = $name;
                #[inline(always)]
                fn div(self, o: $name) -> $name {
                    $div(self, o)
                }
            }
        };
        (@op $name:ident, $tr:ident, $f:ident, $tra:ident, $fa:ident, $body:expr) => {
            impl $tr for $name {
                type Output = $name;
                #[inline(always)]
                fn $f(self, o: $name) -> $name {
                    $body(self, o)
                }
            }
            impl $tra for $name {
                #[inline(always)]
                fn $fa(&mut self, o: $name) {
                    *self = $body(*self, o);
                }
            }
        };
    }

    /// [`Real`] of a lane type from its [`SimdFloat`] and a few more operations.
    macro_rules! real_lanes {
        ($name:ident, $elem:ty, $soft:path, $sqrt:expr, $max:expr, $min:expr, $select_pos:expr, $all_pos:expr) => {
            impl Real for $name {
                const EPSILON: f64 = <$elem>::EPSILON as f64;
                #[inline(always)]
                fn from_f64(x: f64) -> Self {
                    <$name as SimdFloat>::splat(x as $elem)
                }
                /// Lane 0 (lanes carry independent arms; the engine reads each lane).
                #[inline(always)]
                fn to_f64(self) -> f64 {
                    self.lane(0)
                }
                #[inline(always)]
                fn sqrt(self) -> Self {
                    $sqrt(self)
                }
                #[inline(always)]
                fn sin(self) -> Self {
                    self.sin_cos().0
                }
                #[inline(always)]
                fn cos(self) -> Self {
                    self.sin_cos().1
                }
                #[inline(always)]
                fn sin_cos(self) -> (Self, Self) {
                    use $soft as m;
                    m::sin_cos(self)
                }
                #[inline(always)]
                fn tanh(self) -> Self {
                    use $soft as m;
                    m::tanh(self)
                }
                #[inline(always)]
                fn exp(self) -> Self {
                    use $soft as m;
                    m::exp(self)
                }
                #[inline(always)]
                fn abs(self) -> Self {
                    SimdFloat::abs(self)
                }
                #[inline(always)]
                fn max(self, o: Self) -> Self {
                    $max(self, o)
                }
                #[inline(always)]
                fn min(self, o: Self) -> Self {
                    $min(self, o)
                }
                #[inline(always)]
                fn select_pos(self, a: Self, b: Self) -> Self {
                    $select_pos(self, a, b)
                }
                #[inline(always)]
                fn all_pos(self) -> bool {
                    $all_pos(self)
                }
            }
        };
    }

    // ------------------------------------------------------------ F64x8

    // SAFETY (every block below): see the module doc; F64x8 exists only in
    // code compiled with, and run on, AVX-512F/DQ.
    operators!(
        F64x8,
        |a: F64x8, b: F64x8| F64x8(unsafe { _mm512_add_pd(a.0, b.0) }),
        |a: F64x8, b: F64x8| F64x8(unsafe { _mm512_sub_pd(a.0, b.0) }),
        |a: F64x8, b: F64x8| F64x8(unsafe { _mm512_mul_pd(a.0, b.0) }),
        |a: F64x8, b: F64x8| F64x8(unsafe { _mm512_div_pd(a.0, b.0) })
    );

    impl Neg for F64x8 {
        type Output = F64x8;
        #[inline(always)]
        fn neg(self) -> F64x8 {
            F64x8(unsafe { _mm512_xor_pd(self.0, _mm512_set1_pd(-0.0)) })
        }
    }

    impl F64x8 {
        #[inline(always)]
        fn mask_lt(self, o: F64x8) -> __mmask8 {
            unsafe { _mm512_cmp_pd_mask::<_CMP_LT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn mask_gt(self, o: F64x8) -> __mmask8 {
            unsafe { _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn mask_nan(self) -> __mmask8 {
            unsafe { _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(self.0, self.0) }
        }
        /// Per lane: `b` where the mask bit is set, else `a`.
        #[inline(always)]
        fn blend(m: __mmask8, a: F64x8, b: F64x8) -> F64x8 {
            F64x8(unsafe { _mm512_mask_blend_pd(m, a.0, b.0) })
        }
        #[inline(always)]
        fn to_array(self) -> [f64; 8] {
            let mut out = [0.0; 8];
            unsafe { _mm512_storeu_pd(out.as_mut_ptr(), self.0) };
            out
        }
        #[inline(always)]
        fn from_array(a: [f64; 8]) -> F64x8 {
            F64x8(unsafe { _mm512_loadu_pd(a.as_ptr()) })
        }
    }

    impl SimdFloat for F64x8 {
        type Elem = f64;
        #[inline(always)]
        fn splat(v: f64) -> F64x8 {
            F64x8(unsafe { _mm512_set1_pd(v) })
        }
        #[inline(always)]
        fn mul_add(self, a: F64x8, b: F64x8) -> F64x8 {
            F64x8(unsafe { _mm512_fmadd_pd(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn floor(self) -> F64x8 {
            F64x8(unsafe { _mm512_roundscale_pd::<FLOOR>(self.0) })
        }
        #[inline(always)]
        fn trunc(self) -> F64x8 {
            F64x8(unsafe { _mm512_roundscale_pd::<TRUNC>(self.0) })
        }
        #[inline(always)]
        fn abs(self) -> F64x8 {
            F64x8(unsafe { _mm512_abs_pd(self.0) })
        }
        #[inline(always)]
        fn clamp(self, lo: F64x8, hi: F64x8) -> F64x8 {
            let low = F64x8::blend(self.mask_lt(lo), self, lo);
            F64x8::blend(low.mask_gt(hi), low, hi)
        }
        #[inline(always)]
        fn select_lt(self, bound: F64x8, a: F64x8, b: F64x8) -> F64x8 {
            F64x8::blend(self.mask_lt(bound), b, a)
        }
        #[inline(always)]
        fn pow2(self) -> F64x8 {
            let s = F64x8::splat;
            let biased = (self + s(1023.0)).clamp(s(1.0), s(2046.0));
            let shift = s((1u64 << 52) as f64);
            unsafe {
                let bits = _mm512_sub_epi64(_mm512_castpd_si512((biased + shift).0), _mm512_castpd_si512(shift.0));
                F64x8(_mm512_castsi512_pd(_mm512_slli_epi64::<52>(bits)))
            }
        }
    }

    real_lanes!(
        F64x8,
        f64,
        soft_math,
        |a: F64x8| F64x8(unsafe { _mm512_sqrt_pd(a.0) }),
        // f64::max: the other argument where one is NaN.
        |a: F64x8, b: F64x8| F64x8::blend(b.mask_nan(), F64x8(unsafe { _mm512_max_pd(a.0, b.0) }), a),
        |a: F64x8, b: F64x8| F64x8::blend(b.mask_nan(), F64x8(unsafe { _mm512_min_pd(a.0, b.0) }), a),
        |c: F64x8, a: F64x8, b: F64x8| F64x8::blend(c.mask_gt(F64x8::splat(0.0)), b, a),
        |c: F64x8| c.mask_gt(F64x8::splat(0.0)) == 0xff
    );

    impl Lanes for F64x8 {
        const WIDTH: usize = 8;
        type Wide = F64x8;
        #[inline(always)]
        fn from_lanes(f: impl FnMut(usize) -> f64) -> F64x8 {
            F64x8::from_array(std::array::from_fn(f))
        }
        #[inline(always)]
        fn lane(self, i: usize) -> f64 {
            self.to_array()[i]
        }
        #[inline(always)]
        fn widen(self) -> F64x8 {
            self
        }
    }

    // ----------------------------------------------------------- F32x16

    operators!(
        F32x16,
        |a: F32x16, b: F32x16| F32x16(unsafe { _mm512_add_ps(a.0, b.0) }),
        |a: F32x16, b: F32x16| F32x16(unsafe { _mm512_sub_ps(a.0, b.0) }),
        |a: F32x16, b: F32x16| F32x16(unsafe { _mm512_mul_ps(a.0, b.0) }),
        |a: F32x16, b: F32x16| F32x16(unsafe { _mm512_div_ps(a.0, b.0) })
    );

    impl Neg for F32x16 {
        type Output = F32x16;
        #[inline(always)]
        fn neg(self) -> F32x16 {
            F32x16(unsafe { _mm512_xor_ps(self.0, _mm512_set1_ps(-0.0)) })
        }
    }

    impl F32x16 {
        #[inline(always)]
        fn mask_lt(self, o: F32x16) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn mask_gt(self, o: F32x16) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn mask_nan(self) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_UNORD_Q>(self.0, self.0) }
        }
        #[inline(always)]
        fn blend(m: __mmask16, a: F32x16, b: F32x16) -> F32x16 {
            F32x16(unsafe { _mm512_mask_blend_ps(m, a.0, b.0) })
        }
        #[inline(always)]
        fn to_array(self) -> [f32; 16] {
            let mut out = [0.0; 16];
            unsafe { _mm512_storeu_ps(out.as_mut_ptr(), self.0) };
            out
        }
    }

    impl SimdFloat for F32x16 {
        type Elem = f32;
        #[inline(always)]
        fn splat(v: f32) -> F32x16 {
            F32x16(unsafe { _mm512_set1_ps(v) })
        }
        #[inline(always)]
        fn mul_add(self, a: F32x16, b: F32x16) -> F32x16 {
            F32x16(unsafe { _mm512_fmadd_ps(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn floor(self) -> F32x16 {
            F32x16(unsafe { _mm512_roundscale_ps::<FLOOR>(self.0) })
        }
        #[inline(always)]
        fn trunc(self) -> F32x16 {
            F32x16(unsafe { _mm512_roundscale_ps::<TRUNC>(self.0) })
        }
        #[inline(always)]
        fn abs(self) -> F32x16 {
            F32x16(unsafe { _mm512_abs_ps(self.0) })
        }
        #[inline(always)]
        fn clamp(self, lo: F32x16, hi: F32x16) -> F32x16 {
            let low = F32x16::blend(self.mask_lt(lo), self, lo);
            F32x16::blend(low.mask_gt(hi), low, hi)
        }
        #[inline(always)]
        fn select_lt(self, bound: F32x16, a: F32x16, b: F32x16) -> F32x16 {
            F32x16::blend(self.mask_lt(bound), b, a)
        }
        #[inline(always)]
        fn pow2(self) -> F32x16 {
            let s = F32x16::splat;
            let biased = (self + s(127.0)).clamp(s(1.0), s(254.0));
            let shift = s((1u32 << 23) as f32);
            unsafe {
                let bits = _mm512_sub_epi32(_mm512_castps_si512((biased + shift).0), _mm512_castps_si512(shift.0));
                F32x16(_mm512_castsi512_ps(_mm512_slli_epi32::<23>(bits)))
            }
        }
    }

    real_lanes!(
        F32x16,
        f32,
        soft_math::single,
        |a: F32x16| F32x16(unsafe { _mm512_sqrt_ps(a.0) }),
        |a: F32x16, b: F32x16| F32x16::blend(b.mask_nan(), F32x16(unsafe { _mm512_max_ps(a.0, b.0) }), a),
        |a: F32x16, b: F32x16| F32x16::blend(b.mask_nan(), F32x16(unsafe { _mm512_min_ps(a.0, b.0) }), a),
        |c: F32x16, a: F32x16, b: F32x16| F32x16::blend(c.mask_gt(F32x16::splat(0.0)), b, a),
        |c: F32x16| c.mask_gt(F32x16::splat(0.0)) == 0xffff
    );

    impl Lanes for F32x16 {
        const WIDTH: usize = 16;
        type Wide = F64x16;
        #[inline(always)]
        fn from_lanes(mut f: impl FnMut(usize) -> f64) -> F32x16 {
            let a: [f32; 16] = std::array::from_fn(|i| f(i) as f32);
            F32x16(unsafe { _mm512_loadu_ps(a.as_ptr()) })
        }
        #[inline(always)]
        fn lane(self, i: usize) -> f64 {
            self.to_array()[i] as f64
        }
        #[inline(always)]
        fn widen(self) -> F64x16 {
            unsafe {
                let lo = _mm512_cvtps_pd(_mm512_castps512_ps256(self.0));
                let hi = _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(self.0))));
                F64x16(F64x8(lo), F64x8(hi))
            }
        }
    }

    // ----------------------------------------------------------- F64x16

    /// An F64x16 operation as the same F64x8 operation on both halves.
    macro_rules! halves {
        (|$($a:ident),*| $e:expr) => {
            |$($a: F64x16),*| F64x16(
                { let ($($a),*) = ($($a.0),*); $e },
                { let ($($a),*) = ($($a.1),*); $e },
            )
        };
    }

    operators!(F64x16, halves!(|a, b| a + b), halves!(|a, b| a - b), halves!(|a, b| a * b), halves!(|a, b| a / b));

    impl Neg for F64x16 {
        type Output = F64x16;
        #[inline(always)]
        fn neg(self) -> F64x16 {
            F64x16(-self.0, -self.1)
        }
    }

    impl SimdFloat for F64x16 {
        type Elem = f64;
        #[inline(always)]
        fn splat(v: f64) -> F64x16 {
            F64x16(F64x8::splat(v), F64x8::splat(v))
        }
        #[inline(always)]
        fn mul_add(self, a: F64x16, b: F64x16) -> F64x16 {
            halves!(|x, a, b| x.mul_add(a, b))(self, a, b)
        }
        #[inline(always)]
        fn floor(self) -> F64x16 {
            F64x16(self.0.floor(), self.1.floor())
        }
        #[inline(always)]
        fn trunc(self) -> F64x16 {
            F64x16(self.0.trunc(), self.1.trunc())
        }
        #[inline(always)]
        fn abs(self) -> F64x16 {
            F64x16(SimdFloat::abs(self.0), SimdFloat::abs(self.1))
        }
        #[inline(always)]
        fn clamp(self, lo: F64x16, hi: F64x16) -> F64x16 {
            halves!(|x, lo, hi| x.clamp(lo, hi))(self, lo, hi)
        }
        #[inline(always)]
        fn select_lt(self, bound: F64x16, a: F64x16, b: F64x16) -> F64x16 {
            halves!(|x, bound, a, b| x.select_lt(bound, a, b))(self, bound, a, b)
        }
        #[inline(always)]
        fn pow2(self) -> F64x16 {
            F64x16(self.0.pow2(), self.1.pow2())
        }
    }

    real_lanes!(
        F64x16,
        f64,
        soft_math,
        |a: F64x16| F64x16(a.0.sqrt(), a.1.sqrt()),
        halves!(|a, b| Real::max(a, b)),
        halves!(|a, b| Real::min(a, b)),
        halves!(|c, a, b| c.select_pos(a, b)),
        |c: F64x16| c.0.all_pos() && c.1.all_pos()
    );

    impl Lanes for F64x16 {
        const WIDTH: usize = 16;
        type Wide = F64x16;
        #[inline(always)]
        fn from_lanes(mut f: impl FnMut(usize) -> f64) -> F64x16 {
            let a: [f64; 16] = std::array::from_fn(&mut f);
            F64x16(F64x8::from_array(a[..8].try_into().unwrap()), F64x8::from_array(a[8..].try_into().unwrap()))
        }
        #[inline(always)]
        fn lane(self, i: usize) -> f64 {
            if i < 8 {
                self.0.lane(i)
            } else {
                self.1.lane(i - 8)
            }
        }
        #[inline(always)]
        fn widen(self) -> F64x16 {
            self
        }
    }

    /// Inputs for the checks: every f64 class and magnitude that matters.
    fn inputs() -> Vec<f64> {
        let mut v = vec![0.0, -0.0, 1.0, -1.0, 0.5, -2.5, 3.0, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 1e-310, -1e-310];
        v.extend([
            1e300,
            -1e300,
            1e-3,
            7.25,
            -123.456,
            1e6,
            -3.9e4,
            709.0,
            -745.0,
            800.0,
            -800.0,
            std::f64::consts::FRAC_PI_4,
            std::f64::consts::FRAC_PI_2,
        ]);
        let mut x = 0.123_f64;
        for _ in 0..40 {
            x = (x * 7919.0 + 0.417).fract();
            v.push((x - 0.5) * 60.0);
        }
        v
    }

    fn same64(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    fn same32(a: f32, b: f32) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    /// The lane results of `wide` against `scalar` on every input triple,
    /// eight (or sixteen) at a time.
    macro_rules! check_op {
        ($lanes:ty, $elem:ty, $same:ident, $name:expr, $xs:expr, |$a:ident, $b:ident, $c:ident| $wide:expr, |$x:ident, $y:ident, $z:ident| $scalar:expr) => {{
            let xs: Vec<$elem> = $xs.iter().map(|v| *v as $elem).collect();
            let n = <$lanes as Lanes>::WIDTH;
            for chunk in 0..xs.len() {
                let pick = |off: usize| -> Vec<$elem> { (0..n).map(|i| xs[(chunk + i * 7 + off) % xs.len()]).collect() };
                let (p, q, r) = (pick(0), pick(3), pick(11));
                let lanes = |v: &Vec<$elem>| <$lanes as Lanes>::from_lanes(|i| v[i] as f64);
                let ($a, $b, $c) = (lanes(&p), lanes(&q), lanes(&r));
                let got: $lanes = $wide;
                for i in 0..n {
                    let ($x, $y, $z) = (p[i], q[i], r[i]);
                    let want: $elem = $scalar;
                    if !$same(got.lane(i) as $elem, want) {
                        return Err(format!(
                            "{} on {}: lane {i} of ({:?}, {:?}, {:?}) gave {:?}, the scalar {:?}",
                            $name,
                            stringify!($lanes),
                            p[i],
                            q[i],
                            r[i],
                            got.lane(i),
                            want
                        ));
                    }
                }
            }
        }};
    }

    /// Every operation of one lane type against its scalar twin.
    macro_rules! check_type {
        ($lanes:ty, $elem:ty, $same:ident, $soft:path, $xs:expr) => {{
            use $soft as m;
            check_op!($lanes, $elem, $same, "+", $xs, |a, b, _c| a + b, |x, y, _z| x + y);
            check_op!($lanes, $elem, $same, "-", $xs, |a, b, _c| a - b, |x, y, _z| x - y);
            check_op!($lanes, $elem, $same, "*", $xs, |a, b, _c| a * b, |x, y, _z| x * y);
            check_op!($lanes, $elem, $same, "/", $xs, |a, b, _c| a / b, |x, y, _z| x / y);
            check_op!($lanes, $elem, $same, "neg", $xs, |a, _b, _c| -a, |x, _y, _z| -x);
            check_op!($lanes, $elem, $same, "sqrt", $xs, |a, _b, _c| Real::sqrt(a), |x, _y, _z| x.sqrt());
            check_op!($lanes, $elem, $same, "abs", $xs, |a, _b, _c| Real::abs(a), |x, _y, _z| x.abs());
            check_op!($lanes, $elem, $same, "max", $xs, |a, b, _c| Real::max(a, b), |x, y, _z| Real::max(x, y));
            check_op!($lanes, $elem, $same, "min", $xs, |a, b, _c| Real::min(a, b), |x, y, _z| Real::min(x, y));
            check_op!($lanes, $elem, $same, "select_pos", $xs, |a, b, c| a.select_pos(b, c), |x, y, z| x.select_pos(y, z));
            check_op!($lanes, $elem, $same, "floor", $xs, |a, _b, _c| a.floor(), |x, _y, _z| x.floor());
            check_op!($lanes, $elem, $same, "trunc", $xs, |a, _b, _c| a.trunc(), |x, _y, _z| x.trunc());
            check_op!($lanes, $elem, $same, "mul_add", $xs, |a, b, c| a.mul_add(b, c), |x, y, z| x.mul_add(y, z));
            check_op!($lanes, $elem, $same, "select_lt", $xs, |a, b, c| a.select_lt(b, c, a), |x, y, z| x.select_lt(y, z, x));
            check_op!($lanes, $elem, $same, "clamp", $xs, |a, _b, _c| a.clamp(<$lanes>::splat(-2.0), <$lanes>::splat(3.0)), |x, _y, _z| {
                SimdFloat::clamp(x, -2.0, 3.0)
            });
            check_op!($lanes, $elem, $same, "pow2", $xs, |a, _b, _c| a.floor().pow2(), |x, _y, _z| x.floor().pow2());
            check_op!($lanes, $elem, $same, "sin", $xs, |a, _b, _c| m::sin_cos(a).0, |x, _y, _z| m::sin_cos(x).0);
            check_op!($lanes, $elem, $same, "cos", $xs, |a, _b, _c| m::sin_cos(a).1, |x, _y, _z| m::sin_cos(x).1);
            check_op!($lanes, $elem, $same, "exp", $xs, |a, _b, _c| m::exp(a), |x, _y, _z| m::exp(x));
            check_op!($lanes, $elem, $same, "tanh", $xs, |a, _b, _c| m::tanh(a), |x, _y, _z| m::tanh(x));
        }};
    }

    /// The checks of [`super::check_lane_operations`], compiled with the
    /// wide instructions (the scalar twins are inlined into the same code,
    /// so `mul_add` is a hardware FMA on both sides).
    #[target_feature(enable = "avx512f,avx512dq,avx2,fma")]
    pub(super) fn check_all() -> Result<(), String> {
        let xs = inputs();
        check_type!(F64x8, f64, same64, soft_math, xs);
        check_type!(F64x16, f64, same64, soft_math, xs);
        check_type!(F32x16, f32, same32, soft_math::single, xs);
        // f32 lanes widen exactly, and round from f64 as `as f32` does.
        for &x in &xs {
            let v = F32x16::from_f64(x);
            if !same32(v.lane(3) as f32, x as f32) {
                return Err(format!("F32x16::from_f64({x:?}) gave {:?}, not {:?}", v.lane(3), x as f32));
            }
            let w = v.widen();
            if !same64(w.lane(13), (x as f32) as f64) {
                return Err(format!("F32x16::widen of {x:?} gave {:?}", w.lane(13)));
            }
        }
        Ok(())
    }
}

/// Checks every operation of the wide lane types against the same
/// operation on scalars, bit for bit, on inputs that include ±0, ±∞, NaN,
/// subnormals and large and small magnitudes. The lane loop's bit-exact
/// agreement with the one-arm path rests on it. Errors name the operation
/// and the input; `Ok(false)` means there are no wide lanes on this CPU.
pub fn check_lane_operations() -> Result<bool, String> {
    #[cfg(target_arch = "x86_64")]
    if lanes_available() {
        // SAFETY: the CPU has AVX-512F/DQ, checked above.
        return unsafe { x86::check_all() }.map(|()| true);
    }
    Ok(false)
}
