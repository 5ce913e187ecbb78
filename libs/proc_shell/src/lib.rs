//! What every rexarm process repeats, written once: logging ([`init_logging`]), the cell's
//! iceoryx2 configuration and node ([`iox`]), the main-loop heartbeat ([`heartbeat`]), keeping
//! off the servo loop's core ([`keep_off_the_servo_core`]), and how a process ends
//! ([`run_process`], [`Failure`]).
//!
//! Every process (`processes/*`) and every test that talks to one creates its iceoryx2 node
//! through [`node`] or [`node_with_signals`], so all of them load the same configuration
//! explicitly: `config/iceoryx2.toml` embedded at build time, or the file named by
//! [`CONFIG_ENV`] at run time. iceoryx2's own search (a `config/iceoryx2.toml` in the working
//! directory, the user's and the system's) is never consulted.

#![warn(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

mod affinity;
mod error;
mod exit;
pub mod heartbeat;
pub mod iox;
pub mod ports;

pub use affinity::keep_off_the_servo_core;
pub use error::ShellError;
pub use exit::{EXIT_INPUT, EXIT_RUNTIME, Failure, run_process};
pub use heartbeat::{Heartbeat, HeartbeatReader};
pub use iox::{CONFIG_ENV, ConfigSource, iceoryx2_config, node, node_with_signals, publish};

/// Logs to stderr with `tracing`, filtered by `RUST_LOG` (default `info`), in colour on a
/// terminal only; iceoryx2's own logger reports warnings and errors (its level from
/// `IOX2_LOG_LEVEL`). A second call keeps the first subscriber.
pub fn init_logging() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Warn);
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .try_init();
}
