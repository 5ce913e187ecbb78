//! Helpers of the process tests: spawn block_detector, publish frames on an isolated namespace,
//! read `vision/blocks`, the real armlab frames.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::ffi::OsString;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::services::{self, ServiceNames};
use shared_types::{BlockDetectionsV1, CameraFrameV1, FrameSource};

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The shipped colour model (learned on the real frames).
pub fn colors() -> PathBuf {
    workspace().join("config/colors.toml")
}

/// The real Kinect frames, read in place (never copied into the project).
pub fn armlab_dir() -> PathBuf {
    let dir = workspace().join("../shared/data/kinect-armlab-2017");
    assert!(
        dir.join("ex0_bgr.png").is_file(),
        "the armlab frames are missing from {}",
        dir.display()
    );
    dir
}

/// Real frame `ex{i}` through vision's loader (armlab16 depth to raw 11-bit).
pub fn armlab_frame(i: usize) -> vision::Frame {
    let dir = armlab_dir();
    vision::Frame::load(
        &dir.join(format!("ex{i}_bgr.png")),
        &dir.join(format!("ex{i}_depth16.png")),
        vision::DepthFormat::Armlab16,
        &rt_config::CameraConfig::default(),
    )
    .unwrap()
}

/// A copy of config/cell.toml in `dir` for the real frames' kit: 38.1 mm cubes on a 605 mm
/// board.
pub fn armlab_config(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(workspace().join("config/cell.toml")).unwrap();
    assert!(text.contains("size_mm = 608.0") && text.contains("size_mm = 35.0"));
    let text = text
        .replace("size_mm = 608.0", "size_mm = 605.0")
        .replace("size_mm = 35.0", "size_mm = 38.1");
    let path = dir.join("cell.toml");
    std::fs::write(&path, text).unwrap();
    let cell = rt_config::CellConfig::load(&path).unwrap();
    assert_eq!(cell.blocks().size_mm, 38.1);
    assert_eq!(cell.board().size_mm, 605.0);
    path
}

/// The test's side of the wire: a frame publisher, an arm state publisher and a detections
/// subscriber on the isolated namespace.
pub struct Wire {
    pub frames: Publisher<ipc::Service, CameraFrameV1, ()>,
    pub arm: Publisher<ipc::Service, shared_types::ArmStateV1, ()>,
    pub blocks: Subscriber<ipc::Service, BlockDetectionsV1, ()>,
    // Declared last: the ports above are dropped before their node.
    pub node: Node<ipc::Service>,
}

impl Wire {
    pub fn open(names: &ServiceNames) -> Self {
        let node = proc_shell::node().unwrap();
        let qos = services::CAMERA_FRAME_QOS;
        let service = qos
            .apply(
                node.service_builder(names.camera_frame())
                    .publish_subscribe::<CameraFrameV1>(),
            )
            .open_or_create()
            .unwrap();
        let frames = qos
            .apply_publisher(service.publisher_builder())
            .create()
            .unwrap();
        let qos = services::ARM_STATE_QOS;
        let service = qos
            .apply(
                node.service_builder(names.arm_state())
                    .publish_subscribe::<shared_types::ArmStateV1>(),
            )
            .open_or_create()
            .unwrap();
        let arm = qos
            .apply_publisher(service.publisher_builder())
            .create()
            .unwrap();
        let qos = services::VISION_BLOCKS_QOS;
        let service = qos
            .apply(
                node.service_builder(names.vision_blocks())
                    .publish_subscribe::<BlockDetectionsV1>(),
            )
            .open_or_create()
            .unwrap();
        let blocks = qos
            .apply_subscriber(service.subscriber_builder())
            .create()
            .unwrap();
        Self {
            frames,
            arm,
            blocks,
            node,
        }
    }

    /// Publishes `frame` in place as `seq` (stamp `seq * 1000` ns); `edit` may spoil it.
    pub fn publish(&self, frame: &vision::Frame, seq: u64, edit: impl FnOnce(&mut CameraFrameV1)) {
        let uninit = self.frames.loan_uninit().unwrap();
        let mut sample =
            CameraFrameV1::init_sample(uninit, seq, seq * 1000, FrameSource::Recording);
        sample.rgb.copy_from_slice(&frame.rgb);
        sample.depth_raw.copy_from_slice(&frame.depth_raw);
        edit(&mut sample);
        sample.send().unwrap();
    }

    /// The newest detections, if any arrived.
    pub fn latest_blocks(&self) -> Option<BlockDetectionsV1> {
        let mut last = None;
        while let Some(s) = self.blocks.receive().unwrap() {
            last = Some(*s);
        }
        last
    }
}

/// A running block_detector whose stderr is collected; killed on drop.
pub struct Proc {
    child: Child,
    stderr: Arc<Mutex<String>>,
}

impl Proc {
    /// Spawns block_detector with `args`.
    pub fn spawn(args: &[OsString]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_block_detector"))
            .args(args)
            .env("RUST_LOG", "info")
            .env_remove("REXARM_CONFIG")
            .env_remove("REXARM_NAMESPACE")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn block_detector");
        let mut pipe = child.stderr.take().expect("stderr");
        let stderr = Arc::new(Mutex::new(String::new()));
        let sink = Arc::clone(&stderr);
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = pipe.read(&mut buf) {
                if n == 0 {
                    break;
                }
                sink.lock()
                    .unwrap()
                    .push_str(&String::from_utf8_lossy(&buf[..n]));
            }
        });
        Self { child, stderr }
    }

    /// What it wrote to stderr so far.
    pub fn stderr(&self) -> String {
        self.stderr.lock().unwrap().clone()
    }

    /// Waits until stderr contains `text`; panics with the log on exit or timeout.
    pub fn wait_for(&mut self, text: &str, timeout: Duration) {
        let start = Instant::now();
        while !self.stderr().contains(text) {
            if let Some(status) = self.child.try_wait().unwrap() {
                std::thread::sleep(Duration::from_millis(50));
                panic!(
                    "block_detector exited ({status}) before `{text}`:\n{}",
                    self.stderr()
                );
            }
            assert!(
                start.elapsed() < timeout,
                "no `{text}` in the log:\n{}",
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Whether it is still running.
    pub fn running(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }

    /// Waits for it to exit; panics on timeout.
    pub fn wait_exit(&mut self, timeout: Duration) -> ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                // Let the reader thread drain the pipe.
                std::thread::sleep(Duration::from_millis(50));
                return status;
            }
            assert!(
                start.elapsed() < timeout,
                "block_detector did not exit:\n{}",
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Sends a signal.
    pub fn signal(&self, signal: i32) {
        let pid = i32::try_from(self.child.id()).unwrap();
        // SAFETY: plain kill(2) of our own child.
        assert_eq!(unsafe { libc::kill(pid, signal) }, 0);
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// `--config <config> --namespace <names>` followed by `rest`.
pub fn args(config: &Path, names: &ServiceNames, rest: &[&OsString]) -> Vec<OsString> {
    let mut v: Vec<OsString> = vec![
        "--config".into(),
        config.into(),
        "--namespace".into(),
        names.namespace().into(),
    ];
    v.extend(rest.iter().map(|s| (*s).clone()));
    v
}

/// Publishes `frame` as seq `first`, `first + 1`, ... every 50 ms until detections of one of
/// them arrive; returns them.
pub fn publish_until_detected(
    wire: &Wire,
    proc: &mut Proc,
    frame: &vision::Frame,
    first: u64,
    timeout: Duration,
) -> (BlockDetectionsV1, u64) {
    let start = Instant::now();
    let mut seq = first;
    loop {
        wire.publish(frame, seq, |_| {});
        std::thread::sleep(Duration::from_millis(50));
        if let Some(d) = wire.latest_blocks() {
            return (d, seq);
        }
        assert!(proc.running(), "block_detector exited:\n{}", proc.stderr());
        assert!(
            start.elapsed() < timeout,
            "no detections after {seq}:\n{}",
            proc.stderr()
        );
        seq += 1;
    }
}
