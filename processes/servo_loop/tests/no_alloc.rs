//! The realtime path allocates nothing: `Core::step` under a counting global allocator, through
//! start-up, plan acceptance (into the preallocated plan), following, a refused plan, e-stop and
//! resume, with the status replies built beforehand.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use dynamixel::proto1::{Status, StatusErrors};
use servo_loop::core::{BusRx, Core, CoreConfig, CoreOptions, Inputs};
use shared_types::{ArmCommandKind, ArmCommandV2, ArmMode, KnotV1, TrajectoryV2};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Whether this thread's allocations count: only the stepping thread's do (the test
    /// harness's own threads allocate now and then, more so on a loaded machine).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: forwards to the system allocator, counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller upholds `alloc`'s contract.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller upholds `dealloc`'s contract.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: the caller upholds `realloc`'s contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const MS: u64 = 1_000_000;

#[test]
fn step_never_allocates() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
    let cell = rt_config::CellConfig::load(path).unwrap();
    let cfg = CoreConfig::from_cell(&cell, &CoreOptions::default()).unwrap();
    let ids = cfg.servo_ids;
    let mut core = Core::new(cfg).unwrap();
    // Every servo at its centre tick, at rest.
    let replies: Vec<Vec<u8>> = ids
        .iter()
        .map(|&id| {
            let (pos, zero) = if id <= 3 { (2048u16, 0u16) } else { (512, 0) };
            let [p0, p1] = pos.to_le_bytes();
            let [z0, z1] = zero.to_le_bytes();
            let params = [p0, p1, z0, z1, z0, z1];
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
        .collect();
    let me = (7, "test");
    let mut plan = TrajectoryV2 {
        plan_id: 1,
        commander_id: me.0,
        scaling: 1,
        ..TrajectoryV2::default()
    };
    for (i, q) in [0.0, 0.3, 0.1, -0.2].iter().enumerate() {
        plan.push_knot(KnotV1::new(i as u64 * 500 * MS, [*q; 6], i % 2 == 1))
            .unwrap();
    }
    let mut bad = plan;
    bad.plan_id = 2;
    bad.knots[1].q_rad[0] = 9.0;
    let lease = [ArmCommandV2::new(1, 0, me, ArmCommandKind::TakeLease).with_lease_ms(10_000)];
    let estop = [ArmCommandV2::new(2, 0, (9, "other"), ArmCommandKind::Estop)];
    let resume = [ArmCommandV2::new(3, 0, me, ArmCommandKind::Resume)];

    let before = ALLOCATIONS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    let mut pending: Option<usize> = None;
    let mut modes = [0u64; 6];
    for cycle in 0..3_000u64 {
        let now_ns = 10_000 * MS + cycle * MS;
        let rx: &[u8] = pending.map_or(&[], |j| &replies[j]);
        plan.stamp_ns = now_ns;
        bad.stamp_ns = now_ns;
        let trajectories: &[TrajectoryV2] = match cycle {
            100 => core::slice::from_ref(&plan),
            200 => core::slice::from_ref(&bad),
            _ => &[],
        };
        let commands: &[ArmCommandV2] = match cycle {
            50 => &lease,
            2_500 => &estop,
            2_600 => &resume,
            _ => &[],
        };
        let inputs = Inputs {
            trajectories,
            commands,
            ..Inputs::bus_only(BusRx::Up(rx))
        };
        let out = core.step(now_ns, &inputs);
        pending = out.read_joint;
        modes[usize::from(out.state.mode)] += 1;
    }
    COUNTING.with(|c| c.set(false));
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert_eq!(allocations, 0, "Core::step allocated {allocations} times");
    // The run went through the modes it claims to have exercised.
    assert!(modes[usize::from(ArmMode::Following.code())] > 1_000);
    assert!(modes[usize::from(ArmMode::Estopped.code())] >= 100);
    assert_eq!(core.mode(), ArmMode::Holding);
}
