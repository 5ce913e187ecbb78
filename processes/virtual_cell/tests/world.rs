//! Process tests of the world half: the real binary with its rigid-body world, the arm driven over
//! the servo pty with goals from the kinematics, the pump over the gripper pty, the result read on
//! `sim/truth` and in the run directory's `world_events.jsonl` and `world_summary.json`.
//!
//! (The test reads `sim/truth` to aim at a block: tests may; a planner must not.)
#![allow(clippy::expect_used, clippy::unwrap_used)] // test helpers outside #[test] fns

mod common;

use std::io::{Read, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use common::{Cell, open_bus, transact};
use dynamixel::model::Model;
use dynamixel::proto1::{Instruction, Status};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use kinematics::{Joints, grasp, ik};
use rt_config::CellConfig;
use rt_config::timer::monotonic_ns;
use serde_json::Value;
use shared_types::services::{self, ServiceNames};
use shared_types::{BlockColor, BlockDetectionsV1, BlockV1};

const SIZE: f64 = 35.0;

fn cell_config() -> CellConfig {
    CellConfig::load(common::workspace().join("config/cell.toml")).unwrap()
}

/// The arm over the servo bus: goals from motor-frame joints, waits on the present positions.
struct Arm {
    port: serialport::TTYPort,
    config: CellConfig,
    at: Joints,
}

impl Arm {
    fn new(path: &str, config: CellConfig, start: Joints) -> Arm {
        let mut port = open_bus(path);
        for (i, id) in config.servo_ids().into_iter().enumerate() {
            // The test sends raw goals (no servo loop to feed the sag forward): the MX-28s get an
            // I gain, so their firmware integrates the arm's weight and stiction away.
            if virtual_cell::setup::model_of(config.joints()[i].model) == Model::Mx28 {
                let (bytes, _) = transact(
                    &mut port,
                    Instruction::Write {
                        id,
                        address: 27,
                        data: &[32],
                    },
                )
                .expect("an I-gain ack");
                assert!(Status::decode(&bytes).unwrap().errors.is_empty());
            }
            let (bytes, _) = transact(
                &mut port,
                Instruction::Write {
                    id,
                    address: 24,
                    data: &[1],
                },
            )
            .expect("a torque-enable ack");
            assert!(Status::decode(&bytes).unwrap().errors.is_empty());
        }
        Arm {
            port,
            config,
            at: start,
        }
    }

    fn ticks(&self, q: &Joints) -> [u16; 6] {
        std::array::from_fn(|i| {
            let j = &self.config.joints()[i];
            virtual_cell::setup::model_of(j.model)
                .rad_to_ticks(j.servo_from_joint_rad(q[i]))
                .unwrap()
        })
    }

    /// Goals `q` at `speed_rad_s`, then waits until every servo is within 3 ticks of its goal.
    fn go(&mut self, q: &Joints, speed_rad_s: f64) {
        let goals = self.ticks(q);
        for (i, id) in self.config.servo_ids().into_iter().enumerate() {
            let model = virtual_cell::setup::model_of(self.config.joints()[i].model);
            let speed = model.moving_speed_from_rad_s(speed_rad_s).unwrap();
            let data = [
                goals[i] as u8,
                (goals[i] >> 8) as u8,
                speed as u8,
                (speed >> 8) as u8,
            ];
            let (bytes, _) = transact(
                &mut self.port,
                Instruction::Write {
                    id,
                    address: 30,
                    data: &data,
                },
            )
            .expect("a goal ack");
            assert!(Status::decode(&bytes).unwrap().errors.is_empty());
        }
        let deadline = Instant::now() + Duration::from_secs(20);
        'wait: loop {
            assert!(Instant::now() < deadline, "the arm did not reach {q:?}");
            std::thread::sleep(Duration::from_millis(5));
            for (i, id) in self.config.servo_ids().into_iter().enumerate() {
                let Some((bytes, _)) = transact(
                    &mut self.port,
                    Instruction::Read {
                        id,
                        address: 36,
                        length: 2,
                    },
                ) else {
                    continue 'wait;
                };
                let at = Status::decode(&bytes).unwrap().word(0).unwrap();
                if at.abs_diff(goals[i]) > 3 {
                    continue 'wait;
                }
            }
            break;
        }
        self.at = *q;
    }

    /// Joint-space move in `steps` goals from where the arm is to `to`.
    fn go_joints(&mut self, to: &Joints, steps: usize, speed_rad_s: f64) {
        let from = self.at;
        for k in 1..=steps {
            let f = k as f64 / steps as f64;
            let q: Joints = std::array::from_fn(|i| from[i] + (to[i] - from[i]) * f);
            self.go(&q, speed_rad_s);
        }
    }

    /// IK of a top-down cup at `p` with `yaw` (any quarter turn), the base turned less than a
    /// quarter turn (not reaching back over it), nearest to where the arm is.
    fn top_down(&self, p: [f64; 3], yaw: f64) -> Joints {
        grasp::top_down_quarter_turns(p, yaw)
            .iter()
            .filter_map(|pose| ik::solve(self.config.arm(), pose, &self.at).ok())
            .flat_map(|s| s.as_slice().to_vec())
            .map(|s| s.q_rad)
            .filter(|q| q[0].abs() < std::f64::consts::FRAC_PI_2)
            .min_by(|a, b| {
                let d = |q: &Joints| {
                    q.iter()
                        .zip(&self.at)
                        .map(|(x, y)| (x - y).abs())
                        .sum::<f64>()
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap_or_else(|| panic!("no top-down IK at {p:?}"))
    }

    /// A straight top-down line of the cup from `from` to `to` in `steps` goals.
    fn line(&mut self, from: [f64; 3], to: [f64; 3], yaw: f64, steps: usize, speed_rad_s: f64) {
        for k in 1..=steps {
            let f = k as f64 / steps as f64;
            let p: [f64; 3] = std::array::from_fn(|i| from[i] + (to[i] - from[i]) * f);
            let q = self.top_down(p, yaw);
            self.go(&q, speed_rad_s);
        }
    }

    /// Turns the base joint alone to `q1` (the upright arm turns on its axis).
    fn base_to(&mut self, q1: f64, speed_rad_s: f64) {
        let mut q = self.at;
        q[0] = q1;
        self.go(&q, speed_rad_s);
    }
}

/// The test's side of sim/truth.
struct Truth {
    sub: Subscriber<ipc::Service, BlockDetectionsV1, ()>,
    // Dropped last.
    _node: Node<ipc::Service>,
}

impl Truth {
    fn open(names: &ServiceNames) -> Truth {
        let node = proc_shell::node().unwrap();
        let q = services::SIM_TRUTH_QOS;
        let service = q
            .apply(
                node.service_builder(names.sim_truth())
                    .publish_subscribe::<BlockDetectionsV1>(),
            )
            .open_or_create()
            .unwrap();
        let sub = q
            .apply_subscriber(service.subscriber_builder())
            .create()
            .unwrap();
        Truth { sub, _node: node }
    }

    /// Every sample that arrived since the last call, in order.
    fn drain(&mut self) -> Vec<BlockDetectionsV1> {
        let mut out = Vec::new();
        while let Some(s) = self.sub.receive().unwrap() {
            out.push(*s.payload());
        }
        out
    }

    /// The first sample stamped at or after `after_ns`.
    fn next(&mut self, after_ns: u64, timeout: Duration) -> BlockDetectionsV1 {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(t) = self
                .drain()
                .into_iter()
                .rev()
                .find(|t| t.stamp_ns >= after_ns)
            {
                return t;
            }
            assert!(
                Instant::now() < deadline,
                "no truth stamped after {after_ns}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

fn block_of(t: &BlockDetectionsV1, color: BlockColor) -> BlockV1 {
    *t.blocks()
        .unwrap()
        .iter()
        .find(|b| b.color() == Ok(color))
        .unwrap_or_else(|| panic!("no {color:?} in the truth"))
}

/// The event log's lines.
fn events(run_dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(run_dir.join("world_events.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// SIGTERM, exit 0, and the summary the world left.
fn stop_and_summary(mut cell: Cell) -> Value {
    let status = cell.stop();
    assert_eq!(status.code(), Some(0), "{}", cell.log());
    let path = cell.run_dir().join("world_summary.json");
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert!(
        !cell.run_dir().join("world_summary.json.tmp").exists(),
        "the summary is renamed into place"
    );
    let log = cell.log();
    assert!(
        log.contains("world thread: stopped; summary written"),
        "{log}"
    );
    summary
}

#[test]
fn the_cup_picks_a_block_lifts_it_and_lets_go_after_the_release_delay() {
    let names = ServiceNames::isolated("vc-world-pick").unwrap();
    let config = cell_config();
    let release_ns = u64::from(config.gripper().release_delay_ms) * 1_000_000;
    let cell = Cell::start_camera(&[
        "--namespace",
        names.namespace(),
        "--scene-seed",
        "21",
        "--return-delay-us",
        "0",
        "--arduino-boot-ms",
        "100",
    ]);
    let mut truth = Truth::open(&names);
    let first = truth.next(0, Duration::from_secs(60));
    let blocks = first.blocks().unwrap().to_vec();
    assert_eq!(blocks.len(), 8, "{blocks:?}");
    let mut arm = Arm::new(&cell.ports.servo_bus, config.clone(), [0.0; 6]);
    // The target: the reachable block farthest from its neighbours (the arm comes down alone).
    let clearance = |b: &BlockV1| {
        blocks
            .iter()
            .filter(|o| o.color != b.color)
            .map(|o| (o.x_mm - b.x_mm).hypot(o.y_mm - b.y_mm))
            .fold(f64::INFINITY, f64::min)
    };
    // The seed's arm reaches top-down only to ~230 mm, and less the higher the cup: the target
    // must be reachable at its top and 40 mm above it.
    let target = *blocks
        .iter()
        .filter(|b| {
            [0.5, 40.0].iter().all(|dz| {
                grasp::top_down_quarter_turns([b.x_mm, b.y_mm, b.z_mm + dz], b.yaw_rad)
                    .iter()
                    .filter_map(|p| ik::solve(config.arm(), p, &[0.0; 6]).ok())
                    .any(|s| {
                        s.iter()
                            .any(|s| s.q_rad[0].abs() < std::f64::consts::FRAC_PI_2)
                    })
            })
        })
        .filter(|b| clearance(b) > 70.0)
        // ... and out from the base, where the camera above the base sees past the forearm.
        .max_by(|a, b| a.x_mm.hypot(a.y_mm).total_cmp(&b.x_mm.hypot(b.y_mm)))
        .unwrap();
    let color = target.color().unwrap();
    let (x, y, top, yaw) = (target.x_mm, target.y_mm, target.z_mm, target.yaw_rad);
    assert!((top - SIZE).abs() < 0.5, "{target:?}");
    eprintln!("target {color:?} at ({x:.1}, {y:.1}), yaw {yaw:.3} rad");

    // Over it: the base first, then down to 40 mm above its top, then a straight line to it.
    let high = [x, y, top + 40.0];
    let q_high = arm.top_down(high, yaw);
    arm.base_to(q_high[0], 1.5);
    arm.go_joints(&q_high, 6, 1.5);
    let touch = [x, y, top + 0.5];
    arm.line(high, touch, yaw, 10, 0.8);

    // The pump on over the gripper pty: the cup grips.
    let mut gripper = serialport::new(&cell.ports.gripper, 115_200)
        .timeout(Duration::from_millis(50))
        .open_native()
        .unwrap();
    let mut said = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    while !said.ends_with(b"READY\n") {
        assert!(Instant::now() < deadline, "no READY: {said:?}");
        let mut buf = [0u8; 32];
        if let Ok(n) = gripper.read(&mut buf) {
            said.extend_from_slice(&buf[..n]);
        }
    }
    gripper.write_all(b"1").unwrap();
    let pump_on = monotonic_ns();
    let deadline = Instant::now() + Duration::from_secs(10);
    while !events(&cell.run_dir())
        .iter()
        .any(|e| e["event"] == "grasped" && e["color"] == color.name())
    {
        assert!(
            Instant::now() < deadline,
            "no grasp: {:?}\n{}",
            events(&cell.run_dir()),
            cell.log()
        );
        std::thread::sleep(Duration::from_millis(10));
    }

    // Lift 40 mm: the block rises with the cup in the truth.
    let lifted = [x, y, top + 40.0];
    arm.line(touch, lifted, yaw, 6, 1.0);
    let up = block_of(&truth.next(monotonic_ns(), Duration::from_secs(10)), color);
    assert!(up.z_mm > top + 35.0, "{up:?}");
    assert!((up.x_mm - x).hypot(up.y_mm - y) < 5.0, "{up:?}");
    assert_eq!(up.layer, 2, "{up:?}");
    // Pump off: it stays up while the seal leaks (the world's vacuum model: 0.2 to 0.5 s,
    // rexarm-cell.md), then falls to the board.
    truth.drain();
    let pump_off = monotonic_ns();
    gripper.write_all(b"0").unwrap();
    let mut seen = Vec::new();
    let until = pump_off + release_ns + 1_000_000_000;
    let deadline = Instant::now() + Duration::from_secs(30);
    while seen
        .last()
        .is_none_or(|t: &BlockDetectionsV1| t.stamp_ns < until)
    {
        assert!(Instant::now() < deadline, "truth stopped");
        seen.extend(truth.drain());
        std::thread::sleep(Duration::from_millis(5));
    }
    let held: Vec<f64> = seen
        .iter()
        .filter(|t| t.stamp_ns < pump_off + 150_000_000)
        .map(|t| block_of(t, color).z_mm)
        .collect();
    assert!(!held.is_empty());
    assert!(held.iter().all(|z| *z > top + 35.0), "{held:?}");
    let fallen = block_of(seen.last().unwrap(), color);
    assert!(
        (fallen.z_mm - top).abs() < 2.0 && fallen.layer == 1,
        "{fallen:?}"
    );
    let log = events(&cell.run_dir());
    let t_of = |kind: &str| {
        log.iter()
            .find(|e| e["event"] == kind && e["color"] == color.name())
            .and_then(|e| e["t_ns"].as_u64())
            .unwrap_or_else(|| panic!("no {kind} in {log:?}"))
    };
    let grasped = t_of("grasped");
    let released = t_of("released");
    assert!(
        grasped >= pump_on.saturating_sub(5_000_000),
        "{grasped} vs {pump_on}"
    );
    let delay_ms = (released as f64 - pump_off as f64) / 1e6;
    eprintln!("released {delay_ms:.1} ms after the pump-off byte (release delay {release_ns} ns)");
    // The seal's leak decides the release (the grip here, set by raw goals, is off centre by the
    // servos' few ticks: a shorter release than the centred 0.35 s): within the cell's 0.2 to
    // 0.5 s plus the Arduino's wake-up.
    assert!(
        released >= pump_off + 150_000_000 && released < pump_off + 750_000_000,
        "{delay_ms} ms"
    );
    assert!(!log.iter().any(|e| e["event"] == "dropped"), "{log:?}");

    drop(gripper);
    drop(arm);
    // The summary names this process, and only this one, as a reader of sim/truth.
    let pid = std::process::id();
    let summary = stop_and_summary(cell);
    drop(truth);
    assert_eq!(summary["counts"]["grasped"], 1, "{summary}");
    assert_eq!(summary["counts"]["released"], 1, "{summary}");
    assert_eq!(summary["counts"]["dropped"], 0, "{summary}");
    assert_eq!(summary["held"], Value::Null);
    let readers = summary["truth_readers"].as_array().unwrap();
    assert_eq!(readers.len(), 1, "{summary}");
    assert_eq!(
        readers[0]["pid"].as_u64(),
        Some(u64::from(pid)),
        "{summary}"
    );
    assert_eq!(summary["blocks"].as_array().unwrap().len(), 8);
    assert!(summary["steps"].as_u64().unwrap() > 1000, "{summary}");
}

#[test]
fn an_arm_sweep_through_a_block_is_logged_as_a_knock() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(
        &scene,
        "[[block]]\ncolor = \"blue\"\nx_mm = 170\ny_mm = 0\n\
         [[block]]\ncolor = \"pink\"\nx_mm = -150\ny_mm = 100\n\
         [[block]]\ncolor = \"red\"\nx_mm = -150\ny_mm = 100\nlayer = 1\n",
    )
    .unwrap();
    // No camera: the world runs on its own, its log and summary in the run directory.
    let cell = Cell::start_with(&[
        "--no-camera",
        "--scene",
        scene.to_str().unwrap(),
        "--return-delay-us",
        "0",
    ]);
    let deadline = Instant::now() + Duration::from_secs(60);
    while !cell.log().contains("ready:") {
        assert!(Instant::now() < deadline, "{}", cell.log());
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        cell.log().contains("the world stepping at 1 kHz"),
        "{}",
        cell.log()
    );
    let mut arm = Arm::new(&cell.ports.servo_bus, cell_config(), [0.0; 6]);
    // Down beside the block at -0.6 rad, the cup 15 mm above the board ...
    let (r, a) = (170.0, -0.6f64);
    let high = [r * a.cos(), r * a.sin(), 70.0];
    let low = [r * a.cos(), r * a.sin(), 15.0];
    let q_high = arm.top_down(high, a);
    arm.base_to(q_high[0], 1.5);
    arm.go_joints(&q_high, 6, 1.5);
    arm.line(high, low, a, 6, 1.0);
    assert!(
        !events(&cell.run_dir())
            .iter()
            .any(|e| e["event"] == "knocked"),
        "{:?}",
        events(&cell.run_dir())
    );
    // ... then the base swings 1.2 rad through it.
    let mut q = arm.at;
    q[0] += 1.2;
    arm.go(&q, 1.5);
    let deadline = Instant::now() + Duration::from_secs(10);
    let knock = loop {
        if let Some(e) = events(&cell.run_dir())
            .into_iter()
            .find(|e| e["event"] == "knocked")
        {
            break e;
        }
        assert!(Instant::now() < deadline, "no knock: {}", cell.log());
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(knock["color"], "blue", "{knock}");
    assert_eq!(knock["cause"], "arm", "{knock}");
    assert!(knock["moved_mm"].as_f64().unwrap() > 3.0, "{knock}");
    std::thread::sleep(Duration::from_millis(500));
    drop(arm);
    let summary = stop_and_summary(cell);
    assert!(
        summary["counts"]["knocked"].as_u64().unwrap() >= 1,
        "{summary}"
    );
    let blue = &summary["blocks"][0];
    assert_eq!(blue["color"], "blue");
    let c = blue["centre_mm"].as_array().unwrap();
    let moved = (c[0].as_f64().unwrap() - 170.0).hypot(c[1].as_f64().unwrap());
    assert!(moved > 10.0, "{summary}");
    // The two-block stack away from the sweep still stands; the stack site is empty.
    assert_eq!(
        summary["stack"]["colors"],
        serde_json::json!([]),
        "{summary}"
    );
    assert!(summary["truth_readers"].as_array().unwrap().is_empty());
}
