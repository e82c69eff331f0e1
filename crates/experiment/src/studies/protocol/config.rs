//! The protocol's config ([`ProtocolConfig`]): steps, preroll, trials, the human and the
//! controller, and its checks.

use std::path::Path;

use hybrid_ctrl::ControllerConfig;
use mtrnn_cells::regressor::RegressorConfig;
use serde::{Deserialize, Serialize};
use torobo_model::PlantConfig;

use crate::error::Error;
use crate::observer::ObserverConfig;
use crate::paper::NETWORK_HZ;
use crate::sim::human::HumanConfig;

/// Settings of the protocol; every field has a documented default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtocolConfig {
    /// Network steps per trial (paper: 300).
    pub steps: usize,
    /// Trials per pairing and profile (paper: 3).
    pub trials: usize,
    /// Base seed; trial seeds derive from it, the profile, the pairing and the trial.
    pub seed: u64,
    /// Worker threads.
    pub threads: usize,
    /// Error regression (the intention and seed are set per trial).
    pub regressor: RegressorConfig,
    /// The hybrid controller (M_inter).
    pub controller: ControllerConfig,
    /// The plant (the seed is set per trial).
    pub plant: PlantConfig,
    /// The simulated human.
    pub human: HumanConfig,
    /// The regression observer.
    pub observer: ObserverConfig,
    /// Playback (Simulation row) trials: regressor calls during which the evidence is the
    /// intention's own recording before the target's takes over (\[D\], `docs/decisions.md`;
    /// [`crate::studies::simulate::playback_posture`]). Must be smaller than `steps`.
    pub playback_preroll: usize,
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        Self {
            steps: 300,
            trials: 3,
            seed: 1,
            threads: 2,
            regressor: RegressorConfig::default(),
            controller: ControllerConfig::default(),
            plant: PlantConfig::default(),
            human: HumanConfig::default(),
            observer: ObserverConfig::default(),
            playback_preroll: crate::studies::simulate::DEFAULT_PREROLL,
        }
    }
}

impl ProtocolConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |key: &str, why: String| {
            Err(Error::Value {
                what: format!("protocol config: {key}"),
                why,
            })
        };
        if self.steps == 0 || self.steps > 100_000 {
            return bad("steps", format!("{} must be in 1..=100000", self.steps));
        }
        if self.trials == 0 || self.trials > 3 {
            return bad("trials", format!("{} must be in 1..=3", self.trials));
        }
        if self.threads == 0 || self.threads > 64 {
            return bad("threads", format!("{} must be in 1..=64", self.threads));
        }
        crate::studies::simulate::validate_preroll(
            "playback_preroll",
            self.playback_preroll,
            self.steps,
        )
        .map_err(|e| Error::Value {
            what: "protocol config".into(),
            why: e,
        })?;
        self.controller.validate().map_err(|e| Error::Value {
            what: "protocol config: controller".into(),
            why: e.to_string(),
        })?;
        self.human.validate().map_err(|e| Error::Value {
            what: "protocol config: human".into(),
            why: e.to_string(),
        })?;
        self.observer.validate().map_err(|e| Error::Value {
            what: "protocol config: observer".into(),
            why: e.to_string(),
        })?;
        self.plant
            .validate(torobo_model::Model::torobo().nq())
            .map_err(|e| Error::Value {
                what: "protocol config: plant".into(),
                why: e.to_string(),
            })?;
        let rate = self.controller.tick_rate_hz / NETWORK_HZ;
        if (rate - rate.round()).abs() > 1e-9 || rate < 1.0 {
            return bad(
                "controller.tick_rate_hz",
                format!(
                    "{} must be a whole multiple of the network rate {NETWORK_HZ} Hz",
                    self.controller.tick_rate_hz
                ),
            );
        }
        let period = self.plant.dt * self.plant.controller_ticks as f64;
        if (period * self.controller.tick_rate_hz - 1.0).abs() > 1e-6 {
            return bad(
                "plant.controller_ticks",
                format!(
                    "{} ticks of {} s do not make one period of the controller's {} Hz",
                    self.plant.controller_ticks, self.plant.dt, self.controller.tick_rate_hz
                ),
            );
        }
        Ok(())
    }

    /// Reads a TOML file of these keys (missing keys keep the defaults).
    pub fn from_toml_file(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let cfg: Self = toml::from_str(&text).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        // The protocol sets these per trial: a value in the file would be silently replaced.
        let raw: toml::Value = toml::from_str(&text).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        for (key, why) in [
            (
                "intention",
                "each trial's intention is its pairing's (Table II)",
            ),
            ("seed", "trial seeds derive from the top-level `seed`"),
        ] {
            if raw.get("regressor").and_then(|r| r.get(key)).is_some() {
                return Err(Error::Config {
                    path: path.to_path_buf(),
                    message: format!(
                        "regressor.{key} is set per trial by the protocol ({why}); remove it"
                    ),
                });
            }
        }
        cfg.validate().map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(cfg)
    }
}
