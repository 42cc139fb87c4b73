//! Scenarios of an n-link arm (`[arm]` in place of `[plant]`,
//! `docs/scenarios.md` "n-link arms"): the arm from a built-in name or a
//! URDF file with its motor table, its design box and true arm as scales of
//! the nominal values of the parameter table of `plant::chain::params`, and
//! per-joint signals and initial errors. Validated once into a
//! [`ChainScenario`], as the paper arm's scenarios are into a `Scenario`.

use super::arm::{arm_from_texts, builtin, builtin_names, motors_beside, ArmError, DEFAULT_GRAVITY};
use super::keys::*;
use super::override_horizon;
use super::raw::{RawController, RawHarmonic, RawInitial, RawInitialRanges, RawIntegration, RawSignalRanges};
use super::validate::{
    arm_count, check_integration_values, initial_ranges, name_problem, robust_from_raw, sampling_method, signal_ranges, toml_location,
    Checker, MAX_SCENARIO_BYTES,
};
use super::{ControllerKind, RobustSpec, SamplingMethod, ScenarioError, SignalRanges};
use crate::control::theory::{chain_arm_theory, theory_from_bounds, Extremes, Theory, TheoryInputs};
use crate::control::{Controller, Law, RhoLBox};
use crate::plant::chain::bounds::{point_boxes, theory_bounds, BoundMethod, ChainBounds};
use crate::plant::chain::params::{joint_boxes, nominal_chain_values, spec_with, ChainValues, CHAIN_PARAMS, N_CHAIN_PARAMS};
use crate::plant::chain::{ArmSpec, ChainArm, JointVec, MAX_JOINTS};
use crate::plant::signal::Sines;
use crate::plant::{Chain, Disturbance, JointSines, MAX_HARMONICS};
use crate::sim::{Arm, Integration};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The largest scale of a nominal value a box or a true arm may take.
const MAX_SCALE: f64 = 1000.0;

/// Ranges of every parameter of every joint, absolute: `[joint][row]`.
pub(crate) type ChainRanges = Vec<[[f64; 2]; N_CHAIN_PARAMS]>;

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawChainScenario {
    name: String,
    description: Option<String>,
    arm: RawArm,
    controller: RawController,
    trajectory: BTreeMap<String, toml::Value>,
    disturbance: Option<RawChainDisturbance>,
    initial: Option<RawInitial>,
    integration: RawIntegration,
    sampling: Option<RawChainSampling>,
    drive: Option<super::drive::RawDrive>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawArm {
    builtin: Option<String>,
    urdf: Option<String>,
    motors: Option<String>,
    gravity: Option<Vec<f64>>,
    v_s: Option<f64>,
    #[serde(rename = "box")]
    design_box: Option<BTreeMap<String, toml::Value>>,
    #[serde(rename = "true")]
    true_arm: Option<BTreeMap<String, toml::Value>>,
    disturbance_scale: Option<f64>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawChainDisturbance {
    torque: Option<BTreeMap<String, toml::Value>>,
    voltage: Option<BTreeMap<String, toml::Value>>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawChainSampling {
    arms: Option<u64>,
    seed: Option<u64>,
    method: Option<String>,
    #[serde(rename = "box")]
    sampled_box: Option<BTreeMap<String, toml::Value>>,
    torque: Option<RawSignalRanges>,
    voltage: Option<RawSignalRanges>,
    initial: Option<RawInitialRanges>,
}

/// The controller of an n-link scenario.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum ChainLaw {
    Robust(RobustSpec),
    /// The exact-model law with the controller's model of the arm.
    Corrective {
        model: ArmSpec,
        knows_disturbance: bool,
    },
}

/// The Monte Carlo part of an n-link scenario.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ChainSampling {
    pub arms: u64,
    pub seed: u64,
    pub method: SamplingMethod,
    /// The sampled ranges (`[sampling.box]`, else the design box).
    pub ranges: ChainRanges,
    pub torque: Option<SignalRanges>,
    pub voltage: Option<SignalRanges>,
    pub e0: Option<[f64; 2]>,
    pub edot0: Option<[f64; 2]>,
}

impl ChainSampling {
    /// The (joint, parameter row) of every sampled range that is not a
    /// single value, joint by joint, in `CHAIN_PARAMS` order.
    pub(crate) fn varied(&self) -> Vec<(usize, usize)> {
        let rows = self.ranges.iter().enumerate();
        rows.flat_map(|(j, r)| r.iter().enumerate().filter(|(_, r)| r[0] < r[1]).map(move |(i, _)| (j, i))).collect()
    }

    /// Number of vertices of the box of the varied values (`corners`),
    /// saturated.
    pub(crate) fn corner_count(&self) -> u64 {
        1u64.checked_shl(self.varied().len() as u32).unwrap_or(u64::MAX)
    }

    /// The default arm count: the scenario's, or for `corners` every vertex.
    pub(crate) fn default_arms(&self) -> u64 {
        if self.method == SamplingMethod::Corners {
            self.corner_count()
        } else {
            self.arms
        }
    }
}

/// The most values `corners` enumerates the vertices of: 2^40 arms, a
/// sweep's largest.
const MAX_CORNER_VALUES: usize = 40;

/// The texts of the URDF and motor table a scenario's `[arm]` names: a
/// results file's run record carries them, so that the arm it ran can be
/// rebuilt from the file alone (`rled report`, `rled verify`, `simulate
/// --from`), wherever the files have gone since.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ArmFiles {
    pub urdf: String,
    pub motors: String,
    /// Where they were read, as absolute paths (not part of the record:
    /// they say where a scenario written from this one finds the files).
    #[serde(skip)]
    pub paths: Option<(PathBuf, PathBuf)>,
}

/// Two records of the files are the same when their texts are.
impl PartialEq for ArmFiles {
    fn eq(&self, other: &ArmFiles) -> bool {
        self.urdf == other.urdf && self.motors == other.motors
    }
}

/// Where an `[arm]`'s URDF and motor table are read from.
#[derive(Clone, Copy)]
enum ArmFileSource<'a> {
    /// From files; a relative path starts in this folder (None: the
    /// working directory).
    Folder(Option<&'a Path>),
    /// The texts a run record carries.
    Recorded(&'a ArmFiles),
}

/// A validated n-link scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainScenario {
    name: String,
    description: String,
    source_text: String,
    /// What `[arm]` named: a built-in's name or the URDF's path.
    arm_source: String,
    /// The URDF and motor table read (None: a built-in arm).
    arm_files: Option<ArmFiles>,
    nominal: ArmSpec,
    true_values: ChainValues,
    design_ranges: ChainRanges,
    /// The bounds of Theorem 3.1 and ρ_L over the design box.
    design_bounds: ChainBounds,
    disturbance_scale: f64,
    v_s: f64,
    alpha: f64,
    k_l: f64,
    k_e: f64,
    law: ChainLaw,
    trajectory: JointSines<f64, Chain>,
    disturbance: Disturbance<f64, Chain>,
    e0: Vec<f64>,
    edot0: Vec<f64>,
    dt: f64,
    t_end: f64,
    t_tail: f64,
    divergence_limit: f64,
    sampling: Option<ChainSampling>,
    /// The drive between law and motor (`[drive]`, model.md §14).
    drive: Option<super::DriveSpec>,
}

impl ChainScenario {
    /// Reads and validates an n-link scenario file; its URDF and motor
    /// table are found relative to the file's folder.
    pub fn load(path: &Path) -> Result<ChainScenario, ScenarioError> {
        let text = super::read_scenario_text(path)?;
        Self::parse(&text, &path.display().to_string(), path.parent())
    }

    /// Parses and validates n-link scenario text; `file` names it in errors,
    /// `folder` is where a relative `urdf` or `motors` path starts (None:
    /// the working directory).
    pub fn parse(text: &str, file: &str, folder: Option<&Path>) -> Result<ChainScenario, ScenarioError> {
        Self::parse_from(text, file, ArmFileSource::Folder(folder))
    }

    /// Parses the scenario a run record holds, its URDF and motor table
    /// from the record's `files` (None: a built-in arm) rather than from disk.
    pub fn parse_recorded(text: &str, file: &str, files: Option<&ArmFiles>) -> Result<ChainScenario, ScenarioError> {
        match files {
            Some(f) => Self::parse_from(text, file, ArmFileSource::Recorded(f)),
            // No file is read for a built-in arm; a URDF arm without its
            // files is refused by arm_from_raw's read.
            None => {
                Self::parse_from(text, file, ArmFileSource::Recorded(&ArmFiles { urdf: String::new(), motors: String::new(), paths: None }))
            }
        }
    }

    fn parse_from(text: &str, file: &str, source: ArmFileSource) -> Result<ChainScenario, ScenarioError> {
        let ck = Checker { file };
        if text.len() > MAX_SCENARIO_BYTES {
            return Err(ck.err("(file)", format!("is {} bytes; a scenario may have at most {MAX_SCENARIO_BYTES}", text.len())));
        }
        let raw: RawChainScenario = toml::from_str(text).map_err(|e| {
            let at = e.span().map(|span| toml_location(text, span.start)).unwrap_or_else(|| "(document)".into());
            ck.err(&at, e.message().to_string())
        })?;
        let mut s = from_raw(&ck, raw, source)?;
        s.source_text = text.to_string();
        Ok(s)
    }

    /// The scenario's name; it names the output folder `results/<name>/`.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Free text, copied into results metadata.
    pub fn description(&self) -> &str {
        &self.description
    }
    /// The file's text, recorded in results metadata.
    pub fn source_text(&self) -> &str {
        &self.source_text
    }
    /// What `[arm]` named: a built-in's name or the URDF's path.
    pub fn arm_source(&self) -> &str {
        &self.arm_source
    }
    /// The texts of the URDF and motor table read (None: a built-in arm).
    pub fn arm_files(&self) -> Option<&ArmFiles> {
        self.arm_files.as_ref()
    }
    /// The nominal arm, as read.
    pub fn nominal(&self) -> &ArmSpec {
        &self.nominal
    }
    /// The joint count n.
    pub fn joints(&self) -> usize {
        self.nominal.links.len()
    }
    pub(crate) fn sampling(&self) -> Option<&ChainSampling> {
        self.sampling.as_ref()
    }
    pub(crate) fn disturbance(&self) -> &Disturbance<f64, Chain> {
        &self.disturbance
    }
    pub(crate) fn e0(&self) -> &[f64] {
        &self.e0
    }
    pub(crate) fn edot0(&self) -> &[f64] {
        &self.edot0
    }
    /// RK4 step size dt \[s\].
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Horizon T \[s\].
    pub fn t_end(&self) -> f64 {
        self.t_end
    }
    /// Start of the tail window \[s\].
    pub fn t_tail(&self) -> f64 {
        self.t_tail
    }

    /// Which controller the law is.
    pub fn kind(&self) -> ControllerKind {
        match self.law {
            ChainLaw::Robust(_) => ControllerKind::Robust,
            ChainLaw::Corrective { .. } => ControllerKind::Corrective,
        }
    }

    /// The fixed-step integration of dt, T, t_tail and the divergence threshold.
    pub fn integration(&self) -> Integration {
        Integration::new(self.dt, self.t_end, self.t_tail, self.divergence_limit)
    }

    /// Applies command-line overrides of dt and T (the tail keeps its share
    /// of the horizon) and re-validates.
    pub fn with_overrides(mut self, dt: Option<f64>, t_end: Option<f64>) -> Result<ChainScenario, ScenarioError> {
        override_horizon([&mut self.dt, &mut self.t_end, &mut self.t_tail], dt, t_end);
        let name = format!("scenario {} (command-line overrides)", self.name);
        let ck = Checker { file: &name };
        check_integration_values(&ck, self.dt, self.t_end, &mut self.t_tail, self.divergence_limit, false)?;
        if let Some(d) = &self.drive {
            super::validate::check_drive(&ck, d, self.dt, self.t_end)?;
        }
        Ok(self)
    }

    /// The drive (`[drive]`), if any.
    pub fn drive(&self) -> Option<&super::DriveSpec> {
        self.drive.as_ref()
    }

    /// The true arm of the single run.
    pub fn true_spec(&self) -> ArmSpec {
        spec_with(&self.nominal, &self.true_values)
    }

    /// The arm the step loop runs, for the arm `spec` with these
    /// disturbances and initial errors (1/L computed here).
    pub(crate) fn arm_for(&self, spec: &ArmSpec, disturbance: Disturbance<f64, Chain>, e0: &[f64], edot0: &[f64]) -> Arm<f64, Chain> {
        let params = ChainArm::from_spec(spec);
        let entry = |v: &[f64], j: usize| v.get(j).copied().unwrap_or(0.0);
        Arm {
            params,
            disturbance,
            e0: JointVec::from_fn(|j| entry(e0, j)),
            edot0: JointVec::from_fn(|j| entry(edot0, j)),
            inv_inductance: JointVec::from_fn(|j| 1.0 / params.motors.inductance[j]),
            stream: (0, 0),
        }
    }

    /// The scenario's single arm.
    pub(crate) fn single_arm(&self) -> (ArmSpec, Arm<f64, Chain>) {
        let spec = self.true_spec();
        let mut arm = self.arm_for(&spec, self.disturbance, &self.e0, &self.edot0);
        arm.stream = self.drive.as_ref().and_then(|d| d.noise_stream).unwrap_or((0, 0));
        (spec, arm)
    }

    /// k̲: the smallest lower bound of the torque constants in the box.
    pub fn k_lower(&self) -> f64 {
        self.design_ranges.iter().map(|r| r[crate::plant::chain::params::row::TORQUE_CONSTANT][0]).fold(f64::INFINITY, f64::min)
    }

    /// ε = ε_L + ε_E, 0 for the corrective controller.
    pub fn eps(&self) -> f64 {
        match &self.law {
            ChainLaw::Robust(r) => r.eps_l + r.eps_e,
            ChainLaw::Corrective { .. } => 0.0,
        }
    }

    /// The largest torque-disturbance amplitude the designer allows for,
    /// per joint: the sampling range's top in a sweep, else the scenario's
    /// amplitudes times `disturbance_scale`.
    fn torque_amplitude_bound(&self) -> Vec<f64> {
        match self.sampling.as_ref().and_then(|s| s.torque) {
            Some(r) => vec![r.harmonics as f64 * r.amp[0].abs().max(r.amp[1].abs()); self.joints()],
            None => (0..self.joints()).map(|j| self.disturbance_scale * self.disturbance.torque.joint[j].amplitude_sum()).collect(),
        }
    }

    /// The constants of ρ_L's `box` form (model.md §5), from the bounds of
    /// the design box (docs/theory.md, "The arm constants of an n-link arm").
    pub(crate) fn rho_l_box(&self) -> RhoLBox<f64> {
        use crate::plant::chain::params::row;
        let top = |i: usize| self.design_ranges.iter().map(move |r| r[i][1]);
        let norm = |v: &mut dyn Iterator<Item = f64>| v.map(|x| x * x).sum::<f64>().sqrt();
        let b = &self.design_bounds;
        RhoLBox {
            m_bar: b.m2,
            c_bar: b.c_bar,
            g_bar: b.g_bar,
            f_bar: top(row::VISCOUS).fold(0.0, f64::max),
            fs_bar: norm(&mut top(row::COULOMB)),
            tl_bar: norm(&mut self.torque_amplitude_bound().into_iter()),
        }
    }

    /// The controller as it runs on `arm`.
    pub(crate) fn controller_for(&self, arm: &Arm<f64, Chain>) -> Controller<f64, Chain> {
        let law = match &self.law {
            ChainLaw::Robust(r) => Law::Robust(r.law(self.k_lower(), self.rho_l_box())),
            ChainLaw::Corrective { model, knows_disturbance } => {
                let zero = JointSines::zero();
                Law::Corrective {
                    model: ChainArm::from_spec(model),
                    model_torque_disturbance: if *knows_disturbance { arm.disturbance.torque } else { zero },
                    model_voltage_disturbance: if *knows_disturbance { arm.disturbance.voltage } else { zero },
                }
            }
        };
        let has_coulomb = |a: &ChainArm<f64>| (0..a.n).any(|j| a.motors.coulomb[j] != 0.0);
        let coulomb = has_coulomb(&arm.params) || matches!(&law, Law::Corrective { model, .. } if has_coulomb(model));
        let drive = self.drive.as_ref().map(|d| {
            let nominal = ChainArm::from_spec(&self.nominal);
            let gear = JointVec::from_fn(|j| self.nominal.motors.get(j).map_or(1.0, |m| m.gear_ratio));
            use crate::plant::ArmModel;
            d.build::<Chain>(self.dt, nominal.resistance(), nominal.torque_constant(), gear)
        });
        Controller {
            alpha: self.alpha,
            k_l: self.k_l,
            k_e: self.k_e,
            law,
            trajectory: self.trajectory,
            inv_vs: 1.0 / self.v_s,
            coulomb,
            drive,
        }
    }

    /// ‖x(0)‖ = ‖ė0 + αe0‖ (η(0) = 0 by construction).
    pub(crate) fn initial_x_norm(&self, arm: &Arm<f64, Chain>) -> f64 {
        (0..self.joints()).map(|j| (arm.edot0[j] + self.alpha * arm.e0[j]).powi(2)).sum::<f64>().sqrt()
    }

    /// The theorem of an arm `spec` of this scenario with ‖x(0)‖ =
    /// `x0_norm`: Theorem 3.1 for the robust controller; Theorem 2.1 (ε =
    /// 0, k̲ = the arm's smallest K so that λ3 = min(k_L, k_E), eq. 29) for
    /// the corrective one, where its model is the arm's exactly.
    pub(crate) fn theorem(&self, spec: &ArmSpec, x0_norm: f64) -> ArmTheorem {
        let bounds = theory_bounds(spec, &point_boxes(spec));
        let k_min = spec.motors.iter().map(|m| m.torque_constant).fold(f64::INFINITY, f64::min);
        let (k_lower, eps) = match self.kind() {
            ControllerKind::Robust => (self.k_lower(), self.eps()),
            ControllerKind::Corrective => (k_min, 0.0),
        };
        let inputs = TheoryInputs { alpha: self.alpha, k_l: self.k_l, k_e: self.k_e, k_lower, eps, x0_norm };
        let theory = (bounds.m1 > 0.0).then(|| chain_arm_theory(bounds.m1, bounds.m2, &spec.motors, &inputs));
        ArmTheorem { bounds, theory }
    }

    /// The designer's prediction from the design box (robust only), for
    /// zero initial errors; None where the box's m1 bound is degenerate.
    pub(crate) fn box_theory(&self) -> Option<Theory> {
        use crate::plant::chain::params::row;
        if self.kind() != ControllerKind::Robust || self.design_bounds.m1 <= 0.0 {
            return None;
        }
        let inductance = self.design_ranges.iter().map(|r| r[row::INDUCTANCE]);
        let l_min = inductance.clone().map(|r| r[0]).fold(f64::INFINITY, f64::min);
        let l_max = inductance.map(|r| r[1]).fold(0.0, f64::max);
        let b = &self.design_bounds;
        let inputs =
            TheoryInputs { alpha: self.alpha, k_l: self.k_l, k_e: self.k_e, k_lower: self.k_lower(), eps: self.eps(), x0_norm: 0.0 };
        Some(theory_from_bounds(&Extremes { joints: self.joints(), m1: b.m1, m2: b.m2, l_min, l_max }, self.k_l.min(self.k_e), &inputs))
    }

    /// Whether the controller's model is arm `spec` exactly, disturbances
    /// included (Theorem 2.1's hypothesis): the corrective law with its
    /// model equal to the arm, and no disturbance it does not know.
    pub(crate) fn exact_model(&self, spec: &ArmSpec, disturbance: &Disturbance<f64, Chain>) -> bool {
        match &self.law {
            ChainLaw::Corrective { model, knows_disturbance } => {
                let silent = disturbance.torque.harmonics == 0 && disturbance.voltage.harmonics == 0;
                model == spec && (*knows_disturbance || silent)
            }
            ChainLaw::Robust(_) => false,
        }
    }

    /// The scenario text of one arm of this scenario's sweep, run alone:
    /// this scenario's text with `name`, the arm's parameter `values` in
    /// `[arm.true]`, its disturbances and initial errors written out, and
    /// the resolved step and horizon; `[sampling]` stays, since the
    /// controller's ρ_L takes its disturbance bound from it. The values are
    /// written as values (`{ value = [...] }`), not as scales: for about one
    /// value in ten no scale times the nominal value gives it bit for bit.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn single_arm_text(
        &self,
        values: &ChainValues,
        disturbance: &Disturbance<f64, Chain>,
        e0: &[f64],
        edot0: &[f64],
        stream: (u64, u64),
        name: &str,
        header: &str,
    ) -> Result<String, String> {
        use toml::{Table, Value};
        let mut doc: Table = self.source_text.parse().map_err(|e| format!("the scenario's own text does not parse: {e}"))?;
        doc.insert("name".into(), name.into());
        let truth: Table = CHAIN_PARAMS
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let joint_values = (0..self.joints()).map(|j| Value::Float(values[j][i])).collect();
                (p.key.to_string(), Value::Table([("value".to_string(), Value::Array(joint_values))].into_iter().collect()))
            })
            .collect();
        let arm = doc.get_mut("arm").and_then(Value::as_table_mut).ok_or("[arm] is not a table")?;
        arm.insert("true".into(), Value::Table(truth));
        // A URDF arm's files where this scenario read them, wherever the
        // new one is written.
        if let Some((urdf, motors)) = self.arm_files.as_ref().and_then(|f| f.paths.as_ref()) {
            arm.insert("urdf".into(), urdf.display().to_string().into());
            arm.insert("motors".into(), motors.display().to_string().into());
        }
        let harmonic = |s: &Sines<f64>, h: usize| {
            let t: Table =
                [("amp", s.amp[h]), ("freq", s.freq[h]), ("phase", s.phase[h])].into_iter().map(|(k, v)| (k.into(), v.into())).collect();
            Value::Table(t)
        };
        let signal = |s: &JointSines<f64, Chain>| {
            let mut t = Table::new();
            for j in 0..self.joints() {
                t.insert(format!("joint{}", j + 1), Value::Array((0..s.harmonics).map(|h| harmonic(&s.joint[j], h)).collect()));
            }
            if (0..self.joints()).any(|j| s.joint[j].bias != 0.0) {
                t.insert("bias".into(), Value::Array((0..self.joints()).map(|j| s.joint[j].bias.into()).collect()));
            }
            Value::Table(t)
        };
        let mut written = Table::new();
        for (key, s) in [("torque", &disturbance.torque), ("voltage", &disturbance.voltage)] {
            if s.harmonics > 0 {
                written.insert(key.into(), signal(s));
            }
        }
        doc.remove("disturbance");
        if !written.is_empty() {
            doc.insert("disturbance".into(), Value::Table(written));
        }
        let list = |v: &[f64]| Value::Array(v.iter().map(|x| (*x).into()).collect());
        let initial: Table = [("e0", list(e0)), ("edot0", list(edot0))].into_iter().map(|(k, v)| (k.into(), v)).collect();
        doc.insert("initial".into(), Value::Table(initial));
        let integration = doc.entry("integration").or_insert_with(|| Value::Table(Table::new()));
        let integration = integration.as_table_mut().ok_or("[integration] is not a table")?;
        for (key, v) in [("dt", self.dt), ("t_end", self.t_end), ("t_tail", self.t_tail)] {
            integration.insert(key.into(), v.into());
        }
        if self.drive.is_some() {
            // The arm's own noise: a rerun draws what the sweep drew.
            let drive = doc.get_mut("drive").and_then(Value::as_table_mut).ok_or("[drive] is not a table")?;
            let int = |v: u64| i64::try_from(v).map(Value::Integer).map_err(|_| format!("the noise stream's {v} exceeds a TOML integer"));
            drive.insert("noise_stream".into(), Value::Array(vec![int(stream.0)?, int(stream.1)?]));
        }
        let body = toml::to_string(&doc).map_err(|e| format!("cannot write the scenario: {e}"))?;
        Ok(format!("{header}{body}"))
    }

    /// The text of a copy of this scenario in a folder that holds its arm's
    /// URDF and motor table as the files `urdf` and `motors` (names beside
    /// the copy): `[arm]` names them there, so that the copy runs wherever
    /// the folder goes (a cluster job's). A built-in arm's scenario is its
    /// own text, unchanged.
    pub(crate) fn text_with_arm_files_beside(&self, urdf: &str, motors: &str, header: &str) -> Result<String, String> {
        use toml::{Table, Value};
        if self.arm_files.is_none() {
            return Ok(self.source_text.clone());
        }
        let mut doc: Table = self.source_text.parse().map_err(|e| format!("the scenario's own text does not parse: {e}"))?;
        let arm = doc.get_mut("arm").and_then(Value::as_table_mut).ok_or("[arm] is not a table")?;
        arm.insert("urdf".into(), urdf.into());
        arm.insert("motors".into(), motors.into());
        let body = toml::to_string(&doc).map_err(|e| format!("cannot write the scenario: {e}"))?;
        Ok(format!("{header}{body}"))
    }

    /// The values of every parameter of the single arm (`[arm.true]`).
    pub(crate) fn true_values(&self) -> &ChainValues {
        &self.true_values
    }

    /// Where the single run's true arm leaves the design box, described
    /// (`arm.true.mass: joint 2: value … lies outside the design box […]`);
    /// None where it lies in it, as Theorem 3.1 assumes.
    pub(crate) fn true_arm_outside_box(&self) -> Option<String> {
        outside_box(&self.true_values, &self.design_ranges).map(|o| format!("arm.true.{}: {o}", o.key))
    }

    /// Whether every value lies in the design box.
    pub(crate) fn in_design_box(&self, values: &ChainValues) -> bool {
        values.iter().zip(&self.design_ranges).all(|(v, r)| v.iter().zip(r).all(|(x, r)| r[0] <= *x && *x <= r[1]))
    }
}

/// A value of an arm outside the design box: which parameter, of which
/// joint, and the range.
struct OutsideBox {
    key: &'static str,
    joint: usize,
    value: f64,
    range: [f64; 2],
}

impl std::fmt::Display for OutsideBox {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "joint {}: value {} lies outside the design box [{}, {}]", self.joint, self.value, self.range[0], self.range[1])
    }
}

/// The first value of `values` outside `ranges`, in joint then parameter order.
fn outside_box(values: &ChainValues, ranges: &ChainRanges) -> Option<OutsideBox> {
    values.iter().zip(ranges).enumerate().find_map(|(j, (v, r))| {
        v.iter().zip(r).position(|(x, r)| *x < r[0] || *x > r[1]).map(|i| OutsideBox {
            key: CHAIN_PARAMS[i].key,
            joint: j + 1,
            value: v[i],
            range: r[i],
        })
    })
}

/// The bounds of one arm and its theorem (None where m1 is degenerate: no
/// positive lower bound on λ_min M was found, and the theorem's constants
/// do not exist).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmTheorem {
    pub bounds: ChainBounds,
    pub theory: Option<Theory>,
}

/// How the m1 bound was found, in words for a report.
pub(crate) fn bound_method_text(method: BoundMethod) -> &'static str {
    match method {
        BoundMethod::Armature => "the motors' armature alone (min J_m N²)",
        BoundMethod::ChainSplit => "the chain split of docs/theory.md",
        BoundMethod::TipRecursion => "the tip recursion of docs/theory.md",
        BoundMethod::Degenerate => "none found: m1 = 0 (a link without inertia about its axis and no rotor inertia)",
    }
}

fn from_raw(ck: &Checker, raw: RawChainScenario, source: ArmFileSource) -> Result<ChainScenario, ScenarioError> {
    if let Some(problem) = name_problem(&raw.name) {
        return Err(ck.err(&NAME.path(), format!("{problem}, got {:?}", raw.name)));
    }
    let (nominal, arm_source, arm_files) = arm_from_raw(ck, &raw.arm, source)?;
    let n = nominal.links.len();
    let v_s = ck.number(&ARM_V_S, raw.arm.v_s)?;
    let nominal_values = nominal_chain_values(&nominal);
    let design_ranges = ranges_from_raw(ck, "arm.box", raw.arm.design_box.as_ref(), &nominal_values)?;
    let true_values = values_from_raw(ck, "arm.true", raw.arm.true_arm.as_ref(), &nominal_values)?;
    // The box is designed about the nominal arm, which must lie in it. The
    // true arm may lie outside (an arm a sweep or a search found there,
    // rerun alone): the run then says that Theorem 3.1 does not cover it.
    if let Some(outside) = outside_box(&nominal_values, &design_ranges) {
        return Err(ck.err(&format!("arm (nominal).{}", outside.key), outside.to_string()));
    }
    let design_bounds = theory_bounds(&nominal, &joint_boxes(&design_ranges));
    let disturbance_scale =
        ck.number(&DISTURBANCE_SCALE, raw.arm.disturbance_scale).map_err(|e| ScenarioError { key: "arm.disturbance_scale".into(), ..e })?;

    let c = &raw.controller;
    let alpha = ck.number(&ALPHA, Some(c.alpha))?;
    let k_l = ck.number(&K_L, Some(c.k_l))?;
    let k_e = ck.number(&K_E, Some(c.k_e))?;
    let law = match c.kind.as_str() {
        "robust" => {
            if c.corrective.is_some() {
                return Err(ck.err(&CORRECTIVE.path(), "given for the robust controller (kind = \"robust\"): remove it or change kind"));
            }
            ChainLaw::Robust(robust_from_raw(ck, c)?)
        }
        "corrective" => {
            if c.robust.is_some() {
                return Err(ck.err(&ROBUST.path(), "given for the corrective controller (kind = \"corrective\"): remove it or change kind"));
            }
            let (scale, knows) = match &c.corrective {
                Some(cr) => {
                    if cr.model.is_some() {
                        return Err(ck.err(
                            &MODEL.path(),
                            "names parameters of the paper's two-link arm; an n-link arm's model is the nominal arm times model_scale",
                        ));
                    }
                    (ck.number(&MODEL_SCALE, cr.model_scale)?, cr.knows_disturbance.unwrap_or(false))
                }
                None => (1.0, false),
            };
            let scaled: ChainValues = nominal_values.iter().map(|v| v.map(|x| x * scale)).collect();
            ChainLaw::Corrective { model: spec_with(&nominal, &scaled), knows_disturbance: knows }
        }
        other => return Err(ck.err(&KIND.path(), format!("must be \"robust\" or \"corrective\", got \"{other}\""))),
    };

    let trajectory = signal_from_raw(ck, "trajectory", &raw.trajectory, n, true)?;
    let mut disturbance = Disturbance { torque: JointSines::zero(), voltage: JointSines::zero() };
    if let Some(d) = &raw.disturbance {
        if let Some(t) = &d.torque {
            disturbance.torque = signal_from_raw(ck, &TORQUE.path(), t, n, false)?;
        }
        if let Some(v) = &d.voltage {
            disturbance.voltage = signal_from_raw(ck, &VOLTAGE.path(), v, n, false)?;
        }
    }
    let initial = raw.initial.clone().unwrap_or(RawInitial { e0: None, edot0: None });
    let per_joint = |key: &Key, v: &Option<Vec<f64>>| -> Result<Vec<f64>, ScenarioError> {
        match v {
            None => Ok(vec![0.0; n]),
            Some(v) if v.len() != n => Err(ck.err(&key.path(), format!("must have one value per joint ({n}), got {}", v.len()))),
            Some(v) => v.iter().map(|x| ck.finite(&key.path(), *x)).collect(),
        }
    };
    let e0 = per_joint(&E0, &initial.e0)?;
    let edot0 = per_joint(&EDOT0, &initial.edot0)?;

    let sampling = raw
        .sampling
        .as_ref()
        .map(|rs| -> Result<ChainSampling, ScenarioError> {
            let method = sampling_method(ck, rs.method.as_deref())?;
            let (table, ranges) = match &rs.sampled_box {
                Some(b) => ("sampling.box", ranges_from_raw(ck, "sampling.box", Some(b), &nominal_values)?),
                None => ("arm.box", design_ranges.clone()),
            };
            if method == SamplingMethod::LogUniform {
                for (j, rows) in ranges.iter().enumerate() {
                    if let Some(i) = rows.iter().position(|r| r[0] < r[1] && r[0] <= 0.0) {
                        return Err(ck.err(
                            &format!("{table}.{}", CHAIN_PARAMS[i].key),
                            format!("joint {}: loguniform sampling needs a positive lower bound, got [{}, {}]", j + 1, rows[i][0], rows[i][1]),
                        ));
                    }
                }
            }
            let (e0, edot0) = initial_ranges(ck, &rs.initial)?;
            let sampling = ChainSampling {
                arms: arm_count(ck, rs.arms)?,
                seed: rs.seed.unwrap_or_else(|| SEED.default_u64()),
                method,
                ranges,
                torque: signal_ranges(ck, &SAMPLING_TORQUE.path(), &rs.torque)?,
                voltage: signal_ranges(ck, &SAMPLING_VOLTAGE.path(), &rs.voltage)?,
                e0,
                edot0,
            };
            let varied = sampling.varied().len();
            if method == SamplingMethod::Corners && varied > MAX_CORNER_VALUES {
                return Err(ck.err(
                    &METHOD.path(),
                    format!(
                        "\"corners\" runs every vertex of the box of the varied values, 2^{varied} here (`{table}` varies {varied} values): more than a sweep's 2^{MAX_CORNER_VALUES} arms; vary at most {MAX_CORNER_VALUES} values (give the others single values) or sample \"uniform\" or \"lhs\""
                    ),
                ));
            }
            Ok(sampling)
        })
        .transpose()?;

    let mut t_tail = raw.integration.t_tail.unwrap_or(f64::NAN);
    let divergence_limit = raw.integration.divergence_limit.unwrap_or_else(|| DIVERGENCE_LIMIT.default_f64());
    check_integration_values(
        ck,
        raw.integration.dt,
        raw.integration.t_end,
        &mut t_tail,
        divergence_limit,
        raw.integration.t_tail.is_none(),
    )?;
    let drive = raw.drive.as_ref().map(|d| super::validate::drive_from_raw(ck, d, nominal.links.len())).transpose()?;
    if let Some(d) = &drive {
        super::validate::check_drive(ck, d, raw.integration.dt, raw.integration.t_end)?;
    }

    let s = ChainScenario {
        name: raw.name.clone(),
        description: raw.description.clone().unwrap_or_default(),
        source_text: String::new(),
        arm_source,
        arm_files,
        nominal,
        true_values,
        design_ranges,
        design_bounds,
        disturbance_scale,
        v_s,
        alpha,
        k_l,
        k_e,
        law,
        trajectory,
        disturbance,
        e0,
        edot0,
        dt: raw.integration.dt,
        t_end: raw.integration.t_end,
        t_tail,
        divergence_limit,
        sampling,
        drive,
    };
    if s.kind() == ControllerKind::Robust {
        let b = s.rho_l_box();
        for (name, v) in [("m̄", b.m_bar), ("c̄", b.c_bar), ("ḡ", b.g_bar), ("f̄", b.f_bar), ("f̄_s", b.fs_bar), ("t̄_L", b.tl_bar)]
        {
            if !v.is_finite() {
                return Err(ck.err("arm.box", format!("the box's upper bounds make ρ_L's constant {name} = {v}: not a finite number")));
            }
        }
    }
    Ok(s)
}

/// The nominal arm `[arm]` names, how to name it, and the texts it was read from.
fn arm_from_raw(ck: &Checker, a: &RawArm, source: ArmFileSource) -> Result<(ArmSpec, String, Option<ArmFiles>), ScenarioError> {
    let gravity = match &a.gravity {
        Some(g) => {
            let g: [f64; 3] = ck.exactly("arm.gravity", g, "a vector [gx, gy, gz]")?;
            for v in g {
                ck.finite("arm.gravity", v)?;
            }
            g
        }
        None => DEFAULT_GRAVITY,
    };
    let arm_error = |key: &str, e: ArmError| ck.err(key, e.to_string());
    let resolve = |p: &str| -> PathBuf {
        let p = Path::new(p);
        match source {
            ArmFileSource::Folder(Some(f)) if p.is_relative() => f.join(p),
            _ => p.to_path_buf(),
        }
    };
    let read = |key: &str, path: &Path| -> Result<String, ScenarioError> {
        match source {
            ArmFileSource::Folder(_) => {
                std::fs::read_to_string(path).map_err(|e| ck.err(key, format!("cannot read {}: {e}", path.display())))
            }
            ArmFileSource::Recorded(files) => {
                let text = if key == "arm.urdf" { &files.urdf } else { &files.motors };
                if text.is_empty() {
                    return Err(ck.err(key, format!("the run record does not carry {}: the arm cannot be rebuilt", path.display())));
                }
                Ok(text.clone())
            }
        }
    };
    let recorded = matches!(source, ArmFileSource::Recorded(_));
    let (mut spec, name, files) = match (&a.builtin, &a.urdf) {
        (Some(name), None) => {
            if a.motors.is_some() {
                return Err(ck.err("arm.motors", "a built-in arm has its motors; `motors` goes with `urdf`"));
            }
            let spec = builtin(name)
                .ok_or_else(|| ck.err("arm.builtin", format!("no built-in arm {name:?} (built-in: {})", builtin_names().join(", "))))?;
            (spec, name.clone(), None)
        }
        (None, Some(urdf)) => {
            let urdf_path = resolve(urdf);
            let motors_path = match &a.motors {
                Some(m) => resolve(m),
                None => motors_beside(&urdf_path),
            };
            let urdf_text = read("arm.urdf", &urdf_path)?;
            if a.motors.is_none() && !recorded && !motors_path.exists() {
                return Err(ck.err(
                    "arm.motors",
                    format!(
                        "a URDF describes no motors: give `motors = \"FILE\"`, or put the motor table beside the URDF as {}",
                        motors_path.display()
                    ),
                ));
            }
            let motors_text = read("arm.motors", &motors_path)?;
            let spec =
                arm_from_texts(&urdf_text, &urdf_path.display().to_string(), &motors_text, &motors_path.display().to_string(), gravity)
                    .map_err(|e| {
                        // A fault in the motor table is `motors`'s, whether
                        // the table was named or found beside the URDF.
                        let key = if matches!(e, ArmError::Motors { .. }) { "arm.motors" } else { "arm.urdf" };
                        arm_error(key, e)
                    })?;
            let paths = (!recorded).then(|| (std::path::absolute(&urdf_path), std::path::absolute(&motors_path)));
            let paths = paths.and_then(|(u, m)| Some((u.ok()?, m.ok()?)));
            (spec, urdf.clone(), Some(ArmFiles { urdf: urdf_text, motors: motors_text, paths }))
        }
        (Some(_), Some(_)) => return Err(ck.err("arm", "give `builtin` or `urdf`, not both")),
        (None, None) => return Err(ck.err("arm", "names no arm: give `builtin = \"NAME\"` or `urdf = \"FILE\"`")),
    };
    spec.gravity = gravity;
    if spec.links.is_empty() || spec.links.len() > MAX_JOINTS {
        return Err(ck.err("arm", format!("has {} joints; rled runs arms of 1 to {MAX_JOINTS}", spec.links.len())));
    }
    Ok((spec, name, files))
}

/// A number or a list of them, as TOML holds it.
fn numbers(v: &toml::Value) -> Option<Vec<f64>> {
    let number = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    match v {
        toml::Value::Array(a) => a.iter().map(number).collect(),
        other => number(other).map(|x| vec![x]),
    }
}

/// The ranges of every row of every joint from a table of scales: `scale
/// = [lo, hi]` for every row, `<row> = [lo, hi]` for every joint of one
/// row, `<row> = [[lo, hi], …]` one pair per joint. Absent: the nominal
/// value alone.
fn ranges_from_raw(
    ck: &Checker,
    table: &str,
    raw: Option<&BTreeMap<String, toml::Value>>,
    nominal: &ChainValues,
) -> Result<ChainRanges, ScenarioError> {
    let n = nominal.len();
    let mut scales = vec![[[1.0, 1.0]; N_CHAIN_PARAMS]; n];
    let empty = BTreeMap::new();
    let raw = raw.unwrap_or(&empty);
    let pair = |key: &str, v: &[f64]| -> Result<[f64; 2], ScenarioError> {
        let r = ck.range(key, v)?;
        if r[0] < 0.0 {
            return Err(ck.err(key, format!("a scale of a physical value cannot be negative, got {}", r[0])));
        }
        // Far beyond any uncertainty, and where the bounds' products of
        // masses, lengths and inertias would overflow.
        if r[1] > MAX_SCALE {
            return Err(ck.err(key, format!("a scale above {MAX_SCALE} times the nominal value is not an uncertainty range, got {}", r[1])));
        }
        Ok(r)
    };
    if let Some(v) = raw.get("scale") {
        let key = format!("{table}.scale");
        let r = pair(&key, &numbers(v).ok_or_else(|| ck.err(&key, "must be [lo, hi]"))?)?;
        scales.iter_mut().for_each(|s| *s = [r; N_CHAIN_PARAMS]);
    }
    for (name, v) in raw {
        if name == "scale" {
            continue;
        }
        let key = format!("{table}.{name}");
        let i = CHAIN_PARAMS.iter().position(|p| p.key == name).ok_or_else(|| {
            let known: Vec<&str> = CHAIN_PARAMS.iter().map(|p| p.key).collect();
            ck.err(&key, format!("unknown parameter (known: scale, {})", known.join(", ")))
        })?;
        match v {
            toml::Value::Array(a) if a.first().is_some_and(|x| x.is_array()) => {
                if a.len() != n {
                    return Err(ck.err(&key, format!("must have one [lo, hi] per joint ({n}), got {}", a.len())));
                }
                for (j, x) in a.iter().enumerate() {
                    let jk = format!("{key}[{j}]");
                    scales[j][i] = pair(&jk, &numbers(x).ok_or_else(|| ck.err(&jk, "must be [lo, hi]"))?)?;
                }
            }
            other => {
                let r = pair(&key, &numbers(other).ok_or_else(|| ck.err(&key, "must be [lo, hi] or one [lo, hi] per joint"))?)?;
                scales.iter_mut().for_each(|s| s[i] = r);
            }
        }
    }
    let mut out = Vec::with_capacity(n);
    for (j, (nom, scale)) in nominal.iter().zip(&scales).enumerate() {
        let mut rows = [[0.0; 2]; N_CHAIN_PARAMS];
        for i in 0..N_CHAIN_PARAMS {
            rows[i] = [nom[i] * scale[i][0], nom[i] * scale[i][1]];
            if CHAIN_PARAMS[i].positive && rows[i][0] <= 0.0 {
                return Err(ck.err(
                    &format!("{table}.{}", CHAIN_PARAMS[i].key),
                    format!("joint {}: the range's lower end {} must be positive", j + 1, rows[i][0]),
                ));
            }
            if !(rows[i][0].is_finite() && rows[i][1].is_finite()) {
                return Err(ck.err(&format!("{table}.{}", CHAIN_PARAMS[i].key), format!("joint {}: the range is not finite", j + 1)));
            }
        }
        out.push(rows);
    }
    Ok(out)
}

/// Every joint's values from a table of scales: `<row> = s` for every
/// joint, `<row> = [s1, …, sn]` one per joint, or the values themselves,
/// `<row> = { value = [v1, …, vn] }` (as `rled` writes a sampled arm, whose
/// values a scale times the nominal value cannot always give bit for bit);
/// absent rows are nominal.
fn values_from_raw(
    ck: &Checker,
    table: &str,
    raw: Option<&BTreeMap<String, toml::Value>>,
    nominal: &ChainValues,
) -> Result<ChainValues, ScenarioError> {
    let n = nominal.len();
    let mut out = nominal.clone();
    for (name, v) in raw.into_iter().flatten() {
        let key = format!("{table}.{name}");
        let i = CHAIN_PARAMS.iter().position(|p| p.key == name).ok_or_else(|| {
            let known: Vec<&str> = CHAIN_PARAMS.iter().map(|p| p.key).collect();
            ck.err(&key, format!("unknown parameter (known: {})", known.join(", ")))
        })?;
        if let Some(table) = v.as_table() {
            let values = match (table.len(), table.get("value").and_then(numbers)) {
                (1, Some(values)) if values.len() == n => values,
                _ => return Err(ck.err(&key, format!("a table here must be {{ value = [v1, …, v{n}] }}, one value per joint"))),
            };
            for (j, x) in values.into_iter().enumerate() {
                ck.non_negative(&key, x)?;
                // Scales of zero nominal values are zero: so are the values.
                if nominal[j][i] == 0.0 && x != 0.0 {
                    return Err(ck.err(&key, format!("joint {}: the nominal value is 0, so the value must be 0, got {x}", j + 1)));
                }
                out[j][i] = x;
            }
            continue;
        }
        let scales = numbers(v).ok_or_else(|| ck.err(&key, "must be a scale, one scale per joint, or { value = [...] }"))?;
        let scales = match scales.len() {
            1 => vec![scales[0]; n],
            len if len == n => scales,
            len => return Err(ck.err(&key, format!("must be one scale, or one per joint ({n}), got {len}"))),
        };
        for (j, s) in scales.into_iter().enumerate() {
            ck.non_negative(&key, s)?;
            if s > MAX_SCALE {
                return Err(ck.err(&key, format!("a scale above {MAX_SCALE} times the nominal value is not an uncertainty, got {s}")));
            }
            out[j][i] = nominal[j][i] * s;
        }
    }
    Ok(out)
}

/// A per-joint signal: `bias = [b1, …, bn]` and `joint1` … `jointn`, each
/// an array of `{ amp, freq, phase }`; every joint required where
/// `all_joints` (the trajectory), silent where absent otherwise.
fn signal_from_raw(
    ck: &Checker,
    table: &str,
    raw: &BTreeMap<String, toml::Value>,
    n: usize,
    all_joints: bool,
) -> Result<JointSines<f64, Chain>, ScenarioError> {
    let mut out = JointSines::<f64, Chain> { joint: [Sines::zero(); MAX_JOINTS], harmonics: 0 };
    for (name, v) in raw {
        let key = format!("{table}.{name}");
        if name == "bias" {
            let b = numbers(v).filter(|b| b.len() == n).ok_or_else(|| ck.err(&key, format!("must have one value per joint ({n})")))?;
            for (j, b) in b.into_iter().enumerate() {
                out.joint[j].bias = ck.finite(&key, b)?;
            }
            continue;
        }
        let j = name
            .strip_prefix("joint")
            .and_then(|d| d.parse::<usize>().ok())
            .filter(|j| (1..=n).contains(j) && *name == format!("joint{j}"))
            .ok_or_else(|| ck.err(&key, format!("unknown key (the arm has joints joint1 … joint{n}, and `bias`)")))?
            - 1;
        let harmonics: Vec<RawHarmonic> = Vec::<RawHarmonic>::deserialize(v.clone())
            .map_err(|e| ck.err(&key, format!("must be an array of {{ amp, freq, phase }}: {}", e.message())))?;
        if harmonics.len() > MAX_HARMONICS {
            return Err(ck.err(&key, format!("at most {MAX_HARMONICS} harmonics are supported, got {}", harmonics.len())));
        }
        for (h, raw) in harmonics.iter().enumerate() {
            let hk = format!("{key}[{h}]");
            out.joint[j].amp[h] = ck.finite(&format!("{hk}.amp"), raw.amp)?;
            out.joint[j].freq[h] = ck.finite(&format!("{hk}.freq"), raw.freq)?;
            out.joint[j].phase[h] = ck.phase(&format!("{hk}.phase"), raw.phase.unwrap_or(0.0))?;
        }
        out.harmonics = out.harmonics.max(harmonics.len());
    }
    if all_joints {
        if let Some(j) = (1..=n).find(|j| !raw.contains_key(&format!("joint{j}"))) {
            return Err(ck.err(&format!("{table}.joint{j}"), format!("missing: the trajectory needs every joint, joint1 … joint{n}")));
        }
    }
    Ok(out)
}
