//! The servo path end to end: the real `virtual_cell` (servos and Arduino on pseudo-terminals,
//! 1 % of status packets corrupted) and the real `servo_loop`, driven over iceoryx2 on an
//! isolated namespace.
//!
//! 1. A plan through five waypoints, each held for a while: the virtual arm reaches every
//!    waypoint within four encoder ticks (stiction's band), no joint's speed ever exceeds its limit, the pump flags
//!    are carried out, and the corrupted status packets are counted without disturbing the plan.
//! 2. The bus port closed for 200 ms (SIGUSR1 to the cell): the loop reports BUS_LOST, holds,
//!    reconnects, and follows a new plan again.
//!
//! Build the binaries first: `cargo build -p virtual_cell -p servo_loop`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::needless_range_loop)]

use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use rt_config::CellConfig;
use rt_config::timer::monotonic_ns;
use servo_loop::core::{CoreConfig, CoreOptions, JointMap};
use shared_types::services::{self, ServiceNames};
use shared_types::{
    ArmCommandV2, ArmMode, ArmStateV1, ArmStatusV2, Commander, JOINT_COUNT, KnotV1, TrajectoryV2,
    faults,
};
use system_tests::{Proc, keep_all_subscriber, test_cell_file};

const MS: u64 = 1_000_000;

/// The test's side of the wire: arm state and status in, plans out.
struct Operator {
    state: Subscriber<ipc::Service, ArmStateV1, ()>,
    status: Subscriber<ipc::Service, ArmStatusV2, ()>,
    plans: Publisher<ipc::Service, TrajectoryV2, ()>,
    commands: Publisher<ipc::Service, ArmCommandV2, ()>,
    commander: Commander,
    states: Vec<ArmStateV1>,
    statuses: Vec<ArmStatusV2>,
    _node: Node<ipc::Service>,
}

impl Operator {
    fn new(names: &ServiceNames) -> Self {
        let node = proc_shell::node().unwrap();
        // Keep every 1 kHz sample between polls.
        let state = keep_all_subscriber(&node, names.arm_state(), services::ARM_STATE_QOS);
        let status = keep_all_subscriber(&node, names.arm_status(), services::ARM_STATUS_QOS);
        let qos = services::ARM_TRAJECTORY_QOS;
        let plans = qos
            .apply(
                node.service_builder(names.arm_trajectory())
                    .publish_subscribe::<TrajectoryV2>(),
            )
            .open_or_create()
            .unwrap()
            .publisher_builder()
            .create()
            .unwrap();
        let qos = services::ARM_COMMAND_QOS;
        let commands = qos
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
            // The operator holds the lease on the arm while it watches (renewed in `poll`).
            commander: Commander::new(0x0be5, "servo_path test", 1_000),
            states: Vec::new(),
            statuses: Vec::new(),
            _node: node,
        }
    }

    fn poll(&mut self) {
        if let Some(claim) = self.commander.claim_due(monotonic_ns()) {
            self.commands.send_copy(claim).unwrap();
        }
        while let Some(s) = self.state.receive().unwrap() {
            self.states.push(*s.payload());
        }
        while let Some(s) = self.status.receive().unwrap() {
            self.statuses.push(*s.payload());
        }
    }

    /// Polls for `duration`.
    fn watch(&mut self, duration: Duration) {
        let start = Instant::now();
        while start.elapsed() < duration {
            self.poll();
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Polls until a status passes `test`, at most `timeout`; returns it.
    fn until_status(
        &mut self,
        timeout: Duration,
        what: &str,
        test: impl Fn(&ArmStatusV2) -> bool,
    ) -> ArmStatusV2 {
        let start = Instant::now();
        let from = self.statuses.len();
        while start.elapsed() < timeout {
            self.poll();
            if let Some(s) = self.statuses[from..].iter().find(|s| test(s)) {
                return *s;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        panic!(
            "no status {what} within {timeout:?}; last: {:?}",
            self.statuses.last()
        );
    }

    fn latest_state(&mut self) -> ArmStateV1 {
        self.poll();
        *self.states.last().expect("arm/state samples")
    }

    /// Waits until the operator holds the lease.
    fn take_lease(&mut self) {
        let id = self.commander.id();
        self.until_status(Duration::from_secs(5), "with the operator's lease", |s| {
            s.lease_holder_id == id
        });
    }

    fn send(&mut self, plan: &TrajectoryV2) {
        let mut plan = *plan;
        plan.commander_id = self.commander.id();
        let delivered = self.plans.send_copy(plan).unwrap();
        assert_eq!(delivered, 1, "the servo loop subscribes arm/trajectory");
    }
}

/// A cubic plan from `start` through each waypoint (at 80 % of the speed limit), holding each
/// for `dwell_ms`; knot 2k+1 reaches waypoint k, knot 2k+2 ends its dwell. Pump on from
/// waypoint `pump_from`, off from `pump_to`.
fn plan_through(
    id: u64,
    start: [f64; JOINT_COUNT],
    waypoints: &[[f64; JOINT_COUNT]],
    limits_rad_s: &[f64; JOINT_COUNT],
    dwell_ms: u64,
    pump: (usize, usize),
) -> TrajectoryV2 {
    let mut plan = TrajectoryV2 {
        seq: id,
        stamp_ns: monotonic_ns(),
        plan_id: id,
        scaling: 1, // cubic
        ..TrajectoryV2::default()
    };
    plan.push_knot(KnotV1::new(0, start, false)).unwrap();
    let (mut t_ms, mut from) = (0u64, start);
    for (k, wp) in waypoints.iter().enumerate() {
        let move_s = (0..JOINT_COUNT)
            .map(|j| 1.5 * (wp[j] - from[j]).abs() / (0.8 * limits_rad_s[j]))
            .fold(0.3, f64::max);
        t_ms += (move_s * 1e3).ceil() as u64;
        let pump_on = k >= pump.0 && k < pump.1;
        plan.push_knot(KnotV1::new(t_ms * MS, *wp, pump_on))
            .unwrap();
        t_ms += dwell_ms;
        plan.push_knot(KnotV1::new(t_ms * MS, *wp, pump_on))
            .unwrap();
        from = *wp;
    }
    plan
}

fn ticks(maps: &[JointMap; JOINT_COUNT], q: &[f64; JOINT_COUNT]) -> [u16; JOINT_COUNT] {
    core::array::from_fn(|j| maps[j].goal_ticks(q[j]))
}

fn max_tick_error(
    maps: &[JointMap; JOINT_COUNT],
    a: &[f64; JOINT_COUNT],
    b: &[f64; JOINT_COUNT],
) -> u16 {
    let (ta, tb) = (ticks(maps, a), ticks(maps, b));
    (0..JOINT_COUNT)
        .map(|j| ta[j].abs_diff(tb[j]))
        .max()
        .unwrap_or(0)
}

struct Cell {
    _dir: tempfile::TempDir,
    config: String,
    names: ServiceNames,
    cell: Proc,
    servo_loop: Proc,
    operator: Operator,
    maps: [JointMap; JOINT_COUNT],
    limits_rad_s: [f64; JOINT_COUNT],
}

fn start_cell(tag: &str, cell_args: &[&str]) -> Cell {
    let names = ServiceNames::isolated(tag).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().to_str().unwrap().to_owned();
    let config = test_cell_file(dir.path());
    let mut args = vec![
        "--config",
        &config,
        "--run-dir",
        &run_dir,
        "--namespace",
        names.namespace(),
    ];
    args.extend_from_slice(cell_args);
    let mut cell = Proc::spawn("virtual_cell", &args, dir.path().join("virtual_cell.log"));
    cell.wait_for_line("ready:", Duration::from_secs(20));
    let ports = Path::new(&run_dir).join("ports.toml");
    let ports = ports.to_str().unwrap().to_owned();
    let operator = Operator::new(&names);
    let mut servo_loop = Proc::spawn(
        "servo_loop",
        &[
            "--config",
            &config,
            "--ports",
            &ports,
            "--namespace",
            names.namespace(),
        ],
        dir.path().join("servo_loop.log"),
    );
    servo_loop.wait_for_line("ready:", Duration::from_secs(20));
    let cfg = CellConfig::load(&config).unwrap();
    let core = CoreConfig::from_cell(&cfg, &CoreOptions::default()).unwrap();
    Cell {
        _dir: dir,
        config,
        names,
        cell,
        servo_loop,
        operator,
        maps: core.joints,
        limits_rad_s: cfg.speed_limits_rad_s(),
    }
}

const WAYPOINTS: [[f64; JOINT_COUNT]; 5] = [
    [0.5, 0.3, 0.6, 0.2, -0.3, 0.4],
    [-0.4, 0.6, 0.9, -0.3, 0.2, -0.5],
    [0.8, -0.2, 0.4, 0.5, 0.5, 0.0],
    [0.0, 0.4, 1.0, 0.0, -0.4, 0.3],
    [0.2, 0.1, 0.3, 0.1, 0.1, 0.1],
];

#[test]
fn five_waypoints_with_corrupted_status_then_a_bus_outage() {
    let mut rig = start_cell(
        "servo-path",
        &[
            "--status-corrupt",
            "0.01",
            "--seed",
            "7",
            "--arduino-boot-ms",
            "300",
            "--no-camera",
        ],
    );
    let maps = rig.maps;
    let op = &mut rig.operator;
    op.until_status(Duration::from_secs(5), "holding", |s| {
        s.mode == ArmMode::Holding.code()
    });
    op.take_lease();
    let start = op.latest_state().position_rad;
    let dwell_ms = 600;
    let plan = plan_through(1, start, &WAYPOINTS, &rig.limits_rad_s, dwell_ms, (1, 3));
    let knots = plan.knots().unwrap().to_vec();
    op.states.clear();
    op.send(&plan);
    let duration_ms = knots.last().unwrap().t_ns / MS;
    op.watch(Duration::from_millis(duration_ms + 400));

    // Every sample of the plan, by plan time.
    let following: Vec<_> = op.states.iter().filter(|s| s.plan_id == 1).collect();
    assert!(
        following.len() as u64 > duration_ms * 8 / 10,
        "{} samples while following; servo_loop log:\n{}",
        following.len(),
        rig.servo_loop.log_text()
    );
    for s in &following {
        assert_eq!(s.mode, ArmMode::Following.code());
        for j in 0..JOINT_COUNT {
            let unit = maps[j].moving_speed_rad_s(1);
            assert!(
                s.speed_rad_s[j].abs() <= rig.limits_rad_s[j] + unit,
                "joint {j} at {} rad/s (t = {} ms)",
                s.speed_rad_s[j],
                s.plan_time_ns / MS
            );
            assert!(s.goal_speed_rad_s[j] <= rig.limits_rad_s[j]);
        }
    }
    // Each waypoint is reached before its dwell ends, within the band where the servos' P term
    // no longer beats their gears' stiction: at the factory P = 32 an MX-28 gives 0.158 * 32 of
    // full duty per rad, and Coulomb friction is 2.5 % of stall, so it may stop 3.4 ticks short.
    for (k, wp) in WAYPOINTS.iter().enumerate() {
        let end_ns = knots[2 * k + 2].t_ns;
        let best = following
            .iter()
            .filter(|s| s.plan_time_ns + 150 * MS >= end_ns && s.plan_time_ns <= end_ns)
            .map(|s| max_tick_error(&maps, &s.position_rad, wp))
            .min()
            .unwrap_or(u16::MAX);
        assert!(
            best <= 4,
            "waypoint {k}: {best} ticks off at the end of its dwell"
        );
    }
    // The pump was on from waypoint 1 to 3, and the gripper confirmed it.
    let end_of_dwell_2 = knots[6].t_ns;
    let at = following
        .iter()
        .find(|s| s.plan_time_ns >= end_of_dwell_2)
        .unwrap();
    assert_eq!((at.pump_on, at.pump_confirmed), (1, 1));
    // Done: holding at the last waypoint, the corrupted packets counted.
    let done = op.latest_state();
    assert_eq!((done.mode, done.plan_id), (ArmMode::Holding.code(), 0));
    assert!(max_tick_error(&maps, &done.position_rad, &WAYPOINTS[4]) <= 4);
    assert_eq!(done.pump_confirmed, 0);
    let status = op.until_status(Duration::from_secs(1), "after the plan", |_| true);
    assert_eq!(status.accepted_plans, 1);
    assert_eq!(status.rejected_plans, 0);
    assert!(status.checksum_errors > 0, "1 % corrupted: {status:?}");
    // Overruns are the host's to cause (and are counted); no other fault may stand.
    let standing = status.faults & !faults::DEADLINE_MISSED;
    assert_eq!(
        standing,
        0,
        "{:?}",
        faults::names(standing).collect::<Vec<_>>()
    );

    // The bus port closes for 200 ms.
    let before = op.latest_state().position_rad;
    // SAFETY: kill with a pid we spawned and a valid signal.
    unsafe { libc::kill(rig.cell.pid(), libc::SIGUSR1) };
    let lost = op.until_status(Duration::from_millis(500), "with BUS_LOST", |s| {
        s.faults & faults::BUS_LOST != 0
    });
    assert_eq!(lost.mode, ArmMode::Faulted.code());
    let back = op.until_status(Duration::from_secs(3), "holding again", |s| {
        s.mode == ArmMode::Holding.code() && s.faults & !faults::DEADLINE_MISSED == 0
    });
    assert!(back.stamp_ns - lost.stamp_ns >= 150 * MS);
    op.watch(Duration::from_millis(50));
    let held = op.latest_state();
    assert!(
        max_tick_error(&maps, &held.position_rad, &before) <= 1,
        "held where it was"
    );
    // And it follows plans again.
    let plan = plan_through(
        2,
        held.position_rad,
        &WAYPOINTS[..1],
        &rig.limits_rad_s,
        300,
        (9, 9),
    );
    op.send(&plan);
    let duration_ms = plan.knots().unwrap().last().unwrap().t_ns / MS;
    op.watch(Duration::from_millis(duration_ms + 300));
    let done = op.latest_state();
    assert_eq!((done.mode, done.plan_id), (ArmMode::Holding.code(), 0));
    assert!(max_tick_error(&maps, &done.position_rad, &WAYPOINTS[0]) <= 4);
    let status = op.until_status(Duration::from_secs(1), "after the second plan", |_| true);
    assert_eq!(status.accepted_plans, 2);

    assert_eq!(
        rig.servo_loop.stop(),
        Some(0),
        "servo_loop exits cleanly on SIGTERM"
    );
    assert_eq!(
        rig.cell.stop(),
        Some(0),
        "virtual_cell exits cleanly on SIGTERM"
    );
}

/// `latency_probe servo --plans` (issue 15: the loop's lateness measured while plans are being
/// checked): the probe takes the lease and sends 64-knot plans that hold the arm, the servo loop
/// checks and accepts them all while the probe measures, and the arm stays where it was.
#[test]
fn latency_probe_sends_plans_to_check_while_it_measures_and_the_arm_holds() {
    let mut rig = start_cell(
        "servo-probe-plans",
        &["--seed", "3", "--arduino-boot-ms", "300", "--no-camera"],
    );
    let mut probe =
        std::process::Command::new(system_tests::release_bin_dir().join("latency_probe"))
            .args([
                "--config",
                &rig.config,
                "--namespace",
                rig.names.namespace(),
                "servo",
                "--plans",
                "--seconds",
                "2",
                "--json",
            ])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
    // Watch the arm without claiming the lease (the probe must get it).
    let mut states = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(30);
    while probe.try_wait().unwrap().is_none() {
        assert!(Instant::now() < deadline, "the probe did not finish");
        while let Some(s) = rig.operator.state.receive().unwrap() {
            states.push(*s.payload());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let out = probe.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let plans = &v["plans"];
    let n = |k: &str| plans[k].as_u64().unwrap_or_else(|| panic!("{k}: {v}"));
    assert!(n("sent") >= 15, "a plan every 100 ms for 2 s: {plans}");
    assert_eq!(n("rejected"), 0, "{plans}");
    assert!(n("accepted") + 2 >= n("sent"), "{plans}");
    assert!(v["samples"].as_u64().unwrap() > 1500, "{v}");
    // The arm followed the probe's plans, and its goals stayed where it was: within a degree
    // (the plans hold the present reading, which gravity's sag and the backlash put a few
    // encoder ticks off the goal held before).
    assert!(
        states.iter().any(|s| s.mode() == Ok(ArmMode::Following)),
        "never following"
    );
    let first = states.first().expect("arm/state samples").goal_rad;
    for s in &states {
        for j in 0..JOINT_COUNT {
            assert!(
                (s.goal_rad[j] - first[j]).abs() < 0.0175,
                "joint {j} goal moved: {:?} -> {:?}",
                first,
                s.goal_rad
            );
        }
    }
    rig.servo_loop.stop();
    rig.cell.stop();
}
