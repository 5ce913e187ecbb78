use super::*;
use crate::{grasp, ik};

fn max_abs(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// A fixed error of the size the virtual cell hides: 1.5 deg offsets and 1 mm lengths at most.
fn truth() -> ArmErrors {
    ArmErrors {
        zero_rad: [1.2, -1.4, 1.1, -0.8, 1.5, -0.9].map(f64::to_radians),
        link_mm: [0.8, -0.9, 0.7, -0.6, 0.5],
    }
}

/// The joints that put `arm`'s cup top-down at `p` with `yaw`.
fn reach(arm: &Arm, p: [f64; 3], yaw: f64) -> Joints {
    grasp::top_down_quarter_turns(p, yaw)
        .iter()
        .find_map(|g| ik::solve(arm, g, &[0.0; JOINTS]).ok())
        .unwrap_or_else(|| panic!("{p:?} out of reach"))
        .best()
}

/// Where a block gripped at the true cup pose for `q_pick` goes when the true arm reaches
/// `q_place`: the simulated world of the test.
fn land(true_arm: &Arm, before: BlockPose, q_pick: &Joints, q_place: &Joints) -> BlockPose {
    let t = Transfer {
        pick_q_rad: *q_pick,
        place_q_rad: *q_place,
        before,
        after: before,
    };
    let [x, y, yaw_rad] = predict(true_arm, &t);
    BlockPose {
        centre_mm: [x, y, 35.0],
        yaw_rad,
    }
}

/// A calibration routine planned with `model`, run on `true_arm`: one block moved from spot to
/// spot (given as x, y, top z, yaw), each pick aimed where the block was seen.
fn routine(model: &Arm, true_arm: &Arm, spots: &[[f64; 4]]) -> Vec<Transfer> {
    let mut seen = BlockPose {
        centre_mm: [150.0, 0.0, 35.0],
        yaw_rad: 0.0,
    };
    let mut out = Vec::new();
    for s in spots {
        let q_pick = reach(model, seen.centre_mm, seen.yaw_rad);
        let q_place = reach(model, [s[0], s[1], s[2]], s[3]);
        let mut after = land(true_arm, seen, &q_pick, &q_place);
        after.centre_mm[2] = s[2];
        out.push(Transfer {
            pick_q_rad: q_pick,
            place_q_rad: q_place,
            before: seen,
            after,
        });
        seen = after;
    }
    out
}

fn spots() -> Vec<[f64; 4]> {
    vec![
        [160.0, 50.0, 35.0, 0.3],
        [110.0, -80.0, 105.0, -0.4],
        [80.0, 120.0, 35.0, 0.6],
        [150.0, -30.0, 70.0, -0.2],
        [90.0, 90.0, 140.0, 0.1],
        [100.0, -140.0, 35.0, 0.5],
        [140.0, 0.0, 105.0, -0.6],
        [90.0, 40.0, 70.0, 0.2],
        [170.0, 20.0, 35.0, -0.3],
        [110.0, -60.0, 140.0, 0.4],
        [100.0, 90.0, 105.0, -0.1],
        [150.0, -90.0, 35.0, 0.0],
    ]
}

/// Cup position error of `model` against `true_arm` at grasps over the board, mm, per axis.
fn cup_errors(model: &Arm, true_arm: &Arm) -> [f64; 3] {
    let grid = [80.0, 120.0, 160.0].into_iter().flat_map(|x| {
        [-100.0, -30.0, 30.0, 100.0]
            .into_iter()
            .flat_map(move |y| [35.0, 140.0, 280.0].map(|z| [x, y, z]))
    });
    worst_per_axis(cup_misses(model, true_arm, grid))
}

/// The largest miss along each axis, mm.
fn worst_per_axis(misses: impl Iterator<Item = Vector3<f64>>) -> [f64; 3] {
    misses.fold([0.0; 3], |w, m| {
        core::array::from_fn(|i| w[i].max(m[i].abs()))
    })
}

#[test]
fn no_errors_is_the_nominal_arm() {
    let arm = Arm::rexarm();
    let same = ArmErrors::NONE.apply(&arm).unwrap();
    assert_eq!(same, arm);
}

#[test]
fn zero_offsets_turn_the_joints_and_lengths_stretch_the_links() {
    let arm = Arm::rexarm();
    let e = truth();
    let bent = e.apply(&arm).unwrap();
    let q = [0.3, -0.5, 0.8, 0.2, -0.7, 0.4];
    let turned: Joints = std::array::from_fn(|i| q[i] + e.zero_rad[i]);
    let only_zero = ArmErrors {
        link_mm: [0.0; LINKS],
        ..e
    }
    .apply(&arm)
    .unwrap();
    let d = only_zero.fk(&q).translation_mm - arm.fk(&turned).translation_mm;
    assert!(d.norm() < 1e-9, "{d}");
    let l = bent.links();
    let n = arm.links();
    assert!((l.l2_mm - n.l2_mm - e.link_mm[1]).abs() < 1e-12);
    assert!((l.a6_mm - n.a6_mm - e.link_mm[4]).abs() < 1e-12);
    // The IK of the changed arm is exact for it.
    let target = grasp::top_down([180.0, 40.0, 35.0], 0.2);
    let s = ik::solve(&bent, &target, &[0.0; JOINTS]).unwrap().best();
    assert!((bent.fk(&s).translation_mm - target.translation_mm).norm() < 1e-9);
}

#[test]
fn params_round_trip() {
    let e = truth();
    assert_eq!(ArmErrors::from_params(&e.to_params()), e);
}

#[test]
fn a_fit_of_the_routine_puts_the_cup_within_a_millimetre_or_two() {
    let nominal = Arm::rexarm();
    let true_arm = truth().apply(&nominal).unwrap();
    let before = cup_errors(&nominal, &true_arm);
    let transfers = routine(&nominal, &true_arm, &spots());
    let fit = fit(&nominal, &transfers, &FitOptions::default()).unwrap();
    let model = fit.errors.apply(&nominal).unwrap();
    let after = cup_errors(&model, &true_arm);
    // Measured: 4.8 mm before, 1.0 / 0.6 / 2.2 mm (x, y, z) after, with the arm's tolerance as
    // the prior. What is left is mostly what transfers cannot see: l01 and d56 move the cup
    // straight up (and the last joint's offset and the tool lengths cancel out of
    // F(place) F(pick)^-1 altogether).
    assert!(max_abs(&before) > 4.0, "the errors matter: {before:?}");
    assert!(
        after[0].max(after[1]) < 1.5 && after[2] < 2.5,
        "{after:?} (before {before:?})"
    );
    assert!(
        fit.rms_fitted_mm < 0.6 && fit.rms_nominal_mm > 3.0,
        "{fit:?}"
    );
    // It predicts the moves it did not see, so it is kept.
    assert!(fit.accepted && fit.rms_holdout_mm < 1.0, "{fit:?}");
    assert_eq!(fit.errors, fit.fitted);
}

#[test]
fn a_fit_of_the_cameras_own_error_is_rejected_and_the_arm_stays_nominal() {
    // An exact arm, a camera that sees every block up to 3 mm off, differently at each spot
    // (a fixed pseudo-random pattern): the fit can shave the in-sample miss by explaining
    // some of the pattern with the arm, but not predict a move it has not seen.
    let nominal = Arm::rexarm();
    let mut transfers = routine(&nominal, &nominal, &spots());
    for (k, t) in transfers.iter_mut().enumerate() {
        let k = k as f64;
        t.after.centre_mm[0] += 3.0 * (12.9898 * k).sin();
        t.after.centre_mm[1] += 3.0 * (78.233 * k).cos();
    }
    let fit = fit(&nominal, &transfers, &FitOptions::default()).unwrap();
    assert!(!fit.accepted, "{fit:?}");
    assert!(
        fit.rms_holdout_mm > FitOptions::default().max_holdout_ratio * fit.rms_nominal_mm,
        "{fit:?}"
    );
    assert_eq!(fit.errors, ArmErrors::NONE);
    assert_ne!(
        fit.fitted,
        ArmErrors::NONE,
        "the fit found something to reject"
    );
}

#[test]
fn a_fit_of_an_exact_arm_stays_at_zero() {
    let nominal = Arm::rexarm();
    let transfers = routine(&nominal, &nominal, &spots());
    let fit = fit(&nominal, &transfers, &FitOptions::default()).unwrap();
    assert!(max_abs(&fit.errors.to_params()) < 1e-9, "{fit:?}");
}

#[test]
fn too_few_or_non_finite_transfers_are_refused() {
    let nominal = Arm::rexarm();
    let mut transfers = routine(&nominal, &nominal, &spots());
    assert!(matches!(
        fit(&nominal, &transfers[..3], &FitOptions::default()),
        Err(FitError::TooFew { got: 3, need: 4 })
    ));
    transfers[2].after.centre_mm[0] = f64::NAN;
    assert_eq!(
        fit(&nominal, &transfers, &FitOptions::default()),
        Err(FitError::NonFinite { index: 2 })
    );
}

#[test]
fn yaw_differences_fold_onto_a_quarter_turn() {
    let q = std::f64::consts::FRAC_PI_2;
    assert!((quarter_wrap(q + 0.1) - 0.1).abs() < 1e-12);
    assert!((quarter_wrap(-q - 0.1) + 0.1).abs() < 1e-12);
    assert!((quarter_wrap(0.3) - 0.3).abs() < 1e-12);
}
