//! Hostile files: the shipped colour model (`config/colors.toml`) and a calibration file cut
//! short, with bits flipped, lines deleted or doubled, values replaced by NaN, infinities, huge
//! numbers or the wrong type (`rt_config::hostile`), and plain random bytes. Loading never
//! panics; it accepts the file (and then the model works: finite scores, a finite camera pose)
//! or rejects it with an error that names the file and the place (a line and column, or the
//! key).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use rt_config::hostile::{HOSTILE_VALUES, Mutation, apply};
use vision::calibration::{
    CALIBRATION_VERSION, DepthSection, ExtrinsicSection, HeightModel, IntrinsicsSection,
    RegistrationSection,
};
use vision::{Calibration, CalibrationFile, ColorModel, Intrinsics, VisionError};

const COLORS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/colors.toml");

fn mutation() -> impl Strategy<Value = Mutation> {
    let at = any::<usize>();
    prop_oneof![
        1 => at.prop_map(Mutation::Truncate),
        1 => (at, any::<u8>()).prop_map(|(at, bit)| Mutation::FlipBit { at, bit }),
        1 => (at, any::<u8>()).prop_map(|(at, byte)| Mutation::SetByte { at, byte }),
        1 => at.prop_map(Mutation::DeleteLine),
        1 => at.prop_map(Mutation::DuplicateLine),
        3 => (at, 0..HOSTILE_VALUES.len())
            .prop_map(|(line, value)| Mutation::SetValue { line, value }),
        1 => (at, proptest::collection::vec(any::<u8>(), 1..12))
            .prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
    ]
}

fn mutated(original: &[u8]) -> impl Strategy<Value = Vec<u8>> + use<> {
    let original = original.to_vec();
    proptest::collection::vec(mutation(), 1..4).prop_map(move |ms| {
        ms.iter()
            .fold(original.clone(), |bytes, m| apply(&bytes, m))
    })
}

/// A calibration as `rexarm calibrate` writes one.
fn calibration_text() -> Vec<u8> {
    let file = CalibrationFile {
        version: CALIBRATION_VERSION,
        created_utc: "2026-12-15T10:42:22Z".into(),
        method: "auto".into(),
        sources: vec!["sim".into()],
        intrinsics: IntrinsicsSection {
            source: "nominal".into(),
            model: Intrinsics {
                fx: 523.0,
                fy: 523.0,
                cx: 308.0,
                cy: 255.0,
                dist: [0.1, -0.2, 0.0, 0.0, 0.0],
            },
            rms_px: Some(0.3),
            images_used: 0,
        },
        registration: RegistrationSection {
            source: "fit".into(),
            m: [[0.9, 0.01, 0.04, 20.0], [-0.01, 0.9, 0.0, 30.0]],
            rms_px: 0.4,
            pairs: 40,
        },
        depth: DepthSection {
            source: "fit".into(),
            plane_raw: [0.03, -0.017, 714.5],
            plane_rms_raw: 0.7,
            plane_pixels: 1000,
            height: HeightModel::Tan {
                a_m: 0.1236,
                b_raw: 2842.5,
                c_rad: 1.1863,
            },
            level_rms_mm: Some(1.0),
        },
        extrinsic: ExtrinsicSection {
            source: "solvePnP".into(),
            rvec: [std::f64::consts::PI, 0.0, 0.0],
            tvec_mm: [-10.0, 5.0, 940.0],
            rms_px: 0.5,
            rms_mm: 0.8,
            points: 4,
        },
    };
    Calibration::new(file)
        .unwrap()
        .to_toml()
        .unwrap()
        .into_bytes()
}

/// Top-level keys and tables of the two files: a validation error starts with one.
const KEYS: &[&str] = &[
    "version",
    "created_utc",
    "sources",
    "method",
    "classes",
    "intrinsics",
    "registration",
    "depth",
    "extrinsic",
];

/// The error names the file and a place in it.
fn names_the_place(error: &VisionError, path: &Path) -> Result<(), TestCaseError> {
    let message = error.to_string();
    let VisionError::BadFile {
        path: named,
        reason,
    } = error
    else {
        return Err(TestCaseError::fail(format!(
            "not a BadFile error: {message}"
        )));
    };
    prop_assert_eq!(named.as_path(), path, "{}", message);
    prop_assert!(
        message.starts_with(&path.display().to_string()),
        "{message}"
    );
    let located = reason.contains("line ") || KEYS.iter().any(|k| reason.starts_with(k));
    prop_assert!(located, "no place: {message}");
    Ok(())
}

fn write(bytes: &[u8], name: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    (dir, path)
}

fn check_colors(bytes: &[u8]) -> Result<(), TestCaseError> {
    let (_dir, path) = write(bytes, "colors.toml");
    match ColorModel::load(&path) {
        Ok(model) => {
            for features in [[-1.0, 0.33, 0.33], [-3.0, 0.5, 0.2], [0.0, 0.0, 0.0]] {
                let (_, score) = model.classify(features);
                prop_assert!(!score.is_nan(), "a NaN score from an accepted model");
            }
            Ok(())
        }
        Err(e) => names_the_place(&e, &path),
    }
}

fn check_calibration(bytes: &[u8]) -> Result<(), TestCaseError> {
    let (_dir, path) = write(bytes, "calibration.toml");
    match Calibration::load(&path) {
        Ok(cal) => {
            let c = cal.pose().camera_centre_mm();
            prop_assert!(c.iter().all(|v| v.is_finite()) && c.z > 0.0, "{c:?}");
            let _ = cal.world_to_rgb(0.0, 0.0, 0.0);
            let _ = cal.rgb_to_world(320.0, 240.0, 0.0);
            let _ = cal.height_mm(700.0, 650);
            Ok(())
        }
        Err(e) => names_the_place(&e, &path),
    }
}

fn config(cases: u32) -> Config {
    Config {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x4057_11E5),
        ..Config::default()
    }
}

proptest! {
    #![proptest_config(config(1_000))]

    #[test]
    fn a_mutated_colour_model_loads_or_names_the_place(
        bytes in mutated(&std::fs::read(COLORS).unwrap()),
    ) {
        check_colors(&bytes)?;
    }

    #[test]
    fn a_mutated_calibration_loads_or_names_the_place(bytes in mutated(&calibration_text())) {
        check_calibration(&bytes)?;
    }

    #[test]
    fn random_bytes_as_either_file_are_rejected_with_a_place(
        bytes in proptest::collection::vec(any::<u8>(), 0..300),
    ) {
        check_colors(&bytes)?;
        check_calibration(&bytes)?;
    }
}

#[test]
fn the_shipped_files_load() {
    assert!(ColorModel::load(Path::new(COLORS)).is_ok());
    let (_dir, path) = write(&calibration_text(), "calibration.toml");
    assert!(Calibration::load(&path).is_ok());
}

#[test]
fn a_finite_but_huge_rvec_is_rejected_not_a_nan_pose() {
    let text = String::from_utf8(calibration_text()).unwrap();
    let text = text.replace(
        &format!("rvec = [{:?}, 0.0, 0.0]", std::f64::consts::PI),
        "rvec = [1e308, 1e308, 0.0]",
    );
    assert!(text.contains("1e308"), "{text}");
    let (_dir, path) = write(text.as_bytes(), "calibration.toml");
    let e = Calibration::load(&path).unwrap_err().to_string();
    assert!(e.contains("extrinsic"), "{e}");
}

#[test]
fn text_that_is_not_utf8_is_located() {
    let mut bytes = std::fs::read(COLORS).unwrap();
    bytes.insert(2, 0xC3);
    bytes.insert(3, 0x28);
    let (_dir, path) = write(&bytes, "colors.toml");
    let e = ColorModel::load(&path).unwrap_err().to_string();
    assert!(e.contains("line 1, column 3: not UTF-8"), "{e}");
}
