//! f64 transcendental functions by range reduction and polynomials, twins of
//! `shaders/real_f64.wgsl`. They exist because Vulkan's GLSL.std.450 defines
//! `sin`, `cos`, `tanh`, `exp` only for 16/32-bit floats: on lavapipe those
//! builtins return NaN for f64. The CPU's f64 path uses these same algorithms,
//! so the f64 GPU kernel and the f64 CPU reference agree to rounding.
//!
//! Coefficients are fdlibm's (Sun Microsystems, 1993): `__kernel_sin`,
//! `__kernel_cos`, `__ieee754_exp`; accuracy ≈ 1 ulp for |x| up to ~1e5.
//!
//! The polynomials and the Cody–Waite reduction are written with fused
//! multiply-adds (`mul_add`): one instruction for two flops on the AVX-512
//! lanes, and one rounding less. The WGSL twins write a·b + c (Vulkan does
//! not promise `fma` fused), so the kernels agree with these to rounding,
//! not bit for bit (docs/validation.md).
//!
//! [`single`] holds the f32 twins (of `shaders/real_f32.wgsl`). Both are
//! written once (`soft_functions!`) over each module's constants and
//! kernels; `crate::lanes` runs the same operations lane by lane, with
//! selects where these branch on the quadrant or the range.

// fdlibm's and Cephes' constants are kept digit for digit as published (the
// rounded literal is the same f64 or f32; the extra digits let a reader check
// them against the source).
#![allow(clippy::excessive_precision, clippy::approx_constant)]

// π/2 split for Cody–Waite reduction: PIO2_1 + PIO2_2 + PIO2_3 ≈ π/2, each
// with enough trailing zero bits that n·PIO2_k is exact for |n| < 2^20.
pub const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
pub const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
pub const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21;
pub const PIO2_3T: f64 = 8.478_427_660_368_899_569_97e-32;
pub const TWO_OVER_PI: f64 = 6.366_197_723_675_813_824_33e-01;

/// `pub fn NAME(x) = BODY`: calls the `#[inline(always)]` function BODY
/// through a copy compiled with hardware FMA when the CPU has it (checked by a
/// cached load). There each `mul_add` of BODY is one instruction; without the
/// feature it is a libm call (a software fma). The same bits either way.
macro_rules! fma_dispatched {
    ($(#[$doc:meta])* pub fn $name:ident($x:ident: $t:ty) -> $r:ty = $body:ident) => {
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

/// The scalar functions over a module's constants and kernels; one text for
/// f64 and f32. The SIMD lanes (`crate::lanes`) run the same operations.
macro_rules! soft_functions {
    ($t:ty, $bits:ty) => {
        /// x = n·π/2 + r with |r| ≤ π/4 (about); returns (r, n mod 4).
        #[inline(always)]
        pub fn reduce_half_pi(x: $t) -> ($t, i32) {
            // floor(y + ½) rather than round(): WGSL's round() rounds half to even.
            let n = (x * TWO_OVER_PI + 0.5).floor();
            let r = cody_waite(x, n);
            // n mod 4 in 0..4, also for negative n.
            let quadrant = (n - 4.0 * (n * 0.25).floor()) as i32;
            (r, quadrant)
        }

        fma_dispatched! {
            /// (sin x, cos x) from one reduction: the same bits as the two separately.
            pub fn soft_sin_cos(x: $t) -> ($t, $t) = sin_cos
        }

        #[inline(always)]
        fn sin_cos(x: $t) -> ($t, $t) {
            let (r, q) = reduce_half_pi(x);
            let s = kernel_sin(r);
            let c = kernel_cos(r);
            match q {
                0 => (s, c),
                1 => (c, -s),
                2 => (-s, -c),
                _ => (-c, s),
            }
        }

        pub fn soft_sin(x: $t) -> $t {
            soft_sin_cos(x).0
        }

        pub fn soft_cos(x: $t) -> $t {
            soft_sin_cos(x).1
        }

        fma_dispatched! {
            /// e^x by x = k ln2 + r and a rational approximation of e^r (fdlibm).
            pub fn soft_exp(x: $t) -> $t = exp
        }

        #[inline(always)]
        fn exp(x: $t) -> $t {
            let xc = x.clamp(EXP_LO, EXP_HI);
            let k = (xc * INV_LN2 + 0.5).floor();
            let hi = xc - k * LN2_HI;
            let lo = k * LN2_LO;
            let r = hi - lo;
            let z = r * r;
            let c = r - z * exp_poly(z);
            let y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi);
            if x < EXP_LO {
                0.0
            } else {
                ldexp(y, k)
            }
        }

        /// y · 2^k for an integral k (as a float) by two exact power-of-two
        /// multiplications, y · 2^h · 2^(k − h) with h = k/2 truncated toward
        /// zero, as the kernel's i32 division truncates. Float arithmetic and
        /// bit operations only, so that it vectorizes on the SIMD lanes (a
        /// float-to-int conversion does not).
        #[inline(always)]
        pub fn ldexp(y: $t, k: $t) -> $t {
            let half = (k * 0.5).trunc();
            y * pow2(half) * pow2(k - half)
        }

        /// 2^k for an integral k within the normal exponents (clamped to
        /// them; [−1022, 1023] for f64) from its bits: the biased exponent,
        /// added to 2^(fraction bits), is the low bits of the sum's
        /// representation; shifted into the exponent field it is 2^k.
        #[inline(always)]
        fn pow2(k: $t) -> $t {
            const FRACTION_BITS: u32 = <$t>::MANTISSA_DIGITS - 1;
            let bias = (<$t>::MAX_EXP - 1) as $t;
            let shift = ((1 as $bits) << FRACTION_BITS) as $t;
            let biased = (k + bias).clamp(1.0, 2.0 * bias);
            <$t>::from_bits(((biased + shift).to_bits() - shift.to_bits()) << FRACTION_BITS)
        }

        /// tanh x = sign(x) (1 − 2/(e^{2|x|} + 1)); absolute error ≈ 1 ulp of 1.
        pub fn soft_tanh(x: $t) -> $t {
            let a = x.abs();
            let t = 1.0 - 2.0 / (soft_exp(2.0 * a) + 1.0);
            if x < 0.0 {
                -t
            } else {
                t
            }
        }
    };
}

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
pub fn kernel_sin(x: f64) -> f64 {
    let z = x * x;
    let r = z.mul_add(z.mul_add(z.mul_add(z.mul_add(S6, S5), S4), S3), S2);
    (x * z).mul_add(z.mul_add(r, S1), x)
}

/// cos on [−π/4, π/4]: w + (((1 − w) − z/2) + z r) with w = 1 − z/2 and
/// r = z (C1 + z (C2 + …)), by fused multiply-adds.
#[inline(always)]
pub fn kernel_cos(x: f64) -> f64 {
    let z = x * x;
    let r = z * z.mul_add(z.mul_add(z.mul_add(z.mul_add(z.mul_add(C6, C5), C4), C3), C2), C1);
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + z.mul_add(r, (1.0 - w) - hz)
}

/// r = x − n·π/2 in four parts (Cody–Waite), each subtracted by one fused
/// multiply-add (n·PIO2_1 is exact in any case).
#[inline(always)]
pub fn cody_waite(x: f64, n: f64) -> f64 {
    n.mul_add(-PIO2_3T, n.mul_add(-PIO2_3, n.mul_add(-PIO2_2, n.mul_add(-PIO2_1, x))))
}

pub const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01;
pub const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
pub const INV_LN2: f64 = 1.442_695_040_888_963_387_00e+00;
pub const P1: f64 = 1.666_666_666_666_660_190_37e-01;
pub const P2: f64 = -2.777_777_777_701_559_338_42e-03;
pub const P3: f64 = 6.613_756_321_437_934_361_17e-05;
pub const P4: f64 = -1.653_390_220_546_525_153_90e-06;
pub const P5: f64 = 4.138_136_797_057_238_460_39e-08;

/// e^x's polynomial R(z) = P1 + z(P2 + …), z = r² (fdlibm `__ieee754_exp`).
#[inline(always)]
pub fn exp_poly(z: f64) -> f64 {
    z.mul_add(z.mul_add(z.mul_add(z.mul_add(P5, P4), P3), P2), P1)
}

/// e^x is 0 below EXP_LO (−745.2) and e^EXP_HI (≈ 1.8e308) above EXP_HI.
pub const EXP_LO: f64 = -745.2;
pub const EXP_HI: f64 = 709.78;

soft_functions!(f64, u64);

/// The f32 twins, for the CPU's f32 path (scalar and SIMD lanes alike, so
/// that the two agree bit for bit): the same algorithms as the f64 ones with
/// Cephes' single-precision split of π/2 and minimax polynomials (`sinf.c`,
/// S. L. Moshier, 1989), and FreeBSD's `e_expf.c` reduction and polynomial.
/// Accuracy ≈ 1–2 ulp of f32 for |x| up to ~1e4 (`tests/units.rs`).
pub mod single {
    pub const TWO_OVER_PI: f32 = 6.366_197_7e-1;
    /// π/2 = PIO2_1 + PIO2_2 + PIO2_3 (Cephes DP1..DP3 × 2); PIO2_1 has 8
    /// significant bits, so n·PIO2_1 is exact for |n| < 2^16.
    pub const PIO2_1: f32 = 1.570_312_5;
    pub const PIO2_2: f32 = 4.837_512_969_970_703_125e-4;
    pub const PIO2_3: f32 = 7.549_789_954_891_882_16e-8;

    #[inline(always)]
    pub fn cody_waite(x: f32, n: f32) -> f32 {
        n.mul_add(-PIO2_3, n.mul_add(-PIO2_2, n.mul_add(-PIO2_1, x)))
    }

    /// sin on [−π/4, π/4] (Cephes `sinf`).
    #[inline(always)]
    pub fn kernel_sin(x: f32) -> f32 {
        let z = x * x;
        (x * z).mul_add(z.mul_add(z.mul_add(-1.951_529_589_1e-4, 8.332_160_873_6e-3), -1.666_665_461_1e-1), x)
    }

    /// cos on [−π/4, π/4] (Cephes `cosf`).
    #[inline(always)]
    pub fn kernel_cos(x: f32) -> f32 {
        let z = x * x;
        let poly = z.mul_add(z.mul_add(2.443_315_711_809_948e-5, -1.388_731_625_493_765e-3), 4.166_664_568_298_827e-2);
        (z * z).mul_add(poly, z.mul_add(-0.5, 1.0))
    }

    pub const LN2_HI: f32 = 6.931_457_519_5e-1;
    pub const LN2_LO: f32 = 1.428_606_765_3e-6;
    pub const INV_LN2: f32 = 1.442_695_021_6;

    /// FreeBSD `e_expf.c`: R(z) = P1 + z P2 on |r| ≤ ln2/2.
    #[inline(always)]
    pub fn exp_poly(z: f32) -> f32 {
        z.mul_add(-2.766_733_290_6e-3, 1.666_662_544_0e-1)
    }

    /// e^x is 0 below EXP_LO and e^EXP_HI (≈ 3.4e38) above EXP_HI.
    pub const EXP_LO: f32 = -103.97;
    pub const EXP_HI: f32 = 88.72;

    soft_functions!(f32, u32);
}
