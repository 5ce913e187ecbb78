//! Routes between poses: transits checked against the blocks in view (raised over them where
//! needed), and the check that a held block hangs safely.

use kinematics::{FrameSet, Joints};
use nalgebra::Vector3;
use trajectory::Waypoint;

use super::carry::wrap;
use super::{
    APPROACH_SKIP, FOOTPRINT, LINK_RADIUS_MM, MAX_CUP_AXIS_Z, MAX_RAISE_MM, MID_RADIUS_MM,
    MotionPlanner, PROBES_PER_LINK, Probe, TRANSIT_SAMPLES, UPRIGHT_COS, wp,
};
use crate::error::MotionError;
use crate::scene::dist;

/// Links of the upright chain, by the frame they start from: the upper arm (shoulder to elbow),
/// the forearm (elbow to wrist centre) and the hand (wrist centre to the cup face).
const UPPER_ARM: usize = 1;
const FOREARM: usize = 2;
const HAND: usize = 5;

/// A tilted grip's support must be at least this share of the way below the block (the cosine
/// of the support's angle off straight down, over the tilt's sine): the servos follow a little
/// off the plan, and a support at the side lets the block peel.
const SUPPORT_BELOW: f64 = 0.85;

/// Whether `a` and `b` are the same joints (to rounding).
fn same_q(a: &Joints, b: &Joints) -> bool {
    a.iter().zip(b).all(|(p, q)| (p - q).abs() < 1e-6)
}

impl MotionPlanner<'_> {
    /// Appends the raised poses a transit from `a` to `b` needs (none when the straight joint
    /// path is clear): raised above either end or both (on the same IK branch), or over the
    /// middle. The rise from `a` and the fall onto `b` stay on one branch and are not checked
    /// (the arm is already at `a`, and `b` is an approach pose); the moves between are.
    pub(super) fn transit(
        &self,
        a: &Joints,
        b: &Joints,
        holding: bool,
        what: &'static str,
        route: &mut Vec<Waypoint>,
    ) -> Result<(), MotionError> {
        if self.path_clear(a, b, holding) {
            return Ok(());
        }
        let tallest = self.obstacles.iter().map(|o| o.top_z).fold(0.0, f64::max);
        let ends_z = self
            .cfg
            .arm
            .fk(a)
            .translation_mm
            .z
            .max(self.cfg.arm.fk(b).translation_mm.z);
        let mut z = ends_z + 30.0;
        let mut detail = format!("blocks up to {tallest:.0} mm high in the way");
        while z <= MAX_RAISE_MM {
            match (self.raised(a, z), self.raised(b, z)) {
                (Ok(ra), Ok(rb)) => {
                    // The rise and the fall are not checked against the blocks, but a held
                    // block must hang safely all the way.
                    let rise = (!holding || self.upright_path(a, &ra))
                        && self.path_clear_part(a, &ra, holding, APPROACH_SKIP..TRANSIT_SAMPLES);
                    let fall = (!holding || self.upright_path(&rb, b))
                        && self.path_clear_part(
                            &rb,
                            b,
                            holding,
                            1..TRANSIT_SAMPLES - APPROACH_SKIP,
                        );
                    let via: Option<Vec<Joints>> = if rise && self.path_clear(&ra, b, holding) {
                        Some(vec![ra])
                    } else if fall && self.path_clear(a, &rb, holding) {
                        Some(vec![rb])
                    } else if !(rise && fall) {
                        None
                    } else if self.path_clear(&ra, &rb, holding) {
                        Some(vec![ra, rb])
                    } else {
                        // Over the middle, pulled in toward the base, where the arm reaches
                        // higher than at either end.
                        self.mid_pose(&ra, &rb, z)
                            .ok()
                            .filter(|mid| {
                                self.path_clear(&ra, mid, holding)
                                    && self.path_clear(mid, &rb, holding)
                            })
                            .map(|mid| vec![ra, mid, rb])
                            .or_else(|| {
                                // A held block turned from the cup down to the cup horizontal:
                                // tipped toward its support on the way.
                                holding.then(|| self.staged_carry(&ra, &rb)).flatten().map(
                                    |stages| {
                                        let mut via = vec![ra];
                                        via.extend(stages);
                                        via.push(rb);
                                        via
                                    },
                                )
                            })
                    };
                    if let Some(via) = via {
                        route.extend(via.into_iter().map(|q| wp(q, holding)));
                        return Ok(());
                    }
                }
                (Err(e), _) | (_, Err(e)) => detail = e.to_string(),
            }
            z += 30.0;
        }
        // Holding, where `b` cannot be raised: turned on the way from `a`, or from above it.
        if holding {
            // (A raise that cannot rise returns `a` itself: tried once.)
            let high = self.raised(a, ends_z + 30.0).ok().filter(|h| !same_q(h, a));
            for from in [Some(*a), high].into_iter().flatten() {
                let moved = !same_q(&from, a);
                if moved
                    && !(self.upright_path(a, &from)
                        && self.path_clear_part(a, &from, true, APPROACH_SKIP..TRANSIT_SAMPLES))
                {
                    continue;
                }
                if let Some(stages) = self.staged_carry(&from, b) {
                    if moved {
                        route.push(wp(from, true));
                    }
                    route.extend(stages.into_iter().map(|q| wp(q, true)));
                    return Ok(());
                }
            }
        }
        // Empty-handed: up to the observing pose, turn the base there, and unfold onto `b`.
        if !holding && !self.cfg.tuning.observe_cup_down {
            let up_a = self.hold_q(a)?;
            let mut up_b = self.hold_q(b)?;
            up_b[5] = up_a[5];
            let rise = same_q(a, &up_a) || self.path_clear(a, &up_a, false);
            if rise && self.path_clear(&up_b, b, false) {
                if !same_q(a, &up_a) {
                    route.push(wp(up_a, false));
                }
                route.push(wp(up_b, false));
                return Ok(());
            }
        }
        Err(MotionError::Blocked { what, detail })
    }

    /// A cup-down pose at height `z_mm` (or as high as the arm reaches there) between the cup
    /// positions of `a` and `b`, at most `MID_RADIUS_MM` from the base axis.
    fn mid_pose(&self, a: &Joints, b: &Joints, z_mm: f64) -> Result<Joints, MotionError> {
        let pa = self.cfg.arm.fk(a).position_mm();
        let pb = self.cfg.arm.fk(b).position_mm();
        let angle_a = pa[1].atan2(pa[0]);
        let turn = wrap(pb[1].atan2(pb[0]) - angle_a);
        let angle = angle_a + 0.5 * turn;
        let r = (0.5 * (pa[0].hypot(pa[1]) + pb[0].hypot(pb[1]))).min(MID_RADIUS_MM);
        let mut z = z_mm;
        let mut error = None;
        while z > pa[2].max(pb[2]) {
            let at = [r * angle.cos(), r * angle.sin(), z];
            match self.hold_q_at(a, at) {
                Ok(q) => return Ok(q),
                Err(e) => error = Some(e),
            }
            z -= 15.0;
        }
        Err(error.unwrap_or(MotionError::Blocked {
            what: "transit over the middle",
            detail: "no height above both ends".to_owned(),
        }))
    }

    /// `q`'s cup pose lifted to height `z_mm` (orientation kept), nearest to `q`; where the arm
    /// cannot reach that high, as high as it reaches (in 15 mm steps).
    pub(super) fn raised(&self, q: &Joints, z_mm: f64) -> Result<Joints, MotionError> {
        let mut pose = self.cfg.arm.fk(q);
        let from_z = pose.translation_mm.z;
        let mut z = z_mm;
        let mut error = None;
        while z > from_z {
            pose.translation_mm.z = z;
            match self.solve_one(&pose, q, "raised transit pose") {
                Ok(q) => return Ok(q),
                Err(e) => error = error.or(Some(e)),
            }
            z -= 15.0;
        }
        match error {
            // Not even 15 mm up: the raise is no help.
            Some(e) if z_mm - from_z > 15.0 && (from_z - z).abs() < 15.0 => Err(e),
            _ => Ok(*q),
        }
    }

    /// Whether the upper arm and the forearm are clear at `q` (the hand and the cup are left
    /// out: they reach down to what the cup touches).
    pub(super) fn links_clear(&self, q: &Joints) -> bool {
        self.link_probes(q, UPPER_ARM..HAND)
            .iter()
            .all(|p| self.probe_clear(p))
    }

    /// Whether the straight joint path `a -> b` keeps the arm and the held block clear.
    pub(super) fn path_clear(&self, a: &Joints, b: &Joints, holding: bool) -> bool {
        self.path_clear_part(a, b, holding, 1..TRANSIT_SAMPLES)
    }

    /// [`path_clear`](Self::path_clear) over the samples `range` (of `TRANSIT_SAMPLES`).
    fn path_clear_part(
        &self,
        a: &Joints,
        b: &Joints,
        holding: bool,
        range: std::ops::Range<usize>,
    ) -> bool {
        range.into_iter().all(|i| {
            let t = i as f64 / TRANSIT_SAMPLES as f64;
            let q: Joints = std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t);
            (!holding || self.grip_upright(&q))
                && self.probes(&q, holding).iter().all(|p| self.probe_clear(p))
        })
    }

    /// Whether a held block hangs safely all along the straight joint path `a -> b`.
    fn upright_path(&self, a: &Joints, b: &Joints) -> bool {
        (1..TRANSIT_SAMPLES).all(|i| {
            let t = i as f64 / TRANSIT_SAMPLES as f64;
            let q: Joints = std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t);
            self.grip_upright(&q)
        })
    }

    /// Whether a held block hangs safely at `q`: the cup never points up, and once it tilts
    /// past 18 degrees it tilts toward its rigid support (cup frame -x), which then bears the
    /// block's moment (a top grip tilted sideways peels off the cup).
    pub(super) fn grip_upright(&self, q: &Joints) -> bool {
        let cup = self.cfg.arm.fk(q);
        let axis = cup.rotation * Vector3::z();
        let x = cup.rotation * Vector3::x();
        let tilt_sin = (1.0 - axis.z * axis.z).max(0.0).sqrt();
        axis.z <= MAX_CUP_AXIS_Z && (axis.z <= -UPRIGHT_COS || x.z >= SUPPORT_BELOW * tilt_sin)
    }

    /// Clear of every block top: beside it (footprints apart by half the clearance) or above
    /// it (by the whole clearance: the approach direction that matters most).
    fn probe_clear(&self, p: &Probe) -> bool {
        let foot = FOOTPRINT * self.cfg.block_size_mm;
        let c = self.cfg.tuning.clearance_mm;
        self.obstacles.iter().all(|o| {
            dist([p.centre[0], p.centre[1]], o.xy) >= p.half_h + foot + 0.5 * c
                || p.centre[2] - p.half_v >= o.top_z + c
        })
    }

    /// Points along the links `links` (link k runs from frame k to frame k + 1 of the upright
    /// chain), [`PROBES_PER_LINK`] each.
    fn link_probes(&self, q: &Joints, links: std::ops::Range<usize>) -> Vec<Probe> {
        let frames = self.cfg.arm.fk_frames(FrameSet::Upright, q);
        let origin = |i: usize| {
            let t = frames.frames[i].translation_mm;
            [t.x, t.y, t.z]
        };
        let mut probes = Vec::with_capacity(20);
        for seg in links {
            let (p0, p1) = (origin(seg), origin(seg + 1));
            for k in 1..=PROBES_PER_LINK {
                let t = k as f64 / PROBES_PER_LINK as f64;
                probes.push(Probe {
                    centre: std::array::from_fn(|j| p0[j] + (p1[j] - p0[j]) * t),
                    half_h: LINK_RADIUS_MM,
                    half_v: 0.5 * LINK_RADIUS_MM,
                });
            }
        }
        probes
    }

    /// The points of the arm checked against the blocks along a transit: along the forearm and
    /// the hand, the cup, and the held block.
    fn probes(&self, q: &Joints, holding: bool) -> Vec<Probe> {
        let mut probes = self.link_probes(q, FOREARM..HAND + 1);
        if holding {
            let cup = self.cfg.arm.fk(q);
            let s = self.cfg.block_size_mm;
            let axis = cup.rotation * Vector3::z();
            let c = cup.translation_mm + axis * (0.5 * s);
            probes.push(Probe {
                centre: [c.x, c.y, c.z],
                half_h: FOOTPRINT * s,
                half_v: 0.5 * s,
            });
        }
        probes
    }
}
