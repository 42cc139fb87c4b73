//! The command line: a thin shell over the library. Flags become validated
//! settings here, once; each command has its module; errors print with
//! their cause chain. Exit status: 0 success, 1 a failed run (a diverged
//! arm, a theorem violation, a validation beyond tolerance, an I/O error),
//! 2 bad input (flags, scenario, files), 3 a sweep whose file is written
//! but whose step-size check failed, 128 + N when killed by signal N
//! (130 Ctrl-C, 143 SIGTERM, 141 a closed output pipe).

// The doc comments of the flags are clap's --help text, written for a
// terminal: `[s]` is a unit and `<out>` a placeholder there, not a link or
// an HTML tag.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

mod adapters;
mod args;
mod arm;
mod bench;
mod chain;
mod chain_worst;
mod compare;
pub mod embedded;
mod host;
mod margin;
mod merge;
mod output;
mod progress;
mod report;
mod rerun;
mod scenarios;
mod signals;
mod simulate;
mod slurm;
mod sweep;
mod validate;
mod verify;
mod worst;

use anyhow::{Context, Result};
use args::{Cli, Command};
use clap::Parser;
use std::process::ExitCode;

/// An error in what the user gave us (flags, scenario, input files): exit status 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// No GPU adapter matches what the run asks for: bad input on the command
/// line (exit status 2, as a [`UsageError`]), but the machine's rather than
/// the user's text, which a host program tells apart (Python raises
/// `RuntimeError` for it, `ValueError` for a [`UsageError`]).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct NoAdapterError(pub String);

impl NoAdapterError {
    /// The error a failure to open the GPU is: [`NoAdapterError`] where no
    /// adapter matched, a [`UsageError`] otherwise (an adapter without
    /// f64, an arm beyond its limits).
    pub(crate) fn or_usage(e: crate::gpu::GpuError) -> anyhow::Error {
        match e {
            crate::gpu::GpuError::NoAdapter { .. } => NoAdapterError(e.to_string()).into(),
            e => UsageError(e.to_string()).into(),
        }
    }
}

/// A folder that could not be created, as the error it is: the user's
/// (exit 2) where the path cannot be a folder or is not theirs to write,
/// the run's (exit 1) where the file system failed (a full disk, a quota,
/// an I/O error).
pub fn folder_error(message: String, e: std::io::Error) -> anyhow::Error {
    use std::io::ErrorKind as K;
    match e.kind() {
        K::AlreadyExists
        | K::NotADirectory
        | K::PermissionDenied
        | K::ReadOnlyFilesystem
        | K::InvalidInput
        | K::InvalidFilename
        | K::NotFound => UsageError(format!("{message}: {e}")).into(),
        _ => anyhow::Error::new(e).context(message),
    }
}

/// Shorthand for a [`UsageError`].
pub fn usage<T>(msg: impl Into<String>) -> Result<T> {
    Err(UsageError(msg.into()).into())
}

/// The `rled` program: parses the flags, runs the command, prints its
/// errors with their causes and returns the exit status the module docs
/// list.
pub fn main() -> ExitCode {
    // SAFETY: first thing in main, while the process has one thread.
    unsafe { crate::gpu::quiet_vulkan_loader() };
    signals::install();
    let code = match run() {
        Ok(code) => code,
        Err(err) if output::is_broken_pipe(&err) => {
            // The reader went away (`rled report f | head`): stop quietly,
            // as a program killed by SIGPIPE would.
            signals::cleanup_quietly();
            ExitCode::from(141)
        }
        Err(err) => {
            output::error(&format!("rled: error: {err}"));
            for cause in err.chain().skip(1) {
                output::error(&format!("  caused by: {cause}"));
            }
            ExitCode::from(if is_bad_input(&err) { 2 } else { 1 })
        }
    };
    code
}

/// Whether an error is the user's input (exit 2) rather than a failure of
/// the run (exit 1): a [`UsageError`], or an output refused as it stands (it
/// exists, or is not a regular file) or an input file that is not what it
/// must be, wherever it surfaced.
fn is_bad_input(err: &anyhow::Error) -> bool {
    use crate::storage::io::IoError;
    err.downcast_ref::<UsageError>().is_some()
        || err.downcast_ref::<NoAdapterError>().is_some()
        || err.chain().any(|c| matches!(c.downcast_ref::<IoError>(), Some(IoError::Exists { .. } | IoError::Invalid { .. })))
}

fn run() -> Result<ExitCode> {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // --help and --version go to stdout, which may be closed or full.
            let printed = e.print().and_then(|()| std::io::Write::flush(&mut std::io::stdout()));
            if !e.use_stderr() {
                printed.context("writing to standard output")?;
            }
            return Ok(ExitCode::from(if e.use_stderr() { 2 } else { 0 }));
        }
    };
    dispatch(cli)
}

/// Runs the command `cli` parsed.
fn dispatch(cli: Cli) -> Result<ExitCode> {
    use crate::storage::io::fault::{current, Fault};
    if current() == Some(Fault::Panic) {
        panic!("RLED_FAULT=panic: a panic on purpose, to test that a caller survives one");
    }
    // A forced SIMD path the CPU lacks is bad input, refused before any run.
    crate::numeric::SimdPath::chosen().map_err(|e| UsageError(e.to_string()))?;
    match cli.command {
        // An n-link arm's scenario runs on its own path (`chain`).
        Command::Simulate(a) => match (&a.scenario[..], &a.from) {
            ([one], None) => match chain::chain_scenario(one, &a.horizon)? {
                Some(s) => chain::simulate(&s, &a, None),
                None => simulate::run(a),
            },
            _ => simulate::run(a),
        },
        Command::Sweep(a) => match chain::chain_scenario(&a.scenario, &a.horizon)? {
            Some(s) => {
                sweep::check_flags(&a)?;
                chain::sweep(&s, &a)
            }
            None => sweep::run(a),
        },
        Command::Merge(a) => merge::run(a),
        Command::Report(a) => report::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Verify(a) => verify::run(a),
        Command::Adapters => adapters::run(),
        Command::Bench(a) => bench::run(a),
        Command::Validate(a) => validate::run(a),
        Command::Worst(a) => match chain::chain_scenario(&a.scenario, &a.horizon)? {
            Some(s) => chain_worst::worst(&s, &a),
            None => worst::run(a),
        },
        Command::Margin(a) => match chain::chain_scenario(&a.scenario, &a.horizon)? {
            Some(s) => usage(format!("rled margin: {} is an n-link arm; the margin takes the paper's two-link arm so far", s.name())),
            None => margin::run(a),
        },
        Command::Slurm(a) => slurm::run(a),
        Command::Arm(a) => arm::run(a),
    }
}
