//! `rled simulate`: a scenario's single arm, recorded; the paper's figures.

use super::args::SimulateArgs;
use super::output::{error, line, print};
use super::rerun::{compare_with_row, rerun_tolerance, SweepRow};
use super::{usage, UsageError};
use crate::montecarlo::results::stats_metadata;
use crate::montecarlo::results::ResultsFile;
use crate::montecarlo::run_info::{Command, RunInfo, RunScenario, RUN_KEY};
use crate::montecarlo::sampling::Sampler;
use crate::montecarlo::single::simulate_single;
use crate::plant::PARAM_NAMES;
use crate::scenario::chain::ChainScenario;
use crate::scenario::Scenario;
use crate::sim::trajectory::TRAJECTORY_COLUMNS;
use crate::sim::{Outcome, Precision};
use crate::storage::io::{read_arrow_file, write_f64_table};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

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

/// Arm `arm` (under design `design`) of the sweep that wrote `path`, as a
/// single-arm scenario: the scenario text, seed, arm count, design grid,
/// step and horizon are the file's (`rled.run`), so the rerun is the row's
/// arm under the row's controller. Arms are sampled under the first design
/// and run under each (common random numbers), as the sweep does.
fn arm_of_sweep(path: &Path, arm: u64, design: Option<u64>, horizon: &super::args::Horizon) -> Result<Rerun> {
    let command =
        read_arrow_file(path).ok().and_then(|(_, _, m)| m.get(RUN_KEY).and_then(|r| RunInfo::from_json(r).ok())).map(|r| r.command);
    if command == Some(Command::Margin) {
        return usage(format!(
            "--from {}: a robustness-margin search's file; its witness arm is the _witness.toml written beside it (rled simulate that file)",
            path.display()
        ));
    }
    if command == Some(Command::Worst) {
        return usage(format!(
            "--from {}: a worst-case search's file; its worst arm is the .toml written beside it (rled simulate that file)",
            path.display()
        ));
    }
    let file = ResultsFile::read(path).map_err(|e| UsageError(format!("--from: {e}")))?;
    // Rows, values, sampled inputs and run record, as every reader checks them.
    crate::montecarlo::checks::check_file(path, &file).map_err(|e| UsageError(format!("--from: {e}")))?;
    let run = &file.run;
    if let Ok(RunScenario::Chain(s)) = run.run_scenario() {
        if design.is_some() {
            return usage(format!("--design: {} is not a design sweep", path.display()));
        }
        if horizon.box_scale.is_some() {
            return usage(format!(
                "--box-scale: {} is an n-link arm's sweep; --box-scale takes the paper's two-link arm so far",
                path.display()
            ));
        }
        let (single, row) = super::chain::arm_of_sweep(path, &file, s, arm, horizon)?;
        return Ok(Rerun::Chain(single, row));
    }
    let grid =
        match &run.design {
            Some(info) => Some(info.grid().ok_or_else(|| {
                UsageError(format!("--from {}: its design grid names a parameter this rled does not know", path.display()))
            })?),
            None => None,
        };
    let scenario = run.scenario().map_err(|e| UsageError(format!("--from {}: {e}", path.display())))?;
    // --box-scale: the same arm (its random numbers) drawn in the scaled box.
    let scenario = horizon.scaled(scenario)?;
    let scenario = scenario.with_grid(grid).map_err(|e| UsageError(format!("--from {}: {e}", path.display())))?;
    let designs = scenario.designs();
    if design.is_some() && scenario.design().is_none() {
        return usage(format!("--design: {} is not a design sweep", path.display()));
    }
    let d = design.unwrap_or(0);
    if d >= designs.len() as u64 {
        return usage(format!("--design {d}: {} has designs 0..{}", path.display(), designs.len()));
    }
    let arms = run.arms.expect("ResultsFile::read checks it");
    if arm >= arms {
        return usage(format!("--arm {arm}: the sweep of {} has arms 0..{arms}", path.display()));
    }
    let sampling =
        designs[0].sampling().cloned().ok_or_else(|| UsageError(format!("--from {}: its scenario has no [sampling]", path.display())))?;
    let chosen = &designs[d as usize];
    // Each design's own box (a design sweep's box axes), the same random numbers.
    let sampling = chosen.sampling().cloned().unwrap_or(sampling);
    let sample = Sampler::new(chosen, &sampling, run.seed.unwrap_or(sampling.seed), arms).sample(arm);
    let name = match design {
        Some(d) => format!("{}_design{d}_arm{arm}", chosen.name()),
        None => format!("{}_arm{arm}", chosen.name()),
    };
    let header = format!(
        "# Arm {arm}{} of the sweep in {}.
",
        design.map_or(String::new(), |d| format!(" under design {d}")),
        path.display()
    );
    let text = chosen.single_arm_text(&sample.arm, &name, &header).map_err(|e| UsageError(format!("--arm {arm}: {e}")))?;
    let single = Scenario::parse(&text, &format!("arm {arm} of {}", path.display()))
        .map_err(|e| UsageError(format!("--arm {arm} cannot be run alone: {e}")))?;
    let single = single.with_overrides(horizon.dt, horizon.t_end).map_err(|e| UsageError(e.to_string()))?;
    // The file's row for the arm, if it holds it: its inputs must be the
    // resampled arm's, bit for bit.
    // Not where --box-scale drew the arm in another box.
    let row = file.row_ids().iter().position(|&r| r == d * arms + arm).filter(|_| horizon.box_scale.is_none());
    let mut e_tail_max = None;
    let mut diverged = false;
    if let Some(i) = row {
        for (k, name) in PARAM_NAMES.iter().enumerate() {
            let stored = file.f64_column(&format!("p_{name}")).map(|c| c[i]);
            if stored.map(f64::to_bits) != Some(sample.arm.params.to_array()[k].to_bits()) {
                return usage(format!("--from {}: row of arm {arm} has p_{name} = {stored:?}, but the arm resamples to {}: the file was not written by this rled", path.display(), sample.arm.params.to_array()[k]));
            }
        }
        e_tail_max = file.f64_column("e_tail_max").map(|c| c[i]).filter(|v| !v.is_nan());
        diverged = file.str_column("status").is_some_and(|c| c[i] == "diverged");
    }
    if single.dt() != run.dt || single.t_end() != run.t_end {
        // Another step or horizon: another run, nothing to compare with.
        e_tail_max = None;
        diverged = false;
    }
    let tolerance = rerun_tolerance(&run.precision, &run.backend);
    let computed_by = format!("{} {} at dt = {} s, T = {} s", run.backend, run.precision, run.dt, run.t_end);
    Ok(Rerun::Paper(single, SweepRow { arm, design, e_tail_max, diverged, computed_by, tolerance }))
}

/// A sweep's arm as a single-arm scenario, with the row it reruns (one
/// per command: the size of its variants does not matter).
#[allow(clippy::large_enum_variant)]
enum Rerun {
    Paper(Scenario, SweepRow),
    Chain(ChainScenario, SweepRow),
}

pub(super) fn run(args: SimulateArgs) -> Result<ExitCode> {
    if args.save_every == Some(0) {
        return usage("--save-every must be at least 1");
    }
    if let (Some(from), Some(arm)) = (&args.from, args.arm) {
        return match arm_of_sweep(from, arm, args.design, &args.horizon)? {
            Rerun::Paper(s, row) => {
                let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("results").join(s.name()));
                Ok(simulate_one(&s, &dir, &args, Some(&row))?.0)
            }
            Rerun::Chain(s, row) => super::chain::simulate(&s, &args, Some(&row)),
        };
    }
    let scenarios = args.scenario.iter().map(|name| args.horizon.load(name)).collect::<Result<Vec<_>>>()?;
    if scenarios.len() == 1 {
        let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("results").join(scenarios[0].name()));
        return Ok(simulate_one(&scenarios[0], &dir, &args, None)?.0);
    }
    // Several: each into its folder under --out (default results/), then
    // their errors on common axes.
    let base = args.out.clone().unwrap_or_else(|| PathBuf::from("results"));
    let mut names: Vec<&str> = scenarios.iter().map(|s| s.name()).collect();
    names.sort_unstable();
    if names.windows(2).any(|w| w[0] == w[1]) {
        return usage("two of the scenarios have the same name: their folders would collide; run them one by one with --out");
    }
    let mut code = ExitCode::SUCCESS;
    let mut finished = Vec::new();
    for s in &scenarios {
        let (c, run) = simulate_one(s, &base.join(s.name()), &args, None)?;
        if c != ExitCode::SUCCESS {
            code = c;
        }
        finished.extend(run.filter(|r| r.outcome.ok().is_some()).map(|r| (s, r)));
    }
    if !args.no_plots && finished.len() > 1 {
        let path = base.join("compare_errors.png");
        let runs: Vec<(&Scenario, &crate::montecarlo::single::SingleRun)> = finished.iter().map(|(s, r)| (*s, r)).collect();
        crate::output::report::compared_error_plot(&runs, &path)?;
        line(&format!("wrote {}", path.display()))?;
    }
    Ok(code)
}

/// One scenario's run into `dir`: the trajectory, the summary (with the
/// sweep row's comparison when it reruns one), the figures. The exit code
/// and the run.
fn simulate_one(
    scenario: &Scenario,
    dir: &Path,
    args: &SimulateArgs,
    sweep_row: Option<&SweepRow>,
) -> Result<(ExitCode, Option<crate::montecarlo::single::SingleRun>)> {
    let integ = scenario.integration();
    let save_every = args.save_every.unwrap_or_else(|| (integ.steps / 4000).max(1));
    let dir = dir.to_path_buf();
    if dir.is_file() {
        return usage(format!("--out {} is a file; give a folder", dir.display()));
    }
    // The folders this run creates, removed again if it fails before
    // writing anything into them (a full disk leaves no empty folder).
    let created = dir.ancestors().take_while(|d| !d.as_os_str().is_empty() && d.symlink_metadata().is_err()).last().map(Path::to_path_buf);
    std::fs::create_dir_all(&dir).map_err(|e| super::folder_error(format!("cannot create output directory {}", dir.display()), e))?;
    let result = simulate_into(scenario, &dir, args, sweep_row, save_every);
    if let (Err(_), Some(top)) = (&result, created) {
        for d in dir.ancestors() {
            // remove_dir removes only an empty folder.
            if std::fs::remove_dir(d).is_err() || d == top {
                break;
            }
        }
    }
    result
}

/// [`simulate_one`] into the folder `dir`, which exists.
fn simulate_into(
    scenario: &Scenario,
    dir: &Path,
    args: &SimulateArgs,
    sweep_row: Option<&SweepRow>,
    save_every: u64,
) -> Result<(ExitCode, Option<crate::montecarlo::single::SingleRun>)> {
    let traj = dir.join("trajectory.arrow");
    // Looked at before it is opened: a FIFO there would block the read.
    crate::storage::io::check_new_output(&traj, true)?;
    if !ours_or_absent(&traj) {
        return usage(format!("{} exists and is not an rled trajectory: refusing to write over it; choose another --out", traj.display()));
    }

    let run = simulate_single(scenario, save_every);
    let mut info = RunInfo::new(Command::Simulate, scenario, Precision::F64, "cpu", "scalar f64");
    info.save_every = Some(save_every);
    let mut metadata = vec![(RUN_KEY.to_string(), info.to_json()), ("rled.version".to_string(), env!("CARGO_PKG_VERSION").to_string())];
    if let Outcome::Ok(stats) = &run.outcome {
        metadata.push(stats_metadata(stats));
    }
    write_f64_table(&traj, &TRAJECTORY_COLUMNS, &run.recording.columns, &metadata, true).with_context(|| "writing the trajectory")?;
    print(&crate::output::report::single_run_summary(scenario, &run))?;
    let mismatch = match sweep_row {
        Some(row) => compare_with_row(row, run.outcome.ok())?,
        None => false,
    };
    line(&format!("wrote {} ({} rows)", traj.display(), run.recording.rows()))?;
    match run.outcome {
        Outcome::Ok(_) => {
            if !args.no_plots {
                for p in crate::output::report::single_run_plots(scenario, &run, dir)? {
                    line(&format!("wrote {}", p.display()))?;
                }
            }
            Ok((ExitCode::from(if mismatch { 1 } else { 0 }), Some(run)))
        }
        Outcome::Diverged { .. } => {
            error(&format!(
                "rled: {}: the arm diverged: no figures are drawn (the trajectory up to the divergence is in trajectory.arrow)",
                scenario.name()
            ));
            Ok((ExitCode::from(1), Some(run)))
        }
    }
}
