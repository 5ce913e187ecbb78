//! The zenoh configurations of the fleet: a gateway (client mode, TLS, user/password, retrying
//! forever), the router (router mode, TLS listener, the users' dictionary), and a plain client
//! (an operator's tool, the tests). Multicast and gossip scouting are off everywhere: a cell
//! talks to the router it is given and to nothing it finds on the network.

use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use zenoh::Config;

use crate::core::acl::{self, Role};
use crate::core::auth::Credentials;

/// The gateway's and the router's default endpoint: loopback.
pub const DEFAULT_ENDPOINT: &str = "tls/127.0.0.1:7447";

/// A configuration that cannot be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ZconfError {
    /// Not a TLS endpoint.
    #[error(
        "endpoint {given:?}: expected tls/HOST:PORT (plain TCP is not allowed: the fleet's \
         traffic is encrypted)"
    )]
    NotTls {
        /// What was given.
        given: String,
    },
    /// A file the configuration names is missing.
    #[error("{what} {path}: {reason}")]
    File {
        /// Which file.
        what: &'static str,
        /// Where.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// zenoh refused a key.
    #[error("zenoh config `{key}`: {reason}")]
    Key {
        /// The key.
        key: &'static str,
        /// zenoh's reason.
        reason: String,
    },
}

/// How a client retries the router, ms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Retry {
    /// First wait after a failed attempt, ms.
    pub initial_ms: u64,
    /// Longest wait, ms.
    pub max_ms: u64,
}

impl Default for Retry {
    fn default() -> Self {
        Self {
            initial_ms: 250,
            max_ms: 1_000,
        }
    }
}

fn set(config: &mut Config, key: &'static str, value: Value) -> Result<(), ZconfError> {
    config
        .insert_json5(key, &value.to_string())
        .map_err(|e| ZconfError::Key {
            key,
            reason: e.to_string(),
        })
}

fn endpoint(given: &str) -> Result<String, ZconfError> {
    if given.starts_with("tls/") && given.len() > 4 {
        Ok(given.to_owned())
    } else {
        Err(ZconfError::NotTls {
            given: given.to_owned(),
        })
    }
}

fn file(what: &'static str, path: &Path) -> Result<String, ZconfError> {
    let bad = |reason: String| ZconfError::File {
        what,
        path: path.to_path_buf(),
        reason,
    };
    if !path.is_file() {
        return Err(bad("no such file".into()));
    }
    path.to_str()
        .map(str::to_owned)
        .ok_or_else(|| bad("the path is not UTF-8".into()))
}

fn common(config: &mut Config, mode: &str) -> Result<(), ZconfError> {
    set(config, "mode", json!(mode))?;
    set(config, "scouting/multicast/enabled", json!(false))?;
    set(config, "scouting/gossip/enabled", json!(false))?;
    set(config, "transport/link/protocols", json!(["tls"]))
}

/// A client of the router at `connect`, trusting `ca`, with `credentials` (none: an
/// unauthenticated client, which the router refuses), retrying the first connection and every
/// reconnection forever (`retry`).
///
/// # Errors
///
/// [`ZconfError`] naming the endpoint, the file or the key.
pub fn client(
    connect: &str,
    ca: &Path,
    credentials: Option<&Credentials>,
    retry: Retry,
) -> Result<Config, ZconfError> {
    let mut c = Config::default();
    common(&mut c, "client")?;
    set(&mut c, "connect/endpoints", json!([endpoint(connect)?]))?;
    // -1: the first connection waits (on the gateway's own thread) until the router is there.
    set(&mut c, "connect/timeout_ms", json!(-1))?;
    set(&mut c, "connect/exit_on_failure", json!(false))?;
    set(
        &mut c,
        "connect/retry",
        json!({
            "period_init_ms": retry.initial_ms,
            "period_max_ms": retry.max_ms,
            "period_increase_factor": 2,
        }),
    )?;
    set(
        &mut c,
        "transport/link/tls/root_ca_certificate",
        json!(file("CA certificate", ca)?),
    )?;
    if let Some(cr) = credentials {
        set(&mut c, "transport/auth/usrpwd/user", json!(cr.user))?;
        set(&mut c, "transport/auth/usrpwd/password", json!(cr.password))?;
    }
    Ok(c)
}

/// The router: listening on `listen` with the server certificate `cert` and its key `key`,
/// admitting only the users of the dictionary `users` (`user:password` lines).
///
/// # Errors
///
/// [`ZconfError`] naming the endpoint, the file or the key.
pub fn router(
    listen: &str,
    cert: &Path,
    key: &Path,
    users: &Path,
    roles: Option<&[Role]>,
) -> Result<Config, ZconfError> {
    let mut c = Config::default();
    common(&mut c, "router")?;
    set(&mut c, "listen/endpoints", json!([endpoint(listen)?]))?;
    set(&mut c, "connect/endpoints", json!([]))?;
    set(
        &mut c,
        "transport/link/tls/listen_certificate",
        json!(file("server certificate", cert)?),
    )?;
    set(
        &mut c,
        "transport/link/tls/listen_private_key",
        json!(file("server key", key)?),
    )?;
    set(
        &mut c,
        "transport/auth/usrpwd/dictionary_file",
        json!(file("users file", users)?),
    )?;
    if let Some(roles) = roles {
        set(&mut c, "access_control", acl::access_control(roles))?;
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_tls_endpoints_and_existing_files_are_taken() {
        let dir = std::env::temp_dir();
        let ca = dir.join(format!("cell_gateway_zconf_{}.pem", std::process::id()));
        std::fs::write(&ca, "x").unwrap();
        let cr = Credentials {
            user: "u".into(),
            password: "p".into(),
        };
        client("tls/127.0.0.1:7447", &ca, Some(&cr), Retry::default()).unwrap();
        let e = client("tcp/127.0.0.1:7447", &ca, Some(&cr), Retry::default()).unwrap_err();
        assert!(matches!(e, ZconfError::NotTls { .. }), "{e}");
        let e = client(
            "tls/127.0.0.1:7447",
            Path::new("/nonexistent.pem"),
            None,
            Retry::default(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("/nonexistent.pem"), "{e}");
        assert!(router("tls/127.0.0.1:0", &ca, &ca, &ca, None).is_ok());
        let roles = acl::parse("cell u A\noperator o\n", Path::new("r")).unwrap();
        let c = router("tls/127.0.0.1:0", &ca, &ca, &ca, Some(&roles)).unwrap();
        assert!(format!("{c:?}").contains("rexarm/A/**"));
        let _ = std::fs::remove_file(&ca);
    }
}
