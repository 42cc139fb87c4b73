//! WGSL source of the kernel, assembled for a precision: the precision's
//! `real` library (`shaders/real_f32.wgsl` or `shaders/real_f64.wgsl`)
//! followed by one file per Rust module it mirrors; and of the f64 math
//! probe (`shaders/probe_f64.wgsl`).

use crate::sim::Precision;

pub(crate) const REAL_F32: &str = include_str!("../../shaders/real_f32.wgsl");
pub(crate) const REAL_F64: &str = include_str!("../../shaders/real_f64.wgsl");
/// The status values and the dispatch's `Config`, shared by both kernels.
pub(crate) const CONFIG: &str = include_str!("../../shaders/config.wgsl");
/// The statistics' slots, shared by both kernels.
pub(crate) const STATS_SLOTS: &str = include_str!("../../shaders/stats_slots.wgsl");

/// The kernel's files after `real`, each with the Rust module it mirrors.
pub(crate) const MODULES: [(&str, &str); 9] = [
    ("dual.wgsl", include_str!("../../shaders/dual.wgsl")),
    ("model.wgsl", include_str!("../../shaders/model.wgsl")),
    ("signal.wgsl", include_str!("../../shaders/signal.wgsl")),
    ("control.wgsl", include_str!("../../shaders/control.wgsl")),
    ("rk4.wgsl", include_str!("../../shaders/rk4.wgsl")),
    ("stats_slots.wgsl", STATS_SLOTS),
    ("stats.wgsl", include_str!("../../shaders/stats.wgsl")),
    ("config.wgsl", CONFIG),
    ("engine.wgsl", include_str!("../../shaders/engine.wgsl")),
];

/// Workgroup size of `main` (`@workgroup_size(64)` in the kernel).
pub(crate) const WORKGROUP_SIZE: u32 = 64;

/// The `real` library of a precision.
pub(crate) fn real_library(precision: Precision) -> &'static str {
    match precision {
        Precision::F32 => REAL_F32,
        Precision::F64 => REAL_F64,
    }
}

/// The f64 `real` library with the probe's entry point after it.
pub(crate) fn probe_source() -> String {
    format!("{REAL_F64}\n{}", include_str!("../../shaders/probe_f64.wgsl"))
}

/// The complete WGSL module for a precision.
pub fn kernel_source(precision: Precision) -> String {
    let mut src = real_library(precision).to_string();
    for (_, text) in MODULES {
        src.push('\n');
        src.push_str(text);
    }
    src
}

#[cfg(test)]
mod tests {
    //! Twins the kernel cannot share with Rust, checked without an adapter:
    //! the soft math's constants against `src/numeric/soft_math.rs`, and
    //! the physics written twice in WGSL (plainly and on dual numbers)
    //! against a change to one of a pair alone.

    use super::*;

    const SOFT_MATH_RS: &str = include_str!("../numeric/soft_math.rs");

    /// Whether a literal is a small exact constant (½, 1, 2, 4, …) that
    /// both sides write for reasons of their own (selects, halvings).
    fn is_trivial(v: f64) -> bool {
        v.abs() <= 8.0 && (v * 8.0).fract() == 0.0
    }

    /// The float literals of Rust source outside comments, by absolute value.
    fn rust_literals(text: &str) -> Vec<f64> {
        let mut out = Vec::new();
        for line in text.lines() {
            let code: Vec<char> = line.split("//").next().unwrap_or("").chars().collect();
            let mut i = 0;
            while i < code.len() {
                let starts = code[i].is_ascii_digit() && (i == 0 || !(code[i - 1].is_alphanumeric() || "_.".contains(code[i - 1])));
                if !starts {
                    i += 1;
                    continue;
                }
                let mut j = i;
                while j < code.len()
                    && (code[j].is_ascii_digit() || "_.eE".contains(code[j]) || ("+-".contains(code[j]) && "eE".contains(code[j - 1])))
                {
                    j += 1;
                }
                let token: String = code[i..j].iter().filter(|c| **c != '_').collect();
                if token.contains(['.', 'e', 'E']) {
                    out.push(token.parse::<f64>().unwrap_or_else(|e| panic!("{token}: {e}")).abs());
                }
                i = j;
            }
        }
        out
    }

    /// `const NAME: TY = LITERAL;` of Rust source, as (name, value).
    fn rust_constants(text: &str, ty: &str) -> Vec<(String, f64)> {
        text.lines()
            .filter_map(|l| {
                let rest = l.trim().trim_start_matches("pub ").strip_prefix("const ")?;
                let (name, rest) = rest.split_once(':')?;
                let value = rest.trim().strip_prefix(ty)?.trim().strip_prefix('=')?.trim().strip_suffix(';')?;
                Some((name.trim().to_string(), value.replace('_', "").parse().ok()?))
            })
            .collect()
    }

    fn literal_value(l: &naga::Literal) -> Option<f64> {
        match *l {
            naga::Literal::F64(v) | naga::Literal::AbstractFloat(v) => Some(v),
            naga::Literal::F32(v) => Some(v as f64),
            _ => None,
        }
    }

    /// A `real` library's named float constants, and every float literal of
    /// its constants and function bodies by absolute value.
    fn wgsl_constants_and_literals(src: &str) -> (Vec<(String, f64)>, Vec<f64>) {
        let m = naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(src)));
        let named = m
            .constants
            .iter()
            .filter_map(|(_, c)| match &m.global_expressions[c.init] {
                naga::Expression::Literal(l) => Some((c.name.clone()?, literal_value(l)?)),
                _ => None,
            })
            .collect();
        let mut all = Vec::new();
        let bodies = m.functions.iter().map(|(_, f)| &f.expressions);
        for exprs in std::iter::once(&m.global_expressions).chain(bodies) {
            all.extend(exprs.iter().filter_map(|(_, e)| match e {
                naga::Expression::Literal(l) => literal_value(l).map(f64::abs),
                _ => None,
            }));
        }
        (named, all)
    }

    /// One precision: every named constant of the WGSL library is the Rust
    /// constant of its name, bit for bit in that precision, and the two
    /// sides write the same set of literals (the polynomials' coefficients
    /// that neither names included).
    fn check_soft_math(wgsl: &str, rust: &str, ty: &str, round: fn(f64) -> f64) {
        let (named, wgsl_literals) = wgsl_constants_and_literals(wgsl);
        let rust_named = rust_constants(rust, ty);
        let names: Vec<&str> = named.iter().map(|(n, _)| n.as_str()).collect();
        for (name, value) in named.iter().filter(|(n, _)| !["REAL_BYTES", "ANCHOR_PERIOD"].contains(&n.as_str())) {
            let twin = rust_named.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("{ty}: WGSL const {name} has no Rust twin"));
            assert_eq!(value.to_bits(), round(twin.1).to_bits(), "{ty} {name}: WGSL {value:e}, Rust {:e}", twin.1);
        }
        let set = |v: Vec<f64>| {
            let mut bits: Vec<u64> = v.into_iter().filter(|x| !is_trivial(*x)).map(|x| round(x).to_bits()).collect();
            bits.sort_unstable();
            bits.dedup();
            bits
        };
        let (wgsl_set, rust_set) = (set(wgsl_literals), set(rust_literals(rust)));
        let only = |a: &[u64], b: &[u64]| a.iter().filter(|x| !b.contains(x)).map(|x| f64::from_bits(*x)).collect::<Vec<f64>>();
        assert!(only(&wgsl_set, &rust_set).is_empty(), "{ty}: literals only in WGSL: {:?}", only(&wgsl_set, &rust_set));
        assert!(only(&rust_set, &wgsl_set).is_empty(), "{ty}: literals only in Rust: {:?}", only(&rust_set, &wgsl_set));
        assert!(wgsl_set.len() >= 12, "{ty}: only {} literals found ({names:?})", wgsl_set.len());
    }

    #[test]
    fn the_soft_math_constants_are_their_rust_twins() {
        let tests = SOFT_MATH_RS.find("#[cfg(test)]").expect("soft_math.rs has its tests");
        let single = SOFT_MATH_RS.find("pub mod single {").expect("soft_math.rs has its f32 module");
        assert!(tests < single, "soft_math.rs: the f64 part, its tests, then the f32 module");
        check_soft_math(REAL_F64, &SOFT_MATH_RS[..tests], "f64", |v| v);
        check_soft_math(REAL_F32, &SOFT_MATH_RS[single..], "f32", |v| v as f32 as f64);
        // And the check sees a changed digit.
        let changed = REAL_F64.replace("S3: f64 = -1.98412698298579493134e-04", "S3: f64 = -1.98412698398579493134e-04");
        assert_ne!(changed, REAL_F64);
        let run = std::panic::catch_unwind(|| check_soft_math(&changed, &SOFT_MATH_RS[..tests], "f64", |v| v));
        assert!(run.is_err(), "a changed S3 went unnoticed");
    }

    /// A WGSL function's text, `fn name(` to its closing brace.
    fn function_text<'a>(src: &'a str, name: &str) -> &'a str {
        let start = src.find(&format!("fn {name}(")).unwrap_or_else(|| panic!("no fn {name}"));
        let mut depth = 0;
        for (i, c) in src[start..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' if depth == 1 => return &src[start..start + i + 1],
                '}' => depth -= 1,
                _ => {}
            }
        }
        panic!("fn {name} does not end")
    }

    /// FNV-1a of a function's text with its whitespace normalized.
    fn text_hash(text: &str) -> u64 {
        let normal = text.split_whitespace().collect::<Vec<_>>().join(" ");
        normal.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
    }

    /// The physics the kernel writes twice: plainly for the RK4 stages, and
    /// on dual numbers for ŵ_L and u̇_L, whose primal part must be the plain
    /// body operation for operation (results are compared bit for bit with
    /// the CPU's one generic body). Written once on duals, the plain callers
    /// taking the primal part, the corrective kernel kept its bits but the
    /// robust kernel's results changed on lavapipe in the last bits (its
    /// compiler rounds the same IEEE operations differently in the larger
    /// expression graph), at a speed the host's noise could not tell apart
    /// (docs/benchmarks.md); so the twins stay, pinned: (file, plain fn,
    /// its hash, dual fn, its hash).
    const PHYSICS_TWINS: [(&str, &str, u64, &str, u64); 11] = [
        ("model.wgsl", "mass_matrix_at_cos", 0xab7f4b8cd090fea3, "mass_matrix_dual", 0xa91ad648edf91dcd),
        ("model.wgsl", "coriolis_matrix_trig", 0xe83f277e480e213f, "coriolis_matrix_dual", 0xf0ff55db4618be18),
        ("model.wgsl", "gravity_trig", 0x8321a7ed1729fb36, "gravity_dual", 0x8acef31bed385158),
        ("model.wgsl", "friction", 0xd68c13bef7a5bbce, "friction_dual", 0xfc134e2984031298),
        ("model.wgsl", "trig_of", 0x3a9cb5d5e4d072ca, "trig_dual", 0xe9decd829dedb40f),
        ("model.wgsl", "m2_mul_vec", 0x0cf1be362cde854a, "dm2_mul_vec", 0x1de54d508ccb2bf0),
        ("control.wgsl", "plain_robust_term", 0x08908de7c8dddecb, "robust_term", 0xaaf6a5ed7e814d1f),
        ("control.wgsl", "model_w_l_trig", 0xf9e58213492a64ed, "model_w_l_dual", 0x2f0086280ec506a3),
        ("control.wgsl", "control_robust", 0x7317f1c3c027fd57, "rho_l", 0x70f5c642fa49bea7),
        ("control.wgsl", "control_robust", 0x7317f1c3c027fd57, "rho_e", 0xd5a68981375489fa),
        ("control.wgsl", "control_robust", 0x7317f1c3c027fd57, "fictitious_current_robust", 0x850180c6fb2009a6),
    ];

    #[test]
    fn a_physics_twin_changes_only_with_its_twin() {
        let mut changed = Vec::new();
        for (file, plain, plain_pin, dual, dual_pin) in PHYSICS_TWINS {
            let src = MODULES.iter().find(|(n, _)| *n == file).unwrap_or_else(|| panic!("no {file}")).1;
            let (p, d) = (text_hash(function_text(src, plain)), text_hash(function_text(src, dual)));
            match (p == plain_pin, d == dual_pin) {
                (true, true) => {}
                (false, true) => changed.push(format!("{file}: {plain} changed (now {p:#018x}) but its dual twin {dual} did not")),
                (true, false) => changed.push(format!("{file}: {dual} changed (now {d:#018x}) but its plain twin {plain} did not")),
                (false, false) => changed.push(format!(
                    "{file}: {plain} and {dual} both changed: check that {dual}'s primal part is {plain} operation for operation, run tests/gpu.rs, then pin {p:#018x} and {d:#018x}"
                )),
            }
        }
        assert!(changed.is_empty(), "{}", changed.join("\n"));
        // The pin sees a one-character change.
        let f = function_text(MODULES[1].1, "gravity_dual");
        assert_ne!(text_hash(f), text_hash(&f.replacen("p.g", "p.l1", 1)));
    }
}
