//! Writing to stdout and stderr without panicking: a closed pipe
//! (`rled report f | head`) ends the program quietly with the
//! conventional status, a full device is an error with a message. A
//! command run embedded (`super::host`) keeps both for its caller.

use anyhow::{Context, Result};
use std::io::Write;

/// Writes `text` to stdout, flushed.
pub(super) fn print(text: &str) -> Result<()> {
    if super::host::keep_stdout(text) {
        return Ok(());
    }
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes()).and_then(|()| out.flush()).context("writing to standard output")
}

/// Writes one line to stdout.
pub(super) fn line(text: &str) -> Result<()> {
    print(&format!("{text}\n"))
}

/// Writes one line to stderr; a stderr that cannot be written to is ignored
/// (there is nowhere left to say so).
pub(super) fn error(text: &str) {
    if super::host::keep_message(text) {
        return;
    }
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}

/// Whether an error is a write into a closed pipe.
pub(super) fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|c| c.downcast_ref::<std::io::Error>().is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe))
}
