//! The cell's iceoryx2 configuration, loaded once per process, and node creation.
//!
//! Where the configuration comes from ([`ConfigSource`]): the file named by [`CONFIG_ENV`] when
//! that is set, else `config/iceoryx2.toml` as it was when the binary was built ([`EMBEDDED`]).
//! Neither depends on the working directory, and iceoryx2's own search (which would read a
//! `config/iceoryx2.toml` there and print "No config file was loaded" otherwise) never runs:
//! every node gets the configuration explicitly, and rexarm never calls
//! `Config::global_config()`.

use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use iceoryx2::config::Config;
use iceoryx2::prelude::{NodeBuilder, SignalHandlingMode, ipc};

use crate::ShellError;

/// The environment variable naming an iceoryx2 config file that replaces the embedded one.
pub const CONFIG_ENV: &str = "REXARM_ICEORYX2_CONFIG";

/// `config/iceoryx2.toml` of the workspace, as built.
pub const EMBEDDED: &str = include_str!("../../../config/iceoryx2.toml");

/// Where the process's iceoryx2 configuration came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigSource {
    /// [`EMBEDDED`].
    Embedded,
    /// The file [`CONFIG_ENV`] named.
    File(PathBuf),
}

impl std::fmt::Display for ConfigSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConfigSource::Embedded => f.write_str("the embedded config/iceoryx2.toml"),
            ConfigSource::File(p) => write!(f, "{} ({CONFIG_ENV})", p.display()),
        }
    }
}

#[derive(Debug)]
struct Loaded {
    config: Config,
    source: ConfigSource,
}

static LOADED: OnceLock<Result<Loaded, ShellError>> = OnceLock::new();

/// The process's iceoryx2 configuration and where it came from, loaded (and its root folder
/// checked) on the first call.
///
/// # Errors
///
/// The file cannot be read or parsed, or the root folder is not safe ([`check_root`]).
pub fn iceoryx2_config() -> Result<(&'static Config, &'static ConfigSource), ShellError> {
    let loaded = LOADED.get_or_init(|| {
        let source = match std::env::var_os(CONFIG_ENV) {
            Some(p) if !p.is_empty() => ConfigSource::File(PathBuf::from(p)),
            _ => ConfigSource::Embedded,
        };
        let config = load(&source)?;
        check_root(&root_of(&config))?;
        tracing::info!(
            "iceoryx2: config {source}, root folder {}, file prefix {}",
            config.global.root_path(),
            config.global.prefix
        );
        Ok(Loaded { config, source })
    });
    match loaded {
        Ok(l) => Ok((&l.config, &l.source)),
        Err(e) => Err(e.clone()),
    }
}

/// Parses the configuration `source` names.
///
/// # Errors
///
/// It cannot be read or is no iceoryx2 config.
pub fn load(source: &ConfigSource) -> Result<Config, ShellError> {
    let text = match source {
        ConfigSource::Embedded => EMBEDDED.to_owned(),
        ConfigSource::File(path) => {
            std::fs::read_to_string(path).map_err(|e| ShellError::ReadConfig {
                path: path.clone(),
                source: Arc::new(e),
            })?
        }
    };
    parse(&text, &source.to_string())
}

/// Parses an iceoryx2 0.10 config; unknown keys are refused, so a typo is not silently a default.
///
/// # Errors
///
/// [`ShellError::ParseConfig`] naming `source_name`.
pub fn parse(text: &str, source_name: &str) -> Result<Config, ShellError> {
    let parse_error = |source| ShellError::ParseConfig {
        source_name: source_name.to_owned(),
        source,
    };
    let config: Config = toml::from_str(text).map_err(parse_error)?;
    // iceoryx2's structs take unknown keys silently; a round trip shows them.
    let known: toml::Table =
        toml::from_str(
            &toml::to_string(&config).map_err(|e| ShellError::ParseConfig {
                source_name: source_name.to_owned(),
                source: serde::de::Error::custom(e),
            })?,
        )
        .map_err(parse_error)?;
    let given: toml::Table = toml::from_str(text).map_err(parse_error)?;
    if let Some(key) = unknown_key(&given, &known, "") {
        return Err(ShellError::ParseConfig {
            source_name: source_name.to_owned(),
            source: serde::de::Error::custom(format!("unknown key `{key}`")),
        });
    }
    Ok(config)
}

fn unknown_key(given: &toml::Table, known: &toml::Table, prefix: &str) -> Option<String> {
    for (k, v) in given {
        let path = format!("{prefix}{k}");
        match (v, known.get(k)) {
            (_, None) => return Some(path),
            (toml::Value::Table(g), Some(toml::Value::Table(kn))) => {
                if let Some(bad) = unknown_key(g, kn, &format!("{path}.")) {
                    return Some(bad);
                }
            }
            _ => {}
        }
    }
    None
}

/// The root folder of `config` as a path.
pub fn root_of(config: &Config) -> PathBuf {
    PathBuf::from(config.global.root_path().to_string())
}

/// Makes the root folder (mode 0700) when it is missing, and refuses one that belongs to another
/// user or that group or others may write into: whoever can write there can replace the cell's
/// service files.
///
/// # Errors
///
/// [`ShellError::RootFolder`] saying what is wrong.
pub fn check_root(root: &Path) -> Result<(), ShellError> {
    let bad = |reason: String| ShellError::RootFolder {
        path: root.to_path_buf(),
        reason,
    };
    if !root.is_absolute() {
        return Err(bad("the root path must be absolute".into()));
    }
    if !root.exists() {
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(root)
            .map_err(|e| bad(format!("cannot create it: {e}")))?;
    }
    let meta = std::fs::symlink_metadata(root).map_err(|e| bad(e.to_string()))?;
    if !meta.is_dir() {
        return Err(bad(
            "not a directory (a symbolic link is refused too)".into()
        ));
    }
    // SAFETY: geteuid has no preconditions and cannot fail.
    let me = unsafe { libc::geteuid() };
    if meta.uid() != me {
        return Err(bad(format!(
            "it belongs to uid {}, this process runs as uid {me}; run the cell as its owner or \
             point {CONFIG_ENV} at a config with a root folder of your own",
            meta.uid()
        )));
    }
    let mode = meta.permissions().mode() & 0o7777;
    if mode & 0o022 != 0 {
        return Err(bad(format!(
            "mode {mode:04o} lets group or others write into it; chmod go-w it"
        )));
    }
    Ok(())
}

/// A node on the cell's configuration; iceoryx2 handles SIGINT and SIGTERM (`node.wait()`
/// reports them). Creating a node removes what dead nodes left.
///
/// # Errors
///
/// The configuration ([`iceoryx2_config`]) or iceoryx2 failed.
pub fn node() -> Result<iceoryx2::node::Node<ipc::Service>, ShellError> {
    node_with_signals(SignalHandlingMode::HandleTerminationRequests)
}

/// A node on the cell's configuration with the signal handling `mode`
/// ([`SignalHandlingMode::Disabled`] when the process owns SIGINT/SIGTERM itself).
///
/// # Errors
///
/// The configuration ([`iceoryx2_config`]) or iceoryx2 failed.
pub fn node_with_signals(
    mode: SignalHandlingMode,
) -> Result<iceoryx2::node::Node<ipc::Service>, ShellError> {
    let (config, _) = iceoryx2_config()?;
    NodeBuilder::new()
        .config(config)
        .signal_handling_mode(mode)
        .create::<ipc::Service>()
        .map_err(|reason| ShellError::Node { reason })
}

/// Sends `value` on `port` without blocking or allocating; `false` when no sample could be
/// loaned or the send failed (the caller decides whether that matters: the servo loop counts it,
/// the panel answers 503).
pub fn publish<T: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(
    port: &iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    value: T,
) -> bool {
    match port.loan_uninit() {
        Ok(sample) => sample.write_payload(value).send().is_ok(),
        Err(_) => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_config_has_the_cells_own_root_and_prefix() {
        let c = parse(EMBEDDED, "embedded").unwrap();
        assert_eq!(root_of(&c), PathBuf::from("/tmp/rexarm/iceoryx2/"));
        assert_eq!(c.global.prefix.to_string(), "rexarm_");
        assert!(c.global.node.cleanup_dead_nodes_on_creation);
        let default = Config::default();
        assert_ne!(c.global.root_path(), default.global.root_path());
        assert_ne!(c.global.prefix, default.global.prefix);
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused_with_the_key() {
        let e = parse("[global]\nroot-paht = \"/x/\"\n", "t.toml").unwrap_err();
        assert!(e.to_string().contains("global.root-paht"), "{e}");
        let e = parse("[global]\nprefix = 3\n", "t.toml").unwrap_err();
        assert!(e.to_string().contains("t.toml"), "{e}");
    }

    #[test]
    fn a_root_folder_others_may_write_into_is_refused_and_a_missing_one_is_made_private() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("a/b");
        check_root(&root).unwrap();
        let mode = std::fs::metadata(&root).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700);
        std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = check_root(&root).unwrap_err();
        assert!(e.to_string().contains("0777"), "{e}");
        assert!(check_root(Path::new("relative/")).is_err());
    }
}
