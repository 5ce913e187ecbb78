//! The pure part of `rexarm record`: what is kept of each sample, the CSV files, the plotted
//! series, the lateness figures and the drawn boxes. No I/O and no clock here.

use std::fmt::Write as _;

use kinematics::Arm;
use latency_probe::report::Measured;
use latency_probe::servo::track::StateTracker;
use shared_types::{ArmStateV1, BlockV1, JOINT_COUNT, TaskStatusV2};

/// What is kept of one `arm/state` sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointRow {
    /// CLOCK_MONOTONIC stamp of the sample, ns.
    pub stamp_ns: u64,
    /// Motor-frame joint positions, rad.
    pub position_rad: [f64; JOINT_COUNT],
    /// The pump request (`ArmStateV1::pump_on`).
    pub pump_on: bool,
    /// The plan being followed, 0 when none.
    pub plan_id: u64,
    /// The loop's wake-up lateness in that cycle, ns.
    pub wake_lateness_ns: u64,
}

impl JointRow {
    /// The kept fields of a sample.
    pub fn of(s: &ArmStateV1) -> Self {
        Self {
            stamp_ns: s.stamp_ns,
            position_rad: s.position_rad,
            pump_on: s.pump_on == 1,
            plan_id: s.plan_id,
            wake_lateness_ns: s.wake_lateness_ns,
        }
    }
}

/// One change of the planner's `task/status` (a new step, target, count or message).
#[derive(Debug, Clone, PartialEq)]
pub struct TaskRow {
    /// Stamp of the status sample, ns.
    pub stamp_ns: u64,
    /// Time since the task started, s.
    pub elapsed_s: f64,
    /// The step's name (`picking`, ...), or the raw code when it does not decode.
    pub step: String,
    /// The target colour's name, empty when none.
    pub target: String,
    /// Blocks placed so far.
    pub blocks_placed: u8,
    /// The planner's message.
    pub message: String,
}

impl TaskRow {
    /// The row of a status sample (undecodable fields shown as their codes, not dropped).
    pub fn of(s: &TaskStatusV2) -> Self {
        let step = s
            .step()
            .map_or_else(|_| format!("code {}", s.step), |k| k.name().to_owned());
        let target = match s.target_color() {
            Ok(Some(c)) => c.name().to_owned(),
            Ok(None) => String::new(),
            Err(_) => format!("code {}", s.target_color),
        };
        Self {
            stamp_ns: s.stamp_ns,
            elapsed_s: s.elapsed_ns as f64 / 1e9,
            step,
            target,
            blocks_placed: s.blocks_placed,
            message: s.message().unwrap_or("(undecodable message)").to_owned(),
        }
    }

    /// Whether `other` says the same (only the stamps and elapsed time differ).
    pub fn same_as(&self, other: &Self) -> bool {
        self.step == other.step
            && self.target == other.target
            && self.blocks_placed == other.blocks_placed
            && self.message == other.message
    }
}

/// Everything recorded, as the shell hands it to the writers.
#[derive(Debug, Default)]
pub struct Recorded {
    /// Every `arm/state` sample received, in order.
    pub joints: Vec<JointRow>,
    /// Seq gaps, resets and late cycles of the `arm/state` stream.
    pub tracker: StateTracker,
    /// The `task/status` changes, in order.
    pub task: Vec<TaskRow>,
}

impl Recorded {
    /// An empty record for a loop of period `period_ns`.
    pub fn new(period_ns: u64) -> Self {
        Self {
            tracker: StateTracker::new(period_ns),
            ..Self::default()
        }
    }

    /// Takes one `arm/state` sample.
    pub fn push_state(&mut self, s: &ArmStateV1) {
        self.tracker
            .observe(s.seq, s.stamp_ns, s.wake_lateness_ns, s.cycle_duration_ns);
        self.joints.push(JointRow::of(s));
    }

    /// Takes one `task/status` sample; kept only when it says something new.
    pub fn push_task(&mut self, s: &TaskStatusV2) {
        let row = TaskRow::of(s);
        if self.task.last().is_none_or(|last| !last.same_as(&row)) {
            self.task.push(row);
        }
    }

    /// The time origin of the files: the first stamp recorded, ns.
    pub fn origin_ns(&self) -> u64 {
        let first_joint = self.joints.first().map(|r| r.stamp_ns);
        let first_task = self.task.first().map(|r| r.stamp_ns);
        match (first_joint, first_task) {
            (Some(a), Some(b)) => a.min(b),
            (a, b) => a.or(b).unwrap_or(0),
        }
    }
}

/// Seconds of `stamp_ns` after `origin_ns` (negative before it).
pub fn seconds_since(origin_ns: u64, stamp_ns: u64) -> f64 {
    (stamp_ns as i128 - origin_ns as i128) as f64 / 1e9
}

/// The header of `joints.csv`.
pub const JOINTS_HEADER: &str =
    "t_s,q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg,pump,plan_id,lateness_us";

/// `joints.csv`: one line per sample, time from `origin_ns`.
pub fn joints_csv(rows: &[JointRow], origin_ns: u64) -> String {
    let mut out = String::with_capacity(80 * (rows.len() + 1));
    out.push_str(JOINTS_HEADER);
    out.push('\n');
    for r in rows {
        let _ = write!(out, "{:.6}", seconds_since(origin_ns, r.stamp_ns));
        for q in r.position_rad {
            let _ = write!(out, ",{:.4}", q.to_degrees());
        }
        let _ = writeln!(
            out,
            ",{},{},{:.3}",
            u8::from(r.pump_on),
            r.plan_id,
            r.wake_lateness_ns as f64 / 1e3
        );
    }
    out
}

/// Quotes a CSV field when it needs it (commas, quotes, newlines).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

/// The header of `task.csv`.
pub const TASK_HEADER: &str = "t_s,elapsed_s,step,target,blocks_placed,message";

/// `task.csv`: one line per change of the planner's status.
pub fn task_csv(rows: &[TaskRow], origin_ns: u64) -> String {
    let mut out = String::from(TASK_HEADER);
    out.push('\n');
    for r in rows {
        let _ = writeln!(
            out,
            "{:.3},{:.3},{},{},{},{}",
            seconds_since(origin_ns, r.stamp_ns),
            r.elapsed_s,
            csv_field(&r.step),
            csv_field(&r.target),
            r.blocks_placed,
            csv_field(&r.message)
        );
    }
    out
}

/// The indices of at most `max_points` rows spread evenly over `len` (first and last included),
/// so a one-hour 1 kHz record still plots in a moment.
pub fn thin(len: usize, max_points: usize) -> Vec<usize> {
    if len == 0 || max_points == 0 {
        return Vec::new();
    }
    if len <= max_points || max_points == 1 {
        return if max_points == 1 {
            vec![len - 1]
        } else {
            (0..len).collect()
        };
    }
    let last = len - 1;
    (0..max_points)
        .map(|i| i * last / (max_points - 1))
        .collect()
}

/// The six joint angles over time, degrees: one `(t_s, q_deg)` line per joint, thinned to at
/// most `max_points` points.
pub fn joint_series(rows: &[JointRow], origin_ns: u64, max_points: usize) -> Vec<Vec<(f64, f64)>> {
    let picks = thin(rows.len(), max_points);
    (0..JOINT_COUNT)
        .map(|j| {
            picks
                .iter()
                .map(|&i| {
                    let r = &rows[i];
                    (
                        seconds_since(origin_ns, r.stamp_ns),
                        r.position_rad[j].to_degrees(),
                    )
                })
                .collect()
        })
        .collect()
}

/// The suction cup's world position over time: `(t_s, [x, y, z] mm)` from the arm's forward
/// kinematics, thinned to at most `max_points` points.
pub fn cup_path(
    arm: &Arm,
    rows: &[JointRow],
    origin_ns: u64,
    max_points: usize,
) -> Vec<(f64, [f64; 3])> {
    thin(rows.len(), max_points)
        .into_iter()
        .map(|i| {
            let r = &rows[i];
            (
                seconds_since(origin_ns, r.stamp_ns),
                arm.fk(&r.position_rad).position_mm(),
            )
        })
        .collect()
}

/// The wake-up lateness of every sample with its figures (p50, p99, max, ...), the late cycles
/// of the stream as its overruns.
pub fn lateness(recorded: &Recorded) -> Measured {
    Measured::new(
        "servo loop wake-up lateness",
        recorded.joints.iter().map(|r| r.wake_lateness_ns).collect(),
        recorded.tracker.late_cycles,
    )
}

/// The top-face corners of a detected block projected into the image by `project` (world mm to
/// px), in order around the face; `None` when a corner does not project.
pub fn top_face_px(
    b: &BlockV1,
    size_mm: f64,
    project: impl Fn(f64, f64, f64) -> Option<(f64, f64)>,
) -> Option<[(f64, f64); 4]> {
    let h = size_mm / 2.0;
    let (s, c) = b.yaw_rad.sin_cos();
    let corner =
        |dx: f64, dy: f64| project(b.x_mm + c * dx - s * dy, b.y_mm + s * dx + c * dy, b.z_mm);
    Some([
        corner(-h, -h)?,
        corner(h, -h)?,
        corner(h, h)?,
        corner(-h, h)?,
    ])
}

/// A square of side `2 * half_px` around the block's image centre: the mark drawn when no
/// calibration maps the world into the image.
pub fn marker_px(b: &BlockV1, half_px: f64) -> [(f64, f64); 4] {
    let (u, v) = (b.u_px, b.v_px);
    [
        (u - half_px, v - half_px),
        (u + half_px, v - half_px),
        (u + half_px, v + half_px),
        (u - half_px, v + half_px),
    ]
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use shared_types::{BlockColor, TaskStep};

    fn state(seq: u64, lateness_ns: u64) -> ArmStateV1 {
        let mut s = ArmStateV1 {
            seq,
            stamp_ns: 5_000_000_000 + seq * 1_000_000,
            wake_lateness_ns: lateness_ns,
            cycle_duration_ns: 100_000,
            plan_id: seq / 3,
            ..ArmStateV1::default()
        };
        s.position_rad[1] = 0.5;
        s.pump_on = u8::from(seq.is_multiple_of(2));
        s
    }

    #[test]
    fn the_csv_has_a_row_per_sample_in_degrees_and_microseconds() {
        let mut r = Recorded::new(1_000_000);
        for seq in 1..=4 {
            r.push_state(&state(seq, 1500 * seq));
        }
        let csv = joints_csv(&r.joints, r.origin_ns());
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 5);
        assert_eq!(lines[0], JOINTS_HEADER);
        assert_eq!(lines[0].split(',').count(), 10);
        let second: Vec<&str> = lines[2].split(',').collect();
        assert_eq!(second.len(), 10);
        assert_eq!(second[0], "0.001000");
        assert_eq!(second[2], format!("{:.4}", 0.5f64.to_degrees()));
        assert_eq!(second[7], "1");
        assert_eq!(second[8], "0");
        assert_eq!(second[9], "3.000");
    }

    #[test]
    fn lateness_figures_and_stream_counts_come_from_the_samples() {
        let mut r = Recorded::new(1_000_000);
        for seq in 1..=100 {
            r.push_state(&state(seq, seq * 1000));
        }
        // A gap of two lost samples.
        r.push_state(&state(103, 950_000));
        let m = lateness(&r);
        assert_eq!(m.figures.count, 101);
        assert_eq!(m.figures.p50_ns, Some(51_000));
        assert_eq!(m.figures.p99_ns, Some(100_000));
        assert_eq!(m.figures.max_ns, Some(950_000));
        // 950 us late + 100 us of work ends after the next deadline.
        assert_eq!(m.figures.overruns, 1);
        assert_eq!(r.tracker.lost_samples, 2);
    }

    #[test]
    fn task_rows_are_kept_only_on_change_and_quoted_in_the_csv() {
        let mut r = Recorded::new(1_000_000);
        let mut s = TaskStatusV2 {
            stamp_ns: 2_000_000_000,
            step: TaskStep::Picking as u8,
            target_color: BlockColor::Red as u8,
            ..TaskStatusV2::default()
        };
        s.message.set("pick red, from (1, 2)");
        r.push_task(&s);
        s.stamp_ns += 100_000_000;
        r.push_task(&s);
        s.blocks_placed = 1;
        s.step = TaskStep::Placing as u8;
        r.push_task(&s);
        assert_eq!(r.task.len(), 2);
        let csv = task_csv(&r.task, r.origin_ns());
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], TASK_HEADER);
        assert_eq!(
            lines[1],
            "0.000,0.000,picking,red,0,\"pick red, from (1, 2)\""
        );
        assert!(lines[2].starts_with("0.100,0.000,placing,red,1,"));
    }

    #[test]
    fn thinning_keeps_the_ends_and_at_most_the_count() {
        assert_eq!(thin(5, 10), vec![0, 1, 2, 3, 4]);
        let t = thin(100_001, 1000);
        assert_eq!(t.len(), 1000);
        assert_eq!((t[0], *t.last().unwrap()), (0, 100_000));
        assert!(t.windows(2).all(|w| w[0] < w[1]));
        assert!(thin(0, 10).is_empty());
        assert_eq!(thin(7, 1), vec![6]);
    }

    #[test]
    fn series_are_in_degrees_and_the_cup_path_is_the_arms_fk() {
        let arm = Arm::rexarm();
        let mut r = Recorded::new(1_000_000);
        for seq in 1..=10 {
            r.push_state(&state(seq, 0));
        }
        let series = joint_series(&r.joints, r.origin_ns(), 4);
        assert_eq!(series.len(), JOINT_COUNT);
        assert_eq!(series[1].len(), 4);
        assert!((series[1][0].1 - 0.5f64.to_degrees()).abs() < 1e-12);
        assert!((series[1][3].0 - 0.009).abs() < 1e-12);
        let path = cup_path(&arm, &r.joints, r.origin_ns(), 100);
        assert_eq!(path.len(), 10);
        let expected = arm.fk(&r.joints[0].position_rad).position_mm();
        assert_eq!(path[0].1, expected);
    }

    #[test]
    fn a_blocks_top_face_projects_its_four_corners() {
        let b = BlockV1 {
            x_mm: 100.0,
            y_mm: 50.0,
            z_mm: 35.0,
            yaw_rad: core::f64::consts::FRAC_PI_2,
            u_px: 320.0,
            v_px: 240.0,
            ..BlockV1::default()
        };
        // An orthographic "camera": 1 px per mm, z ignored.
        let corners = top_face_px(&b, 20.0, |x, y, _| Some((x, y))).unwrap();
        let xs: Vec<f64> = corners.iter().map(|c| c.0).collect();
        assert!(
            xs.iter()
                .all(|x| (x - 90.0).abs() < 1e-9 || (x - 110.0).abs() < 1e-9)
        );
        assert!((corners[0].0 - 110.0).abs() < 1e-9 && (corners[0].1 - 40.0).abs() < 1e-9);
        assert!(top_face_px(&b, 20.0, |_, _, _| None).is_none());
        assert_eq!(marker_px(&b, 5.0)[2], (325.0, 245.0));
    }
}
