//! `rled report`: a results file summarized against the theory, with plots.

use super::args::ReportArgs;
use super::output::{error, line, print};
use super::{usage, UsageError};
use crate::montecarlo::results::ResultsFile;
use crate::output::html;
use crate::output::sweep_report::{SweepReport, THEOREM_SLACK};
use crate::storage::io::{move_into_place, temporary_path, AtomicFile, IoError};
use anyhow::{Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Plots an earlier report left in `dir` that this one did not draw (a
/// design sweep with fewer axes, `--no-plots`): they would describe other
/// data beside this report.
fn remove_stale_plots(dir: &Path, drawn: &[PathBuf]) -> Result<()> {
    let entries = std::fs::read_dir(dir).map_err(|e| UsageError(format!("cannot read {}: {e}", dir.display())))?;
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if SweepReport::is_plot_name(&name) && !drawn.contains(&path) {
            // A failure of the run (exit 1), not of its input.
            std::fs::remove_file(&path).with_context(|| format!("cannot remove the stale plot {}", path.display()))?;
        }
    }
    Ok(())
}

/// The report (its text, where its text and page went, its plots) into
/// `dir`, by way of `staging`.
fn write_report(a: &ReportArgs, report: &SweepReport, dir: &Path, staging: &Path) -> Result<(String, PathBuf, PathBuf, Vec<PathBuf>)> {
    let staged = if a.no_plots { Vec::new() } else { report.plots(staging)? };
    let images = final_names(dir, &staged);
    let md = report.markdown(&images);
    let (md_path, html_path) =
        put_in_place(&format!("rled report: {}", a.file.display()), &md, dir, staging, &staged, |images| remove_stale_plots(dir, images))?;
    Ok((md, md_path, html_path, images))
}

/// Where plots drawn into a staging folder go in `dir`.
pub(super) fn final_names(dir: &Path, staged: &[PathBuf]) -> Vec<PathBuf> {
    staged.iter().map(|p| dir.join(p.file_name().unwrap_or_default())).collect()
}

/// A report's text `md` (`report.md`), its page (`report.html`, which
/// embeds the plots `staged` in `staging`) and its plots into `dir`: the
/// text and page are written and made durable aside, and only then is
/// anything renamed into place (the plots, then `before_commit`, then the
/// text and page), so that a report that fails leaves the earlier one as
/// it was rather than new plots beside old text.
pub(super) fn put_in_place(
    title: &str,
    md: &str,
    dir: &Path,
    staging: &Path,
    staged: &[PathBuf],
    before_commit: impl FnOnce(&[PathBuf]) -> Result<()>,
) -> Result<(PathBuf, PathBuf)> {
    let page = html::page(title, md, staging).map_err(anyhow::Error::msg)?;
    let mut md_file = AtomicFile::create(&dir.join("report.md"), true)?;
    let mut html_file = AtomicFile::create(&dir.join("report.html"), true)?;
    for (f, text) in [(&mut md_file, md), (&mut html_file, page.as_str())] {
        f.write_all(text.as_bytes()).map_err(|e| IoError::io(f.path(), e))?;
        f.sync()?;
    }
    let images = final_names(dir, staged);
    for (from, to) in staged.iter().zip(&images) {
        move_into_place(from, to, true)?;
    }
    before_commit(&images)?;
    Ok((md_file.commit()?, html_file.commit()?))
}

/// A folder beside the report's files for its plots while they are drawn
/// (`.plots.tmp-PID`, removed by the next run if this one is killed).
pub(super) fn staging_folder(dir: &Path) -> Result<PathBuf> {
    let staging = temporary_path(&dir.join("plots"));
    std::fs::create_dir_all(&staging).map_err(|e| super::folder_error(format!("cannot create {}", staging.display()), e))?;
    Ok(staging)
}

pub(super) fn run(a: ReportArgs) -> Result<ExitCode> {
    let results = ResultsFile::read(&a.file).map_err(|e| UsageError(e.to_string()))?;
    // A search's file is not a sample of the box: its report is the one
    // the search wrote.
    let search = match results.run.command {
        crate::montecarlo::run_info::Command::Worst => Some("a worst-case search's file (`rled worst`)"),
        crate::montecarlo::run_info::Command::Margin => Some("a robustness-margin search's file (`rled margin`)"),
        _ => None,
    };
    if let Some(what) = search {
        return usage(format!(
            "{} is {what}: its rows are the search's, not a sample of the box; its report is the one the search wrote, in <stem>_report/ beside it",
            a.file.display()
        ));
    }
    // As merge does: rows against the run record, values, sampled inputs.
    crate::montecarlo::checks::check_file(&a.file, &results).map_err(|e| UsageError(format!("{e}; refusing to report on it")))?;
    let mut report = SweepReport::from_results(&results).map_err(|e| UsageError(format!("{}: {e}", a.file.display())))?;
    report.source = Some(a.file.display().to_string());
    if let Some(t) = &a.target {
        report.set_target(t).map_err(UsageError)?;
    }
    // Beside the file unless --out says where: <stem>_report/report.md and its PNGs.
    let parent = a.file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let stem = a.file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sweep".into());
    let dir = a.out.clone().unwrap_or_else(|| parent.join(format!("{stem}_report")));
    if dir.exists() && !dir.is_dir() {
        return usage(format!("--out {} exists and is not a folder", dir.display()));
    }
    std::fs::create_dir_all(&dir).map_err(|e| super::folder_error(format!("cannot create {}", dir.display()), e))?;
    // Everything is written and made durable aside first, the plots in a
    // folder of their own, and put in place only then: a report that fails
    // leaves the earlier one as it was, not new plots beside old text.
    let staging = staging_folder(&dir)?;
    let written = write_report(&a, &report, &dir, &staging);
    let _ = std::fs::remove_dir_all(&staging);
    let (md, md_path, html_path, images) = written?;
    print(&md)?;
    let mut wrote = format!("\nwrote {}\nwrote {}", md_path.display(), html_path.display());
    for p in &images {
        wrote += &format!("\nwrote {}", p.display());
    }
    line(&wrote)?;
    if report.checks_the_theorem() && report.violations() > 0 {
        error(&format!(
            "rled: THEOREM 3.1 VIOLATED on {} arms: the bounding condition (47) held from t_hyp to the end, yet V or ‖r(t)‖ left its bound by more than {THEOREM_SLACK:e}. This is a defect of the implementation or an integration error, never a result.",
            report.violations()
        ));
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
