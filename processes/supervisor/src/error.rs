//! Errors of setting up a run (exit status 1) and of running it.

use std::path::PathBuf;

/// Bad input before anything is started: exit status 1.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// `--extra` is malformed or names a process not in the set.
    #[error("--extra {given:?}: {reason}")]
    Extra {
        /// The value given.
        given: String,
        /// What is wrong.
        reason: String,
    },
    /// The cell config does not load or validate.
    #[error(transparent)]
    Config(#[from] rt_config::ConfigError),
    /// The namespace is not a valid iceoryx2 prefix.
    #[error(transparent)]
    Namespace(#[from] shared_types::services::ServiceNamesError),
    /// A binary of the set is missing or not executable.
    #[error("{path}: {reason} (build it: cargo build --release -p {name}, or pass --bin-dir)")]
    Binary {
        /// The process.
        name: String,
        /// Where it was looked for.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Live processes already use services of the namespace.
    #[error(
        "namespace `{namespace}` is in use by live processes (services {services:?}): stop them \
         or pass another --namespace"
    )]
    NamespaceInUse {
        /// The namespace.
        namespace: String,
        /// Its live services.
        services: Vec<String>,
    },
    /// A command that runs before the set (the lab's calibration) failed.
    #[error("{what} ({program} {args}) failed: {reason}")]
    Prelude {
        /// What it is.
        what: &'static str,
        /// The executable.
        program: PathBuf,
        /// Its arguments, joined.
        args: String,
        /// Its exit status and the end of its output.
        reason: String,
    },
    /// The bin directory could not be found.
    #[error("cannot tell where the binaries are ({0}); pass --bin-dir")]
    BinDir(String),
}

/// A failure of the supervisor itself while running: exit status 2.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A run-directory file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The signal handlers could not be installed.
    #[error("installing the SIGINT/SIGTERM handlers: {0}")]
    Signals(std::io::Error),
    /// The heartbeat subscriber (or its iceoryx2 node) could not be opened.
    #[error("the heartbeat watch: {0}")]
    Heartbeat(String),
}

/// Either.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// Runtime failure.
    #[error(transparent)]
    Run(#[from] RunError),
}

impl Error {
    /// The exit status for this error.
    pub const fn exit_code(&self) -> u8 {
        match self {
            Error::Setup(_) => 1,
            Error::Run(_) => 2,
        }
    }
}
