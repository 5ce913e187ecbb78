//! What the planner reports for people: progress lines a supervisor shows, and warnings.

use core::fmt;

use shared_types::{BlockColor, TaskKind};

use crate::task::Purpose;

/// One thing that happened in a [`Planner::step`](crate::Planner::step).
#[derive(Debug, Clone, PartialEq)]
pub enum LogEvent {
    /// The task began.
    Started {
        /// Which task.
        task: TaskKind,
        /// Slots to fill.
        slots: usize,
    },
    /// The planner waits (for the arm, the camera).
    Waiting {
        /// For what.
        why: String,
    },
    /// A fresh picture was read.
    Observed {
        /// Blocks in it.
        blocks: usize,
        /// Seed Eq. 12 at the stack location.
        stack_layers: u32,
        /// Slots holding their colour.
        satisfied: usize,
    },
    /// The next move was chosen.
    Decided {
        /// Why the block moves.
        purpose: Purpose,
        /// Its colour.
        color: BlockColor,
        /// Where it is (top face centre), mm.
        from_mm: [f64; 3],
        /// Where it goes, mm.
        to_mm: [f64; 2],
        /// At which layer.
        layer: u32,
    },
    /// A plan went to the servo loop.
    PlanSent {
        /// Its id.
        plan_id: u64,
        /// What it does.
        what: &'static str,
        /// Its duration, s.
        duration_s: f64,
    },
    /// The servo loop refused a plan, or never took it.
    PlanRefused {
        /// Its id.
        plan_id: u64,
        /// The servo loop's reason.
        reason: String,
    },
    /// The camera shows the picked block gone from where it was.
    PickVerified {
        /// Its colour.
        color: BlockColor,
    },
    /// The block is still where it was after a grasp.
    GraspFailed {
        /// Its colour.
        color: BlockColor,
        /// Attempts so far.
        attempt: u32,
    },
    /// A block stands where it should.
    Placed {
        /// Its colour.
        color: BlockColor,
        /// Layer.
        layer: u32,
        /// Centre offset from the slot, mm.
        offset_mm: f64,
        /// Why it was moved.
        purpose: Purpose,
    },
    /// A block landed off its slot by more than the tolerance, or not there at all.
    PlaceFailed {
        /// Its colour.
        color: BlockColor,
        /// Offset from the slot, mm (`None`: not near the slot at all).
        offset_mm: Option<f64>,
        /// Attempts so far.
        attempt: u32,
    },
    /// Fewer slots hold their colour than before: a tower fell or a block was knocked.
    Rebuilding {
        /// Slots held before.
        had: usize,
        /// Slots held now.
        now: usize,
    },
    /// A move could not be planned (reach, collision); another block is tried.
    Unplannable {
        /// The block's colour.
        color: BlockColor,
        /// Why.
        reason: String,
    },
    /// A detection sample failed its checks and was ignored.
    BadDetection {
        /// Why.
        reason: String,
    },
    /// The task is complete.
    Done {
        /// Time since it started, s.
        elapsed_s: f64,
        /// Pick-and-place moves made.
        moves: u32,
    },
    /// The task failed.
    Failed {
        /// Why.
        reason: String,
    },
    /// The arm calibration routine ended with a fit.
    ArmFitted {
        /// Transfers it used.
        transfers: usize,
        /// RMS miss of the nominal arm over them, mm.
        rms_nominal_mm: f64,
        /// ... of the fitted arm, mm.
        rms_fitted_mm: f64,
        /// ... of each transfer by a fit of the others, mm.
        rms_holdout_mm: f64,
        /// Whether the fit is used (else the nominal arm: it did not predict better).
        accepted: bool,
        /// Time the routine took, s.
        elapsed_s: f64,
    },
}

impl LogEvent {
    /// Whether this is a warning (a retry, a refusal, a failure) rather than progress.
    pub const fn is_warning(&self) -> bool {
        matches!(
            self,
            Self::PlanRefused { .. }
                | Self::GraspFailed { .. }
                | Self::PlaceFailed { .. }
                | Self::Rebuilding { .. }
                | Self::Unplannable { .. }
                | Self::BadDetection { .. }
                | Self::Failed { .. }
        )
    }
}

fn purpose_text(purpose: &Purpose) -> &'static str {
    match purpose {
        Purpose::Place { .. } => "place",
        Purpose::Fix { .. } => "re-place",
        Purpose::Clear => "set aside",
    }
}

impl fmt::Display for LogEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Started { task, slots } => write!(f, "task {task} started: {slots} blocks"),
            Self::Waiting { why } => write!(f, "waiting: {why}"),
            Self::Observed {
                blocks,
                stack_layers,
                satisfied,
            } => write!(
                f,
                "observed {blocks} blocks, {stack_layers} layers at the stack, {satisfied} in place"
            ),
            Self::Decided {
                purpose,
                color,
                from_mm,
                to_mm,
                layer,
            } => write!(
                f,
                "{} {color}: from ({:.0}, {:.0}, {:.0}) to ({:.0}, {:.0}) layer {layer}",
                purpose_text(purpose),
                from_mm[0],
                from_mm[1],
                from_mm[2],
                to_mm[0],
                to_mm[1]
            ),
            Self::PlanSent {
                plan_id,
                what,
                duration_s,
            } => write!(f, "plan {plan_id}: {what}, {duration_s:.2} s"),
            Self::PlanRefused { plan_id, reason } => write!(f, "plan {plan_id} refused: {reason}"),
            Self::PickVerified { color } => write!(f, "{color} picked: gone from its place"),
            Self::GraspFailed { color, attempt } => {
                write!(
                    f,
                    "{color} still there after grasp attempt {attempt}: re-grasping"
                )
            }
            Self::Placed {
                color,
                layer,
                offset_mm,
                purpose,
            } => write!(
                f,
                "{color} {}: layer {layer}, {offset_mm:.1} mm off",
                match purpose {
                    Purpose::Clear => "set aside",
                    _ => "placed",
                }
            ),
            Self::PlaceFailed {
                color,
                offset_mm: Some(offset),
                attempt,
            } => write!(
                f,
                "{color} landed {offset:.1} mm off (attempt {attempt}): re-placing"
            ),
            Self::PlaceFailed {
                color,
                offset_mm: None,
                attempt,
            } => write!(f, "{color} not where it was placed (attempt {attempt})"),
            Self::Rebuilding { had, now } => {
                write!(f, "{had} blocks were in place, now {now}: rebuilding")
            }
            Self::Unplannable { color, reason } => write!(f, "cannot move {color}: {reason}"),
            Self::BadDetection { reason } => write!(f, "detection ignored: {reason}"),
            Self::Done { elapsed_s, moves } => {
                write!(f, "task done in {elapsed_s:.1} s, {moves} moves")
            }
            Self::Failed { reason } => write!(f, "task failed: {reason}"),
            Self::ArmFitted {
                transfers,
                rms_nominal_mm,
                rms_fitted_mm,
                rms_holdout_mm,
                accepted,
                elapsed_s,
            } => write!(
                f,
                "arm calibrated in {elapsed_s:.1} s from {transfers} transfers: blocks landed \
                 {rms_nominal_mm:.2} mm RMS from where the nominal arm says, {rms_fitted_mm:.2} \
                 mm from the fitted arm's, {rms_holdout_mm:.2} mm from a fit of the others; {}",
                if *accepted {
                    "the fit is used"
                } else {
                    "the fit is rejected, the nominal arm is used"
                }
            ),
        }
    }
}
