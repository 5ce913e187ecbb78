//! `rexarm eval stack --shard K/N` and `rexarm eval merge` as a job runner uses them: the merge
//! of a run's shards is byte for byte the run's `--out` on one machine (four shards of five
//! scenes, some succeeding, some timing out; `--shard 1/1`), and shards that do not fit
//! together are refused with exit status 1, naming the file and the field.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Instant;

use serde_json::Value;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_rexarm"))
        .current_dir(workspace())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run rexarm")
}

/// Runs every command at once; their outputs, each checked to have succeeded.
fn run_all(commands: &[Vec<String>]) -> Vec<Output> {
    let children: Vec<Child> = commands
        .iter()
        .map(|c| spawn(&c.iter().map(String::as_str).collect::<Vec<_>>()))
        .collect();
    children
        .into_iter()
        .zip(commands)
        .map(|(child, command)| {
            let o = child.wait_with_output().unwrap();
            let (out, err) = text(&o);
            assert!(o.status.success(), "{command:?}: {out}\n{err}");
            o
        })
        .collect()
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// `eval stack` with `common`, then `extra`.
fn stack(common: &[&str], extra: &[&str]) -> Vec<String> {
    ["eval", "stack"]
        .iter()
        .chain(common)
        .chain(extra)
        .map(|s| (*s).to_owned())
        .collect()
}

fn path(dir: &Path, name: &str) -> String {
    dir.join(name).to_str().unwrap().to_owned()
}

/// `eval merge FILES --out OUT`: the merged file's bytes.
fn merge(files: &[String], out: &str) -> Vec<u8> {
    let mut args = vec!["eval".to_owned(), "merge".to_owned()];
    args.extend(files.iter().cloned());
    args.extend(["--out".to_owned(), out.to_owned()]);
    let o = run_all(&[args]).remove(0);
    assert!(
        text(&o).0.contains("| scenes | successes |"),
        "{:?}",
        text(&o)
    );
    std::fs::read(out).unwrap()
}

#[test]
fn four_shards_merged_are_the_run_on_one_machine_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Five pick-stack scenes: most done in ~12 s of the planner's time (14 s with its start),
    // one not by the timeout, so the medians and p90s are over some of the scenes. Shard 1/4
    // holds scenes 0 and 4. The exact arm: every shard would repeat the hidden arm's
    // calibration routine (the determinism of that path is `eval_stack_cli`'s).
    let common = [
        "--exact-arm",
        "--scenes",
        "5",
        "--seed",
        "3",
        "--task",
        "pick-stack",
        "--timeout-s",
        "14",
    ];
    let whole = path(d, "whole.json");
    let shards: Vec<String> = (1..=4).map(|k| path(d, &format!("{k}of4.json"))).collect();
    let mut commands = vec![stack(&common, &["--threads", "2", "--out", &whole])];
    for (k, file) in shards.iter().enumerate() {
        let shard = format!("{}/4", k + 1);
        commands.push(stack(
            &common,
            &["--threads", "1", "--shard", &shard, "--out", file],
        ));
    }
    let start = Instant::now();
    let outputs = run_all(&commands);
    println!(
        "the run and its four shards at once: {:.1} s",
        start.elapsed().as_secs_f64()
    );
    assert!(
        text(&outputs[1])
            .0
            .starts_with("shard 1/4 of a run of 5 scenes")
    );
    // In any order.
    let order = [&shards[2], &shards[0], &shards[3], &shards[1]].map(Clone::clone);
    let merged = merge(&order, &path(d, "merged.json"));
    let whole = std::fs::read(&whole).unwrap();
    assert_eq!(
        String::from_utf8_lossy(&merged),
        String::from_utf8_lossy(&whole)
    );
    assert_eq!(merged, whole);
    let report: Value = serde_json::from_slice(&whole).unwrap();
    assert_eq!(report["scenes"], 5);
    println!(
        "{} of 5 succeeded, median {}, p90 {}",
        report["successes"], report["median_duration_s"], report["p90_duration_s"]
    );
    let first: Value = serde_json::from_slice(&std::fs::read(&shards[0]).unwrap()).unwrap();
    let held: Vec<&Value> = first["report"]["per_scene"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| &s["seed"])
        .collect();
    assert_eq!(held, [3000, 3004], "shard 1/4: scenes 0 and 4, their seeds");
    assert_eq!(first["shard"]["count"], 4);
}

#[test]
fn shard_1_of_1_is_the_run_and_misfits_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Short scenes (the planner starts at 2 s): only the mechanics matter here.
    let common = [
        "--exact-arm",
        "--scenes",
        "2",
        "--seed",
        "3",
        "--timeout-s",
        "3",
        "--json",
    ];
    let [whole, one, a, b, other_seed, other_n] =
        ["whole", "1of1", "1of2", "2of2", "2of2seed4", "2of3"]
            .map(|n| path(d, &format!("{n}.json")));
    let outputs = run_all(&[
        stack(&common, &["--out", &whole]),
        stack(&common, &["--shard", "1/1", "--out", &one]),
        stack(&common, &["--shard", "1/2", "--out", &a]),
        stack(&common, &["--shard", "2/2", "--out", &b]),
        stack(
            &[
                "--exact-arm",
                "--scenes",
                "2",
                "--seed",
                "4",
                "--timeout-s",
                "3",
            ],
            &["--shard", "2/2", "--out", &other_seed],
        ),
        stack(
            &[
                "--exact-arm",
                "--scenes",
                "3",
                "--seed",
                "3",
                "--timeout-s",
                "3",
            ],
            &["--shard", "2/3", "--out", &other_n],
        ),
    ]);
    let json: Value = serde_json::from_slice(&outputs[2].stdout).unwrap();
    assert_eq!(json["shard"], serde_json::json!({"index": 1, "count": 2}));
    assert_eq!(json["scenes"], 1, "the shard's own scenes");
    let whole_bytes = std::fs::read(&whole).unwrap();
    assert_eq!(
        merge(std::slice::from_ref(&one), &path(d, "m1.json")),
        whole_bytes
    );
    assert_eq!(
        merge(&[b.clone(), a.clone()], &path(d, "m2.json")),
        whole_bytes
    );

    let not_json = path(d, "notes.txt");
    std::fs::write(&not_json, "shard 1 of 2\n").unwrap();
    let missing = path(d, "nowhere.json");
    let cases: [(Vec<&str>, String); 7] = [
        (vec![&a], "shard 2/2 missing (given: ".to_owned()),
        (vec![&a, &a], format!("{a} and {a} are both shard 1/2")),
        (
            vec![&a, &other_seed],
            format!("{other_seed}: `run.seed` is 4, but 3 in {a}"),
        ),
        (
            vec![&a, &other_n],
            format!("{other_n}: `shard.count` is 3, but 2 in {a}"),
        ),
        (
            vec![&a, &whole],
            format!("{whole}: the report of a whole run of `rexarm eval stack`, not a shard"),
        ),
        (vec![&a, &not_json], format!("{not_json}: not JSON")),
        (vec![&missing, &a], format!("{missing}: cannot read it")),
    ];
    for (files, needle) in cases {
        let mut args = vec!["eval", "merge", "--json"];
        args.extend(files);
        let o = spawn(&args).wait_with_output().unwrap();
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {out}\n{err}");
        assert!(err.contains(&needle), "{args:?}: {err}");
        let v: Value = serde_json::from_str(out.trim()).unwrap();
        assert!(v["error"].as_str().unwrap().contains(&needle), "{v}");
    }
    let bad_shards: [(&[&str], &str); 3] = [
        (&["--shard", "3/2"], "is not K/N"),
        (&["--shard", "2"], "is not K/N"),
        (
            &["--shard", "3/4"],
            "--shard = 3/4: N must be at most --scenes",
        ),
    ];
    for (extra, needle) in bad_shards {
        let mut args = vec!["eval", "stack", "--scenes", "2"];
        args.extend_from_slice(extra);
        let o = spawn(&args).wait_with_output().unwrap();
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {out}\n{err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
    }
}
