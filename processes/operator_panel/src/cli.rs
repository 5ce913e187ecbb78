//! The command line.

use std::net::SocketAddr;
use std::path::PathBuf;

use clap::Parser;

/// operator_panel: the cell's web page: telemetry, the camera, stop, e-stop and jogs.
#[derive(Debug, Clone, Parser)]
#[command(name = "operator_panel", version)]
pub struct Cli {
    /// The cell configuration (`[panel]`, the arm, the blocks).
    #[arg(long, env = "REXARM_CONFIG", default_value = rt_config::DEFAULT_CELL_PATH)]
    pub config: PathBuf,
    /// iceoryx2 service namespace.
    #[arg(long, env = "REXARM_NAMESPACE", default_value = "rexarm")]
    pub namespace: String,
    /// The address to listen on (default: `[panel] listen`, 127.0.0.1:8550); port 0 picks a free
    /// one (the `ready:` line names it). Off loopback a token is required.
    #[arg(long, value_name = "IP:PORT")]
    pub listen: Option<SocketAddr>,
    /// The token every request must carry (`Authorization: Bearer TOKEN`, or `?token=TOKEN`);
    /// required off loopback, at least 16 characters.
    #[arg(long, env = "REXARM_PANEL_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// The camera calibration, for world coordinates under the mouse and the detections' boxes;
    /// default `calibration.toml` next to the cell config, when there is one.
    #[arg(long, value_name = "FILE")]
    pub calib: Option<PathBuf>,
    /// An arm calibration (`task_planner --task calibrate-arm`'s file) for the cup's pose and
    /// the Cartesian nudges.
    #[arg(long, value_name = "FILE")]
    pub arm_calib: Option<PathBuf>,
    /// List the fleet: the zenoh router of the cells' gateways (`tls/HOST:PORT`), whose cells
    /// the page shows (state, task, camera) and can stop, e-stop, pause, resume or cancel.
    #[arg(long, value_name = "ENDPOINT", requires_all = ["fleet_ca", "fleet_auth"])]
    pub fleet_connect: Option<String>,
    /// The CA certificate the router's TLS certificate is checked against.
    #[arg(long, value_name = "FILE")]
    pub fleet_ca: Option<PathBuf>,
    /// The panel's `user:password` file for the router.
    #[arg(long, value_name = "FILE")]
    pub fleet_auth: Option<PathBuf>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn listen_must_be_an_address() {
        let cli = Cli::try_parse_from(["operator_panel", "--listen", "0.0.0.0:9000"]).unwrap();
        assert_eq!(cli.listen, Some("0.0.0.0:9000".parse().unwrap()));
        assert!(Cli::try_parse_from(["operator_panel", "--listen", "localhost"]).is_err());
    }
}
