//! What an earlier run left under a results file's name (its checkpoint,
//! or the `NAME.incomplete.arrow` of a failed run): continued with
//! `--resume` when it is a run of this very sweep or search, removed with
//! `--force`, never touched otherwise, and never taken from a live process
//! (docs/sweeps.md). The command line turns its flags into `resume` and
//! `force`; the rules are here.

use super::checks::{check_batch, InputCheck};
use super::run_info::{RunInfo, RUN_KEY};
use crate::storage::io::{self, Checkpoint, IoError};
use arrow_array::{Array, RecordBatch, UInt64Array};
use arrow_schema::SchemaRef;
use std::path::Path;

/// Why a checkpoint cannot be opened or continued.
#[derive(Debug, thiserror::Error)]
pub(crate) enum ResumeError {
    /// What was asked cannot be done as things stand (a leftover that
    /// `--resume` or `--force` must decide on, a leftover of another run, a
    /// damaged one): the user's to change.
    #[error("{0}")]
    Refused(String),
    /// Reading or writing the files failed.
    #[error(transparent)]
    Io(#[from] IoError),
}

fn refused<T>(message: String) -> Result<T, ResumeError> {
    Err(ResumeError::Refused(message))
}

/// The checkpoint of the `what` (a sweep, a search) writing `path`: a new
/// one, or with `resume` the one an earlier run of it left, continued by
/// `resume_from` (`nothing_to_resume` is called first where `resume` finds
/// none). What an earlier run left is never removed without `force`.
pub(crate) fn open_checkpoint(
    path: &Path,
    schema: &SchemaRef,
    resume: bool,
    force: bool,
    what: &str,
    nothing_to_resume: impl FnOnce(),
    resume_from: impl FnOnce(&Path) -> Result<Checkpoint, ResumeError>,
) -> Result<Checkpoint, ResumeError> {
    match (io::leftover(path), resume) {
        (Some(old), _) if io::is_locked(&old) => refused(format!(
            "{} is being written now by another rled process running this {what} (it holds the checkpoint's lock): let it finish, or stop it first; not even --force takes a live run's checkpoint",
            old.display()
        )),
        (Some(old), false) if !force => {
            let rows = io::read_batches(&old).map(|b| b.map(|b| b.num_rows() as u64).sum::<u64>()).unwrap_or(0);
            refused(format!(
                "an earlier run of this {what} left {} ({rows} rows done). Continue it with the same command and --resume, or pass --force to start over (that removes it)",
                old.display()
            ))
        }
        (Some(old), false) => {
            io::remove_leftover(&old).map_err(|e| ResumeError::Refused(e.to_string()))?;
            Ok(Checkpoint::create(path, schema)?)
        }
        (Some(old), true) => resume_from(&old),
        (None, true) => {
            nothing_to_resume();
            Ok(Checkpoint::create(path, schema)?)
        }
        (None, false) => Ok(Checkpoint::create(path, schema)?),
    }
}

/// Holds what an earlier run left (`old`, with the schema `theirs`) to this
/// run: the same run (scenario, flags, backend, arms), the same `keys` of
/// the schema's metadata, the same columns.
pub(crate) fn check_resumable(old: &Path, theirs: &SchemaRef, schema: &SchemaRef, run: &RunInfo, keys: &[&str]) -> Result<(), ResumeError> {
    let their_run = theirs.metadata().get(RUN_KEY).and_then(|t| RunInfo::from_json(t).ok());
    let Some(their_run) = their_run else {
        return refused(format!("{} is not a checkpoint of an rled run: remove it, or pass --force to start over", old.display()));
    };
    let mut differ = their_run.differences(run);
    if their_run.arm_range != run.arm_range {
        differ.push("arm_range");
    }
    differ.extend(keys.iter().filter(|k| theirs.metadata().get(**k) != schema.metadata().get(**k)));
    if !differ.is_empty() {
        return refused(format!(
            "{} is from a different run (it differs in {}): resume with the same scenario, flags and backend, or pass --force to start over",
            old.display(),
            differ.join(", ")
        ));
    }
    if theirs.fields() != schema.fields() {
        return refused(format!("{} has other columns than this run writes: pass --force to start over", old.display()));
    }
    Ok(())
}

/// The checkpoint of the sweep writing `path`, continued from `old`: `old`
/// must be a run of this very sweep, and its batches the sweep's first rows
/// in order, each one's values and sampled inputs as the run computes them
/// (damage the checksums cannot see: a file forged with valid checksums).
/// `on_batch` sees every batch taken over.
pub(crate) fn resume_sweep(
    path: &Path,
    old: &Path,
    schema: &SchemaRef,
    run: &RunInfo,
    mut on_batch: impl FnMut(&RecordBatch),
) -> Result<Checkpoint, ResumeError> {
    let batches = io::read_batches(old).map_err(|e| ResumeError::Refused(format!("cannot resume from {}: {e}", old.display())))?;
    check_resumable(old, &batches.schema, schema, run, &[])?;
    drop(batches);
    let mut next = run.arm_range.expect("a sweep has its arms").first;
    let per_design = run.arms.expect("a sweep has its arms");
    let inputs = InputCheck::new(run).map_err(|e| ResumeError::Refused(format!("cannot resume from {}: {e}", old.display())))?;
    let mut damaged = None;
    let mut index = 0;
    let checkpoint = io::recover(path, old, schema, |b| {
        let k = index;
        index += 1;
        let checked = check_batch(b).and_then(|()| inputs.as_ref().map_or(Ok(()), |c| c.check_batch(b)));
        if let Err(e) = checked {
            let msg = format!("{}: batch {k}: {e}: it is damaged; pass --force to start over", old.display());
            damaged = Some(msg.clone());
            return Err(IoError::invalid(old, msg));
        }
        let col = |n: &str| b.column_by_name(n).and_then(|c| c.as_any().downcast_ref::<UInt64Array>().cloned());
        let (arms, designs) = (col("arm"), col("design"));
        let ok = arms.is_some_and(|a| {
            a.values().iter().enumerate().all(|(i, &arm)| {
                let row = designs.as_ref().map_or(0, |d| d.value(i)) * per_design + arm;
                let expected = row == next;
                next += 1;
                expected
            })
        });
        if !ok {
            return Err(IoError::invalid(old, "its rows are not the sweep's arms in order: it is damaged; pass --force to start over"));
        }
        on_batch(b);
        Ok(())
    });
    match (checkpoint, damaged) {
        (Err(_), Some(msg)) => refused(format!("cannot resume from {msg}")),
        (checkpoint, _) => Ok(checkpoint?),
    }
}

/// The checkpoint of the run writing `path` (a search, which replays what
/// it stored) continued from `old`, a run of this very one (the same `run`
/// and metadata `keys`), with the batches it holds.
pub(crate) fn resume_stored(
    path: &Path,
    old: &Path,
    schema: &SchemaRef,
    run: &RunInfo,
    keys: &[&str],
) -> Result<(Checkpoint, Vec<RecordBatch>), ResumeError> {
    let batches = io::read_batches(old).map_err(|e| ResumeError::Refused(format!("cannot resume from {}: {e}", old.display())))?;
    check_resumable(old, &batches.schema, schema, run, keys)?;
    let stored = batches.collect();
    Ok((io::recover(path, old, schema, |_| Ok(()))?, stored))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::montecarlo::results::ResultsLayout;
    use crate::montecarlo::run_info::Command;
    use crate::scenario::Scenario;
    use std::collections::HashMap;
    use std::path::PathBuf;

    fn folder(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rled-resume-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A sweep's run and its schema, with `seed`.
    fn run(seed: u64) -> (RunInfo, SchemaRef) {
        let scenario = Scenario::parse(include_str!("../../scenarios/mc_robust_box50.toml"), "test").unwrap();
        let mut run = RunInfo::new(Command::Sweep, &scenario, crate::sim::Precision::F64, "cpu", "test");
        run.arms = Some(8);
        run.seed = Some(seed);
        run.arm_range = Some(super::super::run_info::ArmRange { first: 0, end: 8 });
        let schema = ResultsLayout::for_scenario(&scenario).schema(HashMap::from([(RUN_KEY.to_string(), run.to_json())]));
        (run, schema)
    }

    fn refusal<T>(r: Result<T, ResumeError>) -> String {
        match r {
            Err(ResumeError::Refused(m)) => m,
            Err(ResumeError::Io(e)) => panic!("an I/O error, not a refusal: {e}"),
            Ok(_) => panic!("not refused"),
        }
    }

    #[test]
    fn a_leftover_is_kept_unless_resumed_or_forced() {
        let d = folder("leftover");
        let path = d.join("sweep.arrow");
        let (_, schema) = run(1);
        let never = |_: &Path| -> Result<Checkpoint, ResumeError> { panic!("nothing to resume from") };
        // Nothing there: a new checkpoint, and --resume says it found nothing.
        drop(open_checkpoint(&path, &schema, false, false, "sweep", || panic!("not resumed"), never).unwrap());
        let checkpoint = io::checkpoint_path(&path);
        assert!(checkpoint.exists(), "a dropped checkpoint stays for --resume");
        // Left by that run: refused, naming it and the way on.
        let why = refusal(open_checkpoint(&path, &schema, false, false, "sweep", || (), never));
        assert!(why.contains(&checkpoint.display().to_string()) && why.contains("(0 rows done)") && why.contains("--resume"), "{why}");
        // --resume hands it to resume_from.
        let mut handed = None;
        let resumed = open_checkpoint(
            &path,
            &schema,
            true,
            false,
            "sweep",
            || panic!("it is there"),
            |old| {
                handed = Some(old.to_path_buf());
                Err(ResumeError::Refused("stop here".into()))
            },
        );
        assert_eq!(refusal(resumed), "stop here");
        assert_eq!(handed.as_deref(), Some(checkpoint.as_path()));
        // --force removes it and starts again.
        let c = open_checkpoint(&path, &schema, false, true, "sweep", || (), never).unwrap();
        assert_eq!(c.rows(), 0);
        // Held by a live writer (this one): not even --force takes it.
        let why = refusal(open_checkpoint(&path, &schema, false, true, "search", || (), never));
        assert!(why.contains("another rled process running this search"), "{why}");
        drop(c);
        std::fs::remove_file(&checkpoint).unwrap();
        let mut told = false;
        drop(open_checkpoint(&path, &schema, true, false, "sweep", || told = true, never).unwrap());
        assert!(told, "--resume with nothing to resume says so");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn only_a_run_of_the_same_sweep_is_resumed() {
        let d = folder("same-run");
        let old = d.join(".sweep.arrow.partial");
        let (run1, schema1) = run(1);
        let (_, schema2) = run(2);
        assert!(check_resumable(&old, &schema1, &schema1, &run1, &[]).is_ok());
        let why = refusal(check_resumable(&old, &schema2, &schema1, &run1, &[]));
        assert!(why.contains("is from a different run (it differs in seed)"), "{why}");
        let mut other = (*schema1).clone();
        other.metadata.insert("rled.objective".into(), "e_tail_max".into());
        let why = refusal(check_resumable(&old, &Arc::new(other), &schema1, &run1, &["rled.objective"]));
        assert!(why.contains("differs in rled.objective"), "{why}");
        let foreign = Arc::new(arrow_schema::Schema::new(schema1.fields().clone()));
        let why = refusal(check_resumable(&old, &foreign, &schema1, &run1, &[]));
        assert!(why.contains("is not a checkpoint of an rled run"), "{why}");
        // A checkpoint of another sweep, on disk: refused before anything is copied.
        let path = d.join("sweep.arrow");
        drop(Checkpoint::create(&path, &schema2).unwrap());
        let checkpoint = io::checkpoint_path(&path);
        let why = refusal(resume_sweep(&path, &checkpoint, &schema1, &run1, |_| panic!("no batch is taken over")));
        assert!(why.contains("differs in seed"), "{why}");
        let (c, stored) = resume_stored(&path, &checkpoint, &schema2, &run(2).0, &[]).unwrap();
        assert_eq!((c.rows(), stored.len()), (0, 0));
        let _ = std::fs::remove_dir_all(&d);
    }

    use std::sync::Arc;
}
