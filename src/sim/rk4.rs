//! Fixed-step classical RK4 over the closed loop (model.md §8): the initial
//! state, the closed-loop vector field in error coordinates, the RK4
//! increment and the compensated state update.
//!
//! Twins in `shaders/rk4.wgsl`: `initial_state`, `closed_loop_derivative`,
//! `closed_loop_derivative_from`, `step_start_derivative`, `rk4_increment`,
//! `compensated_add`, `rk4_step`.

use super::harmonics::DisturbancePhases;
use super::Arm;
use crate::control::{control, fictitious_current, Controller, ErrorState, Signals};
use crate::numeric::{JointVector, Real};
use crate::plant::kind::current_rate;
use crate::plant::{ArmKind, ArmModel, PaperArm, Reference, State};

/// The four stages of an RK4 step from t, evaluated at t (k1), t + dt/2
/// (k2, k3) and t + dt (k4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    K1,
    K2,
    K3,
    K4,
}

/// A vector field to integrate, evaluated at a stage of the current step.
pub(crate) trait VectorField<X> {
    /// Whether [`rk4_increment`] writes its three evaluations out one
    /// after another ([`ArmKind::INLINE_RK4_STAGES`]) rather than in a loop.
    const INLINE_STAGES: bool = true;
    fn eval(&self, stage: Stage, x: &X) -> X;
}

/// A state RK4 can combine.
pub(crate) trait OdeState<T>: Copy {
    /// self + h·d
    fn axpy(&self, h: T, d: &Self) -> Self;
    /// (k1 + 2 k2 + 2 k3 + k4)·sixth
    fn rk4_combine(k: [&Self; 4], sixth: T) -> Self;
}

#[inline(always)]
fn combine<T: Real, V: JointVector<T>>(a: V, b: V, c: V, d: V, sixth: T) -> V {
    let two = T::from_f64(2.0);
    (a + b.scale(two) + c.scale(two) + d).scale(sixth)
}

impl<T: Real, K: ArmKind> OdeState<T> for State<T, K> {
    #[inline(always)]
    fn axpy(&self, h: T, d: &Self) -> Self {
        State::axpy(self, h, d)
    }
    #[inline(always)]
    fn rk4_combine([a, b, c, d]: [&Self; 4], sixth: T) -> Self {
        State { q: combine(a.q, b.q, c.q, d.q, sixth), qd: combine(a.qd, b.qd, c.qd, d.qd, sixth), i: combine(a.i, b.i, c.i, d.i, sixth) }
    }
}

impl<T: Real, K: ArmKind> OdeState<T> for ErrorState<T, K> {
    #[inline(always)]
    fn axpy(&self, h: T, d: &Self) -> Self {
        ErrorState::axpy(self, h, d)
    }
    #[inline(always)]
    fn rk4_combine([a, b, c, d]: [&Self; 4], sixth: T) -> Self {
        ErrorState {
            e: combine(a.e, b.e, c.e, d.e, sixth),
            edot: combine(a.edot, b.edot, c.edot, d.edot, sixth),
            i: combine(a.i, b.i, c.i, d.i, sixth),
        }
    }
}

/// A function f(t, x) as a [`VectorField`] over the step from `t`.
pub(crate) struct Timed<'a, T, F> {
    pub t: T,
    pub dt: T,
    pub f: &'a F,
}

impl<T: Real, K: ArmKind, F: Fn(T, &State<T, K>) -> State<T, K>> VectorField<State<T, K>> for Timed<'_, T, F> {
    #[inline(always)]
    fn eval(&self, stage: Stage, x: &State<T, K>) -> State<T, K> {
        let t = match stage {
            Stage::K1 => self.t,
            Stage::K2 | Stage::K3 => self.t + self.dt * T::from_f64(0.5),
            Stage::K4 => self.t + self.dt,
        };
        (self.f)(t, x)
    }
}

/// RK4 in error coordinates is the physical RK4 scheme, exactly. A stage
/// state of the physical scheme, q_s = q + c·dt·q̇_prev (q̇_prev the previous
/// stage's velocity), is in error coordinates e_s = e + c·dt·ė_prev + Δ_s
/// with Δ_s = q_d(t_s) − q_d(t) − c·dt·q̇_d(t_prev), and likewise for ė with
/// q̇_d and q̈_d. Without the shifts Δ_s (of order dt²·q̈_d, 10⁻¹⁰ here) the
/// error-coordinate RK4 would be another fourth-order scheme, whose results
/// differ from the physical one's by its discretization error (10⁻⁸
/// relative on the default sweep, measured); with them, by rounding only.
/// (The step's update needs no shift: it differs by the error of Simpson's
/// rule on q̇_d, O(dt⁵), 10⁻²⁷.) The shifts depend on the trajectory only:
/// computed once per step in f64 for every arm, from the f64 trajectory.
#[derive(Clone, Copy, Debug)]
pub struct StageShifts<T: Real, K: ArmKind = PaperArm> {
    /// Δ of e and of ė at k2, k3, k4.
    pub e: [K::V<T>; 3],
    /// Δ of ė at k2, k3, k4.
    pub edot: [K::V<T>; 3],
}

impl<T: Real, K: ArmKind> StageShifts<T, K> {
    /// From the trajectory at t, t + dt/2 and t + dt (in f64 in the step
    /// loop; generic to be counted).
    pub fn new(start: &Reference<T, K>, mid: &Reference<T, K>, end: &Reference<T, K>, dt: T) -> Self {
        let half = T::from_f64(0.5) * dt;
        StageShifts {
            e: [mid.q - start.q - start.qd.scale(half), mid.q - start.q - mid.qd.scale(half), end.q - start.q - mid.qd.scale(dt)],
            edot: [
                mid.qd - start.qd - start.qdd.scale(half),
                mid.qd - start.qd - mid.qdd.scale(half),
                end.qd - start.qd - mid.qdd.scale(dt),
            ],
        }
    }

    /// The same shifts with every scalar converted by `f`.
    #[inline(always)]
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> StageShifts<U, K> {
        let [a, b, c] = self.e;
        let [d, e, g] = self.edot;
        StageShifts { e: [K::map(a, f), K::map(b, f), K::map(c, f)], edot: [K::map(d, f), K::map(e, f), K::map(g, f)] }
    }
}

/// The signals at a step's three distinct times, and its stage shifts.
#[derive(Clone, Copy, Debug)]
pub struct StepSignals<T: Real, K: ArmKind = PaperArm> {
    /// At t_k (stage k1).
    pub start: Signals<T, K>,
    /// At t_k + dt/2 (stages k2, k3).
    pub mid: Signals<T, K>,
    /// At t_k + dt (stage k4).
    pub end: Signals<T, K>,
    /// The error-coordinate shifts of the stages.
    pub shifts: StageShifts<T, K>,
}

impl<T: Real, K: ArmKind> StepSignals<T, K> {
    /// The signals of one RK4 stage's time.
    #[inline(always)]
    pub fn at(&self, stage: Stage) -> &Signals<T, K> {
        match stage {
            Stage::K1 => &self.start,
            Stage::K2 | Stage::K3 => &self.mid,
            Stage::K4 => &self.end,
        }
    }

    /// The stage state of the physical scheme from the plain stage state.
    #[inline(always)]
    pub fn shifted(&self, stage: Stage, x: &ErrorState<T, K>) -> ErrorState<T, K> {
        let j = match stage {
            Stage::K1 => return *x,
            Stage::K2 => 0,
            Stage::K3 => 1,
            Stage::K4 => 2,
        };
        ErrorState { e: x.e + self.shifts.e[j], edot: x.edot + self.shifts.edot[j], i: x.i }
    }
}

/// The signals at time `t` \[s\] with the trajectory there (f64, the same for
/// every arm): t rounded to the working precision, the trajectory rounded,
/// the arm's disturbances evaluated directly at the rounded t.
#[inline(always)]
pub fn signals_at<T: Real, K: ArmKind>(arm: &Arm<T, K>, t: f64, reference: &Reference<f64, K>) -> Signals<T, K> {
    let id = |v: T| v;
    let tt = T::from_f64(t);
    Signals {
        t: tt,
        reference: reference.map(T::from_f64),
        torque: arm.disturbance.torque.value(tt, id),
        voltage: arm.disturbance.voltage.value(tt, id),
    }
}

/// [`signals_at`] with the disturbances from their phases at `t` (the step
/// loop's [`super::harmonics::DisturbanceClock`]): bit for bit
/// [`signals_at`] where the phases are a direct evaluation.
#[inline(always)]
pub(crate) fn signals_with<T: Real, K: ArmKind>(
    arm: &Arm<T, K>,
    t: f64,
    reference: &Reference<f64, K>,
    phases: &DisturbancePhases<T, K>,
) -> Signals<T, K> {
    let (torque, voltage) = phases.values(&arm.disturbance);
    Signals { t: T::from_f64(t), reference: reference.map(T::from_f64), torque, voltage }
}

/// The closed loop as a vector field over one step: at every RK4 stage the
/// control at (t, x), then the plant. With a drive (model.md §14), the
/// voltage it holds over the step (`held`), or without a sample rate the
/// law at (t, x) through its limits: one body for both loops, so that the
/// step loop is compiled once per lane type (the branch on the drive is
/// the same at every stage of a run).
pub(crate) struct ClosedLoop<'a, T: Real, K: ArmKind> {
    pub controller: &'a Controller<T, K>,
    pub arm: &'a Arm<T, K>,
    pub signals: &'a StepSignals<T, K>,
    /// The voltage a sampled drive holds over this step.
    pub held: Option<K::V<T>>,
}

impl<T: Real, K: ArmKind> VectorField<ErrorState<T, K>> for ClosedLoop<'_, T, K> {
    const INLINE_STAGES: bool = K::INLINE_RK4_STAGES;
    #[inline(always)]
    fn eval(&self, stage: Stage, x: &ErrorState<T, K>) -> ErrorState<T, K> {
        let s = self.signals.at(stage);
        let x = self.signals.shifted(stage, x);
        let c = self.controller;
        let u = match (self.held, &c.drive) {
            (Some(u), _) => u,
            (None, None) => control(c, s, &x),
            (None, Some(d)) => {
                let phys = x.physical(&s.reference);
                d.limit(control(c, s, &x), phys.i, phys.qd)
            }
        };
        closed_loop_derivative(c, self.arm, s, &x, u)
    }
}

/// e(0) = e0, ė(0) = ė0, I(0) = u_L(0) so that η(0) = 0 (model.md §8);
/// `s0` the signals at t = 0.
#[inline(always)]
pub fn initial_state<T: Real, K: ArmKind>(c: &Controller<T, K>, arm: &Arm<T, K>, s0: &Signals<T, K>) -> ErrorState<T, K> {
    let mut x = ErrorState { e: arm.e0, edot: arm.edot0, i: K::V::<T>::zero() };
    x.i = fictitious_current(c, s0, &x).1;
    x
}

/// ẋ of the closed loop in error coordinates, given the terminal voltages:
/// d/dt e = ė, d/dt ė = q̈_d − q̈ with q̈ of eq. (8) at q = q_d − e,
/// q̇ = q̇_d − ė, and İ of eq. (62).
#[inline(always)]
pub(crate) fn closed_loop_derivative<T: Real, K: ArmKind>(
    c: &Controller<T, K>,
    arm: &Arm<T, K>,
    s: &Signals<T, K>,
    x: &ErrorState<T, K>,
    u_e: K::V<T>,
) -> ErrorState<T, K> {
    let phys = x.physical(&s.reference);
    let p = &arm.params;
    let at = p.configuration_near(s.reference.sin_q, s.reference.cos_q, phys.q, x.e);
    let qdd = p.link_acceleration(c.friction_smoothing(), &at, &p.mass_matrix(&at), phys.qd, phys.i, s.torque);
    let current = current_rate::<T, K>(p, arm.inv_inductance, phys.i, phys.qd, u_e, s.voltage);
    ErrorState { e: x.edot, edot: s.reference.qdd - qdd, i: current }
}

/// [`closed_loop_derivative`] where the true link acceleration q̈ at (s, x)
/// is known — the monitoring's at a step's start — bit for bit.
#[inline(always)]
pub(crate) fn closed_loop_derivative_from<T: Real, K: ArmKind>(
    arm: &Arm<T, K>,
    s: &Signals<T, K>,
    x: &ErrorState<T, K>,
    u_e: K::V<T>,
    qdd: K::V<T>,
) -> ErrorState<T, K> {
    let qd = s.reference.qd - x.edot;
    ErrorState { e: x.edot, edot: s.reference.qdd - qdd, i: current_rate::<T, K>(&arm.params, arm.inv_inductance, x.i, qd, u_e, s.voltage) }
}

/// The first stage k1 of the step from (s, x) with the control `u_e` there,
/// from the monitoring's q̈ where it has one.
#[inline(always)]
pub fn step_start_derivative<T: Real, K: ArmKind>(
    c: &Controller<T, K>,
    arm: &Arm<T, K>,
    s: &Signals<T, K>,
    x: &ErrorState<T, K>,
    u_e: K::V<T>,
    qdd: Option<K::V<T>>,
) -> ErrorState<T, K> {
    match qdd {
        Some(qdd) => closed_loop_derivative_from(arm, s, x, u_e, qdd),
        None => closed_loop_derivative(c, arm, s, x, u_e),
    }
}

/// The classical RK4 increment Δ = dt/6 (k1 + 2k2 + 2k3 + k4) for any vector
/// field `f`; `k1` is f at the start, which the caller may already have
/// (model.md §8).
#[inline(always)]
pub(crate) fn rk4_increment<T: Real, X: OdeState<T>, F: VectorField<X>>(x: &X, dt: T, k1: X, f: &F) -> X {
    let half = dt * T::from_f64(0.5);
    if F::INLINE_STAGES {
        let k2 = f.eval(Stage::K2, &x.axpy(half, &k1));
        let k3 = f.eval(Stage::K3, &x.axpy(half, &k2));
        let k4 = f.eval(Stage::K4, &x.axpy(dt, &k3));
        return X::rk4_combine([&k1, &k2, &k3, &k4], dt / T::from_f64(6.0));
    }
    // k2, k3, k4 from one call site in a loop: `f` is inlined whole (the
    // controller and the plant), and three copies of a chain's made the
    // step loop's functions three times the size LLVM must optimize. The
    // same operations in the same order: the same bits.
    let mut k = [k1; 4];
    for (j, (stage, h)) in [(Stage::K2, half), (Stage::K3, half), (Stage::K4, dt)].into_iter().enumerate() {
        k[j + 1] = f.eval(stage, &x.axpy(h, &k[j]));
    }
    X::rk4_combine([&k[0], &k[1], &k[2], &k[3]], dt / T::from_f64(6.0))
}

/// One plain RK4 step of ẋ = f(t, x) from (t, x): x + Δ.
#[inline(always)]
pub fn rk4<T: Real, K: ArmKind, F: Fn(T, &State<T, K>) -> State<T, K>>(
    x: &State<T, K>,
    t: T,
    dt: T,
    k1: State<T, K>,
    f: &F,
) -> State<T, K> {
    x.axpy(T::one(), &rk4_increment(x, dt, k1, &Timed { t, dt, f }))
}

/// x ← x + Δ with Kahan's compensated summation: `comp` carries the rounding
/// error of earlier updates. The increments are ~dt/T of the state, so plain
/// summation loses them to rounding over 10⁵ steps (f32 above all); with
/// compensation the state is as accurate as its precision allows.
#[inline(always)]
pub(crate) fn compensated_add<T: Real, K: ArmKind>(x: &mut ErrorState<T, K>, comp: &mut ErrorState<T, K>, delta: &ErrorState<T, K>) {
    #[inline(always)]
    fn kahan<T: Real, V: JointVector<T>>(x: &mut V, c: &mut V, d: V) {
        let y = d - *c;
        let t = *x + y;
        *c = (t - *x) - y;
        *x = t;
    }
    kahan(&mut x.e, &mut comp.e, delta.e);
    kahan(&mut x.edot, &mut comp.edot, delta.edot);
    kahan(&mut x.i, &mut comp.i, delta.i);
}

/// One RK4 step of the closed loop, compensated; `k1` is ẋ at the step's
/// start ([`step_start_derivative`]), which the caller has from the
/// monitoring.
#[inline(always)]
pub fn rk4_step<T: Real, K: ArmKind>(
    c: &Controller<T, K>,
    arm: &Arm<T, K>,
    signals: &StepSignals<T, K>,
    dt: T,
    x: &mut ErrorState<T, K>,
    comp: &mut ErrorState<T, K>,
    k1: ErrorState<T, K>,
) {
    rk4_step_held(c, arm, signals, dt, x, comp, k1, None)
}

/// [`rk4_step`] with the voltage a sampled drive holds over the step
/// (None: the law at every stage, through the drive's limits if it has any).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn rk4_step_held<T: Real, K: ArmKind>(
    c: &Controller<T, K>,
    arm: &Arm<T, K>,
    signals: &StepSignals<T, K>,
    dt: T,
    x: &mut ErrorState<T, K>,
    comp: &mut ErrorState<T, K>,
    k1: ErrorState<T, K>,
    held: Option<K::V<T>>,
) {
    let delta = rk4_increment(x, dt, k1, &ClosedLoop { controller: c, arm, signals, held });
    compensated_add(x, comp, &delta);
}
