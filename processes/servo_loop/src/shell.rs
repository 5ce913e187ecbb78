//! The process shell: configuration, realtime settings, ports, and the 1 kHz loop around the
//! pure [`Core`](crate::core::Core).
//!
//! Per cycle, in order: sleep to the absolute deadline; reopen the bus if it is down and 100 ms
//! have passed; drain the subscribers and the gripper's events; `core.step`; write the bus bytes
//! and wait for the reply (up to `status_timeout_us` after the READ is on the wire); hand the
//! gripper request to its thread; publish the state (every cycle) and the status (when due).
//! Nothing here allocates or logs per cycle; events (mode and fault changes, plans accepted or
//! refused, bus loss) are logged when they happen.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use rt_config::timer::{PeriodicTimer, monotonic_ns};
use rt_config::{CellConfig, PortsFile};
use shared_types::services::ServiceNames;
use shared_types::{ArmCommandV2, ArmMode, ArmStatusV2, GripperActionV2, faults};

use crate::bus_port::{BusPort, Expected};
use crate::checker::CheckerThread;
use crate::cli::Args;
use crate::core::{BusRx, Core, CoreConfig, CoreOptions, GripperEvent, Inputs, READ_LEN, Verdict};
use crate::gripper::{Gripper, GripperSettings};
use crate::ipc::{LoopPorts, MAX_PER_CYCLE};
use crate::signals;
use shared_types::services::HEARTBEAT_PERIOD_NS;

/// How often a lost bus port is reopened.
const REOPEN_INTERVAL_NS: u64 = 100_000_000;
/// Time kept free at the end of each cycle to hand the reply to the core and publish, ns: the
/// reply wait never runs into it, so a late status is a timeout, not an overrun.
const CYCLE_GUARD_NS: u64 = 100_000;
/// The longest a stop on SIGTERM may take before the process exits regardless, ns (a smooth
/// stop from full speed takes 150 ms at the pump-on bound).
const STOP_TIMEOUT_NS: u64 = 2_000_000_000;

/// Why the process stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad configuration or input: exit status 1.
    #[error("{0:#}")]
    Config(anyhow::Error),
    /// A failure at run time: exit status 2.
    #[error("{0:#}")]
    Runtime(anyhow::Error),
}

impl RunError {
    /// The process exit status for this error.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::Config(_) => 1,
            RunError::Runtime(_) => 2,
        }
    }
}

/// The cell, with the ports file applied; `None` when a stop was asked for while waiting.
fn load_cell(args: &Args) -> anyhow::Result<Option<CellConfig>> {
    let cell = CellConfig::load(&args.config)?;
    let Some(ports_path) = &args.ports else {
        return Ok(Some(cell));
    };
    if !wait_for_file(ports_path, Duration::from_millis(args.ports_wait_ms))? {
        return Ok(None);
    }
    let ports = PortsFile::load(ports_path)?;
    Ok(Some(cell.with_ports(&ports)))
}

/// `false` when a stop was asked for first.
fn wait_for_file(path: &Path, timeout: Duration) -> anyhow::Result<bool> {
    let start = Instant::now();
    while !path.exists() {
        if signals::stop_requested() {
            return Ok(false);
        }
        if start.elapsed() >= timeout {
            anyhow::bail!(
                "{}: no ports file after {} ms (is the virtual cell running?)",
                path.display(),
                timeout.as_millis()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(true)
}

/// Runs the servo loop until SIGINT or SIGTERM.
pub fn run(args: &Args) -> Result<(), RunError> {
    signals::install()
        .context("cannot install the signal handlers")
        .map_err(RunError::Runtime)?;
    let Some(cell) = load_cell(args).map_err(RunError::Config)? else {
        tracing::info!("stopped while waiting for the ports file");
        return Ok(());
    };
    let options = CoreOptions {
        max_plan_age_ns: args.max_plan_age_ms.saturating_mul(1_000_000),
        ..CoreOptions::default()
    };
    let mut cfg = CoreConfig::from_cell(&cell, &options).map_err(|e| RunError::Config(e.into()))?;
    if let Some(path) = &args.arm_calib {
        cfg.limits.arm = kinematics::calibration::load_arm(path, cell.arm())
            .map_err(|e| RunError::Config(anyhow::anyhow!(e)))?;
    }
    let names = ServiceNames::new(&args.namespace).map_err(|e| RunError::Config(e.into()))?;
    let limits = cfg.limits.clone();
    let core = Core::new(cfg).map_err(|e| RunError::Config(e.into()))?;
    tracing::info!(
        config = %cell.path().display(),
        bus = %cell.bus().port,
        gripper = %cell.gripper().port,
        namespace = names.namespace(),
        "servo_loop starting"
    );
    // The gripper thread starts before the realtime settings, so it keeps the normal policy.
    let gripper = Gripper::spawn(GripperSettings::from_config(cell.gripper()))
        .context("cannot start the gripper thread")
        .map_err(RunError::Runtime)?;
    // The checker too: its thread keeps the normal policy.
    let checker = CheckerThread::spawn(&names, limits).map_err(RunError::Runtime)?;
    let ports = LoopPorts::create(&names).map_err(|e| RunError::Runtime(anyhow::anyhow!("{e}")))?;
    if args.no_realtime {
        tracing::info!("realtime: not applied (--no-realtime)");
    } else {
        let report = rt_config::realtime::apply(cell.realtime());
        for warning in report.warnings() {
            tracing::warn!("{warning}");
        }
        tracing::info!("realtime: {report}");
    }
    let bus = BusPort::new(
        &cell.bus().port,
        cell.bus().baud,
        cell.bus().status_timeout_us,
    );
    let mut shell = Shell::new(core, bus, gripper, ports, checker);
    shell
        .run(cell.realtime().period_ns())
        .map_err(RunError::Runtime)
}

/// Buffers for the samples of one cycle, allocated once.
struct Received {
    verdicts: Box<[Verdict; MAX_PER_CYCLE]>,
    commands: [ArmCommandV2; MAX_PER_CYCLE],
    gripper_actions: [GripperActionV2; MAX_PER_CYCLE],
    gripper_events: [GripperEvent; MAX_PER_CYCLE],
}

struct Shell {
    core: Core,
    bus: BusPort,
    gripper: Gripper,
    ports: LoopPorts,
    checker: CheckerThread,
    received: Received,
    last_open_attempt_ns: Option<u64>,
    pending_gripper: Option<bool>,
    overruns: u64,
    reported: ArmStatusV2,
    last_status: ArmStatusV2,
    ready_logged: bool,
}

impl Shell {
    fn new(
        core: Core,
        bus: BusPort,
        gripper: Gripper,
        ports: LoopPorts,
        checker: CheckerThread,
    ) -> Self {
        let idle = Verdict::Refused {
            plan_id: 0,
            commander_id: 0,
            rejection: crate::core::Rejection {
                code: shared_types::RejectCode::None,
                text: crate::core::Text::default(),
            },
        };
        Self {
            core,
            bus,
            gripper,
            ports,
            checker,
            received: Received {
                verdicts: Box::new([idle; MAX_PER_CYCLE]),
                commands: [ArmCommandV2::default(); MAX_PER_CYCLE],
                gripper_actions: [GripperActionV2::default(); MAX_PER_CYCLE],
                gripper_events: [GripperEvent::Silent; MAX_PER_CYCLE],
            },
            last_open_attempt_ns: None,
            pending_gripper: None,
            overruns: 0,
            reported: ArmStatusV2 {
                mode: u8::MAX,
                ..ArmStatusV2::default()
            },
            last_status: ArmStatusV2::default(),
            ready_logged: false,
        }
    }

    fn run(&mut self, period_ns: u64) -> anyhow::Result<()> {
        let mut timer = PeriodicTimer::new(period_ns).context("the loop timer")?;
        // A beat every 100th cycle at 1 kHz: the heartbeat's 10 Hz from the loop itself.
        let beat_every = (HEARTBEAT_PERIOD_NS / period_ns.max(1)).max(1);
        let mut cycles: u64 = 0;
        let mut stop_deadline_ns = None;
        loop {
            if signals::stop_requested() && stop_deadline_ns.is_none() {
                // SIGTERM or SIGINT: bring a plan in progress to a smooth stop along its path
                // and exit once the arm holds, torque on and the pump as it is.
                self.core.request_stop();
                stop_deadline_ns = Some(monotonic_ns().saturating_add(STOP_TIMEOUT_NS));
                tracing::info!("stop requested: holding the arm where it comes to rest");
            }
            if let Some(deadline_ns) = stop_deadline_ns
                && (self.core.plan().is_none() || monotonic_ns() >= deadline_ns)
            {
                break;
            }
            let tick = timer.wait();
            self.overruns += tick.missed;
            self.keep_bus_open(tick.woke_ns);
            // The reply wait ends in time to publish before the next deadline.
            let latest_ns = (tick.deadline_ns + period_ns).saturating_sub(CYCLE_GUARD_NS);
            self.cycle(tick.deadline_ns, tick.woke_ns, tick.lateness_ns, latest_ns);
            if monotonic_ns() > tick.deadline_ns.saturating_add(period_ns) {
                self.overruns += 1;
            }
            cycles += 1;
            if cycles.is_multiple_of(beat_every) {
                self.ports.beat(cycles);
            }
        }
        let s = self.core_status();
        tracing::info!(
            cycles = s.cycles,
            overruns = s.overruns,
            bus_timeouts = s.bus_timeouts,
            checksum_errors = s.checksum_errors,
            rejected_plans = s.rejected_plans,
            stale_bytes = self.bus.stale_bytes(),
            "servo_loop stopping"
        );
        Ok(())
    }

    fn expected(&self, joint: Option<usize>) -> Option<Expected> {
        let id = *self.core.config().servo_ids.get(joint?)?;
        Some(Expected {
            id,
            params: READ_LEN,
        })
    }

    fn core_status(&self) -> ArmStatusV2 {
        self.last_status
    }

    fn keep_bus_open(&mut self, now_ns: u64) {
        if self.bus.is_open() {
            return;
        }
        let due = self
            .last_open_attempt_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= REOPEN_INTERVAL_NS);
        if !due {
            return;
        }
        let first = self.last_open_attempt_ns.is_none();
        self.last_open_attempt_ns = Some(now_ns);
        match self.bus.open() {
            Ok(()) => tracing::info!(port = self.bus.path(), "bus port open"),
            Err(e) if first => {
                tracing::warn!(
                    port = self.bus.path(),
                    "cannot open the bus port: {e}; retrying every 100 ms"
                );
            }
            Err(_) => {}
        }
    }

    fn cycle(&mut self, now_ns: u64, woke_ns: u64, lateness_ns: u64, latest_ns: u64) {
        let r = &mut self.received;
        let mut n_plans = 0;
        while n_plans < MAX_PER_CYCLE {
            let Some(verdict) = self.checker.try_verdict() else {
                break;
            };
            r.verdicts[n_plans] = verdict;
            n_plans += 1;
        }
        let n_commands = self.ports.take_commands(&mut r.commands);
        let n_actions = self.ports.take_gripper_actions(&mut r.gripper_actions);
        let mut n_events = 0;
        while n_events < MAX_PER_CYCLE {
            let Some(event) = self.gripper.try_event() else {
                break;
            };
            r.gripper_events[n_events] = event;
            n_events += 1;
        }
        let bus = if self.bus.is_open() {
            BusRx::Up(self.bus.reply())
        } else {
            BusRx::Down
        };
        let inputs = Inputs {
            bus,
            trajectories: &[],
            verdicts: &r.verdicts[..n_plans],
            commands: &r.commands[..n_commands],
            gripper_actions: &r.gripper_actions[..n_actions],
            gripper_events: &r.gripper_events[..n_events],
            wake_lateness_ns: lateness_ns,
            overruns: core::mem::take(&mut self.overruns),
        };
        let out = *self.core.step(now_ns, &inputs);
        if self.bus.is_open()
            && let Err(lost) = self.bus.exchange(
                out.bus_tx.as_bytes(),
                self.expected(out.read_joint),
                latest_ns,
            )
        {
            tracing::warn!(
                port = self.bus.path(),
                "{lost}: stopped commanding; reopening every 100 ms"
            );
            self.last_open_attempt_ns = Some(monotonic_ns());
        }
        if let Some(on) = out.gripper_request.or(self.pending_gripper) {
            self.pending_gripper = (!self.gripper.request(on)).then_some(on);
        }
        self.last_status = out.status;
        let mut state = out.state;
        state.cycle_duration_ns = monotonic_ns().saturating_sub(woke_ns);
        self.ports.publish_state(&state);
        if out.publish_status {
            self.ports.publish_status(&out.status);
            self.log_changes(&out.status);
        }
    }

    /// Logs what changed since the last status: mode, faults, plans. Runs at ~10 Hz and only
    /// writes a line when something changed.
    fn log_changes(&mut self, status: &ArmStatusV2) {
        let before = self.reported;
        self.reported = *status;
        if status.mode != before.mode || status.faults != before.faults {
            let mode = status.mode().map_or("invalid", |m| m.name());
            let names: Vec<&str> = faults::names(status.faults).collect();
            if status.faults == 0 {
                tracing::info!(mode, "mode {mode}, no faults");
            } else {
                tracing::warn!(mode, faults = ?names, "mode {mode}, faults {names:?}");
            }
        }
        if status.mode == ArmMode::Holding.code() && !self.ready_logged {
            self.ready_logged = true;
            tracing::info!("ready: every servo read, holding position");
        }
        if status.rejected_plans != before.rejected_plans {
            tracing::warn!(
                plan_id = status.last_reject_plan_id,
                code = status.last_reject_code().map_or("invalid", |c| c.name()),
                "plan refused: {}",
                status.last_reject_text().unwrap_or("")
            );
        }
        if status.rejected_commands != before.rejected_commands {
            tracing::warn!(
                "command refused: {}",
                status.last_command_reject_text().unwrap_or("")
            );
        }
        if status.lease_holder_id != before.lease_holder_id {
            if status.lease_holder_id == 0 {
                tracing::info!("lease: nobody holds the arm");
            } else {
                tracing::info!(
                    holder = status.lease_holder_name().unwrap_or("?"),
                    id = format_args!("{:#x}", status.lease_holder_id),
                    "lease: the arm is held by {}",
                    status.lease_holder_name().unwrap_or("?")
                );
            }
        }
        if status.accepted_plans != before.accepted_plans {
            tracing::info!(plan_id = status.active_plan_id, "plan accepted");
        }
    }
}
