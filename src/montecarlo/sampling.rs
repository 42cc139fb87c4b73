//! One arm per index: the true parameters, disturbances and initial errors of
//! Monte Carlo arm `i` are a function of `(seed, i)` alone (and, for the
//! Latin hypercube, of the arm count), drawn from a counter-based generator
//! (Philox 4×32-10), so any thread count, batch size or shard split gives
//! bit-identical arms.

use crate::numeric::V2;
use crate::plant::{ArmKind, ArmParams, Disturbance, JointSines, MAX_HARMONICS, N_JOINTS, N_PARAMS};
use crate::scenario::{Sampling, SamplingMethod, Scenario, SignalRanges};
use crate::sim::Arm;

pub(crate) use crate::numeric::philox4x32;

/// Streams of draws for one arm: draw `d` of arm `i` is a pure function of
/// (seed, i, d).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ArmStream {
    seed: u64,
    arm: u64,
}

impl ArmStream {
    pub(crate) fn new(seed: u64, arm: u64) -> Self {
        Self { seed, arm }
    }

    /// Uniform in [0, 1) with 53 random bits: draw number `draw`.
    pub(crate) fn uniform(&self, draw: u32) -> f64 {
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

pub(crate) fn lerp(r: [f64; 2], u: f64) -> f64 {
    if r[0] == r[1] {
        return r[0];
    }
    let width = r[1] - r[0];
    // Stays inside [lo, hi] even after rounding; a range wider than the
    // largest f64 (say [−1e308, 1e308]) is interpolated without forming it.
    let v = if width.is_finite() { r[0] + width * u } else { r[0] * (1.0 - u) + r[1] * u };
    v.clamp(r[0], r[1])
}

pub(crate) fn log_lerp(r: [f64; 2], u: f64) -> f64 {
    if r[0] == r[1] {
        r[0]
    } else {
        (r[0].ln() + (r[1].ln() - r[0].ln()) * u).exp().clamp(r[0], r[1])
    }
}

/// A keyed bijection of [0, n) (a 4-round Feistel network on the next
/// power of four, with cycle-walking), for the Latin hypercube strata.
pub(crate) fn permute_index(i: u64, n: u64, seed: u64, stream: u32) -> u64 {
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
    /// The arm's index in the sweep: with the seed, it determines the sample.
    pub index: u64,
    /// The sampled arm: true parameters, disturbances and initial errors.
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

    /// Arm `index` of the sweep, drawn from its own stream of the seed (independent of the batch it falls in).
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
            Some(r) => signal_from(r, N_JOINTS, |offset, range| lerp(range, s.uniform(DRAW_TORQUE + offset as u32))),
            None => sc.disturbance().torque,
        };
        let voltage = match &self.sampling.voltage {
            Some(r) => signal_from(r, N_JOINTS, |offset, range| lerp(range, s.uniform(DRAW_VOLTAGE + offset as u32))),
            None => sc.disturbance().voltage,
        };
        let pick = |range: Option<[f64; 2]>, fixed: V2<f64>, draw: u32| match range {
            Some(r) => V2::new(lerp(r, s.uniform(draw)), lerp(r, s.uniform(draw + 1))),
            None => fixed,
        };
        let e0 = pick(self.sampling.e0, sc.e0(), DRAW_INITIAL);
        let edot0 = pick(self.sampling.edot0, sc.edot0(), DRAW_INITIAL + 2);
        let arm = Arm { stream: (self.seed, index), ..Arm::new(params, Disturbance { torque, voltage }, e0, edot0) };
        ArmSample { index, arm, in_box: sc.design_box().contains(&params) }
    }
}

/// A signal of the shape `r` gives on the first `joints` joints, each
/// amplitude, frequency and phase `value(offset, its range)` with offset
/// (j·MAX_HARMONICS + h)·3 + (0, 1, 2).
pub(crate) fn signal_from<K: ArmKind>(
    r: &SignalRanges,
    joints: usize,
    mut value: impl FnMut(usize, [f64; 2]) -> f64,
) -> JointSines<f64, K> {
    let mut out = JointSines::<f64, K>::zero();
    out.harmonics = r.harmonics.min(MAX_HARMONICS);
    for (j, sines) in out.joint.as_mut().iter_mut().enumerate().take(joints) {
        for h in 0..r.harmonics.min(MAX_HARMONICS) {
            let d = (j * MAX_HARMONICS + h) * 3;
            sines.amp[h] = value(d, r.amp);
            sines.freq[h] = value(d + 1, r.freq);
            sines.phase[h] = value(d + 2, r.phase);
        }
    }
    out
}

/// What one coordinate of the search space sets.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Target {
    Param(usize),
    /// A torque (false) or voltage (true) disturbance coordinate at its
    /// [`signal_from`] offset.
    Signal {
        voltage: bool,
        offset: usize,
    },
    E0(usize),
    Edot0(usize),
}

/// One coordinate of the search space: a sampled input whose range is not
/// a single value, named as its results column.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Dimension {
    pub name: String,
    pub range: [f64; 2],
    /// Interpolated on a log scale (the `loguniform` method's parameters).
    pub log: bool,
    target: Target,
}

/// The dimensions a sweep of the scenario samples (model.md §13), as the
/// unit cube: coordinate u ∈ [0, 1] is its range's lower end at 0, upper
/// end at 1 (log-interpolated where the sweep samples log-uniformly).
pub(crate) struct SearchSpace<'a> {
    scenario: &'a Scenario,
    sampling: &'a Sampling,
    dims: Vec<Dimension>,
}

impl<'a> SearchSpace<'a> {
    pub(crate) fn new(scenario: &'a Scenario, sampling: &'a Sampling) -> Self {
        let mut dims = Vec::new();
        let log = sampling.method == SamplingMethod::LogUniform;
        for i in sampling.varied_params() {
            let name = format!("p_{}", crate::plant::PARAM_NAMES[i]);
            dims.push(Dimension { name, range: sampling.ranges[i], log, target: Target::Param(i) });
        }
        for (prefix, voltage, ranges) in [("tl", false, &sampling.torque), ("te", true, &sampling.voltage)] {
            let Some(r) = ranges else { continue };
            for j in 0..2 {
                for h in 0..r.harmonics.min(MAX_HARMONICS) {
                    for (k, (what, range)) in [("amp", r.amp), ("freq", r.freq), ("phase", r.phase)].into_iter().enumerate() {
                        if range[0] < range[1] {
                            let offset = (j * MAX_HARMONICS + h) * 3 + k;
                            let name = format!("{prefix}{}_{what}{h}", j + 1);
                            dims.push(Dimension { name, range, log: false, target: Target::Signal { voltage, offset } });
                        }
                    }
                }
            }
        }
        for (prefix, range, initial) in [("e0", sampling.e0, true), ("ed0", sampling.edot0, false)] {
            let Some(range) = range.filter(|r| r[0] < r[1]) else { continue };
            for j in 0..2 {
                let target = if initial { Target::E0(j) } else { Target::Edot0(j) };
                dims.push(Dimension { name: format!("{prefix}_{}", j + 1), range, log: false, target });
            }
        }
        SearchSpace { scenario, sampling, dims }
    }

    pub(crate) fn dimensions(&self) -> &[Dimension] {
        &self.dims
    }

    fn value(d: &Dimension, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if d.log {
            log_lerp(d.range, u)
        } else {
            lerp(d.range, u)
        }
    }

    /// The arm at point `u` of the cube (one coordinate per dimension),
    /// numbered `index`; the inputs that are not dimensions keep their
    /// single value.
    pub(crate) fn arm_at(&self, index: u64, u: &[f64]) -> ArmSample {
        assert_eq!(u.len(), self.dims.len(), "one coordinate per dimension");
        let (sc, sampling) = (self.scenario, self.sampling);
        let mut p = sampling.ranges.map(|r| r[0]);
        let find = |t: Target| self.dims.iter().position(|d| d.target == t).map(|k| Self::value(&self.dims[k], u[k]));
        for (d, &x) in self.dims.iter().zip(u) {
            if let Target::Param(i) = d.target {
                p[i] = Self::value(d, x);
            }
        }
        let signal = |voltage: bool, ranges: &Option<SignalRanges>, fixed: JointSines<f64>| match ranges {
            Some(r) => signal_from(r, N_JOINTS, |offset, range| find(Target::Signal { voltage, offset }).unwrap_or(range[0])),
            None => fixed,
        };
        let torque = signal(false, &sampling.torque, sc.disturbance().torque);
        let voltage = signal(true, &sampling.voltage, sc.disturbance().voltage);
        let initial = |range: Option<[f64; 2]>, fixed: V2<f64>, t: fn(usize) -> Target| match range {
            Some(r) => V2::new(find(t(0)).unwrap_or(r[0]), find(t(1)).unwrap_or(r[0])),
            None => fixed,
        };
        let e0 = initial(sampling.e0, sc.e0(), Target::E0);
        let edot0 = initial(sampling.edot0, sc.edot0(), Target::Edot0);
        let params = ArmParams::from_array(p);
        // A searched arm's noise stream: the scenario's seed and its index.
        let arm = Arm { stream: (self.sampling.seed, index), ..Arm::new(params, Disturbance { torque, voltage }, e0, edot0) };
        ArmSample { index, arm, in_box: sc.design_box().contains(&params) }
    }

    /// The value of dimension `d` in `arm`.
    pub(crate) fn arm_value(&self, arm: &Arm<f64>, d: &Dimension) -> f64 {
        match d.target {
            Target::Param(i) => arm.params.to_array()[i],
            Target::Signal { voltage, offset } => {
                let s = if voltage { &arm.disturbance.voltage } else { &arm.disturbance.torque };
                let (j, h, k) = (offset / 3 / MAX_HARMONICS, offset / 3 % MAX_HARMONICS, offset % 3);
                [s.joint[j].amp[h], s.joint[j].freq[h], s.joint[j].phase[h]][k]
            }
            Target::E0(j) => [arm.e0.x, arm.e0.y][j],
            Target::Edot0(j) => [arm.edot0.x, arm.edot0.y][j],
        }
    }

    /// The point of the cube at which `arm` lies (the inverse of
    /// [`SearchSpace::arm_at`], to rounding).
    pub(crate) fn coordinates_of(&self, arm: &Arm<f64>) -> Vec<f64> {
        self.dims
            .iter()
            .map(|d| {
                let v = self.arm_value(arm, d);
                let [lo, hi] = d.range;
                let u = if d.log { (v.ln() - lo.ln()) / (hi.ln() - lo.ln()) } else { (v - lo) / (hi - lo) };
                u.clamp(0.0, 1.0)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::{permute_index, philox4x32, ArmStream, Sampler, SearchSpace};
    use crate::scenario::Scenario;

    /// The search space is the sweep's: each sampled arm lies in the cube,
    /// and the arm at its coordinates is the arm (to rounding), with the
    /// inputs that do not vary untouched and the results columns' names.
    #[test]
    fn the_search_space_holds_exactly_the_sampled_arms() {
        let s = Scenario::parse(include_str!("../../scenarios/mc_robust_box50.toml"), "test").unwrap();
        let sampling = s.sampling().cloned().unwrap();
        let space = SearchSpace::new(&s, &sampling);
        // 12 parameters (g and the zero Coulomb levels do not vary), 2 signals × 2 joints × 3.
        assert_eq!(space.dimensions().len(), 12 + 12);
        assert!(space.dimensions().iter().any(|d| d.name == "p_K1") && space.dimensions().iter().any(|d| d.name == "te2_phase0"));
        let sampler = Sampler::new(&s, &sampling, 1, 100);
        for i in 0..100 {
            let a = sampler.sample(i);
            let u = space.coordinates_of(&a.arm);
            assert!(u.iter().all(|x| (0.0..=1.0).contains(x)));
            let b = space.arm_at(i, &u);
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(1.0);
            for (x, y) in a.arm.params.to_array().iter().zip(b.arm.params.to_array()) {
                assert!(close(*x, y), "arm {i}: {x} against {y}");
            }
            for d in space.dimensions() {
                assert!(close(space.arm_value(&a.arm, d), space.arm_value(&b.arm, d)), "arm {i}: {}", d.name);
            }
            assert_eq!(a.arm.disturbance.torque.harmonics, b.arm.disturbance.torque.harmonics);
            assert_eq!((a.arm.e0, a.arm.edot0), (b.arm.e0, b.arm.edot0));
        }
        // The cube's corners are the ranges' ends.
        let hi = space.arm_at(0, &vec![1.0; space.dimensions().len()]);
        assert_eq!(hi.arm.params.K1, sampling.ranges[13][1]);
        assert_eq!(hi.arm.params.g, 9.81);
    }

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
