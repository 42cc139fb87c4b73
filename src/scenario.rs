//! Scenario files: TOML in, a validated [`Scenario`] out. Validation happens
//! here, once; the core never re-checks. Every field is documented in
//! `docs/scenarios.md`.

use crate::control::{Controller, Disturbance, Law, RhoL, RhoLBox, RobustLaw};
use crate::integration::{Arm, Integration};
use crate::model::{ArmParams, N_PARAMS, PARAM_NAMES};
use crate::scalar::V2;
use crate::signal::{JointSines, MAX_HARMONICS};
use crate::theory::{box_inertia_max, ParamBox};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// A scenario that failed to load: which file, which key, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {key}: {reason}")]
pub struct ScenarioError {
    pub file: String,
    pub key: String,
    pub reason: String,
}

// ---------------------------------------------------------------- raw TOML

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    description: Option<String>,
    plant: RawPlant,
    design_box: RawBox,
    controller: RawController,
    trajectory: RawSignal,
    disturbance: Option<RawDisturbance>,
    initial: Option<RawInitial>,
    integration: RawIntegration,
    sampling: Option<RawSampling>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawPlant {
    v_s: Option<f64>,
    nominal: RawParams,
    #[serde(rename = "true")]
    true_params: Option<RawPartialParams>,
}

#[allow(non_snake_case)]
#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawParams {
    l1: f64,
    l2: f64,
    m1: f64,
    m2: f64,
    fd1: f64,
    fd2: f64,
    fs1: f64,
    fs2: f64,
    g: f64,
    L1: f64,
    L2: f64,
    R1: f64,
    R2: f64,
    K1: f64,
    K2: f64,
}

impl RawParams {
    fn to_params(&self) -> ArmParams<f64> {
        ArmParams {
            l1: self.l1,
            l2: self.l2,
            m1: self.m1,
            m2: self.m2,
            fd1: self.fd1,
            fd2: self.fd2,
            fs1: self.fs1,
            fs2: self.fs2,
            g: self.g,
            L1: self.L1,
            L2: self.L2,
            R1: self.R1,
            R2: self.R2,
            K1: self.K1,
            K2: self.K2,
        }
    }
}

/// A table of some parameters by name (validated against [`PARAM_NAMES`]).
type RawPartialParams = BTreeMap<String, f64>;

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawBox {
    scale: Option<[f64; 2]>,
    ranges: Option<BTreeMap<String, [f64; 2]>>,
    disturbance_scale: Option<f64>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawController {
    kind: String,
    alpha: f64,
    k_l: f64,
    k_e: f64,
    robust: Option<RawRobust>,
    corrective: Option<RawCorrective>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawRobust {
    eps_l: f64,
    eps_e: f64,
    rho_l: RawRho,
    rho_e: RawRho,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawRho {
    form: String,
    zeta: Option<[f64; 3]>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawCorrective {
    model_scale: Option<f64>,
    model: Option<RawPartialParams>,
    knows_disturbance: Option<bool>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawHarmonic {
    amp: f64,
    freq: f64,
    phase: Option<f64>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawSignal {
    bias: Option<[f64; 2]>,
    joint1: Vec<RawHarmonic>,
    joint2: Vec<RawHarmonic>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawDisturbance {
    torque: Option<RawSignal>,
    voltage: Option<RawSignal>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    e0: Option<[f64; 2]>,
    edot0: Option<[f64; 2]>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawIntegration {
    dt: f64,
    t_end: f64,
    t_tail: Option<f64>,
    divergence_limit: Option<f64>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawSampling {
    arms: Option<u64>,
    seed: Option<u64>,
    method: Option<String>,
    scale: Option<[f64; 2]>,
    ranges: Option<BTreeMap<String, [f64; 2]>>,
    torque: Option<RawSignalRanges>,
    voltage: Option<RawSignalRanges>,
    initial: Option<RawInitialRanges>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawSignalRanges {
    harmonics: usize,
    amp: [f64; 2],
    freq: [f64; 2],
    phase: Option<[f64; 2]>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawInitialRanges {
    e0: Option<[f64; 2]>,
    edot0: Option<[f64; 2]>,
}

// ---------------------------------------------------------- validated form

/// Which of the paper's controllers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerKind {
    Corrective,
    Robust,
}

impl ControllerKind {
    pub fn name(&self) -> &'static str {
        match self {
            ControllerKind::Corrective => "corrective",
            ControllerKind::Robust => "robust",
        }
    }
}

/// The form of ρ_L (SPEC §5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RhoLForm {
    Box,
    Poly([f64; 3]),
}

/// Robust-law settings as written in the scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustSpec {
    pub eps_l: f64,
    pub eps_e: f64,
    pub rho_l: RhoLForm,
    pub rho_e: [f64; 3],
}

/// Exact-model-law settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrectiveSpec {
    /// The controller's parameter set p̂.
    pub model: ArmParams<f64>,
    /// Whether T̂_L = T_L and T̂_E = T_E (else both are zero).
    pub knows_disturbance: bool,
}

/// How the true parameters of a Monte Carlo arm are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplingMethod {
    Uniform,
    LogUniform,
    Corners,
    LatinHypercube,
}

impl SamplingMethod {
    pub fn name(&self) -> &'static str {
        match self {
            SamplingMethod::Uniform => "uniform",
            SamplingMethod::LogUniform => "loguniform",
            SamplingMethod::Corners => "corners",
            SamplingMethod::LatinHypercube => "lhs",
        }
    }
}

/// Ranges of a sampled sum-of-sines signal: `harmonics` terms per joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SignalRanges {
    pub harmonics: usize,
    pub amp: [f64; 2],
    pub freq: [f64; 2],
    pub phase: [f64; 2],
}

/// The Monte Carlo part of a scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Sampling {
    pub arms: u64,
    pub seed: u64,
    pub method: SamplingMethod,
    /// Range of every true parameter (a degenerate range is not sampled).
    pub ranges: [[f64; 2]; N_PARAMS],
    pub torque: Option<SignalRanges>,
    pub voltage: Option<SignalRanges>,
    pub e0: Option<[f64; 2]>,
    pub edot0: Option<[f64; 2]>,
}

impl Sampling {
    /// Indices (in [`PARAM_NAMES`] order) of the parameters that vary.
    pub fn varied_params(&self) -> Vec<usize> {
        (0..N_PARAMS).filter(|&i| self.ranges[i][0] < self.ranges[i][1]).collect()
    }
}

/// A validated scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// The file's text, recorded in results metadata.
    pub source_text: String,
    pub nominal: ArmParams<f64>,
    pub true_params: ArmParams<f64>,
    pub design_box: ParamBox,
    /// Designer's margin on the disturbance amplitudes (single runs).
    pub disturbance_scale: f64,
    pub kind: ControllerKind,
    pub alpha: f64,
    pub k_l: f64,
    pub k_e: f64,
    pub robust: Option<RobustSpec>,
    pub corrective: Option<CorrectiveSpec>,
    pub trajectory: JointSines<f64>,
    pub disturbance: Disturbance<f64>,
    pub e0: V2<f64>,
    pub edot0: V2<f64>,
    pub v_s: f64,
    pub dt: f64,
    pub t_end: f64,
    pub t_tail: f64,
    pub divergence_limit: f64,
    pub sampling: Option<Sampling>,
}

struct Checker<'a> {
    file: &'a str,
}

impl Checker<'_> {
    fn err(&self, key: &str, reason: impl Into<String>) -> ScenarioError {
        ScenarioError { file: self.file.to_string(), key: key.to_string(), reason: reason.into() }
    }
    fn finite(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be a finite number, got {v}")))
        }
    }
    fn positive(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        self.finite(key, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be positive, got {v}")))
        }
    }
    fn non_negative(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        self.finite(key, v)?;
        if v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must not be negative, got {v}")))
        }
    }
    fn range(&self, key: &str, r: [f64; 2]) -> Result<[f64; 2], ScenarioError> {
        self.finite(key, r[0])?;
        self.finite(key, r[1])?;
        if r[0] > r[1] {
            return Err(self.err(key, format!("lower bound {} exceeds upper bound {}", r[0], r[1])));
        }
        Ok(r)
    }

    /// Physical parameters: every one finite; lengths, masses, L, R, K positive;
    /// friction and gravity non-negative.
    fn params(&self, table: &str, p: &ArmParams<f64>) -> Result<(), ScenarioError> {
        for (name, v) in PARAM_NAMES.iter().zip(p.to_array()) {
            let key = format!("{table}.{name}");
            if must_be_positive(name) {
                self.positive(&key, v)?;
            } else {
                self.non_negative(&key, v)?;
            }
        }
        Ok(())
    }

    fn partial(&self, table: &str, base: ArmParams<f64>, over: &RawPartialParams) -> Result<ArmParams<f64>, ScenarioError> {
        let mut a = base.to_array();
        for (name, &v) in over {
            let i = param_index(name).ok_or_else(|| {
                self.err(&format!("{table}.{name}"), format!("unknown parameter; expected one of {}", PARAM_NAMES.join(", ")))
            })?;
            a[i] = v;
        }
        let p = ArmParams::from_array(a);
        self.params(table, &p)?;
        Ok(p)
    }

    fn signal(&self, table: &str, s: &RawSignal) -> Result<JointSines<f64>, ScenarioError> {
        let bias = s.bias.unwrap_or([0.0, 0.0]);
        let mut out = JointSines::zero();
        out.harmonics = s.joint1.len().max(s.joint2.len()).min(MAX_HARMONICS);
        for (j, harmonics) in [&s.joint1, &s.joint2].into_iter().enumerate() {
            let key = format!("{table}.joint{}", j + 1);
            if harmonics.len() > MAX_HARMONICS {
                return Err(self.err(&key, format!("at most {MAX_HARMONICS} harmonics are supported, got {}", harmonics.len())));
            }
            let sines = &mut out.joint[j];
            sines.bias = self.finite(&format!("{table}.bias"), bias[j])?;
            for (h, raw) in harmonics.iter().enumerate() {
                let hk = format!("{key}[{h}]");
                sines.amp[h] = self.finite(&format!("{hk}.amp"), raw.amp)?;
                sines.freq[h] = self.finite(&format!("{hk}.freq"), raw.freq)?;
                sines.phase[h] = self.finite(&format!("{hk}.phase"), raw.phase.unwrap_or(0.0))?;
            }
        }
        Ok(out)
    }

    fn param_ranges(
        &self,
        table: &str,
        nominal: &ArmParams<f64>,
        scale: Option<[f64; 2]>,
        ranges: &Option<BTreeMap<String, [f64; 2]>>,
        scale_g: bool,
    ) -> Result<[[f64; 2]; N_PARAMS], ScenarioError> {
        let nom = nominal.to_array();
        let scale = match scale {
            Some(s) => {
                let s = self.range(&format!("{table}.scale"), s)?;
                self.non_negative(&format!("{table}.scale"), s[0])?;
                s
            }
            None => [1.0, 1.0],
        };
        let mut out = [[0.0; 2]; N_PARAMS];
        for i in 0..N_PARAMS {
            out[i] = if PARAM_NAMES[i] == "g" && !scale_g { [nom[i], nom[i]] } else { [nom[i] * scale[0], nom[i] * scale[1]] };
        }
        if let Some(ranges) = ranges {
            for (name, &r) in ranges {
                let key = format!("{table}.ranges.{name}");
                let i = param_index(name)
                    .ok_or_else(|| self.err(&key, format!("unknown parameter; expected one of {}", PARAM_NAMES.join(", "))))?;
                out[i] = self.range(&key, r)?;
            }
        }
        for i in 0..N_PARAMS {
            let key = format!("{table}.ranges.{}", PARAM_NAMES[i]);
            if must_be_positive(PARAM_NAMES[i]) {
                if out[i][0] <= 0.0 {
                    return Err(self.err(&key, format!("lower bound must be positive, got {}", out[i][0])));
                }
            } else if out[i][0] < 0.0 {
                return Err(self.err(&key, format!("lower bound must not be negative, got {}", out[i][0])));
            }
        }
        Ok(out)
    }
}

/// "line N, table.key" for a byte offset into TOML text: the line, the
/// nearest table header above it and the key written on that line.
fn toml_location(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    let line_no = text[..offset].matches('\n').count() + 1;
    let line = text.lines().nth(line_no - 1).unwrap_or("").trim();
    let line_end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    let table = text[..line_end]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('[') && l.contains(']'))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').split(']').next().unwrap_or("").trim().to_string());
    let key = line.split_once('=').map(|(k, _)| k.trim().to_string()).filter(|k| !k.starts_with('['));
    match (table, key) {
        (Some(t), Some(k)) => format!("line {line_no}, {t}.{k}"),
        (None, Some(k)) => format!("line {line_no}, {k}"),
        (Some(t), None) => format!("line {line_no}, [{t}]"),
        (None, None) => format!("line {line_no}"),
    }
}

fn must_be_positive(name: &str) -> bool {
    !matches!(name, "fd1" | "fd2" | "fs1" | "fs2" | "g")
}

/// Index of a parameter name in [`PARAM_NAMES`].
pub fn param_index(name: &str) -> Option<usize> {
    PARAM_NAMES.iter().position(|n| *n == name)
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            file: file.clone(),
            key: "(file)".into(),
            reason: format!("cannot read: {e}"),
        })?;
        Self::parse(&text, &file)
    }

    /// Parses and validates scenario text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
        let ck = Checker { file };
        let raw: RawScenario = toml::from_str(text).map_err(|e| {
            let at = e.span().map(|span| toml_location(text, span.start)).unwrap_or_else(|| "(document)".into());
            ck.err(&at, e.message().to_string())
        })?;
        let mut s = Self::from_raw(&ck, raw)?;
        s.source_text = text.to_string();
        Ok(s)
    }

    fn from_raw(ck: &Checker, raw: RawScenario) -> Result<Scenario, ScenarioError> {
        if raw.name.trim().is_empty() || raw.name.contains(['/', '\\']) {
            return Err(ck.err("name", "must be a non-empty name without path separators"));
        }
        let nominal = raw.plant.nominal.to_params();
        ck.params("plant.nominal", &nominal)?;
        let true_params = match &raw.plant.true_params {
            Some(over) => ck.partial("plant.true", nominal, over)?,
            None => nominal,
        };
        let v_s = ck.positive("plant.v_s", raw.plant.v_s.unwrap_or(0.05))?;

        let box_ranges = ck.param_ranges("design_box", &nominal, raw.design_box.scale, &raw.design_box.ranges, true)?;
        let design_box =
            ParamBox { lo: ArmParams::from_array(box_ranges.map(|r| r[0])), hi: ArmParams::from_array(box_ranges.map(|r| r[1])) };
        for (what, p) in [("plant.nominal", &nominal), ("plant.true", &true_params)] {
            let (lo, hi, v) = (design_box.lo.to_array(), design_box.hi.to_array(), p.to_array());
            for i in 0..N_PARAMS {
                if v[i] < lo[i] || v[i] > hi[i] {
                    return Err(ck.err(
                        &format!("{what}.{}", PARAM_NAMES[i]),
                        format!("value {} lies outside the design box [{}, {}]", v[i], lo[i], hi[i]),
                    ));
                }
            }
        }
        let disturbance_scale = ck.positive("design_box.disturbance_scale", raw.design_box.disturbance_scale.unwrap_or(1.0))?;
        if disturbance_scale < 1.0 {
            return Err(ck.err(
                "design_box.disturbance_scale",
                format!("must be at least 1 (the designer's bound cannot be below the disturbance), got {disturbance_scale}"),
            ));
        }

        let c = &raw.controller;
        let kind = match c.kind.as_str() {
            "robust" => ControllerKind::Robust,
            "corrective" => ControllerKind::Corrective,
            other => return Err(ck.err("controller.kind", format!("must be \"robust\" or \"corrective\", got \"{other}\""))),
        };
        let alpha = ck.positive("controller.alpha", c.alpha)?;
        let k_l = ck.positive("controller.k_l", c.k_l)?;
        let k_e = ck.positive("controller.k_e", c.k_e)?;
        let robust = match (&c.robust, kind) {
            (Some(r), _) => {
                let eps_l = ck.positive("controller.robust.eps_l", r.eps_l)?;
                let eps_e = ck.positive("controller.robust.eps_e", r.eps_e)?;
                let rho_l = match (r.rho_l.form.as_str(), r.rho_l.zeta) {
                    ("box", None) => RhoLForm::Box,
                    ("box", Some(_)) => {
                        return Err(
                            ck.err("controller.robust.rho_l.zeta", "form \"box\" takes no zeta (its constants come from the design box)")
                        )
                    }
                    ("poly", Some(z)) => RhoLForm::Poly(poly_zeta(ck, "controller.robust.rho_l.zeta", z)?),
                    ("poly", None) => return Err(ck.err("controller.robust.rho_l.zeta", "form \"poly\" needs zeta = [z0, z1, z2]")),
                    (other, _) => {
                        return Err(ck.err("controller.robust.rho_l.form", format!("must be \"box\" or \"poly\", got \"{other}\"")))
                    }
                };
                let rho_e = match (r.rho_e.form.as_str(), r.rho_e.zeta) {
                    ("poly", Some(z)) => poly_zeta(ck, "controller.robust.rho_e.zeta", z)?,
                    ("poly", None) => return Err(ck.err("controller.robust.rho_e.zeta", "form \"poly\" needs zeta = [z0, z1, z2]")),
                    (other, _) => return Err(ck.err("controller.robust.rho_e.form", format!("must be \"poly\", got \"{other}\""))),
                };
                Some(RobustSpec { eps_l, eps_e, rho_l, rho_e })
            }
            (None, ControllerKind::Robust) => {
                return Err(ck.err("controller.robust", "missing table: the robust controller needs eps_l, eps_e, rho_l, rho_e"))
            }
            (None, ControllerKind::Corrective) => None,
        };
        let corrective = match &c.corrective {
            Some(cr) => {
                let scale = ck.positive("controller.corrective.model_scale", cr.model_scale.unwrap_or(1.0))?;
                let scaled = nominal.map(|v| v * scale);
                let model = match &cr.model {
                    Some(over) => ck.partial("controller.corrective.model", scaled, over)?,
                    None => scaled,
                };
                Some(CorrectiveSpec { model, knows_disturbance: cr.knows_disturbance.unwrap_or(false) })
            }
            None if kind == ControllerKind::Corrective => Some(CorrectiveSpec { model: nominal, knows_disturbance: false }),
            None => None,
        };

        let trajectory = ck.signal("trajectory", &raw.trajectory)?;
        let mut disturbance = Disturbance { torque: JointSines::zero(), voltage: JointSines::zero() };
        if let Some(d) = &raw.disturbance {
            if let Some(t) = &d.torque {
                disturbance.torque = ck.signal("disturbance.torque", t)?;
            }
            if let Some(v) = &d.voltage {
                disturbance.voltage = ck.signal("disturbance.voltage", v)?;
            }
        }
        let initial = raw.initial.clone().unwrap_or(RawInitial { e0: None, edot0: None });
        let e0 = initial.e0.unwrap_or([0.0; 2]);
        let edot0 = initial.edot0.unwrap_or([0.0; 2]);
        for (k, v) in [("initial.e0", e0), ("initial.edot0", edot0)] {
            ck.finite(k, v[0])?;
            ck.finite(k, v[1])?;
        }

        let sampling = match &raw.sampling {
            Some(rs) => Some(sampling_from_raw(ck, rs, &nominal)?),
            None => None,
        };

        let mut s = Scenario {
            name: raw.name.clone(),
            description: raw.description.clone().unwrap_or_default(),
            source_text: String::new(),
            nominal,
            true_params,
            design_box,
            disturbance_scale,
            kind,
            alpha,
            k_l,
            k_e,
            robust,
            corrective,
            trajectory,
            disturbance,
            e0: V2::new(e0[0], e0[1]),
            edot0: V2::new(edot0[0], edot0[1]),
            v_s,
            dt: raw.integration.dt,
            t_end: raw.integration.t_end,
            t_tail: raw.integration.t_tail.unwrap_or(f64::NAN),
            divergence_limit: raw.integration.divergence_limit.unwrap_or(1e6),
            sampling,
        };
        s.check_integration(ck.file, raw.integration.t_tail.is_none())?;
        Ok(s)
    }

    /// Validates (and defaults) the integration settings; called again after
    /// command-line overrides of dt or T.
    fn check_integration(&mut self, file: &str, default_tail: bool) -> Result<(), ScenarioError> {
        let ck = Checker { file };
        ck.positive("integration.dt", self.dt)?;
        ck.positive("integration.t_end", self.t_end)?;
        if self.dt > self.t_end {
            return Err(ck.err("integration.dt", format!("step {} is longer than the horizon t_end = {}", self.dt, self.t_end)));
        }
        let steps = (self.t_end / self.dt).round();
        if ((steps * self.dt) - self.t_end).abs() > 1e-9 * self.t_end {
            return Err(ck.err(
                "integration.t_end",
                format!("must be a whole number of steps of dt = {} (t_end/dt = {})", self.dt, self.t_end / self.dt),
            ));
        }
        if steps > 1e10 {
            return Err(ck.err("integration.dt", format!("{steps} steps is more than this program will take")));
        }
        if default_tail {
            self.t_tail = self.t_end / 2.0;
        }
        ck.finite("integration.t_tail", self.t_tail)?;
        if !(0.0..=self.t_end).contains(&self.t_tail) {
            return Err(ck.err("integration.t_tail", format!("must lie in [0, t_end = {}], got {}", self.t_end, self.t_tail)));
        }
        ck.positive("integration.divergence_limit", self.divergence_limit)?;
        Ok(())
    }

    /// Applies command-line overrides of dt and T (the tail keeps its share
    /// of the horizon when it was defaulted) and re-validates.
    pub fn with_overrides(mut self, dt: Option<f64>, t_end: Option<f64>) -> Result<Scenario, ScenarioError> {
        let tail_fraction = self.t_tail / self.t_end;
        if let Some(dt) = dt {
            self.dt = dt;
        }
        if let Some(t) = t_end {
            self.t_end = t;
            self.t_tail = tail_fraction * t;
        }
        let name = format!("scenario {} (command-line overrides)", self.name);
        self.check_integration(&name, false)?;
        Ok(self)
    }

    pub fn integration(&self) -> Integration {
        Integration::new(self.dt, self.t_end, self.t_tail, self.divergence_limit)
    }

    /// k̲: the smallest lower bound of the torque constants in the box.
    pub fn k_lower(&self) -> f64 {
        self.design_box.lo.K1.min(self.design_box.lo.K2)
    }

    /// The largest torque-disturbance amplitudes the designer allows for,
    /// per joint and harmonic: the sampling range's upper end in a sweep,
    /// else the scenario's amplitudes times `disturbance_scale`.
    pub fn torque_amplitude_bound(&self) -> [f64; 2] {
        match self.sampling.as_ref().and_then(|s| s.torque) {
            Some(r) => [r.harmonics as f64 * r.amp[0].abs().max(r.amp[1].abs()); 2],
            None => [0, 1].map(|j| self.disturbance_scale * self.disturbance.torque.joint[j].amplitude_sum()),
        }
    }

    /// The constants of ρ_L's `box` form (SPEC §5).
    pub fn rho_l_box(&self) -> RhoLBox<f64> {
        let hi = &self.design_box.hi;
        let tl = self.torque_amplitude_bound();
        RhoLBox {
            m_bar: box_inertia_max(&self.design_box),
            c_bar: 3f64.sqrt() * hi.m2 * hi.l1 * hi.l2,
            g_bar: crate::model::gravity(hi, V2::zero()).norm(),
            f_bar: hi.fd1.max(hi.fd2),
            fs_bar: V2::new(hi.fs1, hi.fs2).norm(),
            tl_bar: V2::new(tl[0], tl[1]).norm(),
        }
    }

    /// The controller as it runs (the same for every arm of a sweep, except
    /// the corrective law's disturbance model, see [`Self::controller_for`]).
    pub fn controller_for(&self, arm: &Arm<f64>) -> Controller<f64> {
        let law = match self.kind {
            ControllerKind::Robust => {
                let r = self.robust.expect("validated: robust law present");
                Law::Robust(RobustLaw {
                    k_lower: self.k_lower(),
                    eps_l: r.eps_l,
                    eps_e: r.eps_e,
                    rho_l: match r.rho_l {
                        RhoLForm::Box => RhoL::Box(self.rho_l_box()),
                        RhoLForm::Poly(z) => RhoL::Poly(z),
                    },
                    rho_e: r.rho_e,
                })
            }
            ControllerKind::Corrective => {
                let cr = self.corrective.expect("validated: corrective law present");
                let zero = JointSines::zero();
                Law::Corrective {
                    model: cr.model,
                    model_torque_disturbance: if cr.knows_disturbance { arm.disturbance.torque } else { zero },
                    model_voltage_disturbance: if cr.knows_disturbance { arm.disturbance.voltage } else { zero },
                }
            }
        };
        Controller { alpha: self.alpha, k_l: self.k_l, k_e: self.k_e, law, trajectory: self.trajectory, inv_vs: 1.0 / self.v_s }
    }

    /// The scenario's single arm (true parameters, its disturbances, initial errors).
    pub fn single_arm(&self) -> Arm<f64> {
        Arm { params: self.true_params, disturbance: self.disturbance, e0: self.e0, edot0: self.edot0 }
    }

    /// ε = ε_L + ε_E, 0 for the corrective controller.
    pub fn eps(&self) -> f64 {
        self.robust.map(|r| r.eps_l + r.eps_e).unwrap_or(0.0)
    }
}

fn poly_zeta(ck: &Checker, key: &str, z: [f64; 3]) -> Result<[f64; 3], ScenarioError> {
    for v in z {
        ck.non_negative(key, v)?;
    }
    if z[0] <= 0.0 {
        return Err(ck.err(key, "z0 must be positive (ρ must be positive for the bound to mean anything)"));
    }
    Ok(z)
}

fn sampling_from_raw(ck: &Checker, rs: &RawSampling, nominal: &ArmParams<f64>) -> Result<Sampling, ScenarioError> {
    let method = match rs.method.as_deref().unwrap_or("uniform") {
        "uniform" => SamplingMethod::Uniform,
        "loguniform" => SamplingMethod::LogUniform,
        "corners" => SamplingMethod::Corners,
        "lhs" => SamplingMethod::LatinHypercube,
        other => return Err(ck.err("sampling.method", format!("must be one of uniform, loguniform, corners, lhs; got \"{other}\""))),
    };
    let ranges = ck.param_ranges("sampling", nominal, rs.scale, &rs.ranges, false)?;
    if method == SamplingMethod::LogUniform {
        for (i, r) in ranges.iter().enumerate() {
            if r[0] < r[1] && r[0] <= 0.0 {
                return Err(ck.err(&format!("sampling.ranges.{}", PARAM_NAMES[i]), "loguniform sampling needs a positive lower bound"));
            }
        }
    }
    let signal = |key: &str, r: &Option<RawSignalRanges>| -> Result<Option<SignalRanges>, ScenarioError> {
        let Some(r) = r else { return Ok(None) };
        if r.harmonics == 0 || r.harmonics > MAX_HARMONICS {
            return Err(ck.err(&format!("{key}.harmonics"), format!("must be between 1 and {MAX_HARMONICS}, got {}", r.harmonics)));
        }
        let amp = ck.range(&format!("{key}.amp"), r.amp)?;
        ck.non_negative(&format!("{key}.amp"), amp[0])?;
        let freq = ck.range(&format!("{key}.freq"), r.freq)?;
        ck.non_negative(&format!("{key}.freq"), freq[0])?;
        let phase = ck.range(&format!("{key}.phase"), r.phase.unwrap_or([0.0, std::f64::consts::TAU]))?;
        Ok(Some(SignalRanges { harmonics: r.harmonics, amp, freq, phase }))
    };
    let torque = signal("sampling.torque", &rs.torque)?;
    let voltage = signal("sampling.voltage", &rs.voltage)?;
    let (e0, edot0) = match &rs.initial {
        Some(i) => (
            i.e0.map(|r| ck.range("sampling.initial.e0", r)).transpose()?,
            i.edot0.map(|r| ck.range("sampling.initial.edot0", r)).transpose()?,
        ),
        None => (None, None),
    };
    let arms = rs.arms.unwrap_or(1000);
    if arms == 0 {
        return Err(ck.err("sampling.arms", "must be at least 1"));
    }
    Ok(Sampling { arms, seed: rs.seed.unwrap_or(0), method, ranges, torque, voltage, e0, edot0 })
}
