// engine.wgsl — the step loop, twin of src/sim/engine.rs: one invocation
// integrates one arm for a bounded number of RK4 steps (a dispatch),
// monitoring and accumulating the statistics at every step end; the state
// is carried between dispatches in `states`.
//
// The kernel is the concatenation of one file per Rust module, under the
// same function names (src/gpu/shader.rs assembles it):
//   real_f32.wgsl / real_f64.wgsl  src/numeric/soft_math.rs  (real, r_sin, r_cos, r_exp, r_tanh)
//   dual.wgsl                      src/numeric/dual.rs       (the Dual arithmetic, d_*)
//   model.wgsl                     src/plant/model.rs
//   signal.wgsl                    src/plant/signal.rs
//   control.wgsl                   src/control/laws.rs
//   rk4.wgsl                       src/sim/rk4.rs
//   stats_slots.wgsl, stats.wgsl   src/sim/stats.rs
//   engine.wgsl                    src/sim/engine.rs, and the structs of src/gpu/layout.rs
// The Rust twins are generic over the scalar; here the controller's u_L is
// written once on dual numbers, and its primal part is bit for bit the plain
// evaluation (the CPU's Dual computes its value with the same operations).
// Constants shared with Rust are checked against their twins by a test
// (src/gpu/layout.rs).

// STATUS_* and Config, shared with the n-link kernel: config.wgsl.

// Twin: gpu::layout::GpuArmF32 / GpuArmF64. What the sampler drew for one arm.
struct ArmInput {
    params: array<real, 16>,
    torque: array<real, SIGNAL_LEN>,
    voltage: array<real, SIGNAL_LEN>,
    // e0_1, e0_2, edot0_1, edot0_2
    init: array<real, 4>,
    // A, B, λ of the Theorem 3.1 envelope, ε/λ, λ2/λ1, (pad)
    theory: array<real, 6>,
}

// Twins: gpu::layout::STEP_ENTRY_LEN and the rest, built by
// gpu::pack::step_table. The host's step table, one entry per step
// of the dispatch and one more: t_k and t_k + dt/2 (t_k the previous step's
// end, t_0 = 0), the desired trajectory there (q, q̇, q̈, q⃛, sin q, cos q per
// joint, ‖q̈_d‖ and its rate, evaluated in f64 and rounded), and the step's stage shifts
// (Δe, Δė at k2, k3, k4; sim::rk4::StageShifts), padded to whole vec4s. Step
// k's end is entry k + 1's start.
const STEP_ENTRY_LEN: u32 = 44u;
const ENTRY_REFERENCE: u32 = 2u;
const REFERENCE_LEN: u32 = 14u;
const ENTRY_SHIFTS: u32 = 30u;

// Twin: gpu::layout::GpuStateF32 / GpuStateF64. Carried between dispatches.
struct ArmState {
    // e1, e2, ė1, ė2, I1, I2 (error coordinates)
    x: array<real, 6>,
    // the compensation of the Kahan-summed state, same order
    comp: array<real, 6>,
    // the accumulated statistics, slot S_<COLUMN> for each row of the
    // table in src/sim/stats.rs (stats_slots.wgsl)
    stats: array<real, STATS_LEN>,
    // The hypothesis window (stats.wgsl): V and ‖x‖² at its start
    window: array<real, 2>,
    // The Kahan compensation of the e_tail_rms sum (stats.wgsl)
    rms_comp: real,
    status: u32,
    diverged_step: u32,
    // k_h, steps held, 1 while no window is open
    hyp_start: u32,
    held_count: u32,
    pending: u32,
    // cfg.design, as this kernel ran the arm.
    design: u32,
}

@group(0) @binding(0) var<storage, read> cfg: Config;
@group(0) @binding(1) var<storage, read> arms: array<ArmInput>;
@group(0) @binding(2) var<storage, read_write> states: array<ArmState>;
// The step table of this dispatch, in a uniform buffer's window of
// TABLE_BYTES (WebGPU's guaranteed uniform binding size): at most
// TABLE_BYTES / (STEP_ENTRY_LEN·REAL_BYTES) entries, so a dispatch runs at
// most one step fewer (371 in f32, 185 in f64; the host slices its
// submissions so). Uniform, not storage: every invocation reads the same
// entry, which a GPU serves from its constant cache, and lavapipe loads a
// uniform buffer with vector gathers where it loads a storage buffer in a
// loop over the lanes with a branch per lane (1.3–1.5× the whole kernel in
// f32, measured: docs/benchmarks.md).
const TABLE_BYTES: u32 = 65536u;
@group(0) @binding(3) var<uniform> steps: array<vec4<real>, TABLE_BYTES / (4u * REAL_BYTES)>;

// Entry b of the table's row j.
fn table_entry(j: u32, b: u32) -> real {
    return steps[j * (STEP_ENTRY_LEN / 4u) + b / 4u][b % 4u];
}

fn is_diverged(x: ErrorState) -> bool {
    let lim = cfg.divergence_limit;
    let ok = abs(x.e) < vec2<real>(lim) & abs(x.edot) < vec2<real>(lim) & abs(x.i) < vec2<real>(lim);
    return !all(ok);
}

// Two entries of the table's row j from offset b, read from the buffer (not
// through a copy of the row: a private array with computed indices spills).
fn table_pair(j: u32, b: u32) -> vec2<real> {
    return vec2<real>(table_entry(j, b), table_entry(j, b + 1u));
}

// The signals at entry j's start (which = 0) or middle (which = 1): the
// trajectory from the table, the arm's disturbances from their phases there.
// Twin: sim::rk4::signals_with.
fn signals_at(arm: ArmInput, j: u32, which: u32, d: DisturbancePhases) -> Signals {
    let t = table_entry(j, which);
    let b = ENTRY_REFERENCE + which * REFERENCE_LEN;
    let r = Reference(
        table_pair(j, b),
        table_pair(j, b + 2u),
        table_pair(j, b + 4u),
        table_pair(j, b + 6u),
        table_pair(j, b + 8u),
        table_pair(j, b + 10u),
        table_entry(j, b + 12u),
        table_entry(j, b + 13u),
    );
    return Signals(t, r, sines_value_at(arm.torque, N_TORQUE, d.torque), sines_value_at(arm.voltage, N_VOLTAGE, d.voltage));
}

fn step_signals(arm: ArmInput, j: u32, start: Signals, mid: DisturbancePhases, end: DisturbancePhases) -> StepSignals {
    let b = ENTRY_SHIFTS;
    return StepSignals(
        start,
        signals_at(arm, j, 1u, mid),
        signals_at(arm, j + 1u, 0u, end),
        array<vec2<real>, 3>(table_pair(j, b), table_pair(j, b + 2u), table_pair(j, b + 4u)),
        array<vec2<real>, 3>(table_pair(j, b + 6u), table_pair(j, b + 8u), table_pair(j, b + 10u)),
    );
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let a = gid.x;
    if a >= cfg.n_arms {
        return;
    }
    // Before the early returns: an arm that diverged still reports its design.
    states[a].design = cfg.design;
    var st = states[a];
    if st.status != STATUS_RUNNING {
        return;
    }
    let arm = arms[a];
    let p = params_from(arm.params);
    inv_inductance = vec2<real>(1.0) / inductance(p);
    var stats = st.stats;
    var rms_comp = st.rms_comp;
    var k = cfg.step_begin;
    var x = ErrorState(vec2<real>(st.x[0], st.x[1]), vec2<real>(st.x[2], st.x[3]), vec2<real>(st.x[4], st.x[5]));
    var comp = ErrorState(vec2<real>(st.comp[0], st.comp[1]), vec2<real>(st.comp[2], st.comp[3]), vec2<real>(st.comp[4], st.comp[5]));
    var window = Window(st.window[0], st.window[1], st.hyp_start, st.held_count, st.pending);
    // The disturbances' phases at t_k as the CPU's DisturbanceClock reaches
    // them (at_step): a true sin/cos at the last anchor step, then one
    // rotation by ω dt per step since (fewer than ANCHOR_PERIOD).
    let clock = disturbance_clock(arm, cfg.dt);
    var phases = disturbance_phases(arm, cfg.anchor_time);
    for (var j = k - k % ANCHOR_PERIOD; j < k; j++) {
        phases = clock_full_step(clock, phases);
    }
    // t_k's signals: entry 0's start (the last dispatch's end).
    var start = signals_at(arm, 0u, 0u, phases);
    if k == 0u {
        x = initial_state(arm, start);
        if is_diverged(x) {
            states[a].status = STATUS_DIVERGED;
            states[a].diverged_step = 0u;
            return;
        }
        window = Window(0.0, 0.0, 0u, 0u, 1u);
        let obs = monitor(arm, p, start, x);
        accumulate_stats(&stats, &rms_comp, arm, p, 0u, 0.0, x, obs);
        if KIND == KIND_ROBUST {
            hypothesis_step(&stats, &window, arm, 0u, obs);
        }
    }
    let k_end = min(k + cfg.step_count, cfg.steps_total);
    let dt = cfg.dt;
    // ẋ at the step's start: from the control there (after that, from the monitoring).
    var k1 = closed_loop_derivative(p, start, x, control(arm, start, x));
    var status = STATUS_RUNNING;
    var last = k;
    // The loop runs to k_end on every invocation, a diverged arm idle (not
    // `break`): a uniform loop keeps k and j uniform, so that drivers read
    // the step table once per step for all invocations (lavapipe gathered
    // it per invocation behind a divergent break: 1.5× slower, measured).
    for (var j = 0u; k + j < k_end; j++) {
        if status == STATUS_RUNNING {
            let mid = clock_midpoint(clock, phases);
            var end = clock_full_step(clock, phases);
            if (k + j + 1u) % ANCHOR_PERIOD == 0u {
                end = disturbance_phases(arm, table_entry(j + 1u, 0u));
            }
            let sig = step_signals(arm, j, start, mid, end);
            let stepped = rk4_step(arm, p, sig, dt, x, comp, k1);
            x = stepped.x;
            comp = stepped.comp;
            last = k + j + 1u;
            if is_diverged(x) {
                status = STATUS_DIVERGED;
            } else {
                start = sig.end;
                phases = end;
                let t = real(last) * dt;
                let obs = monitor(arm, p, start, x);
                k1 = step_start_derivative(p, start, x, obs);
                accumulate_stats(&stats, &rms_comp, arm, p, last, t, x, obs);
                if KIND == KIND_ROBUST {
                    hypothesis_step(&stats, &window, arm, last, obs);
                }
            }
        }
    }
    st.x = array<real, 6>(x.e.x, x.e.y, x.edot.x, x.edot.y, x.i.x, x.i.y);
    st.comp = array<real, 6>(comp.e.x, comp.e.y, comp.edot.x, comp.edot.y, comp.i.x, comp.i.y);
    st.stats = stats;
    st.rms_comp = rms_comp;
    st.window = array<real, 2>(window.v_start, window.x2_start);
    st.hyp_start = window.start;
    st.held_count = window.held;
    st.pending = window.pending;
    st.status = status;
    st.diverged_step = last;
    states[a] = st;
}
