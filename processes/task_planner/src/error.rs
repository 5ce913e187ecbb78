//! Typed errors of the planner: setting up (bad input), and building a motion.

use kinematics::IkError;
use trajectory::PlanError;

/// Bad input when the planner is set up: exit status 1 in the process.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// The cell file does not load or validate.
    #[error("{0}")]
    Config(#[from] rt_config::ConfigError),
    /// A colour name of `[blocks] colors` or `--colors` is unknown.
    #[error("colours: {0}")]
    Colors(String),
    /// `--colors` for `pick-stack` does not name three distinct colours.
    #[error("--colors: pick-stack takes three distinct colours, got {given:?}")]
    PickStackColors {
        /// What was given.
        given: Vec<String>,
    },
    /// A tuning value (CLI flag) is out of range.
    #[error("{what} = {value}: {reason}")]
    Tuning {
        /// The setting.
        what: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// The namespace is no valid iceoryx2 service prefix.
    #[error("--namespace: {0}")]
    Namespace(String),
    /// The arm calibration file (`--arm-calib`) or its flags.
    #[error("arm calibration: {0}")]
    ArmCalib(String),
    /// A spot of a `[sort]` zone where the arm cannot set a block down from the top.
    #[error(
        "[sort]: the {zone} zone's spot at ({x_mm:.1}, {y_mm:.1}) mm cannot be placed on: {reason}"
    )]
    SortSpot {
        /// `warm` or `cool`.
        zone: &'static str,
        /// World x, mm.
        x_mm: f64,
        /// World y, mm.
        y_mm: f64,
        /// What the motion planner said.
        reason: String,
    },
}

/// Why a motion could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionError {
    /// No IK solution for one of the motion's poses.
    #[error("{what} at ({x_mm:.1}, {y_mm:.1}, {z_mm:.1}) mm: {source}")]
    Unreachable {
        /// Which pose of the motion.
        what: &'static str,
        /// Cup position, world x, mm.
        x_mm: f64,
        /// Cup position, world y, mm.
        y_mm: f64,
        /// Cup position, world z, mm.
        z_mm: f64,
        /// The IK's reason.
        source: IkError,
    },
    /// Every route between two poses of the motion runs into a block.
    #[error("{what}: no collision-free route ({detail})")]
    Blocked {
        /// Which move of the motion.
        what: &'static str,
        /// What is in the way.
        detail: String,
    },
    /// A pose given in joints is outside the joint limits.
    #[error("{what}: {detail}: outside the joint limits")]
    OutsideLimits {
        /// Which pose of the motion.
        what: &'static str,
        /// The joints out of range.
        detail: String,
    },
    /// The trajectory library refused the waypoints.
    #[error("plan: {0}")]
    Plan(#[from] PlanError),
    /// The plan has more knots than a trajectory sample carries.
    #[error("plan: {knots} knots, a trajectory carries at most {max}")]
    TooManyKnots {
        /// Knots of the plan.
        knots: usize,
        /// [`shared_types::MAX_KNOTS`].
        max: usize,
    },
}
