//! The armlab events beyond the seed's (issue 17) on the real process set under the supervisor,
//! as `scripts/rexarm-up --task ...` starts it: the planner's account (`summary.json`) against
//! the world's truth (`sim/world_summary.json`).
//!
//! Build first: `cargo build --release --locked -p supervisor -p virtual_cell -p servo_loop
//! -p camera_ingest -p block_detector -p task_planner` (scripts/test does).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use shared_types::services::ServiceNames;
use system_tests::SupervisedSet;

/// The longest a whole run may take here.
const RUN_TIMEOUT: Duration = Duration::from_secs(240);

fn strings(v: &serde_json::Value) -> Vec<String> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|s| s.as_str().unwrap().to_owned())
        .collect()
}

/// The supervised set runs `task` on its twelve-block scene to the end (exit 0, the planner's
/// summary says done); returns the summary and the world's truth, nothing dropped or knocked.
fn run_event(tag: &str, task: &str) -> (serde_json::Value, serde_json::Value, f64) {
    let names = ServiceNames::isolated(tag).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut set = SupervisedSet::start(dir.path(), names.namespace(), &["--task", task]);
    let code = set.wait_exit(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "the run did not end with the task done");
    let s = set.json("summary.json");
    assert_eq!(s["task"], task, "{s}");
    assert_eq!(s["success"], true, "{s}");
    let w = set.json("sim/world_summary.json");
    assert_eq!(w["blocks"].as_array().map(Vec::len), Some(12), "truth: {w}");
    for count in ["dropped", "knocked"] {
        assert_eq!(
            w["counts"][count].as_u64(),
            Some(0),
            "truth: {}",
            w["counts"]
        );
    }
    (s, w, set.elapsed_s())
}

/// To the sky: twelve blocks on the board (the eight colours and four repeats), one tower as
/// high as the arm places (eight at the cell's stack location: the ninth is out of reach).
#[test]
fn the_real_set_builds_the_sky_tower_from_twelve_blocks() {
    let (s, w, wall_s) = run_event("events-sky", "sky");
    let order = strings(&s["order"]);
    assert_eq!(order.len(), 8, "{s}");
    assert_eq!(s["sky_limit"], "reach", "{s}");
    assert_eq!(s["reachable_layers"].as_u64(), Some(8), "{s}");
    // Any colours: the tower stands as high as the planner says it built it.
    let truth = strings(&w["stack"]["colors"]);
    assert_eq!(truth.len(), order.len(), "truth: {}", w["stack"]);
    eprintln!(
        "sky: {} blocks high in {:.1} s of planner time ({:.1} s wall)",
        order.len(),
        s["duration_s"].as_f64().unwrap_or(f64::NAN),
        wall_s
    );
}

/// Pick 'n sort: the same twelve blocks, every one to a spot of its colour's zone (`[sort]`),
/// judged on the world's truth: inside the zone's grid, on the board, flat and square.
#[test]
fn the_real_set_sorts_twelve_blocks_into_their_zones() {
    let (s, w, wall_s) = run_event("events-sort", "sort");
    let cell = rt_config::CellConfig::load(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/cell.toml"),
    )
    .unwrap();
    let sort = cell.sort();
    let blocks = w["blocks"].as_array().unwrap();
    for b in blocks {
        let color = b["color"].as_str().unwrap().to_owned();
        let warm = sort.warm_colors.contains(&color);
        let spots = sort.spots_mm(warm);
        let c = &b["centre_mm"];
        let (x, y) = (c[0].as_f64().unwrap(), c[1].as_f64().unwrap());
        let off = spots
            .iter()
            .map(|p| (x - p[0]).hypot(y - p[1]))
            .fold(f64::INFINITY, f64::min);
        assert!(
            off <= 15.0,
            "truth: {color} at ({x:.0}, {y:.0}), {off:.1} mm off its zone"
        );
        let yaw = b["yaw_deg"].as_f64().unwrap();
        let turn = ((yaw + 45.0).rem_euclid(90.0) - 45.0).abs();
        assert!(
            turn <= 5.0,
            "truth: {color} turned {turn:.1} deg off square"
        );
    }
    eprintln!(
        "sort: 12 blocks in {:.1} s of planner time ({:.1} s wall)",
        s["duration_s"].as_f64().unwrap_or(f64::NAN),
        wall_s
    );
}
