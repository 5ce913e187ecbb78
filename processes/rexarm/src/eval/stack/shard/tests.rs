use serde_json::json;

use super::*;
use crate::eval::stack::run::SceneSpec;
use crate::eval::stack::{CameraReport, DetectionSource, TaskChoice};

/// A report of `outcomes` of a run (what a run of them or a shard of them gives).
fn report(outcomes: Vec<SceneOutcome>) -> StackEvalReport {
    let arm = serde_json::from_value(json!({
            "exact": true,
            "calibrated": false,
            "accepted": false,
            "transfers": 0,
            "cup_miss_nominal_mm": 0.0,
            "cup_miss_planner_mm": 0.0,
            "hidden_zero_deg": vec![0.0; kinematics::JOINTS],
            "hidden_link_mm": [0.0, 0.0, 0.0, 0.0, 0.0]
    }))
    .unwrap();
    StackEvalReport {
        task: TaskChoice::Stack,
        colors: vec!["red".into(), "blue".into()],
        seed: SEED,
        extra_blocks: 0,
        totals: SceneTotals::default(),
        timeout_s: 15.0,
        planner_start_ms: 2000,
        detections: DetectionSource::Camera,
        latency_ms: [1e3 / 30.0, 20.0],
        camera: CameraReport {
            rig_seed: SEED ^ 7,
            chessboard_views_used: 14,
            intrinsic_rms_px: 0.1 + 0.2,
            fiducials_matched: 4,
            training_blocks: 40,
        },
        arm,
        per_scene: Vec::new(),
    }
    .with_scenes(outcomes)
}

/// A scene's outcome: f64s with 17 significant digits, every third scene failed, a histogram.
fn outcome(spec: &SceneSpec) -> SceneOutcome {
    let i = spec.index as f64;
    let mut tracking = TrackingHistogram::default();
    for c in 0..(100 + 17 * spec.index) {
        tracking.add(((c % 29) as f64).mul_add(1.7e-4, i * 3e-4));
    }
    let success = spec.index % 3 != 1;
    let duration_s = 20.0 + i / 3.0;
    let mut o: SceneOutcome = serde_json::from_value(json!({
        "index": spec.index,
        "seed": spec.seed,
        "pre_stacked": spec.pre_stacked,
        "success": success,
        "planner_step": "done",
        "duration_s": duration_s,
        "reason": "done",
        "planner_message": "",
        "world_agrees": success,
        "stack": ["red", "blue"],
        "dropped": spec.index % 2,
        "knocked": 1,
        "nudged": spec.index % 2,
        "crashes": 0,
        "overloads": 0,
        "max_misalignment_mm": 0.1 * i,
        "max_tilt_deg": 0.7 / (i + 1.0),
        "grasped": 8,
        "blocks_moved": 8,
        "frames": 40 + spec.index,
        "camera_ticks": 900,
        "detections": 40,
        "plans_sent": 20,
        "plans_accepted": 20,
        "plans_rejected": 0,
        "max_tracking_mm": 1.0 / 7.0 + i,
        "tracking_error_rad": tracking.summary(),
        "bound_s": 9.0 + i / 7.0,
        "bound_ratio": success.then(|| duration_s / (9.0 + i / 7.0)),
        "simulated_s": 21.1 + i / 3.0
    }))
    .unwrap();
    o.tracking = tracking;
    o
}

const SCENES: usize = 7;
const SEED: u64 = 3;

fn options() -> StackEvalOptions {
    StackEvalOptions::new(SCENES, SEED, TaskChoice::Stack)
}

/// What a run on one machine writes with `--out`.
fn whole_report() -> String {
    let outcomes = options().scene_specs().iter().map(outcome).collect();
    serde_json::to_string_pretty(&report(outcomes)).unwrap()
}

/// The file of shard `k/n`.
fn shard_text(k: usize, n: usize) -> String {
    let mut o = options();
    o.shard = Shard { index: k, count: n };
    let outcomes = o.shard_specs().iter().map(outcome).collect();
    serde_json::to_string(&ShardFile::new(&o, b"[cell]\n", &report(outcomes))).unwrap()
}

fn merged(texts: &[(&str, String)]) -> Result<String, MergeError> {
    let shards = texts
        .iter()
        .map(|(name, text)| Ok(((*name).to_owned(), ShardFile::parse(name, text)?)))
        .collect::<Result<Vec<_>, MergeError>>()?;
    Ok(serde_json::to_string_pretty(&merge(&shards)?).unwrap())
}

/// `text` with `edit` applied to its JSON.
fn edited(text: &str, edit: impl FnOnce(&mut Value)) -> String {
    let mut v: Value = serde_json::from_str(text).unwrap();
    edit(&mut v);
    v.to_string()
}

#[test]
fn shard_k_of_n_parses_and_holds_every_nth_scene() {
    assert_eq!("2/4".parse(), Ok(Shard { index: 2, count: 4 }));
    assert_eq!(" 1 / 1 ".trim().parse(), Ok(Shard::WHOLE));
    for bad in ["0/4", "5/4", "2", "a/b", "2/0", "-1/4", "1/4/2"] {
        let e = bad.parse::<Shard>().unwrap_err().to_string();
        assert!(e.contains(bad) && e.contains("K/N"), "{bad}: {e}");
    }
    let n = 4;
    for scene in 0..10 {
        let owners: Vec<usize> = (1..=n)
            .filter(|&k| Shard { index: k, count: n }.holds(scene))
            .collect();
        assert_eq!(owners, [scene % n + 1], "scene {scene}");
    }
    let shard = Shard { index: 3, count: 4 };
    assert_eq!(shard.misfit(4), None);
    assert!(shard.misfit(3).unwrap().contains("at most --scenes"));
    assert!(Shard { index: 5, count: 4 }.misfit(9).is_some());
}

#[test]
fn the_shards_run_the_whole_runs_scenes_with_their_seeds() {
    let whole = options().scene_specs();
    let mut o = options();
    let mut union = Vec::new();
    for k in 1..=3 {
        o.shard = Shard { index: k, count: 3 };
        let specs = o.shard_specs();
        assert!(specs.iter().all(|s| s.index % 3 == k - 1), "{specs:?}");
        union.extend(specs);
    }
    union.sort_by_key(|s| s.index);
    assert_eq!(union, whole);
    o.shard = Shard::WHOLE;
    assert_eq!(o.shard_specs(), whole);
    o.shard = Shard { index: 1, count: 8 };
    let e = o.check().unwrap_err().to_string();
    assert!(
        e.starts_with("--shard = 1/8") && e.contains("--scenes"),
        "{e}"
    );
}

#[test]
fn merged_shards_read_back_give_the_whole_runs_bytes() {
    let whole = whole_report();
    // The shards in any order; the medians and p90s are the run's, not the shards'.
    let texts = [
        ("c.json", shard_text(3, 3)),
        ("a.json", shard_text(1, 3)),
        ("b.json", shard_text(2, 3)),
    ];
    assert_eq!(merged(&texts).unwrap(), whole);
    assert_eq!(merged(&[("one.json", shard_text(1, 1))]).unwrap(), whole);
    let one: Value = serde_json::from_str(&texts[1].1).unwrap();
    assert_eq!(one["format"], SHARD_FORMAT);
    assert_eq!(one["version"], SHARD_VERSION);
    assert_eq!(one["shard"], json!({"index": 1, "count": 3}));
    assert_eq!(one["run"]["scenes"], SCENES);
    let indices: Vec<&Value> = one["report"]["per_scene"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| &s["index"])
        .collect();
    assert_eq!(indices, [0, 3, 6]);
    assert_eq!(one["tracking_histograms"].as_array().unwrap().len(), 3);
    assert!(one["run"].get("threads").is_none(), "{}", one["run"]);
}

#[test]
fn shards_that_do_not_fit_together_are_refused_naming_the_file_and_field() {
    let [a, b, c] = [1, 2, 3].map(|k| shard_text(k, 3));
    let err = |texts: &[(&str, String)]| merged(texts).unwrap_err().to_string();
    let e = err(&[("a.json", a.clone()), ("b.json", b.clone())]);
    assert_eq!(e, "shard 3/3 missing (given: a.json (1/3), b.json (2/3))");
    let e = err(&[("a.json", a.clone()), ("a2.json", a.clone())]);
    assert_eq!(e, "a2.json and a.json are both shard 1/3");
    type Edit = fn(&mut Value);
    let cases: [(&str, Edit, &str); 4] = [
        (
            "seed",
            |v| v["run"]["seed"] = 4.into(),
            "b.json: `run.seed` is 4, but 3 in a.json",
        ),
        (
            "N",
            |v| v["shard"]["count"] = 4.into(),
            "b.json: `shard.count` is 4, but 3 in a.json",
        ),
        (
            "a flag",
            |v| v["run"]["exact_arm"] = false.into(),
            "b.json: `run.exact_arm` is false, but true in a.json",
        ),
        (
            "the camera",
            |v| v["report"]["camera"]["fiducials_matched"] = 3.into(),
            "b.json: `report.camera.fiducials_matched` is 3, but 4 in a.json",
        ),
    ];
    for (what, edit, needle) in cases {
        let e = err(&[
            ("a.json", a.clone()),
            ("b.json", edited(&b, edit)),
            ("c.json", c.clone()),
        ]);
        assert!(e.starts_with(needle), "{what}: {e}");
    }
    let e = err(&[("x.json", edited(&b, |v| v["shard"]["index"] = 3.into()))]);
    assert!(
        e.starts_with("x.json: `report.per_scene` of shard 3/3: scene 1 (seed 3001"),
        "{e}"
    );
    let e = err(&[(
        "x.json",
        edited(&b, |v| v["report"]["per_scene"][0]["seed"] = 7.into()),
    )]);
    assert!(e.contains("scene 1 (seed 7, pre_stacked"), "{e}");
    let e = err(&[(
        "x.json",
        edited(&b, |v| {
            v["tracking_histograms"][1] = json!({"samples": 0, "max_rad": 0.0, "bins": []});
        }),
    )]);
    assert!(
        e.contains("scene 4: its tracking histogram does not give"),
        "{e}"
    );
    let e = err(&[(
        "x.json",
        edited(&b, |v| {
            v["tracking_histograms"].as_array_mut().unwrap().pop();
        }),
    )]);
    assert!(e.contains("2 scenes and 1 tracking_histograms"), "{e}");
}

#[test]
fn files_that_are_not_shards_are_refused_naming_the_file_and_field() {
    let a = shard_text(1, 3);
    let err = |text: &str| ShardFile::parse("f.json", text).unwrap_err().to_string();
    let e = err(&whole_report());
    assert!(e.starts_with("f.json: the report of a whole run"), "{e}");
    assert!(e.contains("--shard K/N"), "{e}");
    assert!(err("{}").starts_with("f.json: not a shard of `rexarm eval stack`"));
    assert!(err("[1, 2]").starts_with("f.json: not a shard"));
    assert!(err("scenes: 4").starts_with("f.json: not JSON"));
    let e = err(&edited(&a, |v| v["format"] = "rexarm eval detect".into()));
    assert!(
        e.starts_with("f.json: `format` is \"rexarm eval detect\""),
        "{e}"
    );
    let e = err(&edited(&a, |v| v["version"] = 2.into()));
    assert_eq!(
        e,
        "f.json: `version` is 2; this rexarm reads shard version 1"
    );
    let e = err(&edited(&a, |v| {
        v.as_object_mut().unwrap().remove("run");
    }));
    assert_eq!(e, "f.json: `run`: missing");
    let e = err(&edited(&a, |v| {
        v["report"]["per_scene"][2]["duration_s"] = "long".into();
    }));
    assert!(
        e.starts_with("f.json: `report.per_scene[2]`: invalid type: string \"long\""),
        "{e}"
    );
    let e = err(&edited(&a, |v| {
        v["tracking_histograms"][0]["samples"] = 1.into();
    }));
    assert!(
        e.starts_with("f.json: `tracking_histograms[0]`: the bins hold"),
        "{e}"
    );
}
