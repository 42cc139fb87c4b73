//! From raw TOML to a [`Scenario`]: every value checked once, every error
//! naming the file, the key and the reason.

use super::keys::*;
use super::raw::*;
use super::{
    CorrectiveSpec, DesignGrid, DesignParam, GridKind, LawSpec, RhoLForm, RobustSpec, Sampling, SamplingMethod, Scenario, SignalRanges,
};
use crate::control::theory::ParamBox;
use crate::numeric::V2;
use crate::plant::model::{Scale, Sign, PARAMS};
use crate::plant::{ArmParams, Disturbance, JointSines, MAX_HARMONICS, N_PARAMS, PARAM_NAMES};
use std::collections::BTreeMap;

/// A scenario that failed to load: which file, which key, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {key}: {reason}")]
pub struct ScenarioError {
    /// The scenario file: its path, or the name given to [`crate::Scenario::parse`].
    pub file: String,
    /// The offending key, dotted (`sampling.arms`).
    pub key: String,
    /// What is wrong with it.
    pub reason: String,
}

/// The most arms a sweep takes (2^40 ≈ 1.1·10^12): beyond it, arm indices
/// and the Latin hypercube's permutation would need more than 64 bits of room.
pub(crate) const MAX_ARMS: u64 = 1 << 40;

/// The most RK4 steps a run takes.
pub(crate) const MAX_STEPS: f64 = 1e10;

/// The most designs a design sweep takes.
pub(super) const MAX_DESIGNS: usize = 10_000;

/// Largest scenario text: it is stored in every results file.
pub(super) const MAX_SCENARIO_BYTES: usize = 1 << 20;

/// The largest phase of a signal, fixed or a sampled range's bound \[rad\].
/// ω t + φ is evaluated by polynomials accurate to |x| ≈ 1e5 (f64) and
/// 1e4 (f32) after range reduction (numeric/soft_math.rs): a phase far
/// beyond would give wrong sines, or, sampled over a range too wide for
/// its width to be a number, NaN, and so a false divergence. Phases are
/// refused beyond it rather than reduced modulo 2π, which would change the
/// bits of every run whose phases lie outside [0, 2π).
pub(super) const MAX_PHASE: f64 = 1000.0;

/// Longest scenario name (it becomes a file name, with suffixes).
const MAX_NAME_LEN: usize = 100;

pub(super) struct Checker<'a> {
    pub file: &'a str,
}

impl Checker<'_> {
    pub(super) fn err(&self, key: &str, reason: impl Into<String>) -> ScenarioError {
        ScenarioError { file: self.file.to_string(), key: key.to_string(), reason: reason.into() }
    }

    /// A number key's value, its default where absent, checked as its row says.
    pub(super) fn number(&self, key: &Key, v: Option<f64>) -> Result<f64, ScenarioError> {
        let path = key.path();
        let v = v.unwrap_or_else(|| key.default_f64());
        match key.check {
            Check::Any => self.finite(&path, v),
            Check::Positive => self.positive(&path, v),
            Check::NonNegative => self.non_negative(&path, v),
            Check::AtLeastOne(why) => {
                self.positive(&path, v)?;
                if v < 1.0 {
                    return Err(self.err(&path, format!("must be at least 1 ({why}), got {v}")));
                }
                Ok(v)
            }
        }
    }

    pub(super) fn finite(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be a finite number, got {v}")))
        }
    }

    /// A phase: finite and at most [`MAX_PHASE`] in magnitude.
    pub(super) fn phase(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        self.finite(key, v)?;
        if v.abs() <= MAX_PHASE {
            Ok(v)
        } else {
            Err(self.err(key, format!("must lie in [-{MAX_PHASE}, {MAX_PHASE}] rad (an angle: give it modulo 2π), got {v}")))
        }
    }

    pub(super) fn positive(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        self.finite(key, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be positive, got {v}")))
        }
    }

    pub(super) fn non_negative(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        self.finite(key, v)?;
        if v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must not be negative, got {v}")))
        }
    }

    /// A list of exactly N numbers.
    pub(super) fn exactly<const N: usize>(&self, key: &str, v: &[f64], what: &str) -> Result<[f64; N], ScenarioError> {
        <[f64; N]>::try_from(v).map_err(|_| self.err(key, format!("must be {what} ({N} numbers), got {} numbers", v.len())))
    }

    /// `[lo, hi]` with both finite and lo ≤ hi.
    pub(super) fn range(&self, key: &str, r: &[f64]) -> Result<[f64; 2], ScenarioError> {
        let r: [f64; 2] = self.exactly(key, r, "[lo, hi]")?;
        self.finite(key, r[0])?;
        self.finite(key, r[1])?;
        if r[0] > r[1] {
            return Err(self.err(key, format!("lower bound {} exceeds upper bound {}", r[0], r[1])));
        }
        Ok(r)
    }

    /// A per-joint pair of finite numbers.
    fn pair(&self, key: &str, v: &[f64]) -> Result<[f64; 2], ScenarioError> {
        let p: [f64; 2] = self.exactly(key, v, "one value per joint")?;
        self.finite(key, p[0])?;
        self.finite(key, p[1])?;
        Ok(p)
    }

    /// Physical parameters: every one finite, and positive or non-negative
    /// as the parameter table says.
    fn params(&self, table: &str, p: &ArmParams<f64>) -> Result<(), ScenarioError> {
        for (param, v) in PARAMS.iter().zip(p.to_array()) {
            let key = format!("{table}.{}", param.name);
            if param.sign == Sign::Positive {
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
        let bias = match &s.bias {
            Some(b) => self.pair(&BIAS.path_in(table), b)?,
            None => [0.0, 0.0],
        };
        let mut out = JointSines::<f64>::zero();
        for (j, (harmonics, joint)) in [(&s.joint1, JOINT1), (&s.joint2, JOINT2)].into_iter().enumerate() {
            let key = joint.path_in(table);
            if harmonics.len() > MAX_HARMONICS {
                return Err(self.err(&key, format!("at most {MAX_HARMONICS} harmonics are supported, got {}", harmonics.len())));
            }
            let sines = &mut out.joint[j];
            sines.bias = bias[j];
            for (h, raw) in harmonics.iter().enumerate() {
                let hk = format!("{key}[{h}]");
                sines.amp[h] = self.finite(&format!("{hk}.amp"), raw.amp)?;
                sines.freq[h] = self.finite(&format!("{hk}.freq"), raw.freq)?;
                sines.phase[h] = self.phase(&format!("{hk}.phase"), raw.phase.unwrap_or(0.0))?;
            }
        }
        out.harmonics = s.joint1.len().max(s.joint2.len());
        Ok(out)
    }

    /// The ranges `[table]` gives every parameter; `scale_fixed`: whether its
    /// `scale` scales the parameters the table marks `Fixed` too (the design
    /// box's does: the designer is unsure of g as well).
    fn param_ranges(
        &self,
        table: &str,
        nominal: &ArmParams<f64>,
        scale: Option<&Vec<f64>>,
        ranges: Option<&RawRanges>,
        scale_fixed: bool,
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
            out[i] =
                if PARAMS[i].scale == Scale::Fixed && !scale_fixed { [nom[i], nom[i]] } else { [nom[i] * scale[0], nom[i] * scale[1]] };
        }
        if let Some(ranges) = ranges {
            for (name, r) in ranges {
                let key = format!("{table}.ranges.{name}");
                let i = param_index(name)
                    .ok_or_else(|| self.err(&key, format!("unknown parameter; expected one of {}", PARAM_NAMES.join(", "))))?;
                out[i] = self.range(&key, r)?;
            }
        }
        for i in 0..N_PARAMS {
            let key = format!("{table}.ranges.{}", PARAM_NAMES[i]);
            if !out[i][1].is_finite() {
                return Err(self.err(&key, format!("upper bound {} is not a finite number (scale × nominal overflows)", out[i][1])));
            }
            if PARAMS[i].sign == Sign::Positive {
                if out[i][0] <= 0.0 {
                    return Err(self.err(&key, format!("lower bound must be positive, got {}", out[i][0])));
                }
            } else if out[i][0] < 0.0 {
                return Err(self.err(&key, format!("lower bound must not be negative, got {}", out[i][0])));
            }
        }
        Ok(out)
    }

    pub(super) fn rho_zeta(&self, key: &str, z: &[f64]) -> Result<[f64; 3], ScenarioError> {
        let z: [f64; 3] = self.exactly(key, z, "[z0, z1, z2]")?;
        for v in z {
            self.non_negative(key, v)?;
        }
        if z[0] <= 0.0 {
            return Err(self.err(key, "z0 must be positive (ρ must be positive for the bound to mean anything)"));
        }
        Ok(z)
    }
}

/// "line N, table.key" for a byte offset into TOML text: the line, the
/// nearest table header above it and the key written on that line.
pub(super) fn toml_location(text: &str, offset: usize) -> String {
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

/// Index of a parameter name in [`PARAM_NAMES`].
pub(crate) fn param_index(name: &str) -> Option<usize> {
    PARAM_NAMES.iter().position(|n| *n == name)
}

/// Why `name` cannot be a file name component, if it cannot: it is used
/// as one (`results/<name>/`, `results/<name>.arrow`).
pub(super) fn name_problem(name: &str) -> Option<String> {
    if name.trim().is_empty() {
        return Some("must not be empty".into());
    }
    if name.chars().count() > MAX_NAME_LEN {
        return Some(format!("must be at most {MAX_NAME_LEN} characters (it becomes a file name)"));
    }
    if let Some(c) = name.chars().find(|c| matches!(c, '/' | '\\' | ':') || c.is_control()) {
        return Some(format!("must not contain {c:?}: it becomes a file name"));
    }
    if name.starts_with('.') || name.ends_with(' ') || name.starts_with(' ') {
        return Some("must not start with '.' or begin or end with a space: it becomes a file name".into());
    }
    None
}

pub(super) fn parse(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
    let ck = Checker { file };
    if text.len() > MAX_SCENARIO_BYTES {
        return Err(ck.err(
            "(file)",
            format!("is {} bytes; a scenario may have at most {MAX_SCENARIO_BYTES} (it is stored in every results file)", text.len()),
        ));
    }
    if super::is_chain_text(text) {
        return Err(ck.err(
            "arm",
            "this scenario names an n-link arm: `rled simulate`, `sweep`, `worst` and `slurm` run it; this command runs the paper's two-link arm only so far",
        ));
    }
    let raw: RawScenario = toml::from_str(text).map_err(|e| {
        let at = e.span().map(|span| toml_location(text, span.start)).unwrap_or_else(|| "(document)".into());
        ck.err(&at, e.message().to_string())
    })?;
    let mut s = from_raw(&ck, raw)?;
    s.source_text = text.to_string();
    // A design's box is checked as a file of its own: from this text.
    if let Some(grid) = &s.design {
        check_design_boxes(&s, grid, &ck, "design")?;
    }
    Ok(s)
}

fn from_raw(ck: &Checker, raw: RawScenario) -> Result<Scenario, ScenarioError> {
    if let Some(problem) = name_problem(&raw.name) {
        return Err(ck.err(&NAME.path(), format!("{problem}, got {:?}", raw.name)));
    }
    let nominal = raw.plant.nominal.to_params();
    ck.params(&NOMINAL.path(), &nominal)?;
    let true_params = match &raw.plant.true_params {
        Some(over) => ck.partial(&TRUE.path(), nominal, over)?,
        None => nominal,
    };
    let v_s = ck.number(&V_S, raw.plant.v_s)?;

    let design_box = design_box_from_raw(ck, &raw, &nominal)?;
    let disturbance_scale = ck.number(&DISTURBANCE_SCALE, raw.design_box.disturbance_scale)?;

    let c = &raw.controller;
    let alpha = ck.number(&ALPHA, Some(c.alpha))?;
    let k_l = ck.number(&K_L, Some(c.k_l))?;
    let k_e = ck.number(&K_E, Some(c.k_e))?;
    let law = law_from_raw(ck, c, &nominal)?;

    let trajectory = ck.signal(JOINT1.tables[0], &raw.trajectory)?;
    let disturbance = disturbance_from_raw(ck, &raw)?;
    let initial = raw.initial.clone().unwrap_or(RawInitial { e0: None, edot0: None });
    let e0 = initial.e0.as_ref().map(|v| ck.pair(&E0.path(), v)).transpose()?.unwrap_or([0.0; 2]);
    let edot0 = initial.edot0.as_ref().map(|v| ck.pair(&EDOT0.path(), v)).transpose()?.unwrap_or([0.0; 2]);

    let sampling = raw.sampling.as_ref().map(|rs| sampling_from_raw(ck, rs, &nominal)).transpose()?;
    let design = raw.design.as_ref().map(|d| design_from_raw(ck, d, &law)).transpose()?;
    let drive = raw.drive.as_ref().map(|d| drive_from_raw(ck, d, 2)).transpose()?;

    let mut s = Scenario {
        name: raw.name.clone(),
        description: raw.description.clone().unwrap_or_default(),
        source_text: String::new(),
        nominal,
        true_params,
        design_box,
        disturbance_scale,
        alpha,
        k_l,
        k_e,
        law,
        trajectory,
        disturbance,
        e0: V2::new(e0[0], e0[1]),
        edot0: V2::new(edot0[0], edot0[1]),
        v_s,
        dt: raw.integration.dt,
        t_end: raw.integration.t_end,
        t_tail: raw.integration.t_tail.unwrap_or(f64::NAN),
        divergence_limit: raw.integration.divergence_limit.unwrap_or_else(|| DIVERGENCE_LIMIT.default_f64()),
        sampling,
        design,
        drive,
    };
    check_integration(&mut s, ck.file, raw.integration.t_tail.is_none())?;
    check_bounds_are_finite(ck, &s)?;
    Ok(s)
}

/// The first parameter of `p` outside `design_box`: its name, and the
/// value against the range, described.
pub(super) fn outside_box(design_box: &ParamBox, p: &ArmParams<f64>) -> Option<(&'static str, String)> {
    let (lo, hi, v) = (design_box.lo.to_array(), design_box.hi.to_array(), p.to_array());
    (0..N_PARAMS)
        .find(|&i| v[i] < lo[i] || v[i] > hi[i])
        .map(|i| (PARAM_NAMES[i], format!("value {} lies outside the design box [{}, {}]", v[i], lo[i], hi[i])))
}

/// The design box: `[design_box]`'s ranges about the nominal plant, which
/// must lie in it.
fn design_box_from_raw(ck: &Checker, raw: &RawScenario, nominal: &ArmParams<f64>) -> Result<ParamBox, ScenarioError> {
    let box_ranges = ck.param_ranges("design_box", nominal, raw.design_box.scale.as_ref(), raw.design_box.ranges.as_ref(), true)?;
    let design_box = ParamBox { lo: ArmParams::from_array(box_ranges.map(|r| r[0])), hi: ArmParams::from_array(box_ranges.map(|r| r[1])) };
    // The box is designed about the nominal arm, which must lie in it. The
    // true arm may lie outside (an arm a sweep or a search found there,
    // rerun alone): the run then says that Theorem 3.1 does not cover it.
    if let Some(outside) = outside_box(&design_box, nominal) {
        return Err(ck.err(&format!("{}.{}", NOMINAL.path(), outside.0), outside.1));
    }
    Ok(design_box)
}

/// `[controller]`'s law: robust or corrective, as `kind` says, without
/// the other's table.
fn law_from_raw(ck: &Checker, c: &RawController, nominal: &ArmParams<f64>) -> Result<LawSpec, ScenarioError> {
    Ok(match c.kind.as_str() {
        "robust" => {
            if c.corrective.is_some() {
                return Err(ck.err(&CORRECTIVE.path(), "given for the robust controller (kind = \"robust\"): remove it or change kind"));
            }
            LawSpec::Robust(robust_from_raw(ck, c)?)
        }
        "corrective" => {
            if c.robust.is_some() {
                return Err(ck.err(&ROBUST.path(), "given for the corrective controller (kind = \"corrective\"): remove it or change kind"));
            }
            LawSpec::Corrective(corrective_from_raw(ck, c, nominal)?)
        }
        other => return Err(ck.err(&KIND.path(), format!("must be \"robust\" or \"corrective\", got \"{other}\""))),
    })
}

/// The robust law's `[controller.robust]` table: its eps and rho.
pub(super) fn robust_from_raw(ck: &Checker, c: &RawController) -> Result<RobustSpec, ScenarioError> {
    let r =
        c.robust.as_ref().ok_or_else(|| ck.err(&ROBUST.path(), "missing table: the robust controller needs eps_l, eps_e, rho_l, rho_e"))?;
    let eps_l = ck.number(&EPS_L, Some(r.eps_l))?;
    let eps_e = ck.number(&EPS_E, Some(r.eps_e))?;
    let (rho_l_zeta, rho_l_form) = (format!("{}.zeta", RHO_L.path()), format!("{}.form", RHO_L.path()));
    let (rho_e_zeta, rho_e_form) = (format!("{}.zeta", RHO_E.path()), format!("{}.form", RHO_E.path()));
    let rho_l = match (r.rho_l.form.as_str(), &r.rho_l.zeta) {
        ("box", None) => RhoLForm::Box,
        ("box", Some(_)) => return Err(ck.err(&rho_l_zeta, "form \"box\" takes no zeta (its constants come from the design box)")),
        ("poly", Some(z)) => RhoLForm::Poly(ck.rho_zeta(&rho_l_zeta, z)?),
        ("poly", None) => return Err(ck.err(&rho_l_zeta, "form \"poly\" needs zeta = [z0, z1, z2]")),
        (other, _) => return Err(ck.err(&rho_l_form, format!("must be \"box\" or \"poly\", got \"{other}\""))),
    };
    let rho_e = match (r.rho_e.form.as_str(), &r.rho_e.zeta) {
        ("poly", Some(z)) => ck.rho_zeta(&rho_e_zeta, z)?,
        ("poly", None) => return Err(ck.err(&rho_e_zeta, "form \"poly\" needs zeta = [z0, z1, z2]")),
        (other, _) => return Err(ck.err(&rho_e_form, format!("must be \"poly\", got \"{other}\""))),
    };
    Ok(RobustSpec { eps_l, eps_e, rho_l, rho_e })
}

/// The corrective law's `[controller.corrective]` table, or its defaults:
/// the model (the nominal plant, scaled) and whether it knows the
/// disturbance.
fn corrective_from_raw(ck: &Checker, c: &RawController, nominal: &ArmParams<f64>) -> Result<CorrectiveSpec, ScenarioError> {
    Ok(match &c.corrective {
        Some(cr) => {
            let scale = ck.number(&MODEL_SCALE, cr.model_scale)?;
            let scaled = nominal.map(|v| v * scale);
            let model = match &cr.model {
                Some(over) => ck.partial(&MODEL.path(), scaled, over)?,
                None => {
                    ck.params(&MODEL.path(), &scaled)?;
                    scaled
                }
            };
            CorrectiveSpec { model, knows_disturbance: cr.knows_disturbance.unwrap_or(false) }
        }
        None => CorrectiveSpec { model: *nominal, knows_disturbance: false },
    })
}

/// The `[disturbance]` table's torque and voltage signals, zero where not
/// given.
fn disturbance_from_raw(ck: &Checker, raw: &RawScenario) -> Result<Disturbance<f64>, ScenarioError> {
    let mut disturbance = Disturbance { torque: JointSines::zero(), voltage: JointSines::zero() };
    if let Some(d) = &raw.disturbance {
        if let Some(t) = &d.torque {
            disturbance.torque = ck.signal(&TORQUE.path(), t)?;
        }
        if let Some(v) = &d.voltage {
            disturbance.voltage = ck.signal(&VOLTAGE.path(), v)?;
        }
    }
    Ok(disturbance)
}

/// The bounding constants and the designer's prediction must be finite
/// numbers: a box too large for f64 (say `scale = [0.5, 1e308]`) makes them
/// overflow, and nothing computed from them would mean anything.
fn check_bounds_are_finite(ck: &Checker, s: &Scenario) -> Result<(), ScenarioError> {
    if s.robust().is_none() {
        return Ok(());
    }
    let b = s.rho_l_box();
    for (name, v) in [("m̄", b.m_bar), ("c̄", b.c_bar), ("ḡ", b.g_bar), ("f̄", b.f_bar), ("f̄_s", b.fs_bar), ("t̄_L", b.tl_bar)] {
        if !v.is_finite() {
            return Err(ck.err("design_box", format!("the box's upper bounds make ρ_L's constant {name} = {v}: not a finite number")));
        }
    }
    if let Some(th) = s.box_theory() {
        if !(th.a.is_finite() && th.a > 0.0) {
            return Err(ck.err("design_box", format!("the box makes the designer's A_box = {}: not a positive finite number", th.a)));
        }
    }
    Ok(())
}

/// Validates again what `Scenario::with_values` may have changed: every
/// number key with a slot, as its row says, then the integration settings
/// and the bounds that depend on them.
pub(super) fn recheck(s: &mut Scenario, file: &str) -> Result<(), ScenarioError> {
    let ck = Checker { file };
    for key in KEYS.iter().filter(|k| k.check != Check::Any) {
        if let Some(v) = key.slot.and_then(|slot| (slot.get)(s)).and_then(|v| v.as_float()) {
            ck.number(key, Some(v))?;
        }
    }
    check_integration(s, file, false)?;
    check_bounds_are_finite(&ck, s)
}

/// A grid from a run record: its parameters belong to the scenario's law
/// and its values are in their ranges, as `[design]` checks them.
pub(super) fn check_grid(s: &Scenario, grid: &DesignGrid) -> Result<(), ScenarioError> {
    let ck = Checker { file: "run record" };
    for (i, p) in grid.params.iter().enumerate() {
        let key = format!("design.{}", p.name());
        if p.robust_only() && matches!(s.law, LawSpec::Corrective(_)) {
            return Err(ck.err(&key, "is a parameter of the robust controller; this scenario's is corrective"));
        }
        if !grid.designs.is_empty() {
            design_values(&ck, &key, *p, &grid.designs.iter().map(|d| d[i]).collect::<Vec<_>>())?;
        }
    }
    check_design_boxes(s, grid, &ck, "design")
}

/// Validates (and defaults) the integration settings; called again after
/// command-line overrides of dt or T.
pub(super) fn check_integration(s: &mut Scenario, file: &str, default_tail: bool) -> Result<(), ScenarioError> {
    let ck = Checker { file };
    let mut tail = s.t_tail;
    check_integration_values(&ck, s.dt, s.t_end, &mut tail, s.divergence_limit, default_tail)?;
    s.t_tail = tail;
    if let Some(d) = &s.drive {
        check_drive(&ck, d, s.dt, s.t_end)?;
    }
    Ok(())
}

/// [`check_integration`] on the values themselves (any scenario's).
pub(super) fn check_integration_values(
    ck: &Checker,
    dt: f64,
    t_end: f64,
    t_tail: &mut f64,
    divergence_limit: f64,
    default_tail: bool,
) -> Result<(), ScenarioError> {
    ck.number(&DT, Some(dt))?;
    ck.number(&T_END, Some(t_end))?;
    if dt > t_end {
        return Err(ck.err(&DT.path(), format!("step {dt} is longer than the horizon t_end = {t_end}")));
    }
    let steps = (t_end / dt).round();
    if steps > MAX_STEPS {
        return Err(ck.err(&DT.path(), format!("t_end/dt = {steps:e} steps is more than this program takes ({MAX_STEPS:e})")));
    }
    if ((steps * dt) - t_end).abs() > 1e-9 * t_end {
        return Err(ck.err(&T_END.path(), format!("must be a whole number of steps of dt = {dt} (t_end/dt = {})", t_end / dt)));
    }
    if default_tail {
        *t_tail = t_end / 2.0;
    }
    ck.finite(&T_TAIL.path(), *t_tail)?;
    if !(0.0..=t_end).contains(t_tail) {
        return Err(ck.err(&T_TAIL.path(), format!("must lie in [0, t_end = {t_end}], got {t_tail}")));
    }
    ck.number(&DIVERGENCE_LIMIT, Some(divergence_limit))?;
    Ok(())
}

fn sampling_from_raw(ck: &Checker, rs: &RawSampling, nominal: &ArmParams<f64>) -> Result<Sampling, ScenarioError> {
    let method = sampling_method(ck, rs.method.as_deref())?;
    let ranges = ck.param_ranges("sampling", nominal, rs.scale.as_ref(), rs.ranges.as_ref(), false)?;
    if method == SamplingMethod::LogUniform {
        for (i, r) in ranges.iter().enumerate() {
            if r[0] < r[1] && r[0] <= 0.0 {
                return Err(ck.err(&format!("sampling.ranges.{}", PARAM_NAMES[i]), "loguniform sampling needs a positive lower bound"));
            }
        }
    }
    let torque = signal_ranges(ck, &SAMPLING_TORQUE.path(), &rs.torque)?;
    let voltage = signal_ranges(ck, &SAMPLING_VOLTAGE.path(), &rs.voltage)?;
    let (e0, edot0) = initial_ranges(ck, &rs.initial)?;
    let arms = arm_count(ck, rs.arms)?;
    Ok(Sampling { arms, seed: rs.seed.unwrap_or_else(|| SEED.default_u64()), method, ranges, torque, voltage, e0, edot0 })
}

/// `[sampling].method`, its default where absent.
pub(super) fn sampling_method(ck: &Checker, method: Option<&str>) -> Result<SamplingMethod, ScenarioError> {
    Ok(match method.unwrap_or(METHOD.default_str()) {
        "uniform" => SamplingMethod::Uniform,
        "loguniform" => SamplingMethod::LogUniform,
        "corners" => SamplingMethod::Corners,
        "lhs" => SamplingMethod::LatinHypercube,
        other => return Err(ck.err(&METHOD.path(), format!("must be one of uniform, loguniform, corners, lhs; got \"{other}\""))),
    })
}

/// `[sampling].arms`, its default where absent.
pub(super) fn arm_count(ck: &Checker, arms: Option<u64>) -> Result<u64, ScenarioError> {
    let arms = arms.unwrap_or_else(|| ARMS.default_u64());
    if arms == 0 || arms > MAX_ARMS {
        return Err(ck.err(&ARMS.path(), format!("must be between 1 and 2^40 = {MAX_ARMS}, got {arms}")));
    }
    Ok(arms)
}

/// The ranges of a sampled signal (`[sampling.torque]`, `[sampling.voltage]`).
pub(super) fn signal_ranges(ck: &Checker, key: &str, r: &Option<RawSignalRanges>) -> Result<Option<SignalRanges>, ScenarioError> {
    let Some(r) = r else { return Ok(None) };
    if r.harmonics == 0 || r.harmonics > MAX_HARMONICS as u64 {
        return Err(ck.err(&HARMONICS.path_in(key), format!("must be between 1 and {MAX_HARMONICS}, got {}", r.harmonics)));
    }
    let amp = ck.range(&AMP.path_in(key), &r.amp)?;
    ck.non_negative(&AMP.path_in(key), amp[0])?;
    let freq = ck.range(&FREQ.path_in(key), &r.freq)?;
    ck.non_negative(&FREQ.path_in(key), freq[0])?;
    let phase = match &r.phase {
        Some(p) => {
            let r = ck.range(&PHASE.path_in(key), p)?;
            ck.phase(&PHASE.path_in(key), r[0])?;
            ck.phase(&PHASE.path_in(key), r[1])?;
            r
        }
        None => [0.0, std::f64::consts::TAU],
    };
    Ok(Some(SignalRanges { harmonics: r.harmonics as usize, amp, freq, phase }))
}

/// The ranges of e0 and ė0 in a sweep, None where fixed.
pub(super) type InitialRanges = (Option<[f64; 2]>, Option<[f64; 2]>);

/// The ranges of the sampled initial errors (`[sampling.initial]`).
pub(super) fn initial_ranges(ck: &Checker, initial: &Option<RawInitialRanges>) -> Result<InitialRanges, ScenarioError> {
    Ok(match initial {
        Some(i) => (
            i.e0.as_ref().map(|r| ck.range(&SAMPLED_E0.path(), r)).transpose()?,
            i.edot0.as_ref().map(|r| ck.range(&SAMPLED_EDOT0.path(), r)).transpose()?,
        ),
        None => (None, None),
    })
}

/// The values of a design parameter: finite, and positive or non-negative
/// as its axis in the key table says.
pub(super) fn design_values(ck: &Checker, key: &str, p: DesignParam, values: &[f64]) -> Result<Vec<f64>, ScenarioError> {
    if values.is_empty() {
        return Err(ck.err(key, "needs at least one value"));
    }
    for &v in values {
        match p.check() {
            Check::NonNegative => ck.non_negative(key, v)?,
            _ => ck.positive(key, v)?,
        };
    }
    Ok(values.to_vec())
}

/// The grid of `values` after the checks every design grid must pass.
pub(super) fn design_grid(
    ck: &Checker,
    key: &str,
    values: Vec<(DesignParam, Vec<f64>)>,
    kind: GridKind,
    law: &LawSpec,
) -> Result<DesignGrid, ScenarioError> {
    if values.is_empty() {
        return Err(ck.err(key, format!("lists no design parameter; expected some of {}", design_names())));
    }
    for (p, _) in &values {
        if p.robust_only() && matches!(law, LawSpec::Corrective(_)) {
            return Err(ck.err(&format!("{key}.{}", p.name()), "is a parameter of the robust controller; this scenario's is corrective"));
        }
    }
    if kind == GridKind::Zip {
        let n = values[0].1.len();
        if let Some((p, v)) = values.iter().find(|(_, v)| v.len() != n) {
            return Err(ck.err(
                &format!("{key}.{}", p.name()),
                format!("has {} values, but grid = \"zip\" needs as many as {} has ({n})", v.len(), values[0].0.name()),
            ));
        }
    }
    let count = values.iter().try_fold(1usize, |acc, (_, v)| match kind {
        GridKind::Factorial => acc.checked_mul(v.len()),
        GridKind::Zip => Some(v.len()),
    });
    match count {
        Some(n) if n <= MAX_DESIGNS => Ok(DesignGrid::new(values, kind)),
        _ => Err(ck.err(key, format!("makes more than {MAX_DESIGNS} designs"))),
    }
}

/// A design grid given on the command line (`--design NAME=V1,V2,…`).
pub(super) fn design_grid_from(s: &Scenario, values: &[(String, Vec<f64>)], zip: bool) -> Result<DesignGrid, ScenarioError> {
    let ck = Checker { file: "--design" };
    let mut checked = Vec::new();
    for p in DesignParam::every() {
        let lists: Vec<&Vec<f64>> = values.iter().filter(|(n, _)| n == p.name()).map(|(_, v)| v).collect();
        match lists.as_slice() {
            [] => {}
            [v] => checked.push((p, design_values(&ck, p.name(), p, v)?)),
            _ => return Err(ck.err(p.name(), "is given twice")),
        }
    }
    if let Some((unknown, _)) = values.iter().find(|(n, _)| DesignParam::from_name(n).is_none()) {
        return Err(ck.err(unknown, format!("unknown design parameter; expected one of {}", design_names())));
    }
    let grid = design_grid(&ck, "--design", checked, if zip { GridKind::Zip } else { GridKind::Factorial }, &s.law)?;
    check_design_boxes(s, &grid, &ck, "--design")?;
    Ok(grid)
}

fn design_names() -> String {
    let mut names: Vec<String> = DesignParam::ALL.iter().map(|p| p.name().to_string()).collect();
    names.extend(["box_scale".to_string(), "range.<parameter>".to_string()]);
    names.join(", ")
}

fn design_from_raw(ck: &Checker, d: &RawDesign, law: &LawSpec) -> Result<DesignGrid, ScenarioError> {
    let kind = match d.grid.as_deref().unwrap_or(GRID.default_str()) {
        "factorial" => GridKind::Factorial,
        "zip" => GridKind::Zip,
        other => return Err(ck.err(&GRID.path(), format!("must be \"factorial\" or \"zip\", got \"{other}\""))),
    };
    let mut values = Vec::new();
    // `[design.range]`'s keys are parameter names; its axes `range.<name>`.
    let mut given: BTreeMap<String, &Vec<f64>> = d.values.iter().map(|(k, v)| (k.clone(), v)).collect();
    for (name, v) in d.range.iter().flatten() {
        if param_index(name).is_none() {
            return Err(ck.err(&format!("design.range.{name}"), format!("unknown parameter; expected one of {}", PARAM_NAMES.join(", "))));
        }
        given.insert(format!("range.{name}"), v);
    }
    // In DesignParam order, so that a grid's columns do not depend on the
    // order of the keys in the file.
    for p in DesignParam::every() {
        if let Some(v) = given.get(p.name()) {
            values.push((p, design_values(ck, &format!("design.{}", p.name()), p, v)?));
        }
    }
    if let Some(unknown) = given.keys().find(|k| DesignParam::from_name(k).is_none()) {
        return Err(ck.err(&format!("design.{unknown}"), format!("unknown design parameter; expected one of {}", design_names())));
    }
    design_grid(ck, "design", values, kind, law)
}

/// Every design's box, where the grid has box axes: each must be a box the
/// scenario could give in its file (positive lower bounds, the nominal arm
/// inside, finite bounds), a `range.<name>` must have a nonzero nominal to
/// be relative to, and `corners` must vary the same parameters under every
/// design (its arm count is their vertices).
pub(super) fn check_design_boxes(s: &Scenario, grid: &DesignGrid, ck: &Checker, key: &str) -> Result<(), ScenarioError> {
    // A design's drive is checked as a file's `[drive]` would be (its
    // sample rate against dt, above all).
    if grid.params.iter().any(|p| p.sets_drive()) {
        for d in 0..grid.len() {
            let ds = s.with_design(grid, d);
            let values: Vec<String> = grid
                .params
                .iter()
                .zip(&grid.designs[d])
                .filter(|(p, _)| p.sets_drive())
                .map(|(p, v)| format!("{} = {v}", p.name()))
                .collect();
            let file = format!("{} under design {d} ({})", ck.file, values.join(", "));
            if let Some(drive) = &ds.drive {
                check_drive(&Checker { file: &file }, drive, ds.dt, ds.t_end)?;
            }
        }
    }
    if !grid.params.iter().any(|p| p.sets_box()) {
        return Ok(());
    }
    let nominal = s.nominal.to_array();
    for p in &grid.params {
        if let DesignParam::Range(i) = p {
            if nominal[*i] == 0.0 {
                return Err(ck.err(
                    &format!("{key}.{}", p.name()),
                    format!("the nominal {} is 0, so a range relative to it is [0, 0]: give the range itself in [sampling.ranges] and [design_box.ranges]", PARAM_NAMES[*i]),
                ));
            }
        }
    }
    let varied = s.sampling.as_ref().map(|sm| sm.varied_params());
    for d in 0..grid.len() {
        let ds = s.with_design(grid, d);
        let values: Vec<String> =
            grid.params.iter().zip(&grid.designs[d]).filter(|(p, _)| p.sets_box()).map(|(p, v)| format!("{} = {v}", p.name())).collect();
        let what = format!("design {d} ({})", values.join(", "));
        ds.check_box(&ds.design_box, ds.sampling.as_ref().map(|sm| &sm.ranges), &what)?;
        if let Some(sm) = ds.sampling.as_ref().filter(|sm| sm.method == SamplingMethod::Corners) {
            if Some(sm.varied_params()) != varied {
                return Err(ck.err(key, format!("{what} changes which parameters vary, and `corners` runs the vertices of the varied ones: the same arms cannot run under every design")));
            }
        }
    }
    Ok(())
}

// The `[drive]` table (docs/drive.md): read, then checked against dt and T.

/// The most samples of delay.
const MAX_DELAY_SAMPLES: f64 = 100_000.0;

/// How far m·dt may lie from the sample period, relative: dt must divide it.
const PERIOD_TOLERANCE: f64 = 1e-9;

/// Whole, at least `min`, at most `max`.
fn whole(ck: &Checker, key: &Key, v: f64, min: f64, max: f64) -> Result<f64, ScenarioError> {
    ck.finite(&key.path(), v)?;
    if v.fract() != 0.0 || v < min || v > max {
        return Err(ck.err(&key.path(), format!("must be a whole number in [{min}, {max}], got {v}")));
    }
    Ok(v)
}

/// `[drive]` read and its values checked one by one; [`check_drive`]
/// checks them together and against the integration.
pub(super) fn drive_from_raw(ck: &Checker, raw: &super::drive::RawDrive, joints: usize) -> Result<super::DriveSpec, ScenarioError> {
    let positive = |key: &Key, v: Option<f64>| v.map(|v| ck.positive(&key.path(), v)).transpose();
    let gear_ratio = match &raw.gear_ratio {
        None => None,
        Some(super::drive::OneOrEach::One(g)) => Some(vec![ck.positive(&DRIVE_GEAR_RATIO.path(), *g)?; joints]),
        Some(super::drive::OneOrEach::Each(list)) => {
            if list.len() != joints {
                return Err(
                    ck.err(&DRIVE_GEAR_RATIO.path(), format!("must be one number or one per joint ({joints}), got {} numbers", list.len()))
                );
            }
            for g in list {
                ck.positive(&DRIVE_GEAR_RATIO.path(), *g)?;
            }
            Some(list.clone())
        }
    };
    let velocity = match raw.velocity.as_deref() {
        None => crate::control::VelocityEstimate::Exact,
        Some(name) => crate::control::VelocityEstimate::from_name(name)
            .ok_or_else(|| ck.err(&DRIVE_VELOCITY.path(), format!("must be \"exact\", \"difference\" or \"filtered\", got {name:?}")))?,
    };
    let noise_stream = match &raw.noise_stream {
        None => None,
        Some(v) if v.len() == 2 => Some((v[0], v[1])),
        Some(v) => return Err(ck.err(&DRIVE_NOISE_STREAM.path(), format!("must be [seed, arm] (2 integers), got {} numbers", v.len()))),
    };
    let spec = super::DriveSpec {
        sample_hz: positive(&DRIVE_SAMPLE_HZ, raw.sample_hz)?,
        delay_samples: raw.delay_samples.map_or(Ok(0.0), |v| whole(ck, &DRIVE_DELAY_SAMPLES, v, 0.0, MAX_DELAY_SAMPLES))?,
        v_max: positive(&DRIVE_V_MAX, raw.v_max)?,
        i_max: positive(&DRIVE_I_MAX, raw.i_max)?,
        encoder_counts: raw.encoder_counts.map(|v| whole(ck, &DRIVE_ENCODER_COUNTS, v, 1.0, 2f64.powi(40))).transpose()?,
        gear_ratio,
        velocity,
        velocity_cutoff_hz: positive(&DRIVE_VELOCITY_CUTOFF_HZ, raw.velocity_cutoff_hz)?,
        current_noise: raw.current_noise.map_or(Ok(0.0), |v| ck.non_negative(&DRIVE_CURRENT_NOISE.path(), v))?,
        current_bits: raw.current_bits.map(|v| whole(ck, &DRIVE_CURRENT_BITS, v, 1.0, 32.0)).transpose()?,
        current_range: positive(&DRIVE_CURRENT_RANGE, raw.current_range)?,
        noise_stream,
    };
    Ok(spec)
}

/// The drive's keys checked together and against dt and T: a sample rate
/// whose period dt divides; the effects that need samples given one; a
/// filter with its cutoff; an ADC with its range. Also the values a design
/// axis sets (they come as plain numbers).
pub(super) fn check_drive(ck: &Checker, d: &super::DriveSpec, dt: f64, t_end: f64) -> Result<(), ScenarioError> {
    let path = |k: &Key| k.path();
    for (key, v) in
        [(&DRIVE_SAMPLE_HZ, d.sample_hz), (&DRIVE_V_MAX, d.v_max), (&DRIVE_I_MAX, d.i_max), (&DRIVE_CURRENT_RANGE, d.current_range)]
    {
        if let Some(v) = v {
            ck.positive(&path(key), v)?;
        }
    }
    ck.non_negative(&path(&DRIVE_CURRENT_NOISE), d.current_noise)?;
    whole(ck, &DRIVE_DELAY_SAMPLES, d.delay_samples, 0.0, MAX_DELAY_SAMPLES)?;
    if let Some(c) = d.encoder_counts {
        whole(ck, &DRIVE_ENCODER_COUNTS, c, 1.0, 2f64.powi(40))?;
    }
    if let Some(b) = d.current_bits {
        whole(ck, &DRIVE_CURRENT_BITS, b, 1.0, 32.0)?;
    }
    match d.sample_hz {
        Some(f) => {
            let period = 1.0 / f;
            let steps = period / dt;
            let m = steps.round();
            if m < 1.0 || ((m * dt - period) / period).abs() > PERIOD_TOLERANCE {
                let (below, above) = (steps.floor().max(1.0), steps.ceil().max(1.0));
                return Err(ck.err(
                    &path(&DRIVE_SAMPLE_HZ),
                    format!(
                        "the RK4 step dt = {dt} s must divide the sample period 1/sample_hz = {period:e} s ({steps} steps); \
                         take sample_hz = 1/(m·dt), for example {} Hz (m = {below}) or {} Hz (m = {above}), or change dt",
                        1.0 / (below * dt),
                        1.0 / (above * dt)
                    ),
                ));
            }
            let samples = (t_end / (m * dt)).ceil();
            if d.current_noise > 0.0 && samples > u32::MAX as f64 {
                return Err(ck.err(
                    &path(&DRIVE_CURRENT_NOISE),
                    format!("the run has {samples:e} samples; the noise's counter numbers at most {} of them", u32::MAX),
                ));
            }
        }
        None => {
            let needs = [
                (d.delay_samples > 0.0, &DRIVE_DELAY_SAMPLES),
                (d.encoder_counts.is_some(), &DRIVE_ENCODER_COUNTS),
                (d.velocity != crate::control::VelocityEstimate::Exact, &DRIVE_VELOCITY),
                (d.current_noise > 0.0, &DRIVE_CURRENT_NOISE),
                (d.current_bits.is_some(), &DRIVE_CURRENT_BITS),
            ];
            if let Some((_, key)) = needs.iter().find(|(given, _)| *given) {
                return Err(ck.err(
                    &path(key),
                    format!(
                        "acts at the drive's samples, and [drive] has no {}: give the control rate (without it the law runs at every RK4 stage, with only v_max and i_max)",
                        DRIVE_SAMPLE_HZ.name
                    ),
                ));
            }
        }
    }
    match (d.velocity, d.velocity_cutoff_hz) {
        (crate::control::VelocityEstimate::Filtered, None) => {
            return Err(ck.err(&path(&DRIVE_VELOCITY_CUTOFF_HZ), "the \"filtered\" velocity needs its low-pass cutoff [Hz]"));
        }
        (crate::control::VelocityEstimate::Exact | crate::control::VelocityEstimate::Difference, Some(_)) => {
            return Err(
                ck.err(&path(&DRIVE_VELOCITY_CUTOFF_HZ), "is the cutoff of the \"filtered\" velocity; velocity is not \"filtered\"")
            );
        }
        _ => {}
    }
    if let (Some(fc), Some(f)) = (d.velocity_cutoff_hz, d.sample_hz) {
        if fc >= f / 2.0 {
            return Err(
                ck.err(&path(&DRIVE_VELOCITY_CUTOFF_HZ), format!("{fc} Hz is not below the Nyquist rate sample_hz/2 = {} Hz", f / 2.0))
            );
        }
    }
    if d.current_bits.is_some() && d.current_range.is_none() && d.i_max.is_none() {
        return Err(
            ck.err(&path(&DRIVE_CURRENT_RANGE), "a current ADC (current_bits) needs its full-scale range: give current_range or i_max")
        );
    }
    if d.current_range.is_some() && d.current_bits.is_none() {
        return Err(ck.err(&path(&DRIVE_CURRENT_RANGE), "is the range of the current ADC; give current_bits too"));
    }
    Ok(())
}
