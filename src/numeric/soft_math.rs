//! f64 and f32 transcendental functions by range reduction and polynomials,
//! twins of `shaders/real_f64.wgsl` and `shaders/real_f32.wgsl`. They exist
//! because Vulkan's GLSL.std.450 defines `sin`, `cos`, `tanh`, `exp` only
//! for 16/32-bit floats: on lavapipe those builtins return NaN for f64. The
//! CPU's f64 path uses these same algorithms, so the f64 GPU kernel and the
//! f64 CPU reference agree to rounding.
//!
//! Every function is written once, generic over [`SimdFloat`]: a plain
//! `f64`/`f32` or a SIMD vector of them (`super::lanes`). Branches on the
//! quadrant or the range are selects, so the scalar and the lane results
//! are the same bits.
//!
//! Coefficients are fdlibm's (Sun Microsystems, 1993): `__kernel_sin`,
//! `__kernel_cos`, `__ieee754_exp`; accuracy ≈ 1 ulp for |x| up to ~1e5.
//! [`single`] holds the f32 twins (Cephes `sinf`/`cosf`, FreeBSD `expf`).
//!
//! The polynomials and the Cody–Waite reduction are written with fused
//! multiply-adds (`mul_add`): one instruction for two flops, and one
//! rounding less. The WGSL twins write a·b + c (Vulkan does not promise
//! `fma` fused), so the kernels agree with these to rounding, not bit for
//! bit (docs/validation.md).

// fdlibm's and Cephes' constants are kept digit for digit as published (the
// rounded literal is the same f64 or f32; the extra digits let a reader check
// them against the source).
#![allow(clippy::excessive_precision, clippy::approx_constant)]

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The operations the soft math is written in: IEEE arithmetic, fused
/// multiply-add, rounding to an integral value, and the selects that
/// replace branches. Implemented by `f64`, `f32` and the SIMD lane types.
pub trait SimdFloat: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self> {
    /// The element type, `f64` or `f32`.
    type Elem: Copy;
    /// Every lane set to `v`.
    fn splat(v: Self::Elem) -> Self;
    /// self · a + b, rounded once.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// Rounds toward −∞ (the quadrant and exponent of the reductions, as WGSL's `floor`).
    fn floor(self) -> Self;
    /// Rounds toward zero (the halving of [`ldexp`]'s exponent, as the kernel's i32 division).
    fn trunc(self) -> Self;
    /// |x|, exact.
    fn abs(self) -> Self;
    /// As `f64::clamp`: `lo` below `lo`, `hi` above `hi`, NaN stays NaN.
    fn clamp(self, lo: Self, hi: Self) -> Self;
    /// Per lane: `if self < bound { a } else { b }` (NaN gives `b`).
    fn select_lt(self, bound: Self, a: Self, b: Self) -> Self;
    /// 2^k for an integral k within the normal exponents (clamped to them;
    /// [−1022, 1023] for f64) from its bits: the biased exponent, added to
    /// 2^(fraction bits), is the low bits of the sum's representation;
    /// shifted into the exponent field it is 2^k. Float arithmetic and bit
    /// operations only, so that it vectorizes (a float-to-int conversion
    /// does not).
    fn pow2(self) -> Self;
}

macro_rules! scalar_simd_float {
    ($t:ty, $bits:ty) => {
        impl SimdFloat for $t {
            type Elem = $t;
            #[inline(always)]
            fn splat(v: $t) -> $t {
                v
            }
            #[inline(always)]
            fn mul_add(self, a: $t, b: $t) -> $t {
                <$t>::mul_add(self, a, b)
            }
            #[inline(always)]
            fn floor(self) -> $t {
                <$t>::floor(self)
            }
            #[inline(always)]
            fn trunc(self) -> $t {
                <$t>::trunc(self)
            }
            #[inline(always)]
            fn abs(self) -> $t {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn clamp(self, lo: $t, hi: $t) -> $t {
                <$t>::clamp(self, lo, hi)
            }
            #[inline(always)]
            fn select_lt(self, bound: $t, a: $t, b: $t) -> $t {
                if self < bound {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn pow2(self) -> $t {
                const FRACTION_BITS: u32 = <$t>::MANTISSA_DIGITS - 1;
                let bias = (<$t>::MAX_EXP - 1) as $t;
                let shift = ((1 as $bits) << FRACTION_BITS) as $t;
                let biased = (self + bias).clamp(1.0, 2.0 * bias);
                <$t>::from_bits(((biased + shift).to_bits() - shift.to_bits()) << FRACTION_BITS)
            }
        }
    };
}

scalar_simd_float!(f64, u64);
scalar_simd_float!(f32, u32);

/// `pub fn NAME(x) = BODY`: calls the `#[inline(always)]` function BODY
/// through a copy compiled with hardware FMA when the CPU has it (checked by a
/// cached load). There each `mul_add` of BODY is one instruction; without the
/// feature it is a libm call (a software fma). The same bits either way.
macro_rules! fma_dispatched {
    ($(#[$doc:meta])* pub fn $name:ident($x:ident: $t:ty) -> $r:ty = $body:expr) => {
        $(#[$doc])*
        pub fn $name($x: $t) -> $r {
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("fma") {
                #[target_feature(enable = "fma")]
                fn with_fma($x: $t) -> $r {
                    $body($x)
                }
                // SAFETY: the CPU has FMA, checked on the line above.
                return unsafe { with_fma($x) };
            }
            $body($x)
        }
    };
}

/// The functions over a module's constants and kernels, generic over the
/// [`SimdFloat`] of element `$t`; one text for f64 and f32. `soft_*` are
/// their scalar entry points.
macro_rules! soft_functions {
    ($t:ty) => {
        /// x = n·π/2 + r with |r| ≤ π/4 (about); returns (r, n mod 4 as 0.0 ..= 3.0).
        #[inline(always)]
        pub fn reduce_half_pi<V: SimdFloat<Elem = $t>>(x: V) -> (V, V) {
            let s = V::splat;
            // floor(y + ½) rather than round(): WGSL's round() rounds half to even.
            let n = (x * s(TWO_OVER_PI) + s(0.5)).floor();
            let r = cody_waite(x, n);
            // n mod 4 in 0..4, also for negative n.
            let quadrant = n - s(4.0) * (n * s(0.25)).floor();
            (r, quadrant)
        }

        /// (sin x, cos x) from one reduction.
        #[inline(always)]
        pub fn sin_cos<V: SimdFloat<Elem = $t>>(x: V) -> (V, V) {
            let (r, q) = reduce_half_pi(x);
            let s = kernel_sin(r);
            let c = kernel_cos(r);
            let (h0, h1, h2) = (V::splat(0.5), V::splat(1.5), V::splat(2.5));
            let sin = q.select_lt(h0, s, q.select_lt(h1, c, q.select_lt(h2, -s, -c)));
            let cos = q.select_lt(h0, c, q.select_lt(h1, -s, q.select_lt(h2, -c, s)));
            (sin, cos)
        }

        /// e^x by x = k ln2 + r and a rational approximation of e^r (fdlibm).
        #[inline(always)]
        pub fn exp<V: SimdFloat<Elem = $t>>(x: V) -> V {
            let s = V::splat;
            let xc = x.clamp(s(EXP_LO), s(EXP_HI));
            let k = (xc * s(INV_LN2) + s(0.5)).floor();
            let hi = xc - k * s(LN2_HI);
            let lo = k * s(LN2_LO);
            let r = hi - lo;
            let z = r * r;
            let c = r - z * exp_poly(z);
            let y = s(1.0) - ((lo - (r * c) / (s(2.0) - c)) - hi);
            x.select_lt(s(EXP_LO), s(0.0), ldexp(y, k))
        }

        /// y · 2^k for an integral k (as a float) by two exact power-of-two
        /// multiplications, y · 2^h · 2^(k − h) with h = k/2 truncated toward
        /// zero, as the kernel's i32 division truncates.
        #[inline(always)]
        pub fn ldexp<V: SimdFloat<Elem = $t>>(y: V, k: V) -> V {
            let half = (k * V::splat(0.5)).trunc();
            y * half.pow2() * (k - half).pow2()
        }

        /// tanh x = sign(x) (1 − 2/(e^{2|x|} + 1)); absolute error ≈ 1 ulp of 1.
        #[inline(always)]
        pub fn tanh<V: SimdFloat<Elem = $t>>(x: V) -> V {
            let s = V::splat;
            let t = s(1.0) - s(2.0) / (exp(s(2.0) * x.abs()) + s(1.0));
            x.select_lt(s(0.0), -t, t)
        }

        fma_dispatched! {
            /// (sin x, cos x) of a scalar.
            pub fn soft_sin_cos(x: $t) -> ($t, $t) = sin_cos::<$t>
        }

        /// sin x of a scalar: the first half of [`soft_sin_cos`] (the reduction is shared).
        pub fn soft_sin(x: $t) -> $t {
            soft_sin_cos(x).0
        }

        /// cos x of a scalar: the second half of [`soft_sin_cos`] (the reduction is shared).
        pub fn soft_cos(x: $t) -> $t {
            soft_sin_cos(x).1
        }

        fma_dispatched! {
            /// e^x of a scalar.
            pub fn soft_exp(x: $t) -> $t = exp::<$t>
        }

        fma_dispatched! {
            /// tanh x of a scalar.
            pub fn soft_tanh(x: $t) -> $t = tanh::<$t>
        }
    };
}

// π/2 split for Cody–Waite reduction: PIO2_1 + PIO2_2 + PIO2_3 ≈ π/2, each
// with enough trailing zero bits that n·PIO2_k is exact for |n| < 2^20.
/// π/2's leading part: 33 significant bits (fdlibm `pio2_1`).
pub const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
/// The second 33 bits of π/2 (fdlibm `pio2_2`).
pub const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
/// The next 33 bits of π/2 (fdlibm `pio2_3`).
pub const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21;
/// The tail of π/2 beyond [`PIO2_3`] (fdlibm `pio2_3t`).
pub const PIO2_3T: f64 = 8.478_427_660_368_899_569_97e-32;
/// 2/π to f64 precision (fdlibm `invpio2`): n = ⌊x·2/π + ½⌋.
pub const TWO_OVER_PI: f64 = 6.366_197_723_675_813_824_33e-01;

const S1: f64 = -1.666_666_666_666_663_243_48e-01;
const S2: f64 = 8.333_333_333_322_489_461_24e-03;
const S3: f64 = -1.984_126_982_985_794_931_34e-04;
const S4: f64 = 2.755_731_370_707_006_767_89e-06;
const S5: f64 = -2.505_076_025_340_686_341_95e-08;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

const C1: f64 = 4.166_666_666_666_660_190_37e-02;
const C2: f64 = -1.388_888_888_887_410_957_49e-03;
const C3: f64 = 2.480_158_728_947_672_941_78e-05;
const C4: f64 = -2.755_731_435_139_066_330_35e-07;
const C5: f64 = 2.087_572_321_298_174_827_90e-09;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// sin on [−π/4, π/4]: x + x z (S1 + z r), r = S2 + z (S3 + …), by fused
/// multiply-adds.
#[inline(always)]
pub fn kernel_sin<V: SimdFloat<Elem = f64>>(x: V) -> V {
    let s = V::splat;
    let z = x * x;
    let r = z.mul_add(z.mul_add(z.mul_add(z.mul_add(s(S6), s(S5)), s(S4)), s(S3)), s(S2));
    (x * z).mul_add(z.mul_add(r, s(S1)), x)
}

/// cos on [−π/4, π/4]: w + (((1 − w) − z/2) + z r) with w = 1 − z/2 and
/// r = z (C1 + z (C2 + …)), by fused multiply-adds.
#[inline(always)]
pub fn kernel_cos<V: SimdFloat<Elem = f64>>(x: V) -> V {
    let s = V::splat;
    let z = x * x;
    let r = z * z.mul_add(z.mul_add(z.mul_add(z.mul_add(z.mul_add(s(C6), s(C5)), s(C4)), s(C3)), s(C2)), s(C1));
    let hz = s(0.5) * z;
    let w = s(1.0) - hz;
    w + z.mul_add(r, (s(1.0) - w) - hz)
}

/// r = x − n·π/2 in four parts (Cody–Waite), each subtracted by one fused
/// multiply-add (n·PIO2_1 is exact in any case).
#[inline(always)]
pub fn cody_waite<V: SimdFloat<Elem = f64>>(x: V, n: V) -> V {
    let s = V::splat;
    n.mul_add(s(-PIO2_3T), n.mul_add(s(-PIO2_3), n.mul_add(s(-PIO2_2), n.mul_add(s(-PIO2_1), x))))
}

/// ln 2's leading part, with trailing zero bits so that k·LN2_HI is exact (fdlibm `ln2HI`).
pub const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01;
/// ln 2 − [`LN2_HI`] (fdlibm `ln2LO`).
pub const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
/// 1/ln 2 (fdlibm `invln2`): k = ⌊x/ln 2 + ½⌋.
pub const INV_LN2: f64 = 1.442_695_040_888_963_387_00e+00;
/// Coefficient of z in e^r's rational approximation (fdlibm `P1`).
pub const P1: f64 = 1.666_666_666_666_660_190_37e-01;
/// Coefficient of z² (fdlibm `P2`).
pub const P2: f64 = -2.777_777_777_701_559_338_42e-03;
/// Coefficient of z³ (fdlibm `P3`).
pub const P3: f64 = 6.613_756_321_437_934_361_17e-05;
/// Coefficient of z⁴ (fdlibm `P4`).
pub const P4: f64 = -1.653_390_220_546_525_153_90e-06;
/// Coefficient of z⁵ (fdlibm `P5`).
pub const P5: f64 = 4.138_136_797_057_238_460_39e-08;

/// e^x's polynomial R(z) = P1 + z(P2 + …), z = r² (fdlibm `__ieee754_exp`).
#[inline(always)]
pub fn exp_poly<V: SimdFloat<Elem = f64>>(z: V) -> V {
    let s = V::splat;
    z.mul_add(z.mul_add(z.mul_add(z.mul_add(s(P5), s(P4)), s(P3)), s(P2)), s(P1))
}

/// e^x is 0 below EXP_LO (−745.2) and e^EXP_HI (≈ 1.8e308) above EXP_HI.
pub const EXP_LO: f64 = -745.2;
/// Upper clamp of exp's argument, just below ln(f64::MAX) ≈ 709.78.
pub const EXP_HI: f64 = 709.78;

soft_functions!(f64);

#[cfg(test)]
mod tests {
    use super::{soft_cos, soft_exp, soft_sin, soft_tanh};

    fn ulps(a: f64, b: f64) -> f64 {
        ((a - b) / (b.abs().max(f64::MIN_POSITIVE) * f64::EPSILON)).abs()
    }

    #[test]
    fn sin_and_cos_agree_with_libm_to_about_an_ulp() {
        let mut worst: f64 = 0.0;
        let mut x: f64 = -2000.0;
        while x < 2000.0 {
            let (s, c) = x.sin_cos();
            // Relative error where the value is not tiny; absolute near zeros.
            worst = worst.max(if s.abs() > 1e-3 { ulps(soft_sin(x), s) } else { (soft_sin(x) - s).abs() / f64::EPSILON });
            worst = worst.max(if c.abs() > 1e-3 { ulps(soft_cos(x), c) } else { (soft_cos(x) - c).abs() / f64::EPSILON });
            x += 0.012_345_6;
        }
        assert!(worst < 4.0, "worst error {worst} ulps");
        assert_eq!(soft_sin(0.0), 0.0);
        assert_eq!(soft_cos(0.0), 1.0);
    }

    #[test]
    fn exp_and_tanh_agree_with_libm() {
        let mut x: f64 = -700.0;
        while x < 700.0 {
            // fdlibm's exp is < 1 ulp; ours lacks only its subnormal handling.
            assert!(ulps(soft_exp(x), x.exp()) < 3.0, "exp({x}) = {} vs {}", soft_exp(x), x.exp());
            x += 0.731;
        }
        let mut x: f64 = -30.0;
        while x < 30.0 {
            assert!((soft_tanh(x) - x.tanh()).abs() < 4.0 * f64::EPSILON, "tanh({x})");
            x += 0.0173;
        }
        assert_eq!(soft_exp(0.0), 1.0);
        assert_eq!(soft_exp(-1e6), 0.0);
    }

    /// Error of an f32 result in f32 ulps of the f64 reference (absolute, in
    /// units of f32's epsilon, where the reference is below `tiny`).
    fn ulps32(a: f32, reference: f64, tiny: f64) -> f64 {
        let scale = if reference.abs() > tiny { reference.abs() } else { 1.0 };
        (a as f64 - reference).abs() / (scale * f32::EPSILON as f64)
    }

    #[test]
    fn f32_split_of_half_pi_is_exact_in_its_leading_part_and_sums_to_half_pi() {
        // n·PIO2_1 must be exact for |n| < 2^16: at most 24 − 16 = 8 significant bits.
        assert_eq!(super::single::PIO2_1.to_bits() & ((1 << 16) - 1), 0);
        let sum = super::single::PIO2_1 as f64 + super::single::PIO2_2 as f64 + super::single::PIO2_3 as f64;
        assert!((sum - std::f64::consts::FRAC_PI_2).abs() < 1e-14, "{sum}");
        assert!((super::single::TWO_OVER_PI as f64 - std::f64::consts::FRAC_2_PI).abs() < f32::EPSILON as f64);
        // And the f64 split, to f64's precision beyond π/2 itself.
        let sum64 = super::PIO2_1 + super::PIO2_2 + super::PIO2_3;
        assert!((sum64 - std::f64::consts::FRAC_PI_2).abs() <= f64::EPSILON);
    }

    #[test]
    fn f32_sin_and_cos_agree_with_the_f64_reference_to_a_few_ulps() {
        let mut worst: f64 = 0.0;
        let mut x: f32 = -2000.0;
        while x < 2000.0 {
            let (s, c) = super::single::soft_sin_cos(x);
            let (rs, rc) = (x as f64).sin_cos();
            worst = worst.max(ulps32(s, rs, 1e-2)).max(ulps32(c, rc, 1e-2));
            assert_eq!((super::single::soft_sin(x), super::single::soft_cos(x)), (s, c));
            x += 0.012_345_6;
        }
        assert!(worst < 4.0, "worst error {worst} f32 ulps");
        assert_eq!(super::single::soft_sin(0.0), 0.0);
        assert_eq!(super::single::soft_cos(0.0), 1.0);
    }

    #[test]
    fn f32_exp_and_tanh_agree_with_the_f64_reference() {
        let mut worst: f64 = 0.0;
        let mut x: f32 = -87.0;
        while x < 88.0 {
            worst = worst.max(ulps32(super::single::soft_exp(x), (x as f64).exp(), 0.0));
            x += 0.0731;
        }
        assert!(worst < 3.0, "exp: worst error {worst} f32 ulps");
        let mut x: f32 = -20.0;
        while x < 20.0 {
            let err = (super::single::soft_tanh(x) as f64 - (x as f64).tanh()).abs();
            assert!(err < 3.0 * f32::EPSILON as f64, "tanh({x}): error {err}");
            x += 0.0173;
        }
        assert_eq!(super::single::soft_exp(0.0), 1.0);
        assert_eq!(super::single::soft_exp(-1e6), 0.0);
        assert!(super::single::soft_exp(1e6).is_finite());
    }

    /// ldexp by float arithmetic against 2^k built from integer exponent bits,
    /// over the normal range and at the ends exp reaches (subnormal, near overflow).
    #[test]
    fn ldexp_is_exact_scaling_by_powers_of_two() {
        for k in -1022i32..=1023 {
            let two_k = f64::from_bits(((k + 1023) as u64) << 52);
            assert_eq!(super::ldexp(1.5, k as f64), 1.5 * two_k, "k = {k}");
            assert_eq!(super::ldexp(-0.75, k as f64), -0.75 * two_k, "k = {k}");
        }
        assert_eq!(super::ldexp(1.0, -1074.0), f64::from_bits(1));
        assert_eq!(super::ldexp(0.99, 1024.0), 0.99 * 2.0 * f64::from_bits(2046 << 52));
        for k in -126i32..=127 {
            let two_k = f32::from_bits(((k + 127) as u32) << 23);
            assert_eq!(super::single::ldexp(1.5, k as f32), 1.5 * two_k, "k = {k}");
        }
        assert_eq!(super::single::ldexp(1.0, -149.0), f32::from_bits(1));
    }
}

/// The f32 twins, for the CPU's f32 path (scalar and SIMD lanes alike): the
/// same algorithms as the f64 ones with Cephes' single-precision split of
/// π/2 and minimax polynomials (`sinf.c`, S. L. Moshier, 1989), and
/// FreeBSD's `e_expf.c` reduction and polynomial. Accuracy ≈ 1–2 ulp of f32
/// for |x| up to ~1e4 (this file's tests hold them to the f64 reference).
pub mod single {
    use super::SimdFloat;

    /// 2/π rounded to f32: n = ⌊x·2/π + ½⌋.
    pub const TWO_OVER_PI: f32 = 6.366_197_7e-1;
    /// π/2 = PIO2_1 + PIO2_2 + PIO2_3 (Cephes DP1..DP3 × 2); PIO2_1 has 8
    /// significant bits, so n·PIO2_1 is exact for |n| < 2^16.
    pub const PIO2_1: f32 = 1.570_312_5;
    /// The next bits of π/2 after [`PIO2_1`] (Cephes DP2 × 2).
    pub const PIO2_2: f32 = 4.837_512_969_970_703_125e-4;
    /// The tail of π/2 after [`PIO2_2`] (Cephes DP3 × 2).
    pub const PIO2_3: f32 = 7.549_789_954_891_882_16e-8;

    /// r = x − n·π/2 in three parts (Cody–Waite), each subtracted by one fused
    /// multiply-add (n·PIO2_1 is exact for |n| < 2^16).
    #[inline(always)]
    pub fn cody_waite<V: SimdFloat<Elem = f32>>(x: V, n: V) -> V {
        let s = V::splat;
        n.mul_add(s(-PIO2_3), n.mul_add(s(-PIO2_2), n.mul_add(s(-PIO2_1), x)))
    }

    /// sin on [−π/4, π/4] (Cephes `sinf`).
    #[inline(always)]
    pub fn kernel_sin<V: SimdFloat<Elem = f32>>(x: V) -> V {
        let s = V::splat;
        let z = x * x;
        (x * z).mul_add(z.mul_add(z.mul_add(s(-1.951_529_589_1e-4), s(8.332_160_873_6e-3)), s(-1.666_665_461_1e-1)), x)
    }

    /// cos on [−π/4, π/4] (Cephes `cosf`).
    #[inline(always)]
    pub fn kernel_cos<V: SimdFloat<Elem = f32>>(x: V) -> V {
        let s = V::splat;
        let z = x * x;
        let poly = z.mul_add(z.mul_add(s(2.443_315_711_809_948e-5), s(-1.388_731_625_493_765e-3)), s(4.166_664_568_298_827e-2));
        (z * z).mul_add(poly, z.mul_add(s(-0.5), s(1.0)))
    }

    /// ln 2's leading part, with trailing zero bits so that k·LN2_HI is exact (FreeBSD `e_expf.c` `ln2HI`).
    pub const LN2_HI: f32 = 6.931_457_519_5e-1;
    /// ln 2 − [`LN2_HI`] (FreeBSD `ln2LO`).
    pub const LN2_LO: f32 = 1.428_606_765_3e-6;
    /// 1/ln 2 rounded to f32 (FreeBSD `invln2`).
    pub const INV_LN2: f32 = 1.442_695_021_6;

    /// FreeBSD `e_expf.c`: R(z) = P1 + z P2 on |r| ≤ ln2/2.
    #[inline(always)]
    pub fn exp_poly<V: SimdFloat<Elem = f32>>(z: V) -> V {
        z.mul_add(V::splat(-2.766_733_290_6e-3), V::splat(1.666_662_544_0e-1))
    }

    /// e^x is 0 below EXP_LO and e^EXP_HI (≈ 3.4e38) above EXP_HI.
    pub const EXP_LO: f32 = -103.97;
    /// Upper clamp of exp's argument, just below ln(f32::MAX) ≈ 88.72.
    pub const EXP_HI: f32 = 88.72;

    soft_functions!(f32);
}
