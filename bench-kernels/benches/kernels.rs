//! Criterion benchmarks of the inner kernels, one thread: the math library,
//! one RK4 step and one monitoring of one arm (scalar f64 and f32), a lane
//! group of 8 (f64) or 16 (f32) arms over 100 steps, and the sampler.
//! Throughputs are in elements: calls, arm-steps or arms per second.
//!
//!     cargo bench -p rled-bench-kernels
//!
//! The end-to-end figures (threads, arm counts, GPU, memory, FMA peak) are
//! `rled bench`'s; both go into docs/benchmarks.md.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rled::internals::{group_width, run_group, Arm, Integration};
use rled::internals::{initial_state, rk4_step, signals_at, step_start_derivative, StageShifts, StepSignals};
use rled::internals::{monitor, Controller, ErrorState};
use rled::internals::{soft_math, soft_math::single};
use rled::internals::{Real, V2};
use rled::Precision;
use rled::Scenario;
use rled::SimdPath;
use rled::{ArmSample, Sampler};
use std::hint::black_box;
use std::time::Duration;

fn scenario(name: &str) -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios").join(format!("{name}.toml"));
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Arm `i` of the scenario's sweep (seed 1) with its controller.
fn sampled(s: &Scenario, n: u64) -> Vec<(Controller<f64>, Arm<f64>, ArmSample)> {
    let sampling = s.sampling().cloned().expect("a sweep scenario");
    let sampler = Sampler::new(s, &sampling, 1, n);
    (0..n)
        .map(|i| {
            let sample = sampler.sample(i);
            (s.controller_for(&sample.arm), sample.arm, sample)
        })
        .collect()
}

fn math(c: &mut Criterion) {
    let xs: Vec<f64> = (0..1024).map(|i| -50.0 + 0.0977 * i as f64).collect();
    let xs32: Vec<f32> = xs.iter().map(|&x| x as f32).collect();
    let mut g = c.benchmark_group("math");
    g.throughput(Throughput::Elements(xs.len() as u64));
    g.bench_function("sin_cos f64", |b| b.iter(|| xs.iter().map(|&x| soft_math::soft_sin_cos(black_box(x)).0).sum::<f64>()));
    g.bench_function("exp f64", |b| b.iter(|| xs.iter().map(|&x| soft_math::soft_exp(black_box(x))).sum::<f64>()));
    g.bench_function("sin_cos f32", |b| b.iter(|| xs32.iter().map(|&x| single::soft_sin_cos(black_box(x)).0).sum::<f32>()));
    g.bench_function("exp f32", |b| b.iter(|| xs32.iter().map(|&x| single::soft_exp(black_box(x))).sum::<f32>()));
    g.finish();
}

/// One arm-step of the scalar path in `T`, as `rled::internals::simulate` does
/// it: the signals of the step (the trajectory at its three times, where
/// the step loop evaluates two, the last step's end being its start), the
/// monitoring at (t, x), whose u_E and q̈ give the step's first stage, then
/// the step.
fn step_of<T: Real>(c: &Controller<T>, arm: &Arm<T>, x0: &ErrorState<T>, dt: f64) -> ErrorState<T> {
    let mut x = *x0;
    let mut comp = ErrorState { e: V2::zero(), edot: V2::zero(), i: V2::zero() };
    let reference = |t: f64| c.trajectory.reference(t, |v| v);
    let (start, mid, end) = (reference(0.0), reference(0.5 * dt), reference(dt));
    let signals = StepSignals {
        start: signals_at(arm, 0.0, &start),
        mid: signals_at(arm, 0.5 * dt, &mid),
        end: signals_at(arm, dt, &end),
        shifts: StageShifts::new(&start, &mid, &end, dt).map(T::from_f64),
    };
    let obs = black_box(monitor(c, &arm.params, &signals.start, &x));
    let k1 = step_start_derivative(c, arm, &signals.start, &x, obs.u_e, obs.link_acceleration);
    rk4_step(c, arm, &signals, T::from_f64(dt), &mut x, &mut comp, k1);
    x
}

fn scalar_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("scalar arm-step");
    g.throughput(Throughput::Elements(1));
    for name in ["mc_robust_box50", "mc_corrective_box50"] {
        let s = scenario(name);
        let (ctl, arm, _) = sampled(&s, 1).remove(0);
        let x0 = initial_state(&ctl, &arm, &signals_at(&arm, 0.0, &ctl.trajectory.reference(0.0, |v| v)));
        g.bench_function(BenchmarkId::new("f64", name), |b| b.iter(|| step_of(black_box(&ctl), &arm, &x0, s.dt())));
        let (c32, a32) = (ctl.map(f32::from_f64), arm.map(f32::from_f64));
        let x32 = ErrorState { e: x0.e.map(|v| v as f32), edot: x0.edot.map(|v| v as f32), i: x0.i.map(|v| v as f32) };
        g.bench_function(BenchmarkId::new("f32", name), |b| b.iter(|| step_of(black_box(&c32), &a32, &x32, s.dt())));
    }
    g.finish();
}

fn lane_group(c: &mut Criterion, precision: Precision, path: SimdPath) {
    const STEPS: u64 = 100;
    let width = group_width(precision, path);
    let label = format!("{}-{}x{width}", path.name(), precision.name());
    let mut g = c.benchmark_group("lane group, 100 steps");
    g.throughput(Throughput::Elements(width as u64 * STEPS));
    for name in ["mc_robust_box50", "mc_corrective_box50"] {
        let s = scenario(name);
        let s = s.clone().with_overrides(None, Some(STEPS as f64 * s.dt())).expect("a valid horizon");
        let integ: Integration = s.integration();
        let arms = sampled(&s, width as u64);
        let controllers: Vec<_> = arms.iter().map(|a| a.0.clone()).collect();
        let params: Vec<_> = arms.iter().map(|a| a.1).collect();
        let theories: Vec<_> = arms.iter().map(|a| s.arm_theory(&a.1)).collect();
        g.bench_function(BenchmarkId::new(&label, name), |b| {
            b.iter(|| run_group(precision, path, black_box(&controllers), &params, &integ, &theories))
        });
    }
    g.finish();
}

/// Every SIMD path of this CPU, the scalar one included, side by side.
fn lanes(c: &mut Criterion) {
    for path in SimdPath::available() {
        lane_group(c, Precision::F64, path);
        lane_group(c, Precision::F32, path);
    }
}

fn sampling(c: &mut Criterion) {
    let s = scenario("mc_robust_box50");
    let sampling = s.sampling().cloned().expect("a sweep scenario");
    let sampler = Sampler::new(&s, &sampling, 1, 1 << 20);
    let mut g = c.benchmark_group("sampling");
    g.throughput(Throughput::Elements(1024));
    g.bench_function("1024 arms", |b| b.iter(|| (0..1024).map(|i| sampler.sample(black_box(i)).arm.params.m1).sum::<f64>()));
    g.finish();
}

criterion_group! {
    name = kernels;
    config = Criterion::default().warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2)).sample_size(20);
    targets = math, scalar_step, lanes, sampling
}
criterion_main!(kernels);
