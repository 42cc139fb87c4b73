//! `rled arm`: what it reads of built-in arms and vendor URDFs, its JSON
//! (checked against properties the dynamics must have), and each class of
//! bad input refused with its own message and exit status 2.

mod common;

use serde_json::Value;
use std::path::{Path, PathBuf};

fn arm_json(args: &[&str]) -> Value {
    let out = common::run(&[&["arm"], args, &["--json"]].concat());
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(|row| row.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()).collect()
}

fn vector(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

/// The JSON has every documented key, M is symmetric with eigenvalues in
/// [m1, m2], ‖G‖ ≤ ḡ, ‖C‖_F ≤ c̄‖q̇‖·√n... (‖C‖₂ ≤ ‖C‖_F), and at q̈ = 0
/// τ = C q̇ + G.
#[test]
fn the_json_of_every_builtin_arm_is_consistent_with_its_bounds() {
    for (arm, n) in [("paper_2link", 2), ("puma560_3axis", 3), ("puma560", 6)] {
        let q: Vec<String> = (0..n).map(|j| format!("{}", 0.3 * j as f64 - 0.4)).collect();
        let qd: Vec<String> = (0..n).map(|j| format!("{}", 0.5 + 0.25 * j as f64)).collect();
        let (q, qd) = (q.join(","), qd.join(","));
        let j = arm_json(&[arm, "--q", &q, "--qd", &qd]);
        for key in ["M", "C", "G", "F", "tau", "gravity", "m1", "m2", "c_bar", "g_bar", "joints"] {
            assert!(j.get(key).is_some(), "{arm}: no key {key}");
        }
        assert_eq!(j["joints"].as_array().unwrap().len(), n);
        let (m, c, g, tau) = (matrix(&j["M"]), matrix(&j["C"]), vector(&j["G"]), vector(&j["tau"]));
        let qd: Vec<f64> = (0..n).map(|j| 0.5 + 0.25 * j as f64).collect();
        for a in 0..n {
            for b in 0..n {
                assert!((m[a][b] - m[b][a]).abs() <= 1e-12 * m[a][a].abs().max(1.0), "{arm}: M not symmetric");
            }
            let cqd: f64 = (0..n).map(|b| c[a][b] * qd[b]).sum();
            assert!((tau[a] - cqd - g[a]).abs() <= 1e-9 * (1.0 + g[a].abs()), "{arm}: τ ≠ C q̇ + G at q̈ = 0 (joint {a})");
        }
        // Gershgorin and the trace: every eigenvalue in [min(M_aa − Σ|M_ab|), trace].
        let trace: f64 = (0..n).map(|a| m[a][a]).sum();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let frobenius = c.iter().map(|r| norm(r).powi(2)).sum::<f64>().sqrt();
        let (m1, m2, c_bar, g_bar) =
            (j["m1"].as_f64().unwrap(), j["m2"].as_f64().unwrap(), j["c_bar"].as_f64().unwrap(), j["g_bar"].as_f64().unwrap());
        assert!(m1 >= 0.0 && m1 <= m2 && trace <= n as f64 * m2, "{arm}: m1 = {m1}, m2 = {m2}, trace {trace}");
        assert!(norm(&g) <= g_bar, "{arm}: ‖G‖ = {} above ḡ = {g_bar}", norm(&g));
        // ‖C‖₂ ≥ ‖C‖_F/√n, and ‖C‖₂ ≤ c̄‖q̇‖.
        assert!(frobenius / (n as f64).sqrt() <= c_bar * norm(&qd), "{arm}: C above its bound");
        for (a, row) in m.iter().enumerate() {
            assert!(row[a] >= m1, "{arm}: M_{a}{a} = {} below m1 = {m1}", row[a]);
        }
    }
}

#[test]
fn a_vendor_urdf_loads_with_a_motor_table() {
    let dir = common::TempDir::new("arm-ur5");
    let urdf = dir.join("ur5.urdf");
    std::fs::copy(common::root().join("tests/data/ur5/ur5_robot.urdf"), &urdf).unwrap();
    let row = "[[motor]]\nresistance = 1.0\ninductance = 0.002\ntorque_constant = 10.0\ngear_ratio = 100.0\nrotor_inertia = 1e-5\nviscous = 0.5\ncoulomb = 1.0\n";
    std::fs::write(dir.join("ur5.motors.toml"), row.repeat(6)).unwrap();
    let j = arm_json(&[urdf.to_str().unwrap()]);
    assert_eq!(j["n"], 6);
    let mass = j["total_mass"].as_f64().unwrap();
    assert!(mass > 15.0 && mass < 25.0, "UR5 total mass {mass} kg");
    // Rotor inertia 1e-5 × 100² = 0.1 kg·m² on every joint: m1 ≥ 0.1.
    assert!(j["m1"].as_f64().unwrap() >= 0.1 * (1.0 - 1e-9));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Writes `urdf` (and a motor table of `motors` rows) to a fresh folder;
/// returns it and the URDF's path.
fn files(name: &str, urdf: &str, motors: usize) -> (common::TempDir, PathBuf) {
    let dir = common::TempDir::new(&format!("arm-bad-{name}"));
    let path = dir.join("arm.urdf");
    std::fs::write(&path, urdf).unwrap();
    let row = "[[motor]]\nresistance = 1.0\ninductance = 0.01\ntorque_constant = 1.0\ngear_ratio = 1.0\nrotor_inertia = 0.0\nviscous = 0.1\ncoulomb = 0.0\n";
    std::fs::write(dir.join("arm.motors.toml"), row.repeat(motors)).unwrap();
    (dir, path)
}

fn link(name: &str, inertial: &str) -> String {
    format!("<link name=\"{name}\">{inertial}</link>")
}

const INERTIAL: &str = "<inertial><mass value=\"1\"/><origin xyz=\"0.5 0 0\"/><inertia ixx=\"0.01\" iyy=\"0.01\" izz=\"0.01\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial>";

fn joint(name: &str, kind: &str, parent: &str, child: &str) -> String {
    let limit =
        if kind == "revolute" || kind == "prismatic" { "<limit lower=\"-3\" upper=\"3\" effort=\"1\" velocity=\"1\"/>" } else { "" };
    format!("<joint name=\"{name}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{child}\"/><origin xyz=\"1 0 0\"/><axis xyz=\"0 0 1\"/>{limit}</joint>")
}

fn robot(parts: &[String]) -> String {
    format!("<robot name=\"test\">{}</robot>", parts.concat())
}

fn refused(name: &str, path: &Path, wants: &[&str]) {
    let out = common::run(&["arm", path.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
    for w in wants {
        assert!(stderr.contains(w), "{name}: the message does not say {w:?}: {stderr}");
    }
    assert!(!stderr.contains("panicked"), "{name}: {stderr}");
}

#[test]
fn every_class_of_bad_arm_is_refused_by_name() {
    let base = link("base", "");
    let good = |l2: &str| {
        robot(&[
            base.clone(),
            link("l1", INERTIAL),
            link("l2", l2),
            joint("j1", "revolute", "base", "l1"),
            joint("j2", "revolute", "l1", "l2"),
        ])
    };
    assert!(common::run(&["arm", files("good", &good(INERTIAL), 2).1.to_str().unwrap()]).status.success());
    let prismatic = robot(&[base.clone(), link("l1", INERTIAL), joint("slide", "prismatic", "base", "l1")]);
    refused("prismatic", &files("prismatic", &prismatic, 1).1, &["slide", "prismatic"]);
    let floating = robot(&[base.clone(), link("l1", INERTIAL), joint("free", "floating", "base", "l1")]);
    refused("floating", &files("floating", &floating, 1).1, &["free", "floating"]);
    let branch = robot(&[
        base.clone(),
        link("l1", INERTIAL),
        link("a", INERTIAL),
        link("b", INERTIAL),
        joint("j1", "revolute", "base", "l1"),
        joint("ja", "revolute", "l1", "a"),
        joint("jb", "revolute", "l1", "b"),
    ]);
    refused("branch", &files("branch", &branch, 3).1, &["l1"]);
    refused("missing inertial", &files("noinertial", &good(""), 2).1, &["l2"]);
    let nonphysical = INERTIAL.replace("izz=\"0.01\"", "izz=\"0.05\"");
    refused("non-physical inertia", &files("nonphysical", &good(&nonphysical), 2).1, &["l2"]);
    refused("motor table of the wrong length", &files("motors", &good(INERTIAL), 3).1, &["3 motors for an arm of 2 joints"]);
    refused("malformed XML", &files("xml", "<robot name=\"x\"><link name=\"a\">", 1).1, &["arm.urdf"]);
    let out = common::run(&["arm", "no_such_arm"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("puma560"), "the message lists the built-in arms");
    let out = common::run(&["arm", "puma560", "--q", "1,2"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("2 values for an arm of 6 joints"));
}
