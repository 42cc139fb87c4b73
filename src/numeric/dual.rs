//! Forward-mode dual numbers: `re + eps·ε` with ε² = 0.
//!
//! Evaluating the fictitious current control u_L(t, q, q̇) on duals seeded
//! with the tangent (1, q̇, q̈) gives its exact time derivative u̇_L
//! (model.md §4 eq. 38–40, §6) with no finite differences and no hand-derived
//! formula. The WGSL kernel carries the same arithmetic in its `Dual` struct.

use super::real::Real;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<T> {
    /// Primal value.
    pub re: T,
    /// Tangent (directional derivative).
    pub eps: T,
}

impl<T: Real> Dual<T> {
    #[inline(always)]
    pub fn new(re: T, eps: T) -> Self {
        Self { re, eps }
    }
    /// A constant: zero tangent.
    #[inline(always)]
    pub fn constant(re: T) -> Self {
        Self { re, eps: T::zero() }
    }
}

impl<T: Real> Add for Dual<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.eps + o.eps)
    }
}
impl<T: Real> Sub for Dual<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.eps - o.eps)
    }
}
impl<T: Real> Mul for Dual<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Self::new(self.re * o.re, self.re * o.eps + self.eps * o.re)
    }
}
impl<T: Real> Div for Dual<T> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        // The primal is a plain division, so a dual's value is bit-for-bit the
        // plain evaluation's.
        let q = self.re / o.re;
        Self::new(q, (self.eps - q * o.eps) / o.re)
    }
}
impl<T: Real> Neg for Dual<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self::new(-self.re, -self.eps)
    }
}
impl<T: Real> AddAssign for Dual<T> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<T: Real> SubAssign for Dual<T> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl<T: Real> MulAssign for Dual<T> {
    #[inline(always)]
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}

impl<T: Real> Real for Dual<T> {
    const EPSILON: f64 = T::EPSILON;
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        Self::constant(T::from_f64(x))
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self.re.to_f64()
    }
    /// (a b + c)' = a' b + a b' + c', each part fused: the value is the
    /// plain type's `mul_add`, bit for bit.
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Self::new(self.re.mul_add(a.re, b.re), self.re.mul_add(a.eps, self.eps.mul_add(a.re, b.eps)))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let s = self.re.sqrt();
        Self::new(s, self.eps / (s + s))
    }
    #[inline(always)]
    fn norm_sqrt(self) -> Self {
        let s = self.re.sqrt();
        // d/dt sqrt(‖v‖²) = v·v̇/‖v‖, and 0 at the origin (model.md §3).
        let safe = s.select_pos(s, T::one());
        Self::new(s, s.select_pos(self.eps / (safe + safe), T::zero()))
    }
    #[inline(always)]
    fn sin(self) -> Self {
        Self::new(self.re.sin(), self.re.cos() * self.eps)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        Self::new(self.re.cos(), -self.re.sin() * self.eps)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.re.sin_cos();
        (Self::new(s, c * self.eps), Self::new(c, -s * self.eps))
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        let t = self.re.tanh();
        Self::new(t, (T::one() - t * t) * self.eps)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        let e = self.re.exp();
        Self::new(e, e * self.eps)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        let sign = self.re.select_pos(T::one(), -T::one());
        Self::new(self.re * sign, self.eps * sign)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        Self::select_pos(Self::constant(self.re - other.re), self, other)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        Self::select_pos(Self::constant(other.re - self.re), self, other)
    }
    #[inline(always)]
    fn select_pos(self, a: Self, b: Self) -> Self {
        Self::new(self.re.select_pos(a.re, b.re), self.re.select_pos(a.eps, b.eps))
    }
    #[inline(always)]
    fn all_pos(self) -> bool {
        self.re.all_pos()
    }
}
