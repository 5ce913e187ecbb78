//! Tasks from the operator panel (issue 16) on the whole supervised set without its own planner
//! (`supervisor --no-planner`: the virtual cell, servo_loop, camera_ingest, block_detector and
//! the panel on port 0):
//!
//! - a bad start (no such task, pick-stack with one colour) is a 422 naming the field, and a
//!   pause with no task a 409; nothing starts;
//! - `POST /api/task-start` runs a task planner for pick-stack; a second start is a 409;
//! - `POST /api/task-pause` while the arm carries out a plan: the task shows `paused`, the arm
//!   holds (no plan) and stays within 0.3 deg for 1.5 s; `task-resume` goes on and the task
//!   finishes: its summary (3 placed) and log lines reach the page's telemetry;
//! - a line started and cancelled mid-motion: `cancelled`, the planner exits 3, the arm holds
//!   and nobody holds the lease;
//! - a place task ("click a block and a place"): out of reach refused (422, the IK's reason),
//!   then yellow moved to (120, 120) mm and seen there within 10 mm.
//!
//! And in a real browser (Debian's headless chromium over the DevTools protocol): two mouse
//! clicks on the RGB view, on the yellow block and then on the stack site, start a place task
//! that moves the yellow block there.
//!
//! Run `cargo build --release --workspace --bins` first (as `scripts/test` does).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::{Duration, Instant};

use system_tests::SupervisedSet;

mod common;
use common::chromium::{self, Browser};
use common::panel::request;

fn telemetry(addr: &str) -> serde_json::Value {
    request(addr, "GET", "/api/telemetry", &[], "").json()
}

fn post(addr: &str, name: &str, body: &str) -> (u16, serde_json::Value) {
    let headers = [("Content-Type", "application/json")];
    let r = request(addr, "POST", &format!("/api/{name}"), &headers, body);
    (r.status, r.json())
}

/// Polls the telemetry until `ok` holds for it; the last one.
fn wait_until(
    set: &mut SupervisedSet,
    addr: &str,
    what: &str,
    timeout: Duration,
    ok: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let start = Instant::now();
    loop {
        let t = telemetry(addr);
        if ok(&t) {
            return t;
        }
        set.check_not_stuck();
        assert!(
            start.elapsed() < timeout,
            "{what}: not within {timeout:?}; last telemetry task {} run {}\n{}",
            t["task"],
            t["run"],
            set.tails(30)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn joints(t: &serde_json::Value) -> Vec<f64> {
    t["arm"]["joints_deg"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

fn step(t: &serde_json::Value) -> &str {
    t["task"]["step"].as_str().unwrap_or("")
}

/// The supervised set of scene 2 without its planner, the panel on port 0, its first detections
/// in; the set and the panel's address.
fn start(tag: &str, dir: &std::path::Path) -> (SupervisedSet, String) {
    let names = shared_types::services::ServiceNames::isolated(tag).unwrap();
    let mut set = SupervisedSet::start(
        dir,
        names.namespace(),
        &[
            "--no-planner",
            "--panel-listen",
            "127.0.0.1:0",
            "--scene-seed",
            "2",
        ],
    );
    let ready = "ready: operator_panel on http://";
    set.wait_for_child_lines("operator_panel", ready, 1, Duration::from_secs(90));
    let log = set.child_log("operator_panel");
    let at = log.find(ready).unwrap() + ready.len();
    let addr = log[at..].split('/').next().unwrap().to_owned();
    // The detector's first picture, so the planner has blocks to see at once.
    wait_until(
        &mut set,
        &addr,
        "detections",
        Duration::from_secs(30),
        |t| t["blocks"].as_array().is_some_and(|b| !b.is_empty()) && t["arm"]["mode"] == "holding",
    );
    (set, addr)
}

/// Where the block of `color` is in the telemetry: world x, y (mm) and its RGB pixel.
fn block(t: &serde_json::Value, color: &str) -> ([f64; 2], [f64; 2]) {
    let b = t["blocks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|b| b["color"] == color)
        .unwrap_or_else(|| panic!("no {color} seen: {}", t["blocks"]));
    let f = |k: &str| b[k].as_f64().unwrap();
    ([f("x_mm"), f("y_mm")], [f("u_px"), f("v_px")])
}

#[test]
fn tasks_start_pause_resume_and_cancel_from_the_panel() {
    let dir = tempfile::tempdir().unwrap();
    let (mut set, addr) = start("panel-tasks", dir.path());

    // Bad input: refused before anything starts.
    let (code, r) = post(&addr, "task-start", r#"{"task": "dance"}"#);
    assert_eq!(code, 422, "{r}");
    assert!(
        r["error"].as_str().unwrap().contains("task_start.task"),
        "{r}"
    );
    let (code, r) = post(
        &addr,
        "task-start",
        r#"{"task": "pick-stack", "colors": ["red"]}"#,
    );
    assert_eq!(code, 422, "{r}");
    assert!(
        r["error"].as_str().unwrap().contains("task_start.colors"),
        "{r}"
    );
    let (code, r) = post(&addr, "task-pause", "");
    assert_eq!(code, 409, "{r}");
    assert!(
        r["error"].as_str().unwrap().contains("no task is running"),
        "{r}"
    );
    assert!(telemetry(&addr)["run"]["running"].is_null());

    // Start, and a second start refused.
    let body = r#"{"task": "pick-stack", "colors": ["red", "green", "blue"]}"#;
    let (code, r) = post(&addr, "task-start", body);
    assert_eq!(code, 200, "{r}");
    assert!(
        r["message"]
            .as_str()
            .unwrap()
            .contains("pick-stack started"),
        "{r}"
    );
    let (code, r) = post(&addr, "task-start", body);
    assert_eq!(code, 409, "{r}");

    // Pause while the arm follows one of the planner's plans.
    wait_until(
        &mut set,
        &addr,
        "a plan followed",
        Duration::from_secs(60),
        |t| t["arm"]["mode"] == "following" && t["task"]["task"] == "pick-stack",
    );
    let (code, r) = post(&addr, "task-pause", "");
    assert_eq!(code, 200, "{r}");
    assert!(r["message"].as_str().unwrap().contains("paused"), "{r}");
    let held = wait_until(
        &mut set,
        &addr,
        "the arm held",
        Duration::from_secs(2),
        |t| t["arm"]["mode"] == "holding" && step(t) == "paused",
    );
    std::thread::sleep(Duration::from_millis(300));
    let q0 = joints(&telemetry(&addr));
    std::thread::sleep(Duration::from_millis(1500));
    let t = telemetry(&addr);
    let moved = joints(&t)
        .iter()
        .zip(&q0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(moved < 0.3, "the paused arm moved {moved:.2} deg");
    assert_eq!(step(&t), "paused", "{}", t["task"]);
    assert!(
        t["task"]["message"]
            .as_str()
            .unwrap()
            .contains("paused by operator_panel"),
        "{}",
        t["task"]
    );
    assert_eq!(
        held["status"]["lease"]["holder_name"], "task_planner",
        "{}",
        held["status"]
    );

    // Resume: the task goes on to its end.
    let (code, r) = post(&addr, "task-resume", "");
    assert_eq!(code, 200, "{r}");
    let done = wait_until(
        &mut set,
        &addr,
        "pick-stack done",
        Duration::from_secs(180),
        |t| t["run"]["last"]["task"] == "pick-stack",
    );
    let last = &done["run"]["last"];
    assert_eq!(last["outcome"], "done", "{last}\n{}", set.tails(40));
    assert_eq!(last["exit_code"], 0, "{last}");
    assert_eq!(last["summary"]["blocks_placed"], 3, "{last}");
    let log: Vec<String> = done["run"]["log"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["text"].as_str().unwrap().to_owned())
        .collect();
    let all = log.join("\n");
    assert!(all.contains("paused by operator_panel"), "{all}");
    assert!(all.contains("resumed by operator_panel"), "{all}");
    assert!(all.contains("pick-stack ended: done"), "{all}");

    // Cancel a line mid-motion.
    let (code, r) = post(&addr, "task-start", r#"{"task": "line"}"#);
    assert_eq!(code, 200, "{r}");
    wait_until(
        &mut set,
        &addr,
        "a line plan followed",
        Duration::from_secs(60),
        |t| t["arm"]["mode"] == "following" && t["task"]["task"] == "line",
    );
    let (code, r) = post(&addr, "task-cancel", "");
    assert_eq!(code, 200, "{r}");
    assert!(r["message"].as_str().unwrap().contains("cancelled"), "{r}");
    let t = wait_until(
        &mut set,
        &addr,
        "the line ended",
        Duration::from_secs(10),
        |t| t["run"]["last"]["task"] == "line" && t["arm"]["mode"] == "holding",
    );
    assert_eq!(t["run"]["last"]["exit_code"], 3, "{}", t["run"]["last"]);
    assert_eq!(step(&t), "cancelled", "{}", t["task"]);
    wait_until(
        &mut set,
        &addr,
        "the lease given back",
        Duration::from_secs(5),
        |t| t["status"]["lease"]["holder_id"] == 0,
    );
    let (code, r) = post(&addr, "task-cancel", "");
    assert_eq!(code, 409, "{r}");

    // "Click a block and a place": a place task, refused out of reach before anything starts.
    let far = r#"{"task": "place", "colors": ["yellow"], "to_mm": [700, 0]}"#;
    let (code, r) = post(&addr, "task-start", far);
    assert_eq!(code, 422, "{r}");
    assert!(r["error"].as_str().unwrap().contains("out of reach"), "{r}");
    let near = r#"{"task": "place", "colors": ["yellow"], "to_mm": [120, 120]}"#;
    let (code, r) = post(&addr, "task-start", near);
    assert_eq!(code, 200, "{r}");
    let done = wait_until(
        &mut set,
        &addr,
        "the place done",
        Duration::from_secs(120),
        |t| t["run"]["last"]["task"] == "place",
    );
    let last = &done["run"]["last"];
    assert_eq!(last["outcome"], "done", "{last}\n{}", set.tails(40));
    assert_eq!(last["summary"]["blocks_placed"], 1, "{last}");
    let ([x, y], _) = block(&done, "yellow");
    assert!(
        (x - 120.0).hypot(y - 120.0) < 10.0,
        "yellow seen at ({x:.1}, {y:.1})"
    );
    drop(set);
}

/// Clicks the page at RGB pixel (u, v) of the camera view, as a mouse does.
fn click_rgb(browser: &mut Browser, [u, v]: [f64; 2]) {
    let at = browser.eval(&format!(
        r#"(() => {{ const o = document.getElementById("overlay");
          o.scrollIntoView({{block: "center"}});
          const r = o.getBoundingClientRect();
          return [r.left + {u} / 640 * r.width, r.top + {v} / 480 * r.height]; }})()"#
    ));
    let (x, y) = (at[0].as_f64().unwrap(), at[1].as_f64().unwrap());
    for kind in ["mousePressed", "mouseReleased"] {
        browser.call(
            "Input.dispatchMouseEvent",
            serde_json::json!({"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1}),
        );
    }
}

#[test]
fn a_click_on_a_block_and_one_on_the_board_move_it_there_in_a_browser() {
    chromium::executable();
    let dir = tempfile::tempdir().unwrap();
    let (mut set, addr) = start("panel-click", dir.path());
    let info = request(&addr, "GET", "/api/info", &[], "").json();
    let xy = |v: &serde_json::Value| [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()];
    let (site_px, site_mm) = (xy(&info["stack_site_px"]), xy(&info["stack_site_mm"]));
    let mut browser = Browser::launch(dir.path(), 1280, 900);
    browser.open(&format!("http://{addr}/"));
    let probe = r##"(() => { const $ = (id) => document.getElementById(id);
      if (!$("pick-hint") || typeof last === "undefined" || !last) return null;
      return { hint: $("pick-hint").textContent, blocks: last.blocks.length,
        log: [...document.querySelectorAll("#log li")].map((li) => li.textContent) }; })()"##;
    browser.wait_for(probe, Duration::from_secs(15), |p| {
        p["blocks"].as_u64().is_some_and(|n| n > 0)
    });
    let (_, yellow_px) = block(&telemetry(&addr), "yellow");
    click_rgb(&mut browser, yellow_px);
    browser.wait_for(probe, Duration::from_secs(5), |p| {
        p["hint"]
            .as_str()
            .is_some_and(|h| h.starts_with("yellow chosen"))
    });
    click_rgb(&mut browser, site_px);
    let page = browser.wait_for(probe, Duration::from_secs(10), |p| {
        p["log"].as_array().is_some_and(|l| {
            l.iter()
                .any(|e| e.as_str().unwrap().contains("task-start: place started"))
        })
    });
    println!("the page after the clicks: {page:#}");
    let done = wait_until(
        &mut set,
        &addr,
        "the place done",
        Duration::from_secs(120),
        |t| t["run"]["last"]["task"] == "place",
    );
    let last = &done["run"]["last"];
    assert_eq!(last["outcome"], "done", "{last}\n{}", set.tails(40));
    let ([x, y], _) = block(&done, "yellow");
    let off = (x - site_mm[0]).hypot(y - site_mm[1]);
    assert!(
        off < 10.0,
        "yellow seen at ({x:.1}, {y:.1}), {off:.1} mm from the site"
    );
    // The page as the operator saw it, for the README (`REXARM_PAGE_SCREENSHOT=FILE`).
    if let Some(keep) = std::env::var_os("REXARM_PAGE_SCREENSHOT") {
        browser.eval("window.scrollTo(0, 0)");
        std::fs::write(keep, browser.screenshot_png()).unwrap();
    }
    drop(browser);
    drop(set);
}
