//! The two controllers of the paper: the corrective tracking controller with
//! exact model knowledge (§2, eq. 23, 38–41; model.md §4) and the corrective
//! robust tracking controller (§3, eq. 45–47; model.md §5), and the monitoring of
//! the bounding condition along a trajectory (model.md §6).
//!
//! The closed loop's state is in error coordinates ([`ErrorState`]), and
//! what it needs of time comes in [`Signals`], evaluated once per stage time.
//!
//! Twins in `shaders/control.wgsl`: `ErrorState`, `Signals`, `Reference`,
//! `tracking_dual` (of [`tracking`] on duals), `rho_l`, `rho_e`,
//! `fictitious_current_robust`, `fictitious_current_corrective`,
//! `control_robust` (plain, for the RK4 stages), `corrective_terms`,
//! `monitor`.

use super::drive::Drive;
use crate::numeric::{Dual, JointMatrix, JointVector, Real};
use crate::plant::{ArmKind, ArmModel, JointSines, PaperArm, Reference, State};

/// Which control law, with its law-specific constants.
#[derive(Clone, Debug)]
pub enum Law<T: Real, K: ArmKind = PaperArm> {
    /// Exact-model form: the controller's parameter set p̂ and its model of the
    /// disturbances T̂_L, T̂_E (zero when it does not know them).
    Corrective {
        /// p̂, the controller's parameter set (M̂, V̂m, Ĝ, F̂, L̂, R̂, K̂ of eq. 23, 38–41).
        model: K::Params<T>,
        /// T̂_L(t), the modelled torque disturbance in ŵ_L.
        model_torque_disturbance: JointSines<T, K>,
        /// T̂_E(t), the modelled voltage disturbance in ŵ_E.
        model_voltage_disturbance: JointSines<T, K>,
    },
    /// Robust form (eq. 45–46).
    Robust(RobustLaw<T>),
}

impl<T: Real + PartialEq, K: ArmKind> PartialEq for Law<T, K>
where
    K::Params<T>: PartialEq,
{
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (
                Law::Corrective { model: a, model_torque_disturbance: ta, model_voltage_disturbance: va },
                Law::Corrective { model: b, model_torque_disturbance: tb, model_voltage_disturbance: vb },
            ) => a == b && ta == tb && va == vb,
            (Law::Robust(a), Law::Robust(b)) => a == b,
            _ => false,
        }
    }
}

/// Constants of the robust controller (eq. 45–47).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustLaw<T> {
    /// 1/k̲, k̲ the designer's lower bound on the torque constants (k₁ of
    /// eq. 10): stored inverted, so that eq. (45) multiplies.
    pub inv_k_lower: T,
    pub eps_l: T,
    pub eps_e: T,
    pub rho_l: RhoL<T>,
    /// ρ_E = ζE0 + ζE1‖z‖ + ζE2‖z‖², z = (e, ė, η).
    pub rho_e: [T; 3],
    /// ζE1 = ζE2 = 0 (for a lane group: on every lane): ρ_E is the constant
    /// ζE0, and ‖z‖ is not computed (a specialization that changes no bit).
    pub rho_e_constant: bool,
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
    // Inlined: the monitoring lifts the law to dual numbers at every step.
    #[inline(always)]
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
            RhoL::Poly(z) => RhoL::Poly([f(z[0]), f(z[1]), f(z[2])]),
        }
    }
}

/// A controller as it runs on one arm: gains, law, and the desired trajectory.
#[derive(Clone, Debug)]
pub struct Controller<T: Real, K: ArmKind = PaperArm> {
    /// α of r = ė + αe (eq. 15).
    pub alpha: T,
    /// k_L, the link subsystem's gain on r in u_L (eq. 23, 45).
    pub k_l: T,
    /// k_E, the electrical subsystem's gain on η in u_E (eq. 38–41, 46).
    pub k_e: T,
    /// The control law and its constants.
    pub law: Law<T, K>,
    /// q_d(t) (eq. 65 in the paper: sin t on both joints). The sweep's, not
    /// an arm's: kept in f64 in every precision, evaluated once per stage
    /// time for a whole lane group or dispatch ([`Signals`]).
    pub trajectory: JointSines<f64, K>,
    /// 1/v_s of the smooth Coulomb friction, shared by plant and model.
    pub inv_vs: T,
    /// Whether a Coulomb level of the true arm or of the model is non-zero
    /// (for a lane group: of any of its arms). Without one, the friction's
    /// tanh terms are skipped: a specialization that changes no result.
    pub coulomb: bool,
    /// The drive between the law and the motor (model.md §14); None for
    /// the ideal loop of the paper: the law at every RK4 stage, exact
    /// measurements, no limits.
    pub drive: Option<Drive<T, K>>,
}

impl<T: Real + PartialEq, K: ArmKind> PartialEq for Controller<T, K>
where
    K::Params<T>: PartialEq,
    K::V<T>: PartialEq,
{
    fn eq(&self, o: &Self) -> bool {
        self.alpha == o.alpha
            && self.k_l == o.k_l
            && self.k_e == o.k_e
            && self.law == o.law
            && self.trajectory == o.trajectory
            && self.inv_vs == o.inv_vs
            && self.coulomb == o.coulomb
            && self.drive == o.drive
    }
}

impl<T: Real, K: ArmKind> Controller<T, K> {
    /// The same controller with every scalar converted by `f` (a change of precision); the trajectory stays f64.
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> Controller<U, K> {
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
                    inv_k_lower: f(r.inv_k_lower),
                    eps_l: f(r.eps_l),
                    eps_e: f(r.eps_e),
                    rho_l: r.rho_l.map(f),
                    rho_e: r.rho_e.map(f),
                    rho_e_constant: r.rho_e_constant,
                }),
            },
            trajectory: self.trajectory,
            inv_vs: f(self.inv_vs),
            coulomb: self.coulomb,
            drive: self.drive.map(|d| d.map(f)),
        }
    }

    /// Whether the law is the robust one (eq. 45–46).
    pub fn is_robust(&self) -> bool {
        matches!(self.law, Law::Robust(_))
    }

    /// 1/v_s where the run has Coulomb friction, None where it has none
    /// (see [`crate::plant::ArmModel::friction`]).
    #[inline(always)]
    pub fn friction_smoothing(&self) -> Option<T> {
        self.coulomb.then_some(self.inv_vs)
    }
}

/// The state the closed loop integrates, in tracking-error coordinates:
/// x = (e, ė, I) with e = q_d − q, ė = q̇_d − q̇ (model.md §8). The small
/// quantities that every statistic is made of are the state itself, not
/// differences of nearly equal angles, so f32 keeps their digits; q and q̇
/// are formed as q_d − e where the plant and the model need them.
#[derive(Clone, Copy, Debug)]
pub struct ErrorState<T: Real, K: ArmKind = PaperArm> {
    /// e \[rad\]
    pub e: K::V<T>,
    /// ė [rad/s]
    pub edot: K::V<T>,
    /// Armature currents I \[A\].
    pub i: K::V<T>,
}

impl<T: Real + PartialEq, K: ArmKind> PartialEq for ErrorState<T, K>
where
    K::V<T>: PartialEq,
{
    fn eq(&self, o: &Self) -> bool {
        self.e == o.e && self.edot == o.edot && self.i == o.i
    }
}

impl<T: Real, K: ArmKind> ErrorState<T, K> {
    /// self + h·d, component by component (an RK4 stage, model.md §8).
    #[inline(always)]
    pub fn axpy(&self, h: T, d: &ErrorState<T, K>) -> ErrorState<T, K> {
        ErrorState { e: self.e + d.e.scale(h), edot: self.edot + d.edot.scale(h), i: self.i + d.i.scale(h) }
    }
    /// (e1 … en, ė1 … ėn, I1 … In) over the kind's entries: the state as
    /// a flat array.
    pub fn to_array(&self) -> K::Each<[T; 3]> {
        K::each(
            #[inline(always)]
            |j| [self.e.get(j), self.edot.get(j), self.i.get(j)],
        )
    }
    /// The arm's physical state q = q_d − e, q̇ = q̇_d − ė.
    #[inline(always)]
    pub fn physical(&self, reference: &Reference<T, K>) -> State<T, K> {
        State { q: reference.q - self.e, qd: reference.qd - self.edot, i: self.i }
    }
    /// The error state of a physical state.
    pub fn of(x: &State<T, K>, reference: &Reference<T, K>) -> ErrorState<T, K> {
        ErrorState { e: reference.q - x.q, edot: reference.qd - x.qd, i: x.i }
    }
}

/// What the closed loop needs of time at one instant: t, the desired
/// trajectory there and the arm's true disturbances there. The engine
/// evaluates them once per distinct stage time (t_k + dt/2 and t_k + dt;
/// t_k's are the previous step's end), not once per stage.
#[derive(Clone, Copy, Debug)]
pub struct Signals<T: Real, K: ArmKind = PaperArm> {
    /// The instant t \[s\].
    pub t: T,
    /// q_d and its derivatives at t.
    pub reference: Reference<T, K>,
    /// T_L(t)
    pub torque: K::V<T>,
    /// T_E(t)
    pub voltage: K::V<T>,
}

/// Desired trajectory and tracking errors at one instant (eq. 14, 15).
#[derive(Clone, Copy, Debug)]
pub struct Tracking<S: Real, K: ArmKind = PaperArm> {
    /// q_d(t) \[rad\]
    pub q_des: K::V<S>,
    /// q̇_d(t) [rad/s]
    pub qd_des: K::V<S>,
    /// q̈_d(t) [rad/s²]
    pub qdd_des: K::V<S>,
    /// ‖q̈_d‖, shared by every arm (computed with the trajectory).
    pub qdd_des_norm: S,
    /// e = q_d − q
    pub e: K::V<S>,
    /// ė = q̇_d − q̇
    pub edot: K::V<S>,
    /// r = ė + αe
    pub r: K::V<S>,
}

/// The tracking errors (eq. 14, 15) of a state in error coordinates.
#[inline(always)]
pub fn tracking<S: Real, K: ArmKind>(reference: &Reference<S, K>, alpha: S, e: K::V<S>, edot: K::V<S>) -> Tracking<S, K> {
    Tracking {
        q_des: reference.q,
        qd_des: reference.qd,
        qdd_des: reference.qdd,
        qdd_des_norm: reference.qdd_norm,
        e,
        edot,
        r: edot + e.scale(alpha),
    }
}

/// ρ_L (model.md §5); `qd` the link velocities q̇.
#[inline(always)]
pub(crate) fn rho_l<S: Real, K: ArmKind>(rho: &RhoL<S>, alpha: S, tr: &Tracking<S, K>, qd: K::V<S>) -> S {
    match rho {
        RhoL::Box(b) => {
            let qd_norm = qd.norm();
            b.m_bar * (tr.qdd_des_norm + alpha * tr.edot.norm())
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

/// ρ_E = ζE0 + ζE1‖z‖ + ζE2‖z‖², z = (e, ė, η) (model.md §5); `constant`
/// when ζE1 = ζE2 = 0, where the sum is ζE0 exactly.
#[inline(always)]
pub(crate) fn rho_e<S: Real, K: ArmKind>(zeta: &[S; 3], constant: bool, tr: &Tracking<S, K>, eta: K::V<S>) -> S {
    if constant {
        return zeta[0];
    }
    let s = (tr.e.norm_squared() + tr.edot.norm_squared() + eta.norm_squared()).norm_sqrt();
    zeta[0] + zeta[1] * s + zeta[2] * s * s
}

/// The robust auxiliary term v = x ρ² / (‖x‖ρ + ε) (eq. 46).
#[inline(always)]
pub(crate) fn robust_term<S: Real, V: JointVector<S>>(x: V, rho: S, eps: S) -> V {
    x.scale(rho * rho / (x.norm() * rho + eps))
}

/// u_L = (k_L r + v_L)/k̲ (eq. 45); returns (u_L, ρ_L).
#[inline(always)]
pub(crate) fn fictitious_current_robust<S: Real, K: ArmKind>(
    law: &RobustLaw<S>,
    alpha: S,
    k_l: S,
    tr: &Tracking<S, K>,
    qd: K::V<S>,
) -> (K::V<S>, S) {
    let rho = rho_l(&law.rho_l, alpha, tr, qd);
    let v_l = robust_term(tr.r, rho, law.eps_l);
    ((tr.r.scale(k_l) + v_l).scale(law.inv_k_lower), rho)
}

/// u_E = k_E η + v_E (eq. 45–46) from the tracking errors and η; returns
/// (u_E, ρ_E).
#[inline(always)]
pub(crate) fn robust_voltage<S: Real, K: ArmKind>(law: &RobustLaw<S>, k_e: S, tr: &Tracking<S, K>, eta: K::V<S>) -> (K::V<S>, S) {
    let rho = rho_e(&law.rho_e, law.rho_e_constant, tr, eta);
    (eta.scale(k_e) + robust_term(eta, rho, law.eps_e), rho)
}

/// ŵ_L of model.md §4 with the model parameters: M̂(q̈_d + αė) +
/// V̂m(q, q̇)(q̇_d + αe) + Ĝ + F̂ + T̂_L, with M̂ and the configuration given.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn model_w_l_at<S: Real, K: ArmKind>(
    model: &K::Params<S>,
    inv_vs: Option<S>,
    alpha: S,
    tr: &Tracking<S, K>,
    at: &<K::Params<S> as ArmModel<S, K>>::Configuration,
    m: &K::M<S>,
    qd: K::V<S>,
    t_l: K::V<S>,
) -> K::V<S> {
    model.inertial_torque(at, m, qd, tr.qd_des + tr.e.scale(alpha), tr.qdd_des + tr.edot.scale(alpha)) + model.friction(qd, inv_vs) + t_l
}

/// u_L = K̂⁻¹(k_L r + ŵ_L) (eq. 23).
// The WGSL twin reads the gains from its globals; here they are arguments.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn fictitious_current_corrective<S: Real, K: ArmKind>(
    model: &K::Params<S>,
    inv_vs: Option<S>,
    alpha: S,
    k_l: S,
    tr: &Tracking<S, K>,
    q: K::V<S>,
    qd: K::V<S>,
    t_l: K::V<S>,
) -> K::V<S> {
    let at = model.configuration(q);
    let m = model.mass_matrix(&at);
    (tr.r.scale(k_l) + model_w_l_at::<S, K>(model, inv_vs, alpha, tr, &at, &m, qd, t_l)).div_elem(model.torque_constant())
}

/// (tracking, u_L, u̇_L, ρ_L) of [`fictitious_current_with_rate`].
pub type TrackingWithRate<T, K> = (Tracking<T, K>, <K as ArmKind>::V<T>, <K as ArmKind>::V<T>, T);

/// u_L of either law and its exact time derivative along the motion with
/// link acceleration `qdd`, by evaluating u_L on dual numbers: e carries ė,
/// ė carries q̈_d − q̈, and q_d, q̇_d, q̈_d carry their next derivative.
/// Returns (tracking, u_L, u̇_L, ρ_L); ρ_L is 0 for the corrective law.
#[inline(always)]
pub fn fictitious_current_with_rate<T: Real, K: ArmKind>(
    c: &Controller<T, K>,
    s: &Signals<T, K>,
    x: &ErrorState<T, K>,
    qdd: K::V<T>,
) -> TrackingWithRate<T, K> {
    let lift = Dual::constant;
    let dual = |a: K::V<T>, b: K::V<T>| {
        K::V::<Dual<T>>::from_fn(
            #[inline(always)]
            |j| Dual::new(a.get(j), b.get(j)),
        )
    };
    let r = &s.reference;
    let reference = Reference {
        q: dual(r.q, r.qd),
        qd: dual(r.qd, r.qdd),
        qdd: dual(r.qdd, r.qddd),
        qddd: K::V::<Dual<T>>::zero(),
        qdd_norm: Dual::new(r.qdd_norm, r.qdd_norm_rate),
        qdd_norm_rate: Dual::constant(T::zero()),
        // (The dual evaluation forms no trigonometry from the reference.)
        sin_q: K::map(r.sin_q, Dual::constant),
        cos_q: K::map(r.cos_q, Dual::constant),
    };
    let e = dual(x.e, x.edot);
    let edot = dual(x.edot, r.qdd - qdd);
    let alpha = lift(c.alpha);
    let tr = tracking(&reference, alpha, e, edot);
    let qd = reference.qd - edot;
    let (u, rho) = match &c.law {
        Law::Corrective { model, model_torque_disturbance, .. } => {
            let model = model.map(lift);
            let td = Dual::new(s.t, T::one());
            let t_l = model_torque_disturbance.value(td, lift);
            let q = reference.q - e;
            let inv_vs = c.friction_smoothing().map(lift);
            (fictitious_current_corrective::<Dual<T>, K>(&model, inv_vs, alpha, lift(c.k_l), &tr, q, qd, t_l), Dual::constant(T::zero()))
        }
        Law::Robust(law) => {
            let law = RobustLaw {
                inv_k_lower: lift(law.inv_k_lower),
                eps_l: lift(law.eps_l),
                eps_e: lift(law.eps_e),
                rho_l: law.rho_l.map(lift),
                rho_e: [lift(law.rho_e[0]), lift(law.rho_e[1]), lift(law.rho_e[2])],
                rho_e_constant: law.rho_e_constant,
            };
            fictitious_current_robust(&law, alpha, lift(c.k_l), &tr, qd)
        }
    };
    let re = |v: K::V<Dual<T>>| K::map(v, |d| d.re);
    let primal = Tracking {
        q_des: re(tr.q_des),
        qd_des: re(tr.qd_des),
        qdd_des: re(tr.qdd_des),
        qdd_des_norm: tr.qdd_des_norm.re,
        e: re(tr.e),
        edot: re(tr.edot),
        r: re(tr.r),
    };
    (primal, re(u), K::map(u, |d| d.eps), rho.re)
}

/// u_L of either law, plainly: the primal part of
/// [`fictitious_current_with_rate`], bit for bit (a dual number's value is
/// computed by the plain operations). Returns (tracking, u_L, ρ_L); ρ_L is
/// 0 for the corrective law.
#[inline(always)]
pub(crate) fn fictitious_current<T: Real, K: ArmKind>(
    c: &Controller<T, K>,
    s: &Signals<T, K>,
    x: &ErrorState<T, K>,
) -> (Tracking<T, K>, K::V<T>, T) {
    let tr = tracking(&s.reference, c.alpha, x.e, x.edot);
    let qd = s.reference.qd - x.edot;
    match &c.law {
        Law::Corrective { model, model_torque_disturbance, .. } => {
            let t_l = model_torque_disturbance.value(s.t, |v| v);
            let q = s.reference.q - x.e;
            (tr, fictitious_current_corrective::<T, K>(model, c.friction_smoothing(), c.alpha, c.k_l, &tr, q, qd, t_l), T::zero())
        }
        Law::Robust(law) => {
            let (u_l, rho) = fictitious_current_robust(law, c.alpha, c.k_l, &tr, qd);
            (tr, u_l, rho)
        }
    }
}

/// Robust terminal voltages u_E = k_E η + v_E (eq. 45–46).
#[inline(always)]
pub(crate) fn control_robust<T: Real, K: ArmKind>(
    c: &Controller<T, K>,
    law: &RobustLaw<T>,
    s: &Signals<T, K>,
    x: &ErrorState<T, K>,
) -> K::V<T> {
    let tr = tracking(&s.reference, c.alpha, x.e, x.edot);
    let (u_l, _) = fictitious_current_robust(law, c.alpha, c.k_l, &tr, s.reference.qd - x.edot);
    robust_voltage(law, c.k_e, &tr, u_l - x.i).0
}

/// The exact-model law's (tracking, u_L, u_E) (eq. 23, 38–40):
/// u_E = k_E η + ŵ_E, ŵ_E = L̂ u̇_L + R̂ I + K̂ q̇ + T̂_E + K̂ r, with u̇_L
/// along the model's q̈̂.
#[inline(always)]
fn corrective_terms<T: Real, K: ArmKind>(
    c: &Controller<T, K>,
    model: &K::Params<T>,
    model_torque_disturbance: &JointSines<T, K>,
    model_voltage_disturbance: &JointSines<T, K>,
    s: &Signals<T, K>,
    x: &ErrorState<T, K>,
) -> (Tracking<T, K>, K::V<T>, K::V<T>) {
    let id = |v: T| v;
    let t_l = model_torque_disturbance.value(s.t, id);
    let phys = x.physical(&s.reference);
    let at = model.configuration(phys.q);
    let qdd_model = model.link_acceleration(c.friction_smoothing(), &at, &model.mass_matrix(&at), phys.qd, x.i, t_l);
    let (tr, u_l, u_l_rate, _) = fictitious_current_with_rate(c, s, x, qdd_model);
    let eta = u_l - x.i;
    let w_e = electrical_term::<T, K>(model, u_l_rate, x.i, phys.qd, model_voltage_disturbance.value(s.t, id), tr.r);
    (tr, u_l, eta.scale(c.k_e) + w_e)
}

/// L u̇_L + R I + K q̇ + T_E + K r with the parameters `p`: w_E of eq. (22)
/// with the true ones, ŵ_E of eq. (38–40) with the model's.
#[inline(always)]
fn electrical_term<T: Real, K: ArmKind>(
    p: &K::Params<T>,
    u_l_rate: K::V<T>,
    current: K::V<T>,
    qd: K::V<T>,
    t_e: K::V<T>,
    r: K::V<T>,
) -> K::V<T> {
    p.inductance().mul_elem(u_l_rate)
        + p.resistance().mul_elem(current)
        + p.torque_constant().mul_elem(qd)
        + t_e
        + p.torque_constant().mul_elem(r)
}

/// Exact-model terminal voltages u_E = k_E η + ŵ_E (eq. 23, 38–40).
#[inline(always)]
pub(crate) fn control_corrective<T: Real, K: ArmKind>(
    c: &Controller<T, K>,
    model: &K::Params<T>,
    model_torque_disturbance: &JointSines<T, K>,
    model_voltage_disturbance: &JointSines<T, K>,
    s: &Signals<T, K>,
    x: &ErrorState<T, K>,
) -> K::V<T> {
    corrective_terms(c, model, model_torque_disturbance, model_voltage_disturbance, s, x).2
}

/// Terminal voltages of either law.
#[inline(always)]
pub fn control<T: Real, K: ArmKind>(c: &Controller<T, K>, s: &Signals<T, K>, x: &ErrorState<T, K>) -> K::V<T> {
    match &c.law {
        Law::Robust(law) => control_robust(c, law, s, x),
        Law::Corrective { model, model_torque_disturbance, model_voltage_disturbance } => {
            control_corrective(c, model, model_torque_disturbance, model_voltage_disturbance, s, x)
        }
    }
}
/// What is observed at one instant (model.md §6); the bounding quantities are
/// NaN for the corrective controller, which has no ρ.
#[derive(Clone, Copy, Debug)]
pub struct Observation<T: Real, K: ArmKind = PaperArm> {
    pub tracking: Tracking<T, K>,
    pub u_l: K::V<T>,
    pub eta: K::V<T>,
    /// The voltage applied at this instant: [`control`]'s u_E bit for bit
    /// in the ideal loop, the drive's held and limited output with a drive.
    pub u_e: K::V<T>,
    /// The applied u_E minus the law's at the exact state, the drive's
    /// error (zero in the ideal loop). It enters w_E as a voltage
    /// disturbance: L η̇ = w_E − u_E − (u_applied − u_E) (model.md §14).
    pub drive_error: K::V<T>,
    pub rho_l: T,
    pub rho_e: T,
    /// ‖w_L‖² and ‖w_E‖² (their ratios to ρ² need no square root).
    pub w_l_norm_squared: T,
    pub w_e_norm_squared: T,
    /// ‖w_E + d‖², w_E without the drive's error d (`drive_error`): what
    /// (47) would ask of ρ_E at this state with an ideal drive. Equal to
    /// `w_e_norm_squared` in the ideal loop.
    pub w_e_ideal_norm_squared: T,
    /// The Lyapunov function V = ½ rᵀ M(q) r + ½ ηᵀ L η with the true M and
    /// L (eq. 31); NaN for the corrective controller.
    pub lyapunov: T,
    /// ‖x‖² = ‖r‖² + ‖η‖² (x of eq. 26).
    pub x_norm_squared: T,
    /// The true link acceleration q̈ here (eq. 8), where the monitoring
    /// computes it (the robust law: for u̇_L along the true motion): the
    /// next RK4 step's first stage needs exactly this q̈.
    pub link_acceleration: Option<K::V<T>>,
}

impl<T: Real, K: ArmKind> Observation<T, K> {
    /// (‖w_L‖/ρ_L)², (‖w_E‖/ρ_E)² (model.md §6).
    #[inline(always)]
    pub fn ratio_l_squared(&self) -> T {
        self.w_l_norm_squared / (self.rho_l * self.rho_l)
    }
    #[inline(always)]
    pub fn ratio_e_squared(&self) -> T {
        self.w_e_norm_squared / (self.rho_e * self.rho_e)
    }
    /// (‖w_E + d‖/ρ_E)²: the ratio with an ideal drive at this state.
    #[inline(always)]
    pub fn ratio_e_ideal_squared(&self) -> T {
        self.w_e_ideal_norm_squared / (self.rho_e * self.rho_e)
    }
    /// ‖w_L‖/ρ_L, ‖w_E‖/ρ_E.
    pub fn ratio_l(&self) -> T {
        self.w_l_norm_squared.sqrt() / self.rho_l
    }
    pub fn ratio_e(&self) -> T {
        self.w_e_norm_squared.sqrt() / self.rho_e
    }
}

/// Observation at one step end with the true parameters `p` (model.md §6):
/// w_L of eq. (17), w_E of eq. (22) with u̇_L along the true q̈, and the
/// control u_E there — from the monitoring's own u_L, η and ρ_E, so that the
/// step loop evaluates the law once less.
#[inline(always)]
pub fn monitor<T: Real, K: ArmKind>(c: &Controller<T, K>, p: &K::Params<T>, s: &Signals<T, K>, x: &ErrorState<T, K>) -> Observation<T, K> {
    monitor_applied(c, p, s, x, None)
}

/// [`monitor`] where the drive applies `applied` instead of the law's u_E
/// (model.md §14): `u_e` is then the applied voltage, `drive_error` its
/// difference from the law's, and w_E carries it as a voltage disturbance,
/// so that (47) and Theorem 3.1 are checked for the loop as it runs.
#[inline(always)]
pub fn monitor_applied<T: Real, K: ArmKind>(
    c: &Controller<T, K>,
    p: &K::Params<T>,
    s: &Signals<T, K>,
    x: &ErrorState<T, K>,
    applied: Option<K::V<T>>,
) -> Observation<T, K> {
    let zero = K::V::<T>::zero();
    match &c.law {
        Law::Corrective { model, model_torque_disturbance, model_voltage_disturbance } => {
            // No ρ to hold w_L, w_E against, so no rate of u_L along the true motion is needed.
            let (tr, u_l, u_e) = corrective_terms(c, model, model_torque_disturbance, model_voltage_disturbance, s, x);
            let nan = T::from_f64(f64::NAN);
            let eta = u_l - x.i;
            let x_norm_squared = tr.r.norm_squared() + eta.norm_squared();
            Observation {
                tracking: tr,
                u_l,
                eta,
                u_e: applied.unwrap_or(u_e),
                drive_error: applied.map_or(zero, |a| a - u_e),
                rho_l: nan,
                rho_e: nan,
                w_l_norm_squared: nan,
                w_e_norm_squared: nan,
                w_e_ideal_norm_squared: nan,
                lyapunov: nan,
                x_norm_squared,
                link_acceleration: None,
            }
        }
        Law::Robust(law) => {
            let phys = x.physical(&s.reference);
            let smoothing = c.friction_smoothing();
            // One evaluation of q's trigonometry and of M for q̈, w_L and V.
            let at = p.configuration_near(s.reference.sin_q, s.reference.cos_q, phys.q, x.e);
            let m = p.mass_matrix(&at);
            let qdd = p.link_acceleration(smoothing, &at, &m, phys.qd, x.i, s.torque);
            let (tr, u_l, u_l_rate, rho_l) = fictitious_current_with_rate(c, s, x, qdd);
            let eta = u_l - x.i;
            let (u_e, rho_e) = robust_voltage(law, c.k_e, &tr, eta);
            let w_l = model_w_l_at::<T, K>(p, smoothing, c.alpha, &tr, &at, &m, phys.qd, s.torque);
            let drive_error = applied.map_or(zero, |a| a - u_e);
            let voltage = if applied.is_some() { s.voltage - drive_error } else { s.voltage };
            let w_e = electrical_term::<T, K>(p, u_l_rate, x.i, phys.qd, voltage, tr.r);
            let half = T::from_f64(0.5);
            let lyapunov = half * tr.r.dot(m.mul_vec(tr.r)) + half * eta.dot(p.inductance().mul_elem(eta));
            let x_norm_squared = tr.r.norm_squared() + eta.norm_squared();
            Observation {
                tracking: tr,
                u_l,
                eta,
                u_e: applied.unwrap_or(u_e),
                drive_error,
                rho_l,
                rho_e,
                w_l_norm_squared: w_l.norm_squared(),
                w_e_norm_squared: w_e.norm_squared(),
                w_e_ideal_norm_squared: if applied.is_some() { (w_e + drive_error).norm_squared() } else { w_e.norm_squared() },
                lyapunov,
                x_norm_squared,
                link_acceleration: Some(qdd),
            }
        }
    }
}
