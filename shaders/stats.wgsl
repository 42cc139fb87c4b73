// stats.wgsl — the per-arm statistics, twin of the table in
// src/sim/stats.rs: one slot S_<COLUMN> per row, in the table's order
// (checked by a test against STATISTICS), each folded as its row says.
// TailRms slots hold Σ v² over the tail; the host divides by the count.

const S_R_TAIL_MAX: u32 = 0u;
const S_E_TAIL_MAX: u32 = 1u;
const S_EDOT_TAIL_MAX: u32 = 2u;
const S_E_TAIL_RMS: u32 = 3u;
const S_UE_ABS_MAX: u32 = 4u;
const S_I_ABS_MAX: u32 = 5u;
const S_TAU_ABS_MAX: u32 = 6u;
const S_RATIO_L_MAX: u32 = 7u;
const S_RATIO_E_MAX: u32 = 8u;
const S_ENVELOPE_RATIO_MAX: u32 = 9u;
const STATS_LEN: u32 = 10u;

// (A + B e^{−λt})^{1/2} (eq. 48); twin: LaneEnvelope::at.
fn envelope_r(arm: ArmInput, t: real) -> real {
    return sqrt(max(arm.theory[0] + arm.theory[1] * r_exp(-arm.theory[2] * t), 0.0));
}

// Twin: StatsAccumulator::fold (the rows of the table, in order).
fn accumulate_stats(s: ptr<function, array<real, STATS_LEN>>, arm: ArmInput, p: Params, k: u32, t: real, x: State, obs: Observation) {
    let r_norm = length_2(obs.r);
    if k >= cfg.tail_start {
        let e_norm = length_2(obs.e);
        (*s)[S_R_TAIL_MAX] = max((*s)[S_R_TAIL_MAX], r_norm);
        (*s)[S_E_TAIL_MAX] = max((*s)[S_E_TAIL_MAX], e_norm);
        (*s)[S_EDOT_TAIL_MAX] = max((*s)[S_EDOT_TAIL_MAX], length_2(obs.edot));
        (*s)[S_E_TAIL_RMS] += e_norm * e_norm;
    }
    (*s)[S_UE_ABS_MAX] = max((*s)[S_UE_ABS_MAX], abs_max(obs.u_e));
    (*s)[S_I_ABS_MAX] = max((*s)[S_I_ABS_MAX], abs_max(x.i));
    (*s)[S_TAU_ABS_MAX] = max((*s)[S_TAU_ABS_MAX], abs_max(torque_constant(p) * x.i));
    if KIND == KIND_ROBUST {
        (*s)[S_RATIO_L_MAX] = max((*s)[S_RATIO_L_MAX], obs.w_l_norm / obs.rho_l);
        (*s)[S_RATIO_E_MAX] = max((*s)[S_RATIO_E_MAX], obs.w_e_norm / obs.rho_e);
        if k > 0u {
            (*s)[S_ENVELOPE_RATIO_MAX] = max((*s)[S_ENVELOPE_RATIO_MAX], r_norm / envelope_r(arm, t));
        }
    }
}
