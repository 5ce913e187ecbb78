//! No planner code reads the truth: the sources of the workspace's crates are scanned for the
//! names of `sim/truth` (and, in the planning path, the world's evaluation files and the
//! `--write-truth` dump). The truth's users are the virtual cell (its producer), `libs/world`
//! (the physics that computes it), the evaluation (`processes/rexarm/src/eval*`), the recorder
//! (`processes/rexarm/src/record*` and `src/mcap*`: `rexarm record --mcap` keeps the truth in its
//! own channel for whoever reviews the run, and `rexarm replay` puts it back on its own
//! service), and tests.
//!
//! This is the static half; the dynamic half is `world_summary.json`'s `truth_readers`: the
//! processes iceoryx2 lists as subscribers of `sim/truth` during a run (see `tests/world.rs`).
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

/// The crates of the planning path: perception, planning, control. They may use none of
/// [`PLANNER_TOKENS`].
const PLANNER_CRATES: [&str; 5] = [
    "processes/task_planner",
    "processes/block_detector",
    "processes/camera_ingest",
    "processes/servo_loop",
    "libs/vision",
];

/// The truth's service (constant, accessor, name) in any spelling case.
const SERVICE_TOKENS: [&str; 2] = ["sim_truth", "sim/truth"];

/// ... and, for the planning path, the world's evaluation files and the truth dump too.
const PLANNER_TOKENS: [&str; 6] = [
    "sim_truth",
    "sim/truth",
    "world_summary",
    "world_events",
    "write_truth",
    "write-truth",
];

/// Where the truth may be named.
const ALLOWED_CRATES: [&str; 2] = ["processes/virtual_cell", "libs/world"];

/// The tokens of `tokens` that `text` contains, case-insensitively.
fn offending<'a>(text: &str, tokens: &[&'a str]) -> Vec<&'a str> {
    let lower = text.to_lowercase();
    tokens
        .iter()
        .copied()
        .filter(|t| lower.contains(t))
        .collect()
}

/// The parts of the rexarm CLI that observe a run from outside (`src/<name>*`): the evaluation
/// and the recorder.
const OBSERVERS: [&str; 3] = ["eval", "record", "mcap"];

/// Whether `name` in `dir` is one of the [`OBSERVERS`].
fn observer(dir: Option<&Path>, name: &str) -> bool {
    dir.is_some_and(|d| d.ends_with("processes/rexarm/src"))
        && OBSERVERS.iter().any(|o| name.starts_with(o))
}

/// The source files of a crate: every `.rs` and `.toml` outside `tests/`, `benches/` and
/// `target/`, and outside the [`OBSERVERS`] of the rexarm CLI.
fn sources(krate: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(krate) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        let observing = observer(p.parent(), &name);
        if p.is_dir() {
            if !matches!(name.as_str(), "tests" | "benches" | "target") && !observing {
                sources(&p, out);
            }
        } else if (name.ends_with(".rs") || name.ends_with(".toml")) && !observing {
            out.push(p);
        }
    }
}

/// Every crate directory under `processes/` and `libs/`.
fn crates(root: &Path) -> Vec<String> {
    let mut found = Vec::new();
    for group in ["processes", "libs"] {
        for e in std::fs::read_dir(root.join(group)).unwrap().flatten() {
            if e.path().join("Cargo.toml").exists() {
                found.push(format!("{group}/{}", e.file_name().to_string_lossy()));
            }
        }
    }
    found.sort();
    found
}

#[test]
fn the_scan_finds_the_names_in_any_case() {
    assert_eq!(
        offending("let s = names.SIM_TRUTH();", &SERVICE_TOKENS),
        ["sim_truth"]
    );
    assert_eq!(
        offending("open(\"rexarm/Sim/Truth\")", &SERVICE_TOKENS),
        ["sim/truth"]
    );
    assert_eq!(
        offending(
            "read(run_dir.join(\"world_summary.json\"))",
            &PLANNER_TOKENS
        ),
        ["world_summary"]
    );
    assert!(offending("names.sim_kinect(); vision/blocks", &PLANNER_TOKENS).is_empty());
    let mut files = Vec::new();
    sources(&common::workspace().join("processes/rexarm"), &mut files);
    assert!(!files.is_empty());
    assert!(
        files.iter().all(|f| OBSERVERS
            .iter()
            .all(|o| !f.display().to_string().contains(&format!("/src/{o}")))),
        "{files:?}"
    );
}

#[test]
fn no_planner_code_names_the_truth() {
    let root = common::workspace().canonicalize().unwrap();
    let all = crates(&root);
    let mut violations = Vec::new();
    for krate in PLANNER_CRATES {
        assert!(
            all.iter().any(|c| c == krate),
            "{krate} is not a crate: {all:?}"
        );
        let mut files = Vec::new();
        sources(&root.join(krate), &mut files);
        let rust = files
            .iter()
            .filter(|f| f.extension().is_some_and(|e| e == "rs"));
        assert!(rust.count() > 0, "no sources in {krate}");
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            for t in offending(&text, &PLANNER_TOKENS) {
                violations.push(format!("{}: {t}", f.display()));
            }
        }
    }
    for krate in all.iter().filter(|c| !ALLOWED_CRATES.contains(&c.as_str())) {
        let mut files = Vec::new();
        sources(&root.join(krate), &mut files);
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            for t in offending(&text, &SERVICE_TOKENS) {
                violations.push(format!("{}: {t}", f.display()));
            }
        }
    }
    assert!(
        violations.is_empty(),
        "the truth is for the evaluation only:\n{}",
        violations.join("\n")
    );
    eprintln!(
        "scanned {} crates ({} in the planning path) for the truth's names",
        all.len(),
        PLANNER_CRATES.len()
    );
}
