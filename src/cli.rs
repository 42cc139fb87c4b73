//! Command-line interface: flags become validated settings here, once.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use rled::integration::Outcome;
use rled::io::write_f64_table;
use rled::scenario::Scenario;
use rled::trajectory::{simulate_single, TRAJECTORY_COLUMNS};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// An error in what the user gave us (flags, scenario): exit status 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// rled — how robust is a tracking controller for a rigid-link
/// electrically-driven robot arm over its whole uncertainty box?
#[derive(Parser, Debug)]
#[command(name = "rled", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Simulate a scenario's single arm; write trajectory.arrow, plots and a summary.
    Simulate(SimulateArgs),
    /// Monte Carlo sweep: sampled arms, one row of statistics per arm in an Arrow file.
    Sweep(SweepArgs),
    /// Merge shard files of one sweep into one file.
    Merge(MergeArgs),
    /// Summarize a sweep results file against the theory: report.md and plots beside it.
    Report(ReportArgs),
    /// List the GPU adapters wgpu finds: name, backend, type, driver, f64 support, limits.
    Adapters,
    /// Run the same arms on CPU f64, CPU f32, GPU f32 and GPU f64 and compare every statistic.
    Validate(ValidateArgs),
    /// Measure arm-steps per second of every backend, the machine's FMA peak and memory; print Markdown.
    Bench(BenchArgs),
}

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Largest arm count measured (of 10^2, 10^3, 10^4, 10^5).
    #[arg(long, default_value_t = 100_000)]
    pub max_arms: u64,
    /// RK4 steps per measured run.
    #[arg(long, default_value_t = 200)]
    pub steps: u64,
    /// Runs per measurement (the median is reported, with min and max).
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Skip the GPU backends.
    #[arg(long)]
    pub no_gpu: bool,
    /// Skip the peak-memory measurement of a 10^6-arm sweep.
    #[arg(long)]
    pub no_memory: bool,
    /// GPU adapter name substring.
    #[arg(long, value_name = "SUBSTRING")]
    pub adapter: Option<String>,
}

/// Overrides of the scenario's integration settings, shared by the commands.
#[derive(clap::Args, Debug)]
struct Horizon {
    /// Override the horizon T [s].
    #[arg(long)]
    t_end: Option<f64>,
    /// Override the integration step dt [s].
    #[arg(long)]
    dt: Option<f64>,
}

impl Horizon {
    /// Loads the scenario (file or built-in name) and applies the overrides.
    fn load(&self, scenario: &str) -> Result<Scenario> {
        check_positive("--dt", self.dt)?;
        check_positive("--t-end", self.t_end)?;
        load_scenario(scenario)?.with_overrides(self.dt, self.t_end).map_err(|e| UsageError(e.to_string()).into())
    }

    /// [`Horizon::load`] for a command that samples arms: the scenario must
    /// have a [sampling] table.
    fn load_sweep(&self, scenario: &str) -> Result<Scenario> {
        let scenario = self.load(scenario)?;
        if scenario.sampling.is_none() {
            return Err(UsageError(format!(
                "scenario {} has no [sampling] table: a sweep needs one (see docs/scenarios.md)",
                scenario.name
            ))
            .into());
        }
        Ok(scenario)
    }
}

/// How the GPU backend is chosen and driven, shared by sweep and validate.
#[derive(clap::Args, Debug)]
struct GpuOptions {
    /// Pick the GPU adapter whose name contains this (case-insensitive); see `rled adapters`.
    #[arg(long, value_name = "SUBSTRING")]
    adapter: Option<String>,
    /// RK4 steps per GPU dispatch (bounds how long one dispatch runs).
    #[arg(long, default_value_t = 2000)]
    steps_per_dispatch: u32,
}

impl GpuOptions {
    fn checked(self) -> Result<GpuOptions> {
        if self.steps_per_dispatch == 0 {
            return Err(UsageError("--steps-per-dispatch must be at least 1".into()).into());
        }
        Ok(self)
    }
}

#[derive(clap::Args, Debug)]
struct ValidateArgs {
    /// Scenario file with a [sampling] table, or a built-in name.
    #[arg(default_value = "mc_robust_box50")]
    scenario: String,
    /// Number of arms (the first N of the sweep).
    #[arg(long, default_value_t = 64)]
    arms: u64,
    /// Seed [default: the scenario's].
    #[arg(long)]
    seed: Option<u64>,
    #[command(flatten)]
    horizon: Horizon,
    #[command(flatten)]
    gpu: GpuOptions,
}

#[derive(clap::Args, Debug)]
struct SweepArgs {
    /// Scenario file with a [sampling] table, or a built-in name.
    #[arg(default_value = "mc_robust_box50")]
    scenario: String,
    /// Number of arms [default: the scenario's; for `corners`, every vertex].
    #[arg(long)]
    arms: Option<u64>,
    /// Seed of the counter-based generator [default: the scenario's].
    #[arg(long)]
    seed: Option<u64>,
    #[command(flatten)]
    horizon: Horizon,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Compute only shard K of N (0 ≤ K < N): a contiguous block of arm indices.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Output file [default: results/<scenario name>.arrow].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Floating-point precision [default: f64 on the CPU, f32 on the GPU].
    #[arg(long, value_parser = ["f64", "f32"])]
    precision: Option<String>,
    /// Where the arms run: the CPU reference (rayon), the WGSL kernel on a GPU
    /// adapter, or auto (a hardware GPU if one is found, else the CPU).
    #[arg(long, default_value = "cpu", value_parser = ["cpu", "gpu", "auto"])]
    backend: String,
    #[command(flatten)]
    gpu: GpuOptions,
    /// Rerun K arms (spread over the sweep) at dt/2 and report the change; 0 turns it off.
    #[arg(long, value_name = "K", default_value_t = 8)]
    check_dt: u64,
    /// Arms held in memory per batch [default: 4096 on the CPU, up to 262144 on the GPU].
    #[arg(long)]
    batch_size: Option<usize>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(clap::Args, Debug)]
struct MergeArgs {
    /// Output file.
    out: PathBuf,
    /// Shard files of one sweep.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
}

#[derive(clap::Args, Debug)]
struct ReportArgs {
    /// A sweep results file.
    file: PathBuf,
    /// Do not draw the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

#[derive(clap::Args, Debug)]
struct SimulateArgs {
    /// Scenario file, or the name of a built-in scenario (paper_fig1, paper_fig2, ...).
    #[arg(default_value = "paper_fig2")]
    scenario: String,
    /// Output directory [default: results/<scenario name>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Save every K-th step [default: so that the run has about 4000 rows].
    #[arg(long, value_name = "K")]
    save_every: Option<u64>,
    #[command(flatten)]
    horizon: Horizon,
    /// Do not draw the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

/// Built-in scenarios, compiled into the binary.
pub const BUILTIN_SCENARIOS: [(&str, &str); 4] = [
    ("paper_fig1", include_str!("../scenarios/paper_fig1.toml")),
    ("paper_fig2", include_str!("../scenarios/paper_fig2.toml")),
    ("mc_robust_box50", include_str!("../scenarios/mc_robust_box50.toml")),
    ("mc_corrective_box50", include_str!("../scenarios/mc_corrective_box50.toml")),
];

/// A path to a scenario file, or a built-in scenario's name.
fn load_scenario(arg: &str) -> Result<Scenario> {
    let path = Path::new(arg);
    let result = if path.exists() {
        Scenario::load(path)
    } else if let Some((name, text)) = BUILTIN_SCENARIOS.iter().find(|(n, _)| *n == arg) {
        Scenario::parse(text, &format!("built-in scenario {name}"))
    } else {
        let names: Vec<&str> = BUILTIN_SCENARIOS.iter().map(|(n, _)| *n).collect();
        return Err(UsageError(format!("{arg}: no such scenario file, and not a built-in scenario ({})", names.join(", "))).into());
    };
    result.map_err(|e| UsageError(e.to_string()).into())
}

pub fn run() -> Result<ExitCode> {
    install_interrupt_handler();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return Ok(ExitCode::from(if e.use_stderr() { 2 } else { 0 }));
        }
    };
    match cli.command {
        Command::Simulate(args) => simulate(args),
        Command::Sweep(args) => crate::sweep_cmd::sweep(args_to_sweep(args)?),
        Command::Merge(args) => crate::sweep_cmd::merge(&args.out, &args.inputs),
        Command::Report(args) => crate::sweep_cmd::report(&args.file, !args.no_plots),
        Command::Adapters => crate::sweep_cmd::adapters(),
        Command::Bench(a) => {
            if a.steps == 0 || a.repeats == 0 || a.max_arms < 100 {
                return Err(UsageError("--steps and --repeats must be at least 1, --max-arms at least 100".into()).into());
            }
            let scenarios = [load_scenario("mc_robust_box50")?, load_scenario("mc_corrective_box50")?];
            crate::bench_cmd::bench(&a, &scenarios)
        }
        Command::Validate(a) => {
            if a.arms == 0 {
                return Err(UsageError("--arms must be at least 1".into()).into());
            }
            let gpu = a.gpu.checked()?;
            let scenario = a.horizon.load_sweep(&a.scenario)?;
            crate::sweep_cmd::validate(&scenario, a.arms, a.seed, gpu.adapter.as_deref(), gpu.steps_per_dispatch)
        }
    }
}

fn check_positive(flag: &str, v: Option<f64>) -> Result<()> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => Err(UsageError(format!("{flag} must be a positive number, got {x}")).into()),
        _ => Ok(()),
    }
}

fn simulate(args: SimulateArgs) -> Result<ExitCode> {
    let scenario = args.horizon.load(&args.scenario)?;
    if args.save_every == Some(0) {
        return Err(UsageError("--save-every must be at least 1".into()).into());
    }
    let integ = scenario.integration();
    let save_every = args.save_every.unwrap_or_else(|| (integ.steps / 4000).max(1));
    let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("results").join(&scenario.name));
    std::fs::create_dir_all(&dir).map_err(|e| UsageError(format!("cannot create output directory {}: {e}", dir.display())))?;

    let run = simulate_single(&scenario, save_every);
    let metadata = vec![
        ("rled.version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
        ("rled.scenario".to_string(), scenario.source_text.clone()),
        (
            "rled.run".to_string(),
            serde_json::json!({
                "command": "simulate",
                "scenario": scenario.name,
                "controller": scenario.kind.name(),
                "backend": "cpu",
                "precision": "f64",
                "dt": scenario.dt,
                "t_end": scenario.t_end,
                "t_tail": scenario.t_tail,
                "save_every": save_every,
                "version": env!("CARGO_PKG_VERSION"),
            })
            .to_string(),
        ),
    ];
    let traj = dir.join("trajectory.arrow");
    write_f64_table(&traj, &TRAJECTORY_COLUMNS, &run.recording.columns, &metadata).with_context(|| "writing the trajectory")?;
    print!("{}", rled::report::single_run_summary(&scenario, &run));
    println!("wrote {} ({} rows)", traj.display(), run.recording.rows());
    if !args.no_plots {
        for p in rled::report::single_run_plots(&scenario, &run, &dir)? {
            println!("wrote {}", p.display());
        }
    }
    Ok(match run.outcome {
        Outcome::Ok(_) => ExitCode::SUCCESS,
        Outcome::Diverged { .. } => ExitCode::from(1),
    })
}

fn parse_shard(text: &str) -> Result<rled::sweep::Shard> {
    let bad = || UsageError(format!("--shard must be K/N with 0 ≤ K < N, got {text}"));
    let (k, n) = text.split_once('/').ok_or_else(bad)?;
    let (index, count): (u64, u64) = (k.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if count == 0 || index >= count {
        return Err(bad().into());
    }
    Ok(rled::sweep::Shard { index, count })
}

fn args_to_sweep(a: SweepArgs) -> Result<crate::sweep_cmd::SweepRequest> {
    if a.arms == Some(0) {
        return Err(UsageError("--arms must be at least 1".into()).into());
    }
    if a.threads == Some(0) {
        return Err(UsageError("--threads must be at least 1".into()).into());
    }
    let gpu = a.gpu.checked()?;
    if a.batch_size == Some(0) {
        return Err(UsageError("--batch-size must be at least 1".into()).into());
    }
    let shard = a.shard.as_deref().map(parse_shard).transpose()?;
    let scenario = a.horizon.load_sweep(&a.scenario)?;
    Ok(crate::sweep_cmd::SweepRequest {
        scenario,
        arms: a.arms,
        seed: a.seed,
        threads: a.threads,
        shard,
        out: a.out,
        backend: match a.backend.as_str() {
            "gpu" => crate::sweep_cmd::BackendChoice::Gpu,
            "auto" => crate::sweep_cmd::BackendChoice::Auto,
            _ => crate::sweep_cmd::BackendChoice::Cpu,
        },
        adapter: gpu.adapter,
        precision: parse_precision(a.precision.as_deref()),
        check_dt: a.check_dt,
        batch_size: a.batch_size,
        steps_per_dispatch: gpu.steps_per_dispatch,
        quiet: a.quiet,
    })
}

/// Ctrl-C (or SIGTERM): remove files still being written, exit 130.
fn install_interrupt_handler() {
    let _ = ctrlc::set_handler(|| {
        rled::io::remove_partial_files();
        eprintln!("\nrled: interrupted; partial output removed");
        std::process::exit(130);
    });
}

fn parse_precision(p: Option<&str>) -> Option<rled::sweep::Precision> {
    p.map(|p| if p == "f32" { rled::sweep::Precision::F32 } else { rled::sweep::Precision::F64 })
}
