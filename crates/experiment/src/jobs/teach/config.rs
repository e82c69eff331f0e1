//! The teaching config ([`TeachConfig`]): the demonstrator, defaults, the errors and the checks.

use std::path::{Path, PathBuf};

use hri_common::ConfigError;
use hybrid_ctrl::{ControllerConfig, CtrlError};
use serde::{Deserialize, Serialize};
use torobo_model::{Plant, PlantConfig, PlantError, RobotDescription};

pub use crate::error::TeachError;

use crate::data::dataset::Dataset;
use crate::data::primitives;
use crate::sim::human::HumanConfig;

/// Generator name recorded in the manifest.
pub const GENERATOR: &str = "experiment::jobs::teach::teach_primitives";

/// Seed of the committed `datasets/taught`.
pub const DEFAULT_SEED: u64 = 1;

/// Name of the report written next to the data set by [`run_teach`](super::run_teach).
pub const REPORT_FILE: &str = "teach_report.json";

/// Recorded angles are rounded to 1 / `PER_RAD` rad (1 micro-rad), as in `datasets/primitives`.
pub(super) const PER_RAD: f64 = 1e6;

/// Largest phase shift searched for the best alignment of recorded and designed motion, steps.
pub(super) const MAX_SHIFT: i64 = 6;

/// The demonstrator: the spec-8 human made firmer (the robot is fully compliant in `M_teach`,
/// so a firm grip costs little force) and time-locked (it leads at its own tempo).
pub fn demonstrator_default() -> HumanConfig {
    HumanConfig {
        stiffness: 150.0,
        damping: 10.0,
        max_force: 25.0,
        joint_stiffness: vec![90.0, 90.0, 37.5, 37.5, 11.25, 11.25],
        joint_damping: vec![3.0, 3.0, 1.2, 1.2, 0.3, 0.3],
        rot_stiffness: 4.0,
        rot_damping: 0.2,
        max_torque: 4.0,
        phase_lead_steps: [0.5; 3],
        stiffness_gain: [1.0; 3],
        tremor_sd: 0.2,
        time_locked: true,
        ..HumanConfig::default()
    }
}

/// Configuration of the recording. Every key is optional in a file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TeachConfig {
    /// Seed of the recording (plant sensor noise and model perturbation, demonstrator tremor),
    /// one derived seed per primitive; `plant.seed` is replaced by it (1).
    pub seed: u64,
    /// Seed of the designed primitives [`run_teach`](super::run_teach) records
    /// ([`primitives::DEFAULT_SEED`]).
    pub designed_seed: u64,
    /// Recorded network steps per primitive (90; spec section 7).
    pub steps: usize,
    /// Lead-in: the demonstrator guides this long before the recording starts, s; a whole
    /// number of network steps (11.25 s = 45 steps: one cycle of B, 1.5 of A and C).
    pub lead_in_s: f64,
    /// The demonstrator ([`demonstrator_default`]).
    pub demonstrator: HumanConfig,
    /// The robot's description file (`robots/<name>/<name>.toml`; docs/robots.md); none: the
    /// bundled Torobo. `plant` and `controller` must be that robot's ([`TeachConfig::for_robot`]).
    pub robot: Option<PathBuf>,
    /// The simulated robot.
    pub plant: PlantConfig,
    /// The controller (put in `M_teach`); `held_reference` is the torso/head posture.
    pub controller: ControllerConfig,
}

impl Default for TeachConfig {
    fn default() -> Self {
        TeachConfig {
            seed: DEFAULT_SEED,
            designed_seed: primitives::DEFAULT_SEED,
            steps: primitives::STEPS,
            lead_in_s: 11.25,
            demonstrator: demonstrator_default(),
            robot: None,
            plant: RobotDescription::torobo().plant().clone(),
            controller: crate::sim::control_loop::torobo_controller(),
        }
    }
}

impl TeachConfig {
    /// The defaults on the robot of the description file `path`: its plant, controller and
    /// demonstrator (the description's `[demonstrator]` over the Torobo's).
    pub fn for_robot(path: &Path) -> Result<Self, TeachError> {
        let robot = RobotDescription::from_file(path)?;
        let (plant, controller) = crate::sim::control_loop::robot_defaults(&robot)?;
        let base = Self::default();
        let demonstrator = HumanConfig::on_robot(&base.demonstrator, &robot, "demonstrator")
            .map_err(|e| TeachError::Parse {
                origin: robot.file().to_string(),
                message: match e {
                    hri_sim::Error::Config { message, .. } => message,
                    other => other.to_string(),
                },
            })?;
        let robot = Some(path.to_path_buf());
        Ok(Self {
            robot,
            plant,
            controller,
            demonstrator,
            ..base
        })
    }

    /// The robot's description: `robot`'s file, or the bundled Torobo.
    pub fn robot(&self) -> Result<RobotDescription, TeachError> {
        Ok(crate::sim::control_loop::robot_or_torobo(
            self.robot.as_deref(),
        )?)
    }

    /// Check every value; the error names the key (`demonstrator.*` for the demonstrator).
    pub fn validate(&self) -> Result<(), TeachError> {
        self.validate_on(&self.robot()?)
    }

    /// [`TeachConfig::validate`] with the config's robot already loaded.
    pub(super) fn validate_on(&self, robot: &RobotDescription) -> Result<(), TeachError> {
        if !(2..=100_000).contains(&self.steps) {
            return Err(
                ConfigError::new("steps", self.steps, "must be an integer in [2, 100000]").into(),
            );
        }
        if !(self.lead_in_s.is_finite() && (0.0..=600.0).contains(&self.lead_in_s)) {
            return Err(ConfigError::new(
                "lead_in_s",
                self.lead_in_s,
                "must be a finite value in [0, 600] s",
            )
            .into());
        }
        self.demonstrator
            .check()
            .map_err(|e| e.within("demonstrator"))?;
        self.controller.validate().map_err(|e| match e {
            CtrlError::Config { source, .. } => TeachError::from(source.within("controller")),
            other => TeachError::Controller(other),
        })?;
        Plant::new(robot.model().clone(), self.plant.clone()).map_err(|e| match e {
            PlantError::Config(source) => TeachError::from(source.within("plant")),
            other => TeachError::Plant(other),
        })?;
        Ok(())
    }

    /// Checks the values that depend on the designed data set's rate `rate` (steps/s): the
    /// demonstrator's `steps_per_s` equals it, `controller.tick_rate_hz` is a whole multiple of
    /// it and `lead_in_s` a whole number of its steps. Returns (controller periods per step,
    /// lead-in steps).
    pub fn check_rate(&self, rate: f64) -> Result<(usize, usize), ConfigError> {
        if (self.demonstrator.steps_per_s - rate).abs() > 1e-12 {
            return Err(ConfigError::new(
                "demonstrator.steps_per_s",
                format!(
                    "{} (the designed data set's rate is {rate} steps/s)",
                    self.demonstrator.steps_per_s
                ),
                "must equal the designed data set's rate",
            ));
        }
        let ratio = self.controller.tick_rate_hz / rate;
        if (ratio - ratio.round()).abs() > 1e-9 || ratio < 1.0 {
            return Err(ConfigError::new(
                "controller.tick_rate_hz",
                format!(
                    "{} (the data set's rate is {rate} Hz)",
                    self.controller.tick_rate_hz
                ),
                "must be a whole multiple of the data set's rate",
            ));
        }
        let lead = self.lead_in_s * rate;
        if (lead - lead.round()).abs() > 1e-9 {
            return Err(ConfigError::new(
                "lead_in_s",
                format!("{} (a network step is 1/{rate} s)", self.lead_in_s),
                "must be a whole number of network steps",
            ));
        }
        Ok((ratio.round() as usize, lead.round() as usize))
    }

    /// Parse a TOML table (every key optional) and validate it; `origin` names the file.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<TeachConfig, TeachError> {
        Self::from_toml_str_on(text, origin, None)
    }

    /// [`TeachConfig::from_toml_str`] on a robot: the values over the defaults of `robot` (a
    /// description file, the command line's `--robot`) or, without it, of the table's own
    /// `robot` key, else of the Torobo. A `robot` key naming another file than `robot` is an
    /// error.
    pub fn from_toml_str_on(
        text: &str,
        origin: &str,
        robot: Option<&Path>,
    ) -> Result<TeachConfig, TeachError> {
        let parse = |message: String| TeachError::Parse {
            origin: origin.to_string(),
            message,
        };
        let raw: toml::Value = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
        let robot = crate::io::layered::robot_of(&raw, robot)
            .map_err(|e| TeachError::from(e).in_file(origin))?;
        let base = match robot {
            Some(r) => Self::for_robot(&r)?,
            None => Self::default(),
        };
        let cfg = crate::io::layered::toml_over(&base, text).map_err(parse)?;
        cfg.validate().map_err(|e| e.in_file(origin))?;
        // `teach` records the designed primitives: check the rates against theirs now
        cfg.check_rate(crate::paper::NETWORK_HZ)
            .map_err(|e| TeachError::from(e).in_file(origin))?;
        Ok(cfg)
    }

    /// Read and parse a TOML file ([`TeachConfig::from_toml_str`]).
    pub fn from_toml_file(path: &Path) -> Result<TeachConfig, TeachError> {
        Self::from_toml_file_on(path, None)
    }

    /// Read and parse a TOML file on a robot ([`TeachConfig::from_toml_str_on`]).
    pub fn from_toml_file_on(path: &Path, robot: Option<&Path>) -> Result<TeachConfig, TeachError> {
        let text = std::fs::read_to_string(path).map_err(|e| TeachError::Parse {
            origin: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_toml_str_on(&text, &path.display().to_string(), robot)
    }

    /// One-line summary for the manifest.
    pub(super) fn summary(&self, designed: &Dataset) -> String {
        let d = &self.demonstrator;
        format!(
            "Primitives recorded by kinesthetic teaching in M_teach (spec section 7 [D]): a \
             simulated demonstrator (time-locked {}; wrist K {} N/m, joint K {:?} N m/rad, max \
             force {} N, lead {} steps, tremor {} N) guided the compliant robot along `{}` \
             (seed {}) for a {} s lead-in, then the sensed arm angles were sampled at {} Hz; \
             recording seed {}; docs/teaching.md",
            d.time_locked,
            d.stiffness,
            d.joint_stiffness,
            d.max_force,
            d.phase_lead_steps[0],
            d.tremor_sd,
            designed.manifest.name,
            designed.manifest.provenance.seed,
            self.lead_in_s,
            designed.rate_hz(),
            self.seed,
        )
    }
}
