//! `rled merge`: the files of one sweep into one (`crate::montecarlo::merge`).

use super::args::MergeArgs;
use super::output::{error, line};
use super::usage;
use crate::montecarlo::merge::{merge, MergeError};
use crate::storage::io::IoError;
use anyhow::Result;
use std::process::ExitCode;

pub(super) fn run(a: MergeArgs) -> Result<ExitCode> {
    let merged = match merge(&a.inputs, &a.out, a.allow_incomplete, a.force) {
        Ok(m) => m,
        Err(MergeError::Refused(msg)) => return usage(msg),
        // Writing the output failed (a full disk, a failing fsync or
        // rename): a runtime failure, exit 1. Its errors name the output;
        // those of reading name an input, which is bad input.
        Err(MergeError::Io(e @ IoError::Io { .. })) if matches!(&e, IoError::Io { path, .. } if *path == a.out.display().to_string()) => {
            return Err(e.into())
        }
        Err(MergeError::Io(e)) => return usage(e.to_string()),
    };
    line(&format!("merged {} files ({} arms) into {}", merged.files, merged.rows, merged.path.display()))?;
    if !merged.missing.is_empty() {
        let missing: u64 = merged.missing.iter().map(|r| r.len()).sum();
        error(&format!(
            "rled: warning: {missing} arms of the sweep are missing ({} ranges): the merged file says so in its `rled.incomplete` metadata, and `rled report` shows it",
            merged.missing.len()
        ));
    }
    Ok(ExitCode::SUCCESS)
}
