//! `rexarm eval detect` as a user runs it: JSON keys, sane metrics, the same bytes for the same
//! seed; and bad options refused with exit status 1.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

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

#[test]
fn eval_detect_json_has_the_keys_sane_metrics_and_is_deterministic() {
    let args = [
        "eval",
        "detect",
        "--scenes",
        "10",
        "--seed",
        "1",
        "--scenes-per-rig",
        "5",
        "--json",
    ];
    let first = rexarm(&args);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    // Quiet with --json: nothing but the report.
    assert!(
        first.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&first.stdout).expect("json");
    for key in [
        "precision",
        "recall",
        "color_accuracy",
        "layer_accuracy",
        "position_error_mm",
        "yaw_error_rad",
        "frames",
        "blocks",
    ] {
        assert!(v.get(key).is_some(), "no {key} in {v}");
    }
    assert_eq!(v["frames"], 10);
    assert_eq!(v["rigs"].as_array().map(Vec::len), Some(2));
    let blocks = v["blocks"].as_u64().unwrap();
    assert!(blocks >= 10, "{v}");
    for key in ["precision", "recall", "color_accuracy", "layer_accuracy"] {
        let x = v[key].as_f64().unwrap();
        // Sane: a working pipeline, not a perfect-by-construction one.
        assert!((0.9..=1.0).contains(&x), "{key} = {x}");
    }
    for key in ["position_error_mm", "yaw_error_rad"] {
        let (mean, max) = (
            v[key]["mean"].as_f64().unwrap(),
            v[key]["max"].as_f64().unwrap(),
        );
        assert!(mean > 0.0 && mean <= max, "{key}: {mean} {max}");
    }
    assert!(
        v["position_error_mm"]["max"].as_f64().unwrap() < 10.0,
        "{v}"
    );
    assert!(v["yaw_error_rad"]["max"].as_f64().unwrap() < 0.2, "{v}");
    let second = rexarm(&args);
    assert!(second.status.success());
    assert_eq!(first.stdout, second.stdout, "same seed, same bytes");
    let other = rexarm(&["eval", "detect", "--scenes", "3", "--seed", "2", "--json"]);
    assert!(other.status.success());
    assert_ne!(first.stdout, other.stdout);
}

#[test]
fn bad_options_exit_1_with_a_message() {
    let o = rexarm(&["eval", "detect", "--scenes", "0", "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("scenes = 0"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert!(v["error"].as_str().unwrap().contains("scenes"));
    let o = rexarm(&["eval", "detect", "--scenes-per-rig", "0"]);
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn eval_motion_reports_every_strategy_and_draws_the_seed_figures() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("plots");
    let out = rexarm(&[
        "eval",
        "motion",
        "--speeds",
        "2.5",
        "--json",
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let runs = v.as_array().unwrap();
    let names: Vec<&str> = runs
        .iter()
        .map(|r| r["strategy"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "linear",
            "cubic-setpoints",
            "cubic-limited",
            "cubic-lookahead",
            "cell"
        ]
    );
    for r in runs {
        assert!(r["stops"].as_u64().unwrap() >= 1, "{r}");
        assert!(r["peak_speed_mm_s"].as_f64().unwrap() > 100.0, "{r}");
    }
    for name in ["motion-path-2.5.png", "motion-speed-2.5.png"] {
        let bytes = std::fs::read(plot.join(name)).unwrap();
        assert_eq!(&bytes[..4], b"\x89PNG", "{name}");
    }
    let bad = rexarm(&["eval", "motion", "--speeds", "0"]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--speeds"));
}
