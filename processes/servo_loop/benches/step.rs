//! The core's cost per cycle: `Core::step` holding and following a plan (decode one status,
//! follow the lookahead, encode the SYNC_WRITE and the READ, fill the samples), and the motion
//! check's: the checker thread's whole check of a 20- and a 64-knot plan, and the cycle's
//! admission of a checked plan.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use dynamixel::proto1::{Status, StatusErrors};
use servo_loop::core::{BusRx, Core, CoreConfig, CoreOptions, Inputs, PlanChecker, Verdict};
use shared_types::{ArmCommandKind, ArmCommandV2, KnotV1, MAX_KNOTS, TrajectoryV2};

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
    // The bench is the lease holder (commander 7): taken again before each bench that sends
    // plans, since criterion's iterations run the virtual clock far past any lease.
    let lease =
        ArmCommandV2::new(1, now, (7, "bench"), ArmCommandKind::TakeLease).with_lease_ms(10_000);
    let take_lease = |core: &mut Core, now: u64| {
        core.step(
            now,
            &Inputs {
                commands: &[lease],
                ..Inputs::bus_only(BusRx::Up(&[]))
            },
        );
    };
    c.bench_function("Core::step, holding", |b| {
        b.iter(|| {
            now += MS;
            step(&mut core, now, None);
        });
    });
    let mut plan = TrajectoryV2 {
        plan_id: 1,
        commander_id: 7,
        scaling: 1,
        ..TrajectoryV2::default()
    };
    for i in 0..20u64 {
        let q = if i % 2 == 0 { 0.0 } else { 0.4 };
        plan.push_knot(KnotV1::new(i * 1_000 * MS, [q; 6], false))
            .unwrap();
    }
    now += MS;
    take_lease(&mut core, now);
    plan.stamp_ns = now;
    step(&mut core, now, Some(&plan));
    assert_eq!(
        core.plan().map(|p| p.knots().len()),
        Some(20),
        "the plan is taken"
    );
    c.bench_function("Core::step, following a 20-knot plan", |b| {
        b.iter(|| {
            // Stay inside the plan's 19 s.
            now += 10_000;
            step(&mut core, now, None);
        });
    });
    // The whole check inline, as lockstep runs it: wire, stamps, peaks, the sampled path.
    c.bench_function(
        "accept a 20-knot plan inline (the whole check + admit)",
        |b| {
            b.iter(|| {
                if plan.plan_id.is_multiple_of(1_000) {
                    take_lease(&mut core, now);
                }
                now += 10_000;
                plan.stamp_ns = now;
                plan.plan_id += 1;
                step(&mut core, now, Some(&plan));
            });
        },
    );
    // The process's split: the checker thread's part, and the loop's admission of its verdict.
    let mut checker = PlanChecker::new(core.config().limits.clone()).unwrap();
    let mut long = TrajectoryV2 {
        plan_id: 1,
        commander_id: 7,
        scaling: 1,
        ..TrajectoryV2::default()
    };
    for i in 0..MAX_KNOTS as u64 {
        let q = if i % 2 == 0 { 0.0 } else { 0.4 };
        long.push_knot(KnotV1::new(i * 1_000 * MS, [q; 6], false))
            .unwrap();
    }
    long.stamp_ns = now;
    assert!(matches!(checker.check(&long, now), Verdict::Passed(_)));
    c.bench_function("PlanChecker::check, 64-knot plan (checker thread)", |b| {
        b.iter(|| checker.check(&long, now));
    });
    c.bench_function("PlanChecker::check, 20-knot plan", |b| {
        b.iter(|| checker.check(&plan, now));
    });
    // A new id each time (ids must rise), so the check runs too: subtract the bench above.
    c.bench_function("check a 20-knot plan, then Core::step admitting it", |b| {
        b.iter(|| {
            if plan.plan_id.is_multiple_of(1_000) {
                take_lease(&mut core, now);
            }
            now += 10_000;
            plan.stamp_ns = now;
            plan.plan_id += 1;
            let verdict = checker.check(&plan, now);
            let inputs = Inputs {
                verdicts: core::slice::from_ref(&verdict),
                ..Inputs::bus_only(BusRx::Up(&[]))
            };
            core.step(now, &inputs);
        });
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
