//! Pick and place motions: the waypoints of seed Eq. 13 and 14, solved by IK and timed into
//! cubic plans, with every transit checked against the blocks in view.
//!
//! - **Pick** (Eq. 13 with a vertical lift): above the block by `h_l`, down onto its top face
//!   with the pump on (a dwell lets the suction build), straight back up, then to the holding
//!   pose `p_h`, from where the camera checks the block is gone.
//! - **Place** (Eq. 14): from `p_h` to the pre-place pose `p_r`, down to `p_p` with the pump
//!   off (a dwell lets the cup leak), back to `p_r`, then `p_h`. Up to `top_place_layers` the
//!   cup is above the block (`p_r` is `h_l` above `p_p`); higher layers are placed from the
//!   side: the cup horizontal on the block's face toward the base (its rigid support below),
//!   `p_r` a little above `p_p`, and the cup backs off horizontally before it rises.
//! - **IK**: every solution of every symmetric pose (the cube's quarter turns) is considered;
//!   the front shoulder (base facing the target) is preferred and, among the rest, the one the
//!   arm reaches soonest at its speed limits, so the base never swings the long way round and
//!   the wrist stays inside its limits.
//! - **Collision care**: each transit is sampled along its joint-space path (a cubic segment
//!   follows the straight joint line), and the cup, the held block and the forearm and hand are
//!   kept `clearance_mm` above every block top they pass over; a transit that would touch one
//!   goes through raised poses instead.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

use kinematics::IkError;
use kinematics::ik::{self, Shoulder};
use kinematics::{Joints, Se3, grasp};
use trajectory::{Plan, TimeScaling, Waypoint};

use crate::config::PlannerConfig;

mod carry;
mod place;
mod route;
mod side;
mod timing;
pub mod torque;
use crate::error::MotionError;
use crate::scene::{Scene, Seen, dist};
use crate::task::Dest;
use timing::Slow;

/// Time added to the cost of a back-shoulder solution (reaching over the base) where the arm
/// chooses a branch (not where it continues a move), s: the front shoulder keeps the base away
/// from its ±180° stops and the arm out of the camera's view of the stack.
const BACK_SHOULDER_PENALTY_S: f64 = 0.5;
/// Probes along each link of the arm.
const PROBES_PER_LINK: usize = 4;
/// Samples per transit checked for collisions.
const TRANSIT_SAMPLES: usize = 24;
/// Samples of a rise (fall) next to the pose it leaves (reaches) that are not checked: the arm
/// is already there (it is an approach pose), and the crude probes would see the stack beside.
const APPROACH_SKIP: usize = 4;
/// Horizontal half-size of a block's footprint, in block sizes: between the half side (0.5,
/// square to the path) and the half diagonal (0.71, a corner first).
const FOOTPRINT: f64 = 0.6;
/// Horizontal half-size of the cup and of an arm link, mm.
const LINK_RADIUS_MM: f64 = 18.0;
/// A cup this close below a height counts as at it, mm.
const AT_HEIGHT_MM: f64 = 10.0;
/// Greatest distance from the base axis of the middle pose of a raised transit, mm.
const MID_RADIUS_MM: f64 = 110.0;
/// Highest raised pose tried for a transit, mm above the board.
const MAX_RAISE_MM: f64 = 300.0;
/// While carrying, the cup axis' upward component stays at most this (it never points up).
const MAX_CUP_AXIS_Z: f64 = 0.1;
/// How far the arm leans off the vertical when it looks around for a block it may hide, rad
/// (the shoulder; the cup ~175 mm off the base's axis, still ~390 mm up).
const LOOK_LEAN_RAD: f64 = 0.45;
/// The arm is at a pose if the slowest joint needs at most this to get there, s (the servos stop
/// a few milliradians off a plan's end).
const ARRIVED_S: f64 = 0.05;
/// Fastest joint speed a side grip is carried at, rad/s (at most the speed limit): the grip
/// hangs on the cup's lip and its support, and peels under the swing of a fast carry.
const SIDE_GRIP_MAX_RAD_S: f64 = 2.5;
/// Acceleration bound of a side grip's carry, rad/s² (at most the configured bound).
const SIDE_GRIP_MAX_ACCEL_RAD_S2: f64 = 20.0;
/// Acceleration bound of a top grip's lift straight up off the board, rad/s² (between the
/// configured loaded and empty bounds): pulled along its axis the seal only takes the block's
/// weight and inertia, `m (g + a)`, a third of a centred 25 g grip's capacity at the cup's
/// ~12 m/s² here, and no peeling moment.
pub(crate) const LIFT_MAX_ACCEL_RAD_S2: f64 = 60.0;
/// Peak over mean speed of a cubic segment that starts and ends at rest (a quintic's is more).
const CUBIC_PEAK: f64 = 1.5;
/// Cosine of the tilt up to which a top grip needs no support (18 degrees).
const UPRIGHT_COS: f64 = 0.95;

/// A timed plan and where it leaves the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct Planned {
    /// The plan, from the arm's present joints.
    pub plan: Plan,
    /// The joints at its end.
    pub end_q: Joints,
}

/// How far a grasp presses into the top face, mm, by attempt (first, second, third): the
/// windows in which the cup seals (3 mm above to 2 mm in) cover a cup 4 mm low to 6 mm high
/// between them.
pub const PRESS_MM: [f64; 3] = [0.5, -2.0, 3.0];

/// The poses of one placement, as joints.
#[derive(Debug, Clone, PartialEq)]
struct PlacePoses {
    /// Where the held block may arrive beside the stack before sliding over it (side
    /// placements: one on each side).
    entries: Vec<Joints>,
    /// `p_r`, above the placing pose.
    pre: Joints,
    /// `p_p`, where the pump goes off.
    place: Joints,
    /// Back off and up, in order.
    retreat: Vec<Joints>,
}

/// A "straight" move keeps the cup this close to the line, mm.
const STRAIGHT_MM: f64 = 1.0;
/// A straight move with the cup empty keeps the cup this close to the line, mm.
const STRAIGHT_EMPTY_MM: f64 = 3.0;
/// The most any joint turns in a short move (approach, back-off, lift), rad.
const CONTINUOUS_RAD: f64 = 0.8;

/// A block top the arm must stay above.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Obstacle {
    xy: [f64; 2],
    top_z: f64,
}

/// Builds the motions for one picture of the board.
#[derive(Debug)]
pub struct MotionPlanner<'a> {
    cfg: &'a PlannerConfig,
    obstacles: Vec<Obstacle>,
}

/// A point of the arm (or the held block) as a small box: centre, horizontal and vertical
/// half-sizes, mm.
#[derive(Debug, Clone, Copy)]
struct Probe {
    centre: [f64; 3],
    half_h: f64,
    half_v: f64,
}

impl<'a> MotionPlanner<'a> {
    /// A planner that avoids every block of `scene` and every block of `hidden` (blocks the
    /// arm hides from the camera now).
    pub fn with_hidden(cfg: &'a PlannerConfig, scene: &Scene, hidden: &[Seen]) -> Self {
        let mut planner = Self::new(cfg, scene);
        planner.obstacles.extend(hidden.iter().map(|b| Obstacle {
            xy: b.xy(),
            top_z: b.top_mm[2],
        }));
        planner
    }

    /// A planner that avoids every block of `scene`.
    pub fn new(cfg: &'a PlannerConfig, scene: &Scene) -> Self {
        let obstacles = scene
            .blocks
            .iter()
            .map(|b| Obstacle {
                xy: b.xy(),
                top_z: b.top_mm[2],
            })
            .collect();
        Self { cfg, obstacles }
    }

    /// From `q0` to the holding pose (the pump stays as `pump_on`), raising the cup first when
    /// it is low.
    ///
    /// # Errors
    ///
    /// [`MotionError`] if the holding pose is out of reach or the plan cannot be built.
    pub fn to_hold(&self, q0: &Joints, pump_on: bool) -> Result<Planned, MotionError> {
        self.to_observe(q0, self.cfg.hold_mm, pump_on)
    }

    /// From `q0` to a cup-down pose at `at_mm` from which the camera sees the board (the
    /// holding pose, or another when the arm hides something there).
    ///
    /// # Errors
    ///
    /// [`MotionError`] if the pose is out of reach or the plan cannot be built.
    pub fn to_observe(
        &self,
        q0: &Joints,
        at_mm: [f64; 3],
        pump_on: bool,
    ) -> Result<Planned, MotionError> {
        let hold = if at_mm == self.cfg.hold_mm {
            self.hold_q(q0)?
        } else {
            self.hold_q_at(q0, at_mm)?
        };
        self.to_pose(q0, hold, pump_on)
    }

    /// From `q0` to the joint-space observing pose leaning [`LOOK_LEAN_RAD`] off the vertical,
    /// the base turned by `quarter_turns` quarter turns (taken within its limits): the arm
    /// straight up over its base hides a strip of the board from the camera, and the lean moves
    /// it elsewhere. The pump is off.
    ///
    /// # Errors
    ///
    /// [`MotionError`] if no such pose is inside the limits, or the plan cannot be built.
    pub fn to_look_around(&self, q0: &Joints, quarter_turns: u32) -> Result<Planned, MotionError> {
        let [shoulder, elbow, wrist1, wrist2] = self.cfg.tuning.observe_rad;
        let base = q0[0] + f64::from(quarter_turns % 4) * FRAC_PI_2;
        let look = [-1.0, 0.0, 1.0]
            .map(|k| {
                [
                    base + k * std::f64::consts::TAU,
                    shoulder + LOOK_LEAN_RAD,
                    elbow,
                    wrist1,
                    wrist2,
                    q0[5],
                ]
            })
            .into_iter()
            .filter(|q| self.cfg.arm.within_limits(q))
            .min_by(|a, b| (a[0] - q0[0]).abs().total_cmp(&(b[0] - q0[0]).abs()))
            .ok_or_else(|| MotionError::OutsideLimits {
                what: "the look-around pose",
                detail: format!(
                    "base {base:.2} rad, shoulder {:.2} rad",
                    shoulder + LOOK_LEAN_RAD
                ),
            })?;
        self.to_pose(q0, look, false)
    }

    /// From `q0` to the observing joints `hold`, straight up to the holding height first when
    /// the cup is low.
    fn to_pose(&self, q0: &Joints, hold: Joints, pump_on: bool) -> Result<Planned, MotionError> {
        let mut route = Vec::new();
        // From anywhere low: straight up to the holding height first.
        let mut from = *q0;
        if self.cfg.arm.fk(q0).translation_mm.z < self.cfg.hold_mm[2] - AT_HEIGHT_MM {
            from = self.raised(q0, self.cfg.hold_mm[2])?;
            route.push(wp(from, pump_on));
        }
        self.transit(&from, &hold, pump_on, "to the holding pose", &mut route)?;
        route.push(Waypoint {
            q_rad: hold,
            pump_on,
        });
        self.finish(q0, pump_on, route)
    }

    /// Seed Eq. 13: pick `block` from its top face (vertical approach and lift of `h_l`) and
    /// carry it to the pre-place pose `p_r` of `dest`, where the camera checks it is gone.
    ///
    /// # Errors
    ///
    /// [`MotionError`] naming the pose out of reach, a blocked transit or a plan refused.
    pub fn pick(&self, q0: &Joints, block: &Seen, dest: &Dest) -> Result<Planned, MotionError> {
        self.pick_pressing(q0, block, dest, PRESS_MM[0])
    }

    /// [`MotionPlanner::pick`] with the cup face aimed `press_mm` into the top face (negative:
    /// above it). A retry after a grasp that did not take aims elsewhere ([`PRESS_MM`]): the
    /// cup seals only from 3 mm above the face to its lip's 2 mm pressed in, and an arm whose
    /// height is a few millimetres off misses that window.
    ///
    /// # Errors
    ///
    /// As [`MotionPlanner::pick`].
    pub fn pick_pressing(
        &self,
        q0: &Joints,
        block: &Seen,
        dest: &Dest,
        press_mm: f64,
    ) -> Result<Planned, MotionError> {
        let s = self.cfg.block_size_mm;
        // Press 0.5 mm into the top face (first try) so that the cup seals despite detection
        // noise.
        // A block at rest stands on the board or on whole blocks: its top is a whole number of
        // block sizes up, which the depth camera reads only to a millimetre or two (and a cup
        // pressed in beyond its lip shoves the block).
        let layers = (block.top_mm[2] / s).round();
        let top_z = if layers >= 1.0 && (block.top_mm[2] - layers * s).abs() <= 0.25 * s {
            layers * s
        } else {
            block.top_mm[2]
        };
        let grip = [block.top_mm[0], block.top_mm[1], top_z - press_mm];
        // The lift `h_l`, or less where the arm cannot reach that high above the block.
        let lifts = [self.cfg.lift_mm, 0.6 * self.cfg.lift_mm, 25.0, 12.0];
        let mut pairs = Vec::new();
        let mut lift_error = None;
        // The column the block tops (its footprint up to its top face): the arm's approach
        // samples next to the block are not checked, so its links are checked against it here.
        let column = Self {
            cfg: self.cfg,
            obstacles: vec![Obstacle {
                xy: block.xy(),
                top_z: block.top_mm[2],
            }],
        };
        for lift in lifts {
            let above = [grip[0], grip[1], grip[2] + lift];
            match self.vertical_pairs(q0, above, grip, block.yaw_rad, "the block") {
                Ok(p) => {
                    // The upper arm and the forearm must clear the block and the column under
                    // it at both ends of the approach (near the base a folded arm reaches into
                    // them).
                    pairs = p
                        .into_iter()
                        .filter(|(a, g)| column.links_clear(a) && column.links_clear(g))
                        .collect();
                    if !pairs.is_empty() {
                        break;
                    }
                    lift_error = Some(MotionError::Blocked {
                        what: "the block",
                        detail: "the arm's links would touch its column".to_owned(),
                    });
                }
                Err(e) => lift_error = Some(e),
            }
        }
        if pairs.is_empty() {
            return Err(lift_error.unwrap_or(MotionError::Blocked {
                what: "the block",
                detail: "no grasp".to_owned(),
            }));
        }
        let me = Obstacle {
            xy: block.xy(),
            top_z: block.top_mm[2],
        };
        // The block to pick is no obstacle any more, the column under it (if any) still is.
        let mut without_me = self.without(&me);
        if block.top_mm[2] > 1.5 * s {
            without_me.obstacles.push(Obstacle {
                top_z: block.top_mm[2] - s,
                ..me
            });
        }
        let carrying = Self {
            cfg: self.cfg,
            obstacles: without_me.obstacles.clone(),
        };
        // Of every grasp and placement between which the block can be carried hanging safely
        // all the way (a carry that must flip the arm over is no option), the one whose pick
        // and placement together take least time.
        let mut error = None;
        let gentle = dest.layer > self.cfg.top_place_layers;
        let mut best: Option<(f64, Planned)> = None;
        for (q_above, q_grip) in pairs {
            let approach = (|| -> Result<(Vec<Waypoint>, usize), MotionError> {
                let mut route = Vec::new();
                without_me.transit(q0, &q_above, false, "to the block", &mut route)?;
                route.push(wp(q_above, false));
                // Down with the pump off, a pause there for the servos to catch up with the
                // plan (they follow it a little late, and a cup that seals while the arm still
                // settles drags the block across the board), then the pump on.
                route.extend(self.straight(&q_above, &q_grip, false, false)?);
                // The pause: two of the shortest segments (120 ms with the shipped 60 ms
                // floor; a 60 ms pause let a seal drag a block 6 mm in `eval stack --seed 2`).
                route.push(wp(q_grip, false));
                route.push(wp(q_grip, true));
                let lift_from = route.len();
                route.extend(self.straight(&q_grip, &q_above, true, true)?);
                Ok((route, lift_from))
            })();
            let ((route, lift_from), options) =
                match approach.and_then(|r| Ok((r, self.place_options(&q_above, dest)?))) {
                    Ok(found) => found,
                    Err(e) => {
                        error = Some(e);
                        continue;
                    }
                };
            // What the approach takes (the plan's first part, timed alone: every segment of a
            // cubic plan is timed by itself), and a lower bound on the rest for each placement
            // (its carry at the carry's speed cap, and the release dwell): a placement that
            // cannot beat the best found is not planned.
            let lift = Slow {
                gentle: 0..0,
                lift: lift_from..route.len(),
            };
            let approach_s = match self.finish_gentle(q0, false, route.clone(), &lift) {
                Ok(p) => p.plan.duration_s(),
                Err(e) => {
                    error = Some(e);
                    continue;
                }
            };
            let cap_rad_s = if gentle {
                SIDE_GRIP_MAX_RAD_S
            } else {
                self.cfg.tuning.holding_max_rad_s
            };
            // Only segments that start and stop at rest, each timed by itself, give the bound: a
            // segment's peak speed is at least its mean times this.
            let peak_over_mean = match self.cfg.plan_options.scaling {
                TimeScaling::Cubic | TimeScaling::Quintic => Some(CUBIC_PEAK),
                TimeScaling::Trapezoid => Some(1.0),
                TimeScaling::Linear | TimeScaling::Pchip => None,
            };
            let bound_s = |poses: &PlacePoses| {
                let Some(peak_over_mean) = peak_over_mean else {
                    return 0.0;
                };
                let carry_s = poses
                    .pre
                    .iter()
                    .zip(&q_above)
                    .zip(&self.cfg.limits.max_rad_s)
                    .map(|((a, b), v)| peak_over_mean * (a - b).abs() / v.min(cap_rad_s))
                    .fold(0.0, f64::max);
                approach_s + carry_s + self.cfg.plan_options.release_dwell_s
            };
            let mut options: Vec<(f64, &PlacePoses)> =
                options.iter().map(|p| (bound_s(p), p)).collect();
            options.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (lower_s, poses) in options {
                if best.as_ref().is_some_and(|(b, _)| lower_s >= *b) {
                    break;
                }
                let mut leg = Vec::new();
                // The carry there, and the placement from there back to the holding pose.
                let attempt = carrying.arrive(&q_above, poses, &mut leg).and_then(|()| {
                    let placed = carrying.place_from(&poses.pre, dest, Vec::new(), poses)?;
                    let mut full = route.clone();
                    let carry_from = full.len();
                    full.extend(leg);
                    let slow = Slow {
                        gentle: if gentle { carry_from..full.len() } else { 0..0 },
                        lift: lift.lift.clone(),
                    };
                    let picked = self.finish_gentle(q0, false, full, &slow)?;
                    Ok((picked.plan.duration_s() + placed.plan.duration_s(), picked))
                });
                match attempt {
                    Ok((total_s, picked)) => {
                        if best.as_ref().is_none_or(|(b, _)| total_s < *b) {
                            best = Some((total_s, picked));
                        }
                    }
                    Err(e) => error = Some(e),
                }
            }
        }
        if let Some((_, picked)) = best {
            return Ok(picked);
        }
        Err(error.unwrap_or(MotionError::Blocked {
            what: "the block",
            detail: "no grasp".to_owned(),
        }))
    }

    /// Waypoints from `qa` to `qb` (the same orientation) keeping the cup within 1 mm of the
    /// straight line between them: the joint path itself where it does, else through IK poses
    /// on the line (halving up to three times). The pump is `pump_on` along the way and
    /// `pump_at_end` at `qb`.
    fn straight(
        &self,
        qa: &Joints,
        qb: &Joints,
        pump_on: bool,
        pump_at_end: bool,
    ) -> Result<Vec<Waypoint>, MotionError> {
        let mut points = Vec::new();
        self.straight_into(qa, qb, 3, STRAIGHT_MM, &mut points)?;
        let last = points.len().saturating_sub(1);
        Ok(points
            .into_iter()
            .enumerate()
            .map(|(i, q)| wp(q, if i == last { pump_at_end } else { pump_on }))
            .collect())
    }

    /// Waypoints of a retreat from `qa` to `qb` with the cup empty (it has let go): within
    /// [`STRAIGHT_EMPTY_MM`] of the straight line.
    fn retreat_line(&self, qa: &Joints, qb: &Joints) -> Result<Vec<Waypoint>, MotionError> {
        let mut points = Vec::new();
        self.straight_into(qa, qb, 3, STRAIGHT_EMPTY_MM, &mut points)?;
        Ok(points.into_iter().map(|q| wp(q, false)).collect())
    }

    /// Whether the straight moves `pre -> place -> retreat[0] -> ...` all exist.
    fn straight_chain(
        &self,
        pre: &Joints,
        place: &Joints,
        retreat: &[Joints],
    ) -> Result<(), MotionError> {
        self.straight(pre, place, true, false)?;
        let mut last = place;
        for q in retreat {
            self.retreat_line(last, q)?;
            last = q;
        }
        Ok(())
    }

    fn straight_into(
        &self,
        qa: &Joints,
        qb: &Joints,
        depth: u32,
        tolerance_mm: f64,
        out: &mut Vec<Joints>,
    ) -> Result<(), MotionError> {
        let pa = self.cfg.arm.fk(qa);
        let pb = self.cfg.arm.fk(qb);
        let deviation = (1..8)
            .map(|i| {
                let t = f64::from(i) / 8.0;
                let q: Joints = std::array::from_fn(|j| qa[j] + (qb[j] - qa[j]) * t);
                let on_line = pa.translation_mm + (pb.translation_mm - pa.translation_mm) * t;
                (self.cfg.arm.fk(&q).translation_mm - on_line).norm()
            })
            .fold(0.0, f64::max);
        if deviation <= tolerance_mm {
            out.push(*qb);
            return Ok(());
        }
        if depth == 0 {
            return Err(MotionError::Blocked {
                what: "a straight move",
                detail: format!("the cup leaves the line by {deviation:.1} mm"),
            });
        }
        let mid = Se3::new(pa.rotation, (pa.translation_mm + pb.translation_mm) * 0.5);
        let qm = self.solve_near(&mid, qa, "a point of a straight move")?;
        self.straight_into(qa, &qm, depth - 1, tolerance_mm, out)?;
        self.straight_into(&qm, qb, depth - 1, tolerance_mm, out)
    }

    /// The IK branch `q` is on (`None` only for joints FK cannot reproduce).
    fn branch_of(&self, q: &Joints) -> Option<ik::Branch> {
        let pose = self.cfg.arm.fk(q);
        let solutions = ik::solve(&self.cfg.arm, &pose, q).ok()?;
        solutions
            .iter()
            .find(|s| s.q_rad.iter().zip(q).all(|(a, b)| (a - b).abs() < 1e-6))
            .map(|s| s.branch)
    }

    /// The solution of `pose` on the same IK branch as `from` (a long move that must not flip
    /// the arm over: a raise).
    fn solve_same_branch(
        &self,
        pose: &Se3,
        from: &Joints,
        what: &'static str,
    ) -> Result<Joints, MotionError> {
        let branch = self.branch_of(from);
        let p = pose.position_mm();
        let unreachable = |source| MotionError::Unreachable {
            what,
            x_mm: p[0],
            y_mm: p[1],
            z_mm: p[2],
            source,
        };
        let solutions = ik::solve(&self.cfg.arm, pose, from).map_err(unreachable)?;
        solutions
            .iter()
            .find(|s| branch.is_none_or(|b| s.branch == b))
            .map(|s| s.q_rad)
            .ok_or_else(|| MotionError::Blocked {
                what,
                detail: format!(
                    "at ({:.0}, {:.0}, {:.0}) mm only another IK branch reaches",
                    p[0], p[1], p[2]
                ),
            })
    }

    /// The solution of `pose` that continues from `from` (no joint turns more than
    /// `CONTINUOUS_RAD`): a short move never flips the arm to another branch.
    fn solve_near(
        &self,
        pose: &Se3,
        from: &Joints,
        what: &'static str,
    ) -> Result<Joints, MotionError> {
        let q = self.solve_one(pose, from, what)?;
        let jump = q
            .iter()
            .zip(from)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if jump > CONTINUOUS_RAD {
            let p = pose.position_mm();
            return Err(MotionError::Blocked {
                what,
                detail: format!(
                    "at ({:.0}, {:.0}, {:.0}) mm the arm would change branch ({jump:.2} rad)",
                    p[0], p[1], p[2]
                ),
            });
        }
        Ok(q)
    }

    /// A top-down approach: the poses above (`high`) and at (`low`) on one IK branch and
    /// quarter turn, every such pair, soonest reached from `q0` first (counting half the way
    /// back to the holding pose); never empty.
    fn vertical_pairs(
        &self,
        q0: &Joints,
        high: [f64; 3],
        low: [f64; 3],
        yaw_rad: f64,
        what: &'static str,
    ) -> Result<Vec<(Joints, Joints)>, MotionError> {
        let home = self.hold_q(q0).ok();
        let home = home.as_ref();
        let mut pairs: Vec<(f64, Joints, Joints)> = Vec::new();
        let mut error = None;
        for k in 0..4 {
            let yaw = yaw_rad + f64::from(k) * FRAC_PI_2;
            let solved = ik::solve(&self.cfg.arm, &grasp::top_down(high, yaw), q0).and_then(|h| {
                ik::solve(&self.cfg.arm, &grasp::top_down(low, yaw), &h.best()).map(|l| (h, l))
            });
            let (highs, lows) = match solved {
                Ok(pair) => pair,
                Err(e) => {
                    let p = if matches!(e, IkError::NonFinite) {
                        high
                    } else {
                        low
                    };
                    error.get_or_insert(MotionError::Unreachable {
                        what,
                        x_mm: p[0],
                        y_mm: p[1],
                        z_mm: p[2],
                        source: e,
                    });
                    continue;
                }
            };
            // The pair on one branch, so that the approach stays a short, vertical move.
            for h in highs.iter() {
                let Some(l) = lows.iter().find(|l| l.branch == h.branch) else {
                    continue;
                };
                let penalty = if h.branch.shoulder == Shoulder::Back {
                    BACK_SHOULDER_PENALTY_S
                } else {
                    0.0
                };
                // The arm returns to the holding pose after the next move: count the way back
                // too, so that it does not choose a branch it must swing out of.
                let back = home.map_or(0.0, |home| self.move_cost_s(&h.q_rad, home));
                let cost = self.move_cost_s(q0, &h.q_rad)
                    + self.move_cost_s(&h.q_rad, &l.q_rad)
                    + 0.5 * back
                    + penalty;
                pairs.push((cost, h.q_rad, l.q_rad));
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        match (pairs.is_empty(), error) {
            (false, _) => Ok(pairs.into_iter().map(|(_, h, l)| (h, l)).collect()),
            (true, e) => Err(e.unwrap_or(MotionError::Blocked {
                what,
                detail: "no approach on one IK branch".to_owned(),
            })),
        }
    }

    fn without(&self, me: &Obstacle) -> Self {
        Self {
            cfg: self.cfg,
            obstacles: self
                .obstacles
                .iter()
                .copied()
                .filter(|o| dist(o.xy, me.xy) > 1.0 || (o.top_z - me.top_z).abs() > 1.0)
                .collect(),
        }
    }

    /// The holding pose `p_h`, cup down, at the quarter turn the arm reaches soonest from `from`.
    pub(crate) fn hold_q(&self, from: &Joints) -> Result<Joints, MotionError> {
        if self.cfg.tuning.observe_cup_down {
            return self.hold_q_at(from, self.cfg.hold_mm);
        }
        let [shoulder, elbow, wrist1, wrist2] = self.cfg.tuning.observe_rad;
        Ok([from[0], shoulder, elbow, wrist1, wrist2, from[5]])
    }

    fn hold_q_at(&self, from: &Joints, at_mm: [f64; 3]) -> Result<Joints, MotionError> {
        // Any yaw will do at the holding pose: eighth turns, the nearest.
        let poses: [Se3; 8] = std::array::from_fn(|k| grasp::top_down(at_mm, k as f64 * FRAC_PI_4));
        self.best(&poses, from, "the holding pose", BACK_SHOULDER_PENALTY_S)
            .map(|(q, _, _)| q)
    }

    /// Time the slowest joint needs from `a` to `b` at the speed limits, s (the cubic's peak
    /// factor is common to all and left out).
    fn move_cost_s(&self, a: &Joints, b: &Joints) -> f64 {
        a.iter()
            .zip(b)
            .zip(&self.cfg.limits.max_rad_s)
            .map(|((x, y), v)| (x - y).abs() / v)
            .fold(0.0, f64::max)
    }

    /// The best solution over several equivalent poses: front shoulder first, then the soonest
    /// reached. Returns the joints and the index of the pose.
    fn best(
        &self,
        poses: &[Se3],
        from: &Joints,
        what: &'static str,
        back_penalty_s: f64,
    ) -> Result<(Joints, usize, Shoulder), MotionError> {
        let mut best: Option<(f64, Joints, usize, Shoulder)> = None;
        let mut first_error = None;
        for (index, pose) in poses.iter().enumerate() {
            match ik::solve(&self.cfg.arm, pose, from) {
                Ok(solutions) => {
                    for s in solutions.iter() {
                        let mut cost = self.move_cost_s(from, &s.q_rad);
                        if s.branch.shoulder == Shoulder::Back {
                            cost += back_penalty_s;
                        }
                        if best.as_ref().is_none_or(|(c, _, _, _)| cost < *c) {
                            best = Some((cost, s.q_rad, index, s.branch.shoulder));
                        }
                    }
                }
                Err(e) => {
                    first_error.get_or_insert((e, pose.position_mm()));
                }
            }
        }
        match (best, first_error) {
            (Some((_, q, index, shoulder)), _) => Ok((q, index, shoulder)),
            (None, Some((source, p))) => Err(MotionError::Unreachable {
                what,
                x_mm: p[0],
                y_mm: p[1],
                z_mm: p[2],
                source,
            }),
            (None, None) => Err(MotionError::Blocked {
                what,
                detail: "no pose to solve".to_owned(),
            }),
        }
    }

    /// The solution of one pose soonest reached from `from` (the nearest: a move continues).
    fn solve_one(
        &self,
        pose: &Se3,
        from: &Joints,
        what: &'static str,
    ) -> Result<Joints, MotionError> {
        self.best(std::slice::from_ref(pose), from, what, 0.0)
            .map(|(q, _, _)| q)
    }
}

const fn wp(q_rad: Joints, pump_on: bool) -> Waypoint {
    Waypoint { q_rad, pump_on }
}
