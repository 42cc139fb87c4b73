//! The simulation loop (model.md §8): fixed-step RK4 of the closed loop, the
//! monitoring of model.md §6 at every step end, divergence per lane, and an
//! [`Observer`] that sees every step end k = 0 … N. One body for one arm
//! (`f64`, `f32`: lanes of width 1) and for a group of 2 to 16 arms on the
//! SIMD lanes of the CPU (`crate::numeric::lanes`); the kernel's `main` in `shaders/engine.wgsl` is its
//! twin. The state is in error coordinates, and the signals of time are
//! evaluated once per distinct stage time (t_k's are the last step's end):
//! the trajectory once per step for the [`GROUPS_PER_CHUNK`] lane groups a
//! thread advances in lockstep ([`run_lockstep`], a table per block of
//! steps), each arm's disturbances by rotation (`super::harmonics`).
//!
//! The body is `#[inline(always)]` and calls only `#[inline(always)]`
//! functions (no closures in the step loop), so that in [`run_group`] it is
//! compiled inside a `#[target_feature]` function with the wide
//! instructions, and as plain code in [`simulate`].

use super::accumulator::StatsAccumulator;
use super::drive::{DriveFlags, DriveRun};
use super::harmonics::{DisturbanceClock, DisturbancePhases};
use super::observer::{Observer, Step};
use super::rk4::{initial_state, rk4_step_held, signals_with, step_start_derivative, StageShifts, StepSignals};
use super::stats::ArmStats;
use super::{Arm, Integration, Outcome};
use crate::control::theory::Theory;
use crate::control::{monitor_applied, Controller, ErrorState, Signals};
#[allow(unused_imports)]
use crate::numeric::lanes::{self, dispatch_lanes};
use crate::numeric::{JointVector, Lanes, Real, SimdPath};
use crate::plant::{ArmKind, ArmModel, Reference};

/// Marks lanes whose state is not finite or beyond the divergence limit
/// (|v| < limit in f64 for every entry, false for NaN); returns whether any
/// lane is still alive.
#[inline(always)]
fn check_divergence<L: Lanes, K: ArmKind>(
    x: &ErrorState<L, K>,
    step: u64,
    limit: f64,
    alive: &mut L::Wide,
    diverged_at: &mut [Option<u64>],
) -> bool {
    let one = L::Wide::one();
    let zero = L::Wide::zero();
    let bound = L::Wide::from_f64(limit);
    let mut within = one;
    for v in x.to_array().as_ref().iter().flatten() {
        // bound − |v| > 0 exactly when |v| < bound (NaN gives 0).
        within = (bound - v.widen().abs()).select_pos(within, zero);
    }
    if (0..L::WIDTH).all(|i| within.lane(i) == 1.0) {
        return true;
    }
    for (i, at) in diverged_at.iter_mut().enumerate() {
        if at.is_none() && within.lane(i) != 1.0 {
            *at = Some(step);
        }
    }
    *alive = L::Wide::from_lanes(
        #[inline(always)]
        |i| if diverged_at[i].is_none() { 1.0 } else { 0.0 },
    );
    diverged_at.iter().any(Option::is_none)
}

/// What a step needs of the desired trajectory, the same for every arm of
/// a sweep: q_d and its derivatives at the step's middle and end (f64), and
/// the stage shifts. Computed once per step for all the lane groups that
/// advance together ([`run_lockstep`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct SharedStep<K: ArmKind> {
    pub mid: Reference<f64, K>,
    pub end: Reference<f64, K>,
    pub shifts: StageShifts<f64, K>,
}

/// Steps per block of [`run_lockstep`]: the block's table of shared steps
/// (1024 × 40 f64, 320 KiB) stays in the core's L2 cache while every group
/// of the chunk reads it.
pub(crate) const BLOCK_STEPS: u64 = 1024;

/// Lane groups a CPU thread advances in lockstep, block by block, sharing
/// each block's trajectory ([`run_group`]).
pub(crate) const GROUPS_PER_CHUNK: usize = 4;

/// One lane group's run, resumable block by block: the state of the step
/// loop between two steps.
///
/// The step loop's two halves, the RK4 step ([`GroupRun::integrate`]) and
/// the monitoring of its end ([`GroupRun::step_end`]), each have one call
/// site, in [`GroupRun::advance`]: the step end k = 0 goes through the same
/// code as every other, and for the chain the RK4 stages k2…k4 are one
/// loop (`rk4_increment`, [`ArmKind::INLINE_RK4_STAGES`]). Everything is
/// inlined into the `#[target_feature]` function of its SIMD path, so each
/// call site is a copy of the whole controller and plant; one copy each
/// keeps that function, and the time LLVM takes over it, a fraction of
/// what three stages and a second step end inlined cost.
struct GroupRun<'a, L: Lanes, K: ArmKind, O> {
    c: &'a Controller<L, K>,
    arm: &'a Arm<L, K>,
    observer: O,
    clock: DisturbanceClock<L, K>,
    /// The disturbances' phases and the signals at the last step end: the
    /// next step's start.
    phases: DisturbancePhases<L, K>,
    start: Signals<L, K>,
    x: ErrorState<L, K>,
    comp: ErrorState<L, K>,
    /// ẋ at the next step's start.
    k1: ErrorState<L, K>,
    alive: L::Wide,
    diverged_at: Vec<Option<u64>>,
    /// false once every lane has diverged.
    running: bool,
    /// Whether the step end k = 0, the initial state, is still to be
    /// checked and observed (by the first [`GroupRun::advance`]).
    fresh: bool,
    /// The drive between law and motor (model.md §14), if the controller has one.
    drive: Option<DriveRun<L, K>>,
}

impl<'a, L: Lanes, K: ArmKind, O: Observer<L, K>> GroupRun<'a, L, K, O> {
    /// The initial state at t = 0; its check and observation (k = 0) come
    /// with the first [`GroupRun::advance`].
    #[inline(always)]
    fn new(
        c: &'a Controller<L, K>,
        arm: &'a Arm<L, K>,
        streams: &[(u64, u64)],
        integ: &Integration,
        start_reference: &Reference<f64, K>,
        observer: O,
    ) -> Self {
        let clock = DisturbanceClock::new(&arm.disturbance, integ);
        let phases = clock.at_step(&arm.disturbance, 0, integ);
        let start = signals_with(arm, 0.0, start_reference, &phases);
        let x = initial_state(c, arm, &start);
        let zero = K::V::<L>::zero();
        let comp = ErrorState { e: zero, edot: zero, i: zero };
        let drive = c.drive.map(|d| DriveRun::new(d, streams.to_vec()));
        GroupRun {
            c,
            arm,
            observer,
            clock,
            phases,
            start,
            x,
            comp,
            k1: comp,
            alive: L::Wide::one(),
            diverged_at: vec![None; L::WIDTH],
            running: true,
            fresh: true,
            drive,
        }
    }

    /// Steps `first` … `first + table.len() − 1`, step `first + j` with the
    /// shared `table[j]`, each followed by its step end; before them, on
    /// the first call (`first` = 0), the step end k = 0.
    #[inline(always)]
    fn advance(&mut self, integ: &Integration, first: u64, table: &[SharedStep<K>]) {
        debug_assert!(!self.fresh || first == 0, "the first block starts at step 0");
        let from = if self.fresh { first } else { first + 1 };
        self.fresh = false;
        for end in from..=first + table.len() as u64 {
            if !self.running {
                return;
            }
            if end > 0 {
                self.integrate(integ, end - 1, &table[(end - 1 - first) as usize]);
            }
            self.step_end(integ, end);
        }
    }

    /// RK4 step k, from the last step end to t_{k+1}, whose signals and
    /// phases become the next step's start.
    #[inline(always)]
    fn integrate(&mut self, integ: &Integration, k: u64, shared: &SharedStep<K>) {
        let (c, arm) = (self.c, self.arm);
        // The step's two new times (t_k's signals are the last step's end).
        let [_, t_mid, t_end] = integ.stage_times(k);
        let [phases_mid, phases_end] = self.clock.step(&arm.disturbance, k, &self.phases, t_end);
        let mid = signals_with(arm, t_mid, &shared.mid, &phases_mid);
        let end = signals_with(arm, t_end, &shared.end, &phases_end);
        let shifts = shared.shifts.map(L::from_f64);
        let signals = StepSignals { start: self.start, mid, end, shifts };
        let held = self.drive.as_ref().and_then(DriveRun::held);
        rk4_step_held(c, arm, &signals, L::from_f64(integ.dt), &mut self.x, &mut self.comp, self.k1, held);
        self.start = end;
        self.phases = phases_end;
    }

    /// Step end k at t_k (the signals in `self.start`): the divergence
    /// check, the drive's sample, the monitoring, ẋ for the next step's k1,
    /// and the observer.
    #[inline(always)]
    fn step_end(&mut self, integ: &Integration, k: u64) {
        let (c, arm) = (self.c, self.arm);
        if !check_divergence(&self.x, k, integ.divergence_limit, &mut self.alive, &mut self.diverged_at) {
            self.running = false;
            return;
        }
        let end = &self.start;
        let applied = self.drive.as_mut().map(|d| d.at_step_end(k, c, end, &self.x));
        let obs = monitor_applied(c, &arm.params, end, &self.x, applied);
        // ẋ at the next step's start: from the monitoring's u_E (and q̈, where it has one).
        self.k1 = step_start_derivative(c, arm, end, &self.x, obs.u_e, obs.link_acceleration);
        let flags = self.drive.as_ref().map_or(DriveFlags::none(), DriveRun::flags);
        self.observer.observe(&Step { k, t: integ.time(k), x: &self.x, obs: &obs, alive: self.alive, drive: flags });
    }
}

/// One lane group's controller and arm, and each lane's random stream
/// (seed, arm index) for its drive's noise.
type GroupOf<'a, L, K> = (&'a Controller<L, K>, &'a Arm<L, K>, &'a [(u64, u64)]);

/// Integrates lane groups over the horizon, all of them with the same
/// trajectory, in lockstep: block by block of [`BLOCK_STEPS`] steps, each
/// block's [`SharedStep`]s computed once and read by every group. Each
/// group's observer sees every step end; returns, per group and lane, the
/// step after which the arm diverged. Bit for bit one group run alone.
#[inline(always)]
fn run_lockstep<L: Lanes, K: ArmKind, O: Observer<L, K>>(
    trajectory: &crate::plant::JointSines<f64, K>,
    groups: &[GroupOf<'_, L, K>],
    integ: &Integration,
    observers: Vec<O>,
) -> Vec<(Vec<Option<u64>>, O)> {
    let pair = trajectory.on_lanes::<L::Wide>();
    let mut reference = trajectory.reference(0.0, |v| v);
    let mut runs: Vec<GroupRun<'_, L, K, O>> =
        groups.iter().zip(observers).map(|(&(c, arm, streams), o)| GroupRun::new(c, arm, streams, integ, &reference, o)).collect();
    let mut table = Vec::with_capacity(BLOCK_STEPS as usize);
    let mut first = 0;
    // At least one block, if an empty one: the step end k = 0 is observed
    // in the first (a horizon of no steps has only that).
    loop {
        // A host's stop (`super::cancel`), looked at once a block.
        super::cancel::check();
        let last = (first + BLOCK_STEPS).min(integ.steps);
        table.clear();
        for k in first..last {
            let [_, t_mid, t_end] = integ.stage_times(k);
            let [mid, end] = pair.at(t_mid, t_end);
            table.push(SharedStep { mid, end, shifts: StageShifts::new(&reference, &mid, &end, integ.dt) });
            reference = end;
        }
        for run in runs.iter_mut() {
            run.advance(integ, first, &table);
        }
        first = last;
        if first >= integ.steps || !runs.iter().any(|r| r.running) {
            break;
        }
    }
    runs.into_iter().map(|r| (r.diverged_at, r.observer)).collect()
}

/// Integrates `L::WIDTH` arms over the horizon and shows every step end to
/// `observer`; returns, per lane, the step after which the arm diverged.
#[inline(always)]
fn run<L: Lanes, K: ArmKind, O: Observer<L, K>>(
    c: &Controller<L, K>,
    arm: &Arm<L, K>,
    integ: &Integration,
    observer: &mut O,
) -> Vec<Option<u64>> {
    assert_eq!(L::WIDTH, 1, "a lane group runs with run_lockstep");
    run_lockstep(&c.trajectory, &[(c, arm, &[arm.stream])], integ, vec![observer]).remove(0).0
}

/// Integrates one arm (`T` of width 1: f64, f32, or a counting type),
/// showing every step end to `observer`.
#[inline(always)]
pub fn simulate<T: Lanes, K: ArmKind, O: Observer<T, K>>(
    c: &Controller<T, K>,
    arm: &Arm<T, K>,
    integ: &Integration,
    observer: &mut O,
) -> Outcome<()> {
    assert_eq!(T::WIDTH, 1, "simulate runs one arm; groups run with run_group");
    match run(c, arm, integ, observer)[0] {
        None => Outcome::Ok(()),
        Some(step) => Outcome::Diverged { step },
    }
}

/// [`simulate`] of one f64 arm, compiled with hardware FMA where the CPU
/// has it (`lanes::has_fma`): the chain's fused products
/// ([`Real::mul_add`]) are then one instruction each instead of a libm
/// call. The same bits either way.
pub(crate) fn simulate_f64<K: ArmKind, O: Observer<f64, K>>(
    c: &Controller<f64, K>,
    arm: &Arm<f64, K>,
    integ: &Integration,
    observer: &mut O,
) -> Outcome<()> {
    #[cfg_attr(target_arch = "x86_64", target_feature(enable = "fma"))]
    fn fused<K: ArmKind, O: Observer<f64, K>>(c: &Controller<f64, K>, arm: &Arm<f64, K>, integ: &Integration, o: &mut O) -> Outcome<()> {
        simulate(c, arm, integ, o)
    }
    if lanes::has_fma() {
        // SAFETY: the CPU has FMA, checked on the line above.
        #[allow(unused_unsafe)]
        return unsafe { fused(c, arm, integ, observer) };
    }
    simulate(c, arm, integ, observer)
}

/// `L::WIDTH` scalar structures made into one of lanes: `map` visits the
/// scalars of each item in a fixed order, so the k-th scalar of every item
/// becomes the k-th lane vector.
fn gather<S, L: Lanes, O>(items: &[&S], map: impl Fn(&S, &dyn Fn(f64) -> L) -> O) -> O {
    use std::cell::{Cell, RefCell};
    assert_eq!(items.len(), L::WIDTH);
    let columns: Vec<Vec<f64>> = items
        .iter()
        .map(|item| {
            let seen = RefCell::new(Vec::new());
            let _ = map(item, &|x| {
                seen.borrow_mut().push(x);
                L::from_f64(x)
            });
            seen.into_inner()
        })
        .collect();
    let k = Cell::new(0);
    map(items[0], &|_| {
        let i = k.get();
        k.set(i + 1);
        L::from_lanes(
            #[inline(always)]
            |lane| columns[lane][i],
        )
    })
}

/// A lane group as [`lane_group`] makes it: its controller and arm on
/// lanes, each lane's random stream, its statistics.
type LaneGroup<L, K> = (Controller<L, K>, Arm<L, K>, Vec<(u64, u64)>, StatsAccumulator<L, K>);

/// One lane group of up to `L::WIDTH` arms (fewer are padded with copies of
/// the last): its controller and arm on lanes, each lane's random stream,
/// and its statistics.
#[inline(always)]
fn lane_group<L: Lanes, K: ArmKind>(
    controllers: &[Controller<f64, K>],
    arms: &[Arm<f64, K>],
    integ: &Integration,
    theories: &[Option<Theory>],
) -> LaneGroup<L, K> {
    let n = arms.len();
    assert!(n > 0 && n <= L::WIDTH && controllers.len() == n && theories.len() == n);
    let pick = |i: usize| i.min(n - 1);
    let arm_refs: Vec<&Arm<f64, K>> = (0..L::WIDTH).map(|i| &arms[pick(i)]).collect();
    let ctl_refs: Vec<&Controller<f64, K>> = (0..L::WIDTH).map(|i| &controllers[pick(i)]).collect();
    let arm: Arm<L, K> = gather(&arm_refs, |a, f| a.map(f));
    let mut c: Controller<L, K> = gather(&ctl_refs, |c, f| c.map(f));
    // The friction's and ρ_E's specializations must hold for every lane
    // (they change no bit where they hold for one arm only).
    c.coulomb = controllers.iter().any(|k| k.coulomb);
    if let crate::control::Law::Robust(law) = &mut c.law {
        law.rho_e_constant = controllers.iter().all(|k| matches!(&k.law, crate::control::Law::Robust(r) if r.rho_e_constant));
    }
    let torque_constant: K::V<L::Wide> = gather(&arm_refs, |a, f| K::map(a.params.torque_constant(), f));
    let padded: Vec<Option<Theory>> = (0..L::WIDTH).map(|i| theories[pick(i)]).collect();
    let streams = arm_refs.iter().map(|a| a.stream).collect();
    let drive = c.drive.is_some();
    (c, arm, streams, StatsAccumulator::<L, K>::new(integ, torque_constant, &padded, drive))
}

/// Runs any number of arms with the statistics of `super::stats`, in lane
/// groups of `L::WIDTH` that advance in lockstep ([`run_lockstep`]): one
/// outcome per arm, bit for bit each arm's run alone.
#[inline(always)]
fn run_groups_body<L: Lanes, K: ArmKind>(
    controllers: &[Controller<f64, K>],
    arms: &[Arm<f64, K>],
    integ: &Integration,
    theories: &[Option<Theory>],
) -> Vec<Outcome<ArmStats>> {
    assert!(!arms.is_empty() && controllers.len() == arms.len() && theories.len() == arms.len());
    // What every arm shares: the sweep's trajectory, evaluated once per
    // step for all the groups.
    assert!(controllers.iter().all(|k| k.trajectory == controllers[0].trajectory), "the arms of a run share one trajectory");
    let w = L::WIDTH;
    let mut groups = Vec::new();
    let mut observers = Vec::new();
    for start in (0..arms.len()).step_by(w) {
        let end = (start + w).min(arms.len());
        let (c, arm, streams, stats) = lane_group::<L, K>(&controllers[start..end], &arms[start..end], integ, &theories[start..end]);
        groups.push((c, arm, streams));
        observers.push(stats);
    }
    let refs: Vec<GroupOf<'_, L, K>> = groups.iter().map(|(c, a, streams)| (c, a, streams.as_slice())).collect();
    let runs = run_lockstep(&controllers[0].trajectory, &refs, integ, observers);
    (0..arms.len())
        .map(|i| {
            let (diverged_at, stats) = &runs[i / w];
            match diverged_at[i % w] {
                Some(step) => Outcome::Diverged { step },
                None => Outcome::Ok(stats.finish(i % w)),
            }
        })
        .collect()
}

/// [`run_group`] on the scalar f64 path only: one instantiation of the
/// step loop instead of one per SIMD path and precision (for checks that
/// compare arm kinds, whose every instantiation costs minutes of build).
pub fn run_scalar_f64<K: ArmKind>(
    controllers: &[Controller<f64, K>],
    arms: &[Arm<f64, K>],
    integ: &Integration,
    theories: &[Option<Theory>],
) -> Vec<Outcome<ArmStats>> {
    run_groups_body::<f64, K>(controllers, arms, integ, theories)
}

/// Precision of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Precision {
    /// Single precision: the f32 kernel and f32 lanes.
    F32,
    /// Double precision: the reference.
    F64,
}

impl Precision {
    /// `"f32"` or `"f64"`.
    pub fn name(&self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }

    /// Bytes of one real.
    pub fn bytes(&self) -> usize {
        match self {
            Precision::F32 => 4,
            Precision::F64 => 8,
        }
    }

    /// The machine epsilon, in f64.
    pub fn epsilon(&self) -> f64 {
        match self {
            Precision::F32 => f32::EPSILON as f64,
            Precision::F64 => f64::EPSILON,
        }
    }
}

/// Arms per group of [`run_group`] in this precision on `path` (one where
/// the CPU lacks it: the scalar path is taken).
pub fn group_width(precision: Precision, path: SimdPath) -> usize {
    let (f64s, f32s) = path.runnable().widths();
    match precision {
        Precision::F64 => f64s,
        Precision::F32 => f32s,
    }
}

/// Arms per call of [`run_group`] that share one trajectory table: the
/// [`GROUPS_PER_CHUNK`] lane groups a thread advances in lockstep.
pub(crate) fn chunk_width(precision: Precision, path: SimdPath) -> usize {
    GROUPS_PER_CHUNK * group_width(precision, path)
}

/// Runs up to [`chunk_width`] arms with their statistics, in lane groups
/// of [`group_width`] advancing in lockstep on the SIMD `path` (bit for bit
/// the width-1 run of each arm on every path; the scalar path where the
/// CPU lacks `path`).
pub fn run_group<K: ArmKind>(
    precision: Precision,
    path: SimdPath,
    controllers: &[Controller<f64, K>],
    arms: &[Arm<f64, K>],
    integ: &Integration,
    theories: &[Option<Theory>],
) -> Vec<Outcome<ArmStats>> {
    assert!(arms.len() <= chunk_width(precision, path));
    let (c, a, th) = (controllers, arms, theories);
    #[cfg(test)]
    return match precision {
        Precision::F64 => run_group_f64(path, c, a, integ, th),
        Precision::F32 => run_scalar_in_unit_tests::<f32, K>(c, a, integ, th),
    };
    #[cfg(not(test))]
    match precision {
        Precision::F64 => run_group_f64(path, c, a, integ, th),
        // The model and controller rounded to f32, the statistics in f64.
        Precision::F32 => dispatch_lanes!(
            path,
            [lanes::F32x16, lanes::F32x8, lanes::F32x4, f32],
            <K: ArmKind> (c: &[Controller<f64, K>], a: &[Arm<f64, K>], integ: &Integration, th: &[Option<Theory>]) -> Vec<Outcome<ArmStats>>,
            run_groups_body
        ),
    }
}

/// [`run_group`] in f64 only (the n-link arms' sweeps, whose f32 lanes
/// would double the step loop's instantiations and its build time for no
/// use yet): up to `chunk_width(F64, path)` arms in lane groups on `path`,
/// the scalar path where the CPU lacks it.
pub(crate) fn run_group_f64<K: ArmKind>(
    path: SimdPath,
    controllers: &[Controller<f64, K>],
    arms: &[Arm<f64, K>],
    integ: &Integration,
    theories: &[Option<Theory>],
) -> Vec<Outcome<ArmStats>> {
    assert!(arms.len() <= chunk_width(Precision::F64, path));
    let (c, a, th) = (controllers, arms, theories);
    #[cfg(test)]
    return run_scalar_in_unit_tests::<f64, K>(c, a, integ, th);
    #[cfg(not(test))]
    dispatch_lanes!(
        path,
        [lanes::F64x8, lanes::F64x4, lanes::F64x2, f64],
        <K: ArmKind> (c: &[Controller<f64, K>], a: &[Arm<f64, K>], integ: &Integration, th: &[Option<Theory>]) -> Vec<Outcome<ArmStats>>,
        run_groups_body
    )
}

/// The step loop as the library's own unit tests compile it: on the scalar
/// path alone (with hardware FMA where the CPU has it; the same bits), for
/// every `path` asked for. Those tests check the model, the controllers and
/// the statistics; the lanes are checked against the scalar path, bit for
/// bit, by `tests/lanes.rs` and the fingerprints on every path, which link
/// the library as users build it. One or two instantiations of the step
/// loop per precision and arm kind instead of one per SIMD path (four on
/// x86-64: AVX-512, AVX2, the scalar body with and without FMA) save most
/// of the test build's time.
#[cfg(test)]
fn run_scalar_in_unit_tests<L: Lanes, K: ArmKind>(
    c: &[Controller<f64, K>],
    a: &[Arm<f64, K>],
    integ: &Integration,
    th: &[Option<Theory>],
) -> Vec<Outcome<ArmStats>> {
    #[cfg_attr(target_arch = "x86_64", target_feature(enable = "fma"))]
    fn fused<L: Lanes, K: ArmKind>(
        c: &[Controller<f64, K>],
        a: &[Arm<f64, K>],
        integ: &Integration,
        th: &[Option<Theory>],
    ) -> Vec<Outcome<ArmStats>> {
        run_groups_body::<L, K>(c, a, integ, th)
    }
    if lanes::has_fma() {
        // SAFETY: the CPU has FMA, checked on the line above.
        #[allow(unused_unsafe)]
        return unsafe { fused::<L, K>(c, a, integ, th) };
    }
    run_groups_body::<L, K>(c, a, integ, th)
}
