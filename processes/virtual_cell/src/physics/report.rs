//! What the world leaves for the evaluation: one JSON line per event
//! (`RUN_DIR/world_events.jsonl`) and the summary at exit (`RUN_DIR/world_summary.json`).

use serde::Serialize;
use serde_json::{Value, json};
use world::{KnockCause, World, WorldEvent};

use super::driver::TimedEvent;

/// The event log's file name in the run directory.
pub const EVENTS_FILE: &str = "world_events.jsonl";
/// The summary's file name in the run directory.
pub const SUMMARY_FILE: &str = "world_summary.json";

/// One event as a JSON object: `t_ns` (cell clock), `world_s` (the world's own time), `event`
/// (`grasped`, `released`, `dropped`, `knocked`, `crash`), `block` (id) and `color` (null for a
/// crash), and per kind: `offset_mm`, `coverage` (grasped); `reason` (dropped: `peeled`, `slid`,
/// `struck`); `cause` (`arm`, `picking` (a nudge of the block being picked), `block`, `unknown`), `by_block` (the block that did it, or null),
/// `moved_mm`, `turned_deg` (knocked); `solid`, `with` (`board` or a solid), `depth_mm` (crash).
pub fn event_json(e: &TimedEvent, world: &World) -> Value {
    let id = e.event.id();
    let color = id.and_then(|id| world.block(id)).map(|b| b.color.name());
    let mut v = match e.event {
        WorldEvent::Grasped {
            time_s,
            offset_mm,
            coverage,
            ..
        } => json!({"event": "grasped", "world_s": time_s, "offset_mm": offset_mm,
                    "coverage": coverage}),
        WorldEvent::Released { time_s, .. } => json!({"event": "released", "world_s": time_s}),
        WorldEvent::Dropped { time_s, reason, .. } => {
            json!({"event": "dropped", "world_s": time_s, "reason": reason.name()})
        }
        WorldEvent::Knocked {
            time_s,
            cause,
            moved_mm,
            turned_rad,
            ..
        } => {
            let (cause, by) = match cause {
                KnockCause::Arm => ("arm", None),
                KnockCause::Picking => ("picking", None),
                KnockCause::Block(j) => ("block", Some(j)),
                KnockCause::Unknown => ("unknown", None),
            };
            json!({"event": "knocked", "world_s": time_s, "cause": cause, "by_block": by,
                   "moved_mm": moved_mm, "turned_deg": turned_rad.to_degrees()})
        }
        WorldEvent::Crash {
            time_s,
            solid,
            other,
            depth_mm,
        } => json!({"event": "crash", "world_s": time_s, "solid": solid.name(),
                    "with": other.name(), "depth_mm": depth_mm}),
    };
    if let Some(map) = v.as_object_mut() {
        map.insert("t_ns".into(), json!(e.t_ns));
        map.insert("block".into(), json!(id));
        map.insert("color".into(), json!(color));
    }
    v
}

/// One process that had a subscriber on `sim/truth` (seen through iceoryx2's port list).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub struct TruthReader {
    /// Its pid.
    pub pid: i32,
    /// Its name (`/proc/PID/comm`), empty if it was gone when looked up.
    pub process: String,
}

/// The event counts in the summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct SummaryCounts {
    /// Grips formed.
    pub grasped: u32,
    /// Blocks let go with the vacuum off.
    pub released: u32,
    /// Blocks lost with the vacuum on.
    pub dropped: u32,
    /// Blocks knocked off their rest pose.
    pub knocked: u32,
    /// Crashes of the arm into the board, the base or itself.
    pub crashes: u32,
}

/// The final stack at the task's stack location.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SummaryStack {
    /// `[task] stack_x_mm`.
    pub x_mm: f64,
    /// `[task] stack_y_mm`.
    pub y_mm: f64,
    /// Colours bottom to top.
    pub colors: Vec<String>,
    /// Block ids bottom to top.
    pub ids: Vec<usize>,
    /// Largest offset of a layer from the one below, mm (0 for fewer than two layers).
    pub max_misalignment_mm: f64,
    /// Largest tilt of a layer, deg.
    pub max_tilt_deg: f64,
}

/// A block's final pose.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SummaryBlock {
    /// Id (index in the scene).
    pub id: usize,
    /// Colour.
    pub color: String,
    /// Centre, mm.
    pub centre_mm: [f64; 3],
    /// Yaw folded to -45..45, deg.
    pub yaw_deg: f64,
    /// Tilt from upright, deg.
    pub tilt_deg: f64,
    /// Held by the cup.
    pub held: bool,
    /// At rest.
    pub at_rest: bool,
}

/// `world_summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorldSummary {
    /// The scene's name (as in the logs).
    pub scene: String,
    /// The world's time at the end: the sum of its steps, s.
    pub world_time_s: f64,
    /// Steps taken.
    pub steps: u64,
    /// Cell time skipped after stalls, ms.
    pub skipped_ms: f64,
    /// Event counts.
    pub counts: SummaryCounts,
    /// The block the cup held at the end.
    pub held: Option<usize>,
    /// The stack at `[task]`.
    pub stack: SummaryStack,
    /// Every block at the end.
    pub blocks: Vec<SummaryBlock>,
    /// Processes seen subscribed to `sim/truth` during the run (empty without the camera).
    pub truth_readers: Vec<TruthReader>,
    /// Why the world stopped: `signal` or the error.
    pub stopped: String,
}

impl WorldSummary {
    /// The summary of `world` with its stack at `stack_xy_mm`.
    pub fn of(
        world: &World,
        scene: &str,
        stack_xy_mm: [f64; 2],
        steps: u64,
        skipped_ns: u64,
        truth_readers: Vec<TruthReader>,
        stopped: String,
    ) -> Self {
        let c = world.counts();
        let stack = world.stack_at(stack_xy_mm[0], stack_xy_mm[1]);
        let max_tilt = stack.layers.iter().map(|l| l.tilt_rad).fold(0.0, f64::max);
        Self {
            scene: scene.to_owned(),
            world_time_s: world.time_s(),
            steps,
            skipped_ms: skipped_ns as f64 / 1e6,
            counts: SummaryCounts {
                grasped: c.grasped,
                released: c.released,
                dropped: c.dropped,
                knocked: c.knocked,
                crashes: c.crashes,
            },
            held: world.held(),
            stack: SummaryStack {
                x_mm: stack_xy_mm[0],
                y_mm: stack_xy_mm[1],
                colors: stack.colors().iter().map(|c| c.name().to_owned()).collect(),
                ids: stack.layers.iter().map(|l| l.id).collect(),
                max_misalignment_mm: stack.max_misalignment_mm(),
                max_tilt_deg: max_tilt.to_degrees(),
            },
            blocks: world
                .blocks()
                .map(|b| SummaryBlock {
                    id: b.id,
                    color: b.color.name().to_owned(),
                    centre_mm: b.centre_mm,
                    yaw_deg: b.yaw_rad.to_degrees(),
                    tilt_deg: b.tilt_rad.to_degrees(),
                    held: b.held,
                    at_rest: b.at_rest,
                })
                .collect(),
            truth_readers,
            stopped,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::BlockColor;
    use world::{BlockSpec, DropReason, Scene, WorldConfig};

    fn world() -> World {
        let config = WorldConfig::default_cell();
        let at = |color, x, z| BlockSpec {
            color,
            centre_mm: [x, 0.0, z],
            yaw_rad: 0.0,
        };
        let scene = Scene {
            blocks: vec![
                at(BlockColor::Black, 150.0, 17.5),
                at(BlockColor::Red, 150.0, 52.5),
                at(BlockColor::Green, -150.0, 17.5),
            ],
        };
        let mut w = World::new(&config, &scene).unwrap();
        assert!(w.settle(1.0).unwrap());
        w
    }

    #[test]
    fn events_are_json_lines_with_block_colour_and_times() {
        let w = world();
        let e = TimedEvent {
            t_ns: 7,
            event: WorldEvent::Knocked {
                time_s: 1.5,
                id: 1,
                cause: KnockCause::Block(0),
                moved_mm: 4.0,
                turned_rad: 0.1,
            },
        };
        let v = event_json(&e, &w);
        assert_eq!(v["event"], "knocked");
        assert_eq!(
            (v["t_ns"].as_u64(), v["block"].as_u64()),
            (Some(7), Some(1))
        );
        assert_eq!(
            (v["color"].as_str(), v["cause"].as_str()),
            (Some("red"), Some("block"))
        );
        assert_eq!(v["by_block"].as_u64(), Some(0));
        let line = serde_json::to_string(&v).unwrap();
        assert!(!line.contains('\n'));
        let d = event_json(
            &TimedEvent {
                t_ns: 9,
                event: WorldEvent::Dropped {
                    time_s: 2.0,
                    id: 2,
                    reason: DropReason::Peeled,
                },
            },
            &w,
        );
        assert_eq!(
            (d["reason"].as_str(), d["color"].as_str()),
            (Some("peeled"), Some("green"))
        );
    }

    #[test]
    fn the_summary_names_the_stack_bottom_to_top() {
        let w = world();
        let s = WorldSummary::of(&w, "test", [150.0, 0.0], 9, 0, Vec::new(), "signal".into());
        assert_eq!(s.steps, 9);
        assert_eq!(s.stack.colors, ["black", "red"]);
        assert_eq!(s.stack.ids, [0, 1]);
        assert!(s.stack.max_misalignment_mm < 0.5, "{:?}", s.stack);
        assert_eq!(s.blocks.len(), 3);
        assert_eq!(s.counts.knocked, 0);
        let text = serde_json::to_string_pretty(&s).unwrap();
        assert!(text.contains("\"max_misalignment_mm\""), "{text}");
    }
}
