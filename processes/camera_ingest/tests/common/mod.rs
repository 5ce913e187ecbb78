//! Helpers of the process tests: spawn camera_ingest, subscribe camera/frame on an isolated
//! namespace, and the real armlab frames to compare against.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::ffi::OsString;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use camera_ingest::png_io;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::services::{self, ServiceNames};
use shared_types::{CameraFrameV1, FrameSource};

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The shipped cell config.
pub fn cell_config() -> PathBuf {
    workspace().join("config/cell.toml")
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

/// The six armlab scenes decoded by the library (RGB, raw 11-bit depth).
pub fn armlab_scenes() -> Vec<Box<CameraFrameV1>> {
    let dir = armlab_dir();
    let mut scratch = Vec::new();
    (0..6)
        .map(|i| {
            let mut f = CameraFrameV1::new_boxed(0, 0, FrameSource::Recording);
            png_io::read_rgb_into(&dir.join(format!("ex{i}_bgr.png")), &mut f).unwrap();
            png_io::read_depth_into(
                &dir.join(format!("ex{i}_depth16.png")),
                None,
                &mut f,
                &mut scratch,
            )
            .unwrap();
            f
        })
        .collect()
}

/// The scene whose RGB equals the frame's, exactly.
pub fn rgb_scene(scenes: &[Box<CameraFrameV1>], frame: &CameraFrameV1) -> Option<usize> {
    scenes.iter().position(|s| s.rgb[..] == frame.rgb[..])
}

/// The scene whose depth equals the frame's, exactly.
pub fn depth_scene(scenes: &[Box<CameraFrameV1>], frame: &CameraFrameV1) -> Option<usize> {
    scenes
        .iter()
        .position(|s| s.depth_raw[..] == frame.depth_raw[..])
}

/// A running camera_ingest whose stderr is collected; killed on drop.
pub struct Proc {
    child: Child,
    stderr: Arc<Mutex<String>>,
}

impl Proc {
    /// Spawns camera_ingest with `args` and extra environment.
    pub fn spawn(args: &[OsString], env: &[(&str, OsString)]) -> Self {
        Self::spawn_via(&[], args, env)
    }

    /// Spawns `wrapper.. camera_ingest args..` (e.g. Debian's `fakenect DIR`).
    pub fn spawn_via(wrapper: &[OsString], args: &[OsString], env: &[(&str, OsString)]) -> Self {
        let binary = OsString::from(env!("CARGO_BIN_EXE_camera_ingest"));
        let mut command = match wrapper.split_first() {
            Some((program, rest)) => {
                let mut c = Command::new(program);
                c.args(rest).arg(binary);
                c
            }
            None => Command::new(binary),
        };
        command
            .args(args)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        for (k, v) in env {
            command.env(k, v);
        }
        let mut child = command.spawn().expect("spawn camera_ingest");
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

    /// Waits for the `ready:` line; panics with the log on exit or timeout.
    pub fn wait_ready(&mut self, timeout: Duration) {
        let start = Instant::now();
        while !self.stderr().contains("ready:") {
            if let Some(status) = self.child.try_wait().unwrap() {
                panic!(
                    "camera_ingest exited ({status}) before ready:\n{}",
                    self.stderr()
                );
            }
            assert!(
                start.elapsed() < timeout,
                "no ready: line:\n{}",
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Its exit status, if it has exited.
    pub fn try_wait(&mut self) -> Option<ExitStatus> {
        self.child.try_wait().unwrap()
    }

    /// Waits for it to exit; panics on timeout.
    pub fn wait_exit(&mut self, timeout: Duration) -> ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(status) = self.try_wait() {
                // Let the reader thread drain the pipe.
                std::thread::sleep(Duration::from_millis(50));
                return status;
            }
            assert!(
                start.elapsed() < timeout,
                "camera_ingest did not exit:\n{}",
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

/// Runs camera_ingest to completion; returns its status and stderr.
pub fn run_to_exit(args: &[OsString]) -> (ExitStatus, String) {
    let mut proc = Proc::spawn(args, &[]);
    let status = proc.wait_exit(Duration::from_secs(30));
    (status, proc.stderr())
}

/// `--config <cell.toml> --namespace <names>` followed by `rest`.
pub fn args(names: &ServiceNames, rest: &[&str]) -> Vec<OsString> {
    let mut v: Vec<OsString> = vec![
        "--config".into(),
        cell_config().into(),
        "--namespace".into(),
        names.namespace().into(),
    ];
    v.extend(rest.iter().map(OsString::from));
    v
}

/// A test's subscriber of camera/frame.
pub struct Frames {
    _node: Node<ipc::Service>,
    subscriber: Subscriber<ipc::Service, CameraFrameV1, ()>,
}

impl Frames {
    /// Subscribes camera/frame under `names` (creating the service if camera_ingest is not up),
    /// with the largest buffer the QoS allows so a busy test machine loses as few as possible.
    pub fn subscribe(names: &ServiceNames) -> Self {
        let node = proc_shell::node().unwrap();
        let qos = services::CAMERA_FRAME_QOS;
        let service = qos
            .apply(
                node.service_builder(names.camera_frame())
                    .publish_subscribe::<CameraFrameV1>(),
            )
            .open_or_create()
            .unwrap();
        let subscriber = service
            .subscriber_builder()
            .buffer_size(qos.subscriber_max_buffer_size)
            .create()
            .unwrap();
        Self {
            _node: node,
            subscriber,
        }
    }

    /// Calls `each` on every frame received until `done` says stop or `timeout` passes;
    /// returns the number of frames seen.
    pub fn collect(
        &self,
        timeout: Duration,
        mut each: impl FnMut(&CameraFrameV1),
        mut done: impl FnMut(usize) -> bool,
    ) -> usize {
        let start = Instant::now();
        let mut seen = 0;
        while start.elapsed() < timeout {
            while let Some(sample) = self.subscriber.receive().unwrap() {
                each(&sample);
                seen += 1;
            }
            if done(seen) {
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        seen
    }
}
