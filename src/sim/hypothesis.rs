//! The hypothesis window and the Lyapunov check (model.md §11), online with
//! O(1) state per arm: the bounding condition (47) is tracked step by step;
//! the last window in which it held at every step to the end of the run
//! starts at t_hyp, and from there on the measured V and ‖r‖ are held
//! against the comparison bounds that Theorem 3.1's proof gives:
//!
//!     V_k ≤ V_bound_k = V(t_hyp) e^{−λτ} + (ε/λ)(1 − e^{−λτ})
//!     ‖r_k‖ ≤ envelope_hyp_k = (A + ((λ2/λ1)‖x(t_hyp)‖² − A) e^{−λτ})^{1/2}
//!
//! with τ = t_k − t_hyp. Whenever (47) fails at a step, the candidate window
//! restarts at the next step. Twin: `hypothesis_step` in `shaders/stats.wgsl`.

use super::stats::{keep, LaneTheory, Stats};
use crate::numeric::Lanes;

/// What a running maximum holds before its first value: no step has
/// followed the window's start yet (the ratios themselves are ≥ 0).
pub const EMPTY: f64 = -1.0;

/// The window's state per lane, in f64 lanes (step indices and counts are
/// exact integers in f64 up to 2^53).
#[derive(Clone, Copy, Debug)]
pub struct HypothesisWindow<W> {
    /// 1 while no window is open (at the start, and after a step where
    /// (47) failed), 0 once one is.
    pending: W,
    /// k_h: the step the open window started at.
    start: W,
    /// Steps at which (47) held.
    held: W,
    /// V and ‖x‖² at the window's start.
    v_start: W,
    x2_start: W,
}

impl<W: Lanes<Wide = W>> HypothesisWindow<W> {
    pub fn new() -> Self {
        let zero = W::zero();
        HypothesisWindow { pending: W::one(), start: zero, held: zero, v_start: zero, x2_start: zero }
    }

    /// Step k (t_k − t_hyp = (k − k_h)·dt): `ratio_l`, `ratio_e` the bounding
    /// ratios, `v` and `x2` the Lyapunov function and ‖x‖², `r_norm` ‖r‖;
    /// updates the window and the two running maxima of `stats`, in the
    /// lanes `alive` (1) only.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn step(
        &mut self,
        k: u64,
        dt: f64,
        ratio_l: W,
        ratio_e: W,
        v: W,
        x2: W,
        r_norm: W,
        theory: &LaneTheory<W>,
        stats: &mut Stats<W>,
        alive: W,
    ) {
        let (one, zero) = (W::one(), W::zero());
        // held_k = ratio_L ≤ 1 and ratio_E ≤ 1, as 1 or 0.
        let held = (ratio_l - one).select_pos(zero, one) * (ratio_e - one).select_pos(zero, one);
        let opens = held * self.pending;
        let inside = held - opens;
        let k_w = W::from_f64(k as f64);
        // The comparison bounds at τ = (k − k_h)·dt, for lanes inside a window.
        let tau = (k_w - self.start) * W::from_f64(dt);
        let decay = (theory.neg_lambda * tau).exp();
        let v_bound = self.v_start * decay + theory.v_ult * (one - decay);
        let envelope = (theory.a + (theory.lambda2_over_lambda1 * self.x2_start - theory.a) * decay).max(zero).sqrt();
        let empty = W::from_f64(EMPTY);
        let lyap = inside.select_pos(stats.lyap_ratio_max.max(v / v_bound), opens.select_pos(empty, stats.lyap_ratio_max));
        let env =
            inside.select_pos(stats.envelope_hyp_ratio_max.max(r_norm / envelope), opens.select_pos(empty, stats.envelope_hyp_ratio_max));
        stats.lyap_ratio_max = keep(alive, lyap, stats.lyap_ratio_max);
        stats.envelope_hyp_ratio_max = keep(alive, env, stats.envelope_hyp_ratio_max);
        self.start = keep(alive, opens.select_pos(k_w, self.start), self.start);
        self.v_start = keep(alive, opens.select_pos(v, self.v_start), self.v_start);
        self.x2_start = keep(alive, opens.select_pos(x2, self.x2_start), self.x2_start);
        self.held = keep(alive, self.held + held, self.held);
        self.pending = keep(alive, one - held, self.pending);
    }

    /// Lane i's open window: its start k_h, and V and ‖x‖² there (None while
    /// (47) fails at the latest step).
    pub fn open_since(&self, lane: usize) -> Option<(u64, f64, f64)> {
        (self.pending.lane(lane) == 0.0).then(|| (self.start.lane(lane) as u64, self.v_start.lane(lane), self.x2_start.lane(lane)))
    }

    /// Lane i's window results into `stats`.
    pub fn finish(&self, lane: usize, steps: u64, dt: f64, stats: &mut Stats<f64>) {
        let (start, held) = (self.start.lane(lane) as u64, self.held.lane(lane) as u64);
        window_results(start, held, self.pending.lane(lane) != 0.0, steps, dt, stats);
    }
}

/// The window's rows of `stats` from its counts (the CPU's lanes and the
/// kernel's state alike): t_hyp = k_h·dt (NaN when (47) failed at the last
/// step: no window), the fraction of the N + 1 step ends held, and the two
/// maxima (NaN without a window, or where no step followed k_h).
pub fn window_results(start: u64, held: u64, pending: bool, steps: u64, dt: f64, stats: &mut Stats<f64>) {
    stats.hyp_fraction = held as f64 / (steps + 1) as f64;
    if pending {
        stats.t_hyp = f64::NAN;
        stats.lyap_ratio_max = f64::NAN;
        stats.envelope_hyp_ratio_max = f64::NAN;
        return;
    }
    stats.t_hyp = start as f64 * dt;
    for v in [&mut stats.lyap_ratio_max, &mut stats.envelope_hyp_ratio_max] {
        if *v == EMPTY {
            *v = f64::NAN;
        }
    }
}

impl<W: Lanes<Wide = W>> Default for HypothesisWindow<W> {
    fn default() -> Self {
        Self::new()
    }
}
