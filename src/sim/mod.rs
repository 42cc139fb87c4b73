//! Simulation of one arm or a group of arms: fixed-step RK4 of the closed
//! loop (model.md §8), the step loop with its monitoring and divergence checks,
//! the per-arm statistics (model.md §9) and the recording of a trajectory.

pub(crate) mod accumulator;
pub(crate) mod batch_dynamics;
pub(crate) mod cancel;
pub(crate) mod drive;
pub(crate) mod engine;
pub(crate) mod harmonics;
pub(crate) mod hypothesis;
pub(crate) mod observer;
pub(crate) mod rk4;
pub(crate) mod stats;
pub(crate) mod trajectory;
pub(crate) mod twin;

pub(crate) use accumulator::StatsAccumulator;
pub use drive::DriveFlags;
pub(crate) use engine::{chunk_width, run_group_f64};
pub use engine::{group_width, run_group, run_scalar_f64, simulate, Precision};
pub use observer::{Observer, Step};
pub use stats::{ArmStats, RunScope, STATISTICS};

use crate::numeric::{Real, V2};
use crate::plant::{ArmKind, ArmModel, ArmParams, Disturbance, PaperArm};

/// Settings of the fixed-step integration (model.md §8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Integration {
    /// Step size dt \[s\].
    pub dt: f64,
    /// Number of steps N; the horizon is T = N·dt.
    pub steps: u64,
    /// First step index of the tail window: the smallest k with k·dt ≥ t_tail.
    pub tail_start: u64,
    /// An arm whose |e_i|, |ė_i| or |I_i| exceeds this (or is not finite) has
    /// diverged.
    pub divergence_limit: f64,
}

impl Integration {
    /// From dt, T and t_tail; T is rounded to a whole number of steps.
    pub fn new(dt: f64, t_end: f64, t_tail: f64, divergence_limit: f64) -> Self {
        let steps = (t_end / dt).round() as u64;
        let mut tail_start = (t_tail / dt).floor() as u64;
        while (tail_start as f64) * dt < t_tail {
            tail_start += 1;
        }
        while tail_start > 0 && ((tail_start - 1) as f64) * dt >= t_tail {
            tail_start -= 1;
        }
        Self { dt, steps, tail_start: tail_start.min(steps), divergence_limit }
    }

    /// t_k = k·dt from the integer index (never accumulated).
    #[inline(always)]
    pub fn time(&self, k: u64) -> f64 {
        k as f64 * self.dt
    }

    /// The times of step k's stages, [t_k, t_k + dt/2, t_k + dt] (model.md §8),
    /// as every backend computes them: t_k + dt/2 and t_k + dt from
    /// t_k = k·dt, and step k's start the previous step's end (t_0 = 0).
    /// (V_tail_max moves by 1.5·10⁻⁹ relative if the middle is rounded as
    /// (k + ½)·dt instead, measured: its one-ulp sensitivity to the stage
    /// times.)
    #[inline(always)]
    pub fn stage_times(&self, k: u64) -> [f64; 3] {
        let start = if k == 0 { 0.0 } else { self.time(k - 1) + self.dt };
        [start, self.time(k) + self.dt * 0.5, self.time(k) + self.dt]
    }

    /// T = N·dt \[s\], the time of the last step.
    pub fn t_end(&self) -> f64 {
        self.time(self.steps)
    }
}

/// Everything that makes one simulated arm: its true parameters, its true
/// disturbances, its initial errors.
#[derive(Clone, Copy, Debug)]
pub struct Arm<T: Real, K: ArmKind = PaperArm> {
    /// The true parameters p.
    pub params: K::Params<T>,
    /// The true disturbances T_L(t), T_E(t).
    pub disturbance: Disturbance<T, K>,
    /// e(0)
    pub e0: K::V<T>,
    /// ė(0)
    pub edot0: K::V<T>,
    /// 1/L per joint, from the parameters (derived once, so that the step
    /// loop multiplies where eq. 62 divides: a division costs a vector unit
    /// ~30 FMAs, measured in docs/benchmarks.md).
    pub inv_inductance: K::V<T>,
    /// The arm's random stream (seed, arm index) in a sweep, (0, 0) for a
    /// single run: the drive's measurement noise is drawn from it, so that
    /// arm i's noise is a function of (seed, i) (model.md §14).
    pub stream: (u64, u64),
}

/// The same physical arm: its random stream is where a drive's noise comes
/// from, not part of the arm (a single-arm scenario without a drive has no
/// place for it, and reads back as the same arm).
impl<T: Real + PartialEq, K: ArmKind> PartialEq for Arm<T, K>
where
    K::Params<T>: PartialEq,
    K::V<T>: PartialEq,
{
    fn eq(&self, o: &Self) -> bool {
        self.params == o.params
            && self.disturbance == o.disturbance
            && self.e0 == o.e0
            && self.edot0 == o.edot0
            && self.inv_inductance == o.inv_inductance
    }
}

impl Arm<f64> {
    /// An arm from its parameters, disturbances and initial errors (1/L computed here).
    pub fn new(params: ArmParams<f64>, disturbance: Disturbance<f64>, e0: V2<f64>, edot0: V2<f64>) -> Self {
        Arm { params, disturbance, e0, edot0, inv_inductance: V2::new(1.0 / params.L1, 1.0 / params.L2), stream: (0, 0) }
    }
}

impl<T: Real, K: ArmKind> Arm<T, K> {
    /// The same arm with every scalar converted by `f` (a change of precision).
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> Arm<U, K> {
        Arm {
            params: self.params.map(f),
            disturbance: self.disturbance.map(f),
            e0: K::map(self.e0, f),
            edot0: K::map(self.edot0, f),
            inv_inductance: K::map(self.inv_inductance, f),
            stream: self.stream,
        }
    }
}

/// What happened to one arm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome<S> {
    /// The run reached T: its result.
    Ok(S),
    /// The state diverged after this step index.
    Diverged {
        /// Index of the last step before the state left the divergence limit.
        step: u64,
    },
}

impl<S> Outcome<S> {
    /// The result of a run that did not diverge.
    pub fn ok(&self) -> Option<&S> {
        match self {
            Outcome::Ok(s) => Some(s),
            Outcome::Diverged { .. } => None,
        }
    }
}

/// Two observers of one run, in order.
impl<L: crate::numeric::Lanes, K: ArmKind, A: Observer<L, K>, B: Observer<L, K>> Observer<L, K> for (A, B) {
    #[inline(always)]
    fn observe(&mut self, step: &Step<'_, L, K>) {
        self.0.observe(step);
        self.1.observe(step);
    }
}
