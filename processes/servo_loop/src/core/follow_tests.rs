//! Plans: validation with every rejection reason, the newest valid plan winning, the lookahead
//! follower, the pump flags, and speed limits on random plans.

#![allow(clippy::needless_range_loop)] // per-joint index loops read best in these checks

use proptest::prelude::*;
use shared_types::{ArmMode, RejectCode, TrajectoryV2};
use trajectory::{Knot, Plan, TimeScaling};

use super::tests::{Rig, plan_at};
use super::*;

const MS: u64 = 1_000_000;

fn rejected(rig: &mut Rig, plan: TrajectoryV2) -> (RejectCode, String) {
    let before = rig.core.status.rejected_plans;
    let out = rig.step_with(&[plan], &[], &[]);
    assert_eq!(out.status.rejected_plans, before + 1, "not rejected");
    assert!(out.publish_status, "a refusal is published at once");
    let code = RejectCode::try_from(out.status.last_reject_code).unwrap();
    (code, out.status.last_reject_text().unwrap().to_owned())
}

#[test]
fn every_rejection_reason_is_reported_with_its_text() {
    let mut rig = Rig::new();
    let here = rig.position_rad();
    // Starting: no plans yet.
    let p = plan_at(1, rig.now_ns, &[(0, here, false)]);
    let (code, text) = rejected(&mut rig, p);
    assert_eq!(code, RejectCode::NotAccepting);
    assert!(text.contains("starting"), "{text}");
    let mut rig = rig.started();
    let now = rig.now_ns;
    let far = [0.5, 0.0, 0.0, 0.0, 0.0, 0.0];

    let mut p = plan_at(2, now, &[(0, here, false), (500, far, false)]);
    p.plan_id = 0;
    assert_eq!(rejected(&mut rig, p).0, RejectCode::Malformed);
    let mut p = plan_at(3, now, &[(0, here, false), (500, far, false)]);
    p.knots[1].q_rad[2] = f64::NAN;
    let (code, text) = rejected(&mut rig, p);
    assert_eq!(code, RejectCode::Malformed);
    assert!(text.contains("KnotV1.q_rad"), "{text}");
    let p = plan_at(
        4,
        now,
        &[(0, here, false), (500, far, false), (500, here, false)],
    );
    assert_eq!(rejected(&mut rig, p).0, RejectCode::Malformed);
    let p = plan_at(5, now, &[(10, here, false)]);
    let (code, text) = rejected(&mut rig, p);
    assert_eq!(code, RejectCode::Malformed);
    assert!(text.contains("first knot"), "{text}");

    // A ramp on a cubic plan, and a trapezoid ramp longer than half its segment.
    let mut p = plan_at(50, now, &[(0, here, false), (500, far, false)]);
    p.knots[0].ramp_ns = 100_000_000;
    let (code, text) = rejected(&mut rig, p);
    assert_eq!(code, RejectCode::Malformed);
    assert!(text.contains("knot 0 ramp 0.1 s"), "{text}");
    p.plan_id = 51;
    p.scaling = TimeScaling::Trapezoid as u8;
    p.knots[0].ramp_ns = 300_000_000;
    let (code, text) = rejected(&mut rig, p);
    assert_eq!(code, RejectCode::Malformed);
    assert!(
        text.contains("knot 0 ramp 0.3 s: half its segment is 0.25 s"),
        "{text}"
    );

    let old = rig.now_ns - 2_000 * MS;
    let p = plan_at(6, old, &[(0, here, false)]);
    let (code, text) = rejected(&mut rig, p);
    assert_eq!(code, RejectCode::Stale);
    assert!(text.contains("ms old"), "{text}");

    let mut beyond = here;
    beyond[1] = 2.3; // shoulder limit 125 deg = 2.18 rad
    let p = plan_at(7, rig.now_ns, &[(0, here, false), (5_000, beyond, false)]);
    let (code, text) = rejected(&mut rig, p);
    assert_eq!(code, RejectCode::JointLimit);
    assert!(text.contains("knot 1 joint 1"), "{text}");

    // The configured limit of the base, and the window the arm may take to reach a first knot.
    let limits = rig.core.config().limits.clone();
    let max_rad_s = limits.speed.max_rad_s[0];
    // A cubic peaks at 1.5 times its mean speed: 0.3 * limit rad in 200 ms peaks at 2.25 times
    // the limit.
    let mut fast = here;
    fast[0] += 0.3 * max_rad_s;
    let p = plan_at(8, rig.now_ns, &[(0, here, false), (200, fast, false)]);
    let (code, text) = rejected(&mut rig, p);
    assert_eq!(code, RejectCode::SpeedLimit);
    assert!(text.contains("segment 0 drives joint 0"), "{text}");
    assert!(
        text.contains(&format!("above its limit {max_rad_s} rad/s")),
        "{text}"
    );

    // The arm is twice the window's travel at the limit from the first knot (the window: one
    // lookahead).
    let window_rad = max_rad_s * limits.start_window_s;
    let mut away = here;
    away[0] += 2.0 * window_rad;
    let p = plan_at(9, rig.now_ns, &[(0, away, false), (2_000, away, false)]);
    let (code, text) = rejected(&mut rig, p);
    assert_eq!(code, RejectCode::StartMismatch);
    assert!(text.contains("joint 0"), "{text}");
    // Within the window is fine.
    away[0] = here[0] + 0.5 * window_rad;
    let out = rig.step_with(&[plan_at(10, rig.now_ns, &[(0, away, false)])], &[], &[]);
    assert_eq!(out.status.accepted_plans, 1);
    assert_eq!(out.status.rejected_plans, 11);
    assert_eq!(out.status.last_reject_plan_id, 9);
}

#[test]
fn the_newest_valid_plan_wins() {
    let mut rig = Rig::new().started();
    let here = rig.position_rad();
    let a = plan_at(11, rig.now_ns, &[(0, here, false), (2_000, here, true)]);
    let b = plan_at(12, rig.now_ns, &[(0, here, false), (1_000, here, false)]);
    let mut bad = b;
    bad.plan_id = 13;
    bad.knots[1].q_rad[0] = 100.0;
    let out = rig.step_with(&[a, b, bad], &[], &[]);
    assert_eq!(out.state.plan_id, 12);
    assert_eq!(out.status.accepted_plans, 2);
    assert_eq!(out.status.rejected_plans, 1);
    assert_eq!(rig.core.plan().unwrap().duration_s(), 1.0);
    // A plan mid-motion replaces the one being followed.
    for _ in 0..100 {
        rig.step();
    }
    let here = rig.position_rad();
    let c = plan_at(14, rig.now_ns, &[(0, here, false), (500, here, false)]);
    let out = rig.step_with(&[c], &[], &[]);
    assert_eq!((out.state.plan_id, out.state.plan_time_ns), (14, 0));
}

#[test]
fn the_follower_commands_the_lookahead_goal_and_speed_then_holds_at_the_end() {
    let mut rig = Rig::new().started();
    let here = rig.position_rad();
    let mut goal = here;
    goal[0] += 0.6;
    goal[3] -= 0.4;
    let knots = [(0, here, false), (1_000, goal, false)];
    let out = rig.step_with(&[plan_at(20, rig.now_ns, &knots)], &[], &[]);
    assert_eq!(out.state.mode, ArmMode::Following.code());
    let start_ns = rig.now_ns - MS;
    let reference = Plan::from_knots(
        &knots.map(|(t, q, p)| Knot {
            t_s: t as f64 / 1e3,
            q_rad: q,
            pump_on: p,
            ramp_s: 0.0,
        }),
        TimeScaling::Cubic,
    )
    .unwrap();
    let lookahead = rig.core.config().lookahead;
    let maps = rig.core.config().joints;
    let max_rad_s = *lookahead.max_speed_rad_s();
    let mut last = out;
    let mut caught_up = false;
    while rig.core.mode() == ArmMode::Following {
        let t_s = (rig.now_ns - start_ns) as f64 / 1e9;
        let out = rig.step();
        // The plan's command, its speed raised where the arm (as read this cycle) lags.
        let present = out.state.position_rad;
        let expected = lookahead.command_toward(&reference, t_s, &present);
        let plain = lookahead.command(&reference, t_s);
        if out.state.mode == ArmMode::Following.code() {
            assert_eq!(out.state.goal_rad, expected.goal_rad, "t = {t_s}");
            assert_eq!(expected.goal_rad, plain.goal_rad, "t = {t_s}");
        }
        for j in 0..JOINTS {
            assert_eq!(
                rig.bus.servos[j].goal_ticks,
                maps[j].goal_ticks(expected.goal_rad[j])
            );
            assert_eq!(
                rig.bus.servos[j].speed_units,
                maps[j].moving_speed(expected.speed_rad_s[j])
            );
            assert!(expected.speed_rad_s[j] >= plain.speed_rad_s[j]);
            assert!(out.state.goal_speed_rad_s[j] <= max_rad_s[j]);
            caught_up |= expected.speed_rad_s[j] > plain.speed_rad_s[j] + 1e-3;
        }
        last = out;
    }
    // The servos lag the plan and the follower made some of it up.
    assert!(caught_up);
    assert_eq!(last.state.mode, ArmMode::Holding.code());
    // Done once the time is up and every joint reads within 0.01 rad of the end, or a lookahead
    // later whatever the readings say.
    let elapsed_ms = (rig.now_ns - start_ns) / MS;
    let lookahead_ms = (lookahead.lookahead_s() * 1e3).round() as u64;
    assert!(
        (1_000..=1_002 + lookahead_ms).contains(&elapsed_ms),
        "{elapsed_ms}"
    );
    if elapsed_ms < 1_000 + lookahead_ms {
        for j in 0..JOINTS {
            assert!(
                (last.state.position_rad[j] - goal[j]).abs() <= 0.01,
                "joint {j}"
            );
        }
    }
    for _ in 0..400 {
        rig.step();
    }
    for j in 0..JOINTS {
        let reached = maps[j].goal_ticks(goal[j]);
        assert_eq!(rig.bus.ticks()[j], reached, "joint {j}");
    }
}

#[test]
fn pump_flags_fire_at_their_knots_and_actions_outside_plans() {
    let mut rig = Rig::new().started();
    let here = rig.position_rad();
    let mut down = here;
    down[1] += 0.2;
    let knots = [
        (0, here, false),
        (400, down, true),
        (700, down, true),
        (1_100, here, false),
    ];
    let first = rig.step_with(&[plan_at(30, rig.now_ns, &knots)], &[], &[]);
    let start_ns = rig.now_ns - MS;
    let mut fired = Vec::new();
    if let Some(on) = first.gripper_request {
        fired.push((0, on));
    }
    for _ in 0..1_300 {
        let t_ms = (rig.now_ns - start_ns) / MS;
        if let Some(on) = rig.step().gripper_request {
            fired.push((t_ms, on));
        }
    }
    assert_eq!(fired, [(400, true), (1_100, false)]);
    // From anyone but the lease holder a pump action is refused.
    let mut action = shared_types::GripperActionV2 {
        pump_on: 1,
        commander_id: 99,
        ..Default::default()
    };
    let out = rig.step_with(&[], &[], &[action]);
    assert_eq!(out.gripper_request, None);
    assert_eq!(out.status.rejected_commands, 1);
    assert!(
        out.status
            .last_command_reject_text()
            .unwrap()
            .contains("pump action: the arm is held by test (0x7)"),
        "{:?}",
        out.status.last_command_reject_text()
    );
    action.commander_id = super::tests::ME.0;
    let out = rig.step_with(&[], &[], &[action]);
    assert_eq!(out.gripper_request, Some(true));
    assert_eq!(out.state.pump_on, 1);
    let inputs = Inputs {
        gripper_events: &[GripperEvent::Confirmed(true)],
        ..Inputs::bus_only(BusRx::Up(&[]))
    };
    let out = rig.core.step(rig.now_ns, &inputs);
    assert_eq!(out.state.pump_confirmed, 1);
    let inputs = Inputs {
        gripper_events: &[GripperEvent::Silent],
        ..Inputs::bus_only(BusRx::Up(&[]))
    };
    let out = rig.core.step(rig.now_ns, &inputs);
    // The pump is on: a silent board latches the gripper hold too.
    assert_eq!(
        out.status.faults,
        shared_types::faults::GRIPPER_SILENT | shared_types::faults::GRIPPER_HOLD
    );
    assert_eq!(out.state.mode(), Ok(ArmMode::Faulted));
    assert_eq!(out.state.pump_confirmed, shared_types::PUMP_UNKNOWN);
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 24,
        rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5E_4701),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Random plans within the limits: accepted, never a commanded speed above a joint's
    /// configured limit (the follower's catch-up may go past the plan's 2.5 rad/s, never past
    /// that) or of 0 units, every goal tick inside the servo's range, the sim's speeds within the
    /// limits, and the arm ends within one tick of the last knot.
    #[test]
    fn random_plans_respect_the_speed_limits(
        targets in proptest::collection::vec(proptest::array::uniform6(-1.0f64..1.0), 1..4),
    ) {
        let mut rig = Rig::new().started();
        let here = rig.position_rad();
        let limits = trajectory::SpeedLimits::new([2.5; JOINTS]).unwrap();
        let start = trajectory::Waypoint { q_rad: here, pump_on: false };
        let waypoints: Vec<_> = targets
            .iter()
            .map(|q| trajectory::Waypoint { q_rad: *q, pump_on: false })
            .collect();
        let plan = Plan::through(&start, &waypoints, &limits, &Default::default()).unwrap();
        let mut wire = TrajectoryV2 { plan_id: 1, commander_id: super::tests::ME.0, stamp_ns: rig.now_ns, scaling: 1, ..Default::default() };
        for k in plan.knots() {
            wire.push_knot(shared_types::KnotV1::new((k.t_s * 1e9).round() as u64, k.q_rad, k.pump_on)).unwrap();
        }
        let out = rig.step_with(&[wire], &[], &[]);
        prop_assert_eq!(out.status.accepted_plans, 1);
        let maps = rig.core.config().joints;
        let max_rad_s = *rig.core.config().lookahead.max_speed_rad_s();
        let steps = (plan.duration_s() * 1e3) as usize + 300;
        for _ in 0..steps {
            let out = rig.step();
            for j in 0..JOINTS {
                prop_assert!(out.state.goal_speed_rad_s[j] <= max_rad_s[j]);
                let units = rig.bus.servos[j].speed_units;
                prop_assert!((1..=1023).contains(&units));
                prop_assert!(maps[j].moving_speed_rad_s(units) <= max_rad_s[j] + 1e-9);
                prop_assert!(rig.bus.servos[j].goal_ticks <= maps[j].model.max_position_ticks());
                let speed = rig.bus.servos[j].last_speed_ticks_ms.abs() * maps[j].model.rad_per_tick() * 1e3;
                prop_assert!(speed <= max_rad_s[j] + 1e-9, "joint {} at {} rad/s", j, speed);
            }
        }
        let last = plan.knots().last().unwrap().q_rad;
        for j in 0..JOINTS {
            let want = maps[j].goal_ticks(last[j]);
            prop_assert!(rig.bus.ticks()[j].abs_diff(want) <= 1, "joint {}", j);
        }
    }

    /// Any bytes in the reply window: no panic, and the schedule goes on.
    #[test]
    fn garbage_on_the_bus_never_breaks_the_core(
        windows in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..80), 1..60),
    ) {
        let mut core = Core::new(super::tests::config()).unwrap();
        for (i, rx) in windows.iter().enumerate() {
            let out = core.step(i as u64 * MS, &Inputs::bus_only(BusRx::Up(rx)));
            prop_assert!(out.read_joint.is_some());
            prop_assert!(out.status.validate().is_ok());
        }
    }
}
