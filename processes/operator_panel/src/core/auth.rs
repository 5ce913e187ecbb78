//! Who may use the panel: open on loopback, a token everywhere else.
//!
//! The panel listens on loopback by default, where only users of the machine reach it (the cell's
//! shared memory is theirs already). Bound to any other address it refuses to start without a
//! token, and then answers no request of the API (telemetry, video, commands) without it: 401.

use std::net::SocketAddr;

/// The shortest token accepted, characters.
pub const MIN_TOKEN_LEN: usize = 16;

/// The panel cannot start with this address and token.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AccessError {
    /// Off loopback without a token.
    #[error(
        "--listen {addr}: not a loopback address, so the panel needs a token \
         (--token TOKEN or REXARM_PANEL_TOKEN, at least {MIN_TOKEN_LEN} characters)"
    )]
    TokenNeeded {
        /// The address asked for.
        addr: SocketAddr,
    },
    /// A token too short to guess at.
    #[error("--token: {len} characters, at least {MIN_TOKEN_LEN} are needed")]
    TokenTooShort {
        /// Its length.
        len: usize,
    },
}

/// A request refused for its token.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Denied {
    /// No token came with it.
    #[error(
        "no token: this panel needs one; send `Authorization: Bearer TOKEN` (or `?token=TOKEN`)"
    )]
    Missing,
    /// The token is not the panel's.
    #[error("wrong token")]
    Wrong,
}

/// A request refused for where it comes from (a browser tricked by another site).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Foreign {
    /// A command from a page of another origin (cross-site request forgery).
    #[error("cross-origin request refused: Origin {origin} is not this panel (http://{host})")]
    CrossOrigin {
        /// The `Origin` header.
        origin: String,
        /// The `Host` header.
        host: String,
    },
    /// Without a token, a `Host` that is no loopback name (DNS rebinding).
    #[error(
        "Host {host}: this panel answers on loopback names only (127.0.0.1, localhost, [::1]) \
         unless it has a token"
    )]
    Host {
        /// The `Host` header.
        host: String,
    },
}

/// Whether a `Host` header value names the loopback (`127.0.0.1:8550`, `localhost`, `[::1]:1`).
pub fn loopback_host(host: &str) -> bool {
    let name = match host.rsplit_once(':') {
        Some((n, port))
            if !n.is_empty() && port.bytes().all(|b| b.is_ascii_digit()) && !n.ends_with(':') =>
        {
            n
        }
        _ => host,
    };
    let name = name.trim_start_matches('[').trim_end_matches(']');
    name.eq_ignore_ascii_case("localhost")
        || name
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// Checks where a request comes from: without a token its `Host` must be a loopback name (so a
/// site whose name resolves to 127.0.0.1 gets nothing), and a command's `Origin`, when the
/// browser sends one, must be this panel (so another site's page cannot post to it).
///
/// # Errors
///
/// [`Foreign`] naming the header.
pub fn check_origin(
    token_required: bool,
    is_command: bool,
    host: Option<&str>,
    origin: Option<&str>,
) -> Result<(), Foreign> {
    let host = host.unwrap_or("");
    if !token_required && !loopback_host(host) {
        return Err(Foreign::Host {
            host: host.to_owned(),
        });
    }
    if is_command
        && let Some(origin) = origin
        && origin != format!("http://{host}")
    {
        return Err(Foreign::CrossOrigin {
            origin: origin.to_owned(),
            host: host.to_owned(),
        });
    }
    Ok(())
}

/// The panel's access rule.
#[derive(Clone, PartialEq, Eq)]
pub struct Access {
    token: Option<String>,
}

impl core::fmt::Debug for Access {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        // Never print the token.
        f.debug_struct("Access")
            .field("token_required", &self.token.is_some())
            .finish()
    }
}

impl Access {
    /// The rule for a panel bound to `addr` with `token`: on loopback a token is optional (given,
    /// it is required); anywhere else it is mandatory.
    ///
    /// # Errors
    ///
    /// [`AccessError`] off loopback without a token, or for a token shorter than
    /// [`MIN_TOKEN_LEN`].
    pub fn for_listen(addr: SocketAddr, token: Option<&str>) -> Result<Self, AccessError> {
        let token = token.filter(|t| !t.is_empty());
        match token {
            Some(t) if t.chars().count() < MIN_TOKEN_LEN => Err(AccessError::TokenTooShort {
                len: t.chars().count(),
            }),
            Some(t) => Ok(Self {
                token: Some(t.to_owned()),
            }),
            None if addr.ip().is_loopback() => Ok(Self { token: None }),
            None => Err(AccessError::TokenNeeded { addr }),
        }
    }

    /// Whether requests need the token.
    pub fn required(&self) -> bool {
        self.token.is_some()
    }

    /// Checks the token a request `presented`; compares in constant time.
    ///
    /// # Errors
    ///
    /// [`Denied`] when a token is required and this is none or another.
    pub fn check(&self, presented: Option<&str>) -> Result<(), Denied> {
        let Some(token) = &self.token else {
            return Ok(());
        };
        let Some(given) = presented else {
            return Err(Denied::Missing);
        };
        if constant_time_eq(token.as_bytes(), given.as_bytes()) {
            Ok(())
        } else {
            Err(Denied::Wrong)
        }
    }
}

/// The token in an `Authorization: Bearer T` header value, else `None`.
pub fn bearer(header: &str) -> Option<&str> {
    let (scheme, rest) = header.trim().split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| rest.trim())
}

/// The `token` parameter of a query string (`a=1&token=T`), else `None`. Tokens are plain
/// (no percent-encoding is undone).
pub fn query_token(query: &str) -> Option<&str> {
    query
        .split('&')
        .find_map(|kv| kv.strip_prefix("token="))
        .filter(|t| !t.is_empty())
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    // The length is no secret worth hiding (tokens have a minimum length); the bytes are.
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOKEN: &str = "0123456789abcdef";

    fn addr(s: &str) -> SocketAddr {
        s.parse().unwrap()
    }

    #[test]
    fn loopback_is_open_without_a_token_and_anything_else_needs_one() {
        let open = Access::for_listen(addr("127.0.0.1:8550"), None).unwrap();
        assert!(!open.required());
        assert_eq!(open.check(None), Ok(()));
        assert!(Access::for_listen(addr("[::1]:8550"), None).is_ok());
        let e = Access::for_listen(addr("0.0.0.0:8550"), None).unwrap_err();
        assert_eq!(
            e,
            AccessError::TokenNeeded {
                addr: addr("0.0.0.0:8550")
            }
        );
        assert!(e.to_string().contains("0.0.0.0:8550"), "{e}");
        assert!(Access::for_listen(addr("10.0.0.5:80"), Some("")).is_err());
        let e = Access::for_listen(addr("10.0.0.5:80"), Some("short")).unwrap_err();
        assert_eq!(e, AccessError::TokenTooShort { len: 5 });
    }

    #[test]
    fn a_given_token_is_required_everywhere_and_never_printed() {
        for a in ["0.0.0.0:1", "127.0.0.1:1"] {
            let access = Access::for_listen(addr(a), Some(TOKEN)).unwrap();
            assert!(access.required());
            assert_eq!(access.check(None), Err(Denied::Missing));
            assert_eq!(access.check(Some("0123456789abcdeX")), Err(Denied::Wrong));
            assert_eq!(access.check(Some("0123")), Err(Denied::Wrong));
            assert_eq!(access.check(Some(TOKEN)), Ok(()));
            assert!(!format!("{access:?}").contains(TOKEN));
        }
    }

    #[test]
    fn other_sites_and_rebound_names_are_refused() {
        for h in [
            "127.0.0.1:8550",
            "localhost:8550",
            "[::1]:8550",
            "localhost",
            "127.0.0.2",
        ] {
            assert!(loopback_host(h), "{h}");
        }
        for h in [
            "evil.example:8550",
            "10.0.0.5:8550",
            "",
            "localhost.evil.example",
        ] {
            assert!(!loopback_host(h), "{h}");
        }
        let host = Some("127.0.0.1:8550");
        assert_eq!(check_origin(false, true, host, None), Ok(()));
        assert_eq!(
            check_origin(false, true, host, Some("http://127.0.0.1:8550")),
            Ok(())
        );
        let e = check_origin(false, true, host, Some("http://evil.example")).unwrap_err();
        assert!(
            e.to_string().starts_with("cross-origin request refused"),
            "{e}"
        );
        // Reading is not commanding: a GET with another Origin is the browser's business (CORS).
        assert_eq!(
            check_origin(false, false, host, Some("http://evil.example")),
            Ok(())
        );
        let e = check_origin(false, false, Some("evil.example:8550"), None).unwrap_err();
        assert!(e.to_string().contains("loopback names only"), "{e}");
        // With a token any name may be used, but commands still only from the panel's page.
        assert_eq!(
            check_origin(true, false, Some("cell.lab:8550"), None),
            Ok(())
        );
        assert!(
            check_origin(
                true,
                true,
                Some("cell.lab:8550"),
                Some("http://evil.example")
            )
            .is_err()
        );
    }

    #[test]
    fn tokens_are_found_in_the_header_and_the_query() {
        assert_eq!(bearer("Bearer abc"), Some("abc"));
        assert_eq!(bearer("bearer  abc "), Some("abc"));
        assert_eq!(bearer("Basic abc"), None);
        assert_eq!(bearer("abc"), None);
        assert_eq!(query_token("view=rgb&token=abc"), Some("abc"));
        assert_eq!(query_token("token="), None);
        assert_eq!(query_token("view=rgb"), None);
    }
}
