//! The scalar abstraction every numerical body in rled is written against.
//!
//! One generic body serves the `f64` reference, the `f32` path and forward-mode
//! dual numbers ([`super::Dual`]) that give the exact time derivative
//! u̇_L of model.md §4. Branches are written as [`Real::select_pos`] so that the same
//! body can run on SIMD lanes and reads like the WGSL kernel, where they are
//! `select`s too.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real number type: `f64`, `f32`, or a dual number over one of them.
pub trait Real:
    Copy
    + Debug
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// Machine epsilon of the primal type (2^-52 or 2^-23), as an f64.
    const EPSILON: f64;
    /// Converts an `f64` constant (rounding to the nearest value of `Self`).
    fn from_f64(x: f64) -> Self;
    /// The primal value as `f64` (for statistics and output).
    fn to_f64(self) -> f64;
    /// self · a + b rounded once (IEEE 754 fusedMultiplyAdd), the same bits
    /// on every type and CPU: the SIMD lanes' FMA instruction, a scalar's
    /// `mul_add` (an instruction where the CPU has FMA, libm's exact `fma`
    /// otherwise).
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// √x (see [`Real::norm_sqrt`] for a norm that is differentiated).
    fn sqrt(self) -> Self;
    /// sin x, x \[rad\]; for f64 and f32 the soft math of `soft_math`, the algorithm the WGSL kernel runs.
    fn sin(self) -> Self;
    /// cos x, x \[rad\]; for f64 and f32 the soft math of `soft_math`, the algorithm the WGSL kernel runs.
    fn cos(self) -> Self;
    /// tanh x (the smoothed Coulomb friction of model.md §1); for f64 and f32 the kernel's soft math.
    fn tanh(self) -> Self;
    /// e^x; for f64 and f32 the soft math of `soft_math`, the algorithm the WGSL kernel runs.
    fn exp(self) -> Self;
    /// (sin, cos) of one argument, sharing the work where the type can.
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        (self.sin(), self.cos())
    }
    /// |x|.
    fn abs(self) -> Self;
    /// The larger of two values, judged on the primal value (for floats IEEE `max`: a NaN operand gives the other).
    fn max(self, other: Self) -> Self;
    /// The smaller of two values, judged on the primal value (for floats IEEE `min`: a NaN operand gives the other).
    fn min(self, other: Self) -> Self;
    /// `if self > 0 { a } else { b }`, judged on the primal value.
    fn select_pos(self, a: Self, b: Self) -> Self;
    /// Whether every lane (the primal value) is > 0: a uniform branch for a
    /// lane group, taken only when no lane needs the other side.
    fn all_pos(self) -> bool;
    /// Square root whose derivative at 0 is taken as 0 (the subgradient
    /// convention of model.md §3 for differentiated norms).
    #[inline(always)]
    fn norm_sqrt(self) -> Self {
        self.sqrt()
    }

    /// 0 in `Self` (a dual number's tangent 0 too).
    #[inline(always)]
    fn zero() -> Self {
        Self::from_f64(0.0)
    }
    /// 1 in `Self` (a dual number's tangent 0).
    #[inline(always)]
    fn one() -> Self {
        Self::from_f64(1.0)
    }
}

macro_rules! impl_real_for_float {
    ($t:ty, $sin:path, $cos:path, $sincos:path, $tanh:path, $exp:path) => {
        impl Real for $t {
            const EPSILON: f64 = <$t>::EPSILON as f64;
            #[inline(always)]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                <$t>::mul_add(self, a, b)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn sin(self) -> Self {
                $sin(self)
            }
            #[inline(always)]
            fn cos(self) -> Self {
                $cos(self)
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                $sincos(self)
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                $tanh(self)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                $exp(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                <$t>::min(self, other)
            }
            #[inline(always)]
            fn select_pos(self, a: Self, b: Self) -> Self {
                if self > 0.0 {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn all_pos(self) -> bool {
                self > 0.0
            }
        }
    };
}

// f64 uses the range-reduction-and-polynomial functions that the f64 WGSL
// kernel must use too (see soft_math); f32 uses their single-precision twins,
// which the f32 SIMD lanes and the f32 kernel (shaders/real_f32.wgsl) run too.
impl_real_for_float!(
    f64,
    super::soft_math::soft_sin,
    super::soft_math::soft_cos,
    super::soft_math::soft_sin_cos,
    super::soft_math::soft_tanh,
    super::soft_math::soft_exp
);
impl_real_for_float!(
    f32,
    super::soft_math::single::soft_sin,
    super::soft_math::single::soft_cos,
    super::soft_math::single::soft_sin_cos,
    super::soft_math::single::soft_tanh,
    super::soft_math::single::soft_exp
);

/// A 2-vector, the twin of WGSL's `vec2<T>` (one entry per joint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct V2<T> {
    /// Joint 1's entry.
    pub x: T,
    /// Joint 2's entry.
    pub y: T,
}

impl<T: Real> V2<T> {
    /// (x, y).
    #[inline(always)]
    pub fn new(x: T, y: T) -> Self {
        Self { x, y }
    }
    /// (v, v).
    #[inline(always)]
    pub fn splat(v: T) -> Self {
        Self { x: v, y: v }
    }
    /// (0, 0).
    #[inline(always)]
    pub fn zero() -> Self {
        Self::splat(T::zero())
    }
    /// x·x' + y·y'.
    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        self.x * o.x + self.y * o.y
    }
    /// ‖v‖² = x² + y².
    #[inline(always)]
    pub fn norm_squared(self) -> T {
        self.dot(self)
    }
    /// Euclidean norm, with derivative 0 at the origin (model.md §3).
    #[inline(always)]
    pub fn norm(self) -> T {
        self.norm_squared().norm_sqrt()
    }
    /// s·v.
    #[inline(always)]
    pub fn scale(self, s: T) -> Self {
        Self::new(self.x * s, self.y * s)
    }
    /// Component-wise product (a diagonal matrix times a vector).
    #[inline(always)]
    pub fn mul_elem(self, o: Self) -> Self {
        Self::new(self.x * o.x, self.y * o.y)
    }
    /// Component-wise quotient (a diagonal matrix's inverse times a vector).
    #[inline(always)]
    pub fn div_elem(self, o: Self) -> Self {
        Self::new(self.x / o.x, self.y / o.y)
    }
    /// `f` applied to both entries (e.g. a precision conversion).
    #[inline(always)]
    pub fn map<U: Real>(self, f: impl Fn(T) -> U) -> V2<U> {
        V2::new(f(self.x), f(self.y))
    }
    /// max(|x|, |y|), the ∞-norm (the divergence check of model.md §8).
    #[inline(always)]
    pub fn abs_max(self) -> T {
        self.x.abs().max(self.y.abs())
    }
}

impl<T: Real> Add for V2<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y)
    }
}
impl<T: Real> Sub for V2<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }
}
impl<T: Real> Neg for V2<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y)
    }
}

/// A 2×2 matrix stored by rows, the twin of WGSL's `mat2x2<T>` as used here.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct M2<T> {
    /// Row 1, column 1.
    pub a11: T,
    /// Row 1, column 2.
    pub a12: T,
    /// Row 2, column 1.
    pub a21: T,
    /// Row 2, column 2.
    pub a22: T,
}

impl<T: Real> M2<T> {
    /// [[a11, a12], [a21, a22]], by rows.
    #[inline(always)]
    pub fn new(a11: T, a12: T, a21: T, a22: T) -> Self {
        Self { a11, a12, a21, a22 }
    }
    /// The product self · v.
    #[inline(always)]
    pub fn mul_vec(&self, v: V2<T>) -> V2<T> {
        V2::new(self.a11 * v.x + self.a12 * v.y, self.a21 * v.x + self.a22 * v.y)
    }
    /// The determinant a11·a22 − a12·a21.
    #[inline(always)]
    pub fn det(&self) -> T {
        self.a11 * self.a22 - self.a12 * self.a21
    }
    /// Solves `self · x = b` by Cramer's rule (M(q) is 2×2 and well conditioned).
    #[inline(always)]
    pub fn solve(&self, b: V2<T>) -> V2<T> {
        let inv_det = T::one() / self.det();
        V2::new((self.a22 * b.x - self.a12 * b.y) * inv_det, (self.a11 * b.y - self.a21 * b.x) * inv_det)
    }
    /// Eigenvalues (min, max) of a symmetric matrix (uses a12 = a21).
    pub fn sym_eigenvalues(&self) -> (T, T) {
        let half_tr = (self.a11 + self.a22) * T::from_f64(0.5);
        let half_diff = (self.a11 - self.a22) * T::from_f64(0.5);
        let rad = (half_diff * half_diff + self.a12 * self.a12).sqrt();
        (half_tr - rad, half_tr + rad)
    }
}
