//! Batched forward dynamics: one n-link arm at many states, q̈ from (q, q̇,
//! τ), in lane groups on the CPU's SIMD path and rayon threads. It is the
//! peer of Pinocchio's `abaInParallel` (`rled bench --forward-dynamics`,
//! `scripts/pinocchio_peer.py`): the step loop computes the same q̈ inside
//! each RK4 stage.

use crate::numeric::lanes::{self, dispatch_lanes, Lanes};
use crate::numeric::SimdPath;
use crate::plant::chain::{ChainArm, JointVec, MAX_JOINTS};
use rayon::prelude::*;

/// A state of the arm and the joint torques applied in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct JointState {
    pub q: [f64; MAX_JOINTS],
    pub qd: [f64; MAX_JOINTS],
    pub tau: [f64; MAX_JOINTS],
}

/// How q̈ is computed (`ChainArm::forward_dynamics_*`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ForwardDynamics {
    /// The articulated-body algorithm (Featherstone Table 7.1).
    Aba,
    /// M by the CRBA, the RNEA's bias, an LDLᵀ solve.
    Crba,
}

/// q̈ at every state of `states` for `arm`, on `path` (the scalar body
/// where the CPU lacks it), in parallel on the current rayon pool.
pub(crate) fn forward_dynamics_batch(
    path: SimdPath,
    arm: &ChainArm<f64>,
    algorithm: ForwardDynamics,
    states: &[JointState],
) -> Vec<[f64; MAX_JOINTS]> {
    let width = match path.runnable() {
        SimdPath::Avx512 => 8,
        SimdPath::Avx2 => 4,
        SimdPath::Neon => 2,
        SimdPath::Scalar => 1,
    };
    let mut out = vec![[0.0; MAX_JOINTS]; states.len()];
    // Tasks of many groups: a rayon task per group, or the arm's lanes
    // built per group, would cost more than the group's q̈.
    let per_task = width * 64;
    out.par_chunks_mut(per_task).zip(states.par_chunks(per_task)).for_each(|(out, states)| task(path, arm, algorithm, states, out));
    out
}

/// One task: its states in lane groups of the path's width.
fn task(path: SimdPath, arm: &ChainArm<f64>, algorithm: ForwardDynamics, states: &[JointState], out: &mut [[f64; MAX_JOINTS]]) {
    dispatch_lanes!(
        path,
        [lanes::F64x8, lanes::F64x4, lanes::F64x2, f64],
        <> (arm: &ChainArm<f64>, algorithm: ForwardDynamics, states: &[JointState], out: &mut [[f64; MAX_JOINTS]]) -> (),
        task_body
    )
}

#[inline(always)]
fn task_body<L: Lanes>(arm: &ChainArm<f64>, algorithm: ForwardDynamics, states: &[JointState], out: &mut [[f64; MAX_JOINTS]]) {
    let wide: ChainArm<L> = arm.map(L::from_f64);
    for (o, s) in out.chunks_mut(L::WIDTH).zip(states.chunks(L::WIDTH)) {
        group_body(&wide, algorithm, s, o);
    }
}

/// One lane group of `wide`, the arm in every lane: up to its width of states.
#[inline(always)]
fn group_body<L: Lanes>(wide: &ChainArm<L>, algorithm: ForwardDynamics, states: &[JointState], out: &mut [[f64; MAX_JOINTS]]) {
    // Lanes past the states repeat the last one.
    let last = states.len() - 1;
    let column = |get: fn(&JointState) -> &[f64; MAX_JOINTS]| JointVec::<L>::from_fn(|j| L::from_lanes(|i| get(&states[i.min(last)])[j]));
    let (q, qd, tau) = (column(|s| &s.q), column(|s| &s.qd), column(|s| &s.tau));
    let kin = wide.kinematics(&q);
    let qdd = match algorithm {
        ForwardDynamics::Aba => wide.forward_dynamics_aba(&kin, &qd, &tau),
        ForwardDynamics::Crba => wide.forward_dynamics_crba(&kin, &qd, &tau),
    };
    for (i, o) in out.iter_mut().enumerate() {
        for j in 0..wide.n {
            o[j] = qdd[j].lane(i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::chain::{ArmSpec, LinkSpec, MotorSpec};

    /// A 5-joint chain with axes, offsets and inertias in every direction.
    fn chain() -> ArmSpec {
        let n = 5;
        let links = (0..n)
            .map(|i| {
                let f = i as f64;
                let axis = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.6, 0.0, 0.8], [0.0, 0.8, 0.6]][i];
                LinkSpec {
                    joint: format!("joint{i}"),
                    link: format!("link{i}"),
                    rotation: [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
                    translation: [0.1 * f, 0.05, 0.3 - 0.04 * f],
                    axis,
                    mass: 4.0 - 0.6 * f,
                    com: [0.02 * f, -0.01, 0.1],
                    inertia: [[0.05, 0.002, 0.0], [0.002, 0.04, 0.001], [0.0, 0.001, 0.03]],
                    limits: None,
                }
            })
            .collect();
        let motor = MotorSpec {
            resistance: 1.0,
            inductance: 0.005,
            torque_constant: 1.0,
            gear_ratio: 40.0,
            rotor_inertia: 1e-5,
            viscous: 0.0,
            coulomb: 0.0,
        };
        ArmSpec { name: "five".to_string(), links, motors: vec![motor; n], gravity: [0.0, 0.0, -9.81] }
    }

    /// Every SIMD path the CPU has gives the scalar body's q̈ bit for bit,
    /// on a batch whose length is no multiple of a group; the ABA and the
    /// CRBA agree to rounding.
    #[test]
    fn every_path_gives_the_scalar_bits() {
        let arm = ChainArm::from_spec(&chain());
        let states: Vec<JointState> = (0..37)
            .map(|k| {
                let x = |j: usize, s: f64| ((k * 7 + j * 3) as f64 * s).sin();
                JointState {
                    q: std::array::from_fn(|j| 3.0 * x(j, 0.37)),
                    qd: std::array::from_fn(|j| 2.0 * x(j, 0.61)),
                    tau: std::array::from_fn(|j| 50.0 * x(j, 0.83)),
                }
            })
            .collect();
        let scalar = forward_dynamics_batch(SimdPath::Scalar, &arm, ForwardDynamics::Aba, &states);
        for path in [SimdPath::Avx2, SimdPath::Avx512, SimdPath::Neon].into_iter().filter(|p| p.supported()) {
            let wide = forward_dynamics_batch(path, &arm, ForwardDynamics::Aba, &states);
            assert!(wide.iter().flatten().zip(scalar.iter().flatten()).all(|(a, b)| a.to_bits() == b.to_bits()), "{path:?}");
        }
        let crba = forward_dynamics_batch(SimdPath::Scalar, &arm, ForwardDynamics::Crba, &states);
        for (a, c) in scalar.iter().flatten().zip(crba.iter().flatten()) {
            assert!((a - c).abs() <= 1e-9 * (1.0 + c.abs()), "ABA {a} against CRBA {c}");
        }
        assert!(scalar.iter().flatten().any(|a| a.abs() > 1.0), "the batch moves");
    }
}
