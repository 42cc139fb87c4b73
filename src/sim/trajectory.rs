//! One arm, recorded: the columns of `trajectory.arrow` (`rled simulate`),
//! every `save_every`-th step end, alongside the run's statistics.

use super::engine::{simulate, Observer, Step};
use super::stats::{ArmStats, StatsAccumulator};
use super::{Arm, Integration, Outcome};
use crate::control::theory::Theory;
use crate::control::Controller;

/// Column names of `trajectory.arrow`, in order.
pub const TRAJECTORY_COLUMNS: [&str; 24] = [
    "t",
    "q1",
    "q2",
    "qd1",
    "qd2",
    "e1",
    "e2",
    "edot1",
    "edot2",
    "I1",
    "I2",
    "tau1",
    "tau2",
    "uE1",
    "uE2",
    "r_norm",
    "eta_norm",
    "rhoL",
    "rhoE",
    "ratio_L",
    "ratio_E",
    "envelope_r",
    "e_norm",
    "edot_norm",
];

/// Saved rows, column-major (one `Vec` per entry of [`TRAJECTORY_COLUMNS`]).
pub struct Recording {
    pub columns: Vec<Vec<f64>>,
    save_every: u64,
    torque_constant: [f64; 2],
    theory: Option<Theory>,
}

impl Recording {
    pub fn rows(&self) -> usize {
        self.columns[0].len()
    }

    pub fn column(&self, name: &str) -> &[f64] {
        let i = TRAJECTORY_COLUMNS.iter().position(|c| *c == name).expect("known column");
        &self.columns[i]
    }
}

impl Observer<f64> for Recording {
    fn observe(&mut self, step: &Step<'_, f64>) {
        if !step.k.is_multiple_of(self.save_every) {
            return;
        }
        let (t, x, obs) = (step.t, step.x, step.obs);
        let tr = &obs.tracking;
        let envelope = self.theory.map(|th| th.envelope_r(t)).unwrap_or(f64::NAN);
        let kt = self.torque_constant;
        let row = [
            t,
            x.q.x,
            x.q.y,
            tr.q_des.x,
            tr.q_des.y,
            tr.e.x,
            tr.e.y,
            tr.edot.x,
            tr.edot.y,
            x.i.x,
            x.i.y,
            kt[0] * x.i.x,
            kt[1] * x.i.y,
            obs.u_e.x,
            obs.u_e.y,
            tr.r.norm(),
            obs.eta.norm(),
            obs.rho_l,
            obs.rho_e,
            obs.w_l_norm / obs.rho_l,
            obs.w_e_norm / obs.rho_e,
            envelope,
            tr.e.norm(),
            tr.edot.norm(),
        ];
        for (col, v) in self.columns.iter_mut().zip(row) {
            col.push(v);
        }
    }
}

/// A recorded run: its saved rows and its outcome with the statistics.
pub struct RecordedRun {
    pub recording: Recording,
    pub outcome: Outcome<ArmStats>,
}

/// Simulates one arm in f64, saving every `save_every`-th step end;
/// `theory` is the arm's Theorem 3.1 (robust controller) for the envelope.
pub fn record(c: &Controller<f64>, arm: &Arm<f64>, integ: &Integration, theory: Option<Theory>, save_every: u64) -> RecordedRun {
    let p = &arm.params;
    let recording = Recording {
        columns: vec![Vec::new(); TRAJECTORY_COLUMNS.len()],
        save_every: save_every.max(1),
        torque_constant: [p.K1, p.K2],
        theory,
    };
    let stats = StatsAccumulator::<f64>::new(integ, p.torque_constant(), &[theory]);
    let mut both = (stats, recording);
    let outcome = match simulate(c, arm, integ, &mut both) {
        Outcome::Ok(()) => Outcome::Ok(both.0.finish(0)),
        Outcome::Diverged { step } => Outcome::Diverged { step },
    };
    RecordedRun { recording: both.1, outcome }
}
