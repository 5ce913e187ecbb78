//! Planning and sampling costs. `sample` and `command` run every tick of the 1 kHz servo loop.

#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use trajectory::{JOINTS, Lookahead, Plan, PlanOptions, SpeedLimits, TimeScaling, Waypoint};

/// A deterministic waypoint inside ±2 rad, the pump toggling every fifth waypoint.
fn waypoint(i: usize) -> Waypoint {
    let q_rad = std::array::from_fn(|j| 2.0 * ((i * JOINTS + j) as f64 * 0.7).sin());
    Waypoint {
        q_rad,
        pump_on: (i / 5) % 2 == 1,
    }
}

fn plan(waypoints: &[Waypoint]) -> Plan {
    let limits = SpeedLimits::new([2.5; JOINTS]).unwrap();
    let options = PlanOptions {
        pump_dwell_s: 0.3,
        release_dwell_s: 0.5,
        ..PlanOptions::default()
    };
    Plan::through(&waypoint(0), waypoints, &limits, &options).unwrap()
}

/// A plan of exactly 20 knots: 16 waypoints plus 3 pump dwells plus the start.
fn plan_20_knots() -> Plan {
    let waypoints: Vec<Waypoint> = (1..=16).map(waypoint).collect();
    let plan = plan(&waypoints);
    assert_eq!(plan.knots().len(), 20);
    plan
}

fn bench_through(c: &mut Criterion) {
    let limits = SpeedLimits::new([2.5; JOINTS]).unwrap();
    let options = PlanOptions {
        pump_dwell_s: 0.3,
        release_dwell_s: 0.5,
        ..PlanOptions::default()
    };
    let start = waypoint(0);
    let waypoints: Vec<Waypoint> = (1..=5).map(waypoint).collect();
    c.bench_function("Plan::through 5 waypoints", |b| {
        b.iter(|| Plan::through(black_box(&start), black_box(&waypoints), &limits, &options))
    });
    // The 16 waypoints of the 20-knot plan, timed by each scaling, with the cell's acceleration
    // bounds: Pchip's timing is iterative, the others' closed-form.
    let waypoints: Vec<Waypoint> = (1..=16).map(waypoint).collect();
    for scaling in [TimeScaling::Cubic, TimeScaling::Pchip] {
        let options = PlanOptions {
            scaling,
            max_accel_rad_s2: 30.0,
            max_accel_empty_rad_s2: 80.0,
            ..options
        };
        let name = format!("Plan::through 16 waypoints {scaling}");
        c.bench_function(&name, |b| {
            b.iter(|| Plan::through(black_box(&start), black_box(&waypoints), &limits, &options))
        });
    }
}

fn bench_sample(c: &mut Criterion) {
    let cubic = plan_20_knots();
    // The same knots blended: the cost of computing the knot velocities on the fly.
    let pchip = Plan::from_knots(cubic.knots(), TimeScaling::Pchip).unwrap();
    for (name, plan) in [
        ("Plan::sample 20 knots", &cubic),
        ("Plan::sample 20 knots pchip", &pchip),
    ] {
        // Walk the whole plan at 1 kHz, as the servo loop does, so every segment is hit.
        let ticks = (plan.duration_s() * 1000.0) as u32;
        let mut tick = 0;
        c.bench_function(name, |b| {
            b.iter(|| {
                tick = (tick + 1) % ticks;
                plan.sample(black_box(f64::from(tick) * 1e-3))
            })
        });
    }
}

fn bench_command(c: &mut Criterion) {
    let plan = plan_20_knots();
    let lookahead = Lookahead::new(0.1, [0.05; JOINTS], [2.5; JOINTS]).unwrap();
    let ticks = (plan.duration_s() * 1000.0) as u32;
    let mut tick = 0;
    c.bench_function("Lookahead::command 20 knots", |b| {
        b.iter(|| {
            tick = (tick + 1) % ticks;
            lookahead.command(black_box(&plan), black_box(f64::from(tick) * 1e-3))
        })
    });
}

criterion_group!(benches, bench_through, bench_sample, bench_command);
criterion_main!(benches);
