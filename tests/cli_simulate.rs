//! End to end: `rled simulate` on both paper scenarios writes the Arrow
//! trajectory (read back here) and the PNG figures.

mod common;

use arrow_array::{Array, Float64Array};
use rled::internals::read_arrow_file;
use rled::internals::TRAJECTORY_COLUMNS;
use std::process::Command;

#[test]
fn simulate_writes_trajectory_and_figures_for_both_paper_runs() {
    for (name, robust) in [("paper_fig1", false), ("paper_fig2", true)] {
        let dir = common::TempDir::new(&format!("e2e-{name}"));
        let scenario = common::root().join("scenarios").join(format!("{name}.toml"));
        let out = Command::new(env!("CARGO_BIN_EXE_rled")).arg("simulate").arg(&scenario).arg("--out").arg(&dir).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{name}: {}\n{stdout}", String::from_utf8_lossy(&out.stderr));
        assert!(stdout.contains("tail max ‖e‖"), "{stdout}");
        assert_eq!(stdout.contains("A = "), robust, "{stdout}");

        let (schema, batches, meta) = read_arrow_file(&dir.join("trajectory.arrow")).unwrap();
        let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
        assert_eq!(names, TRAJECTORY_COLUMNS);
        let rows: usize = batches.iter().map(|b| b.num_rows()).sum();
        assert!((3000..=6000).contains(&rows), "{rows} rows");
        let run: serde_json::Value = serde_json::from_str(&meta["rled.run"]).unwrap();
        assert!(run["scenario_text"].as_str().unwrap().contains(name));
        assert_eq!(run["dt"], 5e-5);
        let col = |c: &str| batches[0].column_by_name(c).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().clone();
        // t is k·dt·save_every, exactly.
        let t = col("t");
        assert_eq!(t.value(0), 0.0);
        assert!((t.value(rows - 1) - 10.0).abs() < 1e-9);
        // τ = K I with K = 1 on the nominal arm.
        assert_eq!(col("tau1").value(rows / 2), col("I1").value(rows / 2));
        // The robust-only columns are null for the corrective controller.
        assert_eq!(col("envelope_r").null_count() == rows, !robust);
        assert_eq!(col("ratio_E").null_count() == rows, !robust);

        let mut pngs = vec!["fig_a_tracking_errors.png", "fig_b_torques_voltages.png"];
        if robust {
            pngs.push("envelope_r.png");
        }
        for png in pngs {
            let bytes = std::fs::read(dir.join(png)).unwrap_or_else(|e| panic!("{name}/{png}: {e}"));
            assert_eq!(&bytes[1..4], b"PNG", "{png} is not a PNG");
            assert!(bytes.len() > 20_000, "{png} is suspiciously small ({} bytes)", bytes.len());
        }
        assert!(!dir.join("envelope_r.png").exists() || robust);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// `rled simulate --from FILE --arm I` reruns a sweep's row from the file's
/// own run record: the same arm (its parameters checked against the row),
/// the same e_tail_max bit for bit on a CPU f64 sweep, plain and design
/// sweeps alike; a bad arm, design or file is refused with exit 2.
#[test]
fn a_sweep_row_reruns_from_its_results_file() {
    use common::{ok, refused, rled_with, s, tmpdir};
    let d = tmpdir("simulate-from");
    let rled = |args: &[&str]| rled_with(args, &[]);
    let stats = |dir: &std::path::Path| -> serde_json::Value {
        let (_, _, meta) = read_arrow_file(&dir.join("trajectory.arrow")).unwrap();
        serde_json::from_str(&meta["rled.stats"]).unwrap()
    };
    let row_e_tail = |file: &std::path::Path, row: usize| {
        let (_, batches, _) = read_arrow_file(file).unwrap();
        let all = arrow_select::concat::concat_batches(&batches[0].schema(), &batches).unwrap();
        all.column_by_name("e_tail_max").unwrap().as_any().downcast_ref::<Float64Array>().unwrap().value(row)
    };
    for (scenario, design, row) in [("mc_robust_box50", None, 5usize), ("mc_design_eps", Some("3"), 3 * 6 + 5)] {
        let file = d.join(format!("{scenario}.arrow"));
        ok(&rled(&["sweep", scenario, "--arms", "6", "--t-end", "0.3", "-q", "--check-dt", "0", "--out", s(&file)]));
        let out = d.join(format!("{scenario}-arm5"));
        let mut args = vec!["simulate", "--from", s(&file), "--arm", "5", "--no-plots", "--out", s(&out)];
        if let Some(k) = design {
            args.extend(["--design", k]);
        }
        let run = rled(&args);
        ok(&run);
        assert!(String::from_utf8_lossy(&run.stdout).contains("relative difference 0.0e0"), "{}", String::from_utf8_lossy(&run.stdout));
        assert_eq!(stats(&out)["e_tail_max"].as_f64().unwrap(), row_e_tail(&file, row), "{scenario}");
    }
    let plain = d.join("mc_robust_box50.arrow");
    refused(&rled(&["simulate", "--from", s(&plain), "--arm", "6"]), "has arms 0..6");
    refused(&rled(&["simulate", "--from", s(&plain), "--arm", "1", "--design", "1"]), "is not a design sweep");
    refused(&rled(&["simulate", "--from", s(&d.join("mc_design_eps.arrow")), "--arm", "1", "--design", "9"]), "has designs 0..5");
    refused(&rled(&["simulate", "--from", s(&d.join("nothing.arrow")), "--arm", "1"]), "nothing.arrow");
    let _ = std::fs::remove_dir_all(&d);
}

/// Several scenarios in one `rled simulate`: each into its folder, and
/// their errors on common axes in compare_errors.png.
#[test]
fn several_runs_share_one_comparison_figure() {
    use common::{ok, refused, rled_with, s, tmpdir};
    let d = tmpdir("simulate-compare");
    ok(&rled_with(&["simulate", "paper_fig1", "paper_fig2", "--t-end", "0.3", "--out", s(&d)], &[]));
    for name in ["paper_fig1", "paper_fig2"] {
        assert!(d.join(name).join("trajectory.arrow").exists(), "{name}");
        assert!(d.join(name).join("fig_a_tracking_errors.png").exists(), "{name}");
    }
    let png = std::fs::read(d.join("compare_errors.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    refused(&rled_with(&["simulate", "paper_fig2", "paper_fig2", "--t-end", "0.3", "--out", s(&d)], &[]), "same name");
    let _ = std::fs::remove_dir_all(&d);
}
