//! `latency_probe servo`: the servo loop's real wake-up lateness and cycle time, read from the
//! `arm/state` samples it publishes every cycle.
//!
//! The subscriber asks for the largest buffer `arm/state` allows (64 samples, 64 ms at 1 kHz)
//! and drains it every millisecond, so a slow poll loses nothing; lost samples are still detected
//! by seq gaps and reported apart from the loop's own overruns ([`track`]). The servo loop's
//! `arm/status` counter of overruns is read at the start and the end when it is published.

pub mod feeder;
pub mod track;

use std::time::Duration;

use rt_config::realtime;
use rt_config::timer::monotonic_ns;
use rt_config::{RealtimeConfig, SchedPolicy};
use serde::Serialize;
use shared_types::services::{ARM_STATE_QOS, ARM_STATUS_QOS, ServiceNames};
use shared_types::{ArmStateV1, ArmStatusV2};

use crate::{ProbeError, signals};
use feeder::{FeedCounts, PlanFeeder};
use track::StateTracker;

/// How long the probe waits for the first `arm/state` sample.
pub const FIRST_SAMPLE_TIMEOUT_NS: u64 = 10_000_000_000;
/// Silence on `arm/state` during the run that ends it with an error.
pub const SILENCE_TIMEOUT_NS: u64 = 2_000_000_000;
/// How often the subscriber is drained.
pub const POLL_PERIOD: Duration = Duration::from_millis(1);

/// The servo loop's own counters from `arm/status`, at the start and the end of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct StatusCounters {
    /// `overruns` of the first status sample seen.
    pub overruns_start: u64,
    /// `overruns` of the last status sample seen.
    pub overruns_end: u64,
    /// `overruns_end - overruns_start`.
    pub overruns: u64,
    /// `cycles` run between the two status samples.
    pub cycles: u64,
}

impl StatusCounters {
    fn between(first: &ArmStatusV2, last: &ArmStatusV2) -> Self {
        Self {
            overruns_start: first.overruns,
            overruns_end: last.overruns,
            overruns: last.overruns.saturating_sub(first.overruns),
            cycles: last.cycles.saturating_sub(first.cycles),
        }
    }
}

/// What one servo run read.
#[derive(Debug, Clone)]
pub struct ServoRun {
    /// `wake_lateness_ns` of every sample received.
    pub lateness_ns: Vec<u64>,
    /// `cycle_duration_ns` of every sample received.
    pub cycle_ns: Vec<u64>,
    /// Samples that failed `ArmStateV1::validate` (still counted in the figures).
    pub invalid_samples: u64,
    /// Gaps, missed periods and late cycles.
    pub tracker: StateTracker,
    /// The servo loop's counters, if it publishes `arm/status`.
    pub status: Option<StatusCounters>,
    /// From the first sample to the end of the run, ns.
    pub elapsed_ns: u64,
    /// Warnings about the probe's own thread.
    pub warnings: Vec<String>,
    /// With `--plans`: the plans sent to keep the motion check busy, and what became of them.
    pub plans: Option<FeedCounts>,
}

/// Pins the poller away from the measured core (its wake-ups must not disturb the loop there).
fn pin_away_from(measured_core: usize) -> Vec<String> {
    let Some(core) = realtime::allowed_cores()
        .into_iter()
        .find(|&c| c != measured_core)
    else {
        return vec![format!(
            "servo: no core other than {measured_core} for the probe's poller; it shares the servo loop's core"
        )];
    };
    realtime::apply(&RealtimeConfig {
        core,
        policy: SchedPolicy::Other,
        priority: 0,
        mlockall: false,
        ..RealtimeConfig::default()
    })
    .warnings()
}

/// Reads `arm/state` (and `arm/status`) under `names` for `duration_ns` from the first sample;
/// with `plans`, sends the servo loop plans to check all the while ([`feeder`]).
pub fn measure(
    names: &ServiceNames,
    period_ns: u64,
    measured_core: usize,
    duration_ns: u64,
    plans: bool,
) -> Result<ServoRun, ProbeError> {
    let warnings = pin_away_from(measured_core);
    let node = crate::ipc::node()?;
    let mut feeder = if plans {
        Some(PlanFeeder::open(&node, names)?)
    } else {
        None
    };
    let state_service = ARM_STATE_QOS
        .apply(
            node.service_builder(names.arm_state())
                .publish_subscribe::<ArmStateV1>(),
        )
        .open_or_create()
        .map_err(ProbeError::ipc(format!("opening {}", names.arm_state())))?;
    let state = state_service
        .subscriber_builder()
        .buffer_size(ARM_STATE_QOS.subscriber_max_buffer_size)
        .create()
        .map_err(ProbeError::ipc("subscribing to arm/state"))?;
    let status_service = ARM_STATUS_QOS
        .apply(
            node.service_builder(names.arm_status())
                .publish_subscribe::<ArmStatusV2>(),
        )
        .open_or_create()
        .map_err(ProbeError::ipc(format!("opening {}", names.arm_status())))?;
    let status = ARM_STATUS_QOS
        .apply_subscriber(status_service.subscriber_builder())
        .create()
        .map_err(ProbeError::ipc("subscribing to arm/status"))?;
    tracing::info!(
        "ready: reading {} and {} for {:.2} s",
        names.arm_state(),
        names.arm_status(),
        duration_ns as f64 / 1e9
    );

    let expected = usize::try_from(duration_ns / period_ns.max(1)).unwrap_or(1 << 20);
    let mut run = ServoRun {
        lateness_ns: Vec::with_capacity(expected + 1024),
        cycle_ns: Vec::with_capacity(expected + 1024),
        invalid_samples: 0,
        tracker: StateTracker::new(period_ns),
        status: None,
        elapsed_ns: 0,
        warnings,
        plans: None,
    };
    let mut newest_state: Option<ArmStateV1> = None;
    let mut first_status: Option<ArmStatusV2> = None;
    let mut last_status: Option<ArmStatusV2> = None;
    let drain_status = |first: &mut Option<ArmStatusV2>,
                        last: &mut Option<ArmStatusV2>|
     -> Result<(), ProbeError> {
        while let Some(s) = status
            .receive()
            .map_err(ProbeError::ipc("receiving arm/status"))?
        {
            let s = *s.payload();
            first.get_or_insert(s);
            *last = Some(s);
        }
        Ok(())
    };

    let waited_from_ns = monotonic_ns();
    let mut start_ns: Option<u64> = None;
    let mut last_sample_ns = waited_from_ns;
    while !signals::stop_requested() {
        let now_ns = monotonic_ns();
        let mut got = false;
        while let Some(sample) = state
            .receive()
            .map_err(ProbeError::ipc("receiving arm/state"))?
        {
            let s = sample.payload();
            got = true;
            if s.validate().is_err() {
                run.invalid_samples += 1;
            }
            run.tracker
                .observe(s.seq, s.stamp_ns, s.wake_lateness_ns, s.cycle_duration_ns);
            run.lateness_ns.push(s.wake_lateness_ns);
            run.cycle_ns.push(s.cycle_duration_ns);
            newest_state = Some(*s);
        }
        drain_status(&mut first_status, &mut last_status)?;
        if let Some(f) = feeder.as_mut() {
            f.tick(now_ns, newest_state.as_ref(), last_status.as_ref())?;
        }
        if got {
            last_sample_ns = now_ns;
            start_ns.get_or_insert(now_ns);
        }
        match start_ns {
            None if now_ns.saturating_sub(waited_from_ns) > FIRST_SAMPLE_TIMEOUT_NS => {
                return Err(ProbeError::NoServoSamples {
                    service: names.arm_state().to_string(),
                    namespace: names.namespace().to_owned(),
                    waited_s: FIRST_SAMPLE_TIMEOUT_NS as f64 / 1e9,
                });
            }
            Some(_) if now_ns.saturating_sub(last_sample_ns) > SILENCE_TIMEOUT_NS => {
                return Err(ProbeError::ServoSilent {
                    service: names.arm_state().to_string(),
                    samples: run.tracker.samples,
                    silent_s: SILENCE_TIMEOUT_NS as f64 / 1e9,
                });
            }
            Some(t0) if now_ns.saturating_sub(t0) >= duration_ns => break,
            _ => {}
        }
        std::thread::sleep(POLL_PERIOD);
    }
    drain_status(&mut first_status, &mut last_status)?;
    if let Some(f) = feeder {
        run.plans = Some(f.finish(monotonic_ns())?);
    }
    run.elapsed_ns = start_ns.map_or(0, |t0| monotonic_ns().saturating_sub(t0));
    if let (Some(first), Some(last)) = (first_status, last_status) {
        run.status = Some(StatusCounters::between(&first, &last));
    } else {
        run.warnings.push(format!(
            "servo: nothing on {}; the servo loop's own overrun counter is not reported",
            names.arm_status()
        ));
    }
    Ok(run)
}
