// stats.wgsl — the per-arm statistics, twin of the table in
// src/sim/stats.rs: each slot S_<COLUMN> (stats_slots.wgsl) folded as its
// row says.
// TailRms slots hold Σ v² over the tail, Kahan-summed (the CPU sums in
// f64; 2·10⁵ plain f32 additions lost 4·10⁻⁴ of e_tail_rms, measured); the
// host divides by the count. The rows the table stores as squares (norms and
// ratios of norms: `Stored::Square`) hold the largest square, rooted by the
// host. Unlike the CPU, the kernel evaluates e^{−λt} by r_exp at every step
// (a recurrence would drift by 3mu per step in f32; see stats::Decay).

// A + B e^{−λt}, the square of the envelope (eq. 48); twin:
// LaneTheory::envelope_squared.
fn envelope_squared(arm: ArmInput, t: real) -> real {
    return max(arm.theory[0] + arm.theory[1] * r_exp(-arm.theory[2] * t), 0.0);
}

// (‖w_L‖/ρ_L)², (‖w_E‖/ρ_E)²; twin: Observation::ratio_l_squared.
fn ratio_l_squared(obs: Observation) -> real {
    return obs.w_l_norm_squared / (obs.rho_l * obs.rho_l);
}

fn ratio_e_squared(obs: Observation) -> real {
    return obs.w_e_norm_squared / (obs.rho_e * obs.rho_e);
}

// Twin: `fold` of src/sim/stats.rs (the rows of the table, in order).
fn accumulate_stats(
    s: ptr<function, array<real, STATS_LEN>>,
    rms_comp: ptr<function, real>,
    arm: ArmInput,
    p: Params,
    k: u32,
    t: real,
    x: ErrorState,
    obs: Observation,
) {
    let r_squared = norm_squared_2(obs.r);
    if k >= cfg.tail_start {
        let e_squared = norm_squared_2(obs.e);
        (*s)[S_R_TAIL_MAX] = max((*s)[S_R_TAIL_MAX], r_squared);
        (*s)[S_E_TAIL_MAX] = max((*s)[S_E_TAIL_MAX], e_squared);
        (*s)[S_EDOT_TAIL_MAX] = max((*s)[S_EDOT_TAIL_MAX], norm_squared_2(obs.edot));
        let y = e_squared - *rms_comp;
        let sum = ((*s)[S_E_TAIL_RMS] + y) * cfg.unit;
        *rms_comp = (sum - (*s)[S_E_TAIL_RMS]) - y;
        (*s)[S_E_TAIL_RMS] = sum;
    }
    (*s)[S_UE_ABS_MAX] = max((*s)[S_UE_ABS_MAX], abs_max(obs.u_e));
    (*s)[S_I_ABS_MAX] = max((*s)[S_I_ABS_MAX], abs_max(x.i));
    (*s)[S_TAU_ABS_MAX] = max((*s)[S_TAU_ABS_MAX], abs_max(torque_constant(p) * x.i));
    if KIND == KIND_ROBUST {
        let ratio_l = ratio_l_squared(obs);
        let ratio_e = ratio_e_squared(obs);
        (*s)[S_RATIO_L_MAX] = max((*s)[S_RATIO_L_MAX], ratio_l);
        (*s)[S_RATIO_E_MAX] = max((*s)[S_RATIO_E_MAX], ratio_e);
        if k > 0u {
            (*s)[S_ENVELOPE_RATIO_MAX] = max((*s)[S_ENVELOPE_RATIO_MAX], r_squared / envelope_squared(arm, t));
        }
        if k >= cfg.tail_start {
            (*s)[S_V_TAIL_MAX] = max((*s)[S_V_TAIL_MAX], obs.lyapunov);
            (*s)[S_RATIO_L_TAIL_MAX] = max((*s)[S_RATIO_L_TAIL_MAX], ratio_l);
            (*s)[S_RATIO_E_TAIL_MAX] = max((*s)[S_RATIO_E_TAIL_MAX], ratio_e);
        }
    }
}

// The hypothesis window's state (model.md §11), carried in ArmState.
struct Window {
    // V and ‖x‖² at the window's start.
    v_start: real,
    x2_start: real,
    // k_h, the steps at which (47) held, and 1 while no window is open.
    start: u32,
    held: u32,
    pending: u32,
}

// Step k of the window; twin: HypothesisWindow::step. arm.theory holds
// A, B, λ, ε/λ, λ2/λ1.
fn hypothesis_step(s: ptr<function, array<real, STATS_LEN>>, w: ptr<function, Window>, arm: ArmInput, k: u32, obs: Observation) {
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
    let decay = r_exp(-arm.theory[2] * tau);
    let v_bound = (*w).v_start * decay + arm.theory[3] * (1.0 - decay);
    let a = arm.theory[0];
    let envelope_squared = max(a + (arm.theory[4] * (*w).x2_start - a) * decay, 0.0);
    (*s)[S_LYAP_RATIO_MAX] = max((*s)[S_LYAP_RATIO_MAX], obs.lyapunov / v_bound);
    (*s)[S_ENVELOPE_HYP_RATIO_MAX] = max((*s)[S_ENVELOPE_HYP_RATIO_MAX], norm_squared_2(obs.r) / envelope_squared);
}
