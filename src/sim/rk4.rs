//! Fixed-step classical RK4 over the closed loop (model.md §8): the initial
//! state, the closed-loop vector field, the RK4 increment and the
//! compensated state update.
//!
//! Twins in `shaders/integration.wgsl`: `initial_state`,
//! `closed_loop_derivative`, `rk4_increment`, `compensated_add`, `rk4_step`.

use super::Arm;
use crate::control::{control, fictitious_current, Controller};
use crate::numeric::{Real, V2};
use crate::plant::{plant_derivative, State};

/// A vector field f(t, x) to integrate; a closure is one.
pub trait VectorField<T> {
    fn eval(&self, t: T, x: &State<T>) -> State<T>;
}

impl<T, F: Fn(T, &State<T>) -> State<T>> VectorField<T> for F {
    #[inline(always)]
    fn eval(&self, t: T, x: &State<T>) -> State<T> {
        self(t, x)
    }
}

/// The closed loop as a vector field: at every RK4 stage the control at
/// (t, x), then the plant.
pub struct ClosedLoop<'a, T> {
    pub controller: &'a Controller<T>,
    pub arm: &'a Arm<T>,
}

impl<T: Real> VectorField<T> for ClosedLoop<'_, T> {
    #[inline(always)]
    fn eval(&self, t: T, x: &State<T>) -> State<T> {
        closed_loop_derivative(self.controller, self.arm, t, x, control(self.controller, t, x))
    }
}

/// q(0) = q_d(0) − e0, q̇(0) = q̇_d(0) − ė0, I(0) = u_L(0) so that η(0) = 0 (model.md §8).
#[inline(always)]
pub fn initial_state<T: Real>(c: &Controller<T>, arm: &Arm<T>) -> State<T> {
    let [q_des, qd_des, _] = c.trajectory.eval(T::zero(), |v| v);
    let mut x = State { q: q_des - arm.e0, qd: qd_des - arm.edot0, i: V2::zero() };
    x.i = fictitious_current(c, T::zero(), &x).1;
    x
}

/// ẋ of the closed loop, given the terminal voltages at (t, x).
#[inline(always)]
pub fn closed_loop_derivative<T: Real>(c: &Controller<T>, arm: &Arm<T>, t: T, x: &State<T>, u_e: V2<T>) -> State<T> {
    let id = |v: T| v;
    plant_derivative(&arm.params, c.inv_vs, x, u_e, arm.disturbance.torque.value(t, id), arm.disturbance.voltage.value(t, id))
}

/// The classical RK4 increment Δ = dt/6 (k1 + 2k2 + 2k3 + k4) from (t, x)
/// for any vector field `f`; `k1` is f(t, x), which the caller may already
/// have (model.md §8).
#[inline(always)]
pub fn rk4_increment<T: Real>(x: &State<T>, t: T, dt: T, k1: State<T>, f: &impl VectorField<T>) -> State<T> {
    let half = dt * T::from_f64(0.5);
    let t_mid = t + half;
    let k2 = f.eval(t_mid, &x.axpy(half, &k1));
    let k3 = f.eval(t_mid, &x.axpy(half, &k2));
    let k4 = f.eval(t + dt, &x.axpy(dt, &k3));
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
pub fn rk4<T: Real>(x: &State<T>, t: T, dt: T, k1: State<T>, f: &impl VectorField<T>) -> State<T> {
    x.axpy(T::one(), &rk4_increment(x, t, dt, k1, f))
}

/// x ← x + Δ with Kahan's compensated summation: `comp` carries the rounding
/// error of earlier updates. The increments are ~dt/T of the state, so plain
/// summation loses them to rounding over 10⁵ steps (f32 above all); with
/// compensation the state is as accurate as its precision allows.
#[inline(always)]
pub fn compensated_add<T: Real>(x: &mut State<T>, comp: &mut State<T>, delta: &State<T>) {
    #[inline(always)]
    fn kahan<T: Real>(x: &mut V2<T>, c: &mut V2<T>, d: V2<T>) {
        let y = d - *c;
        let t = *x + y;
        *c = (t - *x) - y;
        *x = t;
    }
    kahan(&mut x.q, &mut comp.q, delta.q);
    kahan(&mut x.qd, &mut comp.qd, delta.qd);
    kahan(&mut x.i, &mut comp.i, delta.i);
}

/// One RK4 step of the closed loop from (t, x), compensated; `u_e0` is the
/// control at (t, x), which the caller has already computed for the monitoring.
#[inline(always)]
pub fn rk4_step<T: Real>(c: &Controller<T>, arm: &Arm<T>, t: T, dt: T, x: &mut State<T>, comp: &mut State<T>, u_e0: V2<T>) {
    let k1 = closed_loop_derivative(c, arm, t, x, u_e0);
    let delta = rk4_increment(x, t, dt, k1, &ClosedLoop { controller: c, arm });
    compensated_add(x, comp, &delta);
}
