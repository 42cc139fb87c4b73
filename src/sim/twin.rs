//! The paper's arm through the n-link path: its controller and arm as a
//! [`Chain`]'s, so that the generic dynamics (Featherstone's RNEA and CRBA)
//! can be run against the closed form on the same runs. The joint vectors
//! are padded with zeros past joint 2, the signals with silent joints, 1/L
//! with ones.

use super::Arm;
use crate::control::{Controller, Law};
use crate::numeric::V2;
use crate::plant::chain::paper::paper_arm_spec;
use crate::plant::chain::{ChainArm, JointVec};
use crate::plant::signal::Sines;
use crate::plant::{ArmParams, Chain, Disturbance, JointSines};

/// A 2-vector as the first two entries of a chain's joint vector.
fn padded(v: V2<f64>, fill: f64) -> JointVec<f64> {
    JointVec::from_fn(|j| match j {
        0 => v.x,
        1 => v.y,
        _ => fill,
    })
}

fn sines_on_chain(s: &JointSines<f64>) -> JointSines<f64, Chain> {
    JointSines { joint: std::array::from_fn(|j| if j < 2 { s.joint[j] } else { Sines::zero() }), harmonics: s.harmonics }
}

fn arm_params_on_chain(p: &ArmParams<f64>) -> ChainArm<f64> {
    ChainArm::from_spec(&paper_arm_spec(p))
}

/// The paper's controller on the chain.
pub fn controller_on_chain(c: &Controller<f64>) -> Controller<f64, Chain> {
    let law = match &c.law {
        Law::Robust(r) => Law::Robust(*r),
        Law::Corrective { model, model_torque_disturbance, model_voltage_disturbance } => Law::Corrective {
            model: arm_params_on_chain(model),
            model_torque_disturbance: sines_on_chain(model_torque_disturbance),
            model_voltage_disturbance: sines_on_chain(model_voltage_disturbance),
        },
    };
    Controller {
        alpha: c.alpha,
        k_l: c.k_l,
        k_e: c.k_e,
        law,
        trajectory: sines_on_chain(&c.trajectory),
        inv_vs: c.inv_vs,
        coulomb: c.coulomb,
        drive: c.drive.map(|d| crate::control::Drive {
            sample_steps: d.sample_steps,
            sample_period: d.sample_period,
            delay_samples: d.delay_samples,
            v_max: d.v_max,
            i_max: d.i_max,
            resistance: padded(d.resistance, 0.0),
            torque_constant: padded(d.torque_constant, 0.0),
            encoder_step: padded(d.encoder_step, 0.0),
            velocity: d.velocity,
            filter_gain: d.filter_gain,
            current_noise: d.current_noise,
            current_step: d.current_step,
            current_range: d.current_range,
        }),
    }
}

/// The paper's arm on the chain.
pub fn arm_on_chain(a: &Arm<f64>) -> Arm<f64, Chain> {
    Arm {
        params: arm_params_on_chain(&a.params),
        disturbance: Disturbance { torque: sines_on_chain(&a.disturbance.torque), voltage: sines_on_chain(&a.disturbance.voltage) },
        e0: padded(a.e0, 0.0),
        edot0: padded(a.edot0, 0.0),
        inv_inductance: padded(a.inv_inductance, 1.0),
        stream: a.stream,
    }
}
