//! `operator_panel`: the operator's web page of the cell. The work lives in the library.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    operator_panel::run(&operator_panel::Cli::parse())
}
