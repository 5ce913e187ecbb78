//! The `rexarm` command line: kinematics at the prompt (`dh`, `fk`, `ik`) and trajectory plans
//! (`plan`), teach and repeat on a running servo loop (`teach`, `repeat`, `arm`).
//!
//! Exit status: 0 success; 1 a bad input or config (the message names what and where); 2 a pose the
//! arm cannot reach (`ik`).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod arm_link;
mod bound_cmd;
mod calibrate_arm;
mod calibrate_cmd;
mod calibrate_lab;
mod colors_cmd;
mod detect_cmd;
pub mod eval;
mod kinematics_cmd;
pub mod live;
pub mod mcap;
mod plan_cmd;
pub mod record;
mod repeat_cmd;
mod task_cmd;
mod teach_cmd;
mod urdf_cmd;
mod waypoints;

pub use calibrate_cmd::{CalibrateArgs, CalibrateStep};
pub use detect_cmd::DetectArgs;
pub use kinematics_cmd::{DhArgs, FkArgs, IkArgs};
pub use plan_cmd::PlanArgs;
pub use repeat_cmd::{ArmAction, ArmArgs, RepeatArgs};
pub use teach_cmd::{NamespaceArg, TeachArgs};

/// The default cell configuration, relative to the working directory.
pub const DEFAULT_CONFIG: &str = "config/cell.toml";

/// rexarm: control the Rexarm cell from the command line.
#[derive(Debug, Parser)]
#[command(name = "rexarm", version, about, long_about = None)]
pub struct Cli {
    /// The cell configuration to use.
    #[arg(long, global = true, env = "REXARM_CONFIG", default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the DH table in use (seed Table II "bent" or Table VI "upright", the motor frame).
    Dh(DhArgs),
    /// Forward kinematics: motor-frame joint angles in, suction-cup pose out.
    Fk(FkArgs),
    /// Inverse kinematics: a cup pose in, every joint solution inside the limits out, nearest first.
    Ik(IkArgs),
    /// Plan a trajectory (the configured scaling, or linear, cubic, quintic, pchip, trapezoid) with
    /// lookahead through waypoints; print or plot it.
    Plan(PlanArgs),
    /// Teach by hand: torque off, record a waypoint on each Enter (or every N ms) into FILE.
    Teach(TeachArgs),
    /// Play a waypoint file back on the running servo loop (cubic plan with lookahead).
    Repeat(RepeatArgs),
    /// The operator's panel on the running servo loop: status, e-stop, torque, pump.
    Arm(ArmArgs),
    /// The running task: its status, or pause, resume or cancel it (as the panel's buttons).
    Task(task_cmd::TaskArgs),
    /// Find the blocks in an RGB + depth frame: colour, world position, layer (seed VI).
    Detect(DetectArgs),
    /// Calibrate the camera: intrinsic, register, depth, extrinsic, auto, colors (seed V), lab.
    Calibrate(CalibrateArgs),
    /// Record a run (arm/state, task/status, camera/frame, vision/blocks) until Ctrl-C, then
    /// write joints.csv and the pictures (joints, gripper path, jitter, final frame) into --out,
    /// and/or an MCAP file for Foxglove and `replay` (--mcap).
    Record(record::RecordArgs),
    /// Publish a recording's samples (`record --mcap`) on iceoryx2 again, at the recorded pace,
    /// for the operator panel or the block detector; exits at the end.
    Replay(mcap::replay::ReplayArgs),
    /// Serve the cell live to the Foxglove app over the Foxglove WebSocket protocol (the
    /// channels of `record --mcap`: arm state and frames, status, task, camera, detections).
    Foxglove(record::FoxgloveArgs),
    /// A Foxglove WebSocket client for the terminal: subscribe to a server's channels (`rexarm
    /// foxglove`'s) and report per channel the messages, rate, bandwidth and delay.
    Watch(live::watch::WatchArgs),
    /// Evaluate on the virtual cell: `detect` (the vision path on rendered scenes), `stack` (the
    /// whole stack in lockstep on a virtual clock: success rate, task times).
    Eval(eval::EvalArgs),
    /// A lower bound on a task's time for one scene under the cell's motor model (each transfer
    /// time-optimal, the pump's dwells kept, vision and collisions left out).
    Bound(bound_cmd::BoundArgs),
    /// The arm as a URDF, from the DH table (or an arm calibration): the root link is the board
    /// at the base's axis, the last link the cup's face, joint zeros the motor frame's.
    Urdf(urdf_cmd::UrdfArgs),
}

/// How a command failed, and so which exit status it gets.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// A bad argument, file or config: exit 1.
    #[error(transparent)]
    Input(#[from] anyhow::Error),
    /// The pose is out of reach or outside the joint limits: exit 2.
    #[error("{0}")]
    Unreachable(String),
}

impl CliError {
    fn exit_code(&self) -> u8 {
        match self {
            CliError::Input(_) => 1,
            CliError::Unreachable(_) => 2,
        }
    }
}

/// Load and validate the cell configuration, or fail naming the file, key and value.
pub(crate) fn load_config(path: &std::path::Path) -> Result<rt_config::CellConfig, CliError> {
    rt_config::CellConfig::load(path).map_err(|e| CliError::Input(anyhow::Error::new(e)))
}

/// Run one command; errors are printed on one line to stderr (and as `{"error": ..}` on stdout
/// when the command was asked for JSON).
pub fn run(cli: Cli) -> ExitCode {
    let (result, json) = match &cli.command {
        Command::Dh(args) => (kinematics_cmd::dh(&cli.config, args), args.json),
        Command::Fk(args) => (kinematics_cmd::fk(&cli.config, args), args.json),
        Command::Ik(args) => (kinematics_cmd::ik(&cli.config, args), args.json),
        Command::Plan(args) => (plan_cmd::plan(&cli.config, args), args.json),
        Command::Detect(args) => (detect_cmd::detect(&cli.config, args), args.json),
        Command::Calibrate(args) => (
            calibrate_cmd::calibrate(&cli.config, args),
            args.step.json(),
        ),
        Command::Teach(args) => (teach_cmd::teach(&cli.config, args), false),
        Command::Repeat(args) => (repeat_cmd::repeat(&cli.config, args), false),
        Command::Arm(args) => (repeat_cmd::arm(args), args.json),
        Command::Task(args) => (task_cmd::task(args), false),
        Command::Record(args) => (record::record(&cli.config, args), false),
        Command::Replay(args) => (mcap::replay::replay(args), false),
        Command::Foxglove(args) => (record::foxglove(&cli.config, args), false),
        Command::Watch(args) => (live::watch::watch(args), args.json),
        Command::Eval(args) => (eval::eval(&cli.config, args), args.what.json()),
        Command::Bound(args) => (bound_cmd::bound(&cli.config, args), args.what.json()),
        Command::Urdf(args) => (urdf_cmd::urdf_cmd(&cli.config, args), false),
    };
    let mut stdout = std::io::stdout().lock();
    match result {
        Ok(text) => {
            if writeln!(stdout, "{}", text.trim_end()).is_ok() {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(err) => {
            let message = match &err {
                CliError::Input(e) => format!("{e:#}"),
                CliError::Unreachable(m) => m.clone(),
            };
            if json {
                let _ = writeln!(stdout, "{}", serde_json::json!({ "error": message }));
            }
            eprintln!("rexarm: {message}");
            ExitCode::from(err.exit_code())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_well_formed() {
        Cli::command().debug_assert();
    }
}
