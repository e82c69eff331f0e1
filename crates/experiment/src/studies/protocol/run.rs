//! Running the protocol: every profile, pairing and trial on the worker pool, the report.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use mtrnn_cells::model_file::Model;

use crate::data::dataset::Dataset;
use crate::error::Error;
use crate::io::run::RunDir;
use crate::jobs::models::{check_model_fits, load_run_model};
use crate::jobs::pool::par_map;
use crate::observer::Observer;
use crate::paper::Profile;
use crate::sim::record::RecordPlan;

use super::figure::fig8;
use super::output::{tables, write_trials_csv};
use crate::paper::PAIRINGS;
use hri_sim::trial::run_trial_recorded;
use hri_sim::trial::ProtocolConfig;
use hri_sim::trial::{trial_seed, TrialKind, TrialSpec, TrialSummary, TrialTrace};

/// Outcome of [`run_protocol`].
#[derive(Debug, Clone)]
pub struct ProtocolReport {
    /// The tables in markdown, side by side with the paper's numbers.
    pub markdown: String,
    /// The run directory.
    pub out: PathBuf,
}

/// Mean over pairings of the summaries of (profile, trial); trial 0 is the simulation row.
pub(super) fn cell(
    traces: &[(TrialTrace, TrialSummary)],
    profile: usize,
    trial: usize,
) -> [f64; 4] {
    let sel: Vec<&TrialSummary> = traces
        .iter()
        .filter(|(t, _)| t.profile == profile && t.trial == trial)
        .map(|(_, s)| s)
        .collect();
    let n = sel.len().max(1) as f64;
    [
        sel.iter().map(|s| s.p_i).sum::<f64>() / n,
        sel.iter().map(|s| s.p_b).sum::<f64>() / n,
        sel.iter().map(|s| s.effort_mean).sum::<f64>() / n,
        sel.iter().map(|s| s.effort_sd).sum::<f64>() / n,
    ]
}

/// The protocol: trains the observer on `dataset`, loads `runs/train-{rigid,mod,flex}`, runs
/// every (profile, pairing, trial) and the playback simulations, and writes into the run
/// directory `out` (manifest, `observer.json`, `trials.csv`, `summary.csv`, `table2.csv`,
/// `table3.csv`, `tables.md`) and Fig. 8 (`fig8_pca.{png,svg}`) with copies of the tables
/// (`protocol_table2.csv`, `protocol_table3.csv`, `protocol_tables.md`) into `figures`.
pub fn run_protocol(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    figures: &Path,
    cfg: &ProtocolConfig,
) -> Result<ProtocolReport, Error> {
    run_protocol_recorded(runs, dataset, out, figures, cfg, None)
}

/// [`run_protocol`], recording the trials `plan` selects as `<dir>/<profile>_<IH>_<trial>.mcap`
/// (`sim` for the playback simulation; `docs/recordings.md`).
pub fn run_protocol_recorded(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    figures: &Path,
    cfg: &ProtocolConfig,
    plan: Option<&RecordPlan>,
) -> Result<ProtocolReport, Error> {
    cfg.validate()?;
    let robot = cfg.robot()?;
    let n_learned = robot.n_learned();
    if let Some(p) = plan {
        if p.robot.is_some() && p.robot != cfg.robot {
            return Err(Error::from(hri_sim::Error::Value {
                what: "the recording plan's robot".into(),
                why: format!(
                    "{:?} is not the protocol's {:?} (config key `robot`)",
                    p.robot, cfg.robot
                ),
            }));
        }
        let trials: Vec<(&str, &str, &str, usize)> = Profile::ALL
            .iter()
            .flat_map(|p| {
                let name = p.name();
                PAIRINGS
                    .iter()
                    .flat_map(move |(i, h)| (0..=cfg.trials).map(move |t| (name, *i, *h, t)))
            })
            .collect();
        p.select.check_against("protocol", "trial", &trials)?;
        p.create_dir()?;
    }
    let ds = Dataset::load(dataset)?;
    crate::data::panda::check_dataset_robot(&ds, dataset, &robot)?;
    let (observer, obs_report) = Observer::train(&ds, &cfg.observer)?;
    let labels: Vec<String> = observer.labels().to_vec();
    let primitives: Vec<Vec<f64>> = labels
        .iter()
        .map(|l| {
            ds.sequence(l).map(|s| s.values().to_vec()).ok_or_else(|| {
                Error::missing(&dataset.display().to_string(), format!("sequence '{l}'"))
            })
        })
        .collect::<Result<_, _>>()?;
    let models: Vec<Model> = Profile::ALL
        .iter()
        .map(|p| load_run_model(&runs.join(format!("train-{p}"))))
        .collect::<Result<_, _>>()?;
    for (m, p) in models.iter().zip(Profile::ALL) {
        check_model_fits(m, &runs.join(format!("train-{p}/model.bin")), &ds, dataset)?;
    }
    let index = |names: &[String], l: &str, what: &str| {
        names
            .iter()
            .position(|n| n == l)
            .ok_or_else(|| Error::missing(what, format!("primitive '{l}'")))
    };
    // A protocol run is deterministic from its config: a new run replaces an old one.
    if out.join(crate::io::run::MANIFEST_FILE).exists() {
        std::fs::remove_file(out.join(crate::io::run::MANIFEST_FILE)).map_err(Error::io(out))?;
    }
    let config = serde_json::to_value(cfg).expect("a config serialises");
    let config_json = config.to_string();
    let mut run = RunDir::create(out, config, cfg.seed)?;
    // From here on a failure is recorded in the manifest (status failed, the error).
    let result = (|| -> Result<String, Error> {
        observer.save(&run.file("observer.json")?)?;
        run.write_json("observer_report.json", &obs_report)?;

        // (profile, pairing, trial); trial 0 = playback simulation.
        let jobs: Vec<(usize, usize, usize)> = (0..Profile::ALL.len())
            .flat_map(|p| {
                (0..PAIRINGS.len()).flat_map(move |k| (0..=cfg.trials).map(move |t| (p, k, t)))
            })
            .collect();
        let bar = ProgressBar::new(jobs.len() as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "protocol [{bar:40}] {pos}/{len} trials, {elapsed} (eta {eta})",
            )
            .expect("a valid template")
            .progress_chars("=> "),
        );
        let traces = par_map(
            &jobs,
            cfg.threads,
            |&(p, k, t)| {
                let (il, hl) = PAIRINGS[k];
                let intention = index(&models[p].labels, il, "model")?;
                let target = index(&labels, hl, "observer")?;
                let kind = if t == 0 {
                    TrialKind::Playback
                } else {
                    TrialKind::Human
                };
                let seed = trial_seed(cfg.seed, p, k, t);
                let spec = TrialSpec {
                    intention,
                    target,
                    kind,
                    trial: t,
                    seed,
                };
                let probe = match plan {
                    Some(r) if r.select.contains(Profile::ALL[p].name(), il, hl, t) => {
                        let tname = if t == 0 {
                            "sim".to_string()
                        } else {
                            t.to_string()
                        };
                        let mut meta = BTreeMap::new();
                        meta.insert("manifest".into(), config_json.clone());
                        meta.insert("study".into(), "protocol".into());
                        meta.insert("profile".into(), Profile::ALL[p].name().into());
                        meta.insert("intention".into(), il.into());
                        meta.insert("target".into(), hl.into());
                        meta.insert("trial".into(), t.to_string());
                        meta.insert("seed".into(), seed.to_string());
                        meta.insert(
                            "trials_csv".into(),
                            out.join("trials.csv").display().to_string(),
                        );
                        let name = format!("{}_{il}{hl}_{tname}", Profile::ALL[p].name());
                        Some(r.start_on(&robot, &name, n_learned, meta)?)
                    }
                    _ => None,
                };
                let steps =
                    run_trial_recorded(&models[p], &observer, &primitives, spec, cfg, probe)?;
                Ok(TrialTrace {
                    profile: p,
                    pairing: k,
                    trial: t,
                    seed,
                    steps,
                })
            },
            || bar.inc(1),
        )?;
        bar.finish();
        let summarised: Vec<(TrialTrace, TrialSummary)> = traces
            .into_iter()
            .map(|t| {
                let target = index(&labels, PAIRINGS[t.pairing].1, "observer")?;
                let from = if t.trial == 0 {
                    cfg.playback_preroll
                } else {
                    0
                };
                let s = t.summary_from(target, from);
                Ok((t, s))
            })
            .collect::<Result<_, Error>>()?;

        write_trials_csv(&run, &summarised, &labels)?;
        let md = tables(&run, &summarised, cfg, obs_report.test_accuracy)?;
        fig8(&summarised, &labels, cfg, figures)?;
        run.write_bytes("tables.md", md.as_bytes())?;
        for name in ["table2.csv", "table3.csv"] {
            let bytes = std::fs::read(out.join(name)).map_err(Error::io(&out.join(name)))?;
            let dst = figures.join(format!("protocol_{name}"));
            crate::io::atomic::write_atomic(&dst, &bytes).map_err(Error::io(&dst))?;
        }
        let dst = figures.join("protocol_tables.md");
        crate::io::atomic::write_atomic(&dst, md.as_bytes()).map_err(Error::io(&dst))?;
        Ok(md)
    })();
    let md = match result {
        Ok(md) => md,
        Err(e) => {
            let _ = run.fail(&e.to_string());
            return Err(e);
        }
    };
    run.finish()?;
    Ok(ProtocolReport {
        markdown: md,
        out: out.to_path_buf(),
    })
}
