//! The task's account at its end, from what the planner verified itself (never the simulator's
//! truth): `summary.json` for the operator, the demo and the system tests.

use serde::Serialize;
use shared_types::{BlockColor, TaskStep};

use super::Planner;

/// What the planner knows about the task when it ends.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskSummary {
    /// `stack`, `line`, `pick-stack`, `place` or `sky`.
    pub task: String,
    /// Whether the task ended done.
    pub success: bool,
    /// The colours in their slots, in the task's order (a stack: bottom to top).
    pub order: Vec<String>,
    /// From the start to the end (or to now), s.
    pub duration_s: f64,
    /// Slots filled with the right colour.
    pub blocks_placed: usize,
    /// Largest centre offset of a filled slot from where it belongs, as the camera measured it
    /// when the block was placed, mm.
    pub max_misalignment_mm: f64,
    /// Blocks lost on the way: picked (gone from where they were) but not found at the place.
    pub dropped: u32,
    /// Pick-and-place moves made.
    pub moves: u32,
    /// Times the tower fell and was rebuilt from what stood.
    pub rebuilds: u32,
    /// Why it failed (empty when done).
    pub message: String,
    /// The sky: the highest layer the arm places at the site ...
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reachable_layers: Option<u32>,
    /// ... and why the tower stopped where it did (`reach`: at that layer; `blocks`: none
    /// left in view).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sky_limit: Option<&'static str>,
}

impl TaskSummary {
    /// Pretty JSON with a trailing newline.
    pub fn to_json(&self) -> String {
        let mut text = serde_json::to_string_pretty(self).unwrap_or_else(|e| {
            // Serialising plain strings and numbers cannot fail; say so if it ever does.
            format!("{{\"error\": \"summary not serialisable: {e}\"}}")
        });
        text.push('\n');
        text
    }
}

/// The colour names of `colors`.
pub(crate) fn names(colors: impl Iterator<Item = BlockColor>) -> Vec<String> {
    colors.map(|c| c.name().to_owned()).collect()
}

impl Planner {
    /// The task's account: what stands in its slots (as the planner verified it), how long it
    /// took (to the end, or to `now_ns` if it has not ended), what was lost on the way.
    pub fn summary(&self, now_ns: u64) -> TaskSummary {
        let end_ns = self.finished_ns.unwrap_or(now_ns);
        let filled = self.satisfied.min(self.slots.len());
        let max_misalignment_mm = self.slot_offsets[..filled]
            .iter()
            .flatten()
            .copied()
            .fold(0.0, f64::max);
        TaskSummary {
            task: self.task.kind().to_string(),
            success: self.step == TaskStep::Done,
            order: names(self.slots[..filled].iter().map(|s| s.color)),
            duration_s: end_ns.saturating_sub(self.started_ns.unwrap_or(end_ns)) as f64 / 1e9,
            blocks_placed: filled,
            max_misalignment_mm,
            dropped: self.dropped,
            moves: self.moves,
            rebuilds: self.rebuilds,
            message: if self.step == TaskStep::Done {
                String::new()
            } else {
                self.message.clone()
            },
            reachable_layers: self.sky().map(|(layers, _)| layers),
            sky_limit: self.sky().map(|(_, limit)| limit.name()),
        }
    }
}
