//! The scripted hand of `--guide FILE`: it moves the torque-off arm through a list of poses, so
//! teach-and-repeat can be tested without a person.
//!
//! ```toml
//! # t_ms counts from the moment torque goes off on a servo; joints in the motor frame, degrees
//! # (the frame `rexarm fk --deg` takes).
//! [[pose]]
//! t_ms = 500
//! joints_deg = [0.0, 30.0, -20.0, 0.0, 10.0, 0.0]
//!
//! [[pose]]
//! t_ms = 1500
//! joints_deg = [45.0, 40.0, -30.0, 0.0, 20.0, 0.0]
//! ```
//!
//! Between poses the hand moves linearly; before the first it moves linearly from where the arm
//! was when the torque went off; after the last it holds. It moves only servos whose motor does
//! not drive.

use std::path::{Path, PathBuf};

use kinematics::{JOINT_NAMES, JOINTS, Joints};
use rt_config::JointConfig;
use serde::Deserialize;

/// Why a guide file was refused. Every variant names the file; pose errors name the index and
/// key.
#[derive(Debug, thiserror::Error)]
pub enum GuideError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Not TOML of the expected shape.
    #[error("{}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The TOML parser's message (line, column, key).
        message: String,
    },
    /// No `[[pose]]` entry.
    #[error("{}: pose: the file has no [[pose]] entry", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// `joints_deg` without six values.
    #[error("{}: pose[{index}].joints_deg: {got} values, expected 6", path.display())]
    JointCount {
        /// The file.
        path: PathBuf,
        /// The pose's index (0-based).
        index: usize,
        /// How many values it has.
        got: usize,
    },
    /// Times that do not increase.
    #[error(
        "{}: pose[{index}].t_ms = {t_ms}: must be later than pose[{}].t_ms = {previous_ms}",
        path.display(), index - 1
    )]
    NotIncreasing {
        /// The file.
        path: PathBuf,
        /// The pose's index.
        index: usize,
        /// Its time.
        t_ms: u64,
        /// The previous pose's time.
        previous_ms: u64,
    },
    /// A time too late for nanoseconds in a `u64` (some 584 years).
    #[error(
        "{}: pose[{index}].t_ms = {t_ms}: more than {} ms",
        path.display(), u64::MAX / 1_000_000
    )]
    TooLate {
        /// The file.
        path: PathBuf,
        /// The pose's index.
        index: usize,
        /// Its time.
        t_ms: u64,
    },
    /// A joint angle outside the joint's limits (or not finite).
    #[error(
        "{}: pose[{index}].joints_deg[{joint}] = {value_deg}: outside the {name} joint's limits {min_deg}..{max_deg} deg",
        path.display()
    )]
    OutsideLimits {
        /// The file.
        path: PathBuf,
        /// The pose's index.
        index: usize,
        /// The joint's index.
        joint: usize,
        /// The joint's name.
        name: &'static str,
        /// The value.
        value_deg: f64,
        /// Lower limit.
        min_deg: f64,
        /// Upper limit.
        max_deg: f64,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GuideFile {
    pose: Vec<PoseEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseEntry {
    t_ms: u64,
    joints_deg: Vec<f64>,
}

/// The validated script: times in ns, joints in rad (motor frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Guide {
    poses: Vec<(u64, Joints)>,
}

impl Guide {
    /// Reads and validates a guide file against the joints' limits.
    pub fn load(
        path: impl AsRef<Path>,
        joints: &[JointConfig; JOINTS],
    ) -> Result<Self, GuideError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| GuideError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path, joints)
    }

    /// Parses and validates TOML text; `path` names the file in messages.
    pub fn from_toml_str(
        text: &str,
        path: impl AsRef<Path>,
        joints: &[JointConfig; JOINTS],
    ) -> Result<Self, GuideError> {
        let path = path.as_ref().to_path_buf();
        let file: GuideFile = toml::from_str(text).map_err(|e| GuideError::Parse {
            path: path.clone(),
            message: e.to_string().trim_end().replace('\n', " "),
        })?;
        if file.pose.is_empty() {
            return Err(GuideError::Empty { path });
        }
        let mut poses = Vec::with_capacity(file.pose.len());
        for (index, pose) in file.pose.iter().enumerate() {
            // A huge t_ms overflowed `t_ms * 1_000_000` here: a panic in a debug build, a
            // wrapped (earlier) time in release.
            let Some(t_ns) = pose.t_ms.checked_mul(1_000_000) else {
                return Err(GuideError::TooLate {
                    path,
                    index,
                    t_ms: pose.t_ms,
                });
            };
            if let Some(&(previous_ns, _)) = poses.last()
                && t_ns <= previous_ns
            {
                return Err(GuideError::NotIncreasing {
                    path,
                    index,
                    t_ms: pose.t_ms,
                    previous_ms: previous_ns / 1_000_000,
                });
            }
            let Ok(deg) = <[f64; JOINTS]>::try_from(pose.joints_deg.as_slice()) else {
                return Err(GuideError::JointCount {
                    path,
                    index,
                    got: pose.joints_deg.len(),
                });
            };
            for (joint, (value_deg, config)) in deg.iter().zip(joints).enumerate() {
                if !(value_deg.is_finite() && (config.min_deg..=config.max_deg).contains(value_deg))
                {
                    return Err(GuideError::OutsideLimits {
                        path,
                        index,
                        joint,
                        name: JOINT_NAMES[joint],
                        value_deg: *value_deg,
                        min_deg: config.min_deg,
                        max_deg: config.max_deg,
                    });
                }
            }
            poses.push((t_ns, deg.map(f64::to_radians)));
        }
        Ok(Self { poses })
    }

    /// The poses: time since the torque went off (ns) and motor-frame joints (rad).
    pub fn poses(&self) -> &[(u64, Joints)] {
        &self.poses
    }

    /// Where the hand holds the joints `t_ns` after it took the arm at `start_rad`, and how fast
    /// they move (rad, rad/s, motor frame).
    pub fn sample(&self, start_rad: &Joints, t_ns: u64) -> (Joints, Joints) {
        let mut prev = (0u64, *start_rad);
        for &(t1, q1) in &self.poses {
            if t_ns < t1 {
                let (t0, q0) = prev;
                let span = (t1 - t0) as f64;
                let f = (t_ns.saturating_sub(t0)) as f64 / span;
                let q = std::array::from_fn(|i| q0[i] + f * (q1[i] - q0[i]));
                let v = std::array::from_fn(|i| (q1[i] - q0[i]) / (span * 1e-9));
                return (q, v);
            }
            prev = (t1, q1);
        }
        (prev.1, [0.0; JOINTS])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joints() -> [JointConfig; JOINTS] {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
        rt_config::CellConfig::load(path).unwrap().joints().clone()
    }

    #[test]
    fn samples_linearly_and_holds_the_last_pose() {
        let text = "[[pose]]\nt_ms = 1000\njoints_deg = [10, 20, 30, 40, 50, 60]\n\n\
                    [[pose]]\nt_ms = 2000\njoints_deg = [20, 20, 30, 40, 50, 0]\n";
        let g = Guide::from_toml_str(text, "g.toml", &joints()).unwrap();
        let start = [0.0; JOINTS];
        let (q, v) = g.sample(&start, 500_000_000);
        assert!((q[0] - 5f64.to_radians()).abs() < 1e-12);
        assert!((v[0] - 10f64.to_radians()).abs() < 1e-9);
        let (q, _) = g.sample(&start, 1_500_000_000);
        assert!((q[0] - 15f64.to_radians()).abs() < 1e-12);
        assert!((q[5] - 30f64.to_radians()).abs() < 1e-12);
        let (q, v) = g.sample(&start, 9_000_000_000);
        assert!((q[5]).abs() < 1e-12 && v == [0.0; JOINTS]);
    }

    #[test]
    fn errors_name_the_file_the_index_and_the_key() {
        let j = joints();
        let e = |text: &str| {
            Guide::from_toml_str(text, "g.toml", &j)
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            e("[[pose]]\nt_ms = 0\njoints_deg = [1, 2]\n"),
            "g.toml: pose[0].joints_deg: 2 values, expected 6"
        );
        assert_eq!(
            e(
                "[[pose]]\nt_ms = 5\njoints_deg = [0,0,0,0,0,0]\n[[pose]]\nt_ms = 5\njoints_deg = [0,0,0,0,0,0]\n"
            ),
            "g.toml: pose[1].t_ms = 5: must be later than pose[0].t_ms = 5"
        );
        assert_eq!(
            e("[[pose]]\nt_ms = 5\njoints_deg = [0,130,0,0,0,0]\n"),
            "g.toml: pose[0].joints_deg[1] = 130: outside the shoulder joint's limits -120..125 deg"
        );
        assert_eq!(
            e("pose = []\n"),
            "g.toml: pose: the file has no [[pose]] entry"
        );
        let parse = e("[[pose]]\nt_ms = 5\njoints_deg = [0,0,0,0,0,0]\nspeed = 3\n");
        assert!(
            parse.starts_with("g.toml: ") && parse.contains("speed"),
            "{parse}"
        );
        let parse = e("[[pose]]\nt_ms = -5\njoints_deg = [0,0,0,0,0,0]\n");
        assert!(parse.contains("t_ms") || parse.contains("-5"), "{parse}");
    }
}
