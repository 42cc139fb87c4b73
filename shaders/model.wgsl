// model.wgsl — the plant, twin of src/plant/model.rs: the two-link arm in
// a vertical plane with DC motors (model.md §1, paper eq. 8, 9, 62), plain and
// on dual numbers (the corrective controller's model terms).

struct Params {
    l1: real, l2: real, m1: real, m2: real, fd1: real, fd2: real, fs1: real, fs2: real, g: real,
    L1: real, L2: real, R1: real, R2: real, K1: real, K2: real,
}

fn params_from(a: array<real, 16>) -> Params {
    return Params(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12], a[13], a[14]);
}

fn inductance(p: Params) -> vec2<real> { return vec2<real>(p.L1, p.L2); }
fn resistance(p: Params) -> vec2<real> { return vec2<real>(p.R1, p.R2); }
fn torque_constant(p: Params) -> vec2<real> { return vec2<real>(p.K1, p.K2); }

struct M2 { a11: real, a12: real, a21: real, a22: real }

fn m2_mul_vec(m: M2, v: vec2<real>) -> vec2<real> {
    return vec2<real>(m.a11 * v.x + m.a12 * v.y, m.a21 * v.x + m.a22 * v.y);
}

fn m2_solve(m: M2, b: vec2<real>) -> vec2<real> {
    let inv_det = 1.0 / (m.a11 * m.a22 - m.a12 * m.a21);
    return vec2<real>((m.a22 * b.x - m.a12 * b.y) * inv_det, (m.a11 * b.y - m.a21 * b.x) * inv_det);
}

fn mass_matrix_at_cos(p: Params, c2: real) -> M2 {
    let m22 = p.l2 * p.l2 * p.m2;
    let l1l2m2c2 = p.l1 * p.l2 * p.m2 * c2;
    let m12 = m22 + l1l2m2c2;
    let m11 = m22 + l1l2m2c2 + l1l2m2c2 + p.l1 * p.l1 * (p.m1 + p.m2);
    return M2(m11, m12, m12, m22);
}

// The trigonometry of q that M, Vm and G need: one sin/cos pair per joint,
// cos(q1 + q2) by angle addition.
struct Trig { c1: real, c2: real, s2: real, c12: real }

fn trig_of(q: vec2<real>) -> Trig {
    let sc1 = r_sin_cos(q.x);
    let sc2 = r_sin_cos(q.y);
    return Trig(sc1.y, sc2.y, sc2.x, sc1.y * sc2.y - sc1.x * sc2.x);
}

// The trigonometry of q = q_d − e from that of q_d (the step table) and short
// polynomials in the small e (twin: Trig::near); |e| > 1/16 takes the direct
// sin/cos.
fn sin_cos_near(sin_d: real, cos_d: real, q: real, e: real) -> vec2<real> {
    let z = e * e;
    let sin_e = e * (1.0 + z * (-1.0 / 6.0 + z * (1.0 / 120.0 + z * (-1.0 / 5040.0 + z * (1.0 / 362880.0)))));
    let cos_e = 1.0 + z * (-0.5 + z * (1.0 / 24.0 + z * (-1.0 / 720.0 + z * (1.0 / 40320.0))));
    if abs(e) < 1.0 / 16.0 {
        return vec2<real>(sin_d * cos_e - cos_d * sin_e, cos_d * cos_e + sin_d * sin_e);
    }
    return r_sin_cos(q);
}

fn trig_near(sin_d: vec2<real>, cos_d: vec2<real>, q: vec2<real>, e: vec2<real>) -> Trig {
    let sc1 = sin_cos_near(sin_d.x, cos_d.x, q.x, e.x);
    let sc2 = sin_cos_near(sin_d.y, cos_d.y, q.y, e.y);
    return Trig(sc1.y, sc2.y, sc2.x, sc1.y * sc2.y - sc1.x * sc2.x);
}

// eq. (8), (62), with q's trigonometry given
fn plant_derivative_trig(p: Params, inv_vs: real, trig: Trig, x: State, u_e: vec2<real>, t_l: vec2<real>, t_e: vec2<real>) -> State {
    let qdd = link_acceleration_trig(p, inv_vs, trig, mass_matrix_at_cos(p, trig.c2), x.qd, x.i, t_l);
    let di = (u_e - resistance(p) * x.i - torque_constant(p) * x.qd - t_e) * inv_inductance;
    return State(x.qd, qdd, di);
}

fn coriolis_matrix_trig(p: Params, trig: Trig, qd: vec2<real>) -> M2 {
    let h = p.m2 * p.l1 * p.l2 * trig.s2;
    return M2(-h * qd.y, -h * (qd.x + qd.y), h * qd.x, 0.0);
}

fn gravity_trig(p: Params, trig: Trig) -> vec2<real> {
    let g2 = p.m2 * p.l2 * p.g * trig.c12;
    return vec2<real>(g2 + (p.m1 + p.m2) * p.l1 * p.g * trig.c1, g2);
}

// Viscous plus smooth Coulomb friction; without Coulomb levels in the batch
// (HAS_COULOMB false) the tanh terms, which would add 0, are not compiled.
fn friction(p: Params, qd: vec2<real>, inv_vs: real) -> vec2<real> {
    let viscous = vec2<real>(p.fd1 * qd.x, p.fd2 * qd.y);
    if HAS_COULOMB {
        return viscous + vec2<real>(p.fs1 * r_tanh(qd.x * inv_vs), p.fs2 * r_tanh(qd.y * inv_vs));
    }
    return viscous;
}

// eq. (8): q̈ = M⁻¹ (K I − Vm q̇ − G − F − T_L)
fn link_acceleration(p: Params, inv_vs: real, q: vec2<real>, qd: vec2<real>, current: vec2<real>, t_l: vec2<real>) -> vec2<real> {
    let trig = trig_of(q);
    return link_acceleration_trig(p, inv_vs, trig, mass_matrix_at_cos(p, trig.c2), qd, current, t_l);
}

fn link_acceleration_trig(p: Params, inv_vs: real, trig: Trig, m: M2, qd: vec2<real>, current: vec2<real>, t_l: vec2<real>) -> vec2<real> {
    let vm = coriolis_matrix_trig(p, trig, qd);
    let rhs = torque_constant(p) * current - m2_mul_vec(vm, qd) - gravity_trig(p, trig) - friction(p, qd, inv_vs) - t_l;
    return m2_solve(m, rhs);
}

struct State { q: vec2<real>, qd: vec2<real>, i: vec2<real> }

// 1/L of the invocation's arm, set once by main (twin: sim::Arm::inv_inductance):
// eq. (62) multiplies by it instead of dividing at every stage.
var<private> inv_inductance: vec2<real>;


// The model's parts on dual numbers (the corrective controller's ŵ_L).
struct DM2 { a11: Dual, a12: Dual, a21: Dual, a22: Dual }

fn dm2_mul_vec(m: DM2, v: DV2) -> DV2 {
    return DV2(d_add(d_mul(m.a11, v.x), d_mul(m.a12, v.y)), d_add(d_mul(m.a21, v.x), d_mul(m.a22, v.y)));
}

// Trig on duals: one sin/cos pair per joint, cos(q1 + q2) by angle addition.
struct DTrig { c1: Dual, c2: Dual, s2: Dual, c12: Dual }

fn trig_dual(q: DV2) -> DTrig {
    let sc1 = d_sin_cos(q.x);
    let sc2 = d_sin_cos(q.y);
    return DTrig(sc1.c, sc2.c, sc2.s, d_sub(d_mul(sc1.c, sc2.c), d_mul(sc1.s, sc2.s)));
}

fn mass_matrix_dual(p: Params, trig: DTrig) -> DM2 {
    let c2 = trig.c2;
    let m22 = p.l2 * p.l2 * p.m2;
    let l1l2m2c2 = d_mulc(c2, p.l1 * p.l2 * p.m2);
    let m12 = d_add(d_const(m22), l1l2m2c2);
    let m11 = d_add(d_add(d_add(d_const(m22), l1l2m2c2), l1l2m2c2), d_const(p.l1 * p.l1 * (p.m1 + p.m2)));
    return DM2(m11, m12, m12, d_const(m22));
}

fn coriolis_matrix_dual(p: Params, trig: DTrig, qd: DV2) -> DM2 {
    let h = d_mulc(trig.s2, p.m2 * p.l1 * p.l2);
    return DM2(d_mul(d_neg(h), qd.y), d_mul(d_neg(h), d_add(qd.x, qd.y)), d_mul(h, qd.x), d_const(0.0));
}

fn gravity_dual(p: Params, trig: DTrig) -> DV2 {
    let c1 = trig.c1;
    let c12 = trig.c12;
    let g2 = d_mulc(c12, p.m2 * p.l2 * p.g);
    return DV2(d_add(g2, d_mulc(c1, (p.m1 + p.m2) * p.l1 * p.g)), g2);
}

fn friction_dual(p: Params, qd: DV2, inv_vs: real) -> DV2 {
    if !HAS_COULOMB {
        return DV2(d_mulc(qd.x, p.fd1), d_mulc(qd.y, p.fd2));
    }
    return DV2(
        d_add(d_mulc(qd.x, p.fd1), d_mulc(d_tanh(d_mulc(qd.x, inv_vs)), p.fs1)),
        d_add(d_mulc(qd.y, p.fd2), d_mulc(d_tanh(d_mulc(qd.y, inv_vs)), p.fs2)),
    );
}
fn abs_max(v: vec2<real>) -> real {
    return max(abs(v.x), abs(v.y));
}
