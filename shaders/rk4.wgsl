// rk4.wgsl — fixed-step classical RK4 of the closed loop with the
// compensated state update, twin of src/sim/rk4.rs (model.md §8).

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
