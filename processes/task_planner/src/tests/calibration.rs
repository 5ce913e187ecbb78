//! The arm calibration routine on a fake cell whose arm is off its table.

use kinematics::Arm;
use kinematics::calibration::{ArmErrors, cup_misses};

use super::fake_cell::FakeCell;
use super::{DT_NS, cfg, hold_q, random_scene};
use crate::{ArmCalibrationFile, ArmCalibrator, Inputs, LogEvent};
use shared_types::{TaskKind, TaskStep};

/// An arm as far off as the virtual cell's hidden ones get.
fn truth() -> ArmErrors {
    ArmErrors {
        zero_rad: [1.3, -1.1, 1.2, -0.9, 1.4, -1.0].map(f64::to_radians),
        link_mm: [0.7, -0.8, 0.9, -0.5, 0.6],
    }
}

/// Worst cup miss (x, y, z) of `model` on `true_arm` over top-down grasps on the board, mm.
fn cup_errors(model: &Arm, true_arm: &Arm) -> [f64; 3] {
    let grid = [-160.0, -80.0, 80.0, 160.0].into_iter().flat_map(|x| {
        [-120.0, 0.0, 120.0]
            .into_iter()
            .flat_map(move |y| [35.0, 140.0].map(|z| [x, y, z]))
    });
    cup_misses(model, true_arm, grid).fold([0.0; 3], |w, m| {
        core::array::from_fn(|i| w[i].max(m[i].abs()))
    })
}

#[test]
fn the_routine_finds_an_imperfect_arm_from_the_blocks_it_moved() {
    let cfg = cfg();
    let true_arm = truth().apply(&cfg.arm).unwrap();
    let mut cell = FakeCell::new(&cfg, random_scene(5, false, &cfg), hold_q(&cfg), 5);
    cell.true_arm = true_arm.clone();
    let mut cal = ArmCalibrator::new(cfg.clone(), 1).unwrap();
    let mut events = Vec::new();
    let mut t = 0;
    while !cal.finished() && t < 400_000_000_000 {
        t += DT_NS;
        cell.step(t);
        let (state, status, detections) = (cell.state, cell.status, cell.detections);
        let out = cal.step(
            t,
            &Inputs {
                arm_state: Some(&state),
                arm_status: Some(&status),
                detections: detections.as_ref(),
            },
        );
        assert_eq!(out.status.task, TaskKind::CalibrateArm.code());
        if let Some(plan) = out.plan {
            cell.submit(plan);
        }
        events.extend(out.events);
    }
    let fit = match cal.result() {
        Some(Ok(fit)) => fit.clone(),
        other => panic!(
            "{other:?}: {:#?}",
            &events[events.len().saturating_sub(8)..]
        ),
    };
    assert_eq!(cal.task_step(), TaskStep::Done);
    assert!(
        events
            .iter()
            .any(|e| matches!(e, LogEvent::ArmFitted { .. }))
    );
    assert!(!events.iter().any(|e| matches!(e, LogEvent::Done { .. })));
    let transfers = cal.transfers();
    assert!(transfers.len() >= 12, "{} transfers", transfers.len());
    let fitted = fit.errors.apply(&cfg.arm).unwrap();
    let before = cup_errors(&cfg.arm, &true_arm);
    let after = cup_errors(&fitted, &true_arm);
    assert!(before.iter().any(|e| *e > 3.0), "{before:?}");
    // Measured: 4.0 / 5.4 / 2.0 mm (x, y, z) before, 1.3 / 1.2 / 3.4 mm after: across the
    // board the fit helps, in height it does not. Height is what the transfers see least (only
    // through the shoulder's lever changing with the cup's height), and the fake camera's
    // 0.8 mm noise is enough to tip it: the open problem of the routine (task_planner README).
    assert!(
        after[0].max(after[1]) < 2.0,
        "{after:?} (before {before:?})"
    );
    assert!(after[2] < 4.0, "{after:?} (before {before:?})");
    // The file round-trips and refuses nonsense.
    let file = ArmCalibrationFile::from_fit(&fit, transfers.len());
    let path = std::path::Path::new("arm.toml");
    let back = ArmCalibrationFile::parse(&file.to_toml(), path).unwrap();
    assert_eq!(back.transfers, file.transfers);
    assert!((back.errors().zero_rad[1] - fit.errors.zero_rad[1]).abs() < 1e-9);
    let mut bad = file;
    bad.zero_offset_deg[2] = 45.0;
    let e = ArmCalibrationFile::parse(&bad.to_toml(), path).unwrap_err();
    assert!(
        e.contains("arm.toml") && e.contains("zero_offset_deg[2]"),
        "{e}"
    );
}
