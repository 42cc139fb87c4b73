//! `rled worst`: the worst-case search over a scenario's sampled ranges,
//! its results file, the worst arm as a scenario and the report.

use super::args::{Rerun, WorstArgs};
use super::output::{error, line, print};
use super::progress::Progress;
use super::sweep::{
    check_threads, create_parent, finish_checkpoint, nothing_to_resume, refuse_input, resume_error, worker_pool, MAX_ARM_STEPS,
    REFERENCE_RATE,
};
use super::{usage, UsageError};
use crate::backend::Runner;
use crate::montecarlo::cmaes::default_population;
use crate::montecarlo::fault::LosesBatch;
use crate::montecarlo::results::ResultsLayout;
use crate::montecarlo::resume::{check_resumable, open_checkpoint, resume_stored};
use crate::montecarlo::run_info::{ArmRange, Command, RunInfo, RUN_KEY};
use crate::montecarlo::sampling::{ArmSample, SearchSpace};
use crate::montecarlo::sweep::ArmRecord;
use crate::montecarlo::worst::{self, worst, Evaluated, Journal, Origin, WorstError, WorstSettings};
use crate::output::worst_report::{self, WorstContext};
use crate::scenario::{Sampling, Scenario};
use crate::storage::io::{self, check_new_output, write_atomic, Checkpoint};
use anyhow::Result;
use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray, UInt64Array};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use std::collections::{HashMap, VecDeque};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicU64;
use std::sync::Arc;

/// Arms per Monte Carlo batch.
const BATCH: usize = 4096;

/// The metadata a resumed search must share with the run that stored its
/// batches, besides the run itself.
pub(super) const RESUME_KEYS: &[&str] = &["rled.objective", "rled.population"];

/// The results table of every evaluated arm: the sweep's columns, then
/// `origin`, `generation`, `restart` and `objective`.
pub(super) fn results_schema(layout: &ResultsLayout, metadata: HashMap<String, String>) -> SchemaRef {
    let mut fields: Vec<Field> = layout.schema(HashMap::new()).fields().iter().map(|f| f.as_ref().clone()).collect();
    fields.push(Field::new("origin", DataType::Utf8, false));
    fields.push(Field::new("generation", DataType::UInt64, false));
    fields.push(Field::new("restart", DataType::UInt64, false));
    fields.push(Field::new("objective", DataType::Float64, true));
    Arc::new(Schema::new_with_metadata(fields, metadata))
}

/// A search's results file while it runs (its checkpoint, one batch per
/// Monte Carlo batch and per generation), and on `--resume` the batches an
/// earlier run of the search stored, replayed in order: what the journals
/// of both arm kinds keep their rows in.
pub(super) struct SearchStore {
    pub schema: SchemaRef,
    pub checkpoint: Checkpoint,
    pub stored: VecDeque<RecordBatch>,
    /// Batches replayed so far.
    pub replayed: usize,
    /// Whether the run failed, not its input: a checkpoint that could not
    /// be written (a full disk), an injected loss.
    pub run_failed: bool,
}

impl SearchStore {
    /// The checkpoint at `path`, new or (with `--resume`) the earlier run's,
    /// with the batches it stored; says so where it resumes.
    pub(super) fn open(rerun: &Rerun, path: &Path, schema: &SchemaRef, info: &RunInfo, keys: &[&str]) -> Result<SearchStore> {
        let mut stored = Vec::new();
        let checkpoint = open_checkpoint(path, schema, rerun.resume, rerun.force, "search", nothing_to_resume("search", path), |old| {
            let (checkpoint, batches) = resume_stored(path, old, schema, info, keys)?;
            stored = batches;
            Ok(checkpoint)
        })
        .map_err(resume_error)?;
        if !stored.is_empty() {
            error(&format!(
                "rled: resuming: {} rows are done already; replaying them brings the search back to where it stopped",
                checkpoint.rows()
            ));
        }
        Ok(SearchStore { schema: schema.clone(), checkpoint, stored: stored.into(), replayed: 0, run_failed: false })
    }

    /// The columns of `base` (the sweep's, of the rows), then the search's:
    /// each row's origin, generation, restart and objective.
    pub(super) fn batch(&self, base: &RecordBatch, rows: &[(Origin, u64, u32, f64)]) -> Result<RecordBatch, String> {
        self.batch_with(base, rows, Vec::new())
    }

    /// [`SearchStore::batch`], then the columns `extra` (a schema with
    /// more columns than a search's: a margin's `box_scale`).
    pub(super) fn batch_with(
        &self,
        base: &RecordBatch,
        rows: &[(Origin, u64, u32, f64)],
        extra: Vec<ArrayRef>,
    ) -> Result<RecordBatch, String> {
        let mut columns: Vec<ArrayRef> = base.columns().to_vec();
        columns.push(Arc::new(StringArray::from_iter_values(rows.iter().map(|r| r.0.name()))));
        columns.push(Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.1))));
        columns.push(Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.2 as u64))));
        columns.push(Arc::new(Float64Array::from_iter(rows.iter().map(|r| Some(r.3).filter(|v| !v.is_nan())))));
        columns.extend(extra);
        RecordBatch::try_new(self.schema.clone(), columns).map_err(|e| format!("building a results batch: {e}"))
    }

    /// The next stored batch's records, read back under `layout` (None
    /// where the earlier run stored no more): what a [`Journal`] replays.
    pub(super) fn replay(
        &self,
        layout: &ResultsLayout,
        scenario: &Scenario,
        samples: &[ArmSample],
    ) -> Result<Option<Vec<ArmRecord>>, String> {
        match self.stored.front() {
            None => Ok(None),
            Some(b) => {
                layout.records_from_batch(b, scenario, samples).map(Some).map_err(|e| self.damaged(&format!("does not read back ({e})")))
            }
        }
    }

    pub(super) fn damaged(&self, why: &str) -> String {
        format!(
            "{}: stored batch {} {why}: it is damaged or from another version of rled; pass --force to start over",
            self.checkpoint.path().display(),
            self.replayed
        )
    }

    /// Keeps `batch` in the checkpoint; where an earlier run stored this
    /// batch, holds it to the stored one instead: the search, shown the
    /// stored objectives, must have put the same arms in it and got the
    /// same rows.
    pub(super) fn keep(&mut self, batch: RecordBatch) -> Result<(), String> {
        match self.stored.pop_front() {
            Some(stored) => {
                let same = stored.num_columns() == batch.num_columns()
                    && stored.columns().iter().zip(batch.columns()).all(|(a, b)| a.to_data() == b.to_data());
                if !same {
                    return Err(self.damaged("differs from what this run computes"));
                }
                self.replayed += 1;
                Ok(())
            }
            None => self.checkpoint.write(&batch).map_err(|e| {
                self.run_failed = true;
                e.to_string()
            }),
        }
    }

    /// After a failure: the checkpoint abandoned where it holds nothing,
    /// else kept, and said where, for `--resume`. Whether the run (not its
    /// input) failed.
    pub(super) fn keep_failed(self) -> bool {
        let kept = self.checkpoint.rows();
        let at = self.checkpoint.path().to_path_buf();
        let run_failed = self.run_failed;
        if kept == 0 {
            // Nothing done worth resuming: no empty checkpoint is left behind.
            let _ = self.checkpoint.abandon(&[]);
        } else {
            drop(self.checkpoint);
            if at.exists() {
                error(&format!(
                    "rled: the {kept} rows evaluated before the failure are in {}; once the cause is fixed, the same command with --resume continues from them",
                    at.display()
                ));
            }
        }
        run_failed
    }
}

/// The paper arm's journal: its rows in the [`SearchStore`].
struct FileJournal<'a> {
    layout: &'a ResultsLayout,
    /// The sweep's columns alone.
    base: SchemaRef,
    store: SearchStore,
    /// The design being searched: its rows get it in their `design` column.
    design: u32,
}

impl Journal for FileJournal<'_> {
    fn replay(&mut self, scenario: &Scenario, samples: &[ArmSample]) -> Result<Option<Vec<ArmRecord>>, String> {
        self.store.replay(self.layout, scenario, samples)
    }

    fn commit(&mut self, rows: &[Evaluated]) -> Result<(), String> {
        let records: Vec<ArmRecord> = rows.iter().map(|r| ArmRecord { design: self.design, ..r.record }).collect();
        let base = self.layout.batch(&self.base, &records).map_err(|e| format!("building a results batch: {e}"))?;
        let search: Vec<(Origin, u64, u32, f64)> = rows.iter().map(|r| (r.origin, r.generation, r.restart, r.objective)).collect();
        let batch = self.store.batch(&base, &search)?;
        self.store.keep(batch)
    }
}

/// Rows of stored batches that were simulated (not the search's first
/// generation, which is Monte Carlo's first arms again).
pub(super) fn simulated_rows(batches: &[RecordBatch]) -> u64 {
    batches
        .iter()
        .map(|b| {
            let origin = b.column_by_name("origin").and_then(|c| c.as_any().downcast_ref::<StringArray>().cloned());
            let generation = b.column_by_name("generation").and_then(|c| c.as_any().downcast_ref::<UInt64Array>().cloned());
            match (origin, generation) {
                (Some(o), Some(g)) => (0..b.num_rows()).filter(|&i| !(o.value(i) == "search" && g.value(i) == 0)).count() as u64,
                _ => 0,
            }
        })
        .sum()
}

/// The worst arm the search found under `design`, as a scenario file at
/// `path`: read back and held to the arm and its controller before it is
/// kept (else why not).
fn worst_scenario(
    design: &crate::scenario::Scenario,
    rows: &[Evaluated],
    objective: &str,
    seed: u64,
    budget: u64,
    path: &Path,
    force: bool,
) -> Result<PathBuf, String> {
    let found = worst(rows, Origin::Search).ok_or("the search evaluated no arm")?;
    let arm = found.record.sample.arm;
    let header = format!(
        "# The worst arm `rled worst` found for {} (objective {objective} = {:e}, seed {seed}, budget {budget}):\n# rled simulate {} reruns it.\n",
        design.name(),
        found.objective,
        path.display()
    );
    let text = design.single_arm_text(&arm, &format!("{}_worst", design.name()), &header)?;
    match crate::scenario::Scenario::parse(&text, "the worst arm's scenario") {
        Ok(s) if s.single_arm() == arm && s.controller_for(&arm) == design.controller_for(&arm) => {
            write_atomic(path, text.as_bytes(), force).map_err(|e| e.to_string())
        }
        Ok(_) => Err("its scenario does not read back as the same arm and controller".to_string()),
        Err(e) => Err(format!("the arm cannot be written as a single run ({e})")),
    }
}

/// The default population is rounded up to a multiple of this: the widest
/// lane group of any CPU path (`crate::numeric::SimdPath::widths`) and a
/// multiple of every narrower one, so that no lane is padded anywhere.
pub(super) const POPULATION_MULTIPLE: usize = 16;

/// The search's first population: `--population` (at least 4), or the
/// default for the space's dimensions.
pub(super) fn population(given: Option<usize>, space: &SearchSpace) -> Result<usize> {
    Ok(match given {
        Some(p) if p < 4 => return usage(format!("--population must be at least 4, got {p}")),
        Some(p) => p,
        // A multiple of every lane group (16: AVX-512's f32 lanes), not of
        // this CPU's: the search, and so its results, must not depend on the
        // machine it runs on.
        None => default_population(space.dimensions().len(), 8, POPULATION_MULTIPLE),
    })
}

/// Refuses a search too long to finish (more than [`MAX_ARM_STEPS`]).
fn check_size(a: &WorstArgs, scenario: &Scenario) -> Result<()> {
    let integ = scenario.integration();
    let work = 2.0 * a.budget as f64 * integ.steps as f64;
    if work > MAX_ARM_STEPS {
        return usage(format!(
            "2 × {} arms × {} steps = {work:.2e} arm-steps: {:.0} years even at {REFERENCE_RATE:e} arm-steps/s; lower --budget or --t-end",
            a.budget,
            integ.steps,
            work / REFERENCE_RATE / 3.15e7
        ));
    }
    Ok(())
}

/// Where the search writes: the results file (`--out` or the default
/// name), its stem, and the worst arm's scenario per design (FILE.toml, or
/// FILE-design<d>.toml). Refused where unusable, the scenario itself, or
/// (without `--resume` or `--force`) already there; the folder is created.
fn output_paths(a: &WorstArgs, scenario: &Scenario) -> Result<(PathBuf, String, Vec<PathBuf>)> {
    let path = a.out.clone().unwrap_or_else(|| PathBuf::from("results").join(format!("{}_worst-{}.arrow", scenario.name(), a.objective)));
    if let Some(why) = crate::storage::paths::unusable_output(&path) {
        return usage(format!("--out {}: {why}", path.display()));
    }
    refuse_input(&path, &a.scenario)?;
    let designs = scenario.designs();
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "worst".into());
    // The worst arm's scenario per design: FILE.toml, or FILE-design<d>.toml.
    let scenario_paths: Vec<PathBuf> = (0..designs.len())
        .map(|d| if designs.len() == 1 { path.with_extension("toml") } else { path.with_file_name(format!("{stem}-design{d}.toml")) })
        .collect();
    // With --resume, an existing results file is looked at once the run is known.
    if !(a.rerun.resume && path.exists()) {
        for p in std::iter::once(&path).chain(&scenario_paths) {
            check_new_output(p, a.rerun.force).map_err(|e| UsageError(e.to_string()))?;
        }
    }
    create_parent(&path)?;
    Ok((path, stem, scenario_paths))
}

/// The run's description: every design's Monte Carlo budget, then the
/// search's (its first generation Monte Carlo's first arms again).
fn run_info(a: &WorstArgs, scenario: &Scenario, runner: &Runner, seed: u64) -> RunInfo {
    let mut info = RunInfo::new(Command::Worst, scenario, runner.precision(), runner.backend(), &runner.adapter());
    info.arms = Some(2 * a.budget);
    info.seed = Some(seed);
    info.method = Some("cma-es".into());
    // Every design: Monte Carlo's budget, then the search's (its first
    // generation Monte Carlo's first arms again).
    info.arm_range = Some(ArmRange { first: 0, end: scenario.designs().len() as u64 * 2 * a.budget });
    info.design = scenario.design().map(crate::montecarlo::run_info::DesignInfo::new);
    info
}

/// With `--resume`, what an earlier run left at `path`: `Some` (exit 0)
/// where it is this search complete, refused where it is not this search.
/// `None`: go on.
pub(super) fn earlier_output(path: &Path, rerun: &Rerun, schema: &SchemaRef, info: &RunInfo, keys: &[&str]) -> Result<Option<ExitCode>> {
    if !(rerun.resume && path.exists()) {
        return Ok(None);
    }
    if let Ok((theirs, _, _)) = io::read_arrow_file(path) {
        if check_resumable(path, &theirs, schema, info, keys).is_ok() {
            line(&format!("{} is complete already: nothing to resume", path.display()))?;
            return Ok(Some(ExitCode::SUCCESS));
        }
    }
    usage(format!("{} exists and is not a run of this search: choose another --out", path.display()))
}

/// The paper arm's journal, on the [`SearchStore`] of `path`.
fn open_journal<'a>(a: &WorstArgs, path: &Path, layout: &'a ResultsLayout, schema: &SchemaRef, info: &RunInfo) -> Result<FileJournal<'a>> {
    Ok(FileJournal {
        layout,
        base: layout.schema(HashMap::new()),
        store: SearchStore::open(&a.rerun, path, schema, info, RESUME_KEYS)?,
        design: 0,
    })
}

/// Every evaluated arm of every design, and each design's range of them.
type Searched = (Vec<Evaluated>, Vec<std::ops::Range<usize>>);

/// One search per design, each on the same Monte Carlo arms, with a
/// progress bar; the journal back, or a failed search as
/// [`search_failure`]'s error.
fn search_designs<'a>(
    a: &WorstArgs,
    scenario: &Scenario,
    sampling: &Sampling,
    settings: &WorstSettings,
    pool: &rayon::ThreadPool,
    runner: &mut LosesBatch<Runner>,
    mut journal: FileJournal<'a>,
) -> Result<(Searched, FileJournal<'a>)> {
    let designs = scenario.designs();
    let already = simulated_rows(journal.store.stored.make_contiguous());
    let counter = Arc::new(AtomicU64::new(0));
    let total = designs.len() as u64 * (2 * a.budget - settings.population as u64);
    let progress = Progress::start(counter.clone(), total, already, !a.quiet && std::io::stderr().is_terminal());
    // One search per design, each on the same Monte Carlo arms.
    let mut rows: Vec<Evaluated> = Vec::new();
    let mut per_design: Vec<std::ops::Range<usize>> = Vec::new();
    for (d, design) in designs.iter().enumerate() {
        journal.design = d as u32;
        // The design's own box (its box axes), else the scenario's ranges.
        let design_sampling = design.sampling().unwrap_or(sampling);
        let found = pool.install(|| worst::search(design, design_sampling, settings, runner, &mut journal, &counter));
        let found = match found {
            Ok(found) => found,
            Err(e) => {
                progress.finish();
                return Err(search_failure(journal, e));
            }
        };
        let first = rows.len();
        rows.extend(found.into_iter().map(|mut r| {
            r.record.design = d as u32;
            r
        }));
        per_design.push(first..rows.len());
    }
    progress.finish();
    Ok(((rows, per_design), journal))
}

pub(super) fn run(a: WorstArgs) -> Result<ExitCode> {
    check_threads(a.threads)?;
    a.run.gpu.clone().checked()?;
    let scenario = a.horizon.load_sweep(&a.scenario)?;
    let sampling = scenario.sampling().cloned().expect("load_sweep checks it");
    let seed = a.seed.unwrap_or(sampling.seed);
    let space = SearchSpace::new(&scenario, &sampling);
    let population = population(a.population, &space)?;
    let settings = WorstSettings { seed, budget: a.budget, objective: a.objective.clone(), population, batch: BATCH };
    worst::check::<std::convert::Infallible>(&scenario, &sampling, &settings).map_err(|e| UsageError(e.to_string()))?;
    check_size(&a, &scenario)?;
    let (path, stem, scenario_paths) = output_paths(&a, &scenario)?;

    let pool = worker_pool(a.threads)?;
    let mut runner = a.run.open(&pool, &scenario)?;
    let layout = ResultsLayout::for_scenario(&scenario);
    let precision = runner.precision();
    let info = run_info(&a, &scenario, &runner, seed);
    let metadata: Vec<(String, String)> = vec![
        (RUN_KEY.into(), info.to_json()),
        ("rled.objective".into(), a.objective.clone()),
        ("rled.population".into(), population.to_string()),
        ("rled.version".into(), env!("CARGO_PKG_VERSION").into()),
    ];
    let schema = results_schema(&layout, metadata.iter().cloned().collect());
    if let Some(code) = earlier_output(&path, &a.rerun, &schema, &info, RESUME_KEYS)? {
        return Ok(code);
    }
    let journal = open_journal(&a, &path, &layout, &schema, &info)?;
    let t0 = std::time::Instant::now();
    let ((rows, per_design), journal) = search_designs(&a, &scenario, &sampling, &settings, &pool, &mut runner, journal)?;
    let elapsed = t0.elapsed().as_secs_f64();
    if !journal.store.stored.is_empty() {
        return usage(journal.store.damaged("is beyond the end of this run"));
    }
    let written = finish_checkpoint(journal.store.checkpoint, &metadata, a.rerun.force, "evaluated")?;

    let report = Report {
        a: &a,
        scenario: &scenario,
        space: &space,
        rows: &rows,
        per_design: &per_design,
        scenario_paths: &scenario_paths,
        seed,
        population,
        precision,
    };
    report.write(&path, &stem, format!("\n{} arms in {elapsed:.1} s\nwrote {}", rows.len(), written.display()))?;
    Ok(ExitCode::SUCCESS)
}

/// A search that failed part-way: the checkpoint abandoned where it holds
/// nothing, else kept (and said where, for `--resume`); the error as the
/// run's (a backend's, a full disk's) or the user's (exit 2).
fn search_failure(journal: FileJournal, e: WorstError<crate::gpu::GpuError>) -> anyhow::Error {
    let write_failed = journal.store.keep_failed();
    match e {
        WorstError::Backend(e) => anyhow::Error::new(e).context("running the arms"),
        WorstError::Journal(why) if write_failed => anyhow::anyhow!("the search's checkpoint could not be written: {why}"),
        WorstError::Journal(why) => UsageError(why).into(),
        other => UsageError(other.to_string()).into(),
    }
}

/// What the report of a finished search needs.
struct Report<'a> {
    a: &'a WorstArgs,
    scenario: &'a Scenario,
    space: &'a SearchSpace<'a>,
    rows: &'a [Evaluated],
    per_design: &'a [std::ops::Range<usize>],
    scenario_paths: &'a [PathBuf],
    seed: u64,
    population: usize,
    precision: crate::sim::Precision,
}

impl Report<'_> {
    /// `design d: NAME = V, …` in a design sweep's scenario.
    fn design_label(&self, d: usize) -> Option<String> {
        self.scenario.design().map(|g| {
            let values: Vec<String> = g
                .params
                .iter()
                .zip(&g.designs[d])
                .map(|(p, v)| format!("{} = {}", p.name(), crate::output::sweep_report::short(*v)))
                .collect();
            format!("design {d}: {}", values.join(", "))
        })
    }

    /// The worst arm's scenario, the plot and the Markdown of design `d`,
    /// the plot drawn into `staging`; adds what was written to `wrote`.
    fn design_section(
        &self,
        d: usize,
        design: &Scenario,
        dir: &Path,
        staging: &Path,
        wrote: &mut String,
    ) -> Result<(String, Vec<PathBuf>)> {
        let (a, designs) = (self.a, self.scenario.designs());
        let rows_d = &self.rows[self.per_design[d].clone()];
        let scenario_file = worst_scenario(design, rows_d, &a.objective, self.seed, a.budget, &self.scenario_paths[d], a.rerun.force);
        if let Ok(p) = &scenario_file {
            *wrote += &format!("\nwrote {}", p.display());
        }
        let plot =
            if designs.len() == 1 { "search_vs_monte_carlo.png".to_string() } else { format!("search_vs_monte_carlo_design{d}.png") };
        let staged = if a.no_plots {
            Vec::new()
        } else {
            worst_report::plots(&rows_d.iter().map(|r| (r.origin, r.objective)).collect::<Vec<_>>(), &a.objective, &staging.join(plot))?
        };
        let images = super::report::final_names(dir, &staged);
        for p in &images {
            *wrote += &format!("\nwrote {}", p.display());
        }
        let scenario = self.scenario;
        let context = WorstContext {
            scenario: scenario.name(),
            design: self.design_label(d),
            controller: scenario.kind().name(),
            precision: self.precision.name(),
            objective: &a.objective,
            budget: a.budget,
            seed: self.seed,
            population: self.population,
            dt: scenario.dt(),
            t_end: scenario.t_end(),
            t_tail: scenario.t_tail(),
            box_theory: design.box_theory(),
            scenario_file,
        };
        Ok((worst_report::markdown(rows_d, self.space, &context, &images), staged))
    }

    /// The report into `<stem>_report/` beside the results file, drawn
    /// aside and put in place at the end, as `rled report` does (a failed
    /// report leaves the earlier one as it was); prints it, then `wrote`
    /// and every file written.
    fn write(&self, path: &Path, stem: &str, mut wrote: String) -> Result<()> {
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).join(format!("{stem}_report"));
        std::fs::create_dir_all(&dir).map_err(|e| super::folder_error(format!("cannot create {}", dir.display()), e))?;
        let staging = super::report::staging_folder(&dir)?;
        let built = (|| -> Result<(String, PathBuf, PathBuf)> {
            let mut md = String::new();
            let mut staged_all = Vec::new();
            for (d, design) in self.scenario.designs().iter().enumerate() {
                let (section, staged) = self.design_section(d, design, &dir, &staging, &mut wrote)?;
                md += &section;
                staged_all.extend(staged);
            }
            let (md_path, html_path) =
                super::report::put_in_place(&format!("rled worst: {}", path.display()), &md, &dir, &staging, &staged_all, |_| Ok(()))?;
            Ok((md, md_path, html_path))
        })();
        let _ = std::fs::remove_dir_all(&staging);
        let (md, md_path, html_path) = built?;
        print(&md)?;
        wrote += &format!("\nwrote {}\nwrote {}", md_path.display(), html_path.display());
        line(&wrote)?;
        Ok(())
    }
}
