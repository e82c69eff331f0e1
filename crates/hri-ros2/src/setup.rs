//! The inputs of one protocol trial over DDS (`cargo xtask ros trial`), loaded and checked in
//! one place before anything runs: the command-line values, the memory the trial's records
//! need, the data set, the model and whether the model fits the data set (the check
//! `eval`, `simulate` and `protocol` make, `hri_sim::models::check_model_fits`).

use std::path::Path;

use hri_sim::data::dataset::Dataset;
use hri_sim::models::check_model_fits;
use hri_sim::observer::{Observer, ObserverConfig};
use hri_sim::trial::{trial_seed, ProtocolConfig, TrialKind, TrialSpec};
use mtrnn_cells::model_file::Model;

use crate::Ros2Error;

/// Human trials per pairing in the protocol (paper, Sec. IV-B): `--trial` is 1..=3.
pub const TRIALS: usize = 3;

/// The values of `ros trial` (as given on the command line).
#[derive(Clone, Debug)]
pub struct TrialArgs<'a> {
    /// The trained model file.
    pub model: &'a Path,
    /// The data set of the primitives.
    pub dataset: &'a Path,
    /// The robot's intention: a sequence label of the model.
    pub intention: &'a str,
    /// The human's target: a primitive of the data set.
    pub target: &'a str,
    /// The human's trial, 1..=[`TRIALS`].
    pub trial: usize,
    /// Network steps.
    pub steps: usize,
    /// The robot's description file (docs/robots.md); none: the bundled Torobo.
    pub robot: Option<&'a Path>,
    /// A protocol config file (TOML, keys of `ProtocolConfig`: the human, the plant, the
    /// controller, the regressor) over the robot's defaults; `steps` replaces its `steps`.
    pub config: Option<&'a Path>,
}

/// A trial ready to run in process and over DDS.
pub struct TrialSetup {
    /// The model.
    pub model: Model,
    /// The observer, trained on the data set.
    pub observer: Observer,
    /// The primitives in the observer's order, `T x` (the robot's learned joints) each.
    pub primitives: Vec<Vec<f64>>,
    /// The trial.
    pub spec: TrialSpec,
    /// The index of the intention's primitive in the observer's order.
    pub own: usize,
    /// The protocol configuration (the defaults of the robot, [`ProtocolConfig::for_robot`],
    /// with `steps` and no playback preroll), validated: [`ProtocolConfig::robot`] is the
    /// trial's robot.
    pub cfg: ProtocolConfig,
}

fn arg(key: &str, value: impl std::fmt::Display, why: impl std::fmt::Display) -> Ros2Error {
    Ros2Error::config(key, format!("{value}: {why}"))
}

impl TrialSetup {
    /// Checks `a` and loads what the trial needs; the cheap checks come first, the observer's
    /// training last. Errors name the option and its value, or the file.
    pub fn load(a: &TrialArgs<'_>) -> Result<TrialSetup, Ros2Error> {
        if !(1..=TRIALS).contains(&a.trial) {
            return Err(arg(
                "--trial",
                a.trial,
                format!("must be in 1..={TRIALS} (the human's trials of a pairing)"),
            ));
        }
        if a.steps == 0 {
            return Err(arg("--steps", 0, "a trial needs at least one network step"));
        }
        hri_sim::io::memory::check(
            || format!("--steps {}: the records of the trial's steps", a.steps),
            hri_sim::io::memory::dds_trial_bytes(a.steps),
        )
        .map_err(|e| Ros2Error::component("trial", e))?;
        // A human trial plays nothing back: no preroll (which must be shorter than the run).
        let base = match (a.config, a.robot) {
            (Some(c), r) => ProtocolConfig::from_toml_file_on(c, r)
                .map_err(|e| Ros2Error::config("--config", e.to_string()))?,
            (None, Some(p)) => ProtocolConfig::for_robot(p)
                .map_err(|e| Ros2Error::config("--robot", format!("{}: {e}", p.display())))?,
            (None, None) => ProtocolConfig::default(),
        };
        let cfg = ProtocolConfig {
            steps: a.steps,
            playback_preroll: 0,
            ..base
        };
        cfg.check().map_err(|e| {
            if e.key == "steps" {
                arg("--steps", a.steps, e.why)
            } else {
                Ros2Error::ConfigValue(e)
            }
        })?;
        let ds = Dataset::load(a.dataset).map_err(|e| Ros2Error::component("data set", e))?;
        let model = crate::config::load_model(a.model)?;
        check_model_fits(&model, a.model, &ds, a.dataset)
            .map_err(|e| Ros2Error::component("model", e))?;
        let intention = model
            .labels
            .iter()
            .position(|l| l == a.intention)
            .ok_or_else(|| {
                arg(
                    "--intention",
                    a.intention,
                    format!(
                        "{} has no sequence of that label (has {})",
                        a.model.display(),
                        model.labels.join(", ")
                    ),
                )
            })?;
        let in_data = |key: &str, label: &str| {
            if ds.sequence(label).is_none() {
                return Err(arg(
                    key,
                    label,
                    format!(
                        "the data set {} has no primitive of that label (has {})",
                        a.dataset.display(),
                        ds.labels().join(", ")
                    ),
                ));
            }
            Ok(())
        };
        in_data("--target", a.target)?;
        in_data("--intention", a.intention)?;
        let (observer, _) = Observer::train(&ds, &ObserverConfig::default())
            .map_err(|e| Ros2Error::component("observer", e))?;
        let class = |key: &str, l: &str| {
            observer
                .labels()
                .iter()
                .position(|x| x == l)
                .ok_or_else(|| arg(key, l, "the observer has no class of that label"))
        };
        let target = class("--target", a.target)?;
        let own = class("--intention", a.intention)?;
        let primitives = observer
            .labels()
            .iter()
            .map(|l| {
                ds.sequence(l).map(|s| s.values().to_vec()).ok_or_else(|| {
                    Ros2Error::component(
                        "data set",
                        format!("{}: no primitive '{l}'", a.dataset.display()),
                    )
                })
            })
            .collect::<Result<_, _>>()?;
        let spec = TrialSpec {
            intention,
            target,
            kind: TrialKind::Human,
            trial: a.trial,
            seed: trial_seed(cfg.seed, 1, 3, a.trial),
        };
        Ok(TrialSetup {
            model,
            observer,
            primitives,
            spec,
            own,
            cfg,
        })
    }
}
