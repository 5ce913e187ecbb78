//! Messages to and from the servo loop: arm state, trajectories, gripper actions, commands.

use iceoryx2::prelude::ZeroCopySend;

use crate::error::{check_finite, checked_count};
use trajectory::TimeScaling;

use crate::{ArmCommandKind, ArmMode, JOINT_COUNT, WireError, WireText, wire_bool};

/// `ArmStateV1.pump_confirmed` when the gripper has not confirmed any state yet.
pub const PUMP_UNKNOWN: u8 = 255;

/// Encodes an optional pump state for `ArmStateV1.pump_confirmed`.
pub const fn pump_confirmed_code(state: Option<bool>) -> u8 {
    match state {
        Some(on) => on as u8,
        None => PUMP_UNKNOWN,
    }
}

/// The servo loop's view of the arm, published every cycle (1 kHz) on
/// [`services::ARM_STATE`](crate::services::ARM_STATE).
///
/// Joint `i` is servo id `i + 1` (base first); angles follow the kinematic model's zero and sign.
/// The bus is read round-robin, so each joint's reading is the latest one, up to
/// [`JOINT_COUNT`] cycles older than `stamp_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("rexarm::ArmStateV1")]
#[repr(C)]
pub struct ArmStateV1 {
    /// Sample counter of the publisher, +1 per sample.
    pub seq: u64,
    /// CLOCK_MONOTONIC time at the start of the cycle, ns.
    pub stamp_ns: u64,
    /// Present joint angles, rad.
    pub position_rad: [f64; JOINT_COUNT],
    /// Present joint speeds, rad/s.
    pub speed_rad_s: [f64; JOINT_COUNT],
    /// Present load as a fraction of maximum torque, -1 ..= 1 (sign is the direction).
    pub load_frac: [f64; JOINT_COUNT],
    /// Goal angles commanded this cycle, rad.
    pub goal_rad: [f64; JOINT_COUNT],
    /// Moving speeds commanded this cycle (the lookahead's speed), rad/s.
    pub goal_speed_rad_s: [f64; JOINT_COUNT],
    /// How late the cycle woke after its absolute deadline, ns.
    pub wake_lateness_ns: u64,
    /// Time from wake-up to the end of the cycle's work, ns.
    pub cycle_duration_ns: u64,
    /// Id of the plan being followed; 0 when none.
    pub plan_id: u64,
    /// Time since the followed plan started, ns; 0 when none.
    pub plan_time_ns: u64,
    /// Pump command sent to the gripper: wire bool.
    pub pump_on: u8,
    /// The gripper's last confirmed pump state: 0 off, 1 on, [`PUMP_UNKNOWN`].
    pub pump_confirmed: u8,
    /// [`ArmMode`] code.
    pub mode: u8,
    /// Explicit padding, always zero (no implicit padding bytes anywhere in the sample).
    pub pad: [u8; 5],
}
const _: () = assert!(size_of::<ArmStateV1>() == 296);

impl ArmStateV1 {
    /// The decoded [`mode`](Self::mode) field.
    pub const fn mode(&self) -> Result<ArmMode, WireError> {
        ArmMode::from_wire(self.mode, "ArmStateV1.mode")
    }

    /// The decoded [`pump_on`](Self::pump_on) field.
    pub const fn pump_on(&self) -> Result<bool, WireError> {
        wire_bool(self.pump_on, "ArmStateV1.pump_on")
    }

    /// The decoded [`pump_confirmed`](Self::pump_confirmed) field; `None` while unknown.
    pub const fn pump_confirmed(&self) -> Result<Option<bool>, WireError> {
        match self.pump_confirmed {
            PUMP_UNKNOWN => Ok(None),
            code => match wire_bool(code, "ArmStateV1.pump_confirmed") {
                Ok(on) => Ok(Some(on)),
                Err(e) => Err(e),
            },
        }
    }

    /// Checks every coded field.
    pub fn validate(&self) -> Result<(), WireError> {
        self.mode()?;
        self.pump_on()?;
        self.pump_confirmed()?;
        Ok(())
    }
}

/// Capacity of [`TrajectoryV2::knots`].
pub const MAX_KNOTS: usize = 64;

/// One waypoint of a [`TrajectoryV2`].
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("rexarm::KnotV1")]
#[repr(C)]
pub struct KnotV1 {
    /// Time of the knot from the start of the plan, ns.
    pub t_ns: u64,
    /// Joint angles to pass through, rad.
    pub q_rad: [f64; JOINT_COUNT],
    /// Pump state from this knot on: wire bool.
    pub pump_on: u8,
    /// Explicit padding, always zero.
    pub pad: [u8; 3],
    /// [`trajectory::Knot::ramp_s`] in ns: how long the segment starting here accelerates, for a
    /// trapezoid plan; 0 for every other scaling.
    pub ramp_ns: u32,
}
const _: () = assert!(size_of::<KnotV1>() == 64);

impl KnotV1 {
    /// A knot with zero padding and no ramp.
    pub const fn new(t_ns: u64, q_rad: [f64; JOINT_COUNT], pump_on: bool) -> Self {
        Self {
            t_ns,
            q_rad,
            pump_on: pump_on as u8,
            pad: [0; 3],
            ramp_ns: 0,
        }
    }

    /// The same knot with a ramp of `ramp_ns` (a trapezoid plan's).
    #[must_use]
    pub const fn with_ramp(self, ramp_ns: u32) -> Self {
        Self { ramp_ns, ..self }
    }

    /// The decoded [`pump_on`](Self::pump_on) field.
    pub const fn pump_on(&self) -> Result<bool, WireError> {
        wire_bool(self.pump_on, "KnotV1.pump_on")
    }
}

/// A joint-space plan for the servo loop, on
/// [`services::ARM_TRAJECTORY`](crate::services::ARM_TRAJECTORY).
///
/// The plan starts when the servo loop accepts it; `knots[i].t_ns` counts from then. A new plan
/// replaces the one being followed. The servo loop checks [`validate`](Self::validate) first,
/// then limits, speeds and age, and reports a refusal in
/// [`ArmStatusV2`](crate::ArmStatusV2).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rexarm::TrajectoryV2")]
#[repr(C)]
pub struct TrajectoryV2 {
    /// Sample counter of the publisher, +1 per sample.
    pub seq: u64,
    /// CLOCK_MONOTONIC time the plan was made, ns; the servo loop refuses stale plans.
    pub stamp_ns: u64,
    /// Plan id chosen by the planner, never 0; strictly increasing per commander (the servo loop
    /// refuses a plan id it has already seen from that commander: a replay).
    pub plan_id: u64,
    /// Who sent the plan: the [`ArmCommandV2::commander_id`] that holds the lease on the arm
    /// (never 0). The servo loop runs plans of the lease holder only.
    pub commander_id: u64,
    /// Number of valid entries at the front of `knots`.
    pub knot_count: u32,
    /// [`trajectory::TimeScaling`] code (its discriminant).
    pub scaling: u8,
    /// Explicit padding, always zero.
    pub pad: [u8; 3],
    /// The knots; entries from `knot_count` on are ignored (writers leave them zero).
    pub knots: [KnotV1; MAX_KNOTS],
}
const _: () = assert!(size_of::<TrajectoryV2>() == 40 + MAX_KNOTS * 64);

impl Default for TrajectoryV2 {
    fn default() -> Self {
        Self {
            seq: 0,
            stamp_ns: 0,
            plan_id: 0,
            commander_id: 0,
            knot_count: 0,
            scaling: 0,
            pad: [0; 3],
            knots: [KnotV1::default(); MAX_KNOTS],
        }
    }
}

impl TrajectoryV2 {
    /// The valid knots; an error if `knot_count` exceeds [`MAX_KNOTS`].
    pub fn knots(&self) -> Result<&[KnotV1], WireError> {
        let count = checked_count(self.knot_count, MAX_KNOTS, "TrajectoryV2.knot_count")?;
        Ok(&self.knots[..count])
    }

    /// Replaces the knots with `knots`, zeroing the unused tail.
    pub fn set_knots(&mut self, knots: &[KnotV1]) -> Result<(), WireError> {
        let count = knots.len();
        if count > MAX_KNOTS {
            return Err(WireError::CountOverCapacity {
                field: "TrajectoryV2.knot_count",
                count,
                capacity: MAX_KNOTS,
            });
        }
        self.knots[..count].copy_from_slice(knots);
        self.knots[count..].fill(KnotV1::default());
        // Cannot truncate: count <= MAX_KNOTS.
        self.knot_count = count as u32;
        Ok(())
    }

    /// Appends one knot; an error when the array is full.
    pub fn push_knot(&mut self, knot: KnotV1) -> Result<(), WireError> {
        let count = self.knots()?.len();
        let slot = self
            .knots
            .get_mut(count)
            .ok_or(WireError::CountOverCapacity {
                field: "TrajectoryV2.knot_count",
                count: count + 1,
                capacity: MAX_KNOTS,
            })?;
        *slot = knot;
        self.knot_count += 1;
        Ok(())
    }

    /// Writes `plan` into this sample in place (knot times and ramps rounded to whole ns), with its
    /// id, its commander, stamp and sequence number; an error when the plan has more than
    /// [`MAX_KNOTS`] knots or a ramp longer than `u32::MAX` ns (4.29 s).
    pub fn write_plan(
        &mut self,
        seq: u64,
        stamp_ns: u64,
        (commander_id, plan_id): (u64, u64),
        plan: &trajectory::Plan,
    ) -> Result<(), WireError> {
        let knots = plan.knots();
        if knots.len() > MAX_KNOTS {
            return Err(WireError::CountOverCapacity {
                field: "TrajectoryV2.knot_count",
                count: knots.len(),
                capacity: MAX_KNOTS,
            });
        }
        self.seq = seq;
        self.stamp_ns = stamp_ns;
        self.plan_id = plan_id;
        self.commander_id = commander_id;
        self.scaling = plan.scaling() as u8;
        self.pad = [0; 3];
        self.knot_count = 0;
        for (index, knot) in knots.iter().enumerate() {
            // Knot times and ramps are finite, non-negative seconds (Plan validates them).
            let t_ns = (knot.t_s * 1e9).round() as u64;
            let ramp_ns = (knot.ramp_s * 1e9).round();
            if ramp_ns > f64::from(u32::MAX) {
                return Err(WireError::OutOfRange {
                    field: "KnotV1.ramp_ns",
                    index,
                    value: ramp_ns,
                    min: 0.0,
                    max: f64::from(u32::MAX),
                });
            }
            // In range, checked just above.
            let knot = KnotV1::new(t_ns, knot.q_rad, knot.pump_on).with_ramp(ramp_ns as u32);
            self.push_knot(knot)?;
        }
        self.knots[knots.len()..].fill(KnotV1::default());
        Ok(())
    }

    /// The decoded [`scaling`](Self::scaling) field.
    pub fn scaling(&self) -> Result<TimeScaling, WireError> {
        TimeScaling::try_from(self.scaling).map_err(|e| WireError::InvalidEnum {
            field: "TrajectoryV2.scaling",
            type_name: "TimeScaling",
            value: u32::from(e.value),
        })
    }

    /// Checks the plan's structure: nonzero id, known scaling, 1 ..= [`MAX_KNOTS`] knots with
    /// strictly increasing times, finite angles and wire-bool pump states. Limits and reach are the
    /// servo loop's business.
    pub fn validate(&self) -> Result<(), WireError> {
        if self.plan_id == 0 {
            return Err(WireError::ZeroPlanId);
        }
        if self.commander_id == 0 {
            return Err(WireError::ZeroCommander {
                field: "TrajectoryV2.commander_id",
            });
        }
        self.scaling()?;
        let knots = self.knots()?;
        if knots.is_empty() {
            return Err(WireError::EmptyTrajectory {
                plan_id: self.plan_id,
            });
        }
        for (index, knot) in knots.iter().enumerate() {
            check_finite(&knot.q_rad, "KnotV1.q_rad", index)?;
            knot.pump_on()?;
        }
        for (index, pair) in knots.windows(2).enumerate() {
            if pair[1].t_ns <= pair[0].t_ns {
                return Err(WireError::KnotTimeNotIncreasing {
                    plan_id: self.plan_id,
                    index: index + 1,
                    t_ns: pair[1].t_ns,
                    prev_t_ns: pair[0].t_ns,
                });
            }
        }
        Ok(())
    }
}

/// Switch the vacuum pump outside a plan, on
/// [`services::GRIPPER_ACTION`](crate::services::GRIPPER_ACTION).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("rexarm::GripperActionV2")]
#[repr(C)]
pub struct GripperActionV2 {
    /// Sample counter of the publisher, +1 per sample.
    pub seq: u64,
    /// CLOCK_MONOTONIC time the action was requested, ns.
    pub stamp_ns: u64,
    /// Who asks: only the lease holder may switch the pump (a pump off drops what the cup holds).
    pub commander_id: u64,
    /// Pump on (1) or off (0): wire bool.
    pub pump_on: u8,
    /// Explicit padding, always zero.
    pub pad: [u8; 7],
}
const _: () = assert!(size_of::<GripperActionV2>() == 32);

impl GripperActionV2 {
    /// The decoded [`pump_on`](Self::pump_on) field.
    pub const fn pump_on(&self) -> Result<bool, WireError> {
        wire_bool(self.pump_on, "GripperActionV2.pump_on")
    }

    /// Checks every coded field.
    pub fn validate(&self) -> Result<(), WireError> {
        self.pump_on()?;
        if self.commander_id == 0 {
            return Err(WireError::ZeroCommander {
                field: "GripperActionV2.commander_id",
            });
        }
        Ok(())
    }
}

/// Characters of a commander's name on the wire.
pub const COMMANDER_NAME_CAPACITY: usize = 24;

/// An operator command to the servo loop, on
/// [`services::ARM_COMMAND`](crate::services::ARM_COMMAND).
///
/// Every command names its commander: a nonzero id chosen by the client, unique per client
/// instance ([`ArmCommandV2::commander_id_for`]), and a name for people. `Stop` and `Estop` are
/// taken from anyone; everything else that moves the arm (plans, pump actions, torque, clearing
/// an e-stop) only from the holder of the lease ([`ArmCommandKind::TakeLease`]).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rexarm::ArmCommandV2")]
#[repr(C)]
pub struct ArmCommandV2 {
    /// Sample counter of the publisher, +1 per sample.
    pub seq: u64,
    /// CLOCK_MONOTONIC time the command was given, ns.
    pub stamp_ns: u64,
    /// Who gives it (never 0).
    pub commander_id: u64,
    /// [`ArmCommandKind::TakeLease`] and [`ArmCommandKind::RenewLease`]: how long the lease lasts
    /// from now without another word from its holder, ms; ignored otherwise.
    pub lease_ms: u32,
    /// [`ArmCommandKind`] code (0 is invalid, so a zeroed sample commands nothing).
    pub command: u8,
    /// Explicit padding, always zero.
    pub pad: [u8; 3],
    /// The commander's name for people (`task_planner`, `rexarm teach`), shown to the others.
    pub commander_name: WireText<COMMANDER_NAME_CAPACITY>,
}
const _: () = assert!(size_of::<ArmCommandV2>() == 32 + COMMANDER_NAME_CAPACITY);

impl Default for ArmCommandV2 {
    fn default() -> Self {
        Self {
            seq: 0,
            stamp_ns: 0,
            commander_id: 0,
            lease_ms: 0,
            command: 0,
            pad: [0; 3],
            commander_name: WireText::EMPTY,
        }
    }
}

impl ArmCommandV2 {
    /// A command from `commander` (id, name) with zero padding and no lease time.
    pub fn new(
        seq: u64,
        stamp_ns: u64,
        (commander_id, name): (u64, &str),
        command: ArmCommandKind,
    ) -> Self {
        Self {
            seq,
            stamp_ns,
            commander_id,
            lease_ms: 0,
            command: command.code(),
            pad: [0; 3],
            commander_name: WireText::new(name),
        }
    }

    /// The same command asking for a lease of `lease_ms`.
    pub const fn with_lease_ms(mut self, lease_ms: u32) -> Self {
        self.lease_ms = lease_ms;
        self
    }

    /// A commander id for this process: its pid in the high half and `instance` (a counter of the
    /// commanders this process made) in the low half, so two clients never share one and a
    /// restarted client is a new commander.
    pub fn commander_id_for(pid: u32, instance: u32) -> u64 {
        (u64::from(pid) << 32) | u64::from(instance.max(1))
    }

    /// The decoded [`command`](Self::command) field.
    pub const fn command(&self) -> Result<ArmCommandKind, WireError> {
        ArmCommandKind::from_wire(self.command, "ArmCommandV2.command")
    }

    /// The decoded commander name.
    pub fn commander_name(&self) -> Result<&str, WireError> {
        self.commander_name.decode("ArmCommandV2.commander_name")
    }

    /// Checks every coded field: the command, a nonzero commander, a readable name.
    pub fn validate(&self) -> Result<(), WireError> {
        self.command()?;
        if self.commander_id == 0 {
            return Err(WireError::ZeroCommander {
                field: "ArmCommandV2.commander_id",
            });
        }
        self.commander_name().map(drop)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_is_written_in_place_and_reads_back() {
        let knots = [
            trajectory::Knot {
                t_s: 0.0,
                q_rad: [0.0; JOINT_COUNT],
                pump_on: false,
                ramp_s: 0.0,
            },
            trajectory::Knot {
                t_s: 1.25,
                q_rad: [0.5; JOINT_COUNT],
                pump_on: true,
                ramp_s: 0.0,
            },
        ];
        let quintic = trajectory::Plan::from_knots(&knots, TimeScaling::Quintic).expect("valid");
        let mut wire = plan(&[1, 2, 3, 4]);
        wire.write_plan(3, 99, (5, 11), &quintic).expect("fits");
        wire.validate().expect("valid on the wire");
        assert_eq!((wire.seq, wire.stamp_ns, wire.plan_id), (3, 99, 11));
        assert_eq!(wire.scaling(), Ok(TimeScaling::Quintic));
        let back = wire.knots().expect("count");
        assert_eq!(back.len(), 2);
        assert_eq!(back[1].t_ns, 1_250_000_000);
        assert_eq!(back[1].pump_on(), Ok(true));
        assert!(wire.knots[2..].iter().all(|k| *k == KnotV1::default()));
    }

    #[test]
    fn a_trapezoid_plan_takes_its_ramps_across_the_wire() {
        let start = trajectory::Waypoint {
            q_rad: [0.0; JOINT_COUNT],
            pump_on: false,
        };
        let goal = trajectory::Waypoint {
            q_rad: [1.0; JOINT_COUNT],
            pump_on: true,
        };
        let limits = trajectory::SpeedLimits::new([2.0; JOINT_COUNT]).expect("limits");
        let options = trajectory::PlanOptions {
            scaling: TimeScaling::Trapezoid,
            max_accel_rad_s2: 10.0,
            max_accel_empty_rad_s2: 10.0,
            pump_dwell_s: 0.3,
            ..trajectory::PlanOptions::default()
        };
        let plan = trajectory::Plan::through(&start, &[goal], &limits, &options).expect("plan");
        // 1 rad at 2 rad/s with 10 rad/s^2 ramps: 0.2 s ramps, then the 0.3 s dwell.
        assert!((plan.knots()[0].ramp_s - 0.2).abs() < 1e-12);
        let mut wire = TrajectoryV2::default();
        wire.write_plan(1, 2, (5, 3), &plan).expect("fits");
        wire.validate().expect("valid on the wire");
        assert_eq!(wire.scaling(), Ok(TimeScaling::Trapezoid));
        let ramps: Vec<u32> = wire
            .knots()
            .expect("count")
            .iter()
            .map(|k| k.ramp_ns)
            .collect();
        assert_eq!(ramps, [200_000_000, 150_000_000, 0]);
        // A ramp the u32 cannot hold (4.29 s) is refused, naming the knot.
        let slow = trajectory::SpeedLimits::new([0.01; JOINT_COUNT]).expect("limits");
        let options = trajectory::PlanOptions {
            max_accel_rad_s2: 0.001,
            max_accel_empty_rad_s2: 0.001,
            ..options
        };
        let long = trajectory::Plan::through(&start, &[goal], &slow, &options).expect("plan");
        assert!(long.knots()[0].ramp_s > 4.3);
        let err = TrajectoryV2::default()
            .write_plan(1, 2, (5, 3), &long)
            .unwrap_err();
        assert!(
            matches!(
                err,
                WireError::OutOfRange {
                    field: "KnotV1.ramp_ns",
                    index: 0,
                    ..
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn a_plan_too_long_for_the_wire_is_refused() {
        let knots: Vec<_> = (0..=MAX_KNOTS)
            .map(|i| trajectory::Knot {
                t_s: i as f64,
                q_rad: [0.0; JOINT_COUNT],
                pump_on: false,
                ramp_s: 0.0,
            })
            .collect();
        let plan = trajectory::Plan::from_knots(&knots, TimeScaling::Cubic).expect("valid");
        let err = TrajectoryV2::default()
            .write_plan(1, 1, (5, 1), &plan)
            .unwrap_err();
        assert!(
            matches!(err, WireError::CountOverCapacity { count: 65, .. }),
            "{err}"
        );
    }

    fn plan(times_ns: &[u64]) -> TrajectoryV2 {
        let mut t = TrajectoryV2 {
            plan_id: 7,
            commander_id: 5,
            scaling: TimeScaling::Cubic as u8,
            ..TrajectoryV2::default()
        };
        for &t_ns in times_ns {
            t.push_knot(KnotV1::new(t_ns, [0.1; JOINT_COUNT], false))
                .expect("fits");
        }
        t
    }

    #[test]
    fn knots_reject_a_count_above_capacity() {
        let mut t = plan(&[0, 1_000]);
        assert_eq!(t.knots().map(<[_]>::len), Ok(2));
        t.knot_count = MAX_KNOTS as u32;
        assert_eq!(t.knots().map(<[_]>::len), Ok(MAX_KNOTS));
        t.knot_count = MAX_KNOTS as u32 + 1;
        assert_eq!(
            t.knots(),
            Err(WireError::CountOverCapacity {
                field: "TrajectoryV2.knot_count",
                count: MAX_KNOTS + 1,
                capacity: MAX_KNOTS
            })
        );
        t.knot_count = u32::MAX;
        assert!(t.knots().is_err());
        assert!(t.validate().is_err());
    }

    #[test]
    fn push_and_set_stop_at_capacity_and_zero_the_tail() {
        let mut t = TrajectoryV2::default();
        for i in 0..MAX_KNOTS as u64 {
            t.push_knot(KnotV1::new(i, [0.0; JOINT_COUNT], true))
                .expect("fits");
        }
        assert!(matches!(
            t.push_knot(KnotV1::default()),
            Err(WireError::CountOverCapacity { count: 65, .. })
        ));
        assert_eq!(t.knot_count, MAX_KNOTS as u32);

        let too_many = [KnotV1::default(); MAX_KNOTS + 1];
        assert!(t.set_knots(&too_many).is_err());
        t.set_knots(&[KnotV1::new(5, [1.0; JOINT_COUNT], true)])
            .expect("fits");
        assert_eq!(t.knot_count, 1);
        assert!(t.knots[1..].iter().all(|k| *k == KnotV1::default()));
    }

    #[test]
    fn validate_accepts_a_sound_plan_and_names_each_defect() {
        assert_eq!(plan(&[0, 500_000_000, 900_000_000]).validate(), Ok(()));

        let mut t = plan(&[0, 10]);
        t.plan_id = 0;
        assert_eq!(t.validate(), Err(WireError::ZeroPlanId));

        assert_eq!(
            plan(&[]).validate(),
            Err(WireError::EmptyTrajectory { plan_id: 7 })
        );

        assert_eq!(
            plan(&[0, 10, 10]).validate(),
            Err(WireError::KnotTimeNotIncreasing {
                plan_id: 7,
                index: 2,
                t_ns: 10,
                prev_t_ns: 10
            })
        );

        let mut t = plan(&[0, 10]);
        t.scaling = 5; // 0..=4 are linear, cubic, quintic, pchip, trapezoid
        assert!(matches!(
            t.validate(),
            Err(WireError::InvalidEnum {
                field: "TrajectoryV2.scaling",
                value: 5,
                ..
            })
        ));

        let mut t = plan(&[0, 10]);
        t.knots[1].q_rad[4] = f64::NAN;
        assert!(matches!(
            t.validate(),
            Err(WireError::NotFinite {
                field: "KnotV1.q_rad",
                index: 1,
                ..
            })
        ));

        let mut t = plan(&[0, 10]);
        t.knots[0].pump_on = 2;
        assert_eq!(
            t.validate(),
            Err(WireError::InvalidBool {
                field: "KnotV1.pump_on",
                value: 2
            })
        );
    }

    #[test]
    fn arm_state_decodes_pump_and_mode() {
        let mut s = ArmStateV1 {
            mode: ArmMode::Following.code(),
            pump_on: 1,
            pump_confirmed: PUMP_UNKNOWN,
            ..ArmStateV1::default()
        };
        assert_eq!(s.mode(), Ok(ArmMode::Following));
        assert_eq!(s.pump_on(), Ok(true));
        assert_eq!(s.pump_confirmed(), Ok(None));
        s.pump_confirmed = pump_confirmed_code(Some(false));
        assert_eq!(s.pump_confirmed(), Ok(Some(false)));
        assert_eq!(s.validate(), Ok(()));
        s.pump_confirmed = 3;
        assert_eq!(
            s.validate(),
            Err(WireError::InvalidBool {
                field: "ArmStateV1.pump_confirmed",
                value: 3
            })
        );
        s.pump_confirmed = 0;
        s.mode = 6;
        assert!(s.validate().is_err());
    }

    #[test]
    fn a_zeroed_command_is_invalid() {
        assert!(ArmCommandV2::default().validate().is_err());
        let c = ArmCommandV2::new(1, 2, (3, "me"), ArmCommandKind::Estop);
        assert_eq!(c.command(), Ok(ArmCommandKind::Estop));
        assert_eq!(c.validate(), Ok(()));
        let nobody = ArmCommandV2::new(1, 2, (0, "me"), ArmCommandKind::Estop);
        assert!(matches!(
            nobody.validate(),
            Err(WireError::ZeroCommander { .. })
        ));
    }
}
