//! `rexarm eval stack`: the whole stack in lockstep on a virtual clock, in one process.
//!
//! The same pure cores the process set runs, composed scene by scene: the virtual cell's servo
//! bus, Arduino and rigid-body world ([`cell`]), `servo_loop`'s core and (replayed) gripper
//! driver ([`gripper`]), the virtual Kinect rendering the world and `block_detector`'s core
//! ([`camera`]), and the task planner ([`run`]). The hidden camera is calibrated once per run,
//! as a lab would, from rendered frames only ([`crate::eval::lab::calibrate_camera`]).
//!
//! [`evaluate_stack`] is the pure core of the evaluation: no clock and no I/O (progress goes
//! to a callback); scenes run on `threads` threads and the report is the same whatever their
//! number.

pub mod arm;
pub mod bound;
pub mod camera;
pub mod cell;
pub mod gripper;
pub mod run;
pub mod score;
pub mod shard;
pub mod summary;
pub mod tracking;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use render::{CellGeometry, Renderer, Rig};
use serde::{Deserialize, Serialize};
use shared_types::BlockColor;
use task_planner::{PlannerConfig, Task, Tuning};

use super::EvalError;
use super::lab::{Buffers, LabPlan, calibrate_camera};
use arm::{ArmReport, calibrate_arm, cup_miss_mm};
pub use camera::DetectionSource;
pub use run::{RunContext, SceneOutcome, SceneSpec, run_scene};
pub use shard::Shard;
pub use summary::SceneTotals;
pub use tracking::{TrackingHistogram, TrackingSummary};

/// Mixed into the run's seed for the hidden camera's rig and the lab's draws.
const RIG_SEED: u64 = 0x5249_4753_4545_4421;
/// Mixed into the run's seed for the choice of pre-stacked scenes.
const MIX_SEED: u64 = 0x4d49_5853_4545_4421;

/// Which task the planner runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskChoice {
    /// Every colour in one stack, in order.
    Stack,
    /// Every colour in a line, in order.
    Line,
    /// Three colours (`--colors`) stacked, bottom first.
    PickStack,
    /// "To the sky": one tower as high as the arm reaches, any colours, from the eight
    /// colours and `--extra-blocks` repeats (4 by default: twelve blocks).
    Sky,
    /// "Pick 'n sort": every block to its colour's zone of `[sort]`, flat and square; the
    /// eight colours and `--extra-blocks` repeats (4 by default).
    Sort,
}

/// What to evaluate. In JSON (a shard's `run`) without `threads`, `lab` and `shard`, which do
/// not shape the scenes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StackEvalOptions {
    /// Scenes to run.
    pub scenes: usize,
    /// Seed of the run: the camera, the lab's calibration, the scenes (scene `i` uses
    /// `seed * 1000 + i`), their light and noise.
    pub seed: u64,
    /// The task.
    pub task: TaskChoice,
    /// pick-stack: the three colours, bottom first (empty: the first three of `[blocks] colors`).
    pub colors: Vec<String>,
    /// Share of scenes whose blocks start partly stacked (up to three high), 0..=1.
    pub pre_stacked_fraction: f64,
    /// Single blocks of repeated colours beside the eight, per scene (the sky's default: 4).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub extra_blocks: usize,
    /// Simulated seconds after which a scene fails.
    pub timeout_s: f64,
    /// Threads to run scenes on (the result does not depend on it).
    #[serde(skip, default = "one_thread")]
    pub threads: usize,
    /// The lab's calibration of the camera.
    #[serde(skip)]
    pub lab: LabPlan,
    /// Keep each scene's trace (planner log, world events) in its outcome.
    pub trace: bool,
    /// When the planner starts after the cell, ms (see [`RunContext::planner_start_ns`]).
    pub planner_start_ms: u64,
    /// Where the detections come from (the camera; the truth only to diagnose).
    pub detections: DetectionSource,
    /// The world's arm exactly the config's (no hidden zero offsets and link errors).
    pub exact_arm: bool,
    /// Run the arm calibration routine first and plan with the arm it finds.
    pub calibrate_arm: bool,
    /// Which of the scenes to run ([`Shard::WHOLE`]: all): shard `K/N` runs scenes `K-1`,
    /// `K-1+N`, ..., each the same scene (seed, pre-stacking) as in the whole run.
    #[serde(skip)]
    pub shard: Shard,
}

fn one_thread() -> usize {
    1
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The sky's blocks beside the eight colours: twelve in all, "given 12 or more blocks".
pub const SKY_EXTRA_BLOCKS: usize = 4;

impl StackEvalOptions {
    /// The defaults for `scenes` scenes of `task` from `seed`: 30 % pre-stacked, 240 s
    /// timeout, one thread.
    pub fn new(scenes: usize, seed: u64, task: TaskChoice) -> Self {
        Self {
            scenes,
            seed,
            task,
            colors: Vec::new(),
            pre_stacked_fraction: 0.3,
            extra_blocks: if matches!(task, TaskChoice::Sky | TaskChoice::Sort) {
                SKY_EXTRA_BLOCKS
            } else {
                0
            },
            timeout_s: 240.0,
            threads: 1,
            lab: LabPlan::default(),
            trace: false,
            planner_start_ms: 2_000,
            detections: DetectionSource::Camera,
            exact_arm: true,
            calibrate_arm: true,
            shard: Shard::WHOLE,
        }
    }

    /// Each option within its range, and colours only for pick-stack.
    ///
    /// # Errors
    ///
    /// [`EvalError::BadOption`] naming the option.
    pub fn check(&self) -> Result<(), EvalError> {
        let bad = |what: &'static str, value: String, reason: &'static str| {
            Err(EvalError::BadOption {
                what,
                value,
                reason,
            })
        };
        if self.scenes == 0 || self.scenes > 100_000 {
            return bad("--scenes", self.scenes.to_string(), "must be 1 ..= 100000");
        }
        if !(0.0..=1.0).contains(&self.pre_stacked_fraction) {
            return bad(
                "--pre-stacked-fraction",
                self.pre_stacked_fraction.to_string(),
                "must be a fraction 0 ..= 1",
            );
        }
        if !(self.timeout_s.is_finite() && self.timeout_s >= 1.0 && self.timeout_s <= 86_400.0) {
            return bad(
                "--timeout-s",
                self.timeout_s.to_string(),
                "must be 1 ..= 86400 s of simulated time",
            );
        }
        if self.planner_start_ms > 60_000 {
            return bad(
                "--planner-start-ms",
                self.planner_start_ms.to_string(),
                "must be 0 ..= 60000 ms",
            );
        }
        if self.extra_blocks > 24 {
            return bad(
                "--extra-blocks",
                self.extra_blocks.to_string(),
                "must be 0 ..= 24",
            );
        }
        if self.threads == 0 || self.threads > 256 {
            return bad("--threads", self.threads.to_string(), "must be 1 ..= 256");
        }
        if let Some(reason) = self.shard.misfit(self.scenes) {
            return bad("--shard", self.shard.to_string(), reason);
        }
        if !self.colors.is_empty() && self.task != TaskChoice::PickStack {
            return bad(
                "--colors",
                self.colors.join(","),
                "only the pick-stack task takes colours",
            );
        }
        Ok(())
    }

    /// The planner's task, its colours checked against the cell.
    pub fn planner_task(&self, cfg: &PlannerConfig) -> Result<Task, EvalError> {
        match self.task {
            TaskChoice::Stack => Ok(Task::Stack),
            TaskChoice::Line => Ok(Task::Line),
            TaskChoice::Sky => Ok(Task::Sky),
            TaskChoice::Sort => Ok(Task::Sort),
            TaskChoice::PickStack => {
                let colors: Vec<BlockColor> = if self.colors.is_empty() {
                    cfg.colors.iter().copied().take(3).collect()
                } else {
                    let mut v = Vec::with_capacity(3);
                    for name in &self.colors {
                        let c = name.trim().parse::<BlockColor>().map_err(|_| {
                            EvalError::BadOption {
                                what: "--colors",
                                value: name.clone(),
                                reason: "not a colour (black red orange yellow green blue violet pink)",
                            }
                        })?;
                        if !cfg.colors.contains(&c) {
                            return Err(EvalError::BadOption {
                                what: "--colors",
                                value: name.clone(),
                                reason: "not one of the cell's [blocks] colors",
                            });
                        }
                        v.push(c);
                    }
                    v
                };
                let distinct = colors
                    .iter()
                    .enumerate()
                    .all(|(i, c)| !colors[..i].contains(c));
                match colors.as_slice() {
                    [a, b, c] if distinct => Ok(Task::PickStack([*a, *b, *c])),
                    _ => Err(EvalError::BadOption {
                        what: "--colors",
                        value: self.colors.join(","),
                        reason: "pick-stack takes three different colours",
                    }),
                }
            }
        }
    }

    /// The scenes of the run: scene `i` has seed `seed * 1000 + i` and starts pre-stacked when
    /// a draw seeded by the run's seed and `i` falls below the fraction (so scene `i` is the
    /// same scene whatever `--scenes` is).
    pub fn scene_specs(&self) -> Vec<SceneSpec> {
        (0..self.scenes)
            .map(|i| {
                let key = (self.seed ^ MIX_SEED)
                    .wrapping_add((i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
                let mut rng = ChaCha8Rng::seed_from_u64(key);
                SceneSpec {
                    index: i,
                    seed: self.seed.wrapping_mul(1000).wrapping_add(i as u64),
                    pre_stacked: rng.r#gen::<f64>() < self.pre_stacked_fraction,
                    extra_blocks: self.extra_blocks,
                }
            })
            .collect()
    }

    /// The scenes of [`Self::shard`], in order (all of [`Self::scene_specs`] for the whole run).
    pub fn shard_specs(&self) -> Vec<SceneSpec> {
        let mut specs = self.scene_specs();
        specs.retain(|s| self.shard.holds(s.index));
        specs
    }
}

/// Where the run is (for a progress bar).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Calibrating the hidden camera.
    Calibrating,
    /// Scenes finished so far (0 once the camera is calibrated), of the total, and how many
    /// succeeded.
    Scenes {
        /// Finished.
        done: usize,
        /// In all.
        total: usize,
        /// Succeeded so far.
        successes: usize,
    },
}

/// How the lab calibrated the camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraReport {
    /// Seed of the hidden rig (`render::Rig::sampled` of `[camera]`).
    pub rig_seed: u64,
    /// Chessboard views used for the intrinsics.
    pub chessboard_views_used: u32,
    /// RMS of the intrinsic fit, px.
    pub intrinsic_rms_px: f64,
    /// Reference discs matched.
    pub fiducials_matched: usize,
    /// Labelled blocks of the colour model.
    pub training_blocks: usize,
}

/// The deterministic result of a run (the same seed gives the same report, whatever the
/// number of threads, or the shards it ran in).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StackEvalReport {
    /// The task.
    pub task: TaskChoice,
    /// Its colours, in order (bottom first, or along the line).
    pub colors: Vec<String>,
    /// The run's seed.
    pub seed: u64,
    /// Single blocks of repeated colours beside the eight in every scene.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub extra_blocks: usize,
    /// The figures over the scenes, computed from `per_scene` ([`SceneTotals::of`]); in the
    /// JSON between `seed` and `timeout_s`.
    #[serde(flatten)]
    pub totals: SceneTotals,
    /// Simulated seconds after which a scene fails.
    pub timeout_s: f64,
    /// When the planner started after the cell, ms.
    pub planner_start_ms: u64,
    /// Where the detections came from (`camera`; `truth` only when diagnosing).
    pub detections: DetectionSource,
    /// Frame to detector latency, ms (one frame period) and detection time, ms.
    pub latency_ms: [f64; 2],
    /// The lab's calibration of the hidden camera.
    pub camera: CameraReport,
    /// The hidden arm and the lab's calibration of it.
    pub arm: ArmReport,
    /// Every scene.
    pub per_scene: Vec<SceneOutcome>,
}

/// Runs the evaluation; `progress` is told where it is.
pub fn evaluate_stack(
    cell: &rt_config::CellConfig,
    options: &StackEvalOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<StackEvalReport, EvalError> {
    options.check()?;
    let planner = PlannerConfig::from_cell(cell, Tuning::default())
        .map_err(|e| EvalError::Cell(e.to_string()))?;
    let task = options.planner_task(&planner)?;
    let mut geometry = CellGeometry::from_config(cell)?;
    progress(Progress::Calibrating);
    let rig_seed = options.seed ^ RIG_SEED;
    // The cell's hidden arm comes from the same seed as its camera.
    let hidden = if options.exact_arm {
        kinematics::calibration::ArmErrors::NONE
    } else {
        world::hidden_arm_errors(rig_seed)
    };
    let true_arm = hidden
        .apply(cell.arm())
        .map_err(|e| EvalError::Cell(format!("the hidden arm: {e}")))?;
    geometry.arm = true_arm.clone();
    let rig = Rig::sampled(cell.camera(), rig_seed)?;
    let lab = {
        let mut renderer = Renderer::new(rig.clone(), geometry.clone())?;
        let mut rng = ChaCha8Rng::seed_from_u64(rig_seed.wrapping_add(1));
        calibrate_camera(
            &mut renderer,
            cell,
            &options.lab,
            &mut rng,
            &mut Buffers::new(),
        )?
    };
    let mut ctx = RunContext {
        cell,
        planner: &planner,
        task,
        rig: &rig,
        true_arm: &true_arm,
        geometry: &geometry,
        lab: &lab,
        timeout_ns: (options.timeout_s * 1e9) as u64,
        trace: options.trace,
        planner_start_ns: options.planner_start_ms * 1_000_000,
        detections: options.detections,
    };
    let calibrated_planner;
    let mut arm = ArmReport {
        exact: options.exact_arm,
        calibrated: false,
        accepted: false,
        transfers: 0,
        rms_nominal_mm: None,
        rms_fitted_mm: None,
        rms_holdout_mm: None,
        rms_true_mm: None,
        routine_s: None,
        cup_miss_nominal_mm: cup_miss_mm(&planner.arm, &true_arm, planner.block_size_mm),
        cup_miss_planner_mm: 0.0,
        cup_miss_fitted_mm: None,
        hidden_zero_deg: hidden.zero_rad.map(f64::to_degrees),
        fitted_zero_deg: None,
        hidden_link_mm: hidden.link_mm,
        fitted_link_mm: None,
    };
    if options.calibrate_arm && !options.exact_arm {
        let routine = calibrate_arm(&ctx, rig_seed)?;
        let fit = &routine.fit;
        calibrated_planner = planner
            .clone()
            .with_arm_errors(&fit.errors)
            .map_err(EvalError::Cell)?;
        ctx.planner = &calibrated_planner;
        arm.calibrated = true;
        arm.accepted = fit.accepted;
        arm.rms_holdout_mm = Some(fit.rms_holdout_mm);
        arm.transfers = routine.transfers.len();
        arm.rms_nominal_mm = Some(fit.rms_nominal_mm);
        arm.rms_fitted_mm = Some(fit.rms_fitted_mm);
        arm.rms_true_mm = Some(kinematics::calibration::rms_miss_mm(
            &true_arm,
            &routine.transfers,
        ));
        arm.routine_s = Some(routine.routine_s);
        arm.fitted_zero_deg = Some(fit.fitted.zero_rad.map(f64::to_degrees));
        arm.fitted_link_mm = Some(fit.fitted.link_mm);
        let fitted_arm = fit
            .fitted
            .apply(&planner.arm)
            .map_err(|e| EvalError::Cell(format!("the arm calibration's fit: {e}")))?;
        arm.cup_miss_fitted_mm = Some(cup_miss_mm(&fitted_arm, &true_arm, planner.block_size_mm));
    }
    arm.cup_miss_planner_mm = cup_miss_mm(&ctx.planner.arm, &true_arm, planner.block_size_mm);
    let specs = options.shard_specs();
    progress(Progress::Scenes {
        done: 0,
        total: specs.len(),
        successes: 0,
    });
    let outcomes = run_all(&ctx, &specs, options.threads, progress)?;
    let frame_ms = 1e3 / f64::from(cell.camera().rate_hz.max(1));
    let report = StackEvalReport {
        task: options.task,
        colors: run::target_colors(&ctx)
            .iter()
            .map(|c| c.name().to_owned())
            .collect(),
        seed: options.seed,
        extra_blocks: options.extra_blocks,
        totals: SceneTotals::default(),
        timeout_s: options.timeout_s,
        planner_start_ms: options.planner_start_ms,
        detections: options.detections,
        latency_ms: [frame_ms, camera::DETECT_NS as f64 / 1e6],
        camera: CameraReport {
            rig_seed,
            chessboard_views_used: lab.chessboard_views_used,
            intrinsic_rms_px: lab.intrinsic_rms_px,
            fiducials_matched: lab.fiducials_matched,
            training_blocks: lab.training_blocks,
        },
        arm,
        per_scene: Vec::new(),
    };
    Ok(report.with_scenes(outcomes))
}

/// Runs every scene on `threads` threads (each takes the next scene not yet taken); the
/// outcomes in scene order.
fn run_all(
    ctx: &RunContext<'_>,
    specs: &[SceneSpec],
    threads: usize,
    progress: &mut dyn FnMut(Progress),
) -> Result<Vec<SceneOutcome>, EvalError> {
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<(usize, Result<SceneOutcome, EvalError>)>();
    let total = specs.len();
    let mut slots: Vec<Option<SceneOutcome>> = vec![None; total];
    let mut failure: Option<EvalError> = None;
    std::thread::scope(|scope| {
        for _ in 0..threads.min(total) {
            let tx = tx.clone();
            let next = &next;
            scope.spawn(move || {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(spec) = specs.get(i) else { break };
                    let outcome = run_scene(ctx, spec);
                    let failed = outcome.is_err();
                    if tx.send((i, outcome)).is_err() || failed {
                        // An error ends the run: take no more scenes.
                        next.store(usize::MAX / 2, Ordering::Relaxed);
                        break;
                    }
                }
            });
        }
        drop(tx);
        let (mut done, mut successes) = (0, 0);
        for (i, outcome) in rx {
            match outcome {
                Ok(o) => {
                    done += 1;
                    successes += usize::from(o.success);
                    if let Some(slot) = slots.get_mut(i) {
                        *slot = Some(o);
                    }
                    progress(Progress::Scenes {
                        done,
                        total,
                        successes,
                    });
                }
                Err(e) => {
                    next.store(usize::MAX / 2, Ordering::Relaxed);
                    // The first error received is reported.
                    failure.get_or_insert(e);
                }
            }
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    slots
        .into_iter()
        .enumerate()
        .map(|(i, o)| o.ok_or(EvalError::Cell(format!("scene {i} was not run"))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_i_is_the_same_scene_whatever_the_count_and_the_fraction_holds() {
        let mut o = StackEvalOptions::new(200, 7, TaskChoice::Stack);
        let many = o.scene_specs();
        o.scenes = 5;
        assert_eq!(o.scene_specs(), many[..5]);
        assert_eq!(many[3].seed, 7003);
        let pre = many.iter().filter(|s| s.pre_stacked).count();
        assert!((40..=80).contains(&pre), "{pre} of 200 at 0.3");
        o.pre_stacked_fraction = 0.0;
        assert!(o.scene_specs().iter().all(|s| !s.pre_stacked));
        o.pre_stacked_fraction = 1.0;
        assert!(o.scene_specs().iter().all(|s| s.pre_stacked));
    }

    #[test]
    fn tasks_and_colours_are_checked() {
        let cell = rt_config::CellConfig::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/cell.toml"
        ))
        .unwrap();
        let cfg = PlannerConfig::from_cell(&cell, Tuning::default()).unwrap();
        let mut o = StackEvalOptions::new(1, 1, TaskChoice::PickStack);
        let first: Vec<BlockColor> = cfg.colors.iter().copied().take(3).collect();
        assert_eq!(
            o.planner_task(&cfg).unwrap(),
            Task::PickStack([first[0], first[1], first[2]])
        );
        o.colors = vec!["pink".into(), " red".into(), "blue".into()];
        assert_eq!(
            o.planner_task(&cfg).unwrap(),
            Task::PickStack([BlockColor::Pink, BlockColor::Red, BlockColor::Blue])
        );
        o.colors.pop();
        let e = o.planner_task(&cfg).unwrap_err().to_string();
        assert!(e.contains("three different colours"), "{e}");
        o.task = TaskChoice::Line;
        let e = o.check().unwrap_err().to_string();
        assert!(e.starts_with("--colors = pink, red"), "{e}");
    }
}
