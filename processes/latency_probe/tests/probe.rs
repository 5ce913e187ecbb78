//! The `latency_probe` binary as an operator runs it: each mode end to end, JSON shapes, exit
//! statuses. Speeds are never asserted; counts and what the probe must have seen are.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic: that is how a test fails

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde_json::Value;
use shared_types::services::{ARM_STATE_QOS, ARM_STATUS_QOS, ServiceNames};
use shared_types::{ArmMode, ArmStateV1, ArmStatusV2};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn probe() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_latency_probe"));
    cmd.current_dir(repo())
        .env_remove("REXARM_CONFIG")
        .env_remove("REXARM_NAMESPACE");
    cmd
}

fn run(args: &[&str]) -> Output {
    probe().args(args).output().expect("run latency_probe")
}

fn json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "latency_probe failed ({}): {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn u(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} is not a count in {v}"))
}

/// The figure keys of the brief, ordered, and consistent.
fn check_figures(v: &Value) {
    let keys = ["min_ns", "p50_ns", "p90_ns", "p99_ns", "p999_ns", "max_ns"];
    assert!(u(v, "count") > 0, "{v}");
    let values: Vec<u64> = keys.iter().map(|k| u(v, k)).collect();
    assert!(values.windows(2).all(|w| w[0] <= w[1]), "not ordered: {v}");
    assert!(v["overruns"].is_u64(), "{v}");
}

fn check_settings(v: &Value, mode: &str) {
    assert_eq!(v["mode"], mode);
    for key in ["seconds", "elapsed_s"] {
        assert!(v[key].is_f64(), "{key} in {v}");
    }
    for key in ["core", "priority", "period_us"] {
        assert!(v[key].is_u64(), "{key} in {v}");
    }
    assert!(v["policy"].is_string());
    assert!(v["load"].is_boolean());
    assert!(v["warnings"].is_array());
}

#[test]
fn timer_measures_every_period_of_the_run() {
    let v = json(&run(&["timer", "--seconds", "1", "--json"]));
    check_settings(&v, "timer");
    check_figures(&v);
    assert_eq!(v["policy"], "fifo");
    assert_eq!(v["period_us"], 1000);
    // 1000 deadlines in 1 s: each either woke the loop or was skipped (an overrun).
    let deadlines = u(&v, "count") + u(&v, "overruns");
    assert!(deadlines >= 1000, "{deadlines} deadlines in {v}");
    assert!(u(&v, "count") <= 1000);
}

#[test]
fn timer_under_load_plots_a_histogram() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("timer.png");
    let out = run(&[
        "timer",
        "--seconds",
        "0.3",
        "--load",
        "--core",
        "0",
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(table.contains("timer wake-up lateness"), "{table}");
    assert!(table.contains("load: busy threads on cores"), "{table}");
    assert!(
        table.contains("p99.9") && table.contains("overruns"),
        "{table}"
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
}

#[test]
fn ipc_reports_all_four_figures_and_how_it_waits() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("ipc.png");
    let v = json(&run(&[
        "ipc",
        "--seconds",
        "0.2",
        "--json",
        "--plot",
        png.to_str().unwrap(),
    ]));
    check_settings(&v, "ipc");
    for key in ["small", "frame", "frame_uds", "small_uds"] {
        check_figures(&v[key]);
    }
    assert_eq!(v["wait"], "busy");
    assert!(v["wait_detail"].as_str().unwrap().contains("busy-poll"));
    assert_eq!(v["frame_bytes"], 1_536_032);
    assert_eq!(v["small_bytes"], 32);
    assert!(v["frame_uds_over_frame_p50"].as_f64().unwrap() > 0.0);
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
}

#[test]
fn ipc_can_block_instead_of_spinning() {
    let v = json(&run(&[
        "ipc",
        "--seconds",
        "0.1",
        "--wait",
        "block",
        "--json",
    ]));
    for key in ["small", "frame", "frame_uds", "small_uds"] {
        check_figures(&v[key]);
    }
    assert_eq!(v["wait"], "block");
    assert!(v["wait_detail"].as_str().unwrap().contains("listener"));
}

#[test]
fn sigterm_ends_a_run_early_with_the_figures_so_far() {
    let child = probe()
        .args(["timer", "--seconds", "60", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let pid = libc::pid_t::try_from(child.id()).unwrap();
    // SAFETY: kill takes a pid and a signal; the pid is our unreaped child.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGTERM) }, 0);
    let out = child.wait_with_output().unwrap();
    let v = json(&out);
    assert!(u(&v, "count") > 0 && u(&v, "count") < 60_000, "{v}");
    assert!(v["elapsed_s"].as_f64().unwrap() < 59.0, "{v}");
}

#[test]
fn bad_input_exits_1_naming_it() {
    let out = run(&["timer", "--seconds", "0"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--seconds 0"), "{err}");

    let out = run(&["timer", "--core", "4096", "--seconds", "1", "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["error"].as_str().unwrap().contains("--core 4096"), "{v}");

    let out = run(&["--config", "no/such/cell.toml", "ipc"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/cell.toml"));
}

const PERIOD_NS: u64 = 1_000_000;

/// What the test publisher sends as sample `seq`: lateness cycles through 0..=9 us; every 100th
/// cycle (ending in 7) runs past the next deadline; the loop skips 3 deadlines before sample
/// 100 (early, so it falls in the probe's window however slowly this test runs); samples ending
/// in 50 are never published (the probe must see them as lost).
fn state(seq: u64) -> ArmStateV1 {
    let skipped_ns = if seq >= 100 { 3 * PERIOD_NS } else { 0 };
    ArmStateV1 {
        seq,
        stamp_ns: 1_000_000_000 + seq * PERIOD_NS + skipped_ns,
        wake_lateness_ns: (seq % 10) * 1_000,
        cycle_duration_ns: if seq % 100 == 7 { 995_000 } else { 200_000 },
        mode: ArmMode::Holding.code(),
        ..ArmStateV1::default()
    }
}

fn status(seq: u64) -> ArmStatusV2 {
    ArmStatusV2 {
        seq,
        cycles: 100 + seq,
        overruns: if seq >= 100 { 8 } else { 5 },
        ..ArmStatusV2::default()
    }
}

#[test]
fn servo_reads_lateness_gaps_and_overruns_from_a_publisher() {
    let names = ServiceNames::isolated("latency-probe-servo").unwrap();
    let node = proc_shell::node().unwrap();
    let state_service = ARM_STATE_QOS
        .apply(
            node.service_builder(names.arm_state())
                .publish_subscribe::<ArmStateV1>(),
        )
        .open_or_create()
        .unwrap();
    let state_pub = ARM_STATE_QOS
        .apply_publisher(state_service.publisher_builder())
        .create()
        .unwrap();
    let status_service = ARM_STATUS_QOS
        .apply(
            node.service_builder(names.arm_status())
                .publish_subscribe::<ArmStatusV2>(),
        )
        .open_or_create()
        .unwrap();
    let status_pub = ARM_STATUS_QOS
        .apply_publisher(status_service.publisher_builder())
        .create()
        .unwrap();
    // History 1: the probe reads this one when it connects, as the start of the counters.
    status_pub.send_copy(status(0)).unwrap();

    let mut child = probe()
        .args([
            "--namespace",
            names.namespace(),
            "servo",
            "--seconds",
            "1",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let log = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if line.contains("ready:") {
                let _ = tx.send(());
            }
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    rx.recv_timeout(Duration::from_secs(30))
        .expect("the probe logs ready:");

    let started = Instant::now();
    let mut seq = 0;
    while child.try_wait().unwrap().is_none() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "probe never ended"
        );
        seq += 1;
        if seq % 100 != 50 {
            state_pub.send_copy(state(seq)).unwrap();
        }
        if seq % 100 == 0 {
            status_pub.send_copy(status(seq)).unwrap();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let out = child.wait_with_output().unwrap();
    let stderr = log.join().unwrap();
    assert!(out.status.success(), "{stderr}");
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    check_settings(&v, "servo");
    check_figures(&v);
    check_figures(&v["cycle_duration"]);

    let samples = u(&v, "samples");
    assert!(samples > 100 && samples <= seq, "{samples} of {seq}: {v}");
    assert_eq!(u(&v, "count"), samples);
    assert_eq!((u(&v, "min_ns"), u(&v, "max_ns")), (0, 9_000), "{v}");
    assert!((4_000..=5_000).contains(&u(&v, "p50_ns")), "{v}");
    // Lost samples are the reader's, overruns the loop's: kept apart.
    let gaps = u(&v, "seq_gaps");
    assert!(gaps >= 1 && gaps <= samples / 99 + 1, "{gaps} gaps in {v}");
    assert_eq!(u(&v, "lost_samples"), gaps);
    assert_eq!(u(&v, "overruns"), 3, "the 3 skipped deadlines: {v}");
    let late = u(&v["cycle_duration"], "overruns");
    assert!(
        late >= 1 && late <= samples / 99 + 1,
        "{late} late cycles: {v}"
    );
    assert_eq!(u(&v["cycle_duration"], "max_ns"), 995_000);
    assert_eq!(u(&v, "seq_resets"), 0);
    assert_eq!(v["status"]["overruns_start"], 5, "{v}");
    assert_eq!(v["status"]["overruns"], 3, "{v}");
    assert_eq!(v["service"], names.arm_state().to_string());
}
