//! The command line.

use std::path::{Path, PathBuf};

use clap::Parser;

/// block_detector: `camera/frame` (+ `arm/state` for masking the arm) to `vision/blocks`.
#[derive(Debug, Clone, Parser)]
#[command(name = "block_detector", version)]
pub struct Cli {
    /// The cell configuration (`[blocks] size_mm`, `[board]`, `[camera]`, the arm).
    #[arg(long, env = "REXARM_CONFIG", default_value = rt_config::DEFAULT_CELL_PATH)]
    pub config: PathBuf,
    /// iceoryx2 service namespace.
    #[arg(long, env = "REXARM_NAMESPACE", default_value = "rexarm")]
    pub namespace: String,
    /// The calibration file (`rexarm calibrate auto` writes one); default `calibration.toml`
    /// next to the cell config.
    #[arg(long, value_name = "FILE", conflicts_with = "auto_calibrate")]
    pub calib: Option<PathBuf>,
    /// Calibrate from the first frame that shows the board (vision's automatic calibration:
    /// board plane, outline, corners, reference discs) instead of loading a file.
    #[arg(long)]
    pub auto_calibrate: bool,
    /// With `--auto-calibrate`: also write the calibration found to FILE.
    #[arg(long, value_name = "FILE", requires = "auto_calibrate")]
    pub write_calib: Option<PathBuf>,
    /// The colour model (`rexarm calibrate colors` writes one); default `colors.toml` next to
    /// the cell config.
    #[arg(long, value_name = "FILE")]
    pub colors: Option<PathBuf>,
    /// An arm calibration (`task_planner --task calibrate-arm`'s file): mask the arm out of the
    /// picture where that arm is, not where the nominal tables put it.
    #[arg(long, value_name = "FILE")]
    pub arm_calib: Option<PathBuf>,
}

/// `NAME` in the directory of the cell config.
pub fn beside_config(config: &Path, name: &str) -> PathBuf {
    config
        .parent()
        .map_or_else(|| PathBuf::from(name), |dir| dir.join(name))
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
    fn calibration_flags_parse_and_exclude_each_other() {
        let cli = Cli::try_parse_from([
            "block_detector",
            "--config",
            "c/cell.toml",
            "--auto-calibrate",
            "--write-calib",
            "out.toml",
        ])
        .expect("parses");
        assert!(cli.auto_calibrate);
        assert_eq!(cli.write_calib, Some(PathBuf::from("out.toml")));
        assert!(
            Cli::try_parse_from(["block_detector", "--calib", "a", "--auto-calibrate"]).is_err()
        );
        assert!(Cli::try_parse_from(["block_detector", "--write-calib", "a"]).is_err());
    }

    #[test]
    fn defaults_sit_next_to_the_config() {
        assert_eq!(
            beside_config(Path::new("config/cell.toml"), "calibration.toml"),
            PathBuf::from("config/calibration.toml")
        );
        assert_eq!(
            beside_config(Path::new("cell.toml"), "colors.toml"),
            PathBuf::from("colors.toml")
        );
    }
}
