//! `cell_gateway`: one cell on the fleet's zenoh network. The work lives in the library.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    cell_gateway::run_gateway(&cell_gateway::GatewayCli::parse())
}
