// chain/engine.wgsl — the n-link kernel's step loop, twin of src/sim/engine.rs
// at K = Chain, as engine.wgsl is for the paper's arm: one invocation
// integrates one arm for a bounded number of RK4 steps (a dispatch),
// monitoring and accumulating the statistics at every step end.
//
// Assembled by src/gpu/chain.rs: `const N` (the joint count), then
// real_f32.wgsl / real_f64.wgsl, dual.wgsl, config.wgsl, stats_slots.wgsl
// and the files of shaders/chain/: joints (src/numeric/vector.rs), dynamics
// (src/plant/chain), signal (src/plant/signal.rs, src/sim/harmonics.rs),
// control (src/control/laws.rs), rk4 (src/sim/rk4.rs), stats
// (src/sim/stats.rs), engine.

// Twin: gpu::chain::arm_input. What the sampler drew for one arm.
struct ArmInput {
    joints: array<array<real, JOINT_LEN>, N>,
    // world gravity, then the joint count n (= N, read as the dynamics'
    // loop bound: chain/dynamics.wgsl says why)
    gravity: array<real, 4>,
    torque: array<real, SIGNAL_LEN>,
    voltage: array<real, SIGNAL_LEN>,
    // e(0), then ė(0)
    init: array<real, 2u * N>,
    // A, B, λ of the Theorem 3.1 envelope, ε/λ, λ2/λ1, (pad)
    theory: array<real, 6>,
}

// Carried between dispatches (twin: gpu::chain::ChainState): e, ė, I and
// their Kahan compensations, the statistics' slots, the hypothesis
// window's V and ‖x‖² at its start, the compensation of the e_tail_rms sum.
struct ArmState {
    x: array<real, 3u * N>,
    comp: array<real, 3u * N>,
    stats: array<real, STATS_LEN>,
    window: array<real, 2>,
    rms_comp: real,
}

// The integer part of the state, a buffer of its own (a count of steps
// would not fit an f32 real exactly): status, the step it ended at, the
// window's k_h, steps held, 1 while no window is open, and cfg.design.
struct ArmCounters { status: u32, last_step: u32, hyp_start: u32, held: u32, pending: u32, design: u32 }

@group(0) @binding(0) var<storage, read> cfg: Config;
@group(0) @binding(1) var<storage, read> arms: array<ArmInput>;
@group(0) @binding(2) var<storage, read_write> states: array<ArmState>;
// The step table of this dispatch, a window of TABLE_BYTES at a dynamic
// offset as in engine.wgsl, but in a storage buffer: lavapipe (Mesa 22.3)
// inlines the values of a uniform buffer that reach a branch into a second
// compile of the shader at its first dispatch, as long again as the
// pipeline's own (measured on the three-joint kernel, cold shader cache:
// 20.6 s for that first dispatch from a uniform table, 10 ms from this).
const TABLE_BYTES: u32 = 65536u;
@group(0) @binding(3) var<storage, read> steps: array<vec4<real>>;
@group(0) @binding(4) var<storage, read_write> counters: array<ArmCounters>;

// The step table (twin: gpu::chain::step_table): per step, t_k and
// t_k + dt/2, the reference at both (q, q̇, q̈, q⃛ per joint, ‖q̈_d‖ and its
// rate), then the stage shifts Δe, Δė at k2, k3, k4; padded to whole vec4s.
const REFERENCE_LEN: u32 = 4u * N + 2u;
const ENTRY_REFERENCE: u32 = 2u;
const ENTRY_SHIFTS: u32 = ENTRY_REFERENCE + 2u * REFERENCE_LEN;
const STEP_ENTRY_LEN: u32 = (ENTRY_SHIFTS + 6u * N + 3u) / 4u * 4u;

fn table_entry(j: u32, b: u32) -> real {
    let at = j * STEP_ENTRY_LEN + b;
    return steps[at / 4u][at % 4u];
}

fn table_joints(j: u32, b: u32) -> jv {
    var v: jv;
    for (var i = 0u; i < N; i++) { v[i] = table_entry(j, b + i); }
    return v;
}

var<private> arm_theory: array<real, 6>;

fn is_diverged(x: ErrorState) -> bool {
    let lim = cfg.divergence_limit;
    var ok = true;
    for (var j = 0u; j < N; j++) {
        ok = ok && abs(x.e[j]) < lim && abs(x.edot[j]) < lim && abs(x.i[j]) < lim;
    }
    return !ok;
}

// The signals at entry j's start (which = 0) or middle (which = 1).
fn signals_at(j: u32, which: u32, d: DisturbancePhases) -> Signals {
    let b = ENTRY_REFERENCE + which * REFERENCE_LEN;
    let r = Reference(
        table_joints(j, b),
        table_joints(j, b + N),
        table_joints(j, b + 2u * N),
        table_joints(j, b + 3u * N),
        table_entry(j, b + 4u * N),
        table_entry(j, b + 4u * N + 1u),
    );
    return Signals(table_entry(j, which), r, sines_value_at(torque_signal, N_TORQUE, d.torque), sines_value_at(voltage_signal, N_VOLTAGE, d.voltage));
}

// Stage p's shifts Δe, Δė of step j (p = 0, 1, 2 for k2, k3, k4).
fn shift_e(j: u32, p: u32) -> jv {
    return table_joints(j, ENTRY_SHIFTS + p * N);
}

fn shift_edot(j: u32, p: u32) -> jv {
    return table_joints(j, ENTRY_SHIFTS + (3u + p) * N);
}

fn state_part(v: array<real, 3u * N>, part: u32) -> jv {
    var o: jv;
    for (var j = 0u; j < N; j++) { o[j] = v[part * N + j]; }
    return o;
}

fn state_array(x: ErrorState) -> array<real, 3u * N> {
    var o: array<real, 3u * N>;
    for (var j = 0u; j < N; j++) {
        o[j] = x.e[j];
        o[N + j] = x.edot[j];
        o[2u * N + j] = x.i[j];
    }
    return o;
}

fn load_arm(a: u32) {
    joints = arms[a].joints;
    let g = arms[a].gravity;
    gravity = vec3<real>(g[0], g[1], g[2]);
    joint_count = min(u32(g[3]), N);
    torque_signal = arms[a].torque;
    voltage_signal = arms[a].voltage;
    arm_theory = arms[a].theory;
    for (var j = 0u; j < N; j++) {
        resistance[j] = joints[j][J_RESISTANCE];
        inductance[j] = joints[j][J_INDUCTANCE];
        torque_constant[j] = joints[j][J_TORQUE_CONSTANT];
        inv_inductance[j] = 1.0 / joints[j][J_INDUCTANCE];
        viscous[j] = joints[j][J_VISCOUS];
        coulomb[j] = joints[j][J_COULOMB];
    }
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let a = gid.x;
    if a >= cfg.n_arms {
        return;
    }
    counters[a].design = cfg.design;
    var ct = counters[a];
    let k = cfg.step_begin;
    // An arm whose previous dispatch did not end where this one begins was
    // cut short by the driver (lavapipe's loop limiter ends an invocation
    // without a word, its state unwritten): it stays where it was, and the
    // host, finding it short of its last step, says so.
    if ct.status != STATUS_RUNNING || (k > 0u && ct.last_step != k) {
        return;
    }
    load_arm(a);
    var st = states[a];
    var stats = st.stats;
    var rms_comp = st.rms_comp;
    var x = ErrorState(state_part(st.x, 0u), state_part(st.x, 1u), state_part(st.x, 2u));
    var comp = ErrorState(state_part(st.comp, 0u), state_part(st.comp, 1u), state_part(st.comp, 2u));
    var window = Window(st.window[0], st.window[1], ct.hyp_start, ct.held, ct.pending);
    let clock = disturbance_clock(cfg.dt);
    var phases = disturbance_phases(cfg.anchor_time);
    for (var j = k - k % ANCHOR_PERIOD; j < k; j++) {
        phases = clock_full_step(clock, phases);
    }
    var start = signals_at(0u, 0u, phases);
    if k == 0u {
        let init = arms[a].init;
        var e0: jv;
        var edot0: jv;
        for (var j = 0u; j < N; j++) {
            e0[j] = init[j];
            edot0[j] = init[N + j];
        }
        x = initial_state(e0, edot0, start);
        if is_diverged(x) {
            counters[a].status = STATUS_DIVERGED;
            counters[a].last_step = 0u;
            return;
        }
        window = Window(0.0, 0.0, 0u, 0u, 1u);
    }
    let k_end = min(k + cfg.step_count, cfg.steps_total);
    let dt = cfg.dt;
    let half = dt * 0.5;
    var status = STATUS_RUNNING;
    var last = k;
    var k1: ErrorState;
    var k2: ErrorState;
    var k3: ErrorState;
    var mid: Signals;
    var end: Signals;
    var end_phases: DisturbancePhases;
    // One `evaluate` per iteration (chain/control.wgsl says why): the first
    // at the dispatch's start, for k1 (and at k = 0 the monitoring of step
    // 0); then four per step j: the stages k2, k3, k4 (after which the
    // step is taken), and the monitoring at the step's end, which gives
    // the next step's k1. A uniform loop, a diverged arm idle (engine.wgsl
    // says why).
    let iterations = 1u + 4u * (k_end - k);
    for (var it = 0u; it < iterations; it++) {
        if status == STATUS_RUNNING {
            let j = (it + 3u) / 4u - 1u;
            let phase = (it + 3u) % 4u;
            var s = start;
            var xs = x;
            if phase == 0u {
                let mid_phases = clock_midpoint(clock, phases);
                end_phases = clock_full_step(clock, phases);
                if (k + j + 1u) % ANCHOR_PERIOD == 0u {
                    end_phases = disturbance_phases(table_entry(j + 1u, 0u));
                }
                mid = signals_at(j, 1u, mid_phases);
                end = signals_at(j + 1u, 0u, end_phases);
                s = mid;
                xs = shifted(error_axpy(x, half, k1), shift_e(j, 0u), shift_edot(j, 0u));
            } else if phase == 1u {
                s = mid;
                xs = shifted(error_axpy(x, half, k2), shift_e(j, 1u), shift_edot(j, 1u));
            } else if phase == 2u {
                s = end;
                xs = shifted(error_axpy(x, dt, k3), shift_e(j, 2u), shift_edot(j, 2u));
            } else if it > 0u {
                s = end;
            }
            let ev = evaluate(s, xs, phase == 3u);
            if phase == 0u {
                k2 = ev.d;
            } else if phase == 1u {
                k3 = ev.d;
            } else if phase == 2u {
                let stepped = compensated_add(x, comp, rk4_combine(k1, k2, k3, ev.d, dt));
                x = stepped.x;
                comp = stepped.comp;
                last = k + j + 1u;
                if is_diverged(x) {
                    status = STATUS_DIVERGED;
                }
            } else {
                k1 = ev.d;
                if it > 0u {
                    start = end;
                    phases = end_phases;
                    accumulate_stats(&stats, &rms_comp, last, real(last) * dt, x, ev.obs);
                    hypothesis_step(&stats, &window, last, ev.obs);
                } else if k == 0u {
                    accumulate_stats(&stats, &rms_comp, 0u, 0.0, x, ev.obs);
                    hypothesis_step(&stats, &window, 0u, ev.obs);
                }
            }
        }
    }
    st.x = state_array(x);
    st.comp = state_array(comp);
    st.stats = stats;
    st.rms_comp = rms_comp;
    st.window = array<real, 2>(window.v_start, window.x2_start);
    states[a] = st;
    ct.hyp_start = window.start;
    ct.held = window.held;
    ct.pending = window.pending;
    ct.status = status;
    ct.last_step = last;
    counters[a] = ct;
}
