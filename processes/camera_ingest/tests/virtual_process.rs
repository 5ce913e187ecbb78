//! The `virtual` source as a process: synthetic frames published on `sim/kinect` (as the virtual
//! cell's renderer will) come out on camera/frame with their pixels, stamps and a gap count.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::HashMap;
use std::time::Duration;

use common::{Frames, Proc, args};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared_types::services::{self, ServiceNames};
use shared_types::{CameraFrameV1, DEPTH_NO_DATA, FrameSource};

/// A deterministic frame for upstream seq `seq`: a seeded noise pattern, so that any mix-up of
/// frames or bytes shows.
fn fill_synthetic(frame: &mut CameraFrameV1, seq: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seq);
    rng.fill(&mut frame.rgb[..]);
    for d in frame.depth_raw.iter_mut() {
        *d = rng.gen_range(0..=DEPTH_NO_DATA);
    }
}

/// The upstream frame sent with a wrong geometry: refused, counted, and the stream goes on.
const MALFORMED_SEQ: u64 = 5;

#[test]
fn sim_kinect_frames_are_republished_with_their_pixels_gaps_and_rejects_counted() {
    let names = ServiceNames::isolated("camera-virtual").unwrap();
    let node = proc_shell::node().unwrap();
    let qos = services::SIM_KINECT_QOS;
    let service = qos
        .apply(
            node.service_builder(names.sim_kinect())
                .publish_subscribe::<CameraFrameV1>(),
        )
        .open_or_create()
        .unwrap();
    let publisher = qos
        .apply_publisher(service.publisher_builder())
        .create()
        .unwrap();
    let frames = Frames::subscribe(&names);
    let mut proc = Proc::spawn(
        &args(&names, &["--source", "virtual", "--frames", "16"]),
        &[],
    );
    proc.wait_ready(Duration::from_secs(20));

    // Upstream seqs 1..=10, then 15..: four frames the renderer "dropped". More than 16 are
    // offered, so that a frame this busy machine loses between the processes cannot starve it.
    let upstream: Vec<u64> = (1..=10).chain(15..=30).collect();
    let mut expected = HashMap::new();
    let mut got = Vec::new();
    for &seq in &upstream {
        if proc.try_wait().is_some() {
            break;
        }
        let stamp_ns = 1_000_000 * seq + 7;
        let uninit = publisher.loan_uninit().unwrap();
        let mut sample =
            CameraFrameV1::init_sample(uninit, seq, stamp_ns, FrameSource::VirtualCell);
        fill_synthetic(&mut sample, seq);
        if seq == MALFORMED_SEQ {
            sample.width = 320;
        }
        sample.send().unwrap();
        expected.insert(stamp_ns, seq);
        // A 25 Hz renderer; receive while waiting.
        frames.collect(
            Duration::from_millis(40),
            |f| {
                let mut reference = CameraFrameV1::new_boxed(0, 0, FrameSource::VirtualCell);
                let up = expected.get(&f.stamp_ns).copied();
                if let Some(up) = up {
                    fill_synthetic(&mut reference, up);
                }
                let same =
                    reference.rgb[..] == f.rgb[..] && reference.depth_raw[..] == f.depth_raw[..];
                got.push((f.seq, up, f.source(), same));
            },
            |_| false,
        );
    }
    let status = proc.wait_exit(Duration::from_secs(10));
    assert!(status.success(), "{status}\n{}", proc.stderr());
    assert!(
        got.len() >= 12,
        "only {} of 16 frames arrived:\n{}",
        got.len(),
        proc.stderr()
    );
    for &(seq, up, source, same) in &got {
        assert!(up.is_some(), "frame {seq} carries an upstream stamp");
        assert_eq!(source, Ok(FrameSource::VirtualCell));
        assert!(
            same,
            "frame {seq} (upstream {up:?}) has the upstream pixels"
        );
    }
    for w in got.windows(2) {
        assert!(w[1].0 > w[0].0 && w[1].1 > w[0].1);
    }
    let log = proc.stderr();
    let gaps = field(&log, "gaps=");
    let published = field(&log, "published=");
    assert_eq!(published, 16, "{log}");
    // The four the renderer skipped and the malformed one, plus any this busy machine lost
    // between the processes: every upstream seq up to the last published one is either
    // published or counted.
    assert!(gaps >= 5, "{log}");
    assert_eq!(field(&log, "rejected="), 1, "{log}");
    assert!(log.contains("is malformed"), "{log}");
    assert!(got.iter().all(|g| g.1 != Some(MALFORMED_SEQ)));
    assert!(published + gaps <= 30, "{log}");
    if let Some(&(16, Some(last_up), _, _)) = got.last() {
        assert_eq!(published + gaps, last_up, "{log}");
    }
}

#[test]
fn sigint_and_sigterm_stop_it_cleanly() {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        let names = ServiceNames::isolated("camera-virtual-signal").unwrap();
        let mut proc = Proc::spawn(&args(&names, &["--source", "virtual"]), &[]);
        proc.wait_ready(Duration::from_secs(20));
        proc.signal(signal);
        let status = proc.wait_exit(Duration::from_secs(10));
        assert_eq!(status.code(), Some(0), "signal {signal}: {}", proc.stderr());
        assert!(
            proc.stderr().contains("stopped: signal"),
            "{}",
            proc.stderr()
        );
    }
}

/// The number after `name` in the final `stopped:` log line.
fn field(log: &str, name: &str) -> u64 {
    let line = log
        .lines()
        .find(|l| l.contains("stopped:"))
        .unwrap_or_default();
    let at = line
        .find(name)
        .map(|i| i + name.len())
        .unwrap_or(line.len());
    line[at..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect::<String>()
        .parse()
        .unwrap_or_else(|_| panic!("no {name} in `{line}`"))
}
