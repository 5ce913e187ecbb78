//! `rexarm eval ...`: evaluations of the stack on the virtual cell. `eval detect` proves the
//! vision path on rendered scenes (calibrated as a lab would, never from the renderer's truth);
//! `eval stack` runs the whole stack in lockstep on a virtual clock ([`stack`]).
//!
//! The cores ([`detect::evaluate_detection`], [`score`]) are pure: the lockstep mode calls them
//! directly; this module is their shell (arguments, progress on a terminal, output).

pub mod detect;
pub mod lab;
mod merge_cmd;
pub mod motion;
mod motion_cmd;
pub mod parallax;
pub mod score;
pub mod stack;
mod stack_cmd;
pub mod truth;

pub use merge_cmd::EvalMergeArgs;
pub use motion_cmd::EvalMotionArgs;
pub use stack_cmd::EvalStackArgs;

use std::fmt::Write as _;
use std::io::{IsTerminal, Write as _};
use std::path::Path;
use std::time::Instant;

use clap::{Args, Subcommand};

use crate::{CliError, load_config};

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The renderer refused a rig, cell or scene.
    #[error("render: {0}")]
    Render(#[from] render::RenderError),
    /// A random scene could not be drawn.
    #[error("scene: {0}")]
    Scene(#[from] render::SceneError),
    /// Calibration or detection failed (a bad frame, a fit without data).
    #[error("vision: {0}")]
    Vision(#[from] vision::VisionError),
    /// The lockstep cell could not be built from the cell configuration (the servo core, the
    /// virtual bus or the planner refused it).
    #[error("lockstep cell: {0}")]
    Cell(String),
    /// The rigid-body world refused the scene or failed to step.
    #[error("world: {0}")]
    World(#[from] world::WorldError),
    /// A sample did not fit its wire layout (a plan with too many knots).
    #[error("wire: {0}")]
    Wire(#[from] shared_types::WireError),
    /// The result file could not be written.
    #[error("{path}: {reason}")]
    Output {
        /// The file.
        path: String,
        /// The OS's reason.
        reason: String,
    },
    /// An option is out of range.
    #[error("{what} = {value}: {reason}")]
    BadOption {
        /// The option.
        what: &'static str,
        /// Its value.
        value: String,
        /// What it must be.
        reason: &'static str,
    },
}

/// Arguments of `rexarm eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Which evaluation.
    #[command(subcommand)]
    pub what: EvalCommand,
}

/// The evaluations.
#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// Detection on rendered scenes: precision, recall, colour and layer accuracy, position and
    /// yaw error against the scenes' truth.
    Detect(EvalDetectArgs),
    /// The whole stack in lockstep on a virtual clock: the virtual cell, the servo loop's core,
    /// the rendered camera and the detector, the task planner; success rate and task times.
    Stack(EvalStackArgs),
    /// The shards of one `eval stack` run (`--shard K/N --out FILE`, on any machines) merged
    /// into the run's report: `--out` byte for byte what the run on one machine writes.
    Merge(EvalMergeArgs),
    /// The seed's Figs. 4-6 on the virtual servos: one pick-and-place path commanded five ways
    /// (linear, cubic setpoints, cubic speed-limited, cubic with lookahead, the cell's own),
    /// its stops, vibration and lag.
    Motion(EvalMotionArgs),
}

impl EvalCommand {
    /// Whether JSON output was asked for.
    pub fn json(&self) -> bool {
        match self {
            Self::Detect(a) => a.json,
            Self::Stack(a) => a.json,
            Self::Merge(a) => a.json,
            Self::Motion(a) => a.json,
        }
    }
}

/// Arguments of `rexarm eval detect`.
#[derive(Debug, Args)]
pub struct EvalDetectArgs {
    /// Random scenes to render, detect and score.
    #[arg(long, default_value_t = 200)]
    pub scenes: usize,
    /// Seed of the whole run: same seed, same figures (byte-identical JSON).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A new hidden camera, calibrated afresh, every this many scenes.
    #[arg(long, default_value_t = 50)]
    pub scenes_per_rig: usize,
    /// Print JSON (and no progress).
    #[arg(long)]
    pub json: bool,
}

/// `rexarm eval ...`.
pub fn eval(config: &Path, args: &EvalArgs) -> Result<String, CliError> {
    match &args.what {
        EvalCommand::Detect(a) => eval_detect(config, a),
        EvalCommand::Stack(a) => stack_cmd::eval_stack(config, a),
        EvalCommand::Merge(a) => merge_cmd::eval_merge(a),
        EvalCommand::Motion(a) => motion_cmd::eval_motion(config, a),
    }
}

fn eval_detect(config: &Path, a: &EvalDetectArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    let mut options = detect::DetectEvalOptions::new(a.scenes, a.seed);
    options.scenes_per_rig = a.scenes_per_rig;
    let show = !a.json && std::io::stderr().is_terminal();
    let start = Instant::now();
    let mut progress = |p: detect::Progress| {
        if !show {
            return;
        }
        let mut err = std::io::stderr().lock();
        let _ = match p {
            detect::Progress::Calibrating { rig, rigs } => {
                write!(err, "\rcalibrating camera {}/{rigs} ...          ", rig + 1)
            }
            detect::Progress::Scene { done, total } => {
                write!(err, "\rscene {done}/{total}                         ")
            }
        };
        let _ = err.flush();
    };
    let report = detect::evaluate_detection(&cell, &options, &mut progress)
        .map_err(|e| CliError::Input(anyhow::Error::new(e)))?;
    if show {
        eprintln!();
    }
    if a.json {
        return serde_json::to_string(&report)
            .map_err(|e| CliError::Input(anyhow::anyhow!("encoding the report: {e}")));
    }
    Ok(text_report(&report, start.elapsed().as_secs_f64()))
}

fn text_report(r: &detect::DetectEvalReport, seconds: f64) -> String {
    let m = &r.metrics;
    let pct = |x: f64| 100.0 * x;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} scenes, {} scored stack tops ({} hidden in part, set aside), {} detections, {} cameras, seed {}",
        m.frames,
        m.blocks,
        m.hidden_blocks,
        m.detections,
        r.rigs.len(),
        r.seed
    );
    let _ = writeln!(s, "{}", r.training);
    for rig in &r.rigs {
        let k = &rig.metrics;
        let _ = writeln!(
            s,
            "camera {} (rig seed {}): {} scenes, intrinsics from {} views (rms {:.3} px), {} discs, parallax {:+.4} {:+.4} px/raw, precision {:.2} % recall {:.2} % colour {:.2} % layer {:.2} % position {:.2} / {:.2} mm (bias {:+.2} {:+.2} mm)",
            rig.rig,
            rig.rig_seed,
            rig.scenes,
            rig.chessboard_views_used,
            rig.intrinsic_rms_px,
            rig.fiducials_matched,
            rig.parallax_px_per_raw[0],
            rig.parallax_px_per_raw[1],
            pct(k.precision),
            pct(k.recall),
            pct(k.color_accuracy),
            pct(k.layer_accuracy),
            k.position_error_mm.mean,
            k.position_error_mm.max,
            k.position_bias_mm[0],
            k.position_bias_mm[1]
        );
    }
    let _ = writeln!(
        s,
        "precision {:.2} %  recall {:.2} %  colour accuracy {:.2} %  layer accuracy {:.2} %",
        pct(m.precision),
        pct(m.recall),
        pct(m.color_accuracy),
        pct(m.layer_accuracy)
    );
    let _ = writeln!(
        s,
        "position error mean {:.2} mm, max {:.2} mm; yaw error mean {:.4} rad, max {:.4} rad",
        m.position_error_mm.mean,
        m.position_error_mm.max,
        m.yaw_error_rad.mean,
        m.yaw_error_rad.max
    );
    let _ = write!(
        s,
        "colour by true colour (right/matched, wrong readings):\n{}",
        r.confusion.describe()
    );
    let _ = write!(s, "took {seconds:.1} s");
    s
}
