//! A fleet of two cells over zenoh: the real `cell_router` (TLS, user/password) on a free
//! loopback port with a throwaway CA and server certificate made at test time (the `openssl`
//! CLI), two small cells (`virtual_cell` + `servo_loop`, no camera, no planner) on isolated
//! namespaces, each with its `cell_gateway` (cell ids A and B), and this test as an
//! authenticated zenoh client.
//!
//! 1. `the_router_refuses_clients_without_the_right_credentials`: no credentials, a wrong
//!    password, or a CA that did not sign the router's certificate: the session is refused; the
//!    right user and password: admitted.
//! 2. `two_cells_on_the_fleet_survive_the_router`: the client sees both cells' arm state; bad
//!    commands are answered with errors (unknown, wildcard cell, no task); a stop sent to A while
//!    both cells follow a plan stops A (answered once A's arm/status shows it) and B follows its
//!    plan to its end; the router killed while both cells follow new plans: both plans run to
//!    their end and both servo loops keep publishing; the router restarted on the same port:
//!    both gateways are back within a bounded time and a stop to B is answered again.
//! 3. `a_cell_s_credentials_speak_only_for_that_cell`: the router's roles keep cell B from
//!    publishing as A or answering A's commands, and an operator from forging a cell's data.
//! 4. `measure_one_cell_over_zenoh` (ignored; run with `--ignored --nocapture`): one cell with
//!    its camera for 10 s: bytes per second per key, and the delay of arm/state from the servo
//!    loop's stamp to this client (p50, p99). Printed, never asserted.
//!
//! Build first: `cargo build --release --workspace --bins`, then
//! `cargo test --release -p system_tests --test fleet`. The full supervised set on the fleet is
//! `fleet_set.rs`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "common/fleet.rs"]
mod support;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use rt_config::timer::monotonic_ns;
use serde_json::Value;
use shared_types::services::{self, ServiceNames};
use shared_types::{
    ArmCommandV2, ArmMode, ArmStateV1, ArmStatusV2, Commander, JOINT_COUNT, KnotV1, TrajectoryV2,
};
use support::{
    Pki, client, free_port, keys_within, make_pki, ops, p, replies_within, start_router,
};
use system_tests::{Proc, full_set_lock, keep_all_subscriber, test_cell_file};
use zenoh::{Session, Wait};

const MS: u64 = 1_000_000;

/// The test's side of one cell's iceoryx2 services: arm state and status in, plans and lease
/// claims out (the test is the cell's local operator; the fleet only ever stops it).
struct Local {
    state: Subscriber<ipc::Service, ArmStateV1, ()>,
    status: Subscriber<ipc::Service, ArmStatusV2, ()>,
    plans: Publisher<ipc::Service, TrajectoryV2, ()>,
    commands: Publisher<ipc::Service, ArmCommandV2, ()>,
    commander: Commander,
    states: Vec<ArmStateV1>,
    last_status: Option<ArmStatusV2>,
    _node: Node<ipc::Service>,
}

impl Local {
    fn new(names: &ServiceNames, name: &str) -> Self {
        let node = proc_shell::node().unwrap();
        let publisher = |q: services::Qos, n: &ServiceName| {
            q.apply(node.service_builder(n).publish_subscribe::<TrajectoryV2>())
                .open_or_create()
                .unwrap()
                .publisher_builder()
                .create()
                .unwrap()
        };
        let plans = publisher(services::ARM_TRAJECTORY_QOS, names.arm_trajectory());
        let commands = services::ARM_COMMAND_QOS
            .apply(
                node.service_builder(names.arm_command())
                    .publish_subscribe::<ArmCommandV2>(),
            )
            .open_or_create()
            .unwrap()
            .publisher_builder()
            .create()
            .unwrap();
        Self {
            state: keep_all_subscriber(&node, names.arm_state(), services::ARM_STATE_QOS),
            status: keep_all_subscriber(&node, names.arm_status(), services::ARM_STATUS_QOS),
            plans,
            commands,
            commander: Commander::for_this_process(name, 1),
            states: Vec::new(),
            last_status: None,
            _node: node,
        }
    }

    /// Reads everything new and keeps the lease (claims every quarter lease).
    fn poll(&mut self) {
        if let Some(claim) = self.commander.claim_due(monotonic_ns()) {
            self.commands.send_copy(claim).unwrap();
        }
        while let Some(s) = self.state.receive().unwrap() {
            self.states.push(*s.payload());
        }
        while let Some(s) = self.status.receive().unwrap() {
            self.last_status = Some(*s.payload());
        }
    }

    fn mode(&self) -> Option<u8> {
        self.last_status.map(|s| s.mode)
    }

    fn here(&self) -> [f64; JOINT_COUNT] {
        self.states.last().expect("arm/state").position_rad
    }

    fn holds_lease(&self) -> bool {
        self.last_status
            .is_some_and(|s| s.lease_holder_id == self.commander.id())
    }

    /// A cubic plan turning the base by `by_rad` in `ms`, from where the arm is.
    fn send_turn(&mut self, id: u64, by_rad: f64, ms: u64) -> [f64; JOINT_COUNT] {
        let from = self.here();
        let mut to = from;
        to[0] += by_rad;
        let mut plan = TrajectoryV2 {
            seq: id,
            stamp_ns: monotonic_ns(),
            plan_id: id,
            commander_id: self.commander.id(),
            scaling: 1, // cubic
            ..TrajectoryV2::default()
        };
        plan.push_knot(KnotV1::new(0, from, false)).unwrap();
        plan.push_knot(KnotV1::new(ms * MS, to, false)).unwrap();
        assert_eq!(self.plans.send_copy(plan).unwrap(), 1, "no servo loop");
        to
    }

    /// The furthest plan time reached on plan `id`, ns.
    fn reached_ns(&self, id: u64) -> u64 {
        self.states
            .iter()
            .filter(|s| s.plan_id == id)
            .map(|s| s.plan_time_ns)
            .max()
            .unwrap_or(0)
    }
}

/// One small cell: the virtual cell (no camera), the servo loop, the gateway, and the test's
/// local side.
struct Cell {
    id: &'static str,
    namespace: String,
    local: Local,
    gateway: Proc,
    servo_loop: Proc,
    cell: Proc,
    _dir: tempfile::TempDir,
}

fn start_cell(id: &'static str, auth: &str, endpoint: &str, pki: &Pki, camera: bool) -> Cell {
    let names = ServiceNames::isolated(&format!("fleet-{id}")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let run_dir = p(dir.path()).to_owned();
    let config = test_cell_file(dir.path());
    let ns = names.namespace();
    let mut cell_args = vec![
        "--config",
        &config,
        "--run-dir",
        &run_dir,
        "--namespace",
        ns,
        "--arduino-boot-ms",
        "300",
    ];
    if !camera {
        cell_args.push("--no-camera");
    }
    let mut cell = Proc::spawn(
        "virtual_cell",
        &cell_args,
        dir.path().join("virtual_cell.log"),
    );
    cell.wait_for_line("ready:", Duration::from_secs(20));
    let ports = dir.path().join("ports.toml");
    let mut servo_loop = Proc::spawn(
        "servo_loop",
        &["--config", &config, "--ports", p(&ports), "--namespace", ns],
        dir.path().join("servo_loop.log"),
    );
    servo_loop.wait_for_line("ready:", Duration::from_secs(20));
    let auth = pki.dir.path().join(auth);
    let mut gateway = Proc::spawn(
        "cell_gateway",
        &[
            "--config",
            &config,
            "--namespace",
            ns,
            "--cell-id",
            id,
            "--connect",
            endpoint,
            "--ca",
            p(&pki.ca),
            "--auth",
            p(&auth),
        ],
        dir.path().join("cell_gateway.log"),
    );
    gateway.wait_for_line("ready:", Duration::from_secs(20));
    let mut local = Local::new(&names, "fleet-test");
    let start = Instant::now();
    while !(local.mode() == Some(ArmMode::Holding.code()) && local.holds_lease()) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "cell {id} not holding with the test's lease: {:?}\n{}",
            local.last_status,
            servo_loop.log_text()
        );
        local.poll();
        std::thread::sleep(Duration::from_millis(2));
    }
    Cell {
        id,
        namespace: ns.to_owned(),
        local,
        gateway,
        servo_loop,
        cell,
        _dir: dir,
    }
}

impl Cell {
    fn alive(&mut self) -> bool {
        self.gateway.try_exit().is_none()
            && self.servo_loop.try_exit().is_none()
            && self.cell.try_exit().is_none()
    }

    fn logs(&self) -> String {
        format!(
            "--- {} gateway\n{}\n--- {} servo_loop\n{}",
            self.id,
            self.gateway.log_text(),
            self.id,
            self.servo_loop.log_text()
        )
    }
}

/// Polls both cells' local sides for `d`.
fn watch(a: &mut Cell, b: &mut Cell, d: Duration) {
    let start = Instant::now();
    while start.elapsed() < d {
        a.local.poll();
        b.local.poll();
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Waits until the client has seen arm/state of every cell in `ids`; returns how long it took.
fn until_both_seen(
    session: &Session,
    ids: &[&str],
    timeout: Duration,
    a: &mut Cell,
    b: &mut Cell,
) -> Duration {
    let sub = session
        .declare_subscriber("rexarm/*/arm/state")
        .wait()
        .unwrap();
    let start = Instant::now();
    let mut seen: BTreeMap<String, Value> = BTreeMap::new();
    while !ids.iter().all(|id| seen.contains_key(*id)) {
        assert!(
            start.elapsed() < timeout,
            "seen only {:?} in {timeout:?}\n{}\n{}",
            seen.keys(),
            a.logs(),
            b.logs()
        );
        a.local.poll();
        b.local.poll();
        if let Ok(Some(s)) = sub.recv_timeout(Duration::from_millis(20)) {
            let v: Value = serde_json::from_slice(&s.payload().to_bytes()).unwrap();
            let key = s.key_expr().as_str();
            let cell = v["cell"].as_str().unwrap().to_owned();
            assert_eq!(key, format!("rexarm/{cell}/arm/state"));
            assert!(v["stamp_ns"].as_u64().unwrap() > 0);
            assert_eq!(v["position_rad"].as_array().unwrap().len(), JOINT_COUNT);
            seen.insert(cell, v);
        }
    }
    start.elapsed()
}

/// Every reply to `key`: (ok, the JSON), answered within `timeout` (polling the cells meanwhile).
fn ask(session: &Session, key: &str, a: &mut Cell, b: &mut Cell) -> Vec<(bool, Value)> {
    let replies = session
        .get(key)
        .timeout(Duration::from_secs(5))
        .wait()
        .unwrap();
    let mut out = Vec::new();
    loop {
        a.local.poll();
        b.local.poll();
        match replies.recv_timeout(Duration::from_millis(5)) {
            Ok(Some(r)) => out.push(match r.result() {
                Ok(s) => (
                    true,
                    serde_json::from_slice(&s.payload().to_bytes()).unwrap(),
                ),
                Err(e) => (
                    false,
                    serde_json::from_slice(&e.payload().to_bytes()).unwrap(),
                ),
            }),
            Ok(None) => {}
            Err(_) => return out, // every replier done, or the timeout
        }
    }
}

#[test]
fn the_router_refuses_clients_without_the_right_credentials() {
    let pki = make_pki();
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let mut router = start_router(&pki, &endpoint, "router.log");
    assert!(
        client(&endpoint, &pki.ca, None).is_err(),
        "a client without credentials was admitted"
    );
    assert!(
        client(&endpoint, &pki.ca, Some(("ops", "wrong"))).is_err(),
        "a wrong password was admitted"
    );
    assert!(
        client(&endpoint, &pki.other_ca, Some(("ops", "pass-of-ops"))).is_err(),
        "a client trusting another CA connected"
    );
    let s = client(&endpoint, &pki.ca, Some(("ops", "pass-of-ops"))).unwrap();
    assert_eq!(s.info().routers_zid().wait().count(), 1);
    s.close().wait().unwrap();
    router.stop();
}

#[test]
fn a_cell_s_credentials_speak_only_for_that_cell() {
    let pki = make_pki();
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let mut router = start_router(&pki, &endpoint, "router.log");
    let ops = ops(&endpoint, &pki);
    // A second operator session watches (a session's own puts reach its own subscribers
    // without the router).
    let watcher = support::ops(&endpoint, &pki);
    let b = client(&endpoint, &pki.ca, Some(("cell-b", "pass-of-b"))).unwrap();
    let sub = watcher.declare_subscriber("rexarm/**").wait().unwrap();
    // B's queryables: its own commands, and a forged one on A's.
    let _own = b
        .declare_queryable("rexarm/B/cmd/**")
        .callback(|q| {
            let _ = q.reply(q.key_expr().clone(), "from B").wait();
        })
        .wait()
        .unwrap();
    let _forged = b
        .declare_queryable("rexarm/A/cmd/**")
        .callback(|q| {
            let _ = q.reply(q.key_expr().clone(), "forged by B").wait();
        })
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    for _ in 0..5 {
        b.put("rexarm/B/arm/state", "{}").wait().unwrap();
        b.put("rexarm/A/arm/state", "{\"forged\":true}")
            .wait()
            .unwrap();
        ops.put("rexarm/A/arm/status", "{\"forged\":true}")
            .wait()
            .unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let keys = keys_within(&sub, Duration::from_millis(800));
    assert!(
        keys.iter().any(|k| k == "rexarm/B/arm/state"),
        "B's own state never arrived: {keys:?}"
    );
    assert!(
        keys.iter().all(|k| k.starts_with("rexarm/B/")),
        "the router let a forged key through: {keys:?}"
    );
    let own = replies_within(&ops, "rexarm/B/cmd/stop", Duration::from_secs(2));
    assert_eq!(own, ["from B"]);
    let forged = replies_within(&ops, "rexarm/A/cmd/stop", Duration::from_secs(2));
    assert!(forged.is_empty(), "B answered A's stop: {forged:?}");
    b.close().wait().unwrap();
    ops.close().wait().unwrap();
    watcher.close().wait().unwrap();
    router.stop();
}

#[test]
fn two_cells_on_the_fleet_survive_the_router() {
    let _lock = full_set_lock();
    let pki = make_pki();
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let router = start_router(&pki, &endpoint, "router.log");
    let mut a = start_cell("A", "a.txt", &endpoint, &pki, false);
    let mut b = start_cell("B", "b.txt", &endpoint, &pki, false);
    let session = ops(&endpoint, &pki);
    until_both_seen(
        &session,
        &["A", "B"],
        Duration::from_secs(15),
        &mut a,
        &mut b,
    );

    // Every command is answered: an unknown one, a wildcard cell, a task with no planner.
    let r = ask(&session, "rexarm/A/cmd/jog", &mut a, &mut b);
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(
        !r[0].0
            && r[0].1["message"]
                .as_str()
                .unwrap()
                .contains("unknown command"),
        "{r:?}"
    );
    // A wildcard cell never reaches a gateway: the router's access control delivers a query
    // to a cell only within its own `rexarm/<cell>/cmd/**` (a router without roles would
    // deliver it, and each gateway would refuse it: `Keys::command_of`).
    let r = ask(&session, "rexarm/*/cmd/stop", &mut a, &mut b);
    assert!(r.is_empty(), "a wildcard stop reached a gateway: {r:?}");
    let r = ask(&session, "rexarm/B/cmd/task/pause", &mut a, &mut b);
    assert!(
        !r[0].0 && r[0].1["message"].as_str().unwrap().contains("no task"),
        "{r:?}"
    );

    // A stop to A while both follow a 4 s plan: A stops, B carries on to its end.
    let plan_ms = 4_000;
    a.local.send_turn(1, 0.4, plan_ms);
    let b_to = b.local.send_turn(1, 0.4, plan_ms);
    watch(&mut a, &mut b, Duration::from_millis(800));
    assert_eq!(
        a.local.mode(),
        Some(ArmMode::Following.code()),
        "{}",
        a.logs()
    );
    assert_eq!(
        b.local.mode(),
        Some(ArmMode::Following.code()),
        "{}",
        b.logs()
    );
    let r = ask(&session, "rexarm/A/cmd/stop", &mut a, &mut b);
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(r[0].0, "stop refused: {r:?}\n{}", a.logs());
    assert_eq!(r[0].1["cell"], "A");
    assert!(
        r[0].1["message"].as_str().unwrap().contains("holding"),
        "{r:?}"
    );
    assert_eq!(
        b.local.mode(),
        Some(ArmMode::Following.code()),
        "B stopped too"
    );
    watch(&mut a, &mut b, Duration::from_millis(plan_ms + 500 - 800));
    assert!(
        a.local.reached_ns(1) < (plan_ms - 1_000) * MS,
        "A followed its plan to {} ms after the stop",
        a.local.reached_ns(1) / MS
    );
    assert_eq!(a.local.mode(), Some(ArmMode::Holding.code()));
    assert!(
        b.local.reached_ns(1) + 100 * MS >= plan_ms * MS,
        "B's plan cut short"
    );
    assert!(
        (b.local.here()[0] - b_to[0]).abs() < 0.02,
        "B at {:?}",
        b.local.here()
    );

    // The router killed while both follow a 3 s plan: both plans end where they should, both
    // servo loops keep publishing, both gateways live on.
    let plan_ms = 3_000;
    let a_to = a.local.send_turn(2, -0.3, plan_ms);
    let b_to = b.local.send_turn(2, -0.3, plan_ms);
    watch(&mut a, &mut b, Duration::from_millis(500));
    router.signal(libc::SIGKILL);
    let (a_before, b_before) = (a.local.states.len(), b.local.states.len());
    watch(&mut a, &mut b, Duration::from_millis(plan_ms));
    for (cell, to, before) in [(&mut a, a_to, a_before), (&mut b, b_to, b_before)] {
        let published = cell.local.states.len() - before;
        assert!(
            published > 1_000,
            "cell {}: {published} arm states in 3 s",
            cell.id
        );
        assert!(
            cell.local.reached_ns(2) + 100 * MS >= plan_ms * MS,
            "cell {}: plan cut short",
            cell.id
        );
        assert!(
            (cell.local.here()[0] - to[0]).abs() < 0.02,
            "cell {} at {:?}",
            cell.id,
            cell.local.here()
        );
        assert!(
            cell.alive(),
            "cell {} lost a process\n{}",
            cell.id,
            cell.logs()
        );
    }
    assert!(a.gateway.log_text().contains("router lost"), "{}", a.logs());

    // The router back on the same port: both gateways reconnect, and commands work again.
    drop(session);
    let mut router = start_router(&pki, &endpoint, "router2.log");
    let back = Instant::now();
    let session = ops(&endpoint, &pki);
    until_both_seen(
        &session,
        &["A", "B"],
        Duration::from_secs(15),
        &mut a,
        &mut b,
    );
    eprintln!(
        "both cells seen again {:.2} s after the router's ready",
        back.elapsed().as_secs_f64()
    );
    let r = ask(&session, "rexarm/B/cmd/stop", &mut a, &mut b);
    assert!(r.len() == 1 && r[0].0, "{r:?}\n{}", b.logs());
    assert!(a.alive() && b.alive());
    session.close().wait().unwrap();
    for cell in [&mut a, &mut b] {
        assert_eq!(cell.gateway.stop(), Some(0), "{}", cell.logs());
        cell.servo_loop.stop();
        cell.cell.stop();
    }
    router.stop();
}

fn percentile(sorted: &[u64], q: f64) -> u64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

#[test]
#[ignore = "a measurement: run with --ignored --nocapture"]
fn measure_one_cell_over_zenoh() {
    let _lock = full_set_lock();
    let pki = make_pki();
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let mut router = start_router(&pki, &endpoint, "router.log");
    let mut m = start_cell("M", "m.txt", &endpoint, &pki, true);
    let dir = tempfile::tempdir().unwrap();
    let namespace = m.namespace.clone();
    let mut camera = Proc::spawn(
        "camera_ingest",
        &["--namespace", &namespace, "--source", "virtual"],
        dir.path().join("camera_ingest.log"),
    );
    camera.wait_for_line("ready:", Duration::from_secs(20));
    let session = ops(&endpoint, &pki);
    let sub = session.declare_subscriber("rexarm/M/**").wait().unwrap();
    std::thread::sleep(Duration::from_secs(2));
    while sub.try_recv().unwrap().is_some() {}
    let mut bytes: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    let mut delays_ns = Vec::new();
    let span = Duration::from_secs(10);
    let start = Instant::now();
    while start.elapsed() < span {
        m.local.poll();
        m.local.states.clear();
        let Ok(Some(s)) = sub.recv_timeout(Duration::from_millis(5)) else {
            continue;
        };
        let now = monotonic_ns();
        let key = s.key_expr().as_str().to_owned();
        let n = s.payload().len() + s.attachment().map_or(0, |a| a.len());
        let e = bytes.entry(key.clone()).or_default();
        e.0 += 1;
        e.1 += n as u64;
        if key.ends_with("arm/state") {
            let v: Value = serde_json::from_slice(&s.payload().to_bytes()).unwrap();
            delays_ns.push(now.saturating_sub(v["stamp_ns"].as_u64().unwrap()));
        }
    }
    let secs = span.as_secs_f64();
    eprintln!("one cell over zenoh on loopback (TLS), {secs} s:");
    for (key, (count, n)) in &bytes {
        eprintln!(
            "  {key}: {:.1} samples/s, {:.0} B/s ({} B a sample)",
            *count as f64 / secs,
            *n as f64 / secs,
            n / count
        );
    }
    delays_ns.sort_unstable();
    eprintln!(
        "  arm/state delay, servo loop stamp to this client: p50 {:.2} ms, p99 {:.2} ms, max \
         {:.2} ms ({} samples)",
        percentile(&delays_ns, 0.5) as f64 / 1e6,
        percentile(&delays_ns, 0.99) as f64 / 1e6,
        *delays_ns.last().unwrap() as f64 / 1e6,
        delays_ns.len()
    );
    camera.stop();
    m.gateway.stop();
    m.servo_loop.stop();
    m.cell.stop();
    router.stop();
}
