//! Command line of `servo_loop`.

use std::path::PathBuf;

use clap::Parser;

/// The 1 kHz servo loop: drives the Dynamixel bus and the gripper, follows plans from
/// `arm/trajectory`, publishes `arm/state` every cycle and `arm/status` at ~10 Hz.
#[derive(Debug, Clone, Parser)]
#[command(name = "servo_loop", version)]
pub struct Args {
    /// The cell configuration.
    #[arg(long, env = "REXARM_CONFIG", default_value = rt_config::DEFAULT_CELL_PATH)]
    pub config: PathBuf,
    /// A virtual cell's ports.toml: its serial devices replace `bus.port` and `gripper.port`.
    /// The loop waits for the file to appear (see --ports-wait-ms).
    #[arg(long)]
    pub ports: Option<PathBuf>,
    /// How long to wait for the --ports file, ms.
    #[arg(long, default_value_t = 30_000)]
    pub ports_wait_ms: u64,
    /// iceoryx2 service namespace.
    #[arg(long, env = "REXARM_NAMESPACE", default_value = "rexarm")]
    pub namespace: String,
    /// Do not apply `[realtime]` (core pinning, SCHED_FIFO, mlockall).
    #[arg(long)]
    pub no_realtime: bool,
    /// Refuse plans whose `stamp_ns` is older than this when they arrive, ms.
    #[arg(long, default_value_t = 1_000)]
    pub max_plan_age_ms: u64,
    /// An arm calibration (`task_planner --task calibrate-arm`'s file): check plans' clearances
    /// on the arm it found, the one the planner plans with, not the nominal tables.
    #[arg(long, value_name = "FILE")]
    pub arm_calib: Option<PathBuf>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Args::command().debug_assert();
        let args = Args::try_parse_from([
            "servo_loop",
            "--config",
            "c.toml",
            "--ports",
            "run/ports.toml",
            "--namespace",
            "ns",
            "--no-realtime",
        ])
        .unwrap();
        assert_eq!(
            args.ports.as_deref(),
            Some(std::path::Path::new("run/ports.toml"))
        );
        assert!(args.no_realtime);
        assert_eq!(args.max_plan_age_ms, 1_000);
    }
}
