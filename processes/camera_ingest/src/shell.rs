//! The process shell: drives a [`Source`], publishes `camera/frame` zero-copy, counts, records.

use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use rt_config::timer::{PeriodicTimer, monotonic_ns};
use shared_types::services::{self, ServiceNames};
use shared_types::{CameraFrameV1, ProcessKind};

use crate::core::{Counters, IngestCore};
use crate::record::{RecordError, RecordSummary, Recorder};
use crate::source::{Fill, Pace, Source, SourceError};

/// How often the shell logs a summary.
pub const SUMMARY_EVERY_NS: u64 = 5_000_000_000;

/// The camera/frame publisher of one namespace, with its service name for errors.
#[derive(Debug)]
pub struct FrameOutput {
    /// The publisher.
    pub publisher: Publisher<ipc::Service, CameraFrameV1, ()>,
    /// The process's heartbeat, sent from the frame loop.
    pub heartbeat: proc_shell::Heartbeat,
    /// The full service name.
    pub service: String,
}

/// What the shell does besides publishing.
#[derive(Debug, Clone)]
pub struct ShellOptions {
    /// Nominal frame period (`[camera] rate_hz`), ns.
    pub period_ns: u64,
    /// Stop after publishing this many frames.
    pub max_frames: Option<u64>,
    /// Summary log period, ns.
    pub summary_every_ns: u64,
}

/// Why the shell stopped (all clean).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stopped {
    /// SIGINT or SIGTERM.
    Signal,
    /// `--frames N` reached.
    FrameLimit,
    /// The source ended (a recording played once).
    EndOfSource,
}

/// The outcome of a clean run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunReport {
    /// Why it stopped.
    pub stopped: Stopped,
    /// Totals.
    pub counters: Counters,
    /// What the recorder wrote, if recording.
    pub recorded: Option<RecordSummary>,
}

/// The shell failed.
#[derive(Debug, thiserror::Error)]
pub enum ShellError {
    /// The source failed.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// iceoryx2 refused an operation on camera/frame.
    #[error("camera/frame `{service}`: {what}: {reason}")]
    Ipc {
        /// What was attempted.
        what: &'static str,
        /// The service name.
        service: String,
        /// iceoryx2's error.
        reason: String,
    },
    /// The recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The timer could not be made.
    #[error("frame timer: {0}")]
    Timer(#[from] rt_config::timer::TimerError),
}

impl ShellError {
    /// Whether this is bad input (exit status 1) rather than a runtime failure.
    pub fn is_input_error(&self) -> bool {
        match self {
            Self::Source(e) => e.is_input_error(),
            Self::Record(RecordError::Exists { .. }) => true,
            _ => false,
        }
    }
}

/// Opens (or creates) `camera/frame` under `names` and a publisher on it.
pub fn open_output(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
) -> Result<FrameOutput, ShellError> {
    let name = names.camera_frame();
    let ipc = |what, reason: String| ShellError::Ipc {
        what,
        service: name.as_str().to_owned(),
        reason,
    };
    let qos = services::CAMERA_FRAME_QOS;
    let service = qos
        .apply(
            node.service_builder(name)
                .publish_subscribe::<CameraFrameV1>(),
        )
        .open_or_create()
        .map_err(|e| ipc("open service", format!("{e:?}")))?;
    let publisher = qos
        .apply_publisher(service.publisher_builder())
        .create()
        .map_err(|e| ipc("create publisher", format!("{e:?}")))?;
    let heartbeat = proc_shell::Heartbeat::open(node, names, ProcessKind::CameraIngest)
        .map_err(|e| ipc("open the heartbeat", e.to_string()))?;
    Ok(FrameOutput {
        publisher,
        heartbeat,
        service: name.as_str().to_owned(),
    })
}

/// Whether SIGINT or SIGTERM arrived (iceoryx2's node handles both; its handler is installed
/// by the first call).
pub fn termination_requested(node: &Node<ipc::Service>) -> bool {
    node.wait(Duration::ZERO).is_err()
}

/// Runs `source` until a signal, the frame limit or its end: each frame is loaned from
/// `output`, filled in place by the source, stamped, offered to `recorder` and sent.
pub fn run(
    node: &Node<ipc::Service>,
    output: &FrameOutput,
    source: &mut dyn Source,
    mut recorder: Option<Recorder>,
    options: &ShellOptions,
) -> Result<RunReport, ShellError> {
    let pace = source.pace();
    let tick_ns = match pace {
        Pace::Timer => options.period_ns,
        Pace::Source { poll_ns } => poll_ns,
    };
    let mut timer = PeriodicTimer::new(tick_ns)?;
    let mut core = IngestCore::new(
        pace,
        options.period_ns,
        options.summary_every_ns,
        monotonic_ns(),
    );
    let ipc = |what, reason: String| ShellError::Ipc {
        what,
        service: output.service.clone(),
        reason,
    };
    let code = source.frame_source();
    // A loaned, initialised sample the source has not filled yet (kept across empty polls, so
    // polling costs no 1.5 MB initialisation).
    let mut pending = None;
    let mut loops = 0u64;
    let stopped = loop {
        if termination_requested(node) {
            break Stopped::Signal;
        }
        loops += 1;
        output.heartbeat.tick(loops);
        let tick = timer.wait();
        if pace == Pace::Timer {
            core.on_missed_deadlines(tick.missed);
        }
        let mut sample = match pending.take() {
            Some(sample) => sample,
            None => {
                let uninit = output
                    .publisher
                    .loan_uninit()
                    .map_err(|e| ipc("loan", format!("{e:?}")))?;
                CameraFrameV1::init_sample(uninit, 0, 0, code)
            }
        };
        let filled = match source.fill(&mut sample) {
            Err(e) if e.is_frame_error() => {
                core.on_rejected();
                tracing::warn!(rejected = core.counters().rejected, "{e}");
                Fill::NotYet
            }
            other => other?,
        };
        match filled {
            Fill::Frame(meta) => {
                let stamp = core.on_frame(monotonic_ns(), meta);
                sample.seq = stamp.seq;
                sample.stamp_ns = stamp.stamp_ns;
                sample.source = code.code();
                if let Some(recorder) = recorder.as_mut() {
                    recorder.offer(&sample);
                }
                sample.send().map_err(|e| ipc("send", format!("{e:?}")))?;
                if options.max_frames.is_some_and(|n| stamp.seq >= n) {
                    break Stopped::FrameLimit;
                }
            }
            Fill::NotYet => {
                core.on_empty(monotonic_ns());
                pending = Some(sample);
            }
            Fill::End => break Stopped::EndOfSource,
        }
        if let Some(s) = core.summary(monotonic_ns()) {
            tracing::info!(
                source = source.name(),
                published = s.totals.published,
                rate_hz = format_args!("{:.1}", s.rate_hz),
                window_dropped = s.window_dropped,
                late = s.totals.late,
                gaps = s.totals.gaps,
                rejected = s.totals.rejected,
                recorder_skipped = recorder.as_ref().map_or(0, Recorder::skipped),
                "summary"
            );
        }
    };
    let recorded = recorder.map(Recorder::finish).transpose()?;
    Ok(RunReport {
        stopped,
        counters: core.counters(),
        recorded,
    })
}
