//! Every file rled writes carries checksums, and every reader checks them,
//! the rows and the sampled inputs before it uses anything (issue 24 §2):
//! single bit flips and truncations never panic and never change what a
//! reader sees unnoticed; damaged, forged and inconsistent files are refused
//! by `merge`, `report`, `simulate --from`, `sweep --resume`, `worst
//! --resume` and `rled verify`, naming the file and the batch.

mod common;

use arrow_array::{Array, ArrayRef, Float64Array, RecordBatch, StringArray, UInt64Array};
use common::{describe, ok, refused, run, s, tmpdir};
use rled::internals::{read_file, read_stream};
use rled::ResultsFile;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::Arc;

const SMALL: [&str; 8] = ["mc_robust_box50", "--t-end", "0.05", "--check-dt", "0", "--quiet", "--batch-size", "2"];

fn sweep(extra: &[&str]) -> Output {
    run(&[&["sweep"][..], &SMALL, extra].concat())
}

/// A tiny sweep's results file: 4 arms in 2 batches.
fn tiny(d: &Path) -> PathBuf {
    let p = d.join("tiny.arrow");
    ok(&sweep(&["--arms", "4", "--out", s(&p)]));
    p
}

fn flipped(bytes: &[u8], bit: usize) -> Vec<u8> {
    let mut b = bytes.to_vec();
    b[bit / 8] ^= 1 << (bit % 8);
    b
}

/// Every single-bit flip and every truncation of a results file, through
/// the in-memory readers every command uses (the whole file, and the
/// stream a resume reads): never a panic, and whatever is read without an
/// error is exactly what was written (the stream may end early where a
/// flipped length makes a batch look torn: a resume recomputes those).
#[test]
fn every_bit_flip_and_truncation_is_detected_or_harmless_and_never_panics() {
    let d = tmpdir("integrity-flips");
    let bytes = std::fs::read(tiny(&d)).unwrap();
    let original = read_file(bytes.clone()).unwrap();
    let (stream_schema, stream_batches) = read_stream(bytes.clone()).unwrap();
    assert_eq!(stream_batches, original.1);
    assert_eq!(*stream_schema, *original.0);
    // Past the end-of-stream marker (the footer), a stream reader reads
    // what it read of the whole file: the stream is checked there only at
    // every 61st bit and cut.
    let stream_end = {
        let starts = message_starts(&bytes);
        let last = *starts.last().unwrap();
        let len = i32::from_le_bytes(bytes[last + 4..last + 8].try_into().unwrap()) as usize;
        last + 8 + len + arrow_ipc::root_as_message(&bytes[last + 8..last + 8 + len]).unwrap().bodyLength() as usize + 8
    };
    let check = |b: Vec<u8>, at: usize, what: &str| {
        if let Ok((schema, batches, metadata)) = read_file(b.clone()) {
            assert!(schema == original.0 && batches == original.1 && metadata == original.2, "{what}: read_file accepted a change");
        }
        if at >= stream_end && !at.is_multiple_of(61) {
            return;
        }
        if let Ok((schema, batches)) = read_stream(b) {
            assert!(*schema == *original.0, "{what}: read_stream accepted a changed schema");
            assert!(
                batches.len() <= original.1.len() && batches[..] == original.1[..batches.len()],
                "{what}: read_stream accepted a change"
            );
        }
    };
    // Two threads (CI has two cores): every bit flipped, then every cut.
    let bits = bytes.len() * 8;
    let t0 = std::time::Instant::now();
    std::thread::scope(|scope| {
        for part in 0..2 {
            let (bytes, check) = (&bytes, &check);
            scope.spawn(move || {
                for bit in (part..bits).step_by(2) {
                    check(flipped(bytes, bit), bit / 8, &format!("bit {bit}"));
                }
                for n in (part..bytes.len()).step_by(2) {
                    assert!(read_file(bytes[..n].to_vec()).is_err(), "a file cut at {n} bytes was read whole");
                    check(bytes[..n].to_vec(), n, &format!("cut at {n}"));
                }
            });
        }
    });
    eprintln!("{bits} flips and {} cuts of a {}-byte file in {:.1} s", bytes.len(), bytes.len(), t0.elapsed().as_secs_f64());
    // The checks before decoding leave the catch_unwind nothing to catch.
    assert_eq!(rled::internals::panics_caught(), 0, "arrow-rs panicked on input the checks let through");
    let _ = std::fs::remove_dir_all(&d);
}

/// The readers of paths (what `merge`, `report`, `simulate --from` and
/// `verify` call), over flips spread across the file: never a panic; a
/// merge that succeeds carries exactly the original values.
#[test]
fn flips_through_the_path_readers_and_merge_are_refused_or_harmless() {
    let d = tmpdir("integrity-paths");
    let src = tiny(&d);
    let bytes = std::fs::read(&src).unwrap();
    let original = ResultsFile::read(&src).unwrap();
    let (bad, out) = (d.join("bad.arrow"), d.join("out.arrow"));
    let mut refused_count = 0;
    // Every 97th bit, and every bit of the closing magic (without it a file
    // reads as a checkpoint would: verify must not take it for one).
    let magic = bytes.len() * 8 - 48..bytes.len() * 8;
    for bit in (0..bytes.len() * 8).step_by(97).chain(magic) {
        std::fs::write(&bad, flipped(&bytes, bit)).unwrap();
        let _ = std::fs::remove_file(&out);
        let verified = rled::verify(&bad);
        match rled::merge(std::slice::from_ref(&bad), &out, false, false) {
            Ok(_) => {
                assert!(verified.is_ok(), "bit {bit}: merge accepted what verify refused: {verified:?}");
                let merged = ResultsFile::read(&out).unwrap();
                let columns = |f: &ResultsFile| f.batches.iter().map(|b| b.columns().to_vec()).collect::<Vec<_>>();
                assert_eq!(columns(&merged), columns(&original), "bit {bit}: the merge changed values");
            }
            Err(e) => {
                refused_count += 1;
                assert!(verified.is_err(), "bit {bit}: verify accepted what merge refused ({e})");
                assert!(e.to_string().contains("bad.arrow"), "bit {bit}: the message does not name the file: {e}");
            }
        }
        let _ = rled::internals::read_batches(&bad);
    }
    assert!(refused_count > 0);
    let _ = std::fs::remove_dir_all(&d);
}

/// The byte offset of the first value of `column` in batch `batch` of `path`.
fn offset_of_value(path: &Path, batch: usize, column: &str) -> usize {
    let f = ResultsFile::read(path).unwrap();
    let bytes = std::fs::read(path).unwrap();
    let v = f.batches[batch].column_by_name(column).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().value(0);
    let start = message_starts(&bytes)[batch + 1];
    start + bytes[start..].windows(8).position(|w| w == v.to_le_bytes()).unwrap()
}

/// Flips the lowest bit of the byte at `at` of `path` into `to`.
fn flip_byte(path: &Path, at: usize, to: &Path) {
    let mut b = std::fs::read(path).unwrap();
    b[at] ^= 1;
    std::fs::write(to, b).unwrap();
}

#[test]
fn a_flipped_value_is_refused_by_every_reader_naming_the_file_and_the_batch() {
    let d = tmpdir("integrity-readers");
    let src = tiny(&d);
    // A sampled input of batch 1: what the issue saw merged silently.
    let at = offset_of_value(&src, 1, "p_m2");
    let bad = d.join("bad.arrow");
    flip_byte(&src, at, &bad);
    let v = run(&["verify", s(&src), s(&bad)]);
    assert_eq!(v.status.code(), Some(2), "{}", describe(&v));
    let out = String::from_utf8_lossy(&v.stdout);
    assert!(out.contains("tiny.arrow: OK"), "{out}");
    assert!(out.contains("bad.arrow") && out.contains("batch 1 is damaged"), "{out}");
    ok(&run(&["verify", s(&src)]));
    refused(&run(&["merge", s(&d.join("m.arrow")), s(&bad)]), "batch 1 is damaged");
    assert!(!d.join("m.arrow").exists());
    refused(&run(&["report", s(&bad), "--no-plots"]), "batch 1 is damaged");
    refused(&run(&["simulate", "--from", s(&bad), "--arm", "1", "--no-plots", "--out", s(&d.join("sim"))]), "bad.arrow");
    // A statistic: not an input, found by the checksum all the same.
    let at = offset_of_value(&src, 0, "e_tail_max");
    flip_byte(&src, at, &bad);
    refused(&run(&["report", s(&bad), "--no-plots"]), "batch 0 is damaged");
    let _ = std::fs::remove_dir_all(&d);
}

/// A checkpoint (no footer), as a SIGKILL leaves it: a flipped bit in a
/// complete batch is refused by `--resume` and by `verify`, where it was
/// resumed silently; the intact checkpoint still resumes.
#[test]
fn a_damaged_checkpoint_is_refused_on_resume() {
    let d = tmpdir("integrity-resume");
    let out = d.join("r.arrow");
    ok(&sweep(&["--arms", "8", "--out", s(&out)]));
    let bytes = std::fs::read(&out).unwrap();
    let (_, batches) = read_stream(bytes.clone()).unwrap();
    assert_eq!(batches.len(), 4);
    // The file cut before its last batch: a checkpoint of three batches,
    // as a run killed while writing the fourth leaves it.
    let starts = message_starts(&bytes);
    let three = &bytes[..starts[4]];
    assert_eq!(read_stream(three.to_vec()).unwrap().1.len(), 3);
    std::fs::remove_file(&out).unwrap();
    // A flipped p_m2 of batch 1.
    let v = batches[1].column_by_name("p_m2").unwrap().as_any().downcast_ref::<Float64Array>().unwrap().value(0);
    let at1 = starts[2] + bytes[starts[2]..].windows(8).position(|w| w == v.to_le_bytes()).unwrap();
    let ckpt = d.join(".r.arrow.partial");
    let mut damaged = three.to_vec();
    damaged[at1] ^= 1;
    std::fs::write(&ckpt, &damaged).unwrap();
    let v = run(&["verify", s(&ckpt)]);
    assert_eq!(v.status.code(), Some(2), "{}", describe(&v));
    assert!(String::from_utf8_lossy(&v.stdout).contains("batch 1 is damaged"), "{}", describe(&v));
    refused(&sweep(&["--arms", "8", "--out", s(&out), "--resume"]), "batch 1 is damaged");
    assert!(!out.exists());
    // Intact, it resumes to the uninterrupted run.
    std::fs::write(&ckpt, three).unwrap();
    ok(&run(&["verify", s(&ckpt)]));
    ok(&sweep(&["--arms", "8", "--out", s(&out), "--resume"]));
    assert_eq!(read_file(std::fs::read(&out).unwrap()).unwrap().1, batches);
    let _ = std::fs::remove_dir_all(&d);
}

/// Where each message of an IPC file's stream starts (the schema's first).
fn message_starts(b: &[u8]) -> Vec<usize> {
    let mut at = 64;
    let mut out = Vec::new();
    loop {
        let len = i32::from_le_bytes(b[at + 4..at + 8].try_into().unwrap()) as usize;
        if len == 0 {
            return out;
        }
        out.push(at);
        let m = arrow_ipc::root_as_message(&b[at + 8..at + 8 + len]).unwrap();
        at += 8 + len + m.bodyLength() as usize;
    }
}

/// `worst --resume` reads its checkpoint through the same checked reader.
#[test]
fn a_damaged_worst_case_checkpoint_is_refused_on_resume() {
    let d = tmpdir("integrity-worst");
    let out = d.join("w.arrow");
    let args = ["worst", "mc_robust_box50", "--budget", "32", "--t-end", "0.05", "-q", "--out", s(&out)];
    ok(&run(&args));
    let bytes = std::fs::read(&out).unwrap();
    let (_, batches) = read_stream(bytes.clone()).unwrap();
    assert!(batches.len() >= 2);
    // Cut before the last batch, flip a statistic of the first.
    let starts = message_starts(&bytes);
    let mut ck = bytes[..starts[starts.len() - 1]].to_vec();
    let v = batches[0].column_by_name("e_tail_max").unwrap().as_any().downcast_ref::<Float64Array>().unwrap().value(0);
    let at = starts[1] + ck[starts[1]..].windows(8).position(|w| w == v.to_le_bytes()).unwrap();
    ck[at] ^= 1;
    std::fs::remove_file(&out).unwrap();
    for p in std::fs::read_dir(&d).unwrap() {
        let p = p.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            std::fs::remove_file(p).unwrap();
        }
    }
    std::fs::write(d.join(".w.arrow.partial"), &ck).unwrap();
    refused(&run(&[&args[..], &["--resume"]].concat()), "batch 0 is damaged");
    let _ = std::fs::remove_dir_all(&d);
}

// ------------------------------------------------------------ forgeries

/// `src` rewritten by rled's own writer (so with valid checksums): `edit`
/// changes its batches (as one) and its schema metadata.
fn forge(src: &Path, dst: &Path, edit: impl FnOnce(&mut RecordBatch, &mut HashMap<String, String>)) {
    let f = ResultsFile::read(src).unwrap();
    let mut batch = arrow_select::concat::concat_batches(&f.schema, &f.batches).unwrap();
    let mut meta = f.schema.metadata().clone();
    edit(&mut batch, &mut meta);
    let schema = Arc::new(arrow_schema::Schema::new_with_metadata(f.schema.fields().clone(), meta));
    let batch = RecordBatch::try_new(schema.clone(), batch.columns().to_vec()).unwrap();
    let _ = std::fs::remove_file(dst);
    let mut w = rled::internals::ArrowFileWriter::create(dst, schema, false).unwrap();
    w.write(&batch).unwrap();
    w.finish().unwrap();
}

fn set_column(b: &mut RecordBatch, name: &str, col: ArrayRef) {
    let i = b.schema().index_of(name).unwrap();
    let mut cols = b.columns().to_vec();
    cols[i] = col;
    *b = RecordBatch::try_new(b.schema(), cols).unwrap();
}

fn f64s(b: &RecordBatch, name: &str) -> Vec<Option<f64>> {
    b.column_by_name(name).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().iter().collect()
}

fn rows(b: &RecordBatch, idx: &[u64]) -> RecordBatch {
    let idx = UInt64Array::from(idx.to_vec());
    let cols = b.columns().iter().map(|c| arrow_select::take::take(c, &idx, None).unwrap()).collect();
    RecordBatch::try_new(b.schema(), cols).unwrap()
}

fn edit_run(meta: &mut HashMap<String, String>, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut run: serde_json::Value = serde_json::from_str(&meta["rled.run"]).unwrap();
    edit(&mut run);
    meta.insert("rled.run".into(), run.to_string());
}

/// `report` checks a file as `merge` does (the list, all of which
/// it reported on with exit 0).
#[test]
fn report_refuses_inconsistent_files() {
    let d = tmpdir("integrity-report");
    let src = tiny(&d);
    let f = d.join("f.arrow");
    let report = |needle: &str| refused(&run(&["report", s(&f), "--no-plots"]), needle);
    forge(&src, &f, |b, _| *b = rows(b, &[0, 1, 3]));
    report("row 2 holds arm 3 where arm 2 belongs");
    forge(&src, &f, |b, _| *b = rows(b, &[0, 1, 1, 2, 3]));
    report("row 2 holds arm 1");
    forge(&src, &f, |b, _| *b = rows(b, &[3, 2, 1, 0]));
    report("row 0 holds arm 3");
    // A run record claiming 10¹² arms where the file holds 4.
    forge(&src, &f, |_, m| {
        edit_run(m, |r| {
            r["arms"] = serde_json::json!(1_000_000_000_000u64);
            r["arm_range"]["end"] = serde_json::json!(1_000_000_000_000u64);
        })
    });
    report("999999999996 arms from arm 4 are missing");
    // As a part of such a sweep, the report says so at its top.
    forge(&src, &f, |_, m| edit_run(m, |r| r["arms"] = serde_json::json!(1_000_000_000_000u64)));
    let o = run(&["report", s(&f), "--no-plots"]);
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("This file holds part of a sweep: rows arms 0..4 of 0..1000000000000"));
    forge(&src, &f, |b, _| set_column(b, "status", Arc::new(StringArray::from(vec!["ok", "bogus", "ok", "ok"]))));
    report("\"bogus\"");
    for bad in [f64::NAN, f64::INFINITY, -1.0] {
        forge(&src, &f, |b, _| {
            let mut v = f64s(b, "e_tail_max");
            v[2] = Some(bad);
            set_column(b, "e_tail_max", Arc::new(Float64Array::from(v)));
        });
        report("`e_tail_max`");
    }
    // Intact, it reports.
    ok(&run(&["report", s(&src), "--no-plots"]));
    let _ = std::fs::remove_dir_all(&d);
}

/// A row whose sampled inputs are not its arm's is refused by merge, report
/// and verify (checksums made anew cannot hide it).
#[test]
fn rows_whose_inputs_do_not_resample_are_refused() {
    let d = tmpdir("integrity-inputs");
    let src = tiny(&d);
    let f = d.join("f.arrow");
    for col in ["p_m2", "p_L1", "e0_1"] {
        forge(&src, &f, |b, _| {
            let mut v = f64s(b, col);
            v[1] = v[1].map(|x| x * (1.0 + 1e-12) + 1e-300);
            set_column(b, col, Arc::new(Float64Array::from(v)));
        });
        refused(&run(&["merge", s(&d.join("m.arrow")), s(&f)]), &format!("row 1 (arm 1) has {col}"));
        refused(&run(&["report", s(&f), "--no-plots"]), "resamples");
        let v = run(&["verify", s(&f)]);
        assert_eq!(v.status.code(), Some(2), "{}", describe(&v));
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// `simulate --from` exits 1 when its rerun does not match the row, and
/// refuses run records whose fields were changed.
#[test]
fn simulate_from_is_strict() {
    let d = tmpdir("integrity-simulate");
    let src = tiny(&d);
    let f = d.join("f.arrow");
    let sim = |p: &Path| run(&["simulate", "--from", s(p), "--arm", "2", "--no-plots", "--out", s(&d.join("sim"))]);
    let o = sim(&src);
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("relative difference 0.0e0"), "{}", describe(&o));
    // A doubled e_tail_max.
    forge(&src, &f, |b, _| {
        let v: Vec<Option<f64>> = f64s(b, "e_tail_max").into_iter().map(|x| x.map(|x| 2.0 * x)).collect();
        set_column(b, "e_tail_max", Arc::new(Float64Array::from(v)));
    });
    let o = sim(&f);
    assert_eq!(o.status.code(), Some(1), "{}", describe(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("does not match") && String::from_utf8_lossy(&o.stderr).contains("5.0e-1"),
        "{}",
        describe(&o)
    );
    // A tampered alpha (the scenario text): the rerun differs.
    let text: String = serde_json::from_str::<serde_json::Value>(&ResultsFile::read(&src).unwrap().metadata["rled.run"]).unwrap()
        ["scenario_text"]
        .as_str()
        .unwrap()
        .to_string();
    forge(&src, &f, |_, m| edit_run(m, |r| r["scenario_text"] = serde_json::json!(text.replace("alpha = 10.0", "alpha = 10.2"))));
    let o = sim(&f);
    assert_eq!(o.status.code(), Some(1), "{}", describe(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("does not match"), "{}", describe(&o));
    // Run-record fields that change what a rerun computes.
    let cases: Vec<(&str, serde_json::Value, &str)> = vec![
        ("dt", serde_json::json!(5e-5), "rled.dt"),
        ("t_tail", serde_json::json!(0.01), "t_tail"),
        ("precision", serde_json::json!("f16"), "precision"),
        ("method", serde_json::json!("lhs"), "method"),
        ("version", serde_json::json!("0.0.9"), "0.0.9"),
    ];
    for (field, value, needle) in cases {
        forge(&src, &f, |_, m| edit_run(m, |r| r[field] = value.clone()));
        refused(&sim(&f), needle);
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// A file without checksums (another program's, or an rled's from before
/// them) is refused with a message saying to regenerate it.
#[test]
fn files_without_checksums_are_refused_with_a_message() {
    let d = tmpdir("integrity-legacy");
    let src = tiny(&d);
    let f = ResultsFile::read(&src).unwrap();
    let plain = d.join("plain.arrow");
    let mut w = arrow_ipc::writer::FileWriter::try_new(std::fs::File::create(&plain).unwrap(), &f.schema).unwrap();
    for b in &f.batches {
        w.write(b).unwrap();
    }
    w.finish().unwrap();
    refused(&run(&["report", s(&plain), "--no-plots"]), "regenerate");
    refused(&run(&["merge", s(&d.join("m.arrow")), s(&plain)]), "regenerate");
    let v = run(&["verify", s(&plain)]);
    assert_eq!(v.status.code(), Some(2), "{}", describe(&v));
    // And rled's files are standard Arrow: the plain reader reads them.
    let r = arrow_ipc::reader::FileReader::try_new(std::fs::File::open(&src).unwrap(), None).unwrap();
    let batches: Vec<RecordBatch> = r.map(|b| b.unwrap()).collect();
    assert_eq!(batches, f.batches);
    let _ = std::fs::remove_dir_all(&d);
}

/// `report` refuses a file that lacks a column it reads, naming the
/// column, where it once printed "–" for it (a statistic, a theory
/// column, a flag of a robust run; a sampled input the checks of every
/// reader refuse before).
#[test]
fn report_names_a_column_the_file_lacks() {
    let d = tmpdir("integrity-missing-column");
    let src = tiny(&d);
    let f = d.join("f.arrow");
    let file = ResultsFile::read(&src).unwrap();
    for name in ["lyap_ratio_max", "ratio_E_tail_max", "e_ratio", "bounding_held"] {
        let mut batch = arrow_select::concat::concat_batches(&file.schema, &file.batches).unwrap();
        batch.remove_column(batch.schema().index_of(name).unwrap());
        let schema = Arc::new(arrow_schema::Schema::new_with_metadata(batch.schema().fields().clone(), file.schema.metadata().clone()));
        let batch = RecordBatch::try_new(schema.clone(), batch.columns().to_vec()).unwrap();
        let _ = std::fs::remove_file(&f);
        let mut w = rled::internals::ArrowFileWriter::create(&f, schema, false).unwrap();
        w.write(&batch).unwrap();
        w.finish().unwrap();
        refused(&run(&["report", s(&f), "--no-plots"]), &format!("`{name}`"));
    }
    let _ = std::fs::remove_dir_all(&d);
}
