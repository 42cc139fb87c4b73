//! Lanes: several arms per instruction through the same generic bodies as
//! one. [`Lanes`] is a [`Real`] that carries `WIDTH` independent arms, one
//! per lane; `f64` and `f32` are lanes of width 1 (simba's `SimdValue` for
//! plain floats), so the scalar reference *is* the lane code at width 1.
//!
//! One lane type per instruction set and precision, chosen at run time
//! ([`SimdPath`]):
//!
//! | path | f64 arms | f32 arms | types (statistics of f32 in f64 lanes of the same width) |
//! |---|---|---|---|
//! | [`SimdPath::Avx512`] (AVX-512F/DQ) | 8 | 16 | `F64x8`, `F32x16` (`Pair<F64x8>`) |
//! | [`SimdPath::Avx2`] (AVX2 + FMA) | 4 | 8 | `F64x4`, `F32x8` (`Pair<F64x4>`) |
//! | [`SimdPath::Neon`] (aarch64) | 2 | 4 | `F64x2`, `F32x4` (`Pair<F64x2>`) |
//! | [`SimdPath::Scalar`] | 1 | 1 | `f64`, `f32` |
//!
//! Every lane operation is the scalar one, IEEE-exact and in the same
//! order (the soft math is one generic text, `super::soft_math`, and every
//! path has a hardware fused multiply-add), so a lane's results are bit for
//! bit those of the scalar run of its arm on every path
//! ([`check_lane_operations`], `tests/lanes.rs`, `tests/fingerprint.rs`).
//!
//! The wide types wrap `std::arch` vectors. Each operation is one
//! intrinsic (or a short fixed sequence: a compare and a blend), so the
//! compiler sees one vector instruction where an array of scalars would
//! have to be re-vectorized (that made the lane loop the longest compile of
//! the crate, about 7 minutes). Why not a portable SIMD crate is in
//! `docs/benchmarks.md` ("Portable SIMD"). The intrinsics need their
//! instruction set: values of these types are made only inside functions
//! compiled with it (`#[target_feature]`, `crate::sim::engine`), reached
//! only after [`SimdPath::supported`]. That is the safety contract of every
//! `unsafe` block in the submodules; the types are crate-private so that
//! nothing else can make one.

use super::real::Real;
use super::soft_math::SimdFloat;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A SIMD vector of arms: [`Real`] lane by lane.
pub trait Lanes: Real {
    /// Arms per vector.
    const WIDTH: usize;
    /// f64 lanes of the same width, for the statistics.
    type Wide: Lanes<Wide = Self::Wide>;
    /// Lane i from `f(i)`, rounded as [`Real::from_f64`] rounds (f is
    /// called for i = 0, 1, … in order).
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

// ------------------------------------------------------------ the paths

/// An instruction-set path of the CPU lane loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SimdPath {
    /// The generic body on plain `f64`/`f32`, one arm at a time: every CPU.
    Scalar,
    /// x86-64 with AVX2 and FMA (Intel since Haswell, AMD since Zen 1).
    Avx2,
    /// x86-64 with AVX-512F and DQ (Intel Skylake-SP and later servers, AMD Zen 4).
    Avx512,
    /// aarch64 with NEON (Advanced SIMD, part of every aarch64 CPU).
    Neon,
}

/// The environment variable that forces a path ([`SimdPath::chosen`]).
pub(crate) const SIMD_ENV: &str = "RLED_SIMD";

/// `RLED_SIMD` names no path, or one this CPU lacks.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SimdPathError {
    #[error("{SIMD_ENV}={value:?} is not a SIMD path; choose one of {}", SimdPath::names())]
    Unknown { value: String },
    #[error("{SIMD_ENV}={value}: this CPU lacks {needs}; the paths it has: {}", SimdPath::supported_names())]
    Unsupported { value: String, needs: &'static str },
}

impl SimdPath {
    /// Every path, narrowest first.
    pub const ALL: [SimdPath; 4] = [SimdPath::Scalar, SimdPath::Neon, SimdPath::Avx2, SimdPath::Avx512];

    /// The name `RLED_SIMD` takes and reports print.
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Scalar => "scalar",
            SimdPath::Avx2 => "avx2",
            SimdPath::Avx512 => "avx512",
            SimdPath::Neon => "neon",
        }
    }

    /// The instruction sets the path needs, in words.
    pub fn needs(self) -> &'static str {
        match self {
            SimdPath::Scalar => "nothing",
            SimdPath::Avx2 => "x86-64 AVX2 and FMA",
            SimdPath::Avx512 => "x86-64 AVX-512F and AVX-512DQ",
            SimdPath::Neon => "aarch64 NEON",
        }
    }

    /// The path where this CPU runs it, else the scalar path.
    pub(crate) fn runnable(self) -> SimdPath {
        if self.supported() {
            self
        } else {
            SimdPath::Scalar
        }
    }

    /// Whether this CPU runs the path.
    pub fn supported(self) -> bool {
        match self {
            SimdPath::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx2 => std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx512 => {
                std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512dq") && SimdPath::Avx2.supported()
            }
            #[cfg(target_arch = "aarch64")]
            SimdPath::Neon => std::arch::is_aarch64_feature_detected!("neon"),
            #[allow(unreachable_patterns)]
            _ => false,
        }
    }

    /// The paths this CPU runs, narrowest first.
    pub fn available() -> Vec<SimdPath> {
        SimdPath::ALL.into_iter().filter(|p| p.supported()).collect()
    }

    /// The widest path this CPU runs.
    pub fn best() -> SimdPath {
        *SimdPath::available().last().expect("scalar is always available")
    }

    /// Arms per lane group in f64 and in f32.
    pub fn widths(self) -> (usize, usize) {
        match self {
            SimdPath::Scalar => (1, 1),
            SimdPath::Neon => (2, 4),
            SimdPath::Avx2 => (4, 8),
            SimdPath::Avx512 => (8, 16),
        }
    }

    /// The path of this name.
    pub fn from_name(name: &str) -> Option<SimdPath> {
        SimdPath::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The path `value` of `RLED_SIMD` names, if this CPU runs it.
    pub fn parse(value: &str) -> Result<SimdPath, SimdPathError> {
        let path = SimdPath::from_name(value.trim()).ok_or_else(|| SimdPathError::Unknown { value: value.to_string() })?;
        if !path.supported() {
            return Err(SimdPathError::Unsupported { value: path.name().to_string(), needs: path.needs() });
        }
        Ok(path)
    }

    /// The path the CPU runs: the one `RLED_SIMD` forces (a narrower one, to
    /// test every path on one machine) or else the [`best`](Self::best).
    /// Read once per process.
    pub fn chosen() -> Result<SimdPath, SimdPathError> {
        static CHOSEN: std::sync::OnceLock<Result<SimdPath, SimdPathError>> = std::sync::OnceLock::new();
        CHOSEN
            .get_or_init(|| match std::env::var(SIMD_ENV) {
                Ok(v) if !v.trim().is_empty() => SimdPath::parse(&v),
                _ => Ok(SimdPath::best()),
            })
            .clone()
    }

    /// [`chosen`](Self::chosen), or the best path where `RLED_SIMD` is
    /// invalid (the command line refuses that before it runs anything).
    pub fn current() -> SimdPath {
        SimdPath::chosen().unwrap_or_else(|_| SimdPath::best())
    }

    /// "AVX2 lanes: 4 f64 / 8 f32 arms per instruction", for reports.
    pub fn describe(self) -> String {
        let (w64, w32) = self.widths();
        match self {
            SimdPath::Scalar => "the scalar generic body, one arm at a time".to_string(),
            _ => format!("{} lanes ({}): {w64} f64 or {w32} f32 arms per instruction", self.label(), self.needs()),
        }
    }

    /// "AVX-512", "AVX2", "NEON", "scalar".
    pub fn label(self) -> &'static str {
        match self {
            SimdPath::Scalar => "scalar",
            SimdPath::Avx2 => "AVX2",
            SimdPath::Avx512 => "AVX-512",
            SimdPath::Neon => "NEON",
        }
    }

    fn names() -> String {
        SimdPath::ALL.iter().map(|p| p.name()).collect::<Vec<_>>().join(", ")
    }

    fn supported_names() -> String {
        SimdPath::available().iter().map(|p| p.name()).collect::<Vec<_>>().join(", ")
    }
}

// ------------------------------------------------- shared lane machinery

/// The element of a register, f64 or f32: its soft math (f32 has its own
/// polynomials, `soft_math::single`) and its exponent field.
pub(crate) trait Element: SimdFloat<Elem = Self> + Real {
    /// The exponent bias: 1023 or 127.
    const BIAS: f64;
    /// Bits of the fraction field: 52 or 23.
    const FRACTION_BITS: u32;
    fn sin_cos<V: SimdFloat<Elem = Self>>(x: V) -> (V, V);
    fn tanh<V: SimdFloat<Elem = Self>>(x: V) -> V;
    fn exp<V: SimdFloat<Elem = Self>>(x: V) -> V;
}

macro_rules! element {
    ($t:ty, $soft:path) => {
        impl Element for $t {
            const BIAS: f64 = (<$t>::MAX_EXP - 1) as f64;
            const FRACTION_BITS: u32 = <$t>::MANTISSA_DIGITS - 1;
            #[inline(always)]
            fn sin_cos<V: SimdFloat<Elem = $t>>(x: V) -> (V, V) {
                use $soft as m;
                m::sin_cos(x)
            }
            #[inline(always)]
            fn tanh<V: SimdFloat<Elem = $t>>(x: V) -> V {
                use $soft as m;
                m::tanh(x)
            }
            #[inline(always)]
            fn exp<V: SimdFloat<Elem = $t>>(x: V) -> V {
                use $soft as m;
                m::exp(x)
            }
        }
    };
}

element!(f64, super::soft_math);
element!(f32, super::soft_math::single);

/// One SIMD register of `WIDTH` floats and the instructions a lane type
/// needs on it: what an instruction set provides, each one intrinsic (or a
/// compare and a blend). [`Simd`] makes a [`Lanes`] of any of them, in one
/// generic text; `avx512`, `avx2` and `neon` hold the implementations.
///
/// # Safety
///
/// Every function may be called only on a CPU that has the register's
/// instruction set (the module's contract: [`Simd`] values are made only in
/// code compiled for the path and reached after [`SimdPath::supported`]).
pub(crate) trait Register: Copy + std::fmt::Debug + Send + Sync + 'static {
    type Elem: Element;
    /// A comparison's result, per lane.
    type Mask: Copy;
    /// f64 lanes of the same width, for the statistics.
    type Wide: Lanes<Wide = Self::Wide>;
    const WIDTH: usize;
    unsafe fn splat(v: Self::Elem) -> Self;
    /// The first `WIDTH` elements of `a`.
    unsafe fn load(a: &[Self::Elem; MAX_WIDTH]) -> Self;
    /// Into the first `WIDTH` elements of `out`.
    unsafe fn store(self, out: &mut [Self::Elem; MAX_WIDTH]);
    unsafe fn add(self, o: Self) -> Self;
    unsafe fn sub(self, o: Self) -> Self;
    unsafe fn mul(self, o: Self) -> Self;
    unsafe fn div(self, o: Self) -> Self;
    /// self · a + b, rounded once.
    unsafe fn mul_add(self, a: Self, b: Self) -> Self;
    /// The sign bit flipped (NaN too), as `-x` on a scalar.
    unsafe fn neg(self) -> Self;
    /// The sign bit cleared.
    unsafe fn abs(self) -> Self;
    unsafe fn sqrt(self) -> Self;
    unsafe fn floor(self) -> Self;
    unsafe fn trunc(self) -> Self;
    /// As `f64::max`: the other argument where one is NaN.
    unsafe fn max(self, o: Self) -> Self;
    /// As `f64::min`: the other argument where one is NaN.
    unsafe fn min(self, o: Self) -> Self;
    /// self < o (false where either is NaN).
    unsafe fn lt(self, o: Self) -> Self::Mask;
    /// self > o (false where either is NaN).
    unsafe fn gt(self, o: Self) -> Self::Mask;
    /// `b` where the mask is set, else `a`.
    unsafe fn blend(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Whether the mask is set in every lane.
    unsafe fn all(m: Self::Mask) -> bool;
    /// The float whose bits are (bits(self) − bits(shift)) << FRACTION_BITS,
    /// in integer arithmetic on each lane's representation ([`SimdFloat::pow2`]).
    unsafe fn exponent_from(self, shift: Self) -> Self;
    /// Every lane as f64 (exact).
    unsafe fn widen(self) -> Self::Wide;
}

/// The widest register, in elements (16 f32 in AVX-512).
pub(crate) const MAX_WIDTH: usize = 16;

/// [`Lanes`] on a [`Register`]: a transparent wrapper whose operators and
/// [`Real`] operations are the register's instructions.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct Simd<R>(R);

// SAFETY (every `unsafe` block from here to the end of `impl Lanes for
// Simd`): a `Simd<R>` exists only in code compiled for, and running on, a
// CPU with R's instruction set (the module doc).

macro_rules! simd_operators {
    ($($tr:ident $f:ident $tra:ident $fa:ident),*) => {$(
        impl<R: Register> $tr for Simd<R> {
            type Output = Simd<R>;
            #[inline(always)]
            fn $f(self, o: Simd<R>) -> Simd<R> {
                Simd(unsafe { R::$f(self.0, o.0) })
            }
        }
        impl<R: Register> $tra for Simd<R> {
            #[inline(always)]
            fn $fa(&mut self, o: Simd<R>) {
                *self = self.$f(o);
            }
        }
    )*};
}

simd_operators!(Add add AddAssign add_assign, Sub sub SubAssign sub_assign, Mul mul MulAssign mul_assign);

impl<R: Register> Div for Simd<R> {
    type Output = Simd<R>;
    #[inline(always)]
    fn div(self, o: Simd<R>) -> Simd<R> {
        Simd(unsafe { R::div(self.0, o.0) })
    }
}

impl<R: Register> Neg for Simd<R> {
    type Output = Simd<R>;
    #[inline(always)]
    fn neg(self) -> Simd<R> {
        Simd(unsafe { R::neg(self.0) })
    }
}

impl<R: Register> SimdFloat for Simd<R> {
    type Elem = R::Elem;
    #[inline(always)]
    fn splat(v: R::Elem) -> Simd<R> {
        Simd(unsafe { R::splat(v) })
    }
    #[inline(always)]
    fn mul_add(self, a: Simd<R>, b: Simd<R>) -> Simd<R> {
        Simd(unsafe { R::mul_add(self.0, a.0, b.0) })
    }
    #[inline(always)]
    fn floor(self) -> Simd<R> {
        Simd(unsafe { R::floor(self.0) })
    }
    #[inline(always)]
    fn trunc(self) -> Simd<R> {
        Simd(unsafe { R::trunc(self.0) })
    }
    #[inline(always)]
    fn abs(self) -> Simd<R> {
        Simd(unsafe { R::abs(self.0) })
    }
    #[inline(always)]
    fn clamp(self, lo: Simd<R>, hi: Simd<R>) -> Simd<R> {
        unsafe {
            let low = R::blend(R::lt(self.0, lo.0), self.0, lo.0);
            Simd(R::blend(R::gt(low, hi.0), low, hi.0))
        }
    }
    #[inline(always)]
    fn select_lt(self, bound: Simd<R>, a: Simd<R>, b: Simd<R>) -> Simd<R> {
        Simd(unsafe { R::blend(R::lt(self.0, bound.0), b.0, a.0) })
    }
    #[inline(always)]
    fn pow2(self) -> Simd<R> {
        let s = |v: f64| Simd::<R>::splat(<R::Elem as Real>::from_f64(v));
        let biased = (self + s(R::Elem::BIAS)).clamp(s(1.0), s(2.0 * R::Elem::BIAS));
        let shift = s((1u64 << R::Elem::FRACTION_BITS) as f64);
        Simd(unsafe { R::exponent_from((biased + shift).0, shift.0) })
    }
}

impl<R: Register> Real for Simd<R> {
    const EPSILON: f64 = <R::Elem as Real>::EPSILON;
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        Simd::splat(<R::Elem as Real>::from_f64(x))
    }
    /// Lane 0 (lanes carry independent arms; the engine reads each lane).
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self.lane(0)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        SimdFloat::mul_add(self, a, b)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Simd(unsafe { R::sqrt(self.0) })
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
        <R::Elem as Element>::sin_cos(self)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        <R::Elem as Element>::tanh(self)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        <R::Elem as Element>::exp(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        SimdFloat::abs(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Simd(unsafe { R::max(self.0, o.0) })
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Simd(unsafe { R::min(self.0, o.0) })
    }
    #[inline(always)]
    fn select_pos(self, a: Self, b: Self) -> Self {
        Simd(unsafe { R::blend(R::gt(self.0, R::splat(<R::Elem as Real>::zero())), b.0, a.0) })
    }
    #[inline(always)]
    fn all_pos(self) -> bool {
        unsafe { R::all(R::gt(self.0, R::splat(<R::Elem as Real>::zero()))) }
    }
}

impl<R: Register> Lanes for Simd<R> {
    const WIDTH: usize = R::WIDTH;
    type Wide = R::Wide;
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Simd<R> {
        let mut a = [<R::Elem as Real>::zero(); MAX_WIDTH];
        for (i, v) in a.iter_mut().take(R::WIDTH).enumerate() {
            *v = <R::Elem as Real>::from_f64(f(i));
        }
        Simd(unsafe { R::load(&a) })
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        let mut out = [<R::Elem as Real>::zero(); MAX_WIDTH];
        unsafe { R::store(self.0, &mut out) };
        out[i].to_f64()
    }
    #[inline(always)]
    fn widen(self) -> R::Wide {
        unsafe { R::widen(self.0) }
    }
}

/// Twice the lanes of `H` in two vectors: the f64 statistics of an f32
/// lane type, whose f64 lanes take two registers. Every operation is `H`'s
/// on both halves.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pair<H>(H, H);

/// The lane types a [`Pair`] is made of: f64 lanes that are their own `Wide`.
pub(crate) trait Half: Lanes<Wide = Self> + SimdFloat<Elem = f64> {}
impl<H: Lanes<Wide = H> + SimdFloat<Elem = f64>> Half for H {}

macro_rules! pair_operators {
    ($($tr:ident $f:ident $tra:ident $fa:ident),*) => {$(
        impl<H: Half> $tr for Pair<H> {
            type Output = Pair<H>;
            #[inline(always)]
            fn $f(self, o: Pair<H>) -> Pair<H> {
                Pair(self.0.$f(o.0), self.1.$f(o.1))
            }
        }
        impl<H: Half> $tra for Pair<H> {
            #[inline(always)]
            fn $fa(&mut self, o: Pair<H>) {
                *self = self.$f(o);
            }
        }
    )*};
}

pair_operators!(Add add AddAssign add_assign, Sub sub SubAssign sub_assign, Mul mul MulAssign mul_assign);

impl<H: Half> Div for Pair<H> {
    type Output = Pair<H>;
    #[inline(always)]
    fn div(self, o: Pair<H>) -> Pair<H> {
        Pair(self.0 / o.0, self.1 / o.1)
    }
}

impl<H: Half> Neg for Pair<H> {
    type Output = Pair<H>;
    #[inline(always)]
    fn neg(self) -> Pair<H> {
        Pair(-self.0, -self.1)
    }
}

impl<H: Half> SimdFloat for Pair<H> {
    type Elem = f64;
    #[inline(always)]
    fn splat(v: f64) -> Pair<H> {
        Pair(H::splat(v), H::splat(v))
    }
    #[inline(always)]
    fn mul_add(self, a: Pair<H>, b: Pair<H>) -> Pair<H> {
        Pair(SimdFloat::mul_add(self.0, a.0, b.0), SimdFloat::mul_add(self.1, a.1, b.1))
    }
    #[inline(always)]
    fn floor(self) -> Pair<H> {
        Pair(self.0.floor(), self.1.floor())
    }
    #[inline(always)]
    fn trunc(self) -> Pair<H> {
        Pair(self.0.trunc(), self.1.trunc())
    }
    #[inline(always)]
    fn abs(self) -> Pair<H> {
        Pair(SimdFloat::abs(self.0), SimdFloat::abs(self.1))
    }
    #[inline(always)]
    fn clamp(self, lo: Pair<H>, hi: Pair<H>) -> Pair<H> {
        Pair(self.0.clamp(lo.0, hi.0), self.1.clamp(lo.1, hi.1))
    }
    #[inline(always)]
    fn select_lt(self, bound: Pair<H>, a: Pair<H>, b: Pair<H>) -> Pair<H> {
        Pair(self.0.select_lt(bound.0, a.0, b.0), self.1.select_lt(bound.1, a.1, b.1))
    }
    #[inline(always)]
    fn pow2(self) -> Pair<H> {
        Pair(self.0.pow2(), self.1.pow2())
    }
}

impl<H: Half> Real for Pair<H> {
    const EPSILON: f64 = f64::EPSILON;
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        Pair::splat(x)
    }
    /// Lane 0 (lanes carry independent arms; the engine reads each lane).
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self.0.lane(0)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Pair(Real::mul_add(self.0, a.0, b.0), Real::mul_add(self.1, a.1, b.1))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Pair(self.0.sqrt(), self.1.sqrt())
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
        super::soft_math::sin_cos(self)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        super::soft_math::tanh(self)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        super::soft_math::exp(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        SimdFloat::abs(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Pair(self.0.max(o.0), self.1.max(o.1))
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Pair(self.0.min(o.0), self.1.min(o.1))
    }
    #[inline(always)]
    fn select_pos(self, a: Self, b: Self) -> Self {
        Pair(self.0.select_pos(a.0, b.0), self.1.select_pos(a.1, b.1))
    }
    #[inline(always)]
    fn all_pos(self) -> bool {
        self.0.all_pos() && self.1.all_pos()
    }
}

impl<H: Half> Lanes for Pair<H> {
    const WIDTH: usize = 2 * H::WIDTH;
    type Wide = Pair<H>;
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Pair<H> {
        let low = H::from_lanes(&mut f);
        Pair(low, H::from_lanes(|i| f(i + H::WIDTH)))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        if i < H::WIDTH {
            self.0.lane(i)
        } else {
            self.1.lane(i - H::WIDTH)
        }
    }
    #[inline(always)]
    fn widen(self) -> Pair<H> {
        self
    }
}

// ------------------------------------------------------------ the checks

/// Inputs for the checks: every f64 class and magnitude that matters.
#[allow(dead_code)] // not on a target without wide lanes
fn check_inputs() -> Vec<f64> {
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

#[allow(dead_code)]
fn same64(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

#[allow(dead_code)]
fn same32(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// [`Real::all_pos`] of lane groups against the scalar test of every lane.
#[allow(dead_code)]
#[inline(always)]
fn check_all_pos<L: Lanes>(xs: &[f64]) -> Result<(), String> {
    for start in 0..xs.len() {
        // Every group of WIDTH consecutive inputs, and one all positive.
        let pick = |i: usize| xs[(start + i) % xs.len()];
        let positive = |i: usize| 1.0 + pick(i).abs().min(1e300);
        for (group, all_positive) in [(L::from_lanes(pick), None), (L::from_lanes(positive), Some(true))] {
            let want = all_positive.unwrap_or_else(|| (0..L::WIDTH).all(|i| group.lane(i) > 0.0));
            if group.all_pos() != want {
                return Err(format!("all_pos on {} lanes from input {start}: {}, not {want}", L::WIDTH, group.all_pos()));
            }
        }
    }
    Ok(())
}

/// The lane results of `wide` against `scalar` on every input triple,
/// `WIDTH` at a time.
#[allow(unused_macros)]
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
#[allow(unused_macros)]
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
        check_op!($lanes, $elem, $same, "mul_add", $xs, |a, b, c| SimdFloat::mul_add(a, b, c), |x, y, z| SimdFloat::mul_add(x, y, z));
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

/// The checks of one path: its f64 lanes, their pair, and its f32 lanes
/// against the scalar operations, and the f32 lanes' rounding from and
/// widening to f64. Expanded inside a function compiled with the path's
/// instructions (the scalar twins are inlined into the same code, so
/// `mul_add` is a hardware FMA on both sides).
#[allow(unused_macros)]
macro_rules! check_path {
    ($f64s:ty, $f32s:ty) => {{
        let xs = super::check_inputs();
        check_type!($f64s, f64, same64, crate::numeric::soft_math, xs);
        check_type!(super::Pair<$f64s>, f64, same64, crate::numeric::soft_math, xs);
        check_type!($f32s, f32, same32, crate::numeric::soft_math::single, xs);
        super::check_all_pos::<$f64s>(&xs)?;
        super::check_all_pos::<super::Pair<$f64s>>(&xs)?;
        super::check_all_pos::<$f32s>(&xs)?;
        let last = <$f32s as Lanes>::WIDTH - 1;
        for &x in &xs {
            let v = <$f32s as Real>::from_f64(x);
            if !same32(v.lane(last) as f32, x as f32) {
                return Err(format!("{}::from_f64({x:?}) gave {:?}, not {:?}", stringify!($f32s), v.lane(last), x as f32));
            }
            let w = <$f32s>::from_lanes(|i| if i == last { x } else { i as f64 }).widen();
            if !same64(w.lane(last), (x as f32) as f64) || w.lane(0) != 0.0 {
                return Err(format!("{}::widen of {x:?} gave {:?}", stringify!($f32s), w.lane(last)));
            }
        }
        Ok(())
    }};
}

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
#[cfg(target_arch = "aarch64")]
mod neon;

/// Calls `$body::<L, G…>(args…)`, an `#[inline(always)]` function generic
/// over the lane type L, inside a function compiled with the instructions
/// of `$path` where the CPU has them (`SimdPath::runnable`: the scalar body
/// where it lacks them), on that path's lane type of the list `[avx512,
/// avx2, neon, scalar]`. The caller's generic parameters G (with one bound
/// each) and the arguments' types are repeated for the compiled function:
///
/// `dispatch_lanes!(path, [F64x8, F64x4, F64x2, f64], <K: ArmKind> (c: &[Controller<f64, K>], …) -> Vec<…>, body)`
macro_rules! dispatch_lanes {
    (
        $path:expr, [$avx512:ty, $avx2:ty, $neon:ty, $scalar:ty],
        <$($g:ident: $bound:path),*> ($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty, $body:ident
    ) => {{
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f,avx512dq,avx2,fma")]
        fn avx512<$($g: $bound),*>($($arg: $ty),*) -> $ret {
            $body::<$avx512 $(, $g)*>($($arg),*)
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn avx2<$($g: $bound),*>($($arg: $ty),*) -> $ret {
            $body::<$avx2 $(, $g)*>($($arg),*)
        }
        #[cfg(target_arch = "aarch64")]
        #[target_feature(enable = "neon")]
        fn neon<$($g: $bound),*>($($arg: $ty),*) -> $ret {
            $body::<$neon $(, $g)*>($($arg),*)
        }
        // The scalar body with hardware FMA (`Real::mul_add` one instruction,
        // not a libm call; the same bits).
        #[cfg_attr(target_arch = "x86_64", target_feature(enable = "fma"))]
        fn scalar_fused<$($g: $bound),*>($($arg: $ty),*) -> $ret {
            $body::<$scalar $(, $g)*>($($arg),*)
        }
        match $crate::numeric::SimdPath::runnable($path) {
            // SAFETY (each wide arm): the CPU has the path's instructions (`runnable`).
            #[cfg(target_arch = "x86_64")]
            $crate::numeric::SimdPath::Avx512 => unsafe { avx512($($arg),*) },
            #[cfg(target_arch = "x86_64")]
            $crate::numeric::SimdPath::Avx2 => unsafe { avx2($($arg),*) },
            #[cfg(target_arch = "aarch64")]
            $crate::numeric::SimdPath::Neon => unsafe { neon($($arg),*) },
            // SAFETY: the CPU has FMA (`has_fma`), where the function needs it.
            #[allow(unused_unsafe)]
            _ if $crate::numeric::lanes::has_fma() => unsafe { scalar_fused($($arg),*) },
            _ => $body::<$scalar $(, $g)*>($($arg),*),
        }
    }};
}
pub(crate) use dispatch_lanes;

/// Whether this CPU fuses a multiply-add in one instruction: FMA3 on
/// x86-64 (detected once, then a cached load), always on aarch64; false
/// elsewhere (`mul_add` is then libm's `fma`, exact but slower).
#[inline]
pub(crate) fn has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::is_x86_feature_detected!("fma");
    #[cfg(target_arch = "aarch64")]
    return true;
    #[allow(unreachable_code)]
    false
}

// The f32 lane types serve the step loop only, which the library's unit
// tests compile on the scalar path alone (`sim::engine`).
#[cfg(target_arch = "x86_64")]
#[cfg_attr(test, allow(unused_imports))]
pub(crate) use avx2::{F32x8, F64x4};
#[cfg(target_arch = "x86_64")]
#[cfg_attr(test, allow(unused_imports))]
pub(crate) use avx512::{F32x16, F64x8};
#[cfg(target_arch = "aarch64")]
#[cfg_attr(test, allow(unused_imports))]
pub(crate) use neon::{F32x4, F64x2};

/// Checks every operation of the wide lane types of `path` against the
/// same operation on scalars, bit for bit, on inputs that include ±0, ±∞,
/// NaN, subnormals and large and small magnitudes. The lane loop's
/// bit-exact agreement with the one-arm path rests on it. Errors name the
/// operation and the input; `Ok(false)` means this CPU lacks the path (or
/// the path is the scalar one, which has nothing to check).
pub fn check_lane_operations(path: SimdPath) -> Result<bool, String> {
    if !path.supported() {
        return Ok(false);
    }
    match path {
        SimdPath::Scalar => Ok(false),
        // SAFETY (each arm): the CPU has the path's instructions, checked above.
        #[cfg(target_arch = "x86_64")]
        SimdPath::Avx2 => unsafe { avx2::check_all() }.map(|()| true),
        #[cfg(target_arch = "x86_64")]
        SimdPath::Avx512 => unsafe { avx512::check_all() }.map(|()| true),
        #[cfg(target_arch = "aarch64")]
        SimdPath::Neon => unsafe { neon::check_all() }.map(|()| true),
        #[allow(unreachable_patterns)]
        _ => Ok(false),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_path_is_named_and_parsed_back() {
        for p in SimdPath::ALL {
            assert_eq!(SimdPath::from_name(p.name()), Some(p));
            let (w64, w32) = p.widths();
            assert!(w32 == 2 * w64 || p == SimdPath::Scalar);
        }
        assert!(SimdPath::Scalar.supported());
        assert_eq!(SimdPath::parse("scalar"), Ok(SimdPath::Scalar));
        let e = SimdPath::parse("sse9").unwrap_err().to_string();
        assert!(e.contains("RLED_SIMD") && e.contains("sse9") && e.contains("avx512"), "{e}");
        for p in SimdPath::ALL.into_iter().filter(|p| !p.supported()) {
            let e = SimdPath::parse(p.name()).unwrap_err().to_string();
            assert!(e.contains("lacks") && e.contains(p.needs()), "{e}");
        }
        assert!(SimdPath::best().supported());
    }

    #[test]
    fn the_best_path_is_the_widest_the_cpu_runs() {
        let best = SimdPath::best();
        for p in SimdPath::available() {
            assert!(p.widths().0 <= best.widths().0);
        }
    }
}
