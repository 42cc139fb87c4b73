//! The drive in the step loop (model.md §14): at every sample the measured
//! state (encoder, velocity estimate, current sensor), the law at it, the
//! delay line and the limits, and the voltage then held over the RK4 steps
//! to the next sample (zero-order hold). Without a sample rate, the limits
//! alone act on the law at every RK4 stage.
//!
//! The measurements are formed per lane in f64, whatever the precision of
//! the lanes: a quantizer and Gaussian noise are once per sample, not per
//! stage, and f64 keeps them the same on every SIMD path and precision.

use crate::control::{control, Controller, Drive, ErrorState, Signals, VelocityEstimate};
use crate::numeric::{philox4x32, JointVector, Lanes, Real};
use crate::plant::ArmKind;

/// Where the drive's limits acted on the voltage applied at a step end:
/// 1 per lane where they did, else 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveFlags<W> {
    /// Some joint's voltage was clamped to ±v_max.
    pub voltage: W,
    /// Some joint's voltage was cut by the current limit.
    pub current: W,
}

impl<W: Real> DriveFlags<W> {
    /// No limit acted (the ideal loop).
    pub fn none() -> Self {
        DriveFlags { voltage: W::zero(), current: W::zero() }
    }
}

/// The fourth word of the noise's Philox counter: distinct from the
/// sampling's (`crate::montecarlo::sampling`), so that noise and sampled
/// parameters never share a draw; the low bits number the joint pair.
const NOISE_STREAM: u32 = 0x4E4F_0000;

/// Standard normal draws z_{2p}, z_{2p+1} of sample `sample` of the arm
/// with random stream (seed, arm), by Box–Muller from one Philox block:
/// a pure function of (seed, arm, sample, p), on every backend.
pub(crate) fn noise_pair(stream: (u64, u64), sample: u32, pair: u32) -> [f64; 2] {
    let (seed, arm) = stream;
    let w = philox4x32([arm as u32, (arm >> 32) as u32, sample, NOISE_STREAM | pair], [seed as u32, (seed >> 32) as u32]);
    let scale = 1.0 / (1u64 << 53) as f64;
    // u1 in (0, 1] (its logarithm is finite), u2 in [0, 1).
    let u1 = ((((w[0] as u64) << 32 | w[1] as u64) >> 11) + 1) as f64 * scale;
    let u2 = (((w[2] as u64) << 32 | w[3] as u64) >> 11) as f64 * scale;
    let r = (-2.0 * u1.ln()).sqrt();
    let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
    [r * c, r * s]
}

/// `v` rounded to the nearest multiple of `step` (Simulink's Quantizer,
/// y = q·round(u/q)); `v` itself where `step` is 0.
pub(crate) fn quantize(v: f64, step: f64) -> f64 {
    if step > 0.0 {
        step * (v / step).round()
    } else {
        v
    }
}

/// The drive of a lane group along its run.
pub(crate) struct DriveRun<L: Lanes, K: ArmKind> {
    pub(crate) drive: Drive<L, K>,
    /// Each lane's random stream (seed, arm index), for the current noise.
    streams: Vec<(u64, u64)>,
    /// The voltage applied now (held between samples).
    held: K::V<L>,
    flags: DriveFlags<L::Wide>,
    /// The commands computed but not yet applied, oldest first.
    line: std::collections::VecDeque<K::V<L>>,
    /// Per lane and joint (lane-major): the measured q at the last sample,
    /// and the velocity estimate there.
    last_q: Vec<f64>,
    last_qd: Vec<f64>,
    /// The next sample's index.
    pub(crate) sample: u64,
}

/// What the drive measured at one sample, per lane and joint (lane-major).
pub(crate) struct Measured {
    pub(crate) q: Vec<f64>,
    pub(crate) qd: Vec<f64>,
    pub(crate) i: Vec<f64>,
}

impl<L: Lanes, K: ArmKind> DriveRun<L, K> {
    pub(crate) fn new(drive: Drive<L, K>, streams: Vec<(u64, u64)>) -> Self {
        assert_eq!(streams.len(), L::WIDTH);
        let zero = K::V::<L>::zero();
        let n = L::WIDTH * K::ENTRIES;
        DriveRun {
            drive,
            streams,
            held: zero,
            flags: DriveFlags::none(),
            line: Default::default(),
            last_q: vec![0.0; n],
            last_qd: vec![0.0; n],
            sample: 0,
        }
    }

    /// The flags of the voltage applied now.
    pub(crate) fn flags(&self) -> DriveFlags<L::Wide> {
        self.flags
    }

    /// The voltage applied from step end `k` on (state `x`, signals `s`
    /// there): at a sample, the drive's new output, held until the next;
    /// without a sample rate, the limited law at the exact state.
    #[inline(always)]
    pub(crate) fn at_step_end(&mut self, k: u64, c: &Controller<L, K>, s: &Signals<L, K>, x: &ErrorState<L, K>) -> K::V<L> {
        let d = self.drive;
        if !d.sampled() {
            let phys = x.physical(&s.reference);
            let u = control(c, s, x);
            let cut = d.current_limit(u, phys.i, phys.qd);
            self.held = d.bus(cut);
            self.flags = self.flags_of(&u, &cut);
        } else if k.is_multiple_of(d.sample_steps) {
            self.take_sample(c, s, x);
        }
        self.held
    }

    /// Flags per lane: where `cut` (the current-limited command) differs
    /// from `u`, and where it lies beyond ±v_max.
    fn flags_of(&self, u: &K::V<L>, cut: &K::V<L>) -> DriveFlags<L::Wide> {
        let v_max = self.drive.v_max;
        let lane = |pick: &dyn Fn(usize) -> bool| if (0..K::ENTRIES).any(pick) { 1.0 } else { 0.0 };
        DriveFlags {
            voltage: L::Wide::from_lanes(|i| lane(&|j| cut.get(j).lane(i).abs() > v_max.lane(i))),
            current: L::Wide::from_lanes(|i| lane(&|j| cut.get(j).lane(i) != u.get(j).lane(i))),
        }
    }

    /// What the drive measures at this sample, from the exact state.
    pub(crate) fn measure(&mut self, s: &Signals<L, K>, x: &ErrorState<L, K>) -> Measured {
        let d = &self.drive;
        let phys = x.physical(&s.reference);
        let n = K::ENTRIES;
        let mut m = Measured { q: vec![0.0; L::WIDTH * n], qd: vec![0.0; L::WIDTH * n], i: vec![0.0; L::WIDTH * n] };
        let period = d.sample_period;
        for lane in 0..L::WIDTH {
            let noise = d.current_noise.lane(lane);
            let draws: Vec<f64> = if noise > 0.0 {
                // A run has at most u32::MAX samples with noise (validation).
                (0..n.div_ceil(2) as u32).flat_map(|p| noise_pair(self.streams[lane], self.sample as u32, p)).collect()
            } else {
                Vec::new()
            };
            for j in 0..n {
                let at = lane * n + j;
                let q = quantize(phys.q.get(j).lane(lane), d.encoder_step.get(j).lane(lane));
                let exact_qd = phys.qd.get(j).lane(lane);
                let difference = (q - self.last_q[at]) / period.lane(lane);
                let qd = match (d.velocity, self.sample) {
                    // The first sample has no earlier one: the drive starts
                    // from the arm's known initial velocity.
                    (VelocityEstimate::Exact, _) | (_, 0) => exact_qd,
                    (VelocityEstimate::Difference, _) => difference,
                    (VelocityEstimate::Filtered, _) => self.last_qd[at] + d.filter_gain.lane(lane) * (difference - self.last_qd[at]),
                };
                let mut current = phys.i.get(j).lane(lane);
                if let Some(z) = draws.get(j) {
                    current += noise * z;
                }
                let step = d.current_step.lane(lane);
                if step > 0.0 {
                    let range = d.current_range.lane(lane);
                    current = quantize(current, step).clamp(-range, range);
                }
                (m.q[at], m.qd[at], m.i[at]) = (q, qd, current);
                (self.last_q[at], self.last_qd[at]) = (q, qd);
            }
        }
        m
    }

    /// One sample: measure, run the law at the measured state, pass the
    /// command through the delay line, limit what comes out with the
    /// measured current and velocity, and hold it.
    fn take_sample(&mut self, c: &Controller<L, K>, s: &Signals<L, K>, x: &ErrorState<L, K>) {
        let m = self.measure(s, x);
        let n = K::ENTRIES;
        let lanes_of = |v: &[f64]| {
            K::V::<L>::from_fn(|j| {
                L::from_lanes(
                    #[inline(always)]
                    |lane| v[lane * n + j],
                )
            })
        };
        let (q, qd, i) = (lanes_of(&m.q), lanes_of(&m.qd), lanes_of(&m.i));
        let measured = ErrorState { e: s.reference.q - q, edot: s.reference.qd - qd, i };
        let command = control(c, s, &measured);
        if self.sample == 0 {
            // Before the first command, the line holds it: the drive
            // starts with the law's first output.
            self.line = std::iter::repeat_n(command, self.drive.delay_samples as usize).collect();
        }
        self.line.push_back(command);
        let out = self.line.pop_front().unwrap_or(command);
        let cut = self.drive.current_limit(out, i, qd);
        self.held = self.drive.bus(cut);
        self.flags = self.flags_of(&out, &cut);
        self.sample += 1;
    }

    /// The voltage held over the next step: the drive's output where it
    /// samples, None where the law runs at every stage (through the limits).
    #[inline(always)]
    pub(crate) fn held(&self) -> Option<K::V<L>> {
        self.drive.sampled().then_some(self.held)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn a_quantized_value_is_a_multiple_of_its_step_within_half_a_step() {
        let step = std::f64::consts::TAU / (4096.0 * 50.0);
        for k in 0..1000 {
            let v = (k as f64 * 0.37).sin() * 3.0;
            let q = quantize(v, step);
            let counts = q / step;
            assert!((counts - counts.round()).abs() < 1e-9, "{q} is {counts} steps");
            assert!((q - v).abs() <= 0.5 * step * (1.0 + 1e-12), "{v} → {q}");
        }
        assert_eq!(quantize(0.123, 0.0), 0.123);
    }

    #[test]
    fn the_noise_is_standard_normal_and_a_function_of_its_counter() {
        let draws: Vec<f64> = (0..20_000u32).flat_map(|k| noise_pair((7, 3), k, 0)).collect();
        let n = draws.len() as f64;
        let mean = draws.iter().sum::<f64>() / n;
        let var = draws.iter().map(|z| (z - mean) * (z - mean)).sum::<f64>() / n;
        // Standard errors: 1/√n for the mean, √(2/n) for the variance.
        assert!(mean.abs() < 4.0 / n.sqrt(), "mean {mean}");
        assert!((var - 1.0).abs() < 4.0 * (2.0 / n).sqrt(), "variance {var}");
        assert_eq!(noise_pair((7, 3), 5, 1), noise_pair((7, 3), 5, 1));
        assert_ne!(noise_pair((7, 3), 5, 1), noise_pair((7, 4), 5, 1));
        assert_ne!(noise_pair((7, 3), 5, 1), noise_pair((8, 3), 5, 1));
    }
}
