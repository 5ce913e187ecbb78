//! The checker thread: every plan on `arm/trajectory` gets the full motion check here, off the
//! 1 kHz cycle, and the verdict goes to the loop over a bounded crossbeam queue (preallocated, so
//! the loop's `try_recv` never allocates). The loop then only admits a passed plan (lease, id
//! order, start and junction: a few comparisons a joint).
//!
//! The thread owns its own iceoryx2 node and subscriber (ports are not `Send`: they are made on
//! the thread that uses them). It keeps the normal scheduling policy: it is spawned before the
//! loop's realtime settings are applied.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam::channel::{Receiver, Sender, bounded};
use iceoryx2::prelude::*;
use rt_config::timer::monotonic_ns;
use shared_types::TrajectoryV2;
use shared_types::services::{self, ServiceNames};

use crate::core::{PlanChecker, PlanLimits, Verdict};

/// Verdicts waiting for the loop at most; past that the checker waits for the loop to drain.
pub const VERDICT_QUEUE: usize = 8;
/// How often the thread polls its subscriber.
const POLL: Duration = Duration::from_millis(1);

/// The running checker thread.
#[derive(Debug)]
pub struct CheckerThread {
    verdicts: Receiver<Verdict>,
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl CheckerThread {
    /// Starts the thread on the plans of `names`, checking against `limits`.
    pub fn spawn(names: &ServiceNames, limits: PlanLimits) -> anyhow::Result<Self> {
        let (tx, verdicts) = bounded(VERDICT_QUEUE);
        let (ready_tx, ready_rx) = bounded::<Result<(), String>>(1);
        let stop = Arc::new(AtomicBool::new(false));
        let names = names.clone();
        let stop_flag = Arc::clone(&stop);
        let handle = std::thread::Builder::new()
            .name("plan-checker".into())
            .spawn(move || run(&names, limits, &tx, &ready_tx, &stop_flag))?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Self {
                verdicts,
                stop,
                handle: Some(handle),
            }),
            Ok(Err(e)) => anyhow::bail!("plan checker: {e}"),
            Err(_) => anyhow::bail!("plan checker: the thread ended before it was ready"),
        }
    }

    /// The next verdict, if one is waiting (never blocks, never allocates).
    pub fn try_verdict(&self) -> Option<Verdict> {
        self.verdicts.try_recv().ok()
    }
}

impl Drop for CheckerThread {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // Unblock a send waiting on a full queue.
        while self.verdicts.try_recv().is_ok() {}
        if let Some(handle) = self.handle.take() {
            let _ = handle.join();
        }
    }
}

fn run(
    names: &ServiceNames,
    limits: PlanLimits,
    tx: &Sender<Verdict>,
    ready: &Sender<Result<(), String>>,
    stop: &AtomicBool,
) {
    let setup = || -> Result<_, String> {
        let node = proc_shell::node_with_signals(SignalHandlingMode::Disabled)
            .map_err(|e| format!("iceoryx2 node: {e}"))?;
        let name = names.arm_trajectory();
        let service = services::ARM_TRAJECTORY_QOS
            .apply(
                node.service_builder(name)
                    .publish_subscribe::<TrajectoryV2>(),
            )
            .open_or_create()
            .map_err(|e| format!("service {name}: {e:?}"))?;
        let subscriber = services::ARM_TRAJECTORY_QOS
            .apply_subscriber(service.subscriber_builder())
            .create()
            .map_err(|e| format!("subscriber on {name}: {e:?}"))?;
        let checker = PlanChecker::new(limits).map_err(|e| format!("{e}"))?;
        Ok((node, subscriber, checker))
    };
    let (_node, subscriber, mut checker) = match setup() {
        Ok(parts) => {
            let _ = ready.send(Ok(()));
            parts
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    while !stop.load(Ordering::Relaxed) {
        match subscriber.receive() {
            Ok(Some(sample)) => {
                let verdict = checker.check(sample.payload(), monotonic_ns());
                drop(sample);
                if let Verdict::Refused { rejection, .. } = &verdict {
                    tracing::debug!(code = rejection.code.name(), "{}", rejection.text.as_str());
                }
                // Blocks only while the loop has 8 verdicts it has not taken yet.
                if tx.send(verdict).is_err() {
                    return;
                }
            }
            Ok(None) => std::thread::sleep(POLL),
            Err(e) => {
                tracing::warn!("plan checker: receive failed: {e:?}");
                std::thread::sleep(POLL);
            }
        }
    }
}
