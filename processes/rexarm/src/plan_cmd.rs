//! `rexarm plan`: a time-scaled plan with lookahead through waypoints, printed, as JSON, or plotted.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};
use clap::Args;
use kinematics::{JOINT_NAMES, JOINTS, Joints};
use plots::{Panel, Series};
use rt_config::CellConfig;
use serde_json::json;
use trajectory::{Lookahead, Plan, SpeedLimits, TimeScaling, Waypoint};

use crate::waypoints::{self, Resolved};
use crate::{CliError, load_config};

/// Arguments of `rexarm plan`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct PlanArgs {
    /// The waypoint file (TOML; see config/demo_waypoints.toml).
    #[arg(long)]
    pub waypoints: PathBuf,
    /// The joints the arm starts from, `Q1,..,Q6` in rad (default: the upright zero pose).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub from: Option<Vec<f64>>,
    /// Time scaling, overriding `motion.scaling` of the config: linear, cubic, quintic, pchip or
    /// trapezoid.
    #[arg(long)]
    pub scaling: Option<TimeScaling>,
    /// Print a sample every this many milliseconds.
    #[arg(long, default_value_t = 250)]
    pub step_ms: u32,
    /// Print JSON (knots and samples at --step-ms).
    #[arg(long)]
    pub json: bool,
    /// Also write a PNG of joint angles, cup world coordinates and commanded speeds over time.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

fn start_joints(from: &Option<Vec<f64>>) -> anyhow::Result<Joints> {
    match from {
        None => Ok([0.0; JOINTS]),
        Some(v) if v.len() == JOINTS && v.iter().all(|x| x.is_finite()) => {
            Ok(std::array::from_fn(|i| v[i]))
        }
        Some(v) => Err(anyhow!(
            "--from: expected six finite joint angles, got {v:?}"
        )),
    }
}

/// The joint that sets a segment's duration: the largest move relative to its speed limit.
fn slowest_joint(a: &Joints, b: &Joints, limits: &SpeedLimits) -> usize {
    (0..JOINTS)
        .max_by(|&i, &j| {
            let t = |k: usize| (b[k] - a[k]).abs() / limits.max_rad_s[k];
            t(i).total_cmp(&t(j))
        })
        .unwrap_or(0)
}

/// `rexarm plan`.
pub fn plan(config: &Path, args: &PlanArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    let arm = cell.arm();
    let mut options = cell.plan_options();
    options.scaling = args.scaling.unwrap_or(options.scaling);
    let (lookahead, limits) = (cell.lookahead(), cell.speed_limits());
    let start = start_joints(&args.from)?;
    let resolved = waypoints::load(&args.waypoints, arm, &start)?;
    let points: Vec<Waypoint> = resolved
        .iter()
        .map(|r| Waypoint {
            q_rad: r.q_rad,
            pump_on: r.pump_on,
        })
        .collect();
    let plan = Plan::through(
        &Waypoint {
            q_rad: start,
            pump_on: false,
        },
        &points,
        limits,
        &options,
    )
    .with_context(|| format!("{}: cannot plan", args.waypoints.display()))?;
    if args.step_ms == 0 {
        return Err(anyhow!("--step-ms must be at least 1").into());
    }
    if let Some(path) = &args.plot {
        write_plot(path, &cell, &plan, lookahead)?;
    }
    let step_s = f64::from(args.step_ms) / 1000.0;
    let times: Vec<f64> = (0..)
        .map(|k| k as f64 * step_s)
        .take_while(|t| *t < plan.duration_s())
        .chain([plan.duration_s()])
        .collect();
    if args.json {
        return Ok(plan_json(&cell, &plan, lookahead, &times).to_string());
    }
    Ok(plan_text(
        &cell, &plan, lookahead, &resolved, limits, &times, args,
    ))
}

fn plan_json(
    cell: &CellConfig,
    plan: &Plan,
    lookahead: &Lookahead,
    times: &[f64],
) -> serde_json::Value {
    let knots: Vec<_> = plan
        .knots()
        .iter()
        .map(|k| json!({ "t_s": k.t_s, "q_rad": k.q_rad, "pump_on": k.pump_on }))
        .collect();
    let samples: Vec<_> = times
        .iter()
        .map(|&t| {
            let s = plan.sample(t);
            let c = lookahead.command(plan, t);
            json!({
                "t_s": t, "q_rad": s.q_rad, "qd_rad_s": s.qd_rad_s, "goal_rad": c.goal_rad,
                "speed_rad_s": c.speed_rad_s, "pump_on": s.pump_on, "cup_mm": cell.arm().fk(&s.q_rad).position_mm(),
            })
        })
        .collect();
    json!({
        "duration_s": plan.duration_s(),
        "scaling": plan.scaling().name(),
        "lookahead_s": lookahead.lookahead_s(),
        "knots": knots,
        "samples": samples,
    })
}

fn plan_text(
    cell: &CellConfig,
    plan: &Plan,
    lookahead: &Lookahead,
    resolved: &[Resolved],
    limits: &SpeedLimits,
    times: &[f64],
    args: &PlanArgs,
) -> String {
    let mut out = format!(
        "{} plan through {} waypoints of {}: {:.3} s, lookahead {:.0} ms\n\n",
        plan.scaling(),
        resolved.len(),
        args.waypoints.display(),
        plan.duration_s(),
        lookahead.lookahead_s() * 1000.0
    );
    let _ = writeln!(
        out,
        "{:>8} {:>8}  {:<4} {:<10} waypoint",
        "t_s", "dur_s", "pump", "slowest"
    );
    let mut names = resolved.iter().map(|r| r.name.as_str());
    for pair in plan.knots().windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let moving = a.q_rad != b.q_rad;
        let name = if moving {
            names.next().unwrap_or("")
        } else {
            "(dwell)"
        };
        let slowest = if moving {
            JOINT_NAMES[slowest_joint(&a.q_rad, &b.q_rad, limits)]
        } else {
            "-"
        };
        let pump = if b.pump_on { "on" } else { "off" };
        let _ = writeln!(
            out,
            "{:>8.3} {:>8.3}  {pump:<4} {slowest:<10} {name}",
            a.t_s,
            b.t_s - a.t_s
        );
    }
    let _ = writeln!(
        out,
        "\n{:>8} {:>8} {:>8} {:>8}  {:<4} lookahead goal (rad) / speed (rad/s)",
        "t_s", "x_mm", "y_mm", "z_mm", "pump"
    );
    for &t in times {
        let s = plan.sample(t);
        let c = lookahead.command(plan, t);
        let [x, y, z] = cell.arm().fk(&s.q_rad).position_mm();
        let goal = c.goal_rad.map(|v| format!("{v:>7.3}")).join("");
        let speed = c.speed_rad_s.map(|v| format!("{v:>6.2}")).join("");
        let pump = if s.pump_on { "on" } else { "off" };
        let _ = writeln!(
            out,
            "{t:>8.3} {x:>8.1} {y:>8.1} {z:>8.1}  {pump:<4} {goal} /{speed}"
        );
    }
    if let Some(path) = &args.plot {
        let _ = writeln!(out, "\nplot written to {}", path.display());
    }
    out
}

/// A plan sample and the follower's command at one time.
type Timed = (f64, trajectory::Sample, trajectory::ServoCommand);

fn write_plot(
    path: &Path,
    cell: &CellConfig,
    plan: &Plan,
    lookahead: &Lookahead,
) -> anyhow::Result<()> {
    let n = (plan.duration_s() / 0.01).ceil() as usize;
    let times: Vec<f64> = (0..=n)
        .map(|k| (k as f64 * 0.01).min(plan.duration_s()))
        .collect();
    let samples: Vec<_> = times
        .iter()
        .map(|&t| (t, plan.sample(t), lookahead.command(plan, t)))
        .collect();
    let per_joint = |f: &dyn Fn(usize, &Timed) -> f64| -> Vec<Series> {
        (0..JOINTS)
            .map(|j| Series {
                name: JOINT_NAMES[j].into(),
                points: samples.iter().map(|s| (s.0, f(j, s))).collect(),
            })
            .collect()
    };
    let cup: Vec<[f64; 3]> = samples
        .iter()
        .map(|s| cell.arm().fk(&s.1.q_rad).position_mm())
        .collect();
    let axis = |k: usize, name: &str| Series {
        name: name.into(),
        points: samples.iter().zip(&cup).map(|(s, p)| (s.0, p[k])).collect(),
    };
    let pump = Series {
        name: "pump on (x100 mm)".into(),
        points: samples
            .iter()
            .map(|s| (s.0, if s.1.pump_on { 100.0 } else { 0.0 }))
            .collect(),
    };
    let panels = [
        Panel {
            title: "joint angles q(t)".into(),
            y_label: "rad".into(),
            series: per_joint(&|j, s| s.1.q_rad[j]),
        },
        Panel {
            title: "cup world position (FK)".into(),
            y_label: "mm".into(),
            series: vec![axis(0, "x"), axis(1, "y"), axis(2, "z"), pump],
        },
        Panel {
            title: "commanded moving speed |dq/dt| (lookahead)".into(),
            y_label: "rad/s".into(),
            series: per_joint(&|j, s| s.2.speed_rad_s[j]),
        },
    ];
    let title = format!("{:?} plan, {:.2} s", plan.scaling(), plan.duration_s());
    plots::panels(path, &title, "t (s)", &panels, 1000)
        .with_context(|| format!("--plot {}", path.display()))
}
