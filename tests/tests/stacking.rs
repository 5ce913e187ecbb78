//! The stacking run (issue 5) on the real process set under the supervisor: the virtual cell,
//! servo_loop, camera_ingest, block_detector and task_planner, started from the release binaries
//! (see `system_tests::release_bin_dir`) as `scripts/rexarm-up` starts them.
//!
//! Each test holds the machine-wide full-set lock, so two sets never run at once. The planner's
//! account (`summary.json`) is checked against the world's truth (`sim/world_summary.json`), and
//! on failure every log's tail is printed.
//!
//! The scene seed is `REXARM_STACK_SEED` (default 1).
//! Build first: `cargo build --release --locked -p supervisor -p virtual_cell -p servo_loop
//! -p camera_ingest -p block_detector -p task_planner` (scripts/test does).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use iceoryx2::prelude::*;
use shared_types::BlockColor;
use shared_types::services::ServiceNames;
use system_tests::{SupervisedSet, pid_alive};

/// The longest a whole stacking run may take here (the planner's own budget is far below).
const RUN_TIMEOUT: Duration = Duration::from_secs(240);

/// Every colour bottom to top: the tower of task 3.
fn tower() -> Vec<String> {
    BlockColor::ALL
        .iter()
        .map(|c| c.name().to_owned())
        .collect()
}

fn seed() -> String {
    std::env::var("REXARM_STACK_SEED").unwrap_or_else(|_| "1".to_owned())
}

fn strings(v: &serde_json::Value) -> Vec<String> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|s| s.as_str().unwrap().to_owned())
        .collect()
}

/// The supervised set stacking scene `REXARM_STACK_SEED` on its own namespace (`tag`) and run
/// directory (kept until the set is dropped: bind it, and drop the set first).
fn start_stack(tag: &str) -> (ServiceNames, tempfile::TempDir, SupervisedSet) {
    let names = ServiceNames::isolated(tag).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let set = SupervisedSet::start(
        dir.path(),
        names.namespace(),
        &["--task", "stack", "--scene-seed", &seed()],
    );
    (names, dir, set)
}

/// The planner's summary says the tower is done, in order.
fn assert_summary_done(set: &SupervisedSet) {
    let s = set.json("summary.json");
    assert_eq!(s["task"], "stack", "{s}");
    assert_eq!(s["success"], true, "{s}");
    assert_eq!(strings(&s["order"]), tower(), "{s}");
    assert_eq!(s["blocks_placed"].as_u64(), Some(8), "{s}");
}

/// The world's truth: the stack holds the eight colours in order; returns the counts.
fn assert_truth_tower(set: &SupervisedSet) -> serde_json::Value {
    let w = set.json("sim/world_summary.json");
    assert_eq!(
        strings(&w["stack"]["colors"]),
        tower(),
        "truth: {}",
        w["stack"]
    );
    assert!(
        w["held"].is_null(),
        "truth: the cup still holds {}",
        w["held"]
    );
    w["counts"].clone()
}

#[test]
fn the_real_set_stacks_eight_blocks() {
    let (_names, _dir, mut set) = start_stack("stack-eight");
    let code = set.wait_exit(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "the run did not end with the task done");
    assert_summary_done(&set);
    let counts = assert_truth_tower(&set);
    assert_eq!(counts["dropped"].as_u64(), Some(0), "truth: {counts}");
    assert_eq!(counts["knocked"].as_u64(), Some(0), "truth: {counts}");
    let s = set.json("summary.json");
    assert_eq!(s["dropped"].as_u64(), Some(0), "{s}");
    eprintln!(
        "stacked in {:.1} s of planner time ({:.1} s wall for the whole run), seed {}",
        s["duration_s"].as_f64().unwrap_or(f64::NAN),
        set.elapsed_s(),
        seed()
    );
}

#[test]
fn killed_detector_and_planner_are_restarted_and_the_tower_is_finished() {
    let (names, _dir, mut set) = start_stack("stack-kill");
    // The planner logs `COLOR placed: layer N, ...` after each verified place.
    set.wait_for_child_lines("task_planner", " placed: layer", 2, RUN_TIMEOUT);
    let (_, tokens) = services_of(names.namespace());
    let detector = set.pid_of("block_detector").unwrap();
    // SAFETY: SIGKILL to a pid the supervisor started for this test's set.
    unsafe { libc::kill(detector, libc::SIGKILL) };
    set.wait_for_lines("restarting block_detector (pid", 1, Duration::from_secs(30));
    assert_ne!(set.pid_of("block_detector"), Some(detector));

    let placed = set.count_child_lines("task_planner", " placed: layer");
    set.wait_for_child_lines("task_planner", " placed: layer", placed + 1, RUN_TIMEOUT);
    let planner = set.pid_of("task_planner").unwrap();
    // SAFETY: as above.
    unsafe { libc::kill(planner, libc::SIGKILL) };
    set.wait_for_lines("restarting task_planner (pid", 1, Duration::from_secs(30));

    let code = set.wait_exit(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "the run did not end with the task done");
    let report = set.json("supervisor.json");
    let restarts = |name: &str| {
        report["processes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == name)
            .and_then(|p| p["restarts"].as_u64())
    };
    assert_eq!(restarts("block_detector"), Some(1), "{report}");
    assert_eq!(restarts("task_planner"), Some(1), "{report}");
    assert_eq!(restarts("servo_loop"), Some(0), "{report}");
    assert_summary_done(&set);
    // The tower is finished (the truth agrees); a restart mid-carry may nudge a block on its way
    // (the new planner sets the held block down where the arm is before it looks again).
    let counts = assert_truth_tower(&set);
    assert_eq!(counts["dropped"].as_u64(), Some(0), "truth: {counts}");
    assert_nothing_left(names.namespace(), &tokens);
    eprintln!("after two SIGKILLs: {counts}");
}

/// Waits until the cup has sealed on one more block (the world's `grasped` event), then until
/// the block is lifted and carried: the pick plan carries it on to above its place (the place
/// plan only lowers and releases it).
fn wait_mid_carry(set: &mut SupervisedSet) {
    const GRASPED: &str = r#""event":"grasped""#;
    let grasped = set.count_child_lines("virtual_cell", GRASPED);
    set.wait_for_child_lines("virtual_cell", GRASPED, grasped + 1, RUN_TIMEOUT);
    // The seal's dwell (motion.pump_dwell_ms, 300 ms), then the lift under way.
    std::thread::sleep(Duration::from_millis(600));
}

/// Waits for one more verified place.
fn wait_next_place(set: &mut SupervisedSet) {
    let placed = set.count_child_lines("task_planner", " placed: layer");
    set.wait_for_child_lines("task_planner", " placed: layer", placed + 1, RUN_TIMEOUT);
}

/// Four faults at their worst moments, one carry each, and the tower finished with nothing dropped:
///
/// 1. The Arduino's sketch stalls mid-carry (SIGUSR2 to the virtual cell: silent for 2 s, the
///    pump's pin as it was). The servo loop stops the arm along its path and holds it, the block
///    on the cup; the board answers again, the planner resumes the arm and finds what the cup
///    holds with the camera.
/// 2. SIGTERM to the servo loop mid-carry: it brings the plan to a smooth stop, holds, torque on
///    and the pump as it is, and exits; the supervisor restarts it.
/// 3. SIGKILL to the servo loop mid-carry: it leaves the virtual servos to their last goal; with
///    their inertia the block stays on the cup, and the Arduino keeps its pump on (the loop
///    clears HUPCL).
/// 4. SIGKILL to camera_ingest.
///
/// After 2 and 3 the restarted loop does not know the pump until the gripper driver has asked
/// the board (after its READY timeout), so the planner waits for the board's answer at the end
/// of the cut-short place and, the block being still on the cup, sets it down where the arm is
/// and goes on.
#[test]
fn gripper_stall_sigterm_and_sigkill_mid_carry_and_a_killed_camera_finish_the_tower() {
    let (names, _dir, mut set) = start_stack("stack-kill-loop");
    set.wait_for_child_lines("task_planner", " placed: layer", 2, RUN_TIMEOUT);
    let (_, tokens) = services_of(names.namespace());

    wait_mid_carry(&mut set);
    let cell = set.pid_of("virtual_cell").unwrap();
    // SAFETY: SIGUSR2 to a pid the supervisor started for this test's set.
    unsafe { libc::kill(cell, libc::SIGUSR2) };
    set.wait_for_child_lines("servo_loop", "gripper-hold", 1, Duration::from_secs(10));
    set.wait_for_child_lines(
        "task_planner",
        "the gripper answers again: resuming the arm",
        1,
        Duration::from_secs(30),
    );
    wait_next_place(&mut set);

    wait_mid_carry(&mut set);
    let servo_loop = set.pid_of("servo_loop").unwrap();
    // SAFETY: SIGTERM to a pid the supervisor started for this test's set.
    unsafe { libc::kill(servo_loop, libc::SIGTERM) };
    set.wait_for_lines("restarting servo_loop (pid", 1, Duration::from_secs(30));
    wait_next_place(&mut set);

    wait_mid_carry(&mut set);
    let servo_loop = set.pid_of("servo_loop").unwrap();
    // SAFETY: SIGKILL to a pid the supervisor started for this test's set.
    unsafe { libc::kill(servo_loop, libc::SIGKILL) };
    set.wait_for_lines("restarting servo_loop (pid", 2, Duration::from_secs(30));
    wait_next_place(&mut set);

    let camera = set.pid_of("camera_ingest").unwrap();
    // SAFETY: as above.
    unsafe { libc::kill(camera, libc::SIGKILL) };
    set.wait_for_lines("restarting camera_ingest (pid", 1, Duration::from_secs(30));

    let code = set.wait_exit(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "the run did not end with the task done");
    let loop_log = set.child_log("servo_loop");
    assert!(
        loop_log.contains("stop requested: holding the arm where it comes to rest"),
        "the SIGTERM'd servo loop did not hold the arm"
    );
    assert_summary_done(&set);
    let counts = assert_truth_tower(&set);
    assert_eq!(counts["dropped"].as_u64(), Some(0), "truth: {counts}");
    assert_nothing_left(names.namespace(), &tokens);
    eprintln!("after a gripper stall, SIGTERM and SIGKILL mid-carry and a killed camera: {counts}");
}

/// Nothing of the namespace is left once the set has ended: no service, no file of the
/// `tokens` taken while it ran (a process killed with SIGKILL leaves its files; the next node
/// created, and the supervisor at its end, clean them).
fn assert_nothing_left(namespace: &str, tokens: &[String]) {
    let (left, _) = services_of(namespace);
    assert!(left.is_empty(), "services left: {left:?}");
    let files = files_with(tokens);
    assert!(files.is_empty(), "files left: {files:?}");
}

/// The iceoryx2 services of `namespace` and the tokens their files are named by.
fn services_of(namespace: &str) -> (Vec<String>, Vec<String>) {
    let prefix = format!("{namespace}/");
    let (mut names, mut tokens) = (Vec::new(), Vec::new());
    let (config, _) = proc_shell::iceoryx2_config().unwrap();
    ipc::Service::list(config, |s| {
        let name = s.static_details.name().as_str().to_owned();
        if name.starts_with(&prefix) {
            names.push(name);
            tokens.push(s.static_details.service_hash().as_str().to_owned());
            tokens.push(s.static_details.unique_service_id().value().to_string());
        }
        CallbackProgression::Continue
    })
    .unwrap();
    (names, tokens)
}

/// Files under /dev/shm and /tmp/rexarm/iceoryx2 whose name holds one of `tokens`.
fn files_with(tokens: &[String]) -> Vec<String> {
    fn walk(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                walk(&p, out);
            }
            out.push(p);
        }
    }
    let mut files = Vec::new();
    for root in ["/dev/shm", "/tmp/rexarm/iceoryx2"] {
        walk(std::path::Path::new(root), &mut files);
    }
    files
        .into_iter()
        .map(|p| p.display().to_string())
        .filter(|p| {
            let name = p.rsplit('/').next().unwrap_or_default();
            tokens.iter().any(|t| !t.is_empty() && name.contains(t))
        })
        .collect()
}

#[test]
fn sigterm_to_the_supervisor_leaves_nothing() {
    let (names, _dir, mut set) = start_stack("stack-sigterm");
    let ns = names.namespace().to_owned();
    set.wait_for_child_lines(
        "task_planner",
        "task stack started",
        1,
        Duration::from_secs(90),
    );
    // Let the arm get going: the first plan is sent at the start.
    std::thread::sleep(Duration::from_secs(2));
    let pids = set.all_pids();
    // The cell, the loop, the camera, the detector, the operator panel and the planner.
    assert_eq!(pids.len(), 6, "{pids:?}");
    let (services, tokens) = services_of(&ns);
    assert!(
        services.len() >= 8,
        "the running set has only these services: {services:?}"
    );
    assert!(
        !files_with(&tokens).is_empty(),
        "the running set's services have no files under /dev/shm or /tmp/rexarm/iceoryx2"
    );

    set.supervisor.signal(libc::SIGTERM);
    let code = set.wait_exit(Duration::from_secs(30));
    assert_eq!(code, Some(128 + libc::SIGTERM), "exit status on SIGTERM");
    let alive: Vec<_> = pids.iter().filter(|&&p| pid_alive(p)).collect();
    assert!(
        alive.is_empty(),
        "still alive after the supervisor: {alive:?}"
    );
    assert_nothing_left(&ns, &tokens);
}

/// SIGKILL to the virtual cell after two placements: the hardware's power fails and comes back
/// with the board swept clean (the restarted cell starts its scene anew, the arm at its start).
/// The servo loop reports the bus lost and holds, reconnects to the new cell's servos, the
/// planner sees its tower gone and builds it again, and the new world's truth has the tower.
#[test]
fn a_killed_virtual_cell_comes_back_as_a_new_board_and_the_tower_is_built_on_it() {
    let (names, _dir, mut set) = start_stack("stack-kill-cell");
    set.wait_for_child_lines("task_planner", " placed: layer", 2, RUN_TIMEOUT);
    let (_, tokens) = services_of(names.namespace());
    let cell = set.pid_of("virtual_cell").unwrap();
    // SAFETY: SIGKILL to a pid the supervisor started for this test's set.
    unsafe { libc::kill(cell, libc::SIGKILL) };
    set.wait_for_lines("restarting virtual_cell (pid", 1, Duration::from_secs(30));
    let code = set.wait_exit(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "the run did not end with the task done");
    assert!(
        set.child_log("servo_loop").contains("bus-lost"),
        "the servo loop never reported the bus lost"
    );
    assert_summary_done(&set);
    // The new board's truth: its own eight grasps, the tower, nothing dropped.
    let counts = assert_truth_tower(&set);
    assert_eq!(counts["dropped"].as_u64(), Some(0), "truth: {counts}");
    assert_eq!(counts["grasped"].as_u64(), Some(8), "truth: {counts}");
    assert_nothing_left(names.namespace(), &tokens);
    eprintln!("after SIGKILL of the virtual cell: {counts}");
}
