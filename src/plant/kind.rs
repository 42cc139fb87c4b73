//! What the controllers and the step loop ask of an arm, whichever form its
//! dynamics take: [`ArmKind`] names the joint space (its vectors, matrices
//! and per-joint arrays) and the parameter set, [`ArmModel`] evaluates the
//! dynamics of paper eq. (8), (9) and (62) with those parameters.
//!
//! Two kinds: `PaperArm`, the paper's two-link arm in closed form
//! (`super::model`), and `Chain`, an n-link serial chain by Featherstone's
//! algorithms (`super::chain`). Every body above this layer is generic over
//! the kind, so one text serves both; each kind's instantiation is its own
//! machine code, and the paper's arm keeps its closed form, bit for bit.

use crate::numeric::{JointMatrix, JointVector, Real};
use std::fmt::Debug;

/// What a per-joint array may hold.
pub trait Element: Copy + Debug + Send + Sync + 'static {}
impl<X: Copy + Debug + Send + Sync + 'static> Element for X {}

/// An arm's joint space and parameter set (a marker type).
pub trait ArmKind: Copy + Debug + PartialEq + Default + Send + Sync + 'static {
    /// Entries of a joint vector: the joint count (2), or a capacity whose
    /// entries past the arm's joint count are zero padding.
    const ENTRIES: usize;
    /// Whether an RK4 step inlines the closed loop once per stage (three
    /// copies of the controller and the dynamics, whose common terms at
    /// k2 and k3 the compiler then shares: for the paper arm's closed form,
    /// 10% fewer instructions per step) rather than once, in a loop over
    /// the stages (the chain's RNEA and CRBA, where three copies tripled
    /// the step loop's compile time to save 2%).
    const INLINE_RK4_STAGES: bool;
    /// A vector over the joints.
    type V<T: Real>: JointVector<T>;
    /// A matrix over the joints.
    type M<T: Real>: JointMatrix<T, Self::V<T>>;
    /// One `X` per joint entry.
    type Each<X: Element>: Element + AsRef<[X]> + AsMut<[X]>;
    /// The physical parameters of one arm.
    type Params<T: Real>: ArmModel<T, Self>;
    /// The array with entry i `f(i)`.
    fn each<X: Element>(f: impl FnMut(usize) -> X) -> Self::Each<X>;
    /// `f` applied to every entry of `v` (a change of precision, a lift to
    /// dual numbers).
    #[inline(always)]
    fn map<T: Real, U: Real>(v: Self::V<T>, f: impl Fn(T) -> U) -> Self::V<U> {
        Self::V::<U>::from_fn(
            #[inline(always)]
            |i| f(v.get(i)),
        )
    }
}

/// The dynamics of one arm with parameters of [`ArmKind::Params`].
pub trait ArmModel<T: Real, K: ArmKind>: Copy + Debug + Send + Sync + 'static {
    /// What one configuration q costs once and every term at q reads (the
    /// trigonometry, the link transforms).
    type Configuration: Copy;
    /// The same parameters with every scalar converted by `f`.
    fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> K::Params<U>;
    /// The configuration q.
    fn configuration(&self, q: K::V<T>) -> Self::Configuration;
    /// The configuration q = q_d − e from sin q_d and cos q_d (shared by
    /// every arm) where the kind has a cheaper way than [`Self::configuration`].
    fn configuration_near(&self, sin_d: K::V<T>, cos_d: K::V<T>, q: K::V<T>, e: K::V<T>) -> Self::Configuration;
    /// M(q) (eq. 8), rotor inertias included.
    fn mass_matrix(&self, at: &Self::Configuration) -> K::M<T>;
    /// M(q) a + Vm(q, q̇) v + G(q), Vm the Christoffel-consistent Coriolis
    /// matrix (Ṁ − 2Vm skew-symmetric, eq. 13); `m` is M at `at`.
    fn inertial_torque(&self, at: &Self::Configuration, m: &K::M<T>, qd: K::V<T>, v: K::V<T>, a: K::V<T>) -> K::V<T>;
    /// q̈ = M⁻¹ (K I − Vm q̇ − G − F − T_L) (eq. 8); `m` is M at `at`.
    #[allow(clippy::too_many_arguments)]
    fn link_acceleration(
        &self,
        inv_vs: Option<T>,
        at: &Self::Configuration,
        m: &K::M<T>,
        qd: K::V<T>,
        current: K::V<T>,
        torque_disturbance: K::V<T>,
    ) -> K::V<T>;
    /// Friction F(q̇): viscous plus smooth Coulomb (None: no Coulomb level).
    fn friction(&self, qd: K::V<T>, inv_vs: Option<T>) -> K::V<T>;
    /// L per joint \[H\].
    fn inductance(&self) -> K::V<T>;
    /// R per joint \[Ω\].
    fn resistance(&self) -> K::V<T>;
    /// K per joint [N·m/A].
    fn torque_constant(&self) -> K::V<T>;
}

/// İ from eq. (62), L İ = u_E − R I − K q̇ − T_E, with 1/L given.
#[inline(always)]
pub(crate) fn current_rate<T: Real, K: ArmKind>(
    p: &K::Params<T>,
    inv_inductance: K::V<T>,
    current: K::V<T>,
    qd: K::V<T>,
    u_e: K::V<T>,
    voltage_disturbance: K::V<T>,
) -> K::V<T> {
    (u_e - p.resistance().mul_elem(current) - p.torque_constant().mul_elem(qd) - voltage_disturbance).mul_elem(inv_inductance)
}
