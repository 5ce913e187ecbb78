//! The state machine on a fake clock.

use super::*;

const MS: u64 = 1_000_000;
const S: u64 = 1_000 * MS;

fn spec(name: &str, role: Role) -> ProcSpec {
    ProcSpec {
        name: name.to_owned(),
        ready_timeout_ns: 10 * S,
        role,
    }
}

/// cell, loop, camera, detector, planner.
fn set(with_task: bool) -> Vec<ProcSpec> {
    let mut v = vec![
        spec("virtual_cell", Role::Service),
        spec("servo_loop", Role::Service),
        spec("camera_ingest", Role::Service),
        spec("block_detector", Role::Service),
    ];
    if with_task {
        v.push(spec("task_planner", Role::Task));
    }
    v
}

fn policy() -> Policy {
    Policy {
        max_restarts: 3,
        backoff_ns: vec![200 * MS, 500 * MS, S],
        grace_ns: 3 * S,
        heartbeat: None,
    }
}

/// Drives a core on a fake clock, acting like a well-behaved shell.
struct Harness {
    core: Core,
    now_ns: u64,
}

impl Harness {
    fn new(with_task: bool) -> Self {
        Self {
            core: Core::new(set(with_task), policy()),
            now_ns: 0,
        }
    }
    fn step(&mut self, events: &[Event]) -> Vec<Action> {
        self.core.step(self.now_ns, events)
    }
    fn at(&mut self, t_ns: u64, events: &[Event]) -> Vec<Action> {
        self.now_ns = t_ns;
        self.step(events)
    }
    /// Launches the whole set, each ready 1 ms after its spawn.
    fn launch_all(&mut self) {
        let n = self.core.records().len();
        let mut a = self.step(&[]);
        for i in 0..n {
            assert_eq!(
                a,
                vec![Action::Spawn {
                    proc: i,
                    restart: 0
                }],
                "launch {i}"
            );
            self.now_ns += MS;
            a = self.step(&[Event::Ready { proc: i }]);
        }
        assert_eq!(a, vec![Action::AllReady]);
    }
}

fn spawns(actions: &[Action]) -> Vec<usize> {
    actions
        .iter()
        .filter_map(|a| match a {
            Action::Spawn { proc, .. } => Some(*proc),
            _ => None,
        })
        .collect()
}

#[test]
fn launch_waits_for_each_ready_in_order() {
    let mut h = Harness::new(true);
    assert_eq!(
        h.step(&[]),
        vec![Action::Spawn {
            proc: 0,
            restart: 0
        }]
    );
    // Nothing more until the cell is ready, however long it takes (within its timeout).
    for t in 1..50 {
        assert!(h.at(t * 100 * MS, &[]).is_empty());
    }
    assert_eq!(
        h.at(5 * S + 1, &[Event::Ready { proc: 0 }]),
        vec![Action::Spawn {
            proc: 1,
            restart: 0
        }]
    );
    // A ready line of a later process does not skip the order.
    assert!(h.at(6 * S, &[]).is_empty());
    assert_eq!(
        h.at(6 * S, &[Event::Ready { proc: 1 }]),
        vec![Action::Spawn {
            proc: 2,
            restart: 0
        }]
    );
    assert_eq!(
        h.at(7 * S, &[Event::Ready { proc: 2 }]),
        vec![Action::Spawn {
            proc: 3,
            restart: 0
        }]
    );
    assert_eq!(
        h.at(8 * S, &[Event::Ready { proc: 3 }]),
        vec![Action::Spawn {
            proc: 4,
            restart: 0
        }]
    );
    assert_eq!(
        h.at(9 * S, &[Event::Ready { proc: 4 }]),
        vec![Action::AllReady]
    );
    let r = h.core.records();
    assert_eq!(r[0].attempts[0].ready_ns, Some(5 * S + 1));
    assert!(r.iter().all(|p| p.restarts == 0 && p.attempts.len() == 1));
}

#[test]
fn planner_exit_code_is_the_result_and_stop_goes_in_reverse_order() {
    for (code, want, reason) in [
        (0, 0u8, EndReason::TaskDone),
        (3, 3, EndReason::TaskFailed),
        (1, 1, EndReason::BadInput { proc: 4 }),
    ] {
        let mut h = Harness::new(true);
        h.launch_all();
        h.now_ns += S;
        let a = h.step(&[Event::Exited {
            proc: 4,
            exit: Exit::Code(code),
        }]);
        assert_eq!(
            a,
            vec![
                Action::Stopping(reason.clone()),
                Action::Signal {
                    proc: 3,
                    signal: StopSignal::Interrupt
                }
            ]
        );
        // Each process exits on the stop request: the next one is asked only then.
        for i in (0..4).rev() {
            h.now_ns += 10 * MS;
            let a = h.step(&[Event::Exited {
                proc: i,
                exit: Exit::Code(0),
            }]);
            if i > 0 {
                assert_eq!(
                    a,
                    vec![Action::Signal {
                        proc: i - 1,
                        signal: StopSignal::Interrupt
                    }]
                );
            } else {
                assert_eq!(a, vec![Action::Finish(Outcome { code: want, reason })]);
                break;
            }
        }
        assert!(h.core.finished());
        assert!(h.step(&[]).is_empty());
    }
}

#[test]
fn a_dead_service_is_restarted_alone_with_backoff_up_to_the_bound() {
    let mut h = Harness::new(true);
    h.launch_all();
    let t0 = h.now_ns;
    let backoffs = [200 * MS, 500 * MS, S];
    let mut t = t0;
    for (n, backoff) in backoffs.iter().enumerate() {
        let restart = n as u32 + 1;
        t += S;
        let a = h.at(
            t,
            &[Event::Exited {
                proc: 3,
                exit: Exit::Signal(9),
            }],
        );
        assert_eq!(
            a,
            vec![Action::RestartScheduled {
                proc: 3,
                exit: Exit::Signal(9),
                restart,
                delay_ns: *backoff
            }]
        );
        // Not before the back-off is over; nobody else is touched.
        assert!(h.at(t + backoff - 1, &[]).is_empty());
        assert_eq!(
            h.at(t + backoff, &[]),
            vec![Action::Spawn { proc: 3, restart }]
        );
        assert!(h.core.alive(4), "the planner keeps running");
        t += backoff + MS;
        assert!(h.at(t, &[Event::Ready { proc: 3 }]).is_empty());
    }
    // The fourth death is one too many: stop everything, result 2.
    t += S;
    let a = h.at(
        t,
        &[Event::Exited {
            proc: 3,
            exit: Exit::Code(2),
        }],
    );
    let reason = EndReason::RestartsExhausted {
        proc: 3,
        exit: Exit::Code(2),
    };
    assert_eq!(
        a,
        vec![
            Action::Stopping(reason.clone()),
            Action::Signal {
                proc: 4,
                signal: StopSignal::Interrupt
            }
        ]
    );
    let r = h.core.records();
    assert_eq!(r[3].restarts, 3);
    assert_eq!(r[3].attempts.len(), 4);
    assert_eq!(r[3].attempts[0].exit, Some(Exit::Signal(9)));
    // The stop skips the dead detector.
    let a = h.at(
        t + MS,
        &[Event::Exited {
            proc: 4,
            exit: Exit::Code(0),
        }],
    );
    assert_eq!(
        a,
        vec![Action::Signal {
            proc: 2,
            signal: StopSignal::Interrupt
        }]
    );
}

#[test]
fn a_killed_planner_is_restarted_and_its_later_result_counts() {
    let mut h = Harness::new(true);
    h.launch_all();
    let t = h.now_ns + S;
    let a = h.at(
        t,
        &[Event::Exited {
            proc: 4,
            exit: Exit::Signal(9),
        }],
    );
    assert!(matches!(
        a.as_slice(),
        [Action::RestartScheduled {
            proc: 4,
            restart: 1,
            ..
        }]
    ));
    assert_eq!(spawns(&h.at(t + 200 * MS, &[])), vec![4]);
    assert!(h.at(t + 300 * MS, &[Event::Ready { proc: 4 }]).is_empty());
    let a = h.at(
        t + 10 * S,
        &[Event::Exited {
            proc: 4,
            exit: Exit::Code(0),
        }],
    );
    assert_eq!(a[0], Action::Stopping(EndReason::TaskDone));
}

#[test]
fn a_service_dying_during_launch_delays_the_next_launch() {
    let mut h = Harness::new(false);
    h.step(&[]);
    h.at(MS, &[Event::Ready { proc: 0 }]);
    // servo_loop dies before ready: restart it; camera_ingest is not launched meanwhile.
    let a = h.at(
        2 * MS,
        &[Event::Exited {
            proc: 1,
            exit: Exit::Code(2),
        }],
    );
    assert!(matches!(a.as_slice(), [Action::RestartScheduled { .. }]));
    assert_eq!(spawns(&h.at(202 * MS, &[])), vec![1]);
    assert!(h.at(300 * MS, &[]).is_empty());
    assert_eq!(
        spawns(&h.at(301 * MS, &[Event::Ready { proc: 1 }])),
        vec![2]
    );
}

#[test]
fn stop_escalates_interrupt_terminate_kill_after_each_grace() {
    let mut h = Harness::new(false);
    h.launch_all();
    let t = h.now_ns;
    let a = h.at(t, &[Event::StopRequested { signal: 15 }]);
    assert_eq!(
        a,
        vec![
            Action::Stopping(EndReason::Interrupted { signal: 15 }),
            Action::Signal {
                proc: 3,
                signal: StopSignal::Interrupt
            }
        ]
    );
    assert!(h.at(t + 3 * S - 1, &[]).is_empty());
    assert_eq!(
        h.at(t + 3 * S, &[]),
        vec![Action::Signal {
            proc: 3,
            signal: StopSignal::Terminate
        }]
    );
    assert!(h.at(t + 6 * S - 1, &[]).is_empty());
    assert_eq!(
        h.at(t + 6 * S, &[]),
        vec![Action::Signal {
            proc: 3,
            signal: StopSignal::Kill
        }]
    );
    // Reaped after the kill: the next one gets its stop request.
    assert_eq!(
        h.at(
            t + 6 * S + MS,
            &[Event::Exited {
                proc: 3,
                exit: Exit::Signal(9)
            }]
        ),
        vec![Action::Signal {
            proc: 2,
            signal: StopSignal::Interrupt
        }]
    );
    // A process that even survives SIGKILL for a grace period is given up on.
    let t = t + 6 * S + MS;
    h.at(t + 3 * S, &[]);
    h.at(t + 6 * S, &[]);
    let a = h.at(t + 9 * S, &[]);
    assert_eq!(
        a,
        vec![
            Action::GaveUp { proc: 2 },
            Action::Signal {
                proc: 1,
                signal: StopSignal::Interrupt
            }
        ]
    );
    // No planner: an interrupted run is a normal end.
    h.at(
        t + 9 * S + MS,
        &[Event::Exited {
            proc: 1,
            exit: Exit::Code(0),
        }],
    );
    let a = h.at(
        t + 9 * S + 2 * MS,
        &[Event::Exited {
            proc: 0,
            exit: Exit::Code(0),
        }],
    );
    assert_eq!(
        a,
        vec![Action::Finish(Outcome {
            code: 0,
            reason: EndReason::Interrupted { signal: 15 }
        })]
    );
}

#[test]
fn a_second_stop_request_escalates_without_waiting() {
    let mut h = Harness::new(true);
    h.launch_all();
    let t = h.now_ns;
    h.at(t, &[Event::StopRequested { signal: 2 }]);
    assert_eq!(
        h.at(t + MS, &[Event::StopRequested { signal: 2 }]),
        vec![Action::Signal {
            proc: 4,
            signal: StopSignal::Terminate
        }]
    );
    assert_eq!(
        h.at(t + 2 * MS, &[]),
        vec![Action::Signal {
            proc: 4,
            signal: StopSignal::Kill
        }]
    );
}

#[test]
fn interrupting_a_task_gives_128_plus_the_signal() {
    let mut h = Harness::new(true);
    h.launch_all();
    h.step(&[Event::StopRequested { signal: 2 }]);
    for i in (0..5).rev() {
        let a = h.step(&[Event::Exited {
            proc: i,
            exit: Exit::Code(0),
        }]);
        if i == 0 {
            assert_eq!(
                a,
                vec![Action::Finish(Outcome {
                    code: 130,
                    reason: EndReason::Interrupted { signal: 2 }
                })]
            );
        }
    }
}

#[test]
fn readiness_timeout_stops_what_runs_and_names_the_process() {
    let mut h = Harness::new(true);
    h.step(&[]);
    h.at(MS, &[Event::Ready { proc: 0 }]);
    // servo_loop spawned at 1 ms, timeout 10 s.
    assert!(h.at(10 * S + MS, &[]).is_empty());
    let a = h.at(10 * S + MS + 1, &[]);
    assert_eq!(
        a,
        vec![
            Action::Stopping(EndReason::NotReady { proc: 1 }),
            Action::Signal {
                proc: 1,
                signal: StopSignal::Interrupt
            }
        ]
    );
    h.at(
        10 * S + 2 * MS,
        &[Event::Exited {
            proc: 1,
            exit: Exit::Code(0),
        }],
    );
    let a = h.at(
        10 * S + 3 * MS,
        &[Event::Exited {
            proc: 0,
            exit: Exit::Code(0),
        }],
    );
    assert_eq!(
        a,
        vec![Action::Finish(Outcome {
            code: 2,
            reason: EndReason::NotReady { proc: 1 }
        })]
    );
    // Nothing after the failed one was ever started.
    assert!(h.core.records()[2].attempts.is_empty());
}

#[test]
fn stop_during_backoff_does_not_restart() {
    let mut h = Harness::new(false);
    h.launch_all();
    let t = h.now_ns;
    h.at(
        t,
        &[Event::Exited {
            proc: 2,
            exit: Exit::Signal(9),
        }],
    );
    let a = h.at(t + MS, &[Event::StopRequested { signal: 2 }]);
    assert_eq!(
        a,
        vec![
            Action::Stopping(EndReason::Interrupted { signal: 2 }),
            Action::Signal {
                proc: 3,
                signal: StopSignal::Interrupt
            }
        ]
    );
    let a = h.at(
        t + S,
        &[Event::Exited {
            proc: 3,
            exit: Exit::Code(0),
        }],
    );
    assert_eq!(
        a,
        vec![Action::Signal {
            proc: 1,
            signal: StopSignal::Interrupt
        }]
    );
    assert_eq!(h.core.records()[2].attempts.len(), 1);
}

#[test]
fn spawn_failure_and_bad_input_end_the_run() {
    let mut h = Harness::new(true);
    h.step(&[]);
    let a = h.at(
        MS,
        &[Event::SpawnFailed {
            proc: 0,
            reason: "no such file".into(),
        }],
    );
    assert_eq!(
        a,
        vec![
            Action::Stopping(EndReason::SpawnFailed {
                proc: 0,
                reason: "no such file".into()
            }),
            Action::Finish(Outcome {
                code: 2,
                reason: EndReason::SpawnFailed {
                    proc: 0,
                    reason: "no such file".into()
                }
            })
        ]
    );

    let mut h = Harness::new(true);
    h.launch_all();
    let a = h.step(&[Event::Exited {
        proc: 1,
        exit: Exit::Code(1),
    }]);
    assert_eq!(a[0], Action::Stopping(EndReason::BadInput { proc: 1 }));
}

#[test]
fn backoff_table_repeats_its_last_entry() {
    let p = Policy::default();
    assert_eq!(p.backoff_for(1), 200 * MS);
    assert_eq!(p.backoff_for(2), 500 * MS);
    assert_eq!(p.backoff_for(4), 2 * S);
    assert_eq!(p.backoff_for(9), 4 * S);
}

fn watched() -> Harness {
    let mut h = Harness::new(false);
    h.core = Core::new(
        set(false),
        Policy {
            heartbeat: Some(HeartbeatPolicy {
                timeout_ns: 2 * S,
                grace_ns: 5 * S,
            }),
            ..policy()
        },
    );
    h.launch_all();
    h
}

fn beats(n: usize) -> Vec<Event> {
    (0..n).map(|proc| Event::Beat { proc }).collect()
}

#[test]
fn a_beating_set_is_left_alone_and_silence_within_the_grace_is_allowed() {
    let mut h = watched();
    let ready_ns = h.now_ns;
    // No beat yet: silent within the grace (5 s after each ready, the first 3 ms earlier).
    assert!(h.at(ready_ns + 4 * S, &[]).is_empty());
    // Beats every 100 ms for a minute: nothing happens.
    let mut t = ready_ns + 4 * S;
    while t < ready_ns + 65 * S {
        assert!(h.at(t, &beats(4)).is_empty(), "at {t}");
        t += 100 * MS;
    }
}

#[test]
fn a_child_silent_past_the_timeout_is_killed_once_and_restarted() {
    let mut h = watched();
    let t0 = h.now_ns + 6 * S;
    h.at(t0, &beats(4));
    // Process 1 stops beating; the others go on. 2 s of silence is still allowed...
    let others: Vec<Event> = [0, 2, 3].map(|proc| Event::Beat { proc }).to_vec();
    assert!(h.at(t0 + 2 * S, &others).is_empty());
    // ...a moment more is not.
    let a = h.at(t0 + 2 * S + MS, &others);
    assert_eq!(
        a,
        vec![Action::KillHung {
            proc: 1,
            silent_ns: 2 * S + MS
        }]
    );
    // Killed once: no second kill while it dies.
    assert!(h.at(t0 + 3 * S, &others).is_empty());
    assert!(h.core.alive(1));
    // Its exit (SIGKILL) is restarted like a crash, after the back-off.
    let a = h.at(
        t0 + 3 * S + MS,
        &[Event::Exited {
            proc: 1,
            exit: Exit::Signal(libc::SIGKILL),
        }],
    );
    assert!(matches!(
        a.as_slice(),
        [Action::RestartScheduled {
            proc: 1,
            restart: 1,
            ..
        }]
    ));
    let a = h.at(t0 + 3 * S + 201 * MS, &[]);
    assert_eq!(spawns(&a), vec![1]);
    // The new instance has its own grace: silent until ready, then 5 s.
    let ready = t0 + 4 * S;
    h.at(ready, &[Event::Ready { proc: 1 }]);
    assert!(
        h.at(ready + 5 * S, &[])
            .iter()
            .all(|a| !matches!(a, Action::KillHung { proc: 1, .. }))
    );
}

#[test]
fn a_child_that_never_beats_is_hung_after_the_grace_and_the_watch_can_be_off() {
    let mut h = watched();
    let ready_ns = h.now_ns;
    let a = h.at(ready_ns + 5 * S + MS, &[]);
    let hung: Vec<usize> = a
        .iter()
        .filter_map(|a| match a {
            Action::KillHung { proc, .. } => Some(*proc),
            _ => None,
        })
        .collect();
    // Each process became ready 1 ms after the one before: the first ones are past the grace.
    assert!(hung.contains(&0), "{a:?}");
    let mut off = Harness::new(false);
    off.launch_all();
    assert!(off.at(off.now_ns + 600 * S, &[]).is_empty());
}

#[test]
fn an_optional_process_that_fails_for_good_stays_down_and_the_run_goes_on() {
    let specs = vec![
        spec("servo_loop", Role::Service),
        spec("operator_panel", Role::Optional),
        spec("task_planner", Role::Task),
    ];
    let mut core = Core::new(specs, policy());
    assert_eq!(
        core.step(0, &[]),
        [Action::Spawn {
            proc: 0,
            restart: 0
        }]
    );
    assert_eq!(
        core.step(MS, &[Event::Ready { proc: 0 }]),
        [Action::Spawn {
            proc: 1,
            restart: 0
        }]
    );
    // The panel cannot bind its address (exit 2): restarted, like a service.
    let a = core.step(
        2 * MS,
        &[Event::Exited {
            proc: 1,
            exit: Exit::Code(2),
        }],
    );
    assert!(
        matches!(a[0], Action::RestartScheduled { proc: 1, .. }),
        "{a:?}"
    );
    // Then a bad input (exit 1): left down, and the planner starts anyway.
    let a = core.step(S, &[]);
    assert!(
        matches!(
            a[0],
            Action::Spawn {
                proc: 1,
                restart: 1
            }
        ),
        "{a:?}"
    );
    let a = core.step(
        S + MS,
        &[Event::Exited {
            proc: 1,
            exit: Exit::Code(1),
        }],
    );
    assert_eq!(
        a,
        [
            Action::LeftDown {
                proc: 1,
                exit: Exit::Code(1)
            },
            Action::Spawn {
                proc: 2,
                restart: 0
            }
        ]
    );
    assert_eq!(
        core.step(S + 2 * MS, &[Event::Ready { proc: 2 }]),
        [Action::AllReady]
    );
    assert!(!core.alive(1));
    // The task's end ends the run as before.
    let a = core.step(
        2 * S,
        &[Event::Exited {
            proc: 2,
            exit: Exit::Code(0),
        }],
    );
    assert_eq!(a[0], Action::Stopping(EndReason::TaskDone));
}
