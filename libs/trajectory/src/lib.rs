//! Joint-space trajectories for the Rexarm, and the lookahead sampler that streams them to
//! Dynamixel servos.
//!
//! - [`TimeScaling`]: the shape of a segment, linear (seed Eq. 1-3), cubic (seed Eq. 6-8), quintic,
//!   or pchip: blended via-points, a monotone piecewise cubic Hermite that passes through interior
//!   knots at speed (its knot velocities are a pure function of the knots, zero at the ends, at
//!   pump switches and where a joint reverses), instead of stopping at every knot.
//! - [`Plan::through`] times a list of [`Waypoint`]s (joint angles plus the suction pump flag of seed
//!   Eq. 13-14) so that no joint exceeds its [`SpeedLimits`], optionally holding still where the pump
//!   switches. [`Plan::knots`] and [`Plan::from_knots`] carry a plan across processes, and
//!   [`Plan::validate_limits`] checks a received one before it runs; [`Plan::peak_speed_rad_s`],
//!   [`Plan::peak_accel_rad_s2`] and [`Plan::validate_accel`] give the exact peaks of each segment.
//! - [`Plan::sample`] gives position, velocity and pump state at any time.
//! - [`Lookahead::command`] turns a plan into servo goal positions and moving speeds (seed III-C).
//!
//! The crate is pure: no I/O, no clock, no threads. Time is always an argument, in seconds since the
//! start of the plan; sampling allocates nothing and is meant for the 1 kHz servo loop.
//!
//! ```
//! use trajectory::{Lookahead, Plan, PlanOptions, SpeedLimits, Waypoint};
//!
//! let home = Waypoint { q_rad: [0.0; 6], pump_on: false };
//! let above = Waypoint { q_rad: [0.8, -0.4, 1.2, 0.3, 0.0, 0.0], pump_on: false };
//! let grip = Waypoint { q_rad: [0.8, -0.6, 1.3, 0.4, 0.0, 0.0], pump_on: true };
//! let limits = SpeedLimits::new([2.5; 6])?;
//! let options = PlanOptions { pump_dwell_s: 0.4, ..PlanOptions::default() };
//! let plan = Plan::through(&home, &[above, grip, above, home], &limits, &options)?;
//!
//! let lookahead = Lookahead::new(0.1, [0.05; 6], [2.5; 6])?;
//! let mut t_s = 0.0;
//! while t_s <= plan.duration_s() {
//!     let command = lookahead.command(&plan, t_s);
//!     assert!(command.speed_rad_s.iter().all(|&speed| speed > 0.0));
//!     t_s += 0.001;
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

mod error;
mod lookahead;
mod pchip;
mod plan;
mod scaling;

pub use error::{LookaheadError, PlanError, SpeedLimitError};
pub use lookahead::{Lookahead, ServoCommand};
pub use plan::{Knot, Plan, PlanOptions, Sample, SpeedLimits, Waypoint};
pub use scaling::{TimeScaling, UnknownTimeScaling, trapezoid_shape};

/// Number of joints of the Rexarm.
pub const JOINTS: usize = 6;

/// One value per joint; angles in radians in the motor frame, or speeds in rad/s, as the name of the
/// binding says.
pub type Joints = [f64; JOINTS];
