//! The `[drive]` table (docs/drive.md, model.md §14), shared by both arm
//! kinds: as TOML says it, as validated (`validate` checks it), and made
//! into the [`Drive`] the step loop runs.

use crate::control::{Drive, VelocityEstimate};
use crate::numeric::JointVector;
use crate::plant::ArmKind;
use serde::Deserialize;

/// A number or one per joint.
#[derive(Deserialize, Debug, Clone, PartialEq)]
#[serde(untagged)]
pub(super) enum OneOrEach {
    One(f64),
    Each(Vec<f64>),
}

/// `[drive]` as TOML says it.
#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawDrive {
    pub sample_hz: Option<f64>,
    pub delay_samples: Option<f64>,
    pub v_max: Option<f64>,
    pub i_max: Option<f64>,
    pub encoder_counts: Option<f64>,
    pub gear_ratio: Option<OneOrEach>,
    pub velocity: Option<String>,
    pub velocity_cutoff_hz: Option<f64>,
    pub current_noise: Option<f64>,
    pub current_bits: Option<f64>,
    pub current_range: Option<f64>,
    pub noise_stream: Option<Vec<u64>>,
}

/// A validated `[drive]` table. Integer keys are kept as f64 (a design
/// axis sets them as numbers) and checked to be whole.
#[derive(Clone, Debug, PartialEq)]
pub struct DriveSpec {
    /// The control rate \[Hz\]; None: the law at every RK4 stage.
    pub sample_hz: Option<f64>,
    pub delay_samples: f64,
    pub v_max: Option<f64>,
    pub i_max: Option<f64>,
    /// Encoder counts per motor revolution; None: exact q.
    pub encoder_counts: Option<f64>,
    /// Motor revolutions per link revolution, per joint (None: the arm's
    /// own, 1 for the paper's direct-drive arm).
    pub gear_ratio: Option<Vec<f64>>,
    pub velocity: VelocityEstimate,
    pub velocity_cutoff_hz: Option<f64>,
    pub current_noise: f64,
    pub current_bits: Option<f64>,
    pub current_range: Option<f64>,
    /// The random stream (seed, arm) of a single run's noise.
    pub noise_stream: Option<(u64, u64)>,
}

impl Default for DriveSpec {
    /// The ideal drive: no sampling, no limits, exact measurements.
    fn default() -> Self {
        DriveSpec {
            sample_hz: None,
            delay_samples: 0.0,
            v_max: None,
            i_max: None,
            encoder_counts: None,
            gear_ratio: None,
            velocity: VelocityEstimate::Exact,
            velocity_cutoff_hz: None,
            current_noise: 0.0,
            current_bits: None,
            current_range: None,
            noise_stream: None,
        }
    }
}

impl DriveSpec {
    /// RK4 steps per sample at step `dt` (0 without a sample rate); the
    /// validation has checked that they are whole.
    pub(crate) fn sample_steps(&self, dt: f64) -> u64 {
        self.sample_hz.map_or(0, |f| (1.0 / (f * dt)).round() as u64)
    }

    /// The effects that act: what a report says of the drive.
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        match self.sample_hz {
            Some(f) => parts.push(format!("sampled at {f} Hz with zero-order hold")),
            None => parts.push("continuous law".into()),
        }
        if self.delay_samples > 0.0 {
            parts.push(format!("{} samples of delay", self.delay_samples));
        }
        if let Some(v) = self.v_max {
            parts.push(format!("±{v} V bus"));
        }
        if let Some(i) = self.i_max {
            parts.push(format!("{i} A current limit"));
        }
        if let Some(c) = self.encoder_counts {
            parts.push(format!("{c}-count encoders"));
        }
        if self.velocity != VelocityEstimate::Exact {
            parts.push(format!("{} velocity", self.velocity.name()));
        }
        if self.current_noise > 0.0 {
            parts.push(format!("current noise σ = {} A", self.current_noise));
        }
        if let Some(b) = self.current_bits {
            parts.push(format!("{b}-bit current ADC"));
        }
        parts.join(", ")
    }

    /// The drive the step loop runs for an arm kind: `resistance` and
    /// `torque_constant` the nominal arm's (the current limit's hold),
    /// `gear` the arm's own gear ratios where `[drive]` gives none.
    pub(crate) fn build<K: ArmKind>(&self, dt: f64, resistance: K::V<f64>, torque_constant: K::V<f64>, gear: K::V<f64>) -> Drive<f64, K> {
        let sample_steps = self.sample_steps(dt);
        let sample_period = sample_steps as f64 * dt;
        let gear = match &self.gear_ratio {
            Some(g) => K::V::<f64>::from_fn(|j| g.get(j).copied().unwrap_or(1.0)),
            None => gear,
        };
        let encoder_step = K::V::<f64>::from_fn(|j| match self.encoder_counts {
            Some(counts) if gear.get(j) > 0.0 => std::f64::consts::TAU / (counts * gear.get(j)),
            _ => 0.0,
        });
        let filter_gain = match (self.velocity, self.velocity_cutoff_hz) {
            (VelocityEstimate::Filtered, Some(fc)) => 1.0 - (-std::f64::consts::TAU * fc * sample_period).exp(),
            _ => 1.0,
        };
        let current_range = self.current_range.or(self.i_max).unwrap_or(f64::INFINITY);
        let current_step = self.current_bits.map_or(0.0, |b| 2.0 * current_range / 2f64.powi(b as i32));
        Drive {
            sample_steps,
            sample_period,
            delay_samples: self.delay_samples as u32,
            v_max: self.v_max.unwrap_or(f64::INFINITY),
            i_max: self.i_max.unwrap_or(f64::INFINITY),
            resistance,
            torque_constant,
            encoder_step,
            velocity: self.velocity,
            filter_gain,
            current_noise: self.current_noise,
            current_step,
            current_range,
        }
    }
}

/// The drive of the step loop (`crate::sim::drive`) run open loop on a
/// scenario's controller: the delay line, the encoder and the velocity
/// difference, the limits.
#[cfg(test)]
mod tests {
    use crate::control::ErrorState;
    use crate::numeric::V2;
    use crate::plant::PaperArm;
    use crate::scenario::Scenario;
    use crate::sim::drive::DriveRun;
    use crate::sim::rk4::signals_at;

    /// The main job's scenario with `drive` as its `[drive]` table.
    fn driven(drive: &str) -> Scenario {
        let text = format!("{}\n[drive]\n{drive}\n", include_str!("../../scenarios/mc_robust_box50.toml"));
        Scenario::parse(&text, "drive test").unwrap_or_else(|e| panic!("{e}"))
    }

    /// A run of the drive alone, open loop: the same states at each
    /// sample, whatever it applies. Returns the applied voltages and the
    /// drive after the run.
    fn open_loop(s: &Scenario, samples: usize) -> (Vec<[f64; 2]>, DriveRun<f64, PaperArm>) {
        let arm = s.single_arm();
        let c = s.controller_for(&arm);
        let d = c.drive.expect("a drive");
        let mut run = DriveRun::<f64, PaperArm>::new(d, vec![(0, 0)]);
        let mut applied = Vec::new();
        for k in 0..samples as u64 * d.sample_steps {
            let t = k as f64 * s.dt();
            let sig = signals_at(&arm, t, &c.trajectory.reference(t, |v| v));
            // A state that moves: the errors of a slow oscillation.
            let x = ErrorState {
                e: V2::new(0.01 * (3.0 * t).sin(), -0.02 * (2.0 * t).cos()),
                edot: V2::new(0.03 * (3.0 * t).cos(), 0.04 * (2.0 * t).sin()),
                i: V2::new(2.0 * t.sin(), -1.5 * t.cos()),
            };
            let u = run.at_step_end(k, &c, &sig, &x);
            if k.is_multiple_of(d.sample_steps) {
                applied.push([u.x, u.y]);
            }
        }
        (applied, run)
    }

    #[test]
    fn a_delay_of_k_samples_shifts_the_applied_sequence_by_k() {
        let (now, _) = open_loop(&driven("sample_hz = 5000.0"), 40);
        for k in [1usize, 3] {
            let (late, _) = open_loop(&driven(&format!("sample_hz = 5000.0\ndelay_samples = {k}")), 40);
            for s in 0..40 {
                // Before the first command reaches the motor, the drive holds it.
                let want = if s < k { now[0] } else { now[s - k] };
                assert_eq!(late[s], want, "delay {k}, sample {s}");
            }
            assert_ne!(late[k + 5], now[k + 5], "the sequence moves");
        }
    }

    #[test]
    fn the_encoder_q_is_a_multiple_of_its_resolution_and_the_difference_its_finite_difference() {
        let s = driven("sample_hz = 5000.0\nencoder_counts = 4096\ngear_ratio = [50.0, 20.0]\nvelocity = \"difference\"");
        let (_, run) = open_loop(&s, 1);
        let step = run.drive.encoder_step;
        assert_eq!((step.x, step.y), (std::f64::consts::TAU / (4096.0 * 50.0), std::f64::consts::TAU / (4096.0 * 20.0)));
        let arm = s.single_arm();
        let c = s.controller_for(&arm);
        let mut run = DriveRun::<f64, PaperArm>::new(c.drive.unwrap(), vec![(0, 0)]);
        let mut last: Option<[f64; 2]> = None;
        for sample in 0..50u64 {
            let t = sample as f64 / 5000.0;
            let sig = signals_at(&arm, t, &c.trajectory.reference(t, |v| v));
            let x = ErrorState { e: V2::new(0.3 * t, -0.2 * t), edot: V2::zero(), i: V2::zero() };
            let m = run.measure(&sig, &x);
            for j in 0..2 {
                let counts = m.q[j] / [step.x, step.y][j];
                assert!((counts - counts.round()).abs() < 1e-6, "sample {sample} joint {j}: {counts} counts");
                let exact_q = [sig.reference.q.x - x.e.x, sig.reference.q.y - x.e.y][j];
                assert!((m.q[j] - exact_q).abs() <= 0.5 * [step.x, step.y][j] * (1.0 + 1e-9));
                match last {
                    None => assert_eq!(m.qd[j], [sig.reference.qd.x, sig.reference.qd.y][j], "the first sample knows q̇(0)"),
                    Some(prev) => assert_eq!(m.qd[j], (m.q[j] - prev[j]) / (1.0 / 5000.0), "sample {sample} joint {j}"),
                }
            }
            last = Some([m.q[0], m.q[1]]);
            run.sample += 1;
        }
    }

    #[test]
    fn the_limits_hold_the_bus_and_cut_only_toward_more_current() {
        let s = driven("sample_hz = 5000.0\nv_max = 5.0\ni_max = 1.0");
        let (applied, run) = open_loop(&s, 200);
        assert!(applied.iter().flatten().all(|u| u.abs() <= 5.0), "|u| ≤ v_max");
        assert!(applied.iter().flatten().any(|u| u.abs() == 5.0), "the bus limit acts on this law");
        let d = run.drive;
        // Beyond the limit, a voltage above the hold R I + K q̇ is cut to it.
        let (i, qd) = (V2::new(1.5, -1.5), V2::new(0.2, 0.1));
        let hold = d.resistance.mul_elem(i) + d.torque_constant.mul_elem(qd);
        let cut = d.current_limit(V2::new(4.0, -4.0), i, qd);
        assert_eq!((cut.x, cut.y), (hold.x, hold.y));
        let kept = d.current_limit(V2::new(-4.0, 4.0), i, qd);
        assert_eq!((kept.x, kept.y), (-4.0, 4.0), "a voltage that pulls the current back is kept");
        let below = d.current_limit(V2::new(4.0, -4.0), V2::new(0.5, -0.5), qd);
        assert_eq!((below.x, below.y), (4.0, -4.0), "below the limit nothing is cut");
    }
}
