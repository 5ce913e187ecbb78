//! Hostile files the virtual cell loads: a scene file (`--scene`) and a guide-hand script
//! (`--guide`), cut short, with bits flipped, lines deleted or doubled, values replaced by NaN,
//! infinities, huge numbers or the wrong type (`rt_config::hostile`), and random bytes. Loading
//! never panics; it accepts the file or names the file in its error (and the block or pose and
//! key, or the line and column).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use render::CellGeometry;
use rt_config::hostile::{HOSTILE_VALUES, Mutation, apply};
use virtual_cell::camera::load_scene_file;
use virtual_cell::guide::Guide;

const SCENE: &[u8] = b"# two blocks stacked and one beside them\n\
[[block]]\ncolor = \"red\"\nx_mm = 150\ny_mm = 50\nyaw_deg = 10\n\n\
[[block]]\ncolor = \"blue\"\nx_mm = 150.5\ny_mm = 50\nlayer = 1\n\n\
[[block]]\ncolor = \"pink\"\nx_mm = -100\ny_mm = 0\nz_mm = 30\n";

const GUIDE: &[u8] = b"[[pose]]\nt_ms = 1000\njoints_deg = [10, 20, 30, 40, 50, 60]\n\n\
[[pose]]\nt_ms = 2000\njoints_deg = [20, 20, 30, 40, 50, 0]\n\n\
[[pose]]\nt_ms = 2500\njoints_deg = [0, 0, 0, 0, 0, 0]\n";

fn joints() -> [rt_config::JointConfig; 6] {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
    rt_config::CellConfig::load(path).unwrap().joints().clone()
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let at = any::<usize>();
    prop_oneof![
        1 => at.prop_map(Mutation::Truncate),
        1 => (at, any::<u8>()).prop_map(|(at, bit)| Mutation::FlipBit { at, bit }),
        1 => (at, any::<u8>()).prop_map(|(at, byte)| Mutation::SetByte { at, byte }),
        1 => at.prop_map(Mutation::DeleteLine),
        1 => at.prop_map(Mutation::DuplicateLine),
        4 => (at, 0..HOSTILE_VALUES.len())
            .prop_map(|(line, value)| Mutation::SetValue { line, value }),
        1 => (at, proptest::collection::vec(any::<u8>(), 1..12))
            .prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
    ]
}

fn mutated(original: &'static [u8]) -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(mutation(), 1..4)
        .prop_map(move |ms| ms.iter().fold(original.to_vec(), |b, m| apply(&b, m)))
}

fn check(bytes: &[u8]) -> Result<(), TestCaseError> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hostile.toml");
    std::fs::write(&path, bytes).unwrap();
    let shown = path.display().to_string();
    if let Err(e) = load_scene_file(&path, &CellGeometry::default_cell()) {
        prop_assert!(e.to_string().starts_with(&shown), "scene: {e}");
    }
    thread_local! {
        static JOINTS: [rt_config::JointConfig; 6] = joints();
    }
    if let Err(e) = JOINTS.with(|j| Guide::load(&path, j)) {
        prop_assert!(e.to_string().starts_with(&shown), "guide: {e}");
    }
    Ok(())
}

proptest! {
    #![proptest_config(Config {
        cases: 1_000,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x4057_11E5),
        ..Config::default()
    })]

    #[test]
    fn a_mutated_scene_file_loads_or_names_the_file(bytes in mutated(SCENE)) {
        check(&bytes)?;
    }

    #[test]
    fn a_mutated_guide_loads_or_names_the_file(bytes in mutated(GUIDE)) {
        check(&bytes)?;
    }

    #[test]
    fn random_bytes_are_refused_naming_the_file(
        bytes in proptest::collection::vec(any::<u8>(), 0..300),
    ) {
        check(&bytes)?;
    }
}

#[test]
fn the_unmutated_files_load() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.toml");
    std::fs::write(&path, SCENE).unwrap();
    assert_eq!(
        load_scene_file(&path, &CellGeometry::default_cell())
            .unwrap()
            .len(),
        3
    );
    std::fs::write(&path, GUIDE).unwrap();
    assert_eq!(Guide::load(&path, &joints()).unwrap().poses().len(), 3);
}

#[test]
fn a_guide_time_too_large_for_nanoseconds_is_refused_not_wrapped() {
    let text = "[[pose]]\nt_ms = 18446744073709\njoints_deg = [0, 0, 0, 0, 0, 0]\n\n\
                [[pose]]\nt_ms = 18446744073710\njoints_deg = [0, 0, 0, 0, 0, 0]\n";
    // The second time overflowed `t_ms * 1e6`: a panic in a debug build, a wrapped, earlier
    // time in release.
    let e = Guide::from_toml_str(text, "g.toml", &joints()).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("g.toml: pose[1].t_ms = 18446744073710: more than"),
        "{e}"
    );
}
