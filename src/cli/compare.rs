//! `rled compare`: sweep results files side by side (`crate::output::compare`),
//! written as `report.md` and `report.html` like `rled report`'s.

use super::args::CompareArgs;
use super::output::{line, print};
use super::report::{put_in_place, staging_folder};
use super::{usage, UsageError};
use crate::montecarlo::results::ResultsFile;
use crate::montecarlo::run_info::Command as RunCommand;
use crate::output::compare::{Comparison, Sweep};
use anyhow::Result;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// A file read and checked as `rled report` checks it, or a message
/// naming it and what is wrong with it.
fn read(path: &Path) -> Result<ResultsFile> {
    let file = ResultsFile::read(path).map_err(|e| UsageError(e.to_string()))?;
    if file.run.command != RunCommand::Sweep {
        let what = match file.run.command {
            RunCommand::Worst => "a worst-case search's file (`rled worst`)",
            RunCommand::Margin => "a robustness-margin search's file (`rled margin`)",
            RunCommand::Simulate => "a single run's trajectory (`rled simulate`)",
            RunCommand::Sweep => "",
        };
        return usage(format!("{}: is {what}, not a sweep's results file; `rled compare` compares sweeps", path.display()));
    }
    crate::montecarlo::checks::check_file(path, &file).map_err(|e| UsageError(format!("{e}; refusing to compare it")))?;
    Ok(file)
}

/// The folder the comparison goes to: `--out`, or `<stem>_compare` beside the first file.
fn out_dir(a: &CompareArgs) -> PathBuf {
    if let Some(dir) = &a.out {
        return dir.clone();
    }
    let first = &a.files[0];
    let parent = first.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let stem = first.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sweep".into());
    parent.join(format!("{stem}_compare"))
}

pub(super) fn run(a: CompareArgs) -> Result<ExitCode> {
    if a.files.len() < 2 {
        return usage(format!("rled compare needs at least two sweep results files, got {}", a.files.len()));
    }
    let files = a.files.iter().map(|p| read(p)).collect::<Result<Vec<_>>>()?;
    let sweeps: Vec<Sweep> = a.files.iter().zip(&files).map(|(p, file)| Sweep { path: p.display().to_string(), file }).collect();
    let comparison = Comparison::new(&sweeps).map_err(UsageError)?;
    let md = comparison.markdown();
    let dir = out_dir(&a);
    std::fs::create_dir_all(&dir).map_err(|e| super::folder_error(format!("cannot create {}", dir.display()), e))?;
    // As `rled report`: written and made durable aside, then renamed into
    // place, so that a failure leaves an earlier comparison as it was.
    let staging = staging_folder(&dir)?;
    let names: Vec<String> = a.files.iter().map(|p| p.display().to_string()).collect();
    let written = put_in_place(&format!("rled compare: {}", names.join(" ")), &md, &dir, &staging, &[], |_| Ok(()));
    let _ = std::fs::remove_dir_all(&staging);
    let (md_path, html_path) = written?;
    print(&md)?;
    line(&format!("\nwrote {}\nwrote {}", md_path.display(), html_path.display()))?;
    Ok(ExitCode::SUCCESS)
}
