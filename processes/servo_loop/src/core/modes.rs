//! Operator commands, the lease and plan admission: the transitions between the modes.
//!
//! | command | from | effect |
//! |---|---|---|
//! | `Estop` | anyone | torque off on every servo in this very step, plan dropped, latched [`ArmMode::Estopped`] |
//! | `Stop` | anyone | a smooth stop along the path being followed, then hold there, torque on |
//! | `TakeLease` | anyone, when nobody else holds it | the sender holds the arm for `lease_ms` |
//! | `RenewLease`, `ReleaseLease` | the holder | extend it; give it up (a running plan stops smoothly) |
//! | `DisableTorque` | the holder | torque off, plan dropped, [`ArmMode::TorqueOff`]: limp, still read and published |
//! | `EnableTorque` | the holder, once safe | goal = present position, then torque on (no jump), [`ArmMode::Holding`]; clears an e-stop |
//! | `Resume` | the holder, once safe | leaves an e-stop as `EnableTorque` does; leaves a fault hold once its cause has cleared |
//!
//! Safe to re-enable: the bus up and every servo read, none silent, none reporting an overload,
//! overheating or voltage error, and every joint reading below [`SAFE_SPEED_RAD_S`].

use core::fmt::Write as _;

use dynamixel::proto1::StatusErrors;
use shared_types::{ArmCommandKind, ArmCommandV2, ArmMode, GripperActionV2, RejectCode};

use super::lease::Lease;
use super::plan_check::{self, CheckedPlan, Text, Verdict};
use super::{Core, EnablePhase};
use crate::JOINTS;

/// A joint reading faster than this is moving: an e-stop is not cleared while it does, rad/s.
pub const SAFE_SPEED_RAD_S: f64 = 0.2;

impl Core {
    pub(super) fn take_command(&mut self, now_ns: u64, command: &ArmCommandV2) {
        if let Err(e) = command.validate() {
            self.refuse_command(format_args!("command refused: {e}"));
            return;
        }
        let Ok(kind) = command.command() else {
            return;
        };
        let from = command.commander_id;
        match kind {
            ArmCommandKind::Estop => {
                self.estopped = true;
                self.torque_on = false;
                self.drop_plan();
            }
            ArmCommandKind::Stop => self.start_stop(),
            ArmCommandKind::TakeLease => match self.lease {
                Some(lease) if lease.holder_id != from => {
                    self.refuse_command(format_args!(
                        "take-lease from {}: the arm is held by {} ({:#x}) for {} ms more",
                        command.commander_name().unwrap_or("?"),
                        lease.name(),
                        lease.holder_id,
                        lease.remaining_ms(now_ns)
                    ));
                }
                _ => {
                    self.lease = Some(Lease::new(
                        from,
                        command.commander_name,
                        command.lease_ms,
                        now_ns,
                    ));
                }
            },
            _ if !self.holds_lease(from) => {
                let who = command.commander_name().unwrap_or("?");
                self.refuse_not_holder(format_args!("{kind} from {who}"));
            }
            ArmCommandKind::RenewLease => {}
            ArmCommandKind::ReleaseLease => {
                self.lease = None;
                self.start_stop();
            }
            ArmCommandKind::DisableTorque => {
                self.torque_on = false;
                self.drop_plan();
            }
            ArmCommandKind::EnableTorque | ArmCommandKind::Resume => {
                if let Err(why) = self.safe_to_enable() {
                    self.refuse_command(format_args!("{kind}: not safe yet: {why}"));
                } else if kind == ArmCommandKind::EnableTorque || self.estopped {
                    self.enable_torque();
                } else {
                    self.resume();
                }
            }
        }
        if let Some(lease) = self.lease.as_mut()
            && lease.holder_id == from
            && kind != ArmCommandKind::TakeLease
        {
            lease.renew(now_ns);
        }
    }

    fn resume(&mut self) {
        let silent = (0..JOINTS).any(|j| self.bus.is_silent(j));
        if self.fault_hold && !silent {
            self.fault_hold = false;
            self.hold_rad = self.position_rad;
        }
        if self.gripper_hold && !self.gripper_silent {
            self.gripper_hold = false;
            self.hold_rad = self.position_rad;
        }
    }

    /// Why the arm may not be re-enabled now, if it may not.
    fn safe_to_enable(&self) -> Result<(), Text> {
        if !self.bus_up || self.starting {
            return Err(Text::format(format_args!(
                "the servos are not all read yet"
            )));
        }
        let hardware =
            StatusErrors::INPUT_VOLTAGE | StatusErrors::OVERHEATING | StatusErrors::OVERLOAD;
        for joint in 0..JOINTS {
            if self.bus.is_silent(joint) {
                return Err(Text::format(format_args!(
                    "servo of joint {joint} is silent"
                )));
            }
            if self.errors[joint].bits() & hardware.bits() != 0 {
                return Err(Text::format(format_args!(
                    "servo of joint {joint} reports {:?}",
                    self.errors[joint]
                )));
            }
            let speed = self.speed_rad_s[joint].abs();
            if speed > SAFE_SPEED_RAD_S {
                return Err(Text::format(format_args!(
                    "joint {joint} is moving at {speed:.2} rad/s"
                )));
            }
        }
        Ok(())
    }

    fn holds_lease(&self, commander_id: u64) -> bool {
        self.lease.is_some_and(|l| l.holder_id == commander_id)
    }

    fn refuse_command(&mut self, args: core::fmt::Arguments<'_>) {
        self.status
            .record_command_reject(Text::format(args).as_str());
    }

    fn refuse_not_holder(&mut self, what: core::fmt::Arguments<'_>) {
        let text = self.not_holder_text(what);
        self.status.record_command_reject(text.as_str());
    }

    /// `what`, then who holds the arm (or that nobody does).
    fn not_holder_text(&self, what: core::fmt::Arguments<'_>) -> Text {
        let mut text = Text::format(what);
        let _ = match self.lease {
            Some(lease) => write!(
                text,
                ": the arm is held by {} ({:#x})",
                lease.name(),
                lease.holder_id
            ),
            None => write!(text, ": nobody holds the lease; take it first"),
        };
        text
    }

    /// The lease lapses once its holder has been silent past it: a plan still running stops.
    pub(super) fn expire_lease(&mut self, now_ns: u64) {
        if self.lease.is_some_and(|l| now_ns >= l.expires_ns) {
            self.lease = None;
            self.start_stop();
        }
    }

    pub(super) fn take_gripper_action(&mut self, now_ns: u64, action: &GripperActionV2) {
        if let Err(e) = action.validate() {
            self.refuse_command(format_args!("gripper action refused: {e}"));
            return;
        }
        if !self.holds_lease(action.commander_id) {
            self.refuse_not_holder(format_args!("pump action"));
            return;
        }
        if let Ok(on) = action.pump_on() {
            self.pump_target = on;
        }
        if let Some(lease) = self.lease.as_mut() {
            lease.renew(now_ns);
        }
    }

    fn enable_torque(&mut self) {
        self.estopped = false;
        if !self.torque_on {
            self.torque_on = true;
            self.hold_rad = self.position_rad;
            // While starting, `finish_start` runs the same sequence once every servo is read.
            if !self.starting {
                self.enable_phase = EnablePhase::WriteGoal;
            }
        }
    }

    /// A plan from the wire, checked here in full (lockstep and tests; the process checks on
    /// its own thread and hands over the verdict).
    pub(super) fn take_plan(&mut self, now_ns: u64, plan: &shared_types::TrajectoryV2) {
        let verdict = self.checker.check(plan, now_ns);
        self.take_verdict(now_ns, &verdict);
    }

    /// A plan the checker has judged: refused, or admitted if the arm can take it now.
    pub(super) fn take_verdict(&mut self, now_ns: u64, verdict: &Verdict) {
        let plan = match verdict {
            Verdict::Refused {
                plan_id, rejection, ..
            } => {
                self.status
                    .record_reject(*plan_id, rejection.code, rejection.text.as_str());
                return;
            }
            Verdict::Passed(plan) => plan,
        };
        if let Err((code, text)) = self.admit(plan) {
            self.status
                .record_reject(plan.sample().plan_id, code, text.as_str());
            return;
        }
        let sample = plan.sample();
        core::mem::swap(&mut self.plan, &mut self.candidate);
        self.plan_active = true;
        self.stop = None;
        self.plan_id = sample.plan_id;
        self.plan_start_ns = now_ns;
        self.plan_ids.record(sample.commander_id, sample.plan_id);
        self.status.accepted_plans += 1;
        if let Some(lease) = self.lease.as_mut() {
            lease.renew(now_ns);
        }
    }

    fn admit(&mut self, plan: &CheckedPlan) -> Result<(), (RejectCode, Text)> {
        let sample = plan.sample();
        let id = sample.plan_id;
        let mode = self.mode();
        if !matches!(mode, ArmMode::Holding | ArmMode::Following) {
            return Err((
                RejectCode::NotAccepting,
                Text::format(format_args!(
                    "plan {id}: the arm is {mode}, it takes no plans"
                )),
            ));
        }
        if !self.holds_lease(sample.commander_id) {
            let text =
                self.not_holder_text(format_args!("plan {id} from {:#x}", sample.commander_id));
            return Err((RejectCode::NotLeaseHolder, text));
        }
        if let Some(last) = self.plan_ids.last(sample.commander_id)
            && id <= last
        {
            return Err((
                RejectCode::Replay,
                Text::format(format_args!(
                    "plan {id}: its commander's last plan was {last}; ids must rise (a replay?)"
                )),
            ));
        }
        let commanded = self.commanded_velocity_rad_s();
        plan_check::admit(
            plan,
            &self.position_rad,
            &commanded,
            &self.cfg.limits,
            &mut self.candidate,
        )
        .map_err(|r| (r.code, r.text))
    }
}
