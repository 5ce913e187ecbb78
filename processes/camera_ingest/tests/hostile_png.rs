//! Hostile PNG frames for the files source (`png_io`): a valid RGB and depth frame as the
//! recorder writes them, cut short, with bits flipped, bytes set or inserted
//! (`rt_config::hostile`), and plain random bytes. Reading never panics; it fills the frame or
//! fails with an error that names the file (and, for a bad depth value, the pixel).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use camera_ingest::depth::DepthFormat;
use camera_ingest::png_io::{read_depth_into, read_rgb_into, write_depth_raw11, write_rgb};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use rt_config::hostile::{Mutation, apply};
use shared_types::{CameraFrameV1, FrameSource};

/// A frame with some structure, written as the recorder writes it: (rgb.png, depth.png) bytes.
fn shipped() -> (Vec<u8>, Vec<u8>) {
    let mut frame = CameraFrameV1::new_boxed(1, 0, FrameSource::Recording);
    for (i, b) in frame.rgb.iter_mut().enumerate() {
        *b = (i / 7 % 251) as u8;
    }
    for (i, d) in frame.depth_raw.iter_mut().enumerate() {
        *d = if i % 97 == 0 {
            2047
        } else {
            600 + (i % 300) as u16
        };
    }
    let dir = tempfile::tempdir().unwrap();
    let (rgb, depth) = (dir.path().join("rgb.png"), dir.path().join("depth.png"));
    write_rgb(&rgb, &frame).unwrap();
    write_depth_raw11(&depth, &frame, &mut Vec::new()).unwrap();
    (std::fs::read(rgb).unwrap(), std::fs::read(depth).unwrap())
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let at = any::<usize>();
    // Most of a PNG is compressed pixels: aim half of the changes at the headers.
    let head = 0usize..120;
    prop_oneof![
        at.prop_map(Mutation::Truncate),
        (at, any::<u8>()).prop_map(|(at, bit)| Mutation::FlipBit { at, bit }),
        (head.clone(), any::<u8>()).prop_map(|(at, bit)| Mutation::FlipBit { at, bit }),
        (head.clone(), any::<u8>()).prop_map(|(at, byte)| Mutation::SetByte { at, byte }),
        (head, proptest::collection::vec(any::<u8>(), 1..12))
            .prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
    ]
}

fn check(rgb: &[u8], depth: &[u8]) -> Result<(), TestCaseError> {
    thread_local! {
        static FRAME: std::cell::RefCell<Box<CameraFrameV1>> =
            std::cell::RefCell::new(CameraFrameV1::new_boxed(0, 0, FrameSource::Recording));
    }
    let dir = tempfile::tempdir().unwrap();
    let (rgb_path, depth_path) = (dir.path().join("rgb.png"), dir.path().join("depth.png"));
    std::fs::write(&rgb_path, rgb).unwrap();
    std::fs::write(&depth_path, depth).unwrap();
    FRAME.with_borrow_mut(|frame| -> Result<(), TestCaseError> {
        if let Err(e) = read_rgb_into(&rgb_path, frame) {
            let message = e.to_string();
            prop_assert!(
                message.starts_with(&rgb_path.display().to_string()),
                "{message}"
            );
        }
        for format in [None, Some(DepthFormat::Raw11), Some(DepthFormat::Armlab16)] {
            if let Err(e) = read_depth_into(&depth_path, format, frame, &mut Vec::new()) {
                let message = e.to_string();
                prop_assert!(
                    message.starts_with(&depth_path.display().to_string()),
                    "{message}"
                );
            }
        }
        Ok(())
    })
}

proptest! {
    #![proptest_config(Config {
        cases: 300,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x4057_11E5),
        ..Config::default()
    })]

    #[test]
    fn mutated_frames_are_read_or_refused_naming_the_file(
        ms in proptest::collection::vec(mutation(), 1..3),
    ) {
        thread_local! {
            static SHIPPED: (Vec<u8>, Vec<u8>) = shipped();
        }
        let (rgb, depth) = SHIPPED.with(|(r, d)| {
            let f = |b: &Vec<u8>| ms.iter().fold(b.clone(), |b, m| apply(&b, m));
            (f(r), f(d))
        });
        check(&rgb, &depth)?;
    }

    #[test]
    fn random_bytes_are_refused_naming_the_file(
        bytes in proptest::collection::vec(any::<u8>(), 0..400),
    ) {
        check(&bytes, &bytes)?;
    }
}

#[test]
fn the_frames_round_trip_unmutated() {
    let (rgb, depth) = shipped();
    let dir = tempfile::tempdir().unwrap();
    let (r, d) = (dir.path().join("rgb.png"), dir.path().join("depth.png"));
    std::fs::write(&r, rgb).unwrap();
    std::fs::write(&d, depth).unwrap();
    let mut frame = CameraFrameV1::new_boxed(0, 0, FrameSource::Recording);
    read_rgb_into(&r, &mut frame).unwrap();
    read_depth_into(&d, None, &mut frame, &mut Vec::new()).unwrap();
    assert_eq!(frame.depth_raw[0], 2047);
    assert_eq!(frame.depth_raw[1], 601);
}
