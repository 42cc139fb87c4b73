//! The command line: a thin shell over the library. Flags become validated
//! settings here, once; each command has its module; errors print with
//! their cause chain. Exit status: 0 success, 1 a failed run (a diverged
//! arm, a theorem violation, a validation beyond tolerance, an I/O error),
//! 2 bad input (flags, scenario, files), 128 + N when killed by signal N
//! (130 Ctrl-C, 143 SIGTERM, 141 a closed output pipe).

mod adapters;
mod args;
mod bench;
mod merge;
mod output;
mod progress;
mod report;
mod scenarios;
mod signals;
mod simulate;
mod slurm;
mod sweep;
mod validate;
mod verify;
mod worst;

use anyhow::Result;
use args::{Cli, Command};
use clap::Parser;
use std::process::ExitCode;

/// An error in what the user gave us (flags, scenario, input files): exit status 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// Shorthand for a [`UsageError`].
pub fn usage<T>(msg: impl Into<String>) -> Result<T> {
    Err(UsageError(msg.into()).into())
}

pub fn main() -> ExitCode {
    // SAFETY: first thing in main, while the process has one thread.
    unsafe { rled::gpu::quiet_vulkan_loader() };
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
            ExitCode::from(if err.downcast_ref::<UsageError>().is_some() { 2 } else { 1 })
        }
    };
    code
}

fn run() -> Result<ExitCode> {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return Ok(ExitCode::from(if e.use_stderr() { 2 } else { 0 }));
        }
    };
    match cli.command {
        Command::Simulate(a) => simulate::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Report(a) => report::run(a),
        Command::Verify(a) => verify::run(a),
        Command::Adapters => adapters::run(),
        Command::Bench(a) => bench::run(a),
        Command::Validate(a) => validate::run(a),
        Command::Worst(a) => worst::run(a),
        Command::Slurm(a) => slurm::run(a),
    }
}
