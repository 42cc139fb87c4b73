// chain/dynamics.wgsl — the n-link chain's rigid-body dynamics, twin of
// src/plant/chain/dynamics.rs over the spatial algebra of
// src/plant/chain/spatial.rs: Featherstone, *Rigid Body Dynamics
// Algorithms* (2008), in link coordinates — the RNEA of Table 5.1 (`bias`),
// the two-velocity RNEA M a + C(q, q̇) v + G whose C is the
// Christoffel-consistent matrix (`inverse_dynamics`, the module docs of the
// twin give its derivation), the CRBA of Table 6.2 (`mass_matrix`) and the
// LDLᵀ solve for q̈ (`link_acceleration`). The joint's axis is its frame's
// z (the host aligns each joint frame, ChainArm::from_spec).
//
// f64 has no WGSL dot or cross builtin, so the 3-vector products are
// written out.
//
// The loops over links run to `joint_count`, a value read at run time (it
// is N), not to the constant N, so that a driver need not unroll them (the
// short loops of chain/joints.wgsl stay unrolled). On lavapipe that did not
// shorten the compile — 15 s for three joints, 220–230 s for six, either
// way, on a cold shader cache (docs/benchmarks.md) — and its iterations
// count against lavapipe's loop limiter (docs/validation.md), which the
// host's check of each arm's last step guards.

// One joint's numbers in ArmInput.joints[i] (twin: gpu::chain::JOINT_LEN and
// joint_row): its parent-to-joint rotation E₀ by rows (9) and translation r
// (3), the link's spatial inertia about the joint frame as mass, first
// moment h and rotational inertia Ī by rows (1 + 3 + 9), the armature J_m N²,
// and its motor's R, L, K, viscous and Coulomb friction; one pad.
const JOINT_LEN: u32 = 32u;
const J_ROTATION: u32 = 0u;
const J_TRANSLATION: u32 = 9u;
const J_MASS: u32 = 12u;
const J_FIRST_MOMENT: u32 = 13u;
const J_ROTATIONAL: u32 = 16u;
const J_ARMATURE: u32 = 25u;
const J_RESISTANCE: u32 = 26u;
const J_INDUCTANCE: u32 = 27u;
const J_TORQUE_CONSTANT: u32 = 28u;
const J_VISCOUS: u32 = 29u;
const J_COULOMB: u32 = 30u;

// The invocation's arm, copied from its ArmInput once by main.
var<private> joint_count: u32;
var<private> joints: array<array<real, JOINT_LEN>, N>;
var<private> gravity: vec3<real>;
// Per joint: R, L, K, 1/L, viscous and Coulomb friction.
var<private> resistance: jv;
var<private> inductance: jv;
var<private> torque_constant: jv;
var<private> inv_inductance: jv;
var<private> viscous: jv;
var<private> coulomb: jv;

fn joint_vec3(i: u32, at: u32) -> vec3<real> {
    return vec3<real>(joints[i][at], joints[i][at + 1u], joints[i][at + 2u]);
}

// A 3×3 matrix by rows.
struct M3 { r0: vec3<real>, r1: vec3<real>, r2: vec3<real> }

fn joint_m3(i: u32, at: u32) -> M3 {
    return M3(joint_vec3(i, at), joint_vec3(i, at + 3u), joint_vec3(i, at + 6u));
}

fn dot3(a: vec3<real>, b: vec3<real>) -> real {
    return a.z * b.z + (a.y * b.y + a.x * b.x);
}

fn cross3(a: vec3<real>, b: vec3<real>) -> vec3<real> {
    return vec3<real>(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

// m v, mᵀ v
fn m3_vec(m: M3, v: vec3<real>) -> vec3<real> {
    return vec3<real>(dot3(m.r0, v), dot3(m.r1, v), dot3(m.r2, v));
}

fn m3_tvec(m: M3, v: vec3<real>) -> vec3<real> {
    return m.r2 * v.z + (m.r1 * v.y + m.r0 * v.x);
}

// m − a bᵀ
fn m3_sub_outer(m: M3, a: vec3<real>, b: vec3<real>) -> M3 {
    return M3(m.r0 - b * a.x, m.r1 - b * a.y, m.r2 - b * a.z);
}

fn m3_add(a: M3, b: M3) -> M3 {
    return M3(a.r0 + b.r0, a.r1 + b.r1, a.r2 + b.r2);
}

// Eᵀ m E
fn m3_congruence(e: M3, m: M3) -> M3 {
    // m E by rows: row k of m times E = Eᵀ (row k)ᵀ.
    let me = M3(m3_tvec(e, m.r0), m3_tvec(e, m.r1), m3_tvec(e, m.r2));
    // Eᵀ (m E): row k = Σ_l E[l][k] (mE)[l].
    return M3(
        me.r2 * e.r2.x + (me.r1 * e.r1.x + me.r0 * e.r0.x),
        me.r2 * e.r2.y + (me.r1 * e.r1.y + me.r0 * e.r0.y),
        me.r2 * e.r2.z + (me.r1 * e.r1.z + me.r0 * e.r0.z),
    );
}

// Spatial motion (ω, v) and force (n, f) vectors (Featherstone §2.2–2.3).
struct Motion { w: vec3<real>, v: vec3<real> }
struct Force { n: vec3<real>, f: vec3<real> }

fn motion_add(a: Motion, b: Motion) -> Motion { return Motion(a.w + b.w, a.v + b.v); }
fn motion_scale(a: Motion, s: real) -> Motion { return Motion(a.w * s, a.v * s); }
fn force_add(a: Force, b: Force) -> Force { return Force(a.n + b.n, a.f + b.f); }
fn force_scale(a: Force, s: real) -> Force { return Force(a.n * s, a.f * s); }

// m + (ẑ rate, 0): a joint's S q̇ added.
fn plus_z_turn(m: Motion, rate: real) -> Motion {
    var out = m;
    out.w.z += rate;
    return out;
}

// m × (ẑ rate, 0)
fn cross_z(m: Motion, rate: real) -> Motion {
    let z = real(0.0);
    return Motion(vec3<real>(m.w.y * rate, -(m.w.x * rate), z), vec3<real>(m.v.y * rate, -(m.v.x * rate), z));
}

// a × m (eq. 2.31)
fn cross_motion(a: Motion, m: Motion) -> Motion {
    return Motion(cross3(a.w, m.w), cross3(a.w, m.v) + cross3(a.v, m.w));
}

// a ×* f (eq. 2.32)
fn cross_force(a: Motion, f: Force) -> Force {
    return Force(cross3(a.w, f.n) + cross3(a.v, f.f), cross3(a.w, f.f));
}

// The Plücker transform ^iX_λ(i) = rot(E) xlt(r) (eq. 2.24) as (E, r).
struct Xform { e: M3, r: vec3<real> }

// X m = (E ω, E (ω × r + v))
fn apply_motion(x: Xform, m: Motion) -> Motion {
    return Motion(m3_vec(x.e, m.w), m3_vec(x.e, cross3(m.w, x.r) + m.v));
}

// Xᵀ f = (Eᵀ n + r × Eᵀ f, Eᵀ f)
fn transpose_apply_force(x: Xform, f: Force) -> Force {
    let linear = m3_tvec(x.e, f.f);
    return Force(m3_tvec(x.e, f.n) + cross3(x.r, linear), linear);
}

// A rigid body's spatial inertia as (m, h, Ī) about a frame's origin.
struct Rigid { m: real, h: vec3<real>, i: M3 }

fn joint_body(j: u32) -> Rigid {
    return Rigid(joints[j][J_MASS], joint_vec3(j, J_FIRST_MOMENT), joint_m3(j, J_ROTATIONAL));
}

fn rigid_add(a: Rigid, b: Rigid) -> Rigid {
    return Rigid(a.m + b.m, a.h + b.h, m3_add(a.i, b.i));
}

// I m = (Ī ω + h × v, ω × h + m v)
fn rigid_mul_motion(b: Rigid, m: Motion) -> Force {
    return Force(m3_vec(b.i, m.w) + cross3(b.h, m.v), cross3(m.w, b.h) + m.v * b.m);
}

// I (ẑ, 0)
fn rigid_mul_z(b: Rigid) -> Force {
    return Force(vec3<real>(b.i.r0.z, b.i.r1.z, b.i.r2.z), vec3<real>(-b.h.y, b.h.x, 0.0));
}

// Xᵀ I X (§2.13): y = Eᵀ h, h' = y + m r, Ī' = Eᵀ Ī E − y rᵀ − r h'ᵀ + (r·y + r·h') 1.
fn transpose_apply_rigid(x: Xform, b: Rigid) -> Rigid {
    let r = x.r;
    let y = m3_tvec(x.e, b.h);
    let h = r * b.m + y;
    let diagonal = dot3(r, y) + dot3(r, h);
    var i = m3_sub_outer(m3_sub_outer(m3_congruence(x.e, b.i), y, r), r, h);
    i.r0.x += diagonal;
    i.r1.y += diagonal;
    i.r2.z += diagonal;
    return Rigid(b.m, h, i);
}

// The transforms of configuration q (twin: ChainArm::kinematics): joint i's
// E = Rz(−q_i) E₀, rows c P₀ + s P₁, c P₁ − s P₀ and P₂ of P = E₀ᵀ... by
// its stored rows: P_k is E₀'s column k.
struct Kinematics { x: array<Xform, N> }

fn kinematics(q: jv) -> Kinematics {
    var k: Kinematics;
    for (var i = 0u; i < joint_count; i++) {
        let sc = r_sin_cos(q[i]);
        let e0 = joint_m3(i, J_ROTATION);
        let p0 = vec3<real>(e0.r0.x, e0.r1.x, e0.r2.x);
        let p1 = vec3<real>(e0.r0.y, e0.r1.y, e0.r2.y);
        let p2 = vec3<real>(e0.r0.z, e0.r1.z, e0.r2.z);
        k.x[i] = Xform(M3(p1 * sc.x + p0 * sc.y, p0 * (-sc.x) + p1 * sc.y, p2), joint_vec3(i, J_TRANSLATION));
    }
    return k;
}

// M(q) by the CRBA (Table 6.2), the armature on its diagonal; by rows.
struct JointMatrix { r: array<jv, N> }

fn mass_matrix(kin: Kinematics) -> JointMatrix {
    var m: JointMatrix;
    var composite = joint_body(joint_count - 1u);
    for (var ii = 0u; ii < joint_count; ii++) {
        let i = joint_count - 1u - ii;
        if i + 1u < joint_count {
            composite = rigid_add(joint_body(i), transpose_apply_rigid(kin.x[i + 1u], composite));
        }
        var force = rigid_mul_z(composite);
        m.r[i][i] = force.n.z + joints[i][J_ARMATURE];
        for (var jj = 0u; jj < i; jj++) {
            let j = i - 1u - jj;
            force = transpose_apply_force(kin.x[j + 1u], force);
            m.r[i][j] = force.n.z;
            m.r[j][i] = force.n.z;
        }
    }
    return m;
}

fn matrix_mul_vec(m: JointMatrix, v: jv) -> jv {
    var o: jv;
    for (var i = 0u; i < joint_count; i++) { o[i] = jv_dot(m.r[i], v); }
    return o;
}

// The inward pass of the Newton–Euler forms: τ_i = S_iᵀ f_i + J_m N² a_i,
// each body's force carried to its parent.
fn project_inward(kin: Kinematics, forces_in: array<Force, N>, a: jv) -> jv {
    var forces = forces_in;
    var tau: jv;
    for (var ii = 0u; ii < joint_count; ii++) {
        let i = joint_count - 1u - ii;
        tau[i] = joints[i][J_ARMATURE] * a[i] + forces[i].n.z;
        if i > 0u {
            forces[i - 1u] = force_add(forces[i - 1u], transpose_apply_force(kin.x[i], forces[i]));
        }
    }
    return tau;
}

// The fictitious base acceleration −g (Featherstone §5.3).
fn base_acceleration() -> Motion {
    return Motion(vec3<real>(0.0), -gravity);
}

// C(q, q̇) q̇ + G(q): the RNEA of Table 5.1 at q̈ = 0.
fn bias(kin: Kinematics, qd: jv) -> jv {
    var forces: array<Force, N>;
    var velocity = Motion(vec3<real>(0.0), vec3<real>(0.0));
    var acceleration = base_acceleration();
    for (var i = 0u; i < joint_count; i++) {
        let x = kin.x[i];
        velocity = plus_z_turn(apply_motion(x, velocity), qd[i]);
        acceleration = motion_add(apply_motion(x, acceleration), cross_z(velocity, qd[i]));
        let body = joint_body(i);
        forces[i] = force_add(rigid_mul_motion(body, acceleration), cross_force(velocity, rigid_mul_motion(body, velocity)));
    }
    return project_inward(kin, forces, jv());
}

// M(q) a + C(q, q̇) v + G(q) in O(n): v_i = J_i q̇, w_i = J_i v,
// α_i = J_i a + J̇_i v − g, f_i = I_i (α_i + ½ v_i × w_i) + ½ (v_i ×* I_i w_i
// + w_i ×* I_i v_i) (twin: two_velocity_rnea).
fn inverse_dynamics(kin: Kinematics, qd: jv, v: jv, a: jv) -> jv {
    var forces: array<Force, N>;
    var velocity = Motion(vec3<real>(0.0), vec3<real>(0.0));
    var reference = velocity;
    var acceleration = base_acceleration();
    for (var i = 0u; i < joint_count; i++) {
        let x = kin.x[i];
        velocity = plus_z_turn(apply_motion(x, velocity), qd[i]);
        reference = plus_z_turn(apply_motion(x, reference), v[i]);
        acceleration = motion_add(plus_z_turn(apply_motion(x, acceleration), a[i]), cross_z(reference, qd[i]));
        let body = joint_body(i);
        let gyroscopic = force_add(cross_force(velocity, rigid_mul_motion(body, reference)), cross_force(reference, rigid_mul_motion(body, velocity)));
        forces[i] = force_add(
            rigid_mul_motion(body, motion_add(acceleration, motion_scale(cross_motion(velocity, reference), 0.5))),
            force_scale(gyroscopic, 0.5),
        );
    }
    return project_inward(kin, forces, a);
}

// M x = b for the symmetric positive definite M by LDLᵀ (twin: MatN::solve_spd).
fn solve_spd(m: JointMatrix, b: jv) -> jv {
    var lower: array<jv, N>;
    var scaled: array<jv, N>;
    var inv_pivot: jv;
    for (var j = 0u; j < joint_count; j++) {
        for (var i = j; i < joint_count; i++) {
            var s = m.r[i][j];
            for (var k = 0u; k < j; k++) {
                s = s - scaled[i][k] * lower[j][k];
            }
            if i == j {
                inv_pivot[j] = 1.0 / s;
            } else {
                scaled[i][j] = s;
                lower[i][j] = s * inv_pivot[j];
            }
        }
    }
    var x: jv;
    for (var i = 0u; i < joint_count; i++) {
        var s = b[i];
        for (var k = 0u; k < i; k++) {
            s = s - lower[i][k] * x[k];
        }
        x[i] = s;
    }
    for (var i = 0u; i < joint_count; i++) {
        x[i] *= inv_pivot[i];
    }
    for (var ii = 0u; ii < joint_count; ii++) {
        let i = joint_count - 1u - ii;
        var s = x[i];
        for (var k = i + 1u; k < joint_count; k++) {
            s = s - lower[k][i] * x[k];
        }
        x[i] = s;
    }
    return x;
}

// Viscous plus smooth Coulomb friction (without a Coulomb level in the batch
// the tanh terms are not compiled).
fn friction(qd: jv, inv_vs: real) -> jv {
    var f = jv_mul(viscous, qd);
    if HAS_COULOMB {
        for (var j = 0u; j < joint_count; j++) {
            f[j] += coulomb[j] * r_tanh(qd[j] * inv_vs);
        }
    }
    return f;
}

// eq. (8): q̈ = M⁻¹ (K I − F − T_L − (C q̇ + G)), with M at kin given.
fn link_acceleration(kin: Kinematics, m: JointMatrix, qd: jv, current: jv, t_l: jv) -> jv {
    let drive = jv_sub(jv_sub(jv_mul(torque_constant, current), friction(qd, cfg.inv_vs)), t_l);
    return solve_spd(m, jv_sub(drive, bias(kin, qd)));
}
