//! SIMD lanes: [`F64x8`] carries eight arms and [`F32x16`] sixteen through
//! the same generic bodies as the scalar reference (model, control,
//! integration), one arm per lane. Branches become per-lane selects, the
//! transcendental functions are the branch-free forms of `soft_math`, and
//! every operation is the scalar path's, in the same order, so a lane's
//! results are bit-for-bit those of the scalar run of its arm in the same
//! precision (`tests/lanes.rs`). The statistics accumulate in f64 lanes of
//! the same width ([`F64x16`] under `F32x16`), as the scalar path's do.
//!
//! The lane loop is compiled for AVX-512 only and selected at run time when
//! the CPU has it (`lanes_available`); elsewhere the scalar path runs. (A
//! second, baseline copy would double the longest compile of the crate for
//! little gain on 2-lane SSE2.) Everything the loop runs must be compiled
//! with those features: the loop and its closures (the RK4 stage, the
//! monitoring) are written inside the `#[target_feature]` function, whose
//! features closures inherit, and the generic bodies they call are inlined.

use crate::control::{control, monitor, Controller, Observation};
use crate::integration::{closed_loop_stage, initial_state, rk4_step_with, Arm, ArmStats, Integration, Outcome};
use crate::model::State;
use crate::scalar::{Real, V2};
use crate::soft_math;
use crate::theory::Theory;
use std::cell::{Cell, RefCell};
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A SIMD vector of arms: [`Real`] lane by lane.
pub trait Lanes: Real {
    /// Arms per group.
    const WIDTH: usize;
    /// f64 lanes of the same width, for the statistics.
    type Wide: Lanes;
    /// Lane i from `f(i)`, rounded as [`Real::from_f64`] rounds.
    fn from_lanes(f: impl FnMut(usize) -> f64) -> Self;
    /// Lane i, as f64.
    fn lane(self, i: usize) -> f64;
    /// Every lane as f64 (exact).
    fn widen(self) -> Self::Wide;
}

/// A lane type over scalar `$t` with the soft-math module `$soft` (the
/// scalar functions of `$t`), `$n` lanes.
macro_rules! lane_type {
    ($name:ident, $t:ty, $n:expr, $($soft:ident)::+, $doc:literal) => {
        #[doc = $doc]
        #[derive(Clone, Copy, Debug, PartialEq)]
        #[repr(C, align(64))]
        pub struct $name(pub [$t; $n]);

        impl $name {
            #[inline(always)]
            pub fn splat(v: $t) -> Self {
                $name([v; $n])
            }
            #[inline(always)]
            fn map(self, f: impl Fn($t) -> $t) -> Self {
                let mut o = [0.0; $n];
                for i in 0..$n {
                    o[i] = f(self.0[i]);
                }
                $name(o)
            }
            #[inline(always)]
            fn zip(self, b: Self, f: impl Fn($t, $t) -> $t) -> Self {
                let mut o = [0.0; $n];
                for i in 0..$n {
                    o[i] = f(self.0[i], b.0[i]);
                }
                $name(o)
            }
            #[inline(always)]
            fn floor(self) -> Self {
                self.map(<$t>::floor)
            }
            /// Per lane: `if self < bound { a } else { b }`.
            #[inline(always)]
            fn select_lt(self, bound: $t, a: Self, b: Self) -> Self {
                let mut o = [0.0; $n];
                for i in 0..$n {
                    o[i] = if self.0[i] < bound { a.0[i] } else { b.0[i] };
                }
                $name(o)
            }

            /// `reduce_half_pi` on lanes: (r, quadrant as 0.0 ..= 3.0).
            #[inline(always)]
            fn reduce_half_pi(self) -> (Self, Self) {
                use $($soft)::+ as m;
                let s = Self::splat;
                let n = (self * s(m::TWO_OVER_PI) + s(0.5)).floor();
                let r = self.zip(n, m::cody_waite);
                let q = n - s(4.0) * (n * s(0.25)).floor();
                (r, q)
            }

            /// `soft_sin_cos` on lanes, branch-free.
            #[inline(always)]
            fn lanes_sin_cos(self) -> (Self, Self) {
                use $($soft)::+ as m;
                let (r, q) = self.reduce_half_pi();
                let s = r.map(m::kernel_sin);
                let c = r.map(m::kernel_cos);
                let sin = q.select_lt(0.5, s, q.select_lt(1.5, c, q.select_lt(2.5, -s, -c)));
                let cos = q.select_lt(0.5, c, q.select_lt(1.5, -s, q.select_lt(2.5, -c, s)));
                (sin, cos)
            }

            /// `soft_exp` on lanes, branch-free (same operations, same order).
            #[inline(always)]
            fn lanes_exp(self) -> Self {
                use $($soft)::+ as m;
                let s = Self::splat;
                let xc = self.map(|v| v.clamp(m::EXP_LO, m::EXP_HI));
                let k = (xc * s(m::INV_LN2) + s(0.5)).floor();
                let hi = xc - k * s(m::LN2_HI);
                let lo = k * s(m::LN2_LO);
                let r = hi - lo;
                let z = r * r;
                let c = r - z * z.map(m::exp_poly);
                let y = s(1.0) - ((lo - (r * c) / (s(2.0) - c)) - hi);
                let v = y.zip(k, m::ldexp);
                self.select_lt(m::EXP_LO, s(0.0), v)
            }

            /// `soft_tanh` on lanes.
            #[inline(always)]
            fn lanes_tanh(self) -> Self {
                let s = Self::splat;
                let a = self.map(<$t>::abs);
                let t = s(1.0) - s(2.0) / ((s(2.0) * a).lanes_exp() + s(1.0));
                self.select_lt(0.0, -t, t)
            }
        }

        lane_op!($name, Add, add, +, AddAssign, add_assign);
        lane_op!($name, Sub, sub, -, SubAssign, sub_assign);
        lane_op!($name, Mul, mul, *, MulAssign, mul_assign);

        impl Div for $name {
            type Output = $name;
            #[inline(always)]
            fn div(self, o: $name) -> $name {
                self.zip(o, |a, b| a / b)
            }
        }

        impl Neg for $name {
            type Output = $name;
            #[inline(always)]
            fn neg(self) -> $name {
                self.map(|a| -a)
            }
        }

        impl Real for $name {
            #[inline(always)]
            fn from_f64(x: f64) -> Self {
                $name::splat(x as $t)
            }
            /// Lane 0 (lanes carry independent arms; the lane loop reads each lane).
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self.0[0] as f64
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                self.map(<$t>::sqrt)
            }
            #[inline(always)]
            fn sin(self) -> Self {
                self.lanes_sin_cos().0
            }
            #[inline(always)]
            fn cos(self) -> Self {
                self.lanes_sin_cos().1
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                self.lanes_sin_cos()
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                self.lanes_tanh()
            }
            #[inline(always)]
            fn exp(self) -> Self {
                self.lanes_exp()
            }
            #[inline(always)]
            fn abs(self) -> Self {
                self.map(<$t>::abs)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                self.zip(o, <$t>::max)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                self.zip(o, <$t>::min)
            }
            #[inline(always)]
            fn select_pos(self, a: Self, b: Self) -> Self {
                let mut o = [0.0; $n];
                for i in 0..$n {
                    o[i] = if self.0[i] > 0.0 { a.0[i] } else { b.0[i] };
                }
                $name(o)
            }
        }
    };
}

macro_rules! lane_op {
    ($name:ident, $tr:ident, $f:ident, $op:tt, $tra:ident, $fa:ident) => {
        impl $tr for $name {
            type Output = $name;
            #[inline(always)]
            fn $f(self, o: $name) -> $name {
                self.zip(o, |a, b| a $op b)
            }
        }
        impl $tra for $name {
            #[inline(always)]
            fn $fa(&mut self, o: $name) {
                *self = *self $op o;
            }
        }
    };
}

lane_type!(F64x8, f64, 8, soft_math, "Eight f64 lanes (one AVX-512 register).");
lane_type!(F64x16, f64, 16, soft_math, "Sixteen f64 lanes: the statistics of an [`F32x16`] group.");
lane_type!(F32x16, f32, 16, soft_math::single, "Sixteen f32 lanes (one AVX-512 register).");

/// [`Lanes`] for an f64 lane type: it is its own wide type.
macro_rules! f64_lanes {
    ($name:ident, $n:expr) => {
        impl Lanes for $name {
            const WIDTH: usize = $n;
            type Wide = $name;
            #[inline(always)]
            fn from_lanes(f: impl FnMut(usize) -> f64) -> Self {
                $name(std::array::from_fn(f))
            }
            #[inline(always)]
            fn lane(self, i: usize) -> f64 {
                self.0[i]
            }
            #[inline(always)]
            fn widen(self) -> $name {
                self
            }
        }
    };
}

f64_lanes!(F64x8, 8);
f64_lanes!(F64x16, 16);

impl Lanes for F32x16 {
    const WIDTH: usize = 16;
    type Wide = F64x16;
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
        F32x16(std::array::from_fn(|i| f(i) as f32))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i] as f64
    }
    #[inline(always)]
    fn widen(self) -> F64x16 {
        F64x16(std::array::from_fn(|i| self.0[i] as f64))
    }
}

/// `L::WIDTH` scalar values of a structure into one of lanes: `map` visits
/// the scalars of each item in a fixed order, so the k-th scalar of every
/// item becomes the k-th lane vector.
fn gather<S, L: Lanes, O>(items: &[&S], map: impl Fn(&S, &dyn Fn(f64) -> L) -> O) -> O {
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
        L::from_lanes(|lane| columns[lane][i])
    })
}

/// The per-lane statistics of SPEC §9, accumulated as the scalar
/// `StatsAccumulator` does (same operations, same order, in f64), masked per
/// lane once a lane has diverged.
struct LaneStats<W> {
    r_tail_max: W,
    e_tail_max: W,
    edot_tail_max: W,
    e_tail_sq_sum: W,
    tail_samples: u64,
    u_e_abs_max: W,
    i_abs_max: W,
    tau_abs_max: W,
    ratio_l_max: W,
    ratio_e_max: W,
    envelope_ratio_max: W,
}

/// Integrates `L::WIDTH` arms (SPEC §8) and returns each one's outcome and
/// statistics; `torque_constant` are their true K (f64), `theories` their
/// Theorem 3.1 constants (robust only).
#[cfg_attr(target_arch = "x86_64", target_feature(enable = "avx512f,avx512dq,avx2,fma"))]
fn simulate_lanes<L: Lanes>(
    c: &Controller<L>,
    arm: &Arm<L>,
    torque_constant: V2<L::Wide>,
    integ: &Integration,
    theories: &[Option<Theory>],
) -> Vec<Outcome<ArmStats>> {
    let w = <L::Wide as Real>::from_f64;
    let width = L::WIDTH;
    let robust = theories[0].is_some();
    let gather_theory = |f: fn(&Theory) -> f64| L::Wide::from_lanes(|i| theories[i].as_ref().map_or(0.0, f));
    let (env_a, env_b, neg_lambda) = (gather_theory(|t| t.a), gather_theory(|t| t.b), -gather_theory(|t| t.lambda));
    let zero = w(0.0);
    let nan = w(if robust { 0.0 } else { f64::NAN });
    let mut st = LaneStats {
        r_tail_max: zero,
        e_tail_max: zero,
        edot_tail_max: zero,
        e_tail_sq_sum: zero,
        tail_samples: 0,
        u_e_abs_max: zero,
        i_abs_max: zero,
        tau_abs_max: zero,
        ratio_l_max: nan,
        ratio_e_max: nan,
        envelope_ratio_max: nan,
    };
    // 1.0 for lanes still running, 0.0 for diverged ones.
    let mut alive = w(1.0);
    let mut diverged_at: Vec<Option<u64>> = vec![None; width];
    let limit = integ.divergence_limit;
    // `is_diverged` lane by lane: |v| < limit in f64 for every state entry
    // (false for NaN); the per-lane bookkeeping runs only when one fails.
    let check = |x: &State<L>, step: u64, alive: &mut L::Wide, diverged_at: &mut [Option<u64>]| {
        let within = x.to_array().iter().fold(w(1.0), |ok, v| v.widen().abs().select_lt_f64(limit, ok, zero));
        if (0..width).all(|i| within.lane(i) == 1.0) {
            return;
        }
        for (i, at) in diverged_at.iter_mut().enumerate() {
            if at.is_none() && within.lane(i) != 1.0 {
                *at = Some(step);
            }
        }
        *alive = L::Wide::from_lanes(|i| if diverged_at[i].is_none() { 1.0 } else { 0.0 });
    };
    let observe = |k: u64, t: L::Wide, x: &State<L>, obs: &Observation<L>, alive: L::Wide, st: &mut LaneStats<L::Wide>| {
        let keep = |new: L::Wide, old: L::Wide| alive.select_pos(new, old);
        let r_norm = obs.tracking.r.norm().widen();
        if k >= integ.tail_start {
            let e_norm = obs.tracking.e.norm().widen();
            st.r_tail_max = keep(st.r_tail_max.max(r_norm), st.r_tail_max);
            st.e_tail_max = keep(st.e_tail_max.max(e_norm), st.e_tail_max);
            st.edot_tail_max = keep(st.edot_tail_max.max(obs.tracking.edot.norm().widen()), st.edot_tail_max);
            st.e_tail_sq_sum = keep(st.e_tail_sq_sum + e_norm * e_norm, st.e_tail_sq_sum);
            st.tail_samples += 1;
        }
        st.u_e_abs_max = keep(st.u_e_abs_max.max(obs.u_e.abs_max().widen()), st.u_e_abs_max);
        let current = x.i.map(|v| v.widen());
        st.i_abs_max = keep(st.i_abs_max.max(current.abs_max()), st.i_abs_max);
        st.tau_abs_max = keep(st.tau_abs_max.max(torque_constant.mul_elem(current).abs_max()), st.tau_abs_max);
        if robust {
            st.ratio_l_max = keep(st.ratio_l_max.max((obs.w_l_norm / obs.rho_l).widen()), st.ratio_l_max);
            st.ratio_e_max = keep(st.ratio_e_max.max((obs.w_e_norm / obs.rho_e).widen()), st.ratio_e_max);
            if k > 0 {
                // Theory::envelope_r, lane by lane.
                let envelope = (env_a + env_b * (neg_lambda * t).exp()).max(zero).sqrt();
                st.envelope_ratio_max = keep(st.envelope_ratio_max.max(r_norm / envelope), st.envelope_ratio_max);
            }
        }
    };
    // The RK4 stage, compiled here with the wide instructions.
    let stage = |ts: L, xs: &State<L>| closed_loop_stage(c, arm, ts, xs);

    let dt = L::from_f64(integ.dt);
    let mut x = initial_state(c, arm);
    check(&x, 0, &mut alive, &mut diverged_at);
    let mut comp = State { q: V2::zero(), qd: V2::zero(), i: V2::zero() };
    let mut t = L::zero();
    let mut u_e = control(c, t, &x);
    observe(0, zero, &x, &monitor(c, &arm.params, &arm.disturbance, t, &x, u_e), alive, &mut st);
    for k in 0..integ.steps {
        if diverged_at.iter().all(Option::is_some) {
            break;
        }
        rk4_step_with(c, arm, t, dt, &mut x, &mut comp, u_e, &stage);
        check(&x, k + 1, &mut alive, &mut diverged_at);
        // As the scalar path: t in the working precision, the envelope's t in f64.
        t = L::from_f64((k + 1) as f64) * dt;
        let t_f64 = w(integ.time(k + 1));
        u_e = control(c, t, &x);
        observe(k + 1, t_f64, &x, &monitor(c, &arm.params, &arm.disturbance, t, &x, u_e), alive, &mut st);
    }
    (0..width)
        .map(|i| match diverged_at[i] {
            Some(step) => Outcome::Diverged { step },
            None => Outcome::Ok(ArmStats {
                r_tail_max: st.r_tail_max.lane(i),
                e_tail_max: st.e_tail_max.lane(i),
                edot_tail_max: st.edot_tail_max.lane(i),
                e_tail_rms: (st.e_tail_sq_sum.lane(i) / st.tail_samples.max(1) as f64).sqrt(),
                u_e_abs_max: st.u_e_abs_max.lane(i),
                i_abs_max: st.i_abs_max.lane(i),
                tau_abs_max: st.tau_abs_max.lane(i),
                ratio_l_max: st.ratio_l_max.lane(i),
                ratio_e_max: st.ratio_e_max.lane(i),
                envelope_ratio_max: st.envelope_ratio_max.lane(i),
            }),
        })
        .collect()
}

/// `select_lt` with an f64 bound, for the f64 statistics lanes.
trait SelectLtF64 {
    fn select_lt_f64(self, bound: f64, a: Self, b: Self) -> Self;
}

impl<W: Lanes> SelectLtF64 for W {
    /// `if self < bound { a } else { b }` per lane, through `select_pos` on
    /// bound − self (> 0 exactly when self < bound; NaN gives b).
    #[inline(always)]
    fn select_lt_f64(self, bound: f64, a: Self, b: Self) -> Self {
        (W::from_f64(bound) - self).select_pos(a, b)
    }
}

/// Whether this CPU runs the lane loop (AVX-512 F and DQ).
pub fn lanes_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512dq")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Simulates up to `L::WIDTH` arms on lanes of `L` (fewer are padded with
/// copies of the last); returns one outcome per given arm. Panics unless
/// [`lanes_available`].
pub fn simulate_group<L: Lanes>(
    controllers: &[Controller<f64>],
    arms: &[Arm<f64>],
    integ: &Integration,
    theories: &[Option<Theory>],
) -> Vec<Outcome<ArmStats>> {
    let n = arms.len();
    assert!(n > 0 && n <= L::WIDTH && controllers.len() == n && theories.len() == n);
    let pick = |i: usize| i.min(n - 1);
    let arm_refs: Vec<&Arm<f64>> = (0..L::WIDTH).map(|i| &arms[pick(i)]).collect();
    let ctl_refs: Vec<&Controller<f64>> = (0..L::WIDTH).map(|i| &controllers[pick(i)]).collect();
    let arm: Arm<L> = gather(&arm_refs, |a, f| a.map(f));
    let c: Controller<L> = gather(&ctl_refs, |c, f| c.map(f));
    let torque_constant: V2<L::Wide> = gather(&arm_refs, |a, f| a.params.torque_constant().map(f));
    let th: Vec<Option<Theory>> = (0..L::WIDTH).map(|i| theories[pick(i)]).collect();
    assert!(lanes_available(), "the lane loop needs AVX-512");
    #[allow(unused_unsafe)]
    // SAFETY: the CPU features were checked just above.
    let mut out = unsafe { simulate_lanes(&c, &arm, torque_constant, integ, &th) };
    out.truncate(n);
    out
}
