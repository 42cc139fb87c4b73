//! Bad scenario input: every class gets an error naming the file, the key and
//! the reason (never a panic); the CLI exits with status 2.

mod common;

use common::{edited, scenario_text};
use rled::Scenario;
use std::process::Command;

/// Parses `text` and returns the error message, which must name `key`.
fn error_naming(text: &str, key: &str) -> String {
    let err = Scenario::parse(text, "bad.toml").expect_err("scenario should be rejected");
    let msg = err.to_string();
    assert!(msg.starts_with("bad.toml: "), "error does not name the file: {msg}");
    assert!(msg.contains(key), "error does not name `{key}`: {msg}");
    msg
}

#[test]
fn the_paper_scenarios_are_valid() {
    for name in ["paper_fig1", "paper_fig2"] {
        Scenario::parse(&scenario_text(name), name).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn unknown_key() {
    let text = edited("paper_fig2", &[("[integration]\n", "[integration]\nstep = 1e-4\n")]);
    let msg = error_naming(&text, "step");
    assert!(msg.contains("unknown field"), "{msg}");
}

#[test]
fn unknown_parameter_name_in_a_table() {
    let text = edited("paper_fig2", &[("[design_box]\n", "[design_box]\nranges = { mass = [0.5, 1.5] }\n")]);
    error_naming(&text, "design_box.ranges.mass");
}

#[test]
fn missing_key() {
    let text = edited("paper_fig2", &[("dt = 5e-5", "")]);
    let msg = error_naming(&text, "[integration]");
    assert!(msg.contains("missing field `dt`"), "{msg}");
}

#[test]
fn wrong_type() {
    let text = edited("paper_fig2", &[("t_end = 10.0", "t_end = \"ten\"")]);
    let msg = error_naming(&text, "integration.t_end");
    assert!(msg.contains("invalid type") || msg.contains("expected"), "{msg}");
}

#[test]
fn non_finite_numbers() {
    let text = edited("paper_fig2", &[("k_l = 10.0", "k_l = nan")]);
    error_naming(&text, "controller.k_l");
    let text = edited("paper_fig2", &[("amp = 0.1, freq = 1.5", "amp = inf, freq = 1.5")]);
    error_naming(&text, "disturbance.torque.joint2[0].amp");
}

#[test]
fn non_positive_physical_parameters() {
    for (from, to, key) in [
        ("m2 = 1.0", "m2 = 0.0", "plant.nominal.m2"),
        ("l1 = 1.0", "l1 = -1.0", "plant.nominal.l1"),
        ("L2 = 0.01", "L2 = 0.0", "plant.nominal.L2"),
        ("R1 = 1.0", "R1 = -0.5", "plant.nominal.R1"),
        ("K2 = 1.0", "K2 = 0.0", "plant.nominal.K2"),
        ("fd1 = 0.1", "fd1 = -0.1", "plant.nominal.fd1"),
    ] {
        let msg = error_naming(&edited("paper_fig2", &[(from, to)]), key);
        assert!(msg.contains("positive") || msg.contains("negative"), "{msg}");
    }
}

#[test]
fn lower_bound_above_upper_bound() {
    let text = edited("paper_fig2", &[("scale = [0.5, 1.5]", "scale = [1.5, 0.5]")]);
    let msg = error_naming(&text, "design_box.scale");
    assert!(msg.contains("exceeds"), "{msg}");
    let text = edited("paper_fig2", &[("[design_box]\n", "[design_box]\nranges = { K1 = [1.2, 0.8] }\n")]);
    error_naming(&text, "design_box.ranges.K1");
}

/// The nominal arm must lie in the design box; the true arm of a single
/// run may lie outside it, and the run then says that Theorem 3.1 does not
/// cover it.
#[test]
fn nominal_value_outside_the_box_is_refused_and_a_true_one_runs_without_a_verdict() {
    let text = edited("paper_fig2", &[("[design_box]\n", "[design_box]\nranges = { m1 = [1.5, 2.0] }\n")]);
    let msg = error_naming(&text, "plant.nominal.m1");
    assert!(msg.contains("outside the design box"), "{msg}");
    let dir = common::TempDir::new("outside-box");
    for (true_arm, outside) in [("R2 = 3.0", true), ("R2 = 1.0", false)] {
        let text = edited("paper_fig2", &[("[design_box]\n", &format!("[plant.true]\n{true_arm}\n\n[design_box]\n"))]);
        let file = dir.join("outside.toml");
        std::fs::write(&file, text).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_rled"))
            .args([
                "simulate",
                file.to_str().unwrap(),
                "--t-end",
                "0.05",
                "--no-plots",
                "--out",
                dir.join(format!("run-{outside}")).to_str().unwrap(),
            ])
            .output()
            .unwrap();
        let printed = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{printed}{}", String::from_utf8_lossy(&out.stderr));
        let said = printed.contains("the true arm lies outside the design box (plant.true.R2: value 3 lies outside the design box [")
            && printed.contains("no verdict");
        assert_eq!(said, outside, "{true_arm}: {printed}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_step_and_horizon() {
    error_naming(&edited("paper_fig2", &[("dt = 5e-5", "dt = 0.0")]), "integration.dt");
    error_naming(&edited("paper_fig2", &[("dt = 5e-5", "dt = -1e-4")]), "integration.dt");
    let msg = error_naming(&edited("paper_fig2", &[("dt = 5e-5", "dt = 20.0")]), "integration.dt");
    assert!(msg.contains("longer than the horizon"), "{msg}");
    error_naming(&edited("paper_fig2", &[("t_end = 10.0", "t_end = 0.0")]), "integration.t_end");
}

#[test]
fn tail_outside_the_horizon() {
    error_naming(&edited("paper_fig2", &[("t_tail = 5.0", "t_tail = 11.0")]), "integration.t_tail");
    error_naming(&edited("paper_fig2", &[("t_tail = 5.0", "t_tail = -1.0")]), "integration.t_tail");
}

#[test]
fn negative_gains_and_epsilons() {
    error_naming(&edited("paper_fig2", &[("alpha = 10.0", "alpha = -10.0")]), "controller.alpha");
    error_naming(&edited("paper_fig2", &[("k_e = 10.0", "k_e = -1.0")]), "controller.k_e");
    error_naming(&edited("paper_fig2", &[("eps_l = 1.0", "eps_l = -1.0")]), "controller.robust.eps_l");
    error_naming(&edited("paper_fig2", &[("eps_e = 10.0", "eps_e = 0.0")]), "controller.robust.eps_e");
    error_naming(&edited("paper_fig2", &[("zeta = [40.0, 0.0, 0.0]", "zeta = [40.0, -1.0, 0.0]")]), "controller.robust.rho_e.zeta");
}

#[test]
fn bad_controller_choices() {
    error_naming(&edited("paper_fig2", &[("kind = \"robust\"", "kind = \"pid\"")]), "controller.kind");
    error_naming(&edited("paper_fig2", &[("rho_l = { form = \"box\" }", "rho_l = { form = \"poly\" }")]), "controller.robust.rho_l.zeta");
    error_naming(
        &edited("paper_fig2", &[("rho_e = { form = \"poly\", zeta = [40.0, 0.0, 0.0] }", "rho_e = { form = \"box\" }")]),
        "controller.robust.rho_e.form",
    );
}

#[test]
fn cli_rejects_a_bad_scenario_with_status_2_and_writes_nothing() {
    let dir = common::TempDir::new("bad");
    let file = dir.join("bad.toml");
    std::fs::write(&file, edited("paper_fig2", &[("m1 = 1.0", "m1 = -1.0")])).unwrap();
    let out_dir = dir.join("out");
    let out = Command::new(env!("CARGO_BIN_EXE_rled")).arg("simulate").arg(&file).arg("--out").arg(&out_dir).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("bad.toml") && stderr.contains("plant.nominal.m1"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!out_dir.exists(), "no output directory for a rejected scenario");
    let out = Command::new(env!("CARGO_BIN_EXE_rled")).args(["simulate", "no_such_scenario"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = Command::new(env!("CARGO_BIN_EXE_rled")).args(["simulate", "paper_fig2", "--dt", "-1"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = Command::new(env!("CARGO_BIN_EXE_rled")).args(["simulate", "--bogus-flag"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn arrays_of_the_wrong_length_are_refused_too_long_as_too_short() {
    for (name, from, to, key) in [
        ("paper_fig2", "zeta = [40.0, 0.0, 0.0]", "zeta = [40.0, 0.0, 0.0, 1.0]", "controller.robust.rho_e.zeta"),
        ("paper_fig2", "scale = [0.5, 1.5]", "scale = [0.5, 1.5, 99.0]", "design_box.scale"),
        ("paper_fig2", "e0 = [0.0, 0.0]", "e0 = [0.0, 0.0, 7.0]", "initial.e0"),
        ("paper_fig2", "edot0 = [0.0, 0.0]", "edot0 = [0.0]", "initial.edot0"),
        ("mc_robust_box50", "amp = [0.0, 0.15]", "amp = [0.0, 0.15, 0.3]", "sampling.torque.amp"),
    ] {
        let msg = error_naming(&edited(name, &[(from, to)]), key);
        assert!(msg.contains("numbers"), "{msg}");
    }
}

#[test]
fn a_box_too_large_for_f64_is_refused() {
    let msg = error_naming(&edited("paper_fig2", &[("scale = [0.5, 1.5]", "scale = [0.5, 1e308]")]), "design_box");
    assert!(msg.contains("not a finite number") || msg.contains("A_box"), "{msg}");
}

#[test]
fn an_initial_error_range_wider_than_f64_samples_finite_values_inside_it() {
    use rled::Sampler;
    let text = edited("mc_robust_box50", &[("[sampling.torque]", "[sampling.initial]\ne0 = [-1e308, 1e308]\n\n[sampling.torque]")]);
    let s = Scenario::parse(&text, "wide.toml").unwrap();
    let sampling = s.sampling().cloned().unwrap();
    let sampler = Sampler::new(&s, &sampling, 3, 64);
    let values: Vec<f64> = (0..64)
        .flat_map(|i| {
            let a = sampler.sample(i).arm;
            [a.e0.x, a.e0.y]
        })
        .collect();
    assert!(values.iter().all(|v| v.is_finite() && v.abs() <= 1e308), "{values:?}");
    // Spread over the range, not piled at one end.
    assert!(values.iter().any(|v| *v < -1e307) && values.iter().any(|v| *v > 1e307), "{values:?}");
}

#[test]
fn names_that_would_leave_their_folder_are_refused() {
    for bad in ["..", ".", "a/b", "a\\\\b", ".hidden", "tab\\there", ""] {
        error_naming(&edited("paper_fig2", &[("name = \"paper_fig2\"", &format!("name = \"{bad}\""))]), "name");
    }
}

#[test]
fn a_robust_table_on_the_corrective_controller_is_refused() {
    let text = edited("paper_fig1", &[("[controller.corrective]", "[controller.robust]\neps_l = 1.0\neps_e = 1.0\nrho_l = { form = \"box\" }\nrho_e = { form = \"poly\", zeta = [1.0, 0.0, 0.0] }\n\n[controller.corrective]")]);
    error_naming(&text, "controller.robust");
}
