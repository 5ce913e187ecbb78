//! The world on the cell's clock: fixed 1 ms steps that follow the bus thread's snapshots.

use kinematics::Joints;
use world::{World, WorldError, WorldEvent};

use super::track::JointTrack;
use super::view::WorldView;
use crate::shell::CellSnapshot;

/// The world's step, ns.
pub const STEP_NS: u64 = 1_000_000;

/// Before its first step the world's clock moves up to a snapshot this much newer than the one it
/// started from (the bus thread starts after the world thread, and the camera's start-up can
/// take seconds): nothing has happened to replay.
const START_GAP_NS: u64 = 20_000_000;

/// A world event with the cell time of the step it happened in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedEvent {
    /// End of the step, CLOCK_MONOTONIC ns (the cell's clock).
    pub t_ns: u64,
    /// The event (its `time_s` is the world's own time, the sum of its steps).
    pub event: WorldEvent,
}

/// Drives a [`World`] from the cell's snapshots: the world's time advances in [`STEP_NS`] steps,
/// each taken once the bus has published joints at or after its end, with the joints
/// interpolated at that time ([`JointTrack`]) and the pump's state at that time
/// ([`CellSnapshot::pump_on_at`]; the world's seal model makes the release slow). So the world runs about a millisecond behind the bus and
/// sees the arm's true, smooth motion whatever the phase between the threads.
///
/// Pure: no clock inside; the shell calls [`observe`](Self::observe) with each snapshot and
/// [`step`](Self::step) while [`due`](Self::due), timing the calls itself.
#[derive(Debug)]
pub struct WorldDriver {
    world: World,
    track: JointTrack,
    /// The latest snapshot's pump and cup fields.
    cup: CellSnapshot,
    /// End of the last step (None until the first snapshot).
    time_ns: Option<u64>,
    steps: u64,
    skipped_ns: u64,
    joints_rad: Joints,
}

impl WorldDriver {
    /// Drives `world` (built and settled with the arm where the bus starts).
    pub fn new(world: World) -> Self {
        let joints_rad = *world.joints_rad();
        Self {
            world,
            track: JointTrack::new(),
            cup: CellSnapshot::default(),
            time_ns: None,
            steps: 0,
            skipped_ns: 0,
            joints_rad,
        }
    }

    /// Takes in a snapshot of the cell: its joints at its stamp, its pump and cup. The world's
    /// clock starts at the first snapshot's stamp (or, before the first step, one step before
    /// a much newer one).
    pub fn observe(&mut self, snapshot: &CellSnapshot) {
        self.track.push(snapshot.stamp_ns, snapshot.joint_rad);
        self.cup = *snapshot;
        let stamp = snapshot.stamp_ns;
        match self.time_ns {
            None => self.time_ns = Some(stamp),
            Some(t) if self.steps == 0 && stamp > t + START_GAP_NS => {
                self.time_ns = Some(stamp - STEP_NS);
            }
            Some(_) => {}
        }
    }

    /// Whether the next step can be taken: the bus has published joints at or after its end.
    pub fn due(&self) -> bool {
        match (self.time_ns, self.track.newest_ns()) {
            (Some(t), Some(newest)) => t + STEP_NS <= newest,
            _ => false,
        }
    }

    /// How far the world is behind the newest snapshot, ns.
    pub fn behind_ns(&self) -> u64 {
        match (self.time_ns, self.track.newest_ns()) {
            (Some(t), Some(newest)) => newest.saturating_sub(t),
            _ => 0,
        }
    }

    /// When the world is more than `max_lag_ns` behind (the process was stopped, the machine
    /// stalled), jumps its clock to one step before the newest snapshot instead of replaying
    /// the gap; the arm then moves from its last pose to the current one in one step. Returns
    /// the time skipped, ns.
    pub fn skip_if_behind(&mut self, max_lag_ns: u64) -> Option<u64> {
        let behind = self.behind_ns();
        let (Some(t), Some(newest)) = (self.time_ns, self.track.newest_ns()) else {
            return None;
        };
        if behind <= max_lag_ns {
            return None;
        }
        let to = newest - STEP_NS;
        let skipped = to.saturating_sub(t);
        self.time_ns = Some(to);
        self.skipped_ns += skipped;
        Some(skipped)
    }

    /// Takes one step if [`due`](Self::due) and appends its events; returns whether it stepped.
    pub fn step(&mut self, events: &mut Vec<TimedEvent>) -> Result<bool, WorldError> {
        if !self.due() {
            return Ok(false);
        }
        let Some(t) = self.time_ns.map(|t| t + STEP_NS) else {
            return Ok(false);
        };
        let q = self.track.at(t).unwrap_or(self.joints_rad);
        let pump_on = self.cup.pump_on_at(t);
        let stepped = self.world.step(STEP_NS as f64 * 1e-9, &q, pump_on)?;
        events.extend(stepped.iter().map(|&event| TimedEvent { t_ns: t, event }));
        self.time_ns = Some(t);
        self.joints_rad = q;
        self.steps += 1;
        Ok(true)
    }

    /// Writes the truth of the world as it is into `view` (reusing its storage).
    pub fn write_view(&self, view: &mut WorldView) {
        view.time_ns = self.time_ns.unwrap_or(0);
        view.joints_rad = self.joints_rad;
        view.blocks.clear();
        view.blocks.extend(self.world.blocks());
        view.counts = self.world.counts();
        view.steps = self.steps;
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The block the cup holds as a load on the joints: its mass, kg, and its centre's distance
    /// past the cup face (half a block), mm.
    pub fn payload(&self) -> Option<(f64, f64)> {
        let c = self.world.config();
        self.world
            .held()
            .map(|_| (c.block_mass_g / 1000.0, c.block_size_mm / 2.0))
    }

    /// The face the arm's end bears on ([`world::World::support`]).
    pub fn support(&self) -> Option<world::Support> {
        self.world.support()
    }

    /// End of the last step, ns (None before the first snapshot).
    pub fn time_ns(&self) -> Option<u64> {
        self.time_ns
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Time skipped by [`skip_if_behind`](Self::skip_if_behind), ns.
    pub fn skipped_ns(&self) -> u64 {
        self.skipped_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::BlockColor;
    use world::{BlockSpec, Scene, WorldConfig};

    fn driver() -> WorldDriver {
        let config = WorldConfig::default_cell();
        let scene = Scene {
            blocks: vec![BlockSpec {
                color: BlockColor::Red,
                centre_mm: [150.0, 0.0, 17.5],
                yaw_rad: 0.0,
            }],
        };
        let mut world = World::new(&config, &scene).unwrap();
        assert!(world.settle(1.0).unwrap());
        WorldDriver::new(world)
    }

    fn snapshot(stamp_ns: u64, q0: f64) -> CellSnapshot {
        CellSnapshot {
            stamp_ns,
            joint_rad: [q0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ..CellSnapshot::default()
        }
    }

    #[test]
    fn steps_follow_the_snapshots_on_a_fixed_grid_with_interpolated_joints() {
        let mut d = driver();
        let mut events = Vec::new();
        assert!(!d.due());
        assert!(!d.step(&mut events).unwrap());
        let t0 = 1_000_000_000;
        d.observe(&snapshot(t0, 0.0));
        assert_eq!(d.time_ns(), Some(t0));
        assert!(!d.due());
        // Snapshots 1.5 ms apart, out of phase with the 1 ms grid.
        d.observe(&snapshot(t0 + 1_500_000, 0.015));
        assert!(d.step(&mut events).unwrap());
        assert!(
            !d.step(&mut events).unwrap(),
            "the next step ends after the newest sample"
        );
        assert!((d.world().joints_rad()[0] - 0.010).abs() < 1e-12);
        d.observe(&snapshot(t0 + 3_000_000, 0.030));
        let mut n = 0;
        while d.step(&mut events).unwrap() {
            n += 1;
        }
        assert_eq!(n, 2);
        assert_eq!(d.time_ns(), Some(t0 + 3_000_000));
        assert!((d.world().joints_rad()[0] - 0.030).abs() < 1e-12);
        assert_eq!(d.steps(), 3);
        let mut view = WorldView::default();
        d.write_view(&mut view);
        assert_eq!(view.time_ns, t0 + 3_000_000);
        assert_eq!(view.blocks.len(), 1);
        assert_eq!(view.steps, 3);
        assert!(events.is_empty(), "{events:?}");
    }

    #[test]
    fn a_long_stall_is_skipped_not_replayed() {
        let mut d = driver();
        // Before the first step a late start is not a stall.
        d.observe(&snapshot(0, 0.0));
        d.observe(&snapshot(3_000_000_000, 0.0));
        assert_eq!(d.behind_ns(), STEP_NS);
        assert!(d.step(&mut Vec::new()).unwrap());
        d.observe(&snapshot(8_000_000_000, 0.0));
        assert_eq!(d.skip_if_behind(10_000_000_000), None);
        assert_eq!(d.skip_if_behind(1_000_000_000), Some(4_999_000_000));
        assert_eq!(d.behind_ns(), STEP_NS);
        assert!(d.step(&mut Vec::new()).unwrap());
        assert_eq!(d.skipped_ns(), 4_999_000_000);
        assert_eq!(d.time_ns(), Some(8_000_000_000));
    }

    #[test]
    fn the_cup_state_is_taken_at_the_step_time() {
        let mut s = snapshot(0, 0.0);
        s.cup_release_ns = Some(10);
        assert!(s.cup_holds_at(9) && !s.cup_holds_at(10));
        s.pump_on = true;
        assert!(s.cup_holds_at(1_000));
        let mut s = snapshot(0, 0.0);
        s.pump_off_ns = Some(10);
        assert!(s.pump_on_at(9) && !s.pump_on_at(10));
        s.pump_on = true;
        assert!(s.pump_on_at(1_000));
    }
}
