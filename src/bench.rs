//! Throughput measurement (`rled bench`): arm-steps per second of every
//! backend and precision, the machine's floating-point peak, and the
//! floating-point operations of one arm-step, counted.

use crate::montecarlo::sampling::{ArmSample, Sampler};
use crate::numeric::{Lanes, Real};
use crate::scenario::Scenario;
use crate::sim::{simulate, StatsAccumulator};
use std::cell::Cell;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};
use std::time::Instant;

/// Median and spread of repeated timings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Measured {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

impl Measured {
    pub(crate) fn of(mut v: Vec<f64>) -> Measured {
        v.sort_by(|a, b| a.total_cmp(b));
        Measured { median: v[v.len() / 2], min: v[0], max: v[v.len() - 1] }
    }
}

/// The first `n` arms of a scenario's sweep.
pub(crate) fn bench_arms(scenario: &Scenario, n: u64) -> Vec<ArmSample> {
    let sampling = scenario.sampling().expect("a sweep scenario");
    let sampler = Sampler::new(scenario, sampling, sampling.seed, n);
    (0..n).map(|i| sampler.sample(i)).collect()
}

/// Runs `f` `repeats` times and returns arm-steps/s statistics.
pub(crate) fn arm_steps_per_second(arm_steps: f64, repeats: usize, mut f: impl FnMut()) -> Measured {
    let v = (0..repeats.max(1))
        .map(|_| {
            let t0 = Instant::now();
            f();
            arm_steps / t0.elapsed().as_secs_f64()
        })
        .collect();
    Measured::of(v)
}

// ------------------------------------------------------------------ peak

/// FMA throughput of this machine: (GFLOP/s f64, GFLOP/s f32, vector width
/// used) for one thread, the best of three runs (the first ones also warm the
/// core up); an FMA counts as 2 floating-point operations.
pub(crate) fn fma_peak_one_thread() -> (f64, f64, &'static str) {
    let runs = [fma_peak_once(), fma_peak_once(), fma_peak_once()];
    (runs.iter().map(|r| r.0).fold(0.0, f64::max), runs.iter().map(|r| r.1).fold(0.0, f64::max), runs[0].2)
}

fn fma_peak_once() -> (f64, f64, &'static str) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the feature was detected at run time.
            return unsafe { (peak_avx512_f64(), peak_avx512_f32(), "AVX-512: 8 f64 / 16 f32 lanes, 2×12 independent FMA chains") };
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the features were detected at run time.
            return unsafe { (peak_avx2_f64(), peak_avx2_f32(), "AVX2+FMA: 4 f64 / 8 f32 lanes, 12 independent FMA chains") };
        }
    }
    (peak_scalar::<f64>(), peak_scalar::<f32>(), "scalar mul_add")
}

const PEAK_ITERS: usize = 20_000_000;

#[cfg(target_arch = "x86_64")]
macro_rules! peak_fn {
    ($name:ident, $feat:literal, $vec:ty, $set1:ident, $fma:ident, $add:ident, $store:ident, $elem:ty, $lanes:expr) => {
        #[target_feature(enable = $feat)]
        unsafe fn $name() -> f64 {
            use std::arch::x86_64::*;
            const CHAINS: usize = 12;
            let mut acc: [$vec; CHAINS] = [$set1(1.0 as $elem); CHAINS];
            let a = $set1(0.999_999 as $elem);
            let b = $set1(1e-7 as $elem);
            let iters = PEAK_ITERS / $lanes;
            let t0 = Instant::now();
            for _ in 0..iters {
                for c in acc.iter_mut() {
                    *c = $fma(*c, a, b);
                }
            }
            let el = t0.elapsed().as_secs_f64();
            let mut sum = $set1(0.0 as $elem);
            for c in acc {
                sum = $add(sum, c);
            }
            let mut out = [0.0 as $elem; $lanes];
            $store(out.as_mut_ptr(), sum);
            std::hint::black_box(out);
            (iters * CHAINS * $lanes * 2) as f64 / el / 1e9
        }
    };
}

#[cfg(target_arch = "x86_64")]
peak_fn!(peak_avx512_f64, "avx512f", __m512d, _mm512_set1_pd, _mm512_fmadd_pd, _mm512_add_pd, _mm512_storeu_pd, f64, 8);
#[cfg(target_arch = "x86_64")]
peak_fn!(peak_avx512_f32, "avx512f", __m512, _mm512_set1_ps, _mm512_fmadd_ps, _mm512_add_ps, _mm512_storeu_ps, f32, 16);
#[cfg(target_arch = "x86_64")]
peak_fn!(peak_avx2_f64, "avx2,fma", __m256d, _mm256_set1_pd, _mm256_fmadd_pd, _mm256_add_pd, _mm256_storeu_pd, f64, 4);
#[cfg(target_arch = "x86_64")]
peak_fn!(peak_avx2_f32, "avx2,fma", __m256, _mm256_set1_ps, _mm256_fmadd_ps, _mm256_add_ps, _mm256_storeu_ps, f32, 8);

trait MulAdd: Copy {
    fn fma(self, a: Self, b: Self) -> Self;
    fn from(v: f64) -> Self;
    fn to(self) -> f64;
}
impl MulAdd for f64 {
    fn fma(self, a: Self, b: Self) -> Self {
        self.mul_add(a, b)
    }
    fn from(v: f64) -> Self {
        v
    }
    fn to(self) -> f64 {
        self
    }
}
impl MulAdd for f32 {
    fn fma(self, a: Self, b: Self) -> Self {
        self.mul_add(a, b)
    }
    fn from(v: f64) -> Self {
        v as f32
    }
    fn to(self) -> f64 {
        self as f64
    }
}

fn peak_scalar<T: MulAdd>() -> f64 {
    let mut acc = [T::from(1.0); 12];
    let (a, b) = (T::from(0.999_999), T::from(1e-7));
    let iters = PEAK_ITERS / 4;
    let t0 = Instant::now();
    for _ in 0..iters {
        for c in acc.iter_mut() {
            *c = c.fma(a, b);
        }
    }
    let el = t0.elapsed().as_secs_f64();
    std::hint::black_box(acc.iter().map(|c| c.to()).sum::<f64>());
    (iters * 12 * 2) as f64 / el / 1e9
}

// ------------------------------------------------------- operation count

thread_local! {
    static FLOPS: Cell<u64> = const { Cell::new(0) };
    /// Divisions and square roots among the FLOPS: each is one operation
    /// but costs a vector unit 10–20 times an FMA.
    static DIVISIONS: Cell<u64> = const { Cell::new(0) };
    static SQUARE_ROOTS: Cell<u64> = const { Cell::new(0) };
}

#[inline(always)]
fn count(n: u64) {
    FLOPS.with(|c| c.set(c.get() + n));
}

/// Operations of the f64 transcendental functions, counted by hand from
/// `soft_math.rs` (adds, multiplies, divisions, floors, truncations; clamps
/// and selects not counted). exp: reduction 7, polynomial 8, r² and the
/// rational step 9, ldexp 9 (k/2, trunc, k − k/2, two biased exponents of 2
/// each, two multiplications).
pub(crate) const SIN_COS_FLOPS: u64 = 48;
pub(crate) const SIN_OR_COS_FLOPS: u64 = 48;
pub(crate) const EXP_FLOPS: u64 = 7 + 8 + 9 + 9;
pub(crate) const TANH_FLOPS: u64 = EXP_FLOPS + 5;

/// An f64 that counts the floating-point operations done on it: +, −, ×, ÷,
/// √ and comparisons/selects count 1; transcendental functions count what
/// their `soft_math` implementations do.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Counted(pub f64);

macro_rules! counted_op {
    ($tr:ident, $f:ident, $op:tt, $tra:ident, $fa:ident) => {
        impl $tr for Counted {
            type Output = Counted;
            #[inline(always)]
            fn $f(self, o: Counted) -> Counted {
                count(1);
                Counted(self.0 $op o.0)
            }
        }
        impl $tra for Counted {
            #[inline(always)]
            fn $fa(&mut self, o: Counted) {
                *self = self.$f(o);
            }
        }
    };
}
counted_op!(Add, add, +, AddAssign, add_assign);
counted_op!(Sub, sub, -, SubAssign, sub_assign);
counted_op!(Mul, mul, *, MulAssign, mul_assign);

impl Div for Counted {
    type Output = Counted;
    fn div(self, o: Counted) -> Counted {
        count(1);
        DIVISIONS.with(|c| c.set(c.get().wrapping_add(1)));
        Counted(self.0 / o.0)
    }
}
impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        Counted(-self.0)
    }
}

impl Real for Counted {
    const EPSILON: f64 = f64::EPSILON;
    fn from_f64(x: f64) -> Self {
        Counted(x)
    }
    fn to_f64(self) -> f64 {
        self.0
    }
    /// Two flops (a multiply and an add), as a peak counts one FMA.
    fn mul_add(self, a: Self, b: Self) -> Self {
        count(2);
        Counted(self.0.mul_add(a.0, b.0))
    }
    fn sqrt(self) -> Self {
        count(1);
        SQUARE_ROOTS.with(|c| c.set(c.get() + 1));
        Counted(self.0.sqrt())
    }
    fn sin(self) -> Self {
        count(SIN_OR_COS_FLOPS);
        Counted(self.0.sin())
    }
    fn cos(self) -> Self {
        count(SIN_OR_COS_FLOPS);
        Counted(self.0.cos())
    }
    fn sin_cos(self) -> (Self, Self) {
        count(SIN_COS_FLOPS);
        (Counted(self.0.sin()), Counted(self.0.cos()))
    }
    fn tanh(self) -> Self {
        count(TANH_FLOPS);
        Counted(self.0.tanh())
    }
    fn exp(self) -> Self {
        count(EXP_FLOPS);
        Counted(self.0.exp())
    }
    fn abs(self) -> Self {
        Counted(self.0.abs())
    }
    fn max(self, o: Self) -> Self {
        count(1);
        Counted(self.0.max(o.0))
    }
    fn min(self, o: Self) -> Self {
        count(1);
        Counted(self.0.min(o.0))
    }
    fn all_pos(self) -> bool {
        count(1);
        self.0 > 0.0
    }
    fn select_pos(self, a: Self, b: Self) -> Self {
        count(1);
        if self.0 > 0.0 {
            a
        } else {
            b
        }
    }
}

/// [`Counted`] carries one arm: the statistics run on it too, so their
/// operations are counted with the rest.
impl Lanes for Counted {
    const WIDTH: usize = 1;
    type Wide = Counted;
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
        Counted(f(0))
    }
    fn lane(self, _: usize) -> f64 {
        self.0
    }
    fn widen(self) -> Counted {
        self
    }
}

/// The floating-point operations of one arm-step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct OperationCount {
    /// Each arm's own work (RK4 with 3 control and 3 plant evaluations, k1
    /// from the model.md §6 monitoring, and the statistics), per arm-step.
    pub per_arm: f64,
    /// Of which divisions and square roots.
    pub divisions: f64,
    pub square_roots: f64,
    /// Of which the statistics and the hypothesis window (the rest is the
    /// integration, the control and the monitoring), and their divisions
    /// and square roots.
    pub statistics: f64,
    pub statistics_divisions: f64,
    pub statistics_square_roots: f64,
    /// What every arm shares, per step: the trajectory at the step's two new
    /// times and the stage shifts, computed once per step for a thread's
    /// lockstep chunk of lane groups (CPU) or a dispatch (GPU).
    pub shared_per_step: f64,
    /// One evaluation of the parts, at the arm's initial state: the control
    /// law u_E and the plant's vector field (three per step: the first
    /// stage's come from the monitoring, for the robust law), and the
    /// monitoring (one).
    pub control: f64,
    pub plant: f64,
    pub monitoring: f64,
}

impl OperationCount {
    /// Operations per arm-step when `width` arms share the per-step work.
    pub(crate) fn per_arm_step(&self, width: usize) -> f64 {
        self.per_arm + self.shared_per_step / width as f64
    }
}

/// The operations of one arm-step, counted by running `steps` steps of the
/// scenario's first arm on [`Counted`] (the shared trajectory, which the
/// step loop evaluates in f64, is counted separately on [`Counted`] too).
pub(crate) fn flops_per_arm_step(scenario: &Scenario, steps: u64) -> OperationCount {
    let s = scenario.clone().with_overrides(None, Some(scenario.dt() * steps as f64)).expect("valid");
    let sample = bench_arms(&s, 1)[0];
    let arm = sample.arm.map(Counted::from_f64);
    let c = s.controller_for(&sample.arm).map(Counted::from_f64);
    let integ = s.integration();
    let theory = s.arm_theory(&sample.arm);
    let mut stats = StatsAccumulator::<Counted>::new(&integ, arm.params.torque_constant(), &[theory], false);
    let reset = |c: &'static std::thread::LocalKey<Cell<u64>>| c.with(|c| c.set(0));
    let read = |c: &'static std::thread::LocalKey<Cell<u64>>| c.with(|c| c.get()) as f64 / steps as f64;
    for c in [&FLOPS, &DIVISIONS, &SQUARE_ROOTS] {
        reset(c);
    }
    simulate(&c, &arm, &integ, &mut stats);
    let (per_arm, divisions, square_roots) = (read(&FLOPS), read(&DIVISIONS), read(&SQUARE_ROOTS));
    struct Nothing;
    impl crate::sim::Observer<Counted> for Nothing {
        fn observe(&mut self, _: &crate::sim::Step<'_, Counted>) {}
    }
    for c in [&FLOPS, &DIVISIONS, &SQUARE_ROOTS] {
        reset(c);
    }
    simulate(&c, &arm, &integ, &mut Nothing);
    let statistics = per_arm - read(&FLOPS);
    let (statistics_divisions, statistics_square_roots) = (divisions - read(&DIVISIONS), square_roots - read(&SQUARE_ROOTS));
    // The shared work of one step: the trajectory (value and three
    // derivatives, on duals) at t_k + dt/2 and t_k + dt, then the shifts.
    reset(&FLOPS);
    let trajectory = c.trajectory.map(Counted::from_f64);
    let dt = Counted(integ.dt);
    let reference = |t: f64| {
        let [v, d1, d2] = trajectory.eval(crate::numeric::Dual::new(Counted(t), Counted(1.0)), crate::numeric::Dual::constant);
        crate::plant::Reference::<_, crate::plant::PaperArm>::of_duals(v, d1, d2)
    };
    let (start, mid, end) = (reference(0.0), reference(0.5 * integ.dt), reference(integ.dt));
    // Two of the three are new each step (the start is the last step's end).
    let references = FLOPS.with(|c| c.get()) as f64 * 2.0 / 3.0;
    reset(&FLOPS);
    std::hint::black_box(crate::sim::rk4::StageShifts::new(&start, &mid, &end, dt));
    let shared_per_step = references + FLOPS.with(|c| c.get()) as f64;
    // The parts, once each.
    let once = |f: &dyn Fn()| {
        reset(&FLOPS);
        f();
        FLOPS.with(|c| c.get()) as f64
    };
    let signals = crate::sim::rk4::signals_at(&arm, 0.0, &c.trajectory.reference(0.0, |v| v));
    let x = crate::sim::rk4::initial_state(&c, &arm, &signals);
    let u_e = crate::control::control(&c, &signals, &x);
    let control = once(&|| {
        std::hint::black_box(crate::control::control(&c, &signals, &x));
    });
    let plant = once(&|| {
        std::hint::black_box(crate::sim::rk4::closed_loop_derivative(&c, &arm, &signals, &x, u_e));
    });
    let monitoring = once(&|| {
        std::hint::black_box(crate::control::monitor(&c, &arm.params, &signals, &x));
    });
    OperationCount {
        control,
        plant,
        monitoring,
        per_arm,
        divisions,
        square_roots,
        statistics,
        statistics_divisions,
        statistics_square_roots,
        shared_per_step,
    }
}
