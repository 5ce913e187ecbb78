//! The servo loop guards the arm whoever commands it: a second process on the same user tries,
//! in turn, a plan into the board, a plan with ten times the acceleration, a plan stamped in the
//! future, a replayed plan, a plan while another process holds the lease, and clearing that
//! process's e-stop. Each is refused with its reason, and the goals the servo loop writes on the
//! bus (`arm/state.goal_rad`, what its SYNC_WRITE carries) never change.
//!
//! Run `cargo build --release -p virtual_cell -p servo_loop` first (as `scripts/test` does).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use rt_config::timer::monotonic_ns;
use shared_types::services::{self, ServiceNames};
use shared_types::{
    ArmCommandKind, ArmCommandV2, ArmMode, ArmStateV1, ArmStatusV2, Commander, JOINT_COUNT, KnotV1,
    RejectCode, TrajectoryV2,
};
use system_tests::{Proc, keep_all_subscriber, test_cell_file};

const MS: u64 = 1_000_000;
const HOLDER_ENV: &str = "REXARM_GUARD_HOLDER_NAMESPACE";

/// One client of the servo loop: its ports and its commander.
struct Client {
    state: Subscriber<ipc::Service, ArmStateV1, ()>,
    status: Subscriber<ipc::Service, ArmStatusV2, ()>,
    plans: Publisher<ipc::Service, TrajectoryV2, ()>,
    commands: Publisher<ipc::Service, ArmCommandV2, ()>,
    commander: Commander,
    states: Vec<ArmStateV1>,
    last_status: Option<ArmStatusV2>,
    _node: Node<ipc::Service>,
}

impl Client {
    fn new(names: &ServiceNames, commander: Commander) -> Self {
        let node = proc_shell::node().unwrap();
        let state = keep_all_subscriber(&node, names.arm_state(), services::ARM_STATE_QOS);
        let status = keep_all_subscriber(&node, names.arm_status(), services::ARM_STATUS_QOS);
        let plans = services::ARM_TRAJECTORY_QOS
            .apply(
                node.service_builder(names.arm_trajectory())
                    .publish_subscribe::<TrajectoryV2>(),
            )
            .open_or_create()
            .unwrap()
            .publisher_builder()
            .create()
            .unwrap();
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
            state,
            status,
            plans,
            commands,
            commander,
            states: Vec::new(),
            last_status: None,
            _node: node,
        }
    }

    fn poll(&mut self) {
        while let Some(s) = self.state.receive().unwrap() {
            self.states.push(*s.payload());
        }
        while let Some(s) = self.status.receive().unwrap() {
            self.last_status = Some(*s.payload());
        }
    }

    fn command(&mut self, kind: ArmCommandKind) {
        let c = self.commander.command(monotonic_ns(), kind);
        self.commands.send_copy(c).unwrap();
    }

    /// Polls until the status passes `test`, at most `timeout`.
    fn until(&mut self, what: &str, test: impl Fn(&ArmStatusV2) -> bool) -> ArmStatusV2 {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(5) {
            self.poll();
            if let Some(s) = self.last_status.filter(|s| test(s)) {
                return s;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        panic!("no status {what}; last: {:?}", self.last_status);
    }

    fn here(&mut self) -> [f64; JOINT_COUNT] {
        self.poll();
        self.states.last().expect("arm/state").position_rad
    }

    /// Sends `plan` (as this commander) and waits for its refusal; returns code and reason.
    fn refused(&mut self, mut plan: TrajectoryV2) -> (RejectCode, String) {
        plan.commander_id = self.commander.id();
        let before = self.last_status.map_or(0, |s| s.rejected_plans);
        self.plans.send_copy(plan).unwrap();
        let s = self.until("with the refusal", |s| s.rejected_plans > before);
        assert_eq!(s.last_reject_plan_id, plan.plan_id);
        (
            s.last_reject_code().unwrap(),
            s.last_reject_text().unwrap().to_owned(),
        )
    }
}

fn plan(id: u64, stamp_ns: u64, knots: &[(u64, [f64; JOINT_COUNT])]) -> TrajectoryV2 {
    let mut t = TrajectoryV2 {
        seq: id,
        stamp_ns,
        plan_id: id,
        scaling: 1, // cubic
        ..TrajectoryV2::default()
    };
    for &(t_ms, q) in knots {
        t.push_knot(KnotV1::new(t_ms * MS, q, false)).unwrap();
    }
    t
}

/// The lease holder of the test, as its own process: the test binary run again with
/// `HOLDER_ENV` set. It takes the lease and keeps it for 3 s, then e-stops the arm on its own
/// and keeps the lease 9 s more.
#[test]
#[ignore = "run by the_guard_refuses_a_second_process as its lease holder"]
fn lease_holder_process() {
    let Ok(namespace) = std::env::var(HOLDER_ENV) else {
        return;
    };
    let names = ServiceNames::new(&namespace).unwrap();
    let mut holder = Client::new(&names, Commander::for_this_process("holder", 1));
    let start = Instant::now();
    let mut estopped = false;
    while start.elapsed() < Duration::from_secs(12) {
        if let Some(claim) = holder.commander.claim_due(monotonic_ns()) {
            holder.commands.send_copy(claim).unwrap();
        }
        if !estopped && start.elapsed() > Duration::from_secs(3) {
            holder.command(ArmCommandKind::Estop);
            estopped = true;
        }
        holder.poll();
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn the_guard_refuses_a_second_process() {
    let names = ServiceNames::isolated("guard").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().to_str().unwrap().to_owned();
    let config = test_cell_file(dir.path());
    let mut cell = Proc::spawn(
        "virtual_cell",
        &[
            "--config",
            &config,
            "--run-dir",
            &run_dir,
            "--namespace",
            names.namespace(),
            "--no-camera",
            "--arduino-boot-ms",
            "300",
        ],
        dir.path().join("virtual_cell.log"),
    );
    cell.wait_for_line("ready:", Duration::from_secs(20));
    let ports = Path::new(&run_dir).join("ports.toml");
    let mut servo_loop = Proc::spawn(
        "servo_loop",
        &[
            "--config",
            &config,
            "--ports",
            ports.to_str().unwrap(),
            "--namespace",
            names.namespace(),
        ],
        dir.path().join("servo_loop.log"),
    );
    servo_loop.wait_for_line("ready:", Duration::from_secs(20));
    let mut me = Client::new(&names, Commander::new(0xbad, "intruder", 1_000));
    me.until("holding", |s| s.mode == ArmMode::Holding.code());
    let goals_before = me.states.last().unwrap().goal_rad;

    // With the lease of its own, every check still applies.
    me.command(ArmCommandKind::TakeLease);
    let id = me.commander.id();
    me.until("with the intruder's lease", |s| s.lease_holder_id == id);
    let here = me.here();
    let down = [0.0, 1.5, 1.5, 0.0, 0.0, 0.0];
    let (code, text) = me.refused(plan(1, monotonic_ns(), &[(0, here), (3_000, down)]));
    assert_eq!(code, RejectCode::Workspace, "{text}");
    assert!(text.contains("below the board"), "{text}");
    let mut jolt = here;
    jolt[0] += 0.045; // 1200 rad/s^2 over 15 ms: 10x the cell's 120
    let (code, text) = me.refused(plan(2, monotonic_ns(), &[(0, here), (15, jolt)]));
    assert_eq!(code, RejectCode::AccelLimit, "{text}");
    let (code, text) = me.refused(plan(3, u64::MAX, &[(0, here), (500, here)]));
    assert_eq!(code, RejectCode::FutureStamp, "{text}");
    // A plan that holds still is taken; the same plan again is a replay.
    let still = plan(4, monotonic_ns(), &[(0, here), (200, here)]);
    let mut sent = still;
    sent.commander_id = id;
    me.plans.send_copy(sent).unwrap();
    me.until("with plan 4 taken", |s| s.accepted_plans >= 1);
    std::thread::sleep(Duration::from_millis(300));
    let mut again = still;
    again.stamp_ns = monotonic_ns();
    let (code, text) = me.refused(again);
    assert_eq!(code, RejectCode::Replay, "{text}");
    me.command(ArmCommandKind::ReleaseLease);
    me.until("with nobody's lease", |s| s.lease_holder_id == 0);

    // Another process takes the lease; the intruder's plans and commands are refused.
    let exe = std::env::current_exe().unwrap();
    let mut holder = std::process::Command::new(exe)
        .args([
            "--exact",
            "lease_holder_process",
            "--ignored",
            "--nocapture",
        ])
        .env(HOLDER_ENV, names.namespace())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let s = me.until("with the holder's lease", |s| {
        s.lease_holder_id != 0 && s.lease_holder_name().is_ok_and(|n| n == "holder")
    });
    let holder_id = s.lease_holder_id;
    let (code, text) = me.refused(plan(5, monotonic_ns(), &[(0, here), (500, here)]));
    assert_eq!(code, RejectCode::NotLeaseHolder, "{text}");
    assert!(text.contains("held by holder"), "{text}");
    let before = me.last_status.unwrap().rejected_commands;
    me.command(ArmCommandKind::TakeLease);
    let s = me.until("with the take refused", |s| s.rejected_commands > before);
    assert_eq!(s.lease_holder_id, holder_id);
    assert!(
        s.last_command_reject_text()
            .unwrap()
            .contains("held by holder")
    );
    let goals_now = me.states.last().unwrap().goal_rad;
    assert_eq!(goals_now, goals_before, "a refused plan moved the goals");

    // The holder e-stops; the intruder may not clear it.
    me.until("e-stopped by the holder", |s| {
        s.mode == ArmMode::Estopped.code()
    });
    for kind in [ArmCommandKind::Resume, ArmCommandKind::EnableTorque] {
        let before = me.last_status.unwrap().rejected_commands;
        me.command(kind);
        let s = me.until("with the clear refused", |s| s.rejected_commands > before);
        assert_eq!(
            s.mode,
            ArmMode::Estopped.code(),
            "{kind} cleared the holder's e-stop"
        );
    }
    std::thread::sleep(Duration::from_millis(200));
    me.poll();
    assert_eq!(
        me.last_status.unwrap().mode,
        ArmMode::Estopped.code(),
        "still e-stopped"
    );
    let _ = holder.kill();
    let _ = holder.wait();
    servo_loop.stop();
    cell.stop();
}
