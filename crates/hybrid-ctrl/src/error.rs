//! Typed errors of the controller crate.

use std::path::PathBuf;

use hri_common::ConfigError;

/// Everything that can go wrong when building or configuring a [`crate::Controller`].
///
/// A running controller never fails: bad sensed values are handled by the fault path.
#[derive(Debug, thiserror::Error)]
pub enum CtrlError {
    /// A configuration value is out of its range or not finite; the error names the TOML key,
    /// with the joint index for per-joint arrays (e.g. `tau_th[9]`).
    #[error("controller config{}: {source}", hri_common::origin_suffix(origin))]
    Config {
        /// The file the value came from (empty when validating a config built in memory).
        origin: String,
        /// The key, the rejected value and the accepted range.
        source: ConfigError,
    },
    /// The configuration file could not be read.
    #[error("controller config {}: cannot read: {source}", path.display())]
    Io {
        /// The file that was read.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The configuration text is not valid TOML for [`crate::ControllerConfig`].
    #[error("controller config {origin}: {message}")]
    Toml {
        /// The file name, or `<string>` for in-memory text.
        origin: String,
        /// The parser's message (names the offending key and line).
        message: String,
    },
    /// A joint limit pair passed to [`crate::Controller::new`] is unusable.
    #[error("joint limits: joint {joint}: [{lo}, {hi}] is invalid: expected finite lo < hi")]
    InvalidLimits {
        /// Joint index (q order).
        joint: usize,
        /// Lower limit, rad.
        lo: f64,
        /// Upper limit, rad.
        hi: f64,
    },
    /// A learned joint passed to [`crate::Controller::new`] is not a joint of the robot, or is
    /// listed twice.
    #[error(
        "learned joints: entry {index} is joint {joint}: {why} (the robot has {n_joints} joints)"
    )]
    LearnedJoint {
        /// Position in the learned list (network order).
        index: usize,
        /// The q index given.
        joint: usize,
        /// Joints of the robot.
        n_joints: usize,
        /// `out of range` or `listed twice`.
        why: &'static str,
    },
    /// A held (e.g. torso/head) reference lies outside that joint's limits.
    #[error(
        "controller config: `held_reference[{index}]` (joint {joint}) = {value} rad lies outside the joint limits [{lo}, {hi}]"
    )]
    HeldReferenceOutsideLimits {
        /// Index into `held_reference` (held joints in q order).
        index: usize,
        /// Joint index (q order).
        joint: usize,
        /// The reference, rad.
        value: f64,
        /// Lower limit, rad.
        lo: f64,
        /// Upper limit, rad.
        hi: f64,
    },
    /// A posture passed to [`crate::Controller::reset`] holds a non-finite angle.
    #[error("reset posture: joint {joint} = {value} is not finite")]
    NonFinitePosture {
        /// Joint index (q order).
        joint: usize,
        /// The rejected value.
        value: f64,
    },
    /// A slice passed to [`crate::TickInput::fill`] has the wrong length.
    #[error("tick input: `{name}` has {got} values, expected {expected}")]
    Length {
        /// Which input (`theta_net`, `theta_hat`, `tau_hat`, `tau_act`, `limits_hi` or
        /// `reset posture`).
        name: &'static str,
        /// Its length.
        got: usize,
        /// The required length.
        expected: usize,
    },
}

impl CtrlError {
    /// The same error with `origin` as the source of a [`CtrlError::Config`].
    pub fn with_origin(self, origin: &str) -> Self {
        match self {
            CtrlError::Config { source, .. } => CtrlError::Config {
                origin: origin.to_string(),
                source,
            },
            other => other,
        }
    }
}

impl From<ConfigError> for CtrlError {
    /// A config error of a config built in memory (no file).
    fn from(source: ConfigError) -> Self {
        CtrlError::Config {
            origin: String::new(),
            source,
        }
    }
}
