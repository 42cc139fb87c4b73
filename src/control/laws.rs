//! The two controllers of the paper: the corrective tracking controller with
//! exact model knowledge (§2, eq. 23, 38–41; model.md §4) and the corrective
//! robust tracking controller (§3, eq. 45–47; model.md §5), and the monitoring of
//! the bounding condition along a trajectory (model.md §6).
//!
//! Twins in `shaders/control.wgsl`: `tracking`, `rho_l`, `rho_e`,
//! `fictitious_current_robust`, `fictitious_current_corrective`,
//! `control_robust`, `control_corrective`, `monitor`.

use crate::numeric::M2;
use crate::numeric::{Dual, Real, V2};
use crate::plant::model::{coriolis_matrix_trig, gravity_trig, link_acceleration_trig, Trig};
use crate::plant::{friction, link_acceleration, mass_matrix_at_cos, ArmParams, Disturbance, JointSines, State};

/// Which control law, with its law-specific constants.
#[derive(Clone, Debug, PartialEq)]
pub enum Law<T> {
    /// Exact-model form: the controller's parameter set p̂ and its model of the
    /// disturbances T̂_L, T̂_E (zero when it does not know them).
    Corrective { model: ArmParams<T>, model_torque_disturbance: JointSines<T>, model_voltage_disturbance: JointSines<T> },
    /// Robust form (eq. 45–46).
    Robust(RobustLaw<T>),
}

/// Constants of the robust controller (eq. 45–47).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustLaw<T> {
    /// k̲: designer's lower bound on the torque constants (k₁ of eq. 10).
    pub k_lower: T,
    pub eps_l: T,
    pub eps_e: T,
    pub rho_l: RhoL<T>,
    /// ρ_E = ζE0 + ζE1‖z‖ + ζE2‖z‖², z = (e, ė, η).
    pub rho_e: [T; 3],
}

/// The bounding function ρ_L ≥ ‖w_L‖ (eq. 47).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RhoL<T> {
    /// Measurement-based bound from box constants (model.md §5 form `box`).
    Box(RhoLBox<T>),
    /// ζ0 + ζ1‖(e,ė)‖ + ζ2‖(e,ė)‖² (eq. 60).
    Poly([T; 3]),
}

/// Constants of the `box` form of ρ_L, valid over the whole design box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RhoLBox<T> {
    /// m̄ ≥ λ_max M(q) [kg·m²].
    pub m_bar: T,
    /// c̄: ‖Vm(q,q̇)‖ ≤ c̄‖q̇‖.
    pub c_bar: T,
    /// ḡ ≥ ‖G(q)‖ [N·m].
    pub g_bar: T,
    /// f̄ ≥ viscous coefficients.
    pub f_bar: T,
    /// f̄_s ≥ ‖Coulomb levels‖.
    pub fs_bar: T,
    /// t̄_L ≥ ‖T_L(t)‖.
    pub tl_bar: T,
}

impl<T: Real> RhoL<T> {
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U) -> RhoL<U> {
        match self {
            RhoL::Box(b) => RhoL::Box(RhoLBox {
                m_bar: f(b.m_bar),
                c_bar: f(b.c_bar),
                g_bar: f(b.g_bar),
                f_bar: f(b.f_bar),
                fs_bar: f(b.fs_bar),
                tl_bar: f(b.tl_bar),
            }),
            RhoL::Poly(z) => RhoL::Poly(z.map(f)),
        }
    }
}

/// A controller as it runs on one arm: gains, law, and the desired trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct Controller<T> {
    /// α of r = ė + αe (eq. 15).
    pub alpha: T,
    pub k_l: T,
    pub k_e: T,
    pub law: Law<T>,
    /// q_d(t) (eq. 65 in the paper: sin t on both joints).
    pub trajectory: JointSines<T>,
    /// 1/v_s of the smooth Coulomb friction, shared by plant and model.
    pub inv_vs: T,
}

impl<T: Real> Controller<T> {
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> Controller<U> {
        Controller {
            alpha: f(self.alpha),
            k_l: f(self.k_l),
            k_e: f(self.k_e),
            law: match &self.law {
                Law::Corrective { model, model_torque_disturbance, model_voltage_disturbance } => Law::Corrective {
                    model: model.map(f),
                    model_torque_disturbance: model_torque_disturbance.map(f),
                    model_voltage_disturbance: model_voltage_disturbance.map(f),
                },
                Law::Robust(r) => Law::Robust(RobustLaw {
                    k_lower: f(r.k_lower),
                    eps_l: f(r.eps_l),
                    eps_e: f(r.eps_e),
                    rho_l: r.rho_l.map(f),
                    rho_e: r.rho_e.map(f),
                }),
            },
            trajectory: self.trajectory.map(f),
            inv_vs: f(self.inv_vs),
        }
    }

    pub fn is_robust(&self) -> bool {
        matches!(self.law, Law::Robust(_))
    }
}

/// Desired trajectory and tracking errors at one instant (eq. 14, 15).
#[derive(Clone, Copy, Debug)]
pub struct Tracking<S> {
    pub q_des: V2<S>,
    pub qd_des: V2<S>,
    pub qdd_des: V2<S>,
    /// e = q_d − q
    pub e: V2<S>,
    /// ė = q̇_d − q̇
    pub edot: V2<S>,
    /// r = ė + αe
    pub r: V2<S>,
}

#[inline(always)]
pub fn tracking<T: Real, S: Real>(
    trajectory: &JointSines<T>,
    alpha: S,
    t: S,
    q: V2<S>,
    qd: V2<S>,
    lift: impl Fn(T) -> S + Copy,
) -> Tracking<S> {
    let [q_des, qd_des, qdd_des] = trajectory.eval(t, lift);
    let e = q_des - q;
    let edot = qd_des - qd;
    Tracking { q_des, qd_des, qdd_des, e, edot, r: edot + e.scale(alpha) }
}

/// ρ_L (model.md §5).
#[inline(always)]
pub fn rho_l<S: Real>(rho: &RhoL<S>, alpha: S, tr: &Tracking<S>, qd: V2<S>) -> S {
    match rho {
        RhoL::Box(b) => {
            let qd_norm = qd.norm();
            b.m_bar * (tr.qdd_des.norm() + alpha * tr.edot.norm())
                + b.c_bar * qd_norm * (tr.qd_des + tr.e.scale(alpha)).norm()
                + b.g_bar
                + b.f_bar * qd_norm
                + b.fs_bar
                + b.tl_bar
        }
        RhoL::Poly(z) => {
            let s = (tr.e.norm_squared() + tr.edot.norm_squared()).norm_sqrt();
            z[0] + z[1] * s + z[2] * s * s
        }
    }
}

/// ρ_E = ζE0 + ζE1‖z‖ + ζE2‖z‖², z = (e, ė, η) (model.md §5).
#[inline(always)]
pub fn rho_e<S: Real>(zeta: &[S; 3], tr: &Tracking<S>, eta: V2<S>) -> S {
    let s = (tr.e.norm_squared() + tr.edot.norm_squared() + eta.norm_squared()).norm_sqrt();
    zeta[0] + zeta[1] * s + zeta[2] * s * s
}

/// The robust auxiliary term v = x ρ² / (‖x‖ρ + ε) (eq. 46).
#[inline(always)]
pub fn robust_term<S: Real>(x: V2<S>, rho: S, eps: S) -> V2<S> {
    x.scale(rho * rho / (x.norm() * rho + eps))
}

/// u_L = (k_L r + v_L)/k̲ (eq. 45); returns (u_L, ρ_L).
#[inline(always)]
pub fn fictitious_current_robust<S: Real>(law: &RobustLaw<S>, alpha: S, k_l: S, tr: &Tracking<S>, qd: V2<S>) -> (V2<S>, S) {
    let rho = rho_l(&law.rho_l, alpha, tr, qd);
    let v_l = robust_term(tr.r, rho, law.eps_l);
    ((tr.r.scale(k_l) + v_l).scale(S::one() / law.k_lower), rho)
}

/// ŵ_L of model.md §4 with the model parameters.
#[inline(always)]
pub fn model_w_l<S: Real>(model: &ArmParams<S>, inv_vs: S, alpha: S, tr: &Tracking<S>, q: V2<S>, qd: V2<S>, t_l: V2<S>) -> V2<S> {
    let trig = Trig::of(q);
    model_w_l_trig(model, inv_vs, alpha, tr, &trig, &mass_matrix_at_cos(model, trig.c2), qd, t_l)
}

/// [`model_w_l`] with the configuration's [`Trig`] and M given.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn model_w_l_trig<S: Real>(
    model: &ArmParams<S>,
    inv_vs: S,
    alpha: S,
    tr: &Tracking<S>,
    trig: &Trig<S>,
    m: &M2<S>,
    qd: V2<S>,
    t_l: V2<S>,
) -> V2<S> {
    m.mul_vec(tr.qdd_des + tr.edot.scale(alpha))
        + coriolis_matrix_trig(model, trig, qd).mul_vec(tr.qd_des + tr.e.scale(alpha))
        + gravity_trig(model, trig)
        + friction(model, qd, inv_vs)
        + t_l
}

/// u_L = K̂⁻¹(k_L r + ŵ_L) (eq. 23).
// The WGSL twin reads the gains from its globals; here they are arguments.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn fictitious_current_corrective<S: Real>(
    model: &ArmParams<S>,
    inv_vs: S,
    alpha: S,
    k_l: S,
    tr: &Tracking<S>,
    q: V2<S>,
    qd: V2<S>,
    t_l: V2<S>,
) -> V2<S> {
    (tr.r.scale(k_l) + model_w_l(model, inv_vs, alpha, tr, q, qd, t_l)).div_elem(model.torque_constant())
}

/// u_L(t, q, q̇) of either law and its exact time derivative along
/// (1, q̇, `qdd`), by evaluating u_L on dual numbers. Returns
/// (tracking, u_L, u̇_L, ρ_L); ρ_L is 0 for the corrective law.
#[inline(always)]
pub fn fictitious_current_with_rate<T: Real>(c: &Controller<T>, t: T, x: &State<T>, qdd: V2<T>) -> (Tracking<T>, V2<T>, V2<T>, T) {
    let lift = Dual::constant;
    let td = Dual::new(t, T::one());
    let q = V2::new(Dual::new(x.q.x, x.qd.x), Dual::new(x.q.y, x.qd.y));
    let qd = V2::new(Dual::new(x.qd.x, qdd.x), Dual::new(x.qd.y, qdd.y));
    let alpha = lift(c.alpha);
    let tr = tracking(&c.trajectory, alpha, td, q, qd, lift);
    let (u, rho) = match &c.law {
        Law::Corrective { model, model_torque_disturbance, .. } => {
            let model = model.map(lift);
            let t_l = model_torque_disturbance.value(td, lift);
            (fictitious_current_corrective(&model, lift(c.inv_vs), alpha, lift(c.k_l), &tr, q, qd, t_l), Dual::constant(T::zero()))
        }
        Law::Robust(law) => {
            let law = RobustLaw {
                k_lower: lift(law.k_lower),
                eps_l: lift(law.eps_l),
                eps_e: lift(law.eps_e),
                rho_l: law.rho_l.map(lift),
                rho_e: law.rho_e.map(lift),
            };
            fictitious_current_robust(&law, alpha, lift(c.k_l), &tr, qd)
        }
    };
    let primal = Tracking {
        q_des: tr.q_des.map(|d| d.re),
        qd_des: tr.qd_des.map(|d| d.re),
        qdd_des: tr.qdd_des.map(|d| d.re),
        e: tr.e.map(|d| d.re),
        edot: tr.edot.map(|d| d.re),
        r: tr.r.map(|d| d.re),
    };
    (primal, u.map(|d| d.re), u.map(|d| d.eps), rho.re)
}

/// u_L(t, q, q̇) of either law, plainly: the primal part of
/// [`fictitious_current_with_rate`], bit for bit (a dual number's value is
/// computed by the plain operations). Returns (tracking, u_L, ρ_L); ρ_L is
/// 0 for the corrective law.
#[inline(always)]
pub fn fictitious_current<T: Real>(c: &Controller<T>, t: T, x: &State<T>) -> (Tracking<T>, V2<T>, T) {
    let id = |v: T| v;
    let tr = tracking(&c.trajectory, c.alpha, t, x.q, x.qd, id);
    match &c.law {
        Law::Corrective { model, model_torque_disturbance, .. } => {
            let t_l = model_torque_disturbance.value(t, id);
            (tr, fictitious_current_corrective(model, c.inv_vs, c.alpha, c.k_l, &tr, x.q, x.qd, t_l), T::zero())
        }
        Law::Robust(law) => {
            let (u_l, rho) = fictitious_current_robust(law, c.alpha, c.k_l, &tr, x.qd);
            (tr, u_l, rho)
        }
    }
}

/// Robust terminal voltages u_E = k_E η + v_E (eq. 45–46).
#[inline(always)]
pub fn control_robust<T: Real>(c: &Controller<T>, law: &RobustLaw<T>, t: T, x: &State<T>) -> V2<T> {
    let id = |v: T| v;
    let tr = tracking(&c.trajectory, c.alpha, t, x.q, x.qd, id);
    let (u_l, _) = fictitious_current_robust(law, c.alpha, c.k_l, &tr, x.qd);
    let eta = u_l - x.i;
    let rho = rho_e(&law.rho_e, &tr, eta);
    eta.scale(c.k_e) + robust_term(eta, rho, law.eps_e)
}

/// Exact-model terminal voltages u_E = k_E η + ŵ_E (eq. 23, 38–40):
/// ŵ_E = L̂ u̇_L + R̂ I + K̂ q̇ + T̂_E + K̂ r, with u̇_L along the model's q̈̂.
#[inline(always)]
pub fn control_corrective<T: Real>(
    c: &Controller<T>,
    model: &ArmParams<T>,
    model_torque_disturbance: &JointSines<T>,
    model_voltage_disturbance: &JointSines<T>,
    t: T,
    x: &State<T>,
) -> V2<T> {
    let id = |v: T| v;
    let t_l = model_torque_disturbance.value(t, id);
    let qdd_model = link_acceleration(model, c.inv_vs, x.q, x.qd, x.i, t_l);
    let (tr, u_l, u_l_rate, _) = fictitious_current_with_rate(c, t, x, qdd_model);
    let eta = u_l - x.i;
    let w_e = model.inductance().mul_elem(u_l_rate)
        + model.resistance().mul_elem(x.i)
        + model.torque_constant().mul_elem(x.qd)
        + model_voltage_disturbance.value(t, id)
        + model.torque_constant().mul_elem(tr.r);
    eta.scale(c.k_e) + w_e
}

/// Terminal voltages of either law.
#[inline(always)]
pub fn control<T: Real>(c: &Controller<T>, t: T, x: &State<T>) -> V2<T> {
    match &c.law {
        Law::Robust(law) => control_robust(c, law, t, x),
        Law::Corrective { model, model_torque_disturbance, model_voltage_disturbance } => {
            control_corrective(c, model, model_torque_disturbance, model_voltage_disturbance, t, x)
        }
    }
}

/// What is observed at one instant (model.md §6); the bounding quantities are
/// NaN for the corrective controller, which has no ρ.
#[derive(Clone, Copy, Debug)]
pub struct Observation<T> {
    pub tracking: Tracking<T>,
    pub u_l: V2<T>,
    pub eta: V2<T>,
    pub u_e: V2<T>,
    pub rho_l: T,
    pub rho_e: T,
    pub w_l_norm: T,
    pub w_e_norm: T,
    /// The Lyapunov function V = ½ rᵀ M(q) r + ½ ηᵀ L η with the true M and
    /// L (eq. 31); NaN for the corrective controller.
    pub lyapunov: T,
    /// ‖x‖² = ‖r‖² + ‖η‖² (x of eq. 26).
    pub x_norm_squared: T,
}

/// Observation at (t, x) with the true parameters `p` (model.md §6): w_L of
/// eq. (17), w_E of eq. (22) with u̇_L along the true q̈.
#[inline(always)]
pub fn monitor<T: Real>(c: &Controller<T>, p: &ArmParams<T>, dist: &Disturbance<T>, t: T, x: &State<T>, u_e: V2<T>) -> Observation<T> {
    let id = |v: T| v;
    match &c.law {
        Law::Corrective { .. } => {
            // No ρ to hold w_L, w_E against, so no rate of u_L is needed.
            let (tr, u_l, _) = fictitious_current(c, t, x);
            let nan = T::from_f64(f64::NAN);
            let eta = u_l - x.i;
            let x_norm_squared = tr.r.norm_squared() + eta.norm_squared();
            Observation { tracking: tr, u_l, eta, u_e, rho_l: nan, rho_e: nan, w_l_norm: nan, w_e_norm: nan, lyapunov: nan, x_norm_squared }
        }
        Law::Robust(law) => {
            let t_l = dist.torque.value(t, id);
            // One evaluation of q's trigonometry and of M for q̈, w_L and V.
            let trig = Trig::of(x.q);
            let m = mass_matrix_at_cos(p, trig.c2);
            let qdd = link_acceleration_trig(p, c.inv_vs, &trig, &m, x.qd, x.i, t_l);
            let (tr, u_l, u_l_rate, rho_l) = fictitious_current_with_rate(c, t, x, qdd);
            let eta = u_l - x.i;
            let rho_e = rho_e(&law.rho_e, &tr, eta);
            let w_l = model_w_l_trig(p, c.inv_vs, c.alpha, &tr, &trig, &m, x.qd, t_l);
            let w_e = p.inductance().mul_elem(u_l_rate)
                + p.resistance().mul_elem(x.i)
                + p.torque_constant().mul_elem(x.qd)
                + dist.voltage.value(t, id)
                + p.torque_constant().mul_elem(tr.r);
            let half = T::from_f64(0.5);
            let lyapunov = half * tr.r.dot(m.mul_vec(tr.r)) + half * eta.dot(p.inductance().mul_elem(eta));
            let x_norm_squared = tr.r.norm_squared() + eta.norm_squared();
            Observation { tracking: tr, u_l, eta, u_e, rho_l, rho_e, w_l_norm: w_l.norm(), w_e_norm: w_e.norm(), lyapunov, x_norm_squared }
        }
    }
}
