//! The hypothesis window and the Lyapunov check (model.md §11), online with
//! O(1) state per arm: the bounding condition (47) is tracked step by step;
//! the last window in which it held at every step to the end of the run
//! starts at t_hyp, and from there on the measured V and ‖r‖ are held
//! against the comparison bounds that Theorem 3.1's proof gives:
//!
//! ```text
//! V_k ≤ V_bound_k = V(t_hyp) e^{−λτ} + (ε/λ)(1 − e^{−λτ})
//! ‖r_k‖ ≤ envelope_hyp_k = (A + ((λ2/λ1)‖x(t_hyp)‖² − A) e^{−λτ})^{1/2}
//! ```
//!
//! with τ = t_k − t_hyp. Whenever (47) fails at a step, the candidate window
//! restarts at the next step. The ratios are folded as squares (no square
//! root per step, as the table's `Stored::Square` rows), and e^{−λτ}
//! advances by one multiplication per step (`super::stats::Decay`). Twin:
//! `hypothesis_step` in `shaders/stats.wgsl`.

use super::stats::{keep, Decay, LaneTheory, Stats, DECAY_ANCHOR_PERIOD, EMPTY};
use crate::numeric::Lanes;

/// The window's state per lane, in f64 lanes (step indices and counts are
/// exact integers in f64 up to 2^53).
#[derive(Clone, Copy, Debug)]
pub(crate) struct HypothesisWindow<W> {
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
    /// e^{−λτ}, τ = t_k − t_hyp, at the latest step.
    decay: W,
}

impl<W: Lanes<Wide = W>> HypothesisWindow<W> {
    pub(crate) fn new() -> Self {
        let zero = W::zero();
        HypothesisWindow { pending: W::one(), start: zero, held: zero, v_start: zero, x2_start: zero, decay: W::one() }
    }

    /// Step k (t_k − t_hyp = (k − k_h)·dt): `ratio_l_squared`,
    /// `ratio_e_squared` the squared bounding ratios, `v` and `x2` the
    /// Lyapunov function and ‖x‖², `r_norm_squared` ‖r‖², `envelope` the
    /// run's e^{−λ t} (for its e^{−λ dt}); updates the window and the two
    /// running maxima of `stats` (the second as a square), in the lanes
    /// `alive` (1) only.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn step(
        &mut self,
        k: u64,
        dt: f64,
        ratio_l_squared: W,
        ratio_e_squared: W,
        v: W,
        x2: W,
        r_norm_squared: W,
        theory: &LaneTheory<W>,
        envelope: &Decay<W>,
        stats: &mut Stats<W>,
        alive: W,
    ) {
        let (one, zero) = (W::one(), W::zero());
        // held_k = ratio_L ≤ 1 and ratio_E ≤ 1 (so their squares), as 1 or 0.
        let held = (ratio_l_squared - one).select_pos(zero, one) * (ratio_e_squared - one).select_pos(zero, one);
        let opens = held * self.pending;
        let inside = held - opens;
        let k_w = W::from_f64(k as f64);
        // e^{−λτ} at τ = (k − k_h)·dt for lanes inside a window: the last
        // step's times e^{−λ dt}, or a true exp every DECAY_ANCHOR_PERIOD steps.
        let decay = if k.is_multiple_of(DECAY_ANCHOR_PERIOD) {
            (theory.neg_lambda * ((k_w - self.start) * W::from_f64(dt))).exp()
        } else {
            self.decay * envelope.per_step
        };
        let v_bound = self.v_start * decay + theory.v_ult * (one - decay);
        let envelope_squared = (theory.a + (theory.lambda2_over_lambda1 * self.x2_start - theory.a) * decay).max(zero);
        let empty = W::from_f64(EMPTY);
        let lyap = inside.select_pos(stats.lyap_ratio_max.max(v / v_bound), opens.select_pos(empty, stats.lyap_ratio_max));
        let env = inside.select_pos(
            stats.envelope_hyp_ratio_max.max(r_norm_squared / envelope_squared),
            opens.select_pos(empty, stats.envelope_hyp_ratio_max),
        );
        // (A window that opens here has τ = 0.)
        self.decay = keep(alive, opens.select_pos(one, decay), self.decay);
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
    pub(crate) fn open_since(&self, lane: usize) -> Option<(u64, f64, f64)> {
        (self.pending.lane(lane) == 0.0).then(|| (self.start.lane(lane) as u64, self.v_start.lane(lane), self.x2_start.lane(lane)))
    }

    /// Lane i's window results into `stats`.
    pub(crate) fn finish(&self, lane: usize, steps: u64, dt: f64, stats: &mut Stats<f64>) {
        let (start, held) = (self.start.lane(lane) as u64, self.held.lane(lane) as u64);
        window_results(start, held, self.pending.lane(lane) != 0.0, steps, dt, stats);
    }
}

/// The window's rows of `stats` from its counts (the CPU's lanes and the
/// kernel's state alike): t_hyp = k_h·dt (NaN when (47) failed at the last
/// step: no window), the fraction of the N + 1 step ends held, and the two
/// maxima (NaN without a window, or where no step followed k_h).
pub(crate) fn window_results(start: u64, held: u64, pending: bool, steps: u64, dt: f64, stats: &mut Stats<f64>) {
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

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;

    fn theory() -> LaneTheory<f64> {
        // λ = 2, ε/λ = 0.5, A = 0.25, λ2/λ1 = 3 (B is not used by the window).
        LaneTheory { a: 0.25, b: 0.0, neg_lambda: -2.0, v_ult: 0.5, lambda2_over_lambda1: 3.0 }
    }

    fn empty_stats() -> Stats<f64> {
        Stats { lyap_ratio_max: EMPTY, envelope_hyp_ratio_max: EMPTY, ..Default::default() }
    }

    /// The comparison bound of V from a window opened at k_h with V(t_hyp) = v0.
    fn v_bound(v0: f64, k: u64, k_h: u64) -> f64 {
        let decay = (-2.0 * (k - k_h) as f64 * DT).exp();
        v0 * decay + 0.5 * (1.0 - decay)
    }

    /// Runs the window over steps 0..=n with (47) failing at the steps in
    /// `fails`, V(k) = v(k), ‖x‖² = 1, ‖r‖ = 0.1 (the squared ratios and
    /// ‖r‖² go in; the envelope ratio comes out squared, and is rooted here
    /// as `ArmStats::from_accumulated` does).
    fn run(n: u64, fails: &[u64], v: impl Fn(u64) -> f64) -> (Stats<f64>, HypothesisWindow<f64>) {
        let (theory, mut stats, mut window) = (theory(), empty_stats(), HypothesisWindow::<f64>::new());
        let envelope = Decay::new(&theory, DT);
        for k in 0..=n {
            let ratio_e = if fails.contains(&k) { 1.5f64 } else { 0.5 };
            window.step(k, DT, 0.9 * 0.9, ratio_e * ratio_e, v(k), 1.0, 0.1 * 0.1, &theory, &envelope, &mut stats, 1.0);
        }
        if stats.envelope_hyp_ratio_max != EMPTY {
            stats.envelope_hyp_ratio_max = stats.envelope_hyp_ratio_max.sqrt();
        }
        window.finish(0, n, DT, &mut stats);
        (stats, window)
    }

    /// Relative agreement to the bound of e^{−λτ} by multiplication
    /// (3mu, m < DECAY_ANCHOR_PERIOD) and a few roundings of the ratio.
    fn close(got: f64, want: f64) -> bool {
        (got - want).abs() <= 4e-13 * want.abs()
    }

    #[test]
    fn a_condition_held_throughout_opens_the_window_at_zero() {
        // 2500 steps: across two true-exp anchors of the decay.
        let (stats, window) = run(2500, &[], |_| 0.2);
        assert_eq!(stats.t_hyp, 0.0);
        assert_eq!(stats.hyp_fraction, 1.0);
        assert_eq!(window.open_since(0), Some((0, 0.2, 1.0)));
        // V = 0.2 stays below its bound, which rises from 0.2 toward ε/λ = 0.5.
        let expected = (1..=2500).map(|k| 0.2 / v_bound(0.2, k, 0)).fold(f64::MIN, f64::max);
        assert!(close(stats.lyap_ratio_max, expected), "{} against {expected}", stats.lyap_ratio_max);
        assert!(stats.lyap_ratio_max < 1.0);
        // ‖r‖ = 0.1 against (A + (3·1 − A) e^{−λτ})^{1/2}, largest at the end.
        let envelope_end = (0.25f64 + (3.0 - 0.25) * (-2.0 * 2500.0 * DT).exp()).sqrt();
        assert!(close(stats.envelope_hyp_ratio_max, 0.1 / envelope_end), "{}", stats.envelope_hyp_ratio_max);
    }

    #[test]
    fn the_window_restarts_after_the_last_failure_and_finds_its_violation() {
        // (47) fails at 0..5 and at 40; the window opens at 41. Inside it,
        // V exceeds its bound by 10% at step 70 only; the violation at 20 lies
        // in an earlier window and must not count.
        let fails: Vec<u64> = (0..5).chain([40]).collect();
        let bound_41 = |k| v_bound(0.3, k, 41);
        let v = |k: u64| match k {
            20 => 100.0,
            70 => 1.1 * bound_41(70),
            k if k >= 41 => 0.5 * bound_41(k),
            _ => 0.3,
        };
        let (stats, window) = run(120, &fails, v);
        assert_eq!(stats.t_hyp, 41.0 * DT);
        assert_eq!(stats.hyp_fraction, (121 - 6) as f64 / 121.0);
        assert_eq!(window.open_since(0).map(|w| w.0), Some(41));
        let v_41 = v(41);
        assert_eq!(v_41, 0.5 * 0.3, "V at the window's start is the test's own value");
        // The window's bound starts from V(41) itself, not from the 0.3 used above.
        let expected = (42..=120).map(|k| v(k) / v_bound(v_41, k, 41)).fold(f64::MIN, f64::max);
        assert!(close(stats.lyap_ratio_max, expected), "{} against {expected}", stats.lyap_ratio_max);
        assert!(stats.lyap_ratio_max > 1.0, "the violation at step 70 is seen: {}", stats.lyap_ratio_max);
    }

    #[test]
    fn a_failure_at_the_last_step_leaves_no_window() {
        let (stats, window) = run(50, &[50], |_| 0.2);
        assert!(stats.t_hyp.is_nan() && stats.lyap_ratio_max.is_nan() && stats.envelope_hyp_ratio_max.is_nan());
        assert_eq!(stats.hyp_fraction, 50.0 / 51.0);
        assert_eq!(window.open_since(0), None);
    }

    #[test]
    fn a_window_opened_at_the_last_step_has_no_ratios() {
        let (stats, _) = run(50, &[49], |_| 0.2);
        assert_eq!(stats.t_hyp, 50.0 * DT);
        assert!(stats.lyap_ratio_max.is_nan() && stats.envelope_hyp_ratio_max.is_nan());
    }
}
