//! One arm, recorded: the columns of `trajectory.arrow` (`rled simulate`),
//! every `save_every`-th step end, alongside the run's statistics. Between
//! saved rows, the extrema of the plotted quantities are kept (so that a
//! figure drawn from the rows never misses a peak), and the hypothesis
//! window is tracked (so that the Theorem 3.1 bounds from t_hyp on can be
//! drawn).

use super::accumulator::StatsAccumulator;
use super::engine::simulate;
use super::hypothesis::HypothesisWindow;
use super::observer::{Observer, Step};
use super::stats::{ArmStats, Decay, LaneTheory, Stats};
use super::{Arm, Integration, Outcome};
use crate::control::theory::Theory;
use crate::control::Controller;

/// The quantities whose extrema over each saved interval are recorded as
/// `<name>_min`, `<name>_max`: those of the paper's figures.
pub(crate) const EXTREMA: [&str; 8] = ["e1", "e2", "edot1", "edot2", "tau1", "tau2", "uE1", "uE2"];

/// Column names of `trajectory.arrow`, in order: the sampled row, the
/// Lyapunov check, then the extrema.
pub const TRAJECTORY_COLUMNS: [&str; 43] = [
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
    "V",
    "V_bound",
    "envelope_hyp",
    "e1_min",
    "e1_max",
    "e2_min",
    "e2_max",
    "edot1_min",
    "edot1_max",
    "edot2_min",
    "edot2_max",
    "tau1_min",
    "tau1_max",
    "tau2_min",
    "tau2_max",
    "uE1_min",
    "uE1_max",
    "uE2_min",
    "uE2_max",
];

/// Index of the first extremum column.
const FIRST_EXTREMUM: usize = 27;

/// Saved rows, column-major (one `Vec` per entry of [`TRAJECTORY_COLUMNS`]).
pub struct Recording {
    pub columns: Vec<Vec<f64>>,
    save_every: u64,
    /// The last step: always saved, so that no interval's extrema are lost.
    last: u64,
    dt: f64,
    torque_constant: [f64; 2],
    theory: Option<Theory>,
    /// min and max of each of [`EXTREMA`] since the last saved row.
    extrema: [[f64; 2]; EXTREMA.len()],
    window: HypothesisWindow<f64>,
    window_stats: Stats<f64>,
    lane_theory: LaneTheory<f64>,
    /// e^{−λ dt}, for the window's e^{−λτ}.
    decay: Decay<f64>,
    /// Every step of the first [`TRANSIENT`] seconds: t, u_E1, u_E2, I1, I2,
    /// ratio_E (for the figure of the initial transient; not in the file).
    pub transient: Vec<[f64; 6]>,
}

/// How long the initial transient is recorded step by step \[s\].
pub(crate) const TRANSIENT: f64 = 0.05;

impl Recording {
    pub fn rows(&self) -> usize {
        self.columns[0].len()
    }

    pub fn column(&self, name: &str) -> &[f64] {
        let i = TRAJECTORY_COLUMNS.iter().position(|c| *c == name).expect("known column");
        &self.columns[i]
    }

    /// t_hyp of the run: where the window (47) held in to the end starts
    /// (None without a window, or for the corrective controller).
    pub fn t_hyp(&self) -> Option<f64> {
        self.theory?;
        self.window.open_since(0).map(|(k, _, _)| k as f64 * self.dt)
    }

    /// Fills V_bound and envelope_hyp for the rows from t_hyp on (model.md §11).
    fn finish(&mut self) {
        let (Some(th), Some((k_h, v_h, x2_h))) = (self.theory, self.window.open_since(0)) else { return };
        let t_h = k_h as f64 * self.dt;
        let col = |n: &str| TRAJECTORY_COLUMNS.iter().position(|c| *c == n).expect("known column");
        let (t, v_bound, env) = (col("t"), col("V_bound"), col("envelope_hyp"));
        for row in 0..self.rows() {
            let tau = self.columns[t][row] - t_h;
            if tau < 0.0 {
                continue;
            }
            let decay = crate::numeric::soft_math::soft_exp(-th.lambda * tau);
            self.columns[v_bound][row] = v_h * decay + th.v_ult_pred * (1.0 - decay);
            self.columns[env][row] = (th.a + (th.lambda2 / th.lambda1 * x2_h - th.a) * decay).max(0.0).sqrt();
        }
    }
}

impl Observer<f64> for Recording {
    fn observe(&mut self, step: &Step<'_, f64>) {
        let (t, x, obs) = (step.t, step.x, step.obs);
        let tr = &obs.tracking;
        let kt = self.torque_constant;
        let plotted = [tr.e.x, tr.e.y, tr.edot.x, tr.edot.y, kt[0] * x.i.x, kt[1] * x.i.y, obs.u_e.x, obs.u_e.y];
        for (m, v) in self.extrema.iter_mut().zip(plotted) {
            *m = [m[0].min(v), m[1].max(v)];
        }
        if self.theory.is_some() {
            let th = self.lane_theory;
            self.window.step(
                step.k,
                self.dt,
                obs.ratio_l_squared(),
                obs.ratio_e_squared(),
                obs.lyapunov,
                obs.x_norm_squared,
                tr.r.norm_squared(),
                &th,
                &self.decay,
                &mut self.window_stats,
                1.0,
            );
        }
        if t <= TRANSIENT {
            self.transient.push([t, obs.u_e.x, obs.u_e.y, x.i.x, x.i.y, obs.ratio_e()]);
        }
        if !step.k.is_multiple_of(self.save_every) && step.k != self.last {
            return;
        }
        let envelope = self.theory.map(|th| th.envelope_r(t)).unwrap_or(f64::NAN);
        let row = [
            t,
            // q = q_d − e, formed as the plant forms it.
            tr.q_des.x - tr.e.x,
            tr.q_des.y - tr.e.y,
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
            obs.ratio_l(),
            obs.ratio_e(),
            envelope,
            tr.e.norm(),
            tr.edot.norm(),
            obs.lyapunov,
            // V_bound and envelope_hyp: filled at the end, once t_hyp is known.
            f64::NAN,
            f64::NAN,
        ];
        for (col, v) in self.columns.iter_mut().zip(row) {
            col.push(v);
        }
        for (j, m) in self.extrema.iter_mut().enumerate() {
            self.columns[FIRST_EXTREMUM + 2 * j].push(m[0]);
            self.columns[FIRST_EXTREMUM + 2 * j + 1].push(m[1]);
            *m = [f64::INFINITY, f64::NEG_INFINITY];
        }
    }
}

/// A recorded run: its saved rows and its outcome with the statistics.
pub(crate) struct RecordedRun {
    pub recording: Recording,
    pub outcome: Outcome<ArmStats>,
}

/// Simulates one arm in f64, saving every `save_every`-th step end;
/// `theory` is the arm's Theorem 3.1 (robust controller) for the envelope.
pub(crate) fn record(c: &Controller<f64>, arm: &Arm<f64>, integ: &Integration, theory: Option<Theory>, save_every: u64) -> RecordedRun {
    let p = &arm.params;
    let recording = Recording {
        columns: vec![Vec::new(); TRAJECTORY_COLUMNS.len()],
        save_every: save_every.max(1),
        last: integ.steps,
        dt: integ.dt,
        torque_constant: [p.K1, p.K2],
        theory,
        extrema: [[f64::INFINITY, f64::NEG_INFINITY]; EXTREMA.len()],
        window: HypothesisWindow::new(),
        window_stats: Stats::default(),
        lane_theory: LaneTheory::new(&[theory]),
        decay: Decay::new(&LaneTheory::new(&[theory]), integ.dt),
        transient: Vec::new(),
    };
    let stats = StatsAccumulator::<f64>::new(integ, p.torque_constant(), &[theory]);
    let mut both = (stats, recording);
    let outcome = match simulate(c, arm, integ, &mut both) {
        Outcome::Ok(()) => Outcome::Ok(both.0.finish(0)),
        Outcome::Diverged { step } => Outcome::Diverged { step },
    };
    let mut recording = both.1;
    recording.finish();
    RecordedRun { recording, outcome }
}
