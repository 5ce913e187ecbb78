//! `[panel]`: the operator panel's web server (`processes/operator_panel`).

use std::net::SocketAddr;

use serde::{Deserialize, Serialize};

use crate::ConfigError;
use crate::rules::Check;

/// `[panel]`: where the operator panel listens and how fast it streams.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PanelConfig {
    /// The address the panel's web server binds, `IP:PORT`. Loopback by default: bound to any
    /// other address the panel refuses to start without a token (see the panel's README).
    pub listen: String,
    /// Telemetry events a second on the event stream, 10..=30.
    pub telemetry_hz: u32,
    /// Camera frames a second encoded for the video streams, 1..=30.
    pub video_fps: u32,
    /// JPEG quality of the video streams, 10..=100.
    pub jpeg_quality: u32,
    /// The jog speed scale the panel starts with, a fraction of each joint's speed limit, in
    /// (0, 1].
    pub speed_scale: f64,
    /// The largest joint jog one request may ask for, deg.
    pub max_jog_deg: f64,
    /// The largest Cartesian nudge of the cup one request may ask for, mm.
    pub max_nudge_mm: f64,
}

impl Default for PanelConfig {
    fn default() -> Self {
        Self {
            listen: "127.0.0.1:8550".to_owned(),
            telemetry_hz: 20,
            video_fps: 10,
            jpeg_quality: 80,
            speed_scale: 0.1,
            max_jog_deg: 30.0,
            max_nudge_mm: 50.0,
        }
    }
}

impl PanelConfig {
    /// [`listen`](Self::listen) as a socket address (checked at load).
    pub fn listen_addr(&self) -> Option<SocketAddr> {
        self.listen.parse().ok()
    }
}

/// The rules of `[panel]`.
pub(crate) fn check(c: &Check<'_>, p: &PanelConfig) -> Result<(), ConfigError> {
    c.require(
        p.listen_addr().is_some(),
        "panel.listen",
        crate::rules::quoted(&p.listen),
        || "not an IP:PORT address (e.g. \"127.0.0.1:8550\")",
    )?;
    c.int_within("panel.telemetry_hz", p.telemetry_hz, 10, 30, "Hz")?;
    c.int_within("panel.video_fps", p.video_fps, 1, 30, "fps")?;
    c.int_within("panel.jpeg_quality", p.jpeg_quality, 10, 100, "")?;
    c.positive_upto("panel.speed_scale", p.speed_scale, 1.0, "")?;
    c.positive_upto("panel.max_jog_deg", p.max_jog_deg, 90.0, "deg")?;
    c.positive_upto("panel.max_nudge_mm", p.max_nudge_mm, 200.0, "mm")?;
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_pass_and_each_bad_value_is_named() {
        let c = Check {
            path: std::path::Path::new("cell.toml"),
        };
        check(&c, &PanelConfig::default()).unwrap();
        let bad = PanelConfig {
            listen: "localhost".into(),
            ..PanelConfig::default()
        };
        let e = check(&c, &bad).unwrap_err().to_string();
        assert!(e.contains("panel.listen") && e.contains("localhost"), "{e}");
        let bad = PanelConfig {
            telemetry_hz: 100,
            ..PanelConfig::default()
        };
        let e = check(&c, &bad).unwrap_err().to_string();
        assert!(e.contains("panel.telemetry_hz"), "{e}");
        let bad = PanelConfig {
            speed_scale: 0.0,
            ..PanelConfig::default()
        };
        assert!(check(&c, &bad).is_err());
    }
}
