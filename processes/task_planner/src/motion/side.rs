//! Side placements (seed Eq. 14 above `top_place_layers`): the cup horizontal on the block's face
//! toward the base, its rigid support below, from a pre-place pose a little above.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3, FRAC_PI_6};

use kinematics::ik::{self, Shoulder};
use kinematics::{Joints, Se3, grasp};

use super::{BACK_SHOULDER_PENALTY_S, FOOTPRINT, LINK_RADIUS_MM, MotionPlanner, PlacePoses};
use crate::error::MotionError;
use crate::task::Dest;

impl MotionPlanner<'_> {
    /// The ways of a side placement: the cup horizontal on the block's face toward the arm,
    /// its support below (roll 0). The approach radial first, then turned by a quarter turn
    /// (along the board's other axis, so the block still lands square), then by 30 or 60
    /// degrees: every one the arm reaches, with its entries, pre-place, place and retreat.
    pub(super) fn side_options(
        &self,
        q0: &Joints,
        dest: &Dest,
    ) -> Result<Vec<PlacePoses>, MotionError> {
        let s = self.cfg.block_size_mm;
        let centre_z = dest.support_z_mm + 0.5 * s + self.cfg.tuning.release_gap_mm;
        let pre_up = self.cfg.tuning.side_preplace_mm;
        let radial = dest.xy_mm[1].atan2(dest.xy_mm[0]);
        let turns = [
            0.0, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_6, -FRAC_PI_6, FRAC_PI_3, -FRAC_PI_3,
        ];
        let mut last_error = None;
        let mut options = Vec::new();
        for turn in turns {
            let approach = radial + turn;
            let (sin, cos) = approach.sin_cos();
            let at = |back_mm: f64, up_mm: f64| {
                let r = 0.5 * s + back_mm;
                let p = [
                    dest.xy_mm[0] - r * cos,
                    dest.xy_mm[1] - r * sin,
                    centre_z + up_mm,
                ];
                grasp::side(p, approach, 0.0)
            };
            // Every branch that reaches the pre-place pose: the carry keeps the branch of the
            // grasp, so the grasp decides which.
            let pres = match ik::solve(&self.cfg.arm, &at(0.0, pre_up), q0) {
                Ok(solutions) => solutions.iter().map(|s| s.q_rad).collect::<Vec<_>>(),
                Err(e) => {
                    let p = at(0.0, pre_up).position_mm();
                    last_error = Some(MotionError::Unreachable {
                        what: "side pre-place pose",
                        x_mm: p[0],
                        y_mm: p[1],
                        z_mm: p[2],
                        source: e,
                    });
                    continue;
                }
            };
            for q_pre in pres {
                match self.side_option(&q_pre, &at, approach) {
                    Ok(p) => options.push(p),
                    Err(e) => last_error = Some(e),
                }
            }
        }
        if !options.is_empty() {
            // Soonest reached first, the front shoulder preferred: a carry that flips the arm
            // over its base swings the held block through every tilt on the way.
            let cost = |p: &PlacePoses| {
                let back = self
                    .branch_of(&p.pre)
                    .is_some_and(|b| b.shoulder == Shoulder::Back);
                self.move_cost_s(q0, &p.pre) + if back { BACK_SHOULDER_PENALTY_S } else { 0.0 }
            };
            options.sort_by(|a, b| cost(a).total_cmp(&cost(b)));
            return Ok(options);
        }
        Err(last_error.unwrap_or(MotionError::Blocked {
            what: "side placement",
            detail: "no approach".to_owned(),
        }))
    }

    /// One side placement from the pre-place pose `q_pre` (on its branch): the placing pose,
    /// a retreat (back off the face, then up until the hand clears the block just placed, as
    /// high as the arm reaches, backing off further when it cannot rise) and the entries.
    /// `at(back_mm, up_mm)` is the cup pose that far off the placing pose.
    fn side_option(
        &self,
        q_pre: &Joints,
        at: &dyn Fn(f64, f64) -> Se3,
        approach_rad: f64,
    ) -> Result<PlacePoses, MotionError> {
        let s = self.cfg.block_size_mm;
        let (sin, cos) = approach_rad.sin_cos();
        let q_place = self.solve_near(&at(0.0, 0.0), q_pre, "side placing pose")?;
        let rise = 0.5 * s + self.cfg.tuning.clearance_mm + LINK_RADIUS_MM;
        let mut error = None;
        for (back, up) in [(15.0, rise), (30.0, 0.5 * rise), (30.0, 0.0)] {
            let retreat = self
                .solve_near(&at(back, 0.0), &q_place, "backing off")
                .and_then(|qb| {
                    self.solve_near(&at(back, up), &qb, "rising after backing off")
                        .map(|qu| vec![qb, qu])
                });
            let Ok(retreat) = retreat.map_err(|e| error = Some(e)) else {
                continue;
            };
            // The straight moves of the placement must exist on this branch (near the base's
            // stops a point of one may only be reached by flipping the wrist).
            if let Err(e) = self.straight_chain(q_pre, &q_place, &retreat) {
                error = Some(e);
                continue;
            }
            // The held block comes in beside the stack at the pre-place height and slides over
            // it, never over the stack lower down.
            let side = 2.0 * FOOTPRINT * s + self.cfg.tuning.clearance_mm;
            let pre_up = self.cfg.tuning.side_preplace_mm;
            let entries = [side, -side]
                .into_iter()
                .filter_map(|off| {
                    let mut pose = at(0.0, pre_up);
                    pose.translation_mm.x -= off * sin;
                    pose.translation_mm.y += off * cos;
                    self.solve_same_branch(&pose, q_pre, "entry pose").ok()
                })
                .collect();
            return Ok(PlacePoses {
                entries,
                pre: *q_pre,
                place: q_place,
                retreat,
            });
        }
        Err(error.unwrap_or(MotionError::Blocked {
            what: "side placement",
            detail: "no retreat".to_owned(),
        }))
    }
}
