//! Fixed-step classical RK4 over the closed loop, with the per-step
//! monitoring and statistics of SPEC §6, §8 and §9.
//!
//! Twins in `shaders/rled.wgsl`: `closed_loop_derivative`, `rk4_step`,
//! `accumulate_stats`, `is_diverged`.

use crate::control::{control, fictitious_current_with_rate, monitor, Controller, Disturbance, Observation};
use crate::model::{plant_derivative, ArmParams, State};
use crate::scalar::{Real, V2};
use crate::theory::Theory;

/// Settings of the fixed-step integration (SPEC §8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Integration {
    /// Step size dt [s].
    pub dt: f64,
    /// Number of steps N; the horizon is T = N·dt.
    pub steps: u64,
    /// First step index of the tail window: the smallest k with k·dt ≥ t_tail.
    pub tail_start: u64,
    /// An arm whose |q_i|, |q̇_i| or |I_i| exceeds this (or is not finite) has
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
    pub fn t_end(&self) -> f64 {
        self.time(self.steps)
    }
}

/// Everything that makes one simulated arm: its true parameters, its true
/// disturbances, its initial errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Arm<T> {
    pub params: ArmParams<T>,
    pub disturbance: Disturbance<T>,
    /// e(0)
    pub e0: V2<T>,
    /// ė(0)
    pub edot0: V2<T>,
}

impl<T: Real> Arm<T> {
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> Arm<U> {
        Arm {
            params: self.params.map(f),
            disturbance: Disturbance { torque: self.disturbance.torque.map(f), voltage: self.disturbance.voltage.map(f) },
            e0: self.e0.map(f),
            edot0: self.edot0.map(f),
        }
    }
}

/// q(0) = q_d(0) − e0, q̇(0) = q̇_d(0) − ė0, I(0) = u_L(0) so that η(0) = 0 (SPEC §8).
pub fn initial_state<T: Real>(c: &Controller<T>, arm: &Arm<T>) -> State<T> {
    let [q_des, qd_des, _] = c.trajectory.eval(T::zero(), |v| v);
    let mut x = State { q: q_des - arm.e0, qd: qd_des - arm.edot0, i: V2::zero() };
    let (_, u_l, _, _) = fictitious_current_with_rate(c, T::zero(), &x, V2::zero());
    x.i = u_l;
    x
}

/// ẋ of the closed loop, given the terminal voltages at (t, x).
#[inline(always)]
pub fn closed_loop_derivative<T: Real>(c: &Controller<T>, arm: &Arm<T>, t: T, x: &State<T>, u_e: V2<T>) -> State<T> {
    let id = |v: T| v;
    plant_derivative(&arm.params, c.inv_vs, x, u_e, arm.disturbance.torque.value(t, id), arm.disturbance.voltage.value(t, id))
}

/// The classical RK4 increment Δ = dt/6 (k1 + 2k2 + 2k3 + k4) from (t, x)
/// for any vector field `f(t, x)`; `k1` is f(t, x), which the caller may
/// already have (SPEC §8).
#[inline(always)]
pub fn rk4_increment<T: Real>(x: &State<T>, t: T, dt: T, k1: State<T>, f: impl Fn(T, &State<T>) -> State<T>) -> State<T> {
    let half = dt * T::from_f64(0.5);
    let t_mid = t + half;
    let k2 = f(t_mid, &x.axpy(half, &k1));
    let k3 = f(t_mid, &x.axpy(half, &k2));
    let k4 = f(t + dt, &x.axpy(dt, &k3));
    let sixth = dt / T::from_f64(6.0);
    let two = T::from_f64(2.0);
    State {
        q: (k1.q + k2.q.scale(two) + k3.q.scale(two) + k4.q).scale(sixth),
        qd: (k1.qd + k2.qd.scale(two) + k3.qd.scale(two) + k4.qd).scale(sixth),
        i: (k1.i + k2.i.scale(two) + k3.i.scale(two) + k4.i).scale(sixth),
    }
}

/// One plain RK4 step: x + Δ.
#[inline(always)]
pub fn rk4<T: Real>(x: &State<T>, t: T, dt: T, k1: State<T>, f: impl Fn(T, &State<T>) -> State<T>) -> State<T> {
    x.axpy(T::one(), &rk4_increment(x, t, dt, k1, f))
}

/// x ← x + Δ with Kahan's compensated summation: `comp` carries the rounding
/// error of earlier updates. The increments are ~dt/T of the state, so plain
/// summation loses them to rounding over 10⁵ steps (f32 above all); with
/// compensation the state is as accurate as its precision allows.
#[inline(always)]
pub fn compensated_add<T: Real>(x: &mut State<T>, comp: &mut State<T>, delta: &State<T>) {
    let kahan = |x: &mut V2<T>, c: &mut V2<T>, d: V2<T>| {
        let y = d - *c;
        let t = *x + y;
        *c = (t - *x) - y;
        *x = t;
    };
    kahan(&mut x.q, &mut comp.q, delta.q);
    kahan(&mut x.qd, &mut comp.qd, delta.qd);
    kahan(&mut x.i, &mut comp.i, delta.i);
}

/// One RK4 step of the closed loop from (t, x), compensated; `u_e0` is the
/// control at (t, x), which the caller has already computed for the monitoring.
#[inline(always)]
pub fn rk4_step<T: Real>(c: &Controller<T>, arm: &Arm<T>, t: T, dt: T, x: &mut State<T>, comp: &mut State<T>, u_e0: V2<T>) {
    rk4_step_with(c, arm, t, dt, x, comp, u_e0, |ts, xs| closed_loop_stage(c, arm, ts, xs));
}

/// ẋ of the closed loop at an RK4 stage: the control at (t, x), then the plant.
#[inline(always)]
pub fn closed_loop_stage<T: Real>(c: &Controller<T>, arm: &Arm<T>, t: T, x: &State<T>) -> State<T> {
    closed_loop_derivative(c, arm, t, x, control(c, t, x))
}

/// [`rk4_step`] with the stage evaluation given: `stage(t, x)` must be
/// [`closed_loop_stage`]. The SIMD lanes pass one defined inside their
/// `#[target_feature]` function, so that it is compiled for the wide
/// instructions (a closure takes the features of the function it is written in).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn rk4_step_with<T: Real>(
    c: &Controller<T>,
    arm: &Arm<T>,
    t: T,
    dt: T,
    x: &mut State<T>,
    comp: &mut State<T>,
    u_e0: V2<T>,
    stage: impl Fn(T, &State<T>) -> State<T>,
) {
    let k1 = closed_loop_derivative(c, arm, t, x, u_e0);
    let delta = rk4_increment(x, t, dt, k1, stage);
    compensated_add(x, comp, &delta);
}

/// A state that is not finite or beyond the divergence limit.
#[inline(always)]
pub fn is_diverged<T: Real>(x: &State<T>, limit: f64) -> bool {
    !x.to_array().iter().all(|v| v.to_f64().abs() < limit)
}

/// What happened to one arm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome<S> {
    Ok(S),
    /// The state diverged after this step index.
    Diverged {
        step: u64,
    },
}

/// Receives the state and observation at every step end k = 0 … N.
pub trait Observer<T> {
    fn observe(&mut self, k: u64, t: f64, x: &State<T>, obs: &Observation<T>);
}

/// Integrates one arm over the horizon, calling `observer` at every step end.
/// Returns the theory constants of the arm (for its initial condition).
pub fn simulate<T: Real, O: Observer<T>>(c: &Controller<T>, arm: &Arm<T>, integ: &Integration, observer: &mut O) -> Outcome<()> {
    let dt = T::from_f64(integ.dt);
    let mut x = initial_state(c, arm);
    if is_diverged(&x, integ.divergence_limit) {
        return Outcome::Diverged { step: 0 };
    }
    let mut comp = State { q: V2::zero(), qd: V2::zero(), i: V2::zero() };
    let mut t = T::zero();
    let mut u_e = control(c, t, &x);
    observer.observe(0, 0.0, &x, &monitor(c, &arm.params, &arm.disturbance, t, &x, u_e));
    for k in 0..integ.steps {
        rk4_step(c, arm, t, dt, &mut x, &mut comp, u_e);
        if is_diverged(&x, integ.divergence_limit) {
            return Outcome::Diverged { step: k + 1 };
        }
        let tk = integ.time(k + 1);
        // t_k = k·dt from the integer index, in the working precision (the
        // kernel computes real(k) * dt the same way).
        t = T::from_f64((k + 1) as f64) * dt;
        u_e = control(c, t, &x);
        observer.observe(k + 1, tk, &x, &monitor(c, &arm.params, &arm.disturbance, t, &x, u_e));
    }
    Outcome::Ok(())
}

/// Per-arm statistics of SPEC §9 (the simulated ones; theory is separate).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ArmStats {
    pub r_tail_max: f64,
    pub e_tail_max: f64,
    pub edot_tail_max: f64,
    pub e_tail_rms: f64,
    pub u_e_abs_max: f64,
    pub i_abs_max: f64,
    pub tau_abs_max: f64,
    /// NaN for the corrective controller.
    pub ratio_l_max: f64,
    pub ratio_e_max: f64,
    /// max over t > 0 of ‖r(t)‖/envelope_r(t); NaN for the corrective controller.
    pub envelope_ratio_max: f64,
}

/// Accumulates [`ArmStats`] along a trajectory.
pub struct StatsAccumulator {
    tail_start: u64,
    /// The arm's true torque constants, for τ = K I.
    torque_constant: V2<f64>,
    envelope: Option<Theory>,
    stats: ArmStats,
    e_tail_sq_sum: f64,
    tail_samples: u64,
}

impl StatsAccumulator {
    /// `envelope`: the arm's Theorem 3.1 constants (robust controller only).
    pub fn new(integ: &Integration, params: &ArmParams<f64>, envelope: Option<Theory>) -> Self {
        let nan = if envelope.is_some() { 0.0 } else { f64::NAN };
        Self {
            tail_start: integ.tail_start,
            torque_constant: params.torque_constant(),
            envelope,
            stats: ArmStats { ratio_l_max: nan, ratio_e_max: nan, envelope_ratio_max: nan, ..Default::default() },
            e_tail_sq_sum: 0.0,
            tail_samples: 0,
        }
    }

    pub fn finish(mut self) -> ArmStats {
        self.stats.e_tail_rms = (self.e_tail_sq_sum / self.tail_samples.max(1) as f64).sqrt();
        self.stats
    }
}

impl<T: Real> Observer<T> for StatsAccumulator {
    #[inline(always)]
    fn observe(&mut self, k: u64, t: f64, x: &State<T>, obs: &Observation<T>) {
        accumulate_stats(self, k, t, x, obs);
    }
}

/// Folds one step end into the statistics (SPEC §9).
#[inline(always)]
pub fn accumulate_stats<T: Real>(acc: &mut StatsAccumulator, k: u64, t: f64, x: &State<T>, obs: &Observation<T>) {
    let s = &mut acc.stats;
    let r_norm = obs.tracking.r.norm().to_f64();
    if k >= acc.tail_start {
        let e_norm = obs.tracking.e.norm().to_f64();
        s.r_tail_max = s.r_tail_max.max(r_norm);
        s.e_tail_max = s.e_tail_max.max(e_norm);
        s.edot_tail_max = s.edot_tail_max.max(obs.tracking.edot.norm().to_f64());
        acc.e_tail_sq_sum += e_norm * e_norm;
        acc.tail_samples += 1;
    }
    s.u_e_abs_max = s.u_e_abs_max.max(obs.u_e.abs_max().to_f64());
    let current = x.i.map(|v| v.to_f64());
    s.i_abs_max = s.i_abs_max.max(current.abs_max());
    s.tau_abs_max = s.tau_abs_max.max(acc.torque_constant.mul_elem(current).abs_max());
    if let Some(th) = &acc.envelope {
        s.ratio_l_max = s.ratio_l_max.max((obs.w_l_norm / obs.rho_l).to_f64());
        s.ratio_e_max = s.ratio_e_max.max((obs.w_e_norm / obs.rho_e).to_f64());
        if k > 0 {
            s.envelope_ratio_max = s.envelope_ratio_max.max(r_norm / th.envelope_r(t));
        }
    }
}
