//! The rigid-body dynamics of a [`ChainArm`]: a serial chain of revolute
//! joints, joint 0 on the world, joint i on link i − 1.
//!
//! M(q) q̈ + C(q, q̇) q̇ + G(q) = τ, where M includes the armature (J_m N² of
//! each motor on its diagonal, Pinocchio's `model.armature`) and C is the
//! Christoffel-consistent Coriolis matrix, C_ij = Σ_k Γ_ijk q̇_k with
//! Γ_ijk = ½(∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i), for which Ṁ − 2C is
//! skew-symmetric (paper eq. 13, model.md §1) — the matrix Pinocchio's
//! `computeCoriolisMatrix` returns. Friction is the plant's, not here.
//!
//! The algorithms are Featherstone's (*Rigid Body Dynamics Algorithms*,
//! 2008) in link coordinates, over the spatial algebra of [`super::spatial`]:
//! the RNEA of Table 5.1 ([`ChainArm::bias`]), the CRBA of Table 6.2
//! ([`ChainArm::mass_matrix`]) and the ABA of Table 7.1
//! ([`ChainArm::forward_dynamics_aba`]). [`ChainArm::inverse_dynamics`]
//! computes M a + C v + G for a second velocity v in O(n), an RNEA with two
//! velocity arguments in the manner of Slotine and Li (Niemeyer & Slotine,
//! IJRR 10(5), 1991) whose body force is the one of Echeandia & Wensing,
//! "Numerical methods to compute the Coriolis matrix and Christoffel
//! symbols for rigid-body systems", J. Comput. Nonlinear Dynam. 16(9), 2021
//! (arXiv:2010.01033), where C = Σ_i J_iᵀ (I_i J̇_i + B(I_i, v_i) J_i) and
//! B(I, v) = ½ ((v ×*) I − I (v ×) + (I v) ×̄*), (f ×̄*) m = m ×* f. That
//! form is in world coordinates (Pinocchio's `CoriolisMatrixForwardStep`
//! builds the same B, `rnea.hxx`); B transforms as an inertia does, and in
//! link coordinates J̇^world = X (v× J + J̇), so body i contributes
//! J_iᵀ (I_i J̇_i + [I_i (v_i×) + B(I_i, v_i)] J_i): for w_i = J_i v and
//! α_i = J_i a + J̇_i v, the force f_i = I_i (α_i + ½ v_i × w_i) + ½ (v_i ×*
//! I_i w_i + w_i ×* I_i v_i), which is I a + v ×* I v at w = v.
//!
//! Every body is generic over [`Real`] (f64, f32, dual numbers, SIMD lanes)
//! and branches only on the joint count n. Entries past n of every returned
//! vector are exactly 0, and M's padding block is the identity.

use super::spatial::{
    add3, congruence33, cross3, dot3, identity33, mat3_mul, mat3_transpose_vec, mat3_transpose_vec_add, scale3, scale_add3, transpose33,
    zero3, zero33, ArticulatedInertia, Force, Motion, RigidInertia, Transform,
};
use super::{ArmSpec, ChainArm, Joint, JointVec, Motors, M3, MAX_JOINTS, V3};
#[cfg(test)]
use crate::numeric::Lanes;
use crate::numeric::{map_array, MatN, Real, VecN};

impl ChainArm<f64> {
    /// The arm of a validated spec (n ≤ [`MAX_JOINTS`], one motor per joint):
    /// armature J_m N² per joint; padding joints massless with zero
    /// armature, padding motors R = L = K = 1 and no friction.
    pub(crate) fn from_spec(spec: &ArmSpec) -> ChainArm<f64> {
        debug_assert!(spec.links.len() <= MAX_JOINTS && spec.links.len() == spec.motors.len());
        let n = spec.links.len().min(spec.motors.len()).min(MAX_JOINTS);
        let padding = Joint { rotation: identity33(), translation: zero3(), body: RigidInertia::zero(), armature: 0.0 };
        let mut joints = [padding; MAX_JOINTS];
        // Q_{i−1}: the parent's alignment (the world's is the identity).
        let mut parent = identity33();
        for (joint, (link, motor)) in joints.iter_mut().zip(spec.links.iter().zip(&spec.motors)).take(n) {
            let align = align_z(link.axis);
            let com = mat3_transpose_vec(&align, link.com);
            *joint = Joint {
                rotation: mat3_mul(&mat3_mul(&transpose33(&parent), &link.rotation), &align),
                translation: mat3_transpose_vec(&parent, link.translation),
                body: RigidInertia::from_center_of_mass(link.mass, com, &congruence33(&align, &link.inertia)),
                armature: motor.rotor_inertia * motor.gear_ratio * motor.gear_ratio,
            };
            parent = align;
        }
        let motor = |get: fn(&super::MotorSpec) -> f64, padding: f64| {
            VecN::from_fn(
                #[inline(always)]
                |i| if i < n { spec.motors.get(i).map_or(padding, get) } else { padding },
            )
        };
        let motors = Motors {
            resistance: motor(|m| m.resistance, 1.0),
            inductance: motor(|m| m.inductance, 1.0),
            torque_constant: motor(|m| m.torque_constant, 1.0),
            viscous: motor(|m| m.viscous, 0.0),
            coulomb: motor(|m| m.coulomb, 0.0),
        };
        ChainArm { n, joints, motors, gravity: spec.gravity }
    }

    /// One arm per lane: lane i is `arms[i]`, lanes past `arms.len()` copies
    /// of the last (the step loop's padding). Every arm has the same n.
    #[cfg(test)]
    pub(crate) fn gather<L: Lanes>(arms: &[ChainArm<f64>]) -> ChainArm<L> {
        use std::cell::{Cell, RefCell};
        assert!(!arms.is_empty() && arms.len() <= L::WIDTH && arms.iter().all(|a| a.n == arms[0].n));
        // Every scalar of every arm, in the order `map` visits them; then the
        // k-th scalar of the lane arms becomes the k-th lane vector.
        let columns: Vec<Vec<f64>> = arms
            .iter()
            .map(|arm| {
                let seen = RefCell::new(Vec::new());
                let _ = arm.map(|x| {
                    seen.borrow_mut().push(x);
                    x
                });
                seen.into_inner()
            })
            .collect();
        let next = Cell::new(0);
        arms[0].map(|_| {
            let k = next.get();
            next.set(k + 1);
            L::from_lanes(
                #[inline(always)]
                |lane| columns[lane.min(arms.len() - 1)][k],
            )
        })
    }
}

/// A rotation Q with Q ẑ = a/|a|: the columns (u, v, a) of a right-handed
/// orthonormal frame around the axis (u ⟂ a from the coordinate axis least
/// aligned with a), the identity where a is already ẑ. For a coordinate
/// axis every entry is 0 or ±1, so the aligned arm's numbers are the URDF's.
fn align_z(axis: V3<f64>) -> M3<f64> {
    let a: V3<f64> = scale3(axis, 1.0 / dot3(axis, axis).sqrt());
    if a == [0.0, 0.0, 1.0] {
        return identity33();
    }
    let least = (0..3).min_by(|&i, &j| a[i].abs().total_cmp(&a[j].abs())).unwrap_or(0);
    let mut helper = [0.0; 3];
    helper[least] = 1.0;
    let u = cross3(helper, a);
    let u = scale3(u, 1.0 / dot3(u, u).sqrt());
    let v = cross3(a, u);
    transpose33(&[u, v, a])
}

impl<T: Real> Joint<T> {
    #[inline(always)]
    fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> Joint<U> {
        Joint {
            rotation: map_array(
                &self.rotation,
                #[inline(always)]
                |row| map_array(&row, f),
            ),
            translation: map_array(&self.translation, f),
            body: self.body.map(f),
            armature: f(self.armature),
        }
    }

    /// The link's spatial inertia about the joint frame's origin (eq. 2.63).
    #[inline(always)]
    fn spatial_inertia(&self) -> RigidInertia<T> {
        self.body
    }
}

impl<T: Real> Motors<T> {
    #[inline(always)]
    fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> Motors<U> {
        Motors {
            resistance: self.resistance.map(f),
            inductance: self.inductance.map(f),
            torque_constant: self.torque_constant.map(f),
            viscous: self.viscous.map(f),
            coulomb: self.coulomb.map(f),
        }
    }
}

/// What one configuration q costs once, for every algorithm at q: the
/// transform of each joint from its parent, ^iX_λ(i) = X_J(q_i) X_T(i)
/// (Featherstone Table 5.1, first lines), from sin q_i and cos q_i.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics<T> {
    /// ^iX_λ(i), joint i's coordinates from its parent's (the world's for
    /// joint 0); the identity past n.
    pub(crate) parent_to_joint: [Transform<T>; MAX_JOINTS],
}

impl<T: Real> ChainArm<T> {
    /// The same arm with every number converted by `f` (a precision, dual
    /// numbers).
    #[inline(always)]
    pub(crate) fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> ChainArm<U> {
        ChainArm {
            n: self.n,
            joints: map_array(
                &self.joints,
                #[inline(always)]
                |j| j.map(f),
            ),
            motors: self.motors.map(f),
            gravity: map_array(&self.gravity, f),
        }
    }

    /// The [`Kinematics`] of configuration q: joint i's aligned frame is its
    /// origin (rotation R', translation r') then a turn by q_i about z, so
    /// E_i = (R' Rz(q_i))ᵀ = Rz(−q_i) R'ᵀ: rows c P₀ + s P₁, c P₁ − s P₀ and
    /// P₂ of P = R'ᵀ.
    #[inline(always)]
    pub(crate) fn kinematics(&self, q: &JointVec<T>) -> Kinematics<T> {
        let mut parent_to_joint = [Transform::identity(); MAX_JOINTS];
        for (i, joint) in self.joints.iter().enumerate().take(self.n) {
            let (sin, cos) = q[i].sin_cos();
            let [p0, p1, p2] = transpose33(&joint.rotation);
            let rotation = [scale_add3(p1, sin, scale3(p0, cos)), scale_add3(p0, -sin, scale3(p1, cos)), p2];
            parent_to_joint[i] = Transform { rotation, translation: joint.translation };
        }
        Kinematics { parent_to_joint }
    }

    /// The fictitious base acceleration −g that puts gravity into the
    /// accelerations (Featherstone §5.3), in world coordinates.
    #[inline(always)]
    fn base_acceleration(&self) -> Motion<T> {
        Motion::linear(scale3(self.gravity, -T::one()))
    }

    /// M(q) by the composite-rigid-body algorithm (Featherstone Table 6.2)
    /// with the armature on the diagonal; the padding block is the identity.
    #[inline(always)]
    pub(crate) fn mass_matrix(&self, kin: &Kinematics<T>) -> MatN<T, MAX_JOINTS> {
        let mut m = MatN::identity();
        let mut composite = RigidInertia { mass: T::zero(), first_moment: zero3(), rotational: zero33() };
        for i in (0..self.n).rev() {
            let body = self.joints[i].spatial_inertia();
            composite = if i + 1 < self.n { body.add(&kin.parent_to_joint[i + 1].transpose_apply_rigid(&composite)) } else { body };
            let mut force = composite.mul_z();
            m.0[i][i] = force.moment[2] + self.joints[i].armature;
            for j in (0..i).rev() {
                force = kin.parent_to_joint[j + 1].transpose_apply_force(force);
                let entry = force.moment[2];
                m.0[i][j] = entry;
                m.0[j][i] = entry;
            }
        }
        m
    }

    /// M(q) a + C(q, q̇) v + G(q) in O(n) (the module's two-velocity RNEA);
    /// at v = q̇ the inverse dynamics τ of q̈ = a.
    #[inline(always)]
    pub(crate) fn inverse_dynamics(&self, kin: &Kinematics<T>, qd: &JointVec<T>, v: &JointVec<T>, a: &JointVec<T>) -> JointVec<T> {
        self.two_velocity_rnea(kin, qd, v, a, self.base_acceleration())
    }

    /// M a + C(q, q̇) v, plus G where `base_acceleration` is −g.
    #[inline(always)]
    fn two_velocity_rnea(
        &self,
        kin: &Kinematics<T>,
        qd: &JointVec<T>,
        v: &JointVec<T>,
        a: &JointVec<T>,
        base_acceleration: Motion<T>,
    ) -> JointVec<T> {
        let half = T::from_f64(0.5);
        let mut forces = [Force::zero(); MAX_JOINTS];
        // v_i = J_i q̇, w_i = J_i v, α_i = J_i a + J̇_i v (minus g).
        let (mut velocity, mut reference, mut acceleration) = (Motion::zero(), Motion::zero(), base_acceleration);
        for i in 0..self.n {
            let (x, joint) = (&kin.parent_to_joint[i], &self.joints[i]);
            velocity = x.apply_motion(velocity).plus_z_turn(qd[i]);
            reference = x.apply_motion(reference).plus_z_turn(v[i]);
            // J̇_i v − X J̇_λ v = (Σ_{j<i} S_j v_j) × S_i q̇_i = w_i × S_i q̇_i.
            acceleration = x.apply_motion(acceleration).plus_z_turn(a[i]).add(reference.cross_z(qd[i]));
            let inertia = joint.spatial_inertia();
            let gyroscopic = velocity.cross_force(inertia.mul_motion(reference)).add(reference.cross_force(inertia.mul_motion(velocity)));
            forces[i] = inertia.mul_motion(acceleration.add(velocity.cross_motion(reference).scale(half))).add(gyroscopic.scale(half));
        }
        self.project_inward(kin, &mut forces, a)
    }

    /// The inward pass shared by the Newton–Euler forms: each body's force
    /// carried to its parent, τ_i = S_iᵀ f_i (Table 5.1), plus the
    /// armature's J_m N² a_i.
    #[inline(always)]
    fn project_inward(&self, kin: &Kinematics<T>, forces: &mut [Force<T>; MAX_JOINTS], a: &JointVec<T>) -> JointVec<T> {
        let mut tau = JointVec::zero();
        for i in (0..self.n).rev() {
            tau[i] = self.joints[i].armature.mul_add(a[i], forces[i].moment[2]);
            if i > 0 {
                forces[i - 1] = forces[i - 1].add(kin.parent_to_joint[i].transpose_apply_force(forces[i]));
            }
        }
        tau
    }

    /// C(q, q̇), column k being the two-velocity RNEA's C e_k (O(n²)).
    #[inline(always)]
    pub(crate) fn coriolis_matrix(&self, kin: &Kinematics<T>, qd: &JointVec<T>) -> MatN<T, MAX_JOINTS> {
        let mut c = MatN::zero();
        let zero = JointVec::zero();
        for k in 0..self.n {
            let mut unit = JointVec::zero();
            unit[k] = T::one();
            let column = self.two_velocity_rnea(kin, qd, &unit, &zero, Motion::zero());
            for (i, row) in c.0.iter_mut().enumerate().take(self.n) {
                row[k] = column[i];
            }
        }
        c
    }

    /// G(q) = ∂P/∂q: joint i holds up the first moment h^c_i of the links
    /// outboard of it against gravity g_i (both in its coordinates),
    /// G_i = −S_iᵀ (h^c_i × g_i, ·) (Table 5.1 at q̇ = q̈ = 0, with the
    /// forces of a subtree summed as its mass and first moment).
    #[inline(always)]
    pub(crate) fn gravity(&self, kin: &Kinematics<T>) -> JointVec<T> {
        let gravity = self.link_gravity(kin);
        let mut g = JointVec::zero();
        let (mut mass, mut first_moment) = (T::zero(), zero3());
        for i in (0..self.n).rev() {
            if i + 1 < self.n {
                // Carry the subtree's (m, h) to joint i: h' = Eᵀ h + m r.
                let x = &kin.parent_to_joint[i + 1];
                first_moment = mat3_transpose_vec_add(&x.rotation, first_moment, scale3(x.translation, mass));
            }
            let joint = &self.joints[i];
            mass += joint.body.mass;
            first_moment = add3(first_moment, joint.body.first_moment);
            // −S_iᵀ (h × g, ·) = −(h × g)_z.
            let (h, g_i) = (first_moment, gravity[i]);
            g[i] = h[1].mul_add(g_i[0], -(h[0] * g_i[1]));
        }
        g
    }

    /// Gravity in each link's coordinates: g_i = E_i g_λ(i).
    #[inline(always)]
    fn link_gravity(&self, kin: &Kinematics<T>) -> [[T; 3]; MAX_JOINTS] {
        let mut out = [zero3(); MAX_JOINTS];
        let mut g = self.gravity;
        for (i, link) in out.iter_mut().enumerate().take(self.n) {
            g = super::spatial::mat3_vec(&kin.parent_to_joint[i].rotation, g);
            *link = g;
        }
        out
    }

    /// C(q, q̇) q̇ + G(q), the RNEA of Featherstone Table 5.1 at q̈ = 0 (the
    /// two-velocity form's gyroscopic term is v ×* I v at w = v).
    #[inline(always)]
    pub(crate) fn bias(&self, kin: &Kinematics<T>, qd: &JointVec<T>) -> JointVec<T> {
        let mut forces = [Force::zero(); MAX_JOINTS];
        let (mut velocity, mut acceleration) = (Motion::zero(), self.base_acceleration());
        for i in 0..self.n {
            let (x, joint) = (&kin.parent_to_joint[i], &self.joints[i]);
            velocity = x.apply_motion(velocity).plus_z_turn(qd[i]);
            acceleration = x.apply_motion(acceleration).add(velocity.cross_z(qd[i]));
            let inertia = joint.spatial_inertia();
            forces[i] = inertia.mul_motion(acceleration).add(velocity.cross_force(inertia.mul_motion(velocity)));
        }
        self.project_inward(kin, &mut forces, &JointVec::zero())
    }

    /// q̈ = M⁻¹ (τ − C q̇ − G) by [`Self::forward_dynamics_crba`], the
    /// faster of the two forms on the project's EPYC (Zen 3) at n = 2, 3, 6,
    /// 7 on the AVX2 lanes the step loop runs (by 20–40%); in scalar f64
    /// they are within a few percent of each other, the ABA ahead by about
    /// 3% at n = 7 (the `timing` test measures both).
    #[cfg(test)]
    #[inline(always)]
    pub(crate) fn forward_dynamics(&self, kin: &Kinematics<T>, qd: &JointVec<T>, tau: &JointVec<T>) -> JointVec<T> {
        self.forward_dynamics_crba(kin, qd, tau)
    }

    /// q̈ by the CRBA (Table 6.2), the RNEA's bias (Table 5.1) and an LDLᵀ
    /// solve over the first n rows.
    #[inline(always)]
    pub(crate) fn forward_dynamics_crba(&self, kin: &Kinematics<T>, qd: &JointVec<T>, tau: &JointVec<T>) -> JointVec<T> {
        let m = self.mass_matrix(kin);
        let mut rhs = self.bias(kin, qd);
        for i in 0..self.n {
            rhs[i] = tau[i] - rhs[i];
        }
        m.solve_spd(self.n, &rhs)
    }

    /// q̈ by the articulated-body algorithm (Featherstone Table 7.1), with
    /// the armature in D_i = S_iᵀ U_i + J_m N² (as Pinocchio's `aba`).
    #[inline(always)]
    pub(crate) fn forward_dynamics_aba(&self, kin: &Kinematics<T>, qd: &JointVec<T>, tau: &JointVec<T>) -> JointVec<T> {
        let mut bias_forces = [Force::zero(); MAX_JOINTS];
        let mut velocity_products = [Motion::zero(); MAX_JOINTS];
        // Pass 1: v_i, c_i = v_i × v_J, p_i = v_i ×* I_i v_i.
        let mut velocity = Motion::zero();
        for i in 0..self.n {
            let (x, joint) = (&kin.parent_to_joint[i], &self.joints[i]);
            velocity = x.apply_motion(velocity).plus_z_turn(qd[i]);
            velocity_products[i] = velocity.cross_z(qd[i]);
            bias_forces[i] = velocity.cross_force(joint.spatial_inertia().mul_motion(velocity));
        }
        // Pass 2, inward: U_i, D_i, u_i, and the articulated inertia and
        // bias force that link i's subtree presents to its parent. In a
        // serial chain link i + 1 is link i's only child, so I^A_i = I_i +
        // (what link i + 1 presents) is carried as one running value, not
        // an array of them.
        let mut u_vectors = [Force::zero(); MAX_JOINTS];
        let mut inv_d = JointVec::zero();
        let mut u_scalars = JointVec::zero();
        let mut presented: Option<(ArticulatedInertia<T>, Force<T>)> = None;
        for i in (0..self.n).rev() {
            let joint = &self.joints[i];
            let mut articulated = ArticulatedInertia::from_rigid(&joint.spatial_inertia());
            let mut bias_force = bias_forces[i];
            if let Some((inertia, force)) = &presented {
                articulated = articulated.add_articulated(inertia);
                bias_force = bias_force.add(*force);
            }
            let u = articulated.mul_z();
            let inv = T::one() / (u.moment[2] + joint.armature);
            let joint_force = tau[i] - bias_force.moment[2];
            (u_vectors[i], inv_d[i], u_scalars[i]) = (u, inv, joint_force);
            if i > 0 {
                let projected = articulated.sub_outer(u, inv);
                let carried = bias_force.add(projected.mul_motion(velocity_products[i])).add(u.scale(joint_force * inv));
                let x = &kin.parent_to_joint[i];
                presented = Some((x.transpose_apply_articulated(&projected), x.transpose_apply_force(carried)));
            }
        }
        // Pass 3, outward: a'_i = X a_λ + c_i, q̈_i = D⁻¹(u_i − U_iᵀ a'_i), a_i = a'_i + S q̈_i.
        let mut qdd = JointVec::zero();
        let mut acceleration = self.base_acceleration();
        for i in 0..self.n {
            let before_joint = kin.parent_to_joint[i].apply_motion(acceleration).add(velocity_products[i]);
            qdd[i] = (u_scalars[i] - before_joint.dot(u_vectors[i])) * inv_d[i];
            acceleration = before_joint.plus_z_turn(qdd[i]);
        }
        qdd
    }

    /// Potential energy P = −Σ m_i g·c_i (world centers of mass), zero with
    /// every center of mass at the world origin's level: along the chain,
    /// g·o_i = g·o_λ + g_λ·r_i for the origins o_i, and g·c_i = g·o_i + g_i·c_i.
    #[inline(always)]
    pub(crate) fn potential_energy(&self, kin: &Kinematics<T>) -> T {
        let mut energy = T::zero();
        let (mut g, mut origin_height) = (self.gravity, T::zero());
        for i in 0..self.n {
            let (x, joint) = (&kin.parent_to_joint[i], &self.joints[i]);
            origin_height += dot3(g, x.translation);
            g = super::spatial::mat3_vec(&x.rotation, g);
            energy -= joint.body.mass * origin_height + dot3(g, joint.body.first_moment);
        }
        energy
    }

    /// Kinetic energy ½ q̇ᵀ M q̇ = ½ Σ_i v_iᵀ I_i v_i + ½ Σ_i J_m N² q̇_i².
    #[inline(always)]
    pub(crate) fn kinetic_energy(&self, kin: &Kinematics<T>, qd: &JointVec<T>) -> T {
        let mut twice = T::zero();
        let mut velocity = Motion::zero();
        for i in 0..self.n {
            let (x, joint) = (&kin.parent_to_joint[i], &self.joints[i]);
            velocity = x.apply_motion(velocity).plus_z_turn(qd[i]);
            twice += velocity.dot(joint.spatial_inertia().mul_motion(velocity)) + joint.armature * qd[i] * qd[i];
        }
        twice * T::from_f64(0.5)
    }
}

/// M, C, G, τ and q̈ of one arm at one state, in f64: what
/// `tests/chain_pinocchio.rs` compares with Pinocchio (reached through
/// `rled::internals`; not API). Rows and vectors have the arm's n entries.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainTerms {
    /// M(q), with the armature.
    pub mass_matrix: Vec<Vec<f64>>,
    /// The Christoffel-consistent C(q, q̇).
    pub coriolis_matrix: Vec<Vec<f64>>,
    /// G(q).
    pub gravity: Vec<f64>,
    /// M q̈ + C q̇ + G.
    pub inverse_dynamics: Vec<f64>,
    /// M⁻¹ (τ − C q̇ − G) by the CRBA and LDLᵀ.
    pub forward_dynamics_crba: Vec<f64>,
    /// The same by the ABA.
    pub forward_dynamics_aba: Vec<f64>,
    /// ½ q̇ᵀ M q̇.
    pub kinetic_energy: f64,
    /// P(q).
    pub potential_energy: f64,
}

/// The [`ChainTerms`] of `spec` (validated) at the state (q, q̇), the
/// acceleration q̈ and the torque τ, each of n entries.
pub fn chain_terms(spec: &ArmSpec, q: &[f64], qd: &[f64], qdd: &[f64], tau: &[f64]) -> ChainTerms {
    let arm = ChainArm::from_spec(spec);
    let n = arm.n;
    let joint_vec = |x: &[f64]| {
        VecN::from_fn(
            #[inline(always)]
            |i| if i < n { x.get(i).copied().unwrap_or(0.0) } else { 0.0 },
        )
    };
    let (q, qd, qdd, tau) = (joint_vec(q), joint_vec(qd), joint_vec(qdd), joint_vec(tau));
    let kin = arm.kinematics(&q);
    let rows = |m: MatN<f64, MAX_JOINTS>| m.0[..n].iter().map(|row| row[..n].to_vec()).collect();
    let entries = |v: JointVec<f64>| v.0[..n].to_vec();
    ChainTerms {
        mass_matrix: rows(arm.mass_matrix(&kin)),
        coriolis_matrix: rows(arm.coriolis_matrix(&kin, &qd)),
        gravity: entries(arm.gravity(&kin)),
        inverse_dynamics: entries(arm.inverse_dynamics(&kin, &qd, &qd, &qdd)),
        forward_dynamics_crba: entries(arm.forward_dynamics_crba(&kin, &qd, &tau)),
        forward_dynamics_aba: entries(arm.forward_dynamics_aba(&kin, &qd, &tau)),
        kinetic_energy: arm.kinetic_energy(&kin, &qd),
        potential_energy: arm.potential_energy(&kin),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numeric::{Dual, M2, V2};
    use crate::plant::chain::paper::paper_arm_spec;
    use crate::plant::chain::{LinkSpec, MotorSpec, M3, V3};
    use crate::plant::{model, ArmParams};

    type Mat = MatN<f64, MAX_JOINTS>;

    /// SplitMix64: a small deterministic generator for the test chains.
    struct TestRng(u64);

    impl TestRng {
        fn next_u64(&mut self) -> u64 {
            crate::numeric::splitmix64(&mut self.0)
        }
        /// Uniform in [lo, hi).
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
        fn vector(&mut self, half_width: f64) -> V3<f64> {
            [(); 3].map(|_| self.uniform(-half_width, half_width))
        }
        /// A unit vector, uniform on the sphere.
        fn unit_vector(&mut self) -> V3<f64> {
            loop {
                let v = self.vector(1.0);
                let norm_squared = dot3(v, v);
                if norm_squared > 0.01 && norm_squared <= 1.0 {
                    return scale3(v, 1.0 / norm_squared.sqrt());
                }
            }
        }
        /// R = Rz(yaw) Ry(pitch) Rx(roll) of random angles (URDF rpy).
        fn rotation(&mut self) -> M3<f64> {
            let [roll, pitch, yaw] = [(); 3].map(|_| self.uniform(-std::f64::consts::PI, std::f64::consts::PI));
            let (x, y, z) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
            let about = |axis: V3<f64>, angle: f64| super::super::spatial::axis_rotation(axis, angle.sin(), angle.cos());
            super::super::spatial::mat3_mul(&super::super::spatial::mat3_mul(&about(z, yaw), &about(y, pitch)), &about(x, roll))
        }
        /// A physical inertia tensor: R diag(a, b, c) Rᵀ with the principal
        /// moments satisfying the triangle inequality.
        fn inertia(&mut self) -> M3<f64> {
            let a = self.uniform(0.005, 0.2);
            let b = self.uniform(0.005, 0.2);
            let c = self.uniform((a - b).abs(), a + b);
            let r = self.rotation();
            std::array::from_fn(|i| std::array::from_fn(|j| r[i][0] * a * r[j][0] + r[i][1] * b * r[j][1] + r[i][2] * c * r[j][2]))
        }
    }

    fn random_spec(rng: &mut TestRng, n: usize) -> ArmSpec {
        let links = (0..n)
            .map(|i| LinkSpec {
                joint: format!("joint{i}"),
                link: format!("link{i}"),
                rotation: rng.rotation(),
                translation: rng.vector(0.4),
                axis: rng.unit_vector(),
                mass: rng.uniform(0.2, 4.0),
                com: rng.vector(0.2),
                inertia: rng.inertia(),
                limits: None,
            })
            .collect();
        let motors = (0..n)
            .map(|_| MotorSpec {
                resistance: rng.uniform(0.5, 2.0),
                inductance: rng.uniform(0.001, 0.02),
                torque_constant: rng.uniform(0.5, 2.0),
                gear_ratio: rng.uniform(1.0, 50.0),
                rotor_inertia: rng.uniform(0.0, 2e-5),
                viscous: 0.0,
                coulomb: 0.0,
            })
            .collect();
        let gravity = scale3(rng.unit_vector(), rng.uniform(1.0, 12.0));
        ArmSpec { name: "random".to_string(), links, motors, gravity }
    }

    /// A joint vector of n random entries in ±half_width, zero padding.
    fn random_joint_vec(rng: &mut TestRng, n: usize, half_width: f64) -> JointVec<f64> {
        VecN::from_fn(|i| if i < n { rng.uniform(-half_width, half_width) } else { 0.0 })
    }

    /// A random chain with random (q, q̇, v, a).
    struct Case {
        arm: ChainArm<f64>,
        q: JointVec<f64>,
        qd: JointVec<f64>,
        v: JointVec<f64>,
        a: JointVec<f64>,
    }

    fn random_cases(seed: u64, count: usize) -> Vec<Case> {
        let mut rng = TestRng(seed);
        (0..count)
            .map(|k| {
                let n = 1 + (k % MAX_JOINTS);
                let arm = ChainArm::from_spec(&random_spec(&mut rng, n));
                let q = random_joint_vec(&mut rng, n, 4.0);
                let (qd, v, a) =
                    (random_joint_vec(&mut rng, n, 3.0), random_joint_vec(&mut rng, n, 3.0), random_joint_vec(&mut rng, n, 5.0));
                Case { arm, q, qd, v, a }
            })
            .collect()
    }

    fn frobenius(m: &Mat, n: usize) -> f64 {
        m.0[..n].iter().flat_map(|row| row[..n].iter()).map(|x| x * x).sum::<f64>().sqrt()
    }

    fn matrix_difference(a: &Mat, b: &Mat) -> Mat {
        MatN(std::array::from_fn(|i| std::array::from_fn(|j| a.0[i][j] - b.0[i][j])))
    }

    /// ‖a − b‖ / ‖b‖ over the leading n×n block.
    fn relative_matrix_error(a: &Mat, b: &Mat, n: usize) -> f64 {
        frobenius(&matrix_difference(a, b), n) / frobenius(b, n).max(f64::MIN_POSITIVE)
    }

    /// ‖a − b‖ / ‖b‖.
    fn relative_error(a: &JointVec<f64>, b: &JointVec<f64>) -> f64 {
        (*a - *b).norm() / b.norm().max(f64::MIN_POSITIVE)
    }

    /// The arm on dual numbers, every parameter a constant.
    fn dual_arm(arm: &ChainArm<f64>) -> ChainArm<Dual<f64>> {
        arm.map(Dual::constant)
    }

    /// q as dual numbers with tangent `direction`.
    fn dual_joint_vec(q: &JointVec<f64>, direction: &JointVec<f64>) -> JointVec<Dual<f64>> {
        VecN::from_fn(|i| Dual::new(q[i], direction[i]))
    }

    fn unit(k: usize) -> JointVec<f64> {
        let mut e = JointVec::zero();
        e[k] = 1.0;
        e
    }

    /// The directional derivative of M(q) along `direction`, from M on duals.
    fn mass_matrix_derivative(arm: &ChainArm<f64>, q: &JointVec<f64>, direction: &JointVec<f64>) -> Mat {
        let arm = dual_arm(arm);
        arm.mass_matrix(&arm.kinematics(&dual_joint_vec(q, direction))).map(|x| x.eps)
    }

    /// C_ij = Σ_k ½ (∂_k M_ij + ∂_j M_ik − ∂_i M_jk) q̇_k from ∂M/∂q_k on duals.
    fn christoffel_coriolis(arm: &ChainArm<f64>, q: &JointVec<f64>, qd: &JointVec<f64>) -> Mat {
        let n = arm.n;
        let dm: Vec<Mat> = (0..n).map(|k| mass_matrix_derivative(arm, q, &unit(k))).collect();
        let mut c = Mat::zero();
        for i in 0..n {
            for j in 0..n {
                c.0[i][j] = (0..n).map(|k| 0.5 * (dm[k].0[i][j] + dm[j].0[i][k] - dm[i].0[j][k]) * qd[k]).sum();
            }
        }
        c
    }

    /// Cholesky pivots of the leading n×n block (all > 0 iff it is positive definite).
    fn cholesky_pivots(m: &Mat, n: usize) -> Vec<f64> {
        let mut l = [[0.0; MAX_JOINTS]; MAX_JOINTS];
        let mut pivots = Vec::new();
        for j in 0..n {
            let d = m.0[j][j] - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
            pivots.push(d);
            let root = d.max(0.0).sqrt();
            for i in j + 1..n {
                l[i][j] = (m.0[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>()) / root;
            }
            l[j][j] = root;
        }
        pivots
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite_with_the_kinetic_energy_as_its_form() {
        for (k, case) in random_cases(1, 210).iter().enumerate() {
            let (arm, n) = (&case.arm, case.arm.n);
            let kin = arm.kinematics(&case.q);
            let m = arm.mass_matrix(&kin);
            assert_eq!(m, m.transpose(), "case {k}: M not symmetric");
            let pivots = cholesky_pivots(&m, n);
            assert!(pivots.iter().all(|&d| d > 0.0), "case {k}: M not positive definite, pivots {pivots:?}");
            // ½ q̇ᵀ M q̇ is the kinetic energy of the link velocities (an
            // independent pass over the bodies).
            let quadratic_form = 0.5 * case.qd.dot(m.mul_vec(case.qd));
            let energy = arm.kinetic_energy(&kin, &case.qd);
            assert!((quadratic_form - energy).abs() <= 1e-13 * energy, "case {k}: ½q̇ᵀMq̇ = {quadratic_form}, T = {energy}");
            // solve_spd inverts M.
            let x = m.solve_spd(n, &case.a);
            assert!(relative_error(&m.mul_vec(x), &case.a) < 1e-12, "case {k}: M x ≠ b");
        }
    }

    /// The closed form of model.rs at parameters p and a state.
    fn closed_form(p: &ArmParams<f64>, q: V2<f64>, qd: V2<f64>) -> (M2<f64>, M2<f64>, V2<f64>) {
        (model::mass_matrix(p, q), model::coriolis_matrix(p, q, qd), model::gravity(p, q))
    }

    /// The 2×2 block, zero padding.
    fn m2_to_mat(m: &M2<f64>) -> Mat {
        let mut out = Mat::zero();
        out.0[0][0] = m.a11;
        out.0[0][1] = m.a12;
        out.0[1][0] = m.a21;
        out.0[1][1] = m.a22;
        out
    }

    fn paper_parameter_sets() -> Vec<ArmParams<f64>> {
        let nominal = ArmParams::paper_nominal();
        let mut other = nominal;
        (other.l1, other.l2, other.m1, other.m2, other.g) = (0.7, 1.3, 2.1, 0.6, 9.81);
        vec![nominal, other]
    }

    #[test]
    fn paper_arm_is_the_closed_form() {
        let mut rng = TestRng(2);
        for p in paper_parameter_sets() {
            let arm = ChainArm::from_spec(&paper_arm_spec(&p));
            assert_eq!(arm.n, 2);
            for _ in 0..200 {
                let (q, qd) = (random_joint_vec(&mut rng, 2, 4.0), random_joint_vec(&mut rng, 2, 3.0));
                let (q2, qd2) = (V2::new(q[0], q[1]), V2::new(qd[0], qd[1]));
                let (m, c, g) = closed_form(&p, q2, qd2);
                let kin = arm.kinematics(&q);
                assert!(relative_matrix_error(&arm.mass_matrix(&kin), &m2_to_mat(&m), 2) < 1e-13, "M at q = {q:?}");
                let c_chain = arm.coriolis_matrix(&kin, &qd);
                let c_closed = m2_to_mat(&c);
                assert!(relative_matrix_error(&c_chain, &c_closed, 2) < 1e-13, "C at q = {q:?}, q̇ = {qd:?}: {c_chain:?}");
                let g_closed = VecN::from_fn(|i| [g.x, g.y].get(i).copied().unwrap_or(0.0));
                assert!(relative_error(&arm.gravity(&kin), &g_closed) < 1e-13, "G at q = {q:?}");
                let potential = model::potential_energy(&p, q2);
                assert!((arm.potential_energy(&kin) - potential).abs() <= 1e-13 * potential.abs().max(1.0));
                let state = model::State { q: q2, qd: qd2, i: V2::zero() };
                let kinetic = model::mechanical_energy(&p, &state) - potential;
                assert!((arm.kinetic_energy(&kin, &qd) - kinetic).abs() <= 1e-13 * kinetic.max(1.0));
                // The closed form's Vm is itself the Christoffel matrix of its M.
                let dm: Vec<M2<f64>> = (0..2)
                    .map(|k| {
                        let tangent = |i: usize| if i == k { 1.0 } else { 0.0 };
                        let qk = V2::new(Dual::new(q2.x, tangent(0)), Dual::new(q2.y, tangent(1)));
                        let m = model::mass_matrix(&p.map(Dual::constant), qk);
                        M2::new(m.a11.eps, m.a12.eps, m.a21.eps, m.a22.eps)
                    })
                    .collect();
                let entry = |m: &M2<f64>, i: usize, j: usize| [[m.a11, m.a12], [m.a21, m.a22]][i][j];
                for i in 0..2 {
                    for j in 0..2 {
                        let christoffel: f64 =
                            (0..2).map(|k| 0.5 * (entry(&dm[k], i, j) + entry(&dm[j], i, k) - entry(&dm[i], j, k)) * qd[k]).sum();
                        assert!((christoffel - entry(&c, i, j)).abs() <= 1e-13 * (1.0 + christoffel.abs()), "Vm_{i}{j}");
                    }
                }
            }
        }
    }

    #[test]
    fn coriolis_matrix_is_the_christoffel_symbols_of_the_mass_matrix() {
        for (k, case) in random_cases(3, 140).iter().enumerate() {
            let kin = case.arm.kinematics(&case.q);
            let c = case.arm.coriolis_matrix(&kin, &case.qd);
            let expected = christoffel_coriolis(&case.arm, &case.q, &case.qd);
            // C's natural size is ‖M‖‖q̇‖ (a single joint's C is 0).
            let n = case.arm.n;
            let scale = frobenius(&expected, n).max(frobenius(&case.arm.mass_matrix(&kin), n) * case.qd.norm());
            let error = frobenius(&matrix_difference(&c, &expected), n) / scale;
            assert!(error < 1e-12, "case {k} (n = {n}): C off the Christoffel symbols by {error:e}");
            assert!(n == 1 || frobenius(&expected, n) > 1e-3 * scale, "case {k}: C vanishes, the test would be void");
        }
    }

    #[test]
    fn mass_matrix_rate_minus_twice_coriolis_is_skew_symmetric() {
        for (k, case) in random_cases(4, 140).iter().enumerate() {
            let n = case.arm.n;
            let kin = case.arm.kinematics(&case.q);
            let c = case.arm.coriolis_matrix(&kin, &case.qd);
            let m_dot = mass_matrix_derivative(&case.arm, &case.q, &case.qd);
            let n_matrix = MatN(std::array::from_fn(|i| std::array::from_fn(|j| m_dot.0[i][j] - 2.0 * c.0[i][j])));
            let symmetric_part = MatN(std::array::from_fn(|i| std::array::from_fn(|j| n_matrix.0[i][j] + n_matrix.0[j][i])));
            let size = frobenius(&n_matrix, n).max(frobenius(&case.arm.mass_matrix(&kin), n) * case.qd.norm());
            assert!(n == 1 || frobenius(&n_matrix, n) > 1e-3 * size, "case {k}: Ṁ − 2C vanishes, the test would be void");
            assert!(frobenius(&symmetric_part, n) <= 1e-12 * size, "case {k}: Ṁ − 2C not skew-symmetric");
            // Ṁ = C + Cᵀ, the same property entry by entry.
            let c_plus_ct = MatN(std::array::from_fn(|i| std::array::from_fn(|j| c.0[i][j] + c.0[j][i])));
            assert!(frobenius(&matrix_difference(&c_plus_ct, &m_dot), n) <= 1e-12 * size, "case {k}: Ṁ ≠ C + Cᵀ");
        }
    }

    #[test]
    fn inverse_dynamics_is_m_a_plus_c_v_plus_g_and_forward_dynamics_inverts_it() {
        for (k, case) in random_cases(5, 210).iter().enumerate() {
            let (arm, n) = (&case.arm, case.arm.n);
            let kin = arm.kinematics(&case.q);
            let (m, c, g) = (arm.mass_matrix(&kin), arm.coriolis_matrix(&kin, &case.qd), arm.gravity(&kin));
            let tau = arm.inverse_dynamics(&kin, &case.qd, &case.v, &case.a);
            let expected = m.mul_vec(case.a) + c.mul_vec(case.v) + g;
            assert!(relative_error(&tau, &expected) < 1e-12, "case {k}: τ ≠ M a + C v + G");
            // G alone, and the bias C q̇ + G, from the same recursion.
            let zero = JointVec::zero();
            assert!(relative_error(&arm.inverse_dynamics(&kin, &zero, &zero, &zero), &g) < 1e-12, "case {k}: G");
            let bias = arm.bias(&kin, &case.qd);
            assert!(relative_error(&bias, &arm.inverse_dynamics(&kin, &case.qd, &case.qd, &zero)) < 1e-12, "case {k}: bias");
            assert!(relative_error(&bias, &(c.mul_vec(case.qd) + g)) < 1e-12, "case {k}: bias ≠ C q̇ + G");
            // Forward dynamics inverts the inverse dynamics at v = q̇, by both algorithms.
            let tau = arm.inverse_dynamics(&kin, &case.qd, &case.qd, &case.a);
            let crba = arm.forward_dynamics_crba(&kin, &case.qd, &tau);
            let aba = arm.forward_dynamics_aba(&kin, &case.qd, &tau);
            assert!(relative_error(&crba, &case.a) < 1e-10, "case {k} (n = {n}): CRBA q̈ {crba:?} against {:?}", case.a);
            assert!(relative_error(&aba, &case.a) < 1e-10, "case {k} (n = {n}): ABA q̈ {aba:?} against {:?}", case.a);
            assert_eq!(arm.forward_dynamics(&kin, &case.qd, &tau), crba);
        }
    }

    #[test]
    fn gravity_is_the_gradient_of_the_potential_energy() {
        for (k, case) in random_cases(6, 140).iter().enumerate() {
            let arm = dual_arm(&case.arm);
            let g = case.arm.gravity(&case.arm.kinematics(&case.q));
            let gradient = VecN::from_fn(|i| {
                if i < case.arm.n {
                    arm.potential_energy(&arm.kinematics(&dual_joint_vec(&case.q, &unit(i)))).eps
                } else {
                    0.0
                }
            });
            assert!(relative_error(&g, &gradient) < 1e-12, "case {k}: G {g:?} against ∂P/∂q {gradient:?}");
        }
    }

    #[test]
    fn entries_past_n_are_exactly_zero_and_padding_inputs_are_not_read() {
        for case in random_cases(7, 60).iter().filter(|c| c.arm.n < MAX_JOINTS) {
            let (arm, n) = (&case.arm, case.arm.n);
            let garbage = |v: &JointVec<f64>| VecN::from_fn(|i| if i < n { v[i] } else { f64::NAN });
            let kin = arm.kinematics(&garbage(&case.q));
            let (qd, v, a) = (garbage(&case.qd), garbage(&case.v), garbage(&case.a));
            let m = arm.mass_matrix(&kin);
            let c = arm.coriolis_matrix(&kin, &qd);
            for i in 0..MAX_JOINTS {
                for j in 0..MAX_JOINTS {
                    if i >= n || j >= n {
                        assert_eq!(m.0[i][j].to_bits(), if i == j { 1f64 } else { 0f64 }.to_bits(), "M_{i}{j}");
                        assert_eq!(c.0[i][j].to_bits(), 0u64, "C_{i}{j}");
                    }
                }
            }
            let vectors = [
                arm.gravity(&kin),
                arm.bias(&kin, &qd),
                arm.inverse_dynamics(&kin, &qd, &v, &a),
                arm.forward_dynamics_crba(&kin, &qd, &a),
                arm.forward_dynamics_aba(&kin, &qd, &a),
            ];
            for (which, vector) in vectors.iter().enumerate() {
                assert!(vector.0[..n].iter().all(|x| x.is_finite()), "vector {which}");
                assert!(vector.0[n..].iter().all(|x| x.to_bits() == 0), "vector {which}: {vector:?}");
            }
            assert!(arm.kinetic_energy(&kin, &qd).is_finite() && arm.potential_energy(&kin).is_finite());
        }
    }

    /// The largest |E(t) − E(0)| of the unforced, frictionless arm over
    /// `duration` under RK4 on (q, q̇) with step dt.
    fn energy_drift(arm: &ChainArm<f64>, q0: JointVec<f64>, qd0: JointVec<f64>, dt: f64, duration: f64) -> f64 {
        let energy = |q: &JointVec<f64>, qd: &JointVec<f64>| {
            let kin = arm.kinematics(q);
            arm.kinetic_energy(&kin, qd) + arm.potential_energy(&kin)
        };
        let zero = JointVec::zero();
        let rate = |q: &JointVec<f64>, qd: &JointVec<f64>| (*qd, arm.forward_dynamics(&arm.kinematics(q), qd, &zero));
        let (mut q, mut qd) = (q0, qd0);
        let e0 = energy(&q, &qd);
        let mut drift: f64 = 0.0;
        let steps = (duration / dt).round() as usize;
        for _ in 0..steps {
            let (k1q, k1v) = rate(&q, &qd);
            let (k2q, k2v) = rate(&(q + k1q.scale(dt / 2.0)), &(qd + k1v.scale(dt / 2.0)));
            let (k3q, k3v) = rate(&(q + k2q.scale(dt / 2.0)), &(qd + k2v.scale(dt / 2.0)));
            let (k4q, k4v) = rate(&(q + k3q.scale(dt)), &(qd + k3v.scale(dt)));
            q = q + (k1q + k2q.scale(2.0) + k3q.scale(2.0) + k4q).scale(dt / 6.0);
            qd = qd + (k1v + k2v.scale(2.0) + k3v.scale(2.0) + k4v).scale(dt / 6.0);
            drift = drift.max((energy(&q, &qd) - e0).abs());
        }
        drift
    }

    #[test]
    fn rk4_conserves_the_energy_to_fourth_order() {
        let mut rng = TestRng(8);
        for n in [2, 4, 7] {
            let arm = ChainArm::from_spec(&random_spec(&mut rng, n));
            let (q0, qd0) = (random_joint_vec(&mut rng, n, 2.0), random_joint_vec(&mut rng, n, 1.0));
            let coarse = energy_drift(&arm, q0, qd0, 0.004, 1.0);
            let fine = energy_drift(&arm, q0, qd0, 0.002, 1.0);
            let ratio = coarse / fine;
            assert!(fine < 1e-5, "n = {n}: drift {fine:e}");
            assert!((13.0..19.5).contains(&ratio), "n = {n}: halving dt shrinks the drift {coarse:e} → {fine:e} by {ratio}, not ≈ 16");
        }
    }

    /// The same body in f32 gives the f64 results to single precision.
    #[test]
    fn f32_dynamics_are_the_f64_ones_to_single_precision() {
        for (k, case) in random_cases(12, 70).iter().enumerate() {
            let single = case.arm.map(|x| x as f32);
            let to_single = |v: &JointVec<f64>| v.map(|x| x as f32);
            let kin = single.kinematics(&to_single(&case.q));
            let tau = single.inverse_dynamics(&kin, &to_single(&case.qd), &to_single(&case.v), &to_single(&case.a)).map(f64::from);
            let expected = case.arm.inverse_dynamics(&case.arm.kinematics(&case.q), &case.qd, &case.v, &case.a);
            assert!(relative_error(&tau, &expected) < 1e-4, "case {k}: f32 τ {tau:?} against {expected:?}");
            let mass_matrix = single.mass_matrix(&kin).map(f64::from);
            let expected = case.arm.mass_matrix(&case.arm.kinematics(&case.q));
            assert!(relative_matrix_error(&mass_matrix, &expected, case.arm.n) < 1e-5, "case {k}: f32 M");
        }
    }

    /// Every output of the dynamics of lane `lane`, in a fixed order (the
    /// lane tests are x86-64's so far).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    #[inline(always)]
    fn all_outputs<L: Lanes>(arm: &ChainArm<L>, q: &JointVec<L>, qd: &JointVec<L>, v: &JointVec<L>, a: &JointVec<L>) -> Vec<Vec<f64>> {
        let kin = arm.kinematics(q);
        let mut values: Vec<L> = Vec::new();
        values.extend(arm.mass_matrix(&kin).0.iter().flatten());
        values.extend(arm.coriolis_matrix(&kin, qd).0.iter().flatten());
        for vector in [
            arm.gravity(&kin),
            arm.bias(&kin, qd),
            arm.inverse_dynamics(&kin, qd, v, a),
            arm.forward_dynamics_crba(&kin, qd, a),
            arm.forward_dynamics_aba(&kin, qd, a),
        ] {
            values.extend(vector.0);
        }
        values.push(arm.kinetic_energy(&kin, qd));
        values.push(arm.potential_energy(&kin));
        (0..L::WIDTH).map(|lane| values.iter().map(|x| x.lane(lane)).collect()).collect()
    }

    /// On the AVX2 lanes, each lane gets exactly the bits of its arm's
    /// scalar f64 evaluation (arms of different parameters and states).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_lanes_are_bit_for_bit_the_scalar_evaluation() {
        use crate::numeric::lanes::F64x4;
        use crate::numeric::SimdPath;
        #[target_feature(enable = "avx2,fma")]
        fn on_avx2(cases: &[&Case]) -> Vec<Vec<f64>> {
            let arm = ChainArm::gather::<F64x4>(&cases.iter().map(|c| c.arm).collect::<Vec<_>>());
            let lanes = |get: fn(&Case) -> JointVec<f64>| VecN::from_fn(|i| F64x4::from_lanes(|lane| get(cases[lane])[i]));
            all_outputs(&arm, &lanes(|c| c.q), &lanes(|c| c.qd), &lanes(|c| c.v), &lanes(|c| c.a))
        }
        if !SimdPath::Avx2.supported() {
            eprintln!("this CPU lacks AVX2 and FMA: nothing to compare");
            return;
        }
        let cases = random_cases(9, 4 * 4 * MAX_JOINTS);
        for n in 1..=MAX_JOINTS {
            let same_n: Vec<&Case> = cases.iter().filter(|c| c.arm.n == n).collect();
            for group in same_n.chunks_exact(4) {
                // SAFETY: the CPU has AVX2 and FMA, checked above.
                let lanes = unsafe { on_avx2(group) };
                for (lane, case) in group.iter().enumerate() {
                    let scalar = &all_outputs(&case.arm, &case.q, &case.qd, &case.v, &case.a)[0];
                    for (k, (got, expected)) in lanes[lane].iter().zip(scalar).enumerate() {
                        assert_eq!(got.to_bits(), expected.to_bits(), "n = {n}, lane {lane}, output {k}: {got} against {expected}");
                    }
                }
            }
        }
    }

    #[test]
    fn gather_puts_each_arm_in_its_lane_and_pads_with_the_last() {
        let cases = random_cases(10, 3 * MAX_JOINTS);
        let arms: Vec<ChainArm<f64>> = cases.iter().filter(|c| c.arm.n == 3).map(|c| c.arm).collect();
        assert_eq!(arms.len(), 3);
        #[cfg(target_arch = "x86_64")]
        {
            use crate::numeric::lanes::F64x4;
            use crate::numeric::SimdPath;
            #[target_feature(enable = "avx2,fma")]
            fn lanes_of(arms: &[ChainArm<f64>]) -> Vec<ChainArm<f64>> {
                let gathered = ChainArm::gather::<F64x4>(arms);
                (0..4).map(|lane| gathered.map(|x| x.lane(lane))).collect()
            }
            if SimdPath::Avx2.supported() {
                // SAFETY: the CPU has AVX2 and FMA, checked above.
                let lanes = unsafe { lanes_of(&arms) };
                assert_eq!(lanes, vec![arms[0], arms[1], arms[2], arms[2]]);
            }
        }
        let single = ChainArm::gather::<f64>(&arms[1..2]);
        assert_eq!(single, arms[1]);
    }

    /// ns per call at n = 2, 3, 6, 7 (`cargo test --release --lib
    /// plant::chain -- --ignored --nocapture`): forward dynamics by CRBA +
    /// LDLᵀ and by ABA, inverse dynamics, scalar f64 and on AVX2 lanes.
    #[test]
    #[ignore]
    fn timing() {
        use std::hint::black_box;
        use std::time::Instant;
        const CALLS: usize = 200_000;
        let cases = random_cases(11, 8 * MAX_JOINTS);
        for n in [2, 3, 6, 7] {
            let case = cases.iter().find(|c| c.arm.n == n).expect("a case of every n");
            fn time<R>(q0: &JointVec<f64>, f: impl Fn(&JointVec<f64>) -> R) -> f64 {
                let start = Instant::now();
                let mut q = *q0;
                for k in 0..CALLS {
                    q[0] = k as f64 * 1e-6;
                    black_box(f(black_box(&q)));
                }
                start.elapsed().as_nanos() as f64 / CALLS as f64
            }
            let arm = &case.arm;
            let kinematics = time(&case.q, |q| arm.kinematics(q));
            let crba = time(&case.q, |q| arm.forward_dynamics_crba(&arm.kinematics(q), &case.qd, &case.a));
            let aba = time(&case.q, |q| arm.forward_dynamics_aba(&arm.kinematics(q), &case.qd, &case.a));
            let inverse = time(&case.q, |q| arm.inverse_dynamics(&arm.kinematics(q), &case.qd, &case.v, &case.a));
            println!(
                "n = {n}, f64 scalar: kinematics {kinematics:.0} ns, forward dynamics CRBA+LDLT {crba:.0} ns, ABA {aba:.0} ns, \
                 inverse dynamics {inverse:.0} ns (each including the kinematics)"
            );
        }
        #[cfg(target_arch = "x86_64")]
        {
            use crate::numeric::lanes::F64x4;
            use crate::numeric::SimdPath;
            #[target_feature(enable = "avx2,fma")]
            fn lanes(arms: &[ChainArm<f64>], q: &JointVec<f64>, qd: &JointVec<f64>, v: &JointVec<f64>, a: &JointVec<f64>) -> [f64; 6] {
                let arm = ChainArm::gather::<F64x4>(arms);
                let splat = |x: &JointVec<f64>| x.map(F64x4::from_f64);
                let (qd, v, a) = (splat(qd), splat(v), splat(a));
                let mut q = splat(q);
                let mut out = [0.0; 6];
                for (which, slot) in out.iter_mut().enumerate() {
                    let start = Instant::now();
                    for k in 0..CALLS {
                        q[0] = F64x4::from_f64(k as f64 * 1e-6);
                        let kin = arm.kinematics(black_box(&q));
                        let result = match which {
                            0 => kin.parent_to_joint[0].translation[0],
                            1 => arm.forward_dynamics_crba(&kin, &qd, &a)[0],
                            2 => arm.forward_dynamics_aba(&kin, &qd, &a)[0],
                            3 => arm.inverse_dynamics(&kin, &qd, &v, &a)[0],
                            4 => arm.mass_matrix(&kin).0[0][1],
                            _ => arm.bias(&kin, &qd)[0],
                        };
                        black_box(result);
                    }
                    *slot = start.elapsed().as_nanos() as f64 / CALLS as f64 / 4.0;
                }
                out
            }
            if SimdPath::Avx2.supported() {
                for n in [2, 3, 6, 7] {
                    let arms: Vec<ChainArm<f64>> = cases.iter().filter(|c| c.arm.n == n).take(4).map(|c| c.arm).collect();
                    let case = cases.iter().find(|c| c.arm.n == n).expect("a case of every n");
                    // SAFETY: the CPU has AVX2 and FMA, checked above.
                    let [kinematics, crba, aba, inverse, mass, bias] = unsafe { lanes(&arms, &case.q, &case.qd, &case.v, &case.a) };
                    println!(
                        "n = {n}, F64x4 lanes, per arm: kinematics {kinematics:.0} ns, forward dynamics CRBA+LDLT {crba:.0} ns \
                         (M alone {mass:.0} ns, bias alone {bias:.0} ns), ABA {aba:.0} ns, inverse dynamics {inverse:.0} ns \
                         (each including the kinematics)"
                    );
                }
            }
        }
    }
}
