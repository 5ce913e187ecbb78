//! `supervisor`: launches, restarts and stops the rexarm process set. The work lives in the
//! library (`supervisor::run`); `scripts/rexarm-up` execs this binary.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = supervisor::Args::parse();
    proc_shell::init_logging();
    match supervisor::run(&args) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(e.exit_code())
        }
    }
}
