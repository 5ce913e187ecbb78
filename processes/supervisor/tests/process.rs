//! Process tests: the real supervisor binary over fake children (shell scripts named like the real
//! processes in a temp `--bin-dir`), so launch order, restarts, escalation, readiness timeouts
//! and signals are tested on real processes, signals and pipes.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic: that is how a test fails

use std::io::Read;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use shared_types::services::ServiceNames;

const NAMES: [&str; 5] = [
    "virtual_cell",
    "servo_loop",
    "camera_ingest",
    "block_detector",
    "task_planner",
];

fn config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/cell.toml")
}

/// The start of every fake: notes its pid, start and arguments, and stops cleanly on INT/TERM.
const PRELUDE: &str = r#"#!/bin/sh
S="$FAKE_STATE"
N="$(basename "$0")"
echo $$ >> "$S/$N.pids"
RUN=$(wc -l < "$S/$N.pids")
echo "$N start $(date +%s%N)" >> "$S/order"
echo "$*" > "$S/$N.args"
trap 'echo "$N stop $(date +%s%N)" >> "$S/order"; echo "2026 INFO fake: stopped"; exit 0' INT TERM
ready() { sleep 0.2; echo "$N ready $(date +%s%N)" >> "$S/order"; echo "2026-12-14T18:00:00Z  INFO $N::shell: ready: fake $N" >&2; }
serve() { while :; do sleep 0.05; done; }
"#;

/// Ready, then runs until stopped.
const SERVE: &str = "ready\nserve\n";

/// The fake lab calibration (`rexarm calibrate lab ... --out FILE`): notes its arguments and the
/// order, writes FILE, exits.
const LAB: &str = r#"#!/bin/sh
S="$FAKE_STATE"
echo "$*" > "$S/rexarm.args"
echo "rexarm start $(date +%s%N)" >> "$S/order"
LAB_FAILS
while [ $# -gt 0 ]; do [ "$1" = "--out" ] && echo "version = 1" > "$2"; shift; done
echo "wrote the calibration"
echo "rexarm done $(date +%s%N)" >> "$S/order"
"#;

struct Fixture {
    dir: tempfile::TempDir,
    ns: String,
    /// The supervisor's working directory (default: the test's).
    cwd: Option<PathBuf>,
}

impl Fixture {
    /// Fakes for every process: `bodies` overrides the default (`SERVE`) per name.
    fn new(tag: &str, bodies: &[(&str, &str)]) -> Self {
        let dir = tempfile::tempdir().unwrap();
        for d in ["bin", "state", "run"] {
            std::fs::create_dir(dir.path().join(d)).unwrap();
        }
        for name in NAMES {
            let body = bodies
                .iter()
                .find(|(n, _)| *n == name)
                .map_or(SERVE, |(_, b)| *b);
            let p = dir.path().join("bin").join(name);
            std::fs::write(&p, format!("{PRELUDE}{body}")).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        let p = dir.path().join("bin").join("rexarm");
        std::fs::write(&p, LAB.replace("LAB_FAILS", "")).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
        let ns = ServiceNames::isolated(tag).unwrap().namespace().to_owned();
        Self { dir, ns, cwd: None }
    }

    fn state(&self) -> PathBuf {
        self.dir.path().join("state")
    }
    fn run_dir(&self) -> PathBuf {
        self.dir.path().join("run")
    }

    fn start(&self, extra: &[&str]) -> Sup {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_supervisor"));
        cmd.arg("--bin-dir")
            .arg(self.dir.path().join("bin"))
            .arg("--config")
            .arg(config())
            .arg("--run-dir")
            .arg(self.run_dir())
            .arg("--namespace")
            .arg(&self.ns)
            .args(extra)
            .env("FAKE_STATE", self.state())
            .env_remove("RUST_LOG")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        // The shell-script fakes cannot beat: the watch is off unless a test turns it on.
        if !extra.contains(&"--heartbeat-timeout-ms") {
            cmd.args(["--heartbeat-timeout-ms", "0"]);
        }
        if let Some(dir) = &self.cwd {
            cmd.current_dir(dir);
        }
        cmd.env(BEATER_NS, &self.ns)
            .env(BEATER, std::env::current_exe().unwrap());
        let mut child = cmd.spawn().unwrap();
        let text = Arc::new(Mutex::new(String::new()));
        for mut s in [
            Box::new(child.stdout.take().unwrap()) as Box<dyn Read + Send>,
            Box::new(child.stderr.take().unwrap()),
        ] {
            let text = text.clone();
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                while let Ok(n) = s.read(&mut buf) {
                    if n == 0 {
                        break;
                    }
                    text.lock()
                        .unwrap()
                        .push_str(&String::from_utf8_lossy(&buf[..n]));
                }
            });
        }
        Sup { child, text }
    }

    /// Every pid a fake of `name` had.
    fn pids(&self, name: &str) -> Vec<i32> {
        std::fs::read_to_string(self.state().join(format!("{name}.pids")))
            .unwrap_or_default()
            .lines()
            .map(|l| l.trim().parse().unwrap())
            .collect()
    }

    /// The `order` file: (name, event) in order.
    fn order(&self) -> Vec<(String, String)> {
        std::fs::read_to_string(self.state().join("order"))
            .unwrap_or_default()
            .lines()
            .map(|l| {
                let mut w = l.split_whitespace();
                (w.next().unwrap().to_owned(), w.next().unwrap().to_owned())
            })
            .collect()
    }

    fn report(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(self.run_dir().join("supervisor.json")).unwrap();
        serde_json::from_str(&text).unwrap()
    }

    fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.run_dir().join("logs").join(format!("{name}.log")))
            .unwrap_or_default()
    }

    fn all_pids(&self) -> Vec<i32> {
        NAMES.iter().flat_map(|n| self.pids(n)).collect()
    }
}

struct Sup {
    child: Child,
    text: Arc<Mutex<String>>,
}

impl Sup {
    fn text(&self) -> String {
        self.text.lock().unwrap().clone()
    }
    fn wait_for(&self, needle: &str, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while !self.text().contains(needle) {
            assert!(
                Instant::now() < deadline,
                "no `{needle}` in time; output:\n{}",
                self.text()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    fn signal(&self, sig: i32) {
        // SAFETY: plain syscall on our own child.
        unsafe {
            libc::kill(self.child.id() as i32, sig);
        }
    }
    /// Waits for the exit; returns the code.
    fn wait(&mut self, timeout: Duration) -> Option<i32> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                // Let the readers drain.
                std::thread::sleep(Duration::from_millis(50));
                return s.code();
            }
            assert!(
                Instant::now() < deadline,
                "the supervisor did not exit; output:\n{}",
                self.text()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Sup {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Whether `pid` is a live process (a zombie counts as gone).
fn alive(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => {
            let state = s.rsplit(')').next().unwrap_or("").trim_start();
            !state.starts_with('Z')
        }
        Err(_) => false,
    }
}

fn assert_all_gone(f: &Fixture) {
    let deadline = Instant::now() + Duration::from_secs(3);
    loop {
        let left: Vec<i32> = f.all_pids().into_iter().filter(|p| alive(*p)).collect();
        if left.is_empty() {
            return;
        }
        assert!(Instant::now() < deadline, "still alive: {left:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

const SECS: Duration = Duration::from_secs(20);

#[test]
fn launches_in_order_echoes_the_planner_stops_in_reverse_and_exits_with_its_result() {
    let planner = "ready\necho \"progress: block 1 of 8 (red) picked, 1.2 s\"\nexit 3\n";
    let f = Fixture::new("sup-order", &[("task_planner", planner)]);
    let mut sup = f.start(&[
        "--scene-seed",
        "5",
        "--hidden-arm",
        "--task",
        "pick-stack",
        "--colors",
        "red,green,blue",
    ]);
    assert_eq!(sup.wait(SECS), Some(3), "{}", sup.text());
    let out = sup.text();
    assert!(
        out.contains("[task_planner] progress: block 1 of 8 (red) picked, 1.2 s"),
        "{out}"
    );
    let order = f.order();
    let ev = |n: &str, e: &str| (n.to_owned(), e.to_owned());
    // The lab's calibrations of the virtual camera and arm run to their ends before anything
    // starts.
    let mut want = vec![
        ev("rexarm", "start"),
        ev("rexarm", "done"),
        ev("rexarm", "start"),
        ev("rexarm", "done"),
    ];
    for n in NAMES {
        want.push(ev(n, "start"));
        want.push(ev(n, "ready"));
    }
    for n in NAMES[..4].iter().rev() {
        want.push(ev(n, "stop"));
    }
    assert_eq!(order, want);
    // The arguments of the virtual set.
    let args = |n: &str| std::fs::read_to_string(f.state().join(format!("{n}.args"))).unwrap();
    let run = f.run_dir();
    let c = config().display().to_string();
    let ns = &f.ns;
    assert_eq!(
        args("virtual_cell").trim(),
        format!(
            "--config {c} --namespace {ns} --run-dir {}/sim --seed 1 --scene-seed 5 --hidden-arm",
            run.display()
        )
    );
    let cal = format!("{}/sim/calibration.toml", run.display());
    let arm = format!("{}/sim/arm_calibration.toml", run.display());
    // The fake rexarm keeps its last call's arguments: the arm's, after the camera's.
    assert_eq!(
        args("rexarm").trim(),
        format!("--config {c} calibrate arm --seed 1 --out {arm}")
    );
    assert!(Path::new(&cal).is_file() && Path::new(&arm).is_file());
    assert!(f.log("prelude").contains("wrote the calibration"));
    assert_eq!(
        args("servo_loop").trim(),
        format!(
            "--config {c} --namespace {ns} --ports {}/sim/ports.toml --arm-calib {arm}",
            run.display()
        )
    );
    assert!(args("camera_ingest").contains("--source virtual"));
    assert!(
        args("block_detector")
            .trim()
            .ends_with(&format!("--calib {cal} --arm-calib {arm}")),
        "{}",
        args("block_detector")
    );
    assert!(
        args("task_planner").trim().ends_with(&format!(
            "--task pick-stack --summary {}/summary.json --colors red,green,blue --arm-calib {arm}",
            run.display()
        )),
        "{}",
        args("task_planner")
    );
    // Logs and the report.
    for n in NAMES {
        let log = f.log(n);
        assert!(log.contains("==== supervisor: start 0"), "{n}: {log}");
        assert!(log.contains(&format!("ready: fake {n}")), "{n}: {log}");
        assert!(log.contains("ended with exit status"), "{n}: {log}");
    }
    let r = f.report();
    assert_eq!(r["exit_code"], 3);
    assert_eq!(r["reason"], "task failed");
    let procs = r["processes"].as_array().unwrap();
    assert_eq!(procs.len(), 5);
    assert_eq!(procs[4]["runs"][0]["exit_code"], 3);
    for p in &procs[..4] {
        assert_eq!(p["restarts"], 0);
        assert_eq!(p["runs"][0]["exit_code"], 0, "{p}");
        assert!(p["runs"][0]["ready_s"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(r["iceoryx2"]["files_left"].as_array().unwrap().len(), 0);
    assert_all_gone(&f);
}

#[test]
fn a_killed_detector_and_planner_are_restarted_and_the_task_finishes() {
    // The detector SIGKILLs itself once after ready; the planner too, and on its second start it
    // waits for the detector's second start and finishes.
    let detector = "ready\nif [ \"$RUN\" = 1 ]; then sleep 0.3; kill -KILL $$; fi\nserve\n";
    let planner = r#"ready
if [ "$RUN" = 1 ]; then sleep 0.2; kill -KILL $$; fi
while [ "$(wc -l < "$S/block_detector.pids")" -lt 2 ]; do sleep 0.05; done
echo "progress: tower finished"
exit 0
"#;
    let f = Fixture::new(
        "sup-restart",
        &[("block_detector", detector), ("task_planner", planner)],
    );
    let mut sup = f.start(&[]);
    assert_eq!(sup.wait(SECS), Some(0), "{}", sup.text());
    assert!(
        sup.text()
            .contains("[task_planner] progress: tower finished")
    );
    assert!(sup.text().contains("restart 1"), "{}", sup.text());
    assert_eq!(f.pids("block_detector").len(), 2);
    assert_eq!(f.pids("task_planner").len(), 2);
    // Only those were restarted.
    for n in &NAMES[..3] {
        assert_eq!(f.pids(n).len(), 1, "{n}");
    }
    let log = f.log("block_detector");
    assert!(log.contains("==== supervisor: start 0"), "{log}");
    assert!(log.contains("ended with signal 9"), "{log}");
    assert!(log.contains("==== supervisor: restart 1"), "{log}");
    assert_eq!(
        log.matches("ready: fake block_detector").count(),
        2,
        "{log}"
    );
    let r = f.report();
    assert_eq!(r["exit_code"], 0);
    let procs = r["processes"].as_array().unwrap();
    assert_eq!(procs[3]["restarts"], 1);
    assert_eq!(procs[3]["runs"][0]["signal"], 9);
    assert_eq!(procs[4]["restarts"], 1);
    assert_eq!(procs[4]["runs"][1]["exit_code"], 0);
    // The back-off: the restart came at least 0.2 s after the death.
    let died = procs[3]["runs"][0]["ended_s"].as_f64().unwrap();
    let again = procs[3]["runs"][1]["started_s"].as_f64().unwrap();
    assert!(again - died >= 0.2, "{died} -> {again}");
    assert_all_gone(&f);
}

#[test]
fn restarts_are_bounded() {
    let camera = "ready\nsleep 0.1\nexit 2\n";
    let f = Fixture::new("sup-bound", &[("camera_ingest", camera)]);
    let mut sup = f.start(&["--max-restarts", "2", "--no-planner"]);
    assert_eq!(sup.wait(SECS), Some(2), "{}", sup.text());
    assert_eq!(f.pids("camera_ingest").len(), 3);
    let out = sup.text();
    assert!(
        out.contains("camera_ingest ended with exit status 2 and has no restart left"),
        "{out}"
    );
    let r = f.report();
    assert_eq!(r["processes"][2]["restarts"], 2);
    assert_all_gone(&f);
}

#[test]
fn sigterm_escalates_to_sigkill_for_a_child_that_ignores_it_and_leaves_no_process() {
    let stubborn = "trap '' INT TERM\nready\nserve\n";
    let f = Fixture::new("sup-escalate", &[("block_detector", stubborn)]);
    let mut sup = f.start(&["--no-planner", "--grace-ms", "300"]);
    sup.wait_for("ready: supervisor", SECS);
    let started = Instant::now();
    sup.signal(libc::SIGTERM);
    assert_eq!(sup.wait(SECS), Some(0), "{}", sup.text());
    // Two grace periods for the stubborn one, then the rest go at once.
    assert!(started.elapsed() >= Duration::from_millis(600));
    let out = sup.text();
    assert!(out.contains("stopping block_detector: Terminate"), "{out}");
    assert!(out.contains("stopping block_detector: Kill"), "{out}");
    let r = f.report();
    assert_eq!(r["processes"][3]["runs"][0]["signal"], 9);
    for i in [0, 1, 2] {
        assert_eq!(r["processes"][i]["runs"][0]["exit_code"], 0);
    }
    // Reverse order: the detector went first (killed, so it wrote no stop line).
    let stops: Vec<String> = f
        .order()
        .into_iter()
        .filter(|(_, e)| e == "stop")
        .map(|(n, _)| n)
        .collect();
    assert_eq!(stops, ["camera_ingest", "servo_loop", "virtual_cell"]);
    assert_all_gone(&f);
}

#[test]
fn readiness_timeout_names_the_process_and_its_last_lines() {
    let silent = "echo \"servo_loop: waiting for ports.toml\" >&2\nserve\n";
    let f = Fixture::new("sup-timeout", &[("servo_loop", silent)]);
    let mut sup = f.start(&["--ready-timeout-ms", "800"]);
    assert_eq!(sup.wait(SECS), Some(2), "{}", sup.text());
    let out = sup.text();
    assert!(
        out.contains("servo_loop did not log `ready:` within 0.8 s"),
        "{out}"
    );
    assert!(out.contains("servo_loop: waiting for ports.toml"), "{out}");
    assert!(
        f.pids("camera_ingest").is_empty(),
        "nothing after it started"
    );
    assert_eq!(
        f.report()["reason"],
        "servo_loop did not log ready: in time"
    );
    assert_all_gone(&f);
}

#[test]
fn a_sigkilled_supervisor_takes_its_children_along() {
    let f = Fixture::new("sup-pdeath", &[]);
    let mut sup = f.start(&["--no-planner"]);
    sup.wait_for("ready: supervisor", SECS);
    assert_eq!(f.all_pids().len(), 4);
    assert!(f.all_pids().into_iter().all(alive));
    sup.signal(libc::SIGKILL);
    sup.wait(SECS);
    assert_all_gone(&f);
}

#[test]
fn sigint_stops_a_set_with_a_task_with_130() {
    let planner = "ready\nserve\n";
    let f = Fixture::new("sup-sigint", &[("task_planner", planner)]);
    let mut sup = f.start(&[]);
    sup.wait_for("ready: supervisor", SECS);
    sup.signal(libc::SIGINT);
    assert_eq!(sup.wait(SECS), Some(130), "{}", sup.text());
    let stops: Vec<String> = f
        .order()
        .into_iter()
        .filter(|(_, e)| e == "stop")
        .map(|(n, _)| n)
        .collect();
    let mut want: Vec<String> = NAMES.iter().map(|s| (*s).to_owned()).collect();
    want.reverse();
    assert_eq!(stops, want);
    assert_all_gone(&f);
}

#[test]
fn a_failed_lab_calibration_stops_the_run_before_anything_starts() {
    let f = Fixture::new("sup-lab", &[]);
    let failing = LAB.replace(
        "LAB_FAILS",
        "echo \"rexarm: c.toml: camera.fx_px = -1: must be finite and positive\" >&2; exit 1",
    );
    std::fs::write(f.dir.path().join("bin").join("rexarm"), failing).unwrap();
    let mut sup = f.start(&[]);
    assert_eq!(sup.wait(SECS), Some(1), "{}", sup.text());
    let out = sup.text();
    assert!(
        out.contains("the lab's calibration of the virtual camera")
            && out.contains("camera.fx_px = -1"),
        "{out}"
    );
    assert_eq!(f.order(), [("rexarm".to_owned(), "start".to_owned())]);
    // With a calibration file given, or --auto-calibrate (and no --hidden-arm), there is no lab
    // step.
    for extra in [
        ["--calib", "c.toml", "--arm-calib", "a.toml"].as_slice(),
        &["--auto-calibrate"],
    ] {
        let f = Fixture::new("sup-nolab", &[]);
        let mut sup = f.start(&[&["--no-planner"], extra].concat());
        sup.wait_for("ready: supervisor", SECS);
        sup.signal(libc::SIGTERM);
        sup.wait(SECS);
        assert!(f.order().iter().all(|(n, _)| n != "rexarm"), "{extra:?}");
        let detector = std::fs::read_to_string(f.state().join("block_detector.args")).unwrap();
        assert!(
            detector.trim().ends_with(extra.last().unwrap()),
            "{detector}"
        );
    }
}

#[test]
fn bad_input_of_a_child_is_not_restarted_and_missing_binaries_are_refused() {
    let bad = "echo \"config.toml: realtime.priority = 500: outside 1..=99\" >&2\nexit 1\n";
    let f = Fixture::new("sup-bad", &[("camera_ingest", bad)]);
    let mut sup = f.start(&["--no-planner"]);
    assert_eq!(sup.wait(SECS), Some(1), "{}", sup.text());
    assert_eq!(f.pids("camera_ingest").len(), 1);
    assert!(
        sup.text().contains("realtime.priority = 500"),
        "{}",
        sup.text()
    );
    assert_all_gone(&f);

    let f = Fixture::new("sup-missing", &[]);
    std::fs::remove_file(f.dir.path().join("bin/block_detector")).unwrap();
    let mut sup = f.start(&[]);
    assert_eq!(sup.wait(SECS), Some(1));
    assert!(sup.text().contains("bin/block_detector"), "{}", sup.text());
    assert!(f.all_pids().is_empty(), "nothing was started");

    // --real: no cell, and servo_loop without --ports.
    let f = Fixture::new("sup-real", &[("task_planner", "ready\nexit 0\n")]);
    let mut sup = f.start(&["--real"]);
    assert_eq!(sup.wait(SECS), Some(0), "{}", sup.text());
    assert!(f.pids("virtual_cell").is_empty());
    let a = std::fs::read_to_string(f.state().join("servo_loop.args")).unwrap();
    assert!(!a.contains("--ports"), "{a}");
}

/// The test binary, run by a fake as a child that beats (`helper_beats`).
const BEATER: &str = "SUPERVISOR_TEST_BEATER";
/// The namespace the beating helper uses.
const BEATER_NS: &str = "SUPERVISOR_TEST_BEATER_NS";

/// Ready, then becomes a process that beats from its loop (the test binary's `helper_beats`).
const BEATS: &str =
    "ready\nexec \"$SUPERVISOR_TEST_BEATER\" --exact helper_beats --nocapture --test-threads 1\n";

/// Not a test on its own: exec'd by a fake servo_loop, it beats at 10 Hz from its loop until
/// SIGINT/SIGTERM (iceoryx2's handler).
#[test]
fn helper_beats() {
    let Ok(ns) = std::env::var(BEATER_NS) else {
        return;
    };
    if std::env::var_os("FAKE_STATE").is_none() {
        return;
    }
    let names = ServiceNames::new(&ns).unwrap();
    let node = proc_shell::node().unwrap();
    let hb = proc_shell::Heartbeat::open(&node, &names, shared_types::ProcessKind::Test).unwrap();
    let mut loops = 0;
    while node.wait(Duration::from_millis(20)).is_ok() {
        loops += 1;
        hb.tick(loops);
    }
}

#[test]
fn a_stopped_child_is_found_hung_by_its_silence_killed_and_restarted() {
    let bodies: Vec<(&str, &str)> = NAMES.iter().map(|n| (*n, BEATS)).collect();
    let mut f = Fixture::new("sup-hung", &bodies);
    // Started from a directory with a bogus iceoryx2 config: iceoryx2's own search would read it.
    let cwd = f.dir.path().join("cwd");
    std::fs::create_dir_all(cwd.join("config")).unwrap();
    std::fs::write(
        cwd.join("config/iceoryx2.toml"),
        "[global]\nprefix = 'bogus_'\nnot toml\n",
    )
    .unwrap();
    f.cwd = Some(cwd);
    let mut sup = f.start(&[
        "--heartbeat-timeout-ms",
        "1000",
        "--heartbeat-grace-ms",
        "3000",
    ]);
    sup.wait_for("ready: supervisor", SECS);
    // Well past the grace: the beating servo_loop is left alone.
    std::thread::sleep(Duration::from_millis(4000));
    assert!(!sup.text().contains("is hung"), "{}", sup.text());
    let first = f.pids("servo_loop");
    assert_eq!(first.len(), 1);
    // Alive but silent.
    // SAFETY: plain syscall on a process of this test.
    unsafe {
        libc::kill(first[0], libc::SIGSTOP);
    }
    sup.wait_for("servo_loop (pid", SECS);
    sup.wait_for("is hung: no heartbeat for", SECS);
    sup.wait_for("restarting servo_loop", SECS);
    let deadline = Instant::now() + SECS;
    while f.pids("servo_loop").len() < 2 {
        assert!(Instant::now() < deadline, "{}", sup.text());
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(!alive(first[0]), "the hung instance was killed");
    // The new instance beats: not killed in the 5 s after its start (grace 3 s + timeout 1 s).
    std::thread::sleep(Duration::from_millis(5000));
    assert_eq!(f.pids("servo_loop").len(), 2, "{}", sup.text());
    assert_eq!(sup.text().matches("is hung").count(), 1, "{}", sup.text());
    sup.signal(libc::SIGINT);
    // A set with a planner interrupted: 128 + SIGINT.
    assert_eq!(sup.wait(SECS), Some(130), "{}", sup.text());
    let text = sup.text();
    assert!(!text.contains("No config file was loaded"), "{text}");
    assert!(!text.contains("Config file found"), "{text}");
    let report = f.report();
    let servo = report["processes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "servo_loop")
        .unwrap()
        .clone();
    assert_eq!(servo["restarts"], 1, "{report}");
    assert!(f.log("servo_loop").contains("is hung"));
    assert_all_gone(&f);
}
