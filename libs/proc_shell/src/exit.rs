//! How a process ends: a message and an exit status, the same in every process.

use std::process::ExitCode;

/// Exit status of a config or input error (a bad flag, file or value).
pub const EXIT_INPUT: u8 = 1;
/// Exit status of a failure at run time (a service that cannot be opened, an address in use).
pub const EXIT_RUNTIME: u8 = 2;

/// Why a process stops before its clean end: the message it logs and its exit status.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failure {
    /// What went wrong, naming what and where.
    pub message: String,
    /// The exit status ([`EXIT_INPUT`] or [`EXIT_RUNTIME`]).
    pub status: u8,
}

impl Failure {
    /// A config or input error.
    pub fn input(message: impl ToString) -> Self {
        Self {
            message: message.to_string(),
            status: EXIT_INPUT,
        }
    }

    /// A failure at run time.
    pub fn runtime(message: impl ToString) -> Self {
        Self {
            message: message.to_string(),
            status: EXIT_RUNTIME,
        }
    }
}

/// Starts logging ([`init_logging`](crate::init_logging)), runs `body` and turns its result
/// into the process's exit status: 0, or the failure's status with its message logged and
/// printed to stderr after `name: `.
pub fn run_process(name: &str, body: impl FnOnce() -> Result<(), Failure>) -> ExitCode {
    crate::init_logging();
    match body() {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure { message, status }) => {
            tracing::error!("{message}");
            eprintln!("{name}: {message}");
            ExitCode::from(status)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failures_carry_their_status() {
        assert_eq!(Failure::input("bad").status, EXIT_INPUT);
        assert_eq!(Failure::runtime(42).message, "42");
        assert_eq!(run_process("t", || Ok(())), ExitCode::SUCCESS);
        assert_eq!(
            run_process("t", || Err(Failure::runtime("down"))),
            ExitCode::from(EXIT_RUNTIME)
        );
    }
}
