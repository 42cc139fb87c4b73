//! SIMD lanes: [`F64x8`] carries eight arms through the same generic bodies
//! as the scalar reference (model, control, integration), eight per
//! instruction. Branches become per-lane selects, the transcendental
//! functions are the branch-free forms of `soft_math`, and every operation is
//! the scalar path's, in the same order, so a lane's results are bit-for-bit
//! those of the scalar f64 run of its arm (`tests/lanes.rs`).
//!
//! The lane loop is compiled for AVX-512 only and selected at run time when
//! the CPU has it (`lanes_available`); elsewhere the scalar path runs. (A
//! second, baseline copy would double the longest compile of the crate for
//! little gain on 2-lane SSE2.)

use crate::control::{control, monitor, Controller, Observation};
use crate::integration::{initial_state, rk4_step, Arm, ArmStats, Integration, Outcome};
use crate::model::State;
use crate::scalar::{Real, V2};
use crate::soft_math;
use crate::theory::Theory;
use std::cell::{Cell, RefCell};
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// Arms per lane group.
pub const LANES: usize = 8;

/// Eight f64 lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct F64x8(pub [f64; LANES]);

impl F64x8 {
    #[inline(always)]
    pub fn splat(v: f64) -> Self {
        F64x8([v; LANES])
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut o = [0.0; LANES];
        for i in 0..LANES {
            o[i] = f(self.0[i]);
        }
        F64x8(o)
    }
    #[inline(always)]
    fn zip(self, b: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut o = [0.0; LANES];
        for i in 0..LANES {
            o[i] = f(self.0[i], b.0[i]);
        }
        F64x8(o)
    }
    #[inline(always)]
    fn floor(self) -> Self {
        self.map(f64::floor)
    }
    /// Per lane: `if self < bound { a } else { b }`.
    #[inline(always)]
    fn select_lt(self, bound: f64, a: Self, b: Self) -> Self {
        let mut o = [0.0; LANES];
        for i in 0..LANES {
            o[i] = if self.0[i] < bound { a.0[i] } else { b.0[i] };
        }
        F64x8(o)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt, $tra:ident, $fa:ident) => {
        impl $tr for F64x8 {
            type Output = F64x8;
            #[inline(always)]
            fn $f(self, o: F64x8) -> F64x8 {
                self.zip(o, |a, b| a $op b)
            }
        }
        impl $tra for F64x8 {
            #[inline(always)]
            fn $fa(&mut self, o: F64x8) {
                *self = *self $op o;
            }
        }
    };
}
lane_op!(Add, add, +, AddAssign, add_assign);
lane_op!(Sub, sub, -, SubAssign, sub_assign);
lane_op!(Mul, mul, *, MulAssign, mul_assign);

impl Div for F64x8 {
    type Output = F64x8;
    #[inline(always)]
    fn div(self, o: F64x8) -> F64x8 {
        self.zip(o, |a, b| a / b)
    }
}

impl Neg for F64x8 {
    type Output = F64x8;
    #[inline(always)]
    fn neg(self) -> F64x8 {
        self.map(|a| -a)
    }
}

/// `soft_math::reduce_half_pi` on lanes: (r, quadrant as 0.0 ..= 3.0).
#[inline(always)]
fn reduce_half_pi(x: F64x8) -> (F64x8, F64x8) {
    let s = F64x8::splat;
    let n = (x * s(soft_math::TWO_OVER_PI) + s(0.5)).floor();
    let r = x - n * s(soft_math::PIO2_1) - n * s(soft_math::PIO2_2) - n * s(soft_math::PIO2_3) - n * s(soft_math::PIO2_3T);
    let q = n - s(4.0) * (n * s(0.25)).floor();
    (r, q)
}

/// `soft_math::soft_sin_cos` on lanes, branch-free.
#[inline(always)]
fn sin_cos(x: F64x8) -> (F64x8, F64x8) {
    let (r, q) = reduce_half_pi(x);
    let s = r.map(soft_math::kernel_sin);
    let c = r.map(soft_math::kernel_cos);
    let sin = q.select_lt(0.5, s, q.select_lt(1.5, c, q.select_lt(2.5, -s, -c)));
    let cos = q.select_lt(0.5, c, q.select_lt(1.5, -s, q.select_lt(2.5, -c, s)));
    (sin, cos)
}

/// `soft_math::soft_exp` on lanes, branch-free (same operations, same order).
#[inline(always)]
fn exp(x: F64x8) -> F64x8 {
    use soft_math::*;
    let s = F64x8::splat;
    let xc = x.map(|v| v.clamp(-745.2, 709.78));
    let k = (xc * s(INV_LN2) + s(0.5)).floor();
    let hi = xc - k * s(LN2_HI);
    let lo = k * s(LN2_LO);
    let r = hi - lo;
    let z = r * r;
    let c = r - z * (s(P1) + z * (s(P2) + z * (s(P3) + z * (s(P4) + z * s(P5)))));
    let y = s(1.0) - ((lo - (r * c) / (s(2.0) - c)) - hi);
    let v = y.zip(k, |y, k| ldexp(y, k as i32));
    x.select_lt(-745.2, s(0.0), v)
}

/// `soft_math::soft_tanh` on lanes.
#[inline(always)]
fn tanh(x: F64x8) -> F64x8 {
    let s = F64x8::splat;
    let a = x.map(f64::abs);
    let t = s(1.0) - s(2.0) / (exp(s(2.0) * a) + s(1.0));
    x.select_lt(0.0, -t, t)
}

impl Real for F64x8 {
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        F64x8::splat(x)
    }
    /// Lane 0 (lanes carry independent arms; the lane loop reads each lane).
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self.0[0]
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        sin_cos(self).0
    }
    #[inline(always)]
    fn cos(self) -> Self {
        sin_cos(self).1
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        sin_cos(self)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        tanh(self)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        exp(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        self.zip(o, f64::max)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        self.zip(o, f64::min)
    }
    #[inline(always)]
    fn select_pos(self, a: Self, b: Self) -> Self {
        let mut o = [0.0; LANES];
        for i in 0..LANES {
            o[i] = if self.0[i] > 0.0 { a.0[i] } else { b.0[i] };
        }
        F64x8(o)
    }
}

/// Eight scalar values of a structure into one of lanes: `map` visits the
/// scalars of each item in a fixed order, so the k-th scalar of every item
/// becomes the k-th lane vector.
fn gather<S, L>(items: &[&S; LANES], map: impl Fn(&S, &dyn Fn(f64) -> F64x8) -> L) -> L {
    let columns: Vec<Vec<f64>> = items
        .iter()
        .map(|item| {
            let seen = RefCell::new(Vec::new());
            let _ = map(item, &|x| {
                seen.borrow_mut().push(x);
                F64x8::splat(x)
            });
            seen.into_inner()
        })
        .collect();
    let k = Cell::new(0);
    map(items[0], &|_| {
        let i = k.get();
        k.set(i + 1);
        F64x8(std::array::from_fn(|lane| columns[lane][i]))
    })
}

fn lane(x: F64x8, i: usize) -> f64 {
    x.0[i]
}

/// The per-lane statistics of SPEC §9, accumulated as the scalar
/// `StatsAccumulator` does (same operations, same order), masked per lane
/// once a lane has diverged.
struct LaneStats {
    r_tail_max: F64x8,
    e_tail_max: F64x8,
    edot_tail_max: F64x8,
    e_tail_sq_sum: F64x8,
    tail_samples: u64,
    u_e_abs_max: F64x8,
    i_abs_max: F64x8,
    tau_abs_max: F64x8,
    ratio_l_max: F64x8,
    ratio_e_max: F64x8,
    envelope_ratio_max: F64x8,
}

/// Integrates eight arms (SPEC §8) and returns each one's outcome and
/// statistics; `theories` are their Theorem 3.1 constants (robust only).
#[inline(always)]
fn simulate_lanes_body(
    c: &Controller<F64x8>,
    arm: &Arm<F64x8>,
    integ: &Integration,
    theories: &[Option<Theory>; LANES],
) -> [Outcome<ArmStats>; LANES] {
    let s = F64x8::splat;
    let robust = theories[0].is_some();
    let gather_theory = |f: fn(&Theory) -> f64| F64x8(std::array::from_fn(|i| theories[i].as_ref().map_or(0.0, f)));
    let (env_a, env_b, neg_lambda) = (gather_theory(|t| t.a), gather_theory(|t| t.b), -gather_theory(|t| t.lambda));
    let torque_constant = arm.params.torque_constant();
    let zero = s(0.0);
    let nan = s(if robust { 0.0 } else { f64::NAN });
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
    let mut alive = s(1.0);
    let mut diverged_at: [Option<u64>; LANES] = [None; LANES];
    let limit = integ.divergence_limit;
    let check = |x: &State<F64x8>, step: u64, alive: &mut F64x8, diverged_at: &mut [Option<u64>; LANES]| {
        let a = x.to_array();
        for i in 0..LANES {
            if diverged_at[i].is_none() && !a.iter().all(|v| v.0[i].abs() < limit) {
                diverged_at[i] = Some(step);
                alive.0[i] = 0.0;
            }
        }
    };
    let observe = |k: u64, t: F64x8, x: &State<F64x8>, obs: &Observation<F64x8>, alive: F64x8, st: &mut LaneStats| {
        let keep = |new: F64x8, old: F64x8| alive.select_pos(new, old);
        let r_norm = obs.tracking.r.norm();
        if k >= integ.tail_start {
            let e_norm = obs.tracking.e.norm();
            st.r_tail_max = keep(st.r_tail_max.max(r_norm), st.r_tail_max);
            st.e_tail_max = keep(st.e_tail_max.max(e_norm), st.e_tail_max);
            st.edot_tail_max = keep(st.edot_tail_max.max(obs.tracking.edot.norm()), st.edot_tail_max);
            st.e_tail_sq_sum = keep(st.e_tail_sq_sum + e_norm * e_norm, st.e_tail_sq_sum);
            st.tail_samples += 1;
        }
        st.u_e_abs_max = keep(st.u_e_abs_max.max(obs.u_e.abs_max()), st.u_e_abs_max);
        st.i_abs_max = keep(st.i_abs_max.max(x.i.abs_max()), st.i_abs_max);
        st.tau_abs_max = keep(st.tau_abs_max.max(torque_constant.mul_elem(x.i).abs_max()), st.tau_abs_max);
        if robust {
            st.ratio_l_max = keep(st.ratio_l_max.max(obs.w_l_norm / obs.rho_l), st.ratio_l_max);
            st.ratio_e_max = keep(st.ratio_e_max.max(obs.w_e_norm / obs.rho_e), st.ratio_e_max);
            if k > 0 {
                // Theory::envelope_r, lane by lane.
                let envelope = (env_a + env_b * (neg_lambda * t).exp()).max(zero).sqrt();
                st.envelope_ratio_max = keep(st.envelope_ratio_max.max(r_norm / envelope), st.envelope_ratio_max);
            }
        }
    };

    let dt = s(integ.dt);
    let mut x = initial_state(c, arm);
    check(&x, 0, &mut alive, &mut diverged_at);
    let mut comp = State { q: V2::zero(), qd: V2::zero(), i: V2::zero() };
    let mut t = zero;
    let mut u_e = control(c, t, &x);
    observe(0, zero, &x, &monitor(c, &arm.params, &arm.disturbance, t, &x, u_e), alive, &mut st);
    for k in 0..integ.steps {
        if alive.0.iter().all(|a| *a == 0.0) {
            break;
        }
        rk4_step(c, arm, t, dt, &mut x, &mut comp, u_e);
        check(&x, k + 1, &mut alive, &mut diverged_at);
        // As the scalar path: t in the working precision, the envelope's t in f64.
        t = s((k + 1) as f64) * dt;
        let t_f64 = s(integ.time(k + 1));
        u_e = control(c, t, &x);
        observe(k + 1, t_f64, &x, &monitor(c, &arm.params, &arm.disturbance, t, &x, u_e), alive, &mut st);
    }
    std::array::from_fn(|i| match diverged_at[i] {
        Some(step) => Outcome::Diverged { step },
        None => Outcome::Ok(ArmStats {
            r_tail_max: lane(st.r_tail_max, i),
            e_tail_max: lane(st.e_tail_max, i),
            edot_tail_max: lane(st.edot_tail_max, i),
            e_tail_rms: (lane(st.e_tail_sq_sum, i) / st.tail_samples.max(1) as f64).sqrt(),
            u_e_abs_max: lane(st.u_e_abs_max, i),
            i_abs_max: lane(st.i_abs_max, i),
            tau_abs_max: lane(st.tau_abs_max, i),
            ratio_l_max: lane(st.ratio_l_max, i),
            ratio_e_max: lane(st.ratio_e_max, i),
            envelope_ratio_max: lane(st.envelope_ratio_max, i),
        }),
    })
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx2,fma")]
unsafe fn simulate_lanes_avx512(
    c: &Controller<F64x8>,
    arm: &Arm<F64x8>,
    integ: &Integration,
    theories: &[Option<Theory>; LANES],
) -> [Outcome<ArmStats>; LANES] {
    simulate_lanes_body(c, arm, integ, theories)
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

/// Simulates up to eight arms on lanes (fewer are padded with copies of the
/// last); returns one outcome per given arm. Panics unless
/// [`lanes_available`].
pub fn simulate_group(
    controllers: &[Controller<f64>],
    arms: &[Arm<f64>],
    integ: &Integration,
    theories: &[Option<Theory>],
) -> Vec<Outcome<ArmStats>> {
    let n = arms.len();
    assert!(n > 0 && n <= LANES && controllers.len() == n && theories.len() == n);
    let pick = |i: usize| i.min(n - 1);
    let arm_refs: [&Arm<f64>; LANES] = std::array::from_fn(|i| &arms[pick(i)]);
    let ctl_refs: [&Controller<f64>; LANES] = std::array::from_fn(|i| &controllers[pick(i)]);
    let arm = gather(&arm_refs, |a, f| a.map(f));
    let c = gather(&ctl_refs, |c, f| c.map(f));
    let th: [Option<Theory>; LANES] = std::array::from_fn(|i| theories[pick(i)]);
    assert!(lanes_available(), "the lane loop needs AVX-512");
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: the CPU features were checked just above.
        let out = unsafe { simulate_lanes_avx512(&c, &arm, integ, &th) };
        out[..n].to_vec()
    }
    #[cfg(not(target_arch = "x86_64"))]
    unreachable!()
}
