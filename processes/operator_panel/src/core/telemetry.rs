//! Telemetry for the browser: the newest samples of the cell shaped into one JSON document, in
//! the units people read (deg, mm, %, us), at a fixed rate on an injected clock.

use kinematics::Arm;
use serde::Serialize;
use shared_types::{ArmStateV1, ArmStatusV2, BlockDetectionsV1, TaskStatusV2, faults};

/// A rate limiter on an injected clock: `due(now)` is true at most once a period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Throttle {
    period_ns: u64,
    next_ns: u64,
}

impl Throttle {
    /// At most `hz` a second (`hz` at least 1).
    pub fn hz(hz: u32) -> Self {
        Self {
            period_ns: 1_000_000_000 / u64::from(hz.max(1)),
            next_ns: 0,
        }
    }

    /// Whether a period has passed; if so the next one starts at the later of `now_ns` and the
    /// period's planned end (no bursts after a stall, no drift while on time).
    pub fn due(&mut self, now_ns: u64) -> bool {
        if now_ns < self.next_ns {
            return false;
        }
        let planned = self.next_ns.saturating_add(self.period_ns);
        self.next_ns = if planned > now_ns {
            planned
        } else {
            now_ns.saturating_add(self.period_ns)
        };
        true
    }
}

/// The servo loop's wake-up lateness over the last [`LatenessWindow::LEN`] cycles seen.
#[derive(Debug, Clone)]
pub struct LatenessWindow {
    ring: Vec<u64>,
    next: usize,
}

impl Default for LatenessWindow {
    fn default() -> Self {
        Self {
            ring: Vec::with_capacity(Self::LEN),
            next: 0,
        }
    }
}

/// Lateness figures, us.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Lateness {
    /// Cycles in the window.
    pub cycles: usize,
    /// Median, us.
    pub p50_us: f64,
    /// 99th percentile, us.
    pub p99_us: f64,
    /// Largest, us.
    pub max_us: f64,
}

impl LatenessWindow {
    /// Cycles kept: one second of the 1 kHz loop.
    pub const LEN: usize = 1000;

    /// Adds one cycle's lateness.
    pub fn push(&mut self, lateness_ns: u64) {
        if self.ring.len() < Self::LEN {
            self.ring.push(lateness_ns);
        } else {
            self.ring[self.next] = lateness_ns;
        }
        self.next = (self.next + 1) % Self::LEN;
    }

    /// The figures, or `None` with no cycle yet.
    pub fn figures(&self) -> Option<Lateness> {
        if self.ring.is_empty() {
            return None;
        }
        let mut v = self.ring.clone();
        v.sort_unstable();
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize] as f64 / 1e3;
        Some(Lateness {
            cycles: v.len(),
            p50_us: at(0.5),
            p99_us: at(0.99),
            max_us: at(1.0),
        })
    }
}

/// The cup's pose from FK, mm and deg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CupView {
    /// World x, mm.
    pub x_mm: f64,
    /// World y, mm.
    pub y_mm: f64,
    /// World z, mm.
    pub z_mm: f64,
    /// Roll, deg.
    pub roll_deg: f64,
    /// Pitch, deg.
    pub pitch_deg: f64,
    /// Yaw, deg.
    pub yaw_deg: f64,
}

/// `arm/state` for people.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmView {
    /// The sample's seq.
    pub seq: u64,
    /// How old the sample is, ms.
    pub age_ms: f64,
    /// The mode's name.
    pub mode: &'static str,
    /// Present joints, deg.
    pub joints_deg: [f64; 6],
    /// Present speeds, deg/s.
    pub speed_deg_s: [f64; 6],
    /// Goals commanded, deg.
    pub goal_deg: [f64; 6],
    /// Moving speeds commanded, deg/s.
    pub goal_speed_deg_s: [f64; 6],
    /// Present load, % of the servo's torque (sign: direction).
    pub load_pct: [f64; 6],
    /// The cup from FK of the present joints.
    pub cup: CupView,
    /// The plan being followed, 0 when none.
    pub plan_id: u64,
    /// Pump commanded.
    pub pump_on: bool,
    /// Pump confirmed by the gripper's board; `None` while unknown.
    pub pump_confirmed: Option<bool>,
    /// This cycle's wake-up lateness, us.
    pub wake_lateness_us: f64,
}

/// Who holds the arm.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LeaseView {
    /// The holder's id, 0 when nobody holds it.
    pub holder_id: u64,
    /// The holder's name.
    pub holder_name: String,
    /// What is left of it, ms.
    pub remaining_ms: u32,
    /// Whether the panel holds it.
    pub ours: bool,
}

/// `arm/status` for people.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatusView {
    /// How old the sample is, ms.
    pub age_ms: f64,
    /// The mode's name.
    pub mode: &'static str,
    /// The fault bits' names (`servo-3-silent`).
    pub faults: Vec<&'static str>,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles past their deadline.
    pub overruns: u64,
    /// Status packets that did not come.
    pub bus_timeouts: u64,
    /// Status packets with a bad checksum.
    pub checksum_errors: u64,
    /// Plans accepted.
    pub accepted_plans: u64,
    /// Plans refused.
    pub rejected_plans: u64,
    /// Commands refused.
    pub rejected_commands: u64,
    /// Why the last plan was refused.
    pub last_reject: String,
    /// Why the last command was refused.
    pub last_command_reject: String,
    /// The lease.
    pub lease: LeaseView,
}

/// `task/status` for people.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskView {
    /// How old the sample is, ms.
    pub age_ms: f64,
    /// The task's name, or `none`.
    pub task: &'static str,
    /// The step's name.
    pub step: &'static str,
    /// Blocks placed.
    pub blocks_placed: u8,
    /// Time since the task started, s.
    pub elapsed_s: f64,
    /// The planner's message.
    pub message: String,
}

/// One detection for the overlays.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlockView {
    /// Colour name.
    pub color: &'static str,
    /// Layer, 1 on the board.
    pub layer: u8,
    /// World x, mm.
    pub x_mm: f64,
    /// World y, mm.
    pub y_mm: f64,
    /// World z of the top face, mm.
    pub z_mm: f64,
    /// Yaw, deg.
    pub yaw_deg: f64,
    /// RGB pixel column.
    pub u_px: f64,
    /// RGB pixel row.
    pub v_px: f64,
    /// Confidence, 0..=1.
    pub confidence: f64,
    /// The top face's corners in the RGB image (from the calibration), px; empty without one.
    pub corners_px: Vec<[f64; 2]>,
}

/// The panel's own state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PanelView {
    /// Motion enabled by the operator.
    pub motion_enabled: bool,
    /// The jog speed scale.
    pub speed_scale: f64,
    /// The panel's commander id.
    pub commander_id: u64,
}

/// One telemetry event.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Telemetry {
    /// Event counter.
    pub seq: u64,
    /// CLOCK_MONOTONIC at shaping, ns.
    pub stamp_ns: u64,
    /// Newest `arm/state`, if any came.
    pub arm: Option<ArmView>,
    /// Newest `arm/status`.
    pub status: Option<StatusView>,
    /// Newest `task/status`.
    pub task: Option<TaskView>,
    /// Newest detections' seq, 0 when none came.
    pub blocks_seq: u64,
    /// How old they are, ms.
    pub blocks_age_ms: Option<f64>,
    /// The detections.
    pub blocks: Vec<BlockView>,
    /// The servo loop's lateness over the last second of cycles seen.
    pub lateness: Option<Lateness>,
    /// The teach-and-repeat table.
    pub taught: Vec<super::teach::TaughtView>,
    /// The panel.
    pub panel: PanelView,
    /// The task planners started from the page: the one running, how the last ended, its log.
    pub run: super::task::RunView,
}

fn age_ms(now_ns: u64, stamp_ns: u64) -> f64 {
    now_ns.saturating_sub(stamp_ns) as f64 / 1e6
}

fn deg(v: [f64; 6]) -> [f64; 6] {
    v.map(f64::to_degrees)
}

/// `state` for people, at `now_ns`; its cup from `arm`'s FK.
pub fn arm_view(state: &ArmStateV1, arm: &Arm, now_ns: u64) -> ArmView {
    let pose = arm.fk(&state.position_rad);
    let [roll, pitch, yaw] = pose.rpy_rad();
    let t = pose.translation_mm;
    ArmView {
        seq: state.seq,
        age_ms: age_ms(now_ns, state.stamp_ns),
        mode: state.mode().map_or("invalid", |m| m.name()),
        joints_deg: deg(state.position_rad),
        speed_deg_s: deg(state.speed_rad_s),
        goal_deg: deg(state.goal_rad),
        goal_speed_deg_s: deg(state.goal_speed_rad_s),
        load_pct: state.load_frac.map(|l| l * 100.0),
        cup: CupView {
            x_mm: t.x,
            y_mm: t.y,
            z_mm: t.z,
            roll_deg: roll.to_degrees(),
            pitch_deg: pitch.to_degrees(),
            yaw_deg: yaw.to_degrees(),
        },
        plan_id: state.plan_id,
        pump_on: state.pump_on == 1,
        pump_confirmed: state.pump_confirmed().ok().flatten(),
        wake_lateness_us: state.wake_lateness_ns as f64 / 1e3,
    }
}

/// `status` for people, at `now_ns`, for the panel's commander `our_id`.
pub fn status_view(status: &ArmStatusV2, our_id: u64, now_ns: u64) -> StatusView {
    StatusView {
        age_ms: age_ms(now_ns, status.stamp_ns),
        mode: status.mode().map_or("invalid", |m| m.name()),
        faults: faults::names(status.faults).collect(),
        cycles: status.cycles,
        overruns: status.overruns,
        bus_timeouts: status.bus_timeouts,
        checksum_errors: status.checksum_errors,
        accepted_plans: status.accepted_plans,
        rejected_plans: status.rejected_plans,
        rejected_commands: status.rejected_commands,
        last_reject: status.last_reject_text().unwrap_or("?").to_owned(),
        last_command_reject: status.last_command_reject_text().unwrap_or("?").to_owned(),
        lease: LeaseView {
            holder_id: status.lease_holder_id,
            holder_name: status.lease_holder_name().unwrap_or("?").to_owned(),
            remaining_ms: status.lease_remaining_ms,
            ours: status.lease_holder_id != 0 && status.lease_holder_id == our_id,
        },
    }
}

/// `task` for people, at `now_ns`.
pub fn task_view(task: &TaskStatusV2, now_ns: u64) -> TaskView {
    TaskView {
        age_ms: age_ms(now_ns, task.stamp_ns),
        task: task.task().ok().flatten().map_or("none", |t| t.name()),
        step: task.step().map_or("invalid", |s| s.name()),
        blocks_placed: task.blocks_placed,
        elapsed_s: task.elapsed_ns as f64 / 1e9,
        message: task.message().unwrap_or("?").to_owned(),
    }
}

/// The valid detections of `blocks`, with each top face's corners from `project` (a world point
/// to an RGB pixel) for a block of side `block_mm`.
pub fn block_views(
    blocks: &BlockDetectionsV1,
    block_mm: f64,
    project: &dyn Fn(f64, f64, f64) -> Option<(f64, f64)>,
) -> Vec<BlockView> {
    let Ok(list) = blocks.blocks() else {
        return Vec::new();
    };
    list.iter()
        .filter_map(|b| {
            let color = b.color().ok()?;
            let h = block_mm / 2.0;
            let (s, c) = b.yaw_rad.sin_cos();
            let corners_px = [(-h, -h), (h, -h), (h, h), (-h, h)]
                .iter()
                .map(|(dx, dy)| {
                    project(b.x_mm + c * dx - s * dy, b.y_mm + s * dx + c * dy, b.z_mm)
                        .map(|(u, v)| [u, v])
                })
                .collect::<Option<Vec<_>>>()
                .unwrap_or_default();
            Some(BlockView {
                color: color.name(),
                layer: b.layer,
                x_mm: b.x_mm,
                y_mm: b.y_mm,
                z_mm: b.z_mm,
                yaw_deg: b.yaw_rad.to_degrees(),
                u_px: b.u_px,
                v_px: b.v_px,
                confidence: b.confidence,
                corners_px,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{ArmMode, BlockColor, BlockV1};

    #[test]
    fn the_throttle_keeps_its_rate_on_the_clock_it_is_given() {
        let mut t = Throttle::hz(20);
        let mut sent = 0;
        // Ten seconds stepped by 1 ms: exactly 20 a second.
        for ms in 0..10_000u64 {
            if t.due(ms * 1_000_000) {
                sent += 1;
            }
        }
        assert_eq!(sent, 200);
        // After a stall, one event, then the rate again (no burst).
        let mut t = Throttle::hz(10);
        assert!(t.due(0));
        assert!(t.due(5_000_000_000));
        assert!(!t.due(5_050_000_000));
        assert!(t.due(5_100_000_000));
    }

    #[test]
    fn lateness_figures_over_the_last_second() {
        let mut w = LatenessWindow::default();
        assert_eq!(w.figures(), None);
        for i in 0..2000u64 {
            w.push(if i < 1000 {
                1_000_000
            } else {
                (i - 1000) * 1000
            });
        }
        let f = w.figures().unwrap();
        assert_eq!(f.cycles, 1000);
        assert_eq!(f.max_us, 999.0);
        assert!((f.p50_us - 500.0).abs() <= 1.0, "{f:?}");
    }

    #[test]
    fn arm_state_and_status_are_shaped_in_degrees_and_names() {
        let arm = Arm::rexarm();
        let state = ArmStateV1 {
            seq: 5,
            stamp_ns: 1_000_000,
            position_rad: [core::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0],
            load_frac: [0.5, 0.0, 0.0, 0.0, 0.0, -0.25],
            mode: ArmMode::Holding.code(),
            pump_confirmed: shared_types::PUMP_UNKNOWN,
            wake_lateness_ns: 25_000,
            ..ArmStateV1::default()
        };
        let v = arm_view(&state, &arm, 3_000_000);
        assert_eq!(v.mode, "holding");
        assert!((v.joints_deg[0] - 90.0).abs() < 1e-12);
        assert_eq!(v.load_pct[5], -25.0);
        assert_eq!(v.age_ms, 2.0);
        assert_eq!(v.pump_confirmed, None);
        assert_eq!(v.wake_lateness_us, 25.0);
        let fk = arm.fk(&state.position_rad).translation_mm;
        assert_eq!((v.cup.x_mm, v.cup.z_mm), (fk.x, fk.z));
        let mut status = ArmStatusV2 {
            mode: ArmMode::Estopped.code(),
            faults: faults::SERVO_SILENT[2],
            lease_holder_id: 9,
            ..ArmStatusV2::default()
        };
        status.lease_holder_name.set("operator_panel");
        let s = status_view(&status, 9, 0);
        assert_eq!(s.mode, "estopped");
        assert_eq!(s.faults, ["servo-3-silent"]);
        assert!(s.lease.ours);
        assert!(!status_view(&status, 8, 0).lease.ours);
        let json = serde_json::to_value(&s).unwrap();
        assert_eq!(json["lease"]["holder_name"], "operator_panel");
    }

    #[test]
    fn blocks_get_their_corners_from_the_projection() {
        let mut d = BlockDetectionsV1::default();
        d.push_block(BlockV1 {
            color: BlockColor::Red.code(),
            layer: 2,
            x_mm: 100.0,
            y_mm: 50.0,
            z_mm: 76.2,
            yaw_rad: 0.0,
            ..BlockV1::default()
        })
        .unwrap();
        // A "camera" that maps world mm to px one to one.
        let views = block_views(&d, 38.0, &|x, y, _| Some((x, y)));
        assert_eq!(views.len(), 1);
        assert_eq!(views[0].color, "red");
        assert_eq!(views[0].corners_px[0], [81.0, 31.0]);
        assert_eq!(views[0].corners_px[2], [119.0, 69.0]);
        assert!(
            block_views(&d, 38.0, &|_, _, _| None)[0]
                .corners_px
                .is_empty()
        );
    }
}
