//! `cargo xtask predictors`: the regression-time predictors of compliance (issue 23 section 3,
//! `docs/fidelity-plan.md` section 7) for every finished simulate job of a sweep: the prior's
//! sigma where the evidence changes and the size of the first window's a-updates
//! ([`crate::studies::simulate::model_predictors`]), with the job's own simulate settings
//! (preroll, regression seeds, regressor), on its trained model read in place.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::Error;
use crate::io::atomic::write_atomic;
use crate::jobs::models::load_run_model;
use crate::jobs::pool::par_map;
use crate::studies::simulate::{model_predictors, recordings};
use crate::sweep::jobs::{train_dir, JobManifest, JobStatus, Stage, MANIFEST};
use crate::sweep::SimulateConfig;

/// One finished simulate job of the sweep: its manifest and its simulate stage.
struct Job {
    manifest: JobManifest,
    simulate: SimulateConfig,
}

fn bad(what: &Path, why: impl Into<String>) -> Error {
    Error::value(&what.display().to_string(), why.into())
}

/// The finished simulate jobs of `sweep` whose grid values match every `select` pair, in the
/// order of their directories' names. A manifest that does not parse is an error naming it.
fn jobs(sweep: &Path, select: &[(String, String)]) -> Result<Vec<Job>, Error> {
    let sim = sweep.join("sim");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&sim)
        .map_err(Error::io(&sim))?
        .filter_map(|e| e.ok().map(|e| e.path().join(MANIFEST)))
        .filter(|p| p.is_file())
        .collect();
    paths.sort();
    let mut out = Vec::new();
    for path in paths {
        let text = std::fs::read_to_string(&path).map_err(Error::io(&path))?;
        let manifest: JobManifest =
            serde_json::from_str(&text).map_err(|e| bad(&path, e.to_string()))?;
        if manifest.stage != Stage::Simulate || manifest.status != JobStatus::Done {
            continue;
        }
        if !select
            .iter()
            .all(|(k, v)| manifest.values.get(k) == Some(v))
        {
            continue;
        }
        let simulate: SimulateConfig = serde_json::from_value(manifest.config["simulate"].clone())
            .map_err(|e| bad(&path, format!("config.simulate: {e}")))?;
        out.push(Job { manifest, simulate });
    }
    Ok(out)
}

/// Measures the predictors of every selected job of `sweep` with `threads` workers and writes
/// them to `out` (CSV, atomically): `job_id`, `train_id`, the grid values, `sigma_p_<k>` per
/// layer and `a_update`. Returns the number of jobs.
pub fn run_predictors(
    sweep: &Path,
    select: &[(String, String)],
    out: &Path,
    threads: usize,
) -> Result<usize, Error> {
    let jobs = jobs(sweep, select)?;
    if jobs.is_empty() {
        return Err(bad(
            &sweep.join("sim"),
            format!("no finished job with {select:?}"),
        ));
    }
    let keys: Vec<String> = jobs[0].manifest.values.keys().cloned().collect();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let rows = par_map(
        &jobs,
        threads,
        |j| {
            let m = &j.manifest;
            let model = load_run_model(&train_dir(sweep, &m.train_id).join("run"))?;
            let dataset = m.config["dataset"]
                .as_str()
                .unwrap_or(crate::io::DEFAULT_DATASET);
            let recorded = recordings(&model, Path::new(dataset))?;
            let s = &j.simulate;
            let pairs = s.intentions.pairs();
            let seeds = s.seed_base..s.seed_base + s.seeds;
            model_predictors(
                &model,
                &recorded,
                &pairs,
                s.preroll,
                seeds,
                &s.study_regressor(),
            )
        },
        || {
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            eprintln!("predictors: {n}/{} jobs", jobs.len());
        },
    )?;
    let layers = rows.iter().map(|r| r.sigma_p.len()).max().unwrap_or(0);
    let mut csv = String::from("job_id,train_id");
    for k in &keys {
        write!(csv, ",{k}").expect("a String");
    }
    for k in 0..layers {
        write!(csv, ",sigma_p_{k}").expect("a String");
    }
    csv.push_str(",a_update\n");
    for (j, r) in jobs.iter().zip(&rows) {
        let m = &j.manifest;
        write!(csv, "{},{}", m.job_id, m.train_id).expect("a String");
        for k in &keys {
            write!(csv, ",{}", m.values.get(k).map_or("", String::as_str)).expect("a String");
        }
        for s in &r.sigma_p {
            write!(csv, ",{s}").expect("a String");
        }
        writeln!(csv, ",{}", r.a_update).expect("a String");
    }
    write_atomic(out, csv.as_bytes()).map_err(Error::io(out))?;
    Ok(jobs.len())
}
