//! Hostile files: the shipped `config/cell.toml` and a `ports.toml` cut short, with bits flipped,
//! lines deleted or doubled, values replaced by NaN, infinities, huge numbers or the wrong type,
//! bytes inserted, and plain random bytes. Loading never panics; it accepts the file or rejects
//! it with an error that names the file and the place (a line and column, or a key).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;

use common::CELL_PATH;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use rt_config::hostile::{HOSTILE_VALUES, Mutation, apply};
use rt_config::{CellConfig, ConfigError, PortsFile};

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

fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    proptest::collection::vec(mutation(), 1..4)
}

fn config() -> Config {
    Config {
        cases: 1_000,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x4057_11E5),
        ..Config::default()
    }
}

/// The error names `path` and a place in it.
fn names_the_place(error: &ConfigError, path: &Path) -> Result<(), TestCaseError> {
    let message = error.to_string();
    prop_assert_eq!(error.path(), path, "{}", message);
    prop_assert!(
        message.starts_with(&path.display().to_string()),
        "{message}"
    );
    match error {
        ConfigError::Io { .. } => {
            prop_assert!(false, "an I/O error for a readable file: {message}")
        }
        ConfigError::Parse { location, key, .. } => {
            prop_assert!(location.is_some() || key.is_some(), "no place: {message}")
        }
        ConfigError::Invalid { key, .. } => prop_assert!(!key.is_empty(), "{message}"),
    }
    Ok(())
}

fn check_cell(bytes: &[u8]) -> Result<(), TestCaseError> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cell.toml");
    std::fs::write(&path, bytes).unwrap();
    match CellConfig::load(&path) {
        Ok(_) => Ok(()),
        Err(e) => names_the_place(&e, &path),
    }
}

fn shipped_ports() -> Vec<u8> {
    b"servo_bus = \"/tmp/sim/servo_bus.tty\"\ngripper = \"/tmp/sim/gripper.tty\"\n".to_vec()
}

fn check_ports(bytes: &[u8]) -> Result<(), TestCaseError> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(PortsFile::FILE_NAME);
    std::fs::write(&path, bytes).unwrap();
    match PortsFile::load(&path) {
        Ok(_) => Ok(()),
        Err(e) => names_the_place(&e, &path),
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_mutated_cell_file_loads_or_names_the_place(ms in mutations()) {
        let mut bytes = std::fs::read(CELL_PATH).unwrap();
        for m in &ms {
            bytes = apply(&bytes, m);
        }
        check_cell(&bytes)?;
    }

    #[test]
    fn a_mutated_ports_file_loads_or_names_the_place(ms in mutations()) {
        let mut bytes = shipped_ports();
        for m in &ms {
            bytes = apply(&bytes, m);
        }
        check_ports(&bytes)?;
    }

    #[test]
    fn random_bytes_as_either_file_are_rejected_with_a_place(
        bytes in proptest::collection::vec(any::<u8>(), 0..300),
    ) {
        check_cell(&bytes)?;
        check_ports(&bytes)?;
    }
}

#[test]
fn text_that_is_not_utf8_is_located() {
    let mut bytes = std::fs::read(CELL_PATH).unwrap();
    let line3 = bytes
        .iter()
        .enumerate()
        .filter(|&(_, &b)| b == b'\n')
        .nth(1)
        .map(|(i, _)| i + 1)
        .unwrap();
    bytes.insert(line3 + 2, 0xFF);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cell.toml");
    std::fs::write(&path, &bytes).unwrap();
    let e = CellConfig::load(&path).unwrap_err();
    assert!(
        e.to_string()
            .contains("cell.toml:3:3: not UTF-8: byte 0xFF"),
        "{e}"
    );
}
