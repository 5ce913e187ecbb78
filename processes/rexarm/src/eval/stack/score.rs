//! Whether the world's truth agrees with the task, and the run's figures.

use shared_types::BlockColor;
use task_planner::{PlannerConfig, Task};
use world::World;

/// A block of the line is on it when its centre is within this of the line, mm.
pub const LINE_TOLERANCE_MM: f64 = 30.0;

/// The world's verdict on a task.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldCheck {
    /// The truth agrees with the task.
    pub agrees: bool,
    /// The stack at the stack location, bottom first (stack tasks; empty for the line).
    pub stack: Vec<BlockColor>,
    /// What was found, in words.
    pub detail: String,
}

fn names(colors: &[BlockColor]) -> String {
    let v: Vec<&str> = colors.iter().map(|c| c.name()).collect();
    format!("[{}]", v.join(", "))
}

/// Checks `world` against `task` with colours `colors` (bottom first, or along the line):
/// - stack, pick-stack: the stack at `[task] stack_x_mm, stack_y_mm` is exactly those colours;
/// - line: for every colour a free block of it within [`LINE_TOLERANCE_MM`] of the line, and
///   those blocks in the colours' order along it.
pub fn check_world(
    task: Task,
    cfg: &PlannerConfig,
    colors: &[BlockColor],
    world: &World,
) -> WorldCheck {
    match task {
        Task::Stack | Task::PickStack(_) => {
            let stack = world
                .stack_at(cfg.stack_xy_mm[0], cfg.stack_xy_mm[1])
                .colors();
            let agrees = stack == colors;
            let detail = format!("the stack is {}, wanted {}", names(&stack), names(colors));
            WorldCheck {
                agrees,
                stack,
                detail,
            }
        }
        Task::Line => {
            let line = cfg.tuning.line;
            let (sin, cos) = line.angle_rad.sin_cos();
            let mut along = Vec::with_capacity(colors.len());
            let mut missing = Vec::new();
            for &c in colors {
                // The block of this colour nearest the line, if near enough.
                let best = world
                    .blocks()
                    .filter(|b| b.color == c && !b.held)
                    .map(|b| {
                        let d = [
                            b.centre_mm[0] - line.centre_mm[0],
                            b.centre_mm[1] - line.centre_mm[1],
                        ];
                        ((-d[0] * sin + d[1] * cos).abs(), d[0] * cos + d[1] * sin)
                    })
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                match best {
                    Some((off, a)) if off <= LINE_TOLERANCE_MM => along.push(a),
                    _ => missing.push(c),
                }
            }
            let ordered = along.windows(2).all(|w| w[0] < w[1]);
            let agrees = missing.is_empty() && ordered;
            let detail = if !missing.is_empty() {
                format!("not on the line: {}", names(&missing))
            } else if !ordered {
                "every colour is on the line, out of order".to_owned()
            } else {
                "every colour on the line, in order".to_owned()
            };
            WorldCheck {
                agrees,
                stack: Vec::new(),
                detail,
            }
        }
    }
}

/// The `q`-quantile of sorted `values` (nearest rank: the smallest value with at least `q` of
/// them at or below it); `None` when empty.
pub fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = (q * sorted.len() as f64).ceil().max(1.0) as usize;
    sorted.get(rank.min(sorted.len()) - 1).copied()
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::{BlockSpec, Scene, WorldConfig};

    #[test]
    fn quantiles_are_nearest_rank() {
        assert_eq!(quantile(&[], 0.5), None);
        assert_eq!(quantile(&[3.0], 0.9), Some(3.0));
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.5), Some(5.0));
        assert_eq!(quantile(&v, 0.9), Some(9.0));
        assert_eq!(quantile(&v, 1.0), Some(10.0));
    }

    fn cell() -> rt_config::CellConfig {
        rt_config::CellConfig::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/cell.toml"
        ))
        .unwrap()
    }

    #[test]
    fn the_world_decides_stacks_and_lines() {
        let cell = cell();
        let cfg = PlannerConfig::from_cell(&cell, task_planner::Tuning::default()).unwrap();
        let wcfg = WorldConfig::from_cell(&cell).unwrap();
        let [x, y] = cfg.stack_xy_mm;
        let s = cfg.block_size_mm;
        let block = |color, centre_mm| BlockSpec {
            color,
            centre_mm,
            yaw_rad: 0.0,
        };
        let scene = Scene {
            blocks: vec![
                block(BlockColor::Red, [x, y, s / 2.0]),
                block(BlockColor::Blue, [x, y, 1.5 * s]),
                block(BlockColor::Green, [-150.0, 100.0, s / 2.0]),
            ],
        };
        let mut world = World::new(&wcfg, &scene).unwrap();
        assert!(world.settle(1.0).unwrap());
        let colors = [BlockColor::Red, BlockColor::Blue, BlockColor::Green];
        let c = check_world(Task::PickStack(colors), &cfg, &colors, &world);
        assert!(!c.agrees);
        assert_eq!(c.stack, [BlockColor::Red, BlockColor::Blue]);
        assert!(c.detail.contains("[red, blue]"), "{}", c.detail);
        let c = check_world(Task::PickStack(colors), &cfg, &colors[..2], &world);
        assert!(c.agrees, "{}", c.detail);
        // A line along +y through the line's centre: red then blue along it, green far away
        // (on the other side of the base).
        let line = cfg.tuning.line;
        let far_x = -line.centre_mm[0];
        let scene = Scene {
            blocks: vec![
                block(BlockColor::Red, [line.centre_mm[0] + 5.0, -45.0, s / 2.0]),
                block(BlockColor::Blue, [line.centre_mm[0] - 5.0, 45.0, s / 2.0]),
                block(BlockColor::Green, [far_x, 100.0, s / 2.0]),
            ],
        };
        let mut world = World::new(&wcfg, &scene).unwrap();
        assert!(world.settle(1.0).unwrap());
        let two = [BlockColor::Red, BlockColor::Blue];
        assert!(check_world(Task::Line, &cfg, &two, &world).agrees);
        let back = [BlockColor::Blue, BlockColor::Red];
        assert!(!check_world(Task::Line, &cfg, &back, &world).agrees);
        let c = check_world(Task::Line, &cfg, &colors, &world);
        assert!(!c.agrees);
        assert!(c.detail.contains("green"), "{}", c.detail);
    }
}
