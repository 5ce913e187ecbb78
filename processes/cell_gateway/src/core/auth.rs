//! The credentials files: `user:password`, one a line, as zenoh's own user/password dictionary
//! reads them. The gateway's file holds its one line; the router's holds every user it admits.
//! Blank lines are skipped; there are no comments (zenoh's reader has none), and spaces around
//! the user and the password are trimmed, as zenoh trims them.

use std::path::{Path, PathBuf};

/// A credentials file that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AuthFileError {
    /// Unreadable.
    #[error("{path}: {reason}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A line that is not `user:password`.
    #[error("{path} line {line}: expected `user:password` with neither empty")]
    Line {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
    },
    /// No credentials in it.
    #[error("{path}: no `user:password` line")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The gateway's file holds more than its own line.
    #[error("{path}: {count} credentials, a gateway uses exactly one")]
    NotOne {
        /// The file.
        path: PathBuf,
        /// How many.
        count: usize,
    },
}

/// One user and password.
#[derive(Clone, PartialEq, Eq)]
pub struct Credentials {
    /// The user name.
    pub user: String,
    /// The password.
    pub password: String,
}

impl core::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        // Never the password, not even in a debug log.
        f.debug_struct("Credentials")
            .field("user", &self.user)
            .finish_non_exhaustive()
    }
}

/// Parses the text of a credentials file named `path` (for messages).
///
/// # Errors
///
/// [`AuthFileError::Line`] or [`AuthFileError::Empty`].
pub fn parse(text: &str, path: &Path) -> Result<Vec<Credentials>, AuthFileError> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        let parts = line.split_once(':').map(|(u, p)| (u.trim(), p.trim()));
        match parts {
            Some((user, password)) if !user.is_empty() && !password.is_empty() => {
                out.push(Credentials {
                    user: user.to_owned(),
                    password: password.to_owned(),
                });
            }
            _ => {
                return Err(AuthFileError::Line {
                    path: path.to_path_buf(),
                    line: i + 1,
                });
            }
        }
    }
    if out.is_empty() {
        return Err(AuthFileError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(out)
}

/// Reads a credentials file.
///
/// # Errors
///
/// [`AuthFileError`].
pub fn read(path: &Path) -> Result<Vec<Credentials>, AuthFileError> {
    let text = std::fs::read_to_string(path).map_err(|e| AuthFileError::Read {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    parse(&text, path)
}

/// Reads a gateway's credentials file: exactly one line.
///
/// # Errors
///
/// [`AuthFileError`].
pub fn read_one(path: &Path) -> Result<Credentials, AuthFileError> {
    let mut all = read(path)?;
    match all.len() {
        1 => Ok(all.remove(0)),
        count => Err(AuthFileError::NotOne {
            path: path.to_path_buf(),
            count,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_user_colon_password_and_comments_are_skipped() {
        let p = Path::new("users.txt");
        let c = parse("cell-a:s3cret:with:colons\n\n cell-b : x\n", p).unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].user, "cell-a");
        assert_eq!(c[0].password, "s3cret:with:colons");
        assert!(!format!("{:?}", c[0]).contains("s3cret"));
        let e = parse("a:b\nnopassword\n", p).unwrap_err();
        assert_eq!(
            e,
            AuthFileError::Line {
                path: p.into(),
                line: 2
            }
        );
        assert!(parse(":x\n", p).is_err());
        assert_eq!(c[1].user, "cell-b");
        assert_eq!(c[1].password, "x");
        assert!(parse("\n\n", p).is_err());
    }
}
