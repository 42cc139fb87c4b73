//! The scenario keys: one row per key, from which validation takes its
//! defaults, checks and the names in its errors, design sweeps their axes,
//! the single-arm writer the values it writes back, and `docs/scenarios.md`
//! its key tables ([`key_tables_in`] regenerates them; a test keeps the
//! committed file equal to them). The serde structs of `raw` still name
//! each field, since serde needs them as Rust fields; a unit test below
//! checks that they and this table list the same keys.
//!
//! Where a key holds structure (a signal's harmonics, a ρ form) its row
//! describes the whole value, and `validate` names the parts below it.

#[cfg(test)]
use super::DesignParam;
use super::{LawSpec, Scenario};
use crate::plant::model::{Scale, Sign, PARAMS};
use toml::Value;

/// What a key holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Kind {
    Float,
    Integer,
    Bool,
    Text,
    /// A sub-table with keys of its own (rows of their own, or the
    /// parameter table's names).
    Table,
    /// Anything else, as the docs write its type.
    Shape(&'static str),
}

/// What validation asks of a number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Check {
    /// Nothing beyond its type, or checks of its own in `validate`.
    Any,
    Positive,
    NonNegative,
    /// Positive and at least 1, for the reason given.
    AtLeastOne(&'static str),
}

/// A key's default, as TOML writes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum KeyDefault {
    Required,
    /// Absent means no value (or an empty table).
    Absent,
    /// The value, in TOML; validation reads numbers from it.
    Value(&'static str),
    /// A default that depends on other keys, as the docs say it.
    Derived(&'static str),
}

/// A design axis a key offers a design sweep (model.md §12): its name in
/// `[design]`, `--design` and the `d_<name>` columns, and what its values
/// must be. A list key has one axis per element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Axis {
    pub name: &'static str,
    pub check: Check,
}

/// The resolved value of a key that can change after the file is read (by
/// a design or a command-line override), so that the single-arm writer
/// must write it back.
#[derive(Clone, Copy)]
pub(crate) struct Slot {
    /// The value, as TOML at the key's place (None where the law has no such key).
    pub get: fn(&Scenario) -> Option<Value>,
    /// Sets element `i` (0 for a scalar), for a design or `Scenario::with_values`.
    pub set: fn(&mut Scenario, usize, f64),
}

/// One scenario key.
#[derive(Clone, Copy)]
pub(crate) struct Key {
    /// The tables the key is found in (several where tables share a shape:
    /// `[sampling.torque]` and `[sampling.voltage]`); "" is the top level.
    pub tables: &'static [&'static str],
    pub name: &'static str,
    pub kind: Kind,
    /// The unit of the value ("" where it has none).
    pub unit: &'static str,
    pub default: KeyDefault,
    pub check: Check,
    /// The `[sampling]` key that draws this value in a sweep, if any.
    pub sampled_by: Option<&'static str>,
    pub design: &'static [Axis],
    pub slot: Option<Slot>,
    /// The meaning, in markdown (the docs' "meaning" column).
    pub doc: &'static str,
}

impl Key {
    const fn new(tables: &'static [&'static str], name: &'static str, kind: Kind, default: KeyDefault, doc: &'static str) -> Key {
        Key { tables, name, kind, unit: "", default, check: Check::Any, sampled_by: None, design: &[], slot: None, doc }
    }
    const fn unit(self, unit: &'static str) -> Key {
        Key { unit, ..self }
    }
    const fn check(self, check: Check) -> Key {
        Key { check, ..self }
    }
    const fn sampled_by(self, key: &'static str) -> Key {
        Key { sampled_by: Some(key), ..self }
    }
    const fn design(self, design: &'static [Axis]) -> Key {
        Key { design, ..self }
    }
    const fn slot(self, get: fn(&Scenario) -> Option<Value>, set: fn(&mut Scenario, usize, f64)) -> Key {
        Key { slot: Some(Slot { get, set }), ..self }
    }

    /// The dotted name in the first of its tables, as errors name it.
    pub(super) fn path(&self) -> String {
        self.path_in(self.tables[0])
    }

    /// The dotted name in `table`.
    pub(crate) fn path_in(&self, table: &str) -> String {
        if table.is_empty() {
            self.name.to_string()
        } else {
            format!("{table}.{}", self.name)
        }
    }

    /// The default of a number key; a key without one is a bug of this table.
    pub(super) fn default_f64(&self) -> f64 {
        match self.default {
            KeyDefault::Value(v) => v.parse().unwrap_or_else(|_| panic!("the default of {} is not a number: {v}", self.path())),
            _ => panic!("{} has no default value", self.path()),
        }
    }

    /// The default of an integer key.
    pub(super) fn default_u64(&self) -> u64 {
        match self.default {
            KeyDefault::Value(v) => v.parse().unwrap_or_else(|_| panic!("the default of {} is not an integer: {v}", self.path())),
            _ => panic!("{} has no default value", self.path()),
        }
    }

    /// The default of a string key, without its quotes.
    pub(super) fn default_str(&self) -> &'static str {
        match self.default {
            KeyDefault::Value(v) => v.trim_matches('"'),
            _ => panic!("{} has no default value", self.path()),
        }
    }

    /// The docs' "type" column.
    fn type_text(&self) -> String {
        let bound = match self.check {
            Check::Any => "",
            Check::Positive => " > 0",
            Check::NonNegative => " ≥ 0",
            Check::AtLeastOne(_) => " ≥ 1",
        };
        match self.kind {
            Kind::Float => format!("float{bound}"),
            Kind::Integer => format!("integer{bound}"),
            Kind::Bool => "bool".into(),
            Kind::Text => "string".into(),
            Kind::Table => "table".into(),
            Kind::Shape(s) => s.into(),
        }
    }

    fn default_text(&self) -> String {
        match self.default {
            KeyDefault::Required => "required".into(),
            KeyDefault::Absent => "none".into(),
            KeyDefault::Value(v) => format!("`{v}`"),
            KeyDefault::Derived(d) => d.into(),
        }
    }

    fn meaning_text(&self) -> String {
        let mut text = self.doc.to_string();
        if !self.unit.is_empty() {
            text += &format!(" [{}]", self.unit);
        }
        if let Some(by) = self.sampled_by {
            text += &format!("; drawn by `{by}` in a sweep");
        }
        text
    }
}

const fn axis(name: &'static str, check: Check) -> Axis {
    Axis { name, check }
}

fn robust_mut(s: &mut Scenario) -> Option<&mut super::RobustSpec> {
    match &mut s.law {
        LawSpec::Robust(r) => Some(r),
        LawSpec::Corrective(_) => None,
    }
}

macro_rules! keys {
    ($($id:ident = $key:expr;)*) => {
        $(pub(crate) const $id: Key = $key;)*
        /// Every key, in the order of `docs/scenarios.md`.
        pub(crate) const KEYS: &[Key] = &[$($id),*];
    };
}

const SIGNAL: &[&str] = &["trajectory", "disturbance.torque", "disturbance.voltage"];
const SAMPLED_SIGNAL: &[&str] = &["sampling.torque", "sampling.voltage"];

keys! {
    NAME = Key::new(&[""], "name", Kind::Text, KeyDefault::Required,
        "scenario name; names the output folder `results/<name>/` and the sweep's `results/<name>.arrow`; no path separators. A file that takes a built-in scenario's name without being it (an edited copy) gets a warning saying that its outputs go where the built-in's do");
    DESCRIPTION = Key::new(&[""], "description", Kind::Text, KeyDefault::Value("\"\""), "free text, copied into results metadata");

    V_S = Key::new(&["plant"], "v_s", Kind::Float, KeyDefault::Value("0.05"),
        "smoothing velocity of the Coulomb friction `fs_i tanh(q̇_i / v_s)` (model.md §1)").unit("rad/s").check(Check::Positive);
    NOMINAL = Key::new(&["plant"], "nominal", Kind::Table, KeyDefault::Required, "the nominal arm");
    TRUE = Key::new(&["plant"], "true", Kind::Table, KeyDefault::Absent, "the true arm of a single run").sampled_by("sampling.ranges");

    BOX_SCALE = Key::new(&["design_box"], "scale", Kind::Shape("`[lo, hi]`"), KeyDefault::Value("[1, 1]"),
        "every parameter's range is nominal × [lo, hi] (the paper: `[0.5, 1.5]`)");
    BOX_RANGES = Key::new(&["design_box"], "ranges", Kind::Shape("table of `[lo, hi]`"), KeyDefault::Absent,
        "absolute ranges for single parameters, overriding `scale`, e.g. `ranges = { K1 = [0.8, 1.2] }`");
    DISTURBANCE_SCALE = Key::new(&["design_box"], "disturbance_scale", Kind::Float, KeyDefault::Value("1"),
        "in a single run, the designer bounds the torque-disturbance amplitudes by this multiple of the scenario's (the paper: `1.5`)")
        .check(Check::AtLeastOne("the designer's bound cannot be below the disturbance"));

    KIND = Key::new(&["controller"], "kind", Kind::Shape("`\"robust\"` or `\"corrective\"`"), KeyDefault::Required,
        "§3 corrective robust controller, or §2 exact-model corrective controller");
    ALPHA = Key::new(&["controller"], "alpha", Kind::Float, KeyDefault::Required, "α of r = ė + αe (eq. 15)")
        .unit("1/s").check(Check::Positive).design(&[axis("alpha", Check::Positive)])
        .slot(|s| Some(s.alpha.into()), |s, _, v| s.alpha = v);
    K_L = Key::new(&["controller"], "k_l", Kind::Float, KeyDefault::Required, "k_L (eq. 23, 45)")
        .check(Check::Positive).design(&[axis("k_l", Check::Positive)])
        .slot(|s| Some(s.k_l.into()), |s, _, v| s.k_l = v);
    K_E = Key::new(&["controller"], "k_e", Kind::Float, KeyDefault::Required, "k_E (eq. 23, 45)")
        .check(Check::Positive).design(&[axis("k_e", Check::Positive)])
        .slot(|s| Some(s.k_e.into()), |s, _, v| s.k_e = v);
    ROBUST = Key::new(&["controller"], "robust", Kind::Table, KeyDefault::Derived("required when `kind = \"robust\"`"), "the robust law's settings");
    CORRECTIVE = Key::new(&["controller"], "corrective", Kind::Table, KeyDefault::Absent, "the exact-model law's settings");

    EPS_L = Key::new(&["controller.robust"], "eps_l", Kind::Float, KeyDefault::Required, "ε_L of v_L (eq. 46)")
        .check(Check::Positive).design(&[axis("eps_l", Check::Positive)])
        .slot(|s| s.robust().map(|r| r.eps_l.into()), |s, _, v| if let Some(r) = robust_mut(s) { r.eps_l = v });
    EPS_E = Key::new(&["controller.robust"], "eps_e", Kind::Float, KeyDefault::Required, "ε_E of v_E (eq. 46)")
        .check(Check::Positive).design(&[axis("eps_e", Check::Positive)])
        .slot(|s| s.robust().map(|r| r.eps_e.into()), |s, _, v| if let Some(r) = robust_mut(s) { r.eps_e = v });
    RHO_L = Key::new(&["controller.robust"], "rho_l", Kind::Shape("`{ form = \"box\" }` or `{ form = \"poly\", zeta = [z0, z1, z2] }`"),
        KeyDefault::Required,
        "ρ_L: the measurement-based box bound of model.md §5, or ζ0 + ζ1‖(e,ė)‖ + ζ2‖(e,ė)‖² (eq. 60); ζ's non-negative, ζ0 positive");
    RHO_E = Key::new(&["controller.robust"], "rho_e", Kind::Shape("`{ form = \"poly\", zeta = [z0, z1, z2] }`"), KeyDefault::Required,
        "ρ_E = ζE0 + ζE1‖(e,ė,η)‖ + ζE2‖(e,ė,η)‖²; ζ's non-negative, ζE0 positive")
        .design(&[axis("zeta_e0", Check::Positive), axis("zeta_e1", Check::NonNegative), axis("zeta_e2", Check::NonNegative)])
        .slot(
            |s| s.robust().map(|r| Value::Table([("zeta".to_string(), Value::Array(r.rho_e.iter().map(|z| (*z).into()).collect()))].into_iter().collect())),
            |s, i, v| if let Some(r) = robust_mut(s) { r.rho_e[i] = v },
        );

    MODEL_SCALE = Key::new(&["controller.corrective"], "model_scale", Kind::Float, KeyDefault::Value("1"),
        "the controller's model p̂ = nominal × scale (every parameter; the paper's Fig. 1: 1.5)").check(Check::Positive);
    MODEL = Key::new(&["controller.corrective"], "model", Kind::Shape("table"), KeyDefault::Absent, "overrides of single model parameters, by name");
    KNOWS_DISTURBANCE = Key::new(&["controller.corrective"], "knows_disturbance", Kind::Bool, KeyDefault::Value("false"),
        "whether T̂_L = T_L and T̂_E = T_E (else both are zero)");

    BIAS = Key::new(SIGNAL, "bias", Kind::Shape("`[b1, b2]`"), KeyDefault::Value("[0, 0]"), "the constant term b_i of each joint").unit("rad");
    JOINT1 = Key::new(SIGNAL, "joint1", Kind::Shape("array of `{ amp, freq, phase }`"), KeyDefault::Required,
        "up to 4 harmonics of joint 1: amplitude [rad], angular frequency [rad/s], phase [rad] (phase defaults to 0, at most 1000 in magnitude: give it modulo 2π)");
    JOINT2 = Key::new(SIGNAL, "joint2", Kind::Shape("array of `{ amp, freq, phase }`"), KeyDefault::Required, "the same for joint 2");

    TORQUE = Key::new(&["disturbance"], "torque", Kind::Table, KeyDefault::Absent, "T_L").sampled_by("sampling.torque");
    VOLTAGE = Key::new(&["disturbance"], "voltage", Kind::Table, KeyDefault::Absent, "T_E").sampled_by("sampling.voltage");

    E0 = Key::new(&["initial"], "e0", Kind::Shape("`[e1, e2]`"), KeyDefault::Value("[0, 0]"), "initial position errors: q(0) = q_d(0) − e0")
        .unit("rad").sampled_by("sampling.initial.e0");
    EDOT0 = Key::new(&["initial"], "edot0", Kind::Shape("`[ė1, ė2]`"), KeyDefault::Value("[0, 0]"),
        "initial velocity errors: q̇(0) = q̇_d(0) − ė0").unit("rad/s").sampled_by("sampling.initial.edot0");

    DT = Key::new(&["integration"], "dt", Kind::Float, KeyDefault::Required, "RK4 step; must not exceed `t_end`")
        .unit("s").check(Check::Positive).slot(|s| Some(s.dt.into()), |s, _, v| s.dt = v);
    T_END = Key::new(&["integration"], "t_end", Kind::Float, KeyDefault::Required, "horizon T; a whole number of steps of `dt`")
        .unit("s").check(Check::Positive).slot(|s| Some(s.t_end.into()), |s, _, v| s.t_end = v);
    T_TAIL = Key::new(&["integration"], "t_tail", Kind::Shape("float in [0, T]"), KeyDefault::Derived("`T/2`"),
        "start of the tail window of the ultimate-bound statistics").unit("s").slot(|s| Some(s.t_tail.into()), |s, _, v| s.t_tail = v);
    DIVERGENCE_LIMIT = Key::new(&["integration"], "divergence_limit", Kind::Float, KeyDefault::Value("1e6"),
        "an arm whose \\|q_i\\|, \\|q̇_i\\| or \\|I_i\\| exceeds this, or is not finite, has diverged").check(Check::Positive);

    ARMS = Key::new(&["sampling"], "arms", Kind::Integer, KeyDefault::Value("1000"),
        "number of arms, at least 1 (`--arms` overrides; for `corners` the default is every vertex)");
    SEED = Key::new(&["sampling"], "seed", Kind::Integer, KeyDefault::Value("0"), "seed of the counter-based generator (`--seed` overrides)");
    METHOD = Key::new(&["sampling"], "method", Kind::Shape("`\"uniform\"`, `\"loguniform\"`, `\"corners\"`, `\"lhs\"`"),
        KeyDefault::Value("\"uniform\""), "how the true parameters are drawn in their ranges (see `docs/sweeps.md`)");
    SAMPLING_SCALE = Key::new(&["sampling"], "scale", Kind::Shape("`[lo, hi]`"), KeyDefault::Value("[1, 1]"),
        "range of every link and motor parameter: nominal × [lo, hi]; `g` is not scaled");
    SAMPLING_RANGES = Key::new(&["sampling"], "ranges", Kind::Shape("table of `[lo, hi]`"), KeyDefault::Absent,
        "absolute ranges by parameter name, overriding `scale` (this is how `g` gets a range)");
    SAMPLING_TORQUE = Key::new(&["sampling"], "torque", Kind::Table, KeyDefault::Absent, "random torque disturbances");
    SAMPLING_VOLTAGE = Key::new(&["sampling"], "voltage", Kind::Table, KeyDefault::Absent, "random voltage disturbances");
    SAMPLING_INITIAL = Key::new(&["sampling"], "initial", Kind::Table, KeyDefault::Absent, "random initial errors");

    HARMONICS = Key::new(SAMPLED_SIGNAL, "harmonics", Kind::Shape("integer 1–4"), KeyDefault::Required, "harmonics per joint");
    AMP = Key::new(SAMPLED_SIGNAL, "amp", Kind::Shape("`[lo, hi]`, lo ≥ 0"), KeyDefault::Required, "amplitude").unit("N·m or V");
    FREQ = Key::new(SAMPLED_SIGNAL, "freq", Kind::Shape("`[lo, hi]`, lo ≥ 0"), KeyDefault::Required, "angular frequency").unit("rad/s");
    PHASE = Key::new(SAMPLED_SIGNAL, "phase", Kind::Shape("`[lo, hi]`"), KeyDefault::Value("[0, 2π]"), "phase, both bounds within ±1000").unit("rad");

    SAMPLED_E0 = Key::new(&["sampling.initial"], "e0", Kind::Shape("`[lo, hi]`"), KeyDefault::Derived("fixed `[initial].e0`"),
        "each joint's initial position error drawn in the range").unit("rad");
    SAMPLED_EDOT0 = Key::new(&["sampling.initial"], "edot0", Kind::Shape("`[lo, hi]`"), KeyDefault::Derived("fixed `[initial].edot0`"),
        "each joint's initial velocity error drawn in the range").unit("rad/s");

    ARM_BUILTIN = Key::new(&["arm"], "builtin", Kind::Text, KeyDefault::Derived("`builtin` or `urdf`, one of them"),
        "a built-in arm: `paper_2link`, `puma560` or `puma560_3axis` (docs/arms.md)");
    ARM_URDF = Key::new(&["arm"], "urdf", Kind::Text, KeyDefault::Derived("`builtin` or `urdf`, one of them"),
        "a URDF file, relative to the scenario file's folder (docs/arms.md: what is read, what is refused)");
    ARM_MOTORS = Key::new(&["arm"], "motors", Kind::Text, KeyDefault::Derived("`NAME.motors.toml` beside `NAME.urdf`"),
        "the URDF arm's motor table, one `[[motor]]` per joint (docs/arms.md)");
    ARM_GRAVITY = Key::new(&["arm"], "gravity", Kind::Shape("`[gx, gy, gz]`"), KeyDefault::Value("[0, 0, -9.81]"),
        "gravitational acceleration in the world frame").unit("m/s²");
    ARM_V_S = Key::new(&["arm"], "v_s", Kind::Float, KeyDefault::Value("0.05"),
        "smoothing velocity of the Coulomb friction `fs_i tanh(q̇_i / v_s)`").unit("rad/s").check(Check::Positive);
    ARM_DISTURBANCE_SCALE = Key::new(&["arm"], "disturbance_scale", Kind::Float, KeyDefault::Value("1"),
        "in a single run, the designer bounds the torque-disturbance amplitudes by this multiple of the scenario's")
        .check(Check::AtLeastOne("the designer's bound cannot be below the disturbance"));
    ARM_BOX = Key::new(&["arm"], "box", Kind::Table, KeyDefault::Absent, "the design box, as scales of the nominal values");
    ARM_TRUE = Key::new(&["arm"], "true", Kind::Table, KeyDefault::Absent, "the true arm of a single run, as scales of the nominal values (or a row's values themselves, `{ value = [v1, …, vn] }`)");
    ARM_BOX_SCALE = Key::new(&["arm.box", "sampling.box"], "scale", Kind::Shape("`[lo, hi]`"), KeyDefault::Value("[1, 1]"),
        "every parameter's range is its nominal value × [lo, hi]; a parameter's own key overrides it, for every joint \
         (`mass = [lo, hi]`) or joint by joint (`mass = [[lo, hi], …]`, one pair per joint)");

    DRIVE_SAMPLE_HZ = Key::new(&["drive"], "sample_hz", Kind::Float, KeyDefault::Derived("none: the law at every RK4 stage"),
        "the control rate: the law runs at each sample and u_E is held between samples (zero-order hold); `dt` must divide 1/sample_hz")
        .unit("Hz").check(Check::Positive).design(&[axis("sample_hz", Check::Positive)])
        .slot(|s| s.drive.as_ref()?.sample_hz.map(Value::from), |s, _, v| s.drive_mut().sample_hz = Some(v));
    DRIVE_DELAY_SAMPLES = Key::new(&["drive"], "delay_samples", Kind::Integer, KeyDefault::Value("0"),
        "the computed u_E is applied this many samples later (needs `sample_hz`)")
        .check(Check::NonNegative).design(&[axis("delay_samples", Check::NonNegative)])
        .slot(|s| s.drive.as_ref().map(|d| Value::from(d.delay_samples as i64)), |s, _, v| s.drive_mut().delay_samples = v);
    DRIVE_V_MAX = Key::new(&["drive"], "v_max", Kind::Float, KeyDefault::Derived("none: no bus limit"),
        "the applied voltage is clamped to ±v_max, per joint")
        .unit("V").check(Check::Positive).design(&[axis("v_max", Check::Positive)])
        .slot(|s| s.drive.as_ref()?.v_max.map(Value::from), |s, _, v| s.drive_mut().v_max = Some(v));
    DRIVE_I_MAX = Key::new(&["drive"], "i_max", Kind::Float, KeyDefault::Derived("none: no current limit"),
        "the current limit: where the measured \\|I_j\\| reaches it, u_E,j may only hold the current or pull it back (docs/drive.md)")
        .unit("A").check(Check::Positive).design(&[axis("i_max", Check::Positive)])
        .slot(|s| s.drive.as_ref()?.i_max.map(Value::from), |s, _, v| s.drive_mut().i_max = Some(v));
    DRIVE_ENCODER_COUNTS = Key::new(&["drive"], "encoder_counts", Kind::Integer, KeyDefault::Derived("none: exact q"),
        "encoder counts per motor revolution: the controller sees q rounded to 2π/(counts · gear ratio) (needs `sample_hz`)")
        .check(Check::Positive).design(&[axis("encoder_counts", Check::Positive)])
        .slot(|s| s.drive.as_ref()?.encoder_counts.map(|c| Value::from(c as i64)), |s, _, v| s.drive_mut().encoder_counts = Some(v));
    DRIVE_GEAR_RATIO = Key::new(&["drive"], "gear_ratio", Kind::Shape("float > 0, or one per joint"),
        KeyDefault::Derived("1 (the paper's arm), the motor table's (an n-link arm)"),
        "motor revolutions per link revolution, for the encoder's resolution at the link");
    DRIVE_VELOCITY = Key::new(&["drive"], "velocity", Kind::Shape("`\"exact\"`, `\"difference\"` or `\"filtered\"`"), KeyDefault::Value("\"exact\""),
        "the controller's q̇: exact, the backward difference of the measured q over one sample, or that difference through a first-order low-pass");
    DRIVE_VELOCITY_CUTOFF_HZ = Key::new(&["drive"], "velocity_cutoff_hz", Kind::Float, KeyDefault::Derived("required for `\"filtered\"`"),
        "the low-pass cutoff f_c of the filtered velocity, below sample_hz/2").unit("Hz").check(Check::Positive);
    DRIVE_CURRENT_NOISE = Key::new(&["drive"], "current_noise", Kind::Float, KeyDefault::Value("0"),
        "standard deviation of the Gaussian noise on the measured I, drawn from the arm's own random stream (needs `sample_hz`)")
        .unit("A").check(Check::NonNegative).design(&[axis("current_noise", Check::NonNegative)])
        .slot(|s| s.drive.as_ref().map(|d| Value::from(d.current_noise)), |s, _, v| s.drive_mut().current_noise = v);
    DRIVE_CURRENT_BITS = Key::new(&["drive"], "current_bits", Kind::Integer, KeyDefault::Derived("none: no ADC rounding"),
        "bits of the current ADC: the measured I rounded to 2·current_range/2^bits and held within ±current_range (1 to 32)");
    DRIVE_CURRENT_RANGE = Key::new(&["drive"], "current_range", Kind::Float, KeyDefault::Derived("`i_max`"),
        "full-scale range of the current ADC").unit("A").check(Check::Positive);
    DRIVE_NOISE_STREAM = Key::new(&["drive"], "noise_stream", Kind::Shape("`[seed, arm]`"), KeyDefault::Value("[0, 0]"),
        "the random stream of a single run's current noise; in a sweep arm i draws from (seed, i), and a rerun of it (`simulate --from`) writes that here");

    GRID = Key::new(&["design"], "grid", Kind::Shape("`\"factorial\"` or `\"zip\"`"), KeyDefault::Value("\"factorial\""),
        "every combination of the lists, or the i-th value of every list together (the lists must then have equal lengths)");
}

/// The key and element of every design axis, in the order of the keys.
pub(crate) fn design_axes() -> impl Iterator<Item = (&'static Key, usize)> {
    KEYS.iter().flat_map(|k| (0..k.design.len()).map(move |i| (k, i)))
}

/// Whether a key belongs to the robust controller alone.
pub(crate) fn robust_only(key: &Key) -> bool {
    key.tables.iter().all(|t| t.starts_with(ROBUST.path().as_str()))
}

fn markdown_table(header: &[&str], rows: impl Iterator<Item = Vec<String>>) -> String {
    let mut out = format!("| {} |\n|{}\n", header.join(" | "), "---|".repeat(header.len()));
    for row in rows {
        out += &format!("| {} |\n", row.join(" | "));
    }
    out
}

/// The generated table of a docs marker: `keys <tables>` (the keys found in
/// exactly these tables, comma-separated), `params` (the arm parameters) or
/// `design axes`.
fn generated_table(what: &str) -> Option<String> {
    if what == "params" {
        let sign = |s: Sign| if s == Sign::Positive { "> 0" } else { "≥ 0" };
        let scale = |s: Scale| if s == Scale::Scaled { "yes" } else { "no" };
        return Some(markdown_table(
            &["name", "unit", "must be", "scaled by `[sampling].scale`", "meaning"],
            PARAMS.iter().map(|p| vec![format!("`{}`", p.name), p.unit.into(), sign(p.sign).into(), scale(p.scale).into(), p.doc.into()]),
        ));
    }
    if what == "chain params" {
        use crate::plant::chain::params::CHAIN_PARAMS;
        return Some(markdown_table(
            &["key", "column", "unit", "the value is", "meaning"],
            CHAIN_PARAMS.iter().map(|p| {
                let value = match (p.relative, p.positive) {
                    (true, _) => "a scale, 1 at nominal",
                    (false, true) => "the quantity, > 0",
                    (false, false) => "the quantity, ≥ 0",
                };
                vec![format!("`{}`", p.key), format!("`p_{}<j>`", p.column), p.unit.into(), value.into(), p.doc.into()]
            }),
        ));
    }
    if what == "design axes" {
        let values = |c: Check| if c == Check::NonNegative { "floats ≥ 0" } else { "floats > 0" };
        let box_axes = [
            vec![
                format!("`{}`", super::DesignParam::BoxScale.name()),
                values(super::DesignParam::BoxScale.check()).into(),
                "scales every sampled parameter range and the design box about the nominal arm, as `--box-scale` (docs/margin.md)".into(),
            ],
            vec![
                "`range.<parameter>`".into(),
                values(super::DesignParam::Range(0).check()).into(),
                "sets that parameter's sampled range and design-box range to nominal × [1 − w, 1 + w]; in a file, `[design.range]` with the parameter's name as key".into(),
            ],
        ];
        return Some(markdown_table(
            &["key", "values", "meaning"],
            design_axes()
                .map(|(k, i)| {
                    let only = if robust_only(k) { " (robust only)" } else { "" };
                    let element = if k.design.len() > 1 { format!(" element {i} of") } else { String::new() };
                    vec![
                        format!("`{}`", k.design[i].name),
                        values(k.design[i].check).into(),
                        format!("replaces{element} `{}`{only}", k.path()),
                    ]
                })
                .chain(box_axes),
        ));
    }
    let tables: Vec<&str> = what.strip_prefix("keys ")?.split(", ").map(|t| t.trim_matches(|c| c == '[' || c == ']')).collect();
    let rows: Vec<&Key> = KEYS.iter().filter(|k| k.kind != Kind::Table && k.tables == tables.as_slice()).collect();
    (!rows.is_empty()).then(|| {
        markdown_table(
            &["key", "type", "default", "meaning"],
            rows.into_iter().map(|k| vec![format!("`{}`", k.name), k.type_text(), k.default_text(), k.meaning_text()]),
        )
    })
}

/// `doc` (the text of `docs/scenarios.md`) with every generated table
/// written anew: each sits between a line `<!-- generated: WHAT -->` and a
/// line `<!-- end generated -->`. An error names a marker that generates
/// nothing, or a key that no marker documents.
pub fn key_tables_in(doc: &str) -> Result<String, String> {
    const END: &str = "<!-- end generated -->";
    let mut out = String::new();
    let mut documented: Vec<&str> = Vec::new();
    let mut rest = doc;
    while let Some(start) = rest.find("<!-- generated: ") {
        let line_end = start + rest[start..].find('\n').ok_or("a marker ends the file")? + 1;
        let what = rest[start..line_end].trim().trim_start_matches("<!-- generated: ").trim_end_matches("-->").trim();
        let end = line_end + rest[line_end..].find(END).ok_or_else(|| format!("marker {what:?} has no {END:?}"))?;
        let table = generated_table(what).ok_or_else(|| format!("marker {what:?} generates no table"))?;
        out += &rest[..line_end];
        out += &table;
        out += END;
        documented.push(what);
        rest = &rest[end + END.len()..];
    }
    out += rest;
    for k in KEYS.iter().filter(|k| k.kind != Kind::Table) {
        let marker = format!("keys {}", k.tables.iter().map(|t| format!("[{t}]")).collect::<Vec<_>>().join(", "));
        if !documented.contains(&marker.as_str()) {
            return Err(format!("no table documents {}: add <!-- generated: {marker} -->", k.path()));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::raw::*;
    use super::*;
    use serde::de::{self, Deserialize, Visitor};

    /// The field names a serde struct reads, caught from its `deserialize_struct` call.
    fn fields<'de, T: Deserialize<'de>>() -> Vec<&'static str> {
        struct Probe(Option<&'static [&'static str]>);
        impl<'de> de::Deserializer<'de> for &mut Probe {
            type Error = de::value::Error;
            fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
                Err(de::Error::custom("not a struct"))
            }
            fn deserialize_struct<V: Visitor<'de>>(
                self,
                _: &'static str,
                fields: &'static [&'static str],
                _: V,
            ) -> Result<V::Value, Self::Error> {
                self.0 = Some(fields);
                Err(de::Error::custom("probed"))
            }
            serde::forward_to_deserialize_any! {
                bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option unit
                unit_struct newtype_struct seq tuple tuple_struct map enum identifier ignored_any
            }
        }
        let mut probe = Probe(None);
        let _ = T::deserialize(&mut probe);
        let mut names = probe.0.expect("a struct").to_vec();
        names.sort_unstable();
        names
    }

    /// The names the table has directly in `table`: its keys and the
    /// tables below it.
    fn table_names(table: &str) -> Vec<&'static str> {
        let mut names: Vec<&str> = KEYS.iter().filter(|k| k.tables.contains(&table)).map(|k| k.name).collect();
        names.sort_unstable();
        names.dedup();
        names
    }

    #[test]
    fn the_raw_structs_read_the_keys_of_the_table() {
        let structs: [(&str, Vec<&str>); 16] = [
            ("", fields::<RawScenario>()),
            ("plant", fields::<RawPlant>()),
            ("design_box", fields::<RawBox>()),
            ("controller", fields::<RawController>()),
            ("controller.robust", fields::<RawRobust>()),
            ("controller.corrective", fields::<RawCorrective>()),
            ("trajectory", fields::<RawSignal>()),
            ("disturbance.torque", fields::<RawSignal>()),
            ("disturbance", fields::<RawDisturbance>()),
            ("initial", fields::<RawInitial>()),
            ("integration", fields::<RawIntegration>()),
            ("sampling", fields::<RawSampling>()),
            ("sampling.torque", fields::<RawSignalRanges>()),
            ("sampling.initial", fields::<RawInitialRanges>()),
            ("plant.nominal", fields::<RawParams>()),
            ("drive", fields::<super::super::drive::RawDrive>()),
        ];
        for (table, read) in structs {
            let mut expected = if table == "plant.nominal" { PARAMS.iter().map(|p| p.name).collect() } else { table_names(table) };
            // The sections of the file are keys of the top level.
            if table.is_empty() {
                expected.extend([
                    "plant",
                    "design_box",
                    "controller",
                    "trajectory",
                    "disturbance",
                    "initial",
                    "integration",
                    "sampling",
                    "design",
                    "drive",
                ]);
            }
            expected.sort_unstable();
            assert_eq!(read, expected, "[{table}]");
        }
    }

    #[test]
    fn every_default_value_reads_as_its_kind() {
        for k in KEYS {
            if let KeyDefault::Value(v) = k.default {
                match k.kind {
                    Kind::Float => assert!(v.parse::<f64>().is_ok(), "{}", k.path()),
                    Kind::Integer => assert!(v.parse::<u64>().is_ok(), "{}", k.path()),
                    _ => {}
                }
            }
            if let Some(by) = k.sampled_by {
                let (table, name) = by.rsplit_once('.').unwrap();
                assert!(KEYS.iter().any(|s| s.name == name && s.tables.contains(&table)), "{}: {by}", k.path());
            }
        }
    }

    #[test]
    fn design_params_are_the_design_axes_of_the_table() {
        let names: Vec<&str> = design_axes().map(|(k, i)| k.design[i].name).collect();
        assert_eq!(DesignParam::ALL.map(|p| p.name()).to_vec(), names);
        for (k, _) in design_axes() {
            assert!(k.slot.is_some(), "{}: a design axis needs a slot to be set through", k.path());
        }
    }
}
