//! The pictures of `rexarm record`: joints.png, gripper_path.png, jitter.png, final_frame.png.

use std::path::Path;

use anyhow::Context;
use kinematics::Arm;
use latency_probe::report::Measured;
use plots::{Panel, Series};
use shared_types::{BlockDetectionsV1, CameraFrameV1};
use vision::{Block, Calibration};

use super::data::{Recorded, cup_path, joint_series, marker_px, top_face_px};

/// Most points per plotted line.
pub const MAX_PLOT_POINTS: usize = 6000;
/// Half the side of the square marking a block when there is no calibration, px.
pub const MARKER_HALF_PX: f64 = 10.0;

const JOINT_NAMES: [&str; 6] = [
    "q1 base",
    "q2 shoulder",
    "q3 elbow",
    "q4 wrist 1",
    "q5 wrist 2",
    "q6 wrist 3",
];

fn series(name: &str, points: Vec<(f64, f64)>) -> Series {
    Series {
        name: name.to_owned(),
        points,
    }
}

/// `joints.png`: the six motor-frame joint angles over time (seed Figs. 4 to 6), base and arm
/// joints in one panel, the wrist in the other.
pub fn joints_png(path: &Path, recorded: &Recorded) -> anyhow::Result<()> {
    let mut lines = joint_series(&recorded.joints, recorded.origin_ns(), MAX_PLOT_POINTS);
    let wrist: Vec<Series> = lines
        .drain(3..)
        .zip(&JOINT_NAMES[3..])
        .map(|(p, n)| series(n, p))
        .collect();
    let arm: Vec<Series> = lines
        .into_iter()
        .zip(&JOINT_NAMES[..3])
        .map(|(p, n)| series(n, p))
        .collect();
    let panels = [
        Panel {
            title: "base, shoulder, elbow".into(),
            y_label: "angle (deg)".into(),
            series: arm,
        },
        Panel {
            title: "wrist".into(),
            y_label: "angle (deg)".into(),
            series: wrist,
        },
    ];
    plots::panels(
        path,
        "joint angles (motor frame) from arm/state",
        "t (s)",
        &panels,
        1200,
    )
    .with_context(|| format!("writing {}", path.display()))
}

/// `gripper_path.png`: the cup's world x, y, z over time and its track seen from above, from
/// the forward kinematics of the recorded joints.
pub fn gripper_path_png(path: &Path, arm: &Arm, recorded: &Recorded) -> anyhow::Result<()> {
    let cup = cup_path(arm, &recorded.joints, recorded.origin_ns(), MAX_PLOT_POINTS);
    let axis = |k: usize, name: &str| Panel {
        title: format!("cup {name}"),
        y_label: format!("{name} (mm)"),
        series: vec![series(name, cup.iter().map(|(t, p)| (*t, p[k])).collect())],
    };
    let top = Panel {
        title: "top view (world x-y; the dot is the start)".into(),
        y_label: "y (mm)".into(),
        series: vec![series(
            "cup",
            cup.iter().map(|(_, p)| (p[0], p[1])).collect(),
        )],
    };
    plots::panels_with_top_view(
        path,
        "suction cup in the world frame (forward kinematics of arm/state)",
        "t (s)",
        &[axis(0, "x"), axis(1, "y"), axis(2, "z")],
        &top,
    )
    .with_context(|| format!("writing {}", path.display()))
}

/// `jitter.png`: the histogram of the loop's wake-up lateness, p50 / p99 / max in the title.
pub fn jitter_png(path: &Path, lateness: &Measured) -> anyhow::Result<()> {
    let f = &lateness.figures;
    let us = |v: Option<u64>| v.map_or(f64::NAN, |ns| ns as f64 / 1e3);
    let title = format!(
        "servo loop wake-up lateness: p50 {:.1} us, p99 {:.1} us, max {:.1} us ({} cycles)",
        us(f.p50_ns),
        us(f.p99_ns),
        us(f.max_ns),
        f.count
    );
    latency_probe::report::plot(path, &title, &[lateness])
        .with_context(|| format!("writing {}", path.display()))
}

/// The wire's blocks as the overlay draws them: the top face projected through `calibration`,
/// or a square mark at the detected centre without one.
pub fn overlay_blocks(
    blocks: &BlockDetectionsV1,
    size_mm: f64,
    calibration: Option<&Calibration>,
) -> Vec<Block> {
    // Validated on receipt; a count that does not decode draws nothing.
    blocks
        .blocks()
        .unwrap_or(&[])
        .iter()
        .filter_map(|b| {
            let color = b.color().ok()?;
            let corners_px = calibration
                .and_then(|cal| top_face_px(b, size_mm, |x, y, z| cal.world_to_rgb(x, y, z)))
                .unwrap_or_else(|| marker_px(b, MARKER_HALF_PX));
            Some(Block {
                color,
                x_mm: b.x_mm,
                y_mm: b.y_mm,
                z_mm: b.z_mm,
                yaw_rad: b.yaw_rad,
                layer: b.layer,
                u_px: b.u_px,
                v_px: b.v_px,
                confidence: b.confidence,
                corners_px,
                measured_z_mm: b.z_mm,
            })
        })
        .collect()
}

/// `final_frame.png`: the newest camera frame with the newest detections drawn over it (the
/// overlay of `rexarm detect`).
pub fn final_frame_png(path: &Path, frame: &CameraFrameV1, blocks: &[Block]) -> anyhow::Result<()> {
    vision::overlay::write_overlay(path, &frame.rgb, blocks, None)
        .with_context(|| format!("writing {}", path.display()))
}
