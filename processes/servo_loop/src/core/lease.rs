//! One commander at a time: the lease on the arm, and the plan ids each commander has used.
//!
//! A client takes the lease with [`ArmCommandKind::TakeLease`] for `lease_ms`; every accepted
//! plan, pump action or command of the holder extends it by as much again, and
//! [`ArmCommandKind::RenewLease`] extends it without moving. Nobody else may move the arm while
//! the lease runs; once its holder has been silent past it, the lease lapses (a plan still
//! running is brought to a smooth stop) and anyone may take it. Plan ids must rise per
//! commander, so a replayed or late plan is refused even from the holder.
//!
//! [`ArmCommandKind::TakeLease`]: shared_types::ArmCommandKind::TakeLease
//! [`ArmCommandKind::RenewLease`]: shared_types::ArmCommandKind::RenewLease

use shared_types::{COMMANDER_NAME_CAPACITY, WireText};

/// The shortest lease granted, ms.
pub const LEASE_MIN_MS: u32 = 50;
/// The longest lease granted, ms: a commander that dies is out within this.
pub const LEASE_MAX_MS: u32 = 10_000;
/// Commanders whose last plan id is remembered (the oldest is forgotten first).
const REMEMBERED: usize = 16;

/// Who holds the arm, and until when.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lease {
    /// The holder's commander id.
    pub holder_id: u64,
    /// Its name, for people.
    pub name: WireText<COMMANDER_NAME_CAPACITY>,
    /// How long each word from the holder extends it, ns.
    pub duration_ns: u64,
    /// When it lapses, ns.
    pub expires_ns: u64,
}

impl Lease {
    /// A lease for `holder_id` from `now_ns` for `lease_ms` (clamped to the bounds).
    pub fn new(
        holder_id: u64,
        name: WireText<COMMANDER_NAME_CAPACITY>,
        lease_ms: u32,
        now_ns: u64,
    ) -> Self {
        let duration_ns = u64::from(lease_ms.clamp(LEASE_MIN_MS, LEASE_MAX_MS)) * 1_000_000;
        Self {
            holder_id,
            name,
            duration_ns,
            expires_ns: now_ns.saturating_add(duration_ns),
        }
    }

    /// Extends it from `now_ns`.
    pub fn renew(&mut self, now_ns: u64) {
        self.expires_ns = now_ns.saturating_add(self.duration_ns);
    }

    /// The holder's name as text.
    pub fn name(&self) -> &str {
        self.name.as_str().unwrap_or("?")
    }

    /// What is left of it at `now_ns`, ms.
    pub fn remaining_ms(&self, now_ns: u64) -> u32 {
        let left_ns = self.expires_ns.saturating_sub(now_ns);
        u32::try_from(left_ns.div_ceil(1_000_000)).unwrap_or(u32::MAX)
    }
}

/// The last accepted plan id of the most recent commanders, in a fixed table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlanIds {
    entries: [(u64, u64); REMEMBERED],
    next: usize,
}

impl PlanIds {
    /// The last plan id accepted from `commander_id`, if remembered.
    pub fn last(&self, commander_id: u64) -> Option<u64> {
        self.entries
            .iter()
            .find(|(c, _)| *c == commander_id && *c != 0)
            .map(|(_, id)| *id)
    }

    /// Remembers `plan_id` as the last of `commander_id`.
    pub fn record(&mut self, commander_id: u64, plan_id: u64) {
        if let Some(entry) = self.entries.iter_mut().find(|(c, _)| *c == commander_id) {
            entry.1 = plan_id;
            return;
        }
        self.entries[self.next] = (commander_id, plan_id);
        self.next = (self.next + 1) % REMEMBERED;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lease_is_clamped_and_renewed_from_now() {
        let mut lease = Lease::new(7, WireText::new("t"), 1, 1_000);
        assert_eq!(lease.duration_ns, 50_000_000);
        lease.renew(10_000_000);
        assert_eq!(lease.expires_ns, 60_000_000);
        assert_eq!(lease.remaining_ms(20_000_000), 40);
        let long = Lease::new(7, WireText::new("t"), u32::MAX, 0);
        assert_eq!(long.duration_ns, 10_000_000_000);
    }

    #[test]
    fn plan_ids_are_remembered_per_commander_and_the_oldest_forgotten() {
        let mut ids = PlanIds::default();
        ids.record(1, 5);
        ids.record(2, 9);
        ids.record(1, 6);
        assert_eq!(
            (ids.last(1), ids.last(2), ids.last(3)),
            (Some(6), Some(9), None)
        );
        for c in 10..10 + REMEMBERED as u64 {
            ids.record(c, 1);
        }
        assert_eq!(ids.last(1), None);
    }
}
