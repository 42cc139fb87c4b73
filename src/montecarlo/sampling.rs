//! One arm per index: the true parameters, disturbances and initial errors of
//! Monte Carlo arm `i` are a function of `(seed, i)` alone (and, for the
//! Latin hypercube, of the arm count), drawn from a counter-based generator
//! (Philox 4×32-10), so any thread count, batch size or shard split gives
//! bit-identical arms.

use crate::numeric::V2;
use crate::plant::{ArmParams, Disturbance, JointSines, MAX_HARMONICS, N_PARAMS};
use crate::scenario::{Sampling, SamplingMethod, Scenario, SignalRanges};
use crate::sim::Arm;

/// Philox 4×32 with 10 rounds (Salmon et al., SC'11): a counter-based
/// generator, `philox4x32(counter, key)` → four independent 32-bit words.
pub fn philox4x32(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    const M0: u64 = 0xD251_1F53;
    const M1: u64 = 0xCD9E_8D57;
    const W0: u32 = 0x9E37_79B9;
    const W1: u32 = 0xBB67_AE85;
    let mut c = counter;
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k[0] = k[0].wrapping_add(W0);
            k[1] = k[1].wrapping_add(W1);
        }
        let p0 = M0 * c[0] as u64;
        let p1 = M1 * c[2] as u64;
        c = [(p1 >> 32) as u32 ^ c[1] ^ k[0], p1 as u32, (p0 >> 32) as u32 ^ c[3] ^ k[1], p0 as u32];
    }
    c
}

/// Streams of draws for one arm: draw `d` of arm `i` is a pure function of
/// (seed, i, d).
#[derive(Clone, Copy, Debug)]
pub struct ArmStream {
    seed: u64,
    arm: u64,
}

impl ArmStream {
    pub fn new(seed: u64, arm: u64) -> Self {
        Self { seed, arm }
    }

    /// Uniform in [0, 1) with 53 random bits: draw number `draw`.
    pub fn uniform(&self, draw: u32) -> f64 {
        let out = philox4x32([self.arm as u32, (self.arm >> 32) as u32, draw, 0x524C_4544], [self.seed as u32, (self.seed >> 32) as u32]);
        let bits = ((out[0] as u64) << 32 | out[1] as u64) >> 11;
        bits as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Draw numbers: parameters first, then disturbances, then initial errors.
const DRAW_PARAMS: u32 = 0;
const DRAW_TORQUE: u32 = 64;
const DRAW_VOLTAGE: u32 = 128;
const DRAW_INITIAL: u32 = 192;
/// Per-parameter permutation stream of the Latin hypercube.
const DRAW_LHS: u32 = 1 << 16;

fn lerp(r: [f64; 2], u: f64) -> f64 {
    if r[0] == r[1] {
        return r[0];
    }
    let width = r[1] - r[0];
    // Stays inside [lo, hi] even after rounding; a range wider than the
    // largest f64 (say [−1e308, 1e308]) is interpolated without forming it.
    let v = if width.is_finite() { r[0] + width * u } else { r[0] * (1.0 - u) + r[1] * u };
    v.clamp(r[0], r[1])
}

fn log_lerp(r: [f64; 2], u: f64) -> f64 {
    if r[0] == r[1] {
        r[0]
    } else {
        (r[0].ln() + (r[1].ln() - r[0].ln()) * u).exp().clamp(r[0], r[1])
    }
}

/// A keyed bijection of [0, n) (a 4-round Feistel network on the next
/// power of four, with cycle-walking), for the Latin hypercube strata.
pub fn permute_index(i: u64, n: u64, seed: u64, stream: u32) -> u64 {
    debug_assert!(i < n);
    // The smallest power of four ≥ n (in u128: n may be up to 2^64 − 1).
    let mut half_bits = 1;
    while 1u128 << (2 * half_bits) < n as u128 {
        half_bits += 1;
    }
    let mask = (1u64 << half_bits) - 1;
    let round_fn = |r: u32, x: u64| {
        let out = philox4x32([x as u32, (x >> 32) as u32, stream, r], [seed as u32, (seed >> 32) as u32]);
        ((out[0] as u64) << 32 | out[1] as u64) & mask
    };
    let mut x = i;
    loop {
        let (mut left, mut right) = (x >> half_bits, x & mask);
        for r in 0..4 {
            let next = left ^ round_fn(r, right);
            left = right;
            right = next;
        }
        x = (left << half_bits) | right;
        if x < n {
            return x;
        }
    }
}

/// One sampled arm and what the results file records about its sampling.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmSample {
    pub index: u64,
    pub arm: Arm<f64>,
    /// Whether every true parameter lies in the controller's design box.
    pub in_box: bool,
}

/// Draws the parameters, disturbances and initial errors of arm `index`.
pub struct Sampler<'a> {
    scenario: &'a Scenario,
    sampling: &'a Sampling,
    seed: u64,
    arms: u64,
    varied: Vec<usize>,
}

impl<'a> Sampler<'a> {
    /// `arms` matters only to the Latin hypercube (its strata).
    pub fn new(scenario: &'a Scenario, sampling: &'a Sampling, seed: u64, arms: u64) -> Self {
        Self { scenario, sampling, seed, arms, varied: sampling.varied_params() }
    }

    /// Number of box vertices of the varied parameters (`corners`).
    pub fn corner_count(&self) -> u64 {
        self.sampling.corner_count()
    }

    pub fn sample(&self, index: u64) -> ArmSample {
        let s = ArmStream::new(self.seed, index);
        let ranges = &self.sampling.ranges;
        let mut p = [0.0; N_PARAMS];
        for i in 0..N_PARAMS {
            let u = s.uniform(DRAW_PARAMS + i as u32);
            p[i] = match self.sampling.method {
                SamplingMethod::Uniform => lerp(ranges[i], u),
                SamplingMethod::LogUniform => log_lerp(ranges[i], u),
                SamplingMethod::LatinHypercube => {
                    let stratum = permute_index(index % self.arms, self.arms, self.seed, DRAW_LHS + i as u32);
                    lerp(ranges[i], (stratum as f64 + u) / self.arms as f64)
                }
                SamplingMethod::Corners => ranges[i][0],
            };
        }
        if self.sampling.method == SamplingMethod::Corners {
            // Vertex `index mod 2^k`: bit j of it selects the upper bound of the
            // j-th varied parameter, in PARAM_NAMES order.
            let vertex = index % self.corner_count();
            for (j, &i) in self.varied.iter().enumerate() {
                p[i] = if vertex >> j & 1 == 1 { ranges[i][1] } else { ranges[i][0] };
            }
        }
        let params = ArmParams::from_array(p);
        let sc = self.scenario;
        let torque = match &self.sampling.torque {
            Some(r) => sample_signal(&s, DRAW_TORQUE, r),
            None => sc.disturbance.torque,
        };
        let voltage = match &self.sampling.voltage {
            Some(r) => sample_signal(&s, DRAW_VOLTAGE, r),
            None => sc.disturbance.voltage,
        };
        let pick = |range: Option<[f64; 2]>, fixed: V2<f64>, draw: u32| match range {
            Some(r) => V2::new(lerp(r, s.uniform(draw)), lerp(r, s.uniform(draw + 1))),
            None => fixed,
        };
        let e0 = pick(self.sampling.e0, sc.e0, DRAW_INITIAL);
        let edot0 = pick(self.sampling.edot0, sc.edot0, DRAW_INITIAL + 2);
        ArmSample {
            index,
            arm: Arm { params, disturbance: Disturbance { torque, voltage }, e0, edot0 },
            in_box: sc.design_box.contains(&params),
        }
    }
}

fn sample_signal(s: &ArmStream, base: u32, r: &SignalRanges) -> JointSines<f64> {
    let mut out = JointSines::zero();
    out.harmonics = r.harmonics.min(MAX_HARMONICS);
    for (j, sines) in out.joint.iter_mut().enumerate() {
        for h in 0..r.harmonics.min(MAX_HARMONICS) {
            let d = base + (j * MAX_HARMONICS + h) as u32 * 3;
            sines.amp[h] = lerp(r.amp, s.uniform(d));
            sines.freq[h] = lerp(r.freq, s.uniform(d + 1));
            sines.phase[h] = lerp(r.phase, s.uniform(d + 2));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{permute_index, philox4x32, ArmStream};

    /// Known-answer vectors of Philox4x32-10 from the Random123 distribution.
    #[test]
    fn philox_matches_random123_known_answers() {
        assert_eq!(philox4x32([0, 0, 0, 0], [0, 0]), [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]);
        assert_eq!(philox4x32([u32::MAX; 4], [u32::MAX; 2]), [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]);
        assert_eq!(
            philox4x32([0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344], [0xa4093822, 0x299f31d0]),
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
        );
    }

    #[test]
    fn permutation_is_a_bijection() {
        for n in [1u64, 2, 3, 7, 16, 100, 1000] {
            let mut seen = vec![false; n as usize];
            for i in 0..n {
                let j = permute_index(i, n, 42, 3) as usize;
                assert!(!seen[j], "n = {n}: {j} hit twice");
                seen[j] = true;
            }
        }
    }

    #[test]
    fn uniform_draws_are_in_the_unit_interval_and_look_uniform() {
        let s = ArmStream::new(7, 123);
        let n = 20000;
        let mut mean = 0.0;
        for d in 0..n {
            let u = s.uniform(d);
            assert!((0.0..1.0).contains(&u));
            mean += u / n as f64;
        }
        // Standard error of the mean is 1/sqrt(12 n) ≈ 0.002.
        assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
    }
}
