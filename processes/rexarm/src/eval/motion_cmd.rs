//! The shell of `rexarm eval motion`: options in, the table (or `--json`) out, and with
//! `--plot DIR` the seed's figures: the cup's x, y, z over time per strategy (Figs. 4-5) and its
//! speed (Fig. 6).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Args;
use plots::{Panel, Series};

use super::motion::{MotionOptions, MotionRun, MotionTrace, evaluate};
use crate::{CliError, load_config};

/// Arguments of `rexarm eval motion`.
#[derive(Debug, Args)]
pub struct EvalMotionArgs {
    /// The joints' speed limits to run, rad/s (the seed's Fig. 5: 2.5 and 4).
    #[arg(long, value_delimiter = ',', default_values_t = [2.5, 4.0])]
    pub speeds: Vec<f64>,
    /// How often the setpoint strategies send the next interpolated point, ms.
    #[arg(long, default_value_t = 50)]
    pub setpoint_step_ms: u32,
    /// Write `motion-path-SPEED.png` and `motion-speed-SPEED.png` here.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `rexarm eval motion`.
pub fn eval_motion(config: &Path, a: &EvalMotionArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    if a.speeds.is_empty() || a.speeds.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(CliError::Input(anyhow::anyhow!(
            "--speeds {:?}: each must be finite and > 0 rad/s",
            a.speeds
        )));
    }
    if a.setpoint_step_ms == 0 {
        return Err(CliError::Input(anyhow::anyhow!(
            "--setpoint-step-ms 0: must be at least 1 ms"
        )));
    }
    let options = MotionOptions {
        speeds_rad_s: a.speeds.clone(),
        setpoint_step_ms: a.setpoint_step_ms,
    };
    let runs = evaluate(&cell, &options).map_err(|e| CliError::Input(anyhow::Error::new(e)))?;
    if let Some(dir) = &a.plot {
        plot(dir, &runs)?;
    }
    let reports: Vec<&MotionRun> = runs.iter().map(|(r, _)| r).collect();
    if a.json {
        return serde_json::to_string(&reports)
            .map_err(|e| CliError::Input(anyhow::anyhow!("encoding the report: {e}")));
    }
    Ok(text_report(&reports, a.setpoint_step_ms))
}

fn text_report(runs: &[&MotionRun], step_ms: u32) -> String {
    let mut s = format!(
        "the seed's pick-and-place path on the virtual servos (setpoints every {step_ms} ms)\n\
         {:<16} {:>6} {:>7} {:>9} {:>6} {:>10} {:>10} {:>8} {:>7} {:>9}\n",
        "strategy",
        "rad/s",
        "plan s",
        "settled s",
        "stops",
        "vibration",
        "peak mm/s",
        "lag mm",
        "miss mm",
        "overloads"
    );
    for r in runs {
        let settled = r
            .settled_s
            .map_or_else(|| "never".to_string(), |t| format!("{t:.2}"));
        let _ = writeln!(
            s,
            "{:<16} {:>6.2} {:>7.2} {:>9} {:>3}/{:<2} {:>9.1}% {:>10.0} {:>8.1} {:>7.2} {:>9}",
            r.strategy.name(),
            r.speed_rad_s,
            r.plan_s,
            settled,
            r.stops,
            r.segments,
            100.0 * r.vibration,
            r.peak_speed_mm_s,
            r.max_lag_mm,
            r.final_miss_mm,
            r.overloads
        );
    }
    s.push_str("stops: falls of the cup's speed under a quarter of its peak since the last, of the plan's segments; vibration: RMS of the speed less its 40 ms mean over RMS of the speed\n");
    s
}

fn plot(dir: &Path, runs: &[(MotionRun, MotionTrace)]) -> Result<(), CliError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Input(anyhow::anyhow!("{}: {e}", dir.display())))?;
    let mut speeds: Vec<f64> = runs.iter().map(|(r, _)| r.speed_rad_s).collect();
    speeds.dedup();
    for speed in speeds {
        let at: Vec<&(MotionRun, MotionTrace)> = runs
            .iter()
            .filter(|(r, _)| r.speed_rad_s == speed)
            .collect();
        let path_panels: Vec<Panel> = at
            .iter()
            .map(|(r, t)| Panel {
                title: r.strategy.name().to_string(),
                y_label: "cup (mm)".to_string(),
                series: ["x", "y", "z"]
                    .iter()
                    .enumerate()
                    .map(|(k, name)| Series {
                        name: (*name).to_string(),
                        points: t
                            .t_s
                            .iter()
                            .zip(&t.cup_mm)
                            .map(|(x, p)| (*x, p[k]))
                            .collect(),
                    })
                    .collect(),
            })
            .collect();
        let speed_panels: Vec<Panel> = at
            .iter()
            .map(|(r, t)| Panel {
                title: r.strategy.name().to_string(),
                y_label: "cup speed (mm/s)".to_string(),
                series: vec![Series {
                    name: "speed".to_string(),
                    points: t
                        .t_s
                        .iter()
                        .copied()
                        .zip(t.speed_mm_s.iter().copied())
                        .collect(),
                }],
            })
            .collect();
        for (name, title, panels) in [
            ("path", "the cup's position (seed Figs. 4-5)", &path_panels),
            ("speed", "the cup's speed (seed Fig. 6)", &speed_panels),
        ] {
            let file = dir.join(format!("motion-{name}-{speed}.png"));
            plots::panels(
                &file,
                &format!("{title}, {speed} rad/s"),
                "t (s)",
                panels,
                1000,
            )
            .map_err(|e| CliError::Input(anyhow::Error::new(e)))?;
        }
    }
    Ok(())
}
