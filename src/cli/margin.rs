//! `rled margin`: the robustness margin of a scenario's design against a
//! spec (docs/margin.md): its results file (every evaluated arm, with its
//! box scale), the witness arm as a scenario and the report.

use super::args::MarginArgs;
use super::output::{error, line, print};
use super::sweep::{check_threads, create_parent, finish_checkpoint, refuse_input, worker_pool, MAX_ARM_STEPS, REFERENCE_RATE};
use super::worst::{earlier_output, population, results_schema, SearchStore};
use super::{usage, UsageError};
use crate::montecarlo::margin::{self, LevelJournal, Margin, MarginError, MarginSettings, Spec};
use crate::montecarlo::results::ResultsLayout;
use crate::montecarlo::run_info::{ArmRange, Command, RunInfo, RUN_KEY};
use crate::montecarlo::sampling::{ArmSample, SearchSpace};
use crate::montecarlo::sweep::ArmRecord;
use crate::montecarlo::worst::{Evaluated, Journal, Origin, WorstError, WorstSettings};
use crate::output::margin_report::{self, MarginContext};
use crate::scenario::Scenario;
use crate::storage::io::{check_new_output, write_atomic};
use anyhow::Result;
use arrow_array::{ArrayRef, Float64Array};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicU64;
use std::sync::Arc;

/// Arms per Monte Carlo batch.
const BATCH: usize = 4096;

/// The metadata a resumed margin search must share with the run that
/// stored its batches, besides the run itself.
const RESUME_KEYS: &[&str] = &["rled.spec", "rled.population", "rled.tolerance", "rled.min_scale", "rled.max_scale"];

/// The journal of a margin search: each level's rows, with its box scale,
/// in the [`SearchStore`].
struct MarginJournal<'a> {
    layout: &'a ResultsLayout,
    base: SchemaRef,
    store: SearchStore,
    scale: f64,
    /// Prints a line per level (not with --quiet).
    quiet: bool,
}

impl Journal for MarginJournal<'_> {
    fn replay(&mut self, scenario: &Scenario, samples: &[ArmSample]) -> Result<Option<Vec<ArmRecord>>, String> {
        self.store.replay(self.layout, scenario, samples)
    }

    fn commit(&mut self, rows: &[Evaluated]) -> Result<(), String> {
        let records: Vec<ArmRecord> = rows.iter().map(|r| r.record).collect();
        let base = self.layout.batch(&self.base, &records).map_err(|e| format!("building a results batch: {e}"))?;
        let search: Vec<(Origin, u64, u32, f64)> = rows.iter().map(|r| (r.origin, r.generation, r.restart, r.objective)).collect();
        let scale: ArrayRef = Arc::new(Float64Array::from(vec![self.scale; rows.len()]));
        let batch = self.store.batch_with(&base, &search, vec![scale])?;
        self.store.keep(batch)
    }
}

impl LevelJournal for MarginJournal<'_> {
    fn set_scale(&mut self, scale: f64) {
        self.scale = scale;
        if !self.quiet {
            error(&format!("rled margin: box scale s = {scale}"));
        }
    }
}

/// The search's schema: `rled worst`'s, then `box_scale`.
fn margin_schema(layout: &ResultsLayout, metadata: HashMap<String, String>) -> SchemaRef {
    let worst = results_schema(layout, metadata.clone());
    let mut fields: Vec<Field> = worst.fields().iter().map(|f| f.as_ref().clone()).collect();
    fields.push(Field::new("box_scale", DataType::Float64, false));
    Arc::new(Schema::new_with_metadata(fields, metadata))
}

/// The results file (`--out`, or `results/<name>_margin-<hash of the
/// spec>.arrow`), its stem and the witness's scenario beside it; refused
/// where unusable, the scenario itself, or (without --resume or --force)
/// already there.
fn output_paths(a: &MarginArgs, scenario: &Scenario, spec: &Spec) -> Result<(PathBuf, String, PathBuf)> {
    let default = || {
        let h = spec.text().bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
        PathBuf::from("results").join(format!("{}_margin-{:08x}.arrow", scenario.name(), h as u32))
    };
    let path = a.out.clone().unwrap_or_else(default);
    if let Some(why) = crate::storage::paths::unusable_output(&path) {
        return usage(format!("--out {}: {why}", path.display()));
    }
    refuse_input(&path, &a.scenario)?;
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "margin".into());
    let witness = path.with_file_name(format!("{stem}_witness.toml"));
    if !(a.rerun.resume && path.exists()) {
        for p in [&path, &witness] {
            check_new_output(p, a.rerun.force).map_err(|e| UsageError(e.to_string()))?;
        }
    }
    create_parent(&path)?;
    Ok((path, stem, witness))
}

/// The flags a margin search takes, checked before anything runs.
fn check_flags(a: &MarginArgs) -> Result<()> {
    check_threads(a.threads)?;
    a.run.gpu.clone().checked()?;
    if !(a.tolerance.is_finite() && a.tolerance > 0.0 && a.tolerance < 1.0) {
        return usage(format!("--tolerance must lie in (0, 1), got {}", a.tolerance));
    }
    if !(a.min_scale.is_finite() && a.min_scale > 0.0) {
        return usage(format!("--min-scale must be a positive number, got {}", a.min_scale));
    }
    if !(a.max_scale.is_finite() && a.max_scale >= a.min_scale) {
        return usage(format!("--max-scale must be a number of at least --min-scale = {}, got {}", a.min_scale, a.max_scale));
    }
    Ok(())
}

pub(super) fn run(a: MarginArgs) -> Result<ExitCode> {
    check_flags(&a)?;
    let scenario = a.horizon.load_sweep(&a.scenario)?;
    if scenario.design().is_some() {
        return usage(format!(
            "scenario {} is a design sweep ([design]): a margin is one design's; run it on a scenario without [design], one design at a time",
            scenario.name()
        ));
    }
    let layout = ResultsLayout::for_scenario(&scenario);
    let robust = scenario.kind() == crate::scenario::ControllerKind::Robust;
    let spec = Spec::parse(&a.spec, &layout, robust).map_err(UsageError)?;
    let sampling = scenario.sampling().cloned().expect("load_sweep checks it");
    let seed = a.seed.unwrap_or(sampling.seed);
    let space = SearchSpace::new(&scenario, &sampling);
    if space.dimensions().is_empty() {
        return usage(format!("scenario {}: its [sampling] ranges vary nothing: there is no box to scale", scenario.name()));
    }
    let population = population(a.population, &space)?;
    if a.budget < 2 * population as u64 {
        return usage(format!("--budget {} is less than two generations of {population}: give at least {}", a.budget, 2 * population));
    }
    let work = 2.0 * a.budget as f64 * scenario.integration().steps as f64;
    if work > MAX_ARM_STEPS {
        return usage(format!(
            "each box scale takes 2 × {} arms × {} steps = {work:.2e} arm-steps: {:.0} years even at {REFERENCE_RATE:e} arm-steps/s; lower --budget or --t-end",
            a.budget,
            scenario.integration().steps,
            work / REFERENCE_RATE / 3.15e7
        ));
    }
    let (path, stem, witness_path) = output_paths(&a, &scenario, &spec)?;

    let pool = worker_pool(a.threads)?;
    let mut runner = a.run.open(&pool, &scenario)?;
    let mut info = RunInfo::new(Command::Margin, &scenario, runner.precision(), runner.backend(), &runner.adapter());
    info.arms = Some(2 * a.budget);
    info.seed = Some(seed);
    info.method = Some("cma-es".into());
    info.arm_range = Some(ArmRange { first: 0, end: 2 * a.budget });
    let metadata: Vec<(String, String)> = vec![
        (RUN_KEY.into(), info.to_json()),
        ("rled.spec".into(), spec.text()),
        ("rled.population".into(), population.to_string()),
        ("rled.tolerance".into(), a.tolerance.to_string()),
        ("rled.min_scale".into(), a.min_scale.to_string()),
        ("rled.max_scale".into(), a.max_scale.to_string()),
        ("rled.version".into(), env!("CARGO_PKG_VERSION").into()),
    ];
    let schema = margin_schema(&layout, metadata.iter().cloned().collect());
    if let Some(code) = earlier_output(&path, &a.rerun, &schema, &info, RESUME_KEYS)? {
        return Ok(code);
    }
    let store = SearchStore::open(&a.rerun, &path, &schema, &info, RESUME_KEYS)?;
    let mut journal = MarginJournal { layout: &layout, base: layout.schema(HashMap::new()), store, scale: 1.0, quiet: a.quiet };
    let settings = MarginSettings {
        search: WorstSettings { seed, budget: a.budget, objective: "violation".into(), population, batch: BATCH },
        tolerance: a.tolerance,
        min_scale: a.min_scale,
        max_scale: a.max_scale,
    };
    let t0 = std::time::Instant::now();
    let counter = AtomicU64::new(0);
    let found = pool.install(|| margin::search(&scenario, &spec, &settings, &mut runner, &mut journal, &counter));
    let found = match found {
        Ok(found) => found,
        Err(e) => return Err(failure(journal, e)),
    };
    let elapsed = t0.elapsed().as_secs_f64();
    if !journal.store.stored.is_empty() {
        return usage(journal.store.damaged("is beyond the end of this run"));
    }
    let mut footer = metadata.clone();
    footer.push(("rled.margin".into(), margin_record(&found)));
    let written = finish_checkpoint(journal.store.checkpoint, &footer, a.rerun.force, "evaluated")?;

    let (witness, witness_rerun) = match found.upper {
        Some((scale, level)) => {
            let (file, rerun) = write_witness(&scenario, &found, scale, level, &spec, &witness_path, a.rerun.force);
            (Some(file), rerun)
        }
        None => (None, None),
    };
    let crossings = spec.conditions.iter().map(|c| margin::theory_crossing(&scenario, c, found.max_scale.0)).collect();
    let context = MarginContext {
        scenario: scenario.name(),
        controller: scenario.kind().name(),
        backend: &runner.adapter(),
        precision: runner.precision().name(),
        seed,
        budget: a.budget,
        population,
        tolerance: a.tolerance,
        dt: scenario.dt(),
        t_end: scenario.t_end(),
        witness,
        witness_rerun,
        crossings,
    };
    let mut wrote =
        format!("\n{}\n{} arms in {elapsed:.1} s\nwrote {}", margin_report::margin_line(&found), found.rows.len(), written.display());
    if let Some(Ok(p)) = &context.witness {
        wrote += &format!("\nwrote {}", p.display());
    }
    write_report(&a, &path, &stem, &found, &spec, &context, wrote)?;
    Ok(ExitCode::SUCCESS)
}

/// The bracket as the file's `rled.margin` record.
fn margin_record(m: &Margin) -> String {
    let levels: Vec<serde_json::Value> = m
        .levels
        .iter()
        .map(|l| serde_json::json!({"scale": l.scale, "arms": l.monte_carlo + l.searched, "failing": l.failing, "worst_violation": l.worst_violation, "worst_values": l.worst_values}))
        .collect();
    serde_json::json!({"lower": m.lower, "upper": m.upper.map(|u| u.0), "max_scale": m.max_scale.0, "levels": levels}).to_string()
}

/// The witness (the worst arm at the upper bound) as a scenario file at
/// `path`, read back and held to the arm and its controller before it is
/// kept, and its violation rerun alone on the CPU in f64.
fn write_witness(
    base: &Scenario,
    m: &Margin,
    scale: f64,
    level: usize,
    spec: &Spec,
    path: &Path,
    force: bool,
) -> (Result<PathBuf, String>, Option<f64>) {
    let found = &m.rows[m.levels[level].worst_row];
    let arm = found.record.sample.arm;
    let built = (|| -> Result<(String, Scenario), String> {
        let scaled = base.with_box_scale(scale).map_err(|e| e.to_string())?;
        let header = format!(
            "# An arm that fails `{}` in the box of {} scaled by s = {scale}: the upper bound of `rled margin`'s bracket\n# (arm {} of the search, violation {:e}). `rled simulate {}` reruns it.\n",
            spec.text(),
            base.name(),
            found.record.sample.index,
            found.objective,
            path.display()
        );
        let text = scaled.single_arm_text(&arm, &format!("{}_margin_witness", base.name()), &header)?;
        match Scenario::parse(&text, "the witness's scenario") {
            Ok(s) if s.single_arm() == arm && s.controller_for(&arm) == scaled.controller_for(&arm) => Ok((text, s)),
            Ok(_) => Err("its scenario does not read back as the same arm and controller".into()),
            Err(e) => Err(format!("the arm cannot be written as a single run ({e})")),
        }
    })();
    match built {
        Ok((text, single)) => {
            let written = write_atomic(path, text.as_bytes(), force).map_err(|e| e.to_string());
            let sample = ArmSample { index: found.record.sample.index, arm, in_box: single.design_box().contains(&arm.params) };
            let integ = single.integration();
            let rerun = crate::montecarlo::sweep::run_arms(
                &single,
                &integ,
                crate::sim::Precision::F64,
                crate::numeric::SimdPath::Scalar,
                &[sample],
            );
            let layout = ResultsLayout::for_scenario(&single);
            (written, rerun.first().map(|r| spec.violation(&layout, r)))
        }
        Err(why) => (Err(why), None),
    }
}

/// A search that failed part-way: as `rled worst`'s.
fn failure(journal: MarginJournal, e: MarginError<crate::gpu::GpuError>) -> anyhow::Error {
    let write_failed = journal.store.keep_failed();
    match e {
        MarginError::Search(WorstError::Backend(e)) => anyhow::Error::new(e).context("running the arms"),
        MarginError::Search(WorstError::Journal(why)) if write_failed => {
            anyhow::anyhow!("the search's checkpoint could not be written: {why}")
        }
        MarginError::Search(WorstError::Journal(why)) => UsageError(why).into(),
        other => UsageError(other.to_string()).into(),
    }
}

/// The report into `<stem>_report/` beside the results file, drawn aside
/// and put in place at the end (as `rled worst`'s); prints it, then
/// `wrote` and every file written.
fn write_report(a: &MarginArgs, path: &Path, stem: &str, m: &Margin, spec: &Spec, c: &MarginContext, mut wrote: String) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).join(format!("{stem}_report"));
    std::fs::create_dir_all(&dir).map_err(|e| super::folder_error(format!("cannot create {}", dir.display()), e))?;
    let staging = super::report::staging_folder(&dir)?;
    let built = (|| -> Result<(String, PathBuf, PathBuf)> {
        let staged = if a.no_plots { Vec::new() } else { margin_report::plot(m, spec, &staging.join("margin.png"))? };
        let images = super::report::final_names(&dir, &staged);
        for p in &images {
            wrote += &format!("\nwrote {}", p.display());
        }
        let md = margin_report::markdown(m, spec, c, &images);
        let (md_path, html_path) =
            super::report::put_in_place(&format!("rled margin: {}", path.display()), &md, &dir, &staging, &staged, |_| Ok(()))?;
        Ok((md, md_path, html_path))
    })();
    let _ = std::fs::remove_dir_all(&staging);
    let (md, md_path, html_path) = built?;
    print(&md)?;
    wrote += &format!("\nwrote {}\nwrote {}", md_path.display(), html_path.display());
    line(&wrote)?;
    Ok(())
}
