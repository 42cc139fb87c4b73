//! The `rled` command line: everything it does is [`rled::cli`].

fn main() -> std::process::ExitCode {
    rled::cli::main()
}
