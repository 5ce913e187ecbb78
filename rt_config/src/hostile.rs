//! Hostile copies of a file's bytes, for the tests of every crate that loads a file (the cell
//! TOML, the ports file, the calibration, the colour model, PNG frames): the shipped file cut
//! short, a bit flipped, a line deleted or doubled, a value replaced by NaN, infinity, a huge
//! number or a value of the wrong type, bytes inserted. The tests draw [`Mutation`]s with their
//! own seeded generator and check that a loader accepts the result or rejects it with an error
//! that names the file and the place; nothing here is random.

/// Values written in place of a `key = value` line's value: special and huge floats, integers
/// just past the common widths, and every other TOML type.
pub const HOSTILE_VALUES: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "1e309",
    "-1e308",
    "1.7976931348623157e308",
    "5e-324",
    "0",
    "-0.0",
    "-1",
    "4294967296",
    "18446744073709551616",
    "-9223372036854775809",
    "\"x\"",
    "\"\"",
    "true",
    "[]",
    "[nan, 1, \"a\"]",
    "{}",
    "{ a = 1 }",
    "1979-05-27T07:32:00Z",
    "",
];

/// One change to a file's bytes. Positions and line numbers are taken modulo the file's length,
/// so any drawn value applies to any file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Mutation {
    /// Keep the first `at` bytes.
    Truncate(usize),
    /// Flip bit `bit % 8` of the byte at `at`.
    FlipBit {
        /// Byte offset.
        at: usize,
        /// Bit, 0 ..= 7.
        bit: u8,
    },
    /// Set the byte at `at` to `byte`.
    SetByte {
        /// Byte offset.
        at: usize,
        /// The new byte.
        byte: u8,
    },
    /// Delete line `line` (a deleted key, or a table header).
    DeleteLine(usize),
    /// Write line `line` twice (a duplicate key or table).
    DuplicateLine(usize),
    /// Replace the value of the `line`-th `key = value` line by [`HOSTILE_VALUES`]`[value]`.
    SetValue {
        /// Which assignment line, counted from 0 among those of the file.
        line: usize,
        /// Index into [`HOSTILE_VALUES`].
        value: usize,
    },
    /// Insert `bytes` at `at`.
    Insert {
        /// Byte offset.
        at: usize,
        /// The bytes.
        bytes: Vec<u8>,
    },
}

/// `original` with `mutation` applied.
pub fn apply(original: &[u8], mutation: &Mutation) -> Vec<u8> {
    let mut out = original.to_vec();
    let len = out.len().max(1);
    match mutation {
        Mutation::Truncate(at) => out.truncate(at % len),
        Mutation::FlipBit { at, bit } => {
            if let Some(b) = out.get_mut(at % len) {
                *b ^= 1 << (bit % 8);
            }
        }
        Mutation::SetByte { at, byte } => {
            if let Some(b) = out.get_mut(at % len) {
                *b = *byte;
            }
        }
        Mutation::DeleteLine(line) => {
            let lines = split_lines(original);
            let n = line % lines.len().max(1);
            out = lines
                .iter()
                .enumerate()
                .filter(|&(i, _)| i != n)
                .flat_map(|(_, l)| l.iter().copied())
                .collect();
        }
        Mutation::DuplicateLine(line) => {
            let lines = split_lines(original);
            let n = line % lines.len().max(1);
            out = lines
                .iter()
                .enumerate()
                .flat_map(|(i, l)| std::iter::repeat_n(*l, if i == n { 2 } else { 1 }))
                .flat_map(|l| l.iter().copied())
                .collect();
        }
        Mutation::SetValue { line, value } => {
            let lines = split_lines(original);
            let assignments: Vec<usize> = (0..lines.len())
                .filter(|&i| assignment_key(lines[i]).is_some())
                .collect();
            if let Some(&target) = assignments.get(line % assignments.len().max(1)) {
                let value = HOSTILE_VALUES
                    .get(value % HOSTILE_VALUES.len())
                    .copied()
                    .unwrap_or_default();
                out = Vec::with_capacity(original.len() + 32);
                for (i, l) in lines.iter().enumerate() {
                    match (i == target).then(|| l.iter().position(|&b| b == b'=')) {
                        Some(Some(eq)) => {
                            out.extend_from_slice(&l[..=eq]);
                            out.push(b' ');
                            out.extend_from_slice(value.as_bytes());
                            out.push(b'\n');
                        }
                        _ => out.extend_from_slice(l),
                    }
                }
            }
        }
        Mutation::Insert { at, bytes } => {
            let at = at % (out.len() + 1);
            out.splice(at..at, bytes.iter().copied());
        }
    }
    out
}

/// The key of the `line`-th `key = value` line of `text` (counted as
/// [`Mutation::SetValue`] counts them), if the text has any.
pub fn assignment_key_at(text: &[u8], line: usize) -> Option<String> {
    let keys: Vec<String> = split_lines(text)
        .into_iter()
        .filter_map(assignment_key)
        .collect();
    keys.get(line % keys.len().max(1)).cloned()
}

/// The lines of `text`, each with its `'\n'`.
fn split_lines(text: &[u8]) -> Vec<&[u8]> {
    text.split_inclusive(|&b| b == b'\n').collect()
}

/// `key` of a line `key = value` (not a comment, not a table header).
fn assignment_key(line: &[u8]) -> Option<String> {
    let text = std::str::from_utf8(line).ok()?.trim_start();
    if text.starts_with('#') || text.starts_with('[') {
        return None;
    }
    let (key, _) = text.split_once('=')?;
    let key = key.trim();
    (!key.is_empty()).then(|| key.trim_matches('"').to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &[u8] = b"# c\n[a]\nx = 1\ny = \"s\" # note\n";

    #[test]
    fn each_mutation_changes_what_it_says() {
        assert_eq!(apply(TEXT, &Mutation::Truncate(5)), b"# c\n[");
        assert_eq!(
            apply(TEXT, &Mutation::DeleteLine(2)),
            b"# c\n[a]\ny = \"s\" # note\n"
        );
        assert_eq!(
            apply(TEXT, &Mutation::DuplicateLine(1)),
            b"# c\n[a]\n[a]\nx = 1\ny = \"s\" # note\n"
        );
        let nan = HOSTILE_VALUES.iter().position(|v| *v == "nan").unwrap_or(0);
        assert_eq!(
            apply(
                TEXT,
                &Mutation::SetValue {
                    line: 1,
                    value: nan
                }
            ),
            b"# c\n[a]\nx = 1\ny = nan\n"
        );
        assert_eq!(assignment_key_at(TEXT, 1).as_deref(), Some("y"));
        assert_eq!(apply(TEXT, &Mutation::FlipBit { at: 0, bit: 0 })[0], b'"');
        let inserted = apply(
            TEXT,
            &Mutation::Insert {
                at: TEXT.len(),
                bytes: b"z".to_vec(),
            },
        );
        assert_eq!(inserted.last(), Some(&b'z'));
        assert!(apply(b"", &Mutation::DeleteLine(3)).is_empty());
    }
}
