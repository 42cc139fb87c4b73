//! The drive as built (docs/drive.md, model.md §14): what stands between
//! the control law and the motor. The law of §4–§5 is a continuous map
//! from the exact state (q, q̇, I) to u_E; a real drive computes it at a
//! sample rate from quantized, noisy, estimated measurements, holds it
//! between samples (zero-order hold), applies it one or more samples late,
//! and limits the voltage and the current. These are its constants, per
//! arm (lanes of `T`); the step loop's drive (`crate::sim::drive`) runs them.
//!
//! The anchors: Drake's `ZeroOrderHold`, `DiscreteTimeDelay`, `Saturation`
//! and `RandomSource` around a continuous plant; Simulink's Quantizer
//! (y = q·round(u/q)); MuJoCo's actuator control range.

use crate::numeric::{JointVector, Real};
use crate::plant::{ArmKind, PaperArm};

/// How the drive knows q̇ at a sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VelocityEstimate {
    /// The exact q̇ (a tachometer without error).
    Exact,
    /// The backward difference of the measured q over one sample period.
    Difference,
    /// The backward difference through a first-order low-pass filter.
    Filtered,
}

impl VelocityEstimate {
    /// `"exact"`, `"difference"` or `"filtered"`, as scenarios spell it.
    pub fn name(&self) -> &'static str {
        match self {
            VelocityEstimate::Exact => "exact",
            VelocityEstimate::Difference => "difference",
            VelocityEstimate::Filtered => "filtered",
        }
    }

    /// The estimate of that name.
    pub fn from_name(name: &str) -> Option<VelocityEstimate> {
        [VelocityEstimate::Exact, VelocityEstimate::Difference, VelocityEstimate::Filtered].into_iter().find(|v| v.name() == name)
    }
}

/// The drive of one arm (or of a lane group: one value per lane for the
/// reals, shared by every lane for the rest).
#[derive(Clone, Copy, Debug)]
pub struct Drive<T: Real, K: ArmKind = PaperArm> {
    /// RK4 steps per control sample; 0 for a continuous law (the law at
    /// every RK4 stage, with only the limits of the drive).
    pub sample_steps: u64,
    /// The sample period T_s = `sample_steps`·dt \[s\].
    pub sample_period: T,
    /// Samples between computing u_E and applying it.
    pub delay_samples: u32,
    /// The applied voltage is clamped to ±v_max per joint (∞: no limit) \[V\].
    pub v_max: T,
    /// The current limit (∞: none) \[A\]: where the measured |I_j| reaches
    /// it, u_E,j may only hold the current or pull it back.
    pub i_max: T,
    /// The nominal R the current limit holds the current with \[Ω\].
    pub resistance: K::V<T>,
    /// The nominal K (back-EMF constant) the current limit holds it with \[V·s/rad\].
    pub torque_constant: K::V<T>,
    /// Link-side encoder resolution 2π/(counts·gear ratio) per joint (0:
    /// exact q) \[rad\].
    pub encoder_step: K::V<T>,
    /// How q̇ is known at a sample.
    pub velocity: VelocityEstimate,
    /// The low-pass filter's step 1 − e^{−2π f_c T_s} (`Filtered` only).
    pub filter_gain: T,
    /// Standard deviation of the Gaussian noise on the measured I \[A\].
    pub current_noise: T,
    /// The current ADC's step 2·range/2^bits (0: no ADC quantization) \[A\].
    pub current_step: T,
    /// The ADC's full-scale range: readings saturate at ±range \[A\].
    pub current_range: T,
}

impl<T: Real + PartialEq, K: ArmKind> PartialEq for Drive<T, K>
where
    K::V<T>: PartialEq,
{
    fn eq(&self, o: &Self) -> bool {
        self.sample_steps == o.sample_steps
            && self.sample_period == o.sample_period
            && self.delay_samples == o.delay_samples
            && self.v_max == o.v_max
            && self.i_max == o.i_max
            && self.resistance == o.resistance
            && self.torque_constant == o.torque_constant
            && self.encoder_step == o.encoder_step
            && self.velocity == o.velocity
            && self.filter_gain == o.filter_gain
            && self.current_noise == o.current_noise
            && self.current_step == o.current_step
            && self.current_range == o.current_range
    }
}

impl<T: Real, K: ArmKind> Drive<T, K> {
    /// The same drive with every real converted by `f`.
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> Drive<U, K> {
        Drive {
            sample_steps: self.sample_steps,
            sample_period: f(self.sample_period),
            delay_samples: self.delay_samples,
            v_max: f(self.v_max),
            i_max: f(self.i_max),
            resistance: K::map(self.resistance, f),
            torque_constant: K::map(self.torque_constant, f),
            encoder_step: K::map(self.encoder_step, f),
            velocity: self.velocity,
            filter_gain: f(self.filter_gain),
            current_noise: f(self.current_noise),
            current_step: f(self.current_step),
            current_range: f(self.current_range),
        }
    }

    /// Whether the law runs at samples (else at every RK4 stage).
    pub fn sampled(&self) -> bool {
        self.sample_steps > 0
    }

    /// The limits of the drive on the commanded `u`, given the current and
    /// velocity it measures (model.md §14): the current limit, then the
    /// bus ([`Drive::bus`] of [`Drive::current_limit`]).
    #[inline(always)]
    pub fn limit(&self, u: K::V<T>, current: K::V<T>, qd: K::V<T>) -> K::V<T> {
        self.bus(self.current_limit(u, current, qd))
    }

    /// The current limit: where |I_j| ≥ i_max, u_E,j may only hold the
    /// current or pull it back. The voltage R̂_j I_j + K̂_j q̇_j holds
    /// İ_j = 0 (eq. 62 without L İ and T_E), so a voltage beyond it in the
    /// direction of I_j is cut to it.
    #[inline(always)]
    pub fn current_limit(&self, u: K::V<T>, current: K::V<T>, qd: K::V<T>) -> K::V<T> {
        let hold = self.resistance.mul_elem(current) + self.torque_constant.mul_elem(qd);
        K::V::<T>::from_fn(
            #[inline(always)]
            |j| {
                let (uj, ij, hj) = (u.get(j), current.get(j), hold.get(j));
                // select_pos(a, b) is a where its receiver is > 0, else b:
                // below the limit u_j stays, at or beyond it u_j is cut to the hold.
                let upper = (self.i_max - ij).select_pos(uj, uj.min(hj));
                (self.i_max + ij).select_pos(upper, upper.max(hj))
            },
        )
    }

    /// The bus: u clamped to ±v_max per joint.
    #[inline(always)]
    pub fn bus(&self, u: K::V<T>) -> K::V<T> {
        K::V::<T>::from_fn(
            #[inline(always)]
            |j| u.get(j).min(self.v_max).max(-self.v_max),
        )
    }
}
