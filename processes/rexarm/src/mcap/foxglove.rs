//! The Foxglove JSON messages of a recording, from the wire samples: the camera's JPEG
//! (`foxglove.CompressedImage`), the detections on the image (`foxglove.ImageAnnotations`) and
//! as cubes in 3D (`foxglove.SceneUpdate`), and the arm's frames (`foxglove.FrameTransforms`).
//! Pure: samples and settings in, JSON bytes out.
//!
//! Foxglove's 3D scene is in metres: every `_mm` of the wire is divided by 1000 here.

use kinematics::{ChainFrames, JOINT_NAMES, Se3};
use nalgebra::UnitQuaternion;
use serde::Serialize;
use shared_types::{BlockColor, BlockDetectionsV1, BlockV1};

use crate::record::data::{marker_px, top_face_px};

/// The frame of the world (board surface at the base axis, z up) in the transforms and scenes.
pub const WORLD_FRAME: &str = "world";
/// The camera's frame id in the images and annotations.
pub const CAMERA_FRAME: &str = "camera";
/// The frame after the last DH row: the suction cup's face.
pub const CUP_FRAME: &str = "cup";
/// Half the side of the square drawn around a block when no calibration projects its face, px.
pub const MARKER_HALF_PX: f64 = 10.0;

/// Projects a world point (mm) into the RGB image (px); `None` where it does not project.
pub type Project<'a> = &'a dyn Fn(f64, f64, f64) -> Option<(f64, f64)>;

/// Foxglove's `time` of a CLOCK_MONOTONIC stamp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds within the second.
    pub nsec: u32,
}

impl Time {
    /// The time of `stamp_ns`.
    pub const fn of_ns(stamp_ns: u64) -> Self {
        Self {
            sec: stamp_ns / 1_000_000_000,
            // Below 1e9: fits.
            nsec: (stamp_ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

impl Color {
    const CLEAR: Self = Self {
        r: 0.0,
        g: 0.0,
        b: 0.0,
        a: 0.0,
    };
    const WHITE: Self = Self {
        r: 1.0,
        g: 1.0,
        b: 1.0,
        a: 1.0,
    };
    const SHADE: Self = Self {
        r: 0.0,
        g: 0.0,
        b: 0.0,
        a: 0.6,
    };

    /// The paint of a block of `color` (the renderer's measured top-face colour).
    fn of_block(color: Option<BlockColor>, a: f64) -> Self {
        let [r, g, b] = color.map_or([128.0, 128.0, 128.0], render::block_base);
        Self {
            r: f64::from(r) / 255.0,
            g: f64::from(g) / 255.0,
            b: f64::from(b) / 255.0,
            a,
        }
    }
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Point2 {
    x: f64,
    y: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

impl Quaternion {
    fn about_z(yaw_rad: f64) -> Self {
        let (s, c) = (yaw_rad / 2.0).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }
}

/// Standard base64 (RFC 4648, with padding): Foxglove's `contentEncoding: base64`.
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for (i, shift) in [18u32, 12, 6, 0].into_iter().enumerate() {
            if i <= chunk.len() {
                out.push(char::from(ALPHABET[((n >> shift) & 63) as usize]));
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[derive(Serialize)]
struct CompressedImage<'a> {
    timestamp: Time,
    frame_id: &'a str,
    data: String,
    format: &'a str,
}

/// `foxglove.CompressedImage` of a JPEG taken at `stamp_ns`.
pub fn compressed_image(stamp_ns: u64, jpeg: &[u8]) -> Vec<u8> {
    to_json(&CompressedImage {
        timestamp: Time::of_ns(stamp_ns),
        frame_id: CAMERA_FRAME,
        data: base64(jpeg),
        format: "jpeg",
    })
}

#[derive(Serialize)]
struct Circle {
    timestamp: Time,
    position: Point2,
    diameter: f64,
    thickness: f64,
    fill_color: Color,
    outline_color: Color,
}

#[derive(Serialize)]
struct Points {
    timestamp: Time,
    #[serde(rename = "type")]
    kind: u8,
    points: Vec<Point2>,
    outline_color: Color,
    outline_colors: Vec<Color>,
    fill_color: Color,
    thickness: f64,
}

#[derive(Serialize)]
struct Text {
    timestamp: Time,
    position: Point2,
    text: String,
    font_size: f64,
    text_color: Color,
    background_color: Color,
}

#[derive(Serialize)]
struct ImageAnnotations {
    circles: Vec<Circle>,
    points: Vec<Points>,
    texts: Vec<Text>,
}

/// `LINE_LOOP` of Foxglove's `PointsAnnotationType`.
const LINE_LOOP: u8 = 2;

/// The blocks' label: colour, layer and confidence.
fn label(b: &BlockV1) -> String {
    let color = b.color().map_or("?", BlockColor::name);
    format!("{color} L{} {:.2}", b.layer, b.confidence)
}

/// `foxglove.ImageAnnotations` of one detections sample on the image it was found in (stamped
/// with the frame's capture time, so the image panel pairs them): each block's top face as a
/// closed polygon (projected by `project`, world mm to px; without it, or where a corner does
/// not project, a square around the detected centre), its centre and its label.
pub fn image_annotations(
    d: &BlockDetectionsV1,
    size_mm: f64,
    project: Option<Project<'_>>,
) -> Vec<u8> {
    let t = Time::of_ns(d.frame_stamp_ns);
    let blocks = d.blocks().unwrap_or(&[]);
    let mut out = ImageAnnotations {
        circles: Vec::with_capacity(blocks.len()),
        points: Vec::with_capacity(blocks.len()),
        texts: Vec::with_capacity(blocks.len()),
    };
    for b in blocks {
        let paint = Color::of_block(b.color().ok(), 1.0);
        let corners = project
            .and_then(|p| top_face_px(b, size_mm, p))
            .unwrap_or_else(|| marker_px(b, MARKER_HALF_PX));
        out.points.push(Points {
            timestamp: t,
            kind: LINE_LOOP,
            points: corners.iter().map(|&(x, y)| Point2 { x, y }).collect(),
            outline_color: paint,
            outline_colors: Vec::new(),
            fill_color: Color::CLEAR,
            thickness: 2.0,
        });
        out.circles.push(Circle {
            timestamp: t,
            position: Point2 {
                x: b.u_px,
                y: b.v_px,
            },
            diameter: 5.0,
            thickness: 1.0,
            fill_color: paint,
            outline_color: Color::WHITE,
        });
        let top_px = corners.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
        out.texts.push(Text {
            timestamp: t,
            position: Point2 {
                x: b.u_px - 20.0,
                y: top_px - 4.0,
            },
            text: label(b),
            font_size: 12.0,
            text_color: Color::WHITE,
            background_color: Color::SHADE,
        });
    }
    to_json(&out)
}

#[derive(Serialize)]
struct Pose {
    position: Vector3,
    orientation: Quaternion,
}

#[derive(Serialize)]
struct Cube {
    pose: Pose,
    size: Vector3,
    color: Color,
}

#[derive(Serialize)]
struct TextPrimitive {
    pose: Pose,
    billboard: bool,
    font_size: f64,
    scale_invariant: bool,
    color: Color,
    text: String,
}

#[derive(Serialize)]
struct KeyValue {
    key: &'static str,
    value: String,
}

#[derive(Serialize)]
struct Entity<'a> {
    timestamp: Time,
    frame_id: &'a str,
    id: &'a str,
    lifetime: Time,
    frame_locked: bool,
    metadata: Vec<KeyValue>,
    arrows: [(); 0],
    cubes: Vec<Cube>,
    spheres: [(); 0],
    cylinders: [(); 0],
    lines: [(); 0],
    triangles: [(); 0],
    texts: Vec<TextPrimitive>,
    models: [(); 0],
}

#[derive(Serialize)]
struct SceneUpdate<'a> {
    deletions: [(); 0],
    entities: [Entity<'a>; 1],
}

/// `foxglove.SceneUpdate` of one detections (or truth) sample: one entity `id` in the world
/// frame holding a cube per block (its top face where the wire says, `size_mm` on a side,
/// turned by its yaw, in its colour; `alpha` below 1 to tell the truth from the detections)
/// and a label above each. The entity replaces the previous one of the same id, so blocks no
/// longer seen disappear.
pub fn scene_update(d: &BlockDetectionsV1, id: &str, size_mm: f64, alpha: f64) -> Vec<u8> {
    let blocks = d.blocks().unwrap_or(&[]);
    let side_m = size_mm / 1000.0;
    let centre = |b: &BlockV1, above_m: f64| Pose {
        position: Vector3 {
            x: b.x_mm / 1000.0,
            y: b.y_mm / 1000.0,
            z: (b.z_mm - size_mm / 2.0) / 1000.0 + above_m,
        },
        orientation: Quaternion::about_z(b.yaw_rad),
    };
    let entity = Entity {
        timestamp: Time::of_ns(d.frame_stamp_ns.max(d.stamp_ns)),
        frame_id: WORLD_FRAME,
        id,
        lifetime: Time { sec: 0, nsec: 0 },
        frame_locked: false,
        metadata: vec![
            KeyValue {
                key: "frame_seq",
                value: d.frame_seq.to_string(),
            },
            KeyValue {
                key: "blocks",
                value: blocks.len().to_string(),
            },
        ],
        arrows: [],
        cubes: blocks
            .iter()
            .map(|b| Cube {
                pose: centre(b, 0.0),
                size: Vector3 {
                    x: side_m,
                    y: side_m,
                    z: side_m,
                },
                color: Color::of_block(b.color().ok(), alpha),
            })
            .collect(),
        spheres: [],
        cylinders: [],
        lines: [],
        triangles: [],
        texts: blocks
            .iter()
            .map(|b| TextPrimitive {
                pose: centre(b, side_m),
                billboard: true,
                font_size: 12.0,
                scale_invariant: true,
                color: Color::WHITE,
                text: label(b),
            })
            .collect(),
        models: [],
    };
    to_json(&SceneUpdate {
        deletions: [],
        entities: [entity],
    })
}

#[derive(Serialize)]
struct FrameTransform<'a> {
    timestamp: Time,
    parent_frame_id: &'a str,
    child_frame_id: &'a str,
    translation: Vector3,
    rotation: Quaternion,
}

#[derive(Serialize)]
struct FrameTransforms<'a> {
    transforms: Vec<FrameTransform<'a>>,
}

/// The name of chain frame `i` (0 the world, 1 ..= 5 the frame after that joint's DH row, 6
/// the cup's face).
pub fn chain_frame_name(i: usize) -> &'static str {
    match i {
        0 => WORLD_FRAME,
        i if i < JOINT_NAMES.len() => JOINT_NAMES[i - 1],
        _ => CUP_FRAME,
    }
}

fn transform_of(t: &Se3) -> (Vector3, Quaternion) {
    let q = UnitQuaternion::from_rotation_matrix(&t.rotation);
    let v = &t.translation_mm;
    (
        Vector3 {
            x: v.x / 1000.0,
            y: v.y / 1000.0,
            z: v.z / 1000.0,
        },
        Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    )
}

/// `foxglove.FrameTransforms` of the arm's chain at `stamp_ns`: each frame in its parent's
/// (`world` -> `base` -> `shoulder` -> `elbow` -> `wrist1` -> `wrist2` -> `cup`).
pub fn frame_transforms(stamp_ns: u64, chain: &ChainFrames) -> Vec<u8> {
    let t = Time::of_ns(stamp_ns);
    let transforms = chain
        .frames
        .windows(2)
        .enumerate()
        .map(|(i, pair)| {
            let (translation, rotation) = transform_of(&pair[0].inverse().compose(&pair[1]));
            FrameTransform {
                timestamp: t,
                parent_frame_id: chain_frame_name(i),
                child_frame_id: chain_frame_name(i + 1),
                translation,
                rotation,
            }
        })
        .collect();
    to_json(&FrameTransforms { transforms })
}

/// Serialises a message; our message types hold only numbers, strings and arrays, which
/// always serialise (a non-finite float becomes `null`).
pub(crate) fn to_json<T: Serialize>(value: &T) -> Vec<u8> {
    serde_json::to_vec(value).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::mcap::schemas;
    use crate::mcap::schemas::check::conforms;
    use kinematics::{Arm, FrameSet};
    use serde_json::Value;

    fn json(bytes: &[u8]) -> Value {
        serde_json::from_slice(bytes).unwrap()
    }

    fn schema(text: &str) -> Value {
        serde_json::from_str(text).unwrap()
    }

    fn detections() -> BlockDetectionsV1 {
        let mut d = BlockDetectionsV1 {
            seq: 4,
            stamp_ns: 5_000_000_123,
            frame_seq: 9,
            frame_stamp_ns: 4_990_000_000,
            ..BlockDetectionsV1::default()
        };
        for (color, x_mm, layer) in [(BlockColor::Red, 120.0, 1), (BlockColor::Blue, -60.0, 2)] {
            d.push_block(BlockV1 {
                color: color.code(),
                layer,
                x_mm,
                y_mm: 80.0,
                z_mm: 35.0 * f64::from(layer),
                yaw_rad: 0.3,
                u_px: 300.0,
                v_px: 200.0,
                confidence: 0.9,
                ..BlockV1::default()
            })
            .unwrap();
        }
        d
    }

    #[test]
    fn base64_matches_rfc_4648() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded, "{plain}");
        }
        assert_eq!(base64(&[0xFF, 0xD8, 0xFF]), "/9j/");
    }

    #[test]
    fn time_splits_seconds_and_nanoseconds() {
        assert_eq!(Time::of_ns(12_000_000_345), Time { sec: 12, nsec: 345 });
    }

    #[test]
    fn every_message_conforms_to_its_schema() {
        let img = json(&compressed_image(7_000_000_001, &[0xFF, 0xD8, 0xFF, 0xE0]));
        conforms(&schema(schemas::COMPRESSED_IMAGE), &img, "image");
        assert_eq!(img["data"], "/9j/4A==");
        assert_eq!(img["timestamp"]["nsec"], 1);

        let d = detections();
        let project = |x: f64, y: f64, _z: f64| Some((320.0 + x, 240.0 - y));
        for p in [
            None,
            Some(&project as &dyn Fn(f64, f64, f64) -> Option<(f64, f64)>),
        ] {
            let a = json(&image_annotations(&d, 35.0, p));
            conforms(&schema(schemas::IMAGE_ANNOTATIONS), &a, "annotations");
            assert_eq!(a["points"].as_array().unwrap().len(), 2);
            assert_eq!(a["points"][0]["points"].as_array().unwrap().len(), 4);
            assert_eq!(a["texts"][1]["text"], "blue L2 0.90");
            assert_eq!(a["circles"][0]["timestamp"]["sec"], 4);
        }

        let s = json(&scene_update(&d, "detections", 35.0, 1.0));
        conforms(&schema(schemas::SCENE_UPDATE), &s, "scene");
        let cube = &s["entities"][0]["cubes"][1];
        assert!((cube["pose"]["position"]["x"].as_f64().unwrap() + 0.060).abs() < 1e-12);
        // Top face at 70 mm: the cube's centre half a block lower.
        assert!((cube["pose"]["position"]["z"].as_f64().unwrap() - 0.0525).abs() < 1e-12);
        assert!((cube["size"]["x"].as_f64().unwrap() - 0.035).abs() < 1e-12);

        let arm = Arm::rexarm();
        let chain = arm.fk_frames(FrameSet::Upright, &[0.1, -0.4, 0.8, 0.2, -0.3, 0.5]);
        let tf = json(&frame_transforms(3, &chain));
        conforms(&schema(schemas::FRAME_TRANSFORMS), &tf, "tf");
        let tfs = tf["transforms"].as_array().unwrap();
        assert_eq!(tfs.len(), 6);
        assert_eq!(tfs[0]["parent_frame_id"], "world");
        assert_eq!(tfs[0]["child_frame_id"], "base");
        assert_eq!(tfs[5]["child_frame_id"], "cup");
    }

    #[test]
    fn the_transforms_compose_to_the_cup_pose() {
        let arm = Arm::rexarm();
        let q = [0.3, -0.5, 0.9, -0.2, 0.4, 0.1];
        let chain = arm.fk_frames(FrameSet::Upright, &q);
        let tf = json(&frame_transforms(0, &chain));
        let mut pose = Se3::identity();
        for t in tf["transforms"].as_array().unwrap() {
            let v = |k: &str, c: &str| t[k][c].as_f64().unwrap();
            let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                v("rotation", "w"),
                v("rotation", "x"),
                v("rotation", "y"),
                v("rotation", "z"),
            ));
            let step = Se3::new(
                rot.to_rotation_matrix(),
                nalgebra::Vector3::new(
                    v("translation", "x") * 1000.0,
                    v("translation", "y") * 1000.0,
                    v("translation", "z") * 1000.0,
                ),
            );
            pose = pose.compose(&step);
        }
        let cup = arm.fk(&q).position_mm();
        let got = pose.position_mm();
        for k in 0..3 {
            assert!((cup[k] - got[k]).abs() < 1e-9, "{cup:?} vs {got:?}");
        }
    }
}
