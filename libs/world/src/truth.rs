//! What the world reports: block poses (the truth), events, stacks.

use kinematics::solids::Solid;
use shared_types::{BlockColor, BlockV1, MAX_LAYER};

use crate::crash::Obstacle;
use crate::grip::DropReason;

/// One block as it is, world frame, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockTruth {
    /// Id: the index in the scene.
    pub id: usize,
    /// Colour class.
    pub color: BlockColor,
    /// Centre of the cube, mm.
    pub centre_mm: [f64; 3],
    /// Orientation, row-major rotation matrix: column j is the block's axis j in the world.
    pub rotation: [[f64; 3]; 3],
    /// Rotation about world z of the block's faces, folded to `[-pi/4, pi/4)` (a cube looks the
    /// same every quarter turn), rad; meaningful while `tilt_rad` is small.
    pub yaw_rad: f64,
    /// Angle between the block's most upward axis and world z, rad (0 upright).
    pub tilt_rad: f64,
    /// Centre of the most upward face, mm.
    pub top_mm: [f64; 3],
    /// Linear velocity, mm/s.
    pub velocity_mm_s: [f64; 3],
    /// Angular velocity, rad/s.
    pub spin_rad_s: [f64; 3],
    /// Held by the cup.
    pub held: bool,
    /// At rest (still for the monitor's rest time), not held.
    pub at_rest: bool,
}

impl BlockTruth {
    /// In the wire form of detections (`sim/truth` carries `BlockDetectionsV1` of these):
    /// top-face centre, yaw, layer from the top face's height, confidence 1, pixels 0.
    pub fn to_block_v1(&self, block_size_mm: f64) -> BlockV1 {
        let layer = (self.top_mm[2] / block_size_mm)
            .round()
            .clamp(1.0, f64::from(MAX_LAYER));
        BlockV1 {
            color: self.color.code(),
            layer: layer as u8,
            pad: [0; 6],
            x_mm: self.top_mm[0],
            y_mm: self.top_mm[1],
            z_mm: self.top_mm[2],
            yaw_rad: self.yaw_rad,
            u_px: 0.0,
            v_px: 0.0,
            confidence: 1.0,
        }
    }
}

/// What knocked a block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KnockCause {
    /// An arm link, or the block the cup holds, touched it since it came to rest.
    Arm,
    /// The arm moved it while the cup was on one of its faces, come down to grip it: the
    /// block being picked, not one the arm disturbed. Counted apart, as a nudge
    /// ([`EventCounts::nudged`]), not as a knock.
    Picking,
    /// Another moving block (not held) touches it: a toppling tower, a falling block.
    Block(usize),
    /// Nothing touching was found (should not happen on a settled board).
    Unknown,
}

/// Something that happened in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WorldEvent {
    /// The cup gripped a block.
    Grasped {
        /// Time of the world, s.
        time_s: f64,
        /// The block.
        id: usize,
        /// Distance of the cup centre from the face centre, mm.
        offset_mm: f64,
        /// Share of the lip on the face, 0..=1.
        coverage: f64,
    },
    /// The vacuum went off and the cup let the block go.
    Released {
        /// Time, s.
        time_s: f64,
        /// The block.
        id: usize,
    },
    /// The block was lost with the vacuum on.
    Dropped {
        /// Time, s.
        time_s: f64,
        /// The block.
        id: usize,
        /// Why.
        reason: DropReason,
    },
    /// A block that was at rest (and not held) moved or turned beyond the monitor's thresholds.
    Knocked {
        /// Time, s.
        time_s: f64,
        /// The block.
        id: usize,
        /// What did it.
        cause: KnockCause,
        /// How far its centre had moved from its rest pose, mm.
        moved_mm: f64,
        /// How far it had turned, rad.
        turned_rad: f64,
    },
    /// A solid of the arm ran into the board, the base turret or another solid of the arm
    /// (see `crash.rs`: zero margin, the cup counted to its face). Once per contact: the next
    /// crash of the same pair comes only after they were apart again.
    Crash {
        /// Time, s.
        time_s: f64,
        /// The arm's solid.
        solid: Solid,
        /// What it ran into.
        other: Obstacle,
        /// How far they overlapped at the step the contact began, mm.
        depth_mm: f64,
    },
}

impl WorldEvent {
    /// The block the event is about (`None`: a crash, which is about the arm).
    pub fn id(&self) -> Option<usize> {
        match *self {
            WorldEvent::Grasped { id, .. }
            | WorldEvent::Released { id, .. }
            | WorldEvent::Dropped { id, .. }
            | WorldEvent::Knocked { id, .. } => Some(id),
            WorldEvent::Crash { .. } => None,
        }
    }

    /// The time of the world the event happened at, s.
    pub fn time_s(&self) -> f64 {
        match *self {
            WorldEvent::Grasped { time_s, .. }
            | WorldEvent::Released { time_s, .. }
            | WorldEvent::Dropped { time_s, .. }
            | WorldEvent::Knocked { time_s, .. }
            | WorldEvent::Crash { time_s, .. } => time_s,
        }
    }
}

/// Running counts of the events, for the evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EventCounts {
    /// `Grasped` events.
    pub grasped: u32,
    /// `Released` events.
    pub released: u32,
    /// `Dropped` events (`dropped_blocks`).
    pub dropped: u32,
    /// `Knocked` events but the cup's nudges (`knocked_blocks` counts each block once per
    /// rest: a block is knocked again only after it came to rest again).
    pub knocked: u32,
    /// `Knocked` events of [`KnockCause::Picking`]: the block being picked moved by the arm.
    pub nudged: u32,
    /// `Crash` events (`crashes`: one per contact of a pair).
    pub crashes: u32,
}

/// One layer of a stack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StackLayer {
    /// The block.
    pub id: usize,
    /// Its colour.
    pub color: BlockColor,
    /// Its centre, mm.
    pub centre_mm: [f64; 3],
    /// Horizontal distance of its centre from the centre below (the first layer: from the
    /// queried point), mm.
    pub offset_mm: f64,
    /// Its tilt, rad.
    pub tilt_rad: f64,
}

/// The blocks standing on each other at a place, bottom first.
///
/// A tower is judged by two figures: how far each block sits off the one below
/// ([`max_misalignment_mm`](Self::max_misalignment_mm)) and how far its blocks lean
/// ([`max_tilt_rad`](Self::max_tilt_rad): the worst block's tilt from upright). The line from the
/// bottom block's centre to the top one's ([`lean_rad`](Self::lean_rad)) is reported too, but it
/// is no separate measure of tilt: blocks that sit flat on each other make it lean only through
/// their offsets (two blocks 10 mm apart: 16 deg), which the misalignment already judges.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Stack {
    /// Layers, bottom (on the board) first.
    pub layers: Vec<StackLayer>,
}

impl Stack {
    /// Colours bottom first.
    pub fn colors(&self) -> Vec<BlockColor> {
        self.layers.iter().map(|l| l.color).collect()
    }

    /// Largest offset of a layer from the one below (the first layer excluded), mm.
    pub fn max_misalignment_mm(&self) -> f64 {
        self.layers
            .iter()
            .skip(1)
            .map(|l| l.offset_mm)
            .fold(0.0, f64::max)
    }

    /// The worst tilt of a layer from upright (the angle between its most upward axis and world
    /// z), rad; 0 for an empty stack.
    pub fn max_tilt_rad(&self) -> f64 {
        self.layers.iter().map(|l| l.tilt_rad).fold(0.0, f64::max)
    }

    /// The angle of the line from the bottom layer's centre to the top layer's from vertical,
    /// rad; 0 with fewer than two layers.
    pub fn lean_rad(&self) -> f64 {
        match (self.layers.first(), self.layers.last()) {
            (Some(bottom), Some(top)) if self.layers.len() > 1 => {
                let d: [f64; 3] = std::array::from_fn(|i| top.centre_mm[i] - bottom.centre_mm[i]);
                d[0].hypot(d[1]).atan2(d[2])
            }
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer(x_mm: f64, z_mm: f64, offset_mm: f64, tilt_deg: f64) -> StackLayer {
        StackLayer {
            id: 0,
            color: BlockColor::Red,
            centre_mm: [x_mm, 0.0, z_mm],
            offset_mm,
            tilt_rad: tilt_deg.to_radians(),
        }
    }

    #[test]
    fn a_stack_gives_its_worst_offset_tilt_and_lean() {
        assert_eq!(Stack::default().max_tilt_rad(), 0.0);
        assert_eq!(Stack::default().lean_rad(), 0.0);
        let one = Stack {
            layers: vec![layer(4.0, 17.5, 4.0, 1.0)],
        };
        assert_eq!(
            one.max_misalignment_mm(),
            0.0,
            "the first layer's offset is the query's"
        );
        assert_eq!(one.lean_rad(), 0.0);
        // Three blocks, each 5 mm further along x: 10 mm over 70 mm of height.
        let three = Stack {
            layers: vec![
                layer(0.0, 17.5, 9.0, 0.5),
                layer(5.0, 52.5, 5.0, 2.0),
                layer(10.0, 87.5, 5.0, 1.0),
            ],
        };
        assert_eq!(three.max_misalignment_mm(), 5.0);
        assert!((three.max_tilt_rad().to_degrees() - 2.0).abs() < 1e-12);
        assert!((three.lean_rad() - (10.0f64 / 70.0).atan()).abs() < 1e-12);
    }
}
