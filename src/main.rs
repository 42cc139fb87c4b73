//! The `rled` command line: a thin shell over the library (see `cli.rs`).

mod bench_cmd;
mod cli;
mod sweep_cmd;

use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::run() {
        Ok(code) => code,
        Err(err) => {
            eprintln!("rled: error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::from(err.downcast_ref::<cli::UsageError>().map_or(1, |_| 2))
        }
    }
}
