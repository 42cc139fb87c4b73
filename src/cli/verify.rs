//! `rled verify FILE…`: every checksum, row and sampled input of files rled
//! wrote (`crate::montecarlo::checks::verify`), for a user who copied them
//! off a cluster. Exit 0 when every file is intact, 2 when any is damaged.

use super::args::VerifyArgs;
use super::output::{error, line};
use anyhow::Result;
use std::process::ExitCode;

pub(super) fn run(a: VerifyArgs) -> Result<ExitCode> {
    let mut damaged = 0;
    for path in &a.files {
        match crate::montecarlo::checks::verify(path) {
            Ok(ok) => line(&ok)?,
            Err(e) => {
                damaged += 1;
                line(&format!("DAMAGED {e}"))?;
            }
        }
    }
    if damaged > 0 {
        error(&format!("rled: {damaged} of {} files are damaged", a.files.len()));
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}
