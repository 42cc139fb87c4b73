//! Merging the files of one sweep (shards, or merges of shards) into one.
//!
//! Every file records the arms it covers (`rled.run`'s `arm_range`) and,
//! when some are missing (`NAME.incomplete.arrow`, or a merge made with
//! `allow_incomplete`), which (`rled.incomplete`). A merge checks that every
//! file holds exactly its arms, in order, that the files come from one run
//! and do not overlap, and that together they cover the whole sweep; an
//! incomplete result is refused unless asked for, and then records its gaps,
//! so that merged files merge again correctly.

use super::results::{Incomplete, ResultsFile, INCOMPLETE_KEY};
use super::run_info::{ArmRange, RunInfo, RUN_KEY};
use crate::storage::io::{ArrowFileWriter, IoError};
use arrow_array::RecordBatch;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why files could not be merged.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error(transparent)]
    Io(#[from] IoError),
    #[error("{0}")]
    Refused(String),
}

fn refused(msg: impl Into<String>) -> MergeError {
    MergeError::Refused(msg.into())
}

/// One input, read and checked.
struct Part {
    path: PathBuf,
    file: ResultsFile,
    range: ArmRange,
    missing: Vec<ArmRange>,
}

/// What a merge wrote.
#[derive(Debug, PartialEq)]
pub struct Merged {
    pub path: PathBuf,
    pub files: usize,
    pub rows: u64,
    /// The arms of the sweep that no input held (empty for a complete merge).
    pub missing: Vec<ArmRange>,
}

/// The arms of `range` not in `present` (sorted, disjoint).
fn gaps(range: ArmRange, present: &[ArmRange]) -> Vec<ArmRange> {
    let mut out = Vec::new();
    let mut at = range.first;
    for p in present {
        if p.first > at {
            out.push(ArmRange { first: at, end: p.first });
        }
        at = at.max(p.end);
    }
    if at < range.end {
        out.push(ArmRange { first: at, end: range.end });
    }
    out
}

/// The shard count in a name `--shard slurm` gave (`NAME.shard-0007-of-0032.arrow`).
fn shard_count_in_name(path: &Path) -> Option<u64> {
    let name = path.file_name()?.to_str()?;
    let (_, rest) = name.rsplit_once(".shard-")?;
    let (index, rest) = rest.split_once("-of-")?;
    index.parse::<u64>().ok()?;
    rest.split('.').next()?.parse().ok()
}

/// When every input is named as a shard of one count N: the shards of N
/// that hold a missing row (the array tasks to resubmit), as a sentence.
fn missing_shards(inputs: &[PathBuf], total: u64, missing: &[ArmRange]) -> Option<String> {
    let counts: Vec<u64> = inputs.iter().map(|p| shard_count_in_name(p)).collect::<Option<_>>()?;
    let n = *counts.first()?;
    if counts.iter().any(|c| *c != n) {
        return None;
    }
    let shards: Vec<String> = (0..n)
        .filter(|&k| {
            let r = super::shard::Shard { index: k, count: n }.range(total);
            missing.iter().any(|m| m.first < r.end && r.start < m.end)
        })
        .map(|k| k.to_string())
        .collect();
    Some(format!(" — shards {} of {n} (the Slurm array tasks to resubmit: --array={})", shards.join(", "), shards.join(",")))
}

fn describe(ranges: &[ArmRange]) -> String {
    let shown: Vec<String> = ranges.iter().take(8).map(|r| format!("{}..{}", r.first, r.end)).collect();
    let more = if ranges.len() > 8 { format!(" and {} more ranges", ranges.len() - 8) } else { String::new() };
    format!("{}{more}", shown.join(", "))
}

/// Whether two paths name the same file (neither need exist).
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Reads and checks every input, in the order given: refused where the
/// output is one of them, where it exists (without `force`), and where an
/// input is given twice or does not hold exactly its arms.
fn read_parts(inputs: &[PathBuf], out: &Path, force: bool) -> Result<Vec<Part>, MergeError> {
    if let Some(p) = inputs.iter().find(|p| same_file(p, out)) {
        return Err(refused(format!(
            "the output {} is also an input ({}): merging would overwrite it. Give the output first: rled merge OUT INPUTS…",
            out.display(),
            p.display()
        )));
    }
    // The forgotten output argument (`rled merge shard-*.arrow`) makes the
    // first shard the output: it exists, so the merge stops here.
    crate::storage::io::check_new_output(out, force)?;
    let mut parts = Vec::new();
    for p in inputs {
        if parts.iter().any(|q: &Part| same_file(&q.path, p)) {
            return Err(refused(format!("{} is given twice", p.display())));
        }
        let file = ResultsFile::read(p)?;
        // Rows, values and sampled inputs (super::checks).
        super::checks::check_file(p, &file).map_err(MergeError::Refused)?;
        let range = file.run.arm_range.expect("ResultsFile::read checks it");
        let missing = file.incomplete().map_or_else(Vec::new, |i| i.missing.clone());
        parts.push(Part { path: p.clone(), file, range, missing });
    }
    Ok(parts)
}

/// Refuses parts of different runs or columns, and parts that overlap;
/// sorts them by their first arm.
fn check_one_run(parts: &mut [Part]) -> Result<(), MergeError> {
    let first = &parts[0];
    for p in &parts[1..] {
        let diff = first.file.run.differences(&p.file.run);
        if !diff.is_empty() {
            return Err(refused(format!(
                "{} and {} come from different runs (they differ in {}): refusing to merge",
                first.path.display(),
                p.path.display(),
                diff.join(", ")
            )));
        }
        if p.file.schema.fields() != first.file.schema.fields() {
            return Err(refused(format!("{} and {} have different columns", first.path.display(), p.path.display())));
        }
    }
    parts.sort_by_key(|p| p.range.first);
    for w in parts.windows(2) {
        if w[1].range.first < w[0].range.end {
            return Err(refused(format!(
                "{} ({}) and {} ({}) overlap: each arm may come from one file only",
                w[0].path.display(),
                w[0].range,
                w[1].path.display(),
                w[1].range
            )));
        }
    }
    Ok(())
}

/// The arms the (sorted) parts hold; refused, unless `allow_incomplete`,
/// where they do not cover the whole sweep.
fn present_arms(parts: &[Part], inputs: &[PathBuf], allow_incomplete: bool) -> Result<Vec<ArmRange>, MergeError> {
    let total = ArmRange { first: 0, end: parts[0].file.run.rows().expect("ResultsFile::read checks it") };
    let mut present: Vec<ArmRange> = Vec::new();
    for p in parts {
        present.extend(gaps(p.range, &p.missing));
    }
    let missing = gaps(total, &present);
    if !missing.is_empty() && !allow_incomplete {
        let incomplete_inputs: Vec<String> = parts.iter().filter(|p| !p.missing.is_empty()).map(|p| p.path.display().to_string()).collect();
        let note =
            if incomplete_inputs.is_empty() { String::new() } else { format!("; incomplete inputs: {}", incomplete_inputs.join(", ")) };
        let shards = missing_shards(inputs, total.end, &missing).unwrap_or_default();
        return Err(refused(format!(
            "the inputs do not cover the sweep: arms {} of 0..{} are missing{shards}{note}. Run the missing shards (or resume them with --resume), or merge anyway with --allow-incomplete",
            describe(&missing),
            total.end
        )));
    }
    Ok(present)
}

/// The merged file's metadata: the first part's, with the run's arm range
/// set to `hull`, the per-file keys (elapsed time, checksums) dropped, the
/// arms missing from the hull recorded, and every part's step-size checks
/// gathered into one.
fn merged_metadata(parts: &[Part], hull: ArmRange, missing_in_hull: &[ArmRange]) -> std::collections::HashMap<String, String> {
    let mut run: RunInfo = parts[0].file.run.clone();
    run.arm_range = Some(hull);
    let mut metadata = parts[0].file.metadata.clone();
    metadata.insert(RUN_KEY.to_string(), run.to_json());
    metadata.remove("rled.elapsed_s");
    metadata.remove(INCOMPLETE_KEY);
    // The inputs' checksum records are theirs; the output's footer gets its own.
    metadata.remove(crate::storage::integrity::FOOTER_KEY);
    if !missing_in_hull.is_empty() {
        let reasons: Vec<String> = parts.iter().filter_map(|p| p.file.incomplete().map(|i| i.reason.clone())).collect();
        let reason = if reasons.is_empty() { "shards missing from the merge".to_string() } else { reasons.join("; ") };
        metadata.insert(INCOMPLETE_KEY.to_string(), Incomplete { missing: missing_in_hull.to_vec(), reason }.to_json());
    }
    let checks: Vec<serde_json::Value> = parts
        .iter()
        .filter_map(|p| p.file.metadata.get("rled.check_dt").and_then(|c| serde_json::from_str::<serde_json::Value>(c).ok()))
        .flat_map(|c| c["arms"].as_array().cloned().unwrap_or_default())
        .collect();
    let tolerance = parts[0]
        .file
        .metadata
        .get("rled.check_dt")
        .and_then(|c| serde_json::from_str::<serde_json::Value>(c).ok())
        .map(|c| c["tolerance"].clone());
    metadata.insert("rled.check_dt".to_string(), serde_json::json!({"tolerance": tolerance, "arms": checks}).to_string());
    metadata
}

/// Merges `inputs` into `out` (atomically; an existing `out` only with
/// `force`, and never one of the inputs).
pub fn merge(inputs: &[PathBuf], out: &Path, allow_incomplete: bool, force: bool) -> Result<Merged, MergeError> {
    if inputs.is_empty() {
        return Err(refused("no input files"));
    }
    let mut parts = read_parts(inputs, out, force)?;
    check_one_run(&mut parts)?;
    let present = present_arms(&parts, inputs, allow_incomplete)?;

    // The merged file covers the inputs' hull, and says which arms in it
    // are missing (none when the merge is complete: the hull is the sweep).
    let hull = ArmRange { first: parts[0].range.first, end: parts[parts.len() - 1].range.end };
    let missing_in_hull = gaps(hull, &present);
    let metadata = merged_metadata(&parts, hull, &missing_in_hull);

    let schema = Arc::new(arrow_schema::Schema::new_with_metadata(parts[0].file.schema.fields().clone(), metadata.clone()));
    let mut writer = ArrowFileWriter::create(out, schema.clone(), force)?;
    let mut rows = 0;
    for p in &parts {
        for b in &p.file.batches {
            let b = RecordBatch::try_new(schema.clone(), b.columns().to_vec()).map_err(|e| IoError::arrow(out, e))?;
            rows += b.num_rows() as u64;
            writer.write(&b)?;
        }
    }
    let path = writer.finish()?;
    Ok(Merged { path, files: parts.len(), rows, missing: missing_in_hull })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(first: u64, end: u64) -> ArmRange {
        ArmRange { first, end }
    }

    #[test]
    fn gaps_are_the_complement_in_order() {
        assert_eq!(gaps(r(0, 10), &[r(0, 3), r(5, 7)]), vec![r(3, 5), r(7, 10)]);
        assert_eq!(gaps(r(0, 10), &[r(0, 10)]), vec![]);
        assert_eq!(gaps(r(0, 10), &[]), vec![r(0, 10)]);
        assert_eq!(gaps(r(2, 6), &[r(3, 4)]), vec![r(2, 3), r(4, 6)]);
    }

    #[test]
    fn same_file_needs_both_to_exist() {
        let here = Path::new("Cargo.toml");
        assert!(same_file(here, &Path::new(".").join("Cargo.toml")));
        assert!(!same_file(here, Path::new("no-such-file.arrow")));
    }
}
