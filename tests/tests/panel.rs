//! The operator panel's HTTP API on a running set (issue 16): the virtual cell, the servo loop,
//! camera_ingest and `operator_panel --listen 127.0.0.1:0`, on their own namespace.
//!
//! - telemetry events arrive at their rate (`[panel] telemetry_hz`, 20);
//! - bad input (malformed JSON, an out-of-range jog, a jog with motion off) gets a 4xx naming
//!   what is wrong, and the arm does not move; a command from another site's page (its
//!   `Origin`) or under a rebound name (its `Host`) gets 403;
//! - a jog POST moves the virtual arm; a stop POST brings it to hold: measured from the POST to
//!   the first `arm/state` in mode `holding` with no plan (the servo loop's own word);
//! - two poses taught, the table played back through them (teach and repeat);
//! - an e-stop, and the way back (torque on holding the pose); snapshot and MJPEG;
//! - bound off loopback, the panel refuses to start without a token, and with one refuses every
//!   request without it (401).
//!
//! Run `cargo build --release --workspace --bins` first (as `scripts/test` does).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use rt_config::timer::monotonic_ns;
use shared_types::services::{self, ServiceNames};
use shared_types::{ArmMode, ArmStateV1};
use system_tests::{Proc, binary, keep_all_subscriber, repo_root};

mod common;
use common::panel::{Reply, panel_addr, parse_reply, request, start_set};

const TOKEN: &str = "panel-test-token-0123456789";

/// Reads a streaming GET for `duration`; the head and the decoded body so far.
fn stream_for(addr: &str, path: &str, duration: Duration) -> Reply {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut raw = Vec::new();
    let start = Instant::now();
    let mut buf = [0u8; 65536];
    while start.elapsed() < duration {
        match s.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => raw.extend_from_slice(&buf[..n]),
            Err(_) => {}
        }
    }
    parse_reply(&raw)
}

/// How a refusal's message must read.
enum Says<'a> {
    Starts(&'a str),
    Contains(&'a str),
}
use Says::{Contains, Starts};

/// `r` is a refusal with `status` whose `error` reads as `says`.
fn refused(r: &Reply, status: u16, says: Says<'_>) {
    assert_eq!(r.status, status, "{}", r.text());
    let v = r.json();
    let error = v["error"].as_str().unwrap_or_default();
    let ok = match says {
        Starts(p) => error.starts_with(p),
        Contains(p) => error.contains(p),
    };
    assert!(ok, "{error}");
}

fn post(addr: &str, name: &str, body: &str) -> Reply {
    request(addr, "POST", &format!("/api/{name}"), &[], body)
}

fn telemetry(addr: &str) -> serde_json::Value {
    request(addr, "GET", "/api/telemetry", &[], "").json()
}

struct Watch {
    state: Subscriber<ipc::Service, ArmStateV1, ()>,
    last: Option<ArmStateV1>,
    _node: Node<ipc::Service>,
}

impl Watch {
    fn new(names: &ServiceNames) -> Self {
        let node = proc_shell::node().unwrap();
        let state = keep_all_subscriber(&node, names.arm_state(), services::ARM_STATE_QOS);
        Self {
            state,
            last: None,
            _node: node,
        }
    }
    /// The first state from now on that passes `test`, within `timeout`.
    fn until(
        &mut self,
        timeout: Duration,
        mut test: impl FnMut(&ArmStateV1) -> bool,
    ) -> ArmStateV1 {
        let start = Instant::now();
        while start.elapsed() < timeout {
            while let Some(s) = self.state.receive().unwrap() {
                let s = *s.payload();
                self.last = Some(s);
                if test(&s) {
                    return s;
                }
            }
            std::thread::sleep(Duration::from_micros(500));
        }
        panic!("no such arm/state within {timeout:?}; last {:?}", self.last);
    }
    fn drain(&mut self) {
        while let Some(s) = self.state.receive().unwrap() {
            self.last = Some(*s.payload());
        }
    }
}

fn cpu_ticks(pid: libc::pid_t) -> u64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    let fields: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap()
        .split_whitespace()
        .collect();
    fields[11].parse::<u64>().unwrap() + fields[12].parse::<u64>().unwrap()
}

#[test]
fn the_panel_streams_moves_and_stops_the_arm() {
    let set = start_set("panel");
    let dir = tempfile::tempdir().unwrap();
    let mut panel = Proc::spawn(
        "operator_panel",
        &[
            "--config",
            &set.config,
            "--namespace",
            set.names.namespace(),
            "--listen",
            "127.0.0.1:0",
        ],
        dir.path().join("operator_panel.log"),
    );
    let addr = panel_addr(&mut panel);
    let mut watch = Watch::new(&set.names);
    watch.until(Duration::from_secs(10), |s| {
        s.mode == ArmMode::Holding.code()
    });

    // The page and its info.
    let page = request(&addr, "GET", "/", &[], "");
    assert_eq!(page.status, 200);
    assert!(page.text().contains("E-STOP"), "{}", page.text());
    let info = request(&addr, "GET", "/api/info", &[], "").json();
    assert_eq!(info["token_required"], false);

    // Events at their rate, each with the arm in it.
    let span = Duration::from_secs(2);
    let sse = stream_for(&addr, "/api/events", span);
    assert_eq!(sse.status, 200, "{}", sse.head);
    assert!(sse.head.contains("text/event-stream"), "{}", sse.head);
    let text = sse.text();
    let events: Vec<serde_json::Value> = text
        .split("\n\n")
        .filter(|e| e.contains("event: telemetry"))
        .filter_map(|e| e.lines().find_map(|l| l.strip_prefix("data: ")))
        .map(|d| serde_json::from_str(d).unwrap())
        .collect();
    let rate_hz = events.len() as f64 / span.as_secs_f64();
    println!("SSE: {} events in {span:?}: {rate_hz:.1} Hz", events.len());
    assert!((10.0..=30.0).contains(&rate_hz), "{rate_hz} Hz");
    let seqs: Vec<u64> = events.iter().map(|e| e["seq"].as_u64().unwrap()).collect();
    assert!(seqs.windows(2).all(|w| w[1] > w[0]), "{seqs:?}");
    let last = events.last().unwrap();
    assert_eq!(last["arm"]["mode"], "holding", "{last}");
    assert_eq!(last["arm"]["joints_deg"].as_array().unwrap().len(), 6);

    // Bad input: 4xx naming what is wrong, nothing moves.
    let before = telemetry(&addr);
    let accepted_before = before["status"]["accepted_plans"].as_u64().unwrap();
    refused(
        &post(&addr, "jog", "{\"joint\": 0,"),
        400,
        Starts("/api/jog: malformed JSON body"),
    );
    refused(
        &post(&addr, "jog", r#"{"joint": 0, "delta_deg": 5}"#),
        409,
        Contains("motion is not enabled"),
    );
    let r = post(&addr, "enable-motion", "");
    assert_eq!(r.status, 200, "{}", r.text());
    refused(
        &post(&addr, "jog", r#"{"joint": 0, "delta_deg": 400}"#),
        422,
        Starts("jog.delta_deg = 400: outside"),
    );
    refused(
        &post(&addr, "jog", r#"{"joint": 9, "delta_deg": 1}"#),
        422,
        Starts("jog.joint = 9: no such joint"),
    );
    let r = post(&addr, "nudge", r#"{"dz_mm": "up"}"#);
    assert_eq!(r.status, 400, "{}", r.text());
    let r = post(&addr, "speed", r#"{"scale": 2}"#);
    assert_eq!(r.status, 422, "{}", r.text());
    // Another site's page, or a name rebound to 127.0.0.1, gets nothing.
    let r = request(
        &addr,
        "POST",
        "/api/jog",
        &[("Origin", "http://evil.example")],
        r#"{"joint": 0, "delta_deg": 5}"#,
    );
    assert_eq!(r.status, 403, "{}", r.text());
    assert!(
        r.json()["error"]
            .as_str()
            .unwrap()
            .starts_with("cross-origin request refused")
    );
    let mut s = TcpStream::connect(&addr).unwrap();
    write!(
        s,
        "GET /api/telemetry HTTP/1.1\r\nHost: evil.example:8550\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    assert_eq!(parse_reply(&raw).status, 403);
    std::thread::sleep(Duration::from_millis(200));
    let after = telemetry(&addr);
    assert_eq!(
        after["status"]["accepted_plans"].as_u64().unwrap(),
        accepted_before
    );
    for j in 0..6 {
        let d = after["arm"]["joints_deg"][j].as_f64().unwrap()
            - before["arm"]["joints_deg"][j].as_f64().unwrap();
        assert!(d.abs() < 0.5, "joint {j} moved {d} deg on refused input");
    }
    assert_eq!(after["status"]["lease"]["ours"], true, "{after}");

    // A jog moves the arm; a stop holds it, timed from the POST to the servo loop's arm/state.
    let mut latencies_ms = Vec::new();
    for i in 0..5 {
        watch.drain();
        let start_deg = watch.last.unwrap().position_rad[0].to_degrees();
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        let r = post(
            &addr,
            "jog",
            &format!(r#"{{"joint": 0, "delta_deg": {}}}"#, sign * 25.0),
        );
        assert_eq!(r.status, 200, "{}", r.text());
        assert!(
            r.json()["message"].as_str().unwrap().contains("accepted"),
            "{}",
            r.text()
        );
        watch.until(Duration::from_secs(5), |s| {
            s.mode == ArmMode::Following.code()
                && (s.position_rad[0].to_degrees() - start_deg).abs() > 2.0
        });
        watch.drain();
        let t0 = monotonic_ns();
        let r = post(&addr, "stop", "");
        assert_eq!(r.status, 200, "{}", r.text());
        let held = watch.until(Duration::from_secs(2), |s| {
            s.stamp_ns >= t0 && s.mode == ArmMode::Holding.code() && s.plan_id == 0
        });
        latencies_ms.push((held.stamp_ns - t0) as f64 / 1e6);
        std::thread::sleep(Duration::from_millis(300));
    }
    let mut sorted = latencies_ms.clone();
    sorted.sort_by(f64::total_cmp);
    println!(
        "stop latency, POST to arm/state holding: {latencies_ms:?} ms; p50 {:.2} ms, max {:.2} ms",
        sorted[sorted.len() / 2],
        sorted[sorted.len() - 1]
    );
    assert!(sorted[sorted.len() - 1] < 50.0, "{latencies_ms:?}");

    // Teach and repeat: two poses recorded, the arm jogged away, the table played back.
    let holding = |s: &ArmStateV1| s.mode == ArmMode::Holding.code() && s.plan_id == 0;
    let base_deg = |s: &ArmStateV1| s.position_rad[0].to_degrees();
    let settle = |watch: &mut Watch| {
        std::thread::sleep(Duration::from_millis(150));
        watch.until(Duration::from_secs(10), holding)
    };
    let a = settle(&mut watch);
    let r = post(&addr, "teach-record", "");
    assert_eq!(r.json()["message"], "waypoint 0 recorded", "{}", r.text());
    assert_eq!(
        post(&addr, "jog", r#"{"joint": 0, "delta_deg": 15}"#).status,
        200
    );
    let b = settle(&mut watch);
    assert!(
        (base_deg(&b) - base_deg(&a) - 15.0).abs() < 2.0,
        "{} -> {}",
        base_deg(&a),
        base_deg(&b)
    );
    assert_eq!(post(&addr, "teach-record", "").status, 200);
    refused(
        &post(&addr, "teach-delete", r#"{"index": 7}"#),
        422,
        Starts("teach-delete.index = 7: the table has 2 rows"),
    );
    // The table shows in the next telemetry event (20 Hz).
    std::thread::sleep(Duration::from_millis(120));
    assert_eq!(telemetry(&addr)["taught"].as_array().unwrap().len(), 2);
    assert_eq!(
        post(&addr, "jog", r#"{"joint": 0, "delta_deg": -30}"#).status,
        200
    );
    let away = settle(&mut watch);
    let r = post(&addr, "repeat", "");
    assert_eq!(r.status, 200, "{}", r.text());
    let mut passed_a = false;
    let end = watch.until(Duration::from_secs(15), |s| {
        if (base_deg(s) - base_deg(&a)).abs() < 1.5 {
            passed_a = true;
        }
        s.stamp_ns > away.stamp_ns && holding(s) && (base_deg(s) - base_deg(&b)).abs() < 1.5
    });
    assert!(passed_a, "the repeat did not pass the first waypoint");
    println!(
        "repeat: base {:.1} -> {:.1} (taught) -> {:.1} deg (taught {:.1})",
        base_deg(&away),
        base_deg(&a),
        base_deg(&end),
        base_deg(&b)
    );
    assert_eq!(post(&addr, "teach-clear", "").status, 200);
    refused(
        &post(&addr, "repeat", ""),
        409,
        Contains("the table is empty"),
    );

    // The camera: a snapshot, and an MJPEG stream while the CPU use is measured.
    let snap = request(&addr, "GET", "/snapshot.jpg?view=depth", &[], "");
    assert_eq!(snap.status, 200, "{}", snap.text());
    assert!(snap.head.contains("image/jpeg"));
    assert_eq!(&snap.body[..2], &[0xFF, 0xD8]);
    let bad = request(&addr, "GET", "/snapshot.jpg?view=thermal", &[], "");
    assert_eq!(bad.status, 400);
    let ticks = cpu_ticks(panel.pid());
    let t = Instant::now();
    let mjpeg = stream_for(&addr, "/video/rgb.mjpg", Duration::from_secs(3));
    let cpu = (cpu_ticks(panel.pid()) - ticks) as f64 / 100.0 / t.elapsed().as_secs_f64();
    assert!(
        mjpeg.head.contains("multipart/x-mixed-replace"),
        "{}",
        mjpeg.head
    );
    let frames = mjpeg.body.windows(7).filter(|w| w == b"--frame").count();
    println!(
        "MJPEG: {frames} frames in 3 s; panel CPU {:.0} % of a core",
        cpu * 100.0
    );
    assert!(frames >= 5, "{frames} frames");

    // E-stop, then the way back: torque on holding the present pose.
    let r = post(&addr, "estop", "");
    assert_eq!(r.status, 200, "{}", r.text());
    watch.until(Duration::from_secs(1), |s| {
        s.mode == ArmMode::Estopped.code()
    });
    let r = post(&addr, "jog", r#"{"joint": 0, "delta_deg": 5}"#);
    assert_eq!(r.status, 409, "{}", r.text());
    assert!(
        r.json()["error"].as_str().unwrap().contains("estopped"),
        "{}",
        r.text()
    );
    std::thread::sleep(Duration::from_millis(300));
    let r = post(&addr, "torque-on", "");
    assert_eq!(r.status, 200, "{}", r.text());
    watch.until(Duration::from_secs(1), |s| {
        s.mode == ArmMode::Holding.code()
    });

    // Motion off gives the lease back.
    let r = post(&addr, "disable-motion", "");
    assert_eq!(r.status, 200, "{}", r.text());
    let start = Instant::now();
    loop {
        let t = telemetry(&addr);
        if t["status"]["lease"]["holder_id"] == 0 {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(3), "lease kept: {t}");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(panel.stop(), Some(0), "{}", panel.log_text());
}

#[test]
fn off_loopback_the_panel_needs_a_token_for_everything() {
    let names = ServiceNames::isolated("panel-token").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let config = repo_root().join("config/cell.toml");
    let config = config.to_str().unwrap();
    let ns = names.namespace();
    // No token: refused before it opens anything.
    let out = std::process::Command::new(binary("operator_panel"))
        .args([
            "--config",
            config,
            "--namespace",
            ns,
            "--listen",
            "0.0.0.0:0",
        ])
        .env_remove("REXARM_PANEL_TOKEN")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("not a loopback address") && err.contains("token"),
        "{err}"
    );

    let mut panel = Proc::spawn(
        "operator_panel",
        &[
            "--config",
            config,
            "--namespace",
            ns,
            "--listen",
            "0.0.0.0:0",
            "--token",
            TOKEN,
        ],
        dir.path().join("operator_panel.log"),
    );
    let addr = panel_addr(&mut panel).replace("0.0.0.0", "127.0.0.1");
    let r = post(&addr, "stop", "");
    assert_eq!(r.status, 401, "{}", r.text());
    assert!(
        r.head
            .to_ascii_lowercase()
            .contains("www-authenticate: bearer")
    );
    assert!(r.json()["error"].as_str().unwrap().starts_with("no token"));
    let wrong = request(
        &addr,
        "POST",
        "/api/estop",
        &[("Authorization", "Bearer not-the-token-at-all")],
        "",
    );
    assert_eq!(wrong.status, 401);
    assert_eq!(wrong.json()["error"], "wrong token");
    for path in [
        "/api/telemetry",
        "/api/events",
        "/video/rgb.mjpg",
        "/snapshot.jpg",
    ] {
        assert_eq!(request(&addr, "GET", path, &[], "").status, 401, "{path}");
    }
    // The page itself carries no data and loads; with the token the API answers.
    assert_eq!(request(&addr, "GET", "/", &[], "").status, 200);
    let bearer = format!("Bearer {TOKEN}");
    let ok = request(
        &addr,
        "POST",
        "/api/stop",
        &[("Authorization", &bearer)],
        "",
    );
    assert_eq!(ok.status, 200, "{}", ok.text());
    let info = request(&addr, "GET", &format!("/api/info?token={TOKEN}"), &[], "");
    assert_eq!(info.status, 200, "{}", info.text());
    assert_eq!(info.json()["token_required"], true);
    assert_eq!(panel.stop(), Some(0), "{}", panel.log_text());
}
