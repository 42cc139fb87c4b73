//! Results do not change by accident: fixed sweeps and a fixed single run,
//! through the command line, hashed column by column and compared with the
//! fingerprints committed in `tests/fingerprints/`. A refactoring must keep
//! every hash; a change that moves numbers on purpose regenerates them with
//! `RLED_WRITE_FINGERPRINTS=1 cargo test --release --test fingerprint` and
//! says why in its commit.
//!
//! Columns that a fingerprint does not list (added later) are not compared;
//! every listed column must still exist and hash the same.

mod common;

use arrow_array::{Array, BooleanArray, Float64Array, RecordBatch, StringArray, UInt64Array};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// FNV-1a, 64 bits.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
}

/// A hash of every value of every column, nulls included, by name.
fn column_hashes(batches: &[RecordBatch]) -> BTreeMap<String, String> {
    let schema = batches[0].schema();
    let mut out = BTreeMap::new();
    for (i, field) in schema.fields().iter().enumerate() {
        let mut h = Fnv::new();
        for b in batches {
            let col = b.column(i);
            for r in 0..col.len() {
                if col.is_null(r) {
                    h.bytes(b"\xffnull");
                    continue;
                }
                let any = col.as_any();
                if let Some(a) = any.downcast_ref::<Float64Array>() {
                    h.bytes(&a.value(r).to_bits().to_le_bytes());
                } else if let Some(a) = any.downcast_ref::<UInt64Array>() {
                    h.bytes(&a.value(r).to_le_bytes());
                } else if let Some(a) = any.downcast_ref::<BooleanArray>() {
                    h.bytes(&[a.value(r) as u8]);
                } else if let Some(a) = any.downcast_ref::<StringArray>() {
                    h.bytes(a.value(r).as_bytes());
                    h.bytes(b"\0");
                } else {
                    panic!("column {} has an unexpected type {:?}", field.name(), field.data_type());
                }
            }
        }
        out.insert(field.name().clone(), format!("{:016x}", h.0));
    }
    out
}

fn read(path: &Path) -> Vec<RecordBatch> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    arrow_ipc::reader::FileReader::try_new(file, None).unwrap().map(|b| b.unwrap()).collect()
}

fn rled(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_rled")).args(args).output().unwrap();
    assert!(
        out.status.code().is_some_and(|c| c == 0),
        "rled {args:?}: {:?}\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn fingerprint_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join("fingerprints").join(format!("{name}.txt"))
}

fn check(name: &str, hashes: &BTreeMap<String, String>) {
    let path = fingerprint_file(name);
    if std::env::var("RLED_WRITE_FINGERPRINTS").is_ok_and(|v| v == "1") {
        let text: String = hashes.iter().map(|(c, h)| format!("{c} {h}\n")).collect();
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap();
        eprintln!("wrote {}", path.display());
        return;
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut changed = Vec::new();
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let (column, want) = line.split_once(' ').expect("`column hash` lines");
        match hashes.get(column) {
            None => changed.push(format!("{column}: missing")),
            Some(got) if got != want => changed.push(format!("{column}: {want} → {got}")),
            Some(_) => {}
        }
    }
    assert!(changed.is_empty(), "{name}: results changed against {}:\n{}", path.display(), changed.join("\n"));
}

fn tmp(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("fingerprint-{name}"))
}

fn sweep_fingerprint(name: &str, args: &[&str]) {
    let d = tmp(name);
    let out = d.join("sweep.arrow");
    let out_s = out.to_str().unwrap();
    rled(&[&["sweep"][..], args, &["--check-dt", "0", "--quiet", "--out", out_s]].concat());
    check(name, &column_hashes(&read(&out)));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn robust_sweep_f64() {
    sweep_fingerprint("robust_f64", &["mc_robust_box50", "--arms", "21", "--t-end", "0.3", "--seed", "11"]);
}

#[test]
fn robust_sweep_f32() {
    sweep_fingerprint("robust_f32", &["mc_robust_box50", "--arms", "21", "--t-end", "0.3", "--seed", "11", "--precision", "f32"]);
}

#[test]
fn corrective_sweep_f64_and_f32() {
    sweep_fingerprint("corrective_f64", &["mc_corrective_box50", "--arms", "13", "--t-end", "0.3", "--seed", "5"]);
    sweep_fingerprint("corrective_f32", &["mc_corrective_box50", "--arms", "13", "--t-end", "0.3", "--seed", "5", "--precision", "f32"]);
}

#[test]
fn corrective_sweep_with_diverging_arms() {
    sweep_fingerprint("corrective_diverging", &["mc_corrective_box50", "--arms", "24", "--dt", "2e-3", "--t-end", "3"]);
}

/// The 6-axis Puma 560 (the generic chain: Featherstone's algorithms on the
/// SIMD lanes), 9 arms: two full AVX2 groups and one padded, robust law with
/// its per-arm theorem columns. (At the scenario's first step, 2.5e-5 s,
/// which the fingerprint was taken at: it pins the engine, not the step.)
#[test]
fn n_link_sweep_f64() {
    sweep_fingerprint("puma560_f64", &["mc_puma560_box30", "--arms", "9", "--t-end", "0.02", "--seed", "3", "--dt", "2.5e-5"]);
}

#[test]
fn paper_fig2_trajectory() {
    let d = tmp("fig2");
    rled(&["simulate", "paper_fig2", "--t-end", "1", "--no-plots", "--out", d.to_str().unwrap()]);
    check("paper_fig2_trajectory", &column_hashes(&read(&d.join("trajectory.arrow"))));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn paper_fig1_trajectory() {
    let d = tmp("fig1");
    rled(&["simulate", "paper_fig1", "--t-end", "1", "--no-plots", "--out", d.to_str().unwrap()]);
    check("paper_fig1_trajectory", &column_hashes(&read(&d.join("trajectory.arrow"))));
    let _ = std::fs::remove_dir_all(&d);
}
