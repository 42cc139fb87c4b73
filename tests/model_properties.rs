//! Properties of the plant model (model.md §1): inertia, Coriolis, gravity
//! against independent computations, and energy conservation under RK4.

mod common;

use common::TestRng;
use nalgebra::{Matrix2, SymmetricEigen};
use rled::internals::rk4;
use rled::internals::{coriolis_matrix, gravity, mass_matrix, mechanical_energy, plant_derivative, potential_energy};
use rled::internals::{M2, V2};
use rled::{ArmParams, State};

fn to_na(m: &M2<f64>) -> Matrix2<f64> {
    Matrix2::new(m.a11, m.a12, m.a21, m.a22)
}

/// Tip positions from forward kinematics (link angles from the horizontal,
/// gravity along −y): the independent description of the arm.
fn tips(p: &ArmParams<f64>, q: V2<f64>) -> [[f64; 2]; 2] {
    let p1 = [p.l1 * q.x.cos(), p.l1 * q.x.sin()];
    let p2 = [p1[0] + p.l2 * (q.x + q.y).cos(), p1[1] + p.l2 * (q.x + q.y).sin()];
    [p1, p2]
}

/// Kinetic energy of the two point masses, tip velocities by central
/// differences of the forward kinematics along q̇.
fn kinetic_energy_fk(p: &ArmParams<f64>, q: V2<f64>, qd: V2<f64>) -> f64 {
    let h = 1e-6;
    let a = tips(p, q + qd.scale(h));
    let b = tips(p, q - qd.scale(h));
    let mut ke = 0.0;
    for (i, m) in [p.m1, p.m2].into_iter().enumerate() {
        let vx = (a[i][0] - b[i][0]) / (2.0 * h);
        let vy = (a[i][1] - b[i][1]) / (2.0 * h);
        ke += 0.5 * m * (vx * vx + vy * vy);
    }
    ke
}

fn random_q(rng: &mut TestRng) -> V2<f64> {
    V2::new(rng.uniform(-3.2, 3.2), rng.uniform(-3.2, 3.2))
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = TestRng(1);
    for _ in 0..2000 {
        let p = rng.params();
        let m = mass_matrix(&p, random_q(&mut rng));
        assert_eq!(m.a12, m.a21);
        let eig = SymmetricEigen::new(to_na(&m)).eigenvalues;
        assert!(eig.min() > 0.0, "M not positive definite: {m:?}, eigenvalues {eig:?}");
        // The closed form used by the theory agrees with nalgebra's solver.
        let (lo, hi) = m.sym_eigenvalues();
        assert!((lo - eig.min()).abs() < 1e-12 * eig.max() && (hi - eig.max()).abs() < 1e-12 * eig.max());
    }
}

#[test]
fn mass_matrix_matches_kinetic_energy_of_forward_kinematics() {
    let mut rng = TestRng(2);
    for _ in 0..300 {
        let p = rng.params();
        let q = random_q(&mut rng);
        let m = mass_matrix(&p, q);
        let e1 = V2::new(1.0, 0.0);
        let e2 = V2::new(0.0, 1.0);
        let m11 = 2.0 * kinetic_energy_fk(&p, q, e1);
        let m22 = 2.0 * kinetic_energy_fk(&p, q, e2);
        let m12 = kinetic_energy_fk(&p, q, e1 + e2) - 0.5 * m11 - 0.5 * m22;
        for (ours, fk) in [(m.a11, m11), (m.a22, m22), (m.a12, m12)] {
            assert!((ours - fk).abs() < 1e-7 * (1.0 + fk.abs()), "M entry {ours} vs forward kinematics {fk}");
        }
    }
}

#[test]
fn gravity_is_the_gradient_of_the_potential_energy() {
    let mut rng = TestRng(3);
    let h = 1e-6;
    for _ in 0..500 {
        let p = rng.params();
        let q = random_q(&mut rng);
        let g = gravity(&p, q);
        // Potential from the forward kinematics, independently of potential_energy.
        let pe = |q: V2<f64>| {
            let t = tips(&p, q);
            p.g * (p.m1 * t[0][1] + p.m2 * t[1][1])
        };
        let d1 = (pe(q + V2::new(h, 0.0)) - pe(q - V2::new(h, 0.0))) / (2.0 * h);
        let d2 = (pe(q + V2::new(0.0, h)) - pe(q - V2::new(0.0, h))) / (2.0 * h);
        assert!((g.x - d1).abs() < 1e-6 && (g.y - d2).abs() < 1e-6, "G = {g:?}, ∇PE = ({d1}, {d2})");
        assert!((potential_energy(&p, q) - pe(q)).abs() < 1e-12 * (1.0 + pe(q).abs()));
    }
}

#[test]
fn mdot_minus_two_vm_is_skew_symmetric() {
    let mut rng = TestRng(4);
    let h = 1e-6;
    for _ in 0..500 {
        let p = rng.params();
        let q = random_q(&mut rng);
        let qd = V2::new(rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0));
        let mp = to_na(&mass_matrix(&p, q + qd.scale(h)));
        let mm = to_na(&mass_matrix(&p, q - qd.scale(h)));
        let mdot = (mp - mm) / (2.0 * h);
        let n = mdot - 2.0 * to_na(&coriolis_matrix(&p, q, qd));
        let sym = n + n.transpose();
        assert!(sym.abs().max() < 1e-6 * (1.0 + n.abs().max()), "Ṁ − 2Vm not skew: {n}");
    }
}

#[test]
fn coriolis_vector_matches_christoffel_symbols_of_m() {
    let mut rng = TestRng(5);
    let h = 1e-6;
    for _ in 0..300 {
        let p = rng.params();
        let q = random_q(&mut rng);
        let qd = V2::new(rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0));
        // ∂M/∂q_k by central differences.
        let dm = |k: usize| {
            let dq = if k == 0 { V2::new(h, 0.0) } else { V2::new(0.0, h) };
            (to_na(&mass_matrix(&p, q + dq)) - to_na(&mass_matrix(&p, q - dq))) / (2.0 * h)
        };
        let dms = [dm(0), dm(1)];
        let v = [qd.x, qd.y];
        let mut c = [0.0; 2];
        for (i, ci) in c.iter_mut().enumerate() {
            for j in 0..2 {
                for k in 0..2 {
                    let gamma = 0.5 * (dms[k][(i, j)] + dms[j][(i, k)] - dms[i][(j, k)]);
                    *ci += gamma * v[j] * v[k];
                }
            }
        }
        let ours = coriolis_matrix(&p, q, qd).mul_vec(qd);
        assert!(
            (ours.x - c[0]).abs() < 1e-6 * (1.0 + c[0].abs()) && (ours.y - c[1]).abs() < 1e-6 * (1.0 + c[1].abs()),
            "Vm q̇ = {ours:?}, Christoffel {c:?}"
        );
    }
}

/// The free arm: no motor torque (K = 0), no friction, no disturbance.
fn free_arm() -> ArmParams<f64> {
    ArmParams { fd1: 0.0, fd2: 0.0, fs1: 0.0, fs2: 0.0, K1: 0.0, K2: 0.0, ..ArmParams::paper_nominal() }
}

fn free_energy_drift(dt: f64) -> f64 {
    let p = free_arm();
    let f =
        |_t: f64, x: &State<f64>| plant_derivative(&p, Some(20.0), V2::new(1.0 / p.L1, 1.0 / p.L2), x, V2::zero(), V2::zero(), V2::zero());
    let mut x = State { q: V2::new(0.3, -0.5), qd: V2::new(1.0, -0.5), i: V2::zero() };
    let e0 = mechanical_energy(&p, &x);
    let steps = (10.0 / dt).round() as u64;
    let mut worst: f64 = 0.0;
    for k in 0..steps {
        let t = k as f64 * dt;
        x = rk4(&x, t, dt, f(t, &x), &f);
        worst = worst.max((mechanical_energy(&p, &x) - e0).abs());
    }
    worst / e0.abs().max(1.0)
}

#[test]
fn free_arm_conserves_energy_under_rk4() {
    // Scale of the energy: |E0| ≈ 10 J. RK4's global error is O(dt⁴).
    let drift = free_energy_drift(1e-3);
    assert!(drift < 1e-8, "relative energy drift {drift:e} over 10 s at dt = 1e-3");
    // And the drift shrinks with dt at about fourth order.
    let coarse = free_energy_drift(4e-3);
    assert!(coarse / drift > 50.0, "drift {coarse:e} at 4e-3 vs {drift:e} at 1e-3: not ~4th order");
}
