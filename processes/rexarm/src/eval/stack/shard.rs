//! Shards of a run of `rexarm eval stack`, for a job runner (`--shard K/N`), and their merge
//! (`rexarm eval merge`) into the report the whole run on one machine gives, byte for byte.
//!
//! Shard `K/N` runs scenes `K-1`, `K-1+N`, `K-1+2N`, ... (interleaved: the shards' sizes differ
//! by one at most, and a run's slow scenes spread over them), each exactly the scene of the
//! whole run (its seed `seed * 1000 + i`, its pre-stacking draw). Every shard calibrates the
//! camera (and with `--hidden-arm` the arm) from the run's seed itself, as the whole run does.
//!
//! A shard's file ([`ShardFile`]) says what it is (`format`, `version`, `shard`, the run's
//! options in `run`, a digest of the cell config) and carries what the merge needs to compute
//! the run's figures exactly: the shard's report (the run's camera and arm, every scene's
//! outcome) and every scene's tracking histogram (not in a report). [`merge`] checks that the
//! shards are of one run (the same options, config, camera and arm, `N`; each `K` once; each
//! shard holding its scenes) and computes the figures from all the scenes with
//! [`StackEvalReport::with_scenes`], as the whole run does.

use std::fmt;
use std::str::FromStr;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::run::SceneOutcome;
use super::summary::SceneTotals;
use super::tracking::TrackingHistogram;
use super::{StackEvalOptions, StackEvalReport};

/// `format` of a shard's file.
pub const SHARD_FORMAT: &str = "rexarm eval stack shard";
/// `version` of the shard files this build writes and reads.
pub const SHARD_VERSION: u64 = 1;

/// Shard `index` of `count` (`K/N`, `1 <= K <= N`; by default the whole run, `1/1`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// `K`, from 1.
    pub index: usize,
    /// `N`.
    pub count: usize,
}

impl Shard {
    /// The whole run.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Whether scene `scene` (its index in the whole run, from 0) is this shard's.
    pub fn holds(self, scene: usize) -> bool {
        self.count > 0 && scene % self.count + 1 == self.index
    }

    /// Why this shard does not fit a run of `scenes` scenes, if it does not.
    pub fn misfit(self, scenes: usize) -> Option<&'static str> {
        if self.index == 0 || self.index > self.count {
            Some("K/N needs 1 <= K <= N")
        } else if self.count > scenes {
            Some("N must be at most --scenes (every shard runs a scene or more)")
        } else {
            None
        }
    }
}

impl Default for Shard {
    fn default() -> Self {
        Self::WHOLE
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// `--shard` that is not `K/N`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{text}` is not K/N (shard K of N, 1 <= K <= N, e.g. 2/4)")]
pub struct ShardParseError {
    /// What was given.
    pub text: String,
}

impl FromStr for Shard {
    type Err = ShardParseError;

    fn from_str(s: &str) -> Result<Self, ShardParseError> {
        let bad = || ShardParseError { text: s.to_owned() };
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let shard = Shard {
            index: k.trim().parse().map_err(|_| bad())?,
            count: n.trim().parse().map_err(|_| bad())?,
        };
        if shard.index == 0 || shard.index > shard.count {
            return Err(bad());
        }
        Ok(shard)
    }
}

/// A shard's file (`eval stack --shard K/N --out FILE`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShardFile {
    /// [`SHARD_FORMAT`].
    pub format: String,
    /// [`SHARD_VERSION`].
    pub version: u64,
    /// Which shard.
    pub shard: Shard,
    /// The run's options (what shapes its scenes: not `threads`).
    pub run: StackEvalOptions,
    /// FNV-1a (64 bits, hex) of the cell config file's bytes.
    pub cell_config_fnv1a64: String,
    /// The shard's report: the run's camera and arm, the shard's scenes in order (its figures
    /// are over those scenes only; the merge computes the run's from all the scenes).
    pub report: StackEvalReport,
    /// Every scene's tracking histogram, in `report.per_scene`'s order: its tracking error at
    /// every servo cycle while following a plan (the run's quantiles are of all the cycles).
    pub tracking_histograms: Vec<TrackingHistogram>,
}

/// FNV-1a, 64 bits, of `bytes`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Why shards cannot be merged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MergeError {
    /// A file could not be read.
    #[error("{file}: cannot read it: {reason}")]
    Read {
        /// The file.
        file: String,
        /// The OS's reason.
        reason: String,
    },
    /// A file is not JSON.
    #[error("{file}: not JSON, so not a shard of `rexarm eval stack` ({reason})")]
    NotJson {
        /// The file.
        file: String,
        /// The parser's reason.
        reason: String,
    },
    /// A file is the report of a whole run.
    #[error(
        "{file}: the report of a whole run of `rexarm eval stack`, not a shard (no `format`); \
         shards come from `rexarm eval stack --shard K/N --out FILE`"
    )]
    WholeReport {
        /// The file.
        file: String,
    },
    /// A file is JSON, but neither a shard nor a report.
    #[error("{file}: not a shard of `rexarm eval stack` (no `format` field)")]
    NotAShard {
        /// The file.
        file: String,
    },
    /// `format` is something else.
    #[error("{file}: `format` is {found}, not \"{SHARD_FORMAT}\"")]
    Format {
        /// The file.
        file: String,
        /// Its `format`.
        found: String,
    },
    /// `version` is missing or one this build does not read.
    #[error("{file}: `version` is {found}; this rexarm reads shard version {SHARD_VERSION}")]
    Version {
        /// The file.
        file: String,
        /// Its `version`.
        found: String,
    },
    /// A field is missing or malformed.
    #[error("{file}: `{field}`: {reason}")]
    Field {
        /// The file.
        file: String,
        /// The field's path.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// `shard` does not fit the run.
    #[error("{file}: `shard` {shard} does not fit `run.scenes` {scenes}: {reason}")]
    BadShard {
        /// The file.
        file: String,
        /// Its shard.
        shard: Shard,
        /// The run's scenes.
        scenes: usize,
        /// Why.
        reason: &'static str,
    },
    /// A shard does not hold its scenes.
    #[error("{file}: `report.per_scene` of shard {shard}: {detail}")]
    Scenes {
        /// The file.
        file: String,
        /// Its shard.
        shard: Shard,
        /// What is wrong.
        detail: String,
    },
    /// Two shards are not of one run.
    #[error("{file}: `{field}` is {here}, but {there} in {first}: not shards of one run")]
    Mismatch {
        /// The file.
        file: String,
        /// The field's path.
        field: String,
        /// Its value in `file`.
        here: String,
        /// The first file.
        first: String,
        /// Its value there.
        there: String,
    },
    /// A shard given twice.
    #[error("{file} and {other} are both shard {shard}")]
    Duplicate {
        /// The file.
        file: String,
        /// The other file.
        other: String,
        /// The shard.
        shard: Shard,
    },
    /// Shards missing.
    #[error("shard {missing} missing (given: {given})")]
    Missing {
        /// The missing shards.
        missing: String,
        /// The files given, with their shards.
        given: String,
    },
    /// No file.
    #[error("no shard to merge")]
    Empty,
}

fn field<T: DeserializeOwned>(file: &str, path: &str, v: Option<&Value>) -> Result<T, MergeError> {
    let error = |reason: String| MergeError::Field {
        file: file.to_owned(),
        field: path.to_owned(),
        reason,
    };
    T::deserialize(v.ok_or_else(|| error("missing".to_owned()))?).map_err(|e| error(e.to_string()))
}

impl ShardFile {
    /// The file of shard `options.shard` of the run of `options` (`report` is the shard's),
    /// the cell config's bytes `cell_config`.
    pub fn new(options: &StackEvalOptions, cell_config: &[u8], report: &StackEvalReport) -> Self {
        Self {
            format: SHARD_FORMAT.to_owned(),
            version: SHARD_VERSION,
            shard: options.shard,
            run: options.clone(),
            cell_config_fnv1a64: format!("{:016x}", fnv1a64(cell_config)),
            report: report.clone(),
            tracking_histograms: report
                .per_scene
                .iter()
                .map(|o| o.tracking.clone())
                .collect(),
        }
    }

    /// Reads a shard's file `text` (named `file` in errors): a shard of this version, every
    /// field well formed (whether it fits the others is [`merge`]'s).
    pub fn parse(file: &str, text: &str) -> Result<Self, MergeError> {
        let value: Value = serde_json::from_str(text).map_err(|e| MergeError::NotJson {
            file: file.to_owned(),
            reason: e.to_string(),
        })?;
        let Some(object) = value.as_object() else {
            return Err(MergeError::NotAShard {
                file: file.to_owned(),
            });
        };
        match object.get("format") {
            Some(Value::String(f)) if f == SHARD_FORMAT => {}
            None if object.contains_key("per_scene") => {
                return Err(MergeError::WholeReport {
                    file: file.to_owned(),
                });
            }
            None => {
                return Err(MergeError::NotAShard {
                    file: file.to_owned(),
                });
            }
            Some(other) => {
                return Err(MergeError::Format {
                    file: file.to_owned(),
                    found: other.to_string(),
                });
            }
        }
        let version = object.get("version");
        if version.and_then(Value::as_u64) != Some(SHARD_VERSION) {
            return Err(MergeError::Version {
                file: file.to_owned(),
                found: version.map_or_else(|| "missing".to_owned(), Value::to_string),
            });
        }
        let top = |name: &str| object.get(name);
        // Each scene on its own first, for an error that names it.
        let scenes: Vec<Value> =
            field(file, "report.per_scene", value.pointer("/report/per_scene"))?;
        for (i, scene) in scenes.iter().enumerate() {
            field::<SceneOutcome>(file, &format!("report.per_scene[{i}]"), Some(scene))?;
        }
        let histograms: Vec<Value> =
            field(file, "tracking_histograms", top("tracking_histograms"))?;
        let tracking_histograms = histograms
            .iter()
            .enumerate()
            .map(|(i, h)| field(file, &format!("tracking_histograms[{i}]"), Some(h)))
            .collect::<Result<_, MergeError>>()?;
        Ok(Self {
            format: SHARD_FORMAT.to_owned(),
            version: SHARD_VERSION,
            shard: field(file, "shard", top("shard"))?,
            run: field(file, "run", top("run"))?,
            cell_config_fnv1a64: field(file, "cell_config_fnv1a64", top("cell_config_fnv1a64"))?,
            report: field(file, "report", top("report"))?,
            tracking_histograms,
        })
    }

    /// The shard fits its run and holds exactly its scenes, each with its histogram.
    fn check(&self, file: &str) -> Result<(), MergeError> {
        if let Some(reason) = self.shard.misfit(self.run.scenes) {
            return Err(MergeError::BadShard {
                file: file.to_owned(),
                shard: self.shard,
                scenes: self.run.scenes,
                reason,
            });
        }
        let scenes_error = |detail: String| MergeError::Scenes {
            file: file.to_owned(),
            shard: self.shard,
            detail,
        };
        let specs = StackEvalOptions {
            shard: self.shard,
            ..self.run.clone()
        }
        .shard_specs();
        let scenes = &self.report.per_scene;
        if specs.len() != scenes.len() || scenes.len() != self.tracking_histograms.len() {
            return Err(scenes_error(format!(
                "{} scenes and {} tracking_histograms, but shard {} of a run of {} scenes has {} \
                 scenes",
                scenes.len(),
                self.tracking_histograms.len(),
                self.shard,
                self.run.scenes,
                specs.len()
            )));
        }
        for ((spec, o), histogram) in specs.iter().zip(scenes).zip(&self.tracking_histograms) {
            if (o.index, o.seed, o.pre_stacked) != (spec.index, spec.seed, spec.pre_stacked) {
                return Err(scenes_error(format!(
                    "scene {} (seed {}, pre_stacked {}) where the run has scene {} (seed {}, \
                     pre_stacked {})",
                    o.index, o.seed, o.pre_stacked, spec.index, spec.seed, spec.pre_stacked
                )));
            }
            if histogram.summary() != o.tracking_error_rad {
                return Err(scenes_error(format!(
                    "scene {}: its tracking histogram does not give its tracking_error_rad",
                    o.index
                )));
            }
        }
        Ok(())
    }

    /// What must be the same in every shard of a run, as JSON (compared field by field, in
    /// this order: the options before what follows from them): all but the scenes and their
    /// figures.
    fn run_identity(&self) -> [(&'static str, Value); 4] {
        let run_wide = StackEvalReport {
            totals: SceneTotals::default(),
            per_scene: Vec::new(),
            ..self.report.clone()
        };
        [
            ("shard.count", self.shard.count.into()),
            ("run", serde_json::to_value(&self.run).unwrap_or_default()),
            (
                "cell_config_fnv1a64",
                self.cell_config_fnv1a64.clone().into(),
            ),
            (
                "report",
                serde_json::to_value(&run_wide).unwrap_or_default(),
            ),
        ]
    }
}

/// The first leaf where `a` and `b` differ: its path (under `path`), `a`'s and `b`'s values.
fn first_difference(path: &str, a: &Value, b: &Value) -> Option<(String, String, String)> {
    if let (Value::Object(x), Value::Object(y)) = (a, b) {
        let mut keys = x.keys().chain(y.keys().filter(|k| !x.contains_key(*k)));
        return keys.find_map(|key| {
            first_difference(
                &format!("{path}.{key}"),
                x.get(key).unwrap_or(&Value::Null),
                y.get(key).unwrap_or(&Value::Null),
            )
        });
    }
    (a != b).then(|| (path.to_owned(), a.to_string(), b.to_string()))
}

/// The report of the whole run from all its shards (`(file name, shard)`, in any order).
///
/// # Errors
///
/// [`MergeError`] naming the file and the field when the shards are not all of one run, a
/// shard is given twice or missing, or one does not hold its scenes.
pub fn merge(shards: &[(String, ShardFile)]) -> Result<StackEvalReport, MergeError> {
    let Some((first_name, first)) = shards.first() else {
        return Err(MergeError::Empty);
    };
    let reference = first.run_identity();
    let mut taken: Vec<Option<&str>> = vec![None; first.shard.count];
    for (name, shard) in shards {
        let difference = shard
            .run_identity()
            .iter()
            .zip(&reference)
            .find_map(|((key, here), (_, there))| first_difference(key, here, there));
        if let Some((field, here, there)) = difference {
            return Err(MergeError::Mismatch {
                file: name.clone(),
                field,
                here,
                first: first_name.clone(),
                there,
            });
        }
        shard.check(name)?;
        let slot = &mut taken[shard.shard.index - 1];
        if let Some(other) = slot {
            return Err(MergeError::Duplicate {
                file: name.clone(),
                other: (*other).to_owned(),
                shard: shard.shard,
            });
        }
        *slot = Some(name);
    }
    let missing: Vec<String> = (1..=first.shard.count)
        .filter(|k| taken[k - 1].is_none())
        .map(|index| {
            Shard {
                index,
                count: first.shard.count,
            }
            .to_string()
        })
        .collect();
    if !missing.is_empty() {
        let given: Vec<String> = shards
            .iter()
            .map(|(name, s)| format!("{name} ({})", s.shard))
            .collect();
        return Err(MergeError::Missing {
            missing: missing.join(", "),
            given: given.join(", "),
        });
    }
    let outcomes = shards
        .iter()
        .flat_map(|(_, s)| s.report.per_scene.iter().zip(&s.tracking_histograms))
        .map(|(o, histogram)| SceneOutcome {
            tracking: histogram.clone(),
            ..o.clone()
        })
        .collect();
    Ok(first.report.clone().with_scenes(outcomes))
}

#[cfg(test)]
mod tests;
