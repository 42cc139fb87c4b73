// chain/rk4.wgsl — fixed-step classical RK4 of the closed loop in error
// coordinates with the compensated state update, twin of src/sim/rk4.rs at
// K = Chain (model.md §8). The stages are not functions here but phases of
// the step loop (chain/engine.wgsl), each one `evaluate`; these are the
// pieces between them.

// e(0) = e0, ė(0) = ė0, I(0) = u_L(0) so that η(0) = 0.
fn initial_state(e0: jv, edot0: jv, s0: Signals) -> ErrorState {
    var x = ErrorState(e0, edot0, jv());
    x.i = djv_re(fictitious_current_with_rate(s0, x, jv()).u_l);
    return x;
}

// x + h·d
fn error_axpy(x: ErrorState, h: real, d: ErrorState) -> ErrorState {
    return ErrorState(jv_axpy(x.e, h, d.e), jv_axpy(x.edot, h, d.edot), jv_axpy(x.i, h, d.i));
}

// The stage state of the physical scheme: the shifts Δe, Δė of the stage
// (twin: StepSignals::shifted).
fn shifted(x: ErrorState, shift_e: jv, shift_edot: jv) -> ErrorState {
    return ErrorState(jv_add(x.e, shift_e), jv_add(x.edot, shift_edot), x.i);
}

fn combine(a: jv, b: jv, c: jv, d: jv, sixth: real) -> jv {
    var o: jv;
    for (var j = 0u; j < N; j++) { o[j] = (a[j] + b[j] * 2.0 + c[j] * 2.0 + d[j]) * sixth; }
    return o;
}

// Δ = dt/6 (k1 + 2k2 + 2k3 + k4)
fn rk4_combine(k1: ErrorState, k2: ErrorState, k3: ErrorState, k4: ErrorState, dt: real) -> ErrorState {
    let sixth = dt / 6.0;
    return ErrorState(combine(k1.e, k2.e, k3.e, k4.e, sixth), combine(k1.edot, k2.edot, k3.edot, k4.edot, sixth), combine(k1.i, k2.i, k3.i, k4.i, sixth));
}

// Kahan-compensated x ← x + Δ (twin: compensated_add); cfg.unit hides the
// identity (x + y − x) − y = 0 from compilers that reassociate (rk4.wgsl).
struct Stepped { x: ErrorState, comp: ErrorState }

fn kahan(x: ptr<function, jv>, c: ptr<function, jv>, d: jv) {
    for (var j = 0u; j < N; j++) {
        let y = d[j] - (*c)[j];
        let t = ((*x)[j] + y) * cfg.unit;
        (*c)[j] = (t - (*x)[j]) - y;
        (*x)[j] = t;
    }
}

fn compensated_add(x: ErrorState, comp: ErrorState, d: ErrorState) -> Stepped {
    var e = x.e;
    var edot = x.edot;
    var i = x.i;
    var ce = comp.e;
    var cedot = comp.edot;
    var ci = comp.i;
    kahan(&e, &ce, d.e);
    kahan(&edot, &cedot, d.edot);
    kahan(&i, &ci, d.i);
    return Stepped(ErrorState(e, edot, i), ErrorState(ce, cedot, ci));
}
