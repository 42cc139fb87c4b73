// rled.wgsl — the RLED arm kernel: one invocation integrates one arm for a
// bounded number of RK4 steps, accumulating the SPEC §9 statistics in its
// state. `real`, r_sin, r_cos, r_tanh, r_exp come from real_f32.wgsl or
// real_f64.wgsl, prepended by src/gpu/shader.rs.
//
// CPU twins, function for function and under the same names:
//   src/model.rs       mass_matrix, coriolis_matrix, gravity, friction,
//                      link_acceleration, plant_derivative
//   src/signal.rs      sines_eval (Sines::eval), sines_value (Sines::value)
//   src/control.rs     tracking, rho_l, rho_e, robust_term,
//                      fictitious_current_robust, model_w_l,
//                      fictitious_current_corrective,
//                      fictitious_current_with_rate, control_robust,
//                      control_corrective, control, monitor
//   src/integration.rs initial_state, closed_loop_derivative, rk4_increment,
//                      compensated_add, rk4_step, is_diverged, accumulate_stats
//   src/dual.rs        the Dual arithmetic (d_*)
// The Rust mirrors are generic over the scalar; here the controller's u_L is
// written once on dual numbers, and its primal part is bit-for-bit the plain
// evaluation (the CPU's Dual computes its value with the same operations).

const MAX_HARMONICS: u32 = 4u;
const KIND_CORRECTIVE: u32 = 0u;
const KIND_ROBUST: u32 = 1u;
const RHO_L_BOX: u32 = 0u;
const RHO_L_POLY: u32 = 1u;
const STATUS_RUNNING: u32 = 0u;
const STATUS_DIVERGED: u32 = 1u;

// Signals: [bias_1, bias_2, then per joint j and harmonic h: amp, freq, phase].
const SIGNAL_LEN: u32 = 26u;

// Pipeline constants (twin: gpu::Specialization), set when the pipeline is
// compiled: what decides the kernel's branches and loop trip counts, so that a
// driver compiles only the code that runs. A branch on a uniform value read at
// run time is not enough: lavapipe runs both sides of it under a mask, and the
// robust kernel ran 6.7× faster specialized (docs/benchmarks.md).
override KIND: u32;
override RHO_L_FORM: u32;
override KNOWS_DISTURBANCE: bool;
// Active harmonics of the trajectory and of the disturbances (the rest are
// zero and not evaluated); the same for every arm of a batch.
override N_TRAJECTORY: u32;
override N_TORQUE: u32;
override N_VOLTAGE: u32;

// Twin: gpu::layout::GpuConfig. Shared by every arm of a dispatch.
struct Config {
    n_arms: u32,
    step_begin: u32,
    step_count: u32,
    steps_total: u32,
    tail_start: u32,
    pad0: u32,
    dt: real,
    divergence_limit: real,
    alpha: real,
    k_l: real,
    k_e: real,
    inv_vs: real,
    k_lower: real,
    eps_l: real,
    eps_e: real,
    // 1.0, read at run time: an optimization barrier for compensated_add.
    unit: real,
    // box: m_bar, c_bar, g_bar, f_bar, fs_bar, tl_bar; poly: z0, z1, z2
    rho_l: array<real, 6>,
    rho_e: array<real, 3>,
    // The corrective controller's model p̂ (SPEC §1 order, one pad).
    model: array<real, 16>,
    trajectory: array<real, 26>,
}

// Twin: gpu::layout::GpuArm. What the sampler drew for one arm.
struct ArmInput {
    params: array<real, 16>,
    torque: array<real, 26>,
    voltage: array<real, 26>,
    // e0_1, e0_2, edot0_1, edot0_2
    init: array<real, 4>,
    // A, B, λ of the Theorem 3.1 envelope; has_envelope (1 robust, 0 not)
    theory: array<real, 4>,
}

// Twin: gpu::layout::GpuState. Carried between dispatches.
struct ArmState {
    // q1, q2, q̇1, q̇2, I1, I2
    x: array<real, 6>,
    // the compensation of the Kahan-summed state, same order
    comp: array<real, 6>,
    // r_tail_max, e_tail_max, edot_tail_max, e_tail_sq_sum, uE_abs_max,
    // I_abs_max, tau_abs_max, ratio_L_max, ratio_E_max, envelope_ratio_max,
    // tail_samples, (pad)
    stats: array<real, 12>,
    status: u32,
    diverged_step: u32,
}

@group(0) @binding(0) var<storage, read> cfg: Config;
@group(0) @binding(1) var<storage, read> arms: array<ArmInput>;
@group(0) @binding(2) var<storage, read_write> states: array<ArmState>;

// ------------------------------------------------------------ dual numbers

struct Dual { re: real, eps: real }
struct DV2 { x: Dual, y: Dual }

fn d_const(v: real) -> Dual { return Dual(v, 0.0); }
fn d_add(a: Dual, b: Dual) -> Dual { return Dual(a.re + b.re, a.eps + b.eps); }
fn d_sub(a: Dual, b: Dual) -> Dual { return Dual(a.re - b.re, a.eps - b.eps); }
fn d_neg(a: Dual) -> Dual { return Dual(-a.re, -a.eps); }
fn d_mul(a: Dual, b: Dual) -> Dual { return Dual(a.re * b.re, a.re * b.eps + a.eps * b.re); }
// A dual times a constant: the same bits as d_mul(a, d_const(c)).
fn d_mulc(a: Dual, c: real) -> Dual { return Dual(a.re * c, a.eps * c); }
fn d_div(a: Dual, b: Dual) -> Dual {
    let q = a.re / b.re;
    return Dual(q, (a.eps - q * b.eps) / b.re);
}
fn d_sin(a: Dual) -> Dual { return Dual(r_sin(a.re), r_cos(a.re) * a.eps); }
// twin: Dual::sin_cos
fn d_cos(a: Dual) -> Dual { return Dual(r_cos(a.re), -r_sin(a.re) * a.eps); }
struct DSinCos { s: Dual, c: Dual }
fn d_sin_cos(a: Dual) -> DSinCos {
    let sc = r_sin_cos(a.re);
    return DSinCos(Dual(sc.x, sc.y * a.eps), Dual(sc.y, -sc.x * a.eps));
}
fn d_tanh(a: Dual) -> Dual {
    let t = r_tanh(a.re);
    return Dual(t, (1.0 - t * t) * a.eps);
}
// sqrt with derivative 0 at the origin (SPEC §3).
fn d_norm_sqrt(a: Dual) -> Dual {
    let s = sqrt(a.re);
    let safe = select(1.0, s, s > 0.0);
    return Dual(s, select(0.0, a.eps / (safe + safe), s > 0.0));
}

fn dv(x: Dual, y: Dual) -> DV2 { return DV2(x, y); }
fn dv_const(v: vec2<real>) -> DV2 { return DV2(d_const(v.x), d_const(v.y)); }
fn dv_add(a: DV2, b: DV2) -> DV2 { return DV2(d_add(a.x, b.x), d_add(a.y, b.y)); }
fn dv_sub(a: DV2, b: DV2) -> DV2 { return DV2(d_sub(a.x, b.x), d_sub(a.y, b.y)); }
fn dv_scale(a: DV2, s: Dual) -> DV2 { return DV2(d_mul(a.x, s), d_mul(a.y, s)); }
fn dv_scalec(a: DV2, s: real) -> DV2 { return DV2(d_mulc(a.x, s), d_mulc(a.y, s)); }
fn dv_mulc(a: DV2, w: vec2<real>) -> DV2 { return DV2(d_mulc(a.x, w.x), d_mulc(a.y, w.y)); }
fn dv_divc(a: DV2, w: vec2<real>) -> DV2 { return DV2(d_div(a.x, d_const(w.x)), d_div(a.y, d_const(w.y))); }
fn dv_norm_squared(a: DV2) -> Dual { return d_add(d_mul(a.x, a.x), d_mul(a.y, a.y)); }
fn dv_norm(a: DV2) -> Dual { return d_norm_sqrt(dv_norm_squared(a)); }
fn dv_re(a: DV2) -> vec2<real> { return vec2<real>(a.x.re, a.y.re); }
fn dv_eps(a: DV2) -> vec2<real> { return vec2<real>(a.x.eps, a.y.eps); }

// ------------------------------------------------------------------- model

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

fn mass_matrix(p: Params, q: vec2<real>) -> M2 {
    return mass_matrix_at_cos(p, r_cos(q.y));
}

fn coriolis_matrix(p: Params, q: vec2<real>, qd: vec2<real>) -> M2 {
    let h = p.m2 * p.l1 * p.l2 * r_sin(q.y);
    return M2(-h * qd.y, -h * (qd.x + qd.y), h * qd.x, 0.0);
}

fn gravity(p: Params, q: vec2<real>) -> vec2<real> {
    let c1 = r_cos(q.x);
    let c12 = r_cos(q.x + q.y);
    let g2 = p.m2 * p.l2 * p.g * c12;
    return vec2<real>(g2 + (p.m1 + p.m2) * p.l1 * p.g * c1, g2);
}

fn friction(p: Params, qd: vec2<real>, inv_vs: real) -> vec2<real> {
    return vec2<real>(p.fd1 * qd.x + p.fs1 * r_tanh(qd.x * inv_vs), p.fd2 * qd.y + p.fs2 * r_tanh(qd.y * inv_vs));
}

// eq. (8): q̈ = M⁻¹ (K I − Vm q̇ − G − F − T_L)
fn link_acceleration(p: Params, inv_vs: real, q: vec2<real>, qd: vec2<real>, current: vec2<real>, t_l: vec2<real>) -> vec2<real> {
    let m = mass_matrix(p, q);
    let vm = coriolis_matrix(p, q, qd);
    let rhs = torque_constant(p) * current - m2_mul_vec(vm, qd) - gravity(p, q) - friction(p, qd, inv_vs) - t_l;
    return m2_solve(m, rhs);
}

struct State { q: vec2<real>, qd: vec2<real>, i: vec2<real> }

fn axpy(x: State, h: real, d: State) -> State {
    return State(x.q + d.q * h, x.qd + d.qd * h, x.i + d.i * h);
}

// eq. (8), (62)
fn plant_derivative(p: Params, inv_vs: real, x: State, u_e: vec2<real>, t_l: vec2<real>, t_e: vec2<real>) -> State {
    let qdd = link_acceleration(p, inv_vs, x.q, x.qd, x.i, t_l);
    let di = (u_e - resistance(p) * x.i - torque_constant(p) * x.qd - t_e) / inductance(p);
    return State(x.qd, qdd, di);
}

// The model's parts on dual numbers (the corrective controller's ŵ_L).
struct DM2 { a11: Dual, a12: Dual, a21: Dual, a22: Dual }

fn dm2_mul_vec(m: DM2, v: DV2) -> DV2 {
    return DV2(d_add(d_mul(m.a11, v.x), d_mul(m.a12, v.y)), d_add(d_mul(m.a21, v.x), d_mul(m.a22, v.y)));
}

fn mass_matrix_dual(p: Params, q: DV2) -> DM2 {
    let c2 = d_cos(q.y);
    let m22 = p.l2 * p.l2 * p.m2;
    let l1l2m2c2 = d_mulc(c2, p.l1 * p.l2 * p.m2);
    let m12 = d_add(d_const(m22), l1l2m2c2);
    let m11 = d_add(d_add(d_add(d_const(m22), l1l2m2c2), l1l2m2c2), d_const(p.l1 * p.l1 * (p.m1 + p.m2)));
    return DM2(m11, m12, m12, d_const(m22));
}

fn coriolis_matrix_dual(p: Params, q: DV2, qd: DV2) -> DM2 {
    let h = d_mulc(d_sin(q.y), p.m2 * p.l1 * p.l2);
    return DM2(d_mul(d_neg(h), qd.y), d_mul(d_neg(h), d_add(qd.x, qd.y)), d_mul(h, qd.x), d_const(0.0));
}

fn gravity_dual(p: Params, q: DV2) -> DV2 {
    let c1 = d_cos(q.x);
    let c12 = d_cos(d_add(q.x, q.y));
    let g2 = d_mulc(c12, p.m2 * p.l2 * p.g);
    return DV2(d_add(g2, d_mulc(c1, (p.m1 + p.m2) * p.l1 * p.g)), g2);
}

fn friction_dual(p: Params, qd: DV2, inv_vs: real) -> DV2 {
    return DV2(
        d_add(d_mulc(qd.x, p.fd1), d_mulc(d_tanh(d_mulc(qd.x, inv_vs)), p.fs1)),
        d_add(d_mulc(qd.y, p.fd2), d_mulc(d_tanh(d_mulc(qd.y, inv_vs)), p.fs2)),
    );
}

// ----------------------------------------------------------------- signals

// Sines::eval on joint j: value and two time derivatives at a dual time.
struct SinesEval { v: Dual, d1: Dual, d2: Dual }

fn sines_eval(sig: array<real, 26>, j: u32, t: Dual) -> SinesEval {
    var v = d_const(sig[j]);
    var d1 = d_const(0.0);
    var d2 = d_const(0.0);
    // A constant trip count (unrolled by the compiler) with a branch on a
    // pipeline constant: lavapipe's loop limiter silently ends a dispatch
    // after 65535 loop iterations in total, inner loops included.
    for (var h = 0u; h < MAX_HARMONICS; h++) {
        if h < N_TRAJECTORY {
            let base = 2u + (j * MAX_HARMONICS + h) * 3u;
            let a = sig[base];
            let w = sig[base + 1u];
            let arg = d_add(d_mulc(t, w), d_const(sig[base + 2u]));
            let sc = d_sin_cos(arg);
            let s = sc.s;
            let c = sc.c;
            v = d_add(v, d_mulc(s, a));
            d1 = d_add(d1, d_mulc(c, a * w));
            d2 = d_sub(d2, d_mulc(s, a * w * w));
        }
    }
    return SinesEval(v, d1, d2);
}

// Sines::value on both joints at a plain time, the first n harmonics.
fn sines_value(sig: array<real, 26>, n: u32, t: real) -> vec2<real> {
    var out = vec2<real>(sig[0], sig[1]);
    for (var j = 0u; j < 2u; j++) {
        var v = sig[j];
        for (var h = 0u; h < MAX_HARMONICS; h++) {
            if h < n {
                let base = 2u + (j * MAX_HARMONICS + h) * 3u;
                v += sig[base] * r_sin(sig[base + 1u] * t + sig[base + 2u]);
            }
        }
        out[j] = v;
    }
    return out;
}

fn sines_value_dual(sig: array<real, 26>, n: u32, t: Dual) -> DV2 {
    var out = array<Dual, 2>();
    for (var j = 0u; j < 2u; j++) {
        var v = d_const(sig[j]);
        for (var h = 0u; h < MAX_HARMONICS; h++) {
            if h < n {
                let base = 2u + (j * MAX_HARMONICS + h) * 3u;
                v = d_add(v, d_mulc(d_sin(d_add(d_mulc(t, sig[base + 1u]), d_const(sig[base + 2u]))), sig[base]));
            }
        }
        out[j] = v;
    }
    return DV2(out[0], out[1]);
}

// --------------------------------------------------------------- controller

struct Tracking { q_des: DV2, qd_des: DV2, qdd_des: DV2, e: DV2, edot: DV2, r: DV2 }

// eq. (14), (15)
fn tracking(t: Dual, q: DV2, qd: DV2) -> Tracking {
    let a = sines_eval(cfg.trajectory, 0u, t);
    let b = sines_eval(cfg.trajectory, 1u, t);
    let q_des = DV2(a.v, b.v);
    let qd_des = DV2(a.d1, b.d1);
    let qdd_des = DV2(a.d2, b.d2);
    let e = dv_sub(q_des, q);
    let edot = dv_sub(qd_des, qd);
    return Tracking(q_des, qd_des, qdd_des, e, edot, dv_add(edot, dv_scalec(e, cfg.alpha)));
}

// SPEC §5
fn rho_l(tr: Tracking, qd: DV2) -> Dual {
    if RHO_L_FORM == RHO_L_BOX {
        let qd_norm = dv_norm(qd);
        var rho = d_mulc(d_add(dv_norm(tr.qdd_des), d_mulc(dv_norm(tr.edot), cfg.alpha)), cfg.rho_l[0]);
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
    let u = dv_scale(dv_add(dv_scalec(tr.r, cfg.k_l), v_l), d_div(d_const(1.0), d_const(cfg.k_lower)));
    return CurrentRate(tr, u, rho);
}

// ŵ_L of SPEC §4 on duals
fn model_w_l_dual(p: Params, tr: Tracking, q: DV2, qd: DV2, t_l: DV2) -> DV2 {
    var w = dm2_mul_vec(mass_matrix_dual(p, q), dv_add(tr.qdd_des, dv_scalec(tr.edot, cfg.alpha)));
    w = dv_add(w, dm2_mul_vec(coriolis_matrix_dual(p, q, qd), dv_add(tr.qd_des, dv_scalec(tr.e, cfg.alpha))));
    w = dv_add(w, gravity_dual(p, q));
    w = dv_add(w, friction_dual(p, qd, cfg.inv_vs));
    return dv_add(w, t_l);
}

// eq. (17) with the true parameters, plain (the monitoring of SPEC §6)
fn model_w_l(p: Params, tr: Tracking, q: vec2<real>, qd: vec2<real>, t_l: vec2<real>) -> vec2<real> {
    return m2_mul_vec(mass_matrix(p, q), dv_re(tr.qdd_des) + dv_re(tr.edot) * cfg.alpha)
        + m2_mul_vec(coriolis_matrix(p, q, qd), dv_re(tr.qd_des) + dv_re(tr.e) * cfg.alpha)
        + gravity(p, q)
        + friction(p, qd, cfg.inv_vs)
        + t_l;
}

// eq. (23): u_L = K̂⁻¹ (k_L r + ŵ_L)
fn fictitious_current_corrective(model: Params, tr: Tracking, q: DV2, qd: DV2, t_l: DV2) -> DV2 {
    return dv_divc(dv_add(dv_scalec(tr.r, cfg.k_l), model_w_l_dual(model, tr, q, qd, t_l)), torque_constant(model));
}

// u_L(t, q, q̇) and its exact derivative along (1, q̇, qdd), by duals.
fn fictitious_current_with_rate(arm: ArmInput, t: real, x: State, qdd: vec2<real>) -> CurrentRate {
    let td = Dual(t, 1.0);
    let q = DV2(Dual(x.q.x, x.qd.x), Dual(x.q.y, x.qd.y));
    let qd = DV2(Dual(x.qd.x, qdd.x), Dual(x.qd.y, qdd.y));
    let tr = tracking(td, q, qd);
    if KIND == KIND_ROBUST {
        return fictitious_current_robust(tr, qd);
    }
    let model = params_from(cfg.model);
    var t_l = dv_const(vec2<real>(0.0, 0.0));
    if KNOWS_DISTURBANCE {
        t_l = sines_value_dual(arm.torque, N_TORQUE, td);
    }
    return CurrentRate(tr, fictitious_current_corrective(model, tr, q, qd, t_l), d_const(0.0));
}

// eq. (45)–(46): u_E = k_E η + v_E
fn control_robust(arm: ArmInput, t: real, x: State) -> vec2<real> {
    let c = fictitious_current_with_rate(arm, t, x, vec2<real>(0.0, 0.0));
    let eta = dv_sub(c.u_l, dv_const(x.i));
    let rho = rho_e(c.tr, eta);
    return dv_re(dv_add(dv_scalec(eta, cfg.k_e), robust_term(eta, rho, cfg.eps_e)));
}

// eq. (23), (38)–(40): u_E = k_E η + L̂ u̇_L + R̂ I + K̂ q̇ + T̂_E + K̂ r
fn control_corrective(arm: ArmInput, t: real, x: State) -> vec2<real> {
    let model = params_from(cfg.model);
    var t_l = vec2<real>(0.0, 0.0);
    var t_e = vec2<real>(0.0, 0.0);
    if KNOWS_DISTURBANCE {
        t_l = sines_value(arm.torque, N_TORQUE, t);
        t_e = sines_value(arm.voltage, N_VOLTAGE, t);
    }
    let qdd_model = link_acceleration(model, cfg.inv_vs, x.q, x.qd, x.i, t_l);
    let c = fictitious_current_with_rate(arm, t, x, qdd_model);
    let u_l = dv_re(c.u_l);
    let eta = u_l - x.i;
    let w_e = inductance(model) * dv_eps(c.u_l) + resistance(model) * x.i + torque_constant(model) * x.qd + t_e
        + torque_constant(model) * dv_re(c.tr.r);
    return eta * cfg.k_e + w_e;
}

fn control(arm: ArmInput, t: real, x: State) -> vec2<real> {
    if KIND == KIND_ROBUST {
        return control_robust(arm, t, x);
    }
    return control_corrective(arm, t, x);
}

struct Observation { e: vec2<real>, edot: vec2<real>, r: vec2<real>, u_e: vec2<real>, w_l_norm: real, w_e_norm: real, rho_l: real, rho_e: real }

// SPEC §6 at (t, x) with the true parameters, and the control u_E there: for
// the robust law eq. (45)–(46) on the monitoring's own η and ρ_E (bit for bit
// control_robust), so the step loop evaluates the law once less.
fn monitor(arm: ArmInput, p: Params, t: real, x: State) -> Observation {
    if KIND != KIND_ROBUST {
        let tr = tracking(d_const(t), dv_const(x.q), dv_const(x.qd));
        return Observation(dv_re(tr.e), dv_re(tr.edot), dv_re(tr.r), control_corrective(arm, t, x), 0.0, 0.0, 1.0, 1.0);
    }
    let t_l = sines_value(arm.torque, N_TORQUE, t);
    let qdd = link_acceleration(p, cfg.inv_vs, x.q, x.qd, x.i, t_l);
    let c = fictitious_current_with_rate(arm, t, x, qdd);
    let eta = dv_sub(c.u_l, dv_const(x.i));
    let rho = rho_e(c.tr, eta);
    let u_e = dv_re(dv_add(dv_scalec(eta, cfg.k_e), robust_term(eta, rho, cfg.eps_e)));
    let w_l = model_w_l(p, c.tr, x.q, x.qd, t_l);
    let w_e = inductance(p) * dv_eps(c.u_l) + resistance(p) * x.i + torque_constant(p) * x.qd + sines_value(arm.voltage, N_VOLTAGE, t)
        + torque_constant(p) * dv_re(c.tr.r);
    return Observation(dv_re(c.tr.e), dv_re(c.tr.edot), dv_re(c.tr.r), u_e, length_2(w_l), length_2(w_e), c.rho_l.re, rho.re);
}

// ‖v‖ as V2::norm computes it (not the builtin length, whose rounding differs).
fn length_2(v: vec2<real>) -> real {
    return sqrt(v.x * v.x + v.y * v.y);
}

// ------------------------------------------------------------- integration

fn initial_state(arm: ArmInput) -> State {
    let a = sines_eval(cfg.trajectory, 0u, d_const(0.0));
    let b = sines_eval(cfg.trajectory, 1u, d_const(0.0));
    var x = State(
        vec2<real>(a.v.re, b.v.re) - vec2<real>(arm.init[0], arm.init[1]),
        vec2<real>(a.d1.re, b.d1.re) - vec2<real>(arm.init[2], arm.init[3]),
        vec2<real>(0.0, 0.0),
    );
    x.i = dv_re(fictitious_current_with_rate(arm, 0.0, x, vec2<real>(0.0, 0.0)).u_l);
    return x;
}

fn closed_loop_derivative(arm: ArmInput, p: Params, t: real, x: State, u_e: vec2<real>) -> State {
    return plant_derivative(p, cfg.inv_vs, x, u_e, sines_value(arm.torque, N_TORQUE, t), sines_value(arm.voltage, N_VOLTAGE, t));
}

// The classical RK4 increment Δ = dt/6 (k1 + 2k2 + 2k3 + k4) from (t, x);
// u_e0 is the control at (t, x).
fn rk4_increment(arm: ArmInput, p: Params, t: real, dt: real, x: State, u_e0: vec2<real>) -> State {
    let half = dt * 0.5;
    let t_mid = t + half;
    let k1 = closed_loop_derivative(arm, p, t, x, u_e0);
    let x2 = axpy(x, half, k1);
    let k2 = closed_loop_derivative(arm, p, t_mid, x2, control(arm, t_mid, x2));
    let x3 = axpy(x, half, k2);
    let k3 = closed_loop_derivative(arm, p, t_mid, x3, control(arm, t_mid, x3));
    let x4 = axpy(x, dt, k3);
    let t_end = t + dt;
    let k4 = closed_loop_derivative(arm, p, t_end, x4, control(arm, t_end, x4));
    let sixth = dt / 6.0;
    let two = real(2.0);
    return State(
        (k1.q + k2.q * two + k3.q * two + k4.q) * sixth,
        (k1.qd + k2.qd * two + k3.qd * two + k4.qd) * sixth,
        (k1.i + k2.i * two + k3.i * two + k4.i) * sixth,
    );
}

// Kahan-compensated x ← x + Δ (twin: compensated_add).
struct Stepped { x: State, comp: State }

fn kahan(x: vec2<real>, c: vec2<real>, d: vec2<real>) -> array<vec2<real>, 2> {
    let y = d - c;
    // Shader compilers may treat float ops as associative (Mesa's NIR does,
    // for ops not marked exact) and fold (x + y − x) − y to 0, which would
    // silently drop the compensation. Multiplying by cfg.unit (= 1, exact)
    // hides the identity from them without changing a bit.
    let t = (x + y) * cfg.unit;
    return array<vec2<real>, 2>(t, (t - x) - y);
}

fn compensated_add(x: State, comp: State, d: State) -> Stepped {
    let q = kahan(x.q, comp.q, d.q);
    let qd = kahan(x.qd, comp.qd, d.qd);
    let i = kahan(x.i, comp.i, d.i);
    return Stepped(State(q[0], qd[0], i[0]), State(q[1], qd[1], i[1]));
}

fn rk4_step(arm: ArmInput, p: Params, t: real, dt: real, x: State, comp: State, u_e0: vec2<real>) -> Stepped {
    return compensated_add(x, comp, rk4_increment(arm, p, t, dt, x, u_e0));
}

fn is_diverged(x: State) -> bool {
    let lim = cfg.divergence_limit;
    let ok = abs(x.q) < vec2<real>(lim) & abs(x.qd) < vec2<real>(lim) & abs(x.i) < vec2<real>(lim);
    return !all(ok);
}

fn abs_max(v: vec2<real>) -> real {
    return max(abs(v.x), abs(v.y));
}

fn envelope_r(arm: ArmInput, t: real) -> real {
    return sqrt(max(arm.theory[0] + arm.theory[1] * r_exp(-arm.theory[2] * t), 0.0));
}

fn accumulate_stats(s: ptr<function, array<real, 12>>, arm: ArmInput, p: Params, k: u32, t: real, x: State, obs: Observation) {
    let r_norm = length_2(obs.r);
    if k >= cfg.tail_start {
        let e_norm = length_2(obs.e);
        (*s)[0] = max((*s)[0], r_norm);
        (*s)[1] = max((*s)[1], e_norm);
        (*s)[2] = max((*s)[2], length_2(obs.edot));
        (*s)[3] += e_norm * e_norm;
        (*s)[10] += 1.0;
    }
    (*s)[4] = max((*s)[4], abs_max(obs.u_e));
    (*s)[5] = max((*s)[5], abs_max(x.i));
    (*s)[6] = max((*s)[6], abs_max(torque_constant(p) * x.i));
    if arm.theory[3] != 0.0 {
        (*s)[7] = max((*s)[7], obs.w_l_norm / obs.rho_l);
        (*s)[8] = max((*s)[8], obs.w_e_norm / obs.rho_e);
        if k > 0u {
            (*s)[9] = max((*s)[9], r_norm / envelope_r(arm, t));
        }
    }
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let a = gid.x;
    if a >= cfg.n_arms {
        return;
    }
    var st = states[a];
    if st.status != STATUS_RUNNING {
        return;
    }
    let arm = arms[a];
    let p = params_from(arm.params);
    var stats = st.stats;
    var k = cfg.step_begin;
    var x = State(vec2<real>(st.x[0], st.x[1]), vec2<real>(st.x[2], st.x[3]), vec2<real>(st.x[4], st.x[5]));
    var comp = State(vec2<real>(st.comp[0], st.comp[1]), vec2<real>(st.comp[2], st.comp[3]), vec2<real>(st.comp[4], st.comp[5]));
    if k == 0u {
        x = initial_state(arm);
        if is_diverged(x) {
            states[a].status = STATUS_DIVERGED;
            states[a].diverged_step = 0u;
            return;
        }
        accumulate_stats(&stats, arm, p, 0u, 0.0, x, monitor(arm, p, 0.0, x));
    }
    let k_end = min(k + cfg.step_count, cfg.steps_total);
    let dt = cfg.dt;
    var t = real(k) * dt;
    // u_E at (t, x): the first stage's control (after that, the monitoring's).
    var u_e = control(arm, t, x);
    var status = STATUS_RUNNING;
    while k < k_end {
        let stepped = rk4_step(arm, p, t, dt, x, comp, u_e);
        x = stepped.x;
        comp = stepped.comp;
        k += 1u;
        if is_diverged(x) {
            status = STATUS_DIVERGED;
            break;
        }
        t = real(k) * dt;
        let obs = monitor(arm, p, t, x);
        u_e = obs.u_e;
        accumulate_stats(&stats, arm, p, k, t, x, obs);
    }
    st.x = array<real, 6>(x.q.x, x.q.y, x.qd.x, x.qd.y, x.i.x, x.i.y);
    st.comp = array<real, 6>(comp.q.x, comp.q.y, comp.qd.x, comp.qd.y, comp.i.x, comp.i.y);
    st.stats = stats;
    st.status = status;
    st.diverged_step = k;
    states[a] = st;
}
