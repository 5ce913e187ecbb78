//! What a planner process runs: a task, or the arm calibration routine; one interface for the
//! shell and for a lockstep harness.

use shared_types::{TaskKind, TaskStep};

use crate::calibrate::ArmCalibrator;
use crate::core::{Inputs, Outputs, Planner};

/// A task of the planner or the arm calibration.
#[derive(Debug, Clone)]
pub enum Job {
    /// A task (stack, line, pick-stack).
    Task(Box<Planner>),
    /// The arm calibration routine.
    CalibrateArm(Box<ArmCalibrator>),
}

impl Job {
    /// One step at `now_ns` (see [`Planner::step`]).
    pub fn step(&mut self, now_ns: u64, inputs: &Inputs<'_>) -> Outputs {
        match self {
            Self::Task(p) => p.step(now_ns, inputs),
            Self::CalibrateArm(c) => c.step(now_ns, inputs),
        }
    }

    /// Whether it ended.
    pub fn finished(&self) -> bool {
        match self {
            Self::Task(p) => p.finished(),
            Self::CalibrateArm(c) => c.finished(),
        }
    }

    /// Its step now.
    pub fn task_step(&self) -> TaskStep {
        match self {
            Self::Task(p) => p.task_step(),
            Self::CalibrateArm(c) => c.task_step(),
        }
    }

    /// See [`Planner::wants_frame_after_ns`].
    pub fn wants_frame_after_ns(&self) -> Option<u64> {
        match self {
            Self::Task(p) => p.wants_frame_after_ns(),
            Self::CalibrateArm(c) => c.wants_frame_after_ns(),
        }
    }

    /// What it is, on the wire.
    pub fn kind(&self) -> TaskKind {
        match self {
            Self::Task(p) => p.task_kind(),
            Self::CalibrateArm(_) => TaskKind::CalibrateArm,
        }
    }
}
