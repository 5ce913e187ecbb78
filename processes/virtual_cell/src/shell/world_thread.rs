//! The world thread: at 1 kHz on absolute deadlines, copies the cell's snapshot, steps the
//! rigid-body world up to it (several steps when late, at most [`MAX_STEPS_PER_TICK`]),
//! publishes the world's view for the camera, logs the events to `world_events.jsonl`, and
//! writes `world_summary.json` (atomically) when it stops.
//!
//! Normal priority, pinned away from the bus thread's core (like the camera thread). It holds
//! the snapshot's lock for a copy only and never while stepping; it only `try_lock`s the view
//! (a frame being copied out is never waited for: the next tick publishes).

use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use anyhow::Context as _;
use rt_config::timer::PeriodicTimer;

use super::time::monotonic_ns;
use super::{SUMMARY_NS, Shared};
use crate::physics::{
    STEP_NS, SharedView, TimedEvent, TruthReader, WorldDriver, WorldStats, WorldSummary,
    WorldSummaryLine, WorldView, event_json,
};

/// Most steps in one tick: a late thread catches up 20 ms per millisecond.
pub const MAX_STEPS_PER_TICK: u32 = 20;
/// A world further behind than this skips to the present instead (a stopped process).
pub const MAX_LAG_NS: u64 = 1_000_000_000;

/// The processes seen reading `sim/truth` (filled by the camera thread).
pub type TruthReaders = Arc<Mutex<Vec<TruthReader>>>;

/// What the world thread needs.
#[derive(Debug)]
pub struct WorldThread {
    /// The world on the cell's clock.
    pub driver: WorldDriver,
    /// The scene's name.
    pub scene_name: String,
    /// Where the camera reads the world.
    pub view: SharedView,
    /// The cell's state, written by the bus and Arduino threads.
    pub shared: Shared,
    /// Set by SIGINT / SIGTERM.
    pub shutdown: Arc<AtomicBool>,
    /// The core to pin to (None: unpinned).
    pub pin_core: Option<usize>,
    /// `RUN_DIR/world_events.jsonl`, created (truncated) at start.
    pub events: BufWriter<File>,
    /// `RUN_DIR/world_summary.json`.
    pub summary_path: PathBuf,
    /// `[task] stack_x_mm, stack_y_mm`.
    pub stack_xy_mm: [f64; 2],
    /// Who read `sim/truth`, for the summary.
    pub readers: TruthReaders,
}

impl WorldThread {
    /// Runs until shutdown; the summary is written however it ends.
    pub fn run(mut self) -> anyhow::Result<()> {
        if let Some(id) = self.pin_core {
            if core_affinity::set_for_current(core_affinity::CoreId { id }) {
                tracing::info!(core = id, "world thread: pinned, normal priority");
            } else {
                tracing::warn!(core = id, "world thread: could not pin; runs on any core");
            }
        }
        let outcome = self.steps();
        let stopped = match &outcome {
            Ok(()) => "signal".to_owned(),
            Err(e) => format!("{e:#}"),
        };
        let summary = self.write_summary(stopped);
        outcome.and(summary)
    }

    fn steps(&mut self) -> anyhow::Result<()> {
        let mut timer = PeriodicTimer::new(STEP_NS).context("the world's step timer")?;
        let mut stats = WorldStats::default();
        let mut events: Vec<TimedEvent> = Vec::with_capacity(64);
        let mut local = WorldView::default();
        let mut dirty = false;
        let mut next_summary = monotonic_ns() + SUMMARY_NS;
        tracing::info!(scene = %self.scene_name, "world thread: stepping at 1 kHz");
        while !self.shutdown.load(Ordering::Relaxed) {
            let tick = timer.wait();
            // Copy out: the lock is held for the copy only.
            let snapshot = *self.shared.lock().unwrap_or_else(PoisonError::into_inner);
            self.driver.observe(&snapshot);
            if let Some(skipped) = self.driver.skip_if_behind(MAX_LAG_NS) {
                tracing::warn!(
                    skipped_ms = skipped / 1_000_000,
                    "world: far behind the cell; skipped to the present"
                );
            }
            let mut n = 0;
            while n < MAX_STEPS_PER_TICK && self.driver.due() {
                let start = monotonic_ns();
                self.driver
                    .step(&mut events)
                    .context("stepping the world")?;
                stats.step(monotonic_ns() - start);
                n += 1;
            }
            stats.tick(tick.missed, n, self.driver.behind_ns());
            if n > 0 {
                let (payload, support) = (self.driver.payload(), self.driver.support());
                if payload != snapshot.payload || support != snapshot.support {
                    let mut shared = self.shared.lock().unwrap_or_else(PoisonError::into_inner);
                    shared.payload = payload;
                    shared.support = support;
                }
                self.driver.write_view(&mut local);
                dirty = true;
            }
            if dirty && let Ok(mut v) = self.view.try_lock() {
                v.clone_from(&local);
                dirty = false;
            }
            if !events.is_empty() {
                self.log_events(&events);
                events.clear();
            }
            let now = monotonic_ns();
            if now >= next_summary {
                next_summary = now + SUMMARY_NS;
                log_summary(&stats.take(), self.driver.world().counts());
            }
        }
        Ok(())
    }

    fn log_events(&mut self, events: &[TimedEvent]) {
        for e in events {
            let line = event_json(e, self.driver.world());
            tracing::info!("world event: {line}");
            if let Err(err) = writeln!(self.events, "{line}") {
                tracing::warn!("writing the world's event log: {err}");
            }
        }
        if let Err(err) = self.events.flush() {
            tracing::warn!("writing the world's event log: {err}");
        }
    }

    /// Writes `world_summary.json` atomically (a temporary file renamed over it).
    fn write_summary(&mut self, stopped: String) -> anyhow::Result<()> {
        let _ = self.events.flush();
        let mut readers = self
            .readers
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone();
        readers.sort();
        let summary = WorldSummary::of(
            self.driver.world(),
            &self.scene_name,
            self.stack_xy_mm,
            self.driver.steps(),
            self.driver.skipped_ns(),
            readers,
            stopped,
        );
        let text = serde_json::to_string_pretty(&summary).context("the world summary")?;
        let tmp = self.summary_path.with_extension("json.tmp");
        std::fs::write(&tmp, text + "\n").with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &self.summary_path)
            .with_context(|| format!("renaming to {}", self.summary_path.display()))?;
        tracing::info!(
            path = %self.summary_path.display(),
            stack = ?summary.stack.colors,
            knocked = summary.counts.knocked,
            dropped = summary.counts.dropped,
            "world thread: stopped; summary written"
        );
        Ok(())
    }
}

fn log_summary(s: &WorldSummaryLine, counts: world::EventCounts) {
    tracing::info!(
        steps = s.steps,
        step_mean_us = format!("{:.1}", s.step_mean_us),
        step_max_us = format!("{:.1}", s.step_max_us),
        late = s.late,
        catch_up_max = s.catch_up_max,
        behind_max_ms = format!("{:.2}", s.behind_max_ms),
        grasped = counts.grasped,
        dropped = counts.dropped,
        knocked = counts.knocked,
        "world: last 5 s"
    );
}
