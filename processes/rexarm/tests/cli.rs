//! The `rexarm` binary as an operator runs it: arguments, JSON shapes, exit statuses, errors.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic: that is how a test fails

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use kinematics::{Arm, Se3};
use serde_json::Value;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn rexarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rexarm"))
        .current_dir(repo())
        .env_remove("REXARM_CONFIG")
        .args(args)
        .output()
        .expect("run rexarm")
}

fn json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "rexarm failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

#[test]
fn dh_lists_six_rows_of_each_frame_set_from_the_config() {
    for frames in ["upright", "bent"] {
        let v = json(&rexarm(&["dh", "--frames", frames, "--json"]));
        assert_eq!(v["frames"], frames);
        let rows = v["rows"].as_array().unwrap();
        assert_eq!(rows.len(), 6);
        let names: Vec<_> = rows.iter().map(|r| r["joint"].as_str().unwrap()).collect();
        assert_eq!(
            names,
            ["base", "shoulder", "elbow", "wrist1", "wrist2", "wrist3"]
        );
        for key in [
            "d_mm",
            "theta_offset_rad",
            "a_mm",
            "alpha_rad",
            "min_rad",
            "max_rad",
        ] {
            assert!(rows.iter().all(|r| r[key].is_f64()), "{key}");
        }
        assert!((rows[0]["d_mm"].as_f64().unwrap() - 118.16).abs() < 1e-9);
    }
    let upright = json(&rexarm(&["dh", "--json"]));
    let shoulder = upright["rows"][1]["theta_offset_rad"].as_f64().unwrap();
    assert!((shoulder - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    let text = rexarm(&["dh"]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("wrist3"));
}

#[test]
fn fk_takes_negative_numbers_and_degrees() {
    let q = [0.1, -0.5, 0.7, -0.2, 0.3, -1.0];
    let args: Vec<String> = q.iter().map(|v| v.to_string()).collect();
    let mut cmd = vec!["fk", "--json"];
    cmd.extend(args.iter().map(String::as_str));
    let v = json(&rexarm(&cmd));
    let expected = Arm::rexarm().fk(&q);
    let position = numbers(&v["position_mm"]);
    for (a, b) in position.iter().zip(expected.position_mm()) {
        assert!((a - b).abs() < 1e-9);
    }
    assert_eq!(v["pose"].as_array().unwrap().len(), 4);
    assert_eq!(numbers(&v["rpy_rad"]).len(), 3);

    // The same through `--` and in degrees.
    let deg: Vec<String> = q.iter().map(|v| v.to_degrees().to_string()).collect();
    let mut cmd = vec!["fk", "--json", "--deg", "--"];
    cmd.extend(deg.iter().map(String::as_str));
    let v = json(&rexarm(&cmd));
    for (a, b) in numbers(&v["position_mm"])
        .iter()
        .zip(expected.position_mm())
    {
        assert!((a - b).abs() < 1e-9);
    }
    assert!(v["rpy_deg"].is_array());
}

#[test]
fn fk_refuses_the_wrong_number_of_joints() {
    let out = rexarm(&["fk", "0", "0", "0"]);
    assert!(!out.status.success());
}

#[test]
fn ik_returns_every_solution_and_each_reproduces_the_pose() {
    let arm = Arm::rexarm();
    // --from starting with a minus sign must parse as a value, not an option.
    let q = [-0.4, 0.3, 0.8, 0.1, 0.6, -0.2];
    let pose = arm.fk(&q);
    let [x, y, z] = pose.position_mm();
    let [r, p, w] = pose.rpy_rad();
    let from = q.map(|v| v.to_string()).join(",");
    let args = [x, y, z, r, p, w].map(|v| format!("{v:.17}"));
    let mut cmd = vec!["ik", "--json", "--from", &from];
    cmd.extend(args.iter().map(String::as_str));
    let v = json(&rexarm(&cmd));
    let solutions = v["solutions"].as_array().unwrap();
    assert!(solutions.len() >= 2);
    let first = numbers(&solutions[0]);
    for (a, b) in first.iter().zip(q) {
        assert!(
            (a - b).abs() < 1e-9,
            "nearest solution {first:?} is not {q:?}"
        );
    }
    for s in solutions {
        let s: [f64; 6] = numbers(s).try_into().unwrap();
        let back = arm.fk(&s);
        assert!((back.translation_mm - pose.translation_mm).norm() < 1e-6);
        assert!(back.angle_to(&pose) < 1e-9);
    }
}

#[test]
fn ik_takes_a_matrix() {
    let arm = Arm::rexarm();
    let pose = arm.fk(&[-0.3, 0.2, 0.9, 0.0, 0.4, 0.1]);
    let matrix = serde_json::to_string(&pose.to_rows()).unwrap();
    let v = json(&rexarm(&["ik", "--json", "--pose", &matrix]));
    for s in v["solutions"].as_array().unwrap() {
        let s: [f64; 6] = numbers(s).try_into().unwrap();
        assert!((arm.fk(&s).translation_mm - pose.translation_mm).norm() < 1e-9);
    }
    let bad = rexarm(&["ik", "--pose", "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]"]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("bottom row"));
}

#[test]
fn unreachable_is_exit_2_with_a_one_line_reason() {
    let out = rexarm(&["ik", "600", "0", "30", "3.14159", "0", "0"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("beyond the arm's reach"), "{stderr}");
    assert!(out.stdout.is_empty());

    let out = rexarm(&["ik", "--json", "600", "0", "30", "3.14159", "0", "0"]);
    assert_eq!(out.status.code(), Some(2));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["error"].as_str().unwrap().contains("mm beyond"));
}

#[test]
fn a_bad_config_names_the_file_the_key_and_the_value() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join("config/cell.toml")).unwrap();
    let bad = text.replacen("priority = 80", "priority = 500", 1);
    assert_ne!(bad, text, "the shipped config sets realtime.priority = 80");
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, bad).unwrap();
    let path = path.to_str().unwrap();
    for args in [
        vec!["dh"],
        vec!["fk", "0", "0", "0", "0", "0", "0"],
        vec!["ik", "150", "0", "35", "3.14", "0", "0"],
    ] {
        let mut cmd = vec!["--config", path];
        cmd.extend(args);
        let out = rexarm(&cmd);
        assert_eq!(out.status.code(), Some(1));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains("bad.toml")
                && stderr.contains("realtime.priority")
                && stderr.contains("500"),
            "{stderr}"
        );
    }
    let out = rexarm(&["--config", "/nonexistent/cell.toml", "dh"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/cell.toml"));
}

#[test]
fn plan_through_the_demo_waypoints_respects_the_limits() {
    let v = json(&rexarm(&[
        "plan",
        "--waypoints",
        "config/demo_waypoints.toml",
        "--json",
        "--step-ms",
        "10",
    ]));
    let duration = v["duration_s"].as_f64().unwrap();
    assert!(duration > 1.0);
    let limits = rt_config_limits();
    let samples = v["samples"].as_array().unwrap();
    assert!(samples.len() > 100);
    for s in samples {
        for (j, speed) in numbers(&s["speed_rad_s"]).iter().enumerate() {
            assert!(
                *speed > 0.0 && *speed <= limits[j] + 1e-9,
                "joint {j} speed {speed}"
            );
        }
        for (j, qd) in numbers(&s["qd_rad_s"]).iter().enumerate() {
            assert!(
                qd.abs() <= limits[j] * (1.0 + 1e-9),
                "joint {j} velocity {qd}"
            );
        }
    }
    // The plan ends at rest, on its last knot.
    let knots = v["knots"].as_array().unwrap();
    let last = samples.last().unwrap();
    assert_eq!(
        numbers(&last["q_rad"]),
        numbers(&knots.last().unwrap()["q_rad"])
    );
    assert!(numbers(&last["qd_rad_s"]).iter().all(|v| *v == 0.0));
    // The pump turns on at the block and off on the stack.
    let pumps: Vec<bool> = knots
        .iter()
        .map(|k| k["pump_on"].as_bool().unwrap())
        .collect();
    assert!(pumps.windows(2).filter(|w| w[0] != w[1]).count() == 2);
}

fn rt_config_limits() -> [f64; 6] {
    rt_config::CellConfig::load(repo().join("config/cell.toml"))
        .unwrap()
        .speed_limits_rad_s()
}

#[test]
fn plan_names_the_waypoint_it_cannot_reach_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("w.toml");
    std::fs::write(
        &file,
        "[[waypoint]]\njoints_deg = [0, 10, 20, 0, 0, 0]\n\n[[waypoint]]\nname = \"far\"\ntop_down = { x_mm = 500.0, y_mm = 0.0, z_mm = 35.0 }\n",
    )
    .unwrap();
    let out = rexarm(&["plan", "--waypoints", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("waypoint[1] (far)") && stderr.contains("out of reach"),
        "{stderr}"
    );

    std::fs::write(&file, "[[waypoint]]\njoints_deg = [0, 10, 20, 0, 0, 0]\ntop_down = { x_mm = 150.0, y_mm = 0.0, z_mm = 35.0 }\n").unwrap();
    let out = rexarm(&["plan", "--waypoints", file.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("exactly one of"));

    let png = dir.path().join("plan.png");
    let out = rexarm(&[
        "plan",
        "--waypoints",
        "config/demo_waypoints.toml",
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
}

#[test]
fn se3_of_the_cli_matches_the_library() {
    // The CLI's rpy is the library's: R = Rz(yaw) Ry(pitch) Rx(roll).
    let v = json(&rexarm(&["fk", "--json", "0", "0", "0", "0", "0", "0"]));
    let rpy = numbers(&v["rpy_rad"]);
    let rows: [[f64; 4]; 4] = serde_json::from_value(v["pose"].clone()).unwrap();
    let pose = Se3::from_rows(&rows).unwrap();
    let again = Se3::from_position_rpy(pose.position_mm(), [rpy[0], rpy[1], rpy[2]]);
    assert!(again.angle_to(&pose) < 1e-12);
}

/// `rexarm urdf`: the config's arm as URDF on stdout (its FK is checked in
/// `libs/kinematics/tests/urdf.rs`), the servos' stall torques as efforts, `--out` writes the
/// same text, an arm calibration's errors change the origins, a bad calibration file exits 1.
#[test]
fn urdf_prints_the_arm_and_takes_a_calibration() {
    let out = rexarm(&["urdf"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.starts_with("<?xml"), "{text}");
    assert_eq!(text.matches(r#"type="revolute""#).count(), 6);
    assert_eq!(text.matches(r#"effort="2.5""#).count(), 3, "three MX-28");
    assert_eq!(text.matches(r#"effort="1.5""#).count(), 3, "three AX-12A");
    assert!(text.contains(r#"<link name="cup">"#) && text.contains(r#"<link name="world"/>"#));

    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("rexarm.urdf");
    let o = rexarm(&["urdf", "--out", file.to_str().unwrap()]);
    assert!(o.status.success());
    assert_eq!(std::fs::read_to_string(&file).unwrap(), text);

    let calib = dir.path().join("arm.toml");
    std::fs::write(
        &calib,
        "zero_offset_deg = [0.5, -0.3, 0.2, 0.0, 0.1, 0.0]\nlink_error_mm = [0.4, -0.2, 0.3, 0.1, -0.5]\n\
         transfers = 12\nrms_nominal_mm = 4.0\nrms_fitted_mm = 1.0\n",
    )
    .unwrap();
    let o = rexarm(&["urdf", "--arm-calib", calib.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_ne!(String::from_utf8(o.stdout).unwrap(), text);
    let bad = std::fs::read_to_string(&calib)
        .unwrap()
        .replace("[0.5, -0.3", "[45.0, -0.3");
    std::fs::write(&calib, bad).unwrap();
    let o = rexarm(&["urdf", "--arm-calib", calib.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("arm.toml"));
}
