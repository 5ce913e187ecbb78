//! The process shell around the cores: pseudo-terminals, the run directory's files, signals, the
//! bus, Arduino, world and camera threads.
//!
//! Signals: signal-hook owns SIGINT, SIGTERM (a shutdown flag every thread polls), SIGUSR1
//! (the bus outage flag) and SIGUSR2 (the Arduino stall flag) from the first line of [`run`]. The camera's iceoryx2 node is created with
//! `SignalHandlingMode::Disabled`, so iceoryx2 never installs its own handler over them; every
//! port and the node are dropped on the way out, which removes the services' shared memory.

mod arduino_thread;
mod bus_thread;
mod camera_setup;
mod camera_thread;
mod pty;
mod time;
mod world_setup;
mod world_thread;

pub use bus_thread::bus_realtime;
pub use camera_setup::{CameraSetup, WorldFeed, prepare as prepare_camera};
pub use camera_thread::{SUMMARY_NS, camera_core};
pub use pty::{OpenWatch, Pty, Readiness, point_symlink};
pub use time::monotonic_ns;
pub use world_setup::{WorldSetup, prepare as prepare_world};
pub use world_thread::{MAX_LAG_NS, MAX_STEPS_PER_TICK, TruthReaders};

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::Duration;

use anyhow::Context as _;
use kinematics::{JOINTS, Joints};
use rt_config::{CellConfig, PortsFile};

use crate::arduino::VirtualArduino;
use crate::bus::{FaultConfig, VirtualBus};
use crate::cli::Args;
use crate::guide::Guide;
use crate::physics::report::{EVENTS_FILE, SUMMARY_FILE};
use crate::setup::{SimOptions, bus_setup};
use arduino_thread::ArduinoThread;
use bus_thread::BusThread;
use camera_thread::CameraThread;
use shared_types::services::ServiceNames;
use world_thread::WorldThread;

/// How long the camera thread may take to open its services before the start fails.
const CAMERA_START_TIMEOUT: Duration = Duration::from_secs(30);

/// The symlink of the servo bus inside the run directory.
pub const SERVO_BUS_LINK: &str = "servo_bus.tty";
/// The symlink of the gripper port inside the run directory.
pub const GRIPPER_LINK: &str = "gripper.tty";

/// What the threads publish for the world, the renderer and the tests.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CellSnapshot {
    /// When the joints were at these angles, CLOCK_MONOTONIC ns.
    pub stamp_ns: u64,
    /// Joint angles, motor frame, rad.
    pub joint_rad: Joints,
    /// Shaft angles, servo frame, rad.
    pub servo_rad: Joints,
    /// Torque enable of each servo.
    pub torque_enabled: [bool; JOINTS],
    /// The vacuum pump runs.
    pub pump_on: bool,
    /// The cup holds a block (pump on, or within the release delay), when the Arduino thread
    /// last looked (it wakes at least every 2 ms).
    pub cup_holds: bool,
    /// When the cup lets go after the pump stopped, ns (`VirtualArduino::cup_release_ns`):
    /// with `pump_on` it gives the cup's state at any moment ([`CellSnapshot::cup_holds_at`]).
    pub cup_release_ns: Option<u64>,
    /// When the pump last stopped, ns (`VirtualArduino::pump_off_since_ns`): with `pump_on` it
    /// gives the pump's state at any moment ([`CellSnapshot::pump_on_at`]).
    pub pump_off_ns: Option<u64>,
    /// The guide hand is moving the limp arm.
    pub hand_active: bool,
    /// The block the cup holds, as a load on the joints: kg and its centre's distance past the
    /// cup face, mm (the world thread's field; `WorldDriver::payload`).
    pub payload: Option<(f64, f64)>,
    /// The face the arm's end bears on (the world thread's field; `WorldDriver::support`).
    pub support: Option<world::Support>,
}

impl CellSnapshot {
    /// Whether the cup holds suction at `t_ns`: the pump runs, or it stopped less than the
    /// release delay before `t_ns` (the world asks for its own time, a millisecond or two behind
    /// the snapshot).
    pub fn cup_holds_at(&self, t_ns: u64) -> bool {
        self.pump_on || self.cup_release_ns.is_some_and(|r| t_ns < r)
    }

    /// Whether the pump ran at `t_ns`: it runs, or it stopped after `t_ns` (the world asks for
    /// its own time, a millisecond or two behind the snapshot).
    pub fn pump_on_at(&self, t_ns: u64) -> bool {
        self.pump_on || self.pump_off_ns.is_some_and(|off| t_ns < off)
    }
}

/// The snapshot shared between the threads.
pub type Shared = Arc<Mutex<CellSnapshot>>;

/// How the process ended badly.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad configuration, flags or guide file: exit status 1.
    #[error("{0:#}")]
    Input(anyhow::Error),
    /// Something failed while running: exit status 2.
    #[error("{0:#}")]
    Runtime(anyhow::Error),
}

impl RunError {
    /// The exit status.
    pub fn exit_code(&self) -> i32 {
        match self {
            RunError::Input(_) => 1,
            RunError::Runtime(_) => 2,
        }
    }
}

/// Removes the files it names when dropped: the run directory is left clean however the process
/// stops (short of SIGKILL).
#[derive(Debug)]
struct RunFiles(Vec<PathBuf>);

impl Drop for RunFiles {
    fn drop(&mut self) {
        for p in &self.0 {
            if let Err(e) = std::fs::remove_file(p)
                && e.kind() != std::io::ErrorKind::NotFound
            {
                tracing::warn!("cannot remove {}: {e}", p.display());
            }
        }
    }
}

/// Builds the options of the cores from the flags.
fn options(args: &Args, cell: &CellConfig) -> Result<SimOptions, RunError> {
    let faults = FaultConfig {
        corrupt: args.status_corrupt,
        drop: args.status_drop,
        delay: args.status_delay,
        delay_ns: args.status_delay_us.saturating_mul(1_000),
        seed: args.seed,
    };
    faults.validate().map_err(|e| RunError::Input(e.into()))?;
    let guide = match &args.guide {
        Some(path) => {
            Some(Guide::load(path, cell.joints()).map_err(|e| RunError::Input(e.into()))?)
        }
        None => None,
    };
    Ok(SimOptions {
        start_joint_deg: args.start_deg.unwrap_or([0.0; JOINTS]),
        return_delay_us: args.return_delay_us,
        faults,
        guide,
    })
}

/// The flags the signal handlers set.
struct Signals {
    /// SIGINT or SIGTERM.
    shutdown: Arc<AtomicBool>,
    /// SIGUSR1: cut the bus.
    outage: Arc<AtomicBool>,
    /// SIGUSR2: stall the Arduino's sketch.
    hang: Arc<AtomicBool>,
}

/// Installs the handlers (signal-hook flags; iceoryx2's own handler is never installed).
fn install_signals() -> anyhow::Result<Signals> {
    let signals = Signals {
        shutdown: Arc::new(AtomicBool::new(false)),
        outage: Arc::new(AtomicBool::new(false)),
        hang: Arc::new(AtomicBool::new(false)),
    };
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&signals.shutdown))
            .context("installing the signal handlers")?;
    }
    signal_hook::flag::register(signal_hook::consts::SIGUSR1, Arc::clone(&signals.outage))
        .context("installing the SIGUSR1 handler")?;
    signal_hook::flag::register(signal_hook::consts::SIGUSR2, Arc::clone(&signals.hang))
        .context("installing the SIGUSR2 handler")?;
    Ok(signals)
}

/// The run directory's files and the ports they name.
struct RunDir {
    /// Removes ports.toml and the symlinks on drop.
    files: RunFiles,
    /// The run directory, canonical.
    dir: PathBuf,
    bus_link: PathBuf,
    gripper_link: PathBuf,
    ports_path: PathBuf,
    bus_pty: Pty,
    gripper_pty: Pty,
    gripper_watch: OpenWatch,
}

/// Opens both ptys, links them from the run directory and writes ports.toml (last).
fn open_run_dir(run_dir: &Path) -> anyhow::Result<RunDir> {
    std::fs::create_dir_all(run_dir)
        .with_context(|| format!("creating the run directory {}", run_dir.display()))?;
    let dir = run_dir
        .canonicalize()
        .with_context(|| format!("resolving {}", run_dir.display()))?;
    let bus_link = dir.join(SERVO_BUS_LINK);
    let gripper_link = dir.join(GRIPPER_LINK);
    let ports_path = dir.join(PortsFile::FILE_NAME);
    let files = RunFiles(vec![
        ports_path.clone(),
        bus_link.clone(),
        gripper_link.clone(),
    ]);
    let bus_pty = Pty::open().context("opening the servo bus pseudo-terminal")?;
    let gripper_pty = Pty::open().context("opening the gripper pseudo-terminal")?;
    // A USB serial port starts with HUPCL set (a pty without): as on the real port, a driver
    // that does not clear it resets the Arduino on every open.
    gripper_pty
        .set_hupcl(true)
        .context("setting HUPCL on the gripper pseudo-terminal")?;
    link(&bus_link, bus_pty.slave_path())?;
    link(&gripper_link, gripper_pty.slave_path())?;
    // Watch for opens before ports.toml names the port: a driver may open it at once.
    let gripper_watch = OpenWatch::new(gripper_pty.slave_path())
        .with_context(|| format!("watching {} for opens", gripper_pty.slave_path().display()))?;
    let ports = PortsFile {
        servo_bus: bus_link.display().to_string(),
        gripper: gripper_link.display().to_string(),
    };
    ports.store(&ports_path)?;
    Ok(RunDir {
        files,
        dir,
        bus_link,
        gripper_link,
        ports_path,
        bus_pty,
        gripper_pty,
        gripper_watch,
    })
}

/// A running thread of the cell.
type Worker = (&'static str, std::thread::JoinHandle<anyhow::Result<()>>);

/// Waits for a signal or a thread's end, then stops and joins every thread; the first failure.
fn supervise(workers: Vec<Worker>, shutdown: &AtomicBool) -> Option<anyhow::Error> {
    while !shutdown.load(Ordering::Relaxed) {
        if workers.iter().any(|(_, h)| h.is_finished()) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    shutdown.store(true, Ordering::Relaxed);
    let mut failure = None;
    for (name, handle) in workers {
        match handle.join() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                tracing::error!("{name} thread failed: {e:#}");
                failure.get_or_insert(e);
            }
            Err(_) => {
                failure.get_or_insert(anyhow::anyhow!("the {name} thread panicked"));
            }
        }
    }
    failure
}

/// Runs the virtual cell until SIGINT or SIGTERM.
pub fn run(args: &Args) -> Result<(), RunError> {
    let runtime = |e: anyhow::Error| RunError::Runtime(e);
    // First, so that a signal during the start-up (building the renderer takes a while) stops
    // the process cleanly rather than killing it.
    let Signals {
        shutdown,
        outage,
        hang,
    } = install_signals().map_err(runtime)?;
    let Inputs {
        cell,
        setup,
        names,
        world,
        feed,
        camera,
    } = inputs(args)?;
    if let (Some(path), Some(c)) = (&args.write_truth, &camera) {
        std::fs::write(path, &c.truth_text)
            .with_context(|| format!("writing the truth to {}", path.display()))
            .map_err(runtime)?;
    }
    if shutdown.load(Ordering::Relaxed) {
        tracing::info!("stopped by a signal during start-up");
        return Ok(());
    }
    let dir = open_run_dir(&args.run_dir).map_err(runtime)?;

    let now = monotonic_ns();
    let bus = VirtualBus::new(setup, now);
    let shared: Shared = Arc::new(Mutex::new(CellSnapshot {
        stamp_ns: now,
        joint_rad: bus.joint_positions_rad(),
        servo_rad: bus.servo_positions_rad(),
        torque_enabled: bus.torque_enabled(),
        ..CellSnapshot::default()
    }));
    let bus_rt = bus_realtime(
        cell.realtime().core,
        args.bus_priority,
        cell.realtime().period_us,
    );
    let side_core = camera_core(
        &rt_config::realtime::allowed_cores(),
        bus_rt.as_ref().map(|r| r.core),
        cell.realtime().core,
    );
    let readers: TruthReaders = Arc::new(Mutex::new(Vec::new()));
    let mut workers: Vec<Worker> = Vec::with_capacity(4);
    // The camera first: its services are open before `ready:`, and a failure to open them
    // stops the start before the bus and the Arduino run.
    let camera_on = camera.is_some();
    if let Some(c) = camera {
        let handle = start_camera(
            c, &names, side_core, args.seed, &shutdown, &shared, &readers,
        )
        .map_err(runtime)?;
        workers.push(("camera", handle));
    }
    let world_on = world.is_some();
    if let (Some(w), Some(feed)) = (world, feed) {
        let thread = world_thread(w, feed, &dir.dir, side_core, &shutdown, &shared, &readers)
            .map_err(runtime)?;
        workers.push((
            "world",
            spawn("vc-world", move || thread.run()).map_err(runtime)?,
        ));
    }
    let bus = BusThread {
        names: names.clone(),
        bus,
        pty: Some(dir.bus_pty),
        link: dir.bus_link.clone(),
        outage_ns: args.outage_ms.saturating_mul(1_000_000),
        outage_at_ns: args
            .outage_at_ms
            .map(|ms| now + ms.saturating_mul(1_000_000)),
        outage_request: Arc::clone(&outage),
        shutdown: Arc::clone(&shutdown),
        shared: Arc::clone(&shared),
        realtime: bus_rt,
    };
    let arduino = ArduinoThread {
        arduino: VirtualArduino::new(args.arduino_boot_ms, cell.gripper().release_delay_ms),
        pty: dir.gripper_pty,
        watch: dir.gripper_watch,
        hang_request: hang,
        hang_ns: args.gripper_hang_ms.saturating_mul(1_000_000),
        shutdown: Arc::clone(&shutdown),
        shared: Arc::clone(&shared),
    };
    workers.push(("bus", spawn("vc-bus", move || bus.run()).map_err(runtime)?));
    workers.push((
        "arduino",
        spawn("vc-arduino", move || arduino.run()).map_err(runtime)?,
    ));
    tracing::info!(
        servo_bus = %dir.bus_link.display(),
        gripper = %dir.gripper_link.display(),
        ports = %dir.ports_path.display(),
        namespace = %args.namespace,
        "ready: {}",
        ready_text(&cell, &names, world_on, camera_on)
    );
    let failure = supervise(workers, &shutdown);
    drop(dir.files);
    tracing::info!(
        "stopped; removed {} and the port symlinks",
        dir.ports_path.display()
    );
    match failure {
        Some(e) => Err(RunError::Runtime(e)),
        None => Ok(()),
    }
}

/// Everything the flags and the cell file make, before anything is opened.
struct Inputs {
    cell: CellConfig,
    setup: crate::bus::BusSetup,
    names: ServiceNames,
    world: Option<WorldSetup>,
    feed: Option<WorldFeed>,
    camera: Option<CameraSetup>,
}

/// Loads and checks every input (exit 1 on a bad one): the cell, the bus, the world, the camera.
fn inputs(args: &Args) -> Result<Inputs, RunError> {
    let cell = CellConfig::load(&args.config).map_err(|e| RunError::Input(e.into()))?;
    let options = options(args, &cell)?;
    let mut setup = bus_setup(&cell, &options).map_err(|e| RunError::Input(e.into()))?;
    // The servos carry the true arm's links, not the table's.
    let arm = args
        .true_arm(&cell)
        .map_err(|e| RunError::Input(anyhow::anyhow!(e)))?;
    setup.arm = Some(kinematics::dynamics::ArmInertia::rexarm(arm));
    let names = ServiceNames::new(&args.namespace).map_err(|e| RunError::Input(e.into()))?;
    let world = prepare_world(args, &cell)?;
    let feed = world.as_ref().map(world_feed);
    let camera = prepare_camera(args, &cell, feed.as_ref())?;
    Ok(Inputs {
        cell,
        setup,
        names,
        world,
        feed,
        camera,
    })
}

/// The camera's view of the world: the settled world as of now, until the world thread steps.
fn world_feed(setup: &WorldSetup) -> WorldFeed {
    let mut view = setup.view.clone();
    view.time_ns = monotonic_ns();
    WorldFeed {
        name: setup.name.clone(),
        view: Arc::new(Mutex::new(view)),
    }
}

/// What the `ready:` line says is running.
fn ready_text(cell: &CellConfig, names: &ServiceNames, world_on: bool, camera_on: bool) -> String {
    let mut text = format!(
        "virtual cell: six servos at {} bps and the Arduino on pseudo-terminals",
        cell.bus().baud
    );
    if world_on {
        text.push_str(", the world stepping at 1 kHz");
    }
    if camera_on {
        text.push_str(&format!(
            ", the Kinect on {} at {} Hz",
            names.sim_kinect(),
            cell.camera().rate_hz
        ));
    }
    text
}

/// Spawns the camera thread and waits until its services are open (or it failed, or a signal
/// came).
fn start_camera(
    setup: CameraSetup,
    names: &ServiceNames,
    pin_core: Option<usize>,
    seed: u64,
    shutdown: &Arc<AtomicBool>,
    shared: &Shared,
    readers: &TruthReaders,
) -> anyhow::Result<std::thread::JoinHandle<anyhow::Result<()>>> {
    let (ready_tx, ready_rx) = mpsc::channel();
    let thread = CameraThread {
        renderer: setup.renderer,
        core: setup.core,
        names: names.clone(),
        period_ns: setup.period_ns,
        noise_seed: seed,
        pin_core,
        shutdown: Arc::clone(shutdown),
        shared: Arc::clone(shared),
        readers: Arc::clone(readers),
        ready: ready_tx,
    };
    let handle = spawn("vc-camera", move || thread.run())?;
    let start = std::time::Instant::now();
    loop {
        match ready_rx.recv_timeout(Duration::from_millis(20)) {
            Ok(Ok(())) => return Ok(handle),
            Ok(Err(e)) => {
                let _ = handle.join();
                anyhow::bail!("the camera could not start: {e}");
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                let outcome = handle.join();
                anyhow::bail!("the camera thread ended while starting: {outcome:?}");
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if shutdown.load(Ordering::Relaxed) {
                    // Stopping anyway; the thread sees the flag and ends.
                    return Ok(handle);
                }
                if start.elapsed() > CAMERA_START_TIMEOUT {
                    shutdown.store(true, Ordering::Relaxed);
                    let _ = handle.join();
                    anyhow::bail!(
                        "the camera did not open its services within {CAMERA_START_TIMEOUT:?}"
                    );
                }
            }
        }
    }
}

/// The world thread of `setup`, its event log created (truncated) in the run directory.
fn world_thread(
    setup: WorldSetup,
    feed: WorldFeed,
    run_dir: &Path,
    pin_core: Option<usize>,
    shutdown: &Arc<AtomicBool>,
    shared: &Shared,
    readers: &TruthReaders,
) -> anyhow::Result<WorldThread> {
    let events_path = run_dir.join(EVENTS_FILE);
    let events = std::fs::File::create(&events_path)
        .with_context(|| format!("creating {}", events_path.display()))?;
    Ok(WorldThread {
        driver: setup.driver,
        scene_name: setup.name,
        view: feed.view,
        shared: Arc::clone(shared),
        shutdown: Arc::clone(shutdown),
        pin_core,
        events: std::io::BufWriter::new(events),
        summary_path: run_dir.join(SUMMARY_FILE),
        stack_xy_mm: setup.stack_xy_mm,
        readers: Arc::clone(readers),
    })
}

fn link(link: &Path, target: &Path) -> anyhow::Result<()> {
    point_symlink(link, target)
        .with_context(|| format!("linking {} to {}", link.display(), target.display()))
}

fn spawn(
    name: &str,
    f: impl FnOnce() -> anyhow::Result<()> + Send + 'static,
) -> anyhow::Result<std::thread::JoinHandle<anyhow::Result<()>>> {
    std::thread::Builder::new()
        .name(name.to_string())
        .spawn(f)
        .with_context(|| format!("spawning the {name} thread"))
}
