//! The JSON the gateway puts on zenoh: one object per sample, units in the field names, times
//! as u64 ns of the cell's CLOCK_MONOTONIC (as on iceoryx2), codes decoded to their names.
//! Every object names its `cell` and carries the sample's `seq` and `stamp_ns`.

use serde::Serialize;
use shared_types::{
    ArmStateV1, ArmStatusV2, BlockDetectionsV1, JOINT_COUNT, TaskStatusV2, WireError,
};

/// `rexarm/<cell>/arm/state`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmStateJson<'a> {
    /// The cell id.
    pub cell: &'a str,
    /// The servo loop's sample counter.
    pub seq: u64,
    /// The servo loop's cycle start, ns.
    pub stamp_ns: u64,
    /// `starting`, `holding`, `following`, `faulted`, `estopped`, `torque-off`.
    pub mode: &'static str,
    /// Present joint angles, base first, rad.
    pub position_rad: [f64; JOINT_COUNT],
    /// Present joint speeds, rad/s.
    pub speed_rad_s: [f64; JOINT_COUNT],
    /// Goal angles, rad.
    pub goal_rad: [f64; JOINT_COUNT],
    /// Load, fraction of the maximum torque.
    pub load_frac: [f64; JOINT_COUNT],
    /// Plan being followed (0 none).
    pub plan_id: u64,
    /// Time into it, ns.
    pub plan_time_ns: u64,
    /// Pump commanded.
    pub pump_on: bool,
    /// Pump as the gripper confirmed it; `null` while unknown.
    pub pump_confirmed: Option<bool>,
    /// How late the cycle woke, ns.
    pub wake_lateness_ns: u64,
}

/// `rexarm/<cell>/arm/status`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmStatusJson<'a> {
    /// The cell id.
    pub cell: &'a str,
    /// Sample counter.
    pub seq: u64,
    /// Publication time, ns.
    pub stamp_ns: u64,
    /// The arm's mode.
    pub mode: &'static str,
    /// Fault bits (`shared_types::faults`).
    pub faults: u32,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles that overran their period.
    pub overruns: u64,
    /// Plans accepted.
    pub accepted_plans: u64,
    /// Plans refused.
    pub rejected_plans: u64,
    /// The plan running (0 none).
    pub active_plan_id: u64,
    /// Why the last plan was refused.
    pub last_reject_text: &'a str,
    /// Commands refused.
    pub rejected_commands: u64,
    /// Why the last command was refused.
    pub last_command_reject_text: &'a str,
    /// Who holds the lease (`null`: nobody).
    pub lease_holder: Option<&'a str>,
    /// Lease time left, ms.
    pub lease_remaining_ms: u32,
}

/// One block of `rexarm/<cell>/vision/blocks`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlockJson {
    /// Colour name.
    pub color: &'static str,
    /// Stack layer (0 on the board).
    pub layer: u8,
    /// World position, mm.
    pub x_mm: f64,
    /// World position, mm.
    pub y_mm: f64,
    /// World position, mm.
    pub z_mm: f64,
    /// Yaw about world z, rad.
    pub yaw_rad: f64,
    /// Detector confidence, 0 ..= 1.
    pub confidence: f64,
}

/// `rexarm/<cell>/vision/blocks`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlocksJson<'a> {
    /// The cell id.
    pub cell: &'a str,
    /// Sample counter.
    pub seq: u64,
    /// Detection time, ns.
    pub stamp_ns: u64,
    /// The camera frame's capture time, ns.
    pub frame_stamp_ns: u64,
    /// The blocks seen.
    pub blocks: Vec<BlockJson>,
}

/// `rexarm/<cell>/task/status`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskStatusJson<'a> {
    /// The cell id.
    pub cell: &'a str,
    /// Sample counter.
    pub seq: u64,
    /// Publication time, ns.
    pub stamp_ns: u64,
    /// The task (`null`: none).
    pub task: Option<&'static str>,
    /// Its step (`idle`, `observing`, `picking`, ..., `done`, `failed`, `paused`, `cancelled`).
    pub step: &'static str,
    /// Blocks placed so far.
    pub blocks_placed: u8,
    /// The colour being moved (`null`: none).
    pub target_color: Option<&'static str>,
    /// Time since the task started, ns.
    pub elapsed_ns: u64,
    /// The planner's message.
    pub message: &'a str,
}

/// `rexarm/<cell>/camera/jpeg`: this object is the sample's attachment, the JPEG its payload.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JpegMeta<'a> {
    /// The cell id.
    pub cell: &'a str,
    /// The camera's frame counter.
    pub seq: u64,
    /// Capture time, ns.
    pub stamp_ns: u64,
    /// Image width, px.
    pub width_px: u32,
    /// Image height, px.
    pub height_px: u32,
}

/// A sample whose codes do not decode: it is not forwarded.
pub type Invalid = WireError;

fn json<T: Serialize>(value: &T) -> Vec<u8> {
    // Serialising plain structs of numbers and strings cannot fail (non-finite floats become
    // `null`); an empty payload would only ever show a bug.
    serde_json::to_vec(value).unwrap_or_default()
}

/// `arm/state` as JSON.
///
/// # Errors
///
/// A code of the sample does not decode.
pub fn arm_state(cell: &str, s: &ArmStateV1) -> Result<Vec<u8>, Invalid> {
    Ok(json(&ArmStateJson {
        cell,
        seq: s.seq,
        stamp_ns: s.stamp_ns,
        mode: s.mode()?.name(),
        position_rad: s.position_rad,
        speed_rad_s: s.speed_rad_s,
        goal_rad: s.goal_rad,
        load_frac: s.load_frac,
        plan_id: s.plan_id,
        plan_time_ns: s.plan_time_ns,
        pump_on: s.pump_on()?,
        pump_confirmed: s.pump_confirmed()?,
        wake_lateness_ns: s.wake_lateness_ns,
    }))
}

/// `arm/status` as JSON.
///
/// # Errors
///
/// A code or text of the sample does not decode.
pub fn arm_status(cell: &str, s: &ArmStatusV2) -> Result<Vec<u8>, Invalid> {
    let holder = s.lease_holder_name()?;
    Ok(json(&ArmStatusJson {
        cell,
        seq: s.seq,
        stamp_ns: s.stamp_ns,
        mode: s.mode()?.name(),
        faults: s.faults,
        cycles: s.cycles,
        overruns: s.overruns,
        accepted_plans: s.accepted_plans,
        rejected_plans: s.rejected_plans,
        active_plan_id: s.active_plan_id,
        last_reject_text: s.last_reject_text()?,
        rejected_commands: s.rejected_commands,
        last_command_reject_text: s.last_command_reject_text()?,
        lease_holder: (s.lease_holder_id != 0).then_some(holder),
        lease_remaining_ms: s.lease_remaining_ms,
    }))
}

/// `vision/blocks` as JSON.
///
/// # Errors
///
/// The count or a colour does not decode.
pub fn blocks(cell: &str, d: &BlockDetectionsV1) -> Result<Vec<u8>, Invalid> {
    let mut out = Vec::new();
    for b in d.blocks()? {
        out.push(BlockJson {
            color: b.color()?.name(),
            layer: b.layer,
            x_mm: b.x_mm,
            y_mm: b.y_mm,
            z_mm: b.z_mm,
            yaw_rad: b.yaw_rad,
            confidence: b.confidence,
        });
    }
    Ok(json(&BlocksJson {
        cell,
        seq: d.seq,
        stamp_ns: d.stamp_ns,
        frame_stamp_ns: d.frame_stamp_ns,
        blocks: out,
    }))
}

/// `task/status` as JSON.
///
/// # Errors
///
/// A code or the message does not decode.
pub fn task_status(cell: &str, s: &TaskStatusV2) -> Result<Vec<u8>, Invalid> {
    Ok(json(&TaskStatusJson {
        cell,
        seq: s.seq,
        stamp_ns: s.stamp_ns,
        task: s.task()?.map(|t| t.name()),
        step: s.step()?.name(),
        blocks_placed: s.blocks_placed,
        target_color: s.target_color()?.map(|c| c.name()),
        elapsed_ns: s.elapsed_ns,
        message: s.message()?,
    }))
}

/// The JPEG sample's attachment.
pub fn jpeg_meta(cell: &str, seq: u64, stamp_ns: u64, width_px: u32, height_px: u32) -> Vec<u8> {
    json(&JpegMeta {
        cell,
        seq,
        stamp_ns,
        width_px,
        height_px,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{ArmMode, BlockV1, TaskStep};

    #[test]
    fn arm_state_names_its_cell_units_and_mode() {
        let s = ArmStateV1 {
            seq: 7,
            stamp_ns: 123,
            position_rad: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
            mode: ArmMode::Following.code(),
            pump_confirmed: 1,
            ..ArmStateV1::default()
        };
        let v: serde_json::Value = serde_json::from_slice(&arm_state("A", &s).unwrap()).unwrap();
        assert_eq!(v["cell"], "A");
        assert_eq!(v["seq"], 7);
        assert_eq!(v["stamp_ns"], 123);
        assert_eq!(v["mode"], "following");
        assert_eq!(v["position_rad"][5], 0.6);
        assert_eq!(v["pump_on"], false);
        assert_eq!(v["pump_confirmed"], true);
        let bad = ArmStateV1 { mode: 99, ..s };
        assert!(arm_state("A", &bad).is_err());
    }

    #[test]
    fn status_blocks_and_task_decode_their_codes() {
        let s = ArmStatusV2 {
            mode: ArmMode::Estopped.code(),
            ..ArmStatusV2::default()
        };
        let v: serde_json::Value = serde_json::from_slice(&arm_status("B", &s).unwrap()).unwrap();
        assert_eq!(v["mode"], "estopped");
        assert_eq!(v["lease_holder"], serde_json::Value::Null);

        let mut d = BlockDetectionsV1::default();
        d.blocks[0] = BlockV1 {
            color: shared_types::BlockColor::Red.code(),
            x_mm: 10.0,
            ..BlockV1::default()
        };
        d.count = 1;
        let v: serde_json::Value = serde_json::from_slice(&blocks("B", &d).unwrap()).unwrap();
        assert_eq!(v["blocks"][0]["color"], "red");
        assert_eq!(v["blocks"][0]["x_mm"], 10.0);

        let t = TaskStatusV2 {
            step: TaskStep::Paused.code(),
            ..TaskStatusV2::default()
        };
        let v: serde_json::Value = serde_json::from_slice(&task_status("B", &t).unwrap()).unwrap();
        assert_eq!(v["step"], "paused");
        assert_eq!(v["task"], serde_json::Value::Null);
    }
}
