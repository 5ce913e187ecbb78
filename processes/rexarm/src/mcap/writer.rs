//! Writes a recording: every channel registered up front, each sample as its raw bytes and as
//! Foxglove JSON, log and publish time its CLOCK_MONOTONIC stamp, never going back on a
//! channel.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use kinematics::Arm;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use shared_types::{ArmStateV1, ArmStatusV2, BlockDetectionsV1, CameraFrameV1, TaskStatusV2};
use vision::Calibration;

use super::encode::{JsonEncoder, JsonMessage, Sample};
use super::raw::{RawKind, bytes_of};
use super::{JsonChannel, schemas};

/// Keeps one sample per period of the stamps: the first whose `stamp_ns / period_ns` differs
/// from the last one kept, so a stream denser than the period yields exactly one sample per
/// period, whatever its jitter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decimator {
    period_ns: u64,
    last_bucket: Option<u64>,
}

impl Decimator {
    /// At most `hz` samples a second; 0 keeps none, `f64::INFINITY` every one.
    pub fn at_hz(hz: f64) -> Self {
        let period_ns = if hz <= 0.0 {
            u64::MAX
        } else if hz.is_infinite() {
            0
        } else {
            (1e9 / hz).round() as u64
        };
        Self {
            period_ns,
            last_bucket: None,
        }
    }

    /// Whether the sample of `stamp_ns` is kept (and it counts as kept).
    pub fn take(&mut self, stamp_ns: u64) -> bool {
        match self.period_ns {
            0 => true,
            u64::MAX => false,
            p => {
                let bucket = stamp_ns / p;
                if self.last_bucket == Some(bucket) {
                    false
                } else {
                    self.last_bucket = Some(bucket);
                    true
                }
            }
        }
    }
}

/// How a recording is made.
#[derive(Debug, Clone)]
pub struct RecorderOptions {
    /// The arm whose DH table makes the transforms.
    pub arm: Arm,
    /// A block's side, mm (the cubes of the scenes, the faces of the annotations).
    pub block_size_mm: f64,
    /// `/tf` messages a second at most (decimated from `arm/state`).
    pub transforms_hz: f64,
    /// Projects the detections' top faces into the image (else squares at their centres).
    pub calibration: Option<Calibration>,
    /// Written into the file's `rexarm` metadata record (namespace, settings, ...).
    pub metadata: BTreeMap<String, String>,
}

impl RecorderOptions {
    /// The JSON encoder of these settings.
    pub fn encoder(&self) -> JsonEncoder {
        JsonEncoder::new(
            self.arm.clone(),
            self.block_size_mm,
            self.transforms_hz,
            self.calibration.clone(),
        )
    }
}

/// A recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum McapWriteError {
    /// The mcap writer (or the file under it) failed.
    #[error("writing the MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
}

#[derive(Debug, Clone, Copy, Default)]
struct ChannelState {
    id: u16,
    last_log_ns: u64,
    messages: u64,
    bytes: u64,
}

/// What a recording holds, per channel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelCount {
    /// The channel's topic.
    pub topic: String,
    /// Messages written.
    pub messages: u64,
    /// Their bytes before compression.
    pub bytes: u64,
}

/// What was written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WriteStats {
    /// Per channel, in channel order.
    pub channels: Vec<ChannelCount>,
    /// Samples whose stamp was older than the channel's last, written at that last time.
    pub clamped: u64,
}

/// The MCAP writer of a recording (see the module docs of [`crate::mcap`]).
pub struct McapRecorder<W: Write + Seek> {
    writer: Writer<W>,
    json: [ChannelState; JsonChannel::ALL.len()],
    raw: [ChannelState; RawKind::ALL.len()],
    encoder: JsonEncoder,
    scratch: Vec<JsonMessage>,
    clamped: u64,
}

impl<W: Write + Seek> std::fmt::Debug for McapRecorder<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapRecorder")
            .field("clamped", &self.clamped)
            .finish_non_exhaustive()
    }
}

impl<W: Write + Seek> McapRecorder<W> {
    /// Starts a recording on `out`: header, the `rexarm` metadata, every schema and channel.
    pub fn new(out: W, options: RecorderOptions) -> Result<Self, McapWriteError> {
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            // The recorder shares two cores with the set: compress on the writer's own thread.
            .compression_threads(0)
            .create(out)?;
        writer.write_metadata(&Metadata {
            name: "rexarm".to_owned(),
            metadata: options.metadata.clone(),
        })?;
        let mut json = [ChannelState::default(); JsonChannel::ALL.len()];
        for (state, ch) in json.iter_mut().zip(JsonChannel::ALL) {
            let (name, text) = ch.schema();
            let schema = writer.add_schema(name, "jsonschema", text.as_bytes())?;
            state.id = writer.add_channel(schema, ch.topic(), "json", &BTreeMap::new())?;
        }
        let mut raw = [ChannelState::default(); RawKind::ALL.len()];
        for (state, kind) in raw.iter_mut().zip(RawKind::ALL) {
            let data = schemas::raw_schema(kind.type_name(), kind.size_bytes(), kind.service());
            let schema =
                writer.add_schema(kind.type_name(), schemas::RAW_ENCODING, data.as_bytes())?;
            let metadata = BTreeMap::from([
                ("service".to_owned(), kind.service().to_owned()),
                ("type_name".to_owned(), kind.type_name().to_owned()),
                ("size_bytes".to_owned(), kind.size_bytes().to_string()),
            ]);
            state.id =
                writer.add_channel(schema, &kind.topic(), schemas::RAW_ENCODING, &metadata)?;
        }
        Ok(Self {
            writer,
            json,
            raw,
            encoder: options.encoder(),
            scratch: Vec::new(),
            clamped: 0,
        })
    }

    fn put(
        writer: &mut Writer<W>,
        ch: &mut ChannelState,
        clamped: &mut u64,
        stamp_ns: u64,
        seq: u64,
        data: &[u8],
    ) -> Result<(), McapWriteError> {
        let log_time = if stamp_ns < ch.last_log_ns {
            *clamped += 1;
            ch.last_log_ns
        } else {
            stamp_ns
        };
        ch.last_log_ns = log_time;
        writer.write_to_known_channel(
            &MessageHeader {
                channel_id: ch.id,
                // The publisher's counter, wrapped to MCAP's 32 bits.
                sequence: seq as u32,
                log_time,
                publish_time: log_time,
            },
            data,
        )?;
        ch.messages += 1;
        ch.bytes += data.len() as u64;
        Ok(())
    }

    fn raw(
        &mut self,
        kind: RawKind,
        stamp_ns: u64,
        seq: u64,
        data: &[u8],
    ) -> Result<(), McapWriteError> {
        let state = &mut self.raw[kind as usize];
        Self::put(
            &mut self.writer,
            state,
            &mut self.clamped,
            stamp_ns,
            seq,
            data,
        )
    }

    /// Writes `sample`'s raw bytes (a frame's only when `raw_frame`) and its JSON messages,
    /// already encoded (by [`JsonEncoder::encode`], so a live server can share them).
    pub fn write(
        &mut self,
        sample: Sample<'_>,
        raw_frame: bool,
        json: &[JsonMessage],
    ) -> Result<(), McapWriteError> {
        match sample {
            Sample::State(s) => self.raw(RawKind::ArmState, s.stamp_ns, s.seq, bytes_of(s))?,
            Sample::Status(s) => self.raw(RawKind::ArmStatus, s.stamp_ns, s.seq, bytes_of(s))?,
            Sample::Task(s) => self.raw(RawKind::TaskStatus, s.stamp_ns, s.seq, bytes_of(s))?,
            Sample::Blocks(d) => self.raw(RawKind::VisionBlocks, d.stamp_ns, d.seq, bytes_of(d))?,
            Sample::Truth(d) => self.raw(RawKind::SimTruth, d.stamp_ns, d.seq, bytes_of(d))?,
            Sample::Frame(f, _) if raw_frame => {
                self.raw(RawKind::CameraFrame, f.stamp_ns, f.seq, bytes_of(f))?;
            }
            Sample::Frame(..) => {}
        }
        for m in json {
            let state = &mut self.json[m.channel as usize];
            Self::put(
                &mut self.writer,
                state,
                &mut self.clamped,
                m.stamp_ns,
                m.seq,
                &m.data,
            )?;
        }
        Ok(())
    }

    /// Encodes and writes one sample with the recorder's own encoder.
    fn encode_and_write(&mut self, sample: Sample<'_>, raw: bool) -> Result<(), McapWriteError> {
        let mut json = std::mem::take(&mut self.scratch);
        json.clear();
        self.encoder.encode(sample, &mut json);
        let written = self.write(sample, raw, &json);
        self.scratch = json;
        written
    }

    /// One `arm/state` sample: raw, `/arm/state`, and `/tf` when the decimation keeps it.
    pub fn arm_state(&mut self, s: &ArmStateV1) -> Result<(), McapWriteError> {
        self.encode_and_write(Sample::State(s), true)
    }

    /// One `arm/status` sample: raw and `/arm/status`.
    pub fn arm_status(&mut self, s: &ArmStatusV2) -> Result<(), McapWriteError> {
        self.encode_and_write(Sample::Status(s), true)
    }

    /// One `task/status` sample: raw and `/task/status`.
    pub fn task_status(&mut self, s: &TaskStatusV2) -> Result<(), McapWriteError> {
        self.encode_and_write(Sample::Task(s), true)
    }

    /// One `vision/blocks` sample: raw, `/vision/annotations` and `/vision/blocks`.
    pub fn detections(&mut self, d: &BlockDetectionsV1) -> Result<(), McapWriteError> {
        self.encode_and_write(Sample::Blocks(d), true)
    }

    /// One `sim/truth` sample: raw and `/sim/truth` (half transparent cubes).
    pub fn truth(&mut self, d: &BlockDetectionsV1) -> Result<(), McapWriteError> {
        self.encode_and_write(Sample::Truth(d), true)
    }

    /// One camera frame: raw when `raw`, and `/camera/rgb` when its JPEG is given.
    pub fn frame(
        &mut self,
        f: &CameraFrameV1,
        raw: bool,
        jpeg: Option<&[u8]>,
    ) -> Result<(), McapWriteError> {
        self.encode_and_write(Sample::Frame(f, jpeg), raw)
    }

    /// What was written so far.
    pub fn stats(&self) -> WriteStats {
        let count = |topic: String, s: &ChannelState| ChannelCount {
            topic,
            messages: s.messages,
            bytes: s.bytes,
        };
        let json = JsonChannel::ALL
            .iter()
            .zip(&self.json)
            .map(|(ch, s)| count(ch.topic().to_owned(), s));
        let raw = RawKind::ALL
            .iter()
            .zip(&self.raw)
            .map(|(k, s)| count(k.topic(), s));
        WriteStats {
            channels: json.chain(raw).collect(),
            clamped: self.clamped,
        }
    }

    /// Writes the summary and the footer, and hands back the output.
    pub fn finish(mut self) -> Result<(WriteStats, W), McapWriteError> {
        self.writer.finish()?;
        let stats = self.stats();
        Ok((stats, self.writer.into_inner()))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn decimation_keeps_one_sample_per_period() {
        let mut d = Decimator::at_hz(50.0);
        let kept: Vec<u64> = (1..=100u64)
            .map(|i| 10_000_000_000 + i * 1_000_000)
            .filter(|&t| d.take(t))
            .collect();
        assert_eq!(kept.len(), 6, "{kept:?}");
        assert_eq!(kept[1] - kept[0], 19_000_000);
        assert!(kept[2..].windows(2).all(|w| w[1] - w[0] == 20_000_000));
        let mut all = Decimator::at_hz(f64::INFINITY);
        assert!((0..5).all(|t| all.take(t)));
        let mut none = Decimator::at_hz(0.0);
        assert!(!(0..5).any(|t| none.take(t)));
        // A jittery 30 Hz stream at 10 Hz: exactly one frame in each 100 ms.
        let mut frames = Decimator::at_hz(10.0);
        let stamps = (0..30u64).map(|i| i * 33_333_333 + (i % 3) * 1_000_000);
        assert_eq!(stamps.filter(|&t| frames.take(t)).count(), 10);
    }
}
