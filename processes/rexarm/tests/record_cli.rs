//! `rexarm record` as the demo runs it: on an isolated namespace a tiny publisher in the test
//! plays the servo loop (arm/state), the planner (task/status), the camera (a rendered frame) and
//! the detector (vision/blocks); SIGINT ends the recording and the files are checked. Bad
//! arguments exit 1 with a message.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use render::{Block, CellGeometry, Renderer, Rig, Scene};
use shared_types::services::{self, ServiceNames};
use shared_types::{
    ArmStateV1, BlockColor, BlockDetectionsV1, BlockV1, CameraFrameV1, FrameSource, TaskStatusV2,
    TaskStep,
};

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

fn wait_for(log: &Path, what: &str, child: &mut std::process::Child) {
    let start = Instant::now();
    loop {
        let text = std::fs::read_to_string(log).unwrap_or_default();
        if text.contains(what) {
            return;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("rexarm record exited with {status}:\n{text}");
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no `{what}` in 30 s:\n{text}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

const SIZE_MM: f64 = 35.0;

/// Two blocks resting on the board, the frame rendered by the virtual Kinect with the nominal rig.
fn rendered_frame(cell: &rt_config::CellConfig) -> (Box<CameraFrameV1>, Vec<BlockV1>) {
    let blocks = [
        (BlockColor::Red, [120.0, 80.0], 0.3),
        (BlockColor::Blue, [-60.0, -140.0], -0.2),
    ];
    let scene = Scene {
        blocks: blocks
            .iter()
            .map(|&(c, xy, yaw)| Block::resting(c, xy, yaw, 0, SIZE_MM))
            .collect(),
        ..Scene::default()
    };
    let mut renderer = Renderer::new(
        Rig::nominal(cell.camera()).unwrap(),
        CellGeometry::from_config(cell).unwrap(),
    )
    .unwrap();
    let mut frame = CameraFrameV1::new_boxed(1, 1, FrameSource::VirtualCell);
    let f = &mut *frame;
    renderer
        .render_into(&scene, &mut f.rgb, &mut f.depth_raw, 7)
        .unwrap();
    let wire = blocks
        .iter()
        .map(|&(c, xy, yaw)| BlockV1 {
            color: c as u8,
            layer: 1,
            x_mm: xy[0],
            y_mm: xy[1],
            z_mm: SIZE_MM,
            yaw_rad: yaw,
            u_px: 320.0,
            v_px: 240.0,
            confidence: 0.9,
            ..BlockV1::default()
        })
        .collect();
    (frame, wire)
}

#[test]
fn a_recording_ended_by_sigint_writes_the_csv_and_the_pictures() {
    let names = ServiceNames::isolated("record-cli").unwrap();
    let ns = names.namespace().to_owned();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pictures");
    let log = dir.path().join("record.log");
    let cell = rt_config::CellConfig::load(workspace().join("config/cell.toml")).unwrap();
    assert_eq!(cell.blocks().size_mm, SIZE_MM);
    let mut child = Command::new(env!("CARGO_BIN_EXE_rexarm"))
        .current_dir(workspace())
        .args(["record", "--out", out.to_str().unwrap(), "--namespace", &ns])
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    wait_for(&log, "ready:", &mut child);

    let node = proc_shell::node().unwrap();
    let state_service = services::ARM_STATE_QOS
        .apply(
            node.service_builder(names.arm_state())
                .publish_subscribe::<ArmStateV1>(),
        )
        .open_or_create()
        .unwrap();
    let state = services::ARM_STATE_QOS
        .apply_publisher(state_service.publisher_builder())
        .create()
        .unwrap();
    let task_service = services::TASK_STATUS_QOS
        .apply(
            node.service_builder(names.task_status())
                .publish_subscribe::<TaskStatusV2>(),
        )
        .open_or_create()
        .unwrap();
    let task = services::TASK_STATUS_QOS
        .apply_publisher(task_service.publisher_builder())
        .create()
        .unwrap();
    let frame_service = services::CAMERA_FRAME_QOS
        .apply(
            node.service_builder(names.camera_frame())
                .publish_subscribe::<CameraFrameV1>(),
        )
        .open_or_create()
        .unwrap();
    let frames = services::CAMERA_FRAME_QOS
        .apply_publisher(frame_service.publisher_builder())
        .create()
        .unwrap();
    let blocks_service = services::VISION_BLOCKS_QOS
        .apply(
            node.service_builder(names.vision_blocks())
                .publish_subscribe::<BlockDetectionsV1>(),
        )
        .open_or_create()
        .unwrap();
    let blocks = services::VISION_BLOCKS_QOS
        .apply_publisher(blocks_service.publisher_builder())
        .create()
        .unwrap();

    let (picture, wire_blocks) = rendered_frame(&cell);
    let sample = frames.loan_uninit().unwrap();
    let mut sample = CameraFrameV1::init_sample(sample, 41, 1_000, FrameSource::VirtualCell);
    sample.rgb.copy_from_slice(&picture.rgb);
    sample.depth_raw.copy_from_slice(&picture.depth_raw);
    sample.send().unwrap();
    let mut detections = BlockDetectionsV1 {
        seq: 1,
        frame_seq: 41,
        ..BlockDetectionsV1::default()
    };
    detections.set_blocks(&wire_blocks).unwrap();
    blocks.send_copy(detections).unwrap();
    let t0 = 10_000_000_000u64;
    let mut status = TaskStatusV2 {
        stamp_ns: t0 + 100_000_000,
        step: TaskStep::Picking as u8,
        target_color: BlockColor::Red as u8,
        ..TaskStatusV2::default()
    };
    status.message.set("place red: layer 1");
    task.send_copy(status).unwrap();

    // 300 samples of a moving base joint, 5 every 5 ms (the recorder keeps up to 64 between polls).
    const SAMPLES: u64 = 300;
    for seq in 1..=SAMPLES {
        let mut s = ArmStateV1 {
            seq,
            stamp_ns: t0 + seq * 1_000_000,
            wake_lateness_ns: 2_000 + (seq % 10) * 1_000,
            cycle_duration_ns: 150_000,
            plan_id: 7,
            pump_on: u8::from(seq > 150),
            ..ArmStateV1::default()
        };
        s.position_rad[0] = seq as f64 * 1e-3;
        s.position_rad[1] = 0.3;
        state.send_copy(s).unwrap();
        if seq % 5 == 0 {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    status.stamp_ns = t0 + 300_000_000;
    status.step = TaskStep::Done as u8;
    status.blocks_placed = 1;
    task.send_copy(status).unwrap();
    std::thread::sleep(Duration::from_millis(400));

    // SAFETY: kill with the pid of the child this test spawned.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let output = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = std::fs::read_to_string(&log).unwrap();
    assert!(output.status.success(), "{stdout}\n{stderr}");

    let csv = std::fs::read_to_string(out.join("joints.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "t_s,q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg,pump,plan_id,lateness_us"
    );
    let rows = (lines.len() - 1) as u64;
    // A poll held off past 64 ms by a loaded machine loses samples: they are counted, not hidden.
    let lost: u64 = stdout
        .split(" lost between polls")
        .next()
        .and_then(|s| s.rsplit('(').next())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or_else(|| panic!("no lost count in {stdout}"));
    assert_eq!(rows + lost, SAMPLES, "{stdout}");
    assert!(rows >= SAMPLES * 9 / 10, "{stdout}");
    let first: Vec<&str> = lines[1].split(',').collect();
    assert_eq!(first.len(), 10);
    assert_eq!(first[0], "0.000000");
    assert_eq!(first[2], format!("{:.4}", 0.3f64.to_degrees()));
    assert_eq!(first[8], "7");
    let last: Vec<&str> = lines.last().unwrap().split(',').collect();
    assert_eq!(last[7], "1");
    assert_eq!(
        last[1],
        format!("{:.4}", (SAMPLES as f64 * 1e-3).to_degrees())
    );

    let task_csv = std::fs::read_to_string(out.join("task.csv")).unwrap();
    assert_eq!(task_csv.lines().count(), 3, "{task_csv}");
    assert!(
        task_csv.contains("0.099,0.000,picking,red,0,place red: layer 1"),
        "{task_csv}"
    );
    assert!(task_csv.contains("done,red,1,"), "{task_csv}");

    for png in [
        "joints.png",
        "gripper_path.png",
        "jitter.png",
        "final_frame.png",
    ] {
        let bytes = std::fs::read(out.join(png)).unwrap_or_else(|e| panic!("{png}: {e}\n{stdout}"));
        assert_eq!(&bytes[1..4], b"PNG", "{png}");
        assert!(bytes.len() > 5_000, "{png}: {} bytes", bytes.len());
    }
    assert!(stdout.contains("p50 "), "{stdout}");
    assert!(
        stdout.contains("2 blocks drawn (detections of frame 41)"),
        "{stdout}"
    );
    assert!(stdout.contains("(automatic, frame 41)"), "{stdout}");
}

#[test]
fn bad_arguments_exit_1_with_a_message() {
    let o = rexarm(&["record", "--out", "/proc/rexarm-record-test/pictures"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--out /proc/rexarm-record-test/pictures"),
        "{err}"
    );

    let file = tempfile::NamedTempFile::new().unwrap();
    let o = rexarm(&["record", "--out", file.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("cannot create"));

    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let o = rexarm(&["record", "--out", out, "--namespace", "bad namespace!"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--namespace"));

    let o = rexarm(&["record", "--out", out, "--calib", "/nonexistent/cal.toml"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/cal.toml"));

    let o = rexarm(&["record"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--out"));
}

#[test]
fn until_task_end_stops_by_itself_when_the_planner_is_done() {
    let names = ServiceNames::isolated("record-until").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let log = dir.path().join("record.log");
    let mut child = Command::new(env!("CARGO_BIN_EXE_rexarm"))
        .current_dir(workspace())
        .args(["record", "--out", out.to_str().unwrap(), "--until-task-end"])
        .args(["--namespace", names.namespace()])
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    wait_for(&log, "ready:", &mut child);
    let node = proc_shell::node().unwrap();
    let state_service = services::ARM_STATE_QOS
        .apply(
            node.service_builder(names.arm_state())
                .publish_subscribe::<ArmStateV1>(),
        )
        .open_or_create()
        .unwrap();
    let state = services::ARM_STATE_QOS
        .apply_publisher(state_service.publisher_builder())
        .create()
        .unwrap();
    let task_service = services::TASK_STATUS_QOS
        .apply(
            node.service_builder(names.task_status())
                .publish_subscribe::<TaskStatusV2>(),
        )
        .open_or_create()
        .unwrap();
    let task = services::TASK_STATUS_QOS
        .apply_publisher(task_service.publisher_builder())
        .create()
        .unwrap();
    for seq in 1..=20u64 {
        let s = ArmStateV1 {
            seq,
            stamp_ns: 1_000_000_000 + seq * 1_000_000,
            ..ArmStateV1::default()
        };
        state.send_copy(s).unwrap();
    }
    let mut status = TaskStatusV2 {
        stamp_ns: 1_000_000_000,
        step: TaskStep::Placing as u8,
        ..TaskStatusV2::default()
    };
    task.send_copy(status).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        child.try_wait().unwrap().is_none(),
        "stopped before the task ended"
    );
    status.step = TaskStep::Done as u8;
    task.send_copy(status).unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "still recording after the task ended:\n{}",
            std::fs::read_to_string(&log).unwrap()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let output = child.wait_with_output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stdout)
    );
    let csv = std::fs::read_to_string(out.join("joints.csv")).unwrap();
    assert_eq!(csv.lines().count(), 21, "{csv}");
    assert!(!out.join("final_frame.png").exists());
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("no camera frame"), "{stdout}");
}
