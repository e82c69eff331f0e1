//! Issue 12, sweeps at scale: job ids and seeds do not depend on sharding or axis order; the
//! shards partition the jobs; a shard killed by SIGKILL resumes and skips what it finished;
//! `merge` of a partial directory names the missing jobs; a sharded run merges to the same
//! bytes as the unsharded run; the protocol stage with the simulated human feeds Tables II/III.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use experiment::sweep::jobs::{
    read_manifest, shard_train_ids, sim_dir, train_dir, JobStatus, SimResults,
};
use experiment::sweep::{merge, run_grid, Grid, RunOptions};

fn dataset() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/primitives")
}

fn grid(text: &str) -> Grid {
    Grid::parse(text, Path::new("g.toml")).unwrap()
}

/// job id -> (training id, training seed, error-regression seeds, protocol seed base)
fn identities(g: &Grid) -> BTreeMap<String, (String, u64, Vec<u64>)> {
    g.cells
        .iter()
        .map(|c| {
            let s = &c.simulate;
            (
                c.job_id(),
                (
                    c.train_id(),
                    c.train.train.seed,
                    (s.seed_base..s.seed_base + s.seeds).collect(),
                ),
            )
        })
        .collect()
}

/// The jobs of shard (i, n): the cells whose training is in the shard.
fn shard_jobs(g: &Grid, shard: (usize, usize)) -> BTreeSet<String> {
    let ids = shard_train_ids(g, shard);
    g.cells
        .iter()
        .filter(|c| ids.binary_search(&c.train_id()).is_ok())
        .map(|c| c.job_id())
        .collect()
}

const AXES_A: &str = r#"
[base.simulate]
seed_base = 7
[axes]
profile = ["rigid", "mod", "flex"]
"train.seed" = [1, 2, 3]
"simulate.preroll" = [0, 20]
"simulate.regressor.w" = [1e-5, 1e-4]
[[exclude]]
profile = "rigid"
"simulate.preroll" = 20
[[include]]
"network.w" = 3e-3
"train.seed" = 4
"#;

// the same grid, axes and values written in another order
const AXES_B: &str = r#"
[axes]
"simulate.regressor.w" = [1e-4, 1e-5]
"simulate.preroll" = [20, 0]
"train.seed" = [3, 1, 2]
profile = ["flex", "rigid", "mod"]
[[include]]
"train.seed" = 4
"network.w" = 3e-3
[[exclude]]
"simulate.preroll" = 20
profile = "rigid"
[base.simulate]
seed_base = 7
"#;

#[test]
fn job_ids_and_seeds_do_not_depend_on_axis_order_or_sharding() {
    let (a, b) = (grid(AXES_A), grid(AXES_B));
    assert_eq!(a.cells.len(), 3 * 3 * 2 * 2 - 3 * 2 + 1);
    let (ia, ib) = (identities(&a), identities(&b));
    assert_eq!(ia, ib, "same jobs, same training ids and seeds");
    // the order of the cells differs, so the equality above is not trivial
    let order = |g: &Grid| g.cells.iter().map(|c| c.job_id()).collect::<Vec<_>>();
    assert_ne!(order(&a), order(&b));
    for (id, (_, train_seed, er)) in &ia {
        let c = a.cells.iter().find(|c| &c.job_id() == id).unwrap();
        assert_eq!(*train_seed, c.train.train.seed);
        assert_eq!(er.first(), Some(&7), "seeds from the config's seed_base");
    }
    // a job is in the same shard whatever the axis order
    for n in [1, 2, 3, 4, 7] {
        for i in 0..n {
            assert_eq!(shard_jobs(&a, (i, n)), shard_jobs(&b, (i, n)), "{i}/{n}");
        }
    }
    // every cell sharing a training id shares everything but the simulate stage
    let mut by_train: BTreeMap<String, BTreeSet<u64>> = BTreeMap::new();
    for (tid, seed, _) in ia.values() {
        by_train.entry(tid.clone()).or_default().insert(*seed);
    }
    assert!(by_train.values().all(|s| s.len() == 1));
    assert_eq!(
        by_train.len(),
        3 * 3 + 1,
        "one training per (profile, seed) + the include"
    );
}

#[test]
fn shards_partition_the_jobs_exactly_once() {
    let g = grid(AXES_A);
    let all: BTreeSet<String> = g.cells.iter().map(|c| c.job_id()).collect();
    assert_eq!(all.len(), g.cells.len(), "ids are distinct");
    for n in 1..=12 {
        let mut seen: Vec<String> = Vec::new();
        for i in 0..n {
            seen.extend(shard_jobs(&g, (i, n)));
        }
        let n_seen = seen.len();
        let set: BTreeSet<String> = seen.into_iter().collect();
        assert_eq!(n_seen, all.len(), "{n} shards: no job twice");
        assert_eq!(set, all, "{n} shards: every job once");
        // balanced by trainings: shard sizes differ by at most one training
        let sizes: Vec<usize> = (0..n).map(|i| shard_train_ids(&g, (i, n)).len()).collect();
        let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
        assert!(hi - lo <= 1, "{n} shards: {sizes:?}");
    }
}

/// A tiny grid: 2 trainings x 2 prerolls, short runs.
fn tiny_grid(dir: &Path, epochs: u64, extra: &str) -> PathBuf {
    let p = dir.join("tiny.toml");
    std::fs::write(
        &p,
        format!(
            r#"
[base]
dataset = "{}"
[base.train.train]
epochs = {epochs}
log_every = 10
checkpoint_every = 10
[base.simulate]
steps = 24
seeds = 1
[base.simulate.regressor]
window = 6
iterations = 3
[axes]
profile = ["rigid", "flex"]
"train.seed" = [1, 2]
"simulate.preroll" = [0, 8]
{extra}
"#,
            dataset().display()
        ),
    )
    .unwrap();
    p
}

fn opts(out: &Path, shard: (usize, usize)) -> RunOptions {
    let mut o = RunOptions::new(out);
    o.jobs = 2;
    o.progress = false;
    o.shard = shard;
    o
}

#[test]
fn sharded_runs_merge_to_the_bytes_of_the_unsharded_run_and_partial_merges_name_the_missing() {
    let tmp = tempfile::tempdir().unwrap();
    let g = Grid::load(&tiny_grid(tmp.path(), 30, "")).unwrap();
    assert_eq!(g.cells.len(), 8);

    // unsharded
    let one = tmp.path().join("one");
    let r = run_grid(&g, &opts(&one, (0, 1))).unwrap();
    assert!(r.failed.is_empty(), "{:?}", r.failed);
    let m1 = merge(&one).unwrap();
    assert_eq!((m1.jobs, m1.done, m1.missing.len()), (8, 8, 0));

    // three shards, run one after the other into one directory: a partial directory first
    let three = tmp.path().join("three");
    run_grid(&g, &opts(&three, (1, 3))).unwrap();
    let partial = merge(&three).unwrap();
    let in_shard = shard_jobs(&g, (1, 3));
    assert_eq!(partial.done, in_shard.len());
    let missing: BTreeSet<String> = partial.missing.iter().map(|m| m.job_id.clone()).collect();
    let expect: BTreeSet<String> = g
        .cells
        .iter()
        .map(|c| c.job_id())
        .filter(|id| !in_shard.contains(id))
        .collect();
    assert_eq!(
        missing, expect,
        "merge names exactly the jobs of the other shards"
    );
    assert!(partial
        .missing
        .iter()
        .all(|m| m.stage == "train" && m.status == "missing"));
    let md = std::fs::read_to_string(three.join("merged/summary.md")).unwrap();
    assert!(
        md.contains(&format!("{} job(s) without results", expect.len())),
        "{md}"
    );
    let mcsv = std::fs::read_to_string(three.join("merged/missing.csv")).unwrap();
    assert_eq!(mcsv.lines().count(), 1 + expect.len());
    for id in &expect {
        assert!(
            md.contains(id.as_str()) && mcsv.contains(id.as_str()),
            "{id}"
        );
    }
    run_grid(&g, &opts(&three, (0, 3))).unwrap();
    run_grid(&g, &opts(&three, (2, 3))).unwrap();
    let m3 = merge(&three).unwrap();
    assert_eq!((m3.done, m3.missing.len()), (8, 0));
    for f in ["results.csv", "summary.csv", "summary.md", "missing.csv"] {
        let a = std::fs::read(one.join("merged").join(f)).unwrap();
        let b = std::fs::read(three.join("merged").join(f)).unwrap();
        assert!(
            a == b,
            "merged/{f} differs between the sharded and the unsharded run"
        );
    }

    // the tidy table: one row per job and metric, the grid keys as columns
    let results = std::fs::read_to_string(one.join("merged/results.csv")).unwrap();
    let header: Vec<&str> = results.lines().next().unwrap().split(',').collect();
    assert_eq!(
        header,
        [
            "job_id",
            "train_id",
            "profile",
            "simulate.preroll",
            "train.seed",
            "w",
            "metric",
            "value"
        ]
    );
    let metric_col = header.iter().position(|c| *c == "metric").unwrap();
    let mut per_job: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for l in results.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f.len(), header.len(), "{l}");
        assert!(
            per_job
                .entry(f[0].into())
                .or_default()
                .insert(f[metric_col].into()),
            "one row per job and metric: {l}"
        );
    }
    assert_eq!(per_job.len(), 8);
    for ms in per_job.values() {
        for m in [
            "train.recon",
            "train.kl",
            "train.gen_mse",
            "sim.p_i_after",
            "sim.switch_frac",
        ] {
            assert!(ms.contains(m), "{m} in {ms:?}");
        }
    }
    // the per-cell summary: 2 profiles x 2 prerolls, n = 2 training seeds, a CI around the mean
    let summary = std::fs::read_to_string(one.join("merged/summary.csv")).unwrap();
    let h: Vec<&str> = summary.lines().next().unwrap().split(',').collect();
    let col = |n: &str| h.iter().position(|c| *c == n).unwrap();
    let recon: Vec<Vec<&str>> = summary
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[col("metric")] == "train.recon")
        .collect();
    assert_eq!(recon.len(), 4);
    for f in &recon {
        assert_eq!(f[col("n")], "2");
        let (lo, m, hi): (f64, f64, f64) = (
            f[col("ci95_lo")].parse().unwrap(),
            f[col("mean")].parse().unwrap(),
            f[col("ci95_hi")].parse().unwrap(),
        );
        assert!(lo < m && m < hi, "{f:?}");
    }
    // figures: a metric against the swept preroll (one line per profile), a heat map
    for f in [
        "vs_simulate_preroll.png",
        "heatmap_profile_x_simulate_preroll.png",
    ] {
        assert!(
            std::fs::metadata(one.join("merged").join(f)).unwrap().len() > 1000,
            "{f}"
        );
    }
    // no host or time in the merged tables
    let host = std::fs::read_to_string("/etc/hostname").unwrap_or_default();
    if !host.trim().is_empty() {
        assert!(!results.contains(host.trim()) && !summary.contains(host.trim()));
    }
}

/// Runs as the child of [`a_killed_shard_resumes_and_skips_what_it_finished`] when
/// `SWEEP_KILL_CHILD` names a grid and output directory; otherwise does nothing.
#[test]
fn kill_child() {
    let (Ok(g), Ok(out)) = (
        std::env::var("SWEEP_KILL_CHILD_GRID"),
        std::env::var("SWEEP_KILL_CHILD_OUT"),
    ) else {
        return;
    };
    let g = Grid::load(Path::new(&g)).unwrap();
    let mut o = opts(Path::new(&out), (0, 1));
    o.jobs = 1;
    run_grid(&g, &o).unwrap();
}

#[test]
fn a_killed_shard_resumes_and_skips_what_it_finished() {
    let tmp = tempfile::tempdir().unwrap();
    let gp = tiny_grid(tmp.path(), 1500, "");
    let g = Grid::load(&gp).unwrap();
    let out = tmp.path().join("out");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "kill_child",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env("SWEEP_KILL_CHILD_GRID", &gp)
        .env("SWEEP_KILL_CHILD_OUT", &out)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // one training at a time (jobs = 1): kill once a training is done and the next one has
    // written a checkpoint
    let mut tids: Vec<String> = g.cells.iter().map(|c| c.train_id()).collect();
    tids.sort();
    tids.dedup();
    let t0 = Instant::now();
    let (done_tid, killed_tid) = loop {
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "no checkpoint in time"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the child finished before it could be killed"
        );
        let done: Vec<&String> = tids
            .iter()
            .filter(|t| {
                read_manifest(&train_dir(&out, t)).is_some_and(|m| m.status == JobStatus::Done)
            })
            .collect();
        let resuming = tids
            .iter()
            .find(|t| !done.contains(t) && train_dir(&out, t).join("run/checkpoint.bin").exists());
        if let (Some(d), Some(k)) = (done.first(), resuming) {
            break ((*d).clone(), k.clone());
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let killed = read_manifest(&train_dir(&out, &killed_tid)).unwrap();
    assert_eq!(killed.status, JobStatus::Running, "killed mid-training");
    let sims_done: BTreeSet<String> = g
        .cells
        .iter()
        .filter(|c| c.train_id() == done_tid)
        .map(|c| c.job_id())
        .filter(|id| read_manifest(&sim_dir(&out, id)).is_some_and(|m| m.status == JobStatus::Done))
        .collect();

    // the shard again: finished work is skipped, the killed training resumes from its checkpoint
    let r = run_grid(&g, &opts(&out, (0, 1))).unwrap();
    assert!(r.failed.is_empty(), "{:?}", r.failed);
    assert!(r.train_skipped >= 1, "{r:?}");
    assert_eq!(r.trained + r.train_skipped, tids.len());
    assert_eq!(r.sim_skipped, sims_done.len(), "{r:?}");
    assert_eq!(r.simulated + r.sim_skipped, g.cells.len());
    let d = read_manifest(&train_dir(&out, &done_tid)).unwrap();
    assert_eq!(
        (d.status, d.attempts),
        (JobStatus::Done, 1),
        "not trained again"
    );
    let k = read_manifest(&train_dir(&out, &killed_tid)).unwrap();
    assert_eq!((k.status, k.attempts), (JobStatus::Done, 2), "resumed");
    let log = std::fs::read_to_string(train_dir(&out, &killed_tid).join("run/log.csv")).unwrap();
    let epochs: Vec<u64> = log
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(
        epochs,
        (1..=150).map(|k| k * 10).collect::<Vec<_>>(),
        "log complete, no repeats"
    );
    for id in &sims_done {
        assert_eq!(
            read_manifest(&sim_dir(&out, id)).unwrap().attempts,
            1,
            "{id} not rerun"
        );
    }
    assert_eq!(merge(&out).unwrap().missing.len(), 0);
}

#[test]
fn the_protocol_stage_gives_table_2_and_3_metrics() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("protocol.toml");
    std::fs::write(
        &p,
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
steps = 12
preroll = 4
seeds = 1
protocol_seeds = 1
protocol_trials = 2
[base.simulate.regressor]
window = 4
iterations = 2
[axes]
"simulate.human.max_force" = [6.0, 3.0]
"#,
            dataset().display()
        ),
    )
    .unwrap();
    let g = Grid::load(&p).unwrap();
    assert_eq!(g.cells.len(), 2);
    assert_eq!(g.cells[0].train_id(), g.cells[1].train_id(), "one training");
    let out = tmp.path().join("out");
    let r = run_grid(&g, &opts(&out, (0, 1))).unwrap();
    assert!(r.failed.is_empty(), "{:?}", r.failed);
    assert_eq!(r.trained, 1);
    for c in &g.cells {
        let res: SimResults = serde_json::from_str(
            &std::fs::read_to_string(sim_dir(&out, &c.job_id()).join("results.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(res.human_trials.len(), 6 * 2, "6 pairings x trials 1, 2");
        for t in &res.human_trials {
            assert!((1..=2).contains(&t.trial));
            assert!((0.0..=1.0).contains(&t.p_i) && (0.0..=1.0).contains(&t.p_b));
            assert!(t.effort_mean.is_finite() && t.effort_mean >= 0.0, "{t:?}");
        }
        assert!(res.protocol.is_some());
    }
    let m = merge(&out).unwrap();
    assert_eq!(m.missing.len(), 0);
    let results = std::fs::read_to_string(out.join("merged/results.csv")).unwrap();
    for metric in [
        "protocol.sim.p_i",
        "protocol.sim.p_b",
        "protocol.trial1.p_i",
        "protocol.trial2.p_b",
        "protocol.human.p_i",
        "protocol.human.p_b",
        "protocol.human.effort",
    ] {
        assert!(results.contains(&format!(",{metric},")), "{metric}");
    }
    assert!(m.markdown.contains("Table III effort"), "{}", m.markdown);
    // a grid without the human keys keeps its ids: the keys are left out of the config
    let plain = grid("[axes]\n\"train.seed\" = [1]\n");
    let cfg = plain.cells[0].config().to_string();
    assert!(
        !cfg.contains("protocol_trials") && !cfg.contains("human"),
        "{cfg}"
    );
    // and bad values name the key
    let e = Grid::parse(
        "[base.simulate]\nprotocol_trials = 4\n",
        Path::new("bad.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("bad.toml") && e.contains("protocol_trials"),
        "{e}"
    );
    let e = Grid::parse(
        "[axes]\n\"simulate.human.max_forse\" = [1.0]\n",
        Path::new("bad.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("simulate.human.max_forse") && e.contains("unknown key"),
        "{e}"
    );
}
