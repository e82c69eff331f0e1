//! The protocol's config ([`ProtocolConfig`]): steps, preroll, trials, the human and the
//! controller, and its checks.

use std::path::{Path, PathBuf};

use hri_common::ConfigError;
use hybrid_ctrl::{ControllerConfig, CtrlError};
use mtrnn_cells::regress::RegressorConfig;
use serde::{Deserialize, Serialize};
use torobo_model::{PlantConfig, PlantError, RobotDescription};

use crate::error::Error;
use crate::observer::ObserverConfig;
use crate::paper::NETWORK_HZ;
use crate::sim::control_loop::torobo_controller;
use crate::sim::human::HumanConfig;

/// Settings of the protocol; every field has a documented default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtocolConfig {
    /// The robot's description file (`robots/<name>/<name>.toml`; docs/robots.md); none: the
    /// bundled Torobo. `plant` and `controller` must be that robot's (see
    /// [`ProtocolConfig::for_robot`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot: Option<PathBuf>,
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
    /// The hybrid controller (M_inter); default: the Torobo's description's.
    pub controller: ControllerConfig,
    /// The plant (the seed is set per trial); default: the Torobo's description's.
    pub plant: PlantConfig,
    /// The simulated human.
    pub human: HumanConfig,
    /// The regression observer.
    pub observer: ObserverConfig,
    /// Playback (Simulation row) trials: regressor calls during which the evidence is the
    /// intention's own recording before the target's takes over (\[D\], `docs/decisions.md`;
    /// [`crate::trial::playback::playback_posture`]). Must be smaller than `steps`.
    pub playback_preroll: usize,
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        Self {
            robot: None,
            steps: 300,
            trials: 3,
            seed: 1,
            threads: 2,
            regressor: RegressorConfig::default(),
            controller: torobo_controller(),
            plant: RobotDescription::torobo().plant().clone(),
            human: HumanConfig::default(),
            observer: ObserverConfig::default(),
            playback_preroll: crate::trial::playback::DEFAULT_PREROLL,
        }
    }
}

impl ProtocolConfig {
    /// The defaults on the robot of the description file `path`: its plant, controller and
    /// human (the description's `[human]` over [`HumanConfig::default`]).
    pub fn for_robot(path: &Path) -> Result<Self, Error> {
        let robot = RobotDescription::from_file(path)?;
        let (plant, controller) = crate::sim::control_loop::robot_defaults(&robot)?;
        let human = HumanConfig::on_robot(&HumanConfig::default(), &robot, "human")?;
        let robot = Some(path.to_path_buf());
        Ok(Self {
            robot,
            plant,
            controller,
            human,
            ..Self::default()
        })
    }

    /// The robot's description: `robot`'s file, or the bundled Torobo.
    pub fn robot(&self) -> Result<RobotDescription, Error> {
        Ok(crate::sim::control_loop::robot_or_torobo(
            self.robot.as_deref(),
        )?)
    }

    /// Checks every value; the error ([`Error::ConfigValueIn`], `protocol config`) names the
    /// key, nested keys with their table (`controller.tau_th[9]`, `human.stiffness`).
    pub fn validate(&self) -> Result<(), Error> {
        self.check()
            .map_err(|e| Error::config_in("protocol config", e))
    }

    /// The checks of [`ProtocolConfig::validate`], as the workspace's [`ConfigError`].
    pub fn check(&self) -> Result<(), ConfigError> {
        if self.steps == 0 || self.steps > 100_000 {
            return Err(ConfigError::new(
                "steps",
                self.steps,
                "must be in 1..=100000",
            ));
        }
        if self.trials == 0 || self.trials > 3 {
            return Err(ConfigError::new("trials", self.trials, "must be in 1..=3"));
        }
        if self.threads == 0 || self.threads > 64 {
            return Err(ConfigError::new(
                "threads",
                self.threads,
                "must be in 1..=64",
            ));
        }
        self.regressor.check().map_err(|e| e.within("regressor"))?;
        crate::trial::playback::validate_preroll(
            "playback_preroll",
            self.playback_preroll,
            self.steps,
        )?;
        self.controller.validate().map_err(|e| match e {
            CtrlError::Config { source, .. } => source.within("controller"),
            other => ConfigError::new("controller", other, "must be a valid controller config"),
        })?;
        self.human.check().map_err(|e| e.within("human"))?;
        self.observer.check().map_err(|e| e.within("observer"))?;
        let robot = self
            .robot()
            .map_err(|e| ConfigError::new("robot", e, "must be a loadable robot description"))?;
        self.plant
            .validate_for(robot.model())
            .map_err(|e| match e {
                PlantError::Config(source) => source.within("plant"),
                other => ConfigError::new("plant", other, "must be a valid plant config"),
            })?;
        let rate = self.controller.tick_rate_hz / NETWORK_HZ;
        if (rate - rate.round()).abs() > 1e-9 || rate < 1.0 {
            return Err(ConfigError::new(
                "controller.tick_rate_hz",
                format!(
                    "{} (the network runs at {NETWORK_HZ} Hz)",
                    self.controller.tick_rate_hz
                ),
                "must be a whole multiple of the network rate",
            ));
        }
        let period = self.plant.dt * self.plant.controller_ticks as f64;
        if (period * self.controller.tick_rate_hz - 1.0).abs() > 1e-6 {
            return Err(ConfigError::new(
                "plant.controller_ticks",
                format!(
                    "{} (ticks of plant.dt = {} s; the controller runs at {} Hz)",
                    self.plant.controller_ticks, self.plant.dt, self.controller.tick_rate_hz
                ),
                "must make one period of the controller",
            ));
        }
        Ok(())
    }

    /// Reads a TOML file of these keys (missing keys keep the defaults).
    pub fn from_toml_file(path: &Path) -> Result<Self, Error> {
        Self::from_toml_file_on(path, None)
    }

    /// [`ProtocolConfig::from_toml_file`] on a robot: the file's values over the defaults of
    /// `robot` (a description file, e.g. the command line's `--robot`) or, without it, of the
    /// file's own `robot` key ([`ProtocolConfig::for_robot`]), else of the Torobo. A file whose
    /// `robot` names another description than `robot` is an error.
    pub fn from_toml_file_on(path: &Path, robot: Option<&Path>) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let raw: toml::Value = toml::from_str(&text).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let robot = crate::io::layered::robot_of(&raw, robot)
            .map_err(|e| Error::config_in(path.display(), e))?;
        let base = match robot {
            Some(r) => Self::for_robot(&r)?,
            None => Self::default(),
        };
        let cfg = base.with_toml_str(&text).map_err(|message| Error::Config {
            path: path.to_path_buf(),
            message,
        })?;
        // The protocol sets these per trial: a value in the file would be silently replaced.
        for (key, why) in [
            (
                "intention",
                "must not be set: the protocol sets it per trial (each trial's intention is its \
                 pairing's, Table II); remove it",
            ),
            (
                "seed",
                "must not be set: the protocol sets it per trial (trial seeds derive from the \
                 top-level `seed`); remove it",
            ),
        ] {
            if let Some(v) = raw.get("regressor").and_then(|r| r.get(key)) {
                let e = ConfigError::new(format!("regressor.{key}"), v, why);
                return Err(Error::config_in(path.display(), e));
            }
        }
        cfg.check()
            .map_err(|e| Error::config_in(path.display(), e))?;
        Ok(cfg)
    }

    /// TOML text over `self`, table by table: a key the text omits keeps `self`'s value, also
    /// inside `controller`, `plant` and the other nested tables (so that a partial `plant`
    /// table keeps the robot's per-joint values). Not validated; the error is the parser's.
    pub fn with_toml_str(&self, text: &str) -> Result<Self, String> {
        crate::io::layered::toml_over(self, text)
    }
}
