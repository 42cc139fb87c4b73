//! The scenario file as TOML says it, before validation: every table and
//! key of `docs/scenarios.md`, unknown keys refused. Arrays are read as
//! lists and their lengths checked in `validate` (serde reads a fixed-size
//! array from a longer list and silently drops the rest).

use crate::plant::ArmParams;
use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScenario {
    pub name: String,
    pub description: Option<String>,
    pub plant: RawPlant,
    pub design_box: RawBox,
    pub controller: RawController,
    pub trajectory: RawSignal,
    pub disturbance: Option<RawDisturbance>,
    pub initial: Option<RawInitial>,
    pub integration: RawIntegration,
    pub sampling: Option<RawSampling>,
    pub design: Option<RawDesign>,
    pub drive: Option<super::drive::RawDrive>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPlant {
    pub v_s: Option<f64>,
    pub nominal: RawParams,
    #[serde(rename = "true")]
    pub true_params: Option<RawPartialParams>,
}

macro_rules! define_raw_params {
    ($($name:ident: $unit:literal, $sign:ident, $scale:ident, $doc:literal;)*) => {
        /// `[plant.nominal]`: every parameter of the table, each required.
        #[allow(non_snake_case)]
        #[derive(Deserialize, Debug, Clone)]
        #[serde(deny_unknown_fields)]
        pub(super) struct RawParams {
            $(pub $name: f64,)*
        }

        impl RawParams {
            /// The values as read, to be checked by `validate`.
            pub fn to_params(&self) -> ArmParams<f64> {
                ArmParams { $($name: self.$name),* }
            }
        }
    };
}
crate::plant::model::arm_parameters!(define_raw_params);

/// A table of some parameters by name (validated against `PARAM_NAMES`).
pub(super) type RawPartialParams = BTreeMap<String, f64>;

/// Ranges by parameter name.
pub(super) type RawRanges = BTreeMap<String, Vec<f64>>;

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBox {
    pub scale: Option<Vec<f64>>,
    pub ranges: Option<RawRanges>,
    pub disturbance_scale: Option<f64>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawController {
    pub kind: String,
    pub alpha: f64,
    pub k_l: f64,
    pub k_e: f64,
    pub robust: Option<RawRobust>,
    pub corrective: Option<RawCorrective>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRobust {
    pub eps_l: f64,
    pub eps_e: f64,
    pub rho_l: RawRho,
    pub rho_e: RawRho,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRho {
    pub form: String,
    pub zeta: Option<Vec<f64>>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCorrective {
    pub model_scale: Option<f64>,
    pub model: Option<RawPartialParams>,
    pub knows_disturbance: Option<bool>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawHarmonic {
    pub amp: f64,
    pub freq: f64,
    pub phase: Option<f64>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSignal {
    pub bias: Option<Vec<f64>>,
    pub joint1: Vec<RawHarmonic>,
    pub joint2: Vec<RawHarmonic>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawDisturbance {
    pub torque: Option<RawSignal>,
    pub voltage: Option<RawSignal>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawInitial {
    pub e0: Option<Vec<f64>>,
    pub edot0: Option<Vec<f64>>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawIntegration {
    pub dt: f64,
    pub t_end: f64,
    pub t_tail: Option<f64>,
    pub divergence_limit: Option<f64>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSampling {
    pub arms: Option<u64>,
    pub seed: Option<u64>,
    pub method: Option<String>,
    pub scale: Option<Vec<f64>>,
    pub ranges: Option<RawRanges>,
    pub torque: Option<RawSignalRanges>,
    pub voltage: Option<RawSignalRanges>,
    pub initial: Option<RawInitialRanges>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSignalRanges {
    pub harmonics: u64,
    pub amp: Vec<f64>,
    pub freq: Vec<f64>,
    pub phase: Option<Vec<f64>>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawInitialRanges {
    pub e0: Option<Vec<f64>>,
    pub edot0: Option<Vec<f64>>,
}

/// `[design]`: values of design parameters by name, and how to combine them
/// (every other key is a parameter name, checked in `validate`).
#[derive(Deserialize, Debug, Clone)]
pub(super) struct RawDesign {
    pub grid: Option<String>,
    /// `[design.range]`: the `range.<name>` axes, by parameter name.
    pub range: Option<BTreeMap<String, Vec<f64>>>,
    #[serde(flatten)]
    pub values: BTreeMap<String, Vec<f64>>,
}
