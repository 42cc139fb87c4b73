//! The kernel's pipeline constants (its WGSL `override`s, in
//! `shaders/control.wgsl`); `device` compiles a pipeline for each.

use crate::control::{Law, RhoL};
use crate::montecarlo::sampling::ArmSample;
use crate::scenario::Scenario;

/// The kernel's pipeline constants (its WGSL `override`s): the settings that
/// decide its branches and loop trip counts, fixed when a pipeline is
/// compiled, so that the driver compiles only the code that runs (lavapipe
/// runs both sides of a branch on a uniform run-time value).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Specialization {
    /// The robust law (eq. 45–46), else the corrective one.
    pub robust: bool,
    /// ρ_L in the polynomial form of model.md §5 (else the box form).
    pub rho_l_poly: bool,
    /// The corrective law models the disturbances.
    pub knows_disturbance: bool,
    /// An arm of the batch, or the corrective law's model, has Coulomb friction.
    pub has_coulomb: bool,
    /// ρ_E is the constant ζE0 (ζE1 = ζE2 = 0).
    pub rho_e_constant: bool,
    /// Active harmonics of the disturbances.
    pub n_torque: u32,
    /// Active harmonics of the voltage disturbance T_E (`n_torque`'s twin for T_L).
    pub n_voltage: u32,
}

impl Specialization {
    /// The kernel a batch of a scenario's arms needs.
    pub fn for_batch(scenario: &Scenario, samples: &[ArmSample]) -> Specialization {
        let c = scenario.controller_for(&scenario.single_arm());
        let (robust, rho_l_poly, rho_e_constant) = match &c.law {
            Law::Robust(r) => (true, matches!(r.rho_l, RhoL::Poly(_)), r.rho_e_constant),
            Law::Corrective { .. } => (false, false, false),
        };
        let harmonics = |f: fn(&ArmSample) -> usize| samples.iter().map(f).max().unwrap_or(0) as u32;
        Specialization {
            robust,
            rho_l_poly,
            knows_disturbance: scenario.corrective().is_some_and(|c| c.knows_disturbance),
            has_coulomb: samples.iter().any(|s| scenario.controller_for(&s.arm).coulomb),
            rho_e_constant,
            // Every arm of a sweep carries the same number of harmonics.
            n_torque: harmonics(|s| s.arm.disturbance.torque.harmonics),
            n_voltage: harmonics(|s| s.arm.disturbance.voltage.harmonics),
        }
    }

    /// The values of the kernel's `override`s, by name.
    pub fn constants(&self) -> [(&'static str, f64); 7] {
        [
            ("KIND", self.robust as u32 as f64),
            ("RHO_L_FORM", self.rho_l_poly as u32 as f64),
            ("KNOWS_DISTURBANCE", self.knows_disturbance as u32 as f64),
            ("HAS_COULOMB", self.has_coulomb as u32 as f64),
            ("RHO_E_CONSTANT", self.rho_e_constant as u32 as f64),
            ("N_TORQUE", self.n_torque as f64),
            ("N_VOLTAGE", self.n_voltage as f64),
        ]
    }
}
