//! The demo's fixed reference, timing and human, the interaction conditions, the error and
//! the per-condition summary.

use std::f64::consts::PI;
use std::path::PathBuf;

pub use crate::error::ControlDemoError;

/// Reference: amplitude about the joint's home angle, rad.
pub const REF_AMPLITUDE: f64 = 0.4;

/// Reference: frequency, Hz.
pub const REF_FREQUENCY_HZ: f64 = 0.2;

/// Plotted duration after the start-up calibration, s.
pub const DURATION_S: f64 = 15.0;

/// The person takes hold of the wrist, s.
pub const PUSH_ON_S: f64 = 5.0;

/// The person lets go, s.
pub const PUSH_OFF_S: f64 = 10.0;

/// Grip ramp (on and off), s.
pub const GRIP_RAMP_S: f64 = 0.3;

/// Congruent person: phase lead over the robot's reference, s.
pub const CONGRUENT_LEAD_S: f64 = 0.4;

/// Congruent person: amplitude of the wanted motion, rad.
pub const CONGRUENT_AMPLITUDE: f64 = 0.5;

/// What the person wants relative to the robot's reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interaction {
    /// The same motion, slightly ahead and wider: the push helps.
    Congruent,
    /// The mirrored motion (anti-phase): the push opposes.
    Incongruent,
}

impl Interaction {
    /// File-name tag.
    pub fn name(self) -> &'static str {
        match self {
            Interaction::Congruent => "congruent",
            Interaction::Incongruent => "incongruent",
        }
    }

    /// The joint angle the person wants at time t, about the reference's centre `centre`, rad.
    pub fn wanted(self, centre: f64, t: f64) -> f64 {
        let w = 2.0 * PI * REF_FREQUENCY_HZ;
        match self {
            Interaction::Congruent => {
                centre + CONGRUENT_AMPLITUDE * (w * (t + CONGRUENT_LEAD_S)).sin()
            }
            Interaction::Incongruent => centre - REF_AMPLITUDE * (w * t).sin(),
        }
    }
}

/// Numbers of one condition (the demo's joint only).
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionSummary {
    /// The interaction.
    pub interaction: Interaction,
    /// The figure (PNG).
    pub png: PathBuf,
    /// The figure (SVG).
    pub svg: PathBuf,
    /// The traces.
    pub csv: PathBuf,
    /// RMS of theta_hat - theta_net without the person (after the first second), rad.
    pub rms_free: f64,
    /// Largest |tau_ext_hat| without the person, N m.
    pub max_tau_ext_free: f64,
    /// Share of the grip time the elbow was compliant.
    pub compliant_share: f64,
    /// Mean |elbow torque| the person applied while holding, N m.
    pub mean_human_torque: f64,
    /// Largest |theta_hat - theta_net| while held, rad.
    pub max_deviation_held: f64,
    /// Active <-> compliant switches of the elbow while held.
    pub switches_held: usize,
    /// RMS of tau_ext_hat - the person's elbow torque while held (after the grip ramp), N m.
    pub estimate_rms_error_held: f64,
}

/// One sample per controller period.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Sample {
    pub(super) t: f64,
    pub(super) theta_net: f64,
    pub(super) theta_hat: f64,
    pub(super) theta_star: f64,
    pub(super) tau_ext_hat: f64,
    pub(super) tau_human: f64,
    pub(super) wanted: f64,
    pub(super) grip: f64,
    pub(super) compliant: bool,
}
