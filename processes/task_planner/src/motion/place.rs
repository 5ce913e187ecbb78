//! Placements (seed Eq. 14): carrying the held block to a pre-place pose, setting it down and
//! backing off to the holding pose, top or side.

use kinematics::Joints;
use trajectory::Waypoint;

use super::{ARRIVED_S, MotionPlanner, Obstacle, PlacePoses, Planned, Slow, wp};
use crate::error::MotionError;
use crate::scene::Seen;
use crate::task::Dest;

/// Rises tried (each by the clearance) to lift a block found in the cup clear of what it hides.
const SET_DOWN_RISES: u32 = 6;

impl MotionPlanner<'_> {
    /// Every pose in which the cup holds `block` on its top face (each quarter turn and IK
    /// branch), as joints: the grips the task's lower bound (`crate::bound`) chooses among.
    /// `q0` only orders them.
    ///
    /// # Errors
    ///
    /// [`MotionError`] when the block is out of reach.
    pub fn grip_poses(&self, q0: &Joints, block: &Seen) -> Result<Vec<Joints>, MotionError> {
        // The grip alone (no approach from above: the bound leaves the lift out).
        let top = block.top_mm;
        Ok(self
            .vertical_pairs(q0, top, top, block.yaw_rad, "the block")?
            .into_iter()
            .map(|(_, grip)| grip)
            .collect())
    }

    /// Every pose in which the cup lets a block go at `dest` (each placement the planner
    /// knows, top or side), as joints: the bound's placing poses. `q0` only orders them.
    ///
    /// # Errors
    ///
    /// [`MotionError`] when the destination is out of reach.
    pub fn place_poses(&self, q0: &Joints, dest: &Dest) -> Result<Vec<Joints>, MotionError> {
        Ok(self
            .place_options(q0, dest)?
            .into_iter()
            .map(|p| p.place)
            .collect())
    }

    /// Seed Eq. 14: from the pre-place pose `p_r` (or from anywhere, through it), set the held
    /// block down at `dest`, back off and go to the holding pose `p_h`.
    ///
    /// # Errors
    ///
    /// [`MotionError`] naming the pose out of reach, a blocked transit or a plan refused.
    pub fn place(&self, q0: &Joints, dest: &Dest) -> Result<Planned, MotionError> {
        // The placement the pick arrived at (its pre-place pose is where the arm is), else the
        // soonest the held block can be carried to.
        let options = self.place_options(q0, dest)?;
        // The servos stop a little off the plan's end: the nearest pre-place pose within a
        // short move counts as the one the pick arrived at.
        let chosen = options
            .iter()
            .map(|p| (self.move_cost_s(q0, &p.pre), p))
            .filter(|(cost_s, _)| *cost_s <= ARRIVED_S)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, p)| p.clone());
        // From the pre-place pose the pick arrived at, else (or when no way back from it is
        // found) from any other the held block can be carried to.
        let mut error = None;
        if let Some(p) = &chosen {
            match self.place_from(q0, dest, vec![wp(p.pre, true)], p) {
                Ok(planned) => return Ok(planned),
                Err(e) => error = Some(e),
            }
        }
        for poses in &options {
            if chosen.as_ref() == Some(poses) {
                continue;
            }
            let mut leg = Vec::new();
            let attempt = self
                .arrive(q0, poses, &mut leg)
                .and_then(|()| self.place_from(q0, dest, leg, poses));
            match attempt {
                Ok(planned) => return Ok(planned),
                Err(e) => error = Some(e),
            }
        }
        Err(error.unwrap_or(MotionError::Blocked {
            what: "block to the pre-place pose",
            detail: "no placement".to_owned(),
        }))
    }

    /// Sets a block the cup already holds (found there on a restart) down at `dest`: as
    /// [`place`](Self::place), else lifted straight up first, out of the clearance of whatever
    /// stands hidden under it (the arm stopped where a carry brought it, as close above the
    /// stack as a pre-place pose). The rise goes away from everything below the cup and is not
    /// checked against the blocks; the held block must hang safely along it.
    ///
    /// # Errors
    ///
    /// [`MotionError`] of the direct placement when no rise helps.
    pub fn set_down(&self, q0: &Joints, dest: &Dest) -> Result<Planned, MotionError> {
        let direct = match self.place(q0, dest) {
            Ok(planned) => return Ok(planned),
            Err(e) => e,
        };
        let z0 = self.cfg.arm.fk(q0).translation_mm.z;
        let step_mm = self.cfg.tuning.clearance_mm;
        for k in 1..=SET_DOWN_RISES {
            let up = match self.raised(q0, z0 + step_mm * f64::from(k)) {
                Ok(up) if self.cfg.arm.fk(&up).translation_mm.z > z0 + 1.0 => up,
                _ => continue,
            };
            let Ok(rise) = self.straight(q0, &up, true, true) else {
                continue;
            };
            if !rise.iter().all(|w| self.grip_upright(&w.q_rad)) {
                continue;
            }
            let Ok(options) = self.place_options(&up, dest) else {
                continue;
            };
            for poses in options {
                let mut route = rise.clone();
                let attempt = self
                    .arrive(&up, &poses, &mut route)
                    .and_then(|()| self.place_from(q0, dest, route, &poses));
                if let Ok(planned) = attempt {
                    return Ok(planned);
                }
            }
        }
        Err(direct)
    }

    /// The rest of a placement once `route` (from `q0`) has brought the held block to the
    /// pre-place pose of `poses`: down, release, back off, and back to the holding pose.
    pub(super) fn place_from(
        &self,
        q0: &Joints,
        dest: &Dest,
        mut route: Vec<Waypoint>,
        poses: &PlacePoses,
    ) -> Result<Planned, MotionError> {
        let s = self.cfg.block_size_mm;
        // A pause at the pre-place pose (one of the shortest segments) for the servos to catch up
        // with the plan before the block goes down, so they do not round the corner into the
        // descent.
        route.push(wp(poses.pre, true));
        let descent = route.len();
        route.extend(self.straight(&poses.pre, &poses.place, true, false)?);
        let released = route.len();
        let mut last = poses.place;
        for q in &poses.retreat {
            route.extend(self.retreat_line(&last, q)?);
            last = *q;
        }
        // The block just placed is an obstacle now.
        let mut placed = Self {
            cfg: self.cfg,
            obstacles: self.obstacles.clone(),
        };
        placed.obstacles.push(Obstacle {
            xy: dest.xy_mm,
            top_z: dest.support_z_mm + s,
        });
        let hold = self.hold_q(&last)?;
        // Back to the holding pose: directly, or out beside the stack first, the way the block
        // came in.
        let mut back = Vec::new();
        let mut result = placed.transit(&last, &hold, false, "back to the holding pose", &mut back);
        for entry in &poses.entries {
            if result.is_ok() {
                break;
            }
            back.clear();
            back.push(wp(*entry, false));
            result = placed.transit(entry, &hold, false, "back to the holding pose", &mut back);
        }
        // Or pulled in toward the base first, at the same height (beside a tall tower).
        for pull_mm in [40.0, 80.0] {
            if result.is_ok() {
                break;
            }
            back.clear();
            let mut pose = self.cfg.arm.fk(&last);
            let t = pose.translation_mm;
            let r = t.x.hypot(t.y);
            if r <= pull_mm + 20.0 {
                continue;
            }
            pose.translation_mm.x -= t.x / r * pull_mm;
            pose.translation_mm.y -= t.y / r * pull_mm;
            let Ok(q_in) = self.solve_one(&pose, &last, "pulled-in pose") else {
                continue;
            };
            if !placed.path_clear(&last, &q_in, false) {
                continue;
            }
            let Ok(hold_in) = self.hold_q(&q_in) else {
                continue;
            };
            back.push(wp(q_in, false));
            result = placed.transit(
                &q_in,
                &hold_in,
                false,
                "back to the holding pose",
                &mut back,
            );
        }
        result?;
        route.extend(back);
        route.push(wp(hold, false));
        // A side grip is gentle until it lets go. A top grip is lowered onto its layer straight
        // down, along the seal's axis, at a lift's bound.
        let slow = if dest.layer > self.cfg.top_place_layers {
            Slow {
                gentle: 0..released,
                lift: 0..0,
            }
        } else {
            Slow {
                gentle: 0..0,
                lift: descent..released,
            }
        };
        self.finish_gentle(q0, true, route, &slow)
    }

    /// Appends the carry from `from` to the pre-place pose: directly, or through the first
    /// entry pose beside the stack that a clear route reaches (then sliding over the stack).
    pub(super) fn arrive(
        &self,
        from: &Joints,
        poses: &PlacePoses,
        route: &mut Vec<Waypoint>,
    ) -> Result<(), MotionError> {
        const WHAT: &str = "block to the pre-place pose";
        if poses.entries.is_empty() {
            self.transit(from, &poses.pre, true, WHAT, route)?;
            route.push(wp(poses.pre, true));
            return Ok(());
        }
        let mut error = None;
        for entry in &poses.entries {
            let mut leg = Vec::new();
            let attempt = self
                .transit(from, entry, true, WHAT, &mut leg)
                .and_then(|()| {
                    leg.push(wp(*entry, true));
                    leg.extend(self.straight(entry, &poses.pre, true, true)?);
                    Ok(())
                });
            match attempt {
                Ok(()) => {
                    route.extend(leg);
                    return Ok(());
                }
                Err(e) => error = Some(e),
            }
        }
        Err(error.unwrap_or(MotionError::Blocked {
            what: WHAT,
            detail: "no entry pose".to_owned(),
        }))
    }

    /// Every way to place at `dest` (top placements: each quarter turn and branch), soonest
    /// first; never empty.
    pub(super) fn place_options(
        &self,
        q0: &Joints,
        dest: &Dest,
    ) -> Result<Vec<PlacePoses>, MotionError> {
        if dest.layer > self.cfg.top_place_layers {
            return self.side_options(q0, dest);
        }
        let top = dest.support_z_mm + self.cfg.block_size_mm + self.cfg.tuning.release_gap_mm;
        let place = [dest.xy_mm[0], dest.xy_mm[1], top];
        let pre = [place[0], place[1], top + self.cfg.lift_mm];
        let pairs = self.vertical_pairs(q0, pre, place, dest.yaw_rad, "the placing pose")?;
        Ok(pairs
            .into_iter()
            .map(|(q_pre, q_place)| PlacePoses {
                entries: Vec::new(),
                pre: q_pre,
                place: q_place,
                retreat: vec![q_pre],
            })
            .collect())
    }
}
