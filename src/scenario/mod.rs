//! Scenario files: TOML in ([`raw`]), checked once ([`validate`]), a
//! [`Scenario`] out, in which invalid states cannot be represented; the
//! core never re-checks. Every key is documented in `docs/scenarios.md`.

pub(crate) mod arm;
pub(crate) mod chain;
mod drive;
pub(crate) mod keys;
mod raw;
mod validate;

pub use drive::DriveSpec;
pub use keys::key_tables_in;
pub use validate::ScenarioError;
pub(crate) use validate::MAX_ARMS;

use crate::control::theory::{box_inertia_max, box_theory, ParamBox, Theory, TheoryInputs};
use crate::control::{Controller, Law, RhoL, RhoLBox, RobustLaw};
use crate::numeric::V2;
use crate::plant::{ArmParams, Disturbance, JointSines, N_PARAMS, PARAM_NAMES};
use crate::sim::{Arm, Integration};
use std::path::Path;

/// Whether scenario text names an n-link arm (an `[arm]` table).
pub(crate) fn is_chain_text(text: &str) -> bool {
    text.parse::<toml::Table>().is_ok_and(|t| t.contains_key("arm"))
}

/// The text of a scenario file, at most [`validate::MAX_SCENARIO_BYTES`].
pub(crate) fn read_scenario_text(path: &Path) -> Result<String, ScenarioError> {
    let file = path.display().to_string();
    let err = |reason: String| ScenarioError { file: file.clone(), key: "(file)".into(), reason };
    let too_big = |size: String| {
        err(format!("{size} bytes; a scenario file may have at most {} (it is stored in every results file)", validate::MAX_SCENARIO_BYTES))
    };
    let size = std::fs::metadata(path).map_err(|e| err(format!("cannot read: {e}")))?.len();
    if size > validate::MAX_SCENARIO_BYTES as u64 {
        return Err(too_big(format!("is {size}")));
    }
    // The size a file reports is not what it holds (a device reports 0,
    // and /dev/zero never ends): the read itself stops one byte past the cap.
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(validate::MAX_SCENARIO_BYTES as u64 + 1).read_to_end(&mut bytes))
        .map_err(|e| err(format!("cannot read: {e}")))?;
    if bytes.len() > validate::MAX_SCENARIO_BYTES {
        return Err(too_big(format!("holds more than {}", validate::MAX_SCENARIO_BYTES)));
    }
    String::from_utf8(bytes).map_err(|e| err(format!("is not UTF-8 text ({e})")))
}

/// Which of the paper's controllers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerKind {
    /// The corrective controller with an exact or wrong model (eq. 23, 38–41, model.md §4).
    Corrective,
    /// The corrective robust controller (eq. 45–46, model.md §5).
    Robust,
}

impl ControllerKind {
    /// `"corrective"` or `"robust"`, as scenarios and results files spell it.
    pub fn name(&self) -> &'static str {
        match self {
            ControllerKind::Corrective => "corrective",
            ControllerKind::Robust => "robust",
        }
    }
}

/// The form of ρ_L (model.md §5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RhoLForm {
    /// The measurement-based bound from the design box.
    Box,
    /// ζ0 + ζ1‖(e, ė)‖ + ζ2‖(e, ė)‖² (eq. 60).
    Poly([f64; 3]),
}

/// Robust-law settings as written in the scenario (§3, eq. 45–47).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustSpec {
    pub eps_l: f64,
    pub eps_e: f64,
    pub rho_l: RhoLForm,
    /// ρ_E = ζE0 + ζE1‖z‖ + ζE2‖z‖², z = (e, ė, η).
    pub rho_e: [f64; 3],
}

impl RobustSpec {
    /// The law as it runs, given k̲ and the constants of ρ_L's `box` form
    /// (any arm kind's: they are scalars).
    pub(crate) fn law(&self, k_lower: f64, rho_l_box: RhoLBox<f64>) -> RobustLaw<f64> {
        RobustLaw {
            inv_k_lower: 1.0 / k_lower,
            eps_l: self.eps_l,
            eps_e: self.eps_e,
            rho_l: match self.rho_l {
                RhoLForm::Box => RhoL::Box(rho_l_box),
                RhoLForm::Poly(z) => RhoL::Poly(z),
            },
            rho_e: self.rho_e,
            rho_e_constant: self.rho_e[1] == 0.0 && self.rho_e[2] == 0.0,
        }
    }
}

/// Exact-model-law settings (§2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrectiveSpec {
    /// The controller's parameter set p̂.
    pub model: ArmParams<f64>,
    /// Whether T̂_L = T_L and T̂_E = T_E (else both are zero).
    pub knows_disturbance: bool,
}

/// The controller of a scenario: one law with its settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LawSpec {
    Robust(RobustSpec),
    Corrective(CorrectiveSpec),
}

/// How the true parameters of a Monte Carlo arm are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplingMethod {
    /// lo + (hi − lo)·u in each parameter's range.
    Uniform,
    /// exp(ln lo + (ln hi − ln lo)·u): lower bounds must be positive.
    LogUniform,
    /// Every vertex of the box of the varied parameters.
    Corners,
    /// A Latin hypercube: one arm per stratum per parameter.
    LatinHypercube,
}

impl SamplingMethod {
    /// `uniform`, `loguniform`, `corners` or `lhs`, as scenarios spell it.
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

    /// Number of box vertices of the varied parameters (`corners`), saturated.
    pub fn corner_count(&self) -> u64 {
        1u64.checked_shl(self.varied_params().len() as u32).unwrap_or(u64::MAX)
    }

    /// The default arm count: the scenario's, or for `corners` every vertex.
    pub fn default_arms(&self) -> u64 {
        if self.method == SamplingMethod::Corners {
            self.corner_count()
        } else {
            self.arms
        }
    }
}

/// A design parameter a design sweep may vary (model.md §12).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DesignParam {
    /// α of the filtered error r = ė + αe (paper (15), model.md §3).
    Alpha,
    /// k_L, the gain on r in u_L (paper (23), (45)).
    KL,
    /// k_E, the gain on η in u_E (paper (38), model.md §5).
    KE,
    /// ε_L, the boundary layer of the robust term v_L (paper (46)).
    EpsL,
    /// ε_E, the boundary layer of the robust term v_E (model.md §5).
    EpsE,
    /// ζE0, ζE1, ζE2 of ρ_E.
    ZetaE(usize),
    /// The drive's control rate (model.md §14).
    SampleHz,
    /// The drive's delay in samples.
    DelaySamples,
    /// The drive's bus voltage limit.
    VMax,
    /// The drive's current limit.
    IMax,
    /// The encoders' counts per motor revolution.
    EncoderCounts,
    /// The current sensor's noise.
    CurrentNoise,
    /// The box scale s: every sampled parameter range and the design box
    /// scaled by s about the nominal arm ([`Scenario::with_box_scale`]).
    BoxScale,
    /// One parameter's relative range w, in [`PARAM_NAMES`] order: its
    /// sampled range and its design-box range become nominal × [1 − w, 1 + w].
    Range(usize),
}

/// `range.<name>` of every parameter, the names of the [`DesignParam::Range`] axes.
static RANGE_AXIS_NAMES: std::sync::LazyLock<Vec<String>> =
    std::sync::LazyLock::new(|| PARAM_NAMES.iter().map(|n| format!("{RANGE_AXIS_PREFIX}{n}")).collect());

/// The prefix of a [`DesignParam::Range`] axis's name.
const RANGE_AXIS_PREFIX: &str = "range.";

impl DesignParam {
    /// Every design parameter, in column order.
    pub const ALL: [DesignParam; 14] = [
        DesignParam::Alpha,
        DesignParam::KL,
        DesignParam::KE,
        DesignParam::EpsL,
        DesignParam::EpsE,
        DesignParam::ZetaE(0),
        DesignParam::ZetaE(1),
        DesignParam::ZetaE(2),
        DesignParam::SampleHz,
        DesignParam::DelaySamples,
        DesignParam::VMax,
        DesignParam::IMax,
        DesignParam::EncoderCounts,
        DesignParam::CurrentNoise,
    ];

    /// The axes of the box, beside the controller's [`DesignParam::ALL`]:
    /// `box_scale`, then `range.<name>` of every parameter.
    pub fn box_axes() -> impl Iterator<Item = DesignParam> {
        std::iter::once(DesignParam::BoxScale).chain((0..N_PARAMS).map(DesignParam::Range))
    }

    /// Every design parameter: the controller's, then the box's.
    pub fn every() -> impl Iterator<Item = DesignParam> {
        DesignParam::ALL.into_iter().chain(DesignParam::box_axes())
    }

    /// Its key in the key table and the element of the key's value (None
    /// for the box's axes, which set the box rather than one key).
    fn axis(&self) -> Option<(&'static keys::Key, usize)> {
        Some(match self {
            DesignParam::Alpha => (&keys::ALPHA, 0),
            DesignParam::KL => (&keys::K_L, 0),
            DesignParam::KE => (&keys::K_E, 0),
            DesignParam::EpsL => (&keys::EPS_L, 0),
            DesignParam::EpsE => (&keys::EPS_E, 0),
            DesignParam::ZetaE(i) => (&keys::RHO_E, *i),
            DesignParam::SampleHz => (&keys::DRIVE_SAMPLE_HZ, 0),
            DesignParam::DelaySamples => (&keys::DRIVE_DELAY_SAMPLES, 0),
            DesignParam::VMax => (&keys::DRIVE_V_MAX, 0),
            DesignParam::IMax => (&keys::DRIVE_I_MAX, 0),
            DesignParam::EncoderCounts => (&keys::DRIVE_ENCODER_COUNTS, 0),
            DesignParam::CurrentNoise => (&keys::DRIVE_CURRENT_NOISE, 0),
            DesignParam::BoxScale | DesignParam::Range(_) => return None,
        })
    }

    /// Its name in `[design]`, `--design` and the `d_<name>` columns.
    pub fn name(&self) -> &'static str {
        match (self, self.axis()) {
            (_, Some((key, i))) => key.design[i].name,
            (DesignParam::Range(i), None) => RANGE_AXIS_NAMES[*i].as_str(),
            _ => "box_scale",
        }
    }

    /// The parameter of that name (see [`DesignParam::name`]), if any.
    pub fn from_name(name: &str) -> Option<DesignParam> {
        DesignParam::every().find(|p| p.name() == name)
    }

    /// Whether it sets the box (the sampled ranges and the design box)
    /// rather than the controller's gains.
    pub fn sets_box(&self) -> bool {
        self.axis().is_none()
    }

    /// Whether it sets a key of the drive (`[drive]`).
    pub fn sets_drive(&self) -> bool {
        self.axis().is_some_and(|(key, _)| key.tables == ["drive"])
    }

    /// Whether only the robust controller has it.
    pub fn robust_only(&self) -> bool {
        self.axis().is_some_and(|(key, _)| keys::robust_only(key))
    }

    /// What its values must be.
    pub(crate) fn check(&self) -> keys::Check {
        match self.axis() {
            Some((key, i)) => key.design[i].check,
            None if *self == DesignParam::BoxScale => keys::Check::Positive,
            None => keys::Check::NonNegative,
        }
    }

    /// Sets it in `s`: through its key's slot, or (the box's axes) the
    /// sampled ranges and the design box.
    fn set(&self, s: &mut Scenario, v: f64) {
        match (self, self.axis()) {
            (_, Some((key, i))) => {
                if let Some(slot) = key.slot {
                    (slot.set)(s, i, v);
                }
            }
            (DesignParam::Range(i), None) => {
                let (design_box, ranges) = s.box_with_range(*i, v);
                s.set_box(design_box, ranges);
            }
            _ => {
                let (design_box, ranges) = s.scaled_box(v);
                s.set_box(design_box, ranges);
            }
        }
    }
}

/// How the listed values of a design sweep combine into designs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GridKind {
    /// Every combination (the default).
    Factorial,
    /// The i-th value of every list together (equal-length lists).
    Zip,
}

/// The designs of a design sweep: each one a value for every varied parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct DesignGrid {
    pub params: Vec<DesignParam>,
    pub kind: GridKind,
    /// One row per design, values in `params` order.
    pub designs: Vec<Vec<f64>>,
}

impl DesignGrid {
    /// The designs of `values` (one list per parameter) combined by `kind`;
    /// the first parameter varies slowest.
    pub fn new(values: Vec<(DesignParam, Vec<f64>)>, kind: GridKind) -> DesignGrid {
        let params = values.iter().map(|v| v.0).collect();
        let designs = match kind {
            GridKind::Zip => (0..values.first().map_or(0, |v| v.1.len())).map(|i| values.iter().map(|v| v.1[i]).collect()).collect(),
            GridKind::Factorial => values.iter().fold(vec![Vec::new()], |acc, (_, list)| {
                acc.iter().flat_map(|d| list.iter().map(move |v| [&d[..], &[*v]].concat())).collect()
            }),
        };
        DesignGrid { params, kind, designs }
    }

    pub fn len(&self) -> usize {
        self.designs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.designs.is_empty()
    }
}

/// A validated scenario: built only by validation (`load`, `parse`) and
/// changed only by the `with_…` methods, which validate again; read through
/// its accessors, named as its fields.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    name: String,
    description: String,
    /// The file's text, recorded in results metadata.
    source_text: String,
    nominal: ArmParams<f64>,
    true_params: ArmParams<f64>,
    design_box: ParamBox,
    /// Designer's margin on the disturbance amplitudes (single runs).
    disturbance_scale: f64,
    /// α of r = ė + αe (eq. 15).
    alpha: f64,
    k_l: f64,
    k_e: f64,
    law: LawSpec,
    trajectory: JointSines<f64>,
    disturbance: Disturbance<f64>,
    e0: V2<f64>,
    edot0: V2<f64>,
    v_s: f64,
    dt: f64,
    t_end: f64,
    t_tail: f64,
    divergence_limit: f64,
    sampling: Option<Sampling>,
    /// The designs of a design sweep (`[design]`), if any.
    design: Option<DesignGrid>,
    /// The drive between law and motor (`[drive]`, model.md §14); None:
    /// the paper's ideal loop.
    drive: Option<DriveSpec>,
}

/// Command-line overrides of dt and T on a scenario's [dt, T, t_tail]
/// (both arm kinds): the tail keeps its share of a new horizon, and the
/// same horizon keeps it as it was (rescaling could move it by an ulp, and
/// a rerun's tail by a step). The caller re-validates.
pub(crate) fn override_horizon([dt, t_end, t_tail]: [&mut f64; 3], new_dt: Option<f64>, new_t_end: Option<f64>) {
    let tail_fraction = *t_tail / *t_end;
    if let Some(new_dt) = new_dt {
        *dt = new_dt;
    }
    if let Some(t) = new_t_end.filter(|t| t.to_bits() != t_end.to_bits()) {
        *t_end = t;
        *t_tail = tail_fraction * t;
    }
}

impl Scenario {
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
    /// The nominal parameters p̂, the controller's model.
    pub fn nominal(&self) -> ArmParams<f64> {
        self.nominal
    }
    /// The true parameters of the single arm.
    pub fn true_params(&self) -> ArmParams<f64> {
        self.true_params
    }
    /// The design box of the parameters, the ranges the robust controller's ρ is built for.
    pub fn design_box(&self) -> ParamBox {
        self.design_box
    }
    /// Designer's margin on the disturbance amplitudes (single runs).
    pub fn disturbance_scale(&self) -> f64 {
        self.disturbance_scale
    }
    /// α of r = ė + αe (eq. 15) [1/s].
    pub fn alpha(&self) -> f64 {
        self.alpha
    }
    /// k_L, the gain on r (eq. 23, 45).
    pub fn k_l(&self) -> f64 {
        self.k_l
    }
    /// k_E, the gain on η (eq. 38–41, 46).
    pub fn k_e(&self) -> f64 {
        self.k_e
    }
    /// The controller: its law and settings.
    pub fn law(&self) -> LawSpec {
        self.law
    }
    /// The desired trajectory q_d(t) (model.md §2).
    pub fn trajectory(&self) -> JointSines<f64> {
        self.trajectory
    }
    /// The true disturbances T_L(t), T_E(t) of the single arm.
    pub fn disturbance(&self) -> Disturbance<f64> {
        self.disturbance
    }
    /// e(0) \[rad\].
    pub fn e0(&self) -> V2<f64> {
        self.e0
    }
    /// ė(0) [rad/s].
    pub fn edot0(&self) -> V2<f64> {
        self.edot0
    }
    /// v_s, the Coulomb friction's smoothing velocity [rad/s] (model.md §1).
    pub fn v_s(&self) -> f64 {
        self.v_s
    }
    /// RK4 step size dt \[s\].
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Horizon T \[s\].
    pub fn t_end(&self) -> f64 {
        self.t_end
    }
    /// Start of the tail window of the ultimate-bound statistics \[s\].
    pub fn t_tail(&self) -> f64 {
        self.t_tail
    }
    /// Divergence threshold on the state (model.md §8).
    pub fn divergence_limit(&self) -> f64 {
        self.divergence_limit
    }
    /// The Monte Carlo sampling (`[sampling]`), if any.
    pub fn sampling(&self) -> Option<&Sampling> {
        self.sampling.as_ref()
    }
    /// The designs of a design sweep (`[design]`), if any.
    pub fn design(&self) -> Option<&DesignGrid> {
        self.design.as_ref()
    }
    /// The drive (`[drive]`), if any.
    pub fn drive(&self) -> Option<&DriveSpec> {
        self.drive.as_ref()
    }
    /// The drive to set a key of (a design axis), the ideal one where the
    /// scenario has none.
    pub(crate) fn drive_mut(&mut self) -> &mut DriveSpec {
        self.drive.get_or_insert_with(DriveSpec::default)
    }
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = read_scenario_text(path)?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and validates scenario text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
        validate::parse(text, file)
    }

    /// The text of a scenario whose single arm is `arm`: this scenario's
    /// file with `[plant.true]`, `[disturbance]` and `[initial]` set to the
    /// arm's values, its gains, ε and ρ_E and its integration settings as
    /// resolved (a design's values and overrides included) and no `[design]`. `[sampling]` stays: the designer's
    /// disturbance bound t̄_L is taken from it, so the controller is the one
    /// the sweep ran. Every number is written so that it reads back exactly.
    pub fn single_arm_text(&self, arm: &Arm<f64>, name: &str, header: &str) -> Result<String, String> {
        use toml::{Table, Value};
        let mut doc: Table = self.source_text.parse().map_err(|e| format!("the scenario's own text does not parse: {e}"))?;
        doc.insert("name".into(), name.into());
        doc.remove("design");
        let table = |pairs: Vec<(&str, Value)>| Value::Table(pairs.into_iter().map(|(k, v)| (k.to_string(), v)).collect());
        let truth: Vec<(&str, Value)> = PARAM_NAMES.iter().zip(arm.params.to_array()).map(|(n, v)| (*n, v.into())).collect();
        doc.entry("plant")
            .or_insert_with(|| Value::Table(Table::new()))
            .as_table_mut()
            .ok_or("[plant] is not a table")?
            .insert("true".into(), table(truth));
        let signal = |s: &JointSines<f64>| {
            let joint = |j: usize| {
                Value::Array(
                    (0..s.harmonics)
                        .map(|h| {
                            let sines = &s.joint[j];
                            table(vec![("amp", sines.amp[h].into()), ("freq", sines.freq[h].into()), ("phase", sines.phase[h].into())])
                        })
                        .collect(),
                )
            };
            table(vec![("joint1", joint(0)), ("joint2", joint(1))])
        };
        let mut disturbance = Vec::new();
        for (key, s) in [("torque", &arm.disturbance.torque), ("voltage", &arm.disturbance.voltage)] {
            if s.harmonics > 0 {
                disturbance.push((key, signal(s)));
            }
        }
        doc.remove("disturbance");
        if !disturbance.is_empty() {
            doc.insert("disturbance".into(), table(disturbance));
        }
        let pair = |v: V2<f64>| Value::Array(vec![v.x.into(), v.y.into()]);
        doc.insert("initial".into(), table(vec![("e0", pair(arm.e0)), ("edot0", pair(arm.edot0))]));
        // The box, where a design's box axes changed it from the text's.
        let own = Scenario::parse(&self.source_text, "the scenario's own text").ok();
        let own_box = own.as_ref().map(|o| (o.design_box, o.sampling.as_ref().map(|s| s.ranges)));
        let this_box = (self.design_box, self.sampling.as_ref().map(|s| s.ranges));
        if own_box != Some(this_box) {
            let (lo, hi) = (self.design_box.lo.to_array(), self.design_box.hi.to_array());
            write_ranges(&mut doc, "design_box", &std::array::from_fn(|i| [lo[i], hi[i]]))?;
            if let Some(r) = &this_box.1 {
                write_ranges(&mut doc, "sampling", r)?;
            }
        }
        self.write_slots(&mut doc)?;
        if self.drive.is_some() {
            // The arm's own noise: a rerun draws what the sweep drew.
            let drive = doc.get_mut("drive").and_then(Value::as_table_mut).ok_or("[drive] is not a table")?;
            let stream =
                |v: u64| i64::try_from(v).map(Value::Integer).map_err(|_| format!("the noise stream's {v} exceeds a TOML integer"));
            drive.insert("noise_stream".into(), Value::Array(vec![stream(arm.stream.0)?, stream(arm.stream.1)?]));
        }
        let body = toml::to_string(&doc).map_err(|e| format!("cannot write the scenario: {e}"))?;
        Ok(format!("{header}{body}"))
    }

    /// Writes into `doc` the values a design or an override may have
    /// changed, as this scenario resolved them.
    fn write_slots(&self, doc: &mut toml::Table) -> Result<(), String> {
        use toml::{Table, Value};
        for key in keys::KEYS {
            if let Some(value) = key.slot.and_then(|slot| (slot.get)(self)) {
                let mut table = &mut *doc;
                for name in key.tables[0].split('.') {
                    table = table
                        .entry(name)
                        .or_insert_with(|| Value::Table(Table::new()))
                        .as_table_mut()
                        .ok_or_else(|| format!("[{}] is not a table", key.tables[0]))?;
                }
                match (table.get_mut(key.name).and_then(Value::as_table_mut), value) {
                    (Some(written), Value::Table(parts)) => written.extend(parts),
                    (_, value) => {
                        table.insert(key.name.to_string(), value);
                    }
                }
            }
        }
        Ok(())
    }

    /// Which controller the law is.
    pub fn kind(&self) -> ControllerKind {
        match self.law {
            LawSpec::Robust(_) => ControllerKind::Robust,
            LawSpec::Corrective(_) => ControllerKind::Corrective,
        }
    }

    /// The robust law's settings, None for the corrective one.
    pub fn robust(&self) -> Option<&RobustSpec> {
        match &self.law {
            LawSpec::Robust(r) => Some(r),
            LawSpec::Corrective(_) => None,
        }
    }

    /// The corrective law's settings, None for the robust one.
    pub fn corrective(&self) -> Option<&CorrectiveSpec> {
        match &self.law {
            LawSpec::Corrective(c) => Some(c),
            LawSpec::Robust(_) => None,
        }
    }

    /// Applies command-line overrides of dt and T (the tail keeps its share
    /// of the horizon) and re-validates.
    pub fn with_overrides(mut self, dt: Option<f64>, t_end: Option<f64>) -> Result<Scenario, ScenarioError> {
        override_horizon([&mut self.dt, &mut self.t_end, &mut self.t_tail], dt, t_end);
        let name = format!("scenario {} (command-line overrides)", self.name);
        validate::check_integration(&mut self, &name, false)?;
        Ok(self)
    }

    /// The scenario of each design of its grid, in order (the scenario
    /// itself when it has no grid).
    pub fn designs(&self) -> Vec<Scenario> {
        match &self.design {
            Some(grid) => (0..grid.len()).map(|d| self.with_design(grid, d)).collect(),
            None => vec![self.clone()],
        }
    }

    /// Replaces the scenario's design grid by `values` (names and values as
    /// `--design` gives them), checked as the `[design]` table is.
    pub fn with_design_grid(mut self, values: &[(String, Vec<f64>)], zip: bool) -> Result<Scenario, ScenarioError> {
        self.design = Some(validate::design_grid_from(&self, values, zip)?);
        Ok(self)
    }

    /// Replaces the scenario's design grid by `grid` (one a run record
    /// gives back), checked as the `[design]` table is.
    pub fn with_grid(mut self, grid: Option<DesignGrid>) -> Result<Scenario, ScenarioError> {
        if let Some(g) = &grid {
            validate::check_grid(&self, g)?;
        }
        self.design = grid;
        Ok(self)
    }

    /// Sets keys by their dotted names (those a run may change after the
    /// file is read: the gains, ε, `integration.dt`, `integration.t_end`,
    /// `integration.t_tail`) and validates again.
    pub fn with_values(mut self, values: &[(&str, f64)]) -> Result<Scenario, ScenarioError> {
        let file = format!("scenario {} (overrides)", self.name);
        for (path, v) in values {
            let slot = keys::KEYS
                .iter()
                .find(|k| k.path() == *path && k.design.len() <= 1)
                .and_then(|k| k.slot)
                .ok_or_else(|| ScenarioError { file: file.clone(), key: path.to_string(), reason: "cannot be set here".into() })?;
            (slot.set)(&mut self, 0, *v);
        }
        validate::recheck(&mut self, &file)?;
        Ok(self)
    }

    /// This scenario under design `d` of its grid: the design's values in
    /// place of the controller's (and of its box: `box_scale` first, then
    /// each `range.<name>`, whatever the grid's order).
    pub fn with_design(&self, grid: &DesignGrid, d: usize) -> Scenario {
        let mut s = self.clone();
        // Validation refuses robust-only parameters on the corrective law,
        // whose slots set nothing.
        let mut values: Vec<(DesignParam, f64)> = grid.params.iter().copied().zip(grid.designs[d].iter().copied()).collect();
        values.sort_by_key(|(p, _)| match p {
            DesignParam::BoxScale => 0,
            DesignParam::Range(_) => 1,
            _ => 2,
        });
        for (p, v) in values {
            p.set(&mut s, v);
        }
        s
    }

    /// The design box and the sampled ranges scaled by `s` about the
    /// nominal arm: a range [lo, hi] about nominal n becomes
    /// [n − s(n − lo), n + s(hi − n)] (±50% becomes ±50·s%); a range of one
    /// value stays as it is (what is not sampled stays fixed).
    pub(crate) fn scaled_box(&self, s: f64) -> (ParamBox, Option<[[f64; 2]; N_PARAMS]>) {
        let nominal = self.nominal.to_array();
        let about = |r: [f64; 2], n: f64| if r[0] == r[1] || s == 1.0 { r } else { [n - s * (n - r[0]), n + s * (r[1] - n)] };
        let (lo, hi) = (self.design_box.lo.to_array(), self.design_box.hi.to_array());
        let design = std::array::from_fn::<_, N_PARAMS, _>(|i| about([lo[i], hi[i]], nominal[i]));
        let design_box = ParamBox { lo: ArmParams::from_array(design.map(|r| r[0])), hi: ArmParams::from_array(design.map(|r| r[1])) };
        let ranges = self.sampling.as_ref().map(|sm| std::array::from_fn(|i| about(sm.ranges[i], nominal[i])));
        (design_box, ranges)
    }

    /// The design box and the sampled ranges with parameter `i`'s range
    /// nominal × [1 − w, 1 + w] in both.
    pub(crate) fn box_with_range(&self, i: usize, w: f64) -> (ParamBox, Option<[[f64; 2]; N_PARAMS]>) {
        let n = self.nominal.to_array()[i];
        let range = [n * (1.0 - w), n * (1.0 + w)];
        let (mut lo, mut hi) = (self.design_box.lo.to_array(), self.design_box.hi.to_array());
        (lo[i], hi[i]) = (range[0], range[1]);
        let design_box = ParamBox { lo: ArmParams::from_array(lo), hi: ArmParams::from_array(hi) };
        let ranges = self.sampling.as_ref().map(|sm| {
            let mut r = sm.ranges;
            r[i] = range;
            r
        });
        (design_box, ranges)
    }

    fn set_box(&mut self, design_box: ParamBox, ranges: Option<[[f64; 2]; N_PARAMS]>) {
        self.design_box = design_box;
        if let (Some(sm), Some(r)) = (self.sampling.as_mut(), ranges) {
            sm.ranges = r;
        }
    }

    /// This scenario with its box scaled by `s` about the nominal arm
    /// ([`Scenario::scaled_box`]: every sampled parameter range and the
    /// design box, so that a `box` ρ_L and the theory's A_box are the
    /// scaled box's), as a scenario of its own: its text writes every
    /// range out and its name gets `-box<s>`, so that its outputs never
    /// collide with the scenario's own. Disturbance and initial-error
    /// ranges are not the box and stay. Validated as a file is: a scale
    /// that takes a positive parameter's lower bound to zero is refused,
    /// naming it. The gains and integration settings are written as
    /// resolved (overrides kept); a `--design` grid is applied after it.
    pub fn with_box_scale(&self, s: f64) -> Result<Scenario, ScenarioError> {
        let file = format!("scenario {} with --box-scale {s}", self.name);
        if !(s.is_finite() && s > 0.0) {
            return Err(ScenarioError { file, key: "--box-scale".into(), reason: format!("must be a positive number, got {s}") });
        }
        let (design_box, ranges) = self.scaled_box(s);
        let header = format!(
            "# {}, its box scaled by {s} about the nominal arm (`--box-scale {s}`): every sampled parameter range and the design box.\n",
            self.name
        );
        let text = self
            .text_with_box(&design_box, ranges.as_ref(), Some(&format!("{}-box{s}", self.name)), &header)
            .map_err(|reason| ScenarioError { file: file.clone(), key: "(text)".into(), reason })?;
        Scenario::parse(&text, &file)
    }

    /// This scenario with design axes set, one value each (names and
    /// values as `--design` gives them, checked as it checks them; not the
    /// box's axes), as a scenario of its own named `name`: its text, after
    /// `header`, writes the gains, ε, ρ_E and the drive as resolved.
    /// Validated as a file is.
    pub(crate) fn with_axis_values(&self, values: &[(String, f64)], name: &str, header: &str) -> Result<Scenario, ScenarioError> {
        let file = format!("scenario {} with {}", self.name, values.iter().map(|(n, v)| format!("{n}={v}")).collect::<Vec<_>>().join(", "));
        let text_error = |reason: String| ScenarioError { file: file.clone(), key: "(text)".into(), reason };
        let lists: Vec<(String, Vec<f64>)> = values.iter().map(|(n, v)| (n.clone(), vec![*v])).collect();
        let grid = validate::design_grid_from(self, &lists, false)?;
        if let Some(p) = grid.params.iter().find(|p| p.sets_box()) {
            return Err(ScenarioError {
                file,
                key: p.name().into(),
                reason: "sets the box: use box_scale, or the [sampling] ranges by their dotted paths".into(),
            });
        }
        let set = self.with_design(&grid, 0);
        let mut doc: toml::Table =
            set.source_text.parse().map_err(|e| text_error(format!("the scenario's own text does not parse: {e}")))?;
        doc.insert("name".into(), name.into());
        set.write_slots(&mut doc).map_err(text_error)?;
        let text = format!("{header}{}", toml::to_string(&doc).map_err(|e| text_error(e.to_string()))?);
        Scenario::parse(&text, &file)
    }

    /// Whether `design_box` and `ranges` are a box this scenario can take
    /// (the checks of a file's), as a design's box axes set them: the
    /// scenario with them written out, read back.
    pub(crate) fn check_box(&self, design_box: &ParamBox, ranges: Option<&[[f64; 2]; N_PARAMS]>, what: &str) -> Result<(), ScenarioError> {
        let file = format!("scenario {} under {what}", self.name);
        let text = self.text_with_box(design_box, ranges, None, "").map_err(|reason| ScenarioError {
            file: file.clone(),
            key: "(text)".into(),
            reason,
        })?;
        Scenario::parse(&text, &file).map(|_| ())
    }

    /// The scenario's text with `[design_box]` and `[sampling]` giving every
    /// parameter's range (`ranges`, no `scale`), after `header`: renamed
    /// `name` where given, else (a design's box, checked alone) without its
    /// `[design]`.
    fn text_with_box(
        &self,
        design_box: &ParamBox,
        ranges: Option<&[[f64; 2]; N_PARAMS]>,
        name: Option<&str>,
        header: &str,
    ) -> Result<String, String> {
        use toml::Table;
        let mut doc: Table = self.source_text.parse().map_err(|e| format!("the scenario's own text does not parse: {e}"))?;
        match name {
            Some(name) => {
                doc.insert("name".into(), name.into());
                // Its gains and integration settings as resolved (overrides included).
                self.write_slots(&mut doc)?;
            }
            None => {
                doc.remove("design");
            }
        }
        let (lo, hi) = (design_box.lo.to_array(), design_box.hi.to_array());
        write_ranges(&mut doc, "design_box", &std::array::from_fn(|i| [lo[i], hi[i]]))?;
        if let Some(r) = ranges {
            write_ranges(&mut doc, "sampling", r)?;
        }
        let body = toml::to_string(&doc).map_err(|e| format!("cannot write the scenario: {e}"))?;
        Ok(format!("{header}{body}"))
    }

    /// The fixed-step integration of dt, T, t_tail and the divergence threshold.
    pub fn integration(&self) -> Integration {
        Integration::new(self.dt, self.t_end, self.t_tail, self.divergence_limit)
    }

    /// k̲: the smallest lower bound of the torque constants in the box.
    pub fn k_lower(&self) -> f64 {
        self.design_box.lo.K1.min(self.design_box.lo.K2)
    }

    /// ε = ε_L + ε_E, 0 for the corrective controller.
    pub fn eps(&self) -> f64 {
        self.robust().map_or(0.0, |r| r.eps_l + r.eps_e)
    }

    /// The largest torque-disturbance amplitudes the designer allows for,
    /// per joint: the sampling range's upper end in a sweep, else the
    /// scenario's amplitudes times `disturbance_scale`.
    pub fn torque_amplitude_bound(&self) -> [f64; 2] {
        match self.sampling.as_ref().and_then(|s| s.torque) {
            Some(r) => [r.harmonics as f64 * r.amp[0].abs().max(r.amp[1].abs()); 2],
            None => [0, 1].map(|j| self.disturbance_scale * self.disturbance.torque.joint[j].amplitude_sum()),
        }
    }

    /// The constants of ρ_L's `box` form (model.md §5).
    pub fn rho_l_box(&self) -> RhoLBox<f64> {
        let hi = &self.design_box.hi;
        let tl = self.torque_amplitude_bound();
        RhoLBox {
            m_bar: box_inertia_max(&self.design_box),
            c_bar: 3f64.sqrt() * hi.m2 * hi.l1 * hi.l2,
            g_bar: crate::plant::gravity(hi, V2::zero()).norm(),
            f_bar: hi.fd1.max(hi.fd2),
            fs_bar: V2::new(hi.fs1, hi.fs2).norm(),
            tl_bar: V2::new(tl[0], tl[1]).norm(),
        }
    }

    /// The controller as it runs on `arm` (the same for every arm of a sweep,
    /// but for the corrective law's disturbance model when it knows the
    /// arm's disturbances).
    pub fn controller_for(&self, arm: &Arm<f64>) -> Controller<f64> {
        let law = match &self.law {
            LawSpec::Robust(r) => Law::Robust(r.law(self.k_lower(), self.rho_l_box())),
            LawSpec::Corrective(cr) => {
                let zero = JointSines::zero();
                Law::Corrective {
                    model: cr.model,
                    model_torque_disturbance: if cr.knows_disturbance { arm.disturbance.torque } else { zero },
                    model_voltage_disturbance: if cr.knows_disturbance { arm.disturbance.voltage } else { zero },
                }
            }
        };
        let has_coulomb = |p: &crate::plant::ArmParams<f64>| p.fs1 != 0.0 || p.fs2 != 0.0;
        let coulomb = has_coulomb(&arm.params) || matches!(&law, Law::Corrective { model, .. } if has_coulomb(model));
        let drive = self.drive.as_ref().map(|d| {
            let n = &self.nominal;
            d.build::<crate::plant::PaperArm>(self.dt, n.resistance(), n.torque_constant(), V2::new(1.0, 1.0))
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

    /// The scenario's single arm (true parameters, its disturbances, initial
    /// errors, and its drive's noise stream).
    pub fn single_arm(&self) -> Arm<f64> {
        let stream = self.drive.as_ref().and_then(|d| d.noise_stream).unwrap_or((0, 0));
        Arm { stream, ..Arm::new(self.true_params, self.disturbance, self.e0, self.edot0) }
    }

    /// ‖x(0)‖ = ‖(r(0), η(0))‖ = ‖ė0 + αe0‖, since η(0) = 0 by construction.
    pub fn initial_x_norm(&self, arm: &Arm<f64>) -> f64 {
        (arm.edot0 + arm.e0.scale(self.alpha)).norm()
    }

    /// Theorem inputs for an arm of this scenario, given ‖x(0)‖.
    /// Robust: Theorem 3.1. Corrective: Theorem 2.1 (exact model), ε = 0 and
    /// λ3 = min(k_L, k_E) (eq. 29) through k̲ = the arm's smallest K.
    pub fn theory_inputs(&self, x0_norm: f64, k_min_true: f64) -> TheoryInputs {
        let (k_lower, eps) = match self.kind() {
            ControllerKind::Robust => (self.k_lower(), self.eps()),
            ControllerKind::Corrective => (k_min_true, 0.0),
        };
        TheoryInputs { alpha: self.alpha, k_l: self.k_l, k_e: self.k_e, k_lower, eps, x0_norm }
    }

    /// Theorem 3.1 for an arm (robust controller only: the corrective one has
    /// no ultimate bound to check).
    pub fn arm_theory(&self, arm: &Arm<f64>) -> Option<Theory> {
        (self.kind() == ControllerKind::Robust)
            .then(|| crate::control::theory::arm_theory(&arm.params, &self.theory_inputs(self.initial_x_norm(arm), 0.0)))
    }

    /// Where the single run's true arm leaves the design box, described
    /// (`plant.true.R2: value … lies outside the design box […]`); None
    /// where it lies in it, as Theorem 3.1 assumes.
    pub(crate) fn true_arm_outside_box(&self) -> Option<String> {
        validate::outside_box(&self.design_box, &self.true_params).map(|(name, what)| format!("{}.{name}: {what}", keys::TRUE.path()))
    }

    /// The designer's prediction from the box (robust only), for zero
    /// initial errors (x(0) = 0).
    pub fn box_theory(&self) -> Option<Theory> {
        (self.kind() == ControllerKind::Robust).then(|| box_theory(&self.design_box, &self.theory_inputs(0.0, 0.0)))
    }

    /// The names of the true parameters that a sweep of this scenario varies.
    pub fn varied_param_names(&self) -> Vec<&'static str> {
        self.sampling.as_ref().map_or_else(Vec::new, |s| s.varied_params().into_iter().map(|i| PARAM_NAMES[i]).collect())
    }
}

/// `[table]` of `doc` giving every parameter's range (`ranges`), in place
/// of its `scale` and `ranges`: each number written reads back exactly.
fn write_ranges(doc: &mut toml::Table, table: &str, ranges: &[[f64; 2]; N_PARAMS]) -> Result<(), String> {
    use toml::Value;
    let t = doc
        .entry(table)
        .or_insert_with(|| Value::Table(toml::Table::new()))
        .as_table_mut()
        .ok_or_else(|| format!("[{table}] is not a table"))?;
    t.remove("scale");
    let written = PARAM_NAMES.iter().zip(ranges).map(|(n, r)| (n.to_string(), Value::Array(vec![r[0].into(), r[1].into()]))).collect();
    t.insert("ranges".into(), Value::Table(written));
    Ok(())
}

#[cfg(test)]
mod box_tests {
    use super::*;

    fn main_job() -> Scenario {
        Scenario::parse(include_str!("../../scenarios/mc_robust_box50.toml"), "mc_robust_box50").unwrap()
    }

    #[test]
    fn a_box_scale_moves_every_bound_s_times_as_far_from_nominal() {
        let base = main_job();
        let scaled = base.with_box_scale(1.4).unwrap();
        assert_eq!(scaled.name(), "mc_robust_box50-box1.4");
        let n = base.nominal().to_array();
        let (lo, hi) = (base.design_box().lo.to_array(), base.design_box().hi.to_array());
        let (lo2, hi2) = (scaled.design_box().lo.to_array(), scaled.design_box().hi.to_array());
        for i in 0..N_PARAMS {
            assert_eq!(lo2[i], n[i] - 1.4 * (n[i] - lo[i]), "{}", PARAM_NAMES[i]);
            assert_eq!(hi2[i], n[i] + 1.4 * (hi[i] - n[i]), "{}", PARAM_NAMES[i]);
            let (r, r2) = (base.sampling().unwrap().ranges[i], scaled.sampling().unwrap().ranges[i]);
            if r[0] == r[1] {
                assert_eq!(r2, r, "an unsampled parameter stays");
            } else {
                assert!(((r2[1] - r2[0]) - 1.4 * (r[1] - r[0])).abs() <= 1e-15 * n[i].abs().max(1.0));
            }
        }
        // The controller is the scaled box's: its k̲ and A_box follow it.
        assert!(scaled.k_lower() < base.k_lower());
        assert!(scaled.box_theory().unwrap().a > base.box_theory().unwrap().a);
        // Its text is a scenario that reads back as itself.
        assert_eq!(Scenario::parse(scaled.source_text(), "scaled").unwrap(), scaled);
        // The scale 1 is the scenario itself, up to its name.
        let one = base.with_box_scale(1.0).unwrap();
        assert_eq!((one.design_box(), one.sampling().unwrap().ranges), (base.design_box(), base.sampling().unwrap().ranges));
    }

    #[test]
    fn overrides_before_a_box_scale_are_kept() {
        let base = main_job().with_overrides(Some(5e-5), Some(2.0)).unwrap();
        let scaled = base.with_box_scale(0.5).unwrap();
        assert_eq!((scaled.dt(), scaled.t_end(), scaled.t_tail()), (base.dt(), base.t_end(), base.t_tail()));
    }

    #[test]
    fn a_designs_box_is_written_into_its_single_arm_text() {
        let base = main_job().with_design_grid(&[("box_scale".into(), vec![0.5, 1.5])], false).unwrap();
        let designs = base.designs();
        let arm = designs[1].single_arm();
        let text = designs[1].single_arm_text(&arm, "one", "").unwrap();
        let single = Scenario::parse(&text, "one").unwrap();
        assert_eq!(single.design_box(), designs[1].design_box());
        assert_eq!(single.controller_for(&arm), designs[1].controller_for(&arm));
        // The unscaled design's text keeps the file's own box form.
        let text0 =
            base.with_design_grid(&[("k_l".into(), vec![5.0])], false).unwrap().designs()[0].single_arm_text(&arm, "two", "").unwrap();
        assert!(!text0.contains("[design_box.ranges]"), "{text0}");
    }
}
