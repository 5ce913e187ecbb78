//! What the panel is waiting for after it sent something, judged against what the servo loop
//! publishes: the lease granted, a command taken (or refused, with the loop's reason), a plan
//! accepted (or refused). Pure: the caller passes the newest samples and the time.

use shared_types::{ArmMode, ArmStateV1, ArmStatusV2};

/// How long the panel waits for the loop to show the lease, a command or a plan taken, ns.
pub const ANSWER_TIMEOUT_NS: u64 = 1_000_000_000;

/// The operator's motion switch: the panel holds the lease while it is on, and gives it back
/// after `idle_timeout_ns` without a move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate {
    enabled: bool,
    speed_scale: f64,
    last_use_ns: u64,
    idle_timeout_ns: u64,
}

impl Gate {
    /// Off, with the speed scale the panel starts with.
    pub fn new(speed_scale: f64, idle_timeout_ns: u64) -> Self {
        Self {
            enabled: false,
            speed_scale,
            last_use_ns: 0,
            idle_timeout_ns,
        }
    }

    /// Whether motion is enabled.
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// The speed scale of jogs and nudges.
    pub fn speed_scale(&self) -> f64 {
        self.speed_scale
    }

    /// Sets the speed scale (checked by the caller).
    pub fn set_speed_scale(&mut self, scale: f64) {
        self.speed_scale = scale;
    }

    /// Turns motion on at `now_ns`.
    pub fn enable(&mut self, now_ns: u64) {
        self.enabled = true;
        self.last_use_ns = now_ns;
    }

    /// Turns motion off.
    pub fn disable(&mut self) {
        self.enabled = false;
    }

    /// A move at `now_ns` keeps motion on.
    pub fn touch(&mut self, now_ns: u64) {
        self.last_use_ns = now_ns;
    }

    /// Whether motion is on but unused past the idle timeout at `now_ns` (then the caller
    /// disables it and gives the lease back).
    pub fn idle(&self, now_ns: u64) -> bool {
        self.enabled && now_ns.saturating_sub(self.last_use_ns) > self.idle_timeout_ns
    }
}

/// What the panel waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Awaiting {
    /// `arm/status` naming the panel as the lease holder.
    Lease,
    /// The arm in this mode, or the command refused.
    Mode(ArmMode),
    /// Plan `plan_id` accepted (on `arm/state` or counted in `arm/status`), or refused.
    Plan {
        /// The plan.
        plan_id: u64,
        /// `accepted_plans` when it was sent.
        accepted_before: u64,
    },
}

/// Something sent, and what it waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pending {
    /// What.
    pub awaiting: Awaiting,
    /// `rejected_commands` when it was sent: a rise is the loop refusing it.
    pub rejected_commands_before: u64,
    /// Give up then, ns.
    pub deadline_ns: u64,
}

impl Pending {
    /// Waits for `awaiting` from `now_ns`, against the newest `status`.
    pub fn new(awaiting: Awaiting, status: Option<&ArmStatusV2>, now_ns: u64) -> Self {
        Self {
            awaiting,
            rejected_commands_before: status.map_or(0, |s| s.rejected_commands),
            deadline_ns: now_ns.saturating_add(ANSWER_TIMEOUT_NS),
        }
    }
}

/// How a pending operation stands.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// Not yet.
    Wait,
    /// Done, with what to tell the operator.
    Done(String),
    /// Refused by the loop, or timed out, with why.
    Failed(String),
}

/// Judges `p` for the commander `our_id` at `now_ns` on the newest `status` and `state`.
pub fn judge(
    p: &Pending,
    our_id: u64,
    status: Option<&ArmStatusV2>,
    state: Option<&ArmStateV1>,
    now_ns: u64,
) -> Verdict {
    if let Some(s) = status {
        let done = match p.awaiting {
            Awaiting::Lease => {
                (s.lease_holder_id == our_id).then(|| "the panel holds the arm".to_owned())
            }
            Awaiting::Mode(mode) => (s.mode == mode.code()).then(|| format!("the arm is {mode}")),
            Awaiting::Plan {
                plan_id,
                accepted_before,
            } => {
                if s.last_reject_plan_id == plan_id {
                    return Verdict::Failed(format!(
                        "the servo loop refused plan {plan_id}: {}",
                        s.last_reject_text().unwrap_or("?")
                    ));
                }
                let following = state.is_some_and(|st| st.plan_id == plan_id);
                (following || s.active_plan_id == plan_id || s.accepted_plans > accepted_before)
                    .then(|| format!("plan {plan_id} accepted"))
            }
        };
        if let Some(message) = done {
            return Verdict::Done(message);
        }
        if s.rejected_commands > p.rejected_commands_before
            && !matches!(p.awaiting, Awaiting::Plan { .. })
        {
            return Verdict::Failed(format!(
                "the servo loop refused it: {}",
                s.last_command_reject_text().unwrap_or("?")
            ));
        }
    }
    if now_ns >= p.deadline_ns {
        let why = match (status, p.awaiting) {
            (None, _) => "no arm/status from the servo loop: is it running?".to_owned(),
            (Some(s), Awaiting::Lease) if s.lease_holder_id != 0 => format!(
                "the arm is held by {} ({:#x}) for {} ms more",
                s.lease_holder_name().unwrap_or("?"),
                s.lease_holder_id,
                s.lease_remaining_ms
            ),
            (Some(s), _) => format!(
                "no answer within {} ms (the arm is {})",
                ANSWER_TIMEOUT_NS / 1_000_000,
                s.mode().map_or("in an unknown mode", ArmMode::name)
            ),
        };
        return Verdict::Failed(why);
    }
    Verdict::Wait
}

#[cfg(test)]
mod tests {
    use super::*;

    const US: u64 = 0x42;

    #[test]
    fn the_gate_idles_out() {
        let mut g = Gate::new(0.1, 1_000);
        assert!(!g.enabled() && !g.idle(10_000));
        g.enable(100);
        assert!(g.enabled() && !g.idle(1_100));
        g.touch(1_000);
        assert!(!g.idle(1_900));
        assert!(g.idle(2_001));
        g.set_speed_scale(0.5);
        assert_eq!(g.speed_scale(), 0.5);
        g.disable();
        assert!(!g.idle(9_999));
    }

    #[test]
    fn a_lease_is_granted_or_named_as_held() {
        let mut s = ArmStatusV2::default();
        let p = Pending::new(Awaiting::Lease, Some(&s), 0);
        assert_eq!(judge(&p, US, Some(&s), None, 1), Verdict::Wait);
        s.lease_holder_id = 7;
        s.lease_holder_name.set("task_planner");
        s.lease_remaining_ms = 800;
        let Verdict::Failed(why) = judge(&p, US, Some(&s), None, ANSWER_TIMEOUT_NS) else {
            panic!()
        };
        assert!(why.contains("held by task_planner (0x7)"), "{why}");
        s.lease_holder_id = US;
        assert!(matches!(judge(&p, US, Some(&s), None, 5), Verdict::Done(_)));
        let Verdict::Failed(why) = judge(&p, US, None, None, ANSWER_TIMEOUT_NS) else {
            panic!()
        };
        assert!(why.contains("is it running"), "{why}");
    }

    #[test]
    fn a_command_is_taken_or_refused_with_the_loops_reason() {
        let mut s = ArmStatusV2 {
            mode: ArmMode::Estopped.code(),
            ..ArmStatusV2::default()
        };
        let p = Pending::new(Awaiting::Mode(ArmMode::Holding), Some(&s), 0);
        assert_eq!(judge(&p, US, Some(&s), None, 1), Verdict::Wait);
        s.record_command_reject("enable-torque: not safe yet: joint 1 is moving");
        let Verdict::Failed(why) = judge(&p, US, Some(&s), None, 2) else {
            panic!()
        };
        assert!(why.ends_with("joint 1 is moving"), "{why}");
        s.mode = ArmMode::Holding.code();
        assert_eq!(
            judge(&p, US, Some(&s), None, 3),
            Verdict::Done("the arm is holding".into())
        );
    }

    #[test]
    fn a_plan_is_accepted_or_refused() {
        let mut s = ArmStatusV2 {
            accepted_plans: 4,
            ..ArmStatusV2::default()
        };
        let p = Pending::new(
            Awaiting::Plan {
                plan_id: 9,
                accepted_before: 4,
            },
            Some(&s),
            0,
        );
        assert_eq!(judge(&p, US, Some(&s), None, 1), Verdict::Wait);
        let st = ArmStateV1 {
            plan_id: 9,
            ..ArmStateV1::default()
        };
        assert!(matches!(
            judge(&p, US, Some(&s), Some(&st), 2),
            Verdict::Done(_)
        ));
        s.record_reject(
            9,
            shared_types::RejectCode::Workspace,
            "the cup hits the board",
        );
        let Verdict::Failed(why) = judge(&p, US, Some(&s), None, 3) else {
            panic!()
        };
        assert_eq!(why, "the servo loop refused plan 9: the cup hits the board");
    }
}
