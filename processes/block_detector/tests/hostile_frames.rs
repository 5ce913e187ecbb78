//! Hostile camera frames as the block detector takes them off `camera/frame`: headers with any
//! geometry and source code, and images of noise, constant and saturated values, no-data depth,
//! out-of-range disparities and block-like patches at random places. The header check refuses a
//! bad header naming the frame; the detector never panics, and what it writes passes the wire
//! checks (a `Wire` error would be a detector bug).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use block_detector::core::{BlockFinder, FrameError, frame_view};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use shared_types::{BlockDetectionsV1, CameraFrameV1, FRAME_HEIGHT, FRAME_WIDTH, FrameSource};
use vision::calibration::{
    CALIBRATION_VERSION, DepthSection, ExtrinsicSection, HeightModel, IntrinsicsSection,
    RegistrationSection,
};
use vision::{Calibration, CalibrationFile, ColorModel, DetectParams, Intrinsics};

fn workspace() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A calibration of the virtual cell's camera, about 940 mm above the board.
fn calibration() -> Calibration {
    Calibration::new(CalibrationFile {
        version: CALIBRATION_VERSION,
        created_utc: "2026-12-15T10:42:22Z".into(),
        method: "test".into(),
        sources: vec!["hostile_frames".into()],
        intrinsics: IntrinsicsSection {
            source: "nominal".into(),
            model: Intrinsics {
                fx: 523.0,
                fy: 523.0,
                cx: 320.0,
                cy: 240.0,
                dist: [0.0; 5],
            },
            rms_px: None,
            images_used: 0,
        },
        registration: RegistrationSection {
            source: "nominal".into(),
            m: [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]],
            rms_px: 0.0,
            pairs: 0,
        },
        depth: DepthSection {
            source: "nominal".into(),
            plane_raw: [0.0, 0.0, 714.5],
            plane_rms_raw: 0.7,
            plane_pixels: 1000,
            height: HeightModel::Tan {
                a_m: 0.1236,
                b_raw: 2842.5,
                c_rad: 1.1863,
            },
            level_rms_mm: None,
        },
        extrinsic: ExtrinsicSection {
            source: "nominal".into(),
            rvec: [std::f64::consts::PI, 0.0, 0.0],
            tvec_mm: [0.0, 0.0, 940.0],
            rms_px: 0.0,
            rms_mm: 0.0,
            points: 4,
        },
    })
    .unwrap()
}

fn finder() -> BlockFinder {
    let cell = rt_config::CellConfig::load(workspace().join("config/cell.toml")).unwrap();
    let colors = ColorModel::load(&workspace().join("config/colors.toml")).unwrap();
    let params = DetectParams::for_block(cell.blocks().size_mm, cell.board().size_mm);
    BlockFinder::new(colors, params, cell.arm().clone())
}

/// A small seeded generator for the pixels (the frame is too big to draw byte by byte).
struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// How the images of a frame are filled.
#[derive(Debug, Clone, Copy)]
enum Fill {
    /// Every byte and disparity random (disparities over the whole u16 range).
    Noise,
    /// One colour and one disparity everywhere.
    Constant([u8; 3], u16),
    /// A flat board with rectangles of random colour and disparity, some at the edges.
    Patches(u8),
}

fn fill() -> impl Strategy<Value = Fill> {
    let depth = prop_oneof![
        Just(0u16),
        Just(2047),
        Just(2048),
        Just(u16::MAX),
        600u16..900
    ];
    prop_oneof![
        Just(Fill::Noise),
        (any::<[u8; 3]>(), depth).prop_map(|(c, d)| Fill::Constant(c, d)),
        (1u8..40).prop_map(Fill::Patches),
    ]
}

fn paint(frame: &mut CameraFrameV1, fill: Fill, seed: u64) {
    let mut rng = XorShift(seed | 1);
    match fill {
        Fill::Noise => {
            for b in frame.rgb.iter_mut() {
                *b = rng.next() as u8;
            }
            for d in frame.depth_raw.iter_mut() {
                *d = rng.next() as u16;
            }
        }
        Fill::Constant(c, d) => {
            for px in frame.rgb.chunks_exact_mut(3) {
                px.copy_from_slice(&c);
            }
            frame.depth_raw.fill(d);
        }
        Fill::Patches(n) => {
            for px in frame.rgb.chunks_exact_mut(3) {
                px.copy_from_slice(&[150, 140, 120]);
            }
            frame.depth_raw.fill(714);
            for _ in 0..n {
                let (w, h) = (1 + rng.next() as usize % 80, 1 + rng.next() as usize % 80);
                let (x0, y0) = (
                    rng.next() as usize % FRAME_WIDTH,
                    rng.next() as usize % FRAME_HEIGHT,
                );
                let c = [rng.next() as u8, rng.next() as u8, rng.next() as u8];
                let d = match rng.next() % 4 {
                    0 => 2047,
                    1 => rng.next() as u16,
                    _ => 600 + (rng.next() % 114) as u16,
                };
                for y in y0..(y0 + h).min(FRAME_HEIGHT) {
                    for x in x0..(x0 + w).min(FRAME_WIDTH) {
                        let i = y * FRAME_WIDTH + x;
                        frame.rgb[3 * i..3 * i + 3].copy_from_slice(&c);
                        frame.depth_raw[i] = d;
                    }
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(Config {
        cases: 2_000,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x4057_11E5),
        ..Config::default()
    })]

    #[test]
    fn any_header_is_taken_or_refused_naming_the_frame(
        seq in any::<u64>(),
        width in prop_oneof![Just(FRAME_WIDTH as u32), any::<u32>()],
        height in prop_oneof![Just(FRAME_HEIGHT as u32), any::<u32>()],
        source in prop_oneof![0u8..4, any::<u8>()],
    ) {
        thread_local! {
            static FRAME: std::cell::RefCell<Box<CameraFrameV1>> =
                std::cell::RefCell::new(CameraFrameV1::new_boxed(0, 0, FrameSource::Recording));
        }
        FRAME.with_borrow_mut(|frame| -> Result<(), TestCaseError> {
            (frame.seq, frame.width, frame.height, frame.source) = (seq, width, height, source);
            match frame_view(frame) {
                Ok(view) => prop_assert!(view.rgb.len() >= 3 * FRAME_WIDTH * FRAME_HEIGHT),
                Err(e @ FrameError::Malformed { .. }) => {
                    let seq_named = format!("frame {seq}: malformed");
                    prop_assert!(e.to_string().starts_with(&seq_named), "{e}");
                }
                Err(e) => prop_assert!(false, "{e}"),
            }
            Ok(())
        })?;
    }
}

proptest! {
    #![proptest_config(Config {
        cases: 24,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x4057_11E5),
        ..Config::default()
    })]

    #[test]
    fn hostile_images_are_detected_or_refused_never_a_panic(
        fill in fill(),
        seed in any::<u64>(),
        joints in prop_oneof![Just(None), proptest::array::uniform6(-4.0f64..4.0).prop_map(Some)],
    ) {
        thread_local! {
            static STATE: std::cell::RefCell<(BlockFinder, Calibration, Box<CameraFrameV1>)> =
                std::cell::RefCell::new((
                    finder(),
                    calibration(),
                    CameraFrameV1::new_boxed(1, 0, FrameSource::Recording),
                ));
        }
        STATE.with_borrow_mut(|(finder, cal, frame)| -> Result<(), TestCaseError> {
            paint(frame, fill, seed);
            let mut out = BlockDetectionsV1::default();
            match finder.detect_into(frame, cal, joints.as_ref(), &mut out) {
                Ok(found) => {
                    prop_assert!(out.validate().is_ok(), "{:?}", out.validate());
                    prop_assert_eq!(out.blocks().unwrap().len(), found.written);
                }
                Err(e @ FrameError::Detect { .. }) => {
                    prop_assert!(e.to_string().starts_with("frame 1: detection failed"), "{e}");
                }
                Err(e) => prop_assert!(false, "{e}"),
            }
            Ok(())
        })?;
    }
}

#[test]
fn the_detector_runs_on_these_frames_rather_than_refusing_them() {
    let (mut finder, cal) = (finder(), calibration());
    let mut frame = CameraFrameV1::new_boxed(1, 0, FrameSource::Recording);
    let mut detected = 0;
    for (i, fill) in [
        Fill::Patches(30),
        Fill::Noise,
        Fill::Constant([90, 90, 90], 714),
    ]
    .into_iter()
    .enumerate()
    {
        paint(&mut frame, fill, 7 + i as u64);
        let mut out = BlockDetectionsV1::default();
        match finder.detect_into(&frame, &cal, None, &mut out) {
            Ok(_) => detected += 1,
            Err(e) => eprintln!("{fill:?}: {e}"),
        }
    }
    assert!(detected >= 2, "the detector refused most frames");
}
