//! The core's cost per cycle: `Core::step` holding and following a plan (decode one status,
//! follow the lookahead, encode the SYNC_WRITE and the READ, fill the samples).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use dynamixel::proto1::{Status, StatusErrors};
use servo_loop::core::{BusRx, Core, CoreConfig, CoreOptions, Inputs};
use shared_types::{KnotV1, TrajectoryV2};

const MS: u64 = 1_000_000;

fn replies(ids: [u8; 6]) -> Vec<Vec<u8>> {
    ids.iter()
        .map(|&id| {
            let pos: u16 = if id <= 3 { 2048 } else { 512 };
            let [p0, p1] = pos.to_le_bytes();
            let params = [p0, p1, 0, 0, 0, 0];
            Status {
                id,
                errors: StatusErrors::empty(),
                params: &params,
            }
            .to_packet()
            .unwrap()
            .as_bytes()
            .to_vec()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
    let cell = rt_config::CellConfig::load(path).unwrap();
    let cfg = CoreConfig::from_cell(&cell, &CoreOptions::default()).unwrap();
    let replies = replies(cfg.servo_ids);
    let mut core = Core::new(cfg).unwrap();
    let mut now = 10_000 * MS;
    let mut pending: Option<usize> = None;
    let mut step = |core: &mut Core, now: u64, plan: Option<&TrajectoryV2>| {
        let rx: &[u8] = pending.map_or(&[], |j| &replies[j]);
        let inputs = Inputs {
            trajectories: plan.map_or(&[], core::slice::from_ref),
            ..Inputs::bus_only(BusRx::Up(rx))
        };
        pending = core.step(now, &inputs).read_joint;
    };
    for _ in 0..20 {
        now += MS;
        step(&mut core, now, None);
    }
    c.bench_function("Core::step, holding", |b| {
        b.iter(|| {
            now += MS;
            step(&mut core, now, None);
        });
    });
    let mut plan = TrajectoryV2 {
        plan_id: 1,
        scaling: 1,
        ..TrajectoryV2::default()
    };
    for i in 0..20u64 {
        let q = if i % 2 == 0 { 0.0 } else { 0.4 };
        plan.push_knot(KnotV1::new(i * 1_000 * MS, [q; 6], false))
            .unwrap();
    }
    plan.stamp_ns = now;
    step(&mut core, now, Some(&plan));
    c.bench_function("Core::step, following a 20-knot plan", |b| {
        b.iter(|| {
            // Stay inside the plan's 19 s.
            now += 10_000;
            step(&mut core, now, None);
        });
    });
    c.bench_function("accept a 20-knot plan (validate + build)", |b| {
        b.iter(|| {
            now += 10_000;
            plan.stamp_ns = now;
            step(&mut core, now, Some(&plan));
        });
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
