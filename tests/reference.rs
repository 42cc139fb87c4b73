//! The default sweep's numbers stay what they were, to 1e-9 relative: the
//! first arms of `mc_robust_box50` and of `mc_corrective_box50` over the
//! full 10 s horizon (dt-converged runs, CPU f64), every statistic compared
//! with the committed `tests/reference/*.csv`.
//!
//! Unlike the fingerprints (bit for bit, short runs), this allows changes of
//! formulation that move the rounding — error coordinates, shared time
//! signals, angle addition — but not of the results a user reads. The
//! files were written by the code before those changes (commit message of
//! `tests/reference/`); `RLED_WRITE_REFERENCE=1 cargo test --release --test
//! reference` rewrites them, which a commit must justify.

mod common;

use arrow_array::{Array, Float64Array, RecordBatch, UInt64Array};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The agreement the statistics must keep.
const RELATIVE: f64 = 1e-9;

fn read(path: &Path) -> Vec<RecordBatch> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    arrow_ipc::reader::FileReader::try_new(file, None).unwrap().map(|b| b.unwrap()).collect()
}

/// (column, per-arm values) of every statistic column: f64 columns that
/// are not sampled parameters or disturbances (those come from the sampler,
/// which this does not test), in file order.
fn statistics(batches: &[RecordBatch]) -> Vec<(String, Vec<f64>)> {
    let schema = batches[0].schema();
    let mut out = Vec::new();
    for (i, field) in schema.fields().iter().enumerate() {
        let name = field.name();
        if name.starts_with("p_") || name.starts_with("tl") || name.starts_with("te") || name.starts_with("e0") || name.starts_with("edot0")
        {
            continue;
        }
        let mut values = Vec::new();
        for b in batches {
            let col = b.column(i);
            let any = col.as_any();
            for r in 0..col.len() {
                let v = if col.is_null(r) {
                    f64::NAN
                } else if let Some(a) = any.downcast_ref::<Float64Array>() {
                    a.value(r)
                } else if let Some(a) = any.downcast_ref::<UInt64Array>() {
                    a.value(r) as f64
                } else {
                    break;
                };
                values.push(v);
            }
        }
        if values.len() == batches.iter().map(|b| b.num_rows()).sum::<usize>() {
            out.push((name.clone(), values));
        }
    }
    out
}

fn reference_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join("reference").join(format!("{name}.csv"))
}

fn run_and_compare(name: &str, scenario: &str, arms: &str) {
    let dir = common::TempDir::new(&format!("reference-{name}"));
    let out = dir.join("sweep.arrow");
    let args = ["sweep", scenario, "--arms", arms, "--backend", "cpu", "--precision", "f64", "--check-dt", "0", "--quiet", "--out"];
    let run = Command::new(env!("CARGO_BIN_EXE_rled")).args(args).arg(&out).output().unwrap();
    assert!(run.status.success(), "rled {args:?}: {}", String::from_utf8_lossy(&run.stderr));
    let got = statistics(&read(&out));
    let _ = std::fs::remove_dir_all(&dir);
    let path = reference_file(name);
    if std::env::var("RLED_WRITE_REFERENCE").is_ok_and(|v| v == "1") {
        let mut text = String::from("column,arm,value\n");
        for (column, values) in &got {
            for (arm, v) in values.iter().enumerate() {
                text += &format!("{column},{arm},{v:e}\n");
            }
        }
        std::fs::write(&path, text).unwrap();
        eprintln!("wrote {}", path.display());
        return;
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut failures = Vec::new();
    let mut compared = 0;
    for line in text.lines().skip(1) {
        let mut parts = line.split(',');
        let (column, arm, want) = (parts.next().unwrap(), parts.next().unwrap(), parts.next().unwrap());
        let arm: usize = arm.parse().unwrap();
        let want: f64 = want.parse().unwrap();
        let Some((_, values)) = got.iter().find(|(c, _)| c == column) else {
            failures.push(format!("{column}: missing"));
            continue;
        };
        let v = values[arm];
        compared += 1;
        let agree = (v.is_nan() && want.is_nan()) || (v - want).abs() <= RELATIVE * v.abs().max(want.abs());
        if !agree {
            failures.push(format!("{column} arm {arm}: {want:e} → {v:e} (relative {:.1e})", ((v - want) / want).abs()));
        }
    }
    assert!(compared > 0, "{} compares nothing", path.display());
    assert!(
        failures.is_empty(),
        "{name}: {} of {compared} values moved by more than {RELATIVE:e} relative:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn default_robust_sweep_keeps_its_statistics() {
    run_and_compare("mc_robust_box50_32arms", "mc_robust_box50", "32");
}

#[test]
fn corrective_sweep_keeps_its_statistics() {
    run_and_compare("mc_corrective_box50_16arms", "mc_corrective_box50", "16");
}
