//! Fixed-capacity UTF-8 text for messages.

use iceoryx2::prelude::ZeroCopySend;

/// Capacity in bytes of the text fields of the status messages.
pub const TEXT_CAPACITY: usize = 96;

/// UTF-8 text in a fixed `[u8; N]`, NUL-padded.
///
/// The text runs to the first NUL byte, or fills the whole buffer. Writers truncate on a char
/// boundary, so a buffer written by [`set`](Self::set) always decodes; a reader still checks,
/// because the bytes come from another process.
///
/// ```
/// use shared_types::WireText;
///
/// let mut text = WireText::<6>::default();
/// // "café" is 5 bytes ('é' takes 2); the 3-byte '€' would straddle the end, so it is dropped.
/// assert_eq!(text.set("café€"), 5);
/// assert_eq!(text.as_str(), Ok("café"));
/// ```
#[derive(Clone, Copy, PartialEq, Eq, Hash, ZeroCopySend)]
#[repr(C)]
pub struct WireText<const N: usize> {
    bytes: [u8; N],
}

impl<const N: usize> WireText<N> {
    /// The empty text.
    pub const EMPTY: Self = Self { bytes: [0; N] };

    /// Text holding `s`, truncated as [`set`](Self::set) does.
    pub fn new(s: &str) -> Self {
        let mut text = Self::EMPTY;
        text.set(s);
        text
    }

    /// Replaces the text with the longest prefix of `s` that fits in `N` bytes, ends on a char
    /// boundary and holds no NUL; returns the number of bytes stored. Never allocates.
    pub fn set(&mut self, s: &str) -> usize {
        let s = s.split('\0').next().unwrap_or_default();
        let mut len = s.len().min(N);
        while !s.is_char_boundary(len) {
            len -= 1;
        }
        self.bytes[..len].copy_from_slice(&s.as_bytes()[..len]);
        self.bytes[len..].fill(0);
        len
    }

    /// The text, or the UTF-8 error of a buffer some other writer filled badly.
    pub fn as_str(&self) -> Result<&str, core::str::Utf8Error> {
        core::str::from_utf8(self.content())
    }

    /// The text up to the first invalid byte, for logs and displays that must show something.
    pub fn as_str_lossy(&self) -> &str {
        let content = self.content();
        match core::str::from_utf8(content) {
            Ok(s) => s,
            // Cannot fail: the prefix up to `valid_up_to` is valid UTF-8 by definition.
            Err(e) => core::str::from_utf8(&content[..e.valid_up_to()]).unwrap_or_default(),
        }
    }

    /// The raw buffer, padding included.
    pub const fn as_bytes(&self) -> &[u8; N] {
        &self.bytes
    }

    /// Whether the text is empty.
    pub const fn is_empty(&self) -> bool {
        N == 0 || self.bytes[0] == 0
    }

    /// The bytes before the first NUL.
    fn content(&self) -> &[u8] {
        let len = self.bytes.iter().position(|&b| b == 0).unwrap_or(N);
        &self.bytes[..len]
    }

    /// Decodes for a message accessor, naming the field in the error.
    pub(crate) fn decode(&self, field: &'static str) -> Result<&str, crate::WireError> {
        self.as_str().map_err(|e| crate::WireError::InvalidUtf8 {
            field,
            valid_up_to: e.valid_up_to(),
        })
    }
}

impl<const N: usize> Default for WireText<N> {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl<const N: usize> core::fmt::Debug for WireText<N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        core::fmt::Debug::fmt(self.as_str_lossy(), f)
    }
}

impl<const N: usize> From<&str> for WireText<N> {
    fn from(s: &str) -> Self {
        Self::new(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_text_round_trips_and_pads_with_nul() {
        let mut t = WireText::<TEXT_CAPACITY>::default();
        assert!(t.is_empty());
        assert_eq!(t.set("knot 3 beyond joint limit"), 25);
        assert_eq!(t.as_str(), Ok("knot 3 beyond joint limit"));
        assert!(t.as_bytes()[25..].iter().all(|&b| b == 0));
        assert!(!t.is_empty());
    }

    #[test]
    fn text_that_exactly_fills_the_buffer_needs_no_terminator() {
        let t = WireText::<4>::new("abcd");
        assert_eq!(t.as_str(), Ok("abcd"));
    }

    #[test]
    fn truncation_never_splits_a_char() {
        // "é" is 2 bytes, "€" is 3, "🦀" is 4.
        assert_eq!(WireText::<4>::new("aé€").as_str(), Ok("aé"));
        assert_eq!(WireText::<5>::new("a🦀b").as_str(), Ok("a🦀"));
        assert_eq!(WireText::<4>::new("a🦀b").as_str(), Ok("a"));
        assert_eq!(WireText::<3>::new("🦀").as_str(), Ok(""));
        let long = "ü".repeat(100);
        let t = WireText::<TEXT_CAPACITY>::new(&long);
        assert_eq!(t.as_str().map(str::len), Ok(TEXT_CAPACITY));
    }

    #[test]
    fn a_shorter_set_clears_the_old_tail() {
        let mut t = WireText::<16>::new("a long old text");
        t.set("new");
        assert_eq!(t.as_str(), Ok("new"));
        assert!(t.as_bytes()[3..].iter().all(|&b| b == 0));
    }

    #[test]
    fn set_stops_at_an_embedded_nul() {
        let mut t = WireText::<16>::default();
        assert_eq!(t.set("ab\0cd"), 2);
        assert_eq!(t.as_str(), Ok("ab"));
    }

    #[test]
    fn invalid_utf8_from_another_writer_is_reported_and_lossy_shows_the_valid_prefix() {
        // What a foreign writer could leave: "ok" followed by a lone continuation byte.
        let mut t = WireText::<8>::default();
        let bytes: [u8; 8] = [b'o', b'k', 0x80, b'x', 0, 0, 0, 0];
        t.bytes = bytes;
        assert_eq!(t.as_str().map_err(|e| e.valid_up_to()), Err(2));
        assert_eq!(t.as_str_lossy(), "ok");
        assert_eq!(
            t.decode("TaskStatusV2.message"),
            Err(crate::WireError::InvalidUtf8 {
                field: "TaskStatusV2.message",
                valid_up_to: 2
            })
        );
    }

    mod prop {
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #[test]
            fn stored_text_is_the_longest_fitting_prefix(s in "\\PC{0,60}") {
                let t = WireText::<32>::new(&s);
                let stored = t.as_str().map_err(|e| TestCaseError::fail(e.to_string()))?;
                prop_assert!(s.starts_with(stored));
                prop_assert!(stored.len() <= 32);
                // Longest: the next char of `s`, if any, would not have fitted.
                if let Some(next) = s[stored.len()..].chars().next() {
                    prop_assert!(next == '\0' || stored.len() + next.len_utf8() > 32);
                }
            }
        }
    }
}
