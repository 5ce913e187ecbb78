//! The task planner of rexarm (seed section VII, made reliable): it reads the camera's block
//! detections and the arm's state, and sends pick-and-place plans to the servo loop until the
//! task (`stack`, `line` or `pick-stack`) is done.
//!
//! - [`Planner`] is the pure core: `step(now_ns, &Inputs) -> Outputs`, no I/O, no clock, no
//!   threads, deterministic; a lockstep evaluator composes it with the servo loop, the world and
//!   the detector on a virtual clock.
//! - [`task`] turns a task into slots and compares them with each picture ([`task::assess`]);
//!   [`scene`] reads a detection (seed Eq. 12: the stack's height); [`motion`] builds the
//!   waypoints of seed Eq. 13 (pick) and Eq. 14 (place, from the side above the third layer),
//!   solves the IK and times the cubic plans.
//! - [`run`] is the process shell on iceoryx2 (see `README.md`).
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod bound;
pub mod calibrate;
pub mod config;
mod core;
pub mod error;
mod events;
mod job;
pub mod motion;
pub mod operator;
pub mod scene;
pub mod task;
mod worker;

mod cli;
mod shell;

pub use crate::calibrate::{ArmCalibrationFile, ArmCalibrator};
pub use crate::core::{
    Inputs, Outputs, PlanOut, Planner, SkyLimit, TaskSummary, reachable_layers, sky_slots,
    sort_slots,
};
pub use cli::{Args, TaskArg};
pub use config::{LineSpec, PlannerConfig, Rect, SortZones, Tuning};
pub use error::{MotionError, SetupError};
pub use events::LogEvent;
pub use job::Job;
pub use shell::{RunError, run};
pub use task::Task;

#[cfg(test)]
mod tests;
