//! A scenario and its sampled arms as the kernel's inputs, computed in f64
//! (the f32 kernel's are these rounded, by [`super::layout::KernelLayout`]).

use super::layout::{GpuArmF64, GpuConfigF64, ENTRY_REFERENCE, ENTRY_SHIFTS, REFERENCE_LEN, SIGNAL_LEN, STEP_ENTRY_LEN};
use super::GpuError;
use crate::control::theory::Theory;
use crate::control::{Controller, Law, RhoL};
use crate::montecarlo::sampling::ArmSample;
use crate::plant::{ArmKind, JointSines, Reference, MAX_HARMONICS};
use crate::scenario::Scenario;
use crate::sim::Integration;

/// A batch of a sweep: the arms of one design, and where they are in it.
pub(crate) struct Batch<'a> {
    pub scenario: &'a Scenario,
    /// The design of a design sweep (0 in a plain sweep).
    pub design: u32,
    /// The batch's number, for error messages.
    pub index: usize,
    pub samples: &'a [ArmSample],
    pub theories: &'a [Option<Theory>],
}

impl Batch<'_> {
    /// A failure of this batch, naming its arms.
    pub(crate) fn fail(&self, reason: String) -> GpuError {
        GpuError::Batch {
            batch: self.index,
            first: self.samples.first().map_or(0, |s| s.index),
            end: self.samples.last().map_or(0, |s| s.index + 1),
            reason,
        }
    }
}

/// Kernel settings of a scenario, for the batch under `design`.
pub(crate) fn kernel_config(scenario: &Scenario, design: u32) -> GpuConfigF64 {
    // The controller's arm-independent part (the corrective law's disturbance
    // model is per arm and read from the arm's own disturbance in the kernel).
    let c = scenario.controller_for(&scenario.single_arm());
    let mut cfg = controller_config(&c, &scenario.integration(), design);
    if let Law::Corrective { model, .. } = &c.law {
        cfg.model[..15].copy_from_slice(&model.to_array());
    }
    cfg
}

/// The settings of a controller on `integ` that both kernels read: the
/// gains and the robust law's constants (the corrective law's model, which
/// only the paper arm's kernel reads, left zero).
pub(crate) fn controller_config<K: ArmKind>(c: &Controller<f64, K>, integ: &Integration, design: u32) -> GpuConfigF64 {
    let mut cfg = GpuConfigF64 {
        n_arms: 0,
        step_begin: 0,
        step_count: 0,
        steps_total: integ.steps as u32,
        tail_start: integ.tail_start as u32,
        design,
        anchor_time: 0.0,
        dt: integ.dt,
        divergence_limit: integ.divergence_limit,
        alpha: c.alpha,
        k_l: c.k_l,
        k_e: c.k_e,
        inv_vs: c.inv_vs,
        inv_k_lower: 1.0,
        eps_l: 1.0,
        eps_e: 1.0,
        unit: 1.0,
        rho_l: [0.0; 6],
        rho_e: [0.0; 3],
        model: [0.0; 16],
    };
    if let Law::Robust(r) = &c.law {
        cfg.inv_k_lower = r.inv_k_lower;
        cfg.eps_l = r.eps_l;
        cfg.eps_e = r.eps_e;
        match r.rho_l {
            RhoL::Box(b) => cfg.rho_l = [b.m_bar, b.c_bar, b.g_bar, b.f_bar, b.fs_bar, b.tl_bar],
            RhoL::Poly(z) => cfg.rho_l[..3].copy_from_slice(&z),
        }
        cfg.rho_e = r.rho_e;
    }
    cfg
}

/// A reference in the step table's order (WGSL `Reference`).
fn flat_reference(r: &Reference<f64>) -> [f64; REFERENCE_LEN] {
    [
        r.q.x,
        r.q.y,
        r.qd.x,
        r.qd.y,
        r.qdd.x,
        r.qdd.y,
        r.qddd.x,
        r.qddd.y,
        r.sin_q.x,
        r.sin_q.y,
        r.cos_q.x,
        r.cos_q.y,
        r.qdd_norm,
        r.qdd_norm_rate,
    ]
}

/// The kernel's step table for steps `begin` … `begin + count` (one entry per
/// step and one more, whose start is the last step's end; layout at
/// [`STEP_ENTRY_LEN`]): what every arm shares, computed once per dispatch in
/// f64 at the times and with the functions of the CPU's step loop.
pub(crate) fn step_table(trajectory: &JointSines<f64>, integ: &Integration, begin: u64, count: u64) -> Vec<[f64; STEP_ENTRY_LEN]> {
    let reference = |t: f64| trajectory.reference(t, |v| v);
    (begin..=begin + count)
        .map(|k| {
            let [t0, t_mid, t_end] = integ.stage_times(k);
            let (start, mid, end) = (reference(t0), reference(t_mid), reference(t_end));
            let shifts = crate::sim::rk4::StageShifts::new(&start, &mid, &end, integ.dt);
            let mut entry = [0.0; STEP_ENTRY_LEN];
            entry[0] = t0;
            entry[1] = t_mid;
            entry[ENTRY_REFERENCE..ENTRY_REFERENCE + REFERENCE_LEN].copy_from_slice(&flat_reference(&start));
            entry[ENTRY_REFERENCE + REFERENCE_LEN..ENTRY_SHIFTS].copy_from_slice(&flat_reference(&mid));
            for (j, v) in shifts.e.iter().chain(&shifts.edot).enumerate() {
                entry[ENTRY_SHIFTS + 2 * j] = v.x;
                entry[ENTRY_SHIFTS + 2 * j + 1] = v.y;
            }
            entry
        })
        .collect()
}

/// [bias_1, bias_2, then per joint and harmonic: amp, freq, phase].
pub(crate) fn signal_array(s: &JointSines<f64>) -> [f64; SIGNAL_LEN] {
    let mut a = [0.0; SIGNAL_LEN];
    a[0] = s.joint[0].bias;
    a[1] = s.joint[1].bias;
    for (j, sines) in s.joint.iter().enumerate() {
        for h in 0..MAX_HARMONICS {
            let base = 2 + (j * MAX_HARMONICS + h) * 3;
            a[base] = sines.amp[h];
            a[base + 1] = sines.freq[h];
            a[base + 2] = sines.phase[h];
        }
    }
    a
}

/// One arm's kernel input.
pub(crate) fn kernel_arm(sample: &ArmSample, theory: Option<&Theory>) -> GpuArmF64 {
    let a = &sample.arm;
    let mut params = [0.0; 16];
    params[..15].copy_from_slice(&a.params.to_array());
    GpuArmF64 {
        params,
        torque: signal_array(&a.disturbance.torque),
        voltage: signal_array(&a.disturbance.voltage),
        init: [a.e0.x, a.e0.y, a.edot0.x, a.edot0.y],
        theory: theory.map_or([0.0; 6], |t| [t.a, t.b, t.lambda, t.v_ult_pred, t.lambda2 / t.lambda1, 0.0]),
    }
}
