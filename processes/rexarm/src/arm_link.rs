//! The CLI's connection to a running servo loop over iceoryx2: arm state and status in, commands,
//! plans and pump actions out. Used by `teach`, `repeat` and `arm`.

use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::services::{self, ServiceNames};
use shared_types::{
    ArmCommandKind, ArmCommandV2, ArmStateV1, ArmStatusV2, Commander, GripperActionV2, TrajectoryV2,
};
use trajectory::Plan;

/// How often the waits below poll their subscribers.
const POLL: Duration = Duration::from_millis(2);

/// Now on CLOCK_MONOTONIC, the clock every sample is stamped with.
pub fn now_ns() -> u64 {
    rt_config::timer::monotonic_ns()
}

/// The ports of one CLI command to the servo loop of `names`.
pub struct ArmLink {
    names: ServiceNames,
    state: Subscriber<ipc::Service, ArmStateV1, ()>,
    status: Subscriber<ipc::Service, ArmStatusV2, ()>,
    command: Publisher<ipc::Service, ArmCommandV2, ()>,
    trajectory: Publisher<ipc::Service, TrajectoryV2, ()>,
    gripper: Publisher<ipc::Service, GripperActionV2, ()>,
    last_status: Option<ArmStatusV2>,
    seq: u64,
    commander: Commander,
    leased: bool,
    // Declared last: the ports above are dropped before their node.
    node: Node<ipc::Service>,
}

impl core::fmt::Debug for ArmLink {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ArmLink")
            .field("namespace", &self.names.namespace())
            .field("seq", &self.seq)
            .finish_non_exhaustive()
    }
}

macro_rules! open_service {
    ($node:expr, $name:expr, $ty:ty, $qos:expr) => {
        $qos.apply($node.service_builder($name).publish_subscribe::<$ty>())
            .open_or_create()
            .map_err(|e| anyhow!("service {}: {e:?}", $name))
    };
}

impl ArmLink {
    /// Opens the services of namespace `namespace` (creating them if the servo loop has not yet),
    /// as the commander `name` (what the others see when this command holds the arm).
    pub fn open(namespace: &str, name: &str) -> anyhow::Result<Self> {
        let names = ServiceNames::new(namespace).map_err(|e| anyhow!("--namespace: {e}"))?;
        let node = proc_shell::node()?;
        // iceoryx2 installs its SIGINT/SIGTERM handler at the first wait: do it now, so Ctrl-C
        // during a teach session ends it cleanly (torque back on) instead of killing it.
        if node.wait(Duration::ZERO).is_err() {
            bail!("interrupted");
        }
        let state_service =
            open_service!(node, names.arm_state(), ArmStateV1, services::ARM_STATE_QOS)?;
        let status_service = open_service!(
            node,
            names.arm_status(),
            ArmStatusV2,
            services::ARM_STATUS_QOS
        )?;
        let command_service = open_service!(
            node,
            names.arm_command(),
            ArmCommandV2,
            services::ARM_COMMAND_QOS
        )?;
        let trajectory_service = open_service!(
            node,
            names.arm_trajectory(),
            TrajectoryV2,
            services::ARM_TRAJECTORY_QOS
        )?;
        let gripper_service = open_service!(
            node,
            names.gripper_action(),
            GripperActionV2,
            services::GRIPPER_ACTION_QOS
        )?;
        let port = |what: &str, e: &dyn core::fmt::Debug| anyhow!("{what} port: {e:?}");
        let state = services::ARM_STATE_QOS
            .apply_subscriber(state_service.subscriber_builder())
            .create()
            .map_err(|e| port("arm/state", &e))?;
        let status = services::ARM_STATUS_QOS
            .apply_subscriber(status_service.subscriber_builder())
            .create()
            .map_err(|e| port("arm/status", &e))?;
        let command = services::ARM_COMMAND_QOS
            .apply_publisher(command_service.publisher_builder())
            .create()
            .map_err(|e| port("arm/command", &e))?;
        let trajectory = services::ARM_TRAJECTORY_QOS
            .apply_publisher(trajectory_service.publisher_builder())
            .create()
            .map_err(|e| port("arm/trajectory", &e))?;
        let gripper = services::GRIPPER_ACTION_QOS
            .apply_publisher(gripper_service.publisher_builder())
            .create()
            .map_err(|e| port("gripper/action", &e))?;
        Ok(Self {
            names,
            state,
            status,
            command,
            trajectory,
            gripper,
            last_status: None,
            seq: 0,
            commander: Commander::for_this_process(name, 1),
            leased: false,
            node,
        })
    }

    /// Sleeps `duration` (keeping a lease taken alive); false when SIGINT or SIGTERM asked the
    /// command to stop.
    pub fn sleep(&mut self, duration: Duration) -> bool {
        if self.leased
            && let Some(claim) = self.commander.claim_due(now_ns())
            && let Err(e) = self.send_command(claim)
        {
            eprintln!("warning: lease not renewed: {e:#}");
        }
        self.node.wait(duration).is_ok()
    }

    /// Takes the lease on the arm, waiting up to `timeout`: the servo loop moves the arm for one
    /// commander at a time. An error names who holds it. Kept alive by [`sleep`](Self::sleep)
    /// and given back when the link is dropped.
    pub fn take_lease(&mut self, timeout: Duration) -> anyhow::Result<()> {
        let start = Instant::now();
        self.leased = true;
        loop {
            if let Some(claim) = self.commander.claim_due(now_ns()) {
                self.send_command(claim)?;
            }
            if let Some(status) = self.poll_status()? {
                if self.commander.holds(&status) {
                    return Ok(());
                }
                if start.elapsed() > timeout {
                    self.leased = false;
                    bail!(
                        "the arm is held by {} ({:#x}), not free within {} ms",
                        status.lease_holder_name().unwrap_or("?"),
                        status.lease_holder_id,
                        timeout.as_millis()
                    );
                }
            } else if start.elapsed() > timeout {
                self.leased = false;
                bail!(
                    "no arm/status within {} ms: is servo_loop running?",
                    timeout.as_millis()
                );
            }
            if self.node.wait(POLL).is_err() {
                bail!("interrupted while taking the lease");
            }
        }
    }

    /// The newest arm state received since the last call, if any.
    pub fn poll_state(&self) -> anyhow::Result<Option<ArmStateV1>> {
        let mut newest = None;
        while let Some(sample) = self
            .state
            .receive()
            .map_err(|e| anyhow!("arm/state: {e:?}"))?
        {
            newest = Some(*sample.payload());
        }
        if let Some(state) = &newest {
            state
                .validate()
                .with_context(|| format!("arm/state sample {}", state.seq))?;
        }
        Ok(newest)
    }

    /// The next arm state, waiting up to `timeout`; an error naming the namespace when none comes.
    pub fn wait_state(&mut self, timeout: Duration) -> anyhow::Result<ArmStateV1> {
        let start = Instant::now();
        loop {
            if let Some(state) = self.poll_state()? {
                return Ok(state);
            }
            if start.elapsed() > timeout {
                bail!(
                    "no arm/state from a servo loop on namespace {:?} within {} ms: is servo_loop running?",
                    self.names.namespace(),
                    timeout.as_millis()
                );
            }
            if !self.sleep(POLL) {
                bail!("interrupted while waiting for arm/state");
            }
        }
    }

    /// The newest status received so far (kept across calls).
    pub fn poll_status(&mut self) -> anyhow::Result<Option<ArmStatusV2>> {
        while let Some(sample) = self
            .status
            .receive()
            .map_err(|e| anyhow!("arm/status: {e:?}"))?
        {
            let status = *sample.payload();
            status
                .validate()
                .with_context(|| format!("arm/status sample {}", status.seq))?;
            self.last_status = Some(status);
        }
        Ok(self.last_status)
    }

    fn next_seq(&mut self) -> u64 {
        self.seq += 1;
        self.seq
    }

    /// Sends an operator command.
    pub fn command(&mut self, kind: ArmCommandKind) -> anyhow::Result<()> {
        let sample = self.commander.command(now_ns(), kind);
        self.send_command(sample)
    }

    fn send_command(&mut self, sample: ArmCommandV2) -> anyhow::Result<()> {
        self.command
            .loan_uninit()
            .map_err(|e| anyhow!("arm/command loan: {e:?}"))?
            .write_payload(sample)
            .send()
            .map_err(|e| anyhow!("arm/command send: {e:?}"))?;
        Ok(())
    }

    /// Switches the pump outside a plan.
    pub fn pump(&mut self, on: bool) -> anyhow::Result<()> {
        let sample = self.commander.gripper_action(now_ns(), on);
        self.gripper
            .loan_uninit()
            .map_err(|e| anyhow!("gripper/action loan: {e:?}"))?
            .write_payload(sample)
            .send()
            .map_err(|e| anyhow!("gripper/action send: {e:?}"))?;
        Ok(())
    }

    /// Publishes `plan` as plan `plan_id`, written in place into the loaned sample.
    pub fn send_plan(&mut self, plan_id: u64, plan: &Plan) -> anyhow::Result<()> {
        let seq = self.next_seq();
        let mut sample = self
            .trajectory
            .loan_uninit()
            .map_err(|e| anyhow!("arm/trajectory loan: {e:?}"))?
            .write_payload(TrajectoryV2::default());
        sample
            .payload_mut()
            .write_plan(seq, now_ns(), (self.commander.id(), plan_id), plan)
            .context("the plan does not fit one trajectory sample")?;
        sample
            .send()
            .map_err(|e| anyhow!("arm/trajectory send: {e:?}"))?;
        Ok(())
    }
}

impl Drop for ArmLink {
    /// Gives a lease taken back, so the next commander need not wait for it to lapse.
    fn drop(&mut self) {
        if self.leased {
            let release = self
                .commander
                .command(now_ns(), ArmCommandKind::ReleaseLease);
            let _ = self.send_command(release);
        }
    }
}
