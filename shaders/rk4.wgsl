// rk4.wgsl — fixed-step classical RK4 of the closed loop in error
// coordinates with the compensated state update, twin of src/sim/rk4.rs
// (model.md §8).

// e(0) = e0, ė(0) = ė0, I(0) = u_L(0) so that η(0) = 0.
fn initial_state(arm: ArmInput, s0: Signals) -> ErrorState {
    var x = ErrorState(vec2<real>(arm.init[0], arm.init[1]), vec2<real>(arm.init[2], arm.init[3]), vec2<real>(0.0, 0.0));
    x.i = dv_re(fictitious_current_with_rate(arm, s0, x, vec2<real>(0.0, 0.0)).u_l);
    return x;
}

// d/dt e = ė, d/dt ė = q̈_d − q̈ at q = q_d − e, q̇ = q̇_d − ė; İ of eq. (62).
fn closed_loop_derivative(p: Params, s: Signals, x: ErrorState, u_e: vec2<real>) -> ErrorState {
    let phys = physical(s, x);
    let d = plant_derivative_trig(p, cfg.inv_vs, trig_near(s.r.sin_q, s.r.cos_q, phys.q, x.e), phys, u_e, s.torque, s.voltage);
    return ErrorState(x.edot, s.r.qdd - d.qd, d.i);
}

// closed_loop_derivative where the true q̈ at (s, x) is known: the
// monitoring's, at a step's start (twin: closed_loop_derivative_from).
fn closed_loop_derivative_from(p: Params, s: Signals, x: ErrorState, u_e: vec2<real>, qdd: vec2<real>) -> ErrorState {
    let qd = s.r.qd - x.edot;
    return ErrorState(x.edot, s.r.qdd - qdd, (u_e - resistance(p) * x.i - torque_constant(p) * qd - s.voltage) * inv_inductance);
}

// The next step's k1 from the monitoring at its start: its u_E, and for the
// robust law its q̈ (twin: step_start_derivative).
fn step_start_derivative(p: Params, s: Signals, x: ErrorState, obs: Observation) -> ErrorState {
    if KIND == KIND_ROBUST {
        return closed_loop_derivative_from(p, s, x, obs.u_e, obs.qdd);
    }
    return closed_loop_derivative(p, s, x, obs.u_e);
}

fn error_axpy(x: ErrorState, h: real, d: ErrorState) -> ErrorState {
    return ErrorState(x.e + d.e * h, x.edot + d.edot * h, x.i + d.i * h);
}

// A step's signals at its start, middle and end, and the stage shifts that
// make RK4 in error coordinates the physical scheme (twin: StepSignals).
struct StepSignals { start: Signals, mid: Signals, end: Signals, shift_e: array<vec2<real>, 3>, shift_edot: array<vec2<real>, 3> }

// The stage state of the physical scheme at stage j (0: k2, 1: k3, 2: k4).
fn shifted(sig: StepSignals, j: u32, x: ErrorState) -> ErrorState {
    return ErrorState(x.e + sig.shift_e[j], x.edot + sig.shift_edot[j], x.i);
}

fn stage(arm: ArmInput, p: Params, s: Signals, x: ErrorState) -> ErrorState {
    return closed_loop_derivative(p, s, x, control(arm, s, x));
}

// The classical RK4 increment Δ = dt/6 (k1 + 2k2 + 2k3 + k4); k1 is ẋ at
// the step's start.
fn rk4_increment(arm: ArmInput, p: Params, sig: StepSignals, dt: real, x: ErrorState, k1: ErrorState) -> ErrorState {
    let half = dt * 0.5;
    let k2 = stage(arm, p, sig.mid, shifted(sig, 0u, error_axpy(x, half, k1)));
    let k3 = stage(arm, p, sig.mid, shifted(sig, 1u, error_axpy(x, half, k2)));
    let k4 = stage(arm, p, sig.end, shifted(sig, 2u, error_axpy(x, dt, k3)));
    let sixth = dt / 6.0;
    let two = real(2.0);
    return ErrorState(
        (k1.e + k2.e * two + k3.e * two + k4.e) * sixth,
        (k1.edot + k2.edot * two + k3.edot * two + k4.edot) * sixth,
        (k1.i + k2.i * two + k3.i * two + k4.i) * sixth,
    );
}

// Kahan-compensated x ← x + Δ (twin: compensated_add).
struct Stepped { x: ErrorState, comp: ErrorState }

fn kahan(x: vec2<real>, c: vec2<real>, d: vec2<real>) -> array<vec2<real>, 2> {
    let y = d - c;
    // Shader compilers may treat float ops as associative (Mesa's NIR does,
    // for ops not marked exact) and fold (x + y − x) − y to 0, which would
    // silently drop the compensation. Multiplying by cfg.unit (= 1, exact)
    // hides the identity from them without changing a bit.
    let t = (x + y) * cfg.unit;
    return array<vec2<real>, 2>(t, (t - x) - y);
}

fn compensated_add(x: ErrorState, comp: ErrorState, d: ErrorState) -> Stepped {
    let e = kahan(x.e, comp.e, d.e);
    let edot = kahan(x.edot, comp.edot, d.edot);
    let i = kahan(x.i, comp.i, d.i);
    return Stepped(ErrorState(e[0], edot[0], i[0]), ErrorState(e[1], edot[1], i[1]));
}

fn rk4_step(arm: ArmInput, p: Params, sig: StepSignals, dt: real, x: ErrorState, comp: ErrorState, k1: ErrorState) -> Stepped {
    return compensated_add(x, comp, rk4_increment(arm, p, sig, dt, x, k1));
}
