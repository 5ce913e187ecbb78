//! A held block turned from a top grip to a side grip on the way: the cup tips toward its rigid
//! support all along, through poses solved on the way.
//!
//! A straight joint path from the cup down to the cup horizontal tips the cup every way the
//! wrist joints happen to turn, and a top grip tipped sideways peels. The orientations that keep
//! the support below are one family: the cup's y axis horizontal, the cup tipped about it by a
//! tilt from 0 (cup down) to a quarter turn (cup horizontal, support below), turned about the
//! vertical by a heading. Between two poses of the family the carry goes through poses whose
//! heading and tilt are interpolated, around the base, each as high as the arm reaches with the
//! cup tipped so (from the higher end's height down to the lower end's).

use std::f64::consts::{PI, TAU};

use kinematics::{Joints, Se3};
use nalgebra::{Matrix3, Rotation3, Vector3};

use super::MotionPlanner;

/// The cup's y axis may lean this much out of the horizontal and still count as in the family
/// (the sine of the lean).
const FAMILY_LEAN: f64 = 0.2;
/// Most poses tried between the ends of a staged carry.
const MAX_STAGES: usize = 4;
/// Step between the heights tried for a pose of a staged carry, mm.
const STAGE_STEP_MM: f64 = 15.0;

/// The cup orientation of heading `heading_rad` and tilt `tilt_rad`: at tilt 0 the cup points
/// down with its x axis along the heading; at a quarter turn it points along the heading with
/// its x axis up (`grasp::side` with roll 0).
fn family(heading_rad: f64, tilt_rad: f64) -> Rotation3<f64> {
    let down = Rotation3::from_matrix_unchecked(Matrix3::new(
        1.0, 0.0, 0.0, //
        0.0, -1.0, 0.0, //
        0.0, 0.0, -1.0,
    ));
    Rotation3::from_axis_angle(&Vector3::z_axis(), heading_rad)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), -tilt_rad)
        * down
}

/// The heading and tilt of `rotation`, if it is of the family.
fn heading_tilt(rotation: &Rotation3<f64>) -> Option<(f64, f64)> {
    let x = rotation * Vector3::x();
    let y = rotation * Vector3::y();
    let z = rotation * Vector3::z();
    (y.z.abs() <= FAMILY_LEAN).then(|| (y.x.atan2(-y.y), x.z.atan2(-z.z)))
}

/// `angle` wrapped into (-pi, pi].
pub(super) fn wrap(angle: f64) -> f64 {
    let a = (angle + PI).rem_euclid(TAU) - PI;
    if a <= -PI { a + TAU } else { a }
}

impl MotionPlanner<'_> {
    /// Poses between `a` and `b` (both holding a block, the cup in the support-below family)
    /// whose straight joint paths keep the held block hanging safely and clear of the blocks in
    /// view; the fewest that do, or `None`.
    pub(super) fn staged_carry(&self, a: &Joints, b: &Joints) -> Option<Vec<Joints>> {
        // A carry never flips the arm over: the ends with one shoulder and elbow (the wrist
        // may turn over on the way, where the poses between keep the block hanging safely).
        let (branch_a, branch_b) = (self.branch_of(a)?, self.branch_of(b)?);
        if (branch_a.shoulder, branch_a.elbow) != (branch_b.shoulder, branch_b.elbow) {
            return None;
        }
        let pa = self.cfg.arm.fk(a);
        let pb = self.cfg.arm.fk(b);
        let (heading_a, tilt_a) = heading_tilt(&pa.rotation)?;
        let (heading_b, tilt_b) = heading_tilt(&pb.rotation)?;
        let (ta, tb) = (pa.translation_mm, pb.translation_mm);
        let azimuth_a = ta.y.atan2(ta.x);
        let (radius_a, radius_b) = (ta.x.hypot(ta.y), tb.x.hypot(tb.y));
        // The cup's heading turns with the base: the way round the base joint turns first.
        let base_turn = b[0] - a[0];
        let turn = wrap(heading_b - heading_a);
        let mut turns = [turn, turn - TAU.copysign(turn)];
        turns.sort_by(|x, y| (x - base_turn).abs().total_cmp(&(y - base_turn).abs()));
        let (z_top, z_low) = (ta.z.max(tb.z), ta.z.min(tb.z));
        for heading_turn in turns {
            // Around the base the same way as the heading.
            let mut around = wrap(tb.y.atan2(tb.x) - azimuth_a);
            if (around - heading_turn).abs() > PI {
                around -= TAU.copysign(around);
            }
            for stages in 1..=MAX_STAGES {
                let mut route = Vec::with_capacity(stages);
                let mut last = *a;
                let ok = (1..=stages).all(|k| {
                    let t = k as f64 / (stages + 1) as f64;
                    let azimuth = azimuth_a + t * around;
                    let radius = radius_a + t * (radius_b - radius_a);
                    let rotation =
                        family(heading_a + t * heading_turn, tilt_a + t * (tilt_b - tilt_a));
                    // As high as the arm reaches with the cup tipped so (down to the lower end).
                    let mut z = z_top;
                    while z >= z_low {
                        let pose = Se3::new(
                            rotation,
                            Vector3::new(radius * azimuth.cos(), radius * azimuth.sin(), z),
                        );
                        if let Ok(q) = self.solve_one(&pose, &last, "a pose of a staged carry")
                            && self.path_clear(&last, &q, true)
                        {
                            route.push(q);
                            last = q;
                            return true;
                        }
                        z -= STAGE_STEP_MM;
                    }
                    false
                });
                if ok && self.path_clear(&last, b, true) {
                    return Some(route);
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinematics::grasp;

    #[test]
    fn the_family_spans_top_and_side_grips() {
        for heading in [-2.0, 0.0, 0.7, 3.0] {
            let down = grasp::top_down([0.0; 3], heading).rotation;
            assert!((family(heading, 0.0).matrix() - down.matrix()).norm() < 1e-12);
            let side = grasp::side([0.0; 3], heading, 0.0).rotation;
            assert!((family(heading, 0.5 * PI).matrix() - side.matrix()).norm() < 1e-12);
            for tilt in [0.0, 0.4, 1.2, 0.5 * PI] {
                let (h, t) = heading_tilt(&family(heading, tilt)).unwrap();
                assert!(
                    wrap(h - heading).abs() < 1e-9,
                    "heading {heading} tilt {tilt}: {h}"
                );
                assert!((t - tilt).abs() < 1e-9);
            }
        }
    }

    /// A top grip far out on the base's other side turned to a side grip for the sixth layer,
    /// as it came up in `eval stack --seed 1`: the straight joint path tips the block off its
    /// support, the staged carry keeps it on.
    #[test]
    fn a_staged_carry_tips_the_block_only_toward_its_support() {
        let cfg = crate::tests::cfg();
        let scene = crate::scene::Scene {
            frame_stamp_ns: 0,
            blocks: [
                [-152.0, 3.0, 175.0],
                [-78.0, -84.0, 35.0],
                [-31.0, -164.0, 35.0],
            ]
            .map(|top_mm| crate::scene::Seen {
                color: shared_types::BlockColor::Black,
                top_mm,
                yaw_rad: 0.0,
            })
            .to_vec(),
        };
        let motion = MotionPlanner::new(&cfg, &scene);
        // Above the block (cup down), and beside the tower at the pre-place height (cup
        // horizontal, support below).
        let a = [1.6025, 0.8166, 0.8126, 0.0, 0.7270, -1.4978];
        let b = [-1.0045, -0.2280, 1.6441, 1.6510, 1.2600, 0.9595];
        assert!(!motion.path_clear(&a, &b, true));
        let stages = motion.staged_carry(&a, &b).expect("a staged carry");
        assert!(!stages.is_empty() && stages.len() <= MAX_STAGES);
        let mut route = vec![a];
        route.extend(stages);
        route.push(b);
        for pair in route.windows(2) {
            for i in 0..=100 {
                let t = f64::from(i) / 100.0;
                let q: Joints = std::array::from_fn(|j| pair[0][j] + (pair[1][j] - pair[0][j]) * t);
                let cup = cfg.arm.fk(&q);
                let axis = cup.rotation * Vector3::z();
                let x_up = (cup.rotation * Vector3::x()).z;
                let tilt_sin = (1.0 - axis.z * axis.z).max(0.0).sqrt();
                assert!(axis.z <= 0.1, "{q:?}: the cup points up");
                assert!(
                    axis.z <= -0.95 || x_up >= 0.8 * tilt_sin,
                    "{q:?}: off its support"
                );
            }
        }
    }

    #[test]
    fn a_cup_rolled_off_its_support_is_not_of_the_family() {
        let rolled = grasp::side([0.0; 3], 0.3, 0.5 * PI).rotation;
        assert!(heading_tilt(&rolled).is_none());
    }
}
