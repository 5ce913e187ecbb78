//! `rexarm repeat FILE` plays a waypoint file back on the running servo loop; `rexarm arm ...`
//! is the operator's panel (status, e-stop, torque, pump).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use clap::{Args, Subcommand};
use kinematics::{JOINT_NAMES, Joints};
use shared_types::faults;
use shared_types::{ArmCommandKind, ArmMode, ArmStateV1, MAX_KNOTS};
use trajectory::{Plan, TimeScaling, Waypoint};

use crate::arm_link::{ArmLink, now_ns};
use crate::teach_cmd::{LEASE_TIMEOUT, NamespaceArg, wait_mode};
use crate::waypoints::{self, Resolved};
use crate::{CliError, load_config};

/// How long the servo loop gets to accept (or refuse) a plan.
const ACCEPT_TIMEOUT: Duration = Duration::from_secs(2);
/// Slack beyond a plan's duration before `repeat` gives up waiting for the arm.
const FINISH_SLACK: Duration = Duration::from_secs(5);
/// How long `repeat` waits for the arm to come to rest after the plan's end.
const SETTLE_TIMEOUT: Duration = Duration::from_millis(1_000);
/// Joint speed below which the arm counts as at rest, rad/s.
const SETTLED_RAD_S: f64 = 0.01;

/// Arguments of `rexarm repeat`.
#[derive(Debug, Args)]
pub struct RepeatArgs {
    /// The waypoint file (from `rexarm teach`, or written by hand as for `rexarm plan`).
    pub file: PathBuf,
    /// Time scaling, overriding `motion.scaling` of the config: linear, cubic, quintic, pchip or
    /// trapezoid.
    #[arg(long)]
    pub scaling: Option<TimeScaling>,
    /// Share of the joints' speed limits to replay at (0 < F <= 1). The servos follow a
    /// setpoint `motion.lookahead_ms` down the plan, so on short, fast segments they round the
    /// taught poses off; a slower replay passes closer to them.
    #[arg(long, default_value_t = 1.0)]
    pub speed_scale: f64,
    #[command(flatten)]
    pub link: NamespaceArg,
}

/// Splits `points` into runs whose plans fit one trajectory sample, each run starting where the
/// one before ends.
fn plans(
    start: &Joints,
    points: &[Waypoint],
    cell: &rt_config::CellConfig,
    scaling: TimeScaling,
    speed_scale: f64,
) -> anyhow::Result<Vec<Plan>> {
    if !(speed_scale > 0.0 && speed_scale <= 1.0) {
        bail!("--speed-scale {speed_scale}: must be above 0 and at most 1");
    }
    let mut options = cell.plan_options();
    options.scaling = scaling;
    let mut limits = *cell.speed_limits();
    for v in &mut limits.max_rad_s {
        *v *= speed_scale;
    }
    let mut from = Waypoint {
        q_rad: *start,
        pump_on: false,
    };
    let mut rest = points;
    let mut out = Vec::new();
    while !rest.is_empty() {
        // The start is a knot; pump changes add dwell knots, so shrink the run until it fits.
        let mut take = rest.len().min(MAX_KNOTS - 1);
        let plan = loop {
            let plan = Plan::through(&from, &rest[..take], &limits, &options)
                .context("cannot plan through the waypoints")?;
            if plan.knots().len() <= MAX_KNOTS || take == 1 {
                break plan;
            }
            take -= 1;
        };
        from = rest[take - 1];
        rest = &rest[take..];
        out.push(plan);
    }
    Ok(out)
}

fn ready_for_plans(state: &ArmStateV1) -> anyhow::Result<()> {
    match state.mode() {
        Ok(ArmMode::Holding | ArmMode::Following) => Ok(()),
        Ok(mode @ (ArmMode::TorqueOff | ArmMode::Estopped)) => bail!(
            "the arm is in mode {}: turn the torque on first (`rexarm arm enable`)",
            mode.name()
        ),
        Ok(mode) => bail!("the arm is in mode {}: it takes no plan now", mode.name()),
        Err(e) => Err(anyhow!(e)),
    }
}

/// Follows plan `plan_id` until the arm has run it, or fails with the servo loop's reason.
fn follow(link: &mut ArmLink, plan_id: u64, plan: &Plan) -> anyhow::Result<ArmStateV1> {
    let sent = Instant::now();
    let duration = Duration::from_secs_f64(plan.duration_s());
    let mut accepted = false;
    loop {
        if !link.sleep(Duration::from_millis(5)) {
            bail!("interrupted");
        }
        if let Some(status) = link.poll_status()?
            && status.last_reject_plan_id == plan_id
        {
            bail!(
                "the servo loop refused the plan: {}",
                status.last_reject_text().unwrap_or("(unreadable reason)")
            );
        }
        let Some(state) = link.poll_state()? else {
            continue;
        };
        if state.plan_id == plan_id {
            accepted = true;
            if state.plan_time_ns as f64 >= plan.duration_s() * 1e9 {
                return Ok(state);
            }
        } else if accepted {
            // Run: the loop holds at the end once its time is up and the arm has arrived (its
            // last state with our id may have been before the end).
            if state.mode() == Ok(ArmMode::Holding) && sent.elapsed() >= duration {
                return Ok(state);
            }
            // Another plan replaced ours, or the loop dropped it (a fault).
            let mode = state.mode().map(ArmMode::name).unwrap_or("unknown");
            bail!("the arm stopped following the plan (mode {mode})");
        }
        if !accepted && sent.elapsed() > ACCEPT_TIMEOUT {
            bail!(
                "the servo loop neither took nor refused the plan within {} ms",
                ACCEPT_TIMEOUT.as_millis()
            );
        }
        if sent.elapsed() > duration + FINISH_SLACK {
            bail!(
                "the arm did not finish the plan in {:.1} s",
                plan.duration_s()
            );
        }
    }
}

/// `rexarm repeat`.
pub fn repeat(config: &Path, args: &RepeatArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    let mut link = ArmLink::open(&args.link.namespace, "rexarm repeat")?;
    let state = link.wait_state(Duration::from_secs(3))?;
    ready_for_plans(&state)?;
    link.take_lease(LEASE_TIMEOUT)?;
    let resolved: Vec<Resolved> = waypoints::load(&args.file, cell.arm(), &state.position_rad)?;
    let points: Vec<Waypoint> = resolved
        .iter()
        .map(|r| Waypoint {
            q_rad: r.q_rad,
            pump_on: r.pump_on,
        })
        .collect();
    let scaling = args.scaling.unwrap_or(cell.plan_options().scaling);
    let plans = plans(
        &state.position_rad,
        &points,
        &cell,
        scaling,
        args.speed_scale,
    )
    .with_context(|| args.file.display().to_string())?;
    let total_s: f64 = plans.iter().map(Plan::duration_s).sum();
    let mut last = state;
    for (i, plan) in plans.iter().enumerate() {
        let plan_id = now_ns();
        link.send_plan(plan_id, plan)?;
        eprintln!(
            "repeat: plan {} of {}: {} knots, {:.2} s",
            i + 1,
            plans.len(),
            plan.knots().len(),
            plan.duration_s()
        );
        last = follow(&mut link, plan_id, plan)?;
    }
    // The servos trail the plan by their controllers' lag: let them settle before judging.
    let settle_start = Instant::now();
    while settle_start.elapsed() < SETTLE_TIMEOUT {
        if let Some(state) = link.poll_state()? {
            last = state;
            if state.speed_rad_s.iter().all(|v| v.abs() < SETTLED_RAD_S) {
                break;
            }
        }
        if !link.sleep(Duration::from_millis(5)) {
            break;
        }
    }
    let goal = points.last().map_or(state.position_rad, |p| p.q_rad);
    let error_deg = (0..JOINT_NAMES.len())
        .map(|j| (last.position_rad[j] - goal[j]).abs().to_degrees())
        .fold(0.0, f64::max);
    Ok(format!(
        "repeated {} waypoints of {} in {:.2} s planned; largest final joint error {:.2} deg",
        points.len(),
        args.file.display(),
        total_s,
        error_deg
    ))
}

/// Arguments of `rexarm arm`.
#[derive(Debug, Args)]
pub struct ArmArgs {
    /// What to tell the servo loop.
    #[command(subcommand)]
    pub action: ArmAction,
    /// Print JSON.
    #[arg(long, global = true)]
    pub json: bool,
    #[command(flatten)]
    pub link: NamespaceArg,
}

/// The operator's panel.
#[derive(Debug, Clone, Copy, Subcommand)]
pub enum ArmAction {
    /// Print mode, joints, pump, faults and counters.
    Status,
    /// Emergency stop: torque off at once, latched until `enable`.
    Estop,
    /// Stop smoothly along the path being followed and hold there, torque on.
    Stop,
    /// Torque on, holding where the arm is (clears an e-stop).
    Enable,
    /// Torque off (the arm goes limp).
    Disable,
    /// Leave a fault hold once the fault has cleared.
    Resume,
    /// Vacuum pump on.
    PumpOn,
    /// Vacuum pump off.
    PumpOff,
}

/// `rexarm arm`.
pub fn arm(args: &ArmArgs) -> Result<String, CliError> {
    let mut link = ArmLink::open(&args.link.namespace, "rexarm arm")?;
    let state = link.wait_state(Duration::from_secs(3))?;
    // Status, stop and e-stop are anyone's; the rest moves the arm, for the lease holder only.
    if !matches!(
        args.action,
        ArmAction::Status | ArmAction::Estop | ArmAction::Stop
    ) {
        link.take_lease(LEASE_TIMEOUT)?;
    }
    let command = match args.action {
        ArmAction::Status => None,
        ArmAction::Estop => Some((ArmCommandKind::Estop, Some(ArmMode::Estopped))),
        ArmAction::Stop => Some((ArmCommandKind::Stop, Some(ArmMode::Holding))),
        ArmAction::Enable => Some((ArmCommandKind::EnableTorque, Some(ArmMode::Holding))),
        ArmAction::Disable => Some((ArmCommandKind::DisableTorque, Some(ArmMode::TorqueOff))),
        ArmAction::Resume => Some((ArmCommandKind::Resume, None)),
        ArmAction::PumpOn | ArmAction::PumpOff => {
            link.pump(matches!(args.action, ArmAction::PumpOn))?;
            None
        }
    };
    if let Some((kind, mode)) = command {
        link.command(kind)?;
        if let Some(mode) = mode {
            wait_mode(&mut link, mode)?;
        }
    }
    // Let a status sample arrive (published at ~10 Hz).
    let start = Instant::now();
    let mut status = link.poll_status()?;
    while status.is_none() && start.elapsed() < Duration::from_millis(500) {
        if !link.sleep(Duration::from_millis(10)) {
            break;
        }
        status = link.poll_status()?;
    }
    let state = link.poll_state()?.unwrap_or(state);
    let mode = state.mode().map(ArmMode::name).unwrap_or("unknown");
    let fault_names: Vec<&str> = status.map_or(Vec::new(), |s| faults::names(s.faults).collect());
    if args.json {
        let counters = status.map(|s| {
            serde_json::json!({
                "cycles": s.cycles, "overruns": s.overruns, "bus_timeouts": s.bus_timeouts,
                "checksum_errors": s.checksum_errors, "rejected_plans": s.rejected_plans,
                "accepted_plans": s.accepted_plans,
                "last_reject": s.last_reject_text().unwrap_or(""),
            })
        });
        return Ok(serde_json::json!({
            "mode": mode,
            "position_rad": state.position_rad,
            "pump_on": state.pump_on().unwrap_or(false),
            "faults": fault_names,
            "status": counters,
        })
        .to_string());
    }
    let mut out = format!(
        "mode {mode}, pump {}\n",
        if state.pump_on().unwrap_or(false) {
            "on"
        } else {
            "off"
        }
    );
    for (name, q) in JOINT_NAMES.iter().zip(state.position_rad) {
        out += &format!("  {name:<8} {:+8.2} deg\n", q.to_degrees());
    }
    match status {
        Some(s) => {
            out += &format!(
                "faults: {}\ncycles {}, overruns {}, bus timeouts {}, checksum errors {}, plans accepted {} / refused {}\n",
                if fault_names.is_empty() {
                    "none".to_owned()
                } else {
                    fault_names.join(", ")
                },
                s.cycles,
                s.overruns,
                s.bus_timeouts,
                s.checksum_errors,
                s.accepted_plans,
                s.rejected_plans
            );
            if s.rejected_plans > 0 {
                out += &format!("last refusal: {}\n", s.last_reject_text().unwrap_or(""));
            }
        }
        None => out += "no status sample yet\n",
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell() -> rt_config::CellConfig {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
        rt_config::CellConfig::load(path).unwrap()
    }

    #[test]
    fn a_long_teach_file_is_split_into_plans_that_fit_the_wire_and_join_up() {
        let cell = cell();
        let points: Vec<Waypoint> = (0..150)
            .map(|i| {
                let a = 0.3 * (f64::from(i) * 0.1).sin();
                Waypoint {
                    q_rad: [a, 0.5 * a, -a, 0.0, a, 0.0],
                    pump_on: (i / 20) % 2 == 1,
                }
            })
            .collect();
        let start = [0.0; 6];
        let plans = plans(&start, &points, &cell, TimeScaling::Cubic, 1.0).unwrap();
        assert!(plans.len() >= 3, "{} plans", plans.len());
        assert!(plans.iter().all(|p| p.knots().len() <= MAX_KNOTS));
        assert_eq!(plans[0].knots()[0].q_rad, start);
        for pair in plans.windows(2) {
            let end = pair[0].knots().last().unwrap();
            assert_eq!(
                pair[1].knots()[0].q_rad,
                end.q_rad,
                "each plan starts where the last ended"
            );
        }
        let last = plans.last().unwrap().knots().last().unwrap();
        assert_eq!(last.q_rad, points[149].q_rad);
        // Every waypoint is passed through, in order.
        let passed: Vec<Joints> = plans
            .iter()
            .flat_map(|p| p.knots().iter().skip(1).map(|k| k.q_rad))
            .collect();
        let mut it = passed.iter();
        for p in &points {
            assert!(it.any(|q| *q == p.q_rad), "waypoint missing from the plans");
        }
    }
}
