//! `rexarm calibrate ...`: intrinsics from chessboards, the depth-to-RGB registration, the depth
//! model, the board pose, all of it from the scene (`auto`), and the colour model.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};
use clap::{Args, Subcommand};
use serde_json::json;
use vision::calibration::{
    Calibration, CalibrationFile, ExtrinsicSection, HeightModel, IntrinsicsSection,
    RegistrationSection, utc_now,
};
use vision::fit::{self, PointPair};
use vision::{DepthFormat, Frame};

use crate::detect_cmd::{DEFAULT_CALIBRATION, DEFAULT_COLORS, parse_depth_format};
use crate::{CliError, load_config};

/// Arguments of `rexarm calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Which calibration.
    #[command(subcommand)]
    pub step: CalibrateStep,
}

/// The calibration steps.
#[derive(Debug, Subcommand)]
pub enum CalibrateStep {
    /// RGB intrinsics from chessboard images (findChessboardCorners, cornerSubPix, calibrateCamera).
    Intrinsic(IntrinsicArgs),
    /// Depth-to-RGB registration: least squares from point pairs, or from the scene (--auto).
    Register(StepArgs),
    /// Raw disparity to height: the board plane from a depth image, Eq. 10 from level pairs.
    Depth(StepArgs),
    /// The board pose: from clicked board points (--points), or the reference marks (--auto).
    Extrinsic(StepArgs),
    /// All of it from what the camera sees now (one RGB and depth frame of the board).
    Auto(AutoArgs),
    /// Learn the colour model from labelled frames; score the detector on every labelled frame.
    Colors(ColorsArgs),
    /// The lab's bench session for the virtual cell's camera: chessboard views, the empty board
    /// and plates at heights, rendered through it; the calibration from those images alone.
    Lab(crate::calibrate_lab::LabArgs),
    /// The lab's calibration of the virtual cell's arm: the planner's calibrate-arm routine
    /// (blocks placed and seen) in a lockstep copy of the cell, then the fit.
    Arm(crate::calibrate_arm::ArmArgs),
}

impl CalibrateStep {
    /// Whether JSON output was asked for.
    pub fn json(&self) -> bool {
        match self {
            Self::Intrinsic(a) => a.json,
            Self::Register(a) | Self::Depth(a) | Self::Extrinsic(a) => a.json,
            Self::Auto(a) => a.json,
            Self::Colors(a) => a.json,
            Self::Lab(a) => a.json,
            Self::Arm(a) => a.json,
        }
    }
}

/// Arguments of `rexarm calibrate intrinsic`.
#[derive(Debug, Args)]
pub struct IntrinsicArgs {
    /// Chessboard images: a path or a glob in the file name (`data/left*.jpg`).
    #[arg(long)]
    pub images: String,
    /// Inner corners, `COLSxROWS` (OpenCV's sample images: 9x6).
    #[arg(long, default_value = "9x6")]
    pub pattern: String,
    /// Square size, mm.
    #[arg(long, default_value_t = 25.0)]
    pub square_mm: f64,
    /// Also write the result as an `[intrinsics]` TOML file for `calibrate auto --intrinsics`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print JSON: {"fx","fy","cx","cy","dist","rms_px","images_used"}.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `calibrate register`, `depth` and `extrinsic`: one section of the calibration
/// file is replaced, the others are kept.
#[derive(Debug, Args)]
pub struct StepArgs {
    /// The calibration file to update (it is also the base: the other sections come from it;
    /// without it, --rgb and --depth give an automatic base).
    #[arg(long, default_value = DEFAULT_CALIBRATION)]
    pub calib: PathBuf,
    /// Where to write (default: --calib).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// An RGB image of the board.
    #[arg(long)]
    pub rgb: Option<PathBuf>,
    /// A depth image of the board.
    #[arg(long)]
    pub depth: Option<PathBuf>,
    /// Depth file encoding: armlab16, raw11, mm.
    #[arg(long, default_value = "armlab16", value_parser = parse_depth_format)]
    pub depth_format: DepthFormat,
    /// Board side, mm (default: `[board] size_mm`).
    #[arg(long)]
    pub board_mm: Option<f64>,
    /// From the scene instead of pairs or points (needs --rgb and --depth).
    #[arg(long)]
    pub auto: bool,
    /// register: `UD,VD[,RAW]=U,V;...` depth pixel (and raw reading) to RGB pixel, three or more.
    #[arg(long)]
    pub pairs: Option<String>,
    /// depth: `RAW=MM;...` or `UD,VD,RAW=MM;...`, five or more readings of known height (Eq. 10).
    #[arg(long)]
    pub levels: Option<String>,
    /// extrinsic: `U,V=X,Y;...` RGB pixels of known board points (world mm), four or more.
    #[arg(long)]
    pub points: Option<String>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `rexarm calibrate auto`.
#[derive(Debug, Args)]
pub struct AutoArgs {
    /// RGB image of the board.
    #[arg(long)]
    pub rgb: PathBuf,
    /// Depth image of the board.
    #[arg(long)]
    pub depth: PathBuf,
    /// Depth file encoding: armlab16, raw11, mm.
    #[arg(long, default_value = "armlab16", value_parser = parse_depth_format)]
    pub depth_format: DepthFormat,
    /// Intrinsics from `calibrate intrinsic --out` (default: the config's nominal values).
    #[arg(long)]
    pub intrinsics: Option<PathBuf>,
    /// Board side, mm (default: `[board] size_mm`; the real frames' board is 605).
    #[arg(long)]
    pub board_mm: Option<f64>,
    /// Where to write the calibration.
    #[arg(long, default_value = DEFAULT_CALIBRATION)]
    pub out: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `rexarm calibrate colors`.
#[derive(Debug, Args)]
pub struct ColorsArgs {
    /// The label file (e.g. libs/vision/fixtures/armlab2017_labels.toml).
    #[arg(long)]
    pub labels: PathBuf,
    /// The directory the label file's frames are in.
    #[arg(long)]
    pub data: PathBuf,
    /// Where to write the colour model.
    #[arg(long, default_value = DEFAULT_COLORS)]
    pub out: PathBuf,
    /// Depth file encoding of the frames.
    #[arg(long, default_value = "armlab16", value_parser = parse_depth_format)]
    pub depth_format: DepthFormat,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `rexarm calibrate ...`.
pub fn calibrate(config: &Path, args: &CalibrateArgs) -> Result<String, CliError> {
    match &args.step {
        CalibrateStep::Intrinsic(a) => intrinsic(a),
        CalibrateStep::Register(a) => register(config, a),
        CalibrateStep::Depth(a) => depth(config, a),
        CalibrateStep::Extrinsic(a) => extrinsic(config, a),
        CalibrateStep::Auto(a) => auto(config, a),
        CalibrateStep::Colors(a) => crate::colors_cmd::colors(config, a),
        CalibrateStep::Lab(a) => crate::calibrate_lab::lab(config, a),
        CalibrateStep::Arm(a) => crate::calibrate_arm::arm(config, a),
    }
}

fn parse_pattern(s: &str) -> Result<(u32, u32), CliError> {
    let (c, r) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| anyhow!("--pattern {s:?}: expected COLSxROWS, e.g. 9x6"))?;
    let parse = |t: &str| {
        t.trim()
            .parse::<u32>()
            .map_err(|_| anyhow!("--pattern {s:?}: {t:?} is not a count"))
    };
    Ok((parse(c)?, parse(r)?))
}

fn intrinsic(a: &IntrinsicArgs) -> Result<String, CliError> {
    let (cols, rows) = parse_pattern(&a.pattern)?;
    let images = vision::intrinsic::expand_glob(&a.images).context("--images")?;
    let r = vision::intrinsic::calibrate_chessboard(&images, cols, rows, a.square_mm)?;
    if let Some(out) = &a.out {
        let section = IntrinsicsSection {
            source: format!(
                "chessboard {cols}x{rows} x {} mm: {} of {} images of {}",
                a.square_mm, r.images_used, r.images_given, a.images
            ),
            model: r.intrinsics(),
            rms_px: Some(r.rms_px),
            images_used: r.images_used,
        };
        let text = toml::to_string(&section).context("encoding the intrinsics")?;
        std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
    }
    if a.json {
        return Ok(serde_json::to_string(&r).context("encoding JSON")?);
    }
    Ok(format!(
        "fx {:.3} fy {:.3} cx {:.3} cy {:.3} px\ndist k1 {:.6} k2 {:.6} p1 {:.6} p2 {:.6} k3 {:.6}\nrms {:.4} px over {} of {} images",
        r.fx,
        r.fy,
        r.cx,
        r.cy,
        r.dist[0],
        r.dist[1],
        r.dist[2],
        r.dist[3],
        r.dist[4],
        r.rms_px,
        r.images_used,
        r.images_given
    ))
}

fn load_frame(
    cell: &rt_config::CellConfig,
    rgb: &Path,
    depth: &Path,
    format: DepthFormat,
) -> Result<Frame, CliError> {
    Ok(Frame::load(rgb, depth, format, cell.camera()).context("loading the frame")?)
}

/// The base calibration of a step: the file at --calib, or the automatic one from --rgb/--depth.
fn base(
    cell: &rt_config::CellConfig,
    a: &StepArgs,
) -> Result<(CalibrationFile, Option<Frame>), CliError> {
    let frame = match (&a.rgb, &a.depth) {
        (Some(r), Some(d)) => Some(load_frame(cell, r, d, a.depth_format)?),
        (None, None) => None,
        _ => return Err(anyhow!("give both --rgb and --depth, or neither").into()),
    };
    if a.calib.is_file() {
        let cal = Calibration::load(&a.calib).context("loading the base calibration")?;
        return Ok((cal.file().clone(), frame));
    }
    let Some(frame) = frame else {
        return Err(anyhow!(
            "{} does not exist: give --rgb and --depth of the board (or run `rexarm calibrate auto`)",
            a.calib.display()
        )
        .into());
    };
    let inputs =
        vision::auto::AutoInputs::from_config(cell, None, a.board_mm, utc_now(), sources_of(a));
    let (cal, _) = vision::auto::auto_calibrate(frame.view(), &inputs)
        .context("automatic base calibration")?;
    Ok((cal.file().clone(), Some(frame)))
}

fn sources_of(a: &StepArgs) -> Vec<String> {
    [&a.rgb, &a.depth]
        .into_iter()
        .flatten()
        .map(|p| p.display().to_string())
        .collect()
}

/// Splits `A,B[,C]=D,E;...` into number lists.
/// One `A,B=C,D` item: the numbers left and right of `=`.
type NumberPair = (Vec<f64>, Vec<f64>);

fn parse_pairs(s: &str, what: &str) -> Result<Vec<NumberPair>, CliError> {
    let mut out = Vec::new();
    for (i, item) in s
        .split(';')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .enumerate()
    {
        let (l, r) = item
            .split_once('=')
            .ok_or_else(|| anyhow!("{what}: item {} {item:?} has no `=`", i + 1))?;
        let nums = |t: &str| -> Result<Vec<f64>, CliError> {
            t.split(',')
                .map(|x| {
                    x.trim().parse::<f64>().map_err(|_| {
                        anyhow!("{what}: item {} {item:?}: {x:?} is not a number", i + 1).into()
                    })
                })
                .collect()
        };
        out.push((nums(l)?, nums(r)?));
    }
    Ok(out)
}

fn finish(
    file: CalibrationFile,
    a: &StepArgs,
    summary: String,
    json_value: serde_json::Value,
) -> Result<String, CliError> {
    let cal = Calibration::new(file).map_err(|e| anyhow!("the new calibration: {e}"))?;
    let out = a.out.clone().unwrap_or_else(|| a.calib.clone());
    cal.store(&out)?;
    if a.json {
        return Ok(json!({ "written": out.display().to_string(), "id": format!("{:016x}", cal.id()), "result": json_value }).to_string());
    }
    Ok(format!(
        "{summary}\nwrote {} ({})",
        out.display(),
        cal.describe()
    ))
}

fn register(config: &Path, a: &StepArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    if a.auto {
        return auto_step(&cell, a, "register");
    }
    let pairs_text = a
        .pairs
        .as_deref()
        .ok_or_else(|| anyhow!("give --pairs UD,VD[,RAW]=U,V;... (three or more) or --auto"))?;
    let (mut file, frame) = base(&cell, a)?;
    let base_cal = Calibration::new(file.clone()).map_err(|e| anyhow!("{e}"))?;
    let mut pairs = Vec::new();
    for (l, r) in parse_pairs(pairs_text, "--pairs")? {
        if !(2..=3).contains(&l.len()) || r.len() != 2 {
            return Err(anyhow!("--pairs: each item is UD,VD[,RAW]=U,V").into());
        }
        let raw = match (l.get(2), &frame) {
            (Some(raw), _) => *raw,
            (None, Some(f)) => f64::from(
                f.view()
                    .raw_at(l[0].max(0.0) as usize, l[1].max(0.0) as usize),
            ),
            (None, None) => base_cal.plane_raw(l[0], l[1]),
        };
        pairs.push(PointPair {
            u_d: l[0],
            v_d: l[1],
            raw,
            u: r[0],
            v: r[1],
        });
    }
    let fitted = fit::fit_registration(
        &pairs,
        30.0,
        [file.registration.m[0][2], file.registration.m[1][2]],
    )?;
    file.registration = RegistrationSection {
        source: format!(
            "pairs: {} by least squares{}",
            pairs.len(),
            if fitted.disparity_fitted {
                ", disparity term fitted"
            } else {
                ", disparity term kept"
            }
        ),
        m: fitted.m,
        rms_px: fitted.rms_px,
        pairs: pairs.len() as u32,
    };
    file.created_utc = utc_now();
    let summary = format!(
        "registration from {} pairs: rms {:.3} px",
        pairs.len(),
        fitted.rms_px
    );
    finish(
        file,
        a,
        summary,
        json!({ "m": fitted.m, "rms_px": fitted.rms_px, "pairs": pairs.len() }),
    )
}

fn depth(config: &Path, a: &StepArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    if a.auto {
        return auto_step(&cell, a, "depth");
    }
    let (mut file, frame) = base(&cell, a)?;
    if let Some(frame) = &frame {
        let plane = vision::auto::board_plane(&frame.depth_raw)?;
        file.depth.plane_raw = plane.plane;
        file.depth.plane_rms_raw = plane.rms_raw;
        file.depth.plane_pixels = plane.inliers as u32;
        file.depth.source = format!("plane: RANSAC fit of {} board pixels", plane.inliers);
    }
    let mut summary = format!(
        "board plane raw = {:.5} u + {:.5} v + {:.2} (rms {:.3} raw)",
        file.depth.plane_raw[0],
        file.depth.plane_raw[1],
        file.depth.plane_raw[2],
        file.depth.plane_rms_raw
    );
    let mut level_json = serde_json::Value::Null;
    if let Some(levels) = &a.levels {
        let base_cal = Calibration::new(file.clone()).map_err(|e| anyhow!("{e}"))?;
        let mut pairs = Vec::new();
        for (l, r) in parse_pairs(levels, "--levels")? {
            let (plane, raw) = match l.len() {
                1 => (base_cal.plane_raw(320.0, 240.0), l[0]),
                3 => (base_cal.plane_raw(l[0], l[1]), l[2]),
                _ => return Err(anyhow!("--levels: each item is RAW=MM or UD,VD,RAW=MM").into()),
            };
            if r.len() != 1 {
                return Err(anyhow!("--levels: each item is RAW=MM or UD,VD,RAW=MM").into());
            }
            pairs.push((plane - raw, r[0]));
        }
        let (c1, c2, rms) = fit::fit_levels(&pairs)?;
        file.depth.height = HeightModel::Quadratic { c1, c2 };
        file.depth.level_rms_mm = Some(rms);
        file.depth.source = format!(
            "{}; heights: Eq. 10 fitted to {} levels",
            file.depth.source,
            pairs.len()
        );
        let _ = write!(
            summary,
            "\nEq. 10: h = {c1:.5} d + {c2:.7} d^2 (d = plane - raw), rms {rms:.3} mm over {} levels",
            pairs.len()
        );
        level_json = json!({ "c1": c1, "c2": c2, "rms_mm": rms, "levels": pairs.len() });
    } else if frame.is_none() {
        return Err(anyhow!(
            "give --depth (the board plane) and/or --levels RAW=MM;... (Eq. 10), or --auto"
        )
        .into());
    }
    file.created_utc = utc_now();
    finish(
        file.clone(),
        a,
        summary,
        json!({ "plane_raw": file.depth.plane_raw, "plane_rms_raw": file.depth.plane_rms_raw, "levels": level_json }),
    )
}

fn extrinsic(config: &Path, a: &StepArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    if a.auto {
        return auto_step(&cell, a, "extrinsic");
    }
    let text = a
        .points
        .as_deref()
        .ok_or_else(|| anyhow!("give --points U,V=X,Y;... (four or more) or --auto"))?;
    let (mut file, _) = base(&cell, a)?;
    let mut image = Vec::new();
    let mut world = Vec::new();
    for (l, r) in parse_pairs(text, "--points")? {
        if l.len() != 2 || r.len() != 2 {
            return Err(anyhow!("--points: each item is U,V=X,Y").into());
        }
        image.push((l[0], l[1]));
        world.push((r[0], r[1]));
    }
    let k = file.intrinsics.model;
    let (rvec, tvec) = vision::auto::solve_pnp(&world, &image, &k)?;
    let (rms_px, rms_mm) = vision::auto::pnp_residuals(&world, &image, &k, rvec, tvec);
    file.extrinsic = ExtrinsicSection {
        source: format!("clicked: {} board points, solvePnP", world.len()),
        rvec,
        tvec_mm: tvec,
        rms_px,
        rms_mm,
        points: world.len() as u32,
    };
    file.created_utc = utc_now();
    let summary = format!(
        "board pose from {} points: rms {rms_px:.3} px, {rms_mm:.3} mm",
        world.len()
    );
    finish(
        file,
        a,
        summary,
        json!({ "rvec": rvec, "tvec_mm": tvec, "rms_px": rms_px, "rms_mm": rms_mm }),
    )
}

/// `register/depth/extrinsic --auto`: the section from the scene's automatic calibration.
fn auto_step(cell: &rt_config::CellConfig, a: &StepArgs, step: &str) -> Result<String, CliError> {
    let (Some(rgb), Some(depth)) = (&a.rgb, &a.depth) else {
        return Err(anyhow!("--auto needs --rgb and --depth of the board").into());
    };
    let frame = load_frame(cell, rgb, depth, a.depth_format)?;
    let base_file = if a.calib.is_file() {
        Some(
            Calibration::load(&a.calib)
                .context("loading the base calibration")?
                .file()
                .clone(),
        )
    } else {
        None
    };
    let inputs = vision::auto::AutoInputs::from_config(
        cell,
        base_file.as_ref().map(|f| f.intrinsics.clone()),
        a.board_mm,
        utc_now(),
        sources_of(a),
    );
    let (auto_cal, _) =
        vision::auto::auto_calibrate(frame.view(), &inputs).context("automatic calibration")?;
    let fresh = auto_cal.file().clone();
    let mut file = base_file.unwrap_or_else(|| fresh.clone());
    let summary = match step {
        "register" => {
            file.registration = fresh.registration.clone();
            format!(
                "registration: {} (rms {:.3} px)",
                fresh.registration.source, fresh.registration.rms_px
            )
        }
        "depth" => {
            file.depth = fresh.depth.clone();
            format!(
                "depth: {} (rms {:.3} raw)",
                fresh.depth.source, fresh.depth.plane_rms_raw
            )
        }
        _ => {
            file.extrinsic = fresh.extrinsic.clone();
            format!(
                "extrinsic: {} (rms {:.3} px, {:.3} mm)",
                fresh.extrinsic.source, fresh.extrinsic.rms_px, fresh.extrinsic.rms_mm
            )
        }
    };
    file.created_utc = fresh.created_utc.clone();
    file.sources = fresh.sources.clone();
    finish(file, a, summary, json!({ "step": step }))
}

fn auto(config: &Path, a: &AutoArgs) -> Result<String, CliError> {
    let cell = load_config(config)?;
    let frame = load_frame(&cell, &a.rgb, &a.depth, a.depth_format)?;
    let intrinsics = match &a.intrinsics {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            Some(
                toml::from_str::<IntrinsicsSection>(&text)
                    .with_context(|| format!("{}", p.display()))?,
            )
        }
        None => None,
    };
    let inputs = vision::auto::AutoInputs::from_config(
        &cell,
        intrinsics,
        a.board_mm,
        utc_now(),
        vec![a.rgb.display().to_string(), a.depth.display().to_string()],
    );
    let (cal, report) = vision::auto::auto_calibrate(frame.view(), &inputs)?;
    cal.store(&a.out)?;
    let f = cal.file();
    if a.json {
        return Ok(json!({
            "written": a.out.display().to_string(),
            "id": format!("{:016x}", cal.id()),
            "registration_rms_px": f.registration.rms_px,
            "plane_rms_raw": f.depth.plane_rms_raw,
            "extrinsic_rms_px": f.extrinsic.rms_px,
            "extrinsic_rms_mm": f.extrinsic.rms_mm,
            "fiducials": report.fiducials_matched,
            "rgb_board_px": report.rgb_quad,
            "depth_board_px": report.depth_quad,
        })
        .to_string());
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "board in RGB   {:?} (edge rms {:.2} px)",
        round_quad(&report.rgb_quad),
        report.rgb_edge_rms_px
    );
    let _ = writeln!(
        s,
        "board in depth {:?} (edge rms {:.2} px)",
        round_quad(&report.depth_quad),
        report.depth_edge_rms_px
    );
    let _ = writeln!(
        s,
        "registration   rms {:.3} px over {} pairs",
        f.registration.rms_px, f.registration.pairs
    );
    let _ = writeln!(
        s,
        "board plane    rms {:.3} raw over {} pixels",
        f.depth.plane_rms_raw, f.depth.plane_pixels
    );
    let cam = cal.pose().camera_centre_mm();
    let _ = writeln!(
        s,
        "board pose     {} : rms {:.3} px, {:.3} mm; camera at ({:.1}, {:.1}, {:.1}) mm",
        f.extrinsic.source, f.extrinsic.rms_px, f.extrinsic.rms_mm, cam.x, cam.y, cam.z
    );
    let _ = write!(s, "wrote {} ({})", a.out.display(), cal.describe());
    Ok(s)
}

fn round_quad(q: &vision::board::Quad) -> Vec<(f64, f64)> {
    q.iter()
        .map(|p| ((p.0 * 10.0).round() / 10.0, (p.1 * 10.0).round() / 10.0))
        .collect()
}
