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

/// To the sky: twelve blocks on the board (the eight colours and four repeats), one tower as
/// high as the arm places (eight at the cell's stack location: the ninth is out of reach).
#[test]
fn the_real_set_builds_the_sky_tower_from_twelve_blocks() {
    let names = ServiceNames::isolated("events-sky").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut set = SupervisedSet::start(dir.path(), names.namespace(), &["--task", "sky"]);
    let code = set.wait_exit(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "the run did not end with the task done");
    let s = set.json("summary.json");
    assert_eq!(s["task"], "sky", "{s}");
    assert_eq!(s["success"], true, "{s}");
    let order = strings(&s["order"]);
    assert_eq!(order.len(), 8, "{s}");
    assert_eq!(s["sky_limit"], "reach", "{s}");
    assert_eq!(s["reachable_layers"].as_u64(), Some(8), "{s}");
    let w = set.json("sim/world_summary.json");
    assert_eq!(w["blocks"].as_array().map(Vec::len), Some(12), "truth: {w}");
    // Any colours: the tower stands as high as the planner says it built it.
    let truth = strings(&w["stack"]["colors"]);
    assert_eq!(truth.len(), order.len(), "truth: {}", w["stack"]);
    assert_eq!(
        w["counts"]["dropped"].as_u64(),
        Some(0),
        "truth: {}",
        w["counts"]
    );
    assert_eq!(
        w["counts"]["knocked"].as_u64(),
        Some(0),
        "truth: {}",
        w["counts"]
    );
    eprintln!(
        "sky: {} blocks high in {:.1} s of planner time ({:.1} s wall)",
        order.len(),
        s["duration_s"].as_f64().unwrap_or(f64::NAN),
        set.elapsed_s()
    );
}
