//! The shell's one error type: every variant names what it was doing and with which file or
//! service.

use std::path::PathBuf;
use std::sync::Arc;

/// Setting up a process's iceoryx2 side failed.
#[derive(Debug, Clone, thiserror::Error)]
pub enum ShellError {
    /// The configuration file named by `REXARM_ICEORYX2_CONFIG` could not be read.
    #[error("iceoryx2 config {path}: {source}")]
    ReadConfig {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: Arc<std::io::Error>,
    },
    /// The configuration is no iceoryx2 0.10 config.
    #[error("iceoryx2 config {source_name}: {source}")]
    ParseConfig {
        /// The file, or `the embedded config/iceoryx2.toml`.
        source_name: String,
        /// The TOML error, with its line.
        #[source]
        source: toml::de::Error,
    },
    /// The configured root folder is unsafe or unusable.
    #[error("iceoryx2 root folder {path}: {reason} (see docs/lab-access.md)")]
    RootFolder {
        /// The folder (`global.root-path`).
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// iceoryx2 refused to create the node.
    #[error("creating the iceoryx2 node: {reason:?}")]
    Node {
        /// iceoryx2's reason.
        reason: iceoryx2::node::NodeCreationFailure,
    },
    /// A port of a service could not be opened.
    #[error("{what} on {service}: {reason}")]
    Port {
        /// Service, publisher or subscriber.
        what: &'static str,
        /// The service's full name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
}
