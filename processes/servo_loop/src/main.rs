//! `servo_loop`: the 1 kHz servo loop. The work lives in the library (`servo_loop::run`).

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = servo_loop::Args::parse();
    proc_shell::init_logging();
    match servo_loop::run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(e.exit_code())
        }
    }
}
