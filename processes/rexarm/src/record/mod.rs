//! `rexarm record`: records a run from the outside, then draws it.
//!
//! It subscribes to `arm/state` (every sample, the largest buffer the service allows),
//! `task/status` (every change), `camera/frame` (the newest, copied four times a second) and
//! `vision/blocks` (the newest), logs `ready:`, and records until SIGINT or SIGTERM (or, with
//! `--until-task-end`, until the planner reports the task done or failed). Then it
//! writes into `--out DIR`:
//!
//! * `joints.csv` (`t_s`, `q1_deg` .. `q6_deg`, `pump`, `plan_id`, `lateness_us`) and
//!   `joints.png`, the six joint angles over time;
//! * `task.csv`, the planner's steps as they changed;
//! * `gripper_path.png`, the cup's world x, y, z over time and its track from above (forward
//!   kinematics of the recorded joints with the config's arm);
//! * `jitter.png`, the histogram of the servo loop's wake-up lateness with p50, p99 and max in
//!   its title (the figures are printed too);
//! * `final_frame.png`, the newest frame with the newest detections drawn as `rexarm detect
//!   --overlay` draws them. The boxes are the blocks' top faces projected with `--calib FILE`,
//!   or else with an automatic calibration from the first frame recorded (as `block_detector
//!   --auto-calibrate` does); if neither is to be had, squares mark the detected centres.
//!
//! With `--mcap FILE` (beside `--out`, or alone) it also subscribes to `arm/status` and
//! `sim/truth`, takes every camera frame, and writes the MCAP of [`crate::mcap`] on a thread
//! of its own ([`mcap_tap`]). With `--foxglove [HOST:PORT]` the same messages go live to the
//! Foxglove app ([`crate::live`]); `rexarm foxglove` is that alone.

pub(crate) mod data;
mod listen;
pub mod mcap_tap;
mod pictures;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};
use clap::{ArgGroup, Args};
use shared_types::services::ServiceNames;
use vision::Calibration;

pub use data::{JOINTS_HEADER, JointRow, Recorded, TASK_HEADER, TaskRow};

use crate::live::{self, LiveServer};
use crate::{CliError, load_config};

/// Arguments of `rexarm record` (at least one of `--out`, `--mcap` and `--foxglove`).
#[derive(Debug, Args)]
#[command(group(ArgGroup::new("output").required(true).multiple(true).args(["out", "mcap", "foxglove"])))]
pub struct RecordArgs {
    /// Directory to write the CSV files and pictures into (created if missing).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write an MCAP file for Foxglove and `rexarm replay`: every sample raw and as Foxglove
    /// JSON, camera frames as JPEG, detections on the image and in 3D, the arm's frames.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Serve the MCAP's Foxglove channels live over the Foxglove WebSocket protocol on
    /// HOST:PORT (default 127.0.0.1:8765; port 0 picks a free one), for the Foxglove app.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = live::DEFAULT_BIND)]
    pub foxglove: Option<SocketAddr>,
    /// Let `--foxglove` listen on an address other than loopback (the protocol has no
    /// authentication: anyone who reaches the port sees the cell).
    #[arg(long, requires = "foxglove")]
    pub foxglove_public: bool,
    /// `/arm/state` messages a second sent live (the file keeps every one); `inf` for all.
    #[arg(long, default_value_t = live::DEFAULT_STATE_HZ, value_name = "HZ")]
    pub foxglove_state_hz: f64,
    /// Camera frames a second kept in the MCAP (and sent live) as JPEG (`/camera/rgb`); 0 for none.
    #[arg(long, default_value_t = 10.0, value_name = "HZ")]
    pub mcap_frame_hz: f64,
    /// Camera frames a second kept raw (`/raw/camera/frame`, 1.5 MB each, what `replay`
    /// gives the block detector); 0 for none.
    #[arg(long, default_value_t = 2.0, value_name = "HZ")]
    pub mcap_raw_frame_hz: f64,
    /// Arm frame transforms (`/tf`) a second in the MCAP (and live), from `arm/state`'s 1 kHz.
    #[arg(long, default_value_t = 50.0, value_name = "HZ")]
    pub mcap_tf_hz: f64,
    /// JPEG quality of the MCAP's `/camera/rgb`, 1 ..= 100.
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub jpeg_quality: u8,
    /// iceoryx2 service namespace of the set to record.
    #[arg(long, env = "REXARM_NAMESPACE", default_value = ServiceNames::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// Calibration for drawing the detections (default: automatic, from the first frame).
    #[arg(long)]
    pub calib: Option<PathBuf>,
    /// Also stop by itself once `task/status` says the task is done or failed.
    #[arg(long)]
    pub until_task_end: bool,
    /// Beat on `health/heartbeat` (`rexarm foxglove --heartbeat` does, for the supervisor).
    #[arg(skip)]
    pub heartbeat: bool,
}

/// Arguments of `rexarm foxglove`: `rexarm record --foxglove` without a file.
#[derive(Debug, Args)]
pub struct FoxgloveArgs {
    /// Where to listen: HOST:PORT (port 0 picks a free one).
    #[arg(long, default_value = live::DEFAULT_BIND, value_name = "HOST:PORT")]
    pub bind: SocketAddr,
    /// Let `--bind` be an address other than loopback (the protocol has no authentication).
    #[arg(long)]
    pub public: bool,
    /// `/arm/state` messages a second (of the servo loop's 1000); `inf` for all.
    #[arg(long, default_value_t = live::DEFAULT_STATE_HZ, value_name = "HZ")]
    pub state_hz: f64,
    /// Camera frames a second sent as JPEG (`/camera/rgb`, made only while a client watches).
    #[arg(long, default_value_t = 10.0, value_name = "HZ")]
    pub frame_hz: f64,
    /// Arm frame transforms (`/tf`) a second.
    #[arg(long, default_value_t = 50.0, value_name = "HZ")]
    pub tf_hz: f64,
    /// JPEG quality of `/camera/rgb`, 1 ..= 100.
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub jpeg_quality: u8,
    /// iceoryx2 service namespace of the set to serve.
    #[arg(long, env = "REXARM_NAMESPACE", default_value = ServiceNames::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// Calibration for drawing the detections on the image (default: squares at their centres).
    #[arg(long)]
    pub calib: Option<PathBuf>,
    /// Also stop by itself once `task/status` says the task is done or failed.
    #[arg(long)]
    pub until_task_end: bool,
    /// Beat on `health/heartbeat` at 10 Hz, as a member of the supervisor's set does.
    #[arg(long)]
    pub heartbeat: bool,
}

/// `rexarm foxglove`: the live server alone.
pub fn foxglove(config: &Path, args: &FoxgloveArgs) -> Result<String, CliError> {
    let record_args = RecordArgs {
        out: None,
        mcap: None,
        foxglove: Some(args.bind),
        foxglove_public: args.public,
        foxglove_state_hz: args.state_hz,
        mcap_frame_hz: args.frame_hz,
        mcap_raw_frame_hz: 0.0,
        mcap_tf_hz: args.tf_hz,
        jpeg_quality: args.jpeg_quality,
        namespace: args.namespace.clone(),
        calib: args.calib.clone(),
        until_task_end: args.until_task_end,
        heartbeat: args.heartbeat,
    };
    record(config, &record_args)
}

/// Starts the live server of `--foxglove`, refusing an address beyond loopback unless asked.
fn live_server(args: &RecordArgs) -> anyhow::Result<Option<LiveServer>> {
    let Some(bind) = args.foxglove else {
        return Ok(None);
    };
    if !bind.ip().is_loopback() && !args.foxglove_public {
        return Err(anyhow!(
            "--foxglove {bind}: not a loopback address, and the Foxglove protocol has no authentication; add --foxglove-public (rexarm foxglove: --public) to serve the cell to anyone who reaches {bind}"
        ));
    }
    let hz = args.foxglove_state_hz;
    if hz.is_nan() || hz <= 0.0 {
        return Err(anyhow!("--foxglove-state-hz {hz}: not above 0"));
    }
    let server = LiveServer::start(bind, &format!("rexarm {}", args.namespace), hz)?;
    Ok(Some(server))
}

/// Makes `dir` and proves it writable, before anything is subscribed.
fn writable_dir(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("--out {}: cannot create the directory", dir.display()))?;
    let probe = dir.join(".rexarm-record-probe");
    std::fs::write(&probe, b"")
        .with_context(|| format!("--out {}: cannot write into the directory", dir.display()))?;
    std::fs::remove_file(&probe)
        .with_context(|| format!("--out {}: cannot remove {}", dir.display(), probe.display()))?;
    Ok(())
}

fn write(dir: &Path, name: &str, text: &str) -> anyhow::Result<()> {
    let path = dir.join(name);
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
}

/// The calibration that draws the boxes: `--calib`, else automatic from the first frame (then
/// the last), else none (with the reason).
fn drawing_calibration(
    cell: &rt_config::CellConfig,
    preset: Option<Calibration>,
    seen: &listen::Seen,
) -> (Option<Calibration>, String) {
    if let Some(cal) = preset {
        let how = format!("{} (--calib)", cal.describe());
        return (Some(cal), how);
    }
    let mut why = String::from("no camera frame recorded");
    for frame in [&seen.first_frame, &seen.last_frame].into_iter().flatten() {
        let inputs = vision::auto::AutoInputs::from_config(
            cell,
            None,
            None,
            vision::calibration::utc_now(),
            vec![format!("camera/frame seq {}", frame.seq)],
        );
        match vision::auto::auto_calibrate(vision::FrameRef::from_camera_frame(frame), &inputs) {
            Ok((cal, _)) => {
                let how = format!("{} (automatic, frame {})", cal.describe(), frame.seq);
                return (Some(cal), how);
            }
            Err(e) => why = format!("automatic calibration failed on frame {}: {e}", frame.seq),
        }
    }
    (None, why)
}

/// The MCAP's settings, recorded in its `rexarm` metadata too.
fn mcap_options(
    cell: &rt_config::CellConfig,
    config: &Path,
    args: &RecordArgs,
    calibration: Option<Calibration>,
) -> crate::mcap::RecorderOptions {
    let metadata = BTreeMap::from([
        (
            "rexarm_version".to_owned(),
            env!("CARGO_PKG_VERSION").to_owned(),
        ),
        ("namespace".to_owned(), args.namespace.clone()),
        ("config".to_owned(), config.display().to_string()),
        ("jpeg_frame_hz".to_owned(), args.mcap_frame_hz.to_string()),
        (
            "raw_frame_hz".to_owned(),
            args.mcap_raw_frame_hz.to_string(),
        ),
        ("tf_hz".to_owned(), args.mcap_tf_hz.to_string()),
        ("jpeg_quality".to_owned(), args.jpeg_quality.to_string()),
        (
            "annotations".to_owned(),
            calibration.as_ref().map_or_else(
                || "squares at the detected centres (no --calib)".to_owned(),
                |c| format!("top faces projected with {}", c.describe()),
            ),
        ),
    ]);
    crate::mcap::RecorderOptions {
        arm: cell.arm().clone(),
        block_size_mm: cell.blocks().size_mm,
        transforms_hz: args.mcap_tf_hz,
        calibration,
        metadata,
    }
}

/// `rexarm record`.
pub fn record(config: &Path, args: &RecordArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    let names = ServiceNames::new(&args.namespace).map_err(|e| anyhow!("--namespace: {e}"))?;
    let preset = match &args.calib {
        Some(path) => Some(
            Calibration::load(path)
                .with_context(|| format!("--calib {}: loading the calibration", path.display()))?,
        ),
        None => None,
    };
    for (flag, hz) in [
        ("--mcap-frame-hz", args.mcap_frame_hz),
        ("--mcap-raw-frame-hz", args.mcap_raw_frame_hz),
        ("--mcap-tf-hz", args.mcap_tf_hz),
    ] {
        if !(0.0..=1000.0).contains(&hz) {
            return Err(anyhow!("{flag} {hz}: outside 0 ..= 1000").into());
        }
    }
    if let Some(out) = &args.out {
        writable_dir(out)?;
    }
    // Before any thread starts (the writer, the live server's runtime): they inherit the mask.
    proc_shell::keep_off_the_servo_core(&cell, "rexarm record");
    let live = live_server(args)?;
    let url = live.as_ref().map(LiveServer::url);
    let mut tap = if args.mcap.is_some() || live.is_some() {
        Some(mcap_tap::Tap::start(
            args.mcap.as_deref(),
            live,
            mcap_options(&cell, config, args, preset.clone()),
            &mcap_tap::FrameRates {
                // Raw frames are for the file only.
                raw_hz: if args.mcap.is_some() {
                    args.mcap_raw_frame_hz
                } else {
                    0.0
                },
                jpeg_hz: args.mcap_frame_hz,
                jpeg_quality: args.jpeg_quality,
            },
        )?)
    } else {
        None
    };
    let into: Vec<String> = [&args.out, &args.mcap]
        .into_iter()
        .flatten()
        .map(|p| p.display().to_string())
        .chain(url)
        .collect();
    let period_ns = u64::from(cell.realtime().period_us) * 1000;
    let how = listen::Listen {
        into: into.join(" and "),
        until_task_end: args.until_task_end,
        keep_rows: args.out.is_some(),
        tap: tap.as_mut(),
        heartbeat: args.heartbeat,
    };
    let seen = listen::listen(&names, period_ns, how);
    let mcap_text = tap.map(mcap_tap::Tap::finish).transpose();
    let (seen, mcap_text) = (seen?, mcap_text?);
    let r = &seen.recorded;
    eprintln!(
        "rexarm record: stopping after {:.1} s: {} arm states, {} task changes; writing {}",
        seen.elapsed.as_secs_f64(),
        r.tracker.samples,
        r.task.len(),
        into.join(" and ")
    );
    let mut text = match &args.out {
        Some(out) => finish(&cell, out, preset, &seen)?,
        None => format!(
            "recorded {:.1} s: {} arm states ({} lost between polls, {} invalid), {} task changes",
            seen.elapsed.as_secs_f64(),
            r.tracker.samples,
            r.tracker.lost_samples,
            seen.invalid,
            r.task.len()
        ),
    };
    if let Some(m) = mcap_text {
        text = format!("{text}\n{m}");
    }
    if r.tracker.samples == 0 {
        return Err(anyhow!("{text}\nnothing was published on arm/state while recording").into());
    }
    Ok(text)
}

/// Writes every file of a recording and says what was written.
fn finish(
    cell: &rt_config::CellConfig,
    out: &Path,
    preset: Option<Calibration>,
    seen: &listen::Seen,
) -> anyhow::Result<String> {
    let r = &seen.recorded;
    let origin = r.origin_ns();
    let mut text = String::new();
    write(out, "joints.csv", &data::joints_csv(&r.joints, origin))?;
    write(out, "task.csv", &data::task_csv(&r.task, origin))?;
    let _ = writeln!(
        text,
        "recorded {:.1} s on {}: {} arm states ({} lost between polls, {} not kept, {} invalid), {} task changes",
        seen.elapsed.as_secs_f64(),
        out.display(),
        r.joints.len(),
        r.tracker.lost_samples,
        seen.not_kept,
        seen.invalid,
        r.task.len()
    );
    let mut missing = Vec::new();
    if r.joints.is_empty() {
        missing.push("no arm/state sample: joints.png, gripper_path.png and jitter.png not drawn (is servo_loop running on this namespace?)".to_owned());
    } else {
        pictures::joints_png(&out.join("joints.png"), r)?;
        pictures::gripper_path_png(&out.join("gripper_path.png"), cell.arm(), r)?;
        let lateness = data::lateness(r);
        pictures::jitter_png(&out.join("jitter.png"), &lateness)?;
        let f = &lateness.figures;
        let us = |v: Option<u64>| v.map_or(f64::NAN, |ns| ns as f64 / 1e3);
        let _ = writeln!(
            text,
            "servo loop wake-up lateness: p50 {:.1} us, p99 {:.1} us, max {:.1} us over {} cycles; {} late cycles",
            us(f.p50_ns),
            us(f.p99_ns),
            us(f.max_ns),
            f.count,
            f.overruns
        );
    }
    match &seen.last_frame {
        Some(frame) => {
            let (cal, how) = drawing_calibration(cell, preset, seen);
            let blocks = seen.last_blocks.as_ref().map_or_else(Vec::new, |b| {
                pictures::overlay_blocks(b, cell.blocks().size_mm, cal.as_ref())
            });
            pictures::final_frame_png(&out.join("final_frame.png"), frame, &blocks)?;
            let of_frame = seen.last_blocks.as_ref().map_or_else(
                || "no detections".to_owned(),
                |b| format!("detections of frame {}", b.frame_seq),
            );
            let _ = writeln!(
                text,
                "final frame {}: {} blocks drawn ({of_frame}); boxes from {how}",
                frame.seq,
                blocks.len()
            );
        }
        None => missing.push("no camera frame: final_frame.png not drawn".to_owned()),
    }
    for m in &missing {
        let _ = writeln!(text, "{m}");
    }
    let _ = write!(
        text,
        "files: joints.csv task.csv{}{}",
        if r.joints.is_empty() {
            ""
        } else {
            " joints.png gripper_path.png jitter.png"
        },
        if seen.last_frame.is_some() {
            " final_frame.png"
        } else {
            ""
        }
    );
    Ok(text)
}
