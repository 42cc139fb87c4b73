//! The chain's dynamics against Pinocchio, the field's reference
//! implementation: M (crba), the Christoffel-consistent C
//! (computeCoriolisMatrix), G (computeGeneralizedGravity), M q̈ + C q̇ + G
//! (rnea), the forward dynamics (aba) and the energies, on random chains of
//! 1 to 7 revolute joints (random axes, joint origins, masses, centers of
//! mass, physical inertia tensors, armatures, gravity) at random states, and
//! on the paper's two-link arm (`tests/python/pinocchio_dynamics.py`); and
//! the published and built-in URDF arms end to end: `rled arm --json` on the
//! file against Pinocchio reading the same file with its own URDF parser
//! (`tests/python/pinocchio_urdf.py`).
//!
//! The Python is `RLED_PYTHON` (default `python3`), with Pinocchio (pip
//! `pin`). Without it the test is reported as ignored, with the reason; with
//! `RLED_REQUIRE_PYTHON=1` it fails instead.

mod common;

use common::{root, s, tmpdir, TestRng};
use rled::internals::{chain_terms, paper_arm_spec, ArmSpec, ChainTerms, LinkSpec, MotorSpec};
use rled::ArmParams;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::process::Command;

/// The most joints a chain has (`MAX_JOINTS` of src/plant/chain).
const MAX_JOINTS: usize = 7;
/// Agreement asked of every matrix and vector, relative to its norm.
const TOLERANCE: f64 = 1e-12;

fn python() -> String {
    std::env::var("RLED_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Why the Python cannot run the check, if it cannot.
fn missing() -> Option<String> {
    let py = python();
    match Command::new(&py).args(["-c", "import pinocchio"]).output() {
        Ok(o) if o.status.success() => None,
        Ok(o) => Some(format!("{py} lacks pinocchio ({})", String::from_utf8_lossy(&o.stderr).trim().lines().last().unwrap_or(""))),
        Err(e) => Some(format!("no {py} ({e})")),
    }
}

/// A unit vector, uniform on the sphere.
fn unit_vector(rng: &mut TestRng) -> [f64; 3] {
    loop {
        let v = [(); 3].map(|_| rng.uniform(-1.0, 1.0));
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if (0.1..=1.0).contains(&norm) {
            return v.map(|x| x / norm);
        }
    }
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// URDF's R = Rz(yaw) Ry(pitch) Rx(roll) of random angles.
fn rotation(rng: &mut TestRng) -> [[f64; 3]; 3] {
    let [roll, pitch, yaw] = [(); 3].map(|_| rng.uniform(-std::f64::consts::PI, std::f64::consts::PI));
    let (cr, sr, cp, sp, cy, sy) = (roll.cos(), roll.sin(), pitch.cos(), pitch.sin(), yaw.cos(), yaw.sin());
    let rx = [[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]];
    let ry = [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]];
    let rz = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]];
    mat_mul(&mat_mul(&rz, &ry), &rx)
}

/// R diag(a, b, c) Rᵀ, the principal moments satisfying the triangle inequality.
fn inertia(rng: &mut TestRng) -> [[f64; 3]; 3] {
    let a = rng.uniform(0.005, 0.2);
    let b = rng.uniform(0.005, 0.2);
    let c = rng.uniform((a - b).abs(), a + b);
    let r = rotation(rng);
    std::array::from_fn(|i| std::array::from_fn(|j| r[i][0] * a * r[j][0] + r[i][1] * b * r[j][1] + r[i][2] * c * r[j][2]))
}

fn random_spec(rng: &mut TestRng, n: usize) -> ArmSpec {
    let vector = |rng: &mut TestRng, h: f64| [(); 3].map(|_| rng.uniform(-h, h));
    let links = (0..n)
        .map(|i| LinkSpec {
            joint: format!("joint{i}"),
            link: format!("link{i}"),
            rotation: rotation(rng),
            translation: vector(rng, 0.4),
            axis: unit_vector(rng),
            mass: rng.uniform(0.2, 4.0),
            com: vector(rng, 0.2),
            inertia: inertia(rng),
            limits: None,
        })
        .collect();
    let motors = (0..n)
        .map(|_| MotorSpec {
            resistance: 1.0,
            inductance: 0.01,
            torque_constant: 1.0,
            gear_ratio: rng.uniform(1.0, 50.0),
            rotor_inertia: rng.uniform(0.0, 2e-5),
            viscous: 0.0,
            coulomb: 0.0,
        })
        .collect();
    let gravity = unit_vector(rng).map(|g| g * rng.uniform(1.0, 12.0));
    ArmSpec { name: format!("random{n}"), links, motors, gravity }
}

/// One arm at one state.
struct Case {
    spec: ArmSpec,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    tau: Vec<f64>,
}

fn cases() -> Vec<Case> {
    let mut rng = TestRng(0x5EED_C4A1);
    let state = |rng: &mut TestRng, n: usize, h: f64| (0..n).map(|_| rng.uniform(-h, h)).collect::<Vec<f64>>();
    let mut out = Vec::new();
    // 70 random chains, n = 1 … 7 ten times each, two states each.
    for k in 0..70 {
        let spec = random_spec(&mut rng, 1 + k % MAX_JOINTS);
        for _ in 0..2 {
            let n = spec.links.len();
            let (q, qd, qdd, tau) = (state(&mut rng, n, 4.0), state(&mut rng, n, 3.0), state(&mut rng, n, 5.0), state(&mut rng, n, 20.0));
            out.push(Case { spec: spec.clone(), q, qd, qdd, tau });
        }
    }
    // The paper's arm, nominal and with every parameter scaled.
    for params in [ArmParams::paper_nominal(), rng.params(), rng.params()] {
        let spec = paper_arm_spec(&params);
        for _ in 0..3 {
            let (q, qd, qdd, tau) = (state(&mut rng, 2, 4.0), state(&mut rng, 2, 3.0), state(&mut rng, 2, 5.0), state(&mut rng, 2, 20.0));
            out.push(Case { spec: spec.clone(), q, qd, qdd, tau });
        }
    }
    out
}

fn case_json(case: &Case) -> Value {
    let links: Vec<Value> = case
        .spec
        .links
        .iter()
        .zip(&case.spec.motors)
        .map(|(link, motor)| {
            json!({
                "rotation": link.rotation, "translation": link.translation, "axis": link.axis,
                "mass": link.mass, "com": link.com, "inertia": link.inertia,
                // The joint sees the rotor's inertia times N² (MotorSpec::rotor_inertia).
                "armature": motor.rotor_inertia * motor.gear_ratio * motor.gear_ratio,
            })
        })
        .collect();
    json!({
        "chain": {"links": links, "gravity": case.spec.gravity},
        "q": case.q, "qd": case.qd, "qdd": case.qdd, "tau": case.tau,
    })
}

fn numbers(v: &Value, what: &str) -> Result<Vec<f64>, String> {
    v.as_array().ok_or(format!("{what}: not an array"))?.iter().map(|x| x.as_f64().ok_or(format!("{what}: not a number"))).collect()
}

fn matrix(v: &Value, what: &str) -> Result<Vec<f64>, String> {
    let rows = v.as_array().ok_or(format!("{what}: not an array"))?;
    Ok(rows.iter().map(|row| numbers(row, what)).collect::<Result<Vec<_>, _>>()?.concat())
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// ‖ours − theirs‖.
fn difference_norm(ours: &[f64], theirs: &[f64]) -> f64 {
    norm(&ours.iter().zip(theirs).map(|(a, b)| a - b).collect::<Vec<f64>>())
}

/// Every term of one case against Pinocchio's: the failures, described, and
/// the largest relative difference of each term so far in `worst`.
fn compare(index: usize, case: &Case, ours: &ChainTerms, theirs: &Value, worst: &mut BTreeMap<&'static str, f64>) -> Vec<String> {
    let n = case.spec.links.len();
    let mut failures = Vec::new();
    // `floor`: the least norm the difference is relative to (C's natural
    // size ‖M‖‖q̇‖: a single joint's C is 0 but for rounding).
    let mut check = |what: &'static str, ours: Vec<f64>, theirs: Result<Vec<f64>, String>, floor: f64| match theirs {
        Err(e) => failures.push(format!("case {index}: {e}")),
        Ok(theirs) if theirs.len() != ours.len() => {
            failures.push(format!("case {index}: {what} has {} entries, not {}", theirs.len(), ours.len()))
        }
        Ok(theirs) => {
            let d = difference_norm(&ours, &theirs) / norm(&theirs).max(floor);
            let largest = worst.entry(what).or_insert(0.0);
            *largest = largest.max(d);
            if d.is_nan() || d > TOLERANCE {
                failures.push(format!(
                    "case {index} ({}, n = {n}): {what} off by {d:e} relative:\n  ours   {ours:?}\n  theirs {theirs:?}",
                    case.spec.name
                ));
            }
        }
    };
    let mass_matrix = matrix(&theirs["mass_matrix"], "M");
    let coriolis_floor = mass_matrix.as_ref().map_or(0.0, |m| norm(m) * norm(&case.qd));
    check("M", ours.mass_matrix.concat(), mass_matrix, 0.0);
    check("C", ours.coriolis_matrix.concat(), matrix(&theirs["coriolis_matrix"], "C"), coriolis_floor);
    check("G", ours.gravity.clone(), numbers(&theirs["gravity"], "G"), 0.0);
    check("M q̈ + C q̇ + G", ours.inverse_dynamics.clone(), numbers(&theirs["rnea"], "rnea"), 0.0);
    check("q̈ (CRBA + LDLᵀ)", ours.forward_dynamics_crba.clone(), numbers(&theirs["aba"], "aba"), 0.0);
    check("q̈ (ABA)", ours.forward_dynamics_aba.clone(), numbers(&theirs["aba"], "aba"), 0.0);
    let scalar = |key: &str| theirs[key].as_f64().map(|x| vec![x]).ok_or(format!("{key}: not a number"));
    check("kinetic energy", vec![ours.kinetic_energy], scalar("kinetic_energy"), 0.0);
    check("potential energy", vec![ours.potential_energy], scalar("potential_energy"), 0.0);
    failures
}

/// `tests/python/SCRIPT` on `{"cases": cases}` written to `dir`: Pinocchio's
/// version and its result for each case, in case order.
fn pinocchio(dir: &std::path::Path, script: &str, cases: Vec<Value>) -> Result<(String, Vec<Value>), String> {
    let input = dir.join("cases.json");
    std::fs::write(&input, json!({ "cases": cases }).to_string()).map_err(|e| e.to_string())?;
    let script = root().join("tests").join("python").join(script);
    let o = Command::new(python()).arg(&script).arg(&input).output().map_err(|e| e.to_string())?;
    if !o.status.success() {
        return Err(format!("{} failed:\n{}", s(&script), String::from_utf8_lossy(&o.stderr)));
    }
    let answer: Value = serde_json::from_slice(&o.stdout).map_err(|e| format!("{} wrote no JSON: {e}", s(&script)))?;
    let results = answer["results"].as_array().ok_or("no results array")?;
    if results.len() != cases.len() {
        return Err(format!("{} results for {} cases", results.len(), cases.len()));
    }
    Ok((answer["pinocchio"].to_string(), results.clone()))
}

fn chains_agree_with_pinocchio() -> Result<(), String> {
    let cases = cases();
    let dir = tmpdir("chain-pinocchio");
    let (version, results) = pinocchio(&dir, "pinocchio_dynamics.py", cases.iter().map(case_json).collect())?;
    let mut worst = BTreeMap::new();
    let mut failures = Vec::new();
    for (index, (case, theirs)) in cases.iter().zip(results).enumerate() {
        let ours = chain_terms(&case.spec, &case.q, &case.qd, &case.qdd, &case.tau);
        failures.extend(compare(index, case, &ours, &theirs, &mut worst));
    }
    let _ = std::fs::remove_dir_all(&dir);
    let worst: Vec<String> = worst.iter().map(|(what, d)| format!("{what} {d:.1e}")).collect();
    eprintln!("largest relative differences from Pinocchio {version}: {}", worst.join(", "));
    if failures.is_empty() {
        eprintln!("{} cases agree with Pinocchio within {TOLERANCE:e}", cases.len());
        Ok(())
    } else {
        Err(format!("{} of the comparisons fail:\n{}", failures.len(), failures.join("\n")))
    }
}

/// A motor table of `n` motors with random gear ratios and rotor inertias
/// (the only motor values M, C, G and τ depend on: the armature J_m N²).
fn random_motor_table(rng: &mut TestRng, n: usize) -> String {
    (0..n)
        .map(|_| {
            let (gear_ratio, rotor_inertia) = (rng.uniform(1.0, 150.0), rng.uniform(0.0, 3e-4));
            format!(
                "[[motor]]\nresistance = 1.0\ninductance = 0.01\ntorque_constant = 1.0\ngear_ratio = {gear_ratio:?}\n\
                 rotor_inertia = {rotor_inertia:?}\nviscous = 0.0\ncoulomb = 0.0\n\n"
            )
        })
        .collect()
}

/// One URDF arm at one state, through `rled arm --json`.
struct UrdfCase {
    label: String,
    urdf: std::path::PathBuf,
    motors: std::path::PathBuf,
    ours: Value,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
}

/// `rled arm URDF --motors MOTORS [--q … --qd … --qdd …] ARGS`, its stdout.
fn rled_arm(urdf: &std::path::Path, motors: &std::path::Path, state: Option<[&[f64]; 3]>, args: &[&str]) -> Result<Vec<u8>, String> {
    let join = |v: &[f64]| v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(",");
    let mut command = common::rled();
    command.arg("arm").arg(urdf).arg("--motors").arg(motors).args(args);
    if let Some([q, qd, qdd]) = state {
        command.args(["--q", &join(q), "--qd", &join(qd), "--qdd", &join(qdd)]);
    }
    let o = command.output().map_err(|e| e.to_string())?;
    if !o.status.success() {
        return Err(format!("rled arm {}: {}", s(urdf), common::describe(&o)));
    }
    Ok(o.stdout)
}

/// The published arms (the vendored UR5 and Panda of tests/data, unchanged
/// but for the Panda's two prismatic finger joints, welded) and every
/// built-in arm's URDF with its own motor table; each also as rled writes
/// it back (`rled arm --urdf`), so that Pinocchio checks that reading too.
/// M, C, G and the RNEA torque within 1e-12 relative, at random states.
fn urdf_arms_agree_with_pinocchio() -> Result<(), String> {
    let dir = tmpdir("urdf-pinocchio");
    let mut rng = TestRng(0x0AD5_EED5);
    let read = |path: &str| std::fs::read_to_string(root().join(path)).map_err(|e| format!("{path}: {e}"));
    let mut arms: Vec<(String, String, Option<String>)> = vec![
        ("ur5".into(), read("tests/data/ur5/ur5_robot.urdf")?, None),
        ("panda_fingers_welded".into(), read("tests/data/panda/panda.urdf")?.replace("type=\"prismatic\"", "type=\"fixed\""), None),
    ];
    for builtin in ["paper_2link", "puma560", "puma560_3axis"] {
        arms.push((builtin.into(), read(&format!("arms/{builtin}.urdf"))?, Some(read(&format!("arms/{builtin}.motors.toml"))?)));
    }
    let mut cases = Vec::new();
    for (name, text, motors) in arms {
        let urdf = dir.join(format!("{name}.urdf"));
        std::fs::write(&urdf, &text).map_err(|e| e.to_string())?;
        let joints = text.matches("type=\"revolute\"").count() + text.matches("type=\"continuous\"").count();
        let motors_path = dir.join(format!("{name}.motors.toml"));
        std::fs::write(&motors_path, motors.unwrap_or_else(|| random_motor_table(&mut rng, joints))).map_err(|e| e.to_string())?;
        let rewritten = dir.join(format!("{name}.rled.urdf"));
        std::fs::write(&rewritten, rled_arm(&urdf, &motors_path, None, &["--urdf"])?).map_err(|e| e.to_string())?;
        for _ in 0..4 {
            let state = |rng: &mut TestRng, h: f64| (0..joints).map(|_| rng.uniform(-h, h)).collect::<Vec<f64>>();
            let (q, qd, qdd) = (state(&mut rng, 3.0), state(&mut rng, 2.0), state(&mut rng, 5.0));
            let stdout = rled_arm(&urdf, &motors_path, Some([&q, &qd, &qdd]), &["--json"])?;
            let ours: Value = serde_json::from_slice(&stdout).map_err(|e| format!("rled arm {name} --json: {e}"))?;
            // A URDF's gravity is along the world −z (Pinocchio's default, which its side keeps).
            if ours["gravity"] != json!([0.0, 0.0, -9.81]) {
                return Err(format!("rled arm {name}: gravity {}, not [0, 0, -9.81]", ours["gravity"]));
            }
            for (label, path) in [(name.clone(), &urdf), (format!("{name} as rled writes it"), &rewritten)] {
                let (q, qd, qdd) = (q.clone(), qd.clone(), qdd.clone());
                cases.push(UrdfCase { label, urdf: path.clone(), motors: motors_path.clone(), ours: ours.clone(), q, qd, qdd });
            }
        }
    }
    let cases_json =
        cases.iter().map(|c| json!({"urdf": s(&c.urdf), "motors": s(&c.motors), "q": c.q, "qd": c.qd, "qdd": c.qdd})).collect();
    let (version, results) = pinocchio(&dir, "pinocchio_urdf.py", cases_json)?;
    let mut failures = Vec::new();
    let mut largest = 0.0_f64;
    for (case, theirs) in cases.iter().zip(results) {
        let coriolis_floor = matrix(&theirs["mass_matrix"], "M").map_or(0.0, |m| norm(&m) * norm(&case.qd));
        let terms = [
            ("M", "M", "mass_matrix", 0.0),
            ("C", "C", "coriolis_matrix", coriolis_floor),
            ("G", "G", "gravity", 0.0),
            ("M q̈ + C q̇ + G", "tau", "rnea", 0.0),
        ];
        for (what, our_key, their_key, floor) in terms {
            let pair = |v: &Value, what: &str| if v.get(0).is_some_and(Value::is_array) { matrix(v, what) } else { numbers(v, what) };
            match (pair(&case.ours[our_key], our_key), pair(&theirs[their_key], their_key)) {
                (Ok(ours), Ok(theirs)) if ours.len() == theirs.len() => {
                    let d = difference_norm(&ours, &theirs) / norm(&theirs).max(floor);
                    largest = largest.max(d);
                    if d.is_nan() || d > TOLERANCE {
                        failures.push(format!("{}: {what} off by {d:e} relative:\n  ours   {ours:?}\n  theirs {theirs:?}", case.label));
                    }
                }
                (Ok(ours), Ok(theirs)) => {
                    failures.push(format!("{}: {what} has {} entries, Pinocchio's {}", case.label, ours.len(), theirs.len()))
                }
                (Err(e), _) | (_, Err(e)) => failures.push(format!("{}: {e}", case.label)),
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("{} URDF cases: largest relative difference from Pinocchio {version}: {largest:.1e}", cases.len());
    if failures.is_empty() {
        Ok(())
    } else {
        Err(format!("{} of the comparisons fail:\n{}", failures.len(), failures.join("\n")))
    }
}

fn main() -> std::process::ExitCode {
    common::run_requiring(
        missing(),
        "RLED_REQUIRE_PYTHON",
        vec![
            ("chains_agree_with_pinocchio", chains_agree_with_pinocchio),
            ("urdf_arms_agree_with_pinocchio", urdf_arms_agree_with_pinocchio),
        ],
    )
}
