//! One test per validation rule: the shipped `config/cell.toml` with one value changed must be
//! rejected with a message naming the file, the key, the value and the reason.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;

/// `name: edited key = literal => reported key, reported value, part of the reason`.
macro_rules! rule {
    ($name:ident: $key:literal = $literal:literal => $err_key:literal, $value:literal, $reason:literal) => {
        #[test]
        fn $name() {
            expect_invalid(&set(&shipped(), $key, $literal), $err_key, $value, $reason);
        }
    };
}

#[test]
fn the_message_reads_file_key_value_reason() {
    let error = load(&set(&shipped(), "arm.joints[4].max_deg", "200")).unwrap_err();
    assert_eq!(
        error.to_string(),
        "config/cell.toml: arm.joints[4].max_deg = 200: outside the AX-12A's range of -150..150 deg"
    );
    assert_eq!(error.key(), Some("arm.joints[4].max_deg"));
}

// [[arm.joints]]

#[test]
fn exactly_six_joints() {
    let text = shipped();
    let start = text.find("# The sixth motor").unwrap();
    let end = text.find("# Denavit-Hartenberg").unwrap();
    let five = format!("{}{}", &text[..start], &text[end..]);
    expect_invalid(
        &five,
        "arm.joints",
        "5 entries",
        "needs exactly 6 [[arm.joints]] entries",
    );
}

rule!(joints_in_order: "arm.joints[1].name" = "\"elbow\"" => "arm.joints[1].name", "\"elbow\"", "must be \"shoulder\"");
rule!(servo_id_in_range: "arm.joints[0].servo_id" = "253" => "arm.joints[0].servo_id", "253", "outside 0..=252");
rule!(servo_id_not_negative: "arm.joints[0].servo_id" = "-1" => "arm.joints[0].servo_id", "-1", "outside 0..=252");
rule!(servo_ids_unique: "arm.joints[3].servo_id" = "2" => "arm.joints[3].servo_id", "2", "already used by arm.joints[1].servo_id (shoulder)");
rule!(limit_finite: "arm.joints[2].min_deg" = "nan" => "arm.joints[2].min_deg", "NaN", "not a finite number");
rule!(limit_within_the_mx28: "arm.joints[0].min_deg" = "-190.0" => "arm.joints[0].min_deg", "-190", "outside the MX-28's range of -180..180 deg");
rule!(limit_within_the_ax12a: "arm.joints[5].min_deg" = "-151" => "arm.joints[5].min_deg", "-151", "outside the AX-12A's range of -150..150 deg");
rule!(min_below_max: "arm.joints[1].min_deg" = "130.0" => "arm.joints[1].max_deg", "125", "must be above arm.joints[1].min_deg = 130");
rule!(direction_is_a_sign: "arm.joints[2].direction" = "0" => "arm.joints[2].direction", "0", "must be 1 or -1");
rule!(zero_offset_within_range: "arm.joints[3].zero_offset_deg" = "200.0" => "arm.joints[3].zero_offset_deg", "200", "outside the AX-12A's range");
rule!(zero_offset_keeps_the_limits_inside_the_servo: "arm.joints[0].zero_offset_deg" = "10.0" => "arm.joints[0].zero_offset_deg", "10", "puts the servo at 190 deg when the joint is at arm.joints[0].max_deg = 180");
rule!(speed_positive: "arm.joints[1].max_speed_rad_s" = "0.0" => "arm.joints[1].max_speed_rad_s", "0", "must be above 0");
rule!(speed_within_the_model: "arm.joints[5].max_speed_rad_s" = "7.0" => "arm.joints[5].max_speed_rad_s", "7", "the AX-12A's rated 59 rpm");
rule!(speed_within_the_mx28: "arm.joints[0].max_speed_rad_s" = "6.0" => "arm.joints[0].max_speed_rad_s", "6", "the MX-28's rated 55 rpm");

// [arm], [arm.dh]

rule!(reach_within_the_arm: "arm.reach_max_mm" = "400.0" => "arm.reach_max_mm", "400", "beyond the arm stretched out flat");
rule!(reach_ordered: "arm.reach_min_mm" = "300.0" => "arm.reach_max_mm", "300", "must be above arm.reach_min_mm = 300");
rule!(dh_structure_length: "arm.dh.bent[2].a_mm" = "5.0" => "arm.dh.bent[2].a_mm", "5", "elbow row needs 0");
rule!(dh_structure_twist_in_degrees: "arm.dh.upright[0].alpha_deg" = "45.0" => "arm.dh.upright[0].alpha_deg", "45", "base row needs 90 (deg)");
rule!(dh_positive_length: "arm.dh.bent[3].d_mm" = "-109.99" => "arm.dh.bent[3].d_mm", "-109.99", "a positive length (l34)");
rule!(dh_finite: "arm.dh.bent[3].theta_offset_deg" = "inf" => "arm.dh.bent[3].theta_offset_deg", "inf", "not a finite number");
rule!(dh_tables_describe_one_arm: "arm.dh.upright[1].a_mm" = "100.0" => "arm.dh.upright[1].a_mm", "100", "differs from arm.dh.bent[1].a_mm = 102.03");

#[test]
fn dh_tables_have_six_rows() {
    let text = remove_line(&shipped(), "arm.dh.bent[2]");
    expect_invalid(&text, "arm.dh.bent", "5 rows", "needs exactly 6 rows");
}

// [motion]

rule!(lookahead_positive: "motion.lookahead_ms" = "0" => "motion.lookahead_ms", "0", "outside 1..=1000 ms");
rule!(min_speed_above_zero: "motion.min_speed_rad_s" = "0.0" => "motion.min_speed_rad_s", "0", "which a Dynamixel reads as full speed");

#[test]
fn min_speed_below_the_joint_limits() {
    // Above every joint's limit as shipped, so the first joint is the one named.
    let cell = load(&shipped()).unwrap();
    let limits = cell.speed_limits_rad_s();
    let fastest = limits.iter().copied().fold(0.0, f64::max);
    let min_speed_rad_s = fastest + 1.0;
    let text = set(
        &shipped(),
        "motion.min_speed_rad_s",
        &float_literal(min_speed_rad_s),
    );
    expect_invalid(
        &text,
        "motion.min_speed_rad_s",
        &min_speed_rad_s.to_string(),
        &format!("above arm.joints[0].max_speed_rad_s = {}", limits[0]),
    );
}

rule!(min_segment_positive: "motion.min_segment_ms" = "0" => "motion.min_segment_ms", "0", "outside 1..=60000 ms");
rule!(pump_dwell_positive: "motion.pump_dwell_ms" = "0" => "motion.pump_dwell_ms", "0", "outside 1..=10000 ms");
rule!(empty_accel_at_least_the_loaded_one: "motion.max_accel_empty_rad_s2" = "20.0" => "motion.max_accel_empty_rad_s2", "20", "at least motion.max_accel_rad_s2 = 30");
rule!(empty_accel_finite: "motion.max_accel_empty_rad_s2" = "inf" => "motion.max_accel_empty_rad_s2", "inf", "must be a finite number");
rule!(release_dwell_covers_the_fall: "motion.release_dwell_ms" = "200" => "motion.release_dwell_ms", "200", "below gripper.release_delay_ms = 350");

// [bus]

rule!(bus_port_named: "bus.port" = "\"\"" => "bus.port", "\"\"", "must not be empty");
rule!(bus_baud_standard: "bus.baud" = "1000001" => "bus.baud", "1000001", "the MX-28 of arm.joints[0] (base) cannot run at this rate");
rule!(bus_baud_every_model: "bus.baud" = "3000000" => "bus.baud", "3000000", "the AX-12A of arm.joints[3] (wrist1) cannot run at this rate");
rule!(bus_protocol_known: "bus.protocol" = "3" => "bus.protocol", "3", "outside 1..=2");
rule!(bus_protocol_every_model: "bus.protocol" = "2" => "bus.protocol", "2", "the AX-12A of arm.joints[3] (wrist1) speaks Protocol 1.0 only");
rule!(status_timeout_within_a_cycle: "bus.status_timeout_us" = "1000" => "bus.status_timeout_us", "1000", "below one cycle (realtime.period_us = 1000)");
rule!(return_delay_even: "bus.return_delay_us" = "3" => "bus.return_delay_us", "3", "must be even");
rule!(return_delay_before_timeout: "bus.return_delay_us" = "400" => "bus.return_delay_us", "400", "must be below bus.status_timeout_us = 400");
rule!(silent_turns_positive: "bus.silent_turns_to_fault" = "0" => "bus.silent_turns_to_fault", "0", "outside 1..=1000");

// [gripper]

rule!(gripper_port_named: "gripper.port" = "\" \"" => "gripper.port", "\" \"", "must not be empty");
rule!(gripper_baud_standard: "gripper.baud" = "12345" => "gripper.baud", "12345", "not a standard serial rate");
rule!(gripper_waits_for_the_reset: "gripper.ready_timeout_ms" = "500" => "gripper.ready_timeout_ms", "500", "about 1.5 s of input");
rule!(gripper_answer_timeout: "gripper.answer_timeout_ms" = "0" => "gripper.answer_timeout_ms", "0", "outside 1..=1000 ms");
rule!(gripper_release_delay: "gripper.release_delay_ms" = "0" => "gripper.release_delay_ms", "0", "outside 1..=2000 ms");

// [camera]

rule!(camera_width_fixed: "camera.width" = "320" => "camera.width", "320", "fixed at 640x480");
rule!(camera_height_fixed: "camera.height" = "240" => "camera.height", "240", "fixed at 640x480");
rule!(camera_rate_at_most_30: "camera.rate_hz" = "60" => "camera.rate_hz", "60", "outside 1..=30 Hz");
rule!(camera_rate_above_0: "camera.rate_hz" = "0" => "camera.rate_hz", "0", "outside 1..=30 Hz");
rule!(camera_files_need_a_dir: "camera.source" = "\"files\"" => "camera.files_dir", "\"\"", "needs the directory of the recorded frames");
rule!(camera_height_in_range: "camera.height_above_board_mm" = "100.0" => "camera.height_above_board_mm", "100", "the Kinect v1's depth range");
rule!(camera_lens_offset_sane: "camera.depth_lens_offset_mm" = "250.0" => "camera.depth_lens_offset_mm", "250", "outside -100..=100 mm");
rule!(camera_focal_positive: "camera.fx_px" = "-523.0" => "camera.fx_px", "-523", "must be above 0");
rule!(camera_principal_point_in_frame: "camera.cx_px" = "700.0" => "camera.cx_px", "700", "outside 0..=640 px");
rule!(camera_depth_a_positive: "camera.depth_a_m" = "0.0" => "camera.depth_a_m", "0", "must be above 0");
rule!(camera_depth_c_on_the_branch: "camera.depth_c_rad" = "2.0" => "camera.depth_c_rad", "2", "between -pi/2 and pi/2");
rule!(camera_depth_formula_reads_the_board: "camera.depth_c_rad" = "-1.5" => "camera.height_above_board_mm", "940", "reads the board at raw");
rule!(camera_no_data_is_11_bit: "camera.no_data_raw" = "4095" => "camera.no_data_raw", "4095", "outside 1..=2047");

// [board], [blocks]

rule!(board_size_sane: "board.size_mm" = "0.0" => "board.size_mm", "0", "outside 200..=2000 mm");
rule!(block_size_sane: "blocks.size_mm" = "0.5" => "blocks.size_mm", "0.5", "outside 10..=100 mm");
rule!(block_mass_positive: "blocks.mass_g" = "-25.0" => "blocks.mass_g", "-25", "must be above 0");
rule!(block_friction_physical: "blocks.friction" = "3.0" => "blocks.friction", "3", "at most 2");
rule!(block_colors_known: "blocks.colors" = "[\"black\", \"purple\"]" => "blocks.colors[1]", "\"purple\"", "not a known colour");
rule!(block_colors_unique: "blocks.colors" = "[\"red\", \"blue\", \"red\"]" => "blocks.colors[2]", "\"red\"", "repeats blocks.colors[0]");
rule!(block_colors_present: "blocks.colors" = "[]" => "blocks.colors", "[]", "needs at least one colour");

// [task]

rule!(stack_on_the_board: "task.stack_x_mm" = "300.0" => "task.stack_x_mm", "300", "off the board");
rule!(stack_within_reach: "task.stack_y_mm" = "280.0" => "task.stack_y_mm", "280", "outside the reach arm.reach_min_mm..arm.reach_max_mm = 60..300 mm");
rule!(stack_not_on_the_base: "task.stack_x_mm" = "30.0" => "task.stack_x_mm", "30", "puts the stack 30.0 mm from the base axis");
rule!(stack_clear_of_the_buffer: "task.stack_x_mm" = "150.0" => "task.stack_x_mm", "150", "within one block (blocks.size_mm = 35) of the buffer");
rule!(lift_positive: "task.lift_mm" = "0.0" => "task.lift_mm", "0", "must be above 0");
rule!(hold_within_reach: "task.hold_y_mm" = "20.0" => "task.hold_y_mm", "20", "puts the holding pose 20.0 mm from the base axis");
rule!(hold_below_the_arm: "task.hold_z_mm" = "500.0" => "task.hold_z_mm", "500", "below the upright arm's cup (l01 + l2 + l34 + d56 = 427.28 mm)");
rule!(top_layers_positive: "task.top_place_layers" = "0" => "task.top_place_layers", "0", "outside 1..=8");
rule!(buffer_ordered: "task.buffer_min_x_mm" = "190.0" => "task.buffer_max_x_mm", "200", "at least one block (blocks.size_mm = 35) above task.buffer_min_x_mm = 190");
rule!(buffer_on_the_board: "task.buffer_min_y_mm" = "-300.0" => "task.buffer_min_y_mm", "-300", "off the board");
rule!(buffer_within_reach: "task.buffer_min_y_mm" = "-250.0" => "task.buffer_min_y_mm", "-250", "puts the buffer's farthest corner 320.2 mm");
rule!(buffer_clear_of_the_base: "task.buffer_min_x_mm" = "-50.0" => "task.buffer_min_x_mm", "-50", "brings the buffer within 0.0 mm of the base axis");

// [realtime]

// [sort]
rule!(sort_warm_colors_of_the_cell: "sort.warm_colors" = "[\"red\", \"mauve\"]" => "sort.warm_colors[1]", "\"mauve\"", "not one of blocks.colors");
rule!(sort_warm_colors_once: "sort.warm_colors" = "[\"red\", \"red\"]" => "sort.warm_colors[1]", "\"red\"", "given twice");
rule!(sort_spacing_above_a_block: "sort.spacing_mm" = "30.0" => "sort.spacing_mm", "30", "outside");
rule!(sort_spots_in_reach: "sort.warm_x_mm" = "200.0" => "sort.warm_x_mm", "200", "a spot of the warm zone is at (275.0, 150.0) mm: 313.2 mm from the base axis, outside the reach");
rule!(sort_spots_on_the_board: "sort.rows" = "6" => "sort.warm_x_mm", "0", "sort.rows = 6");
rule!(sort_zones_apart: "sort.cool_y_mm" = "175.0" => "sort.cool_y_mm", "175", "overlaps the warm one");

rule!(fifo_priority_at_least_1: "realtime.priority" = "0" => "realtime.priority", "0", "outside 1..=99, the priorities of realtime.policy = \"fifo\"");
rule!(fifo_priority_at_most_99: "realtime.priority" = "100" => "realtime.priority", "100", "outside 1..=99");
rule!(period_in_range: "realtime.period_us" = "50" => "realtime.period_us", "50", "outside 100..=100000 us");
rule!(core_a_cpu_set_can_name: "realtime.core" = "5000" => "realtime.core", "5000", "outside 0..=1023");

#[test]
fn other_policy_takes_priority_0() {
    let text = set(&shipped(), "realtime.policy", "\"other\"");
    expect_invalid(
        &text,
        "realtime.priority",
        "80",
        "must be 0 for realtime.policy = \"other\"",
    );
    load(&set(&text, "realtime.priority", "0")).unwrap();
}
