//! The full set on the fleet: the supervisor runs a stack with `--gateway` (cell id S),
//! `--foxglove` and its operator panel listing the fleet (`--fleet-connect`), beside the real
//! `cell_router` (TLS, user/password, roles) with a throwaway CA made at test time.
//!
//! `the_supervisor_starts_the_gateway_and_task_commands_reach_the_planner_through_a_router_restart`:
//! `rexarm watch` gets the arm, the camera, the detections and the task from the set's live
//! Foxglove server; the panel's `/api/fleet` lists S alive with its stack; the router
//! SIGKILLed mid-stack: the panel shows it lost and the planner places its next block; the
//! router back: the gateway and the panel reconnect; a pause from the panel reaches the planner,
//! a resume and a cancel over zenoh are answered, and the cancelled task ends the run (exit 3).
//!
//! Build first: `cargo build --release --workspace --bins`, then
//! `cargo test --release -p system_tests --test fleet_set`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "common/fleet.rs"]
mod support;

use std::time::{Duration, Instant};

use serde_json::Value;
use shared_types::services::ServiceNames;
use support::{Sub, free_port, make_pki, ops, p, panel, start_router};
use system_tests::SupervisedSet;
use zenoh::{Session, Wait};

/// The newest `task/status` of cell `S` on zenoh, waiting until `test` passes.
fn until_task(
    sub: &Sub,
    set: &mut SupervisedSet,
    what: &str,
    test: impl Fn(&Value) -> bool,
) -> Value {
    let start = Instant::now();
    loop {
        set.check_not_stuck();
        assert!(
            start.elapsed() < Duration::from_secs(90) && set.supervisor.try_exit().is_none(),
            "no task/status {what} over zenoh\n{}\n{}",
            set.tails(30),
            set.child_log("cell_gateway")
        );
        if let Ok(Some(s)) = sub.recv_timeout(Duration::from_millis(50)) {
            let v: Value = serde_json::from_slice(&s.payload().to_bytes()).unwrap();
            if test(&v) {
                return v;
            }
        }
    }
}

/// One query, its one reply.
fn ask_one(session: &Session, key: &str) -> (bool, Value) {
    let replies = session
        .get(key)
        .timeout(Duration::from_secs(8))
        .wait()
        .unwrap();
    let r = replies.recv().unwrap();
    match r.result() {
        Ok(s) => (
            true,
            serde_json::from_slice(&s.payload().to_bytes()).unwrap(),
        ),
        Err(e) => (
            false,
            serde_json::from_slice(&e.payload().to_bytes()).unwrap(),
        ),
    }
}

/// The panel's `/api/fleet` until `test` passes on it.
fn until_fleet(addr: &str, set: &mut SupervisedSet, test: impl Fn(&Value) -> bool) -> Value {
    let start = Instant::now();
    loop {
        set.check_not_stuck();
        let (status, v) = panel(addr, "GET", "/api/fleet");
        if status == 200 && test(&v) {
            return v;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the panel's fleet view never showed it: {status} {v}\n{}",
            set.child_log("operator_panel")
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn the_supervisor_starts_the_gateway_and_task_commands_reach_the_planner_through_a_router_restart()
{
    let pki = make_pki();
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let mut router = start_router(&pki, &endpoint, "router.log");
    let dir = tempfile::tempdir().unwrap();
    let names = ServiceNames::isolated("fleet-set").unwrap();
    let auth = pki.dir.path().join("s.txt");
    // The set's own operator panel lists the fleet through the same router.
    let panel_fleet = format!(
        "operator_panel=--fleet-connect {endpoint} --fleet-ca {} --fleet-auth {}",
        p(&pki.ca),
        p(&pki.dir.path().join("ops.txt"))
    );
    let mut set = SupervisedSet::start(
        dir.path(),
        names.namespace(),
        &[
            "--task",
            "stack",
            "--scene-seed",
            "1",
            "--panel-listen",
            "127.0.0.1:0",
            "--foxglove",
            "127.0.0.1:0",
            "--extra",
            &panel_fleet,
            "--gateway",
            "--gateway-cell-id",
            "S",
            "--gateway-connect",
            &endpoint,
            "--gateway-auth",
            p(&auth),
            "--gateway-ca",
            p(&pki.ca),
        ],
    );
    let session = ops(&endpoint, &pki);
    let sub = session
        .declare_subscriber("rexarm/S/task/status")
        .wait()
        .unwrap();
    let running = |v: &Value| {
        v["task"] == "stack"
            && !["idle", "done", "failed", "cancelled", "paused"]
                .contains(&v["step"].as_str().unwrap_or(""))
    };
    until_task(&sub, &mut set, "of a running stack", running);
    // The panel: the cell on the list, alive, with its task; a pause sent from the page.
    set.wait_for_child_lines(
        "operator_panel",
        "ready: operator_panel on http://",
        1,
        Duration::from_secs(30),
    );
    let log = set.child_log("operator_panel");
    let at = log.find("http://").unwrap() + "http://".len();
    let addr = log[at..].split('/').next().unwrap().to_owned();
    let fleet = until_fleet(&addr, &mut set, |v| {
        v["connected"] == true
            && v["cells"].as_array().is_some_and(|c| {
                c.iter()
                    .any(|c| c["cell"] == "S" && c["alive"] == true && c["task"] == "stack")
            })
    });
    assert_eq!(fleet["cells"].as_array().unwrap().len(), 1, "{fleet}");
    // The set's live Foxglove server: a client (`rexarm watch`) gets the arm, the camera and
    // the detections.
    set.wait_for_child_lines("foxglove", "ready:", 1, Duration::from_secs(30));
    let flog = set.child_log("foxglove");
    let url = flog[flog.find("ws://").unwrap()..]
        .split_whitespace()
        .next()
        .unwrap()
        .to_owned();
    let out = system_tests::run("rexarm", &["watch", &url, "--seconds", "2", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let watched = system_tests::json(&out);
    for topic in [
        "/arm/state",
        "/tf",
        "/camera/rgb",
        "/vision/blocks",
        "/task/status",
    ] {
        let c = watched["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["topic"] == topic)
            .unwrap_or_else(|| panic!("{topic} not advertised: {watched}"));
        assert!(
            c["messages"].as_u64().unwrap() > 0,
            "nothing on {topic}: {watched}"
        );
    }
    // The router killed mid-task: the planner carries on (a block placed with no router), the
    // panel shows the router lost; back on the same port, the gateway and the panel reconnect.
    let placed = set.count_child_lines("task_planner", " placed: layer");
    router.signal(libc::SIGKILL);
    router.stop();
    drop(sub);
    drop(session);
    until_fleet(&addr, &mut set, |v| v["connected"] == false);
    set.wait_for_child_lines(
        "task_planner",
        " placed: layer",
        placed + 1,
        Duration::from_secs(90),
    );
    let mut router = start_router(&pki, &endpoint, "router2.log");
    let session = ops(&endpoint, &pki);
    let sub = session
        .declare_subscriber("rexarm/S/task/status")
        .wait()
        .unwrap();
    until_fleet(&addr, &mut set, |v| {
        v["connected"] == true && v["cells"][0]["alive"] == true && v["cells"][0]["fresh"] == true
    });
    // The gateway's queryable is declared again on the new router a moment after its data
    // flows: wait until a query reaches it (an unknown command, answered with an error).
    let start = Instant::now();
    loop {
        let replies = session
            .get("rexarm/S/cmd/jog")
            .timeout(Duration::from_secs(1))
            .wait()
            .unwrap();
        if replies.recv().is_ok() {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(15),
            "the gateway's queryable never came back\n{}",
            set.child_log("cell_gateway")
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let (status, v) = panel(&addr, "POST", "/api/fleet/S/dance");
    assert_eq!(status, 422, "{v}");
    let (status, v) = panel(&addr, "POST", "/api/fleet/S/task/pause");
    assert!(
        status == 200 && v["ok"] == true && v["message"].as_str().unwrap().contains("paused"),
        "{status} {v}"
    );
    until_task(&sub, &mut set, "paused", |v| v["step"] == "paused");
    until_fleet(&addr, &mut set, |v| v["cells"][0]["step"] == "paused");
    let (ok, v) = ask_one(&session, "rexarm/S/cmd/task/resume");
    assert!(ok, "{v}");
    let (ok, v) = ask_one(&session, "rexarm/S/cmd/task/cancel");
    assert!(
        ok && v["message"].as_str().unwrap().contains("cancelled"),
        "{v}"
    );
    // The cancelled task ends the run with the planner's "failed" status.
    assert_eq!(
        set.wait_exit(Duration::from_secs(30)),
        Some(3),
        "{}",
        set.tails(20)
    );
    assert!(
        set.child_log("cell_gateway")
            .contains("command from the fleet sent")
    );
    router.stop();
}
