//! The fleet's key expressions: everything of one cell lives under `rexarm/<cell-id>/`.
//!
//! | key | what |
//! |---|---|
//! | `rexarm/<cell>/arm/state` | the servo loop's arm state, decimated |
//! | `rexarm/<cell>/arm/status` | the servo loop's status (mode, faults, lease, plans) |
//! | `rexarm/<cell>/vision/blocks` | the detector's blocks |
//! | `rexarm/<cell>/task/status` | the planner's task and step |
//! | `rexarm/<cell>/camera/jpeg` | the camera's RGB image, JPEG |
//! | `rexarm/<cell>/gateway` | the gateway's liveliness token (present while it is connected) |
//! | `rexarm/<cell>/cmd/<command>` | commands, as queries (see [`crate::core::command`]) |

use core::fmt;

/// The first chunk of every key.
pub const ROOT: &str = "rexarm";
/// Longest cell id, characters.
pub const CELL_ID_MAX_CHARS: usize = 32;

/// A cell id that is not one chunk of a key expression.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CellIdError {
    /// Empty or too long.
    #[error("cell id {given:?}: {chars} characters, expected 1 to {CELL_ID_MAX_CHARS}")]
    Length {
        /// What was given.
        given: String,
        /// Its length.
        chars: usize,
    },
    /// A character a key chunk may not hold, or that would be a wildcard.
    #[error(
        "cell id {given:?}: character {bad:?} is not allowed (letters, digits, `-` and `_` only: \
         no `/`, `*`, `$`, `#` or `?`, which would reach other cells' keys)"
    )]
    Character {
        /// What was given.
        given: String,
        /// The first character refused.
        bad: char,
    },
}

/// One cell's id: letters, digits, `-` and `_`, so it is exactly one chunk of a key and never a
/// wildcard (a gateway of cell `*` would answer every cell's commands).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct CellId(String);

impl CellId {
    /// Checks `given`.
    ///
    /// # Errors
    ///
    /// [`CellIdError`] naming the length or the character refused.
    pub fn new(given: &str) -> Result<Self, CellIdError> {
        let chars = given.chars().count();
        if chars == 0 || chars > CELL_ID_MAX_CHARS {
            return Err(CellIdError::Length {
                given: given.to_owned(),
                chars,
            });
        }
        if let Some(bad) = given
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || *c == '-' || *c == '_'))
        {
            return Err(CellIdError::Character {
                given: given.to_owned(),
                bad,
            });
        }
        Ok(Self(given.to_owned()))
    }

    /// The id.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for CellId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl core::str::FromStr for CellId {
    type Err = CellIdError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::new(s)
    }
}

/// The keys of one cell.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    cell: CellId,
    /// `rexarm/<cell>/arm/state`.
    pub arm_state: String,
    /// `rexarm/<cell>/arm/status`.
    pub arm_status: String,
    /// `rexarm/<cell>/vision/blocks`.
    pub vision_blocks: String,
    /// `rexarm/<cell>/task/status`.
    pub task_status: String,
    /// `rexarm/<cell>/camera/jpeg`.
    pub camera_jpeg: String,
    /// `rexarm/<cell>/gateway`: the liveliness token.
    pub alive: String,
    /// `rexarm/<cell>/cmd/**`: what the queryable answers.
    pub commands: String,
    command_prefix: String,
}

impl Keys {
    /// The keys of `cell`.
    pub fn new(cell: &CellId) -> Self {
        let base = format!("{ROOT}/{cell}");
        Self {
            cell: cell.clone(),
            arm_state: format!("{base}/arm/state"),
            arm_status: format!("{base}/arm/status"),
            vision_blocks: format!("{base}/vision/blocks"),
            task_status: format!("{base}/task/status"),
            camera_jpeg: format!("{base}/camera/jpeg"),
            alive: format!("{base}/gateway"),
            commands: format!("{base}/cmd/**"),
            command_prefix: format!("{base}/cmd/"),
        }
    }

    /// The cell.
    pub fn cell(&self) -> &CellId {
        &self.cell
    }

    /// The command a query's key names (`stop`, `task/pause`, ...): what follows
    /// `rexarm/<cell>/cmd/`; `None` when the key is not a command of this cell (another cell's,
    /// or a wildcard query such as `rexarm/*/cmd/stop`, which this gateway never answers).
    pub fn command_of<'k>(&self, key: &'k str) -> Option<&'k str> {
        key.strip_prefix(&self.command_prefix)
            .filter(|rest| !rest.is_empty() && !rest.contains(['*', '$', '#', '?']))
    }

    /// `rexarm/<cell>/cmd/<command>`.
    pub fn command_key(&self, command: &str) -> String {
        format!("{}{command}", self.command_prefix)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_id_is_one_plain_chunk() {
        assert_eq!(CellId::new("A").unwrap().as_str(), "A");
        assert!(CellId::new("lab-2_east").is_ok());
        for bad in ["", "a/b", "*", "**", "a$*", "x#", "q?", "a b"] {
            assert!(CellId::new(bad).is_err(), "{bad:?} accepted");
        }
        let e = CellId::new("a/b").unwrap_err().to_string();
        assert!(e.contains("'/'"), "{e}");
        assert!(CellId::new(&"x".repeat(33)).is_err());
    }

    #[test]
    fn keys_sit_under_the_cell_and_only_its_own_commands_are_read() {
        let k = Keys::new(&CellId::new("A").unwrap());
        assert_eq!(k.arm_state, "rexarm/A/arm/state");
        assert_eq!(k.commands, "rexarm/A/cmd/**");
        assert_eq!(k.command_of("rexarm/A/cmd/stop"), Some("stop"));
        assert_eq!(k.command_of("rexarm/A/cmd/task/pause"), Some("task/pause"));
        assert_eq!(k.command_of("rexarm/B/cmd/stop"), None);
        assert_eq!(k.command_of("rexarm/AB/cmd/stop"), None);
        assert_eq!(k.command_of("rexarm/A/cmd/"), None);
        assert_eq!(k.command_of("rexarm/A/cmd/*"), None);
        // A wildcard cell (which a router without --roles delivers to every gateway).
        assert_eq!(k.command_of("rexarm/*/cmd/stop"), None);
        assert_eq!(k.command_key("estop"), "rexarm/A/cmd/estop");
    }
}
