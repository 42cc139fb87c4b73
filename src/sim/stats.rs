//! The per-arm statistics of a run, as one table (`statistics!`): each row
//! names a statistic, how it folds its per-step value over the run, which
//! controllers have it, how closely two backends must agree on it, and the
//! per-step value itself. The table generates the fold of a step into every
//! statistic ([`fold`], generic over [`Lanes`], so one body serves one arm
//! and sixteen; `super::accumulator` runs it along a run), the finished
//! [`ArmStats`], the Arrow columns and their order, the kernel's slot
//! indices (`S_<COLUMN>` in `shaders/stats.wgsl`, checked against
//! [`STATISTICS`] by the unit tests of `src/gpu/layout.rs`) and the validation classes.
//!
//! Adding a statistic is one row here (with its per-step value, a method of
//! [`StepContext`] if it needs a new quantity) and its twin in
//! `shaders/stats.wgsl`.

use crate::control::theory::Theory;
use crate::control::ErrorState;
use crate::control::Observation;
use crate::numeric::{JointVector, Lanes, Real};
use crate::plant::{ArmKind, PaperArm};

/// What a running maximum of the hypothesis window holds before its first
/// value: no step has followed the window's start yet (the ratios
/// themselves are ≥ 0). [`ArmStats::from_accumulated`] leaves it unrooted.
pub(crate) const EMPTY: f64 = -1.0;

/// How a statistic folds its per-step value v_k over the step ends k = 0 … N.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fold {
    /// max of v_k over the tail window (k ≥ the first step with t ≥ t_tail).
    TailMax,
    /// sqrt(mean of v_k² over the tail window); the kernel accumulates Σ v_k².
    TailRms,
    /// max of v_k over the whole run, t = 0 included.
    RunMax,
    /// max of v_k over t > 0.
    AfterStartMax,
    /// mean of v_k over the whole run, t = 0 included: a fraction of the
    /// time where v_k is 0 or 1.
    RunMean,
    /// Set by the hypothesis window (`super::hypothesis`), not folded step
    /// by step from a value of its own.
    Window,
}

/// Which controllers a statistic exists for (null in the results otherwise).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    /// Both controllers.
    All,
    /// The robust controller only: it needs ρ_L, ρ_E or Theorem 3.1.
    Robust,
    /// Runs with a drive only (model.md §14): what its limits and its
    /// error did.
    Drive,
    /// The robust controller with a drive.
    RobustDrive,
}

/// What kind of quantity a statistic is, for the tolerances of comparisons
/// between backends, precisions and step sizes (docs/validation.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    /// A tail-window error: integration error proper.
    Tail,
    /// A peak of the initial transient, sampled at step ends.
    Peak,
    /// A ratio to a bounding function or an envelope.
    Ratio,
    /// A quantity the robust controller's boundary layer amplifies the
    /// rounding of, so that f32 carries fewer of its digits: V = ½ rᵀM r +
    /// ½ ηᵀL η (quadratic in η) and its ratios, and the steady-state ratio
    /// ‖w_E‖/ρ_E (driven by L u̇_L).
    Amplified,
    /// Where the hypothesis window starts, and how often (47) held: step
    /// counts, which rounding can move by whole stretches where (47) is
    /// marginal; compared only between implementations of one precision.
    Window,
}

impl Class {
    /// Every class, in declaration order.
    pub const ALL: [Class; 5] = [Class::Tail, Class::Peak, Class::Ratio, Class::Amplified, Class::Window];
}

/// What the accumulator folds for a statistic: its per-step value, or the
/// square of it, where the statistic is a norm or a ratio of norms — the
/// square needs no square root or division by a root per step, and since
/// √ is monotonic (and correctly rounded) the root of the largest square
/// is the largest root. The root is taken once, when the run is finished.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stored {
    Value,
    Square,
}

/// One row of the table, without its per-step value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Statistic {
    /// The Arrow column (model.md §9 names).
    pub column: &'static str,
    pub fold: Fold,
    pub scope: Scope,
    pub class: Class,
    pub stored: Stored,
}

/// The quantities of one step end that the statistics are made of, in the
/// statistics' f64 lanes `L::Wide`; each is computed where a row asks for
/// it (the compiler shares repeated ones).
pub(crate) struct StepContext<'a, L: Lanes, K: ArmKind = PaperArm> {
    pub x: &'a ErrorState<L, K>,
    pub obs: &'a Observation<L, K>,
    /// e^{−λ t} at this step.
    pub decay: L::Wide,
    /// The arms' true torque constants (f64), for τ = K I.
    pub torque_constant: &'a K::V<L::Wide>,
    pub theory: &'a LaneTheory<L::Wide>,
    /// Where the drive's limits acted at this step end.
    pub drive: &'a super::drive::DriveFlags<L::Wide>,
}

impl<L: Lanes, K: ArmKind> StepContext<'_, L, K> {
    /// ‖r‖² (eq. 15).
    #[inline(always)]
    pub(crate) fn r_norm_squared(&self) -> L::Wide {
        self.obs.tracking.r.norm_squared().widen()
    }
    #[inline(always)]
    pub(crate) fn e_norm_squared(&self) -> L::Wide {
        self.obs.tracking.e.norm_squared().widen()
    }
    #[inline(always)]
    pub(crate) fn edot_norm_squared(&self) -> L::Wide {
        self.obs.tracking.edot.norm_squared().widen()
    }
    /// max_i |u_E,i|.
    #[inline(always)]
    pub(crate) fn u_e_abs(&self) -> L::Wide {
        self.obs.u_e.abs_max().widen()
    }
    #[inline(always)]
    fn current(&self) -> K::V<L::Wide> {
        K::map(self.x.i, |v| v.widen())
    }
    /// max_i |I_i|.
    #[inline(always)]
    pub(crate) fn i_abs(&self) -> L::Wide {
        self.current().abs_max()
    }
    /// max_i |K_i I_i|.
    #[inline(always)]
    pub(crate) fn tau_abs(&self) -> L::Wide {
        self.torque_constant.mul_elem(self.current()).abs_max()
    }
    /// (‖w_L‖/ρ_L)² (model.md §6).
    #[inline(always)]
    pub(crate) fn ratio_l_squared(&self) -> L::Wide {
        self.obs.ratio_l_squared().widen()
    }
    /// (‖w_E‖/ρ_E)² (model.md §6).
    #[inline(always)]
    pub(crate) fn ratio_e_squared(&self) -> L::Wide {
        self.obs.ratio_e_squared().widen()
    }
    /// (‖r(t)‖ / (A + B e^{−λt})^{1/2})² (eq. 48), with e^{−λt} the
    /// accumulator's ([`Decay`]).
    #[inline(always)]
    pub(crate) fn envelope_ratio_squared(&self) -> L::Wide {
        self.r_norm_squared() / self.theory.envelope_squared(self.decay)
    }
    /// V = ½ rᵀ M r + ½ ηᵀ L η (eq. 31).
    #[inline(always)]
    pub(crate) fn lyapunov(&self) -> L::Wide {
        self.obs.lyapunov.widen()
    }
    /// (‖w_E + d‖/ρ_E)²: ratio_E as an ideal drive would have it here.
    #[inline(always)]
    pub(crate) fn ratio_e_ideal_squared(&self) -> L::Wide {
        self.obs.ratio_e_ideal_squared().widen()
    }
    /// 1 where the bus clamped the applied voltage, else 0.
    #[inline(always)]
    pub(crate) fn voltage_saturated(&self) -> L::Wide {
        self.drive.voltage
    }
    /// 1 where the current limit cut the applied voltage, else 0.
    #[inline(always)]
    pub(crate) fn current_saturated(&self) -> L::Wide {
        self.drive.current
    }
    /// max_i |u_applied,i − u_E,i|, the drive's error against the law at
    /// the exact state.
    #[inline(always)]
    pub(crate) fn drive_error_abs(&self) -> L::Wide {
        self.obs.drive_error.abs_max().widen()
    }
    /// ‖x‖², x = (r, η).
    #[inline(always)]
    pub(crate) fn x_norm_squared(&self) -> L::Wide {
        self.obs.x_norm_squared.widen()
    }
}

/// Steps between true evaluations of the exponentials e^{−λt} of the
/// envelope (eq. 48) and e^{−λτ} of the hypothesis window's bounds: in
/// between, each advances by one multiplication by e^{−λ dt} per step.
/// After m multiplications since a true exp the relative error is at most
/// 3mu (u = 2⁻⁵³: the rounding of each product and the error of e^{−λ dt}
/// itself), so below 3.4·10⁻¹³ here, beside the 2|λt|u that the rounding of
/// the argument λ·t_k gives any evaluation; the exp costs 1/1024 of one per
/// step. Tested over a 10 s run.
pub(crate) const DECAY_ANCHOR_PERIOD: u64 = 1024;

/// e^{−λ t_k} along the run's steps, per lane (see [`DECAY_ANCHOR_PERIOD`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Decay<W> {
    /// e^{−λ dt}
    pub per_step: W,
    pub value: W,
}

impl<W: Lanes<Wide = W>> Decay<W> {
    #[inline(always)]
    pub(crate) fn new(theory: &LaneTheory<W>, dt: f64) -> Self {
        Decay { per_step: (theory.neg_lambda * W::from_f64(dt)).exp(), value: W::one() }
    }

    /// The value at step k (t_k = `t`), from that at step k − 1.
    #[inline(always)]
    pub(crate) fn advance(&mut self, k: u64, t: W, theory: &LaneTheory<W>) {
        self.value = if k.is_multiple_of(DECAY_ANCHOR_PERIOD) { (theory.neg_lambda * t).exp() } else { self.value * self.per_step };
    }
}

/// The Theorem 3.1 constants of each lane's arm that the step loop needs.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneTheory<W> {
    pub a: W,
    pub b: W,
    pub neg_lambda: W,
    /// ε/λ.
    pub v_ult: W,
    /// λ2/λ1.
    pub lambda2_over_lambda1: W,
}

impl<W: Lanes> LaneTheory<W> {
    /// From each lane's theory (zeros where there is none: the corrective
    /// controller, which has no envelope).
    pub(crate) fn new(theories: &[Option<Theory>]) -> Self {
        let gather = |f: fn(&Theory) -> f64| {
            W::from_lanes(
                #[inline(always)]
                |i| theories[i].as_ref().map_or(0.0, f),
            )
        };
        LaneTheory {
            a: gather(|t| t.a),
            b: gather(|t| t.b),
            neg_lambda: -gather(|t| t.lambda),
            v_ult: gather(|t| t.v_ult_pred),
            lambda2_over_lambda1: gather(|t| t.lambda2 / t.lambda1),
        }
    }

    /// A + B e^{−λt} (floored at 0), the square of `Theory::envelope_r`,
    /// from `decay` = e^{−λt}.
    #[inline(always)]
    pub(crate) fn envelope_squared(&self, decay: W) -> W {
        (self.a + self.b * decay).max(W::zero())
    }
}

/// The statistics table. Each row:
/// `field = "column", Fold, Scope, Class, Stored, |s| per-step value from s: &StepContext`
/// (the value's square where it is `Square`; the rows of the hypothesis
/// window have no per-step value of their own).
macro_rules! statistics {
    ($($(#[$doc:meta])* $field:ident = $column:literal, $fold:ident, $scope:ident, $class:ident, $stored:ident $(, |$s:ident| $value:expr)?;)*) => {
        /// Per-arm statistics of model.md §9 (one value per lane while they are
        /// accumulated; [`ArmStats`] once finished). NaN where a statistic
        /// does not exist for the controller.
        #[derive(Clone, Copy, Debug, PartialEq, Default)]
        pub struct Stats<W> {
            $($(#[$doc])* pub $field: W,)*
        }

        /// The rows of the table, in column order.
        pub const STATISTICS: [Statistic; [$($column),*].len()] = [
            $(Statistic { column: $column, fold: Fold::$fold, scope: Scope::$scope, class: Class::$class, stored: Stored::$stored }),*
        ];

        /// Each statistic's Arrow column name, in its field: a reader that
        /// reaches a column as `STATISTIC_COLUMNS.e_tail_max` stops compiling
        /// when the statistic is renamed or removed, where a string would
        /// only stop finding it.
        pub(crate) const STATISTIC_COLUMNS: Stats<&'static str> = Stats { $($field: $column),* };

        impl<W> Stats<W> {
            /// The statistics with `f` applied to each, field by field in
            /// table order.
            pub(crate) fn map<U>(self, mut f: impl FnMut(W) -> U) -> Stats<U> {
                Stats { $($field: f(self.$field)),* }
            }
            /// Each statistic paired with its counterpart in `other`.
            pub(crate) fn zip<U>(self, other: Stats<U>) -> Stats<(W, U)> {
                Stats { $($field: (self.$field, other.$field)),* }
            }
        }

        impl<W> Stats<W> {
            /// References to the values, in table order.
            pub(crate) fn as_refs(&self) -> [&W; STATISTICS.len()] {
                [$(&self.$field),*]
            }
        }

        impl<W: Copy> Stats<W> {
            /// The values in table order.
            pub fn to_array(self) -> [W; STATISTICS.len()] {
                [$(self.$field),*]
            }
            /// Inverse of [`Stats::to_array`].
            pub fn from_array(a: [W; STATISTICS.len()]) -> Self {
                let [$($field),*] = a;
                Stats { $($field),* }
            }
        }

        /// Folds step end k into every statistic of the table in `stats`
        /// (the tail window starts at step `tail_start`; the robust
        /// controller's rows only where `robust`, the drive's where `drive`).
        #[inline(always)]
        #[allow(clippy::too_many_arguments)]
        pub(super) fn fold<L: Lanes, K: ArmKind>(
            stats: &mut Stats<L::Wide>,
            k: u64,
            tail_start: u64,
            robust: bool,
            drive: bool,
            context: &StepContext<'_, L, K>,
            alive: L::Wide,
        ) {
                let tail = k >= tail_start;
                $($(
                    let active = match Fold::$fold {
                        Fold::TailMax | Fold::TailRms => tail,
                        Fold::RunMax | Fold::RunMean => true,
                        Fold::AfterStartMax => k > 0,
                        Fold::Window => false,
                    };
                    let scoped = match Scope::$scope {
                        Scope::All => true,
                        Scope::Robust => robust,
                        Scope::Drive => drive,
                        Scope::RobustDrive => robust && drive,
                    };
                    if active && scoped {
                        let $s = context;
                        let value = $value;
                        let old = stats.$field;
                        // (A TailRms row's value is already the square.)
                        let new = if matches!(Fold::$fold, Fold::TailRms | Fold::RunMean) { old + value } else { old.max(value) };
                        stats.$field = keep(alive, new, old);
                    }
                )?)*
        }
    };
}

statistics! {
    /// max ‖r‖ over the tail window.
    r_tail_max = "r_tail_max", TailMax, All, Tail, Square, |s| s.r_norm_squared();
    /// max ‖e‖ over the tail window \[rad\].
    e_tail_max = "e_tail_max", TailMax, All, Tail, Square, |s| s.e_norm_squared();
    /// max ‖ė‖ over the tail window [rad/s].
    edot_tail_max = "edot_tail_max", TailMax, All, Tail, Square, |s| s.edot_norm_squared();
    /// RMS of ‖e‖ over the tail samples \[rad\].
    e_tail_rms = "e_tail_rms", TailRms, All, Tail, Square, |s| s.e_norm_squared();
    /// max over the run and joints of |u_E,i| \[V\].
    u_e_abs_max = "uE_abs_max", RunMax, All, Peak, Value, |s| s.u_e_abs();
    /// max over the run and joints of |I_i| \[A\].
    i_abs_max = "I_abs_max", RunMax, All, Peak, Value, |s| s.i_abs();
    /// max over the run and joints of |K_i I_i| [N·m].
    tau_abs_max = "tau_abs_max", RunMax, All, Peak, Value, |s| s.tau_abs();
    /// max over the run (t = 0 included) of ‖w_L‖/ρ_L.
    ratio_l_max = "ratio_L_max", RunMax, Robust, Ratio, Square, |s| s.ratio_l_squared();
    /// max over the run (t = 0 included) of ‖w_E‖/ρ_E.
    ratio_e_max = "ratio_E_max", RunMax, Robust, Ratio, Square, |s| s.ratio_e_squared();
    /// max over t > 0 of ‖r(t)‖/envelope_r(t).
    envelope_ratio_max = "envelope_ratio_max", AfterStartMax, Robust, Ratio, Square, |s| s.envelope_ratio_squared();
    /// max of V over the tail window (model.md §11).
    v_tail_max = "V_tail_max", TailMax, Robust, Amplified, Value, |s| s.lyapunov();
    /// t_hyp: where the last window in which (47) held at every step to the
    /// end starts \[s\]; NaN when (47) failed at the last step.
    t_hyp = "t_hyp", Window, Robust, Window, Value;
    /// The fraction of step ends at which (47) held.
    hyp_fraction = "hyp_fraction", Window, Robust, Window, Value;
    /// max over k > k_h of V_k / V_bound_k.
    lyap_ratio_max = "lyap_ratio_max", Window, Robust, Amplified, Value;
    /// max over k > k_h of ‖r_k‖ / envelope_hyp(t_k).
    envelope_hyp_ratio_max = "envelope_hyp_ratio_max", Window, Robust, Amplified, Square;
    /// max of ‖w_L‖/ρ_L over the tail window: whether ρ_L bounds in steady state.
    ratio_l_tail_max = "ratio_L_tail_max", TailMax, Robust, Amplified, Square, |s| s.ratio_l_squared();
    /// max of ‖w_E‖/ρ_E over the tail window: whether ρ_E bounds in steady state.
    ratio_e_tail_max = "ratio_E_tail_max", TailMax, Robust, Amplified, Square, |s| s.ratio_e_squared();
    /// The fraction of step ends at which the drive's bus clamped the
    /// applied voltage to ±v_max (a drive only; model.md §14).
    v_sat_fraction = "v_sat_fraction", RunMean, Drive, Window, Value, |s| s.voltage_saturated();
    /// The fraction of step ends at which the drive's current limit cut the
    /// applied voltage.
    i_sat_fraction = "i_sat_fraction", RunMean, Drive, Window, Value, |s| s.current_saturated();
    /// max over the run and joints of |u_applied − u_E| \[V\]: the drive's
    /// error against the law at the exact state, which w_E carries.
    drive_error_max = "uE_drive_error_max", RunMax, Drive, Peak, Value, |s| s.drive_error_abs();
    /// max of ‖w_E + d‖/ρ_E over the tail window: `ratio_E_tail_max` with
    /// the drive's error d taken out, whether ρ_E would bound in steady
    /// state with an ideal drive (robust controller with a drive).
    ratio_e_ideal_tail_max = "ratio_E_ideal_tail_max", TailMax, RobustDrive, Amplified, Square, |s| s.ratio_e_ideal_squared();
}

/// The finished statistics of one arm.
pub type ArmStats = Stats<f64>;

impl ArmStats {
    /// The value of a statistic by its column name.
    pub fn get(&self, column: &str) -> Option<f64> {
        STATISTICS.iter().position(|s| s.column == column).map(|i| self.to_array()[i])
    }

    /// The finished statistics from the accumulated values (the kernel's
    /// slots): RMS folds hold Σ v², divided here by the tail's sample count,
    /// mean folds Σ v, divided by the run's (`steps` + 1), and
    /// [`Stored::Square`] rows v², rooted here (all but the hypothesis
    /// window's [`EMPTY`]); statistics the run does not have (the robust
    /// controller's, the drive's) are NaN.
    pub fn from_accumulated(values: [f64; STATISTICS.len()], tail_samples: u64, steps: u64, scope: RunScope) -> ArmStats {
        let mut out = values;
        for (v, s) in out.iter_mut().zip(&STATISTICS) {
            match s.fold {
                Fold::TailRms => *v /= tail_samples.max(1) as f64,
                Fold::RunMean => *v /= (steps + 1) as f64,
                _ => {}
            }
            if s.stored == Stored::Square && *v != EMPTY {
                *v = v.sqrt();
            }
            if !scope.has(s.scope) {
                *v = f64::NAN;
            }
        }
        ArmStats::from_array(out)
    }
}

/// Which of the table's scopes a run has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunScope {
    /// The robust controller.
    pub robust: bool,
    /// A drive between law and motor.
    pub drive: bool,
}

impl RunScope {
    /// Whether the run has the statistics of `scope`.
    pub fn has(&self, scope: Scope) -> bool {
        match scope {
            Scope::All => true,
            Scope::Robust => self.robust,
            Scope::Drive => self.drive,
            Scope::RobustDrive => self.robust && self.drive,
        }
    }
}

/// `new` where the lane is alive, `old` where it has diverged (at width 1
/// the engine stops at divergence, so there is nothing to mask).
#[inline(always)]
pub(crate) fn keep<W: Lanes>(alive: W, new: W, old: W) -> W {
    if W::WIDTH == 1 {
        new
    } else {
        alive.select_pos(new, old)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// e^{−λ t_k} by multiplication stays within the stated 3mu of the true
    /// exp over 10 s of the default step, for a slow and a fast decay, and
    /// is the true exp at the anchors.
    #[test]
    fn the_decay_by_multiplication_stays_within_its_bound() {
        let dt = 2.5e-5;
        for lambda in [0.7, 35.0] {
            let theory = LaneTheory::<f64> { a: 0.0, b: 0.0, neg_lambda: -lambda, v_ult: 0.0, lambda2_over_lambda1: 0.0 };
            let mut decay = Decay::new(&theory, dt);
            let u = f64::EPSILON / 2.0;
            let mut worst = 0.0f64;
            for k in 0..400_000u64 {
                let t = k as f64 * dt;
                decay.advance(k, t, &theory);
                let want = crate::numeric::soft_math::soft_exp(-lambda * t);
                if k.is_multiple_of(DECAY_ANCHOR_PERIOD) {
                    assert_eq!(decay.value, want, "the anchor at step {k}");
                }
                if want > 1e-290 {
                    let m = (k % DECAY_ANCHOR_PERIOD) as f64;
                    // 3mu, plus at both ends the exp's own ulp and its
                    // argument's rounding (of t_k = k·dt and of λ·t_k),
                    // 2|λt|u: any evaluation of e^{−λt} carries that.
                    let allowed = (3.0 * m + 4.0 + 4.0 * lambda * t) * u;
                    let err = (decay.value - want).abs() / want;
                    assert!(err <= allowed, "λ = {lambda}, step {k}: {err:e} above {allowed:e}");
                    worst = worst.max(err);
                }
            }
            assert!(worst > 0.0, "λ = {lambda}: the multiplication differs from exp somewhere");
        }
    }
}
