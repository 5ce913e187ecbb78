//! Command-line arguments.

use std::path::PathBuf;

use clap::Parser;
use kinematics::{JOINTS, Joints};

/// The virtual cell: six Dynamixel servos and the gripper's Arduino on pseudo-terminals, and the
/// Kinect above the board.
///
/// Writes DIR/ports.toml (servo_bus, gripper) naming the symlinks DIR/servo_bus.tty and
/// DIR/gripper.tty, steps the rigid-body world at 1 kHz (events in DIR/world_events.jsonl, the
/// summary in DIR/world_summary.json at exit), publishes rendered frames on sim/kinect and the
/// true blocks on sim/truth at [camera] rate_hz, logs `ready:` and runs until SIGINT or SIGTERM.
/// SIGUSR1 cuts the bus for --outage-ms; SIGUSR2 stalls the Arduino's sketch for
/// --gripper-hang-ms (silent, the pump as it was).
#[derive(Debug, Clone, Parser)]
#[command(name = "virtual_cell", version)]
pub struct Args {
    /// The cell file.
    #[arg(long, env = "REXARM_CONFIG", default_value = rt_config::DEFAULT_CELL_PATH)]
    pub config: PathBuf,
    /// Where ports.toml and the port symlinks go (created if missing).
    #[arg(long, value_name = "DIR")]
    pub run_dir: PathBuf,
    /// iceoryx2 namespace of sim/kinect and sim/truth.
    #[arg(long, env = "REXARM_NAMESPACE", default_value = "rexarm")]
    pub namespace: String,
    /// Seed of the fault injector, of the hidden camera rig (render::Rig::sampled) and of the
    /// room's light.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A guide file: the scripted hand that moves the torque-off arm.
    #[arg(long, value_name = "FILE")]
    pub guide: Option<PathBuf>,
    /// Fraction of status packets with one byte corrupted (0..=1).
    #[arg(long, default_value_t = 0.0, value_name = "FRAC")]
    pub status_corrupt: f64,
    /// Fraction of status packets dropped (0..=1).
    #[arg(long, default_value_t = 0.0, value_name = "FRAC")]
    pub status_drop: f64,
    /// Fraction of status packets delayed by --status-delay-us (0..=1).
    #[arg(long, default_value_t = 0.0, value_name = "FRAC")]
    pub status_delay: f64,
    /// How late a delayed status packet comes, us.
    #[arg(long, default_value_t = 1000, value_name = "US")]
    pub status_delay_us: u64,
    /// How long a bus outage (SIGUSR1, --outage-at-ms) keeps the port closed, ms.
    #[arg(long, default_value_t = 200, value_name = "MS")]
    pub outage_ms: u64,
    /// Also cut the bus this long after `ready:`, ms.
    #[arg(long, value_name = "MS")]
    pub outage_at_ms: Option<u64>,
    /// The Arduino's boot time after the gripper port is opened (input is lost meanwhile), ms.
    #[arg(long, default_value_t = 1500, value_name = "MS")]
    pub arduino_boot_ms: u32,
    /// How long the Arduino's sketch stalls on SIGUSR2 (no answers, input lost, the pump's pin
    /// as it was), ms.
    #[arg(long, default_value_t = 2000, value_name = "MS")]
    pub gripper_hang_ms: u64,
    /// Power-on joint angles, motor frame, degrees: Q1,..,Q6.
    #[arg(long, value_name = "Q1,..,Q6", allow_hyphen_values = true, value_parser = parse_joints_deg)]
    pub start_deg: Option<Joints>,
    /// The servos' return-delay register at power-on, us (factory 500; the driver usually
    /// writes bus.return_delay_us).
    #[arg(long, default_value_t = 500, value_name = "US")]
    pub return_delay_us: u32,
    /// SCHED_FIFO priority of the bus thread (below the servo loop's); 0 leaves it normal.
    #[arg(long, default_value_t = 70, value_name = "N")]
    pub bus_priority: i64,
    /// No Kinect: neither sim/kinect nor sim/truth is published (servo-only runs and benches).
    #[arg(long)]
    pub no_camera: bool,
    /// No rigid-body world: the blocks stand where the scene puts them whatever the arm does
    /// (no world_events.jsonl, no world_summary.json).
    #[arg(long)]
    pub no_world: bool,
    /// A seeded random scene instead of the default layout: world::Scene::random (the eight
    /// colours at random reachable places and yaws); with --no-world, render::random_scene
    /// (its default options, the arm being the cell's own).
    #[arg(long, value_name = "N", conflicts_with = "scene")]
    pub scene_seed: Option<u64>,
    /// With --scene-seed: some blocks start stacked, up to three high (needs the world).
    #[arg(long, requires = "scene_seed", conflicts_with = "no_world")]
    pub pre_stacked: bool,
    /// With --scene-seed: this many extra blocks of repeated colours (0..=24; needs the world).
    #[arg(
        long,
        value_name = "K",
        requires = "scene_seed",
        conflicts_with = "no_world"
    )]
    pub distractors: Option<usize>,
    /// With --scene-seed --no-world: exactly this many blocks (1..=64).
    #[arg(long, value_name = "N", requires = "scene_seed", requires = "no_world")]
    pub scene_blocks: Option<usize>,
    /// Blocks from a TOML file: [[block]] color, x_mm, y_mm, yaw_deg, layer or z_mm.
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Show the calibration chessboard at this pose: X,Y,Z mm and ROLL,PITCH,YAW deg
    /// (R = Rz(yaw) Ry(pitch) Rx(roll)), the pattern's centre, z out of the printed face.
    #[arg(long, value_name = "X,Y,Z,ROLL,PITCH,YAW", allow_hyphen_values = true, value_parser = parse_pose)]
    pub chessboard: Option<[f64; 6]>,
    /// Write the hidden true camera rig and the scene to FILE at start (evaluation debugging
    /// only: nothing under test may read it).
    #[arg(long, value_name = "FILE")]
    pub write_truth: Option<PathBuf>,
    /// A hidden true arm drawn from --seed (world::hidden_arm_errors: joint zeros up to 1.5 deg
    /// off, links up to 1 mm), as a real arm is off its table: the world, the camera and the
    /// servos' load use it, the planner needs an arm calibration. Off, the arm is exactly the
    /// config's.
    #[arg(long)]
    pub hidden_arm: bool,
}

impl Args {
    /// The seed of the hidden arm error, `None` without `--hidden-arm`.
    pub fn arm_seed(&self) -> Option<u64> {
        self.hidden_arm.then_some(self.seed)
    }

    /// The true arm of this cell: the config's with the hidden error of `--seed`.
    ///
    /// # Errors
    ///
    /// A message naming the config when the error would leave the arm's geometry.
    pub fn true_arm(&self, cell: &rt_config::CellConfig) -> Result<kinematics::Arm, String> {
        world::true_arm(cell.arm(), self.arm_seed()).map_err(|e| {
            format!(
                "{}: the hidden arm error of --seed {}: {e}",
                cell.path().display(),
                self.seed
            )
        })
    }
}

/// Parses `X,Y,Z,ROLL,PITCH,YAW` (mm, deg).
pub fn parse_pose(text: &str) -> Result<[f64; 6], String> {
    let values = parse_list(text)?;
    <[f64; 6]>::try_from(values.as_slice()).map_err(|_| {
        format!(
            "expected 6 comma-separated values X,Y,Z,ROLL,PITCH,YAW, got {}",
            values.len()
        )
    })
}

fn parse_list(text: &str) -> Result<Vec<f64>, String> {
    text.split(',')
        .map(|v| {
            let v = v.trim();
            match v.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                Ok(_) => Err(format!("'{v}' is not finite")),
                Err(e) => Err(format!("'{v}' is not a number: {e}")),
            }
        })
        .collect()
}

/// Parses `Q1,..,Q6` (degrees).
pub fn parse_joints_deg(text: &str) -> Result<Joints, String> {
    let values = parse_list(text)?;
    <[f64; JOINTS]>::try_from(values.as_slice())
        .map_err(|_| format!("expected 6 comma-separated angles, got {}", values.len()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_is_well_formed_and_parses_negative_joints() {
        Args::command().debug_assert();
        let a = Args::try_parse_from([
            "virtual_cell",
            "--run-dir",
            "/tmp/x",
            "--start-deg",
            "-10,0,5.5,0,0,-1",
        ])
        .unwrap();
        assert_eq!(a.start_deg, Some([-10.0, 0.0, 5.5, 0.0, 0.0, -1.0]));
        assert_eq!(a.outage_ms, 200);
        assert!(parse_joints_deg("1,2").unwrap_err().contains("got 2"));
        assert!(parse_joints_deg("1,2,x,4,5,6").unwrap_err().contains("'x'"));
        assert!(!a.no_camera);
        let a = Args::try_parse_from([
            "virtual_cell",
            "--run-dir",
            "/tmp/x",
            "--no-camera",
            "--chessboard",
            "-40,60,120,5,-10,30",
        ])
        .unwrap();
        assert!(a.no_camera);
        assert_eq!(a.chessboard, Some([-40.0, 60.0, 120.0, 5.0, -10.0, 30.0]));
        assert!(parse_pose("1,2,3").unwrap_err().contains("got 3"));
        assert!(
            parse_pose("1,2,3,4,5,inf")
                .unwrap_err()
                .contains("not finite")
        );
        let both = Args::try_parse_from([
            "virtual_cell",
            "--run-dir",
            "/tmp/x",
            "--scene-seed",
            "3",
            "--scene",
            "s.toml",
        ]);
        assert!(both.is_err());
        let a = Args::try_parse_from([
            "virtual_cell",
            "--run-dir",
            "/tmp/x",
            "--scene-seed",
            "3",
            "--pre-stacked",
            "--distractors",
            "2",
        ])
        .unwrap();
        assert!(a.pre_stacked && !a.no_world);
        assert_eq!(a.distractors, Some(2));
        for bad in [
            &["--pre-stacked"][..],
            &["--scene-seed", "3", "--pre-stacked", "--no-world"],
            &["--scene-seed", "3", "--scene-blocks", "4"],
        ] {
            let mut v = vec!["virtual_cell", "--run-dir", "/tmp/x"];
            v.extend_from_slice(bad);
            assert!(Args::try_parse_from(v).is_err(), "{bad:?}");
        }
    }
}
