//! The automatic calibration on a drawn board whose truth is known: a white board with the
//! config's reference discs, seen by a camera turned a quarter turn about the vertical (so only
//! the discs can tell the board's orientation), and a depth image drawn through a known
//! registration. The calibration must recover the pose, the registration and the plane.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use nalgebra::Vector3;
use vision::camera::{Intrinsics, Pose};
use vision::frame::{HEIGHT, NO_DEPTH, PIXELS, WIDTH};
use vision::{DetectParams, Detector, Frame};

const BOARD_MM: f64 = 608.0;

fn fiducials() -> Vec<[f64; 2]> {
    rt_config::BoardConfig::default().fiducials_mm
}

struct Scene {
    k: Intrinsics,
    pose: Pose,
    /// Depth pixel to RGB pixel (no disparity term).
    reg: [[f64; 3]; 2],
}

impl Scene {
    fn new(yaw_rad: f64) -> Self {
        // Looking straight down from 940 mm: camera x = world x, camera y = -world y, then a turn.
        let down = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let turn = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), yaw_rad);
        let rotation = down * turn;
        let centre = Vector3::new(8.0, -6.0, 940.0);
        let pose = Pose {
            rotation,
            translation_mm: -(rotation * centre),
        };
        Self {
            k: Intrinsics {
                fx: 523.0,
                fy: 523.0,
                cx: 318.0,
                cy: 245.0,
                dist: [0.0; 5],
            },
            pose,
            reg: [[0.92, 0.004, 12.0], [-0.003, 0.915, 36.0]],
        }
    }

    /// World point on the board seen at an RGB pixel.
    fn world_at(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        let (x, y) = self.k.unproject_pixel(u, v);
        self.pose.ray_to_plane(x, y, 0.0).map(|p| (p.x, p.y))
    }

    fn render(&self, blocks: &[(f64, f64, [u8; 3])]) -> Frame {
        let half = BOARD_MM / 2.0;
        let fid = fiducials();
        let radius = 10.0;
        let on_block = |x: f64, y: f64| {
            blocks
                .iter()
                .find(|b| (x - b.0).abs() < 17.5 && (y - b.1).abs() < 17.5)
        };
        let mut rgb = vec![0u8; 3 * PIXELS];
        for v in 0..HEIGHT {
            for u in 0..WIDTH {
                let i = v * WIDTH + u;
                let mut px = [35u8, 33, 30];
                // Blocks are drawn at their top face (35 mm) by casting onto z = 35.
                let (x, y) = self.k.unproject_pixel(u as f64, v as f64);
                let top = self.pose.ray_to_plane(x, y, 35.0).map(|p| (p.x, p.y));
                if let Some(b) = top.and_then(|(x, y)| on_block(x, y)) {
                    px = b.2;
                } else if let Some((x, y)) = self.world_at(u as f64, v as f64)
                    && x.abs() <= half
                    && y.abs() <= half
                {
                    let lum = (205.0 + 20.0 * (y / half)) as u8;
                    px = [lum, lum, lum.saturating_sub(4)];
                    if fid.iter().any(|f| (x - f[0]).hypot(y - f[1]) <= radius) {
                        px = [25, 25, 25];
                    }
                }
                rgb[3 * i..3 * i + 3].copy_from_slice(&px);
            }
        }
        let cam = rt_config::CameraConfig::default();
        let mut depth = vec![NO_DEPTH; PIXELS];
        for v in 0..HEIGHT {
            for u in 0..WIDTH {
                let (ud, vd) = (u as f64, v as f64);
                let ru = self.reg[0][0] * ud + self.reg[0][1] * vd + self.reg[0][2];
                let rv = self.reg[1][0] * ud + self.reg[1][1] * vd + self.reg[1][2];
                let Some((x, y)) = self.world_at(ru, rv) else {
                    continue;
                };
                // Tilted board: 0.02 raw per depth column.
                let board_raw = 715.0 + 0.02 * ud - 0.01 * vd;
                let raw = if x.abs() <= half && y.abs() <= half {
                    let (xt, yt) = self.k.unproject_pixel(ru, rv);
                    let top = self.pose.ray_to_plane(xt, yt, 35.0).map(|p| (p.x, p.y));
                    if top.and_then(|(x, y)| on_block(x, y)).is_some() {
                        let z_board = cam.depth_m(board_raw);
                        cam.raw_for_depth_m(z_board - 0.035)
                    } else {
                        board_raw
                    }
                } else {
                    board_raw + 9.0
                };
                depth[v * WIDTH + u] = raw.round() as u16;
            }
        }
        Frame {
            rgb,
            depth_raw: depth,
        }
    }
}

fn inputs(k: Intrinsics) -> vision::auto::AutoInputs {
    vision::auto::AutoInputs {
        intrinsics: vision::calibration::IntrinsicsSection {
            source: "truth".into(),
            model: k,
            rms_px: None,
            images_used: 0,
        },
        camera: rt_config::CameraConfig::default(),
        board_mm: BOARD_MM,
        fiducials_mm: fiducials(),
        fiducial_diameter_mm: 20.0,
        created_utc: "2026-01-01T00:00:00Z".into(),
        sources: vec!["synthetic".into()],
    }
}

#[test]
fn a_turned_board_is_found_by_its_reference_discs() {
    let scene = Scene::new(std::f64::consts::FRAC_PI_2 + 0.03);
    let frame = scene.render(&[]);
    let (cal, report) = vision::auto::auto_calibrate(frame.view(), &inputs(scene.k)).expect("auto");
    assert_eq!(report.fiducials_matched, 5, "{report:?}");
    // Every board point maps back to the world within a millimetre.
    for &(x, y) in &[
        (0.0, 0.0),
        (250.0, 200.0),
        (-200.0, -250.0),
        (270.0, -270.0),
    ] {
        let c = scene.pose.to_camera(&Vector3::new(x, y, 0.0));
        let (u, v) = scene.k.project_normalized(c.x / c.z, c.y / c.z);
        let (xw, yw) = cal.rgb_to_world(u, v, 0.0).expect("on the board");
        assert!(
            (xw - x).hypot(yw - y) < 1.5,
            "({x}, {y}) -> ({xw:.2}, {yw:.2})"
        );
    }
    // The registration reproduces the drawn one within a pixel over the board.
    for &(ud, vd) in &[(150.0, 100.0), (450.0, 380.0), (300.0, 240.0)] {
        let (u, v) = cal.depth_to_rgb(ud, vd, cal.plane_raw(ud, vd));
        let (tu, tv) = (
            scene.reg[0][0] * ud + scene.reg[0][1] * vd + scene.reg[0][2],
            scene.reg[1][0] * ud + scene.reg[1][1] * vd + scene.reg[1][2],
        );
        assert!(
            (u - tu).hypot(v - tv) < 1.0,
            "({ud}, {vd}): ({u:.2}, {v:.2}) vs ({tu:.2}, {tv:.2})"
        );
    }
    let p = cal.file().depth.plane_raw;
    assert!(
        (p[0] - 0.02).abs() < 0.002 && (p[1] + 0.01).abs() < 0.002,
        "{p:?}"
    );
}

#[test]
fn drawn_blocks_are_found_where_they_are() {
    let scene = Scene::new(0.4);
    let blocks = [
        (120.0, 80.0, [200u8, 30, 40]),
        (-150.0, 60.0, [40, 80, 190]),
        (60.0, -170.0, [240, 210, 40]),
    ];
    let frame = scene.render(&blocks);
    let (cal, _) = vision::auto::auto_calibrate(frame.view(), &inputs(scene.k)).expect("auto");
    let samples: Vec<vision::color::LabelledFeatures> = shared_types::BlockColor::ALL
        .iter()
        .zip([
            [40u8, 40, 45],
            [200, 30, 40],
            [230, 110, 30],
            [240, 210, 40],
            [60, 140, 70],
            [40, 80, 190],
            [120, 60, 150],
            [240, 70, 130],
        ])
        .map(|(c, rgb)| vision::color::LabelledFeatures {
            color: *c,
            rgb: vec![rgb; 4],
            white: vision::white::white_of_reading([205, 205, 201]),
        })
        .collect();
    let model = vision::ColorModel::train(&samples, "t".into(), vec![]).expect("model");
    let mut det = Detector::new(model);
    let found = det
        .detect(
            frame.view(),
            &cal,
            None,
            &DetectParams::for_block(35.0, BOARD_MM),
        )
        .expect("detect");
    assert_eq!(found.len(), 3, "{found:?}");
    for (x, y, _) in blocks {
        let b = found.iter().find(|b| (b.x_mm - x).hypot(b.y_mm - y) < 3.0);
        if let Some(b) = b {
            println!("({x}, {y}): error {:.2} mm", (b.x_mm - x).hypot(b.y_mm - y));
        }
        assert!(b.is_some(), "no block near ({x}, {y}): {found:?}");
        assert_eq!(b.map(|b| b.layer), Some(1));
        // Drawn square to the world axes: yaw 0 (modulo 90 degrees).
        assert!(b.map(|b| b.yaw_rad.abs() < 0.05).unwrap_or(false), "{b:?}");
    }
    let names: Vec<&str> = found.iter().map(|b| b.color.name()).collect();
    for n in ["red", "blue", "yellow"] {
        assert!(names.contains(&n), "{names:?}");
    }
}

#[test]
fn blocks_under_the_arms_links_are_masked() {
    let arm = kinematics::Arm::rexarm();
    let q = [0.3, 0.9, 0.6, 0.0, 0.0, 0.0];
    let frames = arm.fk_frames(kinematics::FrameSet::Upright, &q);
    // Under the middle of the forearm (frames 3 -> 4), and one well clear of the arm.
    let a = frames.frames[3].position_mm();
    let b = frames.frames[4].position_mm();
    let under = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]));
    let clear = (-180.0, -150.0);
    let scene = Scene::new(0.0);
    let frame = scene.render(&[
        (under.0, under.1, [200, 30, 40]),
        (clear.0, clear.1, [40, 80, 190]),
    ]);
    let (cal, _) = vision::auto::auto_calibrate(frame.view(), &inputs(scene.k)).expect("auto");
    let samples: Vec<vision::color::LabelledFeatures> = shared_types::BlockColor::ALL
        .iter()
        .map(|c| vision::color::LabelledFeatures {
            color: *c,
            rgb: vec![[c.code() * 30, 100, 200 - c.code() * 20]; 2],
            white: vision::white::white_of_reading([205, 205, 201]),
        })
        .collect();
    let mut det =
        Detector::new(vision::ColorModel::train(&samples, "t".into(), vec![]).expect("model"));
    let params = DetectParams::for_block(35.0, BOARD_MM);
    let free = det
        .detect(frame.view(), &cal, None, &params)
        .expect("detect");
    assert_eq!(free.len(), 2, "{free:?}");
    let state = vision::ArmState {
        arm: &arm,
        q_rad: &q,
    };
    let masked = det
        .detect(frame.view(), &cal, Some(state), &params)
        .expect("detect");
    assert_eq!(masked.len(), 1, "{masked:?}");
    assert!(
        (masked[0].x_mm - clear.0).hypot(masked[0].y_mm - clear.1) < 3.0,
        "{masked:?}"
    );
    // The seed's fallback: a disc around the base.
    let mut centre = params.clone();
    centre.base_mask_radius_mm = 300.0;
    assert!(
        det.detect(frame.view(), &cal, None, &centre)
            .expect("detect")
            .is_empty()
    );
}

#[test]
fn two_blocks_touching_side_by_side_are_two_blocks() {
    let scene = Scene::new(0.0);
    // Two red cubes sharing a face, and a lone blue one.
    let blocks = [
        (100.0, 50.0, [200u8, 30, 40]),
        (135.0, 50.0, [200, 30, 40]),
        (-120.0, -90.0, [40, 80, 190]),
    ];
    let frame = scene.render(&blocks);
    let (cal, _) = vision::auto::auto_calibrate(frame.view(), &inputs(scene.k)).expect("auto");
    let samples: Vec<vision::color::LabelledFeatures> = shared_types::BlockColor::ALL
        .iter()
        .zip([
            [40u8, 40, 45],
            [200, 30, 40],
            [230, 110, 30],
            [240, 210, 40],
            [60, 140, 70],
            [40, 80, 190],
            [120, 60, 150],
            [240, 70, 130],
        ])
        .map(|(c, rgb)| vision::color::LabelledFeatures {
            color: *c,
            rgb: vec![rgb; 4],
            white: vision::white::white_of_reading([205, 205, 201]),
        })
        .collect();
    let mut det =
        Detector::new(vision::ColorModel::train(&samples, "t".into(), vec![]).expect("model"));
    let found = det
        .detect(
            frame.view(),
            &cal,
            None,
            &DetectParams::for_block(35.0, BOARD_MM),
        )
        .expect("detect");
    assert_eq!(found.len(), 3, "{found:?}");
    for (x, y, _) in blocks {
        let b = found.iter().find(|b| (b.x_mm - x).hypot(b.y_mm - y) < 3.0);
        assert!(b.is_some(), "no block near ({x}, {y}): {found:?}");
    }
}
