//! One scene in lockstep: the cell ([`LockstepCell`]) ticks at the servo period, the camera
//! path renders at the camera's cadence only while the planner waits for a picture, and the
//! planner steps at 100 Hz and sends its plans to the servo core as `TrajectoryV2`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use render::{CellGeometry, Renderer, Rig, random_lighting};
use rt_config::CellConfig;
use serde::{Deserialize, Serialize};
use shared_types::{BlockColor, Commander, DEFAULT_LEASE_MS, TaskStep, TrajectoryV2};
use task_planner::{Inputs, Job, LogEvent, Planner, PlannerConfig, Task};
use virtual_cell::physics::TimedEvent;
use world::{EventCounts, KnockCause, Scene, SceneOptions, WorldConfig, WorldEvent};

use super::camera::{CameraParts, CameraPath, DetectionSource};
use super::cell::LockstepCell;
use super::score;
use super::tracking::{TrackingHistogram, TrackingSummary};
use crate::eval::EvalError;
use crate::eval::lab::LabCalibration;

/// Where the virtual clock starts, ns (a monotonic clock is never near zero).
pub const T0_NS: u64 = 1_000_000_000;
/// The planner's step period, ns (100 Hz of virtual time).
pub const PLANNER_PERIOD_NS: u64 = 10_000_000;
/// The cell runs on this long after the planner finished (the arm holding), so a tower that
/// topples after the last picture counts against the scene, ns.
pub const AFTERMATH_NS: u64 = 1_000_000_000;
/// Mixed into the scene's seed for its light (as `virtual_cell` mixes it into `--seed`).
const LIGHT_SEED: u64 = 0x4c49_4748_5453_4545;
/// A block whose centre ends this far from where it started has been moved, mm.
const MOVED_MM: f64 = 5.0;

/// What every scene of a run shares: the cell, the planner's config and task, the hidden camera
/// and the lab's calibration of it.
#[derive(Debug)]
pub struct RunContext<'a> {
    /// The cell.
    pub cell: &'a CellConfig,
    /// The planner's configuration.
    pub planner: &'a PlannerConfig,
    /// The task.
    pub task: Task,
    /// The hidden camera.
    pub rig: &'a Rig,
    /// The hidden true arm (the world's, the camera's and the servos' load; the planner has
    /// only the nominal arm or its calibration of this one).
    pub true_arm: &'a kinematics::Arm,
    /// The renderer's cell.
    pub geometry: &'a CellGeometry,
    /// The lab's calibration of the hidden camera.
    pub lab: &'a LabCalibration,
    /// Simulated time after which a scene fails, ns.
    pub timeout_ns: u64,
    /// Whether to keep each scene's trace (the planner's log and the world's events).
    pub trace: bool,
    /// When the planner starts after the cell, ns: the supervisor starts it only after the
    /// servo loop, camera_ingest and block_detector said `ready:`, by when the gripper's Arduino
    /// (booting [`super::cell::ARDUINO_BOOT_MS`] after the servo loop opened its port) is up.
    pub planner_start_ns: u64,
    /// Where the planner's detections come from (the camera, or the truth for diagnosis).
    pub detections: DetectionSource,
}

/// One scene to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SceneSpec {
    /// Its index in the run.
    pub index: usize,
    /// Seed of its world scene, light and sensor noise.
    pub seed: u64,
    /// Whether some of its blocks start stacked.
    pub pre_stacked: bool,
    /// Single blocks of repeated colours beside the eight (the sky's twelve).
    pub extra_blocks: usize,
}

/// What happened in one scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneOutcome {
    /// Index in the run.
    pub index: usize,
    /// The scene's seed.
    pub seed: u64,
    /// Whether some blocks started stacked.
    pub pre_stacked: bool,
    /// Planner done, the world agrees (the tower within the judge's limits), nothing dropped
    /// or knocked, no crash.
    pub success: bool,
    /// The planner's last step (`done`, `failed`, or where it was at the timeout).
    pub planner_step: String,
    /// The planner's elapsed simulated time, s.
    pub duration_s: f64,
    /// Why it failed (or `done`).
    pub reason: String,
    /// The planner's last message.
    pub planner_message: String,
    /// Whether the world's truth agrees with the task.
    pub world_agrees: bool,
    /// Colours of the stack at the stack location, bottom first (stack tasks).
    pub stack: Vec<String>,
    /// The sky: the tower's height at the end, blocks (the world's truth).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tower_height: Option<usize>,
    /// The sky: why the tower stopped there: `reach` (the arm places no higher), `blocks` (no
    /// loose block left), `stability` (it fell), `time` (the timeout) or `failed`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sky_limit: Option<String>,
    /// Blocks lost from the cup with the vacuum on.
    pub dropped: u32,
    /// Blocks at rest knocked.
    pub knocked: u32,
    /// Blocks moved by the arm while the cup came down on them to grip them (not knocks).
    pub nudged: u32,
    /// Crashes of the arm into the board, the base or itself (each contact once).
    pub crashes: u32,
    /// Overload alarms of the servos (status bit 5: stalled at full duty for a second).
    pub overloads: u32,
    /// The largest offset of a block of the final stack from the one below, mm (stack tasks;
    /// `null` for the line).
    pub max_misalignment_mm: Option<f64>,
    /// The largest tilt from upright of a block of the final stack (the line's blocks), deg.
    pub max_tilt_deg: f64,
    /// Grips the cup made.
    pub grasped: u32,
    /// Blocks that ended more than 5 mm from where they started.
    pub blocks_moved: usize,
    /// Frames rendered.
    pub frames: u64,
    /// Camera frame times in the run (a frame is rendered at one only while the planner waits).
    pub camera_ticks: u64,
    /// Detections published.
    pub detections: u64,
    /// Plans the planner sent.
    pub plans_sent: u64,
    /// Plans the servo core accepted.
    pub plans_accepted: u64,
    /// Plans the servo core refused.
    pub plans_rejected: u64,
    /// Largest distance between the cup where the plan being followed puts it and where the
    /// servos' true joints put it, mm (the servos' lag behind the plans).
    pub max_tracking_mm: f64,
    /// Every servo cycle while the core follows a plan: the largest joint's distance between
    /// the plan's setpoint (at the core's plan time) and the servos' true position, rad.
    pub tracking_error_rad: TrackingSummary,
    /// The histogram behind it (for the run's figures; not in the report).
    #[serde(skip)]
    pub tracking: TrackingHistogram,
    /// The least time any planner could take on this scene under the same motor model
    /// (`rexarm bound stack`), s; `null` where the bound has no answer (a block out of reach).
    pub bound_s: Option<f64>,
    /// `duration_s` over `bound_s` (a scene that succeeded).
    pub bound_ratio: Option<f64>,
    /// Simulated time the scene ran (the planner's time plus the aftermath), s.
    pub simulated_s: f64,
    /// With tracing: the planner's log lines and the world's events, with the simulated time.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trace: Vec<String>,
}

/// The world scene of `spec`: `world::Scene::random` with its seed, pre-stacked or not.
pub fn world_scene(cell: &CellConfig, spec: &SceneSpec) -> Result<Scene, EvalError> {
    let wcfg = WorldConfig::from_cell(cell)?;
    let options = SceneOptions {
        pre_stacked: spec.pre_stacked,
        distractors: spec.extra_blocks,
        ..SceneOptions::default()
    };
    Ok(Scene::random(spec.seed, &options, &wcfg)?)
}

/// Runs one scene to the planner's end (or the timeout) and scores it.
pub fn run_scene(ctx: &RunContext<'_>, spec: &SceneSpec) -> Result<SceneOutcome, EvalError> {
    let job = Job::Task(Box::new(Planner::new(ctx.planner.clone(), ctx.task, 1)));
    run_job(ctx, spec, job).map(|(outcome, _)| outcome)
}

/// Runs `job` on the scene of `spec` to its end (or the timeout) and scores it as the task of
/// `ctx`; the job comes back with what it found (an arm calibration's fit).
pub fn run_job(
    ctx: &RunContext<'_>,
    spec: &SceneSpec,
    mut planner: Job,
) -> Result<(SceneOutcome, Job), EvalError> {
    let scene = world_scene(ctx.cell, spec)?;
    // The bound is the nominal arm's (`rexarm bound stack`'s), whatever arm the planner uses.
    let bound_s = matches!(planner, Job::Task(_))
        .then(|| {
            let mut nominal = ctx.planner.clone();
            nominal.arm = ctx.cell.arm().clone();
            super::bound::scene_bound(&nominal, ctx.task, &scene).ok()
        })
        .flatten()
        .map(|b| b.total_s);
    let mut cell = LockstepCell::new(ctx.cell, &scene, T0_NS, (ctx.true_arm, &ctx.planner.arm))?;
    let start: Vec<[f64; 3]> = cell.world().world().blocks().map(|b| b.centre_mm).collect();
    let rate_hz = u64::from(ctx.cell.camera().rate_hz.max(1));
    let frame_ns = 1_000_000_000 / rate_hz;
    let renderer = Renderer::new(ctx.rig.clone(), ctx.geometry.clone())?;
    let mut camera = CameraPath::new(
        ctx.cell,
        CameraParts {
            renderer,
            calibration: &ctx.lab.calibration,
            colors: &ctx.lab.colors,
            lighting: random_lighting(&mut ChaCha8Rng::seed_from_u64(spec.seed ^ LIGHT_SEED)),
            noise_seed: spec.seed,
            paint_seed: spec.seed,
            period_ns: frame_ns,
            source: ctx.detections,
            arm: ctx.planner.arm.clone(),
        },
    );
    if ctx.trace {
        camera = camera.with_trace();
    }
    let period = cell.period_ns();
    let end_ns = T0_NS + ctx.timeout_ns;
    let mut t = T0_NS;
    let mut next_frame_ns = T0_NS + frame_ns;
    let mut frame_index = 1u64;
    let planner_start = T0_NS + ctx.planner_start_ns.max(PLANNER_PERIOD_NS);
    let mut next_plan_ns = planner_start;
    let mut camera_ticks = 0;
    let mut plan_seq = 0;
    // One commander id for every run: the lockstep evaluation replays bit for bit.
    let mut commander = Commander::new(0x5eed, "task_planner", DEFAULT_LEASE_MS);
    let mut status = None;
    let mut timed_out = false;
    let mut failure: Option<String> = None;
    let mut trace = Vec::new();
    let mut world_seen = 0;
    let mut following: Option<(u64, trajectory::Plan)> = None;
    let mut max_tracking_mm: f64 = 0.0;
    let mut tracking = TrackingHistogram::default();
    while !planner.finished() {
        if t >= end_ns {
            timed_out = true;
            break;
        }
        t += period;
        cell.tick(t)?;
        camera.advance(t, cell.state());
        if let Some((id, plan)) = &following {
            let state = cell.state();
            if state.plan_id == *id {
                let planned = plan.sample(state.plan_time_ns as f64 / 1e9).q_rad;
                let truth = &cell.snapshot().joint_rad;
                let arm = &ctx.planner.arm;
                let a = arm.fk(&planned).position_mm();
                let b = arm.fk(truth).position_mm();
                let d = (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt();
                max_tracking_mm = max_tracking_mm.max(d);
                let worst = planned
                    .iter()
                    .zip(truth)
                    .map(|(p, q)| (p - q).abs())
                    .fold(0.0, f64::max);
                tracking.add(worst);
            }
        }
        if ctx.trace {
            for line in camera.take_trace() {
                trace.push(format!("{:8.3} s camera: {line}", (t - T0_NS) as f64 / 1e9));
            }
        }
        if t >= next_frame_ns {
            frame_index += 1;
            next_frame_ns = T0_NS + frame_index * 1_000_000_000 / rate_hz;
            camera_ticks += 1;
            let world_ns = cell.world().time_ns().unwrap_or(0);
            // The planner runs (the supervisor started it) and waits for a picture this new.
            let wanted = t >= planner_start
                && planner
                    .wants_frame_after_ns()
                    .is_some_and(|after| world_ns >= after);
            if wanted {
                camera.capture(t, cell.world(), cell.snapshot())?;
            }
        }
        if t >= next_plan_ns {
            next_plan_ns += PLANNER_PERIOD_NS;
            // As the planner's shell: it claims the lease and sees the arm only while it holds it.
            if let Some(claim) = commander.claim_due(t) {
                cell.send_command(claim);
            }
            let holds = cell.status().is_some_and(|s| commander.holds(s));
            let out = planner.step(
                t,
                &Inputs {
                    arm_state: Some(cell.state()).filter(|_| holds),
                    arm_status: cell.status().filter(|_| holds),
                    detections: camera.newest(),
                },
            );
            if let Some(plan) = &out.plan {
                plan_seq += 1;
                let mut wire = TrajectoryV2::default();
                wire.write_plan(plan_seq, t, (commander.id(), plan.plan_id), &plan.plan)?;
                cell.send_plan(wire);
                following = Some((plan.plan_id, plan.plan.clone()));
            }
            for event in &out.events {
                if let LogEvent::Failed { reason } = event {
                    failure = Some(reason.clone());
                }
                if ctx.trace {
                    trace.push(format!(
                        "{:8.3} s planner: {event}",
                        (t - T0_NS) as f64 / 1e9
                    ));
                }
            }
            status = Some(out.status);
        }
        if ctx.trace && cell.world_events().len() > world_seen {
            for e in &cell.world_events()[world_seen..] {
                trace.push(format!(
                    "{:8.3} s world: {:?}",
                    (e.t_ns.saturating_sub(T0_NS)) as f64 / 1e9,
                    e.event
                ));
            }
            world_seen = cell.world_events().len();
        }
    }
    let duration_s = status.map_or(0.0, |s| s.elapsed_ns as f64 / 1e9);
    // The status message is cut to its wire capacity; a failure's whole reason is in the log.
    let message = failure.unwrap_or_else(|| {
        status
            .as_ref()
            .and_then(|s| s.message().ok())
            .unwrap_or("")
            .to_owned()
    });
    let planner_end_ns = t;
    while t < planner_end_ns + AFTERMATH_NS {
        t += period;
        cell.tick(t)?;
    }
    if ctx.trace {
        for e in &cell.world_events()[world_seen..] {
            trace.push(format!(
                "{:8.3} s world (aftermath): {:?}",
                (e.t_ns.saturating_sub(T0_NS)) as f64 / 1e9,
                e.event
            ));
        }
    }
    let world = cell.world().world();
    let counts = world.counts();
    let colors = match &planner {
        // The sky's colours are the ones the planner bound its layers to.
        Job::Task(p) if ctx.task == Task::Sky => p.slots().iter().map(|s| s.color).collect(),
        _ => target_colors(ctx),
    };
    let check = score::check_world(ctx.task, ctx.planner, &colors, world);
    let step = planner.task_step();
    let sky = (ctx.task == Task::Sky).then(|| {
        let limit = match &planner {
            _ if timed_out => "time",
            _ if message.contains("fell") => "stability",
            _ if step != TaskStep::Done => "failed",
            // Done, but less stands than the planner built: it fell after its last look.
            _ if check.stack.len() < colors.len() => "stability",
            Job::Task(p) => p.sky().map_or("failed", |(_, l)| l.name()),
            Job::CalibrateArm(_) => "failed",
        };
        (check.stack.len(), limit.to_owned())
    });
    let (success, reason) = judge(&Ending {
        timed_out,
        timeout_s: ctx.timeout_ns as f64 / 1e9,
        step,
        message: &message,
        check: &check,
        counts,
        overloads: cell.overloads(),
        events: cell.world_events(),
    });
    let moved = world
        .blocks()
        .zip(&start)
        .filter(|(b, s)| {
            (0..3)
                .map(|i| (b.centre_mm[i] - s[i]).powi(2))
                .sum::<f64>()
                .sqrt()
                > MOVED_MM
        })
        .count();
    let core_status = cell.status().copied().unwrap_or_default();
    let cam = camera.counters();
    let outcome = SceneOutcome {
        index: spec.index,
        seed: spec.seed,
        pre_stacked: spec.pre_stacked,
        success,
        planner_step: step.to_string(),
        duration_s,
        reason,
        planner_message: message,
        world_agrees: check.agrees,
        stack: check.stack.iter().map(|c| c.name().to_owned()).collect(),
        tower_height: sky.as_ref().map(|s| s.0),
        sky_limit: sky.map(|s| s.1),
        dropped: counts.dropped,
        knocked: counts.knocked,
        nudged: counts.nudged,
        crashes: counts.crashes,
        overloads: cell.overloads(),
        max_misalignment_mm: check.max_misalignment_mm,
        max_tilt_deg: check.max_tilt_deg,
        grasped: counts.grasped,
        blocks_moved: moved,
        frames: cam.frames,
        camera_ticks,
        detections: cam.detections,
        plans_sent: cell.counters().plans_sent,
        plans_accepted: core_status.accepted_plans,
        plans_rejected: core_status.rejected_plans,
        max_tracking_mm,
        tracking_error_rad: tracking.summary(),
        tracking,
        bound_s,
        bound_ratio: bound_s
            .filter(|b| success && *b > 0.0)
            .map(|b| duration_s / b),
        simulated_s: (t - T0_NS) as f64 / 1e9,
        trace,
    };
    Ok((outcome, planner))
}

/// How a scene ended, for [`judge`].
struct Ending<'a> {
    timed_out: bool,
    timeout_s: f64,
    step: TaskStep,
    message: &'a str,
    check: &'a score::WorldCheck,
    counts: EventCounts,
    overloads: u32,
    events: &'a [TimedEvent],
}

/// Whether the scene succeeded, and the reason: the first of a timeout, the planner not done,
/// a crash of the arm, a servo's overload alarm, the world disagreeing with the task (the
/// tower's limits included), a block dropped or knocked; else `done`.
fn judge(e: &Ending<'_>) -> (bool, String) {
    let (step, counts) = (e.step, e.counts);
    let events = || e.events.iter().map(|t| &t.event);
    let reason = if e.timed_out {
        format!(
            "timeout after {:.0} s of simulated time ({step}: {})",
            e.timeout_s, e.message
        )
    } else if step != TaskStep::Done {
        format!("planner {step}: {}", e.message)
    } else if counts.crashes > 0 {
        let n = counts.crashes;
        let plural = if n == 1 { "" } else { "es" };
        format!("{n} crash{plural}: {}", first_crash(events()))
    } else if e.overloads > 0 {
        format!(
            "{} servo overload alarm(s) (stalled at full duty)",
            e.overloads
        )
    } else if !e.check.agrees {
        format!("planner done but the world disagrees: {}", e.check.detail)
    } else if counts.dropped > 0 || counts.knocked > 0 {
        format!(
            "{} dropped, {} knocked: {}",
            counts.dropped,
            counts.knocked,
            first_mishap(events())
        )
    } else {
        return (true, "done".to_owned());
    };
    (false, reason)
}

/// The colours the task puts in order.
pub fn target_colors(ctx: &RunContext<'_>) -> Vec<BlockColor> {
    match ctx.task {
        Task::PickStack(c) => c.to_vec(),
        Task::Place { color, .. } => vec![color],
        Task::Stack | Task::Line => ctx.planner.colors.clone(),
        // Bound by the planner as it goes (see `run_job`); the sort's are the blocks'.
        Task::Sky | Task::Sort => Vec::new(),
    }
}

/// The first drop or knock, in words.
fn first_mishap<'e>(mut events: impl Iterator<Item = &'e WorldEvent>) -> String {
    events
        .find(|e| {
            matches!(e, WorldEvent::Dropped { .. })
                || matches!(e, WorldEvent::Knocked { cause, .. } if *cause != KnockCause::Picking)
        })
        .map_or_else(String::new, |e| match *e {
            WorldEvent::Dropped {
                time_s, id, reason, ..
            } => format!("block {id} dropped at world time {time_s:.2} s ({reason:?})"),
            WorldEvent::Knocked {
                time_s,
                id,
                cause,
                moved_mm,
                ..
            } => format!(
                "block {id} knocked at world time {time_s:.2} s by {cause:?}, moved {moved_mm:.1} mm"
            ),
            _ => String::new(),
        })
}

/// The first crash, in words.
fn first_crash<'e>(mut events: impl Iterator<Item = &'e WorldEvent>) -> String {
    events
        .find_map(|e| match *e {
            WorldEvent::Crash {
                time_s,
                solid,
                other,
                depth_mm,
            } => Some(format!(
                "the {} against the {} at world time {time_s:.2} s ({depth_mm:.2} mm deep)",
                solid.name(),
                other.name()
            )),
            _ => None,
        })
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::{Obstacle, Solid};

    #[test]
    fn a_crash_fails_a_scene_the_world_agrees_with() {
        let check = score::WorldCheck {
            agrees: true,
            stack: vec![BlockColor::Red],
            max_misalignment_mm: Some(1.0),
            max_tilt_deg: 0.1,
            detail: String::new(),
        };
        let crash = TimedEvent {
            t_ns: T0_NS + 5_000_000_000,
            event: WorldEvent::Crash {
                time_s: 8.0,
                solid: Solid::Cup,
                other: Obstacle::Board,
                depth_mm: 0.25,
            },
        };
        let mut ending = Ending {
            timed_out: false,
            timeout_s: 240.0,
            step: TaskStep::Done,
            message: "done",
            check: &check,
            counts: EventCounts::default(),
            overloads: 0,
            events: &[],
        };
        assert_eq!(judge(&ending), (true, "done".to_owned()));
        ending.overloads = 1;
        assert!(!judge(&ending).0, "an overload fails the scene");
        ending.overloads = 0;
        let events = [crash];
        ending.events = &events;
        ending.counts.crashes = 1;
        let (success, reason) = judge(&ending);
        assert!(!success);
        assert_eq!(
            reason,
            "1 crash: the cup against the board at world time 8.00 s (0.25 mm deep)"
        );
        // A tower past the limits fails as the world disagreeing.
        let off = score::WorldCheck {
            agrees: false,
            detail: "layer 2 (blue) sits 11.0 mm off the one below (limit 10 mm)".into(),
            ..check.clone()
        };
        ending.counts.crashes = 0;
        ending.check = &off;
        let (success, reason) = judge(&ending);
        assert!(!success && reason.contains("11.0 mm off"), "{reason}");
    }
}
