//! `latency_probe servo --plans`: keeps the servo loop's motion check busy while its lateness is
//! measured, so the figure is the loop's while plans are being checked (issue 15: the check runs
//! on its own thread and must never cost the loop a cycle).
//!
//! The probe takes the commander lease (`arm/command`) and sends a 64-knot plan (the most a
//! `TrajectoryV2` holds) every [`PLAN_PERIOD_NS`], each replacing the one in progress. Every knot
//! is the arm's present joints (the newest `arm/state`), so the arm holds where it is, on a real
//! cell too; the check samples the whole path all the same (the limits, the speeds and
//! accelerations, the junction, the arm's solids against the board, the base and each other).
//! The lease is released at the end.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use serde::Serialize;
use shared_types::JOINT_COUNT as JOINTS;
use shared_types::services::{ARM_COMMAND_QOS, ARM_TRAJECTORY_QOS, ServiceNames};
use shared_types::{
    ArmCommandKind, ArmCommandV2, ArmMode, ArmStateV1, ArmStatusV2, Commander, MAX_KNOTS,
    TrajectoryV2,
};
use trajectory::{Knot, Plan, TimeScaling};

use crate::ProbeError;

/// A plan goes out this often, ns (each lasts longer: every one replaces the one in progress).
pub const PLAN_PERIOD_NS: u64 = 100_000_000;
/// Time between the plan's knots, s (64 knots: 1.26 s).
const KNOT_S: f64 = 0.02;

/// What the feeder sent and the servo loop made of it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct FeedCounts {
    /// Plans sent.
    pub sent: u64,
    /// Plans the servo loop accepted during the run (its `arm/status` counter).
    pub accepted: u64,
    /// Plans it refused.
    pub rejected: u64,
}

/// The plan sender.
pub struct PlanFeeder {
    names: ServiceNames,
    commander: Commander,
    commands: Publisher<ipc::Service, ArmCommandV2, ()>,
    plans: Publisher<ipc::Service, TrajectoryV2, ()>,
    next_ns: u64,
    seq: u64,
    plan_id: u64,
    counts: FeedCounts,
    first: Option<(u64, u64)>,
}

impl core::fmt::Debug for PlanFeeder {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("PlanFeeder")
            .field("commander", &self.commander)
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

impl PlanFeeder {
    /// Opens `arm/command` and `arm/trajectory` of `names` on `node`.
    ///
    /// # Errors
    ///
    /// [`ProbeError::Ipc`] naming the service.
    pub fn open(node: &Node<ipc::Service>, names: &ServiceNames) -> Result<Self, ProbeError> {
        let commands = ARM_COMMAND_QOS
            .apply(
                node.service_builder(names.arm_command())
                    .publish_subscribe::<ArmCommandV2>(),
            )
            .open_or_create()
            .map_err(ProbeError::ipc(format!("opening {}", names.arm_command())))?;
        let commands = ARM_COMMAND_QOS
            .apply_publisher(commands.publisher_builder())
            .create()
            .map_err(ProbeError::ipc("publishing on arm/command"))?;
        let plans = ARM_TRAJECTORY_QOS
            .apply(
                node.service_builder(names.arm_trajectory())
                    .publish_subscribe::<TrajectoryV2>(),
            )
            .open_or_create()
            .map_err(ProbeError::ipc(format!(
                "opening {}",
                names.arm_trajectory()
            )))?;
        let plans = ARM_TRAJECTORY_QOS
            .apply_publisher(plans.publisher_builder())
            .create()
            .map_err(ProbeError::ipc("publishing on arm/trajectory"))?;
        Ok(Self {
            names: names.clone(),
            commander: Commander::for_this_process("latency_probe", 1),
            commands,
            plans,
            next_ns: 0,
            seq: 0,
            plan_id: 0,
            counts: FeedCounts::default(),
            first: None,
        })
    }

    /// Claims the lease when due and, holding it, sends the next plan when due, from the arm's
    /// newest `state` (nothing before there is one, or while the arm is not holding or
    /// following).
    ///
    /// # Errors
    ///
    /// [`ProbeError::Ipc`] when a sample cannot be sent.
    pub fn tick(
        &mut self,
        now_ns: u64,
        state: Option<&ArmStateV1>,
        status: Option<&ArmStatusV2>,
    ) -> Result<(), ProbeError> {
        if let Some(claim) = self.commander.claim_due(now_ns) {
            self.command(claim)?;
        }
        let (Some(state), Some(status)) = (state, status) else {
            return Ok(());
        };
        self.first
            .get_or_insert((status.accepted_plans, status.rejected_plans));
        if let Some((accepted, rejected)) = self.first {
            self.counts.accepted = status.accepted_plans.saturating_sub(accepted);
            self.counts.rejected = status.rejected_plans.saturating_sub(rejected);
        }
        let ready = matches!(state.mode(), Ok(ArmMode::Holding | ArmMode::Following));
        if !self.commander.holds(status) || !ready || now_ns < self.next_ns {
            return Ok(());
        }
        self.next_ns = now_ns.saturating_add(PLAN_PERIOD_NS);
        let plan = hold_plan(&state.position_rad, state.pump_on().unwrap_or(false))?;
        self.seq += 1;
        self.plan_id += 1;
        let mut sample = self
            .plans
            .loan_uninit()
            .map_err(ProbeError::ipc("loaning on arm/trajectory"))?
            .write_payload(TrajectoryV2::default());
        sample
            .payload_mut()
            .write_plan(self.seq, now_ns, (self.commander.id(), self.plan_id), &plan)
            .map_err(ProbeError::ipc(format!("plan {}", self.plan_id)))?;
        sample
            .send()
            .map_err(ProbeError::ipc("sending on arm/trajectory"))?;
        self.counts.sent += 1;
        Ok(())
    }

    /// Releases the lease; what was sent and taken.
    ///
    /// # Errors
    ///
    /// [`ProbeError::Ipc`] when the release cannot be sent.
    pub fn finish(mut self, now_ns: u64) -> Result<FeedCounts, ProbeError> {
        let release = self.commander.command(now_ns, ArmCommandKind::ReleaseLease);
        self.command(release)?;
        tracing::info!(
            sent = self.counts.sent,
            accepted = self.counts.accepted,
            rejected = self.counts.rejected,
            "plans: released the lease on {}",
            self.names.arm_command()
        );
        Ok(self.counts)
    }

    fn command(&self, command: ArmCommandV2) -> Result<(), ProbeError> {
        self.commands
            .loan_uninit()
            .map_err(ProbeError::ipc("loaning on arm/command"))?
            .write_payload(command)
            .send()
            .map(drop)
            .map_err(ProbeError::ipc("sending on arm/command"))
    }
}

/// A plan of [`MAX_KNOTS`] knots, [`KNOT_S`] apart, every one at `q`: the arm holds.
fn hold_plan(q: &[f64; JOINTS], pump_on: bool) -> Result<Plan, ProbeError> {
    let knots: Vec<Knot> = (0..MAX_KNOTS)
        .map(|i| Knot {
            t_s: i as f64 * KNOT_S,
            q_rad: *q,
            pump_on,
            ramp_s: 0.0,
        })
        .collect();
    Plan::from_knots(&knots, TimeScaling::Cubic).map_err(ProbeError::ipc("the holding plan"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_holding_plan_fills_a_trajectory_and_stays_put() {
        let q = [0.1, -0.2, 0.3, 0.0, 0.5, -0.6];
        let plan = hold_plan(&q, true).unwrap();
        assert_eq!(plan.knots().len(), MAX_KNOTS);
        for i in 0..=100 {
            let s = plan.sample(plan.duration_s() * f64::from(i) / 100.0);
            assert_eq!(s.q_rad, q);
            assert!(s.pump_on);
        }
        let mut wire = TrajectoryV2::default();
        wire.write_plan(1, 2, (3, 4), &plan).unwrap();
    }
}
