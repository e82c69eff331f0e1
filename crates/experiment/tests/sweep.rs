//! `experiment::sweep` end to end on a tiny grid: an interrupted training resumes, a second run
//! skips finished jobs, a failing job does not stop the others, and the summary is written.

use experiment::sweep::jobs::{read_manifest, sim_dir, train_dir, JobStatus, SweepIndex};
use experiment::sweep::{run_grid, summarize, Grid, RunOptions};
use std::path::PathBuf;

fn dataset() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/primitives")
}

#[test]
fn tiny_grid_runs_resumes_skips_and_summarises() {
    let tmp = tempfile::tempdir().unwrap();
    let grid_path = tmp.path().join("tiny.toml");
    std::fs::write(
        &grid_path,
        format!(
            r#"
[base]
dataset = "{}"
[base.train.train]
epochs = 30
log_every = 10
checkpoint_every = 10
[base.simulate]
steps = 24
seeds = 1
[base.simulate.regressor]
window = 6
iterations = 3

[axes]
"train.seed" = [1, 2]
"simulate.preroll" = [0, 8]
"network.w" = [1e-3]

[[include]]
dataset = "/nonexistent/data set"
"train.seed" = 1
"#,
            dataset().display()
        ),
    )
    .unwrap();
    let grid = Grid::load(&grid_path).unwrap();
    assert_eq!(grid.cells.len(), 2 * 2 + 1);
    let out = tmp.path().join("out");
    let mut opts = RunOptions::new(&out);
    opts.jobs = 2;
    opts.progress = false;

    // interrupted after 10 of 30 epochs: the simulate jobs wait
    opts.stop_after_epochs = Some(10);
    let r = run_grid(&grid, &opts).unwrap();
    assert_eq!((r.trainings, r.jobs), (3, 5));
    assert_eq!((r.trained, r.simulated, r.pending), (0, 0, 4), "{r:?}");
    assert_eq!(
        r.failed.len(),
        2,
        "the bad data set's training and its job: {r:?}"
    );
    assert!(r.failed[0].1.contains("nonexistent"), "{:?}", r.failed);
    let ok_cell = &grid.cells[0];
    let tdir = train_dir(&out, &ok_cell.train_id());
    assert_eq!(
        read_manifest(&tdir).unwrap().status,
        JobStatus::Running,
        "stopped, not finished"
    );
    assert!(tdir.join("run/checkpoint.bin").exists());

    // resumed from the checkpoints, then every simulate job
    opts.stop_after_epochs = None;
    let r = run_grid(&grid, &opts).unwrap();
    assert_eq!((r.trained, r.simulated, r.pending), (2, 4, 0), "{r:?}");
    let m = read_manifest(&tdir).unwrap();
    assert_eq!((m.status, m.attempts), (JobStatus::Done, 2));
    assert_eq!(m.job_id, ok_cell.train_id());
    assert!(m.wall_s.is_some() && !m.host.is_empty());
    let log = std::fs::read_to_string(tdir.join("run/log.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 3, "log rows at epochs 10, 20, 30");
    let sdir = sim_dir(&out, &ok_cell.job_id());
    let sm = read_manifest(&sdir).unwrap();
    assert_eq!(sm.status, JobStatus::Done);
    assert_eq!(
        sm.values["train.seed"],
        ok_cell.train.train.seed.to_string()
    );
    for f in ["results.json", "pairs.csv", "runs.csv"] {
        assert!(sdir.join(f).exists(), "{f}");
    }
    let pairs = std::fs::read_to_string(sdir.join("pairs.csv")).unwrap();
    assert_eq!(pairs.lines().count(), 1 + 6, "all 6 pairs i != h");

    // a second run skips everything that is done; the failing one fails again
    let r = run_grid(&grid, &opts).unwrap();
    assert_eq!(
        (r.trained, r.train_skipped, r.simulated, r.sim_skipped),
        (0, 2, 0, 4),
        "{r:?}"
    );
    assert_eq!(r.failed.len(), 2);
    assert_eq!(read_manifest(&sdir).unwrap().attempts, 1, "not rerun");

    // summary
    let s = summarize(&out).unwrap();
    assert_eq!((s.jobs, s.done), (5, 4));
    assert_eq!(s.missing.len(), 1);
    assert!(s.missing[0].1.starts_with("failed"), "{:?}", s.missing);
    let per_seed = std::fs::read_to_string(out.join("per_seed.csv")).unwrap();
    assert_eq!(per_seed.lines().count(), 1 + 5);
    let header: Vec<&str> = per_seed.lines().next().unwrap().split(',').collect();
    for col in [
        "train.seed",
        "simulate.preroll",
        "p_i",
        "p_i_after",
        "BC_k",
        "BC_latency",
    ] {
        assert!(header.contains(&col), "{col} in {header:?}");
    }
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    // groups: (preroll 0, good data set), (preroll 8, good), (the include's cell)
    assert_eq!(summary.lines().count(), 1 + 3, "{summary}");
    let h: Vec<&str> = summary.lines().next().unwrap().split(',').collect();
    let n_col = h.iter().position(|c| *c == "n").unwrap();
    let first: Vec<&str> = summary.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(first[n_col], "2", "two training seeds per group");
    assert!(
        s.markdown.contains("Jobs without results"),
        "{}",
        s.markdown
    );
    for f in ["summary.md", "compliance_vs_w.png", "compliance_vs_w.svg"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 100, "{f}");
    }
    // a partial directory: a job whose results vanished is reported missing
    std::fs::remove_dir_all(&sdir).unwrap();
    let s = summarize(&out).unwrap();
    assert_eq!(s.done, 3);
    assert!(s
        .missing
        .iter()
        .any(|(id, st)| id == &ok_cell.job_id() && st == "missing"));
    let idx = SweepIndex::load(&out).unwrap();
    assert_eq!(idx.jobs.len(), 5);
}

#[test]
fn committed_grids_parse() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../docs/configs");
    let n = |name: &str| Grid::load(&dir.join(name)).unwrap().cells.len();
    assert_eq!(n("sweep-smoke.toml"), 3 * 2 * 2);
    assert_eq!(n("sweep-seeds.toml"), 3 * 10 * 3);
    assert_eq!(n("sweep-w.toml"), 7 * 10);
    // the w sweep shares its trainings at the profiles' w with the seed study
    let seeds = Grid::load(&dir.join("sweep-seeds.toml")).unwrap();
    let w = Grid::load(&dir.join("sweep-w.toml")).unwrap();
    let ids = |g: &Grid| -> std::collections::HashSet<String> {
        g.cells.iter().map(|c| c.train_id()).collect()
    };
    assert_eq!(ids(&seeds).intersection(&ids(&w)).count(), 3 * 10);
}

#[test]
fn a_sweep_can_add_the_protocols_simulation_row() {
    let tmp = tempfile::tempdir().unwrap();
    let grid_path = tmp.path().join("protocol.toml");
    std::fs::write(
        &grid_path,
        format!(
            r#"
[base]
dataset = "{}"
profile = "flex"
[base.train.train]
epochs = 20
log_every = 10
checkpoint_every = 10
[base.simulate]
steps = 20
preroll = 8
seeds = 1
protocol_seeds = 1
[base.simulate.regressor]
window = 6
iterations = 3
"#,
            dataset().display()
        ),
    )
    .unwrap();
    let grid = Grid::load(&grid_path).unwrap();
    let out = tmp.path().join("out");
    let mut opts = RunOptions::new(&out);
    opts.progress = false;
    let r = run_grid(&grid, &opts).unwrap();
    assert!(r.failed.is_empty(), "{:?}", r.failed);
    let res: experiment::sweep::jobs::SimResults = serde_json::from_str(
        &std::fs::read_to_string(sim_dir(&out, &grid.cells[0].job_id()).join("results.json"))
            .unwrap(),
    )
    .unwrap();
    let p = res.protocol.expect("protocol row");
    assert_eq!((p.seeds, p.pairs.len()), (1, 6));
    for v in [p.p_i, p.p_b, p.p_i_after, p.p_b_after] {
        assert!((0.0..=1.0).contains(&v), "{p:?}");
    }
    summarize(&out).unwrap();
    let per_seed = std::fs::read_to_string(out.join("per_seed.csv")).unwrap();
    assert!(per_seed
        .lines()
        .next()
        .unwrap()
        .ends_with("protocol_p_b_after"));
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("protocol p(I) / p(B) after"), "{summary}");
}
