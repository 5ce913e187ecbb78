//! A recording written in memory and read back; the reader's refusals of bad files.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::io::Cursor;

use kinematics::Arm;
use mcap::records::MessageHeader;
use shared_types::{ArmStateV1, BlockDetectionsV1, CameraFrameV1, FrameSource, TaskStatusV2};

use super::raw::{RawKind, bytes_of};
use super::reader::{McapReadError, RawReader, Survey};
use super::{JsonChannel, McapRecorder, RecorderOptions, schemas};

fn options() -> RecorderOptions {
    RecorderOptions {
        arm: Arm::rexarm(),
        block_size_mm: 35.0,
        transforms_hz: 50.0,
        calibration: None,
        metadata: BTreeMap::from([("namespace".to_owned(), "test".to_owned())]),
    }
}

fn state(seq: u64) -> ArmStateV1 {
    let mut s = ArmStateV1 {
        seq,
        stamp_ns: 1_000_000_000 + seq * 1_000_000,
        ..ArmStateV1::default()
    };
    s.position_rad[0] = seq as f64 * 0.01;
    s
}

/// A recording of 100 states, two task changes, a frame and a detection.
fn recording() -> Vec<u8> {
    let mut r = McapRecorder::new(Cursor::new(Vec::new()), options()).unwrap();
    let mut frame = CameraFrameV1::new_boxed(1, 1_050_000_000, FrameSource::VirtualCell);
    frame.rgb[..3].copy_from_slice(&[200, 10, 10]);
    for seq in 1..=100 {
        r.arm_state(&state(seq)).unwrap();
        if seq == 50 {
            r.frame(&frame, true, Some(&[0xFF, 0xD8, 0xFF, 0xD9]))
                .unwrap();
            r.detections(&BlockDetectionsV1 {
                seq: 1,
                stamp_ns: 1_051_000_000,
                frame_seq: 1,
                frame_stamp_ns: 1_050_000_000,
                ..BlockDetectionsV1::default()
            })
            .unwrap();
        }
        if seq % 50 == 0 {
            r.task_status(&TaskStatusV2 {
                seq: seq / 50,
                stamp_ns: state(seq).stamp_ns,
                ..TaskStatusV2::default()
            })
            .unwrap();
        }
    }
    let (stats, out) = r.finish().unwrap();
    let count = |topic: &str| {
        stats
            .channels
            .iter()
            .find(|c| c.topic == topic)
            .map(|c| c.messages)
    };
    assert_eq!(count("/raw/arm/state"), Some(100));
    assert_eq!(count("/tf"), Some(6), "1.001 s .. 1.100 s in 20 ms periods");
    assert_eq!(count("/camera/rgb"), Some(1));
    assert_eq!(count("/raw/sim/truth"), Some(0));
    assert_eq!(stats.clamped, 0);
    out.into_inner()
}

fn write_temp(bytes: &[u8]) -> tempfile::NamedTempFile {
    let file = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(file.path(), bytes).unwrap();
    file
}

#[test]
fn a_recording_reads_back_with_every_channel_and_the_raw_bytes() {
    let bytes = recording();
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    let mut topics: Vec<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    topics.sort_unstable();
    let mut expected: Vec<String> = JsonChannel::ALL
        .iter()
        .map(|c| c.topic().to_owned())
        .chain(RawKind::ALL.iter().map(|k| k.topic()))
        .collect();
    expected.sort_unstable();
    assert_eq!(topics, expected);
    for c in summary.channels.values() {
        let schema = c.schema.as_ref().unwrap();
        if c.message_encoding == "json" {
            assert_eq!(schema.encoding, "jsonschema");
            serde_json::from_slice::<serde_json::Value>(&schema.data).unwrap();
        } else {
            assert_eq!(c.message_encoding, schemas::RAW_ENCODING);
            assert_eq!(c.metadata["type_name"], schema.name);
        }
    }

    let file = write_temp(&bytes);
    let messages: Vec<_> = RawReader::open(file.path(), true)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    let states: Vec<_> = messages
        .iter()
        .filter(|m| m.kind == RawKind::ArmState)
        .collect();
    assert_eq!(states.len(), 100);
    for (i, m) in states.iter().enumerate() {
        let s = state(i as u64 + 1);
        assert_eq!(m.index, i as u64);
        assert_eq!(m.log_time_ns, s.stamp_ns);
        assert_eq!(m.data, bytes_of(&s));
    }
    let survey = Survey::of_file(file.path()).unwrap();
    assert_eq!(survey.messages(), 100 + 2 + 1 + 1);
    assert_eq!(survey.per_kind[&RawKind::CameraFrame], 1);
    assert!((survey.span_s() - 0.099).abs() < 1e-9);

    // Log times never go back on any channel.
    let mut last = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let prev = last.insert(m.channel.topic.clone(), m.log_time);
        assert!(prev.is_none_or(|p| p <= m.log_time), "{}", m.channel.topic);
        assert_eq!(m.publish_time, m.log_time);
    }
}

#[test]
fn an_older_stamp_is_written_at_its_channels_last_time() {
    let mut r = McapRecorder::new(Cursor::new(Vec::new()), options()).unwrap();
    r.arm_state(&state(5)).unwrap();
    r.arm_state(&state(3)).unwrap();
    let (stats, out) = r.finish().unwrap();
    assert_eq!(stats.clamped, 2, "raw and JSON");
    let bytes = out.into_inner();
    let times: Vec<u64> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/raw/arm/state")
        .map(|m| m.log_time)
        .collect();
    assert_eq!(times, vec![state(5).stamp_ns; 2]);
}

fn error_of(bytes: &[u8]) -> String {
    let file = write_temp(bytes);
    let e = Survey::of_file(file.path()).unwrap_err();
    let text = e.to_string();
    assert!(
        text.starts_with(&file.path().display().to_string()),
        "{text}"
    );
    text
}

#[test]
fn a_missing_truncated_or_corrupt_file_is_refused_naming_it() {
    let e = Survey::of_file(std::path::Path::new("/nonexistent/run.mcap")).unwrap_err();
    assert!(matches!(e, McapReadError::Open { .. }));
    assert!(e.to_string().contains("/nonexistent/run.mcap"), "{e}");

    let bytes = recording();
    assert!(error_of(&[]).contains("not a whole MCAP"));
    assert!(error_of(b"this is not an mcap file at all").contains("not a whole MCAP"));
    let cut = error_of(&bytes[..bytes.len() / 2]);
    assert!(cut.contains("not a whole MCAP file after"), "{cut}");
    assert!(error_of(&bytes[..bytes.len() - 10]).contains("not a whole MCAP"));
    // A flipped byte inside the data: a chunk's CRC (or its compressed stream) fails.
    let mut flipped = bytes.clone();
    let at = bytes.len() / 3;
    flipped[at] ^= 0x55;
    assert!(error_of(&flipped).contains("not a whole MCAP"));
}

/// A file with one raw `arm/state` channel whose schema says `size_bytes`, holding `messages`.
fn raw_file(size_bytes: usize, messages: &[&[u8]]) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    {
        let mut w = mcap::Writer::new(&mut out).unwrap();
        let kind = RawKind::ArmState;
        let data = schemas::raw_schema(kind.type_name(), size_bytes, kind.service());
        let schema = w
            .add_schema(kind.type_name(), schemas::RAW_ENCODING, data.as_bytes())
            .unwrap();
        let channel = w
            .add_channel(
                schema,
                &kind.topic(),
                schemas::RAW_ENCODING,
                &BTreeMap::new(),
            )
            .unwrap();
        for (i, m) in messages.iter().enumerate() {
            let header = MessageHeader {
                channel_id: channel,
                sequence: i as u32,
                log_time: i as u64,
                publish_time: i as u64,
            };
            w.write_to_known_channel(&header, m).unwrap();
        }
        w.finish().unwrap();
    }
    out.into_inner()
}

#[test]
fn a_raw_message_of_the_wrong_size_or_an_unknown_layout_is_refused() {
    let size = RawKind::ArmState.size_bytes();
    let good = bytes_of(&state(1)).to_vec();
    let e = error_of(&raw_file(size, &[&good, &good, &good[..295]]));
    assert!(
        e.ends_with("channel /raw/arm/state, message 2: 295 bytes, but rexarm::ArmStateV1 is 296"),
        "{e}"
    );

    let mut bad_mode = state(1);
    bad_mode.mode = 77;
    let e = error_of(&raw_file(size, &[bytes_of(&bad_mode)]));
    assert!(
        e.contains("message 0: rexarm::ArmStateV1 fails its checks"),
        "{e}"
    );

    let e = error_of(&raw_file(300, &[&good]));
    assert!(
        e.contains("channel /raw/arm/state: schema rexarm::ArmStateV1 of 300 bytes"),
        "{e}"
    );
}
