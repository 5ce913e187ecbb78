//! Tests of the pure core against a fake cell: whole tasks from seeded random scenes, recovery
//! from injected faults, the stale-detection rule, restarts and determinism.

mod calibration;
mod events;
mod fake_cell;
mod recovery;
mod tasks;
mod units;

use kinematics::{Joints, grasp, ik};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared_types::{BlockColor, TaskStep};

use crate::config::{PlannerConfig, Tuning};
use crate::{Inputs, LogEvent, Outputs, Planner, Task};
use fake_cell::{FakeBlock, FakeCell};

/// Simulated step of the test loop, ns (200 Hz, the shell's cycle).
const DT_NS: u64 = 5_000_000;

pub(crate) fn cfg() -> PlannerConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
    let cell = rt_config::CellConfig::load(path).expect("shipped cell loads");
    PlannerConfig::from_cell(&cell, Tuning::default()).expect("valid")
}

/// The joints of the holding pose (where a run usually starts).
fn hold_q(cfg: &PlannerConfig) -> Joints {
    let pose = grasp::top_down(cfg.hold_mm, 0.0);
    ik::solve(&cfg.arm, &pose, &[0.0; 6])
        .expect("hold reachable")
        .best()
}

/// A seeded scene: the eight colours once each (plus `extra` repeats), singles or (with
/// `pre_stacked`) in stacks of up to three, 100 ..= 210 mm from the base, clear of the stack
/// location and the buffer area.
fn random_scene(seed: u64, pre_stacked: bool, cfg: &PlannerConfig) -> Vec<FakeBlock> {
    random_scene_with(seed, pre_stacked, 0, cfg)
}

/// [`random_scene`] with `extra` more single blocks of colours drawn from the set (repeats).
fn random_scene_with(
    seed: u64,
    pre_stacked: bool,
    extra: usize,
    cfg: &PlannerConfig,
) -> Vec<FakeBlock> {
    let s = cfg.block_size_mm;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut colors = cfg.colors.clone();
    colors.shuffle(&mut rng);
    let mut sites: Vec<Vec<BlockColor>> = Vec::new();
    let mut rest = colors.as_slice();
    let mut stacked = false;
    while !rest.is_empty() {
        let tall = rest.len().min(3);
        let h = if pre_stacked && tall >= 2 && (!stacked || rng.gen_bool(0.5)) {
            rng.gen_range(2..=tall)
        } else {
            1
        };
        stacked |= h >= 2;
        let (site, more) = rest.split_at(h);
        sites.push(site.to_vec());
        rest = more;
    }
    for _ in 0..extra {
        sites.push(vec![cfg.colors[rng.gen_range(0..cfg.colors.len())]]);
    }
    let b = &cfg.buffer;
    let mut blocks: Vec<FakeBlock> = Vec::new();
    let mut centres: Vec<[f64; 2]> = Vec::new();
    for site in sites {
        let mut spot = None;
        for _ in 0..5000 {
            // Tall sites nearer: their tops must be reachable from the top.
            let r_max = if site.len() > 1 { 185.0 } else { 210.0 };
            let r = rng.gen_range(100.0f64..=r_max);
            let a = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
            let p = [r * a.cos(), r * a.sin()];
            let in_buffer = p[0] > b.min_x_mm - s
                && p[0] < b.max_x_mm + s
                && p[1] > b.min_y_mm - s
                && p[1] < b.max_y_mm + s;
            let near_stack =
                (p[0] - cfg.stack_xy_mm[0]).hypot(p[1] - cfg.stack_xy_mm[1]) < 1.5 * s + 10.0;
            let crowded = centres
                .iter()
                .any(|c| (c[0] - p[0]).hypot(c[1] - p[1]) < 1.42 * s + 10.0);
            if !(in_buffer || near_stack || crowded) {
                spot = Some(p);
                break;
            }
        }
        let p = spot.expect("room for every site");
        centres.push(p);
        let yaw = rng.gen_range(-0.78..0.78);
        for (k, color) in site.into_iter().enumerate() {
            blocks.push(FakeBlock {
                color,
                centre_mm: [p[0], p[1], (k as f64 + 0.5) * s],
                yaw_rad: yaw,
            });
        }
    }
    blocks
}

/// What a run produced.
struct Run {
    step: TaskStep,
    elapsed_s: f64,
    events: Vec<LogEvent>,
    plans: Vec<crate::PlanOut>,
    message: String,
}

impl Run {
    fn failed_reason(&self) -> Option<&str> {
        (self.step == TaskStep::Failed).then_some(self.message.as_str())
    }

    fn count(&self, f: impl Fn(&LogEvent) -> bool) -> usize {
        self.events.iter().filter(|e| f(e)).count()
    }
}

/// Runs `planner` on `cell` from `t0_ns` until it finishes or `max_s` pass; `hook` sees each
/// step's outputs and may inject faults. Asserts on every plan that the planner's newest
/// detection was captured after the last motion ended, plus the settle time if that motion let
/// a block go.
fn drive(
    planner: &mut Planner,
    cell: &mut FakeCell,
    t0_ns: u64,
    max_s: f64,
    mut hook: impl FnMut(u64, &mut FakeCell, &Outputs) -> bool,
) -> (Run, u64) {
    let settle = planner.config().tuning.settle_ns;
    let mut run = Run {
        step: TaskStep::Idle,
        elapsed_s: 0.0,
        events: Vec::new(),
        plans: Vec::new(),
        message: String::new(),
    };
    let mut t = t0_ns;
    let end = t0_ns + (max_s * 1e9) as u64;
    let mut first_plan = true;
    while t < end {
        t += DT_NS;
        cell.step(t);
        let (state, status, detections) = (cell.state, cell.status, cell.detections);
        let inputs = Inputs {
            arm_state: Some(&state),
            arm_status: Some(&status),
            detections: detections.as_ref(),
        };
        let out = planner.step(t, &inputs);
        if let Some(plan) = &out.plan {
            if !first_plan && cell.last_motion_end_ns > 0 {
                let d = detections.expect("a decision needs a picture");
                let margin = if cell.last_motion_released { settle } else { 0 };
                assert!(
                    d.frame_stamp_ns >= cell.last_motion_end_ns + margin,
                    "plan {} decided on a frame of {} ns, the last motion ended at {} ns",
                    plan.plan_id,
                    d.frame_stamp_ns,
                    cell.last_motion_end_ns
                );
            }
            first_plan = false;
            run.plans.push(plan.clone());
            cell.submit(plan.clone());
        }
        let stop = hook(t, cell, &out);
        run.events.extend(out.events.iter().cloned());
        run.elapsed_s = out.status.elapsed_ns as f64 / 1e9;
        run.message = out.status.message().unwrap_or("").to_owned();
        run.step = out.status.step().expect("valid step");
        if planner.finished() || stop {
            break;
        }
    }
    (run, t)
}

/// A whole task on a fresh planner and cell.
fn run_task(
    task: Task,
    blocks: Vec<FakeBlock>,
    seed: u64,
    max_s: f64,
    hook: impl FnMut(u64, &mut FakeCell, &Outputs) -> bool,
) -> (Run, FakeCell) {
    let cfg = cfg();
    let q0 = hold_q(&cfg);
    let mut cell = FakeCell::new(&cfg, blocks, q0, seed);
    let mut planner = Planner::new(cfg, task, 1);
    let (run, _) = drive(&mut planner, &mut cell, 0, max_s, hook);
    (run, cell)
}

/// The colours standing at `xy`, bottom first, with the worst centre offset, mm.
fn column_at(cell: &FakeCell, xy: [f64; 2], s: f64) -> (Vec<BlockColor>, f64) {
    let mut col: Vec<&FakeBlock> = cell
        .blocks
        .iter()
        .filter(|b| (b.centre_mm[0] - xy[0]).hypot(b.centre_mm[1] - xy[1]) < 0.7 * s)
        .collect();
    col.sort_by(|a, b| a.centre_mm[2].total_cmp(&b.centre_mm[2]));
    let worst = col
        .iter()
        .map(|b| (b.centre_mm[0] - xy[0]).hypot(b.centre_mm[1] - xy[1]))
        .fold(0.0, f64::max);
    (col.iter().map(|b| b.color).collect(), worst)
}

/// Checks the truth: the stack at the stack location is `colors`, bottom first, each layer at
/// its height, and nothing was knocked.
fn assert_stacked(cell: &FakeCell, colors: &[BlockColor], cfg: &PlannerConfig) {
    let s = cfg.block_size_mm;
    let (col, worst) = column_at(cell, cfg.stack_xy_mm, s);
    assert_eq!(col, colors, "the stack, bottom first");
    assert!(
        worst <= cfg.tuning.place_tolerance_mm + 3.0,
        "offset {worst:.1} mm"
    );
    assert_eq!(
        cell.knocks, 0,
        "the arm or a held block ran into a block: {:?}",
        cell.first_knock
    );
}

/// Checks the truth of task 2: every colour on the board within 30 mm of the line, in order
/// along it.
fn assert_lined(cell: &FakeCell, cfg: &PlannerConfig) {
    let line = cfg.tuning.line;
    let (sin, cos) = line.angle_rad.sin_cos();
    let mut along = Vec::new();
    for &color in &cfg.colors {
        let b = cell
            .blocks
            .iter()
            .find(|b| b.color == color)
            .expect("every colour");
        let d = [
            b.centre_mm[0] - line.centre_mm[0],
            b.centre_mm[1] - line.centre_mm[1],
        ];
        let off_line = (-d[0] * sin + d[1] * cos).abs();
        assert!(off_line <= 30.0, "{color} {off_line:.1} mm off the line");
        assert!(
            (b.centre_mm[2] - cfg.block_size_mm / 2.0).abs() < 1.0,
            "{color} on the board"
        );
        along.push(d[0] * cos + d[1] * sin);
    }
    assert!(
        along.windows(2).all(|w| w[0] < w[1]),
        "colour order: {along:?}"
    );
    assert_eq!(
        cell.knocks, 0,
        "the arm or a held block ran into a block: {:?}",
        cell.first_knock
    );
}
