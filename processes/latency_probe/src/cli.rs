//! The command line, and each mode's shell: settings in, figures out (table, JSON, plot).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use rt_config::realtime;
use rt_config::{CellConfig, RealtimeConfig, SchedPolicy};
use serde_json::{Map, Value, json};
use shared_types::services::ServiceNames;

use crate::ipc::payload::{FRAME_BYTES, SMALL_BYTES};
use crate::ipc::peer::EchoArgs;
use crate::ipc::transport::WaitMode;
use crate::load::Load;
use crate::report::{self, Measured, Settings};
use crate::{ProbeError, ipc, servo, timer};

/// latency_probe: measure the realtime and IPC latencies of this machine and of the running
/// servo loop.
#[derive(Debug, Parser)]
#[command(name = "latency_probe", version, about, long_about = None)]
pub struct Cli {
    /// The cell configuration (its `[realtime]` section: core, policy, priority, period).
    #[arg(long, global = true, env = "REXARM_CONFIG", default_value = rt_config::DEFAULT_CELL_PATH)]
    pub config: PathBuf,
    /// Service namespace (servo: where the servo loop publishes; ipc: the run's own namespace
    /// is made below it).
    #[arg(long, global = true, env = "REXARM_NAMESPACE", default_value = ServiceNames::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// What to measure.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Timer jitter with the servo loop's realtime settings and timer, doing no work: the
    /// machine's baseline (like cyclictest).
    Timer(RunArgs),
    /// The running servo loop's wake-up lateness and cycle duration, from its arm/state samples.
    Servo(ServoArgs),
    /// Round trips of a 32-byte sample and a 640x480 RGB + depth frame to a peer process, over
    /// iceoryx2 and over a Unix-domain socket.
    Ipc(IpcArgs),
    /// The echo peer of `ipc` (started by the probe itself).
    #[command(hide = true)]
    Echo(EchoArgs),
}

impl Command {
    /// Whether the output is JSON.
    pub fn json(&self) -> bool {
        match self {
            Command::Timer(a) => a.json,
            Command::Servo(a) => a.run.json,
            Command::Ipc(a) => a.run.json,
            Command::Echo(_) => false,
        }
    }
}

/// The options every measuring mode takes.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// Run length, s (ipc: of each of its four phases).
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// The measured core (default: `[realtime] core`). servo: the core the servo loop runs on.
    #[arg(long)]
    pub core: Option<usize>,
    /// Keep every other core busy while measuring (the figure under vision load).
    #[arg(long)]
    pub load: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also write a histogram picture (PNG) here.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
}

/// The options of `servo`.
#[derive(Debug, Clone, Args)]
pub struct ServoArgs {
    /// What every mode takes.
    #[command(flatten)]
    pub run: RunArgs,
    /// Keep the servo loop's motion check busy meanwhile: take the commander lease and send a
    /// 64-knot plan every 100 ms, each holding the arm where it is (the figure while plans are
    /// being checked).
    #[arg(long)]
    pub plans: bool,
}

/// The options of `ipc`.
#[derive(Debug, Clone, Args)]
pub struct IpcArgs {
    /// The options of every mode.
    #[command(flatten)]
    pub run: RunArgs,
    /// How both sides of every round trip wait: spin (busy) or sleep in the kernel (block).
    #[arg(long, value_enum, default_value = "busy")]
    pub wait: WaitMode,
}

impl RunArgs {
    fn duration_ns(&self) -> Result<u64, ProbeError> {
        let bad = |reason| ProbeError::BadSeconds {
            value: self.seconds,
            reason,
        };
        if !self.seconds.is_finite() || self.seconds <= 0.0 {
            return Err(bad("must be a number above 0"));
        }
        if self.seconds > 86_400.0 {
            return Err(bad("must be at most 86400 (a day)"));
        }
        Ok((self.seconds * 1e9) as u64)
    }

    fn core(&self, config: &RealtimeConfig) -> Result<usize, ProbeError> {
        let core = self.core.unwrap_or(config.core);
        let count = realtime::core_count();
        if core >= count {
            return Err(ProbeError::NoSuchCore { core, count });
        }
        Ok(core)
    }
}

/// Runs the command; returns what to print on stdout.
pub fn execute(cli: &Cli) -> Result<String, ProbeError> {
    match &cli.command {
        Command::Echo(args) => ipc::peer::run_echo(&cli.namespace, args).map(|()| String::new()),
        Command::Timer(args) => run_timer(&CellConfig::load(&cli.config)?, args),
        Command::Servo(args) => run_servo(&CellConfig::load(&cli.config)?, &cli.namespace, args),
        Command::Ipc(args) => run_ipc(&CellConfig::load(&cli.config)?, &cli.namespace, args),
    }
}

fn start_load(args: &RunArgs, core: usize) -> Result<Option<Load>, ProbeError> {
    if !args.load {
        return Ok(None);
    }
    Load::start(core)
        .map(Some)
        .map_err(ProbeError::io("starting the load threads"))
}

fn settings(
    mode: &'static str,
    args: &RunArgs,
    rt: &RealtimeConfig,
    load: Option<&Load>,
    elapsed_ns: u64,
    mut warnings: Vec<String>,
) -> Settings {
    if let Some(l) = load {
        warnings.extend(l.warnings().iter().cloned());
    }
    Settings {
        mode,
        seconds: args.seconds,
        elapsed_s: elapsed_ns as f64 / 1e9,
        core: rt.core,
        policy: rt.policy.to_string(),
        priority: rt.priority,
        mlockall: rt.mlockall,
        period_us: rt.period_us,
        load: load.is_some(),
        load_cores: load.map(|l| l.cores().to_vec()).unwrap_or_default(),
        warnings,
    }
}

/// Settings and the first figures flattened into one object, then the nested extras.
fn json_object(settings: &Settings, flat: Option<&Measured>, nested: Vec<(&str, Value)>) -> String {
    let mut map = Map::new();
    let mut merge = |v: Value| {
        if let Value::Object(m) = v {
            map.extend(m);
        }
    };
    merge(serde_json::to_value(settings).unwrap_or(Value::Null));
    if let Some(m) = flat {
        merge(serde_json::to_value(m.figures).unwrap_or(Value::Null));
    }
    for (key, value) in nested {
        map.insert(key.to_owned(), value);
    }
    serde_json::to_string_pretty(&Value::Object(map)).unwrap_or_default()
}

fn figures(m: &Measured) -> Value {
    serde_json::to_value(m.figures).unwrap_or(Value::Null)
}

fn finish(
    args: &RunArgs,
    title: &str,
    rows: &[&Measured],
    json: impl FnOnce() -> String,
    table: impl FnOnce() -> String,
) -> Result<String, ProbeError> {
    if let Some(path) = &args.plot {
        report::plot(path, title, rows)?;
        tracing::info!("histogram written to {}", path.display());
    }
    Ok(if args.json { json() } else { table() })
}

fn run_timer(cell: &CellConfig, args: &RunArgs) -> Result<String, ProbeError> {
    let duration_ns = args.duration_ns()?;
    let rt = RealtimeConfig {
        core: args.core(cell.realtime())?,
        ..cell.realtime().clone()
    };
    let load = start_load(args, rt.core)?;
    let run = timer::measure(&rt, duration_ns).map_err(ProbeError::io("the timer thread"))?;
    let warnings = run.realtime.warnings();
    for w in &warnings {
        tracing::warn!("{w}");
    }
    if let Some(l) = &load {
        for w in l.warnings() {
            tracing::warn!("{w}");
        }
    }
    let settings = settings("timer", args, &rt, load.as_ref(), run.elapsed_ns, warnings);
    drop(load);
    let lateness = Measured::new("timer wake-up lateness", run.lateness_ns, run.overruns);
    let title = format!(
        "latency_probe timer: core {}, {} {}, {:.1} s{}",
        rt.core,
        rt.policy,
        rt.priority,
        settings.elapsed_s,
        if settings.load { ", load" } else { "" }
    );
    finish(
        args,
        &title,
        &[&lateness],
        || json_object(&settings, Some(&lateness), vec![]),
        || format!("{}{}", settings.header(), report::table(&[&lateness])),
    )
}

fn run_servo(
    cell: &CellConfig,
    namespace: &str,
    servo_args: &ServoArgs,
) -> Result<String, ProbeError> {
    let args = &servo_args.run;
    let duration_ns = args.duration_ns()?;
    let rt = RealtimeConfig {
        core: args.core(cell.realtime())?,
        ..cell.realtime().clone()
    };
    let names = ServiceNames::new(namespace)?;
    let load = start_load(args, rt.core)?;
    let run = servo::measure(
        &names,
        rt.period_ns(),
        rt.core,
        duration_ns,
        servo_args.plans,
    )?;
    let settings = settings(
        "servo",
        args,
        &rt,
        load.as_ref(),
        run.elapsed_ns,
        run.warnings.clone(),
    );
    drop(load);
    let t = &run.tracker;
    let lateness = Measured::new("servo wake-up lateness", run.lateness_ns, t.missed_periods);
    let cycle = Measured::new("servo cycle duration", run.cycle_ns, t.late_cycles);
    let status = run.status.map_or(Value::Null, |s| {
        serde_json::to_value(s).unwrap_or(Value::Null)
    });
    let title = format!(
        "latency_probe servo: {} on core {}, {:.1} s{}{}",
        names.arm_state(),
        rt.core,
        settings.elapsed_s,
        if settings.load { ", load" } else { "" },
        if servo_args.plans {
            ", plans being checked"
        } else {
            ""
        }
    );
    let extras = || {
        vec![
            ("cycle_duration", figures(&cycle)),
            ("samples", json!(t.samples)),
            ("seq_gaps", json!(t.seq_gaps)),
            ("lost_samples", json!(t.lost_samples)),
            ("seq_resets", json!(t.seq_resets)),
            ("invalid_samples", json!(run.invalid_samples)),
            ("status", status.clone()),
            ("plans", json!(run.plans)),
            ("service", json!(names.arm_state().to_string())),
        ]
    };
    let table = || {
        let mut out = settings.header();
        out.push_str(&report::table(&[&lateness, &cycle]));
        out.push_str(&format!(
            "samples {}: {} lost in {} seq gaps (the probe's reading, not the loop), {} publisher restarts\n",
            t.samples, t.lost_samples, t.seq_gaps, t.seq_resets
        ));
        out.push_str(
            "overruns: lateness row = deadlines the loop skipped (from stamps); cycle row = cycles ending after the next deadline\n",
        );
        match run.status {
            Some(s) => out.push_str(&format!(
                "arm/status: servo_loop counted {} overruns in {} cycles during the run ({} -> {})\n",
                s.overruns, s.cycles, s.overruns_start, s.overruns_end
            )),
            None => out.push_str("arm/status: not published; no servo_loop overrun counter\n"),
        }
        if let Some(p) = run.plans {
            out.push_str(&format!(
                "plans checked meanwhile: {} sent, {} accepted, {} refused\n",
                p.sent, p.accepted, p.rejected
            ));
        }
        out
    };
    finish(
        args,
        &title,
        &[&lateness, &cycle],
        || json_object(&settings, Some(&lateness), extras()),
        table,
    )
}

fn run_ipc(cell: &CellConfig, namespace: &str, ipc_args: &IpcArgs) -> Result<String, ProbeError> {
    let args = &ipc_args.run;
    let wait = ipc_args.wait;
    let duration_ns = args.duration_ns()?;
    let core = args.core(cell.realtime())?;
    let rt = RealtimeConfig {
        core,
        policy: SchedPolicy::Other,
        priority: 0,
        mlockall: false,
        period_us: cell.realtime().period_us,
    };
    // Chosen before this thread is pinned, which narrows what it may run on.
    let peer_core = realtime::allowed_cores().into_iter().find(|&c| c != core);
    let load = start_load(args, core)?;
    let mut warnings = realtime::apply(&rt).warnings();
    if peer_core.is_none() {
        warnings.push(format!(
            "ipc: no core other than {core}; the echo peer shares it (busy-polling on one core measures the scheduler)"
        ));
    }
    let plan = ipc::IpcPlan {
        names: ipc::run_names(namespace)?,
        wait,
        duration_ns,
        peer_core,
    };
    let run = ipc::measure(&plan, rt.period_ns())?;
    let settings = settings("ipc", args, &rt, load.as_ref(), run.elapsed_ns, warnings);
    drop(load);
    let ratio = match (run.frame_uds.figures.p50_ns, run.frame.figures.p50_ns) {
        (Some(uds), Some(iox)) if iox > 0 => Some(uds as f64 / iox as f64),
        _ => None,
    };
    let rows = [&run.small, &run.frame, &run.frame_uds, &run.small_uds];
    let title = format!(
        "latency_probe ipc: probe on core {core}, peer on core {}, wait {}{}",
        peer_core.map_or_else(|| "-".to_owned(), |c| c.to_string()),
        wait.name(),
        if settings.load { ", load" } else { "" }
    );
    let json = || {
        json_object(
            &settings,
            None,
            vec![
                ("wait", json!(wait.name())),
                ("wait_detail", json!(wait.describe())),
                ("peer_core", json!(peer_core)),
                ("small_bytes", json!(SMALL_BYTES)),
                ("frame_bytes", json!(FRAME_BYTES)),
                ("small", figures(&run.small)),
                ("frame", figures(&run.frame)),
                ("frame_uds", figures(&run.frame_uds)),
                ("small_uds", figures(&run.small_uds)),
                ("frame_uds_over_frame_p50", json!(ratio)),
            ],
        )
    };
    let table = || {
        let mut out = settings.header();
        out.push_str(&format!(
            "peer: core {}; wait: {}\n",
            peer_core.map_or_else(|| "-".to_owned(), |c| c.to_string()),
            wait.describe()
        ));
        out.push_str(&report::table(&rows));
        if let Some(r) = ratio {
            out.push_str(&format!(
                "frame p50: the socket copy takes {r:.1}x the iceoryx2 delivery\n"
            ));
        }
        out.push_str("overruns: round trips longer than one servo period\n");
        out
    };
    finish(args, &title, &rows, json, table)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_well_formed() {
        Cli::command().debug_assert();
    }

    #[test]
    fn bad_seconds_are_refused_with_the_value() {
        let args = |seconds| RunArgs {
            seconds,
            core: None,
            load: false,
            json: false,
            plot: None,
        };
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e6] {
            let err = args(bad).duration_ns().unwrap_err();
            assert!(matches!(err, ProbeError::BadSeconds { .. }), "{bad}");
            assert_eq!(err.exit_code(), 1);
        }
        assert_eq!(args(0.5).duration_ns().ok(), Some(500_000_000));
        let rt = RealtimeConfig::default();
        let far = RunArgs {
            core: Some(4096),
            ..args(1.0)
        };
        assert!(matches!(
            far.core(&rt),
            Err(ProbeError::NoSuchCore { core: 4096, .. })
        ));
    }
}
