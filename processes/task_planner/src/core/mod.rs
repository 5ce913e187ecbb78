//! The planner's pure core: `Planner::step(now_ns, &Inputs) -> Outputs`, no I/O, no clock, no
//! threads; the same inputs at the same times give the same plans.
//!
//! Per block it runs observe -> pick -> verify pick -> place -> verify place, and before every
//! decision it waits for a detection whose frame was captured after the last motion ended
//! (plus the settle time). Each decision reads the whole picture again ([`assess`]), so a missed
//! grasp, an offset block, a fallen tower or a restart mid-task are handled by the same code.

use shared_types::{
    ArmMode, ArmStateV1, ArmStatusV2, BlockColor, BlockDetectionsV1, NO_COLOR, TaskStatusV2,
    TaskStep,
};
use trajectory::Plan;

use crate::config::PlannerConfig;
use crate::events::LogEvent;
use crate::motion::{MotionPlanner, Planned};
use crate::scene::{Scene, Seen};
mod hidden;
mod moving;
mod sky;
mod sort;
mod summary;
mod transfers;
mod verify;

pub use sky::{SkyLimit, reachable_layers, sky_slots};
pub use sort::sort_slots;
pub use summary::TaskSummary;

use crate::task::{Decision, Move, Purpose, Slot, Task, assess, placement_offset};

/// Blocks this close to the cup (horizontally) may be hidden by the hand, mm.
const HIDDEN_RADIUS_MM: f64 = 60.0;
/// Free spots tried as a relay for a block that cannot be carried to its place directly.
const RELAY_SPOTS: usize = 24;
/// Moves tried per decision when some cannot be planned.
const MAX_UNPLANNABLE: usize = 6;
/// `Phase::Moving::sent_ns` of a plan handed out by the last step and not yet seen sent.
const NOT_YET_SENT: u64 = u64::MAX;
/// The cup is at the holding pose within this distance, mm.
const AT_HOLD_MM: f64 = 5.0;

/// What the planner reads each step: the newest sample of each input, if any has arrived.
#[derive(Debug, Clone, Copy, Default)]
pub struct Inputs<'a> {
    /// The servo loop's newest `arm/state`.
    pub arm_state: Option<&'a ArmStateV1>,
    /// The servo loop's newest `arm/status`.
    pub arm_status: Option<&'a ArmStatusV2>,
    /// The newest `vision/blocks` (its `frame_stamp_ns` says when the scene was seen).
    pub detections: Option<&'a BlockDetectionsV1>,
}

/// A plan to send to the servo loop on `arm/trajectory`.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanOut {
    /// Unique, nonzero id.
    pub plan_id: u64,
    /// The plan; its first knot is the arm's present joints.
    pub plan: Plan,
}

/// What one step produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// A plan to send now, if any.
    pub plan: Option<PlanOut>,
    /// The task status (publish it when `status_changed`, and now and then anyway).
    pub status: TaskStatusV2,
    /// Whether the status differs from the previous step's (apart from time).
    pub status_changed: bool,
    /// What happened, for the log.
    pub events: Vec<LogEvent>,
}

/// What a motion in flight is for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum MotionKind {
    ToHold,
    Pick(Move),
    Place(Move),
}

/// What to check in the next fresh picture.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Check {
    Decide,
    /// The planner started with the pump on (restarted mid-carry): set the block down first.
    SetDown,
    Pick(Move),
    Place(Move),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Start,
    Moving {
        plan_id: u64,
        sent_ns: u64,
        accepted: bool,
        kind: MotionKind,
    },
    Observing(Check),
    Done,
    Failed,
}

impl Phase {
    const fn index(&self) -> u8 {
        match self {
            Self::Start => 0,
            Self::Moving { .. } => 1,
            Self::Observing(_) => 2,
            Self::Done => 3,
            Self::Failed => 4,
        }
    }
}

/// The task planner (seed section VII made reliable).
#[derive(Debug, Clone)]
pub struct Planner {
    cfg: PlannerConfig,
    task: Task,
    slots: Vec<Slot>,
    phase: Phase,
    started_ns: Option<u64>,
    /// A picture counts only if captured after this (the last motion's end) plus the settle time.
    motion_end_ns: u64,
    /// Frame stamp of the last picture used: each decision uses a newer one.
    last_frame_ns: Option<u64>,
    next_plan_id: u64,
    step: TaskStep,
    target: Option<BlockColor>,
    satisfied: usize,
    attempts: u32,
    attempt_key: Option<(BlockColor, Purpose)>,
    refusals: u32,
    rebuilds: u32,
    moves: u32,
    missing: u32,
    camera_warned: bool,
    observe_alt: bool,
    /// The placement check saw nothing once and looks again before it judges.
    place_rechecked: bool,
    /// Since when a place's end waits for the gripper's pump state (a restarted servo loop does
    /// not know it until the board answers), ns.
    pump_wait_ns: Option<u64>,
    /// The offset measured when each slot was filled, mm.
    slot_offsets: Vec<Option<f64>>,
    /// Blocks picked but not found where they were set down.
    dropped: u32,
    finished_ns: Option<u64>,
    /// The previous picture, and blocks it showed that the arm hides now.
    last_scene: Option<Scene>,
    hidden: Vec<Seen>,
    message: String,
    status_seq: u64,
    last_reported: Option<(u8, u8, u8, u8, String)>,
    /// The blocks moved and the joints that moved them (for an arm calibration).
    transfers: transfers::TransferLog,
    /// The sky: the highest layer the arm can place at the site (found at the first decision) ...
    sky_max_layers: Option<u32>,
    /// ... and why the bound layers end where they do.
    sky_limit: Option<sky::SkyLimit>,
    /// Blocks the sky gave up grasping (where they were seen), left out of its layers.
    sky_skip: Vec<[f64; 2]>,
    /// The sort: blocks in view that found no free spot in their zone at the last binding.
    sort_unplaced: usize,
    /// The sort looked round from the leaning pose before ending.
    sort_looked_round: bool,
}

impl Planner {
    /// A planner for `task`; plan ids count up from `first_plan_id` (pass something unique per
    /// run, e.g. the start time, so a restarted planner never reuses an id; 0 is taken as 1).
    pub fn new(cfg: PlannerConfig, task: Task, first_plan_id: u64) -> Self {
        let slots = task.slots(&cfg);
        let slot_count = slots.len();
        Self {
            cfg,
            task,
            slots,
            phase: Phase::Start,
            started_ns: None,
            motion_end_ns: 0,
            last_frame_ns: None,
            next_plan_id: first_plan_id.max(1),
            step: TaskStep::Idle,
            target: None,
            satisfied: 0,
            attempts: 0,
            attempt_key: None,
            refusals: 0,
            rebuilds: 0,
            moves: 0,
            missing: 0,
            camera_warned: false,
            observe_alt: false,
            place_rechecked: false,
            pump_wait_ns: None,
            slot_offsets: vec![None; slot_count],
            dropped: 0,
            finished_ns: None,
            last_scene: None,
            hidden: Vec::new(),
            message: String::from("starting"),
            status_seq: 0,
            last_reported: None,
            transfers: transfers::TransferLog::default(),
            sky_max_layers: None,
            sky_limit: None,
            sky_skip: Vec::new(),
            sort_unplaced: 0,
            sort_looked_round: false,
        }
    }

    /// The task's slots, in order.
    pub fn slots(&self) -> &[Slot] {
        &self.slots
    }

    /// The configuration.
    pub fn config(&self) -> &PlannerConfig {
        &self.cfg
    }

    /// Whether the task ended (done or failed).
    pub fn finished(&self) -> bool {
        matches!(self.phase, Phase::Done | Phase::Failed)
    }

    /// The task's step now ([`TaskStep::Done`] or [`TaskStep::Failed`] at the end).
    pub fn task_step(&self) -> TaskStep {
        self.step
    }

    /// While the planner waits for a picture: the earliest capture time it will take, ns (the
    /// last motion's end, plus the settle time unless it checks a pick). `None` while it moves
    /// or has finished. A lockstep harness renders a frame only when this is `Some`.
    pub fn wants_frame_after_ns(&self) -> Option<u64> {
        match self.phase {
            Phase::Observing(check) => Some(self.earliest_frame_ns(check)),
            Phase::Start => Some(self.motion_end_ns.saturating_add(self.cfg.tuning.settle_ns)),
            _ => None,
        }
    }

    /// One step at `now_ns` (the caller's monotonic clock, the one the inputs are stamped on).
    pub fn step(&mut self, now_ns: u64, inputs: &Inputs<'_>) -> Outputs {
        let mut events = Vec::new();
        if self.started_ns.is_none() {
            self.started_ns = Some(now_ns);
            events.push(LogEvent::Started {
                task: self.task.kind(),
                slots: self.slots.len(),
            });
        }
        if let Some(state) = inputs.arm_state {
            self.transfers.observe(state);
        }
        let plan = match self.phase {
            Phase::Done | Phase::Failed => None,
            Phase::Start => self.start(now_ns, inputs, &mut events),
            Phase::Moving {
                plan_id,
                sent_ns,
                accepted,
                kind,
            } => self.moving(
                now_ns,
                inputs,
                (plan_id, sent_ns, accepted, kind),
                &mut events,
            ),
            Phase::Observing(check) => self.observing(now_ns, inputs, check, &mut events),
        };
        if self.finished() && self.finished_ns.is_none() {
            self.finished_ns = Some(now_ns);
        }
        let (status, status_changed) = self.status(now_ns);
        Outputs {
            plan,
            status,
            status_changed,
            events,
        }
    }

    fn start(
        &mut self,
        now_ns: u64,
        inputs: &Inputs<'_>,
        events: &mut Vec<LogEvent>,
    ) -> Option<PlanOut> {
        let Some(state) = inputs.arm_state else {
            self.wait("no arm/state yet", events);
            return None;
        };
        match state.mode() {
            Ok(ArmMode::Holding) => {}
            Ok(mode) => {
                self.wait(&format!("the arm is {mode}"), events);
                return None;
            }
            Err(e) => {
                self.wait(&format!("bad arm/state: {e}"), events);
                return None;
            }
        }
        let q = state.position_rad;
        if state.pump_on() == Ok(true) {
            // A block on the cup (a planner restarted mid-carry): moving to the observing pose
            // would drop it from high up; look, then set it down where the arm is.
            self.motion_end_ns = now_ns;
            self.observe(Check::SetDown, "holding a block: setting it down first");
            return None;
        }
        let empty = Scene {
            frame_stamp_ns: 0,
            blocks: Vec::new(),
        };
        let motion = MotionPlanner::new(&self.cfg, &empty);
        let cup = self.cfg.arm.fk(&q).position_mm();
        if let Ok(hold_q) = motion.hold_q(&q) {
            let hold = self.cfg.arm.fk(&hold_q).position_mm();
            let off = (0..3)
                .map(|i| (cup[i] - hold[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            if off <= AT_HOLD_MM {
                self.motion_end_ns = now_ns;
                self.observe(Check::Decide, "observing");
                return None;
            }
        }
        match motion.to_hold(&q, false) {
            Ok(planned) => Some(self.send(planned, MotionKind::ToHold, events)),
            Err(e) => {
                self.fail(format!("cannot reach the holding pose: {e}"), events);
                None
            }
        }
    }

    fn observing(
        &mut self,
        now_ns: u64,
        inputs: &Inputs<'_>,
        check: Check,
        events: &mut Vec<LogEvent>,
    ) -> Option<PlanOut> {
        let earliest = self.earliest_frame_ns(check);
        let fresh = inputs.detections.filter(|d| {
            d.frame_stamp_ns >= earliest && self.last_frame_ns.is_none_or(|t| d.frame_stamp_ns > t)
        });
        let Some(detections) = fresh else {
            let waited = now_ns.saturating_sub(self.motion_end_ns);
            if waited > self.cfg.tuning.camera_timeout_ns && !self.camera_warned {
                self.camera_warned = true;
                self.wait(
                    &format!("no fresh picture for {:.1} s", waited as f64 / 1e9),
                    events,
                );
            }
            return None;
        };
        self.camera_warned = false;
        self.last_frame_ns = Some(detections.frame_stamp_ns);
        let scene = match Scene::from_detections(detections, self.cfg.tuning.min_confidence) {
            Ok(scene) => scene,
            Err(e) => {
                events.push(LogEvent::BadDetection {
                    reason: e.to_string(),
                });
                return None;
            }
        };
        let Some(state) = inputs.arm_state else {
            self.wait("no arm/state", events);
            return None;
        };
        let q = state.position_rad;
        let scene = if self.task.stacked() {
            crate::task::reconcile_stack_top(&self.slots, scene, &self.cfg)
        } else {
            scene
        };
        self.remember_hidden(&q, &scene);
        match check {
            Check::Decide => self.decide(now_ns, &q, &scene, events),
            Check::SetDown => self.set_down(&q, &scene, events),
            Check::Pick(m) => self.verify_pick(now_ns, &q, &scene, m, events),
            Check::Place(m) => {
                let seen = placement_offset(&scene, m.block.color, &m.dest, self.cfg.block_size_mm);
                if seen.is_none() && !self.place_rechecked {
                    // One more picture before judging: the arm may still hide the place.
                    self.place_rechecked = true;
                    self.motion_end_ns = now_ns;
                    self.observe(check, "looking at the placement again");
                    return None;
                }
                self.place_rechecked = false;
                self.verify_place(&scene, &m, events);
                if self.finished() {
                    return None;
                }
                self.decide(now_ns, &q, &scene, events)
            }
        }
    }

    /// The earliest capture time a check takes: the last motion's end, plus the settle time
    /// unless the check follows a pick (the arm holds the block clear of the board: nothing was
    /// let go, nothing has to come to rest).
    fn earliest_frame_ns(&self, check: Check) -> u64 {
        match check {
            Check::Pick(_) => self.motion_end_ns,
            Check::Decide | Check::SetDown | Check::Place(_) => {
                self.motion_end_ns.saturating_add(self.cfg.tuning.settle_ns)
            }
        }
    }

    fn decide(
        &mut self,
        now_ns: u64,
        q: &[f64; 6],
        scene: &Scene,
        events: &mut Vec<LogEvent>,
    ) -> Option<PlanOut> {
        let s = self.cfg.block_size_mm;
        let mut skip = Vec::new();
        // The sort's (block, spot) pairs whose moves could not be planned.
        let mut bad_spots: Vec<([f64; 2], [f64; 2])> = Vec::new();
        let mut failures = 0;
        let mut unplannable = None;
        let mut first = true;
        loop {
            match self.task {
                Task::Sky => self.bind_sky(scene, &skip),
                Task::Sort => self.bind_sort(scene, &skip, &bad_spots),
                _ => {}
            }
            let a = assess(
                &self.slots,
                self.task.stacked(),
                scene,
                &self.cfg,
                self.satisfied,
                &skip,
            );
            if first {
                first = false;
                events.push(LogEvent::Observed {
                    blocks: scene.blocks.len(),
                    stack_layers: scene.layers_at(self.cfg.stack_xy_mm, s),
                    satisfied: a.satisfied,
                });
                if a.satisfied < self.satisfied {
                    events.push(LogEvent::Rebuilding {
                        had: self.satisfied,
                        now: a.satisfied,
                    });
                    self.rebuilds += 1;
                    if self.rebuilds > self.cfg.tuning.max_rebuilds {
                        self.satisfied = a.satisfied;
                        self.fail(
                            format!("blocks fell {} times, giving up", self.rebuilds),
                            events,
                        );
                        return None;
                    }
                }
                self.satisfied = a.satisfied;
            }
            if self.task == Task::Sort
                && a.decision == Decision::Done
                && let Some(out) = self.sort_before_done(q, scene, events)
            {
                return out;
            }
            let m = match a.decision {
                Decision::Done => {
                    self.phase = Phase::Done;
                    self.step = TaskStep::Done;
                    self.target = None;
                    let elapsed_s = self.elapsed_ns(now_ns) as f64 / 1e9;
                    self.message = format!("done in {elapsed_s:.1} s");
                    if let Some(why) = self.sky_stop_note() {
                        self.message = format!("{}: {why}", self.message);
                    }
                    events.push(LogEvent::Done {
                        elapsed_s,
                        moves: self.moves,
                    });
                    return None;
                }
                Decision::Missing(color) => {
                    self.missing += 1;
                    if self.missing > self.cfg.tuning.max_missing_observations {
                        let reason = match unplannable.take() {
                            Some(e) => format!("cannot move {color}: {e}"),
                            None => format!("no {color} block in view"),
                        };
                        self.fail(reason, events);
                        return None;
                    }
                    self.target = Some(color);
                    self.observe(Check::Decide, &format!("looking for {color}"));
                    if self.missing.is_multiple_of(3) && unplannable.is_none() {
                        // The arm may hide it: look from elsewhere, the mirrored holding pose
                        // (or back), or the observing pose leaning, the base a quarter turn
                        // further round each time.
                        if self.cfg.tuning.observe_cup_down {
                            self.observe_alt = !self.observe_alt;
                        }
                        let motion = MotionPlanner::with_hidden(&self.cfg, scene, &self.hidden);
                        let planned = if self.cfg.tuning.observe_cup_down {
                            let [x, y, z] = self.cfg.hold_mm;
                            let y = if self.observe_alt { -y } else { y };
                            motion.to_observe(q, [x, y, z], false)
                        } else {
                            motion.to_look_around(q, self.missing / 3)
                        };
                        if let Ok(planned) = planned {
                            return Some(self.send(planned, MotionKind::ToHold, events));
                        }
                    }
                    return None;
                }
                Decision::NoRoom => {
                    self.fail("no free spot left to set a block aside".to_owned(), events);
                    return None;
                }
                Decision::Move(m) => m,
            };
            let motion = MotionPlanner::with_hidden(&self.cfg, scene, &self.hidden);
            // A retry of the same move aims the cup at another height.
            let retry = self.attempt_key == Some((m.block.color, m.purpose));
            let press = if retry {
                crate::motion::PRESS_MM[self.attempts as usize % crate::motion::PRESS_MM.len()]
            } else {
                crate::motion::PRESS_MM[0]
            };
            let planned = motion
                .pick_pressing(q, &m.block, &m.dest, press)
                .map(|p| (p, m))
                .or_else(|e| self.relay(&motion, q, scene, &m).ok_or(e));
            match planned {
                Ok((planned, m)) => {
                    self.missing = 0;
                    return self.start_move(planned, m, events);
                }
                Err(e) => {
                    unplannable = Some(e.clone());
                    events.push(LogEvent::Unplannable {
                        color: m.block.color,
                        reason: e.to_string(),
                    });
                    if !(self.task == Task::Sort && sort::another_spot(&mut bad_spots, &m)) {
                        skip.push(m.block.xy());
                    }
                    failures += 1;
                    if failures >= MAX_UNPLANNABLE {
                        self.fail(format!("no move can be planned: {e}"), events);
                        return None;
                    }
                }
            }
        }
    }

    fn start_move(
        &mut self,
        planned: Planned,
        m: Move,
        events: &mut Vec<LogEvent>,
    ) -> Option<PlanOut> {
        self.moves += 1;
        if self.moves > self.cfg.tuning.max_moves {
            self.fail(
                format!("{} moves and not done", self.cfg.tuning.max_moves),
                events,
            );
            return None;
        }
        let key = (m.block.color, m.purpose);
        if self.attempt_key != Some(key) {
            self.attempt_key = Some(key);
            self.attempts = 0;
        }
        events.push(LogEvent::Decided {
            purpose: m.purpose,
            color: m.block.color,
            from_mm: m.block.top_mm,
            to_mm: m.dest.xy_mm,
            layer: m.dest.layer,
        });
        self.target = Some(m.block.color);
        self.step = TaskStep::Picking;
        self.message = match m.purpose {
            Purpose::Place { .. } => {
                format!("picking {} for layer {}", m.block.color, m.dest.layer)
            }
            Purpose::Fix { .. } => format!("re-placing {}", m.block.color),
            Purpose::Clear => format!("setting {} aside", m.block.color),
        };
        Some(self.send(planned, MotionKind::Pick(m), events))
    }

    fn send(&mut self, planned: Planned, kind: MotionKind, events: &mut Vec<LogEvent>) -> PlanOut {
        let plan_id = self.next_plan_id;
        self.next_plan_id = self.next_plan_id.wrapping_add(1).max(1);
        self.transfers.sent(&kind, &planned.plan);
        events.push(LogEvent::PlanSent {
            plan_id,
            what: match kind {
                MotionKind::ToHold => "to an observing pose",
                MotionKind::Pick(_) => "pick (Eq. 13)",
                MotionKind::Place(_) => "place (Eq. 14)",
            },
            duration_s: planned.plan.duration_s(),
        });
        // The wait for the servo loop to take it starts at the next step: in the process the
        // plan leaves after this step, which may have planned for a second or two.
        self.phase = Phase::Moving {
            plan_id,
            sent_ns: NOT_YET_SENT,
            accepted: false,
            kind,
        };
        PlanOut {
            plan_id,
            plan: planned.plan,
        }
    }

    fn observe(&mut self, check: Check, message: &str) {
        self.phase = Phase::Observing(check);
        if check == Check::Decide && !matches!(self.step, TaskStep::Recovering) {
            self.step = TaskStep::Observing;
        }
        message.clone_into(&mut self.message);
    }

    fn wait(&mut self, why: &str, events: &mut Vec<LogEvent>) {
        if self.message != why {
            why.clone_into(&mut self.message);
            events.push(LogEvent::Waiting {
                why: why.to_owned(),
            });
        }
    }

    fn fail(&mut self, reason: String, events: &mut Vec<LogEvent>) {
        self.phase = Phase::Failed;
        self.step = TaskStep::Failed;
        self.message.clone_from(&reason);
        events.push(LogEvent::Failed { reason });
    }

    fn elapsed_ns(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.started_ns.unwrap_or(now_ns))
    }

    fn status(&mut self, now_ns: u64) -> (TaskStatusV2, bool) {
        let blocks_placed = u8::try_from(self.satisfied).unwrap_or(u8::MAX);
        let target_color = self.target.map_or(NO_COLOR, BlockColor::code);
        let mut status = TaskStatusV2 {
            seq: self.status_seq,
            stamp_ns: now_ns,
            elapsed_ns: self.elapsed_ns(now_ns),
            task: self.task.kind().code(),
            state: self.phase.index(),
            blocks_placed,
            target_color,
            step: self.step.code(),
            ..TaskStatusV2::default()
        };
        status.message.set(&self.message);
        self.status_seq += 1;
        let report = (
            status.state,
            status.blocks_placed,
            status.target_color,
            status.step,
            self.message.clone(),
        );
        let changed = self.last_reported.as_ref() != Some(&report);
        if changed {
            self.last_reported = Some(report);
        }
        (status, changed)
    }
}
