//! The planner on a thread of its own, so the shell's loop never waits on a hard move: a relay
//! search can take a second or two of planning here, and meanwhile the shell goes on beating,
//! renewing the lease, reading the operator's pause and cancel and publishing the status.
//!
//! One step is in flight at a time: the shell hands the newest inputs over, the worker steps the
//! [`Job`] and sends its outputs back; the shell reads them on a later cycle. When the job ends
//! or the shell hangs up, the thread returns the job (for its summary).

use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::thread::JoinHandle;

use shared_types::{ArmStateV1, ArmStatusV2, BlockDetectionsV1};

use crate::core::{Inputs, Outputs};
use crate::job::Job;

/// The inputs of one step, owned (the samples are copied out of shared memory).
#[derive(Debug, Clone, Copy)]
pub struct StepInputs {
    /// The step's time, CLOCK_MONOTONIC ns.
    pub now_ns: u64,
    /// Newest `arm/state`, if the planner holds the arm.
    pub arm_state: Option<ArmStateV1>,
    /// Newest `arm/status`, if the planner holds the arm.
    pub arm_status: Option<ArmStatusV2>,
    /// Newest `vision/blocks`.
    pub detections: Option<BlockDetectionsV1>,
}

/// What one step gave.
#[derive(Debug)]
pub struct StepDone {
    /// The step's time (its inputs').
    pub now_ns: u64,
    /// Its outputs.
    pub out: Outputs,
    /// Whether the job has ended (the thread returns it next).
    pub finished: bool,
}

/// The planner's thread ended without its outputs: it panicked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the planner's thread ended in the middle of a step (it panicked)")]
pub struct WorkerGone;

/// The planner's thread.
#[derive(Debug)]
pub struct Worker {
    to: Option<Sender<StepInputs>>,
    from: Receiver<StepDone>,
    thread: Option<JoinHandle<Job>>,
    in_flight_since_ns: Option<u64>,
}

impl Worker {
    /// Starts the thread with `job`.
    ///
    /// # Errors
    ///
    /// The thread could not be spawned.
    pub fn spawn(mut job: Job) -> std::io::Result<Self> {
        let (to, inbox) = mpsc::channel::<StepInputs>();
        let (outbox, from) = mpsc::channel::<StepDone>();
        let thread = std::thread::Builder::new()
            .name("planner".into())
            .spawn(move || {
                while let Ok(i) = inbox.recv() {
                    let inputs = Inputs {
                        arm_state: i.arm_state.as_ref(),
                        arm_status: i.arm_status.as_ref(),
                        detections: i.detections.as_ref(),
                    };
                    let out = job.step(i.now_ns, &inputs);
                    let finished = job.finished();
                    if outbox
                        .send(StepDone {
                            now_ns: i.now_ns,
                            out,
                            finished,
                        })
                        .is_err()
                        || finished
                    {
                        break;
                    }
                }
                job
            })?;
        Ok(Self {
            to: Some(to),
            from,
            thread: Some(thread),
            in_flight_since_ns: None,
        })
    }

    /// Hands `inputs` over, unless a step is in flight (then they are dropped: the next cycle
    /// has newer ones).
    pub fn offer(&mut self, inputs: StepInputs) {
        if self.in_flight_since_ns.is_some() {
            return;
        }
        if let Some(to) = &self.to
            && to.send(inputs).is_ok()
        {
            self.in_flight_since_ns = Some(inputs.now_ns);
        }
    }

    /// A finished step, if one came back.
    ///
    /// # Errors
    ///
    /// The thread is gone without its outputs (it panicked).
    pub fn take(&mut self) -> Result<Option<StepDone>, WorkerGone> {
        match self.from.try_recv() {
            Ok(done) => {
                self.in_flight_since_ns = None;
                Ok(Some(done))
            }
            Err(TryRecvError::Empty) => Ok(None),
            Err(TryRecvError::Disconnected) => Err(WorkerGone),
        }
    }

    /// How long the step in flight has run at `now_ns`, ns (0 when none is).
    pub fn busy_ns(&self, now_ns: u64) -> u64 {
        self.in_flight_since_ns
            .map_or(0, |t| now_ns.saturating_sub(t))
    }

    /// Hangs up and waits for the thread (it finishes the step in flight): the job, unless the
    /// thread panicked.
    pub fn join(mut self) -> Option<Job> {
        self.to = None;
        self.thread.take().and_then(|t| t.join().ok())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{PlannerConfig, Tuning};
    use crate::core::Planner;
    use crate::task::Task;

    #[test]
    fn a_step_comes_back_once_and_the_job_returns_on_hang_up() {
        let cell = rt_config::CellConfig::load(std::path::Path::new(&format!(
            "{}/../../config/cell.toml",
            env!("CARGO_MANIFEST_DIR")
        )))
        .unwrap();
        let cfg = PlannerConfig::from_cell(&cell, Tuning::default()).unwrap();
        let planner = Planner::new(cfg, Task::Stack, 1);
        let mut w = Worker::spawn(Job::Task(Box::new(planner))).unwrap();
        let inputs = StepInputs {
            now_ns: 5,
            arm_state: None,
            arm_status: None,
            detections: None,
        };
        w.offer(inputs);
        // A second offer while the first is in flight is dropped.
        w.offer(StepInputs {
            now_ns: 6,
            ..inputs
        });
        let done = loop {
            if let Some(d) = w.take().unwrap() {
                break d;
            }
            std::thread::yield_now();
        };
        assert_eq!(done.now_ns, 5);
        assert!(!done.finished);
        assert!(done.out.plan.is_none(), "no arm state: no plan");
        assert_eq!(w.busy_ns(100), 0);
        std::thread::sleep(std::time::Duration::from_millis(20));
        assert!(
            w.take().unwrap().is_none(),
            "the dropped offer was never stepped"
        );
        let job = w.join().unwrap();
        assert!(!job.finished());
    }
}
