//! The controllers and the theorems (model.md §4–8): exact u̇_L, Theorem 2.1,
//! Theorem 3.1, RK4 convergence order, and the paper's comparison.

mod common;

use common::{edited, parse, scenario_text};
use rled::internals::arm_theory;
use rled::internals::link_acceleration;
use rled::internals::signals_at;
use rled::internals::V2;
use rled::internals::{fictitious_current_with_rate, Controller, ErrorState, Law, Signals};
use rled::internals::{simulate, Arm, Observer, Step};
use rled::simulate_single;
use rled::Outcome;
use rled::Scenario;
use rled::State;

/// The signals at t of an arm's run.
fn signals(c: &Controller<f64>, arm: &Arm<f64>, t: f64) -> Signals<f64> {
    signals_at(arm, t, &c.trajectory.reference(t, |v| v))
}

/// Keeps every (physical) state, with ‖r‖ and the observation's bounding ratios.
#[derive(Default)]
struct Keep {
    t: Vec<f64>,
    x: Vec<State<f64>>,
    r_norm: Vec<f64>,
    ratio_l: Vec<f64>,
    ratio_e: Vec<f64>,
}

impl Observer<f64> for Keep {
    fn observe(&mut self, step: &Step<'_, f64>) {
        let (t, x, obs) = (step.t, step.x, step.obs);
        self.t.push(t);
        let tr = &obs.tracking;
        self.x.push(State { q: tr.q_des - x.e, qd: tr.qd_des - x.edot, i: x.i });
        self.r_norm.push(obs.tracking.r.norm());
        self.ratio_l.push(obs.ratio_l());
        self.ratio_e.push(obs.ratio_e());
    }
}

fn run(s: &Scenario) -> (Controller<f64>, Arm<f64>, Keep) {
    let arm = s.single_arm();
    let c = s.controller_for(&arm);
    let mut keep = Keep::default();
    let out = simulate(&c, &arm, &s.integration(), &mut keep);
    assert_eq!(out, Outcome::Ok(()), "scenario {} diverged", s.name());
    (c, arm, keep)
}

/// u_L, its rate along `qdd`, and ρ_L at a physical state x at t.
fn with_rate(
    c: &Controller<f64>,
    arm: &Arm<f64>,
    t: f64,
    x: &State<f64>,
    qdd: V2<f64>,
) -> (rled::internals::Tracking<f64>, V2<f64>, V2<f64>, f64) {
    let s = signals(c, arm, t);
    fictitious_current_with_rate(c, &s, &ErrorState::of(x, &s.reference), qdd)
}

fn u_l(c: &Controller<f64>, arm: &Arm<f64>, t: f64, x: &State<f64>) -> V2<f64> {
    with_rate(c, arm, t, x, V2::zero()).1
}

/// u̇_L by dual numbers against a central difference of u_L along the
/// tangent (1, q̇, q̈) at states taken from a simulated trajectory.
fn check_rate_against_central_difference(s: &Scenario) {
    let (c, arm, keep) = run(s);
    let h = 1e-5;
    let (mut checked, mut skipped) = (0, 0);
    for k in (0..keep.x.len()).step_by(997) {
        let (t, x) = (keep.t[k], keep.x[k]);
        let t_l = arm.disturbance.torque.value(t, |v| v);
        let qdd = link_acceleration(&arm.params, c.friction_smoothing(), x.q, x.qd, x.i, t_l);
        let (_, _, rate, _) = with_rate(&c, &arm, t, &x, qdd);
        let shifted = |s: f64| State { q: x.q + x.qd.scale(s), qd: x.qd + qdd.scale(s), i: x.i };
        // A central difference straddling the kink of ‖r‖ at r = 0 is wrong by
        // O(h‖ṙ‖/‖r‖); skip states that close to it (t = 0 is one: r(0) = 0).
        let r = (keep.r_norm[k], with_rate(&c, &arm, t, &x, qdd).0);
        let r_rate = (qdd_des(&c, t) - qdd) + (r.1.edot).scale(c.alpha);
        if r.0 < 1e4 * h * r_rate.norm() {
            skipped += 1;
            continue;
        }
        // Central differences at h and h/2, Richardson-extrapolated; their
        // disagreement is the difference's own error estimate.
        let central = |h: f64| (u_l(&c, &arm, t + h, &shifted(h)) - u_l(&c, &arm, t - h, &shifted(-h))).scale(1.0 / (2.0 * h));
        let (d1, d2) = (central(h), central(h / 2.0));
        let fd = (d2.scale(4.0) - d1).scale(1.0 / 3.0);
        let estimate = (d1 - d2).norm();
        let scale = 1.0 + rate.norm();
        assert!(estimate < 1e-3 * scale, "{}: t = {t}: the difference itself is unresolved ({estimate:e})", s.name());
        // In the boundary layer of v_L, u_L amplifies the rounding of
        // e = q_d − q and ė = q̇_d − q̇ by its gain (k_L + ρ_L²/ε_L)/k̲: the
        // difference carries that rounding divided by h.
        let (_, _, _, rho) = with_rate(&c, &arm, t, &x, qdd);
        let gain = match &c.law {
            Law::Robust(law) => (c.k_l + rho * rho / law.eps_l) * law.inv_k_lower,
            Law::Corrective { model, .. } => (c.k_l + 10.0 * (model.m1 + model.m2)) / model.K1.min(model.K2),
        };
        let noise = f64::EPSILON * gain * (c.alpha * (1.0 + x.q.norm()) + 1.0 + x.qd.norm()) / h;
        assert!(
            (rate - fd).norm() < 2.0 * estimate + 10.0 * noise + 1e-9 * scale,
            "{}: t = {t}: u̇_L = {rate:?}, central difference {fd:?} (± {estimate:e})",
            s.name()
        );
        checked += 1;
    }
    assert!(checked > 100 && skipped < checked / 10, "{checked} states checked, {skipped} skipped");
}

fn qdd_des(c: &Controller<f64>, t: f64) -> V2<f64> {
    c.trajectory.eval(t, |v| v)[2]
}

#[test]
fn robust_u_l_rate_equals_central_difference() {
    check_rate_against_central_difference(&parse(&scenario_text("paper_fig2")));
}

#[test]
fn corrective_u_l_rate_equals_central_difference() {
    check_rate_against_central_difference(&parse(&scenario_text("paper_fig1")));
}

/// With an exact model that knows the disturbance, the controller's q̈̂ is the
/// true q̈, so u̇_L must also match the difference of u_L between the
/// simulated neighbours x(t−dt), x(t+dt).
#[test]
fn corrective_u_l_rate_matches_the_simulated_trajectory() {
    let text =
        edited("paper_fig1", &[("model_scale = 1.5", "model_scale = 1.0"), ("knows_disturbance = false", "knows_disturbance = true")]);
    let s = parse(&text);
    let (c, arm, keep) = run(&s);
    let dt = s.dt();
    for k in (1..keep.x.len() - 1).step_by(1009) {
        let (t, x) = (keep.t[k], keep.x[k]);
        let qdd = link_acceleration(&arm.params, c.friction_smoothing(), x.q, x.qd, x.i, V2::zero());
        let rate = with_rate(&c, &arm, t, &x, qdd).2;
        let fd = (u_l(&c, &arm, keep.t[k + 1], &keep.x[k + 1]) - u_l(&c, &arm, keep.t[k - 1], &keep.x[k - 1])).scale(1.0 / (2.0 * dt));
        assert!((rate - fd).norm() < 1e-5 * (1.0 + rate.norm()), "t = {t}: u̇_L = {rate:?}, trajectory difference {fd:?}");
    }
}

/// Theorem 2.1: exact model, no disturbance, nonzero initial errors:
/// ‖r(t)‖ ≤ √𝔅 e^{−λt/2} at every step.
#[test]
fn theorem_2_1_exponential_bound_holds_at_every_step() {
    let text = edited(
        "paper_fig1",
        &[
            ("model_scale = 1.5", "model_scale = 1.0"),
            ("e0 = [0.0, 0.0]", "e0 = [0.2, -0.3]"),
            ("edot0 = [0.0, 0.0]", "edot0 = [-0.5, 1.0]"),
        ],
    );
    let s = parse(&text);
    let (_, arm, keep) = run(&s);
    let p = &arm.params;
    let th = arm_theory(p, &s.theory_inputs(s.initial_x_norm(&arm), p.K1.min(p.K2)));
    assert_eq!(th.a, 0.0);
    let mut worst: f64 = 0.0;
    for (t, r) in keep.t.iter().zip(&keep.r_norm) {
        let bound = th.b.sqrt() * (-th.lambda * t / 2.0).exp();
        worst = worst.max(r / bound);
    }
    assert!(worst <= 1.0, "‖r‖/(√𝔅 e^(−λt/2)) reached {worst}");
    // Exponential convergence really happened (the bound is not vacuous here).
    assert!(*keep.r_norm.last().unwrap() < 1e-6 * keep.r_norm[0]);
}

/// A robust scenario built so that the bounding condition (47) holds along the
/// whole run: a horizontal arm (g = 0), a slow small trajectory, zero initial
/// errors (the `box` ρ_L grows with ‖ė‖, and a large initial error makes the
/// L u̇_L term of w_E outrun any modest ρ_E), ρ_E above ‖w_E‖. Theorem 3.1
/// must then hold at every step.
fn bounded_robust_scenario() -> Scenario {
    let edits = [&common::BOUNDED_ROBUST_EDITS[..], &[("t_end = 10.0", "t_end = 6.0"), ("t_tail = 5.0", "t_tail = 3.0")]].concat();
    parse(&edited("paper_fig2", &edits))
}

#[test]
fn theorem_3_1_envelope_holds_when_the_bounding_condition_holds() {
    let s = bounded_robust_scenario();
    let (_, arm, keep) = run(&s);
    let ratio_l = keep.ratio_l.iter().cloned().fold(0.0, f64::max);
    let ratio_e = keep.ratio_e.iter().cloned().fold(0.0, f64::max);
    assert!(ratio_l <= 1.0 && ratio_e <= 1.0, "test scenario must satisfy (47): ratio_L {ratio_l}, ratio_E {ratio_e}");
    let th = arm_theory(&arm.params, &s.theory_inputs(s.initial_x_norm(&arm), 0.0));
    let mut worst: f64 = 0.0;
    for (t, r) in keep.t.iter().zip(&keep.r_norm).skip(1) {
        worst = worst.max(r / th.envelope_r(*t));
    }
    assert!(worst <= 1.0, "‖r(t)‖/envelope_r(t) reached {worst}");
    // The single-run path reports the same.
    let single = simulate_single(&s, 100);
    let Outcome::Ok(st) = single.outcome else { panic!("diverged") };
    assert!((st.envelope_ratio_max - worst).abs() <= 1e-12 * worst);
    assert!(st.ratio_e_max <= 1.0 && st.ratio_l_max <= 1.0);
}

/// Classical RK4 converges at order 4: under dt halving the error ratio ≈ 16.
#[test]
fn rk4_converges_at_fourth_order_on_the_closed_loop() {
    let base = edited(
        "paper_fig1",
        &[
            ("model_scale = 1.5", "model_scale = 1.0"),
            ("e0 = [0.0, 0.0]", "e0 = [0.1, -0.1]"),
            ("t_end = 10.0", "t_end = 1.0"),
            ("t_tail = 5.0", "t_tail = 0.5"),
        ],
    );
    let final_state = |dt: f64| {
        let s = parse(&base).with_overrides(Some(dt), None).unwrap();
        let (_, _, keep) = run(&s);
        *keep.x.last().unwrap()
    };
    let dts = [4e-4, 2e-4, 1e-4];
    let xs: Vec<[f64; 6]> = dts.iter().map(|&dt| final_state(dt).to_array()).collect();
    let diff = |a: &[f64; 6], b: &[f64; 6]| a.iter().zip(b).map(|(u, v)| (u - v).powi(2)).sum::<f64>().sqrt();
    let ratio = diff(&xs[0], &xs[1]) / diff(&xs[1], &xs[2]);
    assert!((12.0..20.0).contains(&ratio), "error ratio under dt halving {ratio}, expected ≈ 16");
}

/// The paper's claim (§4): the robust controller outperforms the corrective
/// controller with a +50% model, despite the greater uncertainty.
#[test]
fn robust_controller_tracks_better_than_corrective_on_the_paper_runs() {
    let tail = |name: &str| match simulate_single(&parse(&scenario_text(name)), 1000).outcome {
        Outcome::Ok(st) => st.e_tail_max,
        Outcome::Diverged { step } => panic!("{name} diverged at step {step}"),
    };
    let corrective = tail("paper_fig1");
    let robust = tail("paper_fig2");
    assert!(robust < corrective, "robust tail max ‖e‖ {robust} vs corrective {corrective}");
}

/// The step loop (CPU and kernel) takes the next step's u_E from its
/// monitoring: eq. (45)–(46) on the η and ρ_E of the dual evaluation along
/// the true q̈. That must be bit for bit the robust law evaluated plain,
/// `control`, and the observed tracking that of plain `tracking`, at every
/// state of a trajectory, f64 and f32.
#[test]
fn monitoring_gives_the_robust_control_and_the_tracking_bit_for_bit() {
    use rled::internals::{control, monitor, tracking};
    fn check<T: rled::internals::Real>(c: &Controller<T>, arm: &Arm<T>, t: f64, x: &State<T>) {
        let s = signals_at(arm, t, &c.trajectory.reference(t, |v| v));
        let x = ErrorState::of(x, &s.reference);
        let u = control(c, &s, &x);
        let obs = monitor(c, &arm.params, &s, &x);
        assert_eq!(format!("{:?}", obs.u_e), format!("{u:?}"), "t = {t:?}");
        let tr = tracking(&s.reference, c.alpha, x.e, x.edot);
        assert_eq!(format!("{:?}", obs.tracking), format!("{tr:?}"), "t = {t:?}");
    }
    let s = parse(&scenario_text("paper_fig2"));
    let (c, arm, keep) = run(&s);
    let (c32, arm32) = (c.map(|v| v as f32), arm.map(|v| v as f32));
    let mut checked = 0;
    for k in (0..keep.x.len()).step_by(101) {
        let (t, x) = (keep.t[k], keep.x[k]);
        check(&c, &arm, t, &x);
        let x32 = State { q: x.q.map(|v| v as f32), qd: x.qd.map(|v| v as f32), i: x.i.map(|v| v as f32) };
        check(&c32, &arm32, t, &x32);
        checked += 1;
    }
    assert!(checked > 10, "{checked} states");
}

/// f32, integrated in error coordinates, keeps the digits of the tail
/// statistics: over the full 10 s of `mc_robust_box50`, 16 arms in CPU f32
/// agree with CPU f64 within `rled validate`'s f32 tolerances, and the tail
/// errors to 1e-5 (measured 1.5e-6; with q in the state, f32 was 6.6e-3 off
/// on `e_tail_max` and 5.2e-2 on `edot_tail_max`).
#[test]
fn f32_keeps_the_tail_statistics_of_f64_over_the_full_horizon() {
    use rled::internals::Class;
    use rled::Sampler;
    use rled::{compare, CHECKS};
    use rled::{BatchRunner, CpuRunner};
    use rled::{Precision, STATISTICS};
    let s = parse(&scenario_text("mc_robust_box50"));
    let sampling = s.sampling().cloned().unwrap();
    let sampler = Sampler::new(&s, &sampling, sampling.seed, 16);
    let arms: Vec<_> = (0..16).map(|i| sampler.sample(i)).collect();
    let progress = std::sync::atomic::AtomicU64::new(0);
    let run = |p: Precision| CpuRunner::new(p).run_batch(&s, 0, &arms, &progress).unwrap();
    let cmp = compare(&run(Precision::F64), &run(Precision::F32));
    assert!(cmp.status_mismatches.is_empty());
    let check = CHECKS.iter().find(|c| c.run == "cpu-f32" && c.against == "cpu-f64").unwrap();
    assert!(check.exceeded(&cmp).is_empty(), "beyond rled validate's tolerances: {:?}", check.exceeded(&cmp));
    for (c, stat) in cmp.columns.iter().zip(&STATISTICS) {
        if stat.class == Class::Tail {
            assert!(c.max < 1e-5, "{}: f32 against f64 {:e}", c.column, c.max);
        }
    }
}
