//! `rexarm eval stack` as a user runs it: the lockstep harness's mechanics end to end (frames
//! rendered only while the planner waits, plans taken by the servo core, blocks moved in the
//! world), the JSON's keys, the same bytes for the same seed whatever the thread count; and bad
//! options refused with exit status 1.
//!
//! The planner's success is not asserted (it is what the evaluation measures); the full
//! evaluation is `cargo test -p rexarm --release --test eval_stack_cli -- --ignored`.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn rexarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rexarm"))
        .current_dir(workspace())
        .args(args)
        .output()
        .expect("run rexarm")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn lockstep_scenes_run_end_to_end_deterministically_on_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.json");
    let b = dir.path().join("b.json");
    // Two short scenes (10 s of simulated time each: the first pick and place happen), on the
    // default hidden arm: the lab's calibration routine runs first, and is deterministic too.
    let common = [
        "eval",
        "stack",
        "--scenes",
        "2",
        "--seed",
        "3",
        "--timeout-s",
        "10",
    ];
    let mut one = common.to_vec();
    one.extend(["--threads", "1", "--out", a.to_str().unwrap()]);
    let o = rexarm(&one);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(out.contains("| scenes | successes |"), "{out}");
    assert!(err.is_empty(), "no progress bar off a terminal: {err}");
    let mut two = common.to_vec();
    two.extend(["--threads", "2", "--json", "--out", b.to_str().unwrap()]);
    let o = rexarm(&two);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(err.is_empty(), "--json is quiet: {err}");
    let file_a = std::fs::read(&a).unwrap();
    let file_b = std::fs::read(&b).unwrap();
    assert_eq!(file_a, file_b, "the same seed on 1 and 2 threads");

    let v: Value = serde_json::from_str(out.trim()).unwrap();
    for key in [
        "scenes",
        "successes",
        "median_duration_s",
        "p90_duration_s",
        "dropped_blocks",
        "knocked_blocks",
        "crashes",
        "overloads",
        "max_misalignment_mm",
        "max_tilt_deg",
        "tracking_error_rad",
        "bound_ratio",
        "realtime_factor",
        "task",
        "seed",
        "per_scene",
    ] {
        assert!(v.get(key).is_some(), "stdout JSON lacks {key}: {v}");
    }
    assert!(v["realtime_factor"].as_f64().unwrap() > 0.0);
    assert_eq!(v["scenes"], 2);
    assert_eq!(v["arm"]["exact"], false, "the hidden arm is the default");
    assert_eq!(v["arm"]["calibrated"], true, "{}", v["arm"]);
    for key in [
        "accepted",
        "rms_holdout_mm",
        "rms_true_mm",
        "cup_miss_fitted_mm",
    ] {
        assert!(!v["arm"][key].is_null(), "arm lacks {key}: {}", v["arm"]);
    }
    assert!(v.get("nudged_blocks").is_some());
    assert_eq!(v["task"], "stack");
    let file: Value = serde_json::from_slice(&file_a).unwrap();
    assert!(
        file.get("realtime_factor").is_none(),
        "wall time is not in --out"
    );
    assert!(file.get("wall_s").is_none());
    assert_eq!(file["per_scene"], v["per_scene"]);

    for s in v["per_scene"].as_array().unwrap() {
        let n = |k: &str| s[k].as_u64().unwrap_or_else(|| panic!("{k}: {s}"));
        assert!(s["seed"].as_u64().unwrap() >= 3000, "{s}");
        assert!(s.get("pre_stacked").is_some() && s.get("reason").is_some());
        // Frames only while the planner waits: far fewer than the camera's 30 Hz ticks.
        assert!(n("frames") > 0, "{s}");
        assert!(n("camera_ticks") >= 9 * 30, "{s}");
        assert!(n("frames") * 4 < n("camera_ticks"), "{s}");
        assert!(n("detections") > 0 && n("detections") <= n("frames"), "{s}");
        // The servo core took every plan the planner sent, and the world moved blocks.
        assert!(n("plans_sent") >= 2, "{s}");
        assert_eq!(n("plans_accepted"), n("plans_sent"), "{s}");
        assert_eq!(n("plans_rejected"), 0, "{s}");
        assert!(n("grasped") >= 1, "{s}");
        assert!(n("blocks_moved") >= 1, "{s}");
        assert!(s["max_tracking_mm"].as_f64().unwrap() > 0.0, "{s}");
        // The servos lag the plans a little, never by a radian; the arm never crashed.
        let t = &s["tracking_error_rad"];
        let (p50, p99, max) = (
            t["p50"].as_f64().unwrap(),
            t["p99"].as_f64().unwrap(),
            t["max"].as_f64().unwrap(),
        );
        assert!(0.0 < p50 && p50 <= p99 && p99 <= max && max < 1.0, "{s}");
        assert_eq!(n("crashes"), 0, "{s}");
        assert_eq!(n("overloads"), 0, "{s}");
        assert!(s["max_tilt_deg"].as_f64().is_some(), "{s}");
        assert!(
            s["max_misalignment_mm"].as_f64().is_some(),
            "a stack task: {s}"
        );
        let sim = s["simulated_s"].as_f64().unwrap();
        assert!((10.0..=12.0).contains(&sim), "timeout plus aftermath: {s}");
        // The scene's lower bound: more than the eight transfers' dwells (0.8 s each), and the
        // same as `rexarm bound stack` gives for that scene; no ratio for a scene that failed.
        let bound_s = s["bound_s"]
            .as_f64()
            .unwrap_or_else(|| panic!("bound_s: {s}"));
        assert!(bound_s > 6.4 && bound_s < 60.0, "{s}");
        assert!(s["bound_ratio"].is_null(), "timed out: {s}");
        let seed = s["seed"].as_u64().unwrap().to_string();
        let mut args = vec!["bound", "stack", "--scene-seed", &seed, "--json"];
        if s["pre_stacked"] == true {
            args.push("--pre-stacked");
        }
        let o = rexarm(&args);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}\n{err}");
        let b: Value = serde_json::from_str(out.trim()).unwrap();
        assert_eq!(b["bound_s"].as_f64(), Some(bound_s), "{b} vs {s}");
        assert_eq!(b["transfers"], 8);
        let parts = b["moving_s"].as_f64().unwrap() + b["dwell_s"].as_f64().unwrap();
        assert!((parts - bound_s).abs() < 1e-9, "{b}");
    }
}

#[test]
fn bad_options_exit_1_naming_the_option() {
    let cases: [(&[&str], &str); 6] = [
        (&["--scenes", "0"], "--scenes"),
        (&["--pre-stacked-fraction", "1.5"], "--pre-stacked-fraction"),
        (&["--threads", "0"], "--threads"),
        (&["--timeout-s", "0.5"], "--timeout-s"),
        (&["--colors", "red,blue,green"], "only the pick-stack task"),
        (
            &["--task", "pick-stack", "--colors", "red,red,blue"],
            "three different colours",
        ),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["eval", "stack", "--json"];
        args.extend_from_slice(extra);
        let o = rexarm(&args);
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {out}\n{err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
        let v: Value = serde_json::from_str(out.trim()).unwrap();
        assert!(v["error"].as_str().unwrap().contains(needle), "{v}");
    }
    let o = rexarm(&[
        "eval",
        "stack",
        "--task",
        "pick-stack",
        "--colors",
        "red,teal,blue",
    ]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        err.contains("teal") && err.contains("not a colour"),
        "{err}"
    );
    let o = rexarm(&["eval", "stack", "--task", "towers"]);
    let (_, err) = text(&o);
    assert!(!o.status.success(), "an unknown task is refused");
    assert!(err.contains("towers"), "{err}");
}

#[test]
fn the_sky_reports_its_towers_height_and_limit() {
    // One scene of twelve blocks on the exact arm (no calibration routine: quick).
    let o = rexarm(&[
        "eval",
        "stack",
        "--task",
        "sky",
        "--scenes",
        "1",
        "--seed",
        "21",
        "--exact-arm",
        "--json",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    let v: Value = serde_json::from_str(&out).expect("JSON");
    assert_eq!(v["extra_blocks"], 4, "{v}");
    let scene = &v["per_scene"][0];
    let height = scene["tower_height"].as_u64().expect("a height");
    // The arm places no higher than layer 8 at the stack location.
    assert!((1..=8).contains(&height), "{scene}");
    let limit = scene["sky_limit"].as_str().expect("a limit");
    assert!(
        ["reach", "blocks", "stability", "time", "failed"].contains(&limit),
        "{scene}"
    );
    assert_eq!(
        scene["stack"].as_array().map(Vec::len),
        Some(height as usize)
    );
    let totals = &v["tower_height"];
    assert_eq!(totals["max"].as_u64(), Some(height), "{totals}");
}

#[test]
#[ignore = "the evaluation: 10 scenes of each task in lockstep; prints the figures"]
fn evaluation_of_every_task() {
    for task in ["stack", "line", "pick-stack", "sky"] {
        let o = rexarm(&[
            "eval",
            "stack",
            "--task",
            task,
            "--scenes",
            "10",
            "--seed",
            "1",
            "--verbose",
        ]);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}\n{err}");
        println!("{task}:\n{out}");
    }
}

#[test]
fn calibrate_arm_finds_the_virtual_cells_hidden_arm_for_the_planner() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("arm.toml");
    let o = rexarm(&[
        "calibrate",
        "arm",
        "--seed",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{stdout}\n{err}");
    let v: Value = serde_json::from_str(&stdout).expect("JSON");
    assert!(v["transfers"].as_u64().unwrap() >= 10, "{v}");
    let (nominal, fitted) = (
        v["rms_nominal_mm"].as_f64().unwrap(),
        v["rms_fitted_mm"].as_f64().unwrap(),
    );
    assert!(fitted < nominal, "{v}");
    // The file is the planner's, and the arm it describes is nearer the hidden one.
    let file = task_planner::ArmCalibrationFile::load(&out).expect("the planner loads it");
    let cell = rt_config::CellConfig::load(workspace().join("config/cell.toml")).unwrap();
    let truth = world::true_arm(cell.arm(), Some(2)).unwrap();
    let model = file.errors().apply(cell.arm()).unwrap();
    let size = cell.blocks().size_mm;
    let before = rexarm::eval::stack::arm::cup_miss_mm(cell.arm(), &truth, size);
    let after = rexarm::eval::stack::arm::cup_miss_mm(&model, &truth, size);
    assert!(
        after < 0.7 * before,
        "cup miss {after:.1} mm, nominal {before:.1} mm"
    );
}

/// `rexarm bound stack`: the text names the bound and its parts, the line's bound is its own,
/// and a bad option exits 1 naming it.
#[test]
fn bound_stack_prints_the_scenes_lower_bound() {
    let o = rexarm(&["bound", "stack", "--scene-seed", "3000"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(
        out.contains("scene 3000: no planner can stack the blocks in under")
            && out.contains("8 transfers"),
        "{out}"
    );
    let json = |args: &[&str]| -> Value {
        let o = rexarm(args);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}\n{err}");
        serde_json::from_str(out.trim()).unwrap()
    };
    let stack = json(&["bound", "stack", "--scene-seed", "3000", "--json"]);
    let line = json(&[
        "bound",
        "stack",
        "--scene-seed",
        "3000",
        "--task",
        "line",
        "--json",
    ]);
    assert_eq!(line["task"], "line");
    assert_ne!(stack["bound_s"], line["bound_s"], "{stack} {line}");
    let three = json(&[
        "bound",
        "stack",
        "--scene-seed",
        "3000",
        "--task",
        "pick-stack",
        "--json",
    ]);
    assert_eq!(three["transfers"], 3);
    assert!(three["bound_s"].as_f64() < stack["bound_s"].as_f64());
    let o = rexarm(&[
        "bound",
        "stack",
        "--scene-seed",
        "3000",
        "--colors",
        "red,red,blue",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).1.contains("--colors"), "{:?}", text(&o));
}
