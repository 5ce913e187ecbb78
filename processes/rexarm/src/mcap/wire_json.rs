//! The `rexarm.*` JSON messages: the servo loop's and the planner's samples as Foxglove plots
//! and tables read them (the raw channels keep the samples themselves). Fields that do not
//! decode show as `"code N"` rather than being dropped.

use serde::Serialize;
use shared_types::{ArmStateV1, ArmStatusV2, JOINT_COUNT, TaskStatusV2, WireError, faults};

use super::foxglove::{Time, to_json};

fn or_code<T>(value: Result<T, WireError>, name: impl Fn(T) -> String, code: u32) -> String {
    value.map_or_else(|_| format!("code {code}"), name)
}

#[derive(Serialize)]
struct ArmState {
    seq: u64,
    timestamp: Time,
    position_rad: [f64; JOINT_COUNT],
    speed_rad_s: [f64; JOINT_COUNT],
    load_frac: [f64; JOINT_COUNT],
    goal_rad: [f64; JOINT_COUNT],
    goal_speed_rad_s: [f64; JOINT_COUNT],
    wake_lateness_us: f64,
    cycle_duration_us: f64,
    plan_id: u64,
    plan_time_s: f64,
    pump_on: bool,
    pump_confirmed: Option<bool>,
    mode: String,
}

/// `rexarm.ArmState` of one `arm/state` sample.
pub fn arm_state(s: &ArmStateV1) -> Vec<u8> {
    to_json(&ArmState {
        seq: s.seq,
        timestamp: Time::of_ns(s.stamp_ns),
        position_rad: s.position_rad,
        speed_rad_s: s.speed_rad_s,
        load_frac: s.load_frac,
        goal_rad: s.goal_rad,
        goal_speed_rad_s: s.goal_speed_rad_s,
        wake_lateness_us: s.wake_lateness_ns as f64 / 1e3,
        cycle_duration_us: s.cycle_duration_ns as f64 / 1e3,
        plan_id: s.plan_id,
        plan_time_s: s.plan_time_ns as f64 / 1e9,
        pump_on: s.pump_on == 1,
        pump_confirmed: s.pump_confirmed().ok().flatten(),
        mode: or_code(s.mode(), |m| m.name().to_owned(), u32::from(s.mode)),
    })
}

#[derive(Serialize)]
struct ArmStatus<'a> {
    seq: u64,
    timestamp: Time,
    mode: String,
    faults: Vec<&'static str>,
    cycles: u64,
    overruns: u64,
    bus_timeouts: u64,
    checksum_errors: u64,
    accepted_plans: u64,
    rejected_plans: u64,
    active_plan_id: u64,
    last_reject_plan_id: u64,
    last_reject_code: String,
    last_reject_text: &'a str,
    lease_holder_id: u64,
    lease_holder_name: &'a str,
    lease_remaining_ms: u32,
    rejected_commands: u64,
    last_command_reject_text: &'a str,
}

/// `rexarm.ArmStatus` of one `arm/status` sample.
pub fn arm_status(s: &ArmStatusV2) -> Vec<u8> {
    const BAD: &str = "(undecodable text)";
    to_json(&ArmStatus {
        seq: s.seq,
        timestamp: Time::of_ns(s.stamp_ns),
        mode: or_code(s.mode(), |m| m.name().to_owned(), u32::from(s.mode)),
        faults: faults::names(s.faults).collect(),
        cycles: s.cycles,
        overruns: s.overruns,
        bus_timeouts: s.bus_timeouts,
        checksum_errors: s.checksum_errors,
        accepted_plans: s.accepted_plans,
        rejected_plans: s.rejected_plans,
        active_plan_id: s.active_plan_id,
        last_reject_plan_id: s.last_reject_plan_id,
        last_reject_code: or_code(
            s.last_reject_code(),
            |c| c.name().to_owned(),
            u32::from(s.last_reject_code),
        ),
        last_reject_text: s.last_reject_text().unwrap_or(BAD),
        lease_holder_id: s.lease_holder_id,
        lease_holder_name: s.lease_holder_name().unwrap_or(BAD),
        lease_remaining_ms: s.lease_remaining_ms,
        rejected_commands: s.rejected_commands,
        last_command_reject_text: s.last_command_reject_text().unwrap_or(BAD),
    })
}

#[derive(Serialize)]
struct TaskStatus<'a> {
    seq: u64,
    timestamp: Time,
    elapsed_s: f64,
    task: Option<String>,
    state: u8,
    step: String,
    target: Option<String>,
    blocks_placed: u8,
    message: &'a str,
}

/// `rexarm.TaskStatus` of one `task/status` sample: the planner's step, target and message.
pub fn task_status(s: &TaskStatusV2) -> Vec<u8> {
    to_json(&TaskStatus {
        seq: s.seq,
        timestamp: Time::of_ns(s.stamp_ns),
        elapsed_s: s.elapsed_ns as f64 / 1e9,
        task: match s.task() {
            Ok(t) => t.map(|t| t.name().to_owned()),
            Err(_) => Some(format!("code {}", s.task)),
        },
        state: s.state,
        step: or_code(s.step(), |k| k.name().to_owned(), u32::from(s.step)),
        target: match s.target_color() {
            Ok(c) => c.map(|c| c.name().to_owned()),
            Err(_) => Some(format!("code {}", s.target_color)),
        },
        blocks_placed: s.blocks_placed,
        message: s.message().unwrap_or("(undecodable message)"),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::mcap::schemas;
    use crate::mcap::schemas::check::conforms;
    use shared_types::{ArmMode, BlockColor, TaskStep};

    fn json(bytes: &[u8]) -> serde_json::Value {
        serde_json::from_slice(bytes).unwrap()
    }

    #[test]
    fn the_wire_samples_conform_to_their_schemas() {
        let mut s = ArmStateV1 {
            seq: 3,
            stamp_ns: 1_500_000_000,
            wake_lateness_ns: 2_500,
            pump_on: 1,
            pump_confirmed: shared_types::PUMP_UNKNOWN,
            mode: ArmMode::Holding.code(),
            ..ArmStateV1::default()
        };
        s.load_frac[2] = -0.25;
        let v = json(&arm_state(&s));
        conforms(
            &serde_json::from_str(schemas::ARM_STATE).unwrap(),
            &v,
            "arm",
        );
        assert_eq!(v["load_frac"][2], -0.25);
        assert_eq!(v["wake_lateness_us"], 2.5);
        assert_eq!(v["pump_confirmed"], serde_json::Value::Null);
        assert_eq!(v["mode"], "holding");
        s.mode = 99;
        assert_eq!(json(&arm_state(&s))["mode"], "code 99");

        let mut st = ArmStatusV2 {
            seq: 1,
            faults: faults::BUS_LOST | faults::SERVO_SILENT[2],
            ..ArmStatusV2::default()
        };
        st.record_reject(5, shared_types::RejectCode::JointLimit, "knot 3: joint 2");
        let v = json(&arm_status(&st));
        conforms(
            &serde_json::from_str(schemas::ARM_STATUS).unwrap(),
            &v,
            "status",
        );
        assert_eq!(
            v["faults"],
            serde_json::json!(["bus-lost", "servo-3-silent"])
        );
        assert_eq!(v["last_reject_text"], "knot 3: joint 2");

        let mut t = TaskStatusV2 {
            seq: 2,
            elapsed_ns: 2_500_000_000,
            step: TaskStep::Picking.code(),
            target_color: BlockColor::Red.code(),
            blocks_placed: 3,
            ..TaskStatusV2::default()
        };
        t.message.set("place red: layer 4");
        let v = json(&task_status(&t));
        conforms(
            &serde_json::from_str(schemas::TASK_STATUS).unwrap(),
            &v,
            "task",
        );
        assert_eq!(v["step"], "picking");
        assert_eq!(v["target"], "red");
        assert_eq!(v["task"], serde_json::Value::Null);
        assert_eq!(v["message"], "place red: layer 4");
    }
}
