//! `rled worst`: the worst-case search over a scenario's sampled ranges,
//! its results file, the worst arm as a scenario and the report.

use super::args::WorstArgs;
use super::output::{line, print};
use super::progress::Progress;
use super::sweep::{check_threads, same_file, MAX_ARM_STEPS, REFERENCE_RATE};
use super::{usage, UsageError};
use anyhow::{Context, Result};
use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray, UInt64Array};
use arrow_schema::{DataType, Field, Schema};
use rled::montecarlo::cmaes::default_population;
use rled::montecarlo::results::ResultsLayout;
use rled::montecarlo::run_info::{ArmRange, Command, RunInfo, RUN_KEY};
use rled::montecarlo::sampling::SearchSpace;
use rled::montecarlo::sweep::ArmRecord;
use rled::montecarlo::worst::{self, worst, Evaluated, Origin, WorstError, WorstSettings};
use rled::output::io::{check_new_output, write_atomic, ArrowFileWriter};
use rled::output::worst_report::{self, WorstContext};
use std::collections::HashMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicU64;
use std::sync::Arc;

/// Arms per Monte Carlo batch.
const BATCH: usize = 4096;

/// The results table of every evaluated arm: the sweep's columns, then
/// `origin`, `generation`, `restart` and `objective`.
fn write_results(
    path: &Path,
    layout: &ResultsLayout,
    rows: &[Evaluated],
    metadata: HashMap<String, String>,
    force: bool,
) -> Result<PathBuf> {
    let base = layout.schema(HashMap::new());
    let mut fields: Vec<Field> = base.fields().iter().map(|f| f.as_ref().clone()).collect();
    fields.push(Field::new("origin", DataType::Utf8, false));
    fields.push(Field::new("generation", DataType::UInt64, false));
    fields.push(Field::new("restart", DataType::UInt64, false));
    fields.push(Field::new("objective", DataType::Float64, true));
    let schema = Arc::new(Schema::new_with_metadata(fields, metadata));
    let mut writer = ArrowFileWriter::create(path, schema.clone(), force)?;
    for chunk in rows.chunks(BATCH) {
        let records: Vec<ArmRecord> = chunk.iter().map(|r| r.record).collect();
        let batch = layout.batch(&base, &records).context("building a results batch")?;
        let mut columns: Vec<ArrayRef> = batch.columns().to_vec();
        columns.push(Arc::new(StringArray::from_iter_values(chunk.iter().map(|r| r.origin.name()))));
        columns.push(Arc::new(UInt64Array::from_iter_values(chunk.iter().map(|r| r.generation))));
        columns.push(Arc::new(UInt64Array::from_iter_values(chunk.iter().map(|r| r.restart as u64))));
        columns.push(Arc::new(Float64Array::from_iter(chunk.iter().map(|r| Some(r.objective).filter(|v| !v.is_nan())))));
        writer.write(&RecordBatch::try_new(schema.clone(), columns).context("building a results batch")?)?;
    }
    Ok(writer.finish()?)
}

/// The worst arm the search found under `design`, as a scenario file at
/// `path`: read back and held to the arm and its controller before it is
/// kept (else why not).
fn worst_scenario(
    design: &rled::scenario::Scenario,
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
        design.name,
        found.objective,
        path.display()
    );
    let text = design.single_arm_text(&arm, &format!("{}_worst", design.name), &header)?;
    match rled::scenario::Scenario::parse(&text, "the worst arm's scenario") {
        Ok(s) if s.single_arm() == arm && s.controller_for(&arm) == design.controller_for(&arm) => {
            write_atomic(path, text.as_bytes(), force).map_err(|e| e.to_string())
        }
        Ok(_) => Err("its scenario does not read back as the same arm and controller".to_string()),
        Err(e) => Err(format!("the arm cannot be written as a single run ({e})")),
    }
}

pub fn run(a: WorstArgs) -> Result<ExitCode> {
    check_threads(a.threads)?;
    a.run.gpu.clone().checked()?;
    let scenario = a.horizon.load_sweep(&a.scenario)?;
    let sampling = scenario.sampling.clone().expect("load_sweep checks it");
    let seed = a.seed.unwrap_or(sampling.seed);
    let space = SearchSpace::new(&scenario, &sampling);
    let precision: Option<rled::sim::Precision> = a.run.precision.map(Into::into);
    let population = match a.population {
        Some(p) if p < 4 => return usage(format!("--population must be at least 4, got {p}")),
        Some(p) => p,
        None => {
            default_population(space.dimensions().len(), 8, rled::sim::group_width(precision.unwrap_or(rled::sim::Precision::F64), true))
        }
    };
    let settings = WorstSettings { seed, budget: a.budget, objective: a.objective.clone(), population, batch: BATCH };
    worst::check::<std::convert::Infallible>(&scenario, &sampling, &settings).map_err(|e| UsageError(e.to_string()))?;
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
    let path = a.out.clone().unwrap_or_else(|| PathBuf::from("results").join(format!("{}_worst-{}.arrow", scenario.name, a.objective)));
    if path.is_dir() || path.as_os_str().to_string_lossy().ends_with('/') {
        return usage(format!("--out {} is a folder; give a file name", path.display()));
    }
    if same_file(&path, Path::new(&a.scenario)) {
        return usage(format!("--out {} is the scenario file being run: refusing to write over an input", path.display()));
    }
    let designs = scenario.designs();
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "worst".into());
    // The worst arm's scenario per design: FILE.toml, or FILE-design<d>.toml.
    let scenario_paths: Vec<PathBuf> = (0..designs.len())
        .map(|d| if designs.len() == 1 { path.with_extension("toml") } else { path.with_file_name(format!("{stem}-design{d}.toml")) })
        .collect();
    for p in std::iter::once(&path).chain(&scenario_paths) {
        check_new_output(p, a.force).map_err(|e| UsageError(e.to_string()))?;
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| UsageError(format!("cannot create the folder of {}: {e}", path.display())))?;
    }

    let pool = rayon::ThreadPoolBuilder::new().num_threads(a.threads.unwrap_or(0)).build().context("starting the worker threads")?;
    let mut runner = a.run.open(&pool)?;
    let counter = Arc::new(AtomicU64::new(0));
    let total = designs.len() as u64 * (2 * a.budget - population as u64);
    let progress = Progress::start(counter.clone(), total, 0, !a.quiet && std::io::stderr().is_terminal());
    let t0 = std::time::Instant::now();
    // One search per design, each on the same Monte Carlo arms.
    let mut rows: Vec<Evaluated> = Vec::new();
    let mut per_design: Vec<std::ops::Range<usize>> = Vec::new();
    for (d, design) in designs.iter().enumerate() {
        let found = pool.install(|| worst::search(design, &sampling, &settings, &mut runner, &counter)).map_err(|e| match e {
            WorstError::Backend(e) => anyhow::Error::new(e).context("running the arms"),
            other => UsageError(other.to_string()).into(),
        })?;
        let first = rows.len();
        rows.extend(found.into_iter().map(|mut r| {
            r.record.design = d as u32;
            r
        }));
        per_design.push(first..rows.len());
    }
    progress.finish();
    let elapsed = t0.elapsed().as_secs_f64();

    let layout = ResultsLayout::for_scenario(&scenario);
    let (precision, backend, adapter) = (runner.precision(), runner.backend(), runner.adapter());
    let mut info = RunInfo::new(Command::Worst, &scenario, precision, backend, &adapter);
    info.arms = Some(2 * a.budget);
    info.seed = Some(seed);
    info.method = Some("cma-es".into());
    info.arm_range = Some(ArmRange { first: 0, end: rows.len() as u64 });
    info.design = scenario.design.as_ref().map(rled::montecarlo::run_info::DesignInfo::new);
    let mut metadata: HashMap<String, String> = HashMap::new();
    metadata.insert(RUN_KEY.into(), info.to_json());
    metadata.insert("rled.objective".into(), a.objective.clone());
    metadata.insert("rled.population".into(), population.to_string());
    metadata.insert("rled.version".into(), env!("CARGO_PKG_VERSION").into());
    let written = write_results(&path, &layout, &rows, metadata, a.force)?;

    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).join(format!("{stem}_report"));
    std::fs::create_dir_all(&dir).map_err(|e| UsageError(format!("cannot create {}: {e}", dir.display())))?;
    let mut md = String::new();
    let mut wrote = format!("\n{} arms in {elapsed:.1} s\nwrote {}", rows.len(), written.display());
    for (d, design) in designs.iter().enumerate() {
        let rows_d = &rows[per_design[d].clone()];
        let scenario_file = worst_scenario(design, rows_d, &a.objective, seed, a.budget, &scenario_paths[d], a.force);
        if let Ok(p) = &scenario_file {
            wrote += &format!("\nwrote {}", p.display());
        }
        let plot =
            if designs.len() == 1 { "search_vs_monte_carlo.png".to_string() } else { format!("search_vs_monte_carlo_design{d}.png") };
        let images = if a.no_plots { Vec::new() } else { worst_report::plots(rows_d, &a.objective, &dir.join(plot))? };
        for p in &images {
            wrote += &format!("\nwrote {}", p.display());
        }
        let label = scenario.design.as_ref().map(|g| {
            let values: Vec<String> = g
                .params
                .iter()
                .zip(&g.designs[d])
                .map(|(p, v)| format!("{} = {}", p.name(), rled::output::sweep_report::short(*v)))
                .collect();
            format!("design {d}: {}", values.join(", "))
        });
        let context = WorstContext {
            scenario: &scenario.name,
            design: label,
            controller: scenario.kind().name(),
            precision: precision.name(),
            objective: &a.objective,
            budget: a.budget,
            seed,
            population,
            dt: scenario.dt,
            t_end: scenario.t_end,
            t_tail: scenario.t_tail,
            box_theory: design.box_theory(),
            scenario_file,
        };
        md += &worst_report::markdown(rows_d, &space, &context, &images);
    }
    let md_path = write_atomic(&dir.join("report.md"), md.as_bytes(), true)?;
    print(&md)?;
    wrote += &format!("\nwrote {}", md_path.display());
    line(&wrote)?;
    Ok(ExitCode::SUCCESS)
}
