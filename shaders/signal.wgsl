// signal.wgsl — sums of sinusoids, twin of src/plant/signal.rs: the
// disturbances (model.md §2), and their harmonics along the step grid by
// rotation (twin of src/sim/harmonics.rs). The desired trajectory is
// evaluated by the host in f64, once per stage time for every arm (the step
// table, engine.wgsl).

const MAX_HARMONICS: u32 = 4u;
// Signals: [bias_1, bias_2, then per joint j and harmonic h: amp, freq, phase].
const SIGNAL_LEN: u32 = 26u;

// Sines::value on both joints at a plain time, the first n harmonics. A
// constant trip count (unrolled by the compiler) with a branch on a pipeline
// constant: lavapipe's loop limiter silently ends a dispatch after 65535 loop
// iterations in total, inner loops included.
fn sines_value(sig: array<real, SIGNAL_LEN>, n: u32, t: real) -> vec2<real> {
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

fn sines_value_dual(sig: array<real, SIGNAL_LEN>, n: u32, t: Dual) -> DV2 {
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

// A signal's phases ω_h t + φ_h as (sin, cos), joint j and harmonic h at
// j·MAX_HARMONICS + h; a rotation by θ_h as (sin θ_h, cos θ_h) likewise.
// Twin: [Phases; 2] and [[Rotation; MAX_HARMONICS]; 2] of
// src/plant/signal.rs.
struct Phases { sc: array<vec2<real>, 8> }

// Twin: JointSines::phases.
fn sines_phases(sig: array<real, SIGNAL_LEN>, n: u32, t: real) -> Phases {
    var out = Phases();
    for (var j = 0u; j < 2u; j++) {
        for (var h = 0u; h < MAX_HARMONICS; h++) {
            if h < n {
                let base = 2u + (j * MAX_HARMONICS + h) * 3u;
                out.sc[j * MAX_HARMONICS + h] = r_sin_cos(sig[base + 1u] * t + sig[base + 2u]);
            }
        }
    }
    return out;
}

// Each harmonic's rotation by ω_h·step. Twin: Sines::rotations.
fn sines_rotations(sig: array<real, SIGNAL_LEN>, n: u32, step: real) -> Phases {
    var out = Phases();
    for (var j = 0u; j < 2u; j++) {
        for (var h = 0u; h < MAX_HARMONICS; h++) {
            if h < n {
                out.sc[j * MAX_HARMONICS + h] = r_sin_cos(sig[2u + (j * MAX_HARMONICS + h) * 3u + 1u] * step);
            }
        }
    }
    return out;
}

// The phases rotated by `by`, by angle addition. Twin: Phases::rotated.
fn phases_rotated(p: Phases, by: Phases, n: u32) -> Phases {
    var out = p;
    for (var j = 0u; j < 2u; j++) {
        for (var h = 0u; h < MAX_HARMONICS; h++) {
            if h < n {
                let i = j * MAX_HARMONICS + h;
                let s = p.sc[i].x;
                let c = p.sc[i].y;
                let r = by.sc[i];
                out.sc[i] = vec2<real>(s * r.y + c * r.x, c * r.y - s * r.x);
            }
        }
    }
    return out;
}

// b + Σ_h a_h sin(ω_h t + φ_h) from the phases. Twin: JointSines::value_at.
fn sines_value_at(sig: array<real, SIGNAL_LEN>, n: u32, p: Phases) -> vec2<real> {
    var out = vec2<real>(sig[0], sig[1]);
    for (var j = 0u; j < 2u; j++) {
        var v = sig[j];
        for (var h = 0u; h < MAX_HARMONICS; h++) {
            if h < n {
                v += sig[2u + (j * MAX_HARMONICS + h) * 3u] * p.sc[j * MAX_HARMONICS + h].x;
            }
        }
        out[j] = v;
    }
    return out;
}

// An arm's disturbances' phases (twin: DisturbancePhases), and the clock's
// rotations by ω dt/2 and ω dt of both (twin: DisturbanceClock).
struct DisturbancePhases { torque: Phases, voltage: Phases }
struct DisturbanceClock { torque_half: Phases, torque_full: Phases, voltage_half: Phases, voltage_full: Phases }

fn disturbance_clock(arm: ArmInput, dt: real) -> DisturbanceClock {
    let half = 0.5 * dt;
    return DisturbanceClock(
        sines_rotations(arm.torque, N_TORQUE, half),
        sines_rotations(arm.torque, N_TORQUE, dt),
        sines_rotations(arm.voltage, N_VOLTAGE, half),
        sines_rotations(arm.voltage, N_VOLTAGE, dt),
    );
}

// The anchor: a true sin/cos of both at t.
fn disturbance_phases(arm: ArmInput, t: real) -> DisturbancePhases {
    return DisturbancePhases(sines_phases(arm.torque, N_TORQUE, t), sines_phases(arm.voltage, N_VOLTAGE, t));
}

fn clock_midpoint(c: DisturbanceClock, p: DisturbancePhases) -> DisturbancePhases {
    return DisturbancePhases(phases_rotated(p.torque, c.torque_half, N_TORQUE), phases_rotated(p.voltage, c.voltage_half, N_VOLTAGE));
}

fn clock_full_step(c: DisturbanceClock, p: DisturbancePhases) -> DisturbancePhases {
    return DisturbancePhases(phases_rotated(p.torque, c.torque_full, N_TORQUE), phases_rotated(p.voltage, c.voltage_full, N_VOLTAGE));
}
