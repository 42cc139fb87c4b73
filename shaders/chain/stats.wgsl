// chain/stats.wgsl — the per-arm statistics on N joints, the fold of
// stats.wgsl (whose slot constants S_<COLUMN> and EMPTY this kernel
// includes) with joint vectors: twin of `fold` in src/sim/stats.rs.

fn envelope_squared(t: real) -> real {
    return max(arm_theory[0] + arm_theory[1] * r_exp(-arm_theory[2] * t), 0.0);
}

fn ratio_l_squared(obs: Observation) -> real {
    return obs.w_l_norm_squared / (obs.rho_l * obs.rho_l);
}

fn ratio_e_squared(obs: Observation) -> real {
    return obs.w_e_norm_squared / (obs.rho_e * obs.rho_e);
}

fn accumulate_stats(s: ptr<function, array<real, STATS_LEN>>, rms_comp: ptr<function, real>, k: u32, t: real, x: ErrorState, obs: Observation) {
    let r_squared = jv_norm_squared(obs.r);
    if k >= cfg.tail_start {
        let e_squared = jv_norm_squared(obs.e);
        (*s)[S_R_TAIL_MAX] = max((*s)[S_R_TAIL_MAX], r_squared);
        (*s)[S_E_TAIL_MAX] = max((*s)[S_E_TAIL_MAX], e_squared);
        (*s)[S_EDOT_TAIL_MAX] = max((*s)[S_EDOT_TAIL_MAX], jv_norm_squared(obs.edot));
        let y = e_squared - *rms_comp;
        let sum = ((*s)[S_E_TAIL_RMS] + y) * cfg.unit;
        *rms_comp = (sum - (*s)[S_E_TAIL_RMS]) - y;
        (*s)[S_E_TAIL_RMS] = sum;
    }
    (*s)[S_UE_ABS_MAX] = max((*s)[S_UE_ABS_MAX], jv_abs_max(obs.u_e));
    (*s)[S_I_ABS_MAX] = max((*s)[S_I_ABS_MAX], jv_abs_max(x.i));
    (*s)[S_TAU_ABS_MAX] = max((*s)[S_TAU_ABS_MAX], jv_abs_max(jv_mul(torque_constant, x.i)));
    let ratio_l = ratio_l_squared(obs);
    let ratio_e = ratio_e_squared(obs);
    (*s)[S_RATIO_L_MAX] = max((*s)[S_RATIO_L_MAX], ratio_l);
    (*s)[S_RATIO_E_MAX] = max((*s)[S_RATIO_E_MAX], ratio_e);
    if k > 0u {
        (*s)[S_ENVELOPE_RATIO_MAX] = max((*s)[S_ENVELOPE_RATIO_MAX], r_squared / envelope_squared(t));
    }
    if k >= cfg.tail_start {
        (*s)[S_V_TAIL_MAX] = max((*s)[S_V_TAIL_MAX], obs.lyapunov);
        (*s)[S_RATIO_L_TAIL_MAX] = max((*s)[S_RATIO_L_TAIL_MAX], ratio_l);
        (*s)[S_RATIO_E_TAIL_MAX] = max((*s)[S_RATIO_E_TAIL_MAX], ratio_e);
    }
}

// The hypothesis window (model.md §11), as stats.wgsl's.
struct Window { v_start: real, x2_start: real, start: u32, held: u32, pending: u32 }

fn hypothesis_step(s: ptr<function, array<real, STATS_LEN>>, w: ptr<function, Window>, k: u32, obs: Observation) {
    let held = ratio_l_squared(obs) <= 1.0 && ratio_e_squared(obs) <= 1.0;
    if !held {
        (*w).pending = 1u;
        return;
    }
    (*w).held += 1u;
    if (*w).pending == 1u {
        (*w).pending = 0u;
        (*w).start = k;
        (*w).v_start = obs.lyapunov;
        (*w).x2_start = obs.x_norm_squared;
        (*s)[S_LYAP_RATIO_MAX] = EMPTY;
        (*s)[S_ENVELOPE_HYP_RATIO_MAX] = EMPTY;
        return;
    }
    let tau = real(k - (*w).start) * cfg.dt;
    let decay = r_exp(-arm_theory[2] * tau);
    let v_bound = (*w).v_start * decay + arm_theory[3] * (1.0 - decay);
    let a = arm_theory[0];
    let envelope_squared = max(a + (arm_theory[4] * (*w).x2_start - a) * decay, 0.0);
    (*s)[S_LYAP_RATIO_MAX] = max((*s)[S_LYAP_RATIO_MAX], obs.lyapunov / v_bound);
    (*s)[S_ENVELOPE_HYP_RATIO_MAX] = max((*s)[S_ENVELOPE_HYP_RATIO_MAX], jv_norm_squared(obs.r) / envelope_squared);
}
