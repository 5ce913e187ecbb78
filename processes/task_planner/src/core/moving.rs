//! The plan in flight: taken by the servo loop (or refused, or not taken in time), followed to
//! its end, then the check of what the camera sees; a place waits for the board's pump state.

use shared_types::{ArmMode, TaskStep};

use super::{Check, Inputs, MotionKind, NOT_YET_SENT, Phase, PlanOut, Planner};
use crate::events::LogEvent;

impl Planner {
    pub(super) fn moving(
        &mut self,
        now_ns: u64,
        inputs: &Inputs<'_>,
        (plan_id, sent_ns, accepted, kind): (u64, u64, bool, MotionKind),
        events: &mut Vec<LogEvent>,
    ) -> Option<PlanOut> {
        if sent_ns == NOT_YET_SENT {
            self.phase = Phase::Moving {
                plan_id,
                sent_ns: now_ns,
                accepted,
                kind,
            };
        }
        let sent_ns = sent_ns.min(now_ns);
        if let Some(status) = inputs.arm_status
            && status.last_reject_plan_id == plan_id
        {
            let reason = status
                .last_reject_text()
                .unwrap_or("(unreadable reason)")
                .to_owned();
            return self.refused(now_ns, plan_id, reason, kind, events);
        }
        let state = inputs.arm_state?;
        let following_mine = state.plan_id == plan_id;
        if following_mine && !accepted {
            self.phase = Phase::Moving {
                plan_id,
                sent_ns,
                accepted: true,
                kind,
            };
            return None;
        }
        if accepted && !following_mine {
            match state.mode() {
                Ok(ArmMode::Holding) => {
                    if let MotionKind::Place(_) = kind {
                        // A place ends with the board's pump confirmed off. Unknown, the servo
                        // loop was restarted under the motion: wait (a while) for the board to
                        // say, then, if the block is still on the cup, set it down where the
                        // arm is instead of judging the place.
                        let confirmed = state.pump_confirmed().ok().flatten();
                        let since = *self.pump_wait_ns.get_or_insert(now_ns);
                        let wait_ns = self.cfg.pump_wait_ns;
                        if confirmed.is_none() && now_ns.saturating_sub(since) < wait_ns {
                            return None;
                        }
                        self.pump_wait_ns = None;
                        if confirmed == Some(true) || state.pump_on() == Ok(true) {
                            self.motion_end_ns = now_ns;
                            self.observe(Check::SetDown, "the block is still on the cup");
                            return None;
                        }
                    }
                    self.motion_end_ns = now_ns;
                    self.refusals = 0;
                    let check = match kind {
                        MotionKind::ToHold => Check::Decide,
                        MotionKind::Pick(m) => Check::Pick(m),
                        MotionKind::Place(m) => Check::Place(m),
                    };
                    self.step = TaskStep::Verifying;
                    self.observe(check, "checking what the camera sees");
                }
                Ok(mode) => self.wait(&format!("the arm stopped: it is {mode}"), events),
                Err(e) => self.wait(&format!("bad arm/state: {e}"), events),
            }
            return None;
        }
        if !accepted && now_ns.saturating_sub(sent_ns) > self.cfg.tuning.accept_timeout_ns {
            let reason = "not taken in time".to_owned();
            return self.refused(now_ns, plan_id, reason, kind, events);
        }
        None
    }

    fn refused(
        &mut self,
        now_ns: u64,
        plan_id: u64,
        reason: String,
        kind: MotionKind,
        events: &mut Vec<LogEvent>,
    ) -> Option<PlanOut> {
        events.push(LogEvent::PlanRefused {
            plan_id,
            reason: reason.clone(),
        });
        self.refusals += 1;
        if self.refusals >= self.cfg.tuning.max_attempts {
            self.fail(
                format!("the servo loop does not take plans: {reason}"),
                events,
            );
            return None;
        }
        // Nothing moved (or we cannot tell): look again, then redo the step.
        self.motion_end_ns = now_ns;
        let check = match kind {
            MotionKind::ToHold => {
                self.phase = Phase::Start;
                return None;
            }
            MotionKind::Pick(_) => Check::Decide,
            MotionKind::Place(m) => Check::Pick(m),
        };
        self.observe(check, "plan refused, looking again");
        None
    }
}
