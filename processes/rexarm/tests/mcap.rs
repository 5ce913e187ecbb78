//! `rexarm record --mcap` and `rexarm replay` as a lab uses them: on an isolated namespace a
//! publisher in the test plays the set (arm/state, arm/status, task/status, camera/frame,
//! vision/blocks, sim/truth), the real binary records it until SIGINT, and the file is read
//! back with the `mcap` crate; then `rexarm replay` publishes it into another namespace, where
//! the test receives the same samples in the same order. Bad files are refused, naming the
//! file, channel and message, before anything is published.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ipc;
use rexarm::mcap::raw::{RawSample, bytes_of};
use shared_types::services::{self, Qos, ServiceNames};
use shared_types::{
    ArmMode, ArmStateV1, ArmStatusV2, BlockColor, BlockDetectionsV1, BlockV1, CameraFrameV1,
    FrameSource, TaskStatusV2, TaskStep,
};

const T0_NS: u64 = 10_000_000_000;
const STATES: u64 = 300;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn rexarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rexarm"))
        .current_dir(workspace())
        .env_remove("REXARM_NAMESPACE")
        .args(args)
        .output()
        .expect("run rexarm")
}

fn spawn(args: &[&str], log: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_rexarm"))
        .current_dir(workspace())
        .env_remove("REXARM_NAMESPACE")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .unwrap()
}

fn wait_for(log: &Path, what: &str, child: &mut Child) {
    let start = Instant::now();
    loop {
        let text = std::fs::read_to_string(log).unwrap_or_default();
        if text.contains(what) {
            return;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("rexarm exited with {status}:\n{text}");
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no `{what}` in 30 s:\n{text}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The samples the test publishes, in order, per service.
#[derive(Debug, Default)]
struct Played {
    bytes: BTreeMap<&'static str, Vec<Vec<u8>>>,
}

impl Played {
    fn push<T: RawSample>(&mut self, service: &'static str, s: &T) {
        self.bytes
            .entry(service)
            .or_default()
            .push(bytes_of(s).to_vec());
    }
}

type Pub<T> = iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>;

fn publisher<T: RawSample>(
    node: &iceoryx2::node::Node<ipc::Service>,
    names: &ServiceNames,
    service: &str,
    qos: Qos,
) -> Pub<T> {
    let s = qos
        .apply(
            node.service_builder(&names.resolve(service).unwrap())
                .publish_subscribe::<T>(),
        )
        .open_or_create()
        .unwrap();
    qos.apply_publisher(s.publisher_builder()).create().unwrap()
}

fn detections(seq: u64, stamp_ns: u64, confidence: f64) -> BlockDetectionsV1 {
    let mut d = BlockDetectionsV1 {
        seq,
        stamp_ns,
        frame_seq: seq,
        frame_stamp_ns: stamp_ns - 20_000_000,
        ..BlockDetectionsV1::default()
    };
    d.push_block(BlockV1 {
        color: BlockColor::Yellow.code(),
        layer: 1,
        x_mm: 100.0 + seq as f64,
        y_mm: -50.0,
        z_mm: 35.0,
        yaw_rad: 0.2,
        u_px: 320.0,
        v_px: 240.0,
        confidence,
        ..BlockV1::default()
    })
    .unwrap();
    d
}

/// Reads an MCAP's messages per topic.
fn messages_per_topic(bytes: &[u8]) -> BTreeMap<String, Vec<mcap::Message<'_>>> {
    let summary = mcap::read::Summary::read(bytes)
        .unwrap()
        .expect("a summary");
    let mut per_topic: BTreeMap<String, Vec<mcap::Message<'_>>> = summary
        .channels
        .values()
        .map(|c| (c.topic.clone(), Vec::new()))
        .collect();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        per_topic.get_mut(&m.channel.topic).unwrap().push(m);
    }
    per_topic
}

/// Records a known run with the real binary into `file`; returns what was published.
fn record_known_run(names: &ServiceNames, file: &Path, log: &Path) -> (Played, String) {
    let (played, stdout, ()) = record_known_run_with(names, file, log, &[], |_| ());
    (played, stdout)
}

/// [`record_known_run`] with `extra` arguments, and `on_ready` called with the recorder's log
/// once it is ready, before anything is published.
fn record_known_run_with<R>(
    names: &ServiceNames,
    file: &Path,
    log: &Path,
    extra: &[&str],
    on_ready: impl FnOnce(&str) -> R,
) -> (Played, String, R) {
    let mut args = vec![
        "record",
        "--mcap",
        file.to_str().unwrap(),
        "--namespace",
        names.namespace(),
        "--mcap-frame-hz",
        "10",
        "--mcap-raw-frame-hz",
        "10",
    ];
    args.extend_from_slice(extra);
    let mut child = spawn(&args, log);
    wait_for(log, "ready:", &mut child);
    let ready = on_ready(&std::fs::read_to_string(log).unwrap());
    let node = proc_shell::node().unwrap();
    let state: Pub<ArmStateV1> =
        publisher(&node, names, services::ARM_STATE, services::ARM_STATE_QOS);
    let status: Pub<ArmStatusV2> =
        publisher(&node, names, services::ARM_STATUS, services::ARM_STATUS_QOS);
    let task: Pub<TaskStatusV2> = publisher(
        &node,
        names,
        services::TASK_STATUS,
        services::TASK_STATUS_QOS,
    );
    let frames: Pub<CameraFrameV1> = publisher(
        &node,
        names,
        services::CAMERA_FRAME,
        services::CAMERA_FRAME_QOS,
    );
    let blocks: Pub<BlockDetectionsV1> = publisher(
        &node,
        names,
        services::VISION_BLOCKS,
        services::VISION_BLOCKS_QOS,
    );
    let truth: Pub<BlockDetectionsV1> =
        publisher(&node, names, services::SIM_TRUTH, services::SIM_TRUTH_QOS);
    let mut played = Played::default();
    for seq in 1..=STATES {
        let stamp_ns = T0_NS + seq * 1_000_000;
        let mut s = ArmStateV1 {
            seq,
            stamp_ns,
            mode: ArmMode::Following.code(),
            plan_id: 3,
            wake_lateness_ns: 1_000 + seq,
            ..ArmStateV1::default()
        };
        s.position_rad = [seq as f64 * 1e-3, -0.4, 0.8, 0.1, 0.2, 0.3];
        s.speed_rad_s[0] = 1.0;
        s.load_frac[1] = -0.1;
        state.send_copy(s).unwrap();
        played.push(services::ARM_STATE, &s);
        if seq % 60 == 0 {
            let st = ArmStatusV2 {
                seq: seq / 60,
                stamp_ns,
                cycles: seq,
                mode: ArmMode::Following.code(),
                ..ArmStatusV2::default()
            };
            status.send_copy(st).unwrap();
            played.push(services::ARM_STATUS, &st);
        }
        if seq % 100 == 50 {
            let mut t = TaskStatusV2 {
                seq: seq / 100 + 1,
                stamp_ns,
                step: TaskStep::Picking.code(),
                blocks_placed: (seq / 100) as u8,
                ..TaskStatusV2::default()
            };
            t.message.set(&format!("pick {seq}"));
            task.send_copy(t).unwrap();
            played.push(services::TASK_STATUS, &t);

            let sample = frames.loan_uninit().unwrap();
            let mut f = CameraFrameV1::init_sample(sample, seq, stamp_ns, FrameSource::VirtualCell);
            for (i, b) in f.rgb.iter_mut().enumerate() {
                *b = ((i / 3) % 640 / 3) as u8 ^ (seq as u8);
            }
            f.depth_raw.fill(700 + seq as u16);
            played.push(services::CAMERA_FRAME, &*f);
            f.send().unwrap();

            let d = detections(seq, stamp_ns, 0.9);
            blocks.send_copy(d).unwrap();
            played.push(services::VISION_BLOCKS, &d);
            let t = detections(seq, stamp_ns, 1.0);
            truth.send_copy(t).unwrap();
            played.push(services::SIM_TRUTH, &t);
        }
        // One sample every 2 ms: the recorder drains 64 between polls, so a poll may slip by
        // 100 ms without a loss.
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: kill with the pid of the child this test spawned.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let output = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = std::fs::read_to_string(log).unwrap();
    assert!(output.status.success(), "{stdout}\n{stderr}");
    (played, stdout, ready)
}

const RAW_TOPICS: [(&str, &str); 6] = [
    ("/raw/arm/state", services::ARM_STATE),
    ("/raw/arm/status", services::ARM_STATUS),
    ("/raw/task/status", services::TASK_STATUS),
    ("/raw/camera/frame", services::CAMERA_FRAME),
    ("/raw/vision/blocks", services::VISION_BLOCKS),
    ("/raw/sim/truth", services::SIM_TRUTH),
];

#[test]
fn a_recording_holds_every_channel_every_sample_and_monotonic_log_times() {
    let names = ServiceNames::isolated("mcap-record").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.mcap");
    let (played, stdout) = record_known_run(&names, &file, &dir.path().join("record.log"));
    assert!(stdout.contains("mcap "), "{stdout}");

    let bytes = std::fs::read(&file).unwrap();
    let per_topic = messages_per_topic(&bytes);
    assert_eq!(per_topic.len(), 14, "{:?}", per_topic.keys());
    let count = |topic: &str| per_topic[topic].len();
    for (topic, service) in RAW_TOPICS {
        let sent = &played.bytes[service];
        let got: Vec<&[u8]> = per_topic[topic].iter().map(|m| &*m.data).collect();
        assert_eq!(got.len(), sent.len(), "{topic}: {stdout}");
        assert!(got.iter().zip(sent).all(|(a, b)| a == b), "{topic}");
        for m in &per_topic[topic] {
            let stamp_ns = u64::from_le_bytes(m.data[8..16].try_into().unwrap());
            assert_eq!(
                (m.log_time, m.publish_time),
                (stamp_ns, stamp_ns),
                "{topic}"
            );
        }
    }
    assert_eq!(count("/arm/state"), STATES as usize);
    assert_eq!(count("/arm/status"), 5);
    assert_eq!(count("/task/status"), 3);
    assert_eq!(count("/camera/rgb"), 3);
    assert_eq!(count("/vision/annotations"), 3);
    assert_eq!(count("/vision/blocks"), 3);
    assert_eq!(count("/sim/truth"), 3);
    // 10.001 .. 10.300 s in 20 ms periods: 16 transforms (the decimation to 50 Hz).
    assert_eq!(count("/tf"), 16);
    for (topic, messages) in &per_topic {
        assert!(
            messages.windows(2).all(|w| w[0].log_time <= w[1].log_time),
            "{topic}: log times go back"
        );
    }
    let image: serde_json::Value =
        serde_json::from_slice(&per_topic["/camera/rgb"][0].data).unwrap();
    assert_eq!(image["format"], "jpeg");
    assert!(
        image["data"].as_str().unwrap().starts_with("/9j/"),
        "a JPEG"
    );
    let arm: serde_json::Value = serde_json::from_slice(&per_topic["/arm/state"][9].data).unwrap();
    assert_eq!(arm["seq"], 10);
    assert_eq!(arm["position_rad"][0], 0.01);
    assert_eq!(arm["mode"], "following");
    let tf: serde_json::Value = serde_json::from_slice(&per_topic["/tf"][0].data).unwrap();
    assert_eq!(tf["transforms"].as_array().unwrap().len(), 6);
    let task: serde_json::Value =
        serde_json::from_slice(&per_topic["/task/status"][2].data).unwrap();
    assert_eq!(task["message"], "pick 250");
}

type Sub<T> = Subscriber<ipc::Service, T, ()>;

fn subscriber<T: RawSample>(
    node: &iceoryx2::node::Node<ipc::Service>,
    names: &ServiceNames,
    service: &str,
    qos: Qos,
) -> Sub<T> {
    let s = qos
        .apply(
            node.service_builder(&names.resolve(service).unwrap())
                .publish_subscribe::<T>(),
        )
        .open_or_create()
        .unwrap();
    qos.apply_keep_all_subscriber(s.subscriber_builder())
        .create()
        .unwrap()
}

fn drain<T: RawSample>(sub: &Sub<T>, into: &mut Vec<Vec<u8>>) {
    while let Some(s) = sub.receive().unwrap() {
        into.push(bytes_of(&*s).to_vec());
    }
}

#[test]
fn a_replay_publishes_the_same_samples_in_the_same_order() {
    let recorded = ServiceNames::isolated("mcap-replay-src").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.mcap");
    let (played, _) = record_known_run(&recorded, &file, &dir.path().join("record.log"));

    let target = ServiceNames::isolated("mcap-replay-dst").unwrap();
    let node = proc_shell::node().unwrap();
    let state: Sub<ArmStateV1> =
        subscriber(&node, &target, services::ARM_STATE, services::ARM_STATE_QOS);
    let status: Sub<ArmStatusV2> = subscriber(
        &node,
        &target,
        services::ARM_STATUS,
        services::ARM_STATUS_QOS,
    );
    let task: Sub<TaskStatusV2> = subscriber(
        &node,
        &target,
        services::TASK_STATUS,
        services::TASK_STATUS_QOS,
    );
    let frames: Sub<CameraFrameV1> = subscriber(
        &node,
        &target,
        services::CAMERA_FRAME,
        services::CAMERA_FRAME_QOS,
    );
    let blocks: Sub<BlockDetectionsV1> = subscriber(
        &node,
        &target,
        services::VISION_BLOCKS,
        services::VISION_BLOCKS_QOS,
    );
    let truth: Sub<BlockDetectionsV1> =
        subscriber(&node, &target, services::SIM_TRUTH, services::SIM_TRUTH_QOS);

    let log = dir.path().join("replay.log");
    let mut child = spawn(
        &[
            "replay",
            file.to_str().unwrap(),
            "--namespace",
            target.namespace(),
        ],
        &log,
    );
    let mut got: BTreeMap<&str, Vec<Vec<u8>>> = BTreeMap::new();
    let start = Instant::now();
    loop {
        let done = child.try_wait().unwrap().is_some();
        drain(&state, got.entry(services::ARM_STATE).or_default());
        drain(&status, got.entry(services::ARM_STATUS).or_default());
        drain(&task, got.entry(services::TASK_STATUS).or_default());
        drain(&frames, got.entry(services::CAMERA_FRAME).or_default());
        drain(&blocks, got.entry(services::VISION_BLOCKS).or_default());
        drain(&truth, got.entry(services::SIM_TRUTH).or_default());
        if done {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "replay still running"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    let output = child.wait_with_output().unwrap();
    let stderr = std::fs::read_to_string(&log).unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}\n{stderr}");
    assert!(stderr.contains("ready: rexarm replay"), "{stderr}");
    assert!(
        stdout.contains(&format!("replayed {} of", STATES + 5 + 3 + 3 * 3)),
        "{stdout}"
    );
    // The run took 0.3 s of stamps: replayed at its pace, not at once.
    let line = stdout.lines().last().unwrap_or_default();
    let took_s: f64 = line
        .split(" in ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(took_s >= 0.29, "{stdout}");
    for (_, service) in RAW_TOPICS {
        let (a, b) = (&got[service], &played.bytes[service]);
        assert_eq!(a.len(), b.len(), "{service}");
        assert!(a == b, "{service}: other samples or another order");
    }

    // A namespace where a set runs (here one publisher of arm/state) is refused.
    let _live: Pub<ArmStateV1> = publisher(
        &node,
        &recorded,
        services::ARM_STATE,
        services::ARM_STATE_QOS,
    );
    let o = rexarm(&[
        "replay",
        file.to_str().unwrap(),
        "--namespace",
        recorded.namespace(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("already has 1 publisher"), "{err}");
}

/// A file with one raw `arm/state` channel holding `messages`.
fn raw_file(messages: &[&[u8]]) -> Vec<u8> {
    use mcap::records::MessageHeader;
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::Writer::new(&mut out).unwrap();
        let schema_data = serde_json::json!({
            "type_name": "rexarm::ArmStateV1", "size_bytes": 296, "service": "arm/state"
        })
        .to_string();
        let schema = w
            .add_schema("rexarm::ArmStateV1", "rexarm/raw", schema_data.as_bytes())
            .unwrap();
        let ch = w
            .add_channel(schema, "/raw/arm/state", "rexarm/raw", &BTreeMap::new())
            .unwrap();
        for (i, data) in messages.iter().enumerate() {
            let h = MessageHeader {
                channel_id: ch,
                sequence: i as u32,
                log_time: i as u64,
                publish_time: i as u64,
            };
            w.write_to_known_channel(&h, data).unwrap();
        }
        w.finish().unwrap();
    }
    out.into_inner()
}

#[test]
fn bad_files_and_arguments_exit_1_naming_the_file_and_publish_nothing() {
    let target = ServiceNames::isolated("mcap-bad").unwrap();
    let node = proc_shell::node().unwrap();
    let state: Sub<ArmStateV1> =
        subscriber(&node, &target, services::ARM_STATE, services::ARM_STATE_QOS);
    let dir = tempfile::tempdir().unwrap();
    let ns = target.namespace();

    let o = rexarm(&["replay", "/nonexistent/run.mcap", "--namespace", ns]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("/nonexistent/run.mcap: cannot open"), "{err}");

    // A valid arm/state sample, then one of the wrong size: nothing at all goes out.
    let good = ArmStateV1 {
        seq: 1,
        stamp_ns: 5,
        ..ArmStateV1::default()
    };
    let bytes = raw_file(&[bytes_of(&good), &bytes_of(&good)[..200]]);
    let short = dir.path().join("short.mcap");
    std::fs::write(&short, &bytes).unwrap();
    let o = rexarm(&["replay", short.to_str().unwrap(), "--namespace", ns]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!(
            "{}: channel /raw/arm/state, message 1: 200 bytes, but rexarm::ArmStateV1 is 296",
            short.display()
        )),
        "{err}"
    );

    let whole = raw_file(&[bytes_of(&good), bytes_of(&good)]);
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() - 30]).unwrap();
    let o = rexarm(&["replay", cut.to_str().unwrap(), "--namespace", ns]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("{}: not a whole MCAP", cut.display())),
        "{err}"
    );
    assert!(state.receive().unwrap().is_none(), "a bad file published");

    let o = rexarm(&["replay", short.to_str().unwrap(), "--speed", "0"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--speed 0"));

    let o = rexarm(&["record", "--mcap", "/proc/rexarm-mcap-test/run.mcap"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--mcap /proc/rexarm-mcap-test/run.mcap: cannot create"),
        "{err}"
    );
}

/// A Foxglove WebSocket client (the protocol as its spec writes it): subscribes to every
/// channel the server advertises, then collects (topic, log time, payload) until the server
/// closes the connection.
fn live_client(url: &str) -> std::thread::JoinHandle<Vec<(String, u64, Vec<u8>)>> {
    use tungstenite::client::IntoClientRequest;
    use tungstenite::{Message, http::HeaderValue};

    let addr: std::net::SocketAddr = url.trim_start_matches("ws://").parse().unwrap();
    let mut request = url.into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static("foxglove.sdk.v1"),
    );
    let stream = std::net::TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let (mut ws, _) = tungstenite::client(request, stream).unwrap();
    let mut topics = BTreeMap::new();
    while topics.is_empty() {
        if let Message::Text(t) = ws.read().unwrap() {
            let v: serde_json::Value = serde_json::from_str(&t).unwrap();
            if v["op"] == "advertise" {
                for c in v["channels"].as_array().unwrap() {
                    let id = c["id"].as_u64().unwrap();
                    topics.insert(id as u32, c["topic"].as_str().unwrap().to_owned());
                }
            }
        }
    }
    let subscriptions: Vec<serde_json::Value> = topics
        .keys()
        .map(|id| serde_json::json!({"id": id, "channelId": id}))
        .collect();
    let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
    ws.send(Message::Text(subscribe.to_string().into()))
        .unwrap();
    std::thread::spawn(move || {
        let mut got = Vec::new();
        while let Ok(m) = ws.read() {
            if let Message::Binary(b) = m {
                assert_eq!(b[0], 0x01, "message data");
                let id = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
                got.push((topics[&id].clone(), t, b[13..].to_vec()));
            }
        }
        got
    })
}

#[test]
fn the_live_server_sends_a_client_what_the_file_holds() {
    let names = ServiceNames::isolated("mcap-live").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.mcap");
    let log = dir.path().join("record.log");
    let extra = ["--foxglove", "127.0.0.1:0", "--foxglove-state-hz", "inf"];
    let (_, stdout, client) = record_known_run_with(&names, &file, &log, &extra, |text| {
        let url = text
            .split_whitespace()
            .find(|w| w.starts_with("ws://127.0.0.1:"))
            .unwrap_or_else(|| panic!("no ws:// URL in the ready line:\n{text}"));
        let client = live_client(url);
        // The subscription reaches the server's sinks before the first sample.
        std::thread::sleep(Duration::from_millis(500));
        client
    });
    assert!(stdout.contains("foxglove ws://127.0.0.1:"), "{stdout}");
    let live = client.join().unwrap();
    let bytes = std::fs::read(&file).unwrap();
    let per_topic = messages_per_topic(&bytes);
    let mut json_topics = 0;
    for (topic, messages) in per_topic.iter().filter(|(t, _)| !t.starts_with("/raw/")) {
        json_topics += 1;
        let sent: Vec<(u64, &[u8])> = live
            .iter()
            .filter(|(t, _, _)| t == topic)
            .map(|(_, time, data)| (*time, data.as_slice()))
            .collect();
        let filed: Vec<(u64, &[u8])> = messages.iter().map(|m| (m.log_time, &*m.data)).collect();
        assert_eq!(sent.len(), filed.len(), "{topic}: live vs file\n{stdout}");
        assert!(
            sent == filed,
            "{topic}: the live messages differ from the file's"
        );
    }
    assert_eq!(json_topics, 8);
    assert_eq!(
        live.iter().filter(|(t, _, _)| t == "/arm/state").count(),
        STATES as usize
    );
}

#[test]
fn a_foxglove_server_beyond_loopback_needs_public() {
    let out = rexarm(&["foxglove", "--bind", "0.0.0.0:0", "--namespace", "x"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("0.0.0.0:0") && err.contains("--public"),
        "{err}"
    );
}
