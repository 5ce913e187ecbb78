//! The guard: the whole motion check (path, acceleration, stamps, replays, junction), the lease,
//! who may clear an e-stop, and the smooth stops (on `Stop`, a lapsed lease, a silent gripper).
//! A refusal never moves the arm: the goals on the wire stay where they were.

use shared_types::{ArmCommandKind, ArmCommandV2, ArmMode, RejectCode, TrajectoryV2};

use super::tests::{ME, Rig, plan_at};
use super::*;

const MS: u64 = 1_000_000;
const OTHER: (u64, &str) = (0x99, "intruder");

fn goals(rig: &Rig) -> [u16; JOINTS] {
    core::array::from_fn(|j| rig.bus.servos[j].goal_ticks)
}

/// Sends `plan`, expects a refusal with `code`, and that no goal on the wire moved over the next
/// 50 ms; returns the reason.
fn refused(rig: &mut Rig, plan: TrajectoryV2, code: RejectCode) -> String {
    let before = goals(rig);
    let rejected = rig.core.status.rejected_plans;
    let out = rig.step_with(&[plan], &[], &[]);
    assert_eq!(out.status.rejected_plans, rejected + 1, "not refused");
    let got = RejectCode::try_from(out.status.last_reject_code).unwrap();
    let text = out.status.last_reject_text().unwrap().to_owned();
    assert_eq!(got, code, "{text}");
    for _ in 0..50 {
        rig.step();
    }
    assert_eq!(
        goals(rig),
        before,
        "the arm moved on a refused plan: {text}"
    );
    assert_eq!(rig.core.mode(), ArmMode::Holding);
    text
}

fn command_from(rig: &mut Rig, who: (u64, &str), kind: ArmCommandKind) -> Outputs {
    let c = ArmCommandV2::new(1, rig.now_ns, who, kind).with_lease_ms(1_000);
    rig.step_with(&[], &[c], &[])
}

#[test]
fn a_plan_into_the_board_is_refused_naming_the_link_and_the_time() {
    let mut rig = Rig::new().started();
    let here = rig.position_rad();
    let down = [0.0, 1.5, 1.5, 0.0, 0.0, 0.0];
    let p = plan_at(10, rig.now_ns, &[(0, here, false), (3_000, down, false)]);
    let text = refused(&mut rig, p, RejectCode::Workspace);
    assert!(text.contains("below the board"), "{text}");
    assert!(text.contains(" s "), "names the time into the plan: {text}");
}

#[test]
fn a_plan_folding_the_arm_into_its_base_is_refused() {
    let mut rig = Rig::new().started();
    let here = rig.position_rad();
    // Shoulder back and elbow folded: the forearm comes down onto the turret.
    let folded = [0.0, -1.738, -2.094, 0.0, -2.0, 0.0];
    let p = plan_at(10, rig.now_ns, &[(0, here, false), (3_000, folded, false)]);
    let text = refused(&mut rig, p, RejectCode::Workspace);
    assert!(text.contains("apart") || text.contains("board"), "{text}");
}

#[test]
fn ten_times_the_acceleration_is_refused() {
    let mut rig = Rig::new().started();
    let here = rig.position_rad();
    // A cubic peaks at 6 dq / T^2: 0.045 rad in 15 ms is 1200 rad/s^2 (10x the 120 of the
    // cell) at 4.5 rad/s, just within the speed limit.
    let mut there = here;
    there[0] += 0.045;
    let p = plan_at(10, rig.now_ns, &[(0, here, false), (15, there, false)]);
    let text = refused(&mut rig, p, RejectCode::AccelLimit);
    assert!(text.contains("segment 0 accelerates joint 0"), "{text}");
    assert!(text.contains("over 120.0"), "{text}");
}

#[test]
fn a_stamp_in_the_future_is_refused_and_u64_max_is_not_forever_fresh() {
    let mut rig = Rig::new().started();
    let here = rig.position_rad();
    let p = plan_at(10, u64::MAX, &[(0, here, false), (500, here, false)]);
    let text = refused(&mut rig, p, RejectCode::FutureStamp);
    assert!(text.contains("in the future"), "{text}");
    let p = plan_at(
        11,
        rig.now_ns + 100 * MS,
        &[(0, here, false), (500, here, false)],
    );
    refused(&mut rig, p, RejectCode::FutureStamp);
    // Within the tolerance it is taken.
    let p = plan_at(
        12,
        rig.now_ns + 5 * MS,
        &[(0, here, false), (500, here, false)],
    );
    assert_eq!(rig.step_with(&[p], &[], &[]).status.accepted_plans, 1);
}

#[test]
fn a_replayed_or_older_plan_is_refused() {
    let mut rig = Rig::new().started();
    let here = rig.position_rad();
    let mut moved = here;
    moved[0] += 0.2;
    let p = plan_at(20, rig.now_ns, &[(0, here, false), (300, moved, false)]);
    assert_eq!(rig.step_with(&[p], &[], &[]).status.accepted_plans, 1);
    rig.until(ArmMode::Holding, 1_000);
    let mut again = p;
    again.stamp_ns = rig.now_ns;
    again.knots[0].q_rad = rig.position_rad();
    let text = refused(&mut rig, again, RejectCode::Replay);
    assert!(text.contains("last plan was 20"), "{text}");
    let mut older = again;
    older.plan_id = 19;
    refused(&mut rig, older, RejectCode::Replay);
}

#[test]
fn plans_and_commands_of_anyone_but_the_lease_holder_are_refused() {
    let mut rig = Rig::new().started();
    let here = rig.position_rad();
    let mut p = plan_at(10, rig.now_ns, &[(0, here, false), (500, here, false)]);
    p.commander_id = OTHER.0;
    let text = refused(&mut rig, p, RejectCode::NotLeaseHolder);
    assert!(text.contains("held by test (0x7)"), "{text}");
    // Taking a lease someone holds is refused, naming the holder.
    let out = command_from(&mut rig, OTHER, ArmCommandKind::TakeLease);
    assert_eq!(out.status.lease_holder_id, ME.0);
    let text = out.status.last_command_reject_text().unwrap();
    assert!(text.contains("intruder: the arm is held by test"), "{text}");
    // Torque off from the intruder is refused too.
    let out = command_from(&mut rig, OTHER, ArmCommandKind::DisableTorque);
    assert_eq!(out.state.mode(), Ok(ArmMode::Holding));
    // Once released, nobody holds it and plans are refused until it is taken again.
    let out = command_from(&mut rig, ME, ArmCommandKind::ReleaseLease);
    assert_eq!(out.status.lease_holder_id, 0);
    let p = plan_at(11, rig.now_ns, &[(0, here, false), (500, here, false)]);
    let text = refused(&mut rig, p, RejectCode::NotLeaseHolder);
    assert!(text.contains("nobody holds the lease"), "{text}");
}

#[test]
fn anyone_may_estop_but_only_the_holder_clears_it_and_only_when_safe() {
    let mut rig = Rig::new().started();
    let out = command_from(&mut rig, OTHER, ArmCommandKind::Estop);
    assert_eq!(out.state.mode(), Ok(ArmMode::Estopped));
    for kind in [ArmCommandKind::Resume, ArmCommandKind::EnableTorque] {
        let out = command_from(&mut rig, OTHER, kind);
        assert_eq!(out.state.mode(), Ok(ArmMode::Estopped), "{kind} cleared it");
        let text = out.status.last_command_reject_text().unwrap();
        assert!(text.contains("held by test"), "{text}");
    }
    // The holder, while a servo reports an overload: refused.
    rig.bus.servos[2].errors = dynamixel::proto1::StatusErrors::OVERLOAD;
    for _ in 0..12 {
        rig.step();
    }
    let out = command_from(&mut rig, ME, ArmCommandKind::Resume);
    assert_eq!(out.state.mode(), Ok(ArmMode::Estopped));
    let text = out.status.last_command_reject_text().unwrap();
    assert!(text.contains("not safe yet: servo of joint 2"), "{text}");
    rig.bus.servos[2].errors = dynamixel::proto1::StatusErrors::empty();
    for _ in 0..12 {
        rig.step();
    }
    command_from(&mut rig, ME, ArmCommandKind::Resume);
    rig.until(ArmMode::Holding, 10);
}

/// Runs a 2 s plan of the base from rest to +1.2 rad and back to `here`; returns the core's
/// commanded speeds of the base per cycle for `cycles` cycles after `hook` runs at cycle `at`.
fn with_plan(rig: &mut Rig, at: usize, hook: impl Fn(&mut Rig)) -> Vec<(f64, f64, u8)> {
    let here = rig.position_rad();
    let mut far = here;
    far[0] += 1.2;
    let p = plan_at(30, rig.now_ns, &[(0, here, false), (2_000, far, false)]);
    assert_eq!(rig.step_with(&[p], &[], &[]).status.accepted_plans, 1);
    let mut trace = Vec::new();
    for cycle in 0..2_600 {
        if cycle == at {
            hook(rig);
        }
        let out = rig.step();
        trace.push((
            out.state.goal_rad[0],
            out.state.goal_speed_rad_s[0],
            out.state.mode,
        ));
    }
    trace
}

fn assert_smooth_stop(trace: &[(f64, f64, u8)], from: usize, plan_end_rad: f64) {
    let held = trace.last().unwrap();
    assert_eq!(held.2, ArmMode::Holding.code());
    assert!(
        held.0 < plan_end_rad - 0.1,
        "stopped short of the plan's end: {held:?}"
    );
    // The commanded speed falls without a jump: at most the pump-off bound's 120 rad/s^2 a
    // cycle (0.12 rad/s), plus the register's rounding.
    for pair in trace[from..].windows(2) {
        let step = (pair[1].1 - pair[0].1).abs();
        assert!(step < 0.12 + 0.02, "speed stepped by {step}: {pair:?}");
    }
    // It comes to rest within the time the bound allows (the plan's peak 0.9 rad/s / 120).
    let rest = trace[from..]
        .iter()
        .position(|s| s.2 == ArmMode::Holding.code())
        .unwrap();
    assert!(rest < 100, "took {rest} cycles to stop");
}

#[test]
fn stop_from_anyone_brings_the_plan_to_a_smooth_stop_on_its_path() {
    let mut rig = Rig::new().started();
    let end = rig.position_rad()[0] + 1.2;
    let trace = with_plan(&mut rig, 800, |rig| {
        let c = ArmCommandV2::new(1, rig.now_ns, OTHER, ArmCommandKind::Stop);
        rig.step_with(&[], &[c], &[]);
    });
    assert_smooth_stop(&trace, 800, end);
}

#[test]
fn a_plan_whose_commander_goes_quiet_stops_when_its_lease_lapses() {
    let mut rig = Rig::new().started();
    // A short lease: 300 ms after the plan was taken, nothing renewed it.
    rig.step_with(
        &[],
        &[ArmCommandV2::new(2, rig.now_ns, ME, ArmCommandKind::TakeLease).with_lease_ms(300)],
        &[],
    );
    let end = rig.position_rad()[0] + 1.2;
    let trace = with_plan(&mut rig, usize::MAX, |_| {});
    let lapse = trace
        .iter()
        .position(|s| s.2 == ArmMode::Holding.code())
        .unwrap();
    assert!((250..450).contains(&lapse), "stopped at {lapse} ms");
    assert_smooth_stop(&trace, 290, end);
    assert!(rig.core.lease().is_none());
}

#[test]
fn a_replacement_that_would_step_the_velocity_is_refused() {
    let mut rig = Rig::new().started();
    let here = rig.position_rad();
    let mut far = here;
    far[0] += 1.2;
    let p = plan_at(30, rig.now_ns, &[(0, here, false), (2_000, far, false)]);
    rig.step_with(&[p], &[], &[]);
    for _ in 0..1_000 {
        rig.step();
    }
    // Mid-move at 0.9 rad/s, a plan from rest where the arm is.
    let now_q = rig.position_rad();
    let p = plan_at(31, rig.now_ns, &[(0, now_q, false), (2_000, here, false)]);
    let out = rig.step_with(&[p], &[], &[]);
    assert_eq!(out.status.last_reject_code().unwrap(), RejectCode::Junction);
    let text = out.status.last_reject_text().unwrap();
    assert!(text.contains("joint 0 would step from 0.9"), "{text}");
    assert_eq!(out.state.plan_id, 30, "the plan in progress goes on");
}

#[test]
fn a_silent_gripper_with_the_pump_on_stops_and_holds_until_the_holder_resumes() {
    let mut rig = Rig::new().started();
    let here = rig.position_rad();
    let mut far = here;
    far[0] += 1.2;
    let p = plan_at(30, rig.now_ns, &[(0, here, true), (2_000, far, true)]);
    rig.step_with(&[p], &[], &[]);
    for _ in 0..800 {
        rig.step();
    }
    let silent = Inputs {
        gripper_events: &[GripperEvent::Silent],
        ..Inputs::bus_only(BusRx::Up(&[]))
    };
    rig.core.step(rig.now_ns, &silent);
    let out = rig.until(ArmMode::Faulted, 5);
    assert!(out.status.faults & shared_types::faults::GRIPPER_SILENT != 0);
    for _ in 0..300 {
        rig.step();
    }
    assert!(rig.core.plan().is_none(), "stopped, not run to its end");
    assert!(rig.position_rad()[0] < far[0] - 0.1);
    // Resume is refused while the board is silent; taken once it answers.
    let out = command_from(&mut rig, ME, ArmCommandKind::Resume);
    assert_eq!(out.state.mode(), Ok(ArmMode::Faulted));
    let back = Inputs {
        gripper_events: &[GripperEvent::Confirmed(true)],
        ..Inputs::bus_only(BusRx::Up(&[]))
    };
    rig.core.step(rig.now_ns, &back);
    command_from(&mut rig, ME, ArmCommandKind::Resume);
    rig.until(ArmMode::Holding, 10);
}

#[test]
fn the_checker_thread_verdicts_are_admitted_like_inline_plans() {
    let mut rig = Rig::new().started();
    let here = rig.position_rad();
    let mut checker = PlanChecker::new(rig.core.config().limits.clone()).unwrap();
    let good = plan_at(40, rig.now_ns, &[(0, here, false), (500, here, false)]);
    let verdict = checker.check(&good, rig.now_ns);
    assert!(matches!(verdict, Verdict::Passed(_)));
    let inputs = Inputs {
        verdicts: core::slice::from_ref(&verdict),
        ..Inputs::bus_only(BusRx::Up(&[]))
    };
    let out = rig.core.step(rig.now_ns, &inputs);
    assert_eq!(out.state.plan_id, 40);
    let mut bad = good;
    bad.plan_id = 41;
    bad.stamp_ns = u64::MAX;
    let verdict = checker.check(&bad, rig.now_ns);
    let inputs = Inputs {
        verdicts: core::slice::from_ref(&verdict),
        ..Inputs::bus_only(BusRx::Up(&[]))
    };
    let out = rig.core.step(rig.now_ns + MS, &inputs);
    assert_eq!(
        out.status.last_reject_code().unwrap(),
        RejectCode::FutureStamp
    );
}

#[test]
fn a_restarted_loop_adopts_the_boards_pump_and_never_switches_it_off_first() {
    let mut rig = Rig::new();
    let out = rig.step();
    assert_eq!(
        out.gripper_request, None,
        "nothing asked before the board answers"
    );
    let inputs = Inputs {
        gripper_events: &[GripperEvent::Confirmed(true)],
        ..Inputs::bus_only(BusRx::Up(&[]))
    };
    let out = rig.core.step(rig.now_ns, &inputs);
    assert_eq!(out.gripper_request, None);
    assert_eq!((out.state.pump_on, out.state.pump_confirmed), (1, 1));
    let mut rig = rig.started();
    for _ in 0..20 {
        assert_eq!(rig.step().gripper_request, None, "the pump stays on");
    }
}
