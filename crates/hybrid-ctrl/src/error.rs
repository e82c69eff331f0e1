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
        /// Joint index 0..16.
        joint: usize,
        /// Lower limit, rad.
        lo: f64,
        /// Upper limit, rad.
        hi: f64,
    },
    /// A held (torso/head) reference lies outside that joint's limits.
    #[error(
        "controller config: `held_reference[{index}]` (joint {joint}) = {value} rad lies outside the joint limits [{lo}, {hi}]"
    )]
    HeldReferenceOutsideLimits {
        /// Index into `held_reference` (0..4).
        index: usize,
        /// Joint index (12..16).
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
        /// Joint index 0..16.
        joint: usize,
        /// The rejected value.
        value: f64,
    },
    /// A slice passed to [`crate::TickInput::fill`] has the wrong length.
    #[error("tick input: `{name}` has {got} values, expected {expected}")]
    Length {
        /// Which input (`theta_net`, `theta_hat`, `tau_hat` or `tau_act`).
        name: &'static str,
        /// Its length.
        got: usize,
        /// The required length.
        expected: usize,
    },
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
