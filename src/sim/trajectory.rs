//! One arm, recorded: the columns of `trajectory.arrow` (`rled simulate`),
//! every `save_every`-th step end, alongside the run's statistics. Between
//! saved rows, the extrema of the plotted quantities are kept (so that a
//! figure drawn from the rows never misses a peak), and the hypothesis
//! window is tracked (so that the Theorem 3.1 bounds from t_hyp on can be
//! drawn).

use super::accumulator::StatsAccumulator;
use super::engine::simulate_f64;
use super::hypothesis::HypothesisWindow;
use super::observer::{Observer, Step};
use super::stats::{ArmStats, Decay, LaneTheory, Stats};
use super::{Arm, Integration, Outcome};
use crate::control::theory::Theory;
use crate::control::Controller;
use crate::numeric::JointVector;
use crate::plant::{ArmKind, ArmModel, PaperArm};

/// The per-joint quantities whose extrema over each saved interval are
/// recorded as `<name><joint>_min`, `<name><joint>_max`: those of the
/// paper's figures.
const EXTREMA: [&str; 4] = ["e", "edot", "tau", "uE"];

/// The per-joint quantities of a saved row, in column order.
const PER_JOINT: [&str; 7] = ["q", "qd", "e", "edot", "I", "tau", "uE"];

/// The norms, bounding functions and Lyapunov check of a saved row, after
/// its per-joint quantities.
const SCALARS: [&str; 12] =
    ["r_norm", "eta_norm", "rhoL", "rhoE", "ratio_L", "ratio_E", "envelope_r", "e_norm", "edot_norm", "V", "V_bound", "envelope_hyp"];

/// Column names of `trajectory.arrow` for an arm of `joints` joints: t,
/// each of [`PER_JOINT`] joint by joint, the scalars, then the extrema
/// (for 2 joints, [`TRAJECTORY_COLUMNS`]).
pub(crate) fn trajectory_columns(joints: usize) -> Vec<String> {
    let mut out = vec!["t".to_string()];
    out.extend(PER_JOINT.iter().flat_map(|q| (1..=joints).map(move |j| format!("{q}{j}"))));
    out.extend(SCALARS.iter().map(|s| s.to_string()));
    for q in EXTREMA {
        for j in 1..=joints {
            out.push(format!("{q}{j}_min"));
            out.push(format!("{q}{j}_max"));
        }
    }
    out
}

/// Column names of `trajectory.arrow` of the paper's arm, in order: the
/// sampled row, the Lyapunov check, then the extrema.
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

/// Saved rows, column-major (one `Vec` per entry of [`Recording::names`]).
pub struct Recording<K: ArmKind = PaperArm> {
    pub columns: Vec<Vec<f64>>,
    /// The column names ([`trajectory_columns`] of the joint count).
    pub names: Vec<String>,
    joints: usize,
    save_every: u64,
    /// The last step: always saved, so that no interval's extrema are lost.
    last: u64,
    dt: f64,
    torque_constant: K::V<f64>,
    theory: Option<Theory>,
    /// min and max of each of [`EXTREMA`] of each joint since the last
    /// saved row.
    extrema: Vec<[f64; 2]>,
    window: HypothesisWindow<f64>,
    window_stats: Stats<f64>,
    lane_theory: LaneTheory<f64>,
    /// e^{−λ dt}, for the window's e^{−λτ}.
    decay: Decay<f64>,
    /// Every step of the first [`TRANSIENT`] seconds: t, u_E1, u_E2, I1, I2,
    /// ratio_E of the first two joints (for the figure of the initial
    /// transient; not in the file).
    pub transient: Vec<[f64; 6]>,
}

/// How long the initial transient is recorded step by step \[s\].
pub(crate) const TRANSIENT: f64 = 0.05;

impl<K: ArmKind> Recording<K> {
    pub fn rows(&self) -> usize {
        self.columns[0].len()
    }

    pub fn column(&self, name: &str) -> &[f64] {
        let i = self.names.iter().position(|c| c == name).expect("known column");
        &self.columns[i]
    }

    /// Index of the first extremum column.
    fn first_extremum(&self) -> usize {
        1 + PER_JOINT.len() * self.joints + SCALARS.len()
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
        let col = |n: &str| self.names.iter().position(|c| c == n).expect("known column");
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

impl<K: ArmKind> Observer<f64, K> for Recording<K> {
    fn observe(&mut self, step: &Step<'_, f64, K>) {
        let (t, x, obs) = (step.t, step.x, step.obs);
        let tr = &obs.tracking;
        let (n, kt) = (self.joints, self.torque_constant);
        let tau = kt.mul_elem(x.i);
        for (j, m) in self.extrema.iter_mut().enumerate() {
            let (quantity, joint) = (j / n, j % n);
            let v = match quantity {
                0 => tr.e.get(joint),
                1 => tr.edot.get(joint),
                2 => tau.get(joint),
                _ => obs.u_e.get(joint),
            };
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
            self.transient.push([t, obs.u_e.get(0), obs.u_e.get(1), x.i.get(0), x.i.get(1), obs.ratio_e()]);
        }
        if !step.k.is_multiple_of(self.save_every) && step.k != self.last {
            return;
        }
        let envelope = self.theory.map(|th| th.envelope_r(t)).unwrap_or(f64::NAN);
        let mut c = 0;
        let mut push = |v: f64| {
            self.columns[c].push(v);
            c += 1;
        };
        push(t);
        // q = q_d − e, formed as the plant forms it.
        let per_joint: [&dyn Fn(usize) -> f64; 7] = [
            &|j| tr.q_des.get(j) - tr.e.get(j),
            &|j| tr.q_des.get(j),
            &|j| tr.e.get(j),
            &|j| tr.edot.get(j),
            &|j| x.i.get(j),
            &|j| tau.get(j),
            &|j| obs.u_e.get(j),
        ];
        for quantity in per_joint {
            for j in 0..n {
                push(quantity(j));
            }
        }
        let scalars = [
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
        for v in scalars {
            push(v);
        }
        let first = self.first_extremum();
        for (j, m) in self.extrema.iter_mut().enumerate() {
            self.columns[first + 2 * j].push(m[0]);
            self.columns[first + 2 * j + 1].push(m[1]);
            *m = [f64::INFINITY, f64::NEG_INFINITY];
        }
    }
}

/// A recorded run: its saved rows and its outcome with the statistics.
pub(crate) struct RecordedRun<K: ArmKind = PaperArm> {
    pub recording: Recording<K>,
    pub outcome: Outcome<ArmStats>,
}

/// Simulates one arm of `joints` joints in f64, saving every
/// `save_every`-th step end; `theory` is the arm's Theorem 3.1 (robust
/// controller) for the envelope.
pub(crate) fn record<K: ArmKind>(
    c: &Controller<f64, K>,
    arm: &Arm<f64, K>,
    joints: usize,
    integ: &Integration,
    theory: Option<Theory>,
    save_every: u64,
) -> RecordedRun<K> {
    let torque_constant = ArmModel::torque_constant(&arm.params);
    let names = trajectory_columns(joints);
    let recording = Recording {
        columns: vec![Vec::new(); names.len()],
        names,
        joints,
        save_every: save_every.max(1),
        last: integ.steps,
        dt: integ.dt,
        torque_constant,
        theory,
        extrema: vec![[f64::INFINITY, f64::NEG_INFINITY]; EXTREMA.len() * joints],
        window: HypothesisWindow::new(),
        window_stats: Stats::default(),
        lane_theory: LaneTheory::new(&[theory]),
        decay: Decay::new(&LaneTheory::new(&[theory]), integ.dt),
        transient: Vec::new(),
    };
    let stats = StatsAccumulator::<f64, K>::new(integ, torque_constant, &[theory], c.drive.is_some());
    let mut both = (stats, recording);
    let outcome = match simulate_f64(c, arm, integ, &mut both) {
        Outcome::Ok(()) => Outcome::Ok(both.0.finish(0)),
        Outcome::Diverged { step } => Outcome::Diverged { step },
    };
    let mut recording = both.1;
    recording.finish();
    RecordedRun { recording, outcome }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_columns_of_two_joints_are_the_paper_arms() {
        assert_eq!(trajectory_columns(2), TRAJECTORY_COLUMNS);
        let three = trajectory_columns(3);
        assert_eq!(three.len(), 1 + 7 * 3 + SCALARS.len() + 8 * 3);
        assert!(three.contains(&"tau3".to_string()) && three.contains(&"uE3_max".to_string()));
    }
}
