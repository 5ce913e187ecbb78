//! Errors of loading a config file. Every one names the file; a parse error also names the line,
//! the column and (when it can be found) the dotted key; a validation error names the key, the
//! value found and the rule it breaks.

use std::fmt;
use std::path::{Path, PathBuf};

use toml::de::{DeTable, DeValue};

/// A position in a config file, 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TextLocation {
    /// Line, from 1.
    pub line: usize,
    /// Column in characters, from 1.
    pub column: usize,
}

impl fmt::Display for TextLocation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

/// Why a config file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read (or, for [`crate::PortsFile::store`], written).
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The text is not TOML, or does not fit the schema: a syntax error, an unknown key, a value of
    /// the wrong type, a missing key.
    #[error("{}", fmt_parse(path, location.as_ref(), key.as_deref(), message))]
    Parse {
        /// The file.
        path: PathBuf,
        /// Where the toml crate located the error.
        location: Option<TextLocation>,
        /// The dotted key at that location, e.g. `bus.baud` or `arm.joints[2]`.
        key: Option<String>,
        /// The toml crate's description, e.g. "unknown field `baudrate`, expected one of ...".
        message: String,
    },
    /// The file parses but a value breaks a rule of the cell.
    #[error("{}: {key} = {value}: {reason}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The dotted key, e.g. `arm.joints[4].max_deg` or `realtime.priority`.
        key: String,
        /// The value found, as written in the file (strings quoted).
        value: String,
        /// The rule it breaks, with the figures involved.
        reason: String,
    },
}

impl ConfigError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            ConfigError::Io { path, .. }
            | ConfigError::Parse { path, .. }
            | ConfigError::Invalid { path, .. } => path,
        }
    }

    /// The dotted key the error is about, when known.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Io { .. } => None,
            ConfigError::Parse { key, .. } => key.as_deref(),
            ConfigError::Invalid { key, .. } => Some(key),
        }
    }

    /// A parse error of `text` (the file at `path`), located and, when possible, keyed.
    /// Read a config file's text, or an `Io` error naming it.
    /// Text that is not UTF-8 is a `Parse` error at the first bad byte.
    pub(crate) fn read(path: &Path) -> Result<String, Self> {
        let bytes = std::fs::read(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        String::from_utf8(bytes).map_err(|e| {
            let at = e.utf8_error().valid_up_to();
            let bytes = e.as_bytes();
            let before = std::str::from_utf8(bytes.get(..at).unwrap_or_default()).unwrap_or("");
            ConfigError::Parse {
                path: path.to_path_buf(),
                location: Some(locate(before, before.len())),
                key: None,
                message: format!(
                    "not UTF-8: byte 0x{:02X} at offset {at}",
                    bytes.get(at).copied().unwrap_or(0)
                ),
            }
        })
    }

    pub(crate) fn parse(path: &Path, text: &str, error: &toml::de::Error) -> Self {
        let span = error.span();
        ConfigError::Parse {
            path: path.to_path_buf(),
            location: span.as_ref().map(|s| locate(text, s.start)),
            key: span.and_then(|s| key_at(text, s.start)),
            message: error.message().trim_end().to_owned(),
        }
    }
}

fn fmt_parse(
    path: &Path,
    location: Option<&TextLocation>,
    key: Option<&str>,
    message: &str,
) -> String {
    let mut out = path.display().to_string();
    if let Some(location) = location {
        out.push_str(&format!(":{location}"));
    }
    if let Some(key) = key {
        out.push_str(&format!(": {key}"));
    }
    out.push_str(&format!(": {message}"));
    out
}

/// Line and column (1-based, in characters) of a byte offset.
fn locate(text: &str, offset: usize) -> TextLocation {
    let offset = offset.min(text.len());
    let before = text.get(..offset).unwrap_or(text);
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    TextLocation {
        line: before.matches('\n').count() + 1,
        column: before[line_start..].chars().count() + 1,
    }
}

/// The dotted key whose key or value span holds `offset`, the innermost one if nested; `None`
/// when the text does not parse (a syntax error) or the offset is outside every key.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let document = DeTable::parse(text).ok()?;
    let mut best: Option<(usize, String)> = None;
    search_table(document.get_ref(), "", offset, &mut best);
    best.map(|(_, key)| key)
}

/// Records in `best` the narrowest span around `offset` found under `table`, with its key.
fn search_table(
    table: &DeTable<'_>,
    prefix: &str,
    offset: usize,
    best: &mut Option<(usize, String)>,
) {
    for (key, value) in table {
        let name = if prefix.is_empty() {
            key.get_ref().to_string()
        } else {
            format!("{prefix}.{}", key.get_ref())
        };
        for span in [key.span(), value.span()] {
            consider(span, offset, &name, best);
        }
        search_value(value.get_ref(), &name, offset, best);
    }
}

fn search_value(
    value: &DeValue<'_>,
    name: &str,
    offset: usize,
    best: &mut Option<(usize, String)>,
) {
    match value {
        DeValue::Table(table) => search_table(table, name, offset, best),
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                let indexed = format!("{name}[{i}]");
                consider(item.span(), offset, &indexed, best);
                search_value(item.get_ref(), &indexed, offset, best);
            }
        }
        _ => {}
    }
}

fn consider(
    span: std::ops::Range<usize>,
    offset: usize,
    name: &str,
    best: &mut Option<(usize, String)>,
) {
    // An error at the very end of a span (a missing closing token) still belongs to it.
    if span.start <= offset && offset <= span.end {
        let width = span.end - span.start;
        if best.as_ref().is_none_or(|(w, _)| width <= *w) {
            *best = Some((width, name.to_owned()));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locates_lines_and_columns() {
        let text = "a = 1\nbb = 2\n";
        assert_eq!(locate(text, 0), TextLocation { line: 1, column: 1 });
        assert_eq!(locate(text, 11), TextLocation { line: 2, column: 6 });
    }

    #[test]
    fn finds_nested_keys() {
        let text =
            "[bus]\nbaud = 3\n\n[[arm.joints]]\nname = \"x\"\n[[arm.joints]]\nname = \"y\"\n";
        let at = |needle: &str| key_at(text, text.find(needle).unwrap_or(0));
        assert_eq!(at("3").as_deref(), Some("bus.baud"));
        assert_eq!(at("\"y\"").as_deref(), Some("arm.joints[1].name"));
    }
}
