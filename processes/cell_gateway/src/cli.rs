//! The command lines of `cell_gateway` and `cell_router`.

use std::path::PathBuf;

use clap::Parser;

use crate::core::keys::CellId;
use crate::zconf::DEFAULT_ENDPOINT;

/// cell_gateway: one cell on the fleet's zenoh network. Republishes the cell's arm state
/// (decimated), status, detections, task status and a low-rate camera JPEG under
/// `rexarm/<cell-id>/`, and answers stop, e-stop and task pause/resume/cancel queries on
/// `rexarm/<cell-id>/cmd/...`. TLS to the router, user/password authentication.
#[derive(Debug, Clone, Parser)]
#[command(name = "cell_gateway", version)]
pub struct GatewayCli {
    /// The cell configuration (read for the servo loop's core: the gateway keeps off it).
    #[arg(long, env = "REXARM_CONFIG", default_value = rt_config::DEFAULT_CELL_PATH)]
    pub config: PathBuf,
    /// iceoryx2 service namespace of the cell.
    #[arg(long, env = "REXARM_NAMESPACE", default_value = "rexarm")]
    pub namespace: String,
    /// This cell's id on the fleet: letters, digits, `-`, `_` (the keys' second chunk).
    #[arg(long)]
    pub cell_id: CellId,
    /// The router's endpoint, `tls/HOST:PORT`.
    #[arg(long, default_value = DEFAULT_ENDPOINT)]
    pub connect: String,
    /// The CA certificate (PEM) the router's certificate is checked against.
    #[arg(long, value_name = "FILE")]
    pub ca: PathBuf,
    /// The gateway's credentials: one `user:password` line.
    #[arg(long, value_name = "FILE")]
    pub auth: PathBuf,
    /// `arm/state` rate on zenoh, Hz (the servo loop publishes 1 kHz).
    #[arg(long, default_value_t = 50.0)]
    pub state_hz: f64,
    /// `arm/status` rate at most, Hz (the servo loop publishes about 10 Hz).
    #[arg(long, default_value_t = 10.0)]
    pub status_hz: f64,
    /// `vision/blocks` rate at most, Hz.
    #[arg(long, default_value_t = 5.0)]
    pub blocks_hz: f64,
    /// `task/status` rate at most, Hz (the planner publishes about 2 Hz).
    #[arg(long, default_value_t = 2.0)]
    pub task_hz: f64,
    /// Camera JPEG rate, Hz (0: none).
    #[arg(long, default_value_t = 2.0)]
    pub jpeg_hz: f64,
    /// JPEG quality, 1 ..= 100.
    #[arg(long, default_value_t = 70, value_parser = clap::value_parser!(i32).range(1..=100))]
    pub jpeg_quality: i32,
    /// Longest wait between two attempts to reach the router, ms.
    #[arg(long, default_value_t = 1_000)]
    pub retry_max_ms: u64,
}

/// cell_router: the fleet's zenoh router. Router mode, listening on one TLS endpoint with the
/// certificate and key given; only the users of `--users` are admitted (user/password
/// authentication); an unauthenticated client is refused.
#[derive(Debug, Clone, Parser)]
#[command(name = "cell_router", version)]
pub struct RouterCli {
    /// The endpoint to listen on, `tls/IP:PORT` (loopback by default).
    #[arg(long, default_value = DEFAULT_ENDPOINT)]
    pub listen: String,
    /// The server certificate (PEM), its SAN naming the address clients connect to.
    #[arg(long, value_name = "FILE")]
    pub cert: PathBuf,
    /// The server certificate's private key (PEM).
    #[arg(long, value_name = "FILE")]
    pub key: PathBuf,
    /// The users admitted: `user:password` lines.
    #[arg(long, value_name = "FILE")]
    pub users: PathBuf,
    /// Who may do what (`cell USER CELL-ID`, `operator USER` lines): zenoh's access control,
    /// deny by default. Without it every admitted user may publish and query any key.
    #[arg(long, value_name = "FILE")]
    pub roles: Option<PathBuf>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_lines_are_consistent() {
        GatewayCli::command().debug_assert();
        RouterCli::command().debug_assert();
    }

    #[test]
    fn a_wildcard_cell_id_is_refused() {
        let base = ["cell_gateway", "--ca", "ca.pem", "--auth", "a.txt"];
        let ok = GatewayCli::try_parse_from(base.iter().chain(&["--cell-id", "A"])).unwrap();
        assert_eq!(ok.cell_id.as_str(), "A");
        assert_eq!(ok.connect, DEFAULT_ENDPOINT);
        assert!(GatewayCli::try_parse_from(base.iter().chain(&["--cell-id", "*"])).is_err());
        assert!(
            GatewayCli::try_parse_from(base.iter().chain(&[
                "--cell-id",
                "A",
                "--jpeg-quality",
                "0"
            ]))
            .is_err()
        );
    }
}
