//! The virtual cell: six Dynamixel servos and the gripper's Arduino on pseudo-terminals, speaking
//! the real wire protocols, the rigid-body world (`libs/world`: board, blocks, the arm's links,
//! the suction cup) stepped at 1 kHz with the servos' true angles and the cup's vacuum, and the
//! Kinect above the board (rendered frames of the world on `sim/kinect`, the world's true blocks
//! on `sim/truth`, for evaluation only).
//!
//! Pure cores (no I/O, no clock: times come in as `now_ns`), which the lockstep mode composes on
//! a virtual clock:
//!
//! - [`servo::VirtualServo`]: one MX-28 or AX-12A: the control table as bytes, Protocol 1.0
//!   register semantics, the firmware's position controller ([`servo::firmware`]), the motor's
//!   heat and alarms.
//! - [`drive`]: the joints under their motors (torque-speed line, rotor inertia, friction) and
//!   the arm's rigid-body load (`kinematics::dynamics`).
//! - [`bus::VirtualBus`]: the six servos on one line: `receive(now_ns, bytes, &mut replies)`
//!   gives status packets each with the time it is due ([`bus::Reply::due_ns`]),
//!   `advance(now_ns)` moves the joints, `joint_positions_rad()` reads them; with the fault
//!   injector ([`bus::FaultInjector`]) and the guide hand ([`guide::Guide`]) inside.
//! - [`arduino::VirtualArduino`]: the gripper firmware contract and the release delay.
//! - [`physics::WorldDriver`]: the world on the cell's clock (1 ms steps following the bus
//!   thread's snapshots, joints interpolated at each step), [`physics::WorldSource`] (the world as
//!   the camera's [`camera::SceneSource`]), [`physics::report`] (event log, summary).
//! - [`camera::CameraCore`]: the scene of a frame from a [`camera::SceneSource`] (the blocks),
//!   the arm's joints of a [`CellSnapshot`], the light and the chessboard; [`camera::truth`]
//!   turns its blocks into `sim/truth` samples. The renderer itself is `libs/render`.
//!
//! ```
//! use virtual_cell::bus::{FaultConfig, VirtualBus};
//! use virtual_cell::setup::{SimOptions, bus_setup};
//! use dynamixel::proto1::{Instruction, Status};
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
//! let cell = rt_config::CellConfig::load(path)?;
//! let options = SimOptions {
//!     start_joint_deg: [0.0; 6],
//!     return_delay_us: 0,
//!     faults: FaultConfig::default(),
//!     guide: None,
//! };
//! let mut bus = VirtualBus::new(bus_setup(&cell, &options)?, 0);
//! let ping = Instruction::Ping { id: 4 }.to_packet()?;
//! let mut replies = Vec::new();
//! bus.receive(1_000, ping.as_bytes(), &mut replies);
//! assert_eq!(replies.len(), 1);
//! // 6 bytes out and 6 back at 1 Mbps, no return delay: due 120 us after the bytes came.
//! assert_eq!(replies[0].due_ns, 1_000 + 120_000);
//! assert_eq!(Status::decode(replies[0].as_bytes())?.id, 4);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The shell ([`shell::run`]) opens the pseudo-terminals, writes `DIR/ports.toml` and runs a bus
//! thread and an Arduino thread around the cores; they publish a [`CellSnapshot`] (joints in both
//! frames, torque, pump, cup) in a [`shell::Shared`]. The world thread copies it out every
//! millisecond and steps the world; the camera thread copies the world's view out every frame and
//! renders in place into loaned iceoryx2 samples.
#![warn(missing_docs)]

pub mod arduino;
pub mod bus;
pub mod camera;
pub mod cli;
pub mod contact;
pub mod drive;
pub mod guide;
pub mod physics;
pub mod servo;
pub mod setup;
pub mod shell;

pub use cli::Args;
pub use shell::{CellSnapshot, RunError, run};

/// Logs to stderr ([`proc_shell::init_logging`]).
pub fn init_logging() {
    proc_shell::init_logging();
}
