//! Spatial vector algebra for the chain's dynamics, after Featherstone,
//! *Rigid Body Dynamics Algorithms* (Springer 2008), chapter 2: motion and
//! force vectors in Plücker coordinates (angular part first), the Plücker
//! transform X = rot(E) xlt(r) of eq. 2.24 kept as its pair (E, r), and
//! spatial inertias in the compact forms the algorithms need.
//!
//! Everything is generic over [`Real`] and written without a value-dependent
//! branch, so that one text runs on f64, f32, dual numbers and SIMD lanes of
//! several arms. Nothing allocates; everything the step loop reaches is
//! `#[inline(always)]`.
//!
//! Every product that is summed is a fused multiply-add ([`Real::mul_add`],
//! rounded once): a dot product a·b is fma(a₂, b₂, fma(a₁, b₁, a₀b₀)). On
//! the SIMD lanes that is one instruction for two flops; every type rounds
//! the same way, so the lanes still give the scalar evaluation's bits.

// Real through the chain module, which names it for its own docs.
use super::{M3, V3};
use crate::numeric::Real;

// ------------------------------------------------------------ 3-vectors

/// a + b.
#[inline(always)]
pub(crate) fn add3<T: Real>(a: V3<T>, b: V3<T>) -> V3<T> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a − b.
#[inline(always)]
pub(crate) fn sub3<T: Real>(a: V3<T>, b: V3<T>) -> V3<T> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// s·a.
#[inline(always)]
pub(crate) fn scale3<T: Real>(a: V3<T>, s: T) -> V3<T> {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// s·a + b, fused.
#[inline(always)]
pub(crate) fn scale_add3<T: Real>(a: V3<T>, s: T, b: V3<T>) -> V3<T> {
    [a[0].mul_add(s, b[0]), a[1].mul_add(s, b[1]), a[2].mul_add(s, b[2])]
}

/// a·b + c, fused.
#[inline(always)]
pub(crate) fn dot3_add<T: Real>(a: V3<T>, b: V3<T>, c: T) -> T {
    a[2].mul_add(b[2], a[1].mul_add(b[1], a[0].mul_add(b[0], c)))
}

/// a·b.
#[inline(always)]
pub(crate) fn dot3<T: Real>(a: V3<T>, b: V3<T>) -> T {
    a[2].mul_add(b[2], a[1].mul_add(b[1], a[0] * b[0]))
}

/// a × b.
#[inline(always)]
pub(crate) fn cross3<T: Real>(a: V3<T>, b: V3<T>) -> V3<T> {
    [a[1].mul_add(b[2], -(a[2] * b[1])), a[2].mul_add(b[0], -(a[0] * b[2])), a[0].mul_add(b[1], -(a[1] * b[0]))]
}

/// a × b + c, fused.
#[inline(always)]
pub(crate) fn cross3_add<T: Real>(a: V3<T>, b: V3<T>, c: V3<T>) -> V3<T> {
    [
        a[1].mul_add(b[2], (-a[2]).mul_add(b[1], c[0])),
        a[2].mul_add(b[0], (-a[0]).mul_add(b[2], c[1])),
        a[0].mul_add(b[1], (-a[1]).mul_add(b[0], c[2])),
    ]
}

/// The zero 3-vector.
#[inline(always)]
pub(crate) fn zero3<T: Real>() -> V3<T> {
    [T::zero(); 3]
}

// ------------------------------------------------------------ 3×3 matrices

/// The zero 3×3 matrix.
#[inline(always)]
pub(crate) fn zero33<T: Real>() -> M3<T> {
    [[T::zero(); 3]; 3]
}

/// The 3×3 identity.
#[inline(always)]
pub(crate) fn identity33<T: Real>() -> M3<T> {
    let (o, z) = (T::one(), T::zero());
    [[o, z, z], [z, o, z], [z, z, o]]
}

/// m v.
#[inline(always)]
pub(crate) fn mat3_vec<T: Real>(m: &M3<T>, v: V3<T>) -> V3<T> {
    [dot3(m[0], v), dot3(m[1], v), dot3(m[2], v)]
}

/// m v + c, fused.
#[inline(always)]
pub(crate) fn mat3_vec_add<T: Real>(m: &M3<T>, v: V3<T>, c: V3<T>) -> V3<T> {
    [dot3_add(m[0], v, c[0]), dot3_add(m[1], v, c[1]), dot3_add(m[2], v, c[2])]
}

/// mᵀ v.
#[inline(always)]
pub(crate) fn mat3_transpose_vec<T: Real>(m: &M3<T>, v: V3<T>) -> V3<T> {
    scale_add3(m[2], v[2], scale_add3(m[1], v[1], scale3(m[0], v[0])))
}

/// mᵀ v + c, fused.
#[inline(always)]
pub(crate) fn mat3_transpose_vec_add<T: Real>(m: &M3<T>, v: V3<T>, c: V3<T>) -> V3<T> {
    scale_add3(m[2], v[2], scale_add3(m[1], v[1], scale_add3(m[0], v[0], c)))
}

/// mᵀ.
#[inline(always)]
pub(crate) fn transpose33<T: Real>(m: &M3<T>) -> M3<T> {
    [[m[0][0], m[1][0], m[2][0]], [m[0][1], m[1][1], m[2][1]], [m[0][2], m[1][2], m[2][2]]]
}

/// a b.
#[inline(always)]
pub(crate) fn mat3_mul<T: Real>(a: &M3<T>, b: &M3<T>) -> M3<T> {
    [mat3_transpose_vec(b, a[0]), mat3_transpose_vec(b, a[1]), mat3_transpose_vec(b, a[2])]
}

/// a + b.
#[inline(always)]
pub(crate) fn add33<T: Real>(a: &M3<T>, b: &M3<T>) -> M3<T> {
    [add3(a[0], b[0]), add3(a[1], b[1]), add3(a[2], b[2])]
}

/// a − b.
#[inline(always)]
pub(crate) fn sub33<T: Real>(a: &M3<T>, b: &M3<T>) -> M3<T> {
    [sub3(a[0], b[0]), sub3(a[1], b[1]), sub3(a[2], b[2])]
}

/// s·a.
#[inline(always)]
pub(crate) fn scale33<T: Real>(a: &M3<T>, s: T) -> M3<T> {
    [scale3(a[0], s), scale3(a[1], s), scale3(a[2], s)]
}

/// m − a bᵀ, fused.
#[inline(always)]
pub(crate) fn sub_outer3<T: Real>(m: &M3<T>, a: V3<T>, b: V3<T>) -> M3<T> {
    [scale_add3(b, -a[0], m[0]), scale_add3(b, -a[1], m[1]), scale_add3(b, -a[2], m[2])]
}

/// Eᵀ m E, the congruence that re-expresses a tensor given in the
/// coordinates E maps into in the coordinates E maps from.
#[inline(always)]
pub(crate) fn congruence33<T: Real>(e: &M3<T>, m: &M3<T>) -> M3<T> {
    mat3_mul(&transpose33(e), &mat3_mul(m, e))
}

/// r× m: each column of m crossed with r on the left.
#[inline(always)]
pub(crate) fn skew_mul<T: Real>(r: V3<T>, m: &M3<T>) -> M3<T> {
    let columns = transpose33(m);
    transpose33(&[cross3(r, columns[0]), cross3(r, columns[1]), cross3(r, columns[2])])
}

/// m r×: each row x of m becomes x r× = x × r (as a row).
#[inline(always)]
pub(crate) fn mul_skew<T: Real>(m: &M3<T>, r: V3<T>) -> M3<T> {
    [cross3(m[0], r), cross3(m[1], r), cross3(m[2], r)]
}

/// The skew-symmetric matrix a× with (a×) b = a × b.
#[inline(always)]
pub(crate) fn skew<T: Real>(a: V3<T>) -> M3<T> {
    let z = T::zero();
    [[z, -a[2], a[1]], [a[2], z, -a[0]], [-a[1], a[0], z]]
}

/// The rotation matrix of angle θ about the unit axis `a`, from (sin θ, cos
/// θ), by Rodrigues' formula R = c·1 + s·a× + (1 − c)·a aᵀ: it maps the
/// rotated frame's coordinates to the unrotated frame's, so that Rᵀ is the
/// E of a revolute joint's X_J about an arbitrary axis (Featherstone Table
/// 4.1 gives it for the coordinate axes). The tests' rotations.
#[cfg(test)]
#[inline(always)]
pub(crate) fn axis_rotation<T: Real>(a: V3<T>, sin: T, cos: T) -> M3<T> {
    let versine = T::one() - cos;
    let (sa, va) = (scale3(a, sin), scale3(a, versine));
    [
        [cos + va[0] * a[0], va[0] * a[1] - sa[2], va[0] * a[2] + sa[1]],
        [va[1] * a[0] + sa[2], cos + va[1] * a[1], va[1] * a[2] - sa[0]],
        [va[2] * a[0] - sa[1], va[2] * a[1] + sa[0], cos + va[2] * a[2]],
    ]
}

// ------------------------------------------------------ spatial vectors

/// A spatial motion vector (ω, v_O): angular velocity and the velocity of the
/// body-fixed point at the frame's origin (Featherstone §2.2, eq. 2.4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Motion<T> {
    pub angular: V3<T>,
    pub linear: V3<T>,
}

/// A spatial force vector (n_O, f): moment about the frame's origin and
/// resultant force (Featherstone §2.3, eq. 2.6).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Force<T> {
    pub moment: V3<T>,
    pub linear: V3<T>,
}

impl<T: Real> Motion<T> {
    #[inline(always)]
    pub(crate) fn zero() -> Self {
        Self { angular: zero3(), linear: zero3() }
    }
    /// self + (ẑ rate, 0), written out: the joint's S q̇ added.
    #[inline(always)]
    pub(crate) fn plus_z_turn(self, rate: T) -> Self {
        let mut out = self;
        out.angular[2] += rate;
        out
    }
    /// self × (ẑ rate, 0) = rate (ω_y, −ω_x, 0; v_y, −v_x, 0): the motion
    /// cross product with a joint's S q̇, written out.
    #[inline(always)]
    pub(crate) fn cross_z(self, rate: T) -> Self {
        let (w, v) = (self.angular, self.linear);
        Self { angular: [w[1] * rate, -(w[0] * rate), T::zero()], linear: [v[1] * rate, -(v[0] * rate), T::zero()] }
    }
    /// A pure linear motion (the fictitious base acceleration −g, §5.3).
    #[inline(always)]
    pub(crate) fn linear(linear: V3<T>) -> Self {
        Self { angular: zero3(), linear }
    }
    #[inline(always)]
    pub(crate) fn add(self, o: Self) -> Self {
        Self { angular: add3(self.angular, o.angular), linear: add3(self.linear, o.linear) }
    }
    #[inline(always)]
    pub(crate) fn scale(self, s: T) -> Self {
        Self { angular: scale3(self.angular, s), linear: scale3(self.linear, s) }
    }
    /// self × m, the motion cross product (Featherstone §2.9, eq. 2.31):
    /// (ω × m_ω, ω × m_v + v × m_ω).
    #[inline(always)]
    pub(crate) fn cross_motion(self, m: Self) -> Self {
        Self { angular: cross3(self.angular, m.angular), linear: cross3_add(self.angular, m.linear, cross3(self.linear, m.angular)) }
    }
    /// self ×* f, the force cross product (Featherstone §2.9, eq. 2.32):
    /// (ω × n + v × f, ω × f).
    #[inline(always)]
    pub(crate) fn cross_force(self, f: Force<T>) -> Force<T> {
        Force { moment: cross3_add(self.angular, f.moment, cross3(self.linear, f.linear)), linear: cross3(self.angular, f.linear) }
    }
    /// The scalar product m·f, a power (Featherstone §2.4).
    #[inline(always)]
    pub(crate) fn dot(self, f: Force<T>) -> T {
        dot3_add(self.angular, f.moment, dot3(self.linear, f.linear))
    }
}

impl<T: Real> Force<T> {
    #[inline(always)]
    pub(crate) fn zero() -> Self {
        Self { moment: zero3(), linear: zero3() }
    }
    #[inline(always)]
    pub(crate) fn add(self, o: Self) -> Self {
        Self { moment: add3(self.moment, o.moment), linear: add3(self.linear, o.linear) }
    }
    #[inline(always)]
    pub(crate) fn scale(self, s: T) -> Self {
        Self { moment: scale3(self.moment, s), linear: scale3(self.linear, s) }
    }
}

// ------------------------------------------------------ Plücker transforms

/// The Plücker transform ^BX_A = rot(E) xlt(r) (Featherstone eq. 2.24): from
/// frame A's coordinates to frame B's, where r is B's origin in A's
/// coordinates and E rotates A's coordinates into B's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Transform<T> {
    /// E.
    pub rotation: M3<T>,
    /// r.
    pub translation: V3<T>,
}

impl<T: Real> Transform<T> {
    /// The identity (padding joints).
    #[inline(always)]
    pub(crate) fn identity() -> Self {
        Self { rotation: identity33(), translation: zero3() }
    }
    /// X m = (E ω, E (v − r × ω)) (Featherstone §2.8, the (E, r) form of eq. 2.24).
    #[inline(always)]
    pub(crate) fn apply_motion(&self, m: Motion<T>) -> Motion<T> {
        Motion {
            angular: mat3_vec(&self.rotation, m.angular),
            // v − r × ω = ω × r + v.
            linear: mat3_vec(&self.rotation, cross3_add(m.angular, self.translation, m.linear)),
        }
    }
    /// Xᵀ f, a force in B's coordinates carried back to A's (Xᵀ = ^AX_B*,
    /// Featherstone §2.8): (Eᵀ n + r × Eᵀ f, Eᵀ f).
    #[inline(always)]
    pub(crate) fn transpose_apply_force(&self, f: Force<T>) -> Force<T> {
        let linear = mat3_transpose_vec(&self.rotation, f.linear);
        Force { moment: mat3_transpose_vec_add(&self.rotation, f.moment, cross3(self.translation, linear)), linear }
    }
    /// Xᵀ I X, a rigid-body inertia in B's coordinates re-expressed in A's
    /// (Featherstone §2.13, the (m, h, Ī) form): with y = Eᵀ h,
    /// h' = y + m r and Ī' = Eᵀ Ī E − r× y× − y× r× − m r× r×, written
    /// out with a× b× = b aᵀ − (a·b) 1.
    #[inline(always)]
    pub(crate) fn transpose_apply_rigid(&self, inertia: &RigidInertia<T>) -> RigidInertia<T> {
        let r = self.translation;
        let y = mat3_transpose_vec(&self.rotation, inertia.first_moment);
        let m = inertia.mass;
        let rotated = congruence33(&self.rotation, &inertia.rotational);
        // Ī' = Eᵀ Ī E + (2 r·y + m r·r) 1 − y rᵀ − r yᵀ − m r rᵀ = ... − y rᵀ − r (y + m r)ᵀ.
        let h = scale_add3(r, m, y);
        let diagonal = dot3_add(r, y, dot3(r, h));
        let mut rotational = sub_outer3(&sub_outer3(&rotated, y, r), r, h);
        for (k, row) in rotational.iter_mut().enumerate() {
            row[k] += diagonal;
        }
        RigidInertia { mass: m, first_moment: h, rotational }
    }
    /// Xᵀ I^A X, an articulated-body inertia in B's coordinates re-expressed
    /// in A's (Featherstone §7.3, the congruence of Table 7.1's inward pass),
    /// with X = rot(E) xlt(r): rotate each block, A' = Eᵀ A E, H' = Eᵀ H E,
    /// B' = Eᵀ B E, then translate: A'' = A' + r× H'ᵀ − H' r× − r× B' r×,
    /// H'' = H' + r× B', B'' = B'.
    #[inline(always)]
    pub(crate) fn transpose_apply_articulated(&self, inertia: &ArticulatedInertia<T>) -> ArticulatedInertia<T> {
        let r = self.translation;
        let e = &self.rotation;
        let angular = congruence33(e, &inertia.angular);
        let coupling = congruence33(e, &inertia.coupling);
        let linear = congruence33(e, &inertia.linear);
        let r_b = skew_mul(r, &linear);
        let r_ht = skew_mul(r, &transpose33(&coupling));
        // −H' r× − r× B' r× = −(H' + r× B') r×.
        let coupling_out = add33(&coupling, &r_b);
        let angular_out = sub33(&add33(&angular, &r_ht), &mul_skew(&coupling_out, r));
        ArticulatedInertia { angular: angular_out, coupling: coupling_out, linear }
    }
}

// ------------------------------------------------------ spatial inertias

/// A rigid body's spatial inertia about a frame's origin, in the compact
/// form of Featherstone §2.13 (eq. 2.62–2.63): mass m, first moment h = m c
/// (c the center of mass) and rotational inertia about the origin
/// Ī = I_c − m c× c×. As a 6×6 matrix, [Ī, h×; h×ᵀ, m 1].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct RigidInertia<T> {
    pub mass: T,
    pub first_moment: V3<T>,
    pub rotational: M3<T>,
}

impl<T: Real> RigidInertia<T> {
    /// Mass m, center of mass c and rotational inertia I_c about it (eq. 2.63).
    #[inline(always)]
    pub(crate) fn from_center_of_mass(mass: T, com: V3<T>, inertia_about_com: &M3<T>) -> Self {
        let h = scale3(com, mass);
        // −m c× c× = m (c·c 1 − c cᵀ).
        let mut rotational = sub_outer3(inertia_about_com, h, com);
        let diagonal = dot3(h, com);
        for (k, row) in rotational.iter_mut().enumerate() {
            row[k] += diagonal;
        }
        Self { mass, first_moment: h, rotational }
    }
    /// I m = (Ī ω + h × v, m v − h × ω).
    #[inline(always)]
    pub(crate) fn mul_motion(&self, m: Motion<T>) -> Force<T> {
        Force {
            moment: mat3_vec_add(&self.rotational, m.angular, cross3(self.first_moment, m.linear)),
            linear: cross3_add(m.angular, self.first_moment, scale3(m.linear, self.mass)),
        }
    }
    /// I S for a revolute joint about its frame's z, S = (ẑ, 0): (Ī ẑ, ẑ × h).
    #[inline(always)]
    pub(crate) fn mul_z(&self) -> Force<T> {
        let (i, h) = (&self.rotational, self.first_moment);
        Force { moment: [i[0][2], i[1][2], i[2][2]], linear: [-h[1], h[0], T::zero()] }
    }
    /// The zero inertia (padding links).
    #[inline(always)]
    pub(crate) fn zero() -> Self {
        Self { mass: T::zero(), first_moment: zero3(), rotational: zero33() }
    }
    /// Every number converted by `f`.
    #[inline(always)]
    pub(crate) fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> RigidInertia<U> {
        RigidInertia {
            mass: f(self.mass),
            first_moment: crate::numeric::map_array(&self.first_moment, f),
            rotational: crate::numeric::map_array(
                &self.rotational,
                #[inline(always)]
                |row| crate::numeric::map_array(&row, f),
            ),
        }
    }
    #[inline(always)]
    pub(crate) fn add(&self, o: &Self) -> Self {
        Self {
            mass: self.mass + o.mass,
            first_moment: add3(self.first_moment, o.first_moment),
            rotational: add33(&self.rotational, &o.rotational),
        }
    }
}

/// An articulated-body inertia (Featherstone §7.2), a symmetric 6×6 matrix
/// [A, H; Hᵀ, B] acting on (ω, v) as (A ω + H v, Hᵀ ω + B v).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ArticulatedInertia<T> {
    pub angular: M3<T>,
    pub coupling: M3<T>,
    pub linear: M3<T>,
}

impl<T: Real> ArticulatedInertia<T> {
    /// A rigid body's inertia as a 6×6 matrix: A = Ī, H = h×, B = m 1.
    #[inline(always)]
    pub(crate) fn from_rigid(inertia: &RigidInertia<T>) -> Self {
        Self { angular: inertia.rotational, coupling: skew(inertia.first_moment), linear: scale33(&identity33(), inertia.mass) }
    }
    #[inline(always)]
    pub(crate) fn mul_motion(&self, m: Motion<T>) -> Force<T> {
        Force {
            moment: mat3_vec_add(&self.angular, m.angular, mat3_vec(&self.coupling, m.linear)),
            linear: mat3_transpose_vec_add(&self.coupling, m.angular, mat3_vec(&self.linear, m.linear)),
        }
    }
    /// I^A (ẑ, 0) = (A ẑ, Hᵀ ẑ): Table 7.1's U_i = I^A_i S_i in the joint's
    /// aligned frame.
    #[inline(always)]
    pub(crate) fn mul_z(&self) -> Force<T> {
        let (a, h) = (&self.angular, &self.coupling);
        Force { moment: [a[0][2], a[1][2], a[2][2]], linear: h[2] }
    }
    /// self − s u uᵀ, the articulated inertia less the joint's projection
    /// (Table 7.1: I^a = I^A − U D⁻¹ Uᵀ, with s = D⁻¹).
    #[inline(always)]
    pub(crate) fn sub_outer(&self, u: Force<T>, s: T) -> Self {
        let scaled = u.scale(s);
        Self {
            angular: sub_outer3(&self.angular, u.moment, scaled.moment),
            coupling: sub_outer3(&self.coupling, u.moment, scaled.linear),
            linear: sub_outer3(&self.linear, u.linear, scaled.linear),
        }
    }
    #[inline(always)]
    pub(crate) fn add_articulated(&self, o: &Self) -> Self {
        Self {
            angular: add33(&self.angular, &o.angular),
            coupling: add33(&self.coupling, &o.coupling),
            linear: add33(&self.linear, &o.linear),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 6×6 matrix of a transform, eq. 2.24: [E, 0; −E r×, E].
    fn transform_matrix(x: &Transform<f64>) -> [[f64; 6]; 6] {
        let e = x.rotation;
        let e_rx = mat3_mul(&e, &skew(x.translation));
        let mut out = [[0.0; 6]; 6];
        for i in 0..3 {
            for j in 0..3 {
                out[i][j] = e[i][j];
                out[i + 3][j + 3] = e[i][j];
                out[i + 3][j] = -e_rx[i][j];
            }
        }
        out
    }

    fn articulated_matrix(a: &ArticulatedInertia<f64>) -> [[f64; 6]; 6] {
        let mut out = [[0.0; 6]; 6];
        for i in 0..3 {
            for j in 0..3 {
                out[i][j] = a.angular[i][j];
                out[i][j + 3] = a.coupling[i][j];
                out[i + 3][j] = a.coupling[j][i];
                out[i + 3][j + 3] = a.linear[i][j];
            }
        }
        out
    }

    fn mul6(a: &[[f64; 6]; 6], b: &[[f64; 6]; 6]) -> [[f64; 6]; 6] {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..6).map(|k| a[i][k] * b[k][j]).sum()))
    }

    fn transpose6(a: &[[f64; 6]; 6]) -> [[f64; 6]; 6] {
        std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]))
    }

    fn sample_transform() -> Transform<f64> {
        let axis = {
            let a = [0.3, -0.5, 0.8];
            let n = dot3(a, a).sqrt();
            scale3(a, 1.0 / n)
        };
        let (s, c) = 0.7f64.sin_cos();
        Transform { rotation: axis_rotation(axis, s, c), translation: [0.2, -0.4, 1.1] }
    }

    fn sample_inertia() -> RigidInertia<f64> {
        let i_c = [[0.3, 0.01, -0.02], [0.01, 0.25, 0.03], [-0.02, 0.03, 0.2]];
        RigidInertia::from_center_of_mass(2.5, [0.1, -0.3, 0.2], &i_c)
    }

    fn max_abs_difference(a: &[[f64; 6]; 6], b: &[[f64; 6]; 6]) -> f64 {
        (0..36).map(|k| (a[k / 6][k % 6] - b[k / 6][k % 6]).abs()).fold(0.0, f64::max)
    }

    /// The closed forms of Xᵀ I X (rigid and articulated) are the 6×6 products.
    #[test]
    fn inertia_transforms_are_the_matrix_congruence() {
        let x = sample_transform();
        let xm = transform_matrix(&x);
        let rigid = sample_inertia();
        let expected = mul6(&transpose6(&xm), &mul6(&articulated_matrix(&ArticulatedInertia::from_rigid(&rigid)), &xm));
        let got = articulated_matrix(&ArticulatedInertia::from_rigid(&x.transpose_apply_rigid(&rigid)));
        assert!(max_abs_difference(&expected, &got) < 1e-14, "rigid: {expected:?} against {got:?}");

        let u = Force { moment: [0.4, 0.1, -0.3], linear: [0.2, -0.6, 0.5] };
        let articulated = ArticulatedInertia::from_rigid(&rigid).sub_outer(u, 0.7);
        let expected = mul6(&transpose6(&xm), &mul6(&articulated_matrix(&articulated), &xm));
        let got = articulated_matrix(&x.transpose_apply_articulated(&articulated));
        assert!(max_abs_difference(&expected, &got) < 1e-14, "articulated: {expected:?} against {got:?}");
    }

    /// X m and Xᵀ f are the 6×6 products, and the power m·f is invariant:
    /// (X m)·f' = m·(Xᵀ f').
    #[test]
    fn transforms_act_as_their_matrices() {
        let x = sample_transform();
        let xm = transform_matrix(&x);
        let m = Motion { angular: [0.3, -0.2, 0.9], linear: [1.1, 0.4, -0.7] };
        let got = x.apply_motion(m);
        let flat = [m.angular, m.linear].concat();
        for (i, row) in xm.iter().enumerate() {
            let expected: f64 = row.iter().zip(&flat).map(|(x, m)| x * m).sum();
            let value = if i < 3 { got.angular[i] } else { got.linear[i - 3] };
            assert!((expected - value).abs() < 1e-14);
        }
        let f = Force { moment: [0.5, 0.2, -0.1], linear: [-0.3, 0.8, 0.6] };
        assert!((got.dot(f) - m.dot(x.transpose_apply_force(f))).abs() < 1e-14);
    }

    /// The cross products are each other's dual: (v × m)·f = −m·(v ×* f).
    #[test]
    fn cross_products_are_dual() {
        let v = Motion { angular: [0.3, -0.2, 0.9], linear: [1.1, 0.4, -0.7] };
        let m = Motion { angular: [-0.6, 0.1, 0.2], linear: [0.3, 0.3, 0.5] };
        let f = Force { moment: [0.5, 0.2, -0.1], linear: [-0.3, 0.8, 0.6] };
        let lhs = v.cross_motion(m).dot(f);
        let rhs = -m.dot(v.cross_force(f));
        assert!((lhs - rhs).abs() < 1e-14 && lhs.abs() > 0.01, "{lhs} against {rhs}");
    }

    /// Rodrigues' rotation is orthonormal, fixes its axis and turns by the angle.
    #[test]
    fn axis_rotation_is_a_rotation_about_its_axis() {
        let x = sample_transform();
        let r = x.rotation;
        let rrt = mat3_mul(&r, &transpose33(&r));
        for (i, row) in rrt.iter().enumerate() {
            for (j, entry) in row.iter().enumerate() {
                assert!((entry - if i == j { 1.0 } else { 0.0 }).abs() < 1e-15);
            }
        }
        let axis = scale3([0.3, -0.5, 0.8], 1.0 / dot3([0.3, -0.5, 0.8], [0.3, -0.5, 0.8]).sqrt());
        let fixed = mat3_vec(&r, axis);
        assert!(dot3(sub3(fixed, axis), sub3(fixed, axis)) < 1e-30);
        let trace = r[0][0] + r[1][1] + r[2][2];
        assert!((trace - (1.0 + 2.0 * 0.7f64.cos())).abs() < 1e-15);
    }
}
