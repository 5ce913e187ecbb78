//! camera_ingest: Kinect frames from one of three sources, published on `camera/frame`.
//!
//! - [`Source`] is the one interface: fill a caller-provided (loaned) frame in place and say
//!   what happened ([`Fill`]). Three implement it: [`VirtualSource`] (the virtual cell's
//!   `sim/kinect`), [`FreenectSource`] (a Kinect v1 through libfreenect's sync API, or fakenect's
//!   replay of a recording through the same API) and [`FilesSource`] (a directory of PNG pairs,
//!   raw 11-bit or armlab depth).
//! - [`shell::run`] drives a source at `[camera] rate_hz` (absolute-deadline timer) or at the
//!   source's own pace, loans each frame from shared memory, stamps `seq`/`stamp_ns`/`source`,
//!   publishes, counts dropped frames ([`core::IngestCore`], a pure core on an injected clock),
//!   logs a summary every 5 s, and can record what it publishes ([`record::Recorder`]).
#![warn(missing_docs)]

mod cli;
pub mod core;
pub mod depth;
pub mod files;
pub mod freenect;
pub mod png_io;
pub mod record;
pub mod shell;
pub mod source;
pub mod virtual_source;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use rt_config::CellConfig;
use shared_types::FrameSource;
use shared_types::services::ServiceNames;

pub use cli::{Cli, DepthFormatArg, SourceKind};
pub use files::FilesSource;
pub use freenect::FreenectSource;
use proc_shell::Failure;
pub use source::{Fill, FrameMeta, Pace, Source, SourceError};
pub use virtual_source::VirtualSource;

use shell::{ShellError, ShellOptions, Stopped};

/// Runs the process; returns its exit status (0 clean stop, 1 config or input error, 2 runtime
/// failure). Logs go to stderr (`RUST_LOG`, default `info`).
pub fn run(cli: &Cli) -> ExitCode {
    proc_shell::run_process("camera_ingest", || run_inner(cli))
}

impl From<ShellError> for Failure {
    fn from(e: ShellError) -> Self {
        if e.is_input_error() {
            Self::input(e)
        } else {
            Self::runtime(e)
        }
    }
}

/// The frames directory: `--files-dir`, else `[camera] files_dir` relative to the config file.
fn files_dir(cli: &Cli, config: &CellConfig) -> Result<PathBuf, Failure> {
    cli.files_dir
        .clone()
        .or_else(|| config.camera_files_dir())
        .ok_or_else(|| {
            Failure::input(format!(
                "source `files` needs a frames directory: give --files-dir DIR or set camera.files_dir in {}",
                config.path().display()
            ))
        })
}

fn run_inner(cli: &Cli) -> Result<(), Failure> {
    let config = CellConfig::load(&cli.config).map_err(Failure::input)?;
    let names = ServiceNames::new(&cli.namespace).map_err(Failure::input)?;
    let camera = &config.file().camera;
    let kind = cli.source.unwrap_or(camera.source.into());
    let period_ns = 1_000_000_000 / u64::from(camera.rate_hz.max(1));
    let node = proc_shell::node().map_err(Failure::runtime)?;
    // iceoryx2 installs its SIGINT/SIGTERM handler on the first termination check: do it now,
    // before `ready:`, so that a signal from then on stops the process cleanly.
    if shell::termination_requested(&node) {
        return Ok(());
    }
    let mut source: Box<dyn Source> = match kind {
        SourceKind::Virtual => Box::new(VirtualSource::open(&node, &names)?),
        SourceKind::Freenect => {
            // Under fakenect the frames are a replay, and say so.
            let code = if std::env::var_os("FAKENECT_PATH").is_some() {
                FrameSource::Recording
            } else {
                FrameSource::Kinect
            };
            let wait = Duration::from_nanos(period_ns * 3 / 4);
            Box::new(FreenectSource::open(cli.kinect_index, wait, code)?)
        }
        SourceKind::Files => {
            let dir = files_dir(cli, &config)?;
            Box::new(FilesSource::open(
                &dir,
                cli.depth_format.format(),
                cli.looping,
            )?)
        }
    };
    let output = shell::open_output(&node, &names)?;
    let recorder = cli
        .record
        .as_deref()
        .map(record::Recorder::create)
        .transpose()
        .map_err(|e| Failure::from(ShellError::from(e)))?;
    tracing::info!(
        "ready: camera_ingest publishing `{}` from source `{}` at {} Hz{}",
        output.service,
        source.name(),
        camera.rate_hz,
        cli.record
            .as_ref()
            .map(|d| format!(", recording into {}", d.display()))
            .unwrap_or_default()
    );
    let options = ShellOptions {
        period_ns,
        max_frames: cli.frames,
        summary_every_ns: shell::SUMMARY_EVERY_NS,
    };
    let report = shell::run(&node, &output, source.as_mut(), recorder, &options)?;
    let why = match report.stopped {
        Stopped::Signal => "signal",
        Stopped::FrameLimit => "frame limit",
        Stopped::EndOfSource => "end of source",
    };
    let c = report.counters;
    tracing::info!(
        published = c.published,
        dropped = c.dropped(),
        late = c.late,
        gaps = c.gaps,
        rejected = c.rejected,
        recorded = report.recorded.map_or(0, |r| r.written),
        recorder_skipped = report.recorded.map_or(0, |r| r.skipped),
        "stopped: {why}"
    );
    Ok(())
}

impl From<SourceError> for Failure {
    fn from(e: SourceError) -> Self {
        ShellError::from(e).into()
    }
}
