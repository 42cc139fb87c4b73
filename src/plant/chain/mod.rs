//! n-link arms: a serial chain of revolute joints with rigid links, each
//! joint driven by a DC motor through a gearbox (model.md §1 for any n).
//!
//! Two forms of one arm:
//! - [`ArmSpec`], what a URDF file or a scenario's inline table describes,
//!   in f64 and of any length: links, joints, motors, gravity;
//! - [`ChainArm`], what the step loop runs: the same numbers in any
//!   [`Real`](crate::numeric::Real) (f64, f32, dual numbers, SIMD lanes of several arms), in
//!   arrays of capacity [`MAX_JOINTS`] with the joint count n at run time.
//!
//! Frames follow URDF: joint i's frame is its parent link's frame moved by
//! the joint's fixed origin (rotation `rotation`, translation
//! `translation`), then rotated by q_i about the unit `axis` (expressed in
//! the joint frame). Link i's frame is joint i's frame; its center of mass
//! and inertia are in it. Joint 0's parent is the world (fixed links at the
//! root are folded into joint 0's origin).
//!
//! [`ChainArm`] re-expresses each link in its joint's *aligned* frame, the
//! URDF frame turned so that the joint's axis is z (`Joint`): the dynamics
//! then take S_i = (ẑ, 0), whose products are a component's pick instead of
//! a 3-vector product, and the kinematics a plane rotation of two rows.

use crate::numeric::VecN;

pub(crate) mod urdf;

pub(crate) mod dynamics;
pub(crate) mod kind;
pub(crate) mod paper;
pub(crate) mod params;
pub(crate) mod spatial;

pub(crate) mod bounds;

/// The most joints an arm may have (7: the Panda and the Kinova Gen3).
pub const MAX_JOINTS: usize = 7;

/// A vector over the joints (padding past n is zero).
pub(crate) type JointVec<T> = VecN<T, MAX_JOINTS>;

/// A 3-vector.
pub(crate) type V3<T> = [T; 3];
/// A 3×3 matrix by rows.
pub(crate) type M3<T> = [[T; 3]; 3];

/// One revolute joint and the rigid link it moves, as read (f64).
#[derive(Clone, Debug, PartialEq)]
pub struct LinkSpec {
    /// The joint's name (URDF `<joint name>`), for messages.
    pub joint: String,
    /// The link's name (URDF `<link name>`; after fixed joints are merged,
    /// the first link of the merged group).
    pub link: String,
    /// Rotation of the joint frame in its parent's frame at q = 0 (URDF
    /// origin rpy: R = Rz(yaw) Ry(pitch) Rx(roll)), by rows.
    pub rotation: M3<f64>,
    /// Position of the joint frame's origin in its parent's frame \[m\].
    pub translation: V3<f64>,
    /// Unit rotation axis in the joint frame.
    pub axis: V3<f64>,
    /// Link mass \[kg\] (fixed children merged in).
    pub mass: f64,
    /// Center of mass in the link frame \[m\].
    pub com: V3<f64>,
    /// Rotational inertia about the center of mass, in the link frame's
    /// axes [kg·m²]: symmetric, positive semi-definite, its principal
    /// moments satisfying the triangle inequality.
    pub inertia: M3<f64>,
    /// Joint position limits (lower, upper) \[rad\]; None for a continuous
    /// joint.
    pub limits: Option<(f64, f64)>,
}

/// The motor and gearbox of one joint (not in URDF: the scenario's motor
/// table), with the joint's friction. SI units; K is both the torque
/// constant and the back-EMF constant (paper eq. 9).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorSpec {
    /// Armature resistance R \[Ω\].
    pub resistance: f64,
    /// Armature inductance L \[H\].
    pub inductance: f64,
    /// Torque constant K at the joint [N·m/A] (the gear ratio included).
    pub torque_constant: f64,
    /// Gear ratio N (motor turns per joint turn).
    pub gear_ratio: f64,
    /// Rotor inertia J_m at the motor shaft [kg·m²]; the joint sees J_m N²
    /// (Pinocchio's armature) on M's diagonal.
    pub rotor_inertia: f64,
    /// Viscous friction at the joint [N·m·s/rad].
    pub viscous: f64,
    /// Smooth Coulomb friction level at the joint \[N·m\].
    pub coulomb: f64,
}

/// An n-link arm as read: its chain, a motor per joint and gravity (f64).
#[derive(Clone, Debug, PartialEq)]
pub struct ArmSpec {
    /// The arm's name (URDF `<robot name>` or the built-in's).
    pub name: String,
    /// The joints from the base outward.
    pub links: Vec<LinkSpec>,
    /// One motor per joint, in joint order.
    pub motors: Vec<MotorSpec>,
    /// Gravitational acceleration in the world frame [m/s²] (default
    /// (0, 0, −9.81): along the world −z).
    pub gravity: V3<f64>,
}

/// One joint of a [`ChainArm`], in any [`Real`](crate::numeric::Real), in
/// its *aligned* frame: the URDF joint frame turned by a fixed rotation Q_i
/// with Q_i ẑ = the joint's axis, so that every joint turns about its
/// frame's z (as Pinocchio's `JointModelRZ`) and S_i = (ẑ, 0). Joint-space
/// quantities (M, C, G, τ, q̈) do not depend on the link frames chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint<T> {
    /// R'_i = Q_{i−1}ᵀ R_i Q_i: the origin's rotation ([`LinkSpec::rotation`]
    /// R_i) between the aligned frames (Q_{−1} = 1, the world).
    pub rotation: M3<T>,
    /// Q_{i−1}ᵀ r_i: the origin's translation ([`LinkSpec::translation`]) in
    /// the parent's aligned frame.
    pub translation: V3<T>,
    /// The link's spatial inertia about the joint's origin in the aligned
    /// frame (mass, first moment m Q_iᵀ c, Featherstone eq. 2.63), computed
    /// once from [`LinkSpec::mass`], `com` and `inertia`.
    pub(crate) body: spatial::RigidInertia<T>,
    /// J_m N² [kg·m²], added to M's diagonal.
    pub armature: T,
}

/// The motors of a [`ChainArm`], one entry per joint (padding: R = L = K =
/// 1, friction 0, so that the padding stays zero and nothing divides by 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motors<T> {
    /// R \[Ω\].
    pub resistance: JointVec<T>,
    /// L \[H\].
    pub inductance: JointVec<T>,
    /// K [N·m/A].
    pub torque_constant: JointVec<T>,
    /// Viscous friction [N·m·s/rad].
    pub viscous: JointVec<T>,
    /// Smooth Coulomb level \[N·m\].
    pub coulomb: JointVec<T>,
}

/// An n-link arm as the step loop runs it (n ≤ [`MAX_JOINTS`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainArm<T> {
    /// The joint count n.
    pub n: usize,
    /// Joints 0 … n − 1; the rest is padding (a massless link with zero
    /// armature, never visited by the dynamics).
    pub joints: [Joint<T>; MAX_JOINTS],
    /// The motors and friction.
    pub motors: Motors<T>,
    /// Gravity in the world frame [m/s²].
    pub gravity: V3<T>,
}

/// The mechanical uncertainty of one joint and its link, as ranges
/// (lower, upper) of the sampled quantities; lower = upper is a known
/// value. The sampled link has mass `mass`, center of mass `com_scale` ×
/// the nominal one, inertia about its center of mass `inertia_scale` × the
/// nominal tensor (a positive multiple of a physical tensor is physical),
/// joint origin `length_scale` × the nominal translation, and rotor inertia
/// `rotor_inertia` (the joint sees it times N²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointBox {
    /// Link mass \[kg\].
    pub mass: (f64, f64),
    /// Scale of the nominal center of mass.
    pub com_scale: (f64, f64),
    /// Scale of the nominal inertia tensor.
    pub inertia_scale: (f64, f64),
    /// Scale of the nominal joint-origin translation.
    pub length_scale: (f64, f64),
    /// Rotor inertia J_m [kg·m²].
    pub rotor_inertia: (f64, f64),
}
