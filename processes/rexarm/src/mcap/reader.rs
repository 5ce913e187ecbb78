//! Reads the raw channels of a recording back, checking everything on the way: the file's
//! structure and CRCs (the `mcap` crate), each raw channel's schema against this build's
//! types, and each message's size and fields. An error names the file, the channel and the
//! message's index on it.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use mcap::sans_io::LinearReaderOptions;

use super::raw::{RawError, RawKind};
use super::schemas::RAW_ENCODING;

/// Largest record the reader accepts (a corrupt length must not make it allocate gigabytes).
pub const RECORD_LIMIT_BYTES: usize = 64 << 20;

/// A recording that cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum McapReadError {
    /// The file does not open.
    #[error("{file}: cannot open: {reason}")]
    Open {
        /// The file.
        file: String,
        /// Why.
        reason: std::io::Error,
    },
    /// The file is not a whole, intact MCAP (bad magic, CRC, truncated, ...).
    #[error("{file}: not a whole MCAP file after {messages} messages{}: {reason}", last_read(.last))]
    Corrupt {
        /// The file.
        file: String,
        /// Messages read before the fault.
        messages: u64,
        /// The channel and index of the last message read.
        last: Option<(String, u64)>,
        /// What the mcap reader said.
        reason: mcap::McapError,
    },
    /// A raw channel this build cannot replay.
    #[error("{file}: channel {topic}: {reason}")]
    Channel {
        /// The file.
        file: String,
        /// The channel's topic.
        topic: String,
        /// What is wrong with its schema or metadata.
        reason: String,
    },
    /// A raw message that is not a valid sample.
    #[error("{file}: channel {topic}, message {index}: {reason}")]
    Message {
        /// The file.
        file: String,
        /// The channel's topic.
        topic: String,
        /// The message's index on its channel, from 0.
        index: u64,
        /// What is wrong with it.
        reason: Box<RawError>,
    },
}

fn last_read(last: &Option<(String, u64)>) -> String {
    last.as_ref().map_or_else(String::new, |(topic, index)| {
        format!(" (the last: channel {topic}, message {index})")
    })
}

/// One raw message, checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    /// Its service.
    pub kind: RawKind,
    /// Its index on its channel, from 0.
    pub index: u64,
    /// Its log time, ns (the sample's stamp).
    pub log_time_ns: u64,
    /// The sample's bytes (the payload's size, checked).
    pub data: Vec<u8>,
}

/// The raw messages of a recording in file order (the order the recorder received them).
pub struct RawReader {
    file: String,
    inner: mcap::io::MessageReader<BufReader<File>>,
    kinds: HashMap<u16, Option<RawKind>>,
    counts: HashMap<u16, u64>,
    messages: u64,
    last: Option<(String, u64)>,
    deep: bool,
    failed: bool,
}

impl std::fmt::Debug for RawReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawReader")
            .field("file", &self.file)
            .field("messages", &self.messages)
            .finish_non_exhaustive()
    }
}

/// The raw kind a channel carries, or `None` for a channel that is not raw; an error for a raw
/// channel whose type or size is not this build's.
fn kind_of(channel: &mcap::Channel<'_>) -> Result<Option<RawKind>, String> {
    if channel.message_encoding != RAW_ENCODING {
        return Ok(None);
    }
    let schema = channel
        .schema
        .as_ref()
        .ok_or_else(|| "a raw channel without a schema".to_owned())?;
    let meta: serde_json::Value = serde_json::from_slice(&schema.data)
        .map_err(|e| format!("schema {} is not JSON: {e}", schema.name))?;
    let service = meta["service"].as_str().unwrap_or_default();
    let kind = RawKind::of_service(service)
        .ok_or_else(|| format!("service `{service}` is not one `rexarm replay` publishes"))?;
    let size = meta["size_bytes"].as_u64();
    if schema.name != kind.type_name() || size != Some(kind.size_bytes() as u64) {
        return Err(format!(
            "schema {} of {} bytes, but this build's {} is {} of {} bytes (recorded by another version?)",
            schema.name,
            size.map_or_else(|| "?".to_owned(), |s| s.to_string()),
            service,
            kind.type_name(),
            kind.size_bytes()
        ));
    }
    Ok(Some(kind))
}

impl RawReader {
    /// Opens `path`. With `deep` every message is also decoded and validated (its enums,
    /// counts, numbers), else only its size is checked (the caller validates it in place).
    pub fn open(path: &Path, deep: bool) -> Result<Self, McapReadError> {
        let file = path.display().to_string();
        let f = File::open(path).map_err(|reason| McapReadError::Open {
            file: file.clone(),
            reason,
        })?;
        let options = LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_check_finishes_after_end_magic(true)
            .with_record_length_limit(RECORD_LIMIT_BYTES);
        Ok(Self {
            file,
            inner: mcap::io::MessageReader::new_with_options(BufReader::new(f), options),
            kinds: HashMap::new(),
            counts: HashMap::new(),
            messages: 0,
            last: None,
            deep,
            failed: false,
        })
    }

    /// The file, as errors name it.
    pub fn file(&self) -> &str {
        &self.file
    }

    fn next_checked(&mut self) -> Option<Result<RawMessage, McapReadError>> {
        loop {
            let message = match self.inner.next()? {
                Ok(m) => m,
                Err(reason) => {
                    return Some(Err(McapReadError::Corrupt {
                        file: self.file.clone(),
                        messages: self.messages,
                        last: self.last.clone(),
                        reason,
                    }));
                }
            };
            self.messages += 1;
            let id = message.channel.id;
            let counter = self.counts.entry(id).or_insert(0);
            let index = *counter;
            *counter += 1;
            self.last = Some((message.channel.topic.clone(), index));
            let kind = match self.kinds.get(&id) {
                Some(k) => *k,
                None => match kind_of(&message.channel) {
                    Ok(k) => *self.kinds.entry(id).or_insert(k),
                    Err(reason) => {
                        return Some(Err(McapReadError::Channel {
                            file: self.file.clone(),
                            topic: message.channel.topic.clone(),
                            reason,
                        }));
                    }
                },
            };
            let Some(kind) = kind else { continue };
            let checked = if self.deep {
                kind.check_bytes(&message.data)
            } else if message.data.len() == kind.size_bytes() {
                Ok(())
            } else {
                Err(RawError::Size {
                    type_name: kind.type_name(),
                    len_bytes: message.data.len(),
                    size_bytes: kind.size_bytes(),
                })
            };
            if let Err(reason) = checked {
                return Some(Err(McapReadError::Message {
                    file: self.file.clone(),
                    topic: message.channel.topic.clone(),
                    index,
                    reason: Box::new(reason),
                }));
            }
            return Some(Ok(RawMessage {
                kind,
                index,
                log_time_ns: message.log_time,
                data: message.data.into_owned(),
            }));
        }
    }
}

impl Iterator for RawReader {
    type Item = Result<RawMessage, McapReadError>;

    /// The next raw message; after an error, nothing more.
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let item = self.next_checked();
        self.failed = matches!(item, Some(Err(_)));
        item
    }
}

/// What a whole recording holds, found by reading and checking all of it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Survey {
    /// Raw messages per service.
    pub per_kind: BTreeMap<RawKind, u64>,
    /// Log time of the first raw message, ns.
    pub first_log_ns: Option<u64>,
    /// Log time of the last raw message, ns.
    pub last_log_ns: Option<u64>,
}

impl Survey {
    /// Reads and checks every message of `path` (deeply): the file is replayable only if this
    /// succeeds.
    pub fn of_file(path: &Path) -> Result<Self, McapReadError> {
        let mut survey = Self::default();
        for message in RawReader::open(path, true)? {
            let m = message?;
            *survey.per_kind.entry(m.kind).or_insert(0) += 1;
            survey.first_log_ns.get_or_insert(m.log_time_ns);
            survey.last_log_ns = Some(m.log_time_ns.max(survey.last_log_ns.unwrap_or(0)));
        }
        Ok(survey)
    }

    /// Raw messages in all.
    pub fn messages(&self) -> u64 {
        self.per_kind.values().sum()
    }

    /// From the first raw message to the last, s.
    pub fn span_s(&self) -> f64 {
        match (self.first_log_ns, self.last_log_ns) {
            (Some(a), Some(b)) => b.saturating_sub(a) as f64 / 1e9,
            _ => 0.0,
        }
    }
}
