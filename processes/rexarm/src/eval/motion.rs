//! `rexarm eval motion`: the seed's Figs. 4-6 on the virtual servos. One pick-and-place path
//! through the same waypoints, commanded five ways, on the virtual cell's bus (the servos'
//! firmware, motors and the arm's rigid-body load, [`virtual_cell::bus`]), the cup's path taken
//! through the forward kinematics of the servos' true angles each millisecond:
//!
//! - [`Strategy::Linear`]: the seed's "without trajectory smoothing" (Eq. 1-3, Fig. 4): each
//!   waypoint sent once as the goal, every joint's moving speed `|dq| / T` so that they arrive
//!   together, `T` from the speed limit;
//! - [`Strategy::CubicSetpoints`]: the cubic (Eq. 4-8) "by only assigning setpoints" (III-C):
//!   its next interpolated point sent every [`MotionOptions::setpoint_step_ms`], the moving
//!   speed left at the speed limit;
//! - [`Strategy::CubicLimited`]: the same points with the cubic's own speed as the moving
//!   speed (III-C's first half, "limit the motor speed");
//! - [`Strategy::CubicLookahead`]: III-C whole: every millisecond the goal one lookahead
//!   (`[motion] lookahead_ms`) down the cubic, the moving speed its derivative (Fig. 5);
//! - [`Strategy::Cell`]: what the servo loop runs: the cell's `[motion] scaling` and the
//!   lookahead with its catch-up ([`trajectory::Lookahead::command_toward`]).
//!
//! Per run: when the cup settles, how often it stops (its speed falls below a quarter of its
//! peak since the last stop: [`stops`]), how much of its speed is vibration (the RMS of
//! the speed less its 40 ms running mean, over the RMS of the speed: Fig. 6's "high frequency
//! oscillations"), and how far it strays from the plan's own cup path. Pure: no clock, no I/O.

use dynamixel::SyncWriteEntries;
use dynamixel::control_table::{self as ct, goal_and_speed};
use dynamixel::proto1::Instruction;
use kinematics::{Arm, JOINTS, Joints, grasp, ik};
use rt_config::CellConfig;
use serde::{Deserialize, Serialize};
use trajectory::{Plan, PlanOptions, SpeedLimits, TimeScaling, Waypoint};
use virtual_cell::bus::{FaultConfig, VirtualBus};
use virtual_cell::setup::{SimOptions, bus_setup, model_of};

use super::EvalError;

/// One simulated step (the servo loop's period), ns.
const STEP_NS: u64 = 1_000_000;
/// How long after the plan's end the run goes on, s.
const SETTLE_WINDOW_S: f64 = 2.0;
/// The cup has settled once it stays this close to where it came to rest, mm.
const SETTLED_MM: f64 = 1.0;
/// The running mean that the vibration is measured against, samples (ms).
const MEAN_WINDOW: usize = 40;
/// A stop: the cup's speed under this share of its peak since the last stop ...
const STOP_BELOW: f64 = 0.25;
/// ... after it had risen above this, mm/s.
const MOVING_MM_S: f64 = 50.0;

/// How the path is commanded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// Each waypoint once, joints arriving together (seed Eq. 1-3, Fig. 4).
    Linear,
    /// The cubic's interpolated points as goals at the speed limit (III-C's problem).
    CubicSetpoints,
    /// ... with the cubic's speed as the moving speed.
    CubicLimited,
    /// The cubic with the lookahead goal and its speed (III-C, Fig. 5).
    CubicLookahead,
    /// The cell's own scaling and the servo loop's lookahead with catch-up.
    Cell,
}

impl Strategy {
    /// Every strategy, in the order of the report.
    pub const ALL: [Self; 5] = [
        Self::Linear,
        Self::CubicSetpoints,
        Self::CubicLimited,
        Self::CubicLookahead,
        Self::Cell,
    ];

    /// The name in the report.
    pub fn name(self) -> &'static str {
        match self {
            Self::Linear => "linear",
            Self::CubicSetpoints => "cubic-setpoints",
            Self::CubicLimited => "cubic-limited",
            Self::CubicLookahead => "cubic-lookahead",
            Self::Cell => "cell",
        }
    }
}

/// What the evaluation runs.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionOptions {
    /// The joints' speed limits, rad/s, one run of every strategy each (the seed's Fig. 5:
    /// 2.5 and 4 rad/s).
    pub speeds_rad_s: Vec<f64>,
    /// How often the setpoint strategies send the next interpolated point, ms (the seed does
    /// not say; 50 ms is a Python loop of a read and a write on the bus).
    pub setpoint_step_ms: u32,
}

impl Default for MotionOptions {
    fn default() -> Self {
        Self {
            speeds_rad_s: vec![2.5, 4.0],
            setpoint_step_ms: 50,
        }
    }
}

/// One strategy at one speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionRun {
    /// The strategy.
    pub strategy: Strategy,
    /// The speed limit, rad/s.
    pub speed_rad_s: f64,
    /// The plan's duration, s.
    pub plan_s: f64,
    /// When the cup stayed within 1 mm of where it came to rest from then on, s (`None`: still
    /// moving 2 s after the plan's end).
    pub settled_s: Option<f64>,
    /// The plan's segments.
    pub segments: usize,
    /// The cup's stops (the last one included).
    pub stops: usize,
    /// The RMS of the cup's speed less its 40 ms running mean over the RMS of its speed, while
    /// the plan runs.
    pub vibration: f64,
    /// The cup's peak speed, mm/s.
    pub peak_speed_mm_s: f64,
    /// The farthest the cup was from where the plan had it at the same time, mm.
    pub max_lag_mm: f64,
    /// How far the cup ended from the last waypoint, mm.
    pub final_miss_mm: f64,
    /// Overload alarms raised.
    pub overloads: u32,
}

/// The cup's path of one run, every millisecond.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionTrace {
    /// Time since the start, s.
    pub t_s: Vec<f64>,
    /// The cup's position, mm.
    pub cup_mm: Vec<[f64; 3]>,
    /// Its speed, mm/s.
    pub speed_mm_s: Vec<f64>,
}

/// The pick-and-place path: rest, above the pick, at it, above it, above the place, at it,
/// above it, rest; top-down, on the board's two sides. Motor-frame joints, nearest IK each.
///
/// # Errors
///
/// A waypoint the arm cannot reach (a cell with other links).
pub fn pick_and_place(arm: &Arm) -> Result<(Joints, Vec<Joints>), EvalError> {
    let rest = [0.0; JOINTS];
    let points: [[f64; 3]; 6] = [
        [150.0, -100.0, 100.0],
        [150.0, -100.0, 40.0],
        [150.0, -100.0, 100.0],
        [120.0, 120.0, 100.0],
        [120.0, 120.0, 40.0],
        [120.0, 120.0, 100.0],
    ];
    let mut from = rest;
    let mut path = Vec::with_capacity(points.len() + 1);
    for p in points {
        // The cup's yaw is free (a cube is the same every quarter turn): of every solution of
        // the four, the one nearest the waypoint before (the smallest largest joint move).
        let step = |q: &Joints| {
            (0..JOINTS)
                .map(|j| (q[j] - from[j]).abs())
                .fold(0.0, f64::max)
        };
        let q = grasp::top_down_quarter_turns(p, 0.0)
            .iter()
            .filter_map(|pose| ik::solve(arm, pose, &from).ok())
            .flat_map(|s| s.as_slice().iter().map(|s| s.q_rad).collect::<Vec<_>>())
            .min_by(|a, b| step(a).total_cmp(&step(b)))
            .ok_or_else(|| EvalError::Cell(format!("waypoint {p:?}: out of the arm's reach")))?;
        path.push(q);
        from = q;
    }
    path.push(rest);
    Ok((rest, path))
}

/// Every strategy at every speed, on the cell's bus.
///
/// # Errors
///
/// The cell's bus or plans could not be built.
pub fn evaluate(
    cell: &CellConfig,
    options: &MotionOptions,
) -> Result<Vec<(MotionRun, MotionTrace)>, EvalError> {
    let (start, path) = pick_and_place(cell.arm())?;
    let mut runs = Vec::new();
    for &speed in &options.speeds_rad_s {
        for strategy in Strategy::ALL {
            runs.push(run(cell, &start, &path, strategy, speed, options)?);
        }
    }
    Ok(runs)
}

fn plan_for(
    cell: &CellConfig,
    start: &Joints,
    path: &[Joints],
    strategy: Strategy,
    speed_rad_s: f64,
) -> Result<Plan, EvalError> {
    let limits = SpeedLimits::new([speed_rad_s; JOINTS]).map_err(|_| EvalError::BadOption {
        what: "--speeds",
        value: speed_rad_s.to_string(),
        reason: "a speed limit must be finite and > 0",
    })?;
    let options = match strategy {
        Strategy::Linear => PlanOptions {
            scaling: TimeScaling::Linear,
            ..PlanOptions::default()
        },
        Strategy::Cell => cell.plan_options(),
        _ => PlanOptions::default(),
    };
    let waypoint = |q: &Joints| Waypoint {
        q_rad: *q,
        pump_on: false,
    };
    let waypoints: Vec<Waypoint> = path.iter().map(waypoint).collect();
    Plan::through(&waypoint(start), &waypoints, &limits, &options)
        .map_err(|e| EvalError::Cell(format!("plan at {speed_rad_s} rad/s: {e}")))
}

/// What a strategy asks of the servos at `t_s`: goals and moving speeds, motor frame, or `None`
/// to leave the last command standing.
fn command(
    cell: &CellConfig,
    plan: &Plan,
    strategy: Strategy,
    speed_rad_s: f64,
    step_ms: u64,
    tick: u64,
    present_rad: &Joints,
) -> Option<(Joints, Joints)> {
    let t_s = tick as f64 * 1e-3;
    let min = cell.motion().min_speed_rad_s;
    let at_least = |v: Joints| v.map(|s| s.abs().max(min));
    match strategy {
        Strategy::Linear => {
            let knots = plan.knots();
            let next = knots.partition_point(|k| k.t_s <= t_s).min(knots.len() - 1);
            let segment_start = knots[next.saturating_sub(1)].t_s;
            let first_tick = (segment_start * 1e3).ceil() as u64;
            (tick == first_tick || tick == 0).then(|| {
                let t_mid = 0.5 * (segment_start + knots[next].t_s);
                (knots[next].q_rad, at_least(plan.sample(t_mid).qd_rad_s))
            })
        }
        Strategy::CubicSetpoints | Strategy::CubicLimited => {
            if !tick.is_multiple_of(step_ms) {
                return None;
            }
            let goal = plan.sample(t_s + step_ms as f64 * 1e-3).q_rad;
            let speed = if strategy == Strategy::CubicSetpoints {
                [speed_rad_s; JOINTS]
            } else {
                at_least(plan.sample(t_s).qd_rad_s)
            };
            Some((goal, speed))
        }
        Strategy::CubicLookahead => {
            let c = cell.lookahead().command(plan, t_s);
            Some((c.goal_rad, c.speed_rad_s))
        }
        Strategy::Cell => {
            let c = cell.lookahead().command_toward(plan, t_s, present_rad);
            Some((c.goal_rad, c.speed_rad_s))
        }
    }
}

/// The sync write of goals and moving speeds, motor-frame joints.
fn goal_packet(cell: &CellConfig, goal_rad: &Joints, speed_rad_s: &Joints) -> Option<Vec<u8>> {
    let ids = cell.servo_ids();
    let mut data = [[0_u8; 4]; JOINTS];
    for (j, joint) in cell.joints().iter().enumerate() {
        let model = model_of(joint.model);
        let ticks = model
            .rad_to_ticks(joint.servo_from_joint_rad(goal_rad[j]))
            .ok()?;
        let speed = model.moving_speed_from_rad_s(speed_rad_s[j]).ok()?;
        data[j] = goal_and_speed(ticks, speed);
    }
    let pairs: Vec<(u8, &[u8])> = ids
        .iter()
        .copied()
        .zip(data.iter().map(|d| &d[..]))
        .collect();
    Instruction::SyncWrite {
        address: ct::GOAL_POSITION.address,
        data_len: 4,
        entries: SyncWriteEntries::new(&pairs),
    }
    .to_packet()
    .ok()
    .map(|p| p.as_bytes().to_vec())
}

/// One strategy at one speed.
///
/// # Errors
///
/// The bus or the plan could not be built, or a goal fell off a servo's encoder.
pub fn run(
    cell: &CellConfig,
    start: &Joints,
    path: &[Joints],
    strategy: Strategy,
    speed_rad_s: f64,
    options: &MotionOptions,
) -> Result<(MotionRun, MotionTrace), EvalError> {
    let plan = plan_for(cell, start, path, strategy, speed_rad_s)?;
    let sim = SimOptions {
        start_joint_deg: start.map(f64::to_degrees),
        return_delay_us: 0,
        faults: FaultConfig::default(),
        guide: None,
    };
    let setup = bus_setup(cell, &sim).map_err(|e| EvalError::Cell(e.to_string()))?;
    let mut bus = VirtualBus::new(setup, 0);
    let mut replies = Vec::new();
    let torque_on = Instruction::Write {
        id: dynamixel::proto1::BROADCAST_ID,
        address: ct::TORQUE_ENABLE.address,
        data: &[1],
    }
    .to_packet()
    .map_err(|e| EvalError::Cell(e.to_string()))?;
    bus.receive(0, torque_on.as_bytes(), &mut replies);
    let arm = cell.arm();
    let step_ms = u64::from(options.setpoint_step_ms.max(1));
    let end_tick = ((plan.duration_s() + SETTLE_WINDOW_S) * 1e3).ceil() as u64;
    let mut trace = MotionTrace {
        t_s: Vec::new(),
        cup_mm: Vec::new(),
        speed_mm_s: Vec::new(),
    };
    let mut max_lag_mm: f64 = 0.0;
    let mut last_mm = arm.fk(start).position_mm();
    for tick in 0..=end_tick {
        let now_ns = tick * STEP_NS;
        let present = bus.joint_positions_rad();
        if let Some((goal, speed)) =
            command(cell, &plan, strategy, speed_rad_s, step_ms, tick, &present)
        {
            let packet = goal_packet(cell, &goal, &speed).ok_or_else(|| {
                EvalError::Cell(format!(
                    "{}: a goal off the encoder at {tick} ms",
                    strategy.name()
                ))
            })?;
            bus.receive(now_ns + 1_000, &packet, &mut replies);
        }
        bus.advance(now_ns + STEP_NS);
        let cup = arm.fk(&bus.joint_positions_rad()).position_mm();
        let t_s = (tick + 1) as f64 * 1e-3;
        let planned = arm.fk(&plan.sample(t_s).q_rad).position_mm();
        max_lag_mm = max_lag_mm.max(distance(&cup, &planned));
        trace.t_s.push(t_s);
        trace.speed_mm_s.push(distance(&cup, &last_mm) * 1e3);
        trace.cup_mm.push(cup);
        last_mm = cup;
    }
    let last = arm.fk(path.last().unwrap_or(start)).position_mm();
    let settled_s = settled_at(&trace);
    let plan_ticks = ((plan.duration_s() * 1e3) as usize).min(trace.t_s.len());
    let report = MotionRun {
        strategy,
        speed_rad_s,
        plan_s: plan.duration_s(),
        settled_s,
        segments: plan.knots().len() - 1,
        stops: stops(&trace.speed_mm_s),
        vibration: vibration(&trace.speed_mm_s[..plan_ticks]),
        peak_speed_mm_s: trace.speed_mm_s.iter().copied().fold(0.0, f64::max),
        max_lag_mm,
        final_miss_mm: trace.cup_mm.last().map_or(0.0, |p| distance(p, &last)),
        overloads: bus.overload_trips(),
    };
    Ok((report, trace))
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The first time after which the cup stays within [`SETTLED_MM`] of where it came to rest
/// (`None` if it still moved in the trace's last 100 ms).
fn settled_at(trace: &MotionTrace) -> Option<f64> {
    let last = trace.cup_mm.last()?;
    let far = trace
        .cup_mm
        .iter()
        .rposition(|p| distance(p, last) > SETTLED_MM);
    match far {
        None => trace.t_s.first().copied(),
        Some(i) if i + 100 < trace.t_s.len() => Some(trace.t_s[i + 1]),
        Some(_) => None,
    }
}

/// Stops of a speed trace: each fall below [`STOP_BELOW`] of the peak since the last stop,
/// once the speed had risen above [`MOVING_MM_S`] and four times the trough before it (so a
/// stop is counted once however it ends, and a servo's creep at rest is no motion).
pub fn stops(speed_mm_s: &[f64]) -> usize {
    let (mut count, mut moving) = (0, false);
    let (mut peak, mut trough) = (0.0_f64, f64::INFINITY);
    for &s in speed_mm_s {
        if moving {
            peak = peak.max(s);
            if s < STOP_BELOW * peak {
                count += 1;
                moving = false;
                trough = s;
            }
        } else {
            trough = trough.min(s);
            if s > MOVING_MM_S.max(4.0 * trough) {
                moving = true;
                peak = s;
            }
        }
    }
    count + usize::from(moving)
}

/// The RMS of `speed` less its centred running mean of [`MEAN_WINDOW`] samples, over the RMS of
/// `speed` (0 for a trace at rest).
pub fn vibration(speed: &[f64]) -> f64 {
    let n = speed.len();
    if n == 0 {
        return 0.0;
    }
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0);
    for &s in speed {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + s);
    }
    let half = MEAN_WINDOW / 2;
    let (mut high, mut all) = (0.0, 0.0);
    for (i, &s) in speed.iter().enumerate() {
        let (a, b) = (i.saturating_sub(half), (i + half + 1).min(n));
        let mean = (prefix[b] - prefix[a]) / (b - a) as f64;
        high += (s - mean).powi(2);
        all += s * s;
    }
    if all > 0.0 { (high / all).sqrt() } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell() -> CellConfig {
        CellConfig::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/cell.toml"
        ))
        .unwrap()
    }

    /// The seed's III-C and Figs. 5-6 on the virtual servos, at its 2.5 rad/s, with a point
    /// every 200 ms (ten across a two-second segment): the servos' P control slows the shaft
    /// near every setpoint, and the lookahead takes that away.
    #[test]
    fn sparse_setpoints_stop_and_go_and_the_lookahead_runs_smooth() {
        let cell = cell();
        let (start, path) = pick_and_place(cell.arm()).unwrap();
        let options = MotionOptions {
            speeds_rad_s: vec![2.5],
            setpoint_step_ms: 200,
        };
        let run_of = |s| run(&cell, &start, &path, s, 2.5, &options).unwrap().0;
        let [linear, setpoints, limited, lookahead, own] = Strategy::ALL.map(run_of);
        // Fig. 5: the cubic stops where its segments do, once each, and nowhere else.
        assert_eq!(lookahead.stops, lookahead.segments, "{lookahead:?}");
        // III-C: "jerky motion that stops after each single interpolated point".
        assert!(setpoints.stops >= 3 * setpoints.segments, "{setpoints:?}");
        // Fig. 6: without smoothing the cup's speed shakes; with it, hardly.
        assert!(
            setpoints.vibration > 5.0 * lookahead.vibration,
            "{setpoints:?}"
        );
        // Limiting the speed alone (III-C's first half) calms the shaking but lags: the goal
        // is reached late, and the cup trails the plan by more than the lookahead's.
        assert!(limited.vibration < setpoints.vibration, "{limited:?}");
        assert!(
            limited.max_lag_mm > 2.0 * lookahead.max_lag_mm,
            "{limited:?}"
        );
        // What the servo loop runs is done within a quarter second of its plan.
        let settled = own.settled_s.unwrap();
        assert!(settled < own.plan_s + 0.25, "{own:?}");
        for r in [&linear, &setpoints, &limited, &lookahead, &own] {
            assert_eq!(r.overloads, 0, "{r:?}");
        }
    }

    #[test]
    fn stops_count_deep_falls_once_each_and_a_last_motion() {
        let s = [
            0.0, 500.0, 1000.0, 50.0, 0.0, 800.0, 900.0, 400.0, 20.0, 30.0, 600.0,
        ];
        assert_eq!(stops(&s), 3);
        // A shallow dip is no stop; creep under 50 mm/s is no motion.
        assert_eq!(stops(&[0.0, 800.0, 500.0, 800.0, 0.0]), 1);
        assert_eq!(stops(&[0.0, 40.0, 0.0, 45.0, 0.0]), 0);
    }

    #[test]
    fn vibration_is_zero_for_a_smooth_ramp_and_large_for_a_saw() {
        let ramp: Vec<f64> = (0..400).map(f64::from).collect();
        assert!(vibration(&ramp) < 0.01, "{}", vibration(&ramp));
        let saw: Vec<f64> = (0..400)
            .map(|i| if i % 2 == 0 { 0.0 } else { 2.0 })
            .collect();
        assert!(
            (vibration(&saw) - 0.707).abs() < 0.03,
            "{}",
            vibration(&saw)
        );
    }
}
