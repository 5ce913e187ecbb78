//! `servo_loop`: the 1 kHz servo loop of rexarm.
//!
//! - [`core`]: the pure core, `Core::step(now_ns, inputs) -> outputs`: the bus schedule
//!   (one SYNC_WRITE of goals and speeds plus one round-robin READ per cycle), plan validation,
//!   the lookahead follower, the pump flags, e-stop and torque, faults and counters. No clock,
//!   no I/O, no allocation inside; a lockstep harness composes it with the virtual cell's bus.
//! - [`gripper`]: the Arduino driver on its own thread behind crossbeam channels.
//! - [`bus_port`]: the serial port of the bus: write, wait for the reply, detect loss, reopen.
//! - [`run`]: the process shell (config, realtime settings, iceoryx2 ports, the timer).
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod bus_port;
pub mod checker;
pub mod cli;
pub mod core;
pub mod gripper;
mod ipc;
mod shell;
mod signals;

pub use cli::Args;
pub use shell::{RunError, run};

/// Joints of the arm.
pub const JOINTS: usize = shared_types::JOINT_COUNT;
