//! `rled report`: a results file summarized against the theory, with plots.

use super::args::ReportArgs;
use super::output::{error, line, print};
use super::UsageError;
use anyhow::Result;
use rled::montecarlo::results::ResultsFile;
use rled::output::html;
use rled::output::io::write_atomic;
use rled::output::sweep_report::{SweepReport, THEOREM_SLACK};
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
            std::fs::remove_file(&path).map_err(|e| UsageError(format!("cannot remove the stale plot {}: {e}", path.display())))?;
        }
    }
    Ok(())
}

pub fn run(a: ReportArgs) -> Result<ExitCode> {
    let results = ResultsFile::read(&a.file).map_err(|e| UsageError(e.to_string()))?;
    // As merge does: rows against the run record, values, sampled inputs.
    rled::montecarlo::checks::check_file(&a.file, &results).map_err(|e| UsageError(format!("{e}; refusing to report on it")))?;
    let mut report = SweepReport::from_results(&results);
    report.source = Some(a.file.display().to_string());
    // Beside the file: <stem>_report/report.md and its PNGs.
    let parent = a.file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let stem = a.file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sweep".into());
    let dir = parent.join(format!("{stem}_report"));
    std::fs::create_dir_all(&dir).map_err(|e| UsageError(format!("cannot create {}: {e}", dir.display())))?;
    let images = if a.no_plots { Vec::new() } else { report.plots(&dir)? };
    remove_stale_plots(&dir, &images)?;
    let md = report.markdown(&images);
    let md_path = write_atomic(&dir.join("report.md"), md.as_bytes(), true)?;
    let page = html::page(&format!("rled report: {}", a.file.display()), &md, &dir).map_err(anyhow::Error::msg)?;
    let html_path = write_atomic(&dir.join("report.html"), page.as_bytes(), true)?;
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
