// chain/control.wgsl — the corrective robust controller (§3, eq. 45–47) and
// its monitoring (model.md §6) on N joints, twin of src/control/laws.rs at
// K = Chain. The n-link kernel runs the robust law only: the corrective law
// needs the model's dynamics on dual numbers, which are not written here
// (the CPU runs it; src/gpu/chain.rs refuses it with a message).

const RHO_L_BOX: u32 = 0u;
const RHO_L_POLY: u32 = 1u;

// Pipeline constants (twin: gpu::chain::ChainSpecialization): as in
// control.wgsl, what decides branches and trip counts.
override RHO_L_FORM: u32;
override HAS_COULOMB: bool;
override RHO_E_CONSTANT: bool;
override N_TORQUE: u32;
override N_VOLTAGE: u32;

// The desired trajectory at one instant (twin: plant::Reference, without
// the trigonometry the chain does not read), the signals at one instant,
// and the closed loop's state in error coordinates e = q_d − q, ė = q̇_d − q̇.
struct Reference { q: jv, qd: jv, qdd: jv, qddd: jv, qdd_norm: real, qdd_norm_rate: real }
struct Signals { t: real, r: Reference, torque: jv, voltage: jv }
struct ErrorState { e: jv, edot: jv, i: jv }

// eq. (14), (15) on duals along the motion with link acceleration qdd.
struct Tracking { qd_des: djv, qdd_des: djv, qdd_norm: Dual, e: djv, edot: djv, r: djv }

fn tracking_dual(s: Signals, x: ErrorState, qdd: jv) -> Tracking {
    let e = djv_of(x.e, x.edot);
    let edot = djv_of(x.edot, jv_sub(s.r.qdd, qdd));
    return Tracking(
        djv_of(s.r.qd, s.r.qdd),
        djv_of(s.r.qdd, s.r.qddd),
        Dual(s.r.qdd_norm, s.r.qdd_norm_rate),
        e,
        edot,
        djv_add(edot, djv_scalec(e, cfg.alpha)),
    );
}

// ρ_L (model.md §5), qd the link velocities.
fn rho_l(tr: Tracking, qd: djv) -> Dual {
    if RHO_L_FORM == RHO_L_BOX {
        let qd_norm = djv_norm(qd);
        var rho = d_mulc(d_add(tr.qdd_norm, d_mulc(djv_norm(tr.edot), cfg.alpha)), cfg.rho_l[0]);
        rho = d_add(rho, d_mul(d_mulc(qd_norm, cfg.rho_l[1]), djv_norm(djv_add(tr.qd_des, djv_scalec(tr.e, cfg.alpha)))));
        rho = d_add(rho, d_const(cfg.rho_l[2]));
        rho = d_add(rho, d_mulc(qd_norm, cfg.rho_l[3]));
        rho = d_add(rho, d_const(cfg.rho_l[4]));
        return d_add(rho, d_const(cfg.rho_l[5]));
    }
    let s = d_norm_sqrt(d_add(djv_norm_squared(tr.e), djv_norm_squared(tr.edot)));
    return d_add(d_add(d_const(cfg.rho_l[0]), d_mulc(s, cfg.rho_l[1])), d_mul(d_mulc(s, cfg.rho_l[2]), s));
}

// ρ_E = ζE0 + ζE1‖z‖ + ζE2‖z‖², z = (e, ė, η)
fn rho_e(e: jv, edot: jv, eta: jv) -> real {
    if RHO_E_CONSTANT {
        return cfg.rho_e[0];
    }
    let s = sqrt(jv_norm_squared(e) + jv_norm_squared(edot) + jv_norm_squared(eta));
    return cfg.rho_e[0] + cfg.rho_e[1] * s + cfg.rho_e[2] * s * s;
}

// eq. (46): v = x ρ² / (‖x‖ρ + ε), on duals and plainly.
fn robust_term(x: djv, rho: Dual, eps: real) -> djv {
    return djv_scale(x, d_div(d_mul(rho, rho), d_add(d_mul(djv_norm(x), rho), d_const(eps))));
}

fn plain_robust_term(x: jv, rho: real, eps: real) -> jv {
    return jv_scale(x, rho * rho / (jv_norm(x) * rho + eps));
}

// u_L = (k_L r + v_L)/k̲ (eq. 45) and its rate, with ρ_L.
struct CurrentRate { tr: Tracking, u_l: djv, rho_l: Dual }

fn fictitious_current_with_rate(s: Signals, x: ErrorState, qdd: jv) -> CurrentRate {
    let tr = tracking_dual(s, x, qdd);
    let qd = djv_sub(djv_of(s.r.qd, s.r.qdd), tr.edot);
    let rho = rho_l(tr, qd);
    let v_l = robust_term(tr.r, rho, cfg.eps_l);
    let u = djv_scale(djv_add(djv_scalec(tr.r, cfg.k_l), v_l), d_const(cfg.inv_k_lower));
    return CurrentRate(tr, u, rho);
}

// The plain law for the RK4 stages: u_E = k_E η + v_E (eq. 45–46).
fn control(s: Signals, x: ErrorState) -> jv {
    let r = jv_add(x.edot, jv_scale(x.e, cfg.alpha));
    let qd = jv_sub(s.r.qd, x.edot);
    var rho: real;
    if RHO_L_FORM == RHO_L_BOX {
        let qd_norm = jv_norm(qd);
        rho = cfg.rho_l[0] * (s.r.qdd_norm + cfg.alpha * jv_norm(x.edot)) + cfg.rho_l[1] * qd_norm * jv_norm(jv_add(s.r.qd, jv_scale(x.e, cfg.alpha)))
            + cfg.rho_l[2] + cfg.rho_l[3] * qd_norm + cfg.rho_l[4] + cfg.rho_l[5];
    } else {
        let n = sqrt(jv_norm_squared(x.e) + jv_norm_squared(x.edot));
        rho = cfg.rho_l[0] + cfg.rho_l[1] * n + cfg.rho_l[2] * n * n;
    }
    let u_l = jv_scale(jv_add(jv_scale(r, cfg.k_l), plain_robust_term(r, rho, cfg.eps_l)), cfg.inv_k_lower);
    let eta = jv_sub(u_l, x.i);
    let rho_e = rho_e(x.e, x.edot, eta);
    return jv_add(jv_scale(eta, cfg.k_e), plain_robust_term(eta, rho_e, cfg.eps_e));
}

struct Observation {
    e: jv,
    edot: jv,
    r: jv,
    u_e: jv,
    w_l_norm_squared: real,
    w_e_norm_squared: real,
    rho_l: real,
    rho_e: real,
    // V = ½ rᵀ M r + ½ ηᵀ L η (eq. 31), ‖x‖² = ‖r‖² + ‖η‖²
    lyapunov: real,
    x_norm_squared: real,
}

// One evaluation of the closed loop at (s, x): the link acceleration q̈ of
// eq. (8) at q = q_d − e, q̇ = q̇_d − ė, and ẋ = (ė, q̈_d − q̈, İ) under
// the control there. With `monitoring`, the observation of model.md §6 as
// well (w_L of eq. 17, w_E of eq. 22 with u̇_L along the true q̈, V, ‖x‖²),
// whose u_E is the control (the CPU's monitor and step_start_derivative);
// without, the plain law (the RK4 stages, closed_loop_derivative). The
// kernel calls this once per loop iteration, so that the dynamics are
// compiled once: every call site is inlined and its joint loops unrolled,
// and six of them (the stages, the monitoring, the prologue) took lavapipe
// over ten minutes to compile for six joints.
struct Evaluation { d: ErrorState, obs: Observation }

fn evaluate(s: Signals, x: ErrorState, monitoring: bool) -> Evaluation {
    let q = jv_sub(s.r.q, x.e);
    let qd = jv_sub(s.r.qd, x.edot);
    let kin = kinematics(q);
    let m = mass_matrix(kin);
    let qdd = link_acceleration(kin, m, qd, x.i, s.torque);
    var obs: Observation;
    var u_e: jv;
    if monitoring {
        let c = fictitious_current_with_rate(s, x, qdd);
        let eta = jv_sub(djv_re(c.u_l), x.i);
        let r = djv_re(c.tr.r);
        let rho_e = rho_e(x.e, x.edot, eta);
        u_e = jv_add(jv_scale(eta, cfg.k_e), plain_robust_term(eta, rho_e, cfg.eps_e));
        let v = jv_add(s.r.qd, jv_scale(x.e, cfg.alpha));
        let a = jv_add(s.r.qdd, jv_scale(x.edot, cfg.alpha));
        let w_l = jv_add(jv_add(inverse_dynamics(kin, qd, v, a), friction(qd, cfg.inv_vs)), s.torque);
        let w_e = jv_add(
            jv_add(jv_add(jv_add(jv_mul(inductance, djv_eps(c.u_l)), jv_mul(resistance, x.i)), jv_mul(torque_constant, qd)), s.voltage),
            jv_mul(torque_constant, r),
        );
        let lyapunov = 0.5 * jv_dot(r, matrix_mul_vec(m, r)) + 0.5 * jv_dot(eta, jv_mul(inductance, eta));
        let x_norm_squared = jv_norm_squared(r) + jv_norm_squared(eta);
        obs = Observation(x.e, x.edot, r, u_e, jv_norm_squared(w_l), jv_norm_squared(w_e), c.rho_l.re, rho_e, lyapunov, x_norm_squared);
    } else {
        u_e = control(s, x);
    }
    return Evaluation(ErrorState(x.edot, jv_sub(s.r.qdd, qdd), current_rate(x.i, qd, u_e, s.voltage)), obs);
}

// İ of eq. (62): (u_E − R I − K q̇ − T_E)/L
fn current_rate(current: jv, qd: jv, u_e: jv, t_e: jv) -> jv {
    return jv_mul(jv_sub(jv_sub(jv_sub(u_e, jv_mul(resistance, current)), jv_mul(torque_constant, qd)), t_e), inv_inductance);
}
