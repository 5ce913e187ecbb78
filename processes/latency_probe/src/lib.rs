//! `latency_probe`: the bundled jitter and IPC latency tool of rexarm.
//!
//! * `timer`: a cyclictest-like loop with the servo loop's own realtime settings and timer, the
//!   machine's baseline ([`timer`]).
//! * `servo`: the servo loop's real wake-up lateness and cycle time, from its `arm/state`
//!   samples ([`servo`]).
//! * `ipc`: cross-process round trips of a small sample and a full frame over iceoryx2, beside a
//!   Unix-domain socket carrying the same bytes ([`ipc`]).
//!
//! Each prints count, min, p50, p90, p99, p99.9, max and overruns with the settings and run
//! length, as a table, as `--json`, and as a histogram with `--plot FILE.png`. The figures are
//! computed by the pure [`stats`] module.
//!
//! Exit status: 0 success; 1 bad input or config; 2 a failure while measuring.
#![warn(missing_docs)]

mod cli;
mod error;
pub mod ipc;
pub mod load;
pub mod report;
pub mod servo;
pub mod signals;
pub mod stats;
pub mod timer;

use std::io::Write;
use std::process::ExitCode;

pub use cli::{Cli, Command, RunArgs};
pub use error::ProbeError;

/// Runs a parsed command line: prints the figures (table or JSON), writes the plot, and turns an
/// error into a one-line message on stderr (and `{"error": ..}` on stdout with `--json`) and an
/// exit status.
pub fn run(cli: Cli) -> ExitCode {
    proc_shell::init_logging();
    for signal in signals::install() {
        tracing::warn!("cannot handle signal {signal}: it will end the probe abruptly");
    }
    let json = cli.command.json();
    match cli::execute(&cli) {
        Ok(output) => {
            let mut stdout = std::io::stdout().lock();
            if output.is_empty() || writeln!(stdout, "{}", output.trim_end()).is_ok() {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(err) => {
            let message = err.to_string();
            if json {
                let _ = writeln!(
                    std::io::stdout(),
                    "{}",
                    serde_json::json!({ "error": message })
                );
            }
            eprintln!("latency_probe: {message}");
            ExitCode::from(err.exit_code())
        }
    }
}
