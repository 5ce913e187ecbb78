//! `cell_router`: the fleet's zenoh router (TLS, user/password). The work lives in the library.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    cell_gateway::run_router(&cell_gateway::RouterCli::parse())
}
