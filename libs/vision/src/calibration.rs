//! The calibration file (`config/calibration.toml`) and the [`Calibration`] that maps pixels to
//! the world: RGB intrinsics, the depth-to-RGB registration, the depth model (board plane and
//! raw-to-height), and the board pose (extrinsic). Every section says where it came from and how
//! well it fits.

use std::path::Path;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::camera::{Intrinsics, Pose};
use crate::error::VisionError;

/// The version of the file format this crate writes and reads.
pub const CALIBRATION_VERSION: u32 = 1;

/// The raw disparity the registration's disparity term is centred on (the board's reading).
pub const REGISTRATION_RAW_REF: f64 = 720.0;

/// `[intrinsics]`: the RGB camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsSection {
    /// Where they came from (`chessboard: 14 images of left*.jpg`, `nominal: cell config`).
    pub source: String,
    /// The model.
    #[serde(flatten)]
    pub model: Intrinsics,
    /// RMS reprojection error of the chessboard fit, px (absent for nominal values).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms_px: Option<f64>,
    /// Chessboard images used.
    #[serde(default)]
    pub images_used: u32,
}

/// `[registration]`: depth pixel to RGB pixel, the seed's affine (V-B) with a disparity term for
/// the lens offset: `[u, v] = M [u_d, v_d, raw - 720, 1]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegistrationSection {
    /// Where it came from (`pairs: 5 clicked`, `auto: board corners and block tops`).
    pub source: String,
    /// Row for `u` and row for `v`.
    pub m: [[f64; 4]; 2],
    /// RMS residual over the pairs, px.
    pub rms_px: f64,
    /// Point pairs used.
    pub pairs: u32,
}

/// How raw disparity above the board becomes height.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, tag = "kind")]
pub enum HeightModel {
    /// `h = Z(plane) - Z(raw)` with the lab's formula `Z = a tan(raw / b + c)` (metres).
    Tan {
        /// `a`, metres.
        a_m: f64,
        /// `b`, raw units.
        b_raw: f64,
        /// `c`, radians.
        c_rad: f64,
    },
    /// The seed's Eq. 10 refitted: `h = c1 d + c2 d^2`, `d = plane - raw` (raw units), mm.
    Quadratic {
        /// Linear coefficient, mm per raw unit.
        c1: f64,
        /// Quadratic coefficient, mm per raw unit squared.
        c2: f64,
    },
}

/// `[depth]`: the board plane in the depth image and the raw-to-height model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthSection {
    /// Where it came from (`auto: plane fit of 131072 board pixels`).
    pub source: String,
    /// The board's raw disparity `a u_d + b v_d + c` over the depth image.
    pub plane_raw: [f64; 3],
    /// RMS of the board pixels about the plane, raw units.
    pub plane_rms_raw: f64,
    /// Pixels of the plane fit.
    pub plane_pixels: u32,
    /// Raw to height.
    pub height: HeightModel,
    /// RMS of the level pairs about the height model, mm (only when fitted from pairs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level_rms_mm: Option<f64>,
}

/// `[extrinsic]`: the board pose in the RGB camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExtrinsicSection {
    /// Where it came from (`solvePnP: 5 fiducials`, `solvePnP: board corners`, `clicked: 4`).
    pub source: String,
    /// Rodrigues vector, world to camera.
    pub rvec: [f64; 3],
    /// Translation, world to camera, mm.
    pub tvec_mm: [f64; 3],
    /// RMS reprojection error of the points used, px.
    pub rms_px: f64,
    /// The same residual on the board, mm.
    pub rms_mm: f64,
    /// Points used.
    pub points: u32,
}

/// The whole file. See the crate README for an example.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// [`CALIBRATION_VERSION`].
    pub version: u32,
    /// When it was made, UTC, `YYYY-MM-DDTHH:MM:SSZ`.
    pub created_utc: String,
    /// How (`auto`, `manual`, ...).
    pub method: String,
    /// The files it was made from.
    pub sources: Vec<String>,
    /// RGB intrinsics.
    pub intrinsics: IntrinsicsSection,
    /// Depth to RGB.
    pub registration: RegistrationSection,
    /// Board plane and height model.
    pub depth: DepthSection,
    /// Board pose.
    pub extrinsic: ExtrinsicSection,
}

/// A loaded calibration: the file plus what is derived from it.
#[derive(Debug, Clone)]
pub struct Calibration {
    file: CalibrationFile,
    pose: Pose,
    id: u64,
    z_lut_mm: Vec<f32>,
}

/// FNV-1a, 64 bit: the calibration id is the hash of its canonical TOML.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

impl Calibration {
    /// Checks and derives. Errors name the section and key.
    pub fn new(file: CalibrationFile) -> Result<Self, String> {
        if file.version != CALIBRATION_VERSION {
            return Err(format!(
                "version = {}: this build reads version {CALIBRATION_VERSION}",
                file.version
            ));
        }
        let k = &file.intrinsics.model;
        if !(all_finite(&[k.fx, k.fy, k.cx, k.cy]) && all_finite(&k.dist))
            || k.fx <= 0.0
            || k.fy <= 0.0
        {
            return Err(format!(
                "intrinsics: fx = {}, fy = {} must be finite and positive, dist finite",
                k.fx, k.fy
            ));
        }
        let m = file.registration.m;
        if !all_finite(&m[0]) || !all_finite(&m[1]) {
            return Err("registration.m: not finite".into());
        }
        if !all_finite(&file.depth.plane_raw) {
            return Err("depth.plane_raw: not finite".into());
        }
        if let HeightModel::Tan { a_m, b_raw, c_rad } = file.depth.height
            && (!all_finite(&[a_m, b_raw, c_rad]) || a_m <= 0.0 || b_raw <= 0.0)
        {
            return Err(format!(
                "depth.height: a_m = {a_m}, b_raw = {b_raw} must be positive"
            ));
        }
        if let HeightModel::Quadratic { c1, c2 } = file.depth.height
            && (!all_finite(&[c1, c2]) || c1 <= 0.0)
        {
            return Err(format!(
                "depth.height: c1 = {c1}, c2 = {c2}: c1 must be positive, both finite"
            ));
        }
        let e = &file.extrinsic;
        if !all_finite(&e.rvec) || !all_finite(&e.tvec_mm) {
            return Err("extrinsic: rvec, tvec_mm not finite".into());
        }
        let pose = Pose::from_rvec(e.rvec, e.tvec_mm);
        // Finite first: a finite but huge rvec or tvec makes a NaN or infinite pose (the norm
        // overflows), which `z <= 0` alone let through.
        let z_mm = pose.camera_centre_mm().z;
        if !z_mm.is_finite() || z_mm <= 0.0 {
            return Err(format!(
                "extrinsic: the camera is {:.1} mm above the board; it must be above it (finite z > 0)",
                pose.camera_centre_mm().z
            ));
        }
        let text = toml::to_string(&file).map_err(|e| e.to_string())?;
        let id = fnv1a(text.as_bytes());
        let z_lut_mm = match file.depth.height {
            HeightModel::Tan { a_m, b_raw, c_rad } => (0..=2048)
                .map(|r| (1000.0 * a_m * (f64::from(r) / b_raw + c_rad).tan()) as f32)
                .collect(),
            HeightModel::Quadratic { .. } => Vec::new(),
        };
        Ok(Self {
            file,
            pose,
            id,
            z_lut_mm,
        })
    }

    /// Loads and checks `config/calibration.toml` (or another path).
    pub fn load(path: &Path) -> Result<Self, VisionError> {
        let text = crate::error::read_text(path)?;
        let file: CalibrationFile = toml::from_str(&text).map_err(|e| VisionError::BadFile {
            path: path.to_owned(),
            reason: e.to_string(),
        })?;
        Self::new(file).map_err(|reason| VisionError::BadFile {
            path: path.to_owned(),
            reason,
        })
    }

    /// Writes the file (TOML, atomically: a temporary file renamed over the target).
    pub fn store(&self, path: &Path) -> Result<(), VisionError> {
        let io = |e: std::io::Error| VisionError::Io {
            path: path.to_owned(),
            reason: e.to_string(),
        };
        let text = self.to_toml().map_err(|reason| VisionError::BadFile {
            path: path.to_owned(),
            reason,
        })?;
        let tmp = path.with_extension("toml.tmp");
        std::fs::write(&tmp, text).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// The file as TOML, with a header comment.
    pub fn to_toml(&self) -> Result<String, String> {
        let body = toml::to_string(&self.file).map_err(|e| e.to_string())?;
        Ok(format!(
            "# rexarm camera calibration, written by `rexarm calibrate` (format: libs/vision/README.md).\n{body}"
        ))
    }

    /// The file contents.
    pub fn file(&self) -> &CalibrationFile {
        &self.file
    }

    /// The id consumers report (hash of the contents; never 0).
    pub fn id(&self) -> u64 {
        self.id.max(1)
    }

    /// One line naming this calibration, for logs.
    pub fn describe(&self) -> String {
        format!(
            "calibration {:016x} ({}, {}, from {})",
            self.id(),
            self.file.method,
            self.file.created_utc,
            if self.file.sources.is_empty() {
                "-".to_owned()
            } else {
                self.file.sources.join(", ")
            }
        )
    }

    /// The RGB intrinsics.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.file.intrinsics.model
    }

    /// The board pose.
    pub fn pose(&self) -> &Pose {
        &self.pose
    }

    /// A world point (mm) to a distorted RGB pixel; `None` behind the camera.
    pub fn world_to_rgb(&self, x_mm: f64, y_mm: f64, z_mm: f64) -> Option<(f64, f64)> {
        let c = self.pose.to_camera(&Vector3::new(x_mm, y_mm, z_mm));
        (c.z > 1e-6).then(|| self.intrinsics().project_normalized(c.x / c.z, c.y / c.z))
    }

    /// The world point (x, y, mm) at height `z_mm` seen at RGB pixel (`u`, `v`).
    pub fn rgb_to_world(&self, u: f64, v: f64, z_mm: f64) -> Option<(f64, f64)> {
        let (x, y) = self.intrinsics().unproject_pixel(u, v);
        self.pose.ray_to_plane(x, y, z_mm).map(|p| (p.x, p.y))
    }

    /// A depth pixel with its raw reading to the RGB pixel it is seen at.
    #[inline]
    pub fn depth_to_rgb(&self, u_d: f64, v_d: f64, raw: f64) -> (f64, f64) {
        let m = &self.file.registration.m;
        let r = raw - REGISTRATION_RAW_REF;
        (
            m[0][0] * u_d + m[0][1] * v_d + m[0][2] * r + m[0][3],
            m[1][0] * u_d + m[1][1] * v_d + m[1][2] * r + m[1][3],
        )
    }

    /// The RGB pixel to the depth pixel seeing it, for a surface reading `raw`.
    pub fn rgb_to_depth(&self, u: f64, v: f64, raw: f64) -> Option<(f64, f64)> {
        let m = &self.file.registration.m;
        let r = raw - REGISTRATION_RAW_REF;
        let (a, b, c, d) = (m[0][0], m[0][1], m[1][0], m[1][1]);
        let det = a * d - b * c;
        if det.abs() < 1e-12 {
            return None;
        }
        let du = u - m[0][2] * r - m[0][3];
        let dv = v - m[1][2] * r - m[1][3];
        Some(((d * du - b * dv) / det, (-c * du + a * dv) / det))
    }

    /// The board's raw reading at depth pixel (`u_d`, `v_d`).
    #[inline]
    pub fn plane_raw(&self, u_d: f64, v_d: f64) -> f64 {
        let p = &self.file.depth.plane_raw;
        p[0] * u_d + p[1] * v_d + p[2]
    }

    /// Height above the board (mm) of a reading `raw` at a pixel whose board reads `plane_raw`.
    #[inline]
    pub fn height_mm(&self, plane_raw: f64, raw: u16) -> f64 {
        match self.file.depth.height {
            HeightModel::Tan { .. } => {
                let z_raw = self.z_lut_mm[usize::from(raw.min(2047))];
                let p = plane_raw.clamp(0.0, 2047.0);
                let i = p as usize;
                let f = (p - i as f64) as f32;
                let z_plane = self.z_lut_mm[i] * (1.0 - f) + self.z_lut_mm[i + 1] * f;
                f64::from(z_plane - z_raw)
            }
            HeightModel::Quadratic { c1, c2 } => {
                let d = plane_raw - f64::from(raw);
                c1 * d + c2 * d * d
            }
        }
    }
}

/// The current UTC time as `YYYY-MM-DDTHH:MM:SSZ` (a shell helper: cores never read the clock).
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    utc_from_unix(secs)
}

/// Unix seconds as `YYYY-MM-DDTHH:MM:SSZ` (proleptic Gregorian, the civil-from-days algorithm).
pub fn utc_from_unix(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn sample_file() -> CalibrationFile {
        CalibrationFile {
            version: CALIBRATION_VERSION,
            created_utc: utc_from_unix(0),
            method: "test".into(),
            sources: vec!["unit test".into()],
            intrinsics: IntrinsicsSection {
                source: "nominal".into(),
                model: Intrinsics {
                    fx: 523.0,
                    fy: 523.0,
                    cx: 308.0,
                    cy: 255.0,
                    dist: [0.1, -0.2, 0.0, 0.0, 0.0],
                },
                rms_px: None,
                images_used: 0,
            },
            registration: RegistrationSection {
                source: "test".into(),
                m: [[0.9, 0.01, 0.04, 20.0], [-0.01, 0.9, 0.0, 30.0]],
                rms_px: 0.0,
                pairs: 0,
            },
            depth: DepthSection {
                source: "test".into(),
                plane_raw: [0.03, -0.017, 714.5],
                plane_rms_raw: 0.7,
                plane_pixels: 1000,
                height: HeightModel::Tan {
                    a_m: 0.1236,
                    b_raw: 2842.5,
                    c_rad: 1.1863,
                },
                level_rms_mm: None,
            },
            extrinsic: ExtrinsicSection {
                source: "test".into(),
                rvec: [std::f64::consts::PI, 0.0, 0.0],
                tvec_mm: [-10.0, 5.0, 940.0],
                rms_px: 0.0,
                rms_mm: 0.0,
                points: 4,
            },
        }
    }

    #[test]
    fn the_file_round_trips_through_toml() {
        let cal = Calibration::new(sample_file()).expect("valid");
        let text = cal.to_toml().expect("toml");
        let back: CalibrationFile = toml::from_str(&text).expect("parse");
        assert_eq!(&back, cal.file());
        let again = Calibration::new(back).expect("valid");
        assert_eq!(again.id(), cal.id());
    }

    #[test]
    fn bad_files_are_rejected_naming_the_key() {
        let mut f = sample_file();
        f.version = 7;
        assert!(
            Calibration::new(f)
                .err()
                .unwrap_or_default()
                .contains("version = 7")
        );
        let mut f = sample_file();
        f.intrinsics.model.fx = -1.0;
        assert!(
            Calibration::new(f)
                .err()
                .unwrap_or_default()
                .contains("intrinsics")
        );
        let mut f = sample_file();
        f.extrinsic.rvec = [0.0; 3];
        f.extrinsic.tvec_mm = [0.0, 0.0, 940.0];
        // Identity rotation: the camera looks up from below the board.
        assert!(
            Calibration::new(f)
                .err()
                .unwrap_or_default()
                .contains("above")
        );
    }

    #[test]
    fn pixels_and_world_round_trip() {
        let cal = Calibration::new(sample_file()).expect("valid");
        for &(x, y, z) in &[
            (0.0, 0.0, 0.0),
            (250.0, -200.0, 38.1),
            (-100.0, 150.0, 304.8),
        ] {
            let (u, v) = cal.world_to_rgb(x, y, z).expect("in front");
            let (x2, y2) = cal.rgb_to_world(u, v, z).expect("on the plane");
            assert!((x - x2).abs() < 1e-6 && (y - y2).abs() < 1e-6);
        }
        let (u, v) = cal.depth_to_rgb(200.0, 300.0, 690.0);
        let (ud, vd) = cal.rgb_to_depth(u, v, 690.0).expect("invertible");
        assert!((ud - 200.0).abs() < 1e-9 && (vd - 300.0).abs() < 1e-9);
    }

    #[test]
    fn the_tan_model_reproduces_the_labs_formula() {
        let cal = Calibration::new(sample_file()).expect("valid");
        let z = |r: f64| 123.6 * (r / 2842.5 + 1.1863).tan();
        let h = cal.height_mm(720.0, 704);
        assert!((h - (z(720.0) - z(704.0))).abs() < 0.01, "{h}");
        assert!(cal.height_mm(720.0, 720).abs() < 1e-3);
    }

    #[test]
    fn utc_formatting_matches_known_dates() {
        assert_eq!(utc_from_unix(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_from_unix(1_700_000_000), "2023-11-14T22:13:20Z");
        assert_eq!(utc_from_unix(951_782_400), "2000-02-29T00:00:00Z");
    }
}
