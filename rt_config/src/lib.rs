//! Configuration of the rexarm cell, and the realtime knobs of its processes.
//!
//! - [`CellConfig`] loads `config/cell.toml`: typed TOML (`snake_case` keys, enum values in
//!   kebab-case, unknown keys rejected), explicit defaults, and rules checked before any process
//!   touches hardware. Every error names the file, the dotted key, the value and the reason:
//!
//!   ```text
//!   config/cell.toml: arm.joints[4].max_deg = 200: outside the AX-12A's range of -150..150 deg
//!   config/cell.toml:135:1: bus.baudrate: unknown field `baudrate`, expected one of `port`, ...
//!   ```
//!
//!   The DH tables are checked by building the IK's [`kinematics::Arm`] from them
//!   ([`CellConfig::arm`]), so a table the analytical IK cannot use never loads.
//! - [`PortsFile`] reads the `ports.toml` the virtual cell writes, to point the bus and the
//!   gripper at its pseudo-terminals ([`CellConfig::with_ports`]).
//! - [`realtime::apply`] pins the calling thread, sets its scheduling policy and locks memory,
//!   reporting (never failing on) what the OS refuses.
//! - [`timer`] has `CLOCK_MONOTONIC`, the absolute-deadline [`timer::PeriodicTimer`] of the 1 kHz
//!   loop, and the [`timer::Clock`] trait that pure cores take.
#![warn(missing_docs)]

mod arm;
mod cell;
mod error;
pub mod hostile;
mod panel;
mod ports;
pub mod realtime;
mod rules;
mod sections;
pub mod timer;

pub use arm::{
    ArmConfig, DEFAULT_MAX_SPEED_RAD_S, DEFAULT_REACH_MAX_MM, DEFAULT_REACH_MIN_MM, DhConfig,
    DhRowConfig, JointConfig, ServoModel, rpm_to_rad_s,
};
pub use cell::{CellConfig, CellFile};
pub use error::{ConfigError, TextLocation};
pub use panel::PanelConfig;
pub use ports::PortsFile;
pub use sections::{
    BLOCK_COLORS, BlocksConfig, BoardConfig, BusConfig, CameraConfig, CameraSource,
    FRAME_HEIGHT_PX, FRAME_WIDTH_PX, GripperConfig, MotionConfig, RealtimeConfig, Scaling,
    SchedPolicy, SortConfig, TaskConfig,
};

/// The shipped cell file, relative to the workspace root.
pub const DEFAULT_CELL_PATH: &str = "config/cell.toml";
