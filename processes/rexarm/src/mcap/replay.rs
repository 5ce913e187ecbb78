//! `rexarm replay FILE`: publishes a recording's raw samples on iceoryx2 again, at the recorded
//! pace, so the operator panel and the block detector run on a recorded run.
//!
//! The whole file is read and checked first (structure, CRCs, every raw channel's type and
//! size, every message's size and fields): a file that fails publishes nothing. Then the
//! samples go out in the order the recorder received them, each when its log time (scaled by
//! `--speed`, never earlier than the one before) comes, and each checked again in the loaned
//! sample before it is sent. Commands (`arm/trajectory`, `arm/command`, `gripper/action`) are
//! never recorded, so a replay can move no arm; it refuses a namespace whose services already
//! have a publisher (a live set).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use clap::Args;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::{PortFactory, ServiceName, ipc};
use shared_types::services::{Qos, ServiceNames};
use shared_types::{ArmStateV1, ArmStatusV2, BlockDetectionsV1, CameraFrameV1, TaskStatusV2};

use super::raw::{RawKind, RawSample, fill_from};
use super::reader::{RawReader, Survey};
use crate::CliError;

/// Arguments of `rexarm replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording (`rexarm record --mcap FILE`).
    pub file: PathBuf,
    /// iceoryx2 service namespace to publish under (one no live set uses).
    #[arg(long, env = "REXARM_NAMESPACE", default_value = ServiceNames::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// Pace: 1 as recorded, 2 twice as fast, 0.5 half (0.01 ..= 100).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// A service not to publish, e.g. `--skip vision/blocks` to let a live block_detector
    /// fill it from the replayed frames (repeatable).
    #[arg(long, value_name = "SERVICE")]
    pub skip: Vec<String>,
}

type Port<T> = Publisher<ipc::Service, T, ()>;

/// One publisher per replayed service.
#[derive(Debug, Default)]
struct Ports {
    state: Option<Port<ArmStateV1>>,
    status: Option<Port<ArmStatusV2>>,
    task: Option<Port<TaskStatusV2>>,
    frame: Option<Port<CameraFrameV1>>,
    blocks: Option<Port<BlockDetectionsV1>>,
    truth: Option<Port<BlockDetectionsV1>>,
}

fn open<T: RawSample>(
    node: &iceoryx2::node::Node<ipc::Service>,
    name: &ServiceName,
    qos: Qos,
) -> anyhow::Result<Port<T>> {
    let service = qos
        .apply(node.service_builder(name).publish_subscribe::<T>())
        .open_or_create()
        .map_err(|e| anyhow!("service {name}: {e:?}"))?;
    let live = service.dynamic_config().number_of_publishers();
    if live > 0 {
        bail!(
            "{name} already has {live} publisher(s): a set runs on this namespace; replay into a namespace of its own (--namespace)"
        );
    }
    qos.apply_publisher(service.publisher_builder())
        .create()
        .map_err(|e| anyhow!("publishing on {name}: {e:?}"))
}

/// Copies `bytes` into a loaned sample, checks it there and sends it; a sample that fails the
/// check is dropped unsent.
fn send<T: RawSample>(port: &Port<T>, bytes: &[u8], kind: RawKind) -> anyhow::Result<()> {
    let mut sample = port
        .loan_uninit()
        .map_err(|e| anyhow!("loaning a {} sample: {e:?}", kind.type_name()))?;
    fill_from(bytes, sample.payload_mut(), kind.type_name())?;
    // SAFETY: `fill_from` succeeded, so it copied a whole `T` of valid bytes into the payload.
    let sample = unsafe { sample.assume_init() };
    sample
        .send()
        .map_err(|e| anyhow!("sending on {}: {e:?}", kind.service()))?;
    Ok(())
}

impl Ports {
    fn open(
        node: &iceoryx2::node::Node<ipc::Service>,
        names: &ServiceNames,
        kinds: &[RawKind],
    ) -> anyhow::Result<Self> {
        let mut ports = Self::default();
        for &kind in kinds {
            let name = names.resolve(kind.service())?;
            let qos = kind.qos();
            match kind {
                RawKind::ArmState => ports.state = Some(open(node, &name, qos)?),
                RawKind::ArmStatus => ports.status = Some(open(node, &name, qos)?),
                RawKind::TaskStatus => ports.task = Some(open(node, &name, qos)?),
                RawKind::CameraFrame => ports.frame = Some(open(node, &name, qos)?),
                RawKind::VisionBlocks => ports.blocks = Some(open(node, &name, qos)?),
                RawKind::SimTruth => ports.truth = Some(open(node, &name, qos)?),
            }
        }
        Ok(ports)
    }

    /// Publishes one sample of `kind`; `false` when the service is not replayed.
    fn publish(&self, kind: RawKind, bytes: &[u8]) -> anyhow::Result<bool> {
        fn on<T: RawSample>(port: Option<&Port<T>>, b: &[u8], k: RawKind) -> anyhow::Result<bool> {
            port.map(|p| send(p, b, k)).transpose().map(|r| r.is_some())
        }
        match kind {
            RawKind::ArmState => on(self.state.as_ref(), bytes, kind),
            RawKind::ArmStatus => on(self.status.as_ref(), bytes, kind),
            RawKind::TaskStatus => on(self.task.as_ref(), bytes, kind),
            RawKind::CameraFrame => on(self.frame.as_ref(), bytes, kind),
            RawKind::VisionBlocks => on(self.blocks.as_ref(), bytes, kind),
            RawKind::SimTruth => on(self.truth.as_ref(), bytes, kind),
        }
    }
}

/// The replayed services: those the file holds, less `--skip`.
fn replayed_kinds(survey: &Survey, skip: &[String]) -> anyhow::Result<Vec<RawKind>> {
    for s in skip {
        if RawKind::of_service(s).is_none() {
            let known: Vec<&str> = RawKind::ALL.iter().map(|k| k.service()).collect();
            bail!("--skip {s}: not a replayed service ({})", known.join(", "));
        }
    }
    Ok(survey
        .per_kind
        .keys()
        .copied()
        .filter(|k| !skip.iter().any(|s| s == k.service()))
        .collect())
}

/// How far into the replay a message of log time `log_ns` is due: its offset from `first_ns`
/// scaled by `speed`, never before `previous` (the recorder's order is kept).
pub fn due_after(first_ns: u64, log_ns: u64, speed: f64, previous: Duration) -> Duration {
    let recorded = Duration::from_nanos(log_ns.saturating_sub(first_ns));
    recorded.div_f64(speed).max(previous)
}

/// `rexarm replay`.
pub fn replay(args: &ReplayArgs) -> Result<String, CliError> {
    if !(0.01..=100.0).contains(&args.speed) {
        return Err(anyhow!("--speed {}: outside 0.01 ..= 100", args.speed).into());
    }
    let names = ServiceNames::new(&args.namespace).map_err(|e| anyhow!("--namespace: {e}"))?;
    let survey = Survey::of_file(&args.file).map_err(anyhow::Error::new)?;
    let kinds = replayed_kinds(&survey, &args.skip)?;
    let node = proc_shell::node().map_err(anyhow::Error::new)?;
    // iceoryx2 installs its SIGINT/SIGTERM handler at the first wait: before `ready:`.
    if node.wait(Duration::ZERO).is_err() {
        return Err(anyhow!("interrupted before the replay started").into());
    }
    let ports = Ports::open(&node, &names, &kinds)?;
    let listed: Vec<String> = survey
        .per_kind
        .iter()
        .map(|(k, n)| format!("{} {n}", k.service()))
        .collect();
    eprintln!(
        "ready: rexarm replay: {} ({}; {:.1} s) on namespace {} at x{}",
        args.file.display(),
        listed.join(", "),
        survey.span_s(),
        names.namespace(),
        args.speed
    );
    play(&node, &ports, &args.file, &survey, args.speed).map_err(CliError::Input)
}

fn play(
    node: &iceoryx2::node::Node<ipc::Service>,
    ports: &Ports,
    file: &Path,
    survey: &Survey,
    speed: f64,
) -> anyhow::Result<String> {
    let first_ns = survey.first_log_ns.unwrap_or(0);
    let start = Instant::now();
    let mut previous = Duration::ZERO;
    let (mut published, mut since_wait) = (0u64, 0u32);
    let mut interrupted = false;
    for message in RawReader::open(file, false)? {
        let m = message?;
        previous = due_after(first_ns, m.log_time_ns, speed, previous);
        let elapsed = start.elapsed();
        if previous > elapsed || since_wait > 256 {
            since_wait = 0;
            if node.wait(previous.saturating_sub(elapsed)).is_err() {
                interrupted = true;
                break;
            }
        }
        since_wait += 1;
        let sent = ports.publish(m.kind, &m.data).with_context(|| {
            format!(
                "{}: {}, message {}",
                file.display(),
                m.kind.topic(),
                m.index
            )
        })?;
        published += u64::from(sent);
    }
    Ok(format!(
        "replayed {published} of {} samples of {} in {:.1} s ({:.1} s recorded, x{speed}){}",
        survey.messages(),
        file.display(),
        start.elapsed().as_secs_f64(),
        survey.span_s(),
        if interrupted {
            "; stopped by a signal"
        } else {
            ""
        }
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn due_times_scale_and_never_go_back() {
        let ms = Duration::from_millis;
        assert_eq!(due_after(1_000, 1_000, 1.0, Duration::ZERO), Duration::ZERO);
        assert_eq!(due_after(0, 20_000_000, 2.0, Duration::ZERO), ms(10));
        // A frame stamped before the state received ahead of it goes out after that state.
        assert_eq!(due_after(0, 5_000_000, 1.0, ms(8)), ms(8));
        assert_eq!(due_after(10, 5, 1.0, Duration::ZERO), Duration::ZERO);
    }

    #[test]
    fn skip_names_a_replayed_service() {
        let survey = Survey {
            per_kind: [(RawKind::ArmState, 3), (RawKind::VisionBlocks, 1)].into(),
            ..Survey::default()
        };
        let kinds = replayed_kinds(&survey, &["vision/blocks".to_owned()]).unwrap_or_default();
        assert_eq!(kinds, vec![RawKind::ArmState]);
        let e = replayed_kinds(&survey, &["arm/command".to_owned()]).err();
        assert!(e.is_some_and(|e| e.to_string().contains("--skip arm/command")));
    }
}
