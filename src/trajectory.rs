//! One arm, recorded: the columns of `trajectory.arrow` and the summary of a
//! single run (`rled simulate`).

use crate::control::Observation;
use crate::integration::{simulate, ArmStats, Observer, Outcome, StatsAccumulator};
use crate::model::State;
use crate::scenario::{ControllerKind, Scenario};
use crate::theory::{arm_theory, Theory, TheoryInputs};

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

struct Both<'a> {
    rec: &'a mut Recording,
    stats: &'a mut StatsAccumulator,
}

impl Observer<f64> for Both<'_> {
    fn observe(&mut self, k: u64, t: f64, x: &State<f64>, obs: &Observation<f64>) {
        self.stats.observe(k, t, x, obs);
        let rec = &mut *self.rec;
        if k % rec.save_every != 0 {
            return;
        }
        let tr = &obs.tracking;
        let envelope = rec.theory.map(|th| th.envelope_r(t)).unwrap_or(f64::NAN);
        let kt = rec.torque_constant;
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
        for (col, v) in rec.columns.iter_mut().zip(row) {
            col.push(v);
        }
    }
}

/// The result of `rled simulate`.
pub struct SingleRun {
    pub recording: Recording,
    pub outcome: Outcome<ArmStats>,
    /// Theorem 3.1 (robust) or Theorem 2.1 (corrective, ε = 0, λ3 = min(k_L, k_E)).
    pub theory: Theory,
    /// The designer's prediction from the box (robust only).
    pub box_theory: Option<Theory>,
}

/// Theorem inputs for an arm of this scenario, given ‖x(0)‖.
pub fn theory_inputs(s: &Scenario, x0_norm: f64, k_min_true: f64) -> TheoryInputs {
    let (k_lower, eps) = match s.kind {
        ControllerKind::Robust => (s.k_lower(), s.eps()),
        // Theorem 2.1: exact model, λ3 = min(k_L, k_E) (eq. 29), ε = 0.
        ControllerKind::Corrective => (k_min_true, 0.0),
    };
    TheoryInputs { alpha: s.alpha, k_l: s.k_l, k_e: s.k_e, k_lower, eps, x0_norm }
}

/// ‖x(0)‖ = ‖(r(0), η(0))‖ = ‖ė0 + αe0‖, since η(0) = 0 by construction.
pub fn initial_x_norm(s: &Scenario, e0: crate::scalar::V2<f64>, edot0: crate::scalar::V2<f64>) -> f64 {
    (edot0 + e0.scale(s.alpha)).norm()
}

/// Simulates the scenario's single arm in f64, saving every `save_every`-th step.
pub fn simulate_single(s: &Scenario, save_every: u64) -> SingleRun {
    let arm = s.single_arm();
    let controller = s.controller_for(&arm);
    let integ = s.integration();
    let p = &arm.params;
    let inputs = theory_inputs(s, initial_x_norm(s, arm.e0, arm.edot0), p.K1.min(p.K2));
    let theory = arm_theory(p, &inputs);
    let robust = s.kind == ControllerKind::Robust;
    let mut recording = Recording {
        columns: vec![Vec::new(); TRAJECTORY_COLUMNS.len()],
        save_every: save_every.max(1),
        torque_constant: [p.K1, p.K2],
        theory: robust.then_some(theory),
    };
    let mut stats = StatsAccumulator::new(&integ, p, robust.then_some(theory));
    let outcome = simulate(&controller, &arm, &integ, &mut Both { rec: &mut recording, stats: &mut stats });
    let outcome = match outcome {
        Outcome::Ok(()) => Outcome::Ok(stats.finish()),
        Outcome::Diverged { step } => Outcome::Diverged { step },
    };
    let box_theory = robust.then(|| crate::theory::box_theory(&s.design_box, &inputs));
    SingleRun { recording, outcome, theory, box_theory }
}
