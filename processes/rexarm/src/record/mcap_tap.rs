//! `rexarm record --mcap FILE` and `--foxglove ADDR`: the polling loop hands each sample to a
//! writer thread, which encodes the JPEGs and the JSON once and writes them to the file and to
//! the live server's clients, so the loop that drains `arm/state` every 2 ms never waits on
//! OpenCV, zstd, the disk or a client.
//!
//! Frames travel in a small pool of boxes: when the writer is behind and no box is free, the
//! frame is left out of the file and counted, never queued without bound.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;

use anyhow::{Context, anyhow};
use crossbeam::channel::{self, Receiver, Sender, TrySendError};
use shared_types::{
    ArmStateV1, ArmStatusV2, BlockDetectionsV1, CameraFrameV1, FRAME_HEIGHT, FrameSource,
    TaskStatusV2,
};

use crate::live::{LiveServer, LiveStats};
use crate::mcap::{
    Decimator, JsonChannel, JsonEncoder, JsonMessage, McapRecorder, RecorderOptions, Sample,
    WriteStats,
};

/// Frames in flight between the loop and the writer (1.5 MB each).
pub const FRAME_POOL: usize = 4;
/// Samples queued for the writer at most (about 20 s of the set's traffic).
pub const QUEUE: usize = 1 << 15;

/// One sample for the writer.
#[derive(Debug)]
pub enum Item {
    /// `arm/state`.
    State(Box<ArmStateV1>),
    /// `arm/status`.
    Status(Box<ArmStatusV2>),
    /// `task/status`.
    Task(Box<TaskStatusV2>),
    /// `vision/blocks`.
    Blocks(Box<BlockDetectionsV1>),
    /// `sim/truth`.
    Truth(Box<BlockDetectionsV1>),
    /// `camera/frame`, in a box of the pool: whether to keep it raw, whether as a JPEG.
    Frame(Box<CameraFrameV1>, bool, bool),
}

/// How many camera frames a second go into the file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameRates {
    /// Raw frames (`/raw/camera/frame`, what a replay publishes), at most.
    pub raw_hz: f64,
    /// JPEG frames (`/camera/rgb`), at most.
    pub jpeg_hz: f64,
    /// Their JPEG quality, 1 ..= 100.
    pub jpeg_quality: u8,
}

/// What the writer thread reports at the end.
#[derive(Debug)]
pub struct WriterReport {
    /// Per channel of the file.
    pub stats: Option<WriteStats>,
    /// What the live server sent, and where it listened.
    pub live: Option<LiveReport>,
    /// Frames whose JPEG failed (written raw only).
    pub jpeg_failures: u64,
}

/// What the live server sent, and the URL it listened on.
type LiveReport = (String, LiveStats);

/// Where the writer thread puts each sample.
struct Outputs {
    encoder: JsonEncoder,
    mcap: Option<McapRecorder<BufWriter<File>>>,
    live: Option<LiveServer>,
}

impl Outputs {
    /// Whether a frame's JPEG is wanted: always for the file, for the live server only while a
    /// client watches the camera.
    fn want_jpeg(&self) -> bool {
        self.mcap.is_some()
            || self
                .live
                .as_ref()
                .is_some_and(|l| l.watched(JsonChannel::CameraRgb))
    }

    fn put(
        &mut self,
        sample: Sample<'_>,
        raw: bool,
        json: &mut Vec<JsonMessage>,
    ) -> anyhow::Result<()> {
        json.clear();
        self.encoder.encode(sample, json);
        if let Some(m) = &mut self.mcap {
            m.write(sample, raw, json)?;
        }
        if let Some(l) = &mut self.live {
            l.log(json);
        }
        Ok(())
    }

    fn finish(self) -> anyhow::Result<(Option<WriteStats>, Option<LiveReport>)> {
        let live = self.live.map(|l| {
            let url = l.url();
            (url, l.stop())
        });
        let stats = self.mcap.map(|m| m.finish()).transpose()?.map(|(s, _)| s);
        Ok((stats, live))
    }
}

/// How the loop feeds the writer.
#[derive(Debug)]
pub struct Tap {
    path: Option<PathBuf>,
    tx: Option<Sender<Item>>,
    pool: Receiver<Box<CameraFrameV1>>,
    raw_frames: Decimator,
    images: Decimator,
    writer: Option<JoinHandle<anyhow::Result<WriterReport>>>,
    /// Frames left out because every box was in use.
    pub frames_dropped: u64,
    /// Samples not written because the queue was full or the writer had stopped.
    pub lost: u64,
}

/// Encodes RGB bytes as a JPEG of `quality`.
pub fn jpeg(rgb: &[u8], quality: u8, scratch: &mut Vec<u8>) -> Result<Vec<u8>, String> {
    vision::jpeg::encode_rgb(rgb, FRAME_HEIGHT as i32, i32::from(quality), scratch)
        .map_err(|e| e.to_string())
}

fn write_all(
    mut out: Outputs,
    rx: &Receiver<Item>,
    pool: &Sender<Box<CameraFrameV1>>,
    jpeg_quality: u8,
) -> anyhow::Result<WriterReport> {
    let mut scratch = Vec::new();
    let mut json = Vec::new();
    let mut jpeg_failures = 0;
    for item in rx {
        match item {
            Item::State(s) => out.put(Sample::State(&s), true, &mut json)?,
            Item::Status(s) => out.put(Sample::Status(&s), true, &mut json)?,
            Item::Task(s) => out.put(Sample::Task(&s), true, &mut json)?,
            Item::Blocks(d) => out.put(Sample::Blocks(&d), true, &mut json)?,
            Item::Truth(d) => out.put(Sample::Truth(&d), true, &mut json)?,
            Item::Frame(f, raw, as_jpeg) => {
                let image =
                    (as_jpeg && out.want_jpeg()).then(|| jpeg(&f.rgb, jpeg_quality, &mut scratch));
                jpeg_failures += u64::from(matches!(image, Some(Err(_))));
                let image = image.and_then(Result::ok);
                out.put(Sample::Frame(&f, image.as_deref()), raw, &mut json)?;
                // The loop may have finished and dropped the pool: the box is then freed here.
                let _ = pool.try_send(f);
            }
        }
    }
    let (stats, live) = out.finish()?;
    Ok(WriterReport {
        stats,
        live,
        jpeg_failures,
    })
}

impl Tap {
    /// Creates the file at `path` (when given) and starts the writer with the live server (when
    /// given). The file's header and channels are written now, so an unwritable path fails
    /// before anything is subscribed.
    pub fn start(
        path: Option<&Path>,
        live: Option<LiveServer>,
        options: RecorderOptions,
        rates: &FrameRates,
    ) -> anyhow::Result<Self> {
        let jpeg_quality = rates.jpeg_quality;
        let mcap = match path {
            Some(path) => {
                let file = File::create(path).with_context(|| {
                    format!("--mcap {}: cannot create the file", path.display())
                })?;
                let recorder = McapRecorder::new(BufWriter::new(file), options.clone())
                    .with_context(|| format!("--mcap {}", path.display()))?;
                Some(recorder)
            }
            None => None,
        };
        let out = Outputs {
            encoder: options.encoder(),
            mcap,
            live,
        };
        let (tx, rx) = channel::bounded(QUEUE);
        let (pool_tx, pool) = channel::bounded(FRAME_POOL);
        for _ in 0..FRAME_POOL {
            let _ = pool_tx.try_send(CameraFrameV1::new_boxed(0, 0, FrameSource::VirtualCell));
        }
        let writer = std::thread::Builder::new()
            .name("mcap-writer".to_owned())
            .spawn(move || write_all(out, &rx, &pool_tx, jpeg_quality))
            .context("starting the MCAP writer thread")?;
        Ok(Self {
            path: path.map(Path::to_owned),
            tx: Some(tx),
            pool,
            raw_frames: Decimator::at_hz(rates.raw_hz),
            images: Decimator::at_hz(rates.jpeg_hz),
            writer: Some(writer),
            frames_dropped: 0,
            lost: 0,
        })
    }

    /// Queues one sample (counted as lost when it cannot be).
    pub fn send(&mut self, item: Item) {
        let sent = self.tx.as_ref().map(|tx| tx.try_send(item));
        if !matches!(sent, Some(Ok(()))) {
            self.lost += 1;
        }
    }

    /// Takes a frame if a frame rate keeps it and a box is free.
    pub fn frame(&mut self, f: &CameraFrameV1) {
        let raw = self.raw_frames.take(f.stamp_ns);
        let image = self.images.take(f.stamp_ns);
        if !raw && !image {
            return;
        }
        let Ok(mut dst) = self.pool.try_recv() else {
            self.frames_dropped += 1;
            return;
        };
        dst.seq = f.seq;
        dst.stamp_ns = f.stamp_ns;
        dst.width = f.width;
        dst.height = f.height;
        dst.source = f.source;
        dst.pad = f.pad;
        dst.rgb.copy_from_slice(&f.rgb);
        dst.depth_raw.copy_from_slice(&f.depth_raw);
        match self
            .tx
            .as_ref()
            .map(|tx| tx.try_send(Item::Frame(dst, raw, image)))
        {
            Some(Ok(())) => {}
            Some(Err(TrySendError::Full(_) | TrySendError::Disconnected(_))) | None => {
                self.lost += 1;
            }
        }
    }

    /// Closes the queue, lets the writer write what is queued, finish the file and stop the
    /// live server, and says what each holds or sent.
    pub fn finish(mut self) -> anyhow::Result<String> {
        drop(self.tx.take());
        let what = self.path.as_ref().map_or_else(
            || "--foxglove".to_owned(),
            |p| format!("--mcap {}", p.display()),
        );
        let report = self
            .writer
            .take()
            .ok_or_else(|| anyhow!("the MCAP writer was already joined"))?
            .join()
            .map_err(|_| anyhow!("the MCAP writer thread panicked"))?
            .context(what)?;
        let mut lines = Vec::new();
        if let (Some(path), Some(stats)) = (&self.path, &report.stats) {
            let bytes = std::fs::metadata(path).map_or(0, |m| m.len());
            let total: u64 = stats.channels.iter().map(|c| c.messages).sum();
            let per: Vec<String> = stats
                .channels
                .iter()
                .map(|c| {
                    let mb = c.bytes as f64 / 1e6;
                    if mb >= 0.1 {
                        format!("{} {} ({mb:.1} MB)", c.topic, c.messages)
                    } else {
                        format!("{} {}", c.topic, c.messages)
                    }
                })
                .collect();
            lines.push(format!(
                "mcap {}: {:.1} MB, {total} messages (before compression: {}); {} stamps older than their channel's last",
                path.display(),
                bytes as f64 / 1e6,
                per.join(", "),
                stats.clamped
            ));
        }
        if let Some((url, live)) = &report.live {
            lines.push(format!(
                "foxglove {url}: {} messages sent to subscribed clients, {} made while nobody watched their channel, {} arm states left out by the live rate",
                live.sent, live.unwatched, live.decimated
            ));
        }
        lines.push(format!(
            "{} frames left out (writer behind), {} samples lost (queue), {} JPEG failures",
            self.frames_dropped, self.lost, report.jpeg_failures
        ));
        Ok(lines.join("\n"))
    }
}
