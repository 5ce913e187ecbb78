//! The core's configuration, taken from the cell.

use dynamixel::model::Model;
use kinematics::solids::ArmSolids;
use rt_config::{CellConfig, ServoModel};
use trajectory::{Joints, Lookahead};

use super::compensate::Compensation;
use super::plan_check::PlanLimits;
use super::units::JointMap;
use crate::JOINTS;

/// The knobs of the core that `config/cell.toml` does not hold (simulation and safety margins
/// set on the command line).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CoreOptions {
    /// Oldest plan accepted (age of its `stamp_ns` at reception), ns.
    pub max_plan_age_ns: u64,
    /// Period of the status sample when nothing changes, ns.
    pub status_period_ns: u64,
    /// How far in the future a plan's stamp may lie, ns.
    pub max_plan_lead_ns: u64,
    /// Feed the servos' position error forward ([`crate::core::Compensation`]); off, the goals
    /// are the plan's (the seed's servo loop).
    pub feed_forward: bool,
}

impl Default for CoreOptions {
    fn default() -> Self {
        Self {
            max_plan_age_ns: 1_000_000_000,
            status_period_ns: 100_000_000,
            // Every process of the set stamps with one CLOCK_MONOTONIC: a stamp can only lead
            // the check by the time between taking it and the checker's own reading. 20 ms also
            // covers a lockstep harness that stamps at the start of its step.
            max_plan_lead_ns: 20_000_000,
            feed_forward: true,
        }
    }
}

/// The guard's sampling, clearance and lip ([`kinematics::solids`], shared with the planner's own
/// check of its plans).
pub use kinematics::solids::{
    GUARD_CLEARANCE_MM as CLEARANCE_MM, GUARD_LIP_MM as LIP_MM,
    GUARD_SAMPLE_STEP_RAD as SAMPLE_STEP_RAD,
};

/// The core's configuration could not be built from the cell.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CoreConfigError {
    /// `bus.return_delay_us` does not fit the register (0..=254 units of 2 us).
    #[error(
        "{path}: bus.return_delay_us = {value_us}: the register holds 0..=508 us in 2 us steps"
    )]
    ReturnDelay {
        /// The config file.
        path: String,
        /// The value found.
        value_us: u32,
    },
}

/// Everything the pure core needs, in its own units.
#[derive(Debug, Clone, PartialEq)]
pub struct CoreConfig {
    /// Cycle period, ns.
    pub period_ns: u64,
    /// Dynamixel ids, base first.
    pub servo_ids: [u8; JOINTS],
    /// Joint-to-register mapping, base first.
    pub joints: [JointMap; JOINTS],
    /// What plans are checked against.
    pub limits: PlanLimits,
    /// The follower.
    pub lookahead: Lookahead,
    /// The moving speed while holding, rad/s (the follower's minimum).
    pub hold_speed_rad_s: Joints,
    /// Missed turns in a row after which a servo is silent.
    pub silent_turns_to_fault: u32,
    /// The return-delay register value written at start-up (2 us units).
    pub return_delay_units: u8,
    /// Period of the status sample when nothing changes, ns.
    pub status_period_ns: u64,
    /// A smooth stop's acceleration bound while the pump is on, rad/s² (the planner's bound for
    /// a held block, so a stop does not peel it); with the cup empty it is the plans' bound.
    pub stop_accel_pump_on_rad_s2: f64,
    /// The servos' error fed forward, or none.
    pub compensation: Option<Compensation>,
}

impl CoreConfig {
    /// The core's view of a validated cell.
    pub fn from_cell(cell: &CellConfig, options: &CoreOptions) -> Result<Self, CoreConfigError> {
        let bus = cell.bus();
        // 2 us units, rounded down.
        let return_delay_units = u8::try_from(bus.return_delay_us / 2)
            .ok()
            .filter(|&u| u <= 254)
            .ok_or_else(|| CoreConfigError::ReturnDelay {
                path: cell.path().display().to_string(),
                value_us: bus.return_delay_us,
            })?;
        let joints = cell.joints().each_ref().map(|j| JointMap {
            model: match j.model {
                ServoModel::Mx28 => Model::Mx28,
                ServoModel::Ax12a => Model::Ax12a,
            },
            sign: j.sign(),
            zero_rad: j.zero_offset_deg.to_radians(),
        });
        let limits = cell.joint_limits();
        let lookahead = *cell.lookahead();
        let period_ns = cell.realtime().period_ns();
        let period_s = period_ns as f64 / 1e9;
        let motion = cell.motion();
        Ok(Self {
            period_ns,
            servo_ids: cell.servo_ids(),
            joints,
            limits: PlanLimits {
                min_rad: limits.map(|l| l.min_rad),
                max_rad: limits.map(|l| l.max_rad),
                speed: *cell.speed_limits(),
                max_accel_rad_s2: motion.max_accel_empty_rad_s2,
                max_age_ns: options.max_plan_age_ns,
                max_lead_ns: options.max_plan_lead_ns,
                // The follower's setpoint runs one lookahead ahead; at least one cycle.
                start_window_s: lookahead.lookahead_s().max(period_s),
                // What the acceleration bound changes in one cycle: a plan takes over at the
                // velocity the arm is commanded, to that.
                junction_rad_s: [motion.max_accel_empty_rad_s2 * period_s; JOINTS],
                sample_step_rad: SAMPLE_STEP_RAD,
                clearance_mm: CLEARANCE_MM,
                arm: cell.arm().clone(),
                solids: ArmSolids::default(),
                lip_mm: LIP_MM,
            },
            lookahead,
            hold_speed_rad_s: *lookahead.min_speed_rad_s(),
            silent_turns_to_fault: bus.silent_turns_to_fault,
            return_delay_units,
            status_period_ns: options.status_period_ns,
            stop_accel_pump_on_rad_s2: motion.max_accel_rad_s2,
            compensation: options.feed_forward.then(|| {
                let blocks = cell.blocks();
                Compensation::factory(
                    cell.arm().clone(),
                    joints.map(|j| j.model),
                    blocks.mass_g / 1000.0,
                    blocks.size_mm,
                )
            }),
        })
    }
}
