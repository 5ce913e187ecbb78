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
    for scaling in [
        TimeScaling::Cubic,
        TimeScaling::Pchip,
        TimeScaling::Trapezoid,
    ] {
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

/// The plan of `waypoints` timed by `scaling` with the cell's acceleration bounds (30 rad/s² with
/// the pump on, 80 without).
fn bounded_plan(waypoints: &[Waypoint], scaling: TimeScaling) -> Plan {
    let limits = SpeedLimits::new([2.5; JOINTS]).unwrap();
    let options = PlanOptions {
        scaling,
        pump_dwell_s: 0.3,
        release_dwell_s: 0.5,
        max_accel_rad_s2: 30.0,
        max_accel_empty_rad_s2: 80.0,
        ..PlanOptions::default()
    };
    Plan::through(&waypoint(0), waypoints, &limits, &options).unwrap()
}

/// Prints, once, the total duration of each scaling over the synthetic waypoints relative to
/// cubic, with and without the acceleration bounds: a figure, not a timing.
fn print_duration_ratios() {
    for count in [5, 16] {
        let waypoints: Vec<Waypoint> = (1..=count).map(waypoint).collect();
        let unbounded = |scaling| {
            let limits = SpeedLimits::new([2.5; JOINTS]).unwrap();
            let options = PlanOptions {
                scaling,
                pump_dwell_s: 0.3,
                release_dwell_s: 0.5,
                ..PlanOptions::default()
            };
            Plan::through(&waypoint(0), &waypoints, &limits, &options)
                .unwrap()
                .duration_s()
        };
        let bounded = |scaling| bounded_plan(&waypoints, scaling).duration_s();
        let (cubic, cubic_bounded) = (unbounded(TimeScaling::Cubic), bounded(TimeScaling::Cubic));
        for scaling in [TimeScaling::Trapezoid, TimeScaling::Pchip] {
            eprintln!(
                "duration {scaling}/cubic, {count} waypoints: {:.3} unbounded ({:.3} s / {:.3} s), \
                 {:.3} with 30/80 rad/s² ({:.3} s / {:.3} s)",
                unbounded(scaling) / cubic,
                unbounded(scaling),
                cubic,
                bounded(scaling) / cubic_bounded,
                bounded(scaling),
                cubic_bounded,
            );
        }
    }
}

fn bench_sample(c: &mut Criterion) {
    print_duration_ratios();
    let cubic = plan_20_knots();
    // The same knots blended: the cost of computing the knot velocities on the fly.
    let pchip = Plan::from_knots(cubic.knots(), TimeScaling::Pchip).unwrap();
    // The same waypoints timed as trapezoids (with the bounds, so that every ramp is longer than 0).
    let waypoints: Vec<Waypoint> = (1..=16).map(waypoint).collect();
    let trapezoid = bounded_plan(&waypoints, TimeScaling::Trapezoid);
    assert_eq!(trapezoid.knots().len(), 20);
    for (name, plan) in [
        ("Plan::sample 20 knots", &cubic),
        ("Plan::sample 20 knots pchip", &pchip),
        ("Plan::sample 20 knots trapezoid", &trapezoid),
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
    // The same with the catch-up speed, the arm 50 ms behind the plan.
    let mut tick = 0;
    c.bench_function("Lookahead::command_toward 20 knots", |b| {
        b.iter(|| {
            tick = (tick + 1) % ticks;
            let t_s = f64::from(tick) * 1e-3;
            let present = plan.sample(t_s - 0.05).q_rad;
            lookahead.command_toward(black_box(&plan), black_box(t_s), black_box(&present))
        })
    });
}

criterion_group!(benches, bench_through, bench_sample, bench_command);
criterion_main!(benches);
