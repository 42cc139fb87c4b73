//! `rled worst` on an n-link arm's scenario: Monte Carlo and CMA-ES at the
//! same budget on the CPU's f64 lanes, each batch kept in the results
//! file's checkpoint as it is evaluated, so that `--resume` continues an
//! interrupted search to the rows of one run (docs/worst.md); the worst
//! arm as a scenario beside it, and the report.

use super::args::WorstArgs;
use super::output::{line, print};
use super::progress::Progress;
use super::sweep::{create_parent, finish_checkpoint, refuse_input, worker_pool};
use super::worst::{earlier_output, simulated_rows, SearchStore};
use super::{usage, UsageError};
use crate::backend::cpu_adapter;
use crate::montecarlo::chain::{chain_results_batch, chain_results_schema, ChainRecord, ChainSample};
use crate::montecarlo::chain_worst::{chain_objective_names, chain_search, chain_worst, ChainEvaluated, ChainJournal, ChainSpace};
use crate::montecarlo::cmaes::default_population;
use crate::montecarlo::results::outcomes_of_batch;
use crate::montecarlo::run_info::{ArmRange, Command, RunInfo, RUN_KEY};
use crate::montecarlo::worst::{Origin, WorstSettings};
use crate::numeric::SimdPath;
use crate::output::chain_report::chain_worst_markdown;
use crate::output::worst_report::{self, WorstContext};
use crate::scenario::chain::ChainScenario;
use crate::storage::io::check_new_output;
use anyhow::Result;
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicU64;
use std::sync::Arc;
use std::time::Instant;

/// Arms per Monte Carlo batch of a search of arms of `steps` steps: about
/// [`super::chain::BATCH_ARM_STEPS`] arm-steps, as a sweep's batch, but of
/// the arm alone (not of the machine's threads), so that a search resumed
/// elsewhere replays the same batches.
fn search_batch(steps: u64) -> usize {
    ((super::chain::BATCH_ARM_STEPS / steps.max(1) as f64) as usize).clamp(64, 4096)
}

/// The results table of every evaluated arm: the n-link sweep's columns,
/// then `origin`, `generation`, `restart` and `objective`.
fn results_schema(s: &ChainScenario, metadata: &[(String, String)]) -> SchemaRef {
    let mut fields: Vec<Field> = chain_results_schema(s, &[]).fields().iter().map(|f| f.as_ref().clone()).collect();
    fields.push(Field::new("origin", DataType::Utf8, false));
    fields.push(Field::new("generation", DataType::UInt64, false));
    fields.push(Field::new("restart", DataType::UInt64, false));
    fields.push(Field::new("objective", DataType::Float64, true));
    Arc::new(Schema::new_with_metadata(fields, metadata.iter().cloned().collect()))
}

/// The n-link search's journal: its rows in the [`SearchStore`].
struct FileJournal<'a> {
    scenario: &'a ChainScenario,
    /// The sweep's columns alone.
    base: SchemaRef,
    store: SearchStore,
    /// Batches kept or replayed so far, and the one `RLED_FAULT=batch@N`
    /// loses.
    committed: usize,
    lost: Option<usize>,
}

impl ChainJournal for FileJournal<'_> {
    /// The stored batch's outcomes for `samples`, each arm's theorem
    /// recomputed from its sample; [`Self::commit`] then holds the rows
    /// they make to the stored ones.
    fn replay(&mut self, samples: &[ChainSample]) -> Result<Option<Vec<ChainRecord>>, String> {
        let Some(stored) = self.store.stored.front() else { return Ok(None) };
        if stored.num_rows() != samples.len() {
            return Err(self.store.damaged(&format!("holds {} rows where this run has {}", stored.num_rows(), samples.len())));
        }
        let outcomes = outcomes_of_batch(stored).map_err(|e| self.store.damaged(&format!("does not read back ({e})")))?;
        let s = self.scenario;
        Ok(Some(
            samples
                .iter()
                .zip(outcomes)
                .map(|(sample, outcome)| ChainRecord {
                    sample: sample.clone(),
                    outcome,
                    theorem: s.theorem(&sample.spec, s.initial_x_norm(&sample.arm)),
                })
                .collect(),
        ))
    }

    fn commit(&mut self, rows: &[ChainEvaluated]) -> Result<(), String> {
        let records: Vec<ChainRecord> = rows.iter().map(|r| r.record.clone()).collect();
        let base = chain_results_batch(&self.base, self.scenario, &records).map_err(|e| format!("building a results batch: {e}"))?;
        let search: Vec<(Origin, u64, u32, f64)> = rows.iter().map(|r| (r.origin, r.generation, r.restart, r.objective)).collect();
        let batch = self.store.batch(&base, &search)?;
        let number = self.committed;
        self.committed += 1;
        if self.store.stored.is_empty() && self.lost == Some(number) {
            self.store.run_failed = true;
            return Err(format!("batch {number} ({} arms) failed: the backend was lost (injected by RLED_FAULT)", rows.len()));
        }
        self.store.keep(batch)
    }
}

/// A search that failed part-way ([`SearchStore::keep_failed`]); the error
/// as the run's (a lost batch, a full disk) or the input's (exit 2).
fn search_failure(journal: FileJournal, why: String) -> anyhow::Error {
    if journal.store.keep_failed() {
        anyhow::anyhow!("the search failed: {why}")
    } else {
        UsageError(why).into()
    }
}

/// The search's first population: `--population` (at least 4), or the
/// default for the space's dimensions.
fn population(a: &WorstArgs, space: &ChainSpace) -> Result<usize> {
    Ok(match a.population {
        Some(p) if p < 4 => return usage(format!("--population must be at least 4, got {p}")),
        Some(p) => p,
        None => default_population(space.dimensions().len(), 8, super::worst::POPULATION_MULTIPLE),
    })
}

/// `rled worst` on an n-link scenario (the module's doc).
pub(super) fn worst(s: &ChainScenario, a: &WorstArgs) -> Result<ExitCode> {
    let Some(sampling) = s.sampling() else {
        return usage(format!("scenario {} has no [sampling] table: a search needs its ranges (see docs/scenarios.md)", s.name()));
    };
    super::chain::refuse_gpu_and_f32(s, &a.run)?;
    super::sweep::check_threads(a.threads)?;
    let objectives = chain_objective_names();
    if !objectives.contains(&a.objective) {
        return usage(format!("unknown objective {:?}; expected one of: {}", a.objective, objectives.join(", ")));
    }
    let space = ChainSpace::new(s, sampling);
    if space.dimensions().is_empty() {
        return usage("the scenario's [sampling] ranges vary nothing: there is nothing to search");
    }
    let population = population(a, &space)?;
    if a.budget < 2 * population as u64 {
        return usage(format!(
            "a budget of {} arms is less than two generations of {population}: give --budget at least {}",
            a.budget,
            2 * population
        ));
    }
    let steps = s.integration().steps;
    if 2.0 * a.budget as f64 * steps as f64 > super::sweep::MAX_ARM_STEPS {
        return usage(format!("2 × {} arms × {steps} steps: too long to finish; lower --budget or --t-end", a.budget));
    }
    let seed = a.seed.unwrap_or(sampling.seed);
    let path = a.out.clone().unwrap_or_else(|| PathBuf::from("results").join(format!("{}_worst-{}.arrow", s.name(), a.objective)));
    if let Some(why) = crate::storage::paths::unusable_output(&path) {
        return usage(format!("--out {}: {why}", path.display()));
    }
    refuse_input(&path, &a.scenario)?;
    let scenario_path = path.with_extension("toml");
    // With --resume, an existing results file is looked at once the run is known.
    if !(a.rerun.resume && path.exists()) {
        for p in [&path, &scenario_path] {
            check_new_output(p, a.rerun.force).map_err(|e| UsageError(e.to_string()))?;
        }
    }
    create_parent(&path)?;

    let simd = SimdPath::current();
    let mut run = RunInfo::for_chain(Command::Worst, s, &cpu_adapter(simd));
    run.arms = Some(2 * a.budget);
    run.seed = Some(seed);
    run.method = Some("cma-es".into());
    run.arm_range = Some(ArmRange { first: 0, end: 2 * a.budget });
    let metadata: Vec<(String, String)> = vec![
        (RUN_KEY.into(), run.to_json()),
        ("rled.objective".into(), a.objective.clone()),
        ("rled.population".into(), population.to_string()),
        ("rled.version".into(), run.version.clone()),
    ];
    let schema = results_schema(s, &metadata);
    if let Some(code) = earlier_output(&path, &a.rerun, &schema, &run, super::worst::RESUME_KEYS)? {
        return Ok(code);
    }
    let mut store = SearchStore::open(&a.rerun, &path, &schema, &run, super::worst::RESUME_KEYS)?;
    let already = simulated_rows(store.stored.make_contiguous());
    let mut journal =
        FileJournal { scenario: s, base: chain_results_schema(s, &[]), store, committed: 0, lost: crate::montecarlo::fault::lost_batch() };

    let pool = worker_pool(a.threads)?;
    let settings = WorstSettings { seed, budget: a.budget, objective: a.objective.clone(), population, batch: search_batch(steps) };
    let counter = Arc::new(AtomicU64::new(0));
    let total = 2 * a.budget - population as u64;
    let progress = Progress::start(counter.clone(), total, already, !a.quiet && std::io::stderr().is_terminal());
    let t0 = Instant::now();
    let searched = pool.install(|| chain_search(s, sampling, &settings, simd, &mut journal, &counter));
    progress.finish();
    let rows = match searched {
        Ok(rows) => rows,
        Err(why) => return Err(search_failure(journal, why)),
    };
    let elapsed = t0.elapsed().as_secs_f64();
    if !journal.store.stored.is_empty() {
        return usage(journal.store.damaged("is beyond the end of this run"));
    }
    let written = finish_checkpoint(journal.store.checkpoint, &metadata, a.rerun.force, "evaluated")?;
    let scenario_file = worst_scenario(s, &rows, a, seed, &scenario_path);
    report(
        s,
        a,
        &rows,
        &space,
        &path,
        &scenario_file,
        seed,
        population,
        format!("\n{} arms in {elapsed:.1} s (CPU f64 on {} lanes)\nwrote {}", rows.len(), simd.name(), written.display()),
    )?;
    Ok(ExitCode::SUCCESS)
}

/// The worst arm the search found, as a scenario file at `path`: read back
/// and held to the arm and its controller before it is kept (else why not).
fn worst_scenario(s: &ChainScenario, rows: &[ChainEvaluated], a: &WorstArgs, seed: u64, path: &Path) -> Result<PathBuf, String> {
    let found = chain_worst(rows, Origin::Search).ok_or("the search evaluated no arm")?;
    let x = &found.record.sample;
    let header = format!(
        "# The worst arm `rled worst` found for {} (objective {} = {:e}, seed {seed}, budget {}):\n# rled simulate {} reruns it.\n",
        s.name(),
        a.objective,
        found.objective,
        a.budget,
        path.display()
    );
    let n = s.joints();
    let text = s.single_arm_text(
        &x.values,
        &x.arm.disturbance,
        &x.arm.e0.0[..n],
        &x.arm.edot0.0[..n],
        x.arm.stream,
        &format!("{}_worst", s.name()),
        &header,
    )?;
    match ChainScenario::parse_recorded(&text, "the worst arm's scenario", s.arm_files()) {
        Ok(back) if back.single_arm().1 == x.arm && back.controller_for(&x.arm) == s.controller_for(&x.arm) => {
            crate::storage::io::write_atomic(path, text.as_bytes(), a.rerun.force).map_err(|e| e.to_string())
        }
        Ok(_) => Err("its scenario does not read back as the same arm and controller".to_string()),
        Err(e) => Err(format!("the arm cannot be written as a single run ({e})")),
    }
}

/// The report into `<stem>_report/` beside the results file at `path`,
/// drawn aside and put in place at the end; prints it, then `wrote` and
/// every file written.
#[allow(clippy::too_many_arguments)]
fn report(
    s: &ChainScenario,
    a: &WorstArgs,
    rows: &[ChainEvaluated],
    space: &ChainSpace,
    path: &Path,
    scenario_file: &Result<PathBuf, String>,
    seed: u64,
    population: usize,
    mut wrote: String,
) -> Result<()> {
    let stem = path.file_stem().map(|x| x.to_string_lossy().into_owned()).unwrap_or_else(|| "worst".into());
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).join(format!("{stem}_report"));
    std::fs::create_dir_all(&dir).map_err(|e| super::folder_error(format!("cannot create {}", dir.display()), e))?;
    let staging = super::report::staging_folder(&dir)?;
    if let Ok(p) = scenario_file {
        wrote += &format!("\nwrote {}", p.display());
    }
    let context = WorstContext {
        scenario: s.name(),
        design: None,
        controller: s.kind().name(),
        precision: "f64",
        objective: &a.objective,
        budget: a.budget,
        seed,
        population,
        dt: s.dt(),
        t_end: s.t_end(),
        t_tail: s.t_tail(),
        box_theory: s.box_theory(),
        scenario_file: scenario_file.clone(),
    };
    let built = (|| -> Result<(String, PathBuf, PathBuf, Vec<PathBuf>)> {
        let curve: Vec<(Origin, f64)> = rows.iter().map(|r| (r.origin, r.objective)).collect();
        let staged =
            if a.no_plots { Vec::new() } else { worst_report::plots(&curve, &a.objective, &staging.join("search_vs_monte_carlo.png"))? };
        let images = super::report::final_names(&dir, &staged);
        let md = chain_worst_markdown(rows, space, &context, &images);
        let title = format!("rled worst: {}", path.display());
        let (md_path, html_path) = super::report::put_in_place(&title, &md, &dir, &staging, &staged, |_| Ok(()))?;
        Ok((md, md_path, html_path, images))
    })();
    let _ = std::fs::remove_dir_all(&staging);
    let (md, md_path, html_path, images) = built?;
    print(&md)?;
    for p in &images {
        wrote += &format!("\nwrote {}", p.display());
    }
    wrote += &format!("\nwrote {}\nwrote {}", md_path.display(), html_path.display());
    line(&wrote)?;
    Ok(())
}
