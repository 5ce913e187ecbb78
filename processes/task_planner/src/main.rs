//! `task_planner`: the task planner process. The work lives in the library
//! (`task_planner::run`).

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = task_planner::Args::parse();
    proc_shell::init_logging();
    match task_planner::run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(e.exit_code())
        }
    }
}
