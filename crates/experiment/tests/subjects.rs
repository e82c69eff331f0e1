//! `experiment::sweep::subjects` end to end on a tiny sweep: the runner reproduces the
//! sweep's own human trials for the default human, writes every cell, the effort
//! decomposition adds up to Table III's effort, a rerun skips finished cells and a lost cell
//! is rerun to the same bytes.

use experiment::sim::human::population::{Population, PopulationSpec, Ranges};
use experiment::sim::human::HumanConfig;
use experiment::sweep::jobs::{sim_dir, SimResults};
use experiment::sweep::subjects::{find_models, run_subjects, SubjectsConfig};
use experiment::sweep::{run_grid, Grid, RunOptions};
use std::path::PathBuf;

fn dataset() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/primitives")
}

fn rows(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

/// A sweep of the three profiles of training seed 1, tiny (10 epochs, 12 steps), with the
/// given preroll and regression window, run into `tmp/sweep`.
fn tiny_sweep(tmp: &std::path::Path, preroll: usize, window: usize) -> PathBuf {
    let grid_path = tmp.join("tiny.toml");
    std::fs::write(
        &grid_path,
        format!(
            r#"
[base]
dataset = "{}"
[base.train.train]
epochs = 10
log_every = 10
checkpoint_every = 10
[base.simulate]
steps = 12
preroll = {preroll}
seeds = 1
protocol_trials = 3
[base.simulate.regressor]
window = {window}
iterations = 2

[axes]
profile = ["rigid", "mod", "flex"]
"train.seed" = [1]
"#,
            dataset().display()
        ),
    )
    .unwrap();
    let grid = Grid::load(&grid_path).unwrap();
    let sweep = tmp.join("sweep");
    let mut opts = RunOptions::new(&sweep);
    opts.jobs = 2;
    opts.progress = false;
    let r = run_grid(&grid, &opts).unwrap();
    assert!(r.failed.is_empty(), "{:?}", r.failed);
    sweep
}

/// `sweep predictors` on a finished sweep: one row per selected job with its grid values, one
/// prior sigma per layer and the a-update, all finite, the a-update positive.
#[test]
fn predictors_measure_every_selected_job() {
    use experiment::sweep::predictors::run_predictors;
    let tmp = tempfile::tempdir().unwrap();
    let sweep = tiny_sweep(tmp.path(), 6, 6);
    let out = tmp.path().join("p.csv");
    assert_eq!(run_predictors(&sweep, &[], &out, 2).unwrap(), 3);
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(
        text.lines().next(),
        Some("job_id,train_id,profile,train.seed,sigma_p_0,sigma_p_1,a_update")
    );
    let rows = rows(&text);
    assert_eq!(rows.len(), 3);
    for r in &rows {
        let v: Vec<f64> = r[4..].iter().map(|x| x.parse().unwrap()).collect();
        assert!(v.iter().all(|x| x.is_finite() && *x > 0.0), "{r:?}");
    }
    let sel = [("profile".to_string(), "rigid".to_string())];
    assert_eq!(run_predictors(&sweep, &sel, &out, 1).unwrap(), 1);
    let short = [("simulate.preroll".to_string(), "1".to_string())];
    let err = run_predictors(&sweep, &short, &out, 1)
        .unwrap_err()
        .to_string();
    assert!(err.contains("no finished job"), "{err}");
}

#[test]
fn subjects_rerun_the_sweeps_human_trials_per_subject_and_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let sweep = tiny_sweep(tmp.path(), 4, 6);

    // Two subjects; the first is given the default human, whose trials the sweep ran.
    let mut pop = PopulationSpec {
        subjects: 2,
        seed: 5,
        ranges: Ranges::default(),
    }
    .draw()
    .unwrap();
    pop.subject[0].human = HumanConfig::default();
    let pop_path = tmp.path().join("population.toml");
    std::fs::write(&pop_path, pop.to_toml()).unwrap();
    assert_eq!(Population::load(&pop_path).unwrap(), pop);

    let out = tmp.path().join("subjects");
    let cfg = SubjectsConfig {
        population: pop_path,
        sweep: sweep.clone(),
        select: vec![],
        seeds: vec![1],
        out: out.clone(),
        threads: 2,
    };
    let models = find_models(&sweep, &[], &[1]).unwrap();
    assert_eq!(models.len(), 3);
    let rep = run_subjects(&cfg).unwrap();
    assert_eq!((rep.ran, rep.skipped), (6, 0));
    let trials_text = std::fs::read_to_string(out.join("trials.csv")).unwrap();
    let trials = rows(&trials_text);
    assert_eq!(trials.len(), 2 * 3 * 6 * 3);

    // Subject 1 (the default human) reproduces the sweep's human trials exactly.
    let mut checked = 0;
    for m in &models {
        let res: SimResults = serde_json::from_str(
            &std::fs::read_to_string(sim_dir(&sweep, &m.job_id).join("results.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(res.human_trials.len(), 18);
        for h in &res.human_trials {
            let row = trials
                .iter()
                .find(|r| {
                    r[0] == "1"
                        && r[2] == m.profile
                        && r[3] == h.intention
                        && r[4] == h.target
                        && r[5] == h.trial.to_string()
                })
                .unwrap();
            assert_eq!(row[6], h.seed.to_string());
            assert_eq!(row[7].parse::<f64>().unwrap(), h.p_i, "{row:?}");
            assert_eq!(row[9].parse::<f64>().unwrap(), h.effort_mean, "{row:?}");
            checked += 1;
        }
    }
    assert_eq!(checked, 54);
    // Subject 2 is another human: its efforts differ.
    let effort = |s: &str| -> Vec<f64> {
        trials
            .iter()
            .filter(|r| r[0] == s)
            .map(|r| r[9].parse().unwrap())
            .collect()
    };
    assert_ne!(effort("1"), effort("2"));

    // The decomposition: per (cell, trial) the joints' |tau_ext_hat| sums over the 6
    // pairings, divided by the steps, give the 6 trials' mean effort.
    let joints = rows(&std::fs::read_to_string(out.join("joints.csv")).unwrap());
    assert_eq!(joints.len(), 2 * 3 * 3 * 12);
    for s in ["1", "2"] {
        for m in &models {
            for t in ["1", "2", "3"] {
                let key = |r: &Vec<String>| r[0] == s && r[2] == m.profile && r[3] == t;
                let sel: Vec<&Vec<String>> = joints.iter().filter(|r| key(r)).collect();
                assert_eq!(sel.len(), 12);
                let f = |r: &Vec<String>, i: usize| r[i].parse::<f64>().unwrap();
                let steps = f(sel[0], 5) + f(sel[0], 6);
                assert_eq!(steps, 6.0 * 12.0);
                let hat: f64 = sel.iter().map(|r| f(r, 7) + f(r, 8)).sum::<f64>() / steps;
                let tr: Vec<f64> = trials
                    .iter()
                    .filter(|r| r[0] == s && r[2] == m.profile && r[5] == t)
                    .map(|r| r[9].parse().unwrap())
                    .collect();
                let mean = tr.iter().sum::<f64>() / tr.len() as f64;
                assert!((hat - mean).abs() < 1e-9 * mean.max(1.0), "{hat} vs {mean}");
                let applied: f64 = sel.iter().map(|r| f(r, 9) + f(r, 10)).sum();
                assert!(applied > 0.0, "the human applies torque");
            }
        }
    }
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["status"], "done");
    assert_eq!(manifest["models"].as_array().unwrap().len(), 3);
    let subjects = std::fs::read_to_string(out.join("subjects.csv")).unwrap();
    assert!(subjects.starts_with("subject,stiffness_scale,max_force"));
    assert_eq!(subjects.lines().count(), 3);

    // A rerun skips every cell; a lost cell is rerun to the same bytes.
    let rep = run_subjects(&cfg).unwrap();
    assert_eq!((rep.ran, rep.skipped), (0, 6));
    std::fs::remove_file(out.join("cells/s02_seed1_mod.csv")).unwrap();
    let rep = run_subjects(&cfg).unwrap();
    assert_eq!((rep.ran, rep.skipped), (1, 5));
    assert_eq!(
        std::fs::read_to_string(out.join("trials.csv")).unwrap(),
        trials_text
    );

    // A selection that leaves a profile out is an error naming the sweep's directory.
    let e = find_models(&sweep, &[("profile".into(), "rigid".into())], &[1])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("sim") && e.contains("no finished job for seed 1, profile mod"),
        "{e}"
    );
    let e = find_models(&sweep, &[], &[2]).unwrap_err().to_string();
    assert!(e.contains("seed 2"), "{e}");
}
