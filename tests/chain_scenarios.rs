//! Scenarios of n-link arms (`[arm]`, docs/scenarios.md "n-link arms"):
//! Theorem 2.1 on the Puma 560, the paper's arm through the scenario path
//! of an n-link arm against its own scenario, the sweep's determinism, and
//! every class of bad input refused with a message that names it.

mod common;

use common::TempDir;
use rled::internals::{read_arrow_file, simulate_chain_single, simulate_single, ChainScenario};
use rled::Scenario;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rled(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rled")).args(args).current_dir(dir).output().expect("rled runs")
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn temp(name: &str) -> TempDir {
    TempDir::new(&format!("chain-{name}"))
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The number after `label` in `out`.
fn number_after(out: &str, label: &str) -> f64 {
    let rest = &out[out.find(label).unwrap_or_else(|| panic!("{label:?} not in:\n{out}")) + label.len()..];
    let token: String = rest.trim_start().chars().take_while(|c| !c.is_whitespace() && *c != ',' && *c != ':').collect();
    token.parse().unwrap_or_else(|_| panic!("{label:?} is followed by {token:?}"))
}

/// Theorem 2.1 (exact model, no disturbance): ‖r(t)‖ ≤ √B e^(−λt/2) at
/// every step of puma560_corrective (every step saved), and the run really
/// converges (the bound is not vacuous): ‖r(T)‖ is far below ‖r(0)‖ and
/// below the bound at T.
#[test]
fn puma560_corrective_satisfies_theorem_2_1_at_every_step() {
    let dir = temp("thm21");
    let out = rled(&["simulate", "puma560_corrective", "--save-every", "1", "--no-plots", "--out", "run"], &dir);
    let printed = text(&out);
    assert!(out.status.success(), "{printed}");
    let ratio = number_after(&printed, "max ‖r(t)‖ / (√B e^(−λt/2)) over the saved rows =");
    assert!(ratio <= 1.0 && printed.contains("the exponential bound holds"), "{printed}");
    let (lambda, b) = (number_after(&printed, "λ = "), number_after(&printed, "B = "));
    // Read the rows back and check them here too, independently of the summary.
    let (_, batches, _) = read_arrow_file(&dir.join("run/trajectory.arrow")).unwrap();
    let column = |name: &str| -> Vec<f64> {
        batches
            .iter()
            .flat_map(|b| {
                let c = b.column_by_name(name).unwrap().as_any().downcast_ref::<arrow_array::Float64Array>().unwrap().clone();
                c.values().to_vec()
            })
            .collect()
    };
    let (t, r) = (column("t"), column("r_norm"));
    assert_eq!(t.len() as f64, 1.0 + 5.0 / 1e-4, "every step saved");
    // The printed λ and B have 5 digits: allow for their rounding.
    let worst = t.iter().zip(&r).skip(1).map(|(t, r)| r / (b.sqrt() * (-lambda * t / 2.0).exp())).fold(0.0, f64::max);
    assert!(worst <= 1.0 + 1e-3, "‖r‖/(√B e^(−λt/2)) reached {worst}");
    assert!(r[r.len() - 1] < 1e-6 * r[0], "‖r‖ went from {} to {}", r[0], r[r.len() - 1]);
}

/// The paper's arm written as an n-link scenario (the built-in
/// `paper_2link` URDF and motor table) runs as its own scenario does: the
/// exact-model corrective controller from nonzero initial errors, and the
/// robust controller with a `poly` ρ_L, the statistics within 1e-10.
#[test]
fn the_paper_arm_as_an_n_link_scenario_runs_as_the_paper_arms_scenario() {
    let common = r#"
[trajectory]
joint1 = [{ amp = 1.0, freq = 1.0 }]
joint2 = [{ amp = 1.0, freq = 1.0 }]

[disturbance.torque]
joint1 = [{ amp = 0.1, freq = 1.0 }]
joint2 = [{ amp = 0.1, freq = 1.5 }]

[initial]
e0 = [0.2, -0.3]
edot0 = [-0.5, 1.0]

[integration]
dt = 1e-4
t_end = 2.0
"#;
    let laws = [
        "[controller]\nkind = \"corrective\"\nalpha = 10.0\nk_l = 10.0\nk_e = 10.0\n[controller.corrective]\nknows_disturbance = true\n",
        "[controller]\nkind = \"robust\"\nalpha = 10.0\nk_l = 10.0\nk_e = 10.0\n[controller.robust]\neps_l = 1.0\neps_e = 10.0\nrho_l = { form = \"poly\", zeta = [30.0, 5.0, 0.0] }\nrho_e = { form = \"poly\", zeta = [40.0, 0.0, 0.0] }\n",
    ];
    let paper_plant = "[plant]\nv_s = 0.05\n[plant.nominal]\nl1 = 1.0\nl2 = 1.0\nm1 = 1.0\nm2 = 1.0\nfd1 = 0.1\nfd2 = 0.1\nfs1 = 0.0\nfs2 = 0.0\ng = 9.81\nL1 = 0.01\nL2 = 0.01\nR1 = 1.0\nR2 = 1.0\nK1 = 1.0\nK2 = 1.0\n[design_box]\nscale = [1.0, 1.0]\n";
    for law in laws {
        let paper = Scenario::parse(&format!("name = \"p\"\n{paper_plant}{law}{common}"), "paper").unwrap();
        let chain = ChainScenario::parse(&format!("name = \"c\"\n[arm]\nbuiltin = \"paper_2link\"\n{law}{common}"), "chain", None).unwrap();
        let a = simulate_single(&paper, 100).outcome.ok().copied().expect("the paper arm runs");
        let b = simulate_chain_single(&chain, 100).outcome.ok().copied().expect("the chain runs");
        for ((name, x), y) in rled::STATISTICS.iter().map(|s| s.column).zip(a.to_array()).zip(b.to_array()) {
            if x.is_nan() {
                assert!(y.is_nan(), "{name}: {x} vs {y}");
                continue;
            }
            let rel = (x - y).abs() / x.abs().max(1e-300);
            assert!(rel < 1e-10 || (x - y).abs() < 1e-14, "{law}: {name}: paper {x:e}, chain {y:e} ({rel:.1e})");
        }
    }
}

/// A sweep's arms are a function of (seed, index) alone: one thread or
/// two give the same rows, bit for bit; every arm of the design box is in
/// it, and the file has a column per joint of every parameter.
#[test]
fn an_n_link_sweep_is_the_same_on_any_thread_count() {
    let dir = temp("sweep");
    let args = |threads: &str, out: &str| {
        ["sweep", "mc_puma560_box30", "--arms", "6", "--t-end", "0.02", "--check-dt", "0", "-q", "--threads", threads, "--out", out]
            .map(String::from)
            .to_vec()
    };
    for (threads, out) in [("1", "one.arrow"), ("2", "two.arrow")] {
        let a = args(threads, out);
        let o = rled(&a.iter().map(String::as_str).collect::<Vec<_>>(), &dir);
        assert!(o.status.success(), "{}", text(&o));
    }
    let (_, one, _) = read_arrow_file(&dir.join("one.arrow")).unwrap();
    let (_, two, _) = read_arrow_file(&dir.join("two.arrow")).unwrap();
    assert_eq!(one, two);
    let schema = one[0].schema();
    for name in [
        "arm",
        "status",
        "in_box",
        "p_m1",
        "p_com3",
        "p_inertia6",
        "p_length2",
        "p_Jm4",
        "p_R6",
        "p_L1",
        "p_K2",
        "p_fd5",
        "p_fs6",
        "tl6_amp0",
        "e_tail_max",
        "m1",
        "lambda",
        "bounding_held",
    ] {
        assert!(schema.field_with_name(name).is_ok(), "no column {name}");
    }
    let in_box = one[0].column_by_name("in_box").unwrap().as_any().downcast_ref::<arrow_array::BooleanArray>().unwrap().clone();
    assert!(in_box.iter().all(|v| v == Some(true)));
    // Arms differ: the masses were drawn.
    let m = one[0].column_by_name("p_m2").unwrap().as_any().downcast_ref::<arrow_array::Float64Array>().unwrap().clone();
    assert!(m.values().windows(2).all(|w| w[0] != w[1]));
}

/// An arm from a URDF file beside the scenario, with its motor table
/// beside the URDF, runs as the built-in of the same files does.
#[test]
fn a_urdf_arm_beside_its_scenario_runs() {
    let dir = temp("urdf");
    std::fs::create_dir_all(dir.join("my")).unwrap();
    std::fs::copy(repo().join("arms/puma560_3axis.urdf"), dir.join("my/positioner.urdf")).unwrap();
    std::fs::copy(repo().join("arms/puma560_3axis.motors.toml"), dir.join("my/positioner.motors.toml")).unwrap();
    let body = "[controller]\nkind = \"corrective\"\nalpha = 5.0\nk_l = 20.0\nk_e = 20.0\n[trajectory]\njoint1 = [{ amp = 0.5, freq = 1.0 }]\njoint2 = [{ amp = 0.5, freq = 1.0 }]\njoint3 = [{ amp = 0.5, freq = 1.0 }]\n[initial]\ne0 = [0.05, -0.05, 0.05]\n[integration]\ndt = 1e-4\nt_end = 0.5\n";
    std::fs::write(dir.join("my/s.toml"), format!("name = \"positioner\"\n[arm]\nurdf = \"positioner.urdf\"\n{body}")).unwrap();
    let file = ChainScenario::load(&dir.join("my/s.toml")).unwrap();
    let builtin = ChainScenario::parse(&format!("name = \"positioner\"\n[arm]\nbuiltin = \"puma560_3axis\"\n{body}"), "b", None).unwrap();
    assert_eq!(file.joints(), 3);
    let (a, b) = (simulate_chain_single(&file, 50), simulate_chain_single(&builtin, 50));
    let bits = |r: &rled::internals::ChainRun| r.outcome.ok().expect("the positioner runs").to_array().map(f64::to_bits);
    assert_eq!(bits(&a), bits(&b));
    let out = rled(&["simulate", "my/s.toml", "--no-plots", "--out", "run"], &dir);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("Theorem 2.1 (exact model)"), "{}", text(&out));
}

/// A fault in the motor table is reported under `arm.motors`, with the
/// table's path, whether the scenario names the table or it lies beside
/// the URDF; a fault in the URDF under `arm.urdf`.
#[test]
fn a_bad_motor_table_is_named_as_the_motors_not_the_urdf() {
    let dir = temp("motors-key");
    std::fs::copy(repo().join("arms/puma560_3axis.urdf"), dir.join("arm.urdf")).unwrap();
    let motors = std::fs::read_to_string(repo().join("arms/puma560_3axis.motors.toml")).unwrap();
    // Two motors for three joints.
    let two = motors.rsplit_once("[[motor]]").unwrap().0.to_string();
    std::fs::write(dir.join("arm.motors.toml"), &two).unwrap();
    std::fs::write(dir.join("named.motors.toml"), &two).unwrap();
    let body = "[controller]\nkind = \"corrective\"\nalpha = 5.0\nk_l = 20.0\nk_e = 20.0\n[trajectory]\njoint1 = [{ amp = 0.5, freq = 1.0 }]\njoint2 = [{ amp = 0.5, freq = 1.0 }]\njoint3 = [{ amp = 0.5, freq = 1.0 }]\n[integration]\ndt = 1e-4\nt_end = 0.5\n";
    for (arm, table) in
        [("urdf = \"arm.urdf\"", "arm.motors.toml"), ("urdf = \"arm.urdf\"\nmotors = \"named.motors.toml\"", "named.motors.toml")]
    {
        let path = dir.join("s.toml");
        std::fs::write(&path, format!("name = \"three\"\n[arm]\n{arm}\n{body}")).unwrap();
        let e = ChainScenario::load(&path).expect_err("two motors for three joints").to_string();
        assert!(e.contains("arm.motors:") && !e.contains("arm.urdf:") && e.contains(table), "{e}");
    }
    std::fs::write(dir.join("arm.motors.toml"), &motors).unwrap();
    std::fs::write(dir.join("arm.urdf"), "<robot name=\"x\"><link name=\"a\">").unwrap();
    std::fs::write(dir.join("s.toml"), format!("name = \"three\"\n[arm]\nurdf = \"arm.urdf\"\n{body}")).unwrap();
    let e = ChainScenario::load(&dir.join("s.toml")).expect_err("malformed URDF").to_string();
    assert!(e.contains("arm.urdf:"), "{e}");
}

/// Each class of bad input in an n-link scenario gets its own message,
/// naming the key.
#[test]
fn bad_n_link_scenarios_are_refused_by_key() {
    let good = std::fs::read_to_string(repo().join("scenarios/puma560_robust.toml")).unwrap();
    let cases: [(&str, &str, &str); 12] = [
        ("scale = [0.7, 1.3]", "scale = [0.7, 1e300]", "is not an uncertainty range"),
        ("builtin = \"puma560\"", "builtin = \"puma999\"", "no built-in arm \"puma999\""),
        ("builtin = \"puma560\"", "builtin = \"puma560\"\nurdf = \"x.urdf\"", "give `builtin` or `urdf`, not both"),
        ("builtin = \"puma560\"", "urdf = \"missing.urdf\"", "arm.urdf: cannot read"),
        ("scale = [0.7, 1.3]", "scale = [0.7, 1.3]\nresistance = [0.0, 1.3]", "the range's lower end 0 must be positive"),
        ("scale = [0.7, 1.3]", "scale = [0.7, 1.3]\nmas = [0.7, 1.3]", "arm.box.mas: unknown parameter"),
        ("scale = [0.7, 1.3]", "scale = [0.7, 1.3]\nmass = [[0.7, 1.3], [0.7, 1.3]]", "one [lo, hi] per joint (6), got 2"),
        ("joint6 = [{ amp = 0.5, freq = 1.5 }]\n", "", "trajectory.joint6: missing"),
        ("joint6 = [{ amp = 0.1, freq = 1.5 }]\n", "joint7 = [{ amp = 0.1, freq = 1.5 }]\n", "disturbance.torque.joint7: unknown key"),
        ("[controller.robust]", "[controller.corrective]\nmodel_scale = 1.0\n\n[controller.robust]", "given for the robust controller"),
        ("scale = [0.7, 1.3]", "scale = [1.1, 1.3]", "lies outside the design box"),
        ("disturbance_scale = 1.5", "disturbance_scale = 1.5\n[arm.true]\nmass = { value = [1.0] }", "must be { value = [v1, …, v6] }"),
    ];
    for (from, to, expected) in cases {
        assert!(good.contains(from), "{from}");
        let bad = good.replacen(from, to, 1);
        let e = ChainScenario::parse(&bad, "s.toml", None).expect_err(expected).to_string();
        assert!(e.contains(expected), "{expected:?} not in {e:?}");
    }
    let short = good.replace("[disturbance.torque]", "[initial]\ne0 = [0.1, 0.2]\n\n[disturbance.torque]");
    let e = ChainScenario::parse(&short, "s.toml", None).unwrap_err().to_string();
    assert!(e.contains("initial.e0: must have one value per joint (6), got 2"), "{e}");
}

/// Of the commands on an n-link arm only `rled sweep` runs the kernel
/// (tests/chain_gpu.rs): `worst --backend gpu` exits 2 saying so, as does
/// f32 on the CPU; the commands that run the paper's arm only refuse an
/// n-link scenario by name.
#[test]
fn commands_that_cannot_run_an_n_link_arm_say_so() {
    let dir = temp("refuse");
    let only_sweep = "only rled sweep runs the kernel so far";
    let worst_gpu = rled(&["worst", "mc_puma560_box30", "--backend", "gpu"], &dir);
    assert_eq!(worst_gpu.status.code(), Some(2), "{}", text(&worst_gpu));
    assert!(text(&worst_gpu).contains(only_sweep), "{}", text(&worst_gpu));
    let f32 = rled(&["sweep", "mc_puma560_box30", "--precision", "f32", "--backend", "cpu", "--arms", "2"], &dir);
    assert_eq!(f32.status.code(), Some(2), "{}", text(&f32));
    assert!(text(&f32).contains("the CPU runs it in f64"), "{}", text(&f32));
    let zero = rled(&["simulate", "puma560_robust", "--save-every", "0"], &dir);
    assert_eq!(zero.status.code(), Some(2), "{}", text(&zero));
    assert!(text(&zero).contains("--save-every must be at least 1"), "{}", text(&zero));
    let validate = rled(&["validate", "mc_puma560_box30"], &dir);
    assert_eq!(validate.status.code(), Some(2), "{}", text(&validate));
    assert!(text(&validate).contains("names an n-link arm"), "{}", text(&validate));
    // What an n-link sweep cannot do, its Slurm job refuses before writing.
    for (flags, message) in [
        (["--backend", "gpu"], "only rled sweep runs the kernel so far"),
        (["--precision", "f32"], "an n-link arm runs in f32 only in rled sweep's kernel"),
        (["--design", "k_l=10,20"], "--design: not implemented for an n-link arm's sweep yet"),
    ] {
        let o = rled(&[&["slurm", "mc_puma560_box30", "--tasks", "2", "--out", "job"][..], &flags].concat(), &dir);
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {}", text(&o));
        assert!(text(&o).contains(message), "{flags:?}: {}", text(&o));
    }
    assert!(!dir.join("job").exists(), "no job was written");
    assert!(!dir.join("results").exists(), "nothing was written");
}

/// A user's own arm, from a URDF beside its scenario, swept, then read
/// back from the results file alone: `rled verify` checks every row against
/// its (seed, arm), `rled report` checks Theorem 3.1 per arm, and `rled
/// simulate --from` reruns an arm bit for bit. The run record carries the
/// URDF and the motor table: all three still work once the files are gone.
#[test]
fn an_n_link_sweep_is_verified_reported_and_rerun_from_its_file() {
    let dir = temp("report");
    std::fs::create_dir_all(dir.join("my")).unwrap();
    std::fs::copy(repo().join("arms/puma560_3axis.urdf"), dir.join("my/positioner.urdf")).unwrap();
    std::fs::copy(repo().join("arms/puma560_3axis.motors.toml"), dir.join("my/positioner.motors.toml")).unwrap();
    let puma = std::fs::read_to_string(repo().join("scenarios/mc_puma560_box30.toml")).unwrap();
    // The Puma's sweep on the positioner: its first three joints' signals.
    let mut text_3 = String::new();
    for line in puma.lines() {
        let joint = line.split('=').next().unwrap_or("").trim();
        if ["joint4", "joint5", "joint6"].contains(&joint) {
            continue;
        }
        let line = match line.trim() {
            l if l.starts_with("name =") => "name = \"positioner_box30\"".to_string(),
            l if l.starts_with("builtin =") => "urdf = \"positioner.urdf\"".to_string(),
            l if l.starts_with("bias =") || l.starts_with("e0 =") || l.starts_with("edot0 =") => {
                panic!("a per-joint list the test does not shorten: {l}")
            }
            _ => line.to_string(),
        };
        text_3 += &line;
        text_3.push('\n');
    }
    std::fs::write(dir.join("my/s.toml"), text_3).unwrap();
    let sweep = rled(&["sweep", "my/s.toml", "--arms", "6", "--t-end", "0.05", "--check-dt", "0", "-q", "--out", "p.arrow"], &dir);
    assert!(sweep.status.success(), "{}", text(&sweep));
    // The worst arm's scenario, written elsewhere, still finds the URDF.
    let worst = ["worst", "my/s.toml", "--budget", "32", "--population", "16", "--t-end", "0.02", "-q", "--no-plots", "--out", "w/w.arrow"];
    let o = rled(&worst, &dir);
    assert!(o.status.success(), "{}", text(&o));
    let o = rled(&["simulate", "w/w.toml", "--no-plots", "--out", "w/rerun"], &dir);
    assert!(o.status.success(), "{}", text(&o));
    std::fs::remove_dir_all(dir.join("my")).unwrap();

    let verify = rled(&["verify", "p.arrow"], &dir);
    assert!(verify.status.success() && text(&verify).contains("OK (a sweep"), "{}", text(&verify));
    let report = rled(&["report", "p.arrow", "--no-plots"], &dir);
    let printed = text(&report);
    assert!(report.status.success(), "{printed}");
    assert!(printed.contains("# Sweep report: positioner_box30 (robust controller)"), "{printed}");
    assert!(printed.contains("Theorem 3.1 was checked on 6 of 6 arms"), "{printed}");
    assert!(
        printed.contains("`p_m2`") || printed.contains("`p_K1`") || printed.contains("_amp0`"),
        "correlations of the arm's inputs: {printed}"
    );
    let md = std::fs::read_to_string(dir.join("p_report/report.md")).unwrap();
    assert!(md.contains("rled simulate --from p.arrow --arm"), "{md}");

    let rerun = rled(&["simulate", "--from", "p.arrow", "--arm", "4", "--no-plots", "--out", "arm4"], &dir);
    let printed = text(&rerun);
    assert!(rerun.status.success(), "{printed}");
    assert!(printed.contains("arm 4: the sweep's row has e_tail_max") && printed.contains("relative difference 0.0e0"), "{printed}");
    let past = rled(&["simulate", "--from", "p.arrow", "--arm", "6", "--no-plots"], &dir);
    assert_eq!(past.status.code(), Some(2), "{}", text(&past));
    assert!(text(&past).contains("--arm 6: the sweep of p.arrow has arms 0..6"), "{}", text(&past));
}

/// The n-link sweep's `loguniform` and `corners` sampling: every sampled
/// value lies in its range (at an end, for corners: arm i is the box's
/// vertex i, bit b of i the b-th varied value's upper end), `rled verify`
/// resamples every row, and a box of more than 2^40 vertices, or a log
/// range through 0, is refused by key.
#[test]
fn an_n_link_sweep_samples_loguniform_and_corners() {
    let dir = temp("methods");
    let puma = std::fs::read_to_string(repo().join("scenarios/mc_puma560_box30.toml")).unwrap();
    assert!(puma.contains("method = \"uniform\""));
    let with = |method: &str, sampled: &str| {
        puma.replace("method = \"uniform\"", &format!("method = \"{method}\""))
            .replace("[sampling.torque]", &format!("[sampling.box]\n{sampled}\n\n[sampling.torque]"))
    };
    // Only the six link masses vary, in [0.7, 1.3] × nominal: 64 vertices.
    std::fs::write(dir.join("corners.toml"), with("corners", "scale = [1.0, 1.0]\nmass = [0.7, 1.3]")).unwrap();
    std::fs::write(dir.join("log.toml"), with("loguniform", "scale = [0.5, 2.0]")).unwrap();
    let quick = ["--t-end", "0.01", "--check-dt", "0", "-q"];
    for (file, arms) in [("corners.toml", "64"), ("log.toml", "6")] {
        let out = format!("{file}.arrow");
        let o = rled(&[&["sweep", file, "--arms", arms][..], &quick, &["--out", &out]].concat(), &dir);
        assert!(o.status.success(), "{file}: {}", text(&o));
        let v = rled(&["verify", &out], &dir);
        assert!(v.status.success(), "{file}: {}", text(&v));
    }
    let masses = |file: &str| -> Vec<Vec<f64>> {
        let (_, batches, _) = read_arrow_file(&dir.join(file)).unwrap();
        let batch = arrow_select::concat::concat_batches(&batches[0].schema(), &batches).unwrap();
        (1..=6)
            .map(|j| {
                let c = batch.column_by_name(&format!("p_m{j}")).unwrap_or_else(|| panic!("no column p_m{j}"));
                c.as_any().downcast_ref::<arrow_array::Float64Array>().unwrap().values().to_vec()
            })
            .collect()
    };
    // Corners: the varied masses (a massless link has the single value 0)
    // take their ends, arm a the vertex a mod 2^k.
    let corners = masses("corners.toml.arrow");
    let lowest = |m: &[f64]| m.iter().copied().fold(f64::INFINITY, f64::min);
    let highest = |m: &[f64]| m.iter().copied().fold(0.0, f64::max);
    let varied: Vec<&Vec<f64>> = corners.iter().filter(|m| lowest(m) < highest(m)).collect();
    assert!(varied.len() >= 5, "{} varied masses", varied.len());
    for arm in 0..64usize {
        let vertex = arm % (1 << varied.len());
        for (b, m) in varied.iter().enumerate() {
            let expected = if vertex >> b & 1 == 1 { highest(m) } else { lowest(m) };
            assert_eq!(m[arm], expected, "arm {arm}: bit {b} of its vertex");
        }
    }
    // Loguniform: within [0.5, 2] × nominal, each mass's range a factor 4.
    for m in masses("log.toml.arrow").iter().filter(|m| highest(m) > 0.0) {
        assert!(lowest(m) > 0.0 && highest(m) / lowest(m) <= 4.0, "{m:?}");
    }
    // Refused by key.
    for (text, expected) in [
        (with("corners", "scale = [0.5, 1.5]"), "more than a sweep's 2^40 arms"),
        (with("loguniform", "scale = [0.5, 1.5]\ncoulomb = [0.0, 1.0]"), "loguniform sampling needs a positive lower bound"),
    ] {
        let e = ChainScenario::parse(&text, "s.toml", None).expect_err(expected).to_string();
        assert!(e.contains(expected), "{expected:?} not in {e:?}");
    }
}

/// An n-link sweep in shards: each shard computes its arms of the whole
/// sweep, under a name of its own; `rled merge` joins them into the whole
/// sweep's rows, bit for bit, which `rled verify` accepts.
#[test]
fn an_n_link_sweep_in_shards_merges_into_the_whole_sweep() {
    let dir = temp("shards");
    let quick = ["--arms", "7", "--t-end", "0.02", "--check-dt", "0", "-q"];
    let whole = rled(&[&["sweep", "mc_puma560_box30"][..], &quick, &["--out", "whole.arrow"]].concat(), &dir);
    assert!(whole.status.success(), "{}", text(&whole));
    for k in 0..3 {
        let shard = format!("{k}/3");
        let o = rled(&[&["sweep", "mc_puma560_box30", "--shard", &shard][..], &quick].concat(), &dir);
        assert!(o.status.success(), "{}", text(&o));
        assert!(text(&o).contains(&format!("(shard {k}/3 of 7: arms ")), "{}", text(&o));
    }
    let parts: Vec<String> = (0..3).map(|k| format!("results/mc_puma560_box30-arms7-T0.02.shard-{k:04}-of-0003.arrow")).collect();
    assert!(parts.iter().all(|p| dir.join(p).is_file()), "{:?}", std::fs::read_dir(dir.join("results")).unwrap().collect::<Vec<_>>());
    // Merged out of order.
    let merge = rled(&["merge", "merged.arrow", &parts[2], &parts[0], &parts[1]], &dir);
    assert!(merge.status.success(), "{}", text(&merge));
    let batches = |name: &str| {
        let (_, batches, _) = read_arrow_file(&dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        arrow_select::concat::concat_batches(&batches[0].schema(), &batches).unwrap()
    };
    let (one, merged) = (batches("whole.arrow"), batches("merged.arrow"));
    assert_eq!(one.num_rows(), 7);
    assert_eq!(one.columns(), merged.columns(), "one run vs 3 shards merged differ");
    let verify = rled(&["verify", "merged.arrow"], &dir);
    assert!(verify.status.success(), "{}", text(&verify));
    let missing = rled(&["merge", "partial.arrow", &parts[0], &parts[2]], &dir);
    assert_eq!(missing.status.code(), Some(2), "{}", text(&missing));
}

/// An n-link sweep is written batch by batch into its checkpoint: one that
/// fails part-way keeps the batches it finished, `--resume` completes it
/// (at another batch size) to the bits of the sweep run whole, with the
/// same summary, and a resume of another run is refused.
#[test]
fn an_interrupted_n_link_sweep_resumes_to_the_bits_of_one_run() {
    let dir = temp("resume");
    // (Over 0.02 s the tail window is the transient, where halving dt moves
    // e_tail_max by some 1e-5: the check runs, and is allowed to find that.)
    let quick = ["sweep", "mc_puma560_box30", "--arms", "7", "--t-end", "0.02", "--check-dt", "2", "--allow-unconverged", "-q"];
    let whole = rled(&[&quick[..], &["--out", "whole.arrow"]].concat(), &dir);
    assert!(whole.status.success(), "{}", text(&whole));
    let failed = Command::new(env!("CARGO_BIN_EXE_rled"))
        .args([&quick[..], &["--out", "part.arrow", "--batch-size", "2"]].concat())
        .env("RLED_FAULT", "batch@2")
        .current_dir(&dir)
        .output()
        .expect("rled runs");
    assert_eq!(failed.status.code(), Some(1), "{}", text(&failed));
    assert!(text(&failed).contains("the 4 arms completed before the failure are in"), "{}", text(&failed));
    assert!(dir.join("part.incomplete.arrow").is_file() && !dir.join("part.arrow").exists(), "{}", text(&failed));
    let again = rled(&[&quick[..], &["--out", "part.arrow"]].concat(), &dir);
    assert_eq!(again.status.code(), Some(2), "{}", text(&again));
    assert!(text(&again).contains("--resume"), "{}", text(&again));
    let other = rled(&[&quick[..], &["--out", "part.arrow", "--seed", "9", "--resume"]].concat(), &dir);
    assert_eq!(other.status.code(), Some(2), "{}", text(&other));
    assert!(text(&other).contains("from a different run"), "{}", text(&other));
    let resumed = rled(&[&quick[..], &["--out", "part.arrow", "--batch-size", "3", "--resume"]].concat(), &dir);
    assert!(resumed.status.success(), "{}", text(&resumed));
    assert!(text(&resumed).contains("resuming: 4 of 7 arms are done already"), "{}", text(&resumed));
    assert!(text(&resumed).contains("3 arms × ") && text(&resumed).contains("(4 arms resumed)"), "{}", text(&resumed));
    let batches = |name: &str| {
        let (_, batches, _) = read_arrow_file(&dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        arrow_select::concat::concat_batches(&batches[0].schema(), &batches).unwrap()
    };
    assert_eq!(batches("whole.arrow").columns(), batches("part.arrow").columns(), "a resumed n-link sweep differs from one run");
    // The summary and the step-size check read the resumed rows too.
    let summary = |o: &Output| -> Vec<String> {
        text(o).lines().filter(|l| !l.contains(" steps in ") && !l.contains("resuming")).map(str::to_string).collect()
    };
    assert_eq!(summary(&whole), summary(&resumed));
    assert!(text(&resumed).contains("step-size check: 2 arms rerun at dt/2"), "{}", text(&resumed));
    let verify = rled(&["verify", "part.arrow"], &dir);
    assert!(verify.status.success(), "{}", text(&verify));
    let done = rled(&[&quick[..], &["--out", "part.arrow", "--resume"]].concat(), &dir);
    assert!(done.status.success() && text(&done).contains("is complete already"), "{}", text(&done));
    // Another sweep forced over that file and interrupted: --resume says
    // to move the file away (it would replace it), and then continues.
    let forced = Command::new(env!("CARGO_BIN_EXE_rled"))
        .args([&quick[..], &["--out", "part.arrow", "--seed", "5", "--batch-size", "2", "--force"]].concat())
        .env("RLED_FAULT", "batch@1")
        .current_dir(&dir)
        .output()
        .expect("rled runs");
    assert_eq!(forced.status.code(), Some(1), "{}", text(&forced));
    let blocked = rled(&[&quick[..], &["--out", "part.arrow", "--seed", "5", "--resume"]].concat(), &dir);
    assert_eq!(blocked.status.code(), Some(2), "{}", text(&blocked));
    assert!(text(&blocked).contains("move part.arrow away, then the same command with --resume continues"), "{}", text(&blocked));
    std::fs::rename(dir.join("part.arrow"), dir.join("seed0.arrow")).unwrap();
    let moved = rled(&[&quick[..], &["--out", "part.arrow", "--seed", "5", "--resume"]].concat(), &dir);
    assert!(moved.status.success(), "{}", text(&moved));
    assert!(text(&moved).contains("resuming: 2 of 7 arms are done already"), "{}", text(&moved));
}

/// Arms sampled outside the design box (a sampling box wider than it) run
/// alone: `simulate --from` reruns one bit for bit, and `rled worst` writes
/// the worst arm's scenario; both runs say that Theorem 3.1, whose
/// hypothesis is an arm inside the box, does not cover them.
#[test]
fn arms_outside_the_design_box_rerun_alone_without_a_verdict() {
    let dir = temp("outside");
    let puma = std::fs::read_to_string(repo().join("scenarios/mc_puma560_box30.toml")).unwrap();
    assert!(puma.contains("name = \"mc_puma560_box30\"") && puma.contains("[sampling.torque]"));
    let wide = puma
        .replace("name = \"mc_puma560_box30\"", "name = \"wide\"")
        .replace("[sampling.torque]", "[sampling.box]\nscale = [0.5, 1.5]\n\n[sampling.torque]");
    std::fs::write(dir.join("wide.toml"), wide).unwrap();
    let sweep = rled(&["sweep", "wide.toml", "--arms", "4", "--t-end", "0.02", "--check-dt", "0", "-q", "--out", "w.arrow"], &dir);
    assert!(sweep.status.success(), "{}", text(&sweep));
    assert!(text(&sweep).contains("0 in the design box"), "±50% on 95 coordinates against a ±30% box: {}", text(&sweep));
    let rerun = rled(&["simulate", "--from", "w.arrow", "--arm", "2", "--no-plots", "--out", "arm2"], &dir);
    let printed = text(&rerun);
    assert!(rerun.status.success(), "{printed}");
    assert!(printed.contains("relative difference 0.0e0"), "{printed}");
    assert!(printed.contains("the true arm lies outside the design box (arm.true.") && printed.contains("no verdict"), "{printed}");
    let worst = rled(
        &["worst", "wide.toml", "--budget", "16", "--population", "8", "--t-end", "0.02", "-q", "--no-plots", "--out", "s/s.arrow"],
        &dir,
    );
    assert!(worst.status.success(), "{}", text(&worst));
    let report = std::fs::read_to_string(dir.join("s/s_report/report.md")).unwrap();
    assert!(report.contains("The worst arm lies outside the design box"), "{report}");
    let alone = rled(&["simulate", "s/s.toml", "--no-plots", "--out", "s/rerun"], &dir);
    assert!(alone.status.success(), "{}", text(&alone));
    assert!(text(&alone).contains("the true arm lies outside the design box"), "{}", text(&alone));
}

/// `rled worst` on an n-link arm: Monte Carlo and CMA-ES at the same
/// budget into one file that `rled verify` accepts, the report, and the
/// worst arm as a scenario that reruns to the search's objective bit for
/// bit.
#[test]
fn the_worst_case_search_runs_on_an_n_link_arm_and_its_worst_arm_reruns() {
    let dir = temp("worst");
    let args =
        ["worst", "mc_puma560_box30", "--budget", "64", "--population", "16", "--t-end", "0.02", "-q", "--no-plots", "--out", "w.arrow"];
    let o = rled(&args, &dir);
    let printed = text(&o);
    assert!(o.status.success(), "{printed}");
    assert!(printed.contains("# Worst-case search: mc_puma560_box30 (robust controller)"), "{printed}");
    assert!(printed.contains("## The worst arm (row") && printed.contains("`p_m2`"), "{printed}");
    assert!(dir.join("w_report/report.md").exists() && dir.join("w.toml").exists(), "{printed}");
    let verify = rled(&["verify", "w.arrow"], &dir);
    assert!(verify.status.success() && text(&verify).contains("a worst-case search"), "{}", text(&verify));

    // The search's worst objective, from the file.
    let (_, batches, _) = read_arrow_file(&dir.join("w.arrow")).unwrap();
    let b = &arrow_select::concat::concat_batches(&batches[0].schema(), &batches).unwrap();
    let origin = b.column_by_name("origin").unwrap().as_any().downcast_ref::<arrow_array::StringArray>().unwrap();
    let searched = (0..b.num_rows()).filter(|&i| origin.value(i) == "search").count();
    // The search's 64: its first generation (Monte Carlo's first 16 again), then 48 of its own.
    assert_eq!((b.num_rows(), searched), (128, 64));
    let objective = b.column_by_name("objective").unwrap().as_any().downcast_ref::<arrow_array::Float64Array>().unwrap();
    let worst = (0..b.num_rows()).filter(|&i| origin.value(i) == "search").map(|i| objective.value(i)).fold(f64::NEG_INFINITY, f64::max);
    assert!(worst.is_finite() && worst > 0.0, "{worst}");

    let rerun = rled(&["simulate", "w.toml", "--no-plots", "--out", "rerun"], &dir);
    assert!(rerun.status.success(), "{}", text(&rerun));
    let (_, _, metadata) = read_arrow_file(&dir.join("rerun/trajectory.arrow")).unwrap();
    let stats: serde_json::Value = serde_json::from_str(&metadata["rled.stats"]).unwrap();
    assert_eq!(stats["e_tail_max"].as_f64().unwrap().to_bits(), worst.to_bits(), "the rerun's e_tail_max against the search's {worst:e}");
}

/// An n-link search keeps each batch (Monte Carlo's, then one per
/// generation) in its checkpoint as it is evaluated: one that fails
/// part-way keeps them, `--resume` replays them and finishes with the rows
/// of the search run whole, bit for bit; a resume of another search is
/// refused, and one of a complete file does nothing.
#[test]
fn an_interrupted_n_link_search_resumes_to_the_rows_of_one_run() {
    let dir = temp("worst-resume");
    let search = |out: &str, extra: &[&str], fault: Option<&str>| {
        let mut args = vec!["worst", "mc_puma560_box30", "--budget", "48", "--population", "16", "--t-end", "0.02", "-q", "--no-plots"];
        args.extend(["--out", out]);
        args.extend(extra);
        let mut c = Command::new(env!("CARGO_BIN_EXE_rled"));
        c.args(&args).current_dir(&dir);
        if let Some(f) = fault {
            c.env("RLED_FAULT", f);
        }
        c.output().expect("rled runs")
    };
    let whole = search("whole.arrow", &[], None);
    assert!(whole.status.success(), "{}", text(&whole));
    // Batch 0 is Monte Carlo's 48 arms, 1 the search's first generation
    // (Monte Carlo's first 16 again), 2 its second: lost.
    let failed = search("part.arrow", &[], Some("batch@2"));
    assert_eq!(failed.status.code(), Some(1), "{}", text(&failed));
    assert!(text(&failed).contains("the 64 rows evaluated before the failure are in"), "{}", text(&failed));
    assert!(!dir.join("part.arrow").exists());
    let other = search("part.arrow", &["--resume", "--seed", "5"], None);
    assert_eq!(other.status.code(), Some(2), "{}", text(&other));
    assert!(text(&other).contains("from a different run"), "{}", text(&other));
    let resumed = search("part.arrow", &["--resume"], None);
    assert!(resumed.status.success(), "{}", text(&resumed));
    assert!(text(&resumed).contains("resuming: 64 rows are done already"), "{}", text(&resumed));
    let rows = |name: &str| {
        let (_, batches, _) = read_arrow_file(&dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        arrow_select::concat::concat_batches(&batches[0].schema(), &batches).unwrap()
    };
    let (one, two) = (rows("whole.arrow"), rows("part.arrow"));
    assert_eq!(one.num_rows(), 96);
    assert_eq!(one.columns(), two.columns(), "the resumed search's rows differ from one run's");
    let again = search("part.arrow", &["--resume"], None);
    assert!(again.status.success() && text(&again).contains("complete already"), "{}", text(&again));
    let verify = rled(&["verify", "part.arrow"], &dir);
    assert!(verify.status.success(), "{}", text(&verify));
}

/// `rled slurm` of a URDF arm's sweep copies the URDF and the motor table
/// into the job's folder, beside the scenario, which names them there: the
/// job runs after the user's files are gone, its tasks (run here by bash,
/// as Slurm would, with the array's variables) and its merge give one
/// process's rows bit for bit, and `rled verify` accepts the merged file.
/// The scenario's name, which the scripts use, holds a space, a quote and
/// a command substitution: they stay words, never commands. A job whose
/// copies would replace its inputs is refused, before anything is written.
#[test]
fn an_n_link_slurm_job_carries_its_arm_files() {
    let dir = temp("slurm");
    for sub in ["arms", "study"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    for file in ["puma560.urdf", "puma560.motors.toml"] {
        std::fs::copy(repo().join("arms").join(file), dir.join("arms").join(file)).unwrap();
    }
    let name = "my puma's $(touch PWNED)";
    let builtin = std::fs::read_to_string(repo().join("scenarios/mc_puma560_box30.toml")).unwrap();
    let mine = builtin
        .replace("name = \"mc_puma560_box30\"", &format!("name = \"{name}\""))
        .replace("builtin = \"puma560\"", "urdf = \"../arms/puma560.urdf\"");
    std::fs::write(dir.join("study/my.toml"), &mine).unwrap();
    let quick = ["--arms", "6", "--t-end", "0.02", "--check-dt", "0"];
    let single = rled(&[&["sweep", "study/my.toml", "-q", "--out", "single.arrow"][..], &quick].concat(), &dir);
    assert!(single.status.success(), "{}", text(&single));
    // No --time: the pilot measures this machine on the arm.
    let job = rled(&[&["slurm", "study/my.toml", "--tasks", "3", "--out", "job"][..], &quick].concat(), &dir);
    assert!(job.status.success(), "{}", text(&job));
    let in_job = |suffix: &str| dir.join("job").join(format!("{name}{suffix}"));
    for (suffix, original) in [(".urdf", "puma560.urdf"), (".motors.toml", "puma560.motors.toml")] {
        assert!(text(&job).contains(&format!("{name}{suffix}")), "{}", text(&job));
        assert_eq!(std::fs::read(in_job(suffix)).unwrap(), std::fs::read(dir.join("arms").join(original)).unwrap());
    }
    let copy = std::fs::read_to_string(in_job(".toml")).unwrap();
    assert!(copy.contains(&format!("urdf = \"{name}.urdf\"")) && copy.contains(&format!("motors = \"{name}.motors.toml\"")), "{copy}");
    let script = std::fs::read_to_string(in_job(".sbatch")).unwrap();
    assert!(script.contains("a pilot of") && script.contains("--shard slurm/3"), "{script}");
    assert!(script.contains("#SBATCH --job-name=rled-my_puma_s___touch_PWNED_\n"), "{script}");
    std::fs::remove_dir_all(dir.join("arms")).unwrap();
    std::fs::remove_dir_all(dir.join("study")).unwrap();
    // The scripts run in a folder of their own, which they leave empty:
    // every path in them is absolute, and no word of them runs a command.
    let elsewhere = dir.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    let bash = |script: &Path, task: Option<usize>| {
        let mut c = Command::new("bash");
        c.arg(script).current_dir(&elsewhere);
        if let Some(k) = task {
            c.env("SLURM_ARRAY_TASK_ID", k.to_string()).env("SLURM_ARRAY_TASK_COUNT", "3").env("SLURM_ARRAY_TASK_MIN", "0");
        }
        c.output().expect("bash runs")
    };
    for k in 0..3 {
        let task = bash(&in_job(".sbatch"), Some(k));
        assert!(task.status.success(), "task {k}: {}", text(&task));
    }
    let merge = bash(&in_job("-merge.sbatch"), None);
    assert!(merge.status.success(), "{}", text(&merge));
    // The merge job runs again after a success (it makes the file anew).
    let again = bash(&in_job("-merge.sbatch"), None);
    assert!(again.status.success(), "the merge job again: {}", text(&again));
    assert_eq!(std::fs::read_dir(&elsewhere).unwrap().count(), 0, "the job wrote into its working folder");
    assert!(in_job("_report").join("report.md").is_file(), "the merge job reports");
    let batches = |path: &Path| {
        let (_, batches, _) = read_arrow_file(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        arrow_select::concat::concat_batches(&batches[0].schema(), &batches).unwrap()
    };
    let (one, merged) = (batches(&dir.join("single.arrow")), batches(&in_job(".arrow")));
    assert_eq!(one.num_rows(), 6);
    assert_eq!(one.columns(), merged.columns(), "one process vs the job's 3 tasks merged differ");
    let merged_name = format!("job/{name}.arrow");
    let verify = rled(&["verify", &merged_name], &dir);
    assert!(verify.status.success(), "{}", text(&verify));
    // A job written into the scenario's own folder, whose copy would
    // replace the scenario itself: refused even with --force.
    std::fs::create_dir_all(dir.join("own")).unwrap();
    std::fs::write(dir.join("own/mine.toml"), builtin.replace("name = \"mc_puma560_box30\"", "name = \"mine\"")).unwrap();
    let over = rled(&[&["slurm", "own/mine.toml", "--tasks", "2", "--out", "own", "--force"][..], &quick].concat(), &dir);
    assert_eq!(over.status.code(), Some(2), "{}", text(&over));
    assert!(text(&over).contains("is an input of this job"), "{}", text(&over));
    assert!(!dir.join("own/parts").exists(), "a refused job creates nothing");
}

/// The step-size check holds an n-link sweep to what it holds the paper
/// arm's to, on the sweep's own backend, with its record in the file: at
/// the step `mc_puma560_box30` had before, 2.5e-5 s, the Puma's motor loop
/// is resolved poorly on some arms of the box and the sweep exits 3 naming
/// them; at the scenario's step the same arms pass.
#[test]
fn the_step_size_check_finds_an_n_link_sweep_unconverged() {
    let dir = temp("chain-dt");
    let args = ["sweep", "mc_puma560_box30", "--arms", "8", "--t-end", "0.1", "--check-dt", "8", "-q", "--out", "c.arrow"];
    let coarse = rled(&[&args[..], &["--dt", "2.5e-5"]].concat(), &dir);
    assert_eq!(coarse.status.code(), Some(3), "{}", text(&coarse));
    assert!(text(&coarse).contains("not converged in dt; try --dt 0.0000125"), "{}", text(&coarse));
    assert!(text(&coarse).contains("step-size check: 8 arms rerun at dt/2 = 0.0000125 s"), "{}", text(&coarse));
    let (_, _, metadata) = read_arrow_file(&dir.join("c.arrow")).expect("the file is written");
    let record: serde_json::Value = serde_json::from_str(&metadata["rled.check_dt"]).unwrap();
    let rows = record["arms"].as_array().unwrap();
    assert_eq!(rows.len(), 8);
    // V_tail_max, formed from the current error, is what moves most.
    let worst_v = rows.iter().map(|r| r["V_tail_max"].as_f64().unwrap_or(f64::INFINITY)).fold(0.0, f64::max);
    assert!(worst_v > 1e-2, "V_tail_max moved by only {worst_v:e}");
    let report = rled(&["report", "c.arrow"], &dir);
    assert!(text(&report).contains("**NOT CONVERGED IN dt**"), "{}", text(&report));
    let fine = rled(&[&args[..], &["--force"]].concat(), &dir);
    assert_eq!(fine.status.code(), Some(0), "{}", text(&fine));
}
