//! Teach and repeat (seed section III): `rexarm teach FILE` makes the arm limp and records
//! waypoints as the operator moves it by hand; `rexarm repeat FILE` plays a waypoint file back
//! through a cubic plan with lookahead on the running servo loop.

use std::fmt::Write as _;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use clap::Args;
use crossbeam::channel::{self, Receiver, TryRecvError};
use kinematics::{JOINT_NAMES, Joints};
use shared_types::{ArmCommandKind, ArmMode, ArmStateV1};

use crate::arm_link::ArmLink;
use crate::{CliError, load_config};

/// How long a command waits for the servo loop's first arm state.
const STATE_TIMEOUT: Duration = Duration::from_secs(3);
/// How long the servo loop gets to change mode on a command.
const MODE_TIMEOUT: Duration = Duration::from_secs(2);

/// The namespace option shared by the commands that talk to a servo loop.
#[derive(Debug, Clone, Args)]
pub struct NamespaceArg {
    /// iceoryx2 namespace of the running process set.
    #[arg(
        long,
        global = true,
        env = "REXARM_NAMESPACE",
        default_value = "rexarm"
    )]
    pub namespace: String,
}

/// Arguments of `rexarm teach`.
#[derive(Debug, Args)]
pub struct TeachArgs {
    /// The waypoint file to write (the format of `rexarm plan --waypoints`); rewritten after
    /// every waypoint, so an interrupted session loses nothing.
    pub file: PathBuf,
    /// Record a waypoint every this many milliseconds instead of on each Enter.
    #[arg(long, value_name = "MS")]
    pub every: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Leave the torque off at the end (the default turns it on, holding where the arm is).
    #[arg(long)]
    pub keep_limp: bool,
    /// Replace FILE if it exists.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub link: NamespaceArg,
}

/// One recorded waypoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Taught {
    /// Seconds since teaching began.
    pub t_s: f64,
    /// Motor-frame joints, rad.
    pub q_rad: Joints,
    /// Pump state at the waypoint.
    pub pump_on: bool,
}

/// The waypoint file for `taught` (TOML, read back by [`crate::waypoints::load`]).
pub fn waypoint_file(taught: &[Taught], origin: &str) -> String {
    let mut out = format!(
        "# Taught by hand with `rexarm teach` ({origin}).\n\
         # Motor-frame joints in rad; replay with `rexarm repeat FILE`.\n"
    );
    for (i, w) in taught.iter().enumerate() {
        let q: Vec<String> = w.q_rad.iter().map(|v| format!("{v:.6}")).collect();
        // Writing to a String cannot fail.
        let _ = write!(
            out,
            "\n[[waypoint]]\nname = \"taught {} (t = {:.2} s)\"\njoints_rad = [{}]\npump = {}\n",
            i + 1,
            w.t_s,
            q.join(", "),
            w.pump_on
        );
    }
    out
}

/// An operator's line on stdin while teaching.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Key {
    Record,
    TogglePump,
    Quit,
    Unknown,
}

fn key(line: &str) -> Key {
    match line.trim() {
        "" => Key::Record,
        "p" | "pump" => Key::TogglePump,
        "q" | "quit" => Key::Quit,
        _ => Key::Unknown,
    }
}

/// Lines of stdin on a channel, so the teaching loop never blocks on the terminal.
fn stdin_lines() -> Receiver<String> {
    let (tx, rx) = channel::unbounded();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

fn write_atomically(path: &Path, text: &str) -> anyhow::Result<()> {
    let tmp = path.with_extension("toml.partial");
    std::fs::write(&tmp, text).with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot write", path.display()))
}

fn describe(q: &Joints) -> String {
    q.iter()
        .zip(JOINT_NAMES)
        .map(|(v, name)| format!("{name} {:+.1}", v.to_degrees()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Waits until the servo loop reports `mode`, or fails naming the mode it is in.
/// How long a command waits for another commander's lease to lapse.
pub(crate) const LEASE_TIMEOUT: Duration = Duration::from_secs(2);

pub(crate) fn wait_mode(link: &mut ArmLink, mode: ArmMode) -> anyhow::Result<ArmStateV1> {
    let start = Instant::now();
    let refused_before = link.poll_status()?.map_or(0, |s| s.rejected_commands);
    loop {
        let state = link.wait_state(STATE_TIMEOUT)?;
        if state.mode() == Ok(mode) {
            return Ok(state);
        }
        if let Some(status) = link.poll_status()?
            && status.rejected_commands > refused_before
        {
            bail!(
                "the servo loop refused: {}",
                status
                    .last_command_reject_text()
                    .unwrap_or("(unreadable reason)")
            );
        }
        if start.elapsed() > MODE_TIMEOUT {
            let now = state.mode().map(ArmMode::name).unwrap_or("unknown");
            bail!(
                "the servo loop did not go to mode {} within {} ms (it is {now})",
                mode.name(),
                MODE_TIMEOUT.as_millis()
            );
        }
    }
}

/// `rexarm teach`.
pub fn teach(config: &Path, args: &TeachArgs) -> Result<String, CliError> {
    // The config is not needed to record, but a teach session on a broken config is refused.
    load_config(config)?;
    if args.file.exists() && !args.force {
        return Err(anyhow!(
            "{}: exists; give --force to replace it",
            args.file.display()
        )
        .into());
    }
    if args.every == Some(0) {
        return Err(anyhow!("--every must be at least 1 ms").into());
    }
    if let Some(s) = args.seconds
        && !(s.is_finite() && s > 0.0)
    {
        return Err(anyhow!("--seconds must be positive, got {s}").into());
    }
    let mut link = ArmLink::open(&args.link.namespace, "rexarm teach")?;
    link.wait_state(STATE_TIMEOUT)?;
    link.take_lease(LEASE_TIMEOUT)?;
    link.command(ArmCommandKind::DisableTorque)?;
    let state = wait_mode(&mut link, ArmMode::TorqueOff)?;
    let mut pump_on = state.pump_on().unwrap_or(false);
    eprintln!(
        "teach: torque off; move the arm by hand. {}; `p` + Enter toggles the pump, `q` + Enter (or Ctrl-D) ends.",
        match args.every {
            Some(ms) => format!("recording every {ms} ms"),
            None => "Enter records a waypoint".to_owned(),
        }
    );
    let lines = stdin_lines();
    let origin = format!(
        "namespace {}, config {}",
        args.link.namespace,
        config.display()
    );
    let start = Instant::now();
    let mut next_tick = Duration::ZERO;
    let mut taught: Vec<Taught> = Vec::new();
    let mut latest = state;
    let mut stdin_open = true;
    loop {
        if let Some(state) = link.poll_state()? {
            latest = state;
        }
        let elapsed = start.elapsed();
        if args.seconds.is_some_and(|s| elapsed.as_secs_f64() >= s) {
            break;
        }
        let mut record = false;
        if let Some(every_ms) = args.every
            && elapsed >= next_tick
        {
            record = true;
            next_tick += Duration::from_millis(every_ms);
        }
        match lines.try_recv() {
            Ok(line) => match key(&line) {
                Key::Record => record = args.every.is_none(),
                Key::TogglePump => {
                    pump_on = !pump_on;
                    link.pump(pump_on)?;
                    eprintln!("teach: pump {}", if pump_on { "on" } else { "off" });
                }
                Key::Quit => break,
                Key::Unknown => eprintln!("teach: unknown input {line:?} (Enter, p, q)"),
            },
            Err(TryRecvError::Empty) => {}
            Err(TryRecvError::Disconnected) => {
                // Ctrl-D ends an Enter-driven session; a timed one runs to --seconds or `q`.
                if args.every.is_none() {
                    break;
                }
                stdin_open = false;
            }
        }
        if record {
            let w = Taught {
                t_s: elapsed.as_secs_f64(),
                q_rad: latest.position_rad,
                pump_on,
            };
            taught.push(w);
            write_atomically(&args.file, &waypoint_file(&taught, &origin))?;
            if args.every.is_none() {
                eprintln!("teach: waypoint {}: {}", taught.len(), describe(&w.q_rad));
            }
        }
        if !link.sleep(Duration::from_millis(1)) {
            break;
        }
        if !stdin_open && args.every.is_none() {
            break;
        }
    }
    if !args.keep_limp {
        link.command(ArmCommandKind::EnableTorque)?;
        wait_mode(&mut link, ArmMode::Holding).context("turning the torque back on")?;
    }
    if taught.is_empty() {
        return Err(anyhow!("no waypoint recorded; {} not written", args.file.display()).into());
    }
    Ok(format!(
        "taught {} waypoints over {:.1} s into {}",
        taught.len(),
        start.elapsed().as_secs_f64(),
        args.file.display()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_taught_file_reads_back_as_waypoints() {
        let taught = [
            Taught {
                t_s: 0.5,
                q_rad: [0.1, -0.2, 0.3, 0.0, 0.5, -0.6],
                pump_on: false,
            },
            Taught {
                t_s: 1.5,
                q_rad: [0.2, -0.1, 0.4, 0.1, 0.4, -0.5],
                pump_on: true,
            },
        ];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("taught.toml");
        std::fs::write(&path, waypoint_file(&taught, "test")).unwrap();
        let arm = kinematics::Arm::rexarm();
        let back = crate::waypoints::load(&path, &arm, &[0.0; 6]).unwrap();
        assert_eq!(back.len(), 2);
        for (b, t) in back.iter().zip(&taught) {
            assert_eq!(b.pump_on, t.pump_on);
            for (x, y) in b.q_rad.iter().zip(&t.q_rad) {
                assert!((x - y).abs() < 1e-6, "{x} vs {y}");
            }
        }
    }

    #[test]
    fn operator_keys() {
        assert_eq!(key(""), Key::Record);
        assert_eq!(key("  p "), Key::TogglePump);
        assert_eq!(key("q"), Key::Quit);
        assert_eq!(key("x"), Key::Unknown);
    }
}
