//! `rexarm`: the operator's command line. Parsing and dispatch live in the library.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    match rexarm::Cli::try_parse() {
        Ok(cli) => rexarm::run(cli),
        // A usage error is a bad input: exit 1 like every other one (clap's own 2 would read as
        // "unreachable"); --help and --version print and exit 0.
        Err(e) => {
            let _ = e.print();
            if e.use_stderr() {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            }
        }
    }
}
