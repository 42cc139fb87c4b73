//! The accumulator of a run's statistics: the table's folds
//! (`super::stats`) and the hypothesis window (`super::hypothesis`), step
//! by step, for `L::WIDTH` arms at once. Apart from both, so that the
//! window can write the table's rows without the table knowing the window.

use super::hypothesis::HypothesisWindow;
use super::observer::{Observer, Step};
use super::stats::{fold, ArmStats, Decay, Fold, LaneTheory, RunScope, Stats, StepContext, EMPTY, STATISTICS};
use super::Integration;
use crate::control::theory::Theory;
use crate::numeric::{Lanes, Real};
use crate::plant::{ArmKind, PaperArm};

/// Accumulates the table's statistics of `L::WIDTH` arms along their runs.
pub(crate) struct StatsAccumulator<L: Lanes, K: ArmKind = PaperArm> {
    tail_start: u64,
    tail_samples: u64,
    steps: u64,
    dt: f64,
    robust: bool,
    /// Whether the arms run with a drive (its rows of the table).
    drive: bool,
    torque_constant: K::V<L::Wide>,
    theory: LaneTheory<L::Wide>,
    /// e^{−λ t_k} of the envelope.
    decay: Decay<L::Wide>,
    stats: Stats<L::Wide>,
    window: HypothesisWindow<L::Wide>,
}

impl<L: Lanes, K: ArmKind> StatsAccumulator<L, K> {
    /// `torque_constant`: the arms' true K; `theories`: their Theorem 3.1
    /// constants (robust controller), None for the corrective one;
    /// `drive`: whether they run with a drive.
    pub(crate) fn new(integ: &Integration, torque_constant: K::V<L::Wide>, theories: &[Option<Theory>], drive: bool) -> Self {
        let robust = theories[0].is_some();
        let scope = RunScope { robust, drive };
        let zero = L::Wide::zero();
        let nan = L::Wide::from_f64(f64::NAN);
        let empty = L::Wide::from_f64(EMPTY);
        let init = Stats::from_array(STATISTICS.map(|s| match (s.scope, s.fold) {
            (scope_of, _) if !scope.has(scope_of) => nan,
            (_, Fold::Window) => empty,
            _ => zero,
        }));
        let theory = LaneTheory::new(theories);
        StatsAccumulator {
            tail_start: integ.tail_start,
            tail_samples: integ.steps + 1 - integ.tail_start,
            steps: integ.steps,
            dt: integ.dt,
            robust,
            drive,
            torque_constant,
            theory,
            decay: Decay::new(&theory, integ.dt),
            stats: init,
            window: HypothesisWindow::new(),
        }
    }

    /// Lane i's statistics (meaningful only where the lane did not diverge).
    pub(crate) fn finish(&self, lane: usize) -> ArmStats {
        let scope = RunScope { robust: self.robust, drive: self.drive };
        let mut stats = ArmStats::from_accumulated(self.stats.to_array().map(|v| v.lane(lane)), self.tail_samples, self.steps, scope);
        if self.robust {
            self.window.finish(lane, self.steps, self.dt, &mut stats);
        }
        stats
    }
}

impl<L: Lanes, K: ArmKind> Observer<L, K> for StatsAccumulator<L, K> {
    #[inline(always)]
    fn observe(&mut self, step: &Step<'_, L, K>) {
        let (torque_constant, theory) = (self.torque_constant, self.theory);
        if self.robust {
            self.decay.advance(step.k, L::Wide::from_f64(step.t), &theory);
        }
        let context = StepContext {
            x: step.x,
            obs: step.obs,
            decay: self.decay.value,
            torque_constant: &torque_constant,
            theory: &theory,
            drive: &step.drive,
        };
        fold(&mut self.stats, step.k, self.tail_start, self.robust, self.drive, &context, step.alive);
        if self.robust {
            let c = &context;
            self.window.step(
                step.k,
                self.dt,
                c.ratio_l_squared(),
                c.ratio_e_squared(),
                c.lyapunov(),
                c.x_norm_squared(),
                c.r_norm_squared(),
                &theory,
                &self.decay,
                &mut self.stats,
                step.alive,
            );
        }
    }
}
