//! The virtual cell's arm is not its table: a hidden error per cell, drawn from the cell's seed
//! the way the hidden camera is (`render::Rig::sampled`).
//!
//! Each servo horn sits up to [`ZERO_OFFSET_MAX_DEG`] off its joint's zero and each link is up to
//! [`LINK_ERROR_MAX_MM`] off its nominal length, so FK of the servo readings misses the cup by a
//! few millimetres over the board, as on the seed's arm (its Table III: 0 to 4.2 mm). The world,
//! the renderer and the servos' load use the true arm; the planner sees only the nominal one and
//! whatever an arm calibration found.

use kinematics::calibration::{ArmErrors, LINKS};
use kinematics::{Arm, GeometryError, JOINTS};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Largest zero offset of a joint, deg (issue 14's bound; 1.5 deg at the shoulder moves a cup
/// 150 mm out by 3.9 mm, about the seed's worst reading in Table III).
pub const ZERO_OFFSET_MAX_DEG: f64 = 1.5;
/// Largest error of a link's length, mm (brackets cut and drilled to a millimetre).
pub const LINK_ERROR_MAX_MM: f64 = 1.0;

/// Mixed into the cell's seed, so the arm's draws are unrelated to the camera's and the light's.
const ARM_SEED: u64 = 0x4152_4d5f_4552_5253;

/// The hidden error of the cell of `seed`: every offset and length error uniform within its
/// bound.
pub fn hidden_arm_errors(seed: u64) -> ArmErrors {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ARM_SEED);
    let zero = ZERO_OFFSET_MAX_DEG.to_radians();
    ArmErrors {
        zero_rad: std::array::from_fn::<f64, JOINTS, _>(|_| rng.gen_range(-zero..=zero)),
        link_mm: std::array::from_fn::<f64, LINKS, _>(|_| {
            rng.gen_range(-LINK_ERROR_MAX_MM..=LINK_ERROR_MAX_MM)
        }),
    }
}

/// The true arm of a cell: `nominal` with the hidden error of `seed`, or `nominal` itself when
/// `seed` is `None` (no `--hidden-arm`).
///
/// # Errors
///
/// [`GeometryError`] if the error would leave a length non-positive (not with the bounds above
/// and a real arm).
pub fn true_arm(nominal: &Arm, seed: Option<u64>) -> Result<Arm, GeometryError> {
    match seed {
        Some(seed) => hidden_arm_errors(seed).apply(nominal),
        None => Ok(nominal.clone()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_within_bounds_differ_by_seed_and_repeat() {
        let a = hidden_arm_errors(1);
        assert_eq!(a, hidden_arm_errors(1));
        assert_ne!(a, hidden_arm_errors(2));
        for seed in 0..50 {
            let e = hidden_arm_errors(seed);
            assert!(e.zero_rad.iter().all(|z| z.abs() <= 1.5f64.to_radians()));
            assert!(e.link_mm.iter().all(|l| l.abs() <= 1.0));
        }
    }

    #[test]
    fn the_true_arm_misses_by_millimetres_and_exact_is_nominal() {
        let nominal = Arm::rexarm();
        assert_eq!(true_arm(&nominal, None).unwrap(), nominal);
        let q = [0.4, -0.6, 1.2, 0.0, 0.9, 0.0];
        let mut worst: f64 = 0.0;
        for seed in 0..20 {
            let arm = true_arm(&nominal, Some(seed)).unwrap();
            let d = arm.fk(&q).translation_mm - nominal.fk(&q).translation_mm;
            worst = worst.max(d.norm());
            assert!(d.norm() < 15.0, "seed {seed}: {d}");
        }
        assert!(worst > 2.0, "{worst}");
    }
}
