//! A client of the arm's lease: its identity, and when to claim or renew the lease.
//!
//! The servo loop runs plans, pump actions and torque commands of one commander at a time, the
//! holder of the lease (see `servo_loop`'s README). A [`Commander`] is what a client (the task
//! planner, `rexarm teach` and `repeat`, a lockstep harness) keeps: its id, its name, the
//! sequence numbers of its commands, and a clock for claiming the lease again before it lapses.
//! Pure: the caller passes the time and publishes what it returns.

use crate::{
    ArmCommandKind, ArmCommandV2, ArmMode, ArmStatusV2, COMMANDER_NAME_CAPACITY, GripperActionV2,
    WireText, faults,
};

/// The lease a commander asks for by default, ms: a client that dies or hangs loses the arm
/// within this (a plan still running is then stopped smoothly).
pub const DEFAULT_LEASE_MS: u32 = 1_000;

/// One client of the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Commander {
    id: u64,
    name: WireText<COMMANDER_NAME_CAPACITY>,
    lease_ms: u32,
    seq: u64,
    last_claim_ns: Option<u64>,
    last_resume_ns: Option<u64>,
}

impl Commander {
    /// A commander with id `id` (nonzero) and `name`, asking for leases of `lease_ms`.
    pub fn new(id: u64, name: &str, lease_ms: u32) -> Self {
        Self {
            id: id.max(1),
            name: WireText::new(name),
            lease_ms,
            seq: 0,
            last_claim_ns: None,
            last_resume_ns: None,
        }
    }

    /// The commander of this process named `name`: its pid and `instance` make the id.
    pub fn for_this_process(name: &str, instance: u32) -> Self {
        Self::new(
            ArmCommandV2::commander_id_for(std::process::id(), instance),
            name,
            DEFAULT_LEASE_MS,
        )
    }

    /// Its id.
    pub const fn id(&self) -> u64 {
        self.id
    }

    /// The lease it asks for, ms.
    pub const fn lease_ms(&self) -> u32 {
        self.lease_ms
    }

    /// Whether `status` says this commander holds the lease.
    pub const fn holds(&self, status: &ArmStatusV2) -> bool {
        status.lease_holder_id == self.id
    }

    /// A command of `kind` at `now_ns` (with the lease time, which only lease commands read).
    pub fn command(&mut self, now_ns: u64, kind: ArmCommandKind) -> ArmCommandV2 {
        self.seq += 1;
        let mut command = ArmCommandV2::new(self.seq, now_ns, (self.id, ""), kind);
        command.commander_name = self.name;
        command.with_lease_ms(self.lease_ms)
    }

    /// A pump action at `now_ns`.
    pub fn gripper_action(&mut self, now_ns: u64, pump_on: bool) -> GripperActionV2 {
        self.seq += 1;
        GripperActionV2 {
            seq: self.seq,
            stamp_ns: now_ns,
            commander_id: self.id,
            pump_on: u8::from(pump_on),
            pad: [0; 7],
        }
    }

    /// A `Resume` when `status` shows the servo loop holding after a silent gripper whose board
    /// answers again (faults `gripper-hold` and at most `deadline-missed`) and this commander
    /// holds the lease: the one latched hold a client may clear by itself, since its cause is
    /// gone and what the cup held is for the camera to find. At most every quarter lease.
    pub fn resume_due(&mut self, now_ns: u64, status: &ArmStatusV2) -> Option<ArmCommandV2> {
        let cleared = status.faults & !faults::DEADLINE_MISSED == faults::GRIPPER_HOLD;
        if !(self.holds(status) && cleared && status.mode == ArmMode::Faulted.code()) {
            return None;
        }
        let every_ns = u64::from(self.lease_ms) * 1_000_000 / 4;
        if self
            .last_resume_ns
            .is_some_and(|t| now_ns.saturating_sub(t) < every_ns)
        {
            return None;
        }
        self.last_resume_ns = Some(now_ns);
        Some(self.command(now_ns, ArmCommandKind::Resume))
    }

    /// A `TakeLease` when one is due: the first call, then every quarter lease, so the lease
    /// never lapses while the commander is alive and is taken as soon as it is free.
    pub fn claim_due(&mut self, now_ns: u64) -> Option<ArmCommandV2> {
        let every_ns = u64::from(self.lease_ms) * 1_000_000 / 4;
        let due = self
            .last_claim_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= every_ns);
        if !due {
            return None;
        }
        self.last_claim_ns = Some(now_ns);
        Some(self.command(now_ns, ArmCommandKind::TakeLease))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn claims_come_every_quarter_lease_and_name_the_commander() {
        let mut c = Commander::new(0x42, "planner", 1_000);
        let first = c.claim_due(5).unwrap();
        assert_eq!(first.command(), Ok(ArmCommandKind::TakeLease));
        assert_eq!((first.commander_id, first.lease_ms), (0x42, 1_000));
        assert_eq!(first.commander_name(), Ok("planner"));
        assert_eq!(first.validate(), Ok(()));
        assert!(c.claim_due(5 + 249_000_000).is_none());
        let second = c.claim_due(5 + 250_000_000).unwrap();
        assert!(second.seq > first.seq);
        let mut status = ArmStatusV2::default();
        assert!(!c.holds(&status));
        status.lease_holder_id = 0x42;
        assert!(c.holds(&status));
        assert_eq!(c.gripper_action(9, true).validate(), Ok(()));
    }

    #[test]
    fn a_gripper_hold_is_resumed_once_the_board_answers_and_nothing_else_is() {
        let mut c = Commander::new(0x42, "planner", 1_000);
        let mut status = ArmStatusV2 {
            lease_holder_id: 0x42,
            mode: ArmMode::Faulted.code(),
            faults: faults::GRIPPER_HOLD | faults::GRIPPER_SILENT,
            ..ArmStatusV2::default()
        };
        assert!(
            c.resume_due(0, &status).is_none(),
            "the board is still silent"
        );
        status.faults = faults::GRIPPER_HOLD | faults::DEADLINE_MISSED;
        let resume = c.resume_due(0, &status).unwrap();
        assert_eq!(resume.command(), Ok(ArmCommandKind::Resume));
        assert!(c.resume_due(1, &status).is_none(), "not again at once");
        assert!(c.resume_due(250_000_000, &status).is_some());
        status.faults = faults::SERVO_SILENT[2] | faults::GRIPPER_HOLD;
        assert!(
            c.resume_due(900_000_000, &status).is_none(),
            "a servo fault is the operator's"
        );
        status.faults = faults::GRIPPER_HOLD;
        status.lease_holder_id = 7;
        assert!(
            c.resume_due(900_000_000, &status).is_none(),
            "not the holder"
        );
    }

    #[test]
    fn a_zero_id_becomes_one() {
        assert_eq!(Commander::new(0, "x", 100).id(), 1);
    }
}
