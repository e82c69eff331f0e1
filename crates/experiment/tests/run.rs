//! Run directories: manifest, atomic JSON/CSV writes, finishing.

use experiment::io::run::{write_csv_table, RunDir, RunError, RunStatus, MANIFEST_FILE};
use serde_json::json;

#[test]
fn create_writes_a_complete_manifest() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("runs/train-rigid");
    let config = json!({"profile": "rigid", "w": [0.01, 0.01], "epochs": 50000});
    let run = RunDir::create(&dir, config.clone(), 42).unwrap();
    let text = std::fs::read_to_string(dir.join(MANIFEST_FILE)).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["status"], "running");
    assert_eq!(v["seed"], 42);
    assert_eq!(v["config"], config);
    assert_eq!(v["crate_version"], env!("CARGO_PKG_VERSION"));
    assert!(!v["hostname"].as_str().unwrap().is_empty());
    assert!(v["end_time"].is_null());
    let start = v["start_time"].as_str().unwrap();
    assert_eq!(start.len(), 20, "{start}");
    assert!(
        start.starts_with("20") && start.ends_with('Z') && &start[10..11] == "T",
        "{start}"
    );
    if let Some(c) = v["git_commit"].as_str() {
        assert!(
            c.len() == 40 && c.chars().all(|ch| ch.is_ascii_hexdigit()),
            "{c}"
        );
    }
    let back = RunDir::open(&dir).unwrap();
    assert_eq!(back.manifest(), run.manifest());
    assert!(!RunDir::is_finished(&dir));
}

#[test]
fn a_directory_holds_one_run() {
    let tmp = tempfile::tempdir().unwrap();
    RunDir::create(tmp.path(), json!({}), 1).unwrap();
    let e = RunDir::create(tmp.path(), json!({}), 2).unwrap_err();
    assert!(matches!(e, RunError::Exists { .. }));
    assert!(e.to_string().contains("already holds a run"), "{e}");
    // the first manifest is untouched
    assert_eq!(RunDir::open(tmp.path()).unwrap().manifest().seed, 1);
}

#[test]
fn finish_marks_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let mut run = RunDir::create(tmp.path(), json!({"k": 1}), 3).unwrap();
    run.finish().unwrap();
    assert!(RunDir::is_finished(tmp.path()));
    let back = RunDir::open(tmp.path()).unwrap();
    assert_eq!(back.manifest().status, RunStatus::Finished);
    assert!(back.manifest().end_time.as_deref().unwrap() >= back.manifest().start_time.as_str());
}

#[test]
fn csv_and_json_files_inside_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let run = RunDir::create(tmp.path(), json!({}), 0).unwrap();
    let rows = vec![vec![0.0, 1.5, 0.1 + 0.2], vec![100.0, -2.0, 1e-12]];
    let p = run
        .write_csv("log.csv", &["epoch", "rec", "kl"], &rows)
        .unwrap();
    assert_eq!(p, tmp.path().join("log.csv"));
    assert_eq!(
        std::fs::read_to_string(&p).unwrap(),
        "epoch,rec,kl\n0,1.5,0.30000000000000004\n100,-2,0.000000000001\n"
    );
    // strings are quoted when needed
    let p = run
        .write_csv(
            "tables/t2.csv",
            &["profile", "note"],
            [["rigid", "a, b"], ["flexible", "x"]],
        )
        .unwrap();
    assert_eq!(
        std::fs::read_to_string(p).unwrap(),
        "profile,note\nrigid,\"a, b\"\nflexible,x\n"
    );
    let p = run.write_json("result.json", &json!({"p_i": 0.5})).unwrap();
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    assert_eq!(v["p_i"], 0.5);
    let p = run.write_bytes("figures/raw.bin", b"\x00\x01").unwrap();
    assert_eq!(std::fs::read(p).unwrap(), b"\x00\x01");
}

#[test]
fn bad_rows_and_names_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("t.csv");
    let e = write_csv_table(&path, &["a", "b"], [vec![1, 2], vec![3]]).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!("{}: row 1 has 1 cell(s), the header has 2", path.display())
    );
    assert!(!path.exists(), "nothing written on error");
    let run = RunDir::create(tmp.path().join("r"), json!({}), 0).unwrap();
    for bad in ["../escape.csv", "/abs.csv", ""] {
        assert!(
            matches!(run.file(bad), Err(RunError::BadName { .. })),
            "{bad}"
        );
    }
    std::fs::write(tmp.path().join("r/manifest.json"), "{ not json").unwrap();
    let e = RunDir::open(tmp.path().join("r")).unwrap_err();
    assert!(e.to_string().contains("malformed run manifest"), "{e}");
}
