//! The lockstep evaluation's speed: one fixed scene (seed 1000, the stack task, the real camera
//! path) run for its first 10 s of simulated time (plus the 1 s aftermath), the camera
//! calibrated once beforehand. Criterion's throughput is in simulated seconds, so its
//! `elem/s` is the realtime factor (simulated s per wall s); the ratio is printed too.
//!
//! `cargo bench -p rexarm --bench lockstep`
#![allow(clippy::expect_used, clippy::unwrap_used, missing_docs)]

use std::time::Instant;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use render::{CellGeometry, Renderer, Rig};
use rexarm::eval::lab::{Buffers, LabPlan, calibrate_camera};
use rexarm::eval::stack::{DetectionSource, RunContext, SceneSpec, run_scene};
use task_planner::{PlannerConfig, Task, Tuning};

/// Simulated time of the scene: the 10 s timeout and the 1 s aftermath.
const SIMULATED_S: u64 = 11;

fn lockstep(c: &mut Criterion) {
    let cell = rt_config::CellConfig::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/cell.toml"
    ))
    .unwrap();
    let planner = PlannerConfig::from_cell(&cell, Tuning::default()).unwrap();
    let geometry = CellGeometry::from_config(&cell).unwrap();
    let rig = Rig::sampled(cell.camera(), 1).unwrap();
    let mut renderer = Renderer::new(rig.clone(), geometry.clone()).unwrap();
    let lab = calibrate_camera(
        &mut renderer,
        &cell,
        &LabPlan::default(),
        &mut ChaCha8Rng::seed_from_u64(2),
        &mut Buffers::new(),
    )
    .unwrap();
    let ctx = RunContext {
        cell: &cell,
        planner: &planner,
        task: Task::Stack,
        rig: &rig,
        // The step's cost does not depend on the arm's hidden error.
        true_arm: cell.arm(),
        geometry: &geometry,
        lab: &lab,
        timeout_ns: 10_000_000_000,
        trace: false,
        planner_start_ns: 2_000_000_000,
        detections: DetectionSource::Camera,
    };
    let spec = SceneSpec {
        index: 0,
        seed: 1000,
        pre_stacked: false,
        extra_blocks: 0,
    };
    let start = Instant::now();
    let outcome = run_scene(&ctx, &spec).unwrap();
    let wall = start.elapsed().as_secs_f64();
    println!(
        "lockstep: {:.1} s simulated in {wall:.2} s wall: x{:.1} realtime ({} frames, {} plans)",
        outcome.simulated_s,
        outcome.simulated_s / wall,
        outcome.frames,
        outcome.plans_sent
    );
    let mut group = c.benchmark_group("lockstep");
    group.sample_size(10);
    group.throughput(Throughput::Elements(SIMULATED_S));
    group.bench_function("stack scene 1000, first 10 s (elem = simulated s)", |b| {
        b.iter(|| run_scene(&ctx, &spec).unwrap());
    });
    group.finish();
}

criterion_group!(benches, lockstep);
criterion_main!(benches);
