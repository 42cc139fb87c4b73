//! The library as a program that drives rled uses it, through its public
//! API alone (nothing from `rled::internals`): a scenario loaded, its arms
//! swept on the CPU, a results file the command line wrote read back,
//! verified and turned into the sweep report. If a step needed an item
//! the crate root does not export, this would not compile.

mod common;

use common::{ok, root, run, tmpdir};
use rled::{run_sweep, verify, ArmRecord, CpuRunner, Outcome, Precision, ResultsFile, Scenario, Shard, SweepReport, SweepSettings};
use std::sync::atomic::AtomicU64;

#[test]
fn a_sweep_runs_and_reports_through_the_public_api() {
    let scenario = Scenario::load(&root().join("scenarios/mc_robust_box50.toml")).unwrap_or_else(|e| panic!("{e}"));
    let scenario = scenario.with_overrides(None, Some(0.2)).unwrap_or_else(|e| panic!("{e}"));
    let sampling = scenario.sampling().expect("a sweep scenario").clone();
    let settings = SweepSettings { arms: 24, seed: 3, shard: Shard::WHOLE, precision: Precision::F64, batch_size: 8, done: 0, designs: 1 };
    let mut runner = CpuRunner::new(Precision::F64);
    let mut records: Vec<ArmRecord> = Vec::new();
    run_sweep::<_, std::convert::Infallible>(
        std::slice::from_ref(&scenario),
        &sampling,
        &settings,
        &mut runner,
        &AtomicU64::new(0),
        |batch| {
            records.extend_from_slice(batch);
            Ok(())
        },
    )
    .unwrap();
    assert_eq!(records.iter().map(|r| r.sample.index).collect::<Vec<_>>(), (0..24).collect::<Vec<_>>());
    assert!(records.iter().all(|r| matches!(r.outcome, Outcome::Ok(_))), "an arm diverged in 0.2 s");
    // Every arm of the robust law carries its Theorem 3.1 prediction.
    assert!(records.iter().all(|r| r.theory.is_some()));

    // The same arms through the command line: the file holds the same rows.
    let dir = tmpdir("library_api");
    let out = dir.join("sweep.arrow");
    let o =
        run(&["sweep", "scenarios/mc_robust_box50.toml", "--arms", "24", "--seed", "3", "--t-end", "0.2", "--out", out.to_str().unwrap()]);
    ok(&o);
    verify(&out).unwrap_or_else(|e| panic!("{e}"));
    let file = ResultsFile::read(&out).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(file.rows(), 24);
    let e_tail = file.f64_column("e_tail_max").expect("the e_tail_max column");
    for (row, record) in records.iter().enumerate() {
        let mine = record.stats().expect("not diverged").e_tail_max;
        assert_eq!(e_tail[row].to_bits(), mine.to_bits(), "row {row}: the file's e_tail_max is not the library's");
    }
    let report = SweepReport::from_results(&file).unwrap_or_else(|e| panic!("{e}"));
    let text = report.markdown(&[]);
    assert!(text.starts_with("# Sweep report: mc_robust_box50"), "{}", &text[..text.len().min(200)]);
}
