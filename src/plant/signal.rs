//! Sums of sinusoids: the desired trajectory and the disturbances (model.md §2).

use crate::numeric::{Real, V2};

/// Harmonics carried per joint and signal (unused ones have amplitude 0).
pub const MAX_HARMONICS: usize = 4;

/// One joint's signal `b + Σ_h a_h sin(ω_h t + φ_h)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sines<T> {
    pub bias: T,
    pub amp: [T; MAX_HARMONICS],
    pub freq: [T; MAX_HARMONICS],
    pub phase: [T; MAX_HARMONICS],
}

impl<T: Real> Sines<T> {
    pub fn zero() -> Self {
        Self { bias: T::zero(), amp: [T::zero(); MAX_HARMONICS], freq: [T::zero(); MAX_HARMONICS], phase: [T::zero(); MAX_HARMONICS] }
    }

    pub fn map<U: Real>(&self, f: impl Fn(T) -> U) -> Sines<U> {
        Sines { bias: f(self.bias), amp: self.amp.map(&f), freq: self.freq.map(&f), phase: self.phase.map(&f) }
    }

    /// Value and first two time derivatives at `t` of the first `n`
    /// harmonics (`S` may be a dual number, whose tangent then carries the
    /// next derivative).
    #[inline(always)]
    pub fn eval<S: Real>(&self, n: usize, t: S, lift: impl Fn(T) -> S) -> [S; 3] {
        let mut v = lift(self.bias);
        let mut d1 = S::zero();
        let mut d2 = S::zero();
        for h in 0..n {
            let a = lift(self.amp[h]);
            let w = lift(self.freq[h]);
            let arg = w * t + lift(self.phase[h]);
            let (s, c) = arg.sin_cos();
            v += a * s;
            d1 += a * w * c;
            d2 -= a * w * w * s;
        }
        [v, d1, d2]
    }

    /// Value only (the disturbances need no derivatives).
    #[inline(always)]
    pub fn value<S: Real>(&self, n: usize, t: S, lift: impl Fn(T) -> S) -> S {
        let mut v = lift(self.bias);
        for h in 0..n {
            v += lift(self.amp[h]) * (lift(self.freq[h]) * t + lift(self.phase[h])).sin();
        }
        v
    }

    /// Sum of |amplitudes|: a bound on |signal − bias|.
    pub fn amplitude_sum(&self) -> T {
        let mut s = T::zero();
        for a in self.amp {
            s += a.abs();
        }
        s
    }
}

/// A signal on both joints: `harmonics` active terms each (the rest are
/// zero and not evaluated).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointSines<T> {
    pub joint: [Sines<T>; 2],
    pub harmonics: usize,
}

impl<T: Real> JointSines<T> {
    pub fn zero() -> Self {
        Self { joint: [Sines::zero(); 2], harmonics: 0 }
    }
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> JointSines<U> {
        JointSines { joint: [self.joint[0].map(f), self.joint[1].map(f)], harmonics: self.harmonics }
    }
    /// (value, first, second derivative) as 2-vectors.
    #[inline(always)]
    pub fn eval<S: Real>(&self, t: S, lift: impl Fn(T) -> S + Copy) -> [V2<S>; 3] {
        let a = self.joint[0].eval(self.harmonics, t, lift);
        let b = self.joint[1].eval(self.harmonics, t, lift);
        [V2::new(a[0], b[0]), V2::new(a[1], b[1]), V2::new(a[2], b[2])]
    }
    /// Value only.
    #[inline(always)]
    pub fn value<S: Real>(&self, t: S, lift: impl Fn(T) -> S + Copy) -> V2<S> {
        V2::new(self.joint[0].value(self.harmonics, t, lift), self.joint[1].value(self.harmonics, t, lift))
    }
}

/// The true disturbances acting on an arm: T_L on the links, T_E on the
/// motor circuits (model.md §2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disturbance<T> {
    pub torque: JointSines<T>,
    pub voltage: JointSines<T>,
}

impl<T: Real> Disturbance<T> {
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> Disturbance<U> {
        Disturbance { torque: self.torque.map(f), voltage: self.voltage.map(f) }
    }
}

/// The desired trajectory at one instant: q_d and its first three time
/// derivatives (the third for u̇_L, model.md §6).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<T> {
    pub q: V2<T>,
    pub qd: V2<T>,
    pub qdd: V2<T>,
    pub qddd: V2<T>,
}

impl<T: Real> Reference<T> {
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> Reference<U> {
        Reference { q: self.q.map(f), qd: self.qd.map(f), qdd: self.qdd.map(f), qddd: self.qddd.map(f) }
    }
}

impl JointSines<f64> {
    /// q_d(t) and three derivatives, in f64: evaluated once per stage time
    /// for every arm of a lane group or a GPU dispatch (the trajectory is the
    /// sweep's, not an arm's), then rounded to the working precision.
    pub fn reference<S: Real>(&self, t: f64, lift: impl Fn(f64) -> S + Copy) -> Reference<S> {
        let tangent = crate::numeric::Dual::new(t, 1.0);
        let [v, d1, d2] = self.eval(tangent, crate::numeric::Dual::constant);
        Reference {
            q: v.map(|d| lift(d.re)),
            qd: d1.map(|d| lift(d.re)),
            qdd: d2.map(|d| lift(d.re)),
            qddd: d2.map(|d| lift(d.eps)),
        }
    }
}
