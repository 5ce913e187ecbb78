//! The gripper driver's line reader (what the servo loop makes of the Arduino's bytes) on
//! hostile input: any bytes, long garbage lines, stray `'\r'`s. It never panics, never holds
//! more than [`MAX_LINE`] bytes, and hands out exactly the lines a reference splitter finds.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use servo_loop::gripper::{LineReader, MAX_LINE};

/// The contract by other means: split on `'\n'`, keep the terminated lines of at most
/// `MAX_LINE` bytes, drop one `'\r'` at their end.
fn reference(bytes: &[u8]) -> Vec<Vec<u8>> {
    let mut parts: Vec<&[u8]> = bytes.split(|&b| b == b'\n').collect();
    parts.pop(); // not terminated
    parts
        .into_iter()
        .filter(|l| l.len() <= MAX_LINE)
        .map(|l| l.strip_suffix(b"\r").unwrap_or(l).to_vec())
        .collect()
}

fn read_all(bytes: &[u8]) -> Vec<Vec<u8>> {
    let mut reader = LineReader::new();
    let mut lines = Vec::new();
    for &b in bytes {
        if let Some(line) = reader.push(b) {
            assert!(line.len() <= MAX_LINE);
            lines.push(line.to_vec());
        }
    }
    lines
}

/// Bytes the board says, bytes it never says, and runs long enough to overflow a line.
fn board_bytes() -> impl Strategy<Value = Vec<u8>> {
    let piece = prop_oneof![
        3 => proptest::sample::select(
            vec![&b"READY\n"[..], b"1\n", b"0\n", b"\r\n", b"\n", b"READY\r\n", b"READ"]
        ).prop_map(<[u8]>::to_vec),
        2 => proptest::collection::vec(any::<u8>(), 0..8),
        1 => (1usize..3 * MAX_LINE, any::<u8>()).prop_map(|(n, b)| vec![b; n]),
    ];
    proptest::collection::vec(piece, 0..24).prop_map(|p| p.concat())
}

proptest! {
    #![proptest_config(Config {
        cases: 2_000,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x4057_11E5),
        ..Config::default()
    })]

    #[test]
    fn random_bytes_split_as_the_contract_says(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        prop_assert_eq!(read_all(&bytes), reference(&bytes));
    }

    #[test]
    fn board_like_bytes_split_as_the_contract_says(bytes in board_bytes()) {
        prop_assert_eq!(read_all(&bytes), reference(&bytes));
    }
}

#[test]
fn the_tail_of_a_garbage_line_is_not_a_ready() {
    let mut bytes = vec![b'x'; MAX_LINE + 1];
    bytes.extend_from_slice(b"READY\n1\n");
    assert_eq!(read_all(&bytes), vec![b"1".to_vec()]);
    // At exactly MAX_LINE bytes a line still counts.
    let mut bytes = vec![b'y'; MAX_LINE - 5];
    bytes.extend_from_slice(b"READY\n");
    assert_eq!(read_all(&bytes).len(), 1);
}
