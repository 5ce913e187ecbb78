//! The three tasks as goals (slots to fill), and the decision that compares a goal with what the
//! camera sees and picks the next move.
//!
//! The decision reads the whole picture each time, so the planner can start (or restart) from
//! any state, and a fallen tower, a missed grasp or an offset placement are simply what the next
//! picture shows. Its one memory is what the camera cannot see: the layers under the top of the
//! stack (seed Eq. 12 gives their number from the height; their colours are the ones the planner
//! verified there before, or, after a restart, the ones nowhere else in view).

use shared_types::{BlockColor, TaskKind};

use crate::config::PlannerConfig;
use crate::scene::{Scene, Seen, dist};

/// What the planner is asked to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Task {
    /// Task 3, "Stack 'em high": every colour of `[blocks] colors` in one stack, in order.
    Stack,
    /// Task 2, "Line 'em up": every colour in a line, in order.
    Line,
    /// Task 1, "Pick 'n stack": three given colours stacked, bottom first.
    PickStack([BlockColor; 3]),
    /// One block of `color` set on the board at `xy_mm` (world x, y), square to the axes.
    Place {
        /// Its colour.
        color: BlockColor,
        /// Where it goes, world x, y, mm.
        xy_mm: [f64; 2],
    },
    /// "To the sky": one tower at the stack location, as high as the arm can place, of any
    /// colours; its layers' colours are bound to the loose blocks in view as the tower grows
    /// ([`sky_slots`](crate::sky_slots)).
    Sky,
    /// "Pick 'n sort": every block in view to a spot of its colour's zone (`[sort]`), flat and
    /// square; the slots are bound to the blocks seen ([`sort_slots`](crate::sort_slots)).
    Sort,
}

impl Task {
    /// The wire code of the task.
    pub const fn kind(&self) -> TaskKind {
        match self {
            Self::Stack => TaskKind::Stack,
            Self::Line => TaskKind::Line,
            Self::PickStack(_) => TaskKind::PickStack,
            Self::Place { .. } => TaskKind::Place,
            Self::Sky => TaskKind::Sky,
            Self::Sort => TaskKind::Sort,
        }
    }

    /// Whether the slots form one stack (each on the one before) rather than a row on the board.
    pub const fn stacked(&self) -> bool {
        !matches!(self, Self::Line | Self::Place { .. } | Self::Sort)
    }

    /// The slots to fill, in order (none yet for the sky: bound to what the camera sees).
    pub fn slots(&self, cfg: &PlannerConfig) -> Vec<Slot> {
        let stack = |colors: &[BlockColor]| -> Vec<Slot> {
            colors
                .iter()
                .enumerate()
                .map(|(k, &color)| Slot {
                    color,
                    xy_mm: cfg.stack_xy_mm,
                    // At most eight colours: the cast cannot truncate.
                    layer: k as u32 + 1,
                    yaw_rad: 0.0,
                })
                .collect()
        };
        match self {
            Self::Sky | Self::Sort => Vec::new(),
            Self::Stack => stack(&cfg.colors),
            Self::PickStack(colors) => stack(colors),
            Self::Place { color, xy_mm } => vec![Slot {
                color: *color,
                xy_mm: *xy_mm,
                layer: 1,
                yaw_rad: 0.0,
            }],
            Self::Line => {
                let line = &cfg.tuning.line;
                let (sin, cos) = line.angle_rad.sin_cos();
                let n = cfg.colors.len() as f64;
                cfg.colors
                    .iter()
                    .enumerate()
                    .map(|(k, &color)| {
                        let offset = (k as f64 - (n - 1.0) / 2.0) * line.spacing_mm;
                        Slot {
                            color,
                            xy_mm: [
                                line.centre_mm[0] + offset * cos,
                                line.centre_mm[1] + offset * sin,
                            ],
                            layer: 1,
                            yaw_rad: line.angle_rad,
                        }
                    })
                    .collect()
            }
        }
    }
}

/// One place of the goal: a colour at a location and layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slot {
    /// The colour that belongs here.
    pub color: BlockColor,
    /// Where, world x and y, mm.
    pub xy_mm: [f64; 2],
    /// Layer, 1 = on the board.
    pub layer: u32,
    /// Yaw the block is set down at, rad (top placements; side placements face the base).
    pub yaw_rad: f64,
}

/// Why a block is moved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Purpose {
    /// Into slot `slot`.
    Place {
        /// Index into the task's slots.
        slot: usize,
    },
    /// Into slot `slot` again: it is there but off by more than the tolerance.
    Fix {
        /// Index into the task's slots.
        slot: usize,
    },
    /// Out of the way (unstacking an input, clearing a slot), to a free spot.
    Clear,
}

/// Where a moved block goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dest {
    /// Centre, world x and y, mm.
    pub xy_mm: [f64; 2],
    /// Layer, 1 = on the board.
    pub layer: u32,
    /// Measured height of what it will stand on, mm (seed Eq. 12's stack height; 0 = board).
    pub support_z_mm: f64,
    /// Yaw to set it down at, rad.
    pub yaw_rad: f64,
}

/// One pick and place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    /// The block as last seen.
    pub block: Seen,
    /// Where it goes.
    pub dest: Dest,
    /// Why.
    pub purpose: Purpose,
}

/// The outcome of comparing the goal with a picture.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    /// Every slot holds its colour.
    Done,
    /// The next move.
    Move(Move),
    /// A needed colour is nowhere in view.
    Missing(BlockColor),
    /// A block has to go aside but no free spot is left.
    NoRoom,
}

/// The decision and how far the goal is met.
#[derive(Debug, Clone, PartialEq)]
pub struct Assessment {
    /// Slots holding their colour (for a stack, the correct layers from the bottom).
    pub satisfied: usize,
    /// What to do next.
    pub decision: Decision,
}

/// A slot filled by a block the camera cannot see (under the top of the stack).
const HIDDEN: Option<usize> = Some(usize::MAX);

/// Compares `slots` with `scene` and picks the next move. `believed` is how many layers of a
/// stack the planner verified before (they may be hidden now); `skip` lists blocks (by
/// position) whose moves could not be planned this time; they are not chosen again.
pub fn assess(
    slots: &[Slot],
    stacked: bool,
    scene: &Scene,
    cfg: &PlannerConfig,
    believed: usize,
    skip: &[[f64; 2]],
) -> Assessment {
    let s = cfg.block_size_mm;
    let tol = cfg.tuning.place_tolerance_mm;
    // A block whose centre is this near a slot's is in its way (or fills it).
    let reach = 1.15 * s + tol;
    let holds = |b: &Seen, slot: &Slot| {
        b.color == slot.color
            && b.distance_xy(slot.xy_mm) <= slot_tolerance_mm(cfg, slot.layer)
            && (b.top_mm[2] - f64::from(slot.layer) * s).abs() < s / 3.0
    };
    // Which block (index) fills each slot; a stack counts only from the bottom up, and the
    // layers under its top are hidden.
    let mut used: Vec<Option<usize>> = vec![None; slots.len()];
    let hidden = if stacked {
        hidden_layers(slots, scene, cfg, believed)
    } else {
        0
    };
    used[..hidden].fill(HIDDEN);
    for (k, slot) in slots.iter().enumerate().skip(hidden) {
        if stacked && k > 0 && used[k - 1].is_none() {
            break;
        }
        used[k] = scene
            .blocks
            .iter()
            .enumerate()
            .position(|(i, b)| holds(b, slot) && !used.contains(&Some(i)));
    }
    let satisfied = used.iter().filter(|u| u.is_some()).count();
    let Some(next) = used.iter().position(Option::is_none) else {
        return Assessment {
            satisfied,
            decision: Decision::Done,
        };
    };
    let slot = slots[next];
    let is_used = |i: usize| used.contains(&Some(i));
    let skipped = |b: &Seen| skip.iter().any(|&p| b.distance_xy(p) < 1.0);
    let avoid: Vec<[f64; 2]> = slots.iter().map(|sl| sl.xy_mm).collect();
    let decision = |m: Move| Assessment {
        satisfied,
        decision: Decision::Move(m),
    };
    let clear = |index: usize| -> Assessment {
        match scene.free_spot(cfg, &avoid) {
            Some(xy) => decision(Move {
                block: scene.blocks[index],
                dest: Dest {
                    xy_mm: xy,
                    layer: 1,
                    support_z_mm: 0.0,
                    yaw_rad: 0.0,
                },
                purpose: Purpose::Clear,
            }),
            None => Assessment {
                satisfied,
                decision: Decision::NoRoom,
            },
        }
    };
    let support_z = scene.height_at(slot.xy_mm, s);
    let dest = Dest {
        xy_mm: slot.xy_mm,
        layer: slot.layer,
        support_z_mm: if slot.layer > 1 { support_z } else { 0.0 },
        yaw_rad: slot.yaw_rad,
    };

    // 0. A line: a column (two or more high) in any open slot's way goes first, topmost first.
    // It must go anyway, and the arm placing a block in the slot beside it brushes it.
    if !stacked {
        let column = scene
            .blocks
            .iter()
            .enumerate()
            .filter(|&(i, b)| !is_used(i) && !skipped(b) && b.top_mm[2] > 1.5 * s)
            .filter(|&(_, b)| {
                slots
                    .iter()
                    .zip(&used)
                    .any(|(sl, u)| u.is_none() && b.distance_xy(sl.xy_mm) < reach)
            })
            .max_by(|a, b| a.1.top_mm[2].total_cmp(&b.1.top_mm[2]));
        if let Some((i, _)) = column {
            return clear(i);
        }
    }

    // 1. Anything in the slot's way (above the correct layers, or beside them), topmost first.
    let floor_z = f64::from(slot.layer - 1) * s + s / 3.0;
    let obstruction = scene
        .blocks
        .iter()
        .enumerate()
        .filter(|&(i, b)| !is_used(i) && b.distance_xy(slot.xy_mm) < reach && b.top_mm[2] > floor_z)
        .max_by(|a, b| a.1.top_mm[2].total_cmp(&b.1.top_mm[2]));
    if let Some((i, b)) = obstruction {
        let only_one = scene
            .blocks
            .iter()
            .enumerate()
            .filter(|&(j, o)| {
                !is_used(j) && o.distance_xy(slot.xy_mm) < reach && o.top_mm[2] > floor_z
            })
            .count()
            == 1;
        let right_layer = (b.top_mm[2] - f64::from(slot.layer) * s).abs() < s / 3.0;
        if b.color == slot.color && only_one && right_layer && !skipped(b) {
            return decision(Move {
                block: *b,
                dest: Dest {
                    support_z_mm: if slot.layer > 1 { b.top_mm[2] - s } else { 0.0 },
                    ..dest
                },
                purpose: Purpose::Fix { slot: next },
            });
        }
        return clear(i);
    }

    // 2. The nearest free block of the colour; if all are buried, unstack the least buried.
    let candidates: Vec<usize> = (0..scene.blocks.len())
        .filter(|&i| !is_used(i) && scene.blocks[i].color == slot.color)
        .filter(|&i| !skipped(&scene.blocks[i]))
        .collect();
    let free = candidates
        .iter()
        .copied()
        .filter(|&i| scene.blocks_above(i, s) == 0)
        .min_by(|&a, &b| {
            let da = scene.blocks[a].distance_xy(slot.xy_mm);
            let db = scene.blocks[b].distance_xy(slot.xy_mm);
            da.total_cmp(&db)
        });
    if let Some(i) = free {
        return decision(Move {
            block: scene.blocks[i],
            dest,
            purpose: Purpose::Place { slot: next },
        });
    }
    let buried = candidates
        .iter()
        .copied()
        .min_by_key(|&i| scene.blocks_above(i, s));
    if let Some(i) = buried {
        return clear(scene.top_of_column(i, s));
    }
    // 3. Not in view: it may be under another block. Take the top off the nearest column
    // (two layers or more) that is no part of the goal, outside the goal's slots first (a
    // column standing where a later slot is must go anyway).
    let in_slot = |b: &Seen| slots.iter().any(|sl| b.distance_xy(sl.xy_mm) < reach);
    let key = |i: usize| {
        let b = &scene.blocks[i];
        (in_slot(b), b.xy()[0].hypot(b.xy()[1]))
    };
    let column = (0..scene.blocks.len())
        .filter(|&i| !is_used(i) && !skipped(&scene.blocks[i]))
        .filter(|&i| scene.blocks[i].top_mm[2] > 1.5 * s)
        .min_by(|&a, &b| {
            let (ka, kb) = (key(a), key(b));
            ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
        });
    match column {
        Some(i) => clear(i),
        None => Assessment {
            satisfied,
            decision: Decision::Missing(slot.color),
        },
    }
}

/// The colour of the top of the stack, as the task knows it: a block there reported as a colour
/// that is also seen elsewhere (there is one block of each), while the colour that belongs at
/// its layer is nowhere in view, is that colour (high up, close to the camera and in brighter
/// light, violet reads as pink).
pub fn reconcile_stack_top(slots: &[Slot], mut scene: Scene, cfg: &PlannerConfig) -> Scene {
    let Some((top, layer)) = stack_top(slots, &scene, cfg) else {
        return scene;
    };
    let Some(slot) = layer.checked_sub(1).and_then(|k| slots.get(k)) else {
        return scene;
    };
    let seen = scene.blocks[top].color;
    let twice = scene
        .blocks
        .iter()
        .enumerate()
        .any(|(i, b)| i != top && b.color == seen);
    let wanted_unseen = scene.blocks.iter().all(|b| b.color != slot.color);
    if seen != slot.color && twice && wanted_unseen {
        scene.blocks[top].color = slot.color;
    }
    scene
}

/// How far a block may stand from its slot at `layer`, mm: the tuning's tolerance, and for side
/// placements (above `top_place_layers`) up to 0.45 of a block: out of reach from the top, a
/// block there cannot be taken off and set again, it stands as long as its centre is over the
/// block below, and only lighter layers go on it.
pub fn slot_tolerance_mm(cfg: &PlannerConfig, layer: u32) -> f64 {
    if layer > cfg.top_place_layers {
        cfg.tuning.place_tolerance_mm.max(0.45 * cfg.block_size_mm)
    } else {
        cfg.tuning.place_tolerance_mm
    }
}

/// How many bottom layers of the stack stand hidden under its top: the top block seen at the
/// stack location gives the height (seed Eq. 12), and each layer below it counts if the planner
/// verified it before (`believed`) or its colour is nowhere else in view (a restart).
fn hidden_layers(slots: &[Slot], scene: &Scene, cfg: &PlannerConfig, believed: usize) -> usize {
    let Some((_, layers)) = stack_top(slots, scene, cfg) else {
        return 0;
    };
    let below = layers.saturating_sub(1).min(slots.len());
    (0..below)
        .take_while(|&j| {
            j < believed
                || !scene
                    .blocks
                    .iter()
                    .any(|b| b.color == slots[j].color && !at_stack(slots, b, cfg))
        })
        .count()
}

/// Whether `block` stands in the stack's column (the first slot's location).
fn at_stack(slots: &[Slot], block: &Seen, cfg: &PlannerConfig) -> bool {
    slots.first().is_some_and(|first| {
        block.distance_xy(first.xy_mm) < 1.15 * cfg.block_size_mm + cfg.tuning.place_tolerance_mm
    })
}

/// The highest block in the stack's column and its layer (seed Eq. 12), if any stands there.
fn stack_top(slots: &[Slot], scene: &Scene, cfg: &PlannerConfig) -> Option<(usize, usize)> {
    let top = (0..scene.blocks.len())
        .filter(|&i| at_stack(slots, &scene.blocks[i], cfg))
        .max_by(|&a, &b| scene.blocks[a].top_mm[2].total_cmp(&scene.blocks[b].top_mm[2]))?;
    // Heights are 0 ..= a few hundred mm: the cast cannot truncate.
    let layer = (scene.blocks[top].top_mm[2] / cfg.block_size_mm)
        .round()
        .max(0.0) as usize;
    Some((top, layer))
}

/// Whether `block` stands where `dest` wanted it: same colour, centre within `tolerance_mm`,
/// top at the layer's height. Returns the centre offset, mm, if it is at that layer near there.
pub fn placement_offset(
    scene: &Scene,
    color: BlockColor,
    dest: &Dest,
    size_mm: f64,
) -> Option<f64> {
    let want_top = dest.support_z_mm + size_mm;
    scene
        .blocks
        .iter()
        .filter(|b| b.color == color && (b.top_mm[2] - want_top).abs() < size_mm / 3.0)
        .map(|b| b.distance_xy(dest.xy_mm))
        .filter(|&d| d < 1.5 * size_mm)
        .min_by(f64::total_cmp)
}

/// Whether a block of `color` is still within `radius_mm` of where `block` was, at its height.
pub fn still_there(scene: &Scene, block: &Seen, radius_mm: f64, size_mm: f64) -> bool {
    scene.blocks.iter().any(|b| {
        b.color == block.color
            && dist(b.xy(), block.xy()) < radius_mm
            && (b.top_mm[2] - block.top_mm[2]).abs() < size_mm / 3.0
    })
}
