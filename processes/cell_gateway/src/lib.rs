//! cell_gateway: one cell on the fleet's zenoh network, and `cell_router`, the fleet's router.
//!
//! The gateway reads the cell's services over iceoryx2 (`arm/state`, `arm/status`,
//! `vision/blocks`, `task/status`, `camera/frame`) and puts them on zenoh under
//! `rexarm/<cell-id>/` as JSON (arm state decimated, the camera as a low-rate JPEG); it answers
//! stop, e-stop and task pause/resume/cancel queries on `rexarm/<cell-id>/cmd/...` by sending
//! them on the cell's own `arm/command` and `task/command`, exactly as the operator panel does.
//! It never sends motion. TLS to the router, user/password authentication.
//!
//! - [`core`]: the pure part, unit-tested on an injected clock.
//! - [`ports`]: the iceoryx2 ports; [`link`]: the zenoh session and declarations;
//!   [`gateway`]: the loop; [`jpeg`]: the encoder thread; [`zconf`]: the zenoh configurations.
#![warn(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

mod cli;
pub mod core;
pub mod gateway;
pub mod jpeg;
pub mod link;
pub mod ports;
pub mod zconf;

use std::process::ExitCode;

use proc_shell::Failure;
use rt_config::CellConfig;
use shared_types::services::ServiceNames;
use zenoh::Wait;

pub use cli::{GatewayCli, RouterCli};

use crate::core::keys::Keys;

/// Runs the gateway; returns its exit status (0 clean stop on SIGINT/SIGTERM, 1 config or input
/// error, 2 runtime failure).
pub fn run_gateway(cli: &GatewayCli) -> ExitCode {
    proc_shell::run_process("cell_gateway", || gateway_inner(cli))
}

/// Runs the router; returns its exit status as [`run_gateway`] does.
pub fn run_router(cli: &RouterCli) -> ExitCode {
    proc_shell::run_process("cell_router", || router_inner(cli))
}

fn gateway_inner(cli: &GatewayCli) -> Result<(), Failure> {
    let cell = CellConfig::load(&cli.config).map_err(Failure::input)?;
    let names = ServiceNames::new(&cli.namespace).map_err(Failure::input)?;
    let credentials = core::auth::read_one(&cli.auth).map_err(Failure::input)?;
    let retry = zconf::Retry {
        initial_ms: zconf::Retry::default().initial_ms.min(cli.retry_max_ms),
        max_ms: cli.retry_max_ms,
    };
    let zconfig =
        zconf::client(&cli.connect, &cli.ca, Some(&credentials), retry).map_err(Failure::input)?;
    proc_shell::keep_off_the_servo_core(&cell, "cell_gateway");
    let keys = Keys::new(&cli.cell_id);
    let node = proc_shell::node().map_err(Failure::runtime)?;
    let ports = ports::Ports::open(&node, &names, cli.jpeg_hz > 0.0).map_err(Failure::runtime)?;
    let session =
        link::open_in_background(zconfig, cli.connect.clone()).map_err(Failure::runtime)?;
    let (frames_tx, frames_rx) = std::sync::mpsc::sync_channel(1);
    let (jpegs_tx, jpegs_rx) = std::sync::mpsc::channel();
    let quality = cli.jpeg_quality;
    std::thread::Builder::new()
        .name("jpeg-encoder".into())
        .spawn(move || jpeg::run(frames_rx, jpegs_tx, quality))
        .map_err(Failure::runtime)?;
    tracing::info!(
        "ready: cell_gateway cell {} on `{}`, router {} (zenoh client, user {}); \
         arm/state {} Hz, camera {} Hz",
        cli.cell_id,
        names.namespace(),
        cli.connect,
        credentials.user,
        cli.state_hz,
        cli.jpeg_hz
    );
    let cfg = gateway::GatewayConfig {
        names,
        keys,
        state_hz: cli.state_hz,
        status_hz: cli.status_hz,
        blocks_hz: cli.blocks_hz,
        task_hz: cli.task_hz,
        jpeg_hz: cli.jpeg_hz,
    };
    let threads = gateway::Threads {
        session,
        frames: frames_tx,
        jpegs: jpegs_rx,
    };
    gateway::run(&node, ports, threads, cfg);
    Ok(())
}

fn router_inner(cli: &RouterCli) -> Result<(), Failure> {
    let users = core::auth::read(&cli.users).map_err(Failure::input)?;
    let roles = match &cli.roles {
        Some(path) => {
            let roles = core::acl::read(path).map_err(Failure::input)?;
            // A role for a user the router does not admit is a typo that would lock a cell out.
            for role in &roles {
                let (core::acl::Role::Cell { user, .. } | core::acl::Role::Operator { user }) =
                    role;
                if !users.iter().any(|u| &u.user == user) {
                    return Err(Failure::input(format!(
                        "roles file {}: user {user} is not in the users file {}",
                        path.display(),
                        cli.users.display()
                    )));
                }
            }
            Some(roles)
        }
        None => {
            tracing::warn!("no --roles: every admitted user may publish and query any key");
            None
        }
    };
    let config = zconf::router(
        &cli.listen,
        &cli.cert,
        &cli.key,
        &cli.users,
        roles.as_deref(),
    )
    .map_err(Failure::input)?;
    let session = zenoh::open(config)
        .wait()
        .map_err(|e| Failure::runtime(format!("router on {}: {e}", cli.listen)))?;
    let terminate = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, terminate.clone()).map_err(Failure::runtime)?;
    }
    tracing::info!(
        zid = %session.zid(),
        "ready: cell_router listening on {} (TLS, {} user{} admitted, {})",
        cli.listen,
        users.len(),
        if users.len() == 1 { "" } else { "s" },
        roles.as_ref().map_or_else(
            || "no access control".to_owned(),
            |r| format!("access control: {} roles, deny by default", r.len())
        )
    );
    while !terminate.load(std::sync::atomic::Ordering::Relaxed) {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let _ = session.close().wait();
    tracing::info!("stopped: signal");
    Ok(())
}
