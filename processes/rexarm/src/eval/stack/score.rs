//! Whether the world's truth agrees with the task, and the run's figures.

use shared_types::BlockColor;
use task_planner::{PlannerConfig, Task};
use world::{Stack, World};

/// A block of the line is on it when its centre is within this of the line, mm.
pub const LINE_TOLERANCE_MM: f64 = 30.0;
/// A tower fails when a block sits further than this off the one below (the horizontal distance
/// of their centres), mm: issue 14, "a tower fails past 10 mm of offset between neighbours".
pub const MAX_MISALIGNMENT_MM: f64 = 10.0;
/// A tower (or a block of the line) fails when a block tilts further than this from upright,
/// deg: issue 14, "or 3 deg of tilt". The tilt is each block's own (`world::Stack::max_tilt_rad`),
/// not the line through the centres, which leans only through the offsets judged above.
pub const MAX_TILT_DEG: f64 = 3.0;

/// The world's verdict on a task.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldCheck {
    /// The truth agrees with the task.
    pub agrees: bool,
    /// The stack at the stack location, bottom first (stack tasks; empty for the line).
    pub stack: Vec<BlockColor>,
    /// The largest offset of a block of the stack from the one below, mm (stack tasks; `None`
    /// for the line, whose blocks stand apart).
    pub max_misalignment_mm: Option<f64>,
    /// The largest tilt of a block of the stack (or of the line's blocks) from upright, deg.
    pub max_tilt_deg: f64,
    /// What was found, in words.
    pub detail: String,
}

/// Why `stack` fails a judge's limits ([`MAX_MISALIGNMENT_MM`], [`MAX_TILT_DEG`]), if it does.
pub fn tower_fault(stack: &Stack) -> Option<String> {
    let off = stack
        .layers
        .iter()
        .enumerate()
        .skip(1)
        .find(|(_, l)| l.offset_mm > MAX_MISALIGNMENT_MM);
    if let Some((i, l)) = off {
        return Some(format!(
            "layer {} ({}) sits {:.1} mm off the one below (limit {MAX_MISALIGNMENT_MM} mm)",
            i + 1,
            l.color.name(),
            l.offset_mm
        ));
    }
    stack
        .layers
        .iter()
        .enumerate()
        .find(|(_, l)| l.tilt_rad.to_degrees() > MAX_TILT_DEG)
        .map(|(i, l)| {
            format!(
                "layer {} ({}) tilts {:.1} deg (limit {MAX_TILT_DEG} deg)",
                i + 1,
                l.color.name(),
                l.tilt_rad.to_degrees()
            )
        })
}

fn names(colors: &[BlockColor]) -> String {
    let v: Vec<&str> = colors.iter().map(|c| c.name()).collect();
    format!("[{}]", v.join(", "))
}

/// Checks `world` against `task` with colours `colors` (bottom first, or along the line):
/// - stack, pick-stack: the stack at `[task] stack_x_mm, stack_y_mm` is exactly those colours,
///   no block more than [`MAX_MISALIGNMENT_MM`] off the one below, none tilted more than
///   [`MAX_TILT_DEG`] ([`tower_fault`]);
/// - sky: the same, but only as many blocks as `colors` (the layers the planner built; which
///   colours does not matter);
/// - line: for every colour a free block of it within [`LINE_TOLERANCE_MM`] of the line, and
///   those blocks in the colours' order along it, none tilted more than [`MAX_TILT_DEG`].
pub fn check_world(
    task: Task,
    cfg: &PlannerConfig,
    colors: &[BlockColor],
    world: &World,
) -> WorldCheck {
    match task {
        Task::Stack | Task::PickStack(_) | Task::Sky => {
            let tower = world.stack_at(cfg.stack_xy_mm[0], cfg.stack_xy_mm[1]);
            let stack = tower.colors();
            let fault = tower_fault(&tower);
            // The sky's colours are any: its tower must be as high as the planner built it.
            let built = if task == Task::Sky {
                stack.len() == colors.len()
            } else {
                stack == colors
            };
            let agrees = built && fault.is_none();
            let mut detail = format!("the stack is {}, wanted {}", names(&stack), names(colors));
            if let Some(fault) = fault {
                detail = format!("{detail}; {fault}");
            }
            WorldCheck {
                agrees,
                stack,
                max_misalignment_mm: Some(tower.max_misalignment_mm()),
                max_tilt_deg: tower.max_tilt_rad().to_degrees(),
                detail,
            }
        }
        Task::Place { color, xy_mm } => {
            // The block of that colour nearest the spot, free and on the board there.
            let best = world
                .blocks()
                .filter(|b| b.color == color && !b.held)
                .map(|b| {
                    let off = (b.centre_mm[0] - xy_mm[0]).hypot(b.centre_mm[1] - xy_mm[1]);
                    (off, b.tilt_rad.to_degrees())
                })
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let (agrees, detail, tilt) = match best {
                Some((off, tilt)) if off <= LINE_TOLERANCE_MM && tilt <= MAX_TILT_DEG => (
                    true,
                    format!(
                        "{color} is {off:.1} mm from ({:.0}, {:.0})",
                        xy_mm[0], xy_mm[1]
                    ),
                    tilt,
                ),
                Some((off, tilt)) => (
                    false,
                    format!(
                        "{color} is {off:.1} mm from ({:.0}, {:.0}), tilted {tilt:.1} deg",
                        xy_mm[0], xy_mm[1]
                    ),
                    tilt,
                ),
                None => (false, format!("no free {color} block"), 0.0),
            };
            WorldCheck {
                agrees,
                stack: if agrees { vec![color] } else { Vec::new() },
                max_misalignment_mm: None,
                max_tilt_deg: tilt,
                detail,
            }
        }
        Task::Sort => check_sort(cfg, world),
        Task::Line => {
            let line = cfg.tuning.line;
            let (sin, cos) = line.angle_rad.sin_cos();
            let mut along = Vec::with_capacity(colors.len());
            let mut missing = Vec::new();
            let mut worst_tilt: Option<(BlockColor, f64)> = None;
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
                        let off = (-d[0] * sin + d[1] * cos).abs();
                        (off, d[0] * cos + d[1] * sin, b.tilt_rad.to_degrees())
                    })
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                match best {
                    Some((off, a, tilt_deg)) if off <= LINE_TOLERANCE_MM => {
                        along.push(a);
                        if worst_tilt.is_none_or(|(_, t)| tilt_deg > t) {
                            worst_tilt = Some((c, tilt_deg));
                        }
                    }
                    _ => missing.push(c),
                }
            }
            let ordered = along.windows(2).all(|w| w[0] < w[1]);
            let max_tilt_deg = worst_tilt.map_or(0.0, |(_, t)| t);
            let agrees = missing.is_empty() && ordered && max_tilt_deg <= MAX_TILT_DEG;
            let detail = match worst_tilt {
                _ if !missing.is_empty() => format!("not on the line: {}", names(&missing)),
                _ if !ordered => "every colour is on the line, out of order".to_owned(),
                Some((c, t)) if t > MAX_TILT_DEG => format!(
                    "every colour on the line, in order, but {} tilts {t:.1} deg (limit \
                     {MAX_TILT_DEG} deg)",
                    c.name()
                ),
                _ => "every colour on the line, in order".to_owned(),
            };
            WorldCheck {
                agrees,
                stack: Vec::new(),
                max_misalignment_mm: None,
                max_tilt_deg,
                detail,
            }
        }
    }
}

/// A sorted block's yaw is within this of the zone's grid, deg (issue 17: "square").
pub const MAX_SORT_YAW_DEG: f64 = 5.0;

/// Pick 'n sort: every block free, on the board (not on another), inside its colour's zone
/// (the grid of spots grown by half a spacing), at most [`MAX_TILT_DEG`] from flat and
/// [`MAX_SORT_YAW_DEG`] from square to the grid.
fn check_sort(cfg: &PlannerConfig, world: &World) -> WorldCheck {
    let s = cfg.block_size_mm;
    let margin = 0.5
        * (cfg
            .sort
            .warm_spots_mm
            .get(1)
            .zip(cfg.sort.warm_spots_mm.first()))
        .map_or(s, |(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]));
    let inside = |spots: &[[f64; 2]], c: [f64; 3]| {
        let (lo_x, hi_x) = spots
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                (l.min(p[0]), h.max(p[0]))
            });
        let (lo_y, hi_y) = spots
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                (l.min(p[1]), h.max(p[1]))
            });
        c[0] >= lo_x - margin
            && c[0] <= hi_x + margin
            && c[1] >= lo_y - margin
            && c[1] <= hi_y + margin
    };
    let quarter = std::f64::consts::FRAC_PI_2;
    let mut faults = Vec::new();
    let mut worst_tilt: f64 = 0.0;
    for b in world.blocks() {
        let tilt = b.tilt_rad.to_degrees();
        worst_tilt = worst_tilt.max(tilt);
        let turn = ((b.yaw_rad + quarter / 2.0).rem_euclid(quarter) - quarter / 2.0)
            .abs()
            .to_degrees();
        let fault = if b.held {
            Some("still held".to_owned())
        } else if !inside(cfg.sort.spots_of(b.color), b.centre_mm) {
            Some(format!(
                "at ({:.0}, {:.0}) mm, outside its zone",
                b.centre_mm[0], b.centre_mm[1]
            ))
        } else if (b.centre_mm[2] - 0.5 * s).abs() > 0.25 * s {
            Some("not on the board".to_owned())
        } else if tilt > MAX_TILT_DEG {
            Some(format!("tilted {tilt:.1} deg"))
        } else if turn > MAX_SORT_YAW_DEG {
            Some(format!("turned {turn:.1} deg off square"))
        } else {
            None
        };
        if let Some(f) = fault {
            faults.push(format!("{} (block {}) {f}", b.color.name(), b.id));
        }
    }
    WorldCheck {
        agrees: faults.is_empty(),
        stack: Vec::new(),
        max_misalignment_mm: None,
        max_tilt_deg: worst_tilt,
        detail: if faults.is_empty() {
            "every block flat and square in its zone".to_owned()
        } else {
            faults.join("; ")
        },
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
        // The sky: any colours, as high as the planner built (two), not three, not one.
        let misread = [BlockColor::Violet, BlockColor::Blue, BlockColor::Pink];
        assert!(check_world(Task::Sky, &cfg, &misread[..2], &world).agrees);
        assert!(!check_world(Task::Sky, &cfg, &misread, &world).agrees);
        assert!(!check_world(Task::Sky, &cfg, &misread[..1], &world).agrees);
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

    fn layer(offset_mm: f64, tilt_deg: f64) -> world::StackLayer {
        world::StackLayer {
            id: 0,
            color: BlockColor::Green,
            centre_mm: [0.0; 3],
            offset_mm,
            tilt_rad: tilt_deg.to_radians(),
        }
    }

    #[test]
    fn a_tower_fails_past_10_mm_between_neighbours_or_3_deg_of_tilt() {
        let tower = |layers| Stack { layers };
        let ok = |layers| tower_fault(&tower(layers)).is_none();
        // The first layer's offset is from the stack site, not a neighbour: not judged.
        assert!(ok(vec![layer(25.0, 0.0), layer(9.0, 0.0)]));
        assert!(ok(vec![layer(0.0, 0.0), layer(10.0, 0.0), layer(9.9, 0.0)]));
        let e = tower_fault(&tower(vec![
            layer(0.0, 0.0),
            layer(9.0, 0.0),
            layer(11.0, 0.0),
        ]))
        .unwrap();
        assert!(e.contains("layer 3") && e.contains("11.0 mm"), "{e}");
        assert!(ok(vec![layer(0.0, 2.9), layer(0.0, 2.9)]));
        let e = tower_fault(&tower(vec![layer(0.0, 3.1), layer(0.0, 0.0)])).unwrap();
        assert!(e.contains("layer 1") && e.contains("3.1 deg"), "{e}");
        assert!(!ok(vec![layer(0.0, 0.0), layer(2.0, 3.1)]));
    }

    #[test]
    fn the_world_fails_a_tower_with_a_block_11_mm_off_and_passes_one_9_mm_off() {
        let cell = cell();
        let cfg = PlannerConfig::from_cell(&cell, task_planner::Tuning::default()).unwrap();
        let wcfg = WorldConfig::from_cell(&cell).unwrap();
        let [x, y] = cfg.stack_xy_mm;
        let s = cfg.block_size_mm;
        let colors = [BlockColor::Red, BlockColor::Blue, BlockColor::Green];
        for (dx, passes) in [(9.0, true), (11.0, false)] {
            let block = |color, dx: f64, layer: f64| BlockSpec {
                color,
                centre_mm: [x + dx, y, (layer + 0.5) * s],
                yaw_rad: 0.0,
            };
            let scene = Scene {
                blocks: vec![
                    block(colors[0], 0.0, 0.0),
                    block(colors[1], dx, 1.0),
                    block(colors[2], dx, 2.0),
                ],
            };
            let mut world = World::new(&wcfg, &scene).unwrap();
            assert!(world.settle(1.0).unwrap());
            let c = check_world(Task::PickStack(colors), &cfg, &colors, &world);
            assert_eq!(c.stack, colors, "{}", c.detail);
            let off = c.max_misalignment_mm.unwrap();
            assert!((off - dx).abs() < 0.5, "{off} for {dx}");
            assert!(c.max_tilt_deg < 0.5, "{}", c.max_tilt_deg);
            assert_eq!(c.agrees, passes, "{dx} mm: {}", c.detail);
            if !passes {
                assert!(c.detail.contains("layer 2 (blue)"), "{}", c.detail);
            }
        }
    }
}
