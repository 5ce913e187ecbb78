//! Every payload through real iceoryx2 shared memory (ipc services), read back equal.
//!
//! Each test resolves its own [`ServiceNames::isolated`] set and *creates* (not opens) its
//! services, so a collision with a parallel test or a running system fails loudly instead of
//! mixing samples. Ports, services and nodes drop in reverse declaration order at the end of
//! each test, which removes the services.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use core::fmt::Debug;

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use shared_types::services::{self, Qos, ServiceNames};
use shared_types::*;

type TestResult = Result<(), Box<dyn core::error::Error>>;

/// A node on the cell's iceoryx2 config. (proc_shell, which every process uses, depends on
/// shared_types, so this test loads the same file itself.)
fn node() -> Result<Node<ipc::Service>, Box<dyn core::error::Error>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/iceoryx2.toml");
    let file = iceoryx2::prelude::FilePath::new(path.as_bytes())?;
    let config = iceoryx2::config::Config::from_file(&file)?;
    Ok(NodeBuilder::new()
        .config(&config)
        .create::<ipc::Service>()?)
}

/// Publishes `value` once and checks the subscriber reads back the same value, and nothing more.
fn round_trip<T>(name: &ServiceName, qos: Qos, value: T) -> TestResult
where
    T: ZeroCopySend + Debug + Copy + PartialEq + 'static,
{
    let node = node()?;
    let service = qos
        .apply(node.service_builder(name).publish_subscribe::<T>())
        .create()?;
    let subscriber = qos
        .apply_subscriber(service.subscriber_builder())
        .create()?;
    let publisher = qos.apply_publisher(service.publisher_builder()).create()?;

    let delivered = publisher.loan_uninit()?.write_payload(value).send()?;
    assert_eq!(delivered, 1, "one subscriber connected");

    let sample = subscriber.receive()?.ok_or("no sample received")?;
    assert_eq!(*sample.payload(), value);
    assert!(subscriber.receive()?.is_none());
    Ok(())
}

fn names(tag: &str) -> ServiceNames {
    ServiceNames::isolated(tag).expect("valid namespace")
}

#[test]
fn arm_state_round_trips() -> TestResult {
    let mut state = ArmStateV1 {
        seq: 41,
        stamp_ns: 1_234_567_890,
        wake_lateness_ns: 12_000,
        cycle_duration_ns: 310_000,
        plan_id: 9,
        plan_time_ns: 500_000_000,
        pump_on: 1,
        pump_confirmed: PUMP_UNKNOWN,
        mode: ArmMode::Following.code(),
        ..ArmStateV1::default()
    };
    for j in 0..JOINT_COUNT {
        let x = j as f64;
        state.position_rad[j] = 0.1 * x - 0.2;
        state.speed_rad_s[j] = -0.5 * x;
        state.load_frac[j] = 0.15 * x - 0.4;
        state.goal_rad[j] = 0.1 * x - 0.19;
        state.goal_speed_rad_s[j] = 0.3 + x;
    }
    state.validate()?;
    round_trip(
        names("arm-state").arm_state(),
        services::ARM_STATE_QOS,
        state,
    )
}

#[test]
fn trajectory_round_trips() -> TestResult {
    let mut plan = TrajectoryV2 {
        seq: 3,
        stamp_ns: 77,
        plan_id: 0xDEAD_BEEF,
        commander_id: 0xC0FFEE,
        scaling: trajectory::TimeScaling::Quintic as u8,
        ..TrajectoryV2::default()
    };
    for i in 0..MAX_KNOTS {
        let q = core::array::from_fn(|j| (i * JOINT_COUNT + j) as f64 * 1e-3);
        plan.push_knot(KnotV1::new(i as u64 * 20_000_000, q, i % 2 == 1))?;
    }
    plan.validate()?;
    round_trip(
        names("trajectory").arm_trajectory(),
        services::ARM_TRAJECTORY_QOS,
        plan,
    )
}

#[test]
fn gripper_action_round_trips() -> TestResult {
    let action = GripperActionV2 {
        seq: 1,
        stamp_ns: 2,
        commander_id: 3,
        pump_on: 1,
        ..GripperActionV2::default()
    };
    round_trip(
        names("gripper").gripper_action(),
        services::GRIPPER_ACTION_QOS,
        action,
    )
}

#[test]
fn arm_command_round_trips() -> TestResult {
    let command = ArmCommandV2::new(5, 6, (9, "tester"), ArmCommandKind::Resume).with_lease_ms(300);
    round_trip(
        names("command").arm_command(),
        services::ARM_COMMAND_QOS,
        command,
    )
}

#[test]
fn block_detections_round_trip() -> TestResult {
    let mut detections = BlockDetectionsV1 {
        seq: 10,
        stamp_ns: 20,
        frame_seq: 30,
        frame_stamp_ns: 15,
        calibration_id: 4,
        ..BlockDetectionsV1::default()
    };
    for (i, color) in BlockColor::ALL.into_iter().enumerate() {
        let i = i as f64;
        detections.push_block(BlockV1 {
            color: color.code(),
            layer: color.code() + 1,
            x_mm: 100.0 + i,
            y_mm: -50.0 - i,
            z_mm: 35.0 * (i + 1.0),
            yaw_rad: 0.05 * i - 0.2,
            u_px: 300.0 + 0.5 * i,
            v_px: 200.0 + 0.25 * i,
            confidence: 0.5 + 0.05 * i,
            ..BlockV1::default()
        })?;
    }
    detections.validate()?;
    let names = names("blocks");
    round_trip(
        names.vision_blocks(),
        services::VISION_BLOCKS_QOS,
        detections,
    )?;
    round_trip(names.sim_truth(), services::SIM_TRUTH_QOS, detections)
}

#[test]
fn arm_status_round_trips() -> TestResult {
    let mut status = ArmStatusV2 {
        seq: 8,
        stamp_ns: 9,
        cycles: 1_000_000,
        overruns: 3,
        bus_timeouts: 2,
        checksum_errors: 1,
        accepted_plans: 12,
        active_plan_id: 13,
        faults: faults::GRIPPER_SILENT | faults::SERVO_SILENT[3],
        mode: ArmMode::Faulted.code(),
        ..ArmStatusV2::default()
    };
    status.record_reject(
        11,
        RejectCode::SpeedLimit,
        "knot 4: joint 1 needs 7.2 rad/s > 5.8",
    );
    status.validate()?;
    round_trip(
        names("status").arm_status(),
        services::ARM_STATUS_QOS,
        status,
    )
}

#[test]
fn task_status_round_trips() -> TestResult {
    let status = TaskStatusV2 {
        seq: 100,
        stamp_ns: 200,
        elapsed_ns: 31_000_000_000,
        task: TaskKind::Stack.code(),
        state: 17,
        blocks_placed: 5,
        target_color: BlockColor::Blue.code(),
        step: TaskStep::Verifying.code(),
        message: WireText::new("checking blue on layer 6 — ok so far"),
        ..TaskStatusV2::default()
    };
    status.validate()?;
    round_trip(
        names("task").task_status(),
        services::TASK_STATUS_QOS,
        status,
    )
}

/// The byte pattern written into frame `seq`: every pixel differs from its neighbours and from
/// the same pixel of the previous frame.
fn rgb_pattern(seq: u64, i: usize) -> u8 {
    ((i as u64 * 31 + seq * 7) % 251) as u8
}
fn depth_pattern(seq: u64, i: usize) -> u16 {
    ((i as u64 * 13 + seq) % 2048) as u16
}

#[test]
fn camera_frame_is_loaned_written_in_place_and_read_back() -> TestResult {
    let names = names("camera");
    let qos = services::CAMERA_FRAME_QOS;
    let node = node()?;
    let service = qos
        .apply(
            node.service_builder(names.camera_frame())
                .publish_subscribe::<CameraFrameV1>(),
        )
        .create()?;
    let subscriber = qos
        .apply_subscriber(service.subscriber_builder())
        .create()?;
    let publisher = qos.apply_publisher(service.publisher_builder()).create()?;

    // Several frames, so slots are recycled and a stale byte would show.
    for seq in 1..=4u64 {
        let mut frame = CameraFrameV1::init_sample(
            publisher.loan_uninit()?,
            seq,
            1_000 * seq,
            FrameSource::VirtualCell,
        );
        for (i, byte) in frame.rgb.iter_mut().enumerate() {
            *byte = rgb_pattern(seq, i);
        }
        for (i, d) in frame.depth_raw.iter_mut().enumerate() {
            *d = depth_pattern(seq, i);
        }
        frame.depth_raw[FRAME_PIXELS - 1] = DEPTH_NO_DATA;
        assert_eq!(frame.send()?, 1);

        let received = subscriber.receive()?.ok_or("no frame received")?;
        let frame: &CameraFrameV1 = received.payload();
        frame.validate()?;
        assert_eq!((frame.seq, frame.stamp_ns), (seq, 1_000 * seq));
        assert_eq!(frame.source(), Ok(FrameSource::VirtualCell));
        assert!(
            frame
                .rgb
                .iter()
                .enumerate()
                .all(|(i, &b)| b == rgb_pattern(seq, i))
        );
        let (last, rest) = frame.depth_raw.split_last().ok_or("empty depth")?;
        assert!(
            rest.iter()
                .enumerate()
                .all(|(i, &d)| d == depth_pattern(seq, i))
        );
        assert_eq!(*last, DEPTH_NO_DATA);
        assert_eq!(
            frame.rgb_at(1, 0),
            Some([3, 4, 5].map(|k| rgb_pattern(seq, k)))
        );
    }
    Ok(())
}

#[test]
fn sim_kinect_carries_frames_too() -> TestResult {
    let names = names("sim-kinect");
    let qos = services::SIM_KINECT_QOS;
    let node = node()?;
    let service = qos
        .apply(
            node.service_builder(names.sim_kinect())
                .publish_subscribe::<CameraFrameV1>(),
        )
        .create()?;
    let subscriber = qos
        .apply_subscriber(service.subscriber_builder())
        .create()?;
    let publisher = qos.apply_publisher(service.publisher_builder()).create()?;
    let mut frame =
        CameraFrameV1::init_sample(publisher.loan_uninit()?, 1, 2, FrameSource::VirtualCell);
    frame.rgb[0] = 200;
    frame.send()?;
    let received = subscriber.receive()?.ok_or("no frame received")?;
    assert_eq!(received.rgb[0], 200);
    assert_eq!(received.depth_raw_at(320, 240), Some(DEPTH_NO_DATA));
    Ok(())
}

/// Publisher and subscriber in separate nodes, as in separate processes: the second
/// `open_or_create` opens what the first created, because both apply the same QoS.
#[test]
fn two_nodes_with_the_same_qos_share_a_service() -> TestResult {
    let names = names("two-nodes");
    let qos = services::ARM_STATE_QOS;
    let publisher_node = node()?;
    let subscriber_node = node()?;
    let pub_service = qos
        .apply(
            publisher_node
                .service_builder(names.arm_state())
                .publish_subscribe::<ArmStateV1>(),
        )
        .open_or_create()?;
    let sub_service = qos
        .apply(
            subscriber_node
                .service_builder(names.arm_state())
                .publish_subscribe::<ArmStateV1>(),
        )
        .open_or_create()?;
    let subscriber = qos
        .apply_subscriber(sub_service.subscriber_builder())
        .create()?;
    let publisher = qos
        .apply_publisher(pub_service.publisher_builder())
        .create()?;
    publisher.send_copy(ArmStateV1 {
        seq: 1,
        ..ArmStateV1::default()
    })?;
    let sample = subscriber.receive()?.ok_or("no sample")?;
    assert_eq!(sample.seq, 1);
    Ok(())
}

/// The type name is part of the contract: opening a service with another payload type fails.
#[test]
fn a_service_refuses_another_payload_type() -> TestResult {
    let names = names("type-check");
    let node = node()?;
    let _service = node
        .service_builder(names.arm_command())
        .publish_subscribe::<ArmCommandV2>()
        .create()?;
    // Same size and alignment, different type name.
    let other = node
        .service_builder(names.arm_command())
        .publish_subscribe::<GripperActionV2>()
        .open();
    assert!(other.is_err());
    Ok(())
}

/// Latest-value topics give a late subscriber the last sample; commands are never replayed.
#[test]
fn history_replays_state_but_never_commands() -> TestResult {
    let names = names("history");
    let node = node()?;

    let qos = services::VISION_BLOCKS_QOS;
    let blocks = qos
        .apply(
            node.service_builder(names.vision_blocks())
                .publish_subscribe::<BlockDetectionsV1>(),
        )
        .create()?;
    let blocks_pub = qos.apply_publisher(blocks.publisher_builder()).create()?;
    for seq in 1..=3 {
        blocks_pub.send_copy(BlockDetectionsV1 {
            seq,
            ..BlockDetectionsV1::default()
        })?;
    }
    let late = qos.apply_subscriber(blocks.subscriber_builder()).create()?;
    // History is delivered when the publisher next updates its connections.
    blocks_pub.update_connections()?;
    let last = late.receive()?.ok_or("no history")?;
    assert_eq!(last.seq, 3);
    assert!(late.receive()?.is_none());

    let qos = services::ARM_COMMAND_QOS;
    let commands = qos
        .apply(
            node.service_builder(names.arm_command())
                .publish_subscribe::<ArmCommandV2>(),
        )
        .create()?;
    let command_pub = qos.apply_publisher(commands.publisher_builder()).create()?;
    command_pub.send_copy(ArmCommandV2::new(
        1,
        1,
        (9, "tester"),
        ArmCommandKind::Resume,
    ))?;
    let late = qos
        .apply_subscriber(commands.subscriber_builder())
        .create()?;
    command_pub.update_connections()?;
    assert!(late.receive()?.is_none(), "a resume was replayed");
    Ok(())
}

/// A latest-value subscriber (buffer 1) sees only the newest of a burst.
#[test]
fn a_latest_value_subscriber_sees_the_newest_sample() -> TestResult {
    let names = names("latest");
    let qos = services::ARM_STATE_QOS;
    let node = node()?;
    let service = qos
        .apply(
            node.service_builder(names.arm_state())
                .publish_subscribe::<ArmStateV1>(),
        )
        .create()?;
    let subscriber = qos
        .apply_subscriber(service.subscriber_builder())
        .create()?;
    let publisher = qos.apply_publisher(service.publisher_builder()).create()?;
    for seq in 1..=100 {
        publisher.send_copy(ArmStateV1 {
            seq,
            ..ArmStateV1::default()
        })?;
    }
    assert_eq!(subscriber.receive()?.ok_or("no sample")?.seq, 100);
    assert!(subscriber.receive()?.is_none());
    Ok(())
}
