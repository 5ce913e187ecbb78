//! `rexarm detect` and `rexarm calibrate` as a user runs them: on the real frames, on OpenCV's
//! sample chessboards, and on bad input (a clear error and exit status 1, never a panic).
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn data() -> PathBuf {
    let d = workspace().join("../shared/data/kinect-armlab-2017");
    assert!(
        d.join("ex0_bgr.png").is_file(),
        "the real frames are missing at {}",
        d.display()
    );
    d
}

fn rexarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rexarm"))
        .current_dir(workspace())
        .args(args)
        .output()
        .expect("run rexarm")
}

fn colors(dir: &Path) -> PathBuf {
    let out = dir.join("colors.toml");
    let o = rexarm(&[
        "calibrate",
        "colors",
        "--labels",
        "libs/vision/fixtures/armlab2017_labels.toml",
        "--data",
        data().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    // Trained on ex0 and ex3 only; the held-out frames score perfectly.
    assert_eq!(v["trained_on"], serde_json::json!(["ex0", "ex3"]));
    let test = &v["test"];
    assert_eq!(test["labelled"], test["color_correct"], "{v}");
    assert_eq!(test["labelled"], test["detected"], "{v}");
    out
}

#[test]
fn detect_auto_on_ex0_finds_the_eight_colours_and_draws_an_overlay() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = colors(dir.path());
    let overlay = dir.path().join("ex0.png");
    let d = data();
    let o = rexarm(&[
        "detect",
        "--rgb",
        d.join("ex0_bgr.png").to_str().unwrap(),
        "--depth",
        d.join("ex0_depth16.png").to_str().unwrap(),
        "--auto",
        "--block-mm",
        "38.1",
        "--board-mm",
        "605",
        "--colors",
        model.to_str().unwrap(),
        "--overlay",
        overlay.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("using calibration"), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let blocks = v["blocks"].as_array().expect("blocks");
    let mut names: Vec<&str> = blocks
        .iter()
        .map(|b| b["color"].as_str().unwrap())
        .collect();
    names.sort_unstable();
    assert_eq!(
        names,
        [
            "black", "blue", "green", "orange", "pink", "red", "violet", "yellow"
        ]
    );
    for key in [
        "x_mm",
        "y_mm",
        "z_mm",
        "yaw_rad",
        "layer",
        "u_px",
        "v_px",
        "confidence",
    ] {
        assert!(blocks[0].get(key).is_some(), "{key} missing");
    }
    assert!(
        std::fs::metadata(&overlay)
            .map(|m| m.len() > 10_000)
            .unwrap_or(false)
    );
}

#[test]
fn calibrate_auto_then_detect_from_the_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = colors(dir.path());
    let cal = dir.path().join("calibration.toml");
    let d = data();
    let (rgb, depth) = (d.join("ex1_bgr.png"), d.join("ex1_depth16.png"));
    let o = rexarm(&[
        "calibrate",
        "auto",
        "--rgb",
        rgb.to_str().unwrap(),
        "--depth",
        depth.to_str().unwrap(),
        "--board-mm",
        "605",
        "--out",
        cal.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&cal).expect("written");
    for key in [
        "version = 1",
        "created_utc",
        "[registration]",
        "rms_px",
        "[depth]",
        "plane_rms_raw",
        "[extrinsic]",
        "ex1_bgr.png",
    ] {
        assert!(text.contains(key), "{key} missing from\n{text}");
    }
    // Refit Eq. 10 from the README's levels into the same file.
    let o = rexarm(&[
        "calibrate",
        "depth",
        "--calib",
        cal.to_str().unwrap(),
        "--levels",
        "704=38.1;689=76.2;671=114.3;652=152.4;623=190.5;595=228.6;566=266.7;532=304.8",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::read_to_string(&cal).unwrap().contains("quadratic"));
    let o = rexarm(&[
        "detect",
        "--rgb",
        rgb.to_str().unwrap(),
        "--depth",
        depth.to_str().unwrap(),
        "--calib",
        cal.to_str().unwrap(),
        "--block-mm",
        "38.1",
        "--board-mm",
        "605",
        "--colors",
        model.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let mut layers: Vec<u64> = v["blocks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["layer"].as_u64().unwrap())
        .collect();
    layers.sort_unstable();
    assert_eq!(layers, [1, 2, 3, 4, 5, 6, 7, 8]);
}

#[test]
fn calibrate_intrinsic_prints_the_contract_json() {
    let o = rexarm(&[
        "calibrate",
        "intrinsic",
        "--images",
        "/usr/share/doc/opencv-doc/examples/data/left??.jpg",
        "--pattern",
        "9x6",
        "--square-mm",
        "25",
        "--json",
    ]);
    assert!(
        o.status.success(),
        "apt-get install -y opencv-doc? {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    for key in ["fx", "fy", "cx", "cy", "rms_px", "images_used"] {
        assert!(v[key].is_number(), "{key}: {v}");
    }
    assert_eq!(v["dist"].as_array().map(Vec::len), Some(5));
    assert_eq!(v["images_used"], 13);
}

#[test]
fn bad_images_are_clear_errors() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = data();
    let rgb = d.join("ex0_bgr.png");
    let depth = d.join("ex0_depth16.png");
    let junk = dir.path().join("junk.png");
    std::fs::write(&junk, b"not a png").unwrap();
    let cases: [(&Path, &Path, &str); 4] = [
        (&junk, &depth, "not an image"),
        (&dir.path().join("missing.png"), &depth, "no such file"),
        (&rgb, &rgb, "16-bit"),
        (&depth, &depth, "8-bit colour"),
    ];
    for (r, dp, needle) in cases {
        let o = rexarm(&[
            "detect",
            "--rgb",
            r.to_str().unwrap(),
            "--depth",
            dp.to_str().unwrap(),
            "--auto",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(needle), "{needle:?} not in {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    // Wrong size: one of OpenCV's 512x512 samples.
    let small = "/usr/share/doc/opencv-doc/examples/data/chicky_512.png";
    let o = rexarm(&[
        "detect",
        "--rgb",
        small,
        "--depth",
        depth.to_str().unwrap(),
        "--auto",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("512x512, expected 640x480"), "{err}");
    assert_eq!(o.status.code(), Some(1));
}

/// `rexarm calibrate lab`: the calibration it writes maps the board and the tower's heights into
/// the virtual camera's image where the camera's hidden rig does, to a fraction of a pixel, and
/// is stamped with when and how it was made.
#[test]
fn calibrate_lab_reads_the_hidden_camera_of_its_seed() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("lab.toml");
    let seed = 3_u64;
    let o = rexarm(&[
        "calibrate",
        "lab",
        "--seed",
        &seed.to_string(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let cal = vision::calibration::Calibration::load(&out).expect("the written calibration loads");
    assert_eq!(v["id"], format!("{:016x}", cal.id()), "{v}");
    assert_eq!(v["seed"], seed);
    assert!(v["chessboard_views_used"].as_u64() >= Some(10), "{v}");
    assert!(
        !cal.file().created_utc.starts_with("2026-01-01"),
        "{}",
        cal.file().created_utc
    );
    assert!(
        cal.file().sources[0].contains(&format!("--seed {seed}")),
        "{:?}",
        cal.file().sources
    );

    let cell = rt_config::CellConfig::load(workspace().join("config/cell.toml")).expect("cell");
    let truth = render::Rig::sampled(cell.camera(), seed).expect("rig");
    let nominal = render::Rig::nominal(cell.camera()).expect("rig");
    // The worst miss on the board and up to four layers, and at the tower's place up to eight.
    let mut worst_px = 0.0_f64;
    let mut tower_worst_px = 0.0_f64;
    let mut nominal_worst_px = 0.0_f64;
    for x_mm in [-250.0, -150.0, 0.0, 150.0, 250.0] {
        for y_mm in [-250.0, 0.0, 250.0] {
            for z_mm in [0.0, 152.0, 304.0] {
                let [u, v] = truth.rgb.project_mm([x_mm, y_mm, z_mm]).expect("in view");
                let (cu, cv) = cal.world_to_rgb(x_mm, y_mm, z_mm).expect("projects");
                let miss_px = (cu - u).hypot(cv - v);
                if z_mm <= 152.0 {
                    worst_px = worst_px.max(miss_px);
                }
                if (x_mm, y_mm) == (-150.0, 0.0) {
                    tower_worst_px = tower_worst_px.max(miss_px);
                }
                let [nu, nv] = nominal.rgb.project_mm([x_mm, y_mm, z_mm]).expect("in view");
                nominal_worst_px = nominal_worst_px.max((nu - u).hypot(nv - v));
            }
        }
    }
    assert!(worst_px < 1.0, "{worst_px} px off the hidden rig");
    assert!(tower_worst_px < 1.0, "{tower_worst_px} px off at the tower");
    // The rig is not the nominal camera, so the match is the calibration's work.
    assert!(nominal_worst_px > 5.0, "{nominal_worst_px} px");

    // A place it cannot write is an error naming it, and exit status 1.
    let bad = dir.path().join("missing/dir/lab.toml");
    let o = rexarm(&["calibrate", "lab", "--out", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("missing/dir"), "{err}");
}
