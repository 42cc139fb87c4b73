// control.wgsl — the two controllers and the monitoring, twin of
// src/control/laws.rs: the corrective controller with exact model knowledge
// (§2, eq. 23, 38–41) and the corrective robust controller (§3, eq. 45–47).

const KIND_CORRECTIVE: u32 = 0u;
const KIND_ROBUST: u32 = 1u;
const RHO_L_BOX: u32 = 0u;
const RHO_L_POLY: u32 = 1u;

// Pipeline constants (twin: gpu::Specialization), set when the pipeline is
// compiled: what decides the kernel's branches and loop trip counts, so that a
// driver compiles only the code that runs. A branch on a uniform value read at
// run time is not enough: lavapipe runs both sides of it under a mask, and the
// robust kernel ran 6.7× faster specialized (docs/benchmarks.md).
override KIND: u32;
override RHO_L_FORM: u32;
override KNOWS_DISTURBANCE: bool;
// Whether an arm of the batch, or the corrective law's model, has a Coulomb
// friction level: without one the friction's tanh terms are not compiled.
override HAS_COULOMB: bool;
// ζE1 = ζE2 = 0: ρ_E is the constant ζE0 (twin: RobustLaw::rho_e_constant).
override RHO_E_CONSTANT: bool;
// Active harmonics of the disturbances (the rest are zero and not
// evaluated); the same for every arm of a batch. The trajectory is the
// host's, in the step table (engine.wgsl).
override N_TORQUE: u32;
override N_VOLTAGE: u32;


// The desired trajectory at one instant and three derivatives (twin:
// plant::Reference), the signals at one instant (twin: control::Signals),
// and the closed loop's state in error coordinates, e = q_d − q, ė = q̇_d − q̇
// (twin: control::ErrorState).
struct Reference {
    q: vec2<real>,
    qd: vec2<real>,
    qdd: vec2<real>,
    qddd: vec2<real>,
    sin_q: vec2<real>,
    cos_q: vec2<real>,
    qdd_norm: real,
    qdd_norm_rate: real,
}
struct Signals { t: real, r: Reference, torque: vec2<real>, voltage: vec2<real> }
struct ErrorState { e: vec2<real>, edot: vec2<real>, i: vec2<real> }

// q = q_d − e, q̇ = q̇_d − ė
fn physical(s: Signals, x: ErrorState) -> State {
    return State(s.r.q - x.e, s.r.qd - x.edot, x.i);
}

// qdd_norm: ‖q̈_d‖ and its rate, from the step table.
struct Tracking { q_des: DV2, qd_des: DV2, qdd_des: DV2, qdd_norm: Dual, e: DV2, edot: DV2, r: DV2 }

// eq. (14), (15) on duals along the motion with link acceleration qdd: e
// carries ė, ė carries q̈_d − q̈, the trajectory its next derivative.
fn tracking_dual(s: Signals, x: ErrorState, qdd: vec2<real>) -> Tracking {
    let q_des = DV2(Dual(s.r.q.x, s.r.qd.x), Dual(s.r.q.y, s.r.qd.y));
    let qd_des = DV2(Dual(s.r.qd.x, s.r.qdd.x), Dual(s.r.qd.y, s.r.qdd.y));
    let qdd_des = DV2(Dual(s.r.qdd.x, s.r.qddd.x), Dual(s.r.qdd.y, s.r.qddd.y));
    let e = DV2(Dual(x.e.x, x.edot.x), Dual(x.e.y, x.edot.y));
    let rate = s.r.qdd - qdd;
    let edot = DV2(Dual(x.edot.x, rate.x), Dual(x.edot.y, rate.y));
    let qdd_norm = Dual(s.r.qdd_norm, s.r.qdd_norm_rate);
    return Tracking(q_des, qd_des, qdd_des, qdd_norm, e, edot, dv_add(edot, dv_scalec(e, cfg.alpha)));
}

// model.md §5
fn rho_l(tr: Tracking, qd: DV2) -> Dual {
    if RHO_L_FORM == RHO_L_BOX {
        let qd_norm = dv_norm(qd);
        var rho = d_mulc(d_add(tr.qdd_norm, d_mulc(dv_norm(tr.edot), cfg.alpha)), cfg.rho_l[0]);
        rho = d_add(rho, d_mul(d_mulc(qd_norm, cfg.rho_l[1]), dv_norm(dv_add(tr.qd_des, dv_scalec(tr.e, cfg.alpha)))));
        rho = d_add(rho, d_const(cfg.rho_l[2]));
        rho = d_add(rho, d_mulc(qd_norm, cfg.rho_l[3]));
        rho = d_add(rho, d_const(cfg.rho_l[4]));
        return d_add(rho, d_const(cfg.rho_l[5]));
    }
    let s = d_norm_sqrt(d_add(dv_norm_squared(tr.e), dv_norm_squared(tr.edot)));
    return d_add(d_add(d_const(cfg.rho_l[0]), d_mulc(s, cfg.rho_l[1])), d_mul(d_mulc(s, cfg.rho_l[2]), s));
}

// ρ_E = ζE0 + ζE1‖z‖ + ζE2‖z‖², z = (e, ė, η)
fn rho_e(tr: Tracking, eta: DV2) -> Dual {
    if RHO_E_CONSTANT {
        return d_const(cfg.rho_e[0]);
    }
    let s = d_norm_sqrt(d_add(d_add(dv_norm_squared(tr.e), dv_norm_squared(tr.edot)), dv_norm_squared(eta)));
    return d_add(d_add(d_const(cfg.rho_e[0]), d_mulc(s, cfg.rho_e[1])), d_mul(d_mulc(s, cfg.rho_e[2]), s));
}

// eq. (46): v = x ρ² / (‖x‖ρ + ε)
fn robust_term(x: DV2, rho: Dual, eps: real) -> DV2 {
    return dv_scale(x, d_div(d_mul(rho, rho), d_add(d_mul(dv_norm(x), rho), d_const(eps))));
}

struct CurrentRate { tr: Tracking, u_l: DV2, rho_l: Dual }

// eq. (45): u_L = (k_L r + v_L)/k̲
fn fictitious_current_robust(tr: Tracking, qd: DV2) -> CurrentRate {
    let rho = rho_l(tr, qd);
    let v_l = robust_term(tr.r, rho, cfg.eps_l);
    let u = dv_scale(dv_add(dv_scalec(tr.r, cfg.k_l), v_l), d_const(cfg.inv_k_lower));
    return CurrentRate(tr, u, rho);
}

// ŵ_L of model.md §4 on duals
fn model_w_l_dual(p: Params, tr: Tracking, q: DV2, qd: DV2, t_l: DV2) -> DV2 {
    let trig = trig_dual(q);
    var w = dm2_mul_vec(mass_matrix_dual(p, trig), dv_add(tr.qdd_des, dv_scalec(tr.edot, cfg.alpha)));
    w = dv_add(w, dm2_mul_vec(coriolis_matrix_dual(p, trig, qd), dv_add(tr.qd_des, dv_scalec(tr.e, cfg.alpha))));
    w = dv_add(w, gravity_dual(p, trig));
    w = dv_add(w, friction_dual(p, qd, cfg.inv_vs));
    return dv_add(w, t_l);
}

// eq. (17) with the true parameters, plain (the monitoring of model.md §6),
// with q's trigonometry and M given; twin: model_w_l_trig.
fn model_w_l_trig(p: Params, tr: Tracking, trig: Trig, m: M2, qd: vec2<real>, t_l: vec2<real>) -> vec2<real> {
    return m2_mul_vec(m, dv_re(tr.qdd_des) + dv_re(tr.edot) * cfg.alpha)
        + m2_mul_vec(coriolis_matrix_trig(p, trig, qd), dv_re(tr.qd_des) + dv_re(tr.e) * cfg.alpha)
        + gravity_trig(p, trig)
        + friction(p, qd, cfg.inv_vs)
        + t_l;
}

// eq. (23): u_L = K̂⁻¹ (k_L r + ŵ_L)
fn fictitious_current_corrective(model: Params, tr: Tracking, q: DV2, qd: DV2, t_l: DV2) -> DV2 {
    return dv_divc(dv_add(dv_scalec(tr.r, cfg.k_l), model_w_l_dual(model, tr, q, qd, t_l)), torque_constant(model));
}

// u_L and its exact derivative along the motion with link acceleration qdd, by duals.
fn fictitious_current_with_rate(arm: ArmInput, s: Signals, x: ErrorState, qdd: vec2<real>) -> CurrentRate {
    let tr = tracking_dual(s, x, qdd);
    let qd = dv_sub(tr.qd_des, tr.edot);
    if KIND == KIND_ROBUST {
        return fictitious_current_robust(tr, qd);
    }
    let model = params_from(cfg.model);
    var t_l = dv_const(vec2<real>(0.0, 0.0));
    if KNOWS_DISTURBANCE {
        t_l = sines_value_dual(arm.torque, N_TORQUE, Dual(s.t, 1.0));
    }
    return CurrentRate(tr, fictitious_current_corrective(model, tr, dv_sub(tr.q_des, tr.e), qd, t_l), d_const(0.0));
}

// The robust law plainly, for the RK4 stages (no rate is needed there): the
// primal part of the dual evaluation above, operation for operation, at half
// its cost. Twin: control_robust.
fn plain_robust_term(x: vec2<real>, rho: real, eps: real) -> vec2<real> {
    return x * (rho * rho / (length_2(x) * rho + eps));
}

// eq. (45)–(46): u_E = k_E η + v_E
fn control_robust(s: Signals, x: ErrorState) -> vec2<real> {
    let r = x.edot + x.e * cfg.alpha;
    let qd = s.r.qd - x.edot;
    var rho: real;
    if RHO_L_FORM == RHO_L_BOX {
        let qd_norm = length_2(qd);
        rho = cfg.rho_l[0] * (s.r.qdd_norm + cfg.alpha * length_2(x.edot)) + cfg.rho_l[1] * qd_norm * length_2(s.r.qd + x.e * cfg.alpha)
            + cfg.rho_l[2] + cfg.rho_l[3] * qd_norm + cfg.rho_l[4] + cfg.rho_l[5];
    } else {
        let n = sqrt(norm_squared_2(x.e) + norm_squared_2(x.edot));
        rho = cfg.rho_l[0] + cfg.rho_l[1] * n + cfg.rho_l[2] * n * n;
    }
    let u_l = (r * cfg.k_l + plain_robust_term(r, rho, cfg.eps_l)) * cfg.inv_k_lower;
    let eta = u_l - x.i;
    var rho_e = cfg.rho_e[0];
    if !RHO_E_CONSTANT {
        let n = sqrt(norm_squared_2(x.e) + norm_squared_2(x.edot) + norm_squared_2(eta));
        rho_e = cfg.rho_e[0] + cfg.rho_e[1] * n + cfg.rho_e[2] * n * n;
    }
    return eta * cfg.k_e + plain_robust_term(eta, rho_e, cfg.eps_e);
}

// The exact-model law's (u_L, u_E) (eq. 23, 38–40): u_E = k_E η + L̂ u̇_L +
// R̂ I + K̂ q̇ + T̂_E + K̂ r, u̇_L along the model's q̈̂. Twin: corrective_terms.
struct CorrectiveTerms { c: CurrentRate, u_e: vec2<real> }

fn corrective_terms(arm: ArmInput, s: Signals, x: ErrorState) -> CorrectiveTerms {
    let model = params_from(cfg.model);
    var t_l = vec2<real>(0.0, 0.0);
    var t_e = vec2<real>(0.0, 0.0);
    if KNOWS_DISTURBANCE {
        t_l = sines_value(arm.torque, N_TORQUE, s.t);
        t_e = sines_value(arm.voltage, N_VOLTAGE, s.t);
    }
    let phys = physical(s, x);
    let qdd_model = link_acceleration(model, cfg.inv_vs, phys.q, phys.qd, x.i, t_l);
    let c = fictitious_current_with_rate(arm, s, x, qdd_model);
    let u_l = dv_re(c.u_l);
    let eta = u_l - x.i;
    let w_e = inductance(model) * dv_eps(c.u_l) + resistance(model) * x.i + torque_constant(model) * phys.qd + t_e
        + torque_constant(model) * dv_re(c.tr.r);
    return CorrectiveTerms(c, eta * cfg.k_e + w_e);
}

fn control(arm: ArmInput, s: Signals, x: ErrorState) -> vec2<real> {
    if KIND == KIND_ROBUST {
        return control_robust(s, x);
    }
    return corrective_terms(arm, s, x).u_e;
}

struct Observation {
    e: vec2<real>,
    edot: vec2<real>,
    r: vec2<real>,
    u_e: vec2<real>,
    // ‖w_L‖², ‖w_E‖²
    w_l_norm_squared: real,
    w_e_norm_squared: real,
    rho_l: real,
    rho_e: real,
    // V = ½ rᵀ M r + ½ ηᵀ L η with the true M, L (eq. 31), and ‖x‖² = ‖r‖² + ‖η‖².
    lyapunov: real,
    x_norm_squared: real,
    // The true q̈ (the robust law's monitoring computes it; 0 for the
    // corrective law's), for the next step's k1.
    qdd: vec2<real>,
}

// model.md §6 at a step end with the true parameters, and the control u_E
// there: for the robust law eq. (45)–(46) on the monitoring's own η and ρ_E
// (bit for bit control_robust), so the step loop evaluates the law once less.
fn monitor(arm: ArmInput, p: Params, s: Signals, x: ErrorState) -> Observation {
    if KIND != KIND_ROBUST {
        let ct = corrective_terms(arm, s, x);
        return Observation(x.e, x.edot, dv_re(ct.c.tr.r), ct.u_e, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, vec2<real>(0.0, 0.0));
    }
    let phys = physical(s, x);
    // One evaluation of q's trigonometry and of M for q̈, w_L and V.
    let trig = trig_near(s.r.sin_q, s.r.cos_q, phys.q, x.e);
    let m = mass_matrix_at_cos(p, trig.c2);
    let qdd = link_acceleration_trig(p, cfg.inv_vs, trig, m, phys.qd, x.i, s.torque);
    let c = fictitious_current_with_rate(arm, s, x, qdd);
    let eta = dv_sub(c.u_l, dv_const(x.i));
    let rho = rho_e(c.tr, eta);
    let u_e = dv_re(dv_add(dv_scalec(eta, cfg.k_e), robust_term(eta, rho, cfg.eps_e)));
    let w_l = model_w_l_trig(p, c.tr, trig, m, phys.qd, s.torque);
    let w_e = inductance(p) * dv_eps(c.u_l) + resistance(p) * x.i + torque_constant(p) * phys.qd + s.voltage
        + torque_constant(p) * dv_re(c.tr.r);
    let r = dv_re(c.tr.r);
    let eta_v = dv_re(eta);
    let m_r = m2_mul_vec(m, r);
    let l_eta = inductance(p) * eta_v;
    let lyapunov = 0.5 * (r.x * m_r.x + r.y * m_r.y) + 0.5 * (eta_v.x * l_eta.x + eta_v.y * l_eta.y);
    let x_norm_squared = (r.x * r.x + r.y * r.y) + (eta_v.x * eta_v.x + eta_v.y * eta_v.y);
    return Observation(x.e, x.edot, r, u_e, norm_squared_2(w_l), norm_squared_2(w_e), c.rho_l.re, rho.re, lyapunov, x_norm_squared, qdd);
}

// ‖v‖² and ‖v‖ as V2::norm_squared and V2::norm compute them (not the
// builtins dot and length, whose rounding may differ).
fn norm_squared_2(v: vec2<real>) -> real {
    return v.x * v.x + v.y * v.y;
}

fn length_2(v: vec2<real>) -> real {
    return sqrt(norm_squared_2(v));
}
