//! The shell of `rexarm eval stack`: arguments, the progress bar on a terminal, the table or
//! JSON on stdout, the result file.
//!
//! `--out FILE` holds the deterministic report only (the same seed gives a byte-identical
//! file); the wall-clock figures (`realtime_factor`, `wall_s`, `calibration_wall_s`) are only in
//! the `--json` output on stdout and in the table. With `--shard K/N` it holds the shard's file
//! for `rexarm eval merge` instead ([`super::stack::shard`]).

use std::fmt::Write as _;
use std::io::{IsTerminal, Write as _};
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use serde::Serialize;

use super::EvalError;
use super::stack::shard::ShardFile;
use super::stack::{
    DetectionSource, Progress, Shard, StackEvalOptions, StackEvalReport, TaskChoice, evaluate_stack,
};
use crate::{CliError, load_config};

/// Arguments of `rexarm eval stack`.
#[derive(Debug, Args)]
pub struct EvalStackArgs {
    /// Scenes to run.
    #[arg(long, default_value_t = 10)]
    pub scenes: usize,
    /// Seed of the run (camera, calibration, scenes `seed*1000+i`, light, noise): the same seed
    /// gives the same report.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The task the planner runs.
    #[arg(long, value_enum, default_value_t = TaskChoice::Stack)]
    pub task: TaskChoice,
    /// pick-stack: the three colours, bottom first (default: the first three of [blocks] colors).
    #[arg(long, value_delimiter = ',')]
    pub colors: Vec<String>,
    /// Share of the scenes whose blocks start partly stacked (up to three high).
    #[arg(long, default_value_t = 0.3)]
    pub pre_stacked_fraction: f64,
    /// Single blocks of repeated colours beside the eight, per scene (default: 4 for the sky,
    /// twelve blocks in all; 0 for the others).
    #[arg(long)]
    pub extra_blocks: Option<usize>,
    /// Simulated seconds after which a scene fails.
    #[arg(long, default_value_t = 240.0)]
    pub timeout_s: f64,
    /// When the planner starts after the cell (servo loop, Arduino, camera), ms of simulated
    /// time: the supervisor starts it after the others said `ready:`.
    #[arg(long, default_value_t = 2000)]
    pub planner_start_ms: u64,
    /// Where the planner's detections come from: `camera` (rendered frames through the
    /// detector, the real path) or, to tell camera trouble from the rest, `truth` (the world's
    /// blocks with 1 mm noise, nothing rendered).
    #[arg(long, value_enum, default_value_t = DetectionSource::Camera)]
    pub detections: DetectionSource,
    /// Threads to run scenes on (default: the available cores); the result does not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print JSON (and no progress).
    #[arg(long)]
    pub json: bool,
    /// Also a line per scene in the table.
    #[arg(long)]
    pub verbose: bool,
    /// Keep each scene's trace (the planner's log, the world's events) and print it (with
    /// `--json`/`--out`: a `trace` array per scene).
    #[arg(long)]
    pub trace: bool,
    /// Write the deterministic report (JSON, without the wall-clock figures) to this file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The world's arm is the config's, exactly. Without it each run has a hidden true arm,
    /// drawn from the camera's seed (world::hidden_arm_errors: joint zeros up to 1.5 deg off,
    /// links up to 1 mm), which the lab calibrates first (the planner's calibrate-arm routine in
    /// a lockstep cell of it; the fit is used only if it passes its hold-out check).
    #[arg(long)]
    pub exact_arm: bool,
    /// The hidden arm (the default; kept so older command lines still run).
    #[arg(long, hide = true, conflicts_with = "exact_arm")]
    pub hidden_arm: bool,
    /// Skip the lab's arm calibration of the hidden arm; the planner plans with the nominal arm.
    #[arg(long, conflicts_with = "exact_arm")]
    pub no_arm_calibration: bool,
    /// Run only shard K of N of the scenes (scenes K-1, K-1+N, ..., each the whole run's
    /// scene); `--out` then writes the shard's file, and `rexarm eval merge` of all N files
    /// gives the whole run's `--out`, byte for byte.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
}

fn input(e: EvalError) -> CliError {
    CliError::Input(anyhow::Error::new(e))
}

/// `rexarm eval stack`.
pub fn eval_stack(config: &Path, a: &EvalStackArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    let mut options = StackEvalOptions::new(a.scenes, a.seed, a.task);
    options.colors.clone_from(&a.colors);
    options.pre_stacked_fraction = a.pre_stacked_fraction;
    if let Some(n) = a.extra_blocks {
        options.extra_blocks = n;
    }
    options.timeout_s = a.timeout_s;
    options.exact_arm = a.exact_arm;
    options.calibrate_arm = !a.no_arm_calibration;
    options.trace = a.trace;
    options.planner_start_ms = a.planner_start_ms;
    options.detections = a.detections;
    options.shard = a.shard.unwrap_or(Shard::WHOLE);
    options.threads = a.threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    // A shard's file names the config it ran with (its bytes' digest).
    let cell_config = match (a.shard, &a.out) {
        (Some(_), Some(_)) => Some(std::fs::read(config).map_err(|e| {
            CliError::Input(anyhow::anyhow!("{}: cannot read it: {e}", config.display()))
        })?),
        _ => None,
    };
    let show = !a.json && std::io::stderr().is_terminal();
    let start = Instant::now();
    let mut calibrated_at = None;
    let mut progress = |p: Progress| {
        if let Progress::Scenes { .. } = p {
            calibrated_at.get_or_insert_with(Instant::now);
        }
        if !show {
            return;
        }
        let mut err = std::io::stderr().lock();
        let _ = match p {
            Progress::Calibrating => write!(err, "\rcalibrating the camera ..."),
            Progress::Scenes {
                done,
                total,
                successes,
            } => {
                let width = 30;
                let filled = done * width / total.max(1);
                write!(
                    err,
                    "\r[{}{}] scene {done}/{total}, {successes} succeeded, {:.0} s   ",
                    "#".repeat(filled),
                    "-".repeat(width - filled),
                    start.elapsed().as_secs_f64()
                )
            }
        };
        let _ = err.flush();
    };
    let report = evaluate_stack(&cell, &options, &mut progress).map_err(input)?;
    if show {
        eprintln!();
    }
    let wall_s = start.elapsed().as_secs_f64();
    let clock = WallClock::new(&report, wall_s, start, calibrated_at);
    if let Some(path) = &a.out {
        match &cell_config {
            Some(bytes) => write_json(path, &ShardFile::new(&options, bytes, &report), false)?,
            None => write_json(path, &report, true)?,
        }
    }
    if a.json {
        let mut value = serde_json::to_value(&report)
            .map_err(|e| CliError::Input(anyhow::anyhow!("encoding the report: {e}")))?;
        if let Some(map) = value.as_object_mut() {
            map.insert("realtime_factor".into(), clock.realtime_factor.into());
            map.insert("wall_s".into(), clock.wall_s.into());
            map.insert("calibration_wall_s".into(), clock.calibration_wall_s.into());
            map.insert("threads".into(), options.threads.into());
            if let Some(shard) = a.shard {
                map.insert("shard".into(), serde_json::json!(shard));
            }
        }
        return serde_json::to_string(&value)
            .map_err(|e| CliError::Input(anyhow::anyhow!("encoding the report: {e}")));
    }
    let text = text_report(&report, Some((&clock, options.threads)), a.verbose);
    Ok(match a.shard {
        Some(shard) => format!("shard {shard} of a run of {} scenes\n{text}", a.scenes),
        None => text,
    })
}

/// The wall-clock figures of a run (not deterministic: never in `--out`).
#[derive(Debug, Clone, Copy)]
pub(super) struct WallClock {
    /// The whole run, s.
    wall_s: f64,
    /// The camera's calibration, s.
    calibration_wall_s: f64,
    /// Simulated seconds of the scenes per wall second of the scenes' phase.
    realtime_factor: f64,
}

impl WallClock {
    /// `calibrated`: when the scenes started (the first [`Progress::Scenes`]).
    fn new(
        report: &StackEvalReport,
        wall_s: f64,
        start: Instant,
        calibrated: Option<Instant>,
    ) -> Self {
        let calibration_wall_s = calibrated
            .map_or(0.0, |t| t.duration_since(start).as_secs_f64())
            .min(wall_s);
        let scenes_wall_s = wall_s - calibration_wall_s;
        let realtime_factor = if scenes_wall_s > 0.0 {
            report.totals.simulated_s / scenes_wall_s
        } else {
            0.0
        };
        Self {
            wall_s,
            calibration_wall_s,
            realtime_factor,
        }
    }
}

/// Writes `value` as JSON to `path` (`pretty`: indented, as a report is; a shard's file is on
/// one line).
pub(super) fn write_json(
    path: &Path,
    value: &impl Serialize,
    pretty: bool,
) -> Result<(), CliError> {
    let text = if pretty {
        serde_json::to_string_pretty(value)
    } else {
        serde_json::to_string(value)
    }
    .map_err(|e| CliError::Input(anyhow::anyhow!("encoding the report: {e}")))?;
    std::fs::write(path, text + "\n").map_err(|e| {
        input(EvalError::Output {
            path: path.display().to_string(),
            reason: e.to_string(),
        })
    })
}

/// The table (and the header lines) of `r`; `clock`: the run's wall clock and threads (none for a
/// merge of shards).
pub(super) fn text_report(
    r: &StackEvalReport,
    clock: Option<(&WallClock, usize)>,
    verbose: bool,
) -> String {
    let mut s = String::new();
    let secs = |v: Option<f64>| v.map_or("-".to_owned(), |x| format!("{x:.1} s"));
    let mm = |v: Option<f64>| v.map_or("-".to_owned(), |x| format!("{x:.1} mm"));
    let mrad = |v: Option<f64>| v.map_or("-".to_owned(), |x| format!("{:.1}", x * 1e3));
    let _ = writeln!(
        s,
        "task {} ({}), seed {}, {} scenes ({} pre-stacked), {}, camera rig seed {} calibrated by the lab (rms {:.3} px, {} discs)",
        match r.task {
            TaskChoice::Stack => "stack",
            TaskChoice::Line => "line",
            TaskChoice::PickStack => "pick-stack",
            TaskChoice::Sky => "sky",
            TaskChoice::Sort => "sort",
        },
        r.colors.join(" "),
        r.seed,
        r.totals.scenes,
        r.totals.pre_stacked_scenes,
        match r.detections {
            DetectionSource::Camera => "detections from the rendered camera",
            DetectionSource::Truth => "detections from the world's TRUTH (diagnosis)",
        },
        r.camera.rig_seed,
        r.camera.intrinsic_rms_px,
        r.camera.fiducials_matched
    );
    let a = &r.arm;
    let _ = writeln!(
        s,
        "arm: {}, {}; the cup misses by up to {:.1} mm with the nominal arm, {:.1} mm with the planner's",
        if a.exact {
            "exact (--exact-arm)"
        } else {
            "hidden error of the cell's seed"
        },
        match (
            a.calibrated,
            a.rms_nominal_mm,
            a.rms_holdout_mm,
            a.routine_s
        ) {
            (true, Some(n), Some(h), Some(t)) => format!(
                "calibrated by the lab from {} transfers in {t:.0} s (blocks {n:.1} mm RMS off the nominal arm's prediction, {h:.1} mm off a fit of the others{}): {}",
                a.transfers,
                a.rms_true_mm
                    .map(|m| format!(", {m:.1} mm off the hidden arm's"))
                    .unwrap_or_default(),
                if a.accepted {
                    "the fit is used"
                } else {
                    "the fit is rejected, the planner keeps the nominal arm"
                }
            ),
            _ if a.exact => "nothing to calibrate".to_owned(),
            _ => "not calibrated (--no-arm-calibration)".to_owned(),
        },
        a.cup_miss_nominal_mm,
        a.cup_miss_planner_mm
    );
    if verbose {
        let _ = writeln!(
            s,
            "{:>5} {:>8} {:>4} {:>7} {:>9} {:>8} {:>6} {:>6} {:>6} {:>5} {:>5} {:>8} {:>6} {:>6}  reason",
            "scene",
            "seed",
            "pre",
            "success",
            "duration",
            "bound",
            "frames",
            "plans",
            "moved",
            "d/k",
            "crash",
            "offset",
            "tilt",
            "p99"
        );
        for o in &r.per_scene {
            let _ = writeln!(
                s,
                "{:>5} {:>8} {:>4} {:>7} {:>7.1} s {:>8} {:>6} {:>6} {:>6} {:>2}/{:<2} {:>5} {:>8} {:>4.1} ° {:>6}  {}",
                o.index,
                o.seed,
                if o.pre_stacked { "yes" } else { "no" },
                if o.success { "yes" } else { "no" },
                o.duration_s,
                secs(o.bound_s),
                o.frames,
                o.plans_sent,
                o.blocks_moved,
                o.dropped,
                o.knocked,
                o.crashes,
                mm(o.max_misalignment_mm),
                o.max_tilt_deg,
                mrad(o.tracking_error_rad.p99),
                o.reason
            );
        }
    }
    for o in r.per_scene.iter().filter(|o| !o.trace.is_empty()) {
        let _ = writeln!(s, "trace of scene {} (seed {}):", o.index, o.seed);
        for line in &o.trace {
            let _ = writeln!(s, "  {line}");
        }
    }
    let _ = writeln!(
        s,
        "| scenes | successes | median | p90 | over the bound, median / p90 | dropped | knocked \
         (nudged) | crashes | overloads | max offset | max tilt | tracking p50/p99/max, mrad | frames \
         | simulated | realtime |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let t = r.totals.tracking_error_rad;
    let _ = writeln!(
        s,
        "| {} | {} ({:.0} %) | {} | {} | {} | {} | {} ({}) | {} | {} | {} | {:.1} ° | {} / {} / {} | {} \
         | {:.0} s | {} |",
        r.totals.scenes,
        r.totals.successes,
        100.0 * r.totals.successes as f64 / r.totals.scenes.max(1) as f64,
        secs(r.totals.median_duration_s),
        secs(r.totals.p90_duration_s),
        r.totals.bound_ratio.map_or("-".to_owned(), |b| format!(
            "x{:.2} / x{:.2}",
            b.median, b.p90
        )),
        r.totals.dropped_blocks,
        r.totals.knocked_blocks,
        r.totals.nudged_blocks,
        r.totals.crashes,
        r.totals.overloads,
        mm(r.totals.max_misalignment_mm),
        r.totals.max_tilt_deg,
        mrad(t.p50),
        mrad(t.p99),
        mrad(t.max),
        r.totals.frames_rendered,
        r.totals.simulated_s,
        clock.map_or("-".to_owned(), |(c, _)| format!(
            "x{:.1}",
            c.realtime_factor
        ))
    );
    if let Some(h) = &r.totals.tower_height {
        let limits: Vec<String> = h.limits.iter().map(|(l, n)| format!("{l} {n}")).collect();
        let _ = writeln!(
            s,
            "the sky: towers of {} blocks median ({} to {}); stopped by {}",
            h.median,
            h.min,
            h.max,
            limits.join(", ")
        );
    }
    if let Some((clock, threads)) = clock {
        let _ = write!(
            s,
            "took {:.1} s on {threads} threads (calibration {:.1} s)",
            clock.wall_s, clock.calibration_wall_s
        );
    }
    s
}
