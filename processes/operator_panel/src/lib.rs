//! operator_panel: the cell's web page, served from the cell.
//!
//! It reads the cell's services over iceoryx2 (`arm/state`, `arm/status`, `task/status`,
//! `vision/blocks`, `camera/frame`) and sends the operator's commands through the servo loop's
//! own services (`arm/command`; `arm/trajectory` and `gripper/action` while motion is enabled,
//! under the lease); it never touches the bus.
//!
//! - [`core`]: the pure part (token check, command validation, jog plans, telemetry shaping,
//!   images), unit-tested on an injected clock.
//! - [`bridge`]: the one thread that owns the iceoryx2 ports; [`encoder`]: JPEG off that
//!   thread; [`server`]: axum on a current-thread tokio runtime.
#![warn(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod bridge;
mod cli;
pub mod core;
pub mod encoder;
pub mod fleet;
pub mod ports;
pub mod server;
pub mod tasks;

use std::net::{SocketAddr, TcpListener};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use rt_config::CellConfig;
use shared_types::services::ServiceNames;
use vision::Calibration;

pub use cli::Cli;
use proc_shell::Failure;

use crate::core::auth::Access;
use crate::core::motion::MotionModel;

/// Runs the process; returns its exit status (0 clean stop on SIGINT/SIGTERM, 1 config or input
/// error, 2 runtime failure such as the address in use).
pub fn run(cli: &Cli) -> ExitCode {
    proc_shell::run_process("operator_panel", || run_inner(cli))
}

fn beside_config(config: &std::path::Path, name: &str) -> PathBuf {
    config
        .parent()
        .map_or_else(|| PathBuf::from(name), |dir| dir.join(name))
}

/// The calibration: `--calib FILE` (an error if it does not load), else `calibration.toml`
/// beside the config when it loads, else none (world coordinates are then not shown).
fn calibration(cli: &Cli) -> Result<Option<Arc<Calibration>>, Failure> {
    let (path, given) = match &cli.calib {
        Some(p) => (p.clone(), true),
        None => (beside_config(&cli.config, "calibration.toml"), false),
    };
    if !given && !path.is_file() {
        tracing::info!(
            "no camera calibration ({} does not exist): no world coordinates",
            path.display()
        );
        return Ok(None);
    }
    match Calibration::load(&path) {
        Ok(c) => {
            tracing::info!(
                "calibration: {} (loaded from {})",
                c.describe(),
                path.display()
            );
            Ok(Some(Arc::new(c)))
        }
        Err(e) if given => Err(Failure::input(format!("--calib {}: {e}", path.display()))),
        Err(e) => {
            tracing::warn!("calibration {}: {e}: no world coordinates", path.display());
            Ok(None)
        }
    }
}

fn run_inner(cli: &Cli) -> Result<(), Failure> {
    let cell = CellConfig::load(&cli.config).map_err(Failure::input)?;
    let names = ServiceNames::new(&cli.namespace).map_err(Failure::input)?;
    let panel = cell.panel().clone();
    let addr: SocketAddr = match cli.listen {
        Some(a) => a,
        None => panel
            .listen_addr()
            .ok_or_else(|| Failure::input(format!("panel.listen = {:?}", panel.listen)))?,
    };
    let access = Access::for_listen(addr, cli.token.as_deref()).map_err(Failure::input)?;
    let calibration = calibration(cli)?;
    let arm = match &cli.arm_calib {
        Some(path) => {
            kinematics::calibration::load_arm(path, cell.arm()).map_err(Failure::input)?
        }
        None => cell.arm().clone(),
    };
    proc_shell::keep_off_the_servo_core(&cell, "operator_panel");
    let listener = TcpListener::bind(addr)
        .map_err(|e| Failure::runtime(format!("cannot listen on {addr}: {e}")))?;
    let local = listener.local_addr().map_err(Failure::runtime)?;
    listener.set_nonblocking(true).map_err(Failure::runtime)?;

    let limits: Vec<[f64; 2]> = arm
        .limits()
        .iter()
        .map(|l| [l.min_rad.to_degrees(), l.max_rad.to_degrees()])
        .collect();
    let task = cell.task();
    let stack_site_px = calibration
        .as_ref()
        .and_then(|c| c.world_to_rgb(task.stack_x_mm, task.stack_y_mm, 0.0))
        .map(|(u, v)| [u, v]);
    let info = server::Info {
        token_required: access.required(),
        telemetry_hz: panel.telemetry_hz,
        video_fps: panel.video_fps,
        max_jog_deg: panel.max_jog_deg,
        max_nudge_mm: panel.max_nudge_mm,
        joint_names: kinematics::JOINT_NAMES,
        joint_limits_deg: limits,
        stack_site_mm: [task.stack_x_mm, task.stack_y_mm],
        stack_site_px,
        calibration: calibration.as_ref().map(|c| c.describe()),
        fleet: cli.fleet_connect.clone(),
    };
    let model = MotionModel::new(arm, *cell.speed_limits(), cell.plan_options());
    let bridge_cfg = bridge::BridgeConfig {
        names,
        model,
        calibration: calibration.clone(),
        block_mm: cell.blocks().size_mm,
        telemetry_hz: panel.telemetry_hz,
        video_fps: panel.video_fps,
        speed_scale: panel.speed_scale,
        runner: tasks::RunnerConfig::beside_this_binary(
            cli.config.clone(),
            cli.namespace.clone(),
            cli.arm_calib.clone(),
        ),
    };

    let (links, ends) = bridge::links();
    let (frames_tx, frames_rx) = std::sync::mpsc::sync_channel(1);
    let (jpegs_tx, jpegs_rx) = tokio::sync::watch::channel(None);
    let (opened_tx, opened_rx) = std::sync::mpsc::channel();
    let (done_tx, done_rx) = tokio::sync::oneshot::channel::<()>();
    // The bridge opens its node and ports on its own thread (ports are not Send) and says how
    // that went before the panel reports ready.
    let bridge_thread = std::thread::Builder::new()
        .name("iceoryx2-bridge".into())
        .spawn(move || {
            match bridge::open(bridge_cfg) {
                Ok(opened) => {
                    let _ = opened_tx.send(Ok(()));
                    bridge::run(opened, ends, frames_tx);
                }
                Err(e) => {
                    let _ = opened_tx.send(Err(e.to_string()));
                }
            }
            let _ = done_tx.send(());
        })
        .map_err(Failure::runtime)?;
    match opened_rx.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(Failure::runtime(e)),
        Err(_) => return Err(Failure::runtime("the bridge thread ended at start")),
    }
    let quality = panel.jpeg_quality;
    std::thread::Builder::new()
        .name("jpeg-encoder".into())
        .spawn(move || encoder::run(frames_rx, jpegs_tx, quality))
        .map_err(Failure::runtime)?;

    let fleet = match (&cli.fleet_connect, &cli.fleet_ca, &cli.fleet_auth) {
        (Some(connect), Some(ca), Some(auth)) => Some(
            fleet::start(&fleet::FleetConfig {
                connect: connect.clone(),
                ca: ca.clone(),
                auth: auth.clone(),
            })
            .map_err(Failure::input)?,
        ),
        _ => None,
    };
    let state = Arc::new(server::AppState {
        links,
        jpegs: jpegs_rx,
        access: access.clone(),
        calibration,
        info,
        fleet,
    });
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(Failure::runtime)?;
    let served = runtime.block_on(async move {
        let listener = tokio::net::TcpListener::from_std(listener)?;
        let how = if access.required() {
            "token required"
        } else {
            "loopback, no token"
        };
        tracing::info!("ready: operator_panel on http://{local}/ ({how})");
        let serve = axum::serve(listener, server::router(state)).into_future();
        match futures_util::future::select(Box::pin(serve), done_rx).await {
            futures_util::future::Either::Left((result, _)) => result,
            futures_util::future::Either::Right(_) => Ok(()),
        }
    });
    // Dropping the runtime closes every connection; the bridge sees its channel close.
    drop(runtime);
    let _ = bridge_thread.join();
    served.map_err(|e| Failure::runtime(format!("serving http://{local}/: {e}")))
}
