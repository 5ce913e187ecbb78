//! Loading `config/cell.toml`: the shipped file, and each kind of error before validation.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use kinematics::{Arm, FrameSet, JOINTS};
use rt_config::{CellConfig, CellFile, ConfigError, PortsFile, Scaling, SchedPolicy, ServoModel};

#[test]
fn the_shipped_config_loads_and_gives_the_seed_arm() {
    let cell = CellConfig::load(CELL_PATH).unwrap();
    let seed = Arm::rexarm();
    for frames in [FrameSet::Bent, FrameSet::Upright] {
        for (row, (a, b)) in cell
            .arm()
            .table(frames)
            .iter()
            .zip(seed.table(frames))
            .enumerate()
        {
            let pairs = [
                (a.d_mm, b.d_mm),
                (a.theta_offset_rad, b.theta_offset_rad),
                (a.a_mm, b.a_mm),
                (a.alpha_rad, b.alpha_rad),
            ];
            for (x, y) in pairs {
                assert!((x - y).abs() < 1e-12, "{frames} row {row}: {x} vs {y}");
            }
        }
    }
    for (a, b) in cell.joint_limits().iter().zip(seed.limits()) {
        assert!((a.min_rad - b.min_rad).abs() < 1e-12 && (a.max_rad - b.max_rad).abs() < 1e-12);
    }
    let links = (cell.arm().links(), seed.links());
    assert!(
        (links.0.l34_mm - links.1.l34_mm).abs() < 1e-12
            && (links.0.a6_mm - links.1.a6_mm).abs() < 1e-12
    );
    assert_eq!(cell.servo_ids(), [1, 2, 3, 4, 5, 6]);
    assert_eq!(cell.servo_models()[..3], [ServoModel::Mx28; 3]);
    assert_eq!(cell.servo_models()[3..], [ServoModel::Ax12a; 3]);
    assert_eq!(cell.speed_limits_rad_s(), [4.5; JOINTS]);
    assert_eq!(cell.motion().scaling, Scaling::Trapezoid);
    assert_eq!(
        (
            cell.motion().max_accel_rad_s2,
            cell.motion().max_accel_empty_rad_s2
        ),
        (30.0, 120.0)
    );
    assert_eq!(
        (cell.motion().lookahead_ms, cell.motion().min_segment_ms),
        (60, 40)
    );
    assert_eq!((cell.bus().baud, cell.bus().protocol), (1_000_000, 1));
    assert_eq!(
        (cell.realtime().policy, cell.realtime().priority),
        (SchedPolicy::Fifo, 80)
    );
    assert_eq!(cell.realtime().period_ns(), 1_000_000);
    assert_eq!(cell.blocks().colors.len(), 8);
}

#[test]
fn the_shipped_depth_formula_reads_the_board_near_raw_720() {
    let cell = CellConfig::load(CELL_PATH).unwrap();
    let raw = cell.camera().raw_for_depth_m(0.940);
    assert!((700.0..740.0).contains(&raw), "{raw}");
    assert!((cell.camera().depth_m(raw) - 0.940).abs() < 1e-9);
}

#[test]
fn a_missing_file_is_an_io_error_naming_the_file() {
    let error = CellConfig::load("/nonexistent/cell.toml").unwrap_err();
    assert!(matches!(error, ConfigError::Io { .. }), "{error:?}");
    assert!(
        error.to_string().starts_with("/nonexistent/cell.toml: "),
        "{error}"
    );
}

#[test]
fn a_syntax_error_names_the_file_line_and_column() {
    let text = shipped().replacen("\n[bus]\n", "\n[bus\n", 1);
    let line = text.lines().position(|l| l == "[bus").unwrap() + 1;
    let message = expect_parse(&text, None, "");
    assert!(
        message.starts_with(&format!("{SHOWN}:{line}:")),
        "{message}"
    );
}

#[test]
fn an_unknown_key_is_named_with_its_section() {
    let text = insert_after(&shipped(), "[bus]", "baudrate = 1000000");
    let message = expect_parse(&text, Some("bus.baudrate"), "unknown field `baudrate`");
    let line = text
        .lines()
        .position(|l| l.starts_with("baudrate"))
        .unwrap()
        + 1;
    assert!(
        message.starts_with(&format!("{SHOWN}:{line}:1: bus.baudrate: ")),
        "{message}"
    );
}

#[test]
fn an_unknown_key_in_a_joint_or_a_dh_row_is_named() {
    let text = insert_after(&shipped(), "name = \"elbow\"", "gear_ratio = 2.0");
    expect_parse(
        &text,
        Some("arm.joints[2].gear_ratio"),
        "unknown field `gear_ratio`",
    );
    let text = shipped().replacen(
        "alpha_deg = -90.0 }",
        "alpha_deg = -90.0, beta_deg = 1.0 }",
        1,
    );
    expect_parse(
        &text,
        Some("arm.dh.bent[3].beta_deg"),
        "unknown field `beta_deg`",
    );
}

#[test]
fn an_unknown_section_is_named() {
    let text = format!("{}\n[lidar]\nport = \"/dev/ttyUSB3\"\n", shipped());
    expect_parse(&text, Some("lidar"), "unknown field `lidar`");
}

#[test]
fn a_value_of_the_wrong_type_names_the_key() {
    let text = set(&shipped(), "bus.baud", "\"fast\"");
    expect_parse(&text, Some("bus.baud"), "invalid type: string \"fast\"");
    let text = set(&shipped(), "realtime.mlockall", "1");
    expect_parse(&text, Some("realtime.mlockall"), "invalid type: integer");
}

#[test]
fn an_unknown_enum_value_names_the_key_and_the_choices() {
    let text = set(&shipped(), "arm.joints[0].model", "\"mx-64\"");
    expect_parse(
        &text,
        Some("arm.joints[0].model"),
        "unknown variant `mx-64`, expected `mx-28` or `ax-12a`",
    );
    let text = set(&shipped(), "realtime.policy", "\"deadline\"");
    expect_parse(&text, Some("realtime.policy"), "unknown variant `deadline`");
}

#[test]
fn a_missing_required_key_names_its_table() {
    let text = remove_line(&shipped(), "arm.joints[2].direction");
    expect_parse(&text, Some("arm.joints[2]"), "missing field `direction`");
}

#[test]
fn a_missing_key_with_a_default_takes_it() {
    let text = remove_line(&shipped(), "arm.joints[3].max_speed_rad_s");
    let text = remove_line(&text, "motion.scaling");
    let text = remove_line(&text, "realtime.priority");
    let cell = load(&text).unwrap();
    assert_eq!(
        cell.speed_limits_rad_s()[3],
        rt_config::DEFAULT_MAX_SPEED_RAD_S
    );
    assert_eq!(cell.motion().scaling, Scaling::Trapezoid);
    assert_eq!(cell.realtime().priority, 80);
}

#[test]
fn a_config_of_the_arm_alone_takes_every_other_section_from_the_defaults() {
    let text = shipped();
    let arm_only = &text[..text.find("\n[motion]\n").unwrap()];
    let cell = load(arm_only).unwrap();
    let full = load(&text).unwrap();
    let (a, b) = (cell.file(), full.file());
    assert_eq!(
        (&a.motion, &a.bus, &a.gripper, &a.camera),
        (&b.motion, &b.bus, &b.gripper, &b.camera)
    );
    assert_eq!(
        (&a.board, &a.blocks, &a.task, &a.realtime),
        (&b.board, &b.blocks, &b.task, &b.realtime)
    );
}

#[test]
fn the_file_round_trips_through_serialization() {
    let file = CellFile::from_toml_str(&shipped(), SHOWN).unwrap();
    let text = file.to_toml_string().unwrap();
    let back = CellFile::from_toml_str(&text, "round-trip.toml").unwrap();
    assert_eq!(back, file);
    back.validate("round-trip.toml").unwrap();
}

#[test]
fn ports_from_the_virtual_cell_replace_both_devices() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(PortsFile::FILE_NAME);
    std::fs::write(
        &path,
        "servo_bus = \"/dev/pts/5\"\ngripper = \"/dev/pts/6\"\n",
    )
    .unwrap();
    let ports = PortsFile::load(&path).unwrap();
    let cell = CellConfig::load(CELL_PATH).unwrap().with_ports(&ports);
    assert_eq!(
        (cell.bus().port.as_str(), cell.gripper().port.as_str()),
        ("/dev/pts/5", "/dev/pts/6")
    );
    assert_eq!(cell.bus().baud, 1_000_000);
}

#[test]
fn camera_files_dir_is_relative_to_the_config_file() {
    let text = set(&shipped(), "camera.source", "\"files\"");
    let text = insert_after(&text, "[camera]", "files_dir = \"frames\"");
    let cell = CellConfig::from_toml_str(&text, "/etc/rexarm/cell.toml").unwrap();
    assert_eq!(
        cell.camera_files_dir().unwrap(),
        std::path::Path::new("/etc/rexarm/frames")
    );
}
