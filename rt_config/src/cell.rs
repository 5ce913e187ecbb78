//! The whole cell: the file as typed data ([`CellFile`]) and the validated config the processes use
//! ([`CellConfig`]).

use std::path::{Path, PathBuf};

use kinematics::{Arm, JOINTS, JointLimit, Joints};
use serde::{Deserialize, Serialize};
use trajectory::{Lookahead, PlanOptions, SpeedLimits};

use crate::ConfigError;
use crate::arm::{ArmConfig, JointConfig, ServoModel};
use crate::panel::PanelConfig;
use crate::ports::PortsFile;
use crate::rules::{self, JointArray};
use crate::sections::{
    BlocksConfig, BoardConfig, BusConfig, CameraConfig, GripperConfig, MotionConfig,
    RealtimeConfig, SortConfig, TaskConfig,
};

/// `config/cell.toml` as typed data, before validation. Every section but `[arm]` has defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellFile {
    /// Joints, servos, DH tables.
    pub arm: ArmConfig,
    /// Trajectory timing and the follower.
    #[serde(default)]
    pub motion: MotionConfig,
    /// The Dynamixel bus.
    #[serde(default)]
    pub bus: BusConfig,
    /// The vacuum gripper's Arduino.
    #[serde(default)]
    pub gripper: GripperConfig,
    /// The Kinect.
    #[serde(default)]
    pub camera: CameraConfig,
    /// The board.
    #[serde(default)]
    pub board: BoardConfig,
    /// The blocks.
    #[serde(default)]
    pub blocks: BlocksConfig,
    /// Task locations.
    #[serde(default)]
    pub task: TaskConfig,
    /// Pick 'n sort's colour zones.
    #[serde(default)]
    pub sort: SortConfig,
    /// Realtime settings of the servo loop.
    #[serde(default)]
    pub realtime: RealtimeConfig,
    /// The operator panel's web server.
    #[serde(default)]
    pub panel: PanelConfig,
}

impl CellFile {
    /// Parses TOML text; `path` is only used in error messages.
    pub fn from_toml_str(text: &str, path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::parse(path.as_ref(), text, &e))
    }

    /// Checks every rule of the cell; `path` names the file in the error.
    pub fn validate(&self, path: impl AsRef<Path>) -> Result<(), ConfigError> {
        rules::check(self, path.as_ref()).map(drop)
    }

    /// The file as TOML text (without the shipped file's comments).
    pub fn to_toml_string(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }
}

/// The validated cell: every rule of [`CellFile::validate`] holds, and the IK's [`Arm`] is built.
///
/// ```
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/cell.toml");
/// let cell = rt_config::CellConfig::load(path).unwrap();
/// assert_eq!(cell.servo_ids(), [1, 2, 3, 4, 5, 6]);
/// assert_eq!(cell.realtime().period_us, 1000);
/// ```
#[derive(Debug, Clone)]
pub struct CellConfig {
    path: PathBuf,
    file: CellFile,
    joints: JointArray,
    servo_ids: [u8; JOINTS],
    arm: Arm,
    speed_limits: SpeedLimits,
    lookahead: Lookahead,
}

impl CellConfig {
    /// Reads, parses and validates a cell file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = ConfigError::read(path)?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates TOML text; `path` names the file in messages and anchors relative
    /// paths (`camera.files_dir`).
    pub fn from_toml_str(text: &str, path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        Self::from_file(CellFile::from_toml_str(text, path.as_ref())?, path)
    }

    /// Validates typed data.
    pub fn from_file(file: CellFile, path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let checked = rules::check(&file, path)?;
        let speeds: Joints = checked.joints.each_ref().map(|j| j.max_speed_rad_s);
        // The rules have checked every figure these need; a refusal here would be a rule missing
        // from `rules`, reported against the section all the same.
        let invalid = |key: &str, value: String, reason: String| ConfigError::Invalid {
            path: path.to_path_buf(),
            key: key.to_string(),
            value,
            reason,
        };
        let speed_limits = SpeedLimits::new(speeds).map_err(|e| {
            invalid(
                "arm.joints[*].max_speed_rad_s",
                format!("{speeds:?}"),
                e.to_string(),
            )
        })?;
        let motion = &file.motion;
        let lookahead = Lookahead::new(
            f64::from(motion.lookahead_ms) / 1000.0,
            [motion.min_speed_rad_s; JOINTS],
            speeds,
        )
        .map_err(|e| {
            invalid(
                "motion.min_speed_rad_s",
                motion.min_speed_rad_s.to_string(),
                e.to_string(),
            )
        })?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
            joints: checked.joints,
            servo_ids: checked.servo_ids,
            arm: checked.arm,
            speed_limits,
            lookahead,
        })
    }

    /// The same cell with the serial ports the virtual cell published (`bus.port` and
    /// `gripper.port` replaced).
    pub fn with_ports(mut self, ports: &PortsFile) -> Self {
        self.file.bus.port.clone_from(&ports.servo_bus);
        self.file.gripper.port.clone_from(&ports.gripper);
        self
    }

    /// The file the config came from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// All sections as typed data.
    pub fn file(&self) -> &CellFile {
        &self.file
    }

    /// The arm for FK and IK, built from `[arm.dh]` and the joint limits.
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// The six joints, base first.
    pub fn joints(&self) -> &[JointConfig; JOINTS] {
        &self.joints
    }

    /// Dynamixel ids, base first.
    pub fn servo_ids(&self) -> [u8; JOINTS] {
        self.servo_ids
    }

    /// Servo models, base first.
    pub fn servo_models(&self) -> [ServoModel; JOINTS] {
        self.joints.each_ref().map(|j| j.model)
    }

    /// The planner's speed limits, rad/s, base first.
    pub fn speed_limits_rad_s(&self) -> Joints {
        self.joints.each_ref().map(|j| j.max_speed_rad_s)
    }

    /// The planner's speed limits as the trajectory library takes them.
    pub fn speed_limits(&self) -> &SpeedLimits {
        &self.speed_limits
    }

    /// How plans are timed: `[motion]`'s scaling, shortest segment and pump dwells.
    pub fn plan_options(&self) -> PlanOptions {
        let m = &self.file.motion;
        PlanOptions {
            scaling: m.scaling,
            min_segment_s: f64::from(m.min_segment_ms) / 1000.0,
            pump_dwell_s: f64::from(m.pump_dwell_ms) / 1000.0,
            release_dwell_s: f64::from(m.release_dwell_ms) / 1000.0,
            max_accel_rad_s2: m.max_accel_rad_s2,
            max_accel_empty_rad_s2: m.max_accel_empty_rad_s2,
        }
    }

    /// The follower's lookahead (seed III-C): `motion.lookahead_ms`, moving speeds clamped to
    /// `[motion.min_speed_rad_s, the joint's max_speed_rad_s]`.
    pub fn lookahead(&self) -> &Lookahead {
        &self.lookahead
    }

    /// Motor-frame joint limits, radians, base first.
    pub fn joint_limits(&self) -> [JointLimit; JOINTS] {
        *self.arm.limits()
    }

    /// `[motion]`.
    pub fn motion(&self) -> &MotionConfig {
        &self.file.motion
    }

    /// `[bus]`.
    pub fn bus(&self) -> &BusConfig {
        &self.file.bus
    }

    /// `[gripper]`.
    pub fn gripper(&self) -> &GripperConfig {
        &self.file.gripper
    }

    /// `[camera]`.
    pub fn camera(&self) -> &CameraConfig {
        &self.file.camera
    }

    /// `camera.files_dir`, relative paths taken from the config file's directory.
    pub fn camera_files_dir(&self) -> Option<PathBuf> {
        let dir = self.file.camera.files_dir.as_deref()?;
        let base = self.path.parent().unwrap_or(Path::new(""));
        Some(base.join(dir))
    }

    /// `[board]`.
    pub fn board(&self) -> &BoardConfig {
        &self.file.board
    }

    /// `[blocks]`.
    pub fn blocks(&self) -> &BlocksConfig {
        &self.file.blocks
    }

    /// `[task]`.
    pub fn task(&self) -> &TaskConfig {
        &self.file.task
    }

    /// `[sort]`.
    pub fn sort(&self) -> &SortConfig {
        &self.file.sort
    }

    /// `[panel]`.
    pub fn panel(&self) -> &PanelConfig {
        &self.file.panel
    }

    /// `[realtime]`.
    pub fn realtime(&self) -> &RealtimeConfig {
        &self.file.realtime
    }
}
