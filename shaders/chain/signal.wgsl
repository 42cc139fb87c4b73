// chain/signal.wgsl — the disturbances on N joints, twin of src/plant/signal.rs
// and src/sim/harmonics.rs as signal.wgsl is for two: the harmonics along
// the step grid by rotation, with a true sin/cos at every anchor step.

const MAX_HARMONICS: u32 = 4u;
// Per joint: its bias, then per harmonic (amp, freq, phase).
const JOINT_SIGNAL_LEN: u32 = 1u + 3u * MAX_HARMONICS;
const SIGNAL_LEN: u32 = N * JOINT_SIGNAL_LEN;

// Each joint's and harmonic's (sin, cos) at j·MAX_HARMONICS + h.
struct Phases { sc: array<vec2<real>, N * MAX_HARMONICS> }

fn harmonic_at(j: u32, h: u32) -> u32 {
    return j * JOINT_SIGNAL_LEN + 1u + 3u * h;
}

// Twin: JointSines::phases.
fn sines_phases(sig: array<real, SIGNAL_LEN>, n: u32, t: real) -> Phases {
    var out = Phases();
    for (var j = 0u; j < N; j++) {
        for (var h = 0u; h < MAX_HARMONICS; h++) {
            if h < n {
                let b = harmonic_at(j, h);
                out.sc[j * MAX_HARMONICS + h] = r_sin_cos(sig[b + 1u] * t + sig[b + 2u]);
            }
        }
    }
    return out;
}

// Each harmonic's rotation by ω_h·step. Twin: Sines::rotations.
fn sines_rotations(sig: array<real, SIGNAL_LEN>, n: u32, step: real) -> Phases {
    var out = Phases();
    for (var j = 0u; j < N; j++) {
        for (var h = 0u; h < MAX_HARMONICS; h++) {
            if h < n {
                out.sc[j * MAX_HARMONICS + h] = r_sin_cos(sig[harmonic_at(j, h) + 1u] * step);
            }
        }
    }
    return out;
}

// Twin: Phases::rotated.
fn phases_rotated(p: Phases, by: Phases, n: u32) -> Phases {
    var out = p;
    for (var j = 0u; j < N; j++) {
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
fn sines_value_at(sig: array<real, SIGNAL_LEN>, n: u32, p: Phases) -> jv {
    var out: jv;
    for (var j = 0u; j < N; j++) {
        var v = sig[j * JOINT_SIGNAL_LEN];
        for (var h = 0u; h < MAX_HARMONICS; h++) {
            if h < n {
                v += sig[harmonic_at(j, h)] * p.sc[j * MAX_HARMONICS + h].x;
            }
        }
        out[j] = v;
    }
    return out;
}

struct DisturbancePhases { torque: Phases, voltage: Phases }
struct DisturbanceClock { torque_half: Phases, torque_full: Phases, voltage_half: Phases, voltage_full: Phases }

// The invocation's disturbances, copied from its ArmInput once by main.
var<private> torque_signal: array<real, SIGNAL_LEN>;
var<private> voltage_signal: array<real, SIGNAL_LEN>;

fn disturbance_clock(dt: real) -> DisturbanceClock {
    let half = 0.5 * dt;
    return DisturbanceClock(
        sines_rotations(torque_signal, N_TORQUE, half),
        sines_rotations(torque_signal, N_TORQUE, dt),
        sines_rotations(voltage_signal, N_VOLTAGE, half),
        sines_rotations(voltage_signal, N_VOLTAGE, dt),
    );
}

// The anchor: a true sin/cos of both at t.
fn disturbance_phases(t: real) -> DisturbancePhases {
    return DisturbancePhases(sines_phases(torque_signal, N_TORQUE, t), sines_phases(voltage_signal, N_VOLTAGE, t));
}

fn clock_midpoint(c: DisturbanceClock, p: DisturbancePhases) -> DisturbancePhases {
    return DisturbancePhases(phases_rotated(p.torque, c.torque_half, N_TORQUE), phases_rotated(p.voltage, c.voltage_half, N_VOLTAGE));
}

fn clock_full_step(c: DisturbanceClock, p: DisturbancePhases) -> DisturbancePhases {
    return DisturbancePhases(phases_rotated(p.torque, c.torque_full, N_TORQUE), phases_rotated(p.voltage, c.voltage_full, N_VOLTAGE));
}
