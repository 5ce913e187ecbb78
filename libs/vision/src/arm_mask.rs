//! Robot masking: which detections lie under the arm, from FK of the joint state.

use kinematics::FrameSet;

use crate::calibration::Calibration;
use crate::detect::{ArmState, Block, DetectParams};

/// The arm's links as world segments (joint origins of the upright chain).
pub(crate) fn arm_segments(arm: ArmState<'_>, _cal: &Calibration) -> Vec<([f64; 3], [f64; 3])> {
    let frames = arm.arm.fk_frames(FrameSet::Upright, arm.q_rad);
    let origins: Vec<[f64; 3]> = frames.frames.iter().map(|f| f.position_mm()).collect();
    origins.windows(2).map(|w| (w[0], w[1])).collect()
}

/// Margin around a link's radius within which a block's top is taken as under the arm, in
/// blocks: the ray from the camera to the top's centre passes this close to the link's axis.
/// A quarter block: the links are square brackets whose corners stand out of their radius
/// (a 42 mm bracket's half diagonal is 30 mm), and the joint state is the servos' reading of an
/// arm that is not its table (zero offsets and link errors put the elbow some millimetres off
/// its FK, `world::hidden_arm_errors`). Without it a corner of the upper arm, seen off its FK,
/// was found as a black block in the air (245 mm up, seed 9's hidden arm) and blocked every
/// route of the arm calibration.
const LINK_MARGIN_BLOCKS: f64 = 0.25;

/// Whether a block lies under the arm: the ray from the RGB camera to its top's centre passes
/// within a link's radius (plus [`LINK_MARGIN_BLOCKS`]) of the link's axis (which also catches regions
/// on the arm itself), or its centre lies within the base mask.
pub(crate) fn masked(
    block: &Block,
    links: Option<&[([f64; 3], [f64; 3])]>,
    cal: &Calibration,
    params: &DetectParams,
) -> bool {
    if block.x_mm.hypot(block.y_mm) < params.base_mask_radius_mm {
        return true;
    }
    let Some(links) = links else {
        return false;
    };
    let eye = cal.pose().camera_centre_mm();
    let top = nalgebra::Vector3::new(block.x_mm, block.y_mm, block.z_mm);
    let radius = params.link_radius_mm + LINK_MARGIN_BLOCKS * params.block_mm;
    links.iter().any(|(a, b)| {
        segment_distance(
            &eye,
            &top,
            &nalgebra::Vector3::from(*a),
            &nalgebra::Vector3::from(*b),
        ) < radius
    })
}

/// The least distance between the segments `p0 p1` and `q0 q1` (3D).
fn segment_distance(
    p0: &nalgebra::Vector3<f64>,
    p1: &nalgebra::Vector3<f64>,
    q0: &nalgebra::Vector3<f64>,
    q1: &nalgebra::Vector3<f64>,
) -> f64 {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.dot(&d1), d2.dot(&d2), d2.dot(&r));
    let (s, t) = if a <= 1e-12 && e <= 1e-12 {
        (0.0, 0.0)
    } else if a <= 1e-12 {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= 1e-12 {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s = if denom > 1e-12 {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    ((p0 + d1 * s) - (q0 + d2 * t)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A block top at `p` (world, mm).
    fn top_at(p: nalgebra::Vector3<f64>) -> Block {
        Block {
            color: shared_types::BlockColor::Black,
            x_mm: p.x,
            y_mm: p.y,
            z_mm: p.z,
            yaw_rad: 0.0,
            layer: 1,
            u_px: 0.0,
            v_px: 0.0,
            confidence: 1.0,
            corners_px: [(0.0, 0.0); 4],
            measured_z_mm: p.z,
        }
    }

    #[test]
    fn a_bracket_corner_seen_off_its_fk_is_under_the_arm_and_a_block_beside_it_is_not() {
        let cal = Calibration::new(crate::calibration::tests::sample_file()).expect("valid");
        let arm = kinematics::Arm::rexarm();
        let q = [0.4, 0.3, -0.6, 0.0, 0.5, 0.0];
        let links = arm_segments(
            ArmState {
                arm: &arm,
                q_rad: &q,
            },
            &cal,
        );
        let params = DetectParams::for_block(35.0, 600.0);
        // The upper arm (shoulder to elbow): its midpoint and a horizontal normal to it.
        let (a, b) = links
            .iter()
            .map(|(a, b)| (nalgebra::Vector3::from(*a), nalgebra::Vector3::from(*b)))
            .find(|(a, b)| (b - a).norm() > 80.0 && (b.xy() - a.xy()).norm() > 10.0)
            .expect("a long link off the vertical");
        let mid = (a + b) / 2.0;
        let side = (b - a).cross(&nalgebra::Vector3::z()).normalize();
        // The top beside the link's middle whose ray from the camera passes `d_mm` from the
        // nearest link's axis (the distance grows with the offset: bisection).
        let eye = cal.pose().camera_centre_mm();
        let nearest = |top: &nalgebra::Vector3<f64>| {
            links
                .iter()
                .map(|(p, q)| {
                    segment_distance(
                        &eye,
                        top,
                        &nalgebra::Vector3::from(*p),
                        &nalgebra::Vector3::from(*q),
                    )
                })
                .fold(f64::INFINITY, f64::min)
        };
        let top_passing = |d_mm: f64| {
            let (mut lo, mut hi) = (0.0, 200.0);
            for _ in 0..60 {
                let k = 0.5 * (lo + hi);
                if nearest(&(mid + side * k)) < d_mm {
                    lo = k;
                } else {
                    hi = k;
                }
            }
            top_at(mid + side * lo)
        };
        // The rendered 42 mm bracket's corner stands 30 mm off the axis; the servos' readings
        // of an arm off its table put it 4 mm further.
        assert!(masked(&top_passing(34.0), Some(&links), &cal, &params));
        // A block standing clear beside the link is still seen.
        assert!(!masked(&top_passing(45.0), Some(&links), &cal, &params));
    }

    #[test]
    fn segment_distances() {
        use nalgebra::Vector3 as V;
        let d = |p0: [f64; 3], p1: [f64; 3], q0: [f64; 3], q1: [f64; 3]| {
            segment_distance(&V::from(p0), &V::from(p1), &V::from(q0), &V::from(q1))
        };
        // Crossing at right angles 1 apart; parallel 2 apart; beyond an end; a point.
        assert!(
            (d(
                [-1.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, -1.0, 1.0],
                [0.0, 1.0, 1.0]
            ) - 1.0)
                .abs()
                < 1e-12
        );
        assert!(
            (d(
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 2.0, 0.0],
                [1.0, 2.0, 0.0]
            ) - 2.0)
                .abs()
                < 1e-12
        );
        assert!(
            (d(
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [3.0, 0.0, 0.0],
                [4.0, 0.0, 0.0]
            ) - 2.0)
                .abs()
                < 1e-12
        );
        assert!(
            (d(
                [0.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
                [-1.0, 0.0, 0.0],
                [1.0, 0.0, 0.0]
            ) - 1.0)
                .abs()
                < 1e-12
        );
    }
}
