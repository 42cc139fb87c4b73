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
    /// Override the integration step dt [s].
    #[arg(long)]
    dt: Option<f64>,
    /// Override the horizon T [s].
    #[arg(long)]
    t_end: Option<f64>,
    /// Do not draw the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

/// Built-in scenarios, compiled into the binary.
pub const BUILTIN_SCENARIOS: [(&str, &str); 2] =
    [("paper_fig1", include_str!("../scenarios/paper_fig1.toml")), ("paper_fig2", include_str!("../scenarios/paper_fig2.toml"))];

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
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return Ok(ExitCode::from(if e.use_stderr() { 2 } else { 0 }));
        }
    };
    match cli.command {
        Command::Simulate(args) => simulate(args),
    }
}

fn check_positive(flag: &str, v: Option<f64>) -> Result<()> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => Err(UsageError(format!("{flag} must be a positive number, got {x}")).into()),
        _ => Ok(()),
    }
}

fn simulate(args: SimulateArgs) -> Result<ExitCode> {
    check_positive("--dt", args.dt)?;
    check_positive("--t-end", args.t_end)?;
    let scenario = load_scenario(&args.scenario)?.with_overrides(args.dt, args.t_end).map_err(|e| UsageError(e.to_string()))?;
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
