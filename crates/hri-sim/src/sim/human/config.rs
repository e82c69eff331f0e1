//! The simulated human's config ([`HumanConfig`]): defaults, validation and TOML loading.

use super::error::{check, HumanError};
use hri_common::ConfigError;
use serde::{Deserialize, Serialize};

/// Number of trials per pair (spec 9, Table II).
pub const N_TRIALS: usize = 3;

/// Damping lambda^2 of the least-squares wrench of the skill term (units of J J^T).
pub(super) const DLS_LAMBDA2: f64 = 1e-3;

/// Floor of the expected RMS joint motion between two observations in the dead band, rad.
pub(super) const MIN_EXPECTED_MOTION: f64 = 0.005;

/// Parameters of the simulated human (spec section 8). Every key is optional in a file; the
/// defaults and their reasons are in `docs/human.md`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HumanConfig {
    /// Wrist spring stiffness K before the trial gain, N/m (60).
    pub stiffness: f64,
    /// Wrist damping D, N s/m (6).
    pub damping: f64,
    /// Largest force magnitude per hand, N (6); tremor included.
    pub max_force: f64,
    /// Joint-space stiffness of the human's skill, per joint of a hand's arm (the learned
    /// joints that move it, in the network's order; every hand; one value: every joint),
    /// N m/rad (the Torobo's arm joints 1..6: [18, 18, 7.5, 7.5, 2.25, 2.25] = 15 x the
    /// controller's tau_th per rad): the human shapes its wrist wrench so that J^T W
    /// approximates `K_q (theta_wanted - theta) - D_q v`.
    pub joint_stiffness: Vec<f64>,
    /// Joint-space damping of the skill, per joint of a hand's arm like `joint_stiffness`,
    /// N m s/rad (the Torobo's: [1, 1, 0.4, 0.4, 0.1, 0.1]).
    pub joint_damping: Vec<f64>,
    /// Grip stiffness toward the wanted wrist orientation before the trial gain, N m/rad (2);
    /// 0 makes a pure-force human.
    pub rot_stiffness: f64,
    /// Grip rotational damping, N m s/rad (0.1).
    pub rot_damping: f64,
    /// Largest couple magnitude per hand, N m (1.5).
    pub max_torque: f64,
    /// Dead band: RMS joint mismatch between the measured posture and the one the human
    /// predicted, as a fraction of the RMS motion h makes over that interval, below which the
    /// human relaxes fully (0.25).
    pub dead_band: f64,
    /// Width of the smooth transition above `dead_band` to full effort (0.5).
    pub dead_band_width: f64,
    /// Phase lead over the locked phase in trials 1, 2, 3, steps of the primitive ([1, 2, 3]).
    pub phase_lead_steps: [f64; N_TRIALS],
    /// Stiffness multiplier in trials 1, 2, 3 ([1, 1.15, 1.3]).
    pub stiffness_gain: [f64; N_TRIALS],
    /// Continuity weight of the phase search, rad^2 per step^2 (2e-5): the cost of a candidate
    /// step is its mean squared joint error plus this times its squared circular distance to
    /// the predicted phase.
    pub continuity_weight: f64,
    /// Tempo at which the wanted phase advances, steps/s (4: the network rate).
    pub steps_per_s: f64,
    /// Tremor standard deviation per force axis, N (0.3).
    pub tremor_sd: f64,
    /// Cut-off of the first-order filter that band-limits the tremor, Hz (8).
    pub tremor_cutoff_hz: f64,
    /// Grip ramp at the start of the trial (raised cosine), s (0.5).
    pub grip_ramp_s: f64,
    /// Teacher (spec section 7, `docs/teaching.md`): the wanted phase advances with the human's
    /// clock from step 0 at `steps_per_s` (plus the trial's lead) instead of locking to the
    /// robot; [`Human::observe`](super::Human::observe) is ignored and the human never relaxes
    /// (false).
    pub time_locked: bool,
}

impl Default for HumanConfig {
    fn default() -> Self {
        HumanConfig {
            stiffness: 60.0,
            damping: 6.0,
            max_force: 6.0,
            joint_stiffness: vec![18.0, 18.0, 7.5, 7.5, 2.25, 2.25],
            joint_damping: vec![1.0, 1.0, 0.4, 0.4, 0.1, 0.1],
            rot_stiffness: 2.0,
            rot_damping: 0.1,
            max_torque: 1.5,
            dead_band: 0.25,
            dead_band_width: 0.5,
            phase_lead_steps: [1.0, 2.0, 3.0],
            stiffness_gain: [1.0, 1.15, 1.3],
            continuity_weight: 2e-5,
            steps_per_s: crate::paper::NETWORK_HZ,
            tremor_sd: 0.3,
            tremor_cutoff_hz: 8.0,
            grip_ramp_s: 0.5,
            time_locked: false,
        }
    }
}

impl HumanConfig {
    /// `base` with the robot description's `[section]` table over it (`human` or
    /// `demonstrator`), checked; the error names the description file and the section.
    pub fn on_robot(
        base: &HumanConfig,
        robot: &torobo_model::RobotDescription,
        section: &str,
    ) -> Result<HumanConfig, crate::Error> {
        let table = match section {
            "demonstrator" => robot.demonstrator_table(),
            _ => robot.human_table(),
        };
        let fail = |message: String| crate::Error::Config {
            path: robot.file().into(),
            message: format!("[{section}]: {message}"),
        };
        if table.is_empty() {
            return Ok(base.clone());
        }
        let cfg: HumanConfig = crate::io::layered::table_over(base, table.clone()).map_err(fail)?;
        cfg.check().map_err(|e| fail(e.to_string()))?;
        Ok(cfg)
    }

    /// Check every value; the error names the key and the value.
    pub fn validate(&self) -> Result<(), HumanError> {
        self.check().map_err(HumanError::from)
    }

    /// The range checks of [`HumanConfig::validate`], as the workspace's [`ConfigError`].
    pub fn check(&self) -> Result<(), ConfigError> {
        let s = self;
        check(
            "stiffness",
            s.stiffness,
            s.stiffness > 0.0 && s.stiffness <= 1e4,
            "must be a finite value in (0, 1e4] N/m",
        )?;
        check(
            "damping",
            s.damping,
            (0.0..=1e3).contains(&s.damping),
            "must be a finite value in [0, 1e3] N s/m",
        )?;
        check(
            "max_force",
            s.max_force,
            s.max_force > 0.0 && s.max_force <= 100.0,
            "must be a finite value in (0, 100] N",
        )?;
        for (i, &x) in s.joint_stiffness.iter().enumerate() {
            check(
                format!("joint_stiffness[{i}]"),
                x,
                (0.0..=1e3).contains(&x),
                "must be a finite value in [0, 1e3] N m/rad",
            )?;
        }
        for (i, &x) in s.joint_damping.iter().enumerate() {
            check(
                format!("joint_damping[{i}]"),
                x,
                (0.0..=1e2).contains(&x),
                "must be a finite value in [0, 1e2] N m s/rad",
            )?;
        }
        check(
            "rot_stiffness",
            s.rot_stiffness,
            (0.0..=1e3).contains(&s.rot_stiffness),
            "must be a finite value in [0, 1e3] N m/rad",
        )?;
        check(
            "rot_damping",
            s.rot_damping,
            (0.0..=1e2).contains(&s.rot_damping),
            "must be a finite value in [0, 1e2] N m s/rad",
        )?;
        check(
            "max_torque",
            s.max_torque,
            s.max_torque > 0.0 && s.max_torque <= 100.0,
            "must be a finite value in (0, 100] N m",
        )?;
        check(
            "dead_band",
            s.dead_band,
            (0.0..=10.0).contains(&s.dead_band),
            "must be a finite value in [0, 10]",
        )?;
        check(
            "dead_band_width",
            s.dead_band_width,
            s.dead_band_width > 0.0 && s.dead_band_width <= 10.0,
            "must be a finite value in (0, 10]",
        )?;
        for (i, &x) in s.phase_lead_steps.iter().enumerate() {
            check(
                format!("phase_lead_steps[{i}]"),
                x,
                (0.0..=45.0).contains(&x),
                "must be a finite value in [0, 45] steps",
            )?;
        }
        for (i, &x) in s.stiffness_gain.iter().enumerate() {
            check(
                format!("stiffness_gain[{i}]"),
                x,
                x > 0.0 && x <= 10.0,
                "must be a finite value in (0, 10]",
            )?;
        }
        check(
            "continuity_weight",
            s.continuity_weight,
            (0.0..=1.0).contains(&s.continuity_weight),
            "must be a finite value in [0, 1] rad^2/step^2",
        )?;
        check(
            "steps_per_s",
            s.steps_per_s,
            s.steps_per_s > 0.0 && s.steps_per_s <= 100.0,
            "must be a finite value in (0, 100] steps/s",
        )?;
        check(
            "tremor_sd",
            s.tremor_sd,
            (0.0..=10.0).contains(&s.tremor_sd),
            "must be a finite value in [0, 10] N",
        )?;
        check(
            "tremor_cutoff_hz",
            s.tremor_cutoff_hz,
            s.tremor_cutoff_hz > 0.0 && s.tremor_cutoff_hz <= 500.0,
            "must be a finite value in (0, 500] Hz",
        )?;
        check(
            "grip_ramp_s",
            s.grip_ramp_s,
            (0.0..=60.0).contains(&s.grip_ramp_s),
            "must be a finite value in [0, 60] s",
        )?;
        Ok(())
    }

    /// Parse a TOML table (every key optional) and validate it; `origin` names the file.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<HumanConfig, HumanError> {
        let cfg: HumanConfig = toml::from_str(text).map_err(|e| HumanError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        cfg.check().map_err(|source| HumanError::Config {
            origin: origin.to_string(),
            source,
        })?;
        Ok(cfg)
    }
}
