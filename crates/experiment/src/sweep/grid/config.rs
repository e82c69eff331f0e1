//! The simulate stage's config ([`SimulateConfig`]) and the grid's default axis and data set.

use hri_common::ConfigError;
use mtrnn_cells::regress::RegressorConfig;
use serde::{Deserialize, Serialize};
use serde_json::Value as Json;

use crate::sim::human::HumanConfig;
use crate::studies::simulate::{validate_preroll, Intentions, DEFAULT_PREROLL};

/// The axis of the training seed: summaries group over every other axis.
pub const SEED_AXIS: &str = "train.seed";

/// The default data set of a sweep.
pub const DEFAULT_DATASET: &str = crate::io::DEFAULT_DATASET;

/// The simulate stage of a job: the simulation study of one trained model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulateConfig {
    /// Network steps (regressor calls) per run (paper: 300).
    pub steps: usize,
    /// Calls during which the intention's own recording is played back.
    pub preroll: usize,
    /// Error-regression seeds per pair: `seed_base .. seed_base + seeds`.
    pub seeds: u64,
    /// First error-regression seed.
    pub seed_base: u64,
    /// The pairs run (default: all 6 pairs i != h).
    pub intentions: Intentions,
    /// Error regression (the intention and seed are set per run).
    pub regressor: RegressorConfig,
    /// Playback trials per pairing of the protocol's Simulation row (the plant, the hybrid
    /// controller and the observer in the loop, `experiment::studies::protocol` defaults otherwise, the
    /// same steps, preroll and regression); 0 (default) runs none. Trial seeds derive from
    /// `seed_base + k`.
    pub protocol_seeds: u64,
    /// Trials with the simulated human per pairing (the protocol's trials 1..=`protocol_trials`,
    /// Tables II and III: p(I), p(B) and the effort `E_t`); 0 (default) runs none. Trial seeds
    /// derive from `seed_base`, the pairing and the trial. Left out of the job's config (and
    /// its id) while 0, so grids that do not use it keep their ids.
    #[serde(skip_serializing_if = "is_zero")]
    pub protocol_trials: usize,
    /// The simulated human of those trials (`docs/human.md`); left out of the job's config
    /// while it is the default.
    #[serde(skip_serializing_if = "is_default_human")]
    pub human: HumanConfig,
    /// Open-loop burn-in of the simulation study (issue 23 section 4, `docs/fidelity.md`):
    /// each run first makes this many extra regressor calls that only generate
    /// ([`RegressorConfig::burn_in`]: the intention's posterior steps, then the prior; no
    /// evidence, no regression), then its `steps` calls with the playback starting at its first
    /// frame; the first window covers the `W` network steps after the burn-in and starts from
    /// the state the burn-in reached. Only the `steps` calls after the burn-in are measured.
    /// Simulation study only (refused with the protocol). Left out of the job's config while 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub burn_in: usize,
    /// Freezes the first regression window's first a-slot at 0 in the simulation study
    /// ([`RegressorConfig::freeze_first_slot`]: no update in the first regressing call, after
    /// which the window slides and the slot leaves it). Simulation study only. Left out of the
    /// job's config while off.
    #[serde(skip_serializing_if = "is_false")]
    pub freeze_first_a: bool,
}

fn is_false(v: &bool) -> bool {
    !*v
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

fn is_default_human(h: &HumanConfig) -> bool {
    *h == HumanConfig::default()
}

impl Default for SimulateConfig {
    fn default() -> Self {
        Self {
            steps: 300,
            preroll: DEFAULT_PREROLL,
            seeds: 5,
            seed_base: 0,
            intentions: Intentions::All,
            regressor: RegressorConfig::default(),
            protocol_seeds: 0,
            protocol_trials: 0,
            human: HumanConfig::default(),
            burn_in: 0,
            freeze_first_a: false,
        }
    }
}

impl SimulateConfig {
    /// Checks every value; the error names the key as a grid spells it (`simulate.steps`,
    /// `simulate.human.max_force`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.steps == 0 || self.steps > 100_000 {
            return Err(ConfigError::new(
                "simulate.steps",
                self.steps,
                "must be in 1..=100000",
            ));
        }
        if self.seeds == 0 || self.seeds > 10_000 {
            return Err(ConfigError::new(
                "simulate.seeds",
                self.seeds,
                "must be in 1..=10000",
            ));
        }
        if self.protocol_seeds > 1000 {
            return Err(ConfigError::new(
                "simulate.protocol_seeds",
                self.protocol_seeds,
                "must be in 0..=1000",
            ));
        }
        if self.protocol_trials > 3 {
            return Err(ConfigError::new(
                "simulate.protocol_trials",
                self.protocol_trials,
                "must be in 0..=3 (the human's trials 1, 2, 3)",
            ));
        }
        self.human.check().map_err(|e| e.within("simulate.human"))?;
        self.regressor
            .check()
            .map_err(|e| e.within("simulate.regressor"))?;
        // set per run: a value here would change the job id and do nothing
        let d = RegressorConfig::default();
        if self.regressor.intention != d.intention {
            return Err(ConfigError::new(
                "simulate.regressor.intention",
                self.regressor.intention,
                "must not be set: each run's intention is its pair's (simulate.intentions)",
            ));
        }
        if self.regressor.burn_in != d.burn_in {
            return Err(ConfigError::new(
                "simulate.regressor.burn_in",
                self.regressor.burn_in,
                "must not be set: the simulation study's burn-in is simulate.burn_in",
            ));
        }
        if self.regressor.freeze_first_slot != d.freeze_first_slot {
            return Err(ConfigError::new(
                "simulate.regressor.freeze_first_slot",
                self.regressor.freeze_first_slot,
                "must not be set: the simulation study's freeze is simulate.freeze_first_a",
            ));
        }
        self.study_regressor()
            .check()
            .map_err(|e| e.within("simulate"))?;
        let protocol = self.protocol_seeds > 0 || self.protocol_trials > 0;
        if protocol && self.burn_in > 0 {
            return Err(ConfigError::new(
                "simulate.burn_in",
                format!(
                    "{} (protocol_seeds = {}, protocol_trials = {})",
                    self.burn_in, self.protocol_seeds, self.protocol_trials
                ),
                "must be 0 when the protocol runs (the burn-in is a simulation-study option)",
            ));
        }
        if protocol && self.freeze_first_a {
            return Err(ConfigError::new(
                "simulate.freeze_first_a",
                format!(
                    "true (protocol_seeds = {}, protocol_trials = {})",
                    self.protocol_seeds, self.protocol_trials
                ),
                "must be false when the protocol runs (the freeze is a simulation-study option)",
            ));
        }
        if self.regressor.seed != d.seed {
            return Err(ConfigError::new(
                "simulate.regressor.seed",
                self.regressor.seed,
                "must not be set: the runs' seeds are simulate.seed_base + 0 .. simulate.seeds",
            ));
        }
        validate_preroll("simulate.preroll", self.preroll, self.steps)
    }

    /// The regression of the simulation study's runs: [`SimulateConfig::regressor`] with the
    /// burn-in and the freeze of the first a-slot set.
    pub fn study_regressor(&self) -> RegressorConfig {
        RegressorConfig {
            burn_in: self.burn_in,
            freeze_first_slot: self.freeze_first_a,
            ..self.regressor.clone()
        }
    }

    /// The config as JSON with every key, also those left out of the job's config while they
    /// have their defaults (`protocol_trials`, `human`, `burn_in`, `freeze_first_a`): what grid keys are checked against
    /// and read from.
    pub fn full_json(&self) -> Json {
        let mut v = serde_json::to_value(self).unwrap_or(Json::Null);
        if let Json::Object(o) = &mut v {
            o.entry("protocol_trials")
                .or_insert_with(|| Json::from(self.protocol_trials));
            o.entry("human")
                .or_insert_with(|| serde_json::to_value(&self.human).unwrap_or(Json::Null));
            o.entry("burn_in")
                .or_insert_with(|| Json::from(self.burn_in));
            o.entry("freeze_first_a")
                .or_insert_with(|| Json::from(self.freeze_first_a));
        }
        v
    }
}
