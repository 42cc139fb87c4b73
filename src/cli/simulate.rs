//! `rled simulate`: a scenario's single arm, recorded; the paper's figures.

use super::args::SimulateArgs;
use super::output::{error, line, print};
use super::{usage, UsageError};
use anyhow::{Context, Result};
use rled::montecarlo::run_info::{Command, RunInfo, RUN_KEY};
use rled::montecarlo::single::simulate_single;
use rled::output::io::{read_arrow_file, write_f64_table};
use rled::sim::trajectory::TRAJECTORY_COLUMNS;
use rled::sim::{Outcome, Precision};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The trajectory's metadata key holding the run's statistics (JSON).
pub const STATS_KEY: &str = "rled.stats";

/// Whether `path` may be written: absent, or an earlier `rled simulate`'s
/// trajectory (which a new run replaces); anything else is not ours.
fn ours_or_absent(path: &Path) -> bool {
    if path.symlink_metadata().is_err() {
        return true;
    }
    read_arrow_file(path)
        .ok()
        .and_then(|(_, _, m)| m.get(RUN_KEY).and_then(|r| RunInfo::from_json(r).ok()))
        .is_some_and(|r| r.command == Command::Simulate)
}

pub fn run(args: SimulateArgs) -> Result<ExitCode> {
    let scenario = args.horizon.load(&args.scenario)?;
    if args.save_every == Some(0) {
        return usage("--save-every must be at least 1");
    }
    let integ = scenario.integration();
    let save_every = args.save_every.unwrap_or_else(|| (integ.steps / 4000).max(1));
    let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("results").join(&scenario.name));
    if dir.is_file() {
        return usage(format!("--out {} is a file; give a folder", dir.display()));
    }
    std::fs::create_dir_all(&dir).map_err(|e| UsageError(format!("cannot create output directory {}: {e}", dir.display())))?;
    let traj = dir.join("trajectory.arrow");
    if !ours_or_absent(&traj) {
        return usage(format!("{} exists and is not an rled trajectory: refusing to write over it; choose another --out", traj.display()));
    }

    let run = simulate_single(&scenario, save_every);
    let mut info = RunInfo::new(Command::Simulate, &scenario, Precision::F64, "cpu", "scalar f64");
    info.save_every = Some(save_every);
    let mut metadata = vec![(RUN_KEY.to_string(), info.to_json()), ("rled.version".to_string(), env!("CARGO_PKG_VERSION").to_string())];
    if let Outcome::Ok(stats) = &run.outcome {
        // The run's statistics, as a sweep row would hold them (null where
        // they do not exist), at full precision.
        let values: serde_json::Map<String, serde_json::Value> = rled::sim::STATISTICS
            .iter()
            .zip(stats.to_array())
            .map(|(s, v)| {
                (s.column.to_string(), serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, serde_json::Value::Number))
            })
            .collect();
        metadata.push((STATS_KEY.to_string(), serde_json::Value::Object(values).to_string()));
    }
    write_f64_table(&traj, &TRAJECTORY_COLUMNS, &run.recording.columns, &metadata, true).with_context(|| "writing the trajectory")?;
    print(&rled::output::report::single_run_summary(&scenario, &run))?;
    line(&format!("wrote {} ({} rows)", traj.display(), run.recording.rows()))?;
    match run.outcome {
        Outcome::Ok(_) => {
            if !args.no_plots {
                for p in rled::output::report::single_run_plots(&scenario, &run, &dir)? {
                    line(&format!("wrote {}", p.display()))?;
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Outcome::Diverged { .. } => {
            error("rled: the arm diverged: no figures are drawn (the trajectory up to the divergence is in trajectory.arrow)");
            Ok(ExitCode::from(1))
        }
    }
}
