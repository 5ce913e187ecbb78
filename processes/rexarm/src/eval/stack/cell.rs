//! The hardware half and the world of the lockstep cell: the servo loop's pure core, the
//! virtual servo bus, the gripper driver and the virtual Arduino, and the rigid-body world on
//! its driver, all on one virtual clock stepped at the servo period (1 ms).
//!
//! Each [`LockstepCell::tick`] does what one cycle of the process set does, in its order:
//!
//! 1. `servo_loop`'s core steps with the reply bytes of the last window, the plans received
//!    since, and the gripper driver's events (as `servo_loop`'s shell hands them in);
//! 2. its bytes go on the virtual bus ([`VirtualBus::receive`]); the replies due within the
//!    shell's reply window (`[bus] status_timeout_us` after the READ is on the wire, never past
//!    the next cycle's guard, ending early once the awaited status is complete:
//!    `servo_loop::bus_port`) are the next step's reply bytes; later ones are stale and dropped;
//! 3. the gripper request goes to the driver ([`GripperLink`]), which talks to the Arduino;
//! 4. the world driver observes the cell's snapshot (servo joints, pump, release time) and takes
//!    its 1 ms steps up to it (`virtual_cell::physics::WorldDriver`, as the world thread does).

use kinematics::JOINTS;
use rt_config::CellConfig;
use servo_loop::bus_port::Expected;
use servo_loop::core::{
    BusRx, Core, CoreConfig, CoreOptions, GripperEvent, Inputs as CoreInputs, READ_LEN,
};
use shared_types::{ArmCommandV2, ArmStateV1, ArmStatusV2, TrajectoryV2};
use virtual_cell::CellSnapshot;
use virtual_cell::arduino::VirtualArduino;
use virtual_cell::bus::{FaultConfig, Reply, VirtualBus};
use virtual_cell::physics::{TimedEvent, WorldDriver};
use virtual_cell::setup::{SimOptions, bus_setup};
use world::{Scene, World, WorldConfig};

use super::gripper::GripperLink;
use crate::eval::EvalError;

/// Bytes of the READ instruction at the end of every cycle's write (`servo_loop::bus_port`).
const READ_PACKET_LEN: usize = 8;
/// Time the servo loop's shell keeps free at the end of a cycle (`servo_loop::shell`), ns.
const CYCLE_GUARD_NS: u64 = 100_000;
/// The virtual cell's default Arduino boot time (`virtual_cell --arduino-boot-ms`), ms.
pub const ARDUINO_BOOT_MS: u32 = 1_500;
/// The servos' factory return delay at power-on (`virtual_cell --return-delay-us`), us.
const FACTORY_RETURN_DELAY_US: u32 = 500;
/// How long the blocks may take to come to rest before the run starts (`virtual_cell`), s.
const SETTLE_S: f64 = 3.0;

/// Counters of one run of the cell.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CellCounters {
    /// Servo cycles stepped.
    pub cycles: u64,
    /// Plans handed to the servo core.
    pub plans_sent: u64,
    /// Reply bytes that came after their window (dropped as stale).
    pub stale_replies: u64,
}

/// The cell: servo core, bus, gripper, world.
#[derive(Debug)]
pub struct LockstepCell {
    period_ns: u64,
    baud: u32,
    status_timeout_ns: u64,
    servo_ids: [u8; JOINTS],
    core: Core,
    bus: VirtualBus,
    replies: Vec<Reply>,
    rx: Vec<u8>,
    gripper: GripperLink,
    gripper_events: Vec<GripperEvent>,
    pending_gripper: Option<bool>,
    world: WorldDriver,
    world_events: Vec<TimedEvent>,
    trajectories: Vec<TrajectoryV2>,
    commands: Vec<ArmCommandV2>,
    state: ArmStateV1,
    status: Option<ArmStatusV2>,
    snapshot: CellSnapshot,
    counters: CellCounters,
}

impl LockstepCell {
    /// The cell of `cell` with `scene` settled on the board and every part started at `t0_ns`:
    /// the arm at the virtual cell's default start (every joint at 0, servos at power-on with
    /// the factory return delay), the gripper port opened (the board boots).
    /// `true_arm` is the arm as it is (the hidden one): the world's and the servos' load;
    /// `model_arm` the one the servo loop checks plans on (the planner's, `--arm-calib`).
    pub fn new(
        cell: &CellConfig,
        scene: &Scene,
        t0_ns: u64,
        (true_arm, model_arm): (&kinematics::Arm, &kinematics::Arm),
    ) -> Result<Self, EvalError> {
        let options = SimOptions {
            start_joint_deg: [0.0; JOINTS],
            return_delay_us: FACTORY_RETURN_DELAY_US,
            faults: FaultConfig::default(),
            guide: None,
        };
        let mut setup = bus_setup(cell, &options).map_err(|e| EvalError::Cell(e.to_string()))?;
        setup.arm = Some(kinematics::dynamics::ArmInertia::rexarm(true_arm.clone()));
        let bus = VirtualBus::new(setup, t0_ns);
        let mut core_cfg = CoreConfig::from_cell(cell, &CoreOptions::default())
            .map_err(|e| EvalError::Cell(e.to_string()))?;
        core_cfg.limits.arm = model_arm.clone();
        let servo_ids = core_cfg.servo_ids;
        let core = Core::new(core_cfg).map_err(|e| EvalError::Cell(e.to_string()))?;
        let mut wcfg = WorldConfig::from_cell(cell)?;
        wcfg.arm = true_arm.clone();
        wcfg.start_joints_rad = bus.joint_positions_rad();
        let mut world = World::new(&wcfg, scene)?;
        world.settle(SETTLE_S)?;
        let arduino = VirtualArduino::new(ARDUINO_BOOT_MS, cell.gripper().release_delay_ms);
        let gripper = GripperLink::open(arduino, cell.gripper(), t0_ns);
        let snapshot = CellSnapshot {
            stamp_ns: t0_ns,
            joint_rad: bus.joint_positions_rad(),
            servo_rad: bus.servo_positions_rad(),
            torque_enabled: bus.torque_enabled(),
            ..CellSnapshot::default()
        };
        let mut driver = WorldDriver::new(world);
        driver.observe(&snapshot);
        Ok(Self {
            period_ns: cell.realtime().period_ns(),
            baud: cell.bus().baud,
            status_timeout_ns: u64::from(cell.bus().status_timeout_us) * 1_000,
            servo_ids,
            core,
            bus,
            replies: Vec::with_capacity(16),
            rx: Vec::with_capacity(64),
            gripper,
            gripper_events: Vec::with_capacity(8),
            pending_gripper: None,
            world: driver,
            world_events: Vec::with_capacity(16),
            trajectories: Vec::with_capacity(4),
            commands: Vec::with_capacity(4),
            state: ArmStateV1::default(),
            status: None,
            snapshot,
            counters: CellCounters::default(),
        })
    }

    /// Overload alarms the virtual servos tripped.
    pub fn overloads(&self) -> u32 {
        self.bus.overload_trips()
    }

    /// The servo period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Hands a plan to the servo loop (it takes it at its next cycle, as from `arm/trajectory`).
    pub fn send_plan(&mut self, plan: TrajectoryV2) {
        self.counters.plans_sent += 1;
        self.trajectories.push(plan);
    }

    /// Hands a command to the servo loop (taken at its next cycle, as from `arm/command`).
    pub fn send_command(&mut self, command: ArmCommandV2) {
        self.commands.push(command);
    }

    /// One servo cycle at `now_ns` (see the [module docs](self)).
    pub fn tick(&mut self, now_ns: u64) -> Result<(), EvalError> {
        let inputs = CoreInputs {
            bus: BusRx::Up(&self.rx),
            trajectories: &self.trajectories,
            verdicts: &[],
            commands: &self.commands,
            gripper_actions: &[],
            gripper_events: &self.gripper_events,
            wake_lateness_ns: 0,
            overruns: 0,
        };
        let out = *self.core.step(now_ns, &inputs);
        self.trajectories.clear();
        self.commands.clear();
        self.counters.cycles += 1;
        self.exchange(now_ns, out.bus_tx.as_bytes(), out.read_joint);
        if let Some(on) = out.gripper_request.or(self.pending_gripper) {
            self.pending_gripper = (!self.gripper.request(on)).then_some(on);
        }
        self.gripper.advance(now_ns);
        self.gripper.take_events(&mut self.gripper_events);
        self.state = out.state;
        if out.publish_status {
            self.status = Some(out.status);
        }
        self.bus.advance(now_ns);
        let arduino = self.gripper.arduino();
        self.snapshot = CellSnapshot {
            stamp_ns: now_ns,
            joint_rad: self.bus.joint_positions_rad(),
            servo_rad: self.bus.servo_positions_rad(),
            torque_enabled: self.bus.torque_enabled(),
            pump_on: arduino.pump_on(),
            cup_holds: arduino.cup_holds(now_ns),
            cup_release_ns: arduino.cup_release_ns(),
            pump_off_ns: arduino.pump_off_since_ns(),
            hand_active: false,
            payload: self.world.payload(),
            support: self.world.support(),
        };
        self.world.observe(&self.snapshot);
        while self.world.step(&mut self.world_events)? {}
        // The block the cup holds loads the joints from the next step (as in the process set,
        // where the world thread hands it to the bus thread).
        self.bus.set_payload(self.world.payload());
        self.bus.set_support(self.world.support());
        Ok(())
    }

    /// The servo loop shell's exchange: write, then collect the replies due within the window.
    fn exchange(&mut self, now_ns: u64, tx: &[u8], read_joint: Option<usize>) {
        self.rx.clear();
        self.replies.clear();
        if tx.is_empty() {
            return;
        }
        self.bus.receive(now_ns, tx, &mut self.replies);
        let expected = read_joint
            .and_then(|j| self.servo_ids.get(j))
            .map(|&id| Expected {
                id,
                params: READ_LEN,
            });
        let Some(expected) = expected else {
            self.counters.stale_replies += self.replies.len() as u64;
            return;
        };
        let ahead = tx.len().saturating_sub(READ_PACKET_LEN);
        let latest_ns = (now_ns + self.period_ns).saturating_sub(CYCLE_GUARD_NS);
        let deadline_ns =
            (now_ns + dynamixel::model::wire_time_ns(ahead, self.baud) + self.status_timeout_ns)
                .min(latest_ns);
        let mut taken = 0;
        for reply in &self.replies {
            if reply.due_ns > deadline_ns || expected.is_in(&self.rx) {
                break;
            }
            self.rx.extend_from_slice(reply.as_bytes());
            taken += 1;
        }
        self.counters.stale_replies += (self.replies.len() - taken) as u64;
    }

    /// The newest `arm/state` (every cycle).
    pub fn state(&self) -> &ArmStateV1 {
        &self.state
    }

    /// The newest `arm/status` published (at ~10 Hz and on change).
    pub fn status(&self) -> Option<&ArmStatusV2> {
        self.status.as_ref()
    }

    /// The cell's snapshot of the last cycle (true joints, pump, cup).
    pub fn snapshot(&self) -> &CellSnapshot {
        &self.snapshot
    }

    /// The world on its driver.
    pub fn world(&self) -> &WorldDriver {
        &self.world
    }

    /// The world events so far, with the cycle time of the step they happened in.
    pub fn world_events(&self) -> &[TimedEvent] {
        &self.world_events
    }

    /// The servo core (its status counts the plans it accepted and refused).
    pub fn core(&self) -> &Core {
        &self.core
    }

    /// Counters.
    pub fn counters(&self) -> CellCounters {
        self.counters
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::ArmMode;
    use trajectory::{Knot, Plan, TimeScaling};
    use world::SceneOptions;

    fn cell() -> CellConfig {
        CellConfig::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/cell.toml"
        ))
        .unwrap()
    }

    #[test]
    fn the_servo_core_drives_the_virtual_bus_gripper_and_world() {
        let cell = cell();
        let wcfg = WorldConfig::from_cell(&cell).unwrap();
        let scene = Scene::random(5, &SceneOptions::default(), &wcfg).unwrap();
        let t0 = 1_000_000_000;
        let mut c = LockstepCell::new(&cell, &scene, t0, (cell.arm(), cell.arm())).unwrap();
        let mut t = t0;
        let run = |c: &mut LockstepCell, t: &mut u64, ms: u64| {
            for _ in 0..ms {
                *t += c.period_ns();
                c.tick(*t).unwrap();
            }
        };
        // Every servo read over the bus (one per cycle, round robin), then holding.
        run(&mut c, &mut t, 20);
        assert_eq!(c.state().mode(), Ok(ArmMode::Holding));
        assert!(c.state().position_rad.iter().all(|q| q.abs() < 0.01));
        assert_eq!(c.counters().stale_replies, 0);
        // The Arduino boots 1.5 s after the driver opened its port, then confirms "off".
        assert_eq!(c.state().pump_confirmed(), Ok(None));
        run(&mut c, &mut t, 1_600);
        assert_eq!(c.state().pump_confirmed(), Ok(Some(false)));
        // A plan: base to 0.3 rad in 1 s with the pump on for the last half.
        let q0 = c.state().position_rad;
        let mut q1 = q0;
        q1[0] += 0.3;
        let knots = [
            Knot {
                t_s: 0.0,
                q_rad: q0,
                pump_on: false,
                ramp_s: 0.0,
            },
            Knot {
                t_s: 0.5,
                q_rad: [(q0[0] + q1[0]) / 2.0, q0[1], q0[2], q0[3], q0[4], q0[5]],
                pump_on: true,
                ramp_s: 0.0,
            },
            Knot {
                t_s: 1.0,
                q_rad: q1,
                pump_on: true,
                ramp_s: 0.0,
            },
        ];
        let plan = Plan::from_knots(&knots, TimeScaling::Cubic).unwrap();
        let mut commander = shared_types::Commander::new(3, "test", 5_000);
        c.send_command(commander.claim_due(t).unwrap());
        run(&mut c, &mut t, 1);
        let mut wire = TrajectoryV2::default();
        wire.write_plan(1, t, (commander.id(), 7), &plan).unwrap();
        c.send_plan(wire);
        run(&mut c, &mut t, 2);
        assert_eq!(c.state().plan_id, 7, "the servo core took the plan");
        assert_eq!(c.state().mode(), Ok(ArmMode::Following));
        run(&mut c, &mut t, 1_500);
        assert_eq!(c.status().unwrap().accepted_plans, 1);
        assert_eq!(c.state().mode(), Ok(ArmMode::Holding));
        // The true servo, the reading and the world's arm all went there; the pump is on.
        assert!(
            (c.snapshot().joint_rad[0] - q1[0]).abs() < 0.01,
            "{:?}",
            c.snapshot()
        );
        assert!((c.state().position_rad[0] - q1[0]).abs() < 0.01);
        assert!((c.world().world().joints_rad()[0] - q1[0]).abs() < 0.01);
        assert!(c.snapshot().pump_on && c.snapshot().cup_holds);
        assert_eq!(c.state().pump_confirmed(), Ok(Some(true)));
        assert_eq!(c.counters().plans_sent, 1);
    }
}
