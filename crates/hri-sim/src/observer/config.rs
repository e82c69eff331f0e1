//! The observer's training settings and its errors.

use std::path::PathBuf;

use hri_common::ConfigError;
use serde::{Deserialize, Serialize};

use super::{MAX_HIDDEN, OBSERVER_FORMAT, OBSERVER_VERSION};

/// Everything that can go wrong when training, using, saving or loading an observer.
#[derive(Debug, thiserror::Error)]
pub enum ObserverError {
    /// A configuration value is out of range: the key as in the config file, its value and
    /// the allowed range.
    #[error("observer config: {0}")]
    Config(#[from] ConfigError),
    /// The training data set cannot train an observer.
    #[error("observer training data {dataset}: {reason}")]
    Dataset {
        /// The data set's directory, or `(in memory)`.
        dataset: String,
        /// What is wrong.
        reason: String,
    },
    /// Training produced a non-finite loss (learning rate too large).
    #[error("observer training diverged at epoch {epoch}: loss {loss} (lower learning_rate)")]
    Diverged {
        /// The 1-based epoch.
        epoch: usize,
        /// The loss.
        loss: f64,
    },
    /// A posture has the wrong number of joint angles.
    #[error("observer input: {found} joint angle(s), expected {expected}")]
    InputLength {
        /// The observer's number of inputs.
        expected: usize,
        /// The given length.
        found: usize,
    },
    /// A posture contains NaN or an infinity.
    #[error("observer input: joint {index} is {value}, not a finite angle")]
    NonFiniteInput {
        /// 0-based joint index (within the row for a batch).
        index: usize,
        /// The value.
        value: f64,
    },
    /// The output buffer has the wrong length.
    #[error("observer output buffer: length {found}, expected {expected} (one per class)")]
    OutputLength {
        /// The number of classes.
        expected: usize,
        /// The buffer's length.
        found: usize,
    },
    /// A target class index is out of range.
    #[error(
        "observer target {index}: class {class} out of range (observer has {n_classes} classes)"
    )]
    TargetClass {
        /// 0-based row.
        index: usize,
        /// The class index given.
        class: usize,
        /// The number of classes.
        n_classes: usize,
    },
    /// The observer file could not be read or written.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The file is not valid JSON (or not the observer's fields).
    #[error("{}: not a valid observer JSON file: {message}", .path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        message: String,
    },
    /// The file is JSON but not a saved observer.
    #[error("{}: foreign format: \"format\" is {found}, expected \"{OBSERVER_FORMAT}\"", .path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// The `format` value found (JSON text), or `missing`.
        found: String,
    },
    /// The file is a saved observer of another version.
    #[error("{}: unsupported observer version {found}, expected {OBSERVER_VERSION}", .path.display())]
    Version {
        /// The file.
        path: PathBuf,
        /// The `version` value found (JSON text), or `missing`.
        found: String,
    },
    /// The arrays of the network do not fit together.
    #[error("{}: wrong shape: {reason}", .path.display())]
    Shape {
        /// The file.
        path: PathBuf,
        /// Which array and its expected and actual length.
        reason: String,
    },
    /// A weight, bias or normalisation value is not finite.
    #[error("{}: non-finite value: {what}", .path.display())]
    NonFiniteWeight {
        /// The file.
        path: PathBuf,
        /// Which array and index.
        what: String,
    },
}

/// Training settings of the observer (spec section 9); every field has the documented default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverConfig {
    /// Width of the first tanh layer (paper: 150).
    pub hidden1: usize,
    /// Width of the second tanh layer (paper: 15).
    pub hidden2: usize,
    /// Number of full-batch Adam steps.
    pub epochs: usize,
    /// Adam step size (beta1 0.9, beta2 0.999, eps 1e-8).
    pub learning_rate: f64,
    /// Seed of the initialisation, augmentation and test noise (`ChaCha8Rng::seed_from_u64`).
    pub seed: u64,
    /// Noisy copies of every training row added to the batch each epoch (fresh noise per epoch).
    pub augment_copies: usize,
    /// Standard deviation of the augmentation noise, rad per joint.
    pub train_noise_sd_rad: f64,
    /// Step `t` of every primitive is held out for testing when `t % holdout_every ==
    /// holdout_every - 1`; 0 trains on every step (the test set is then noisy copies only).
    pub holdout_every: usize,
    /// Noisy copies of every test row (besides the exact row) in the test set.
    pub test_copies: usize,
    /// Standard deviation of the test noise, rad per joint.
    pub test_noise_sd_rad: f64,
    /// Floor of the per-joint standard deviation used to standardise inputs, rad.
    pub min_input_sd_rad: f64,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        Self {
            hidden1: 150,
            hidden2: 15,
            epochs: 300,
            learning_rate: 0.01,
            seed: 1,
            augment_copies: 1,
            train_noise_sd_rad: 3f64.to_radians(),
            holdout_every: 5,
            test_copies: 10,
            test_noise_sd_rad: 3f64.to_radians(),
            min_input_sd_rad: 0.05,
        }
    }
}

impl ObserverConfig {
    /// Checks every value's range; the error names the key and the value.
    pub fn validate(&self) -> Result<(), ObserverError> {
        Ok(self.check()?)
    }

    /// The range checks of [`ObserverConfig::validate`], as the workspace's [`ConfigError`].
    pub fn check(&self) -> Result<(), ConfigError> {
        if !(1..=MAX_HIDDEN).contains(&self.hidden1) {
            return Err(ConfigError::new(
                "hidden1",
                self.hidden1,
                "must be in 1..=1024",
            ));
        }
        if !(1..=MAX_HIDDEN).contains(&self.hidden2) {
            return Err(ConfigError::new(
                "hidden2",
                self.hidden2,
                "must be in 1..=1024",
            ));
        }
        if !(1..=1_000_000).contains(&self.epochs) {
            return Err(ConfigError::new(
                "epochs",
                self.epochs,
                "must be in 1..=1000000",
            ));
        }
        if !(self.learning_rate.is_finite()
            && self.learning_rate > 0.0
            && self.learning_rate <= 1.0)
        {
            return Err(ConfigError::new(
                "learning_rate",
                self.learning_rate,
                "must be in (0, 1]",
            ));
        }
        if self.augment_copies > 100 {
            return Err(ConfigError::new(
                "augment_copies",
                self.augment_copies,
                "must be in 0..=100",
            ));
        }
        if !(self.train_noise_sd_rad.is_finite() && (0.0..=1.0).contains(&self.train_noise_sd_rad))
        {
            return Err(ConfigError::new(
                "train_noise_sd_rad",
                self.train_noise_sd_rad,
                "must be in [0, 1] rad",
            ));
        }
        if self.holdout_every == 1 || self.holdout_every > 1000 {
            return Err(ConfigError::new(
                "holdout_every",
                self.holdout_every,
                "must be 0 (no held-out steps) or in 2..=1000",
            ));
        }
        if self.test_copies > 1000 {
            return Err(ConfigError::new(
                "test_copies",
                self.test_copies,
                "must be in 0..=1000",
            ));
        }
        if self.holdout_every == 0 && self.test_copies == 0 {
            return Err(ConfigError::new(
                "test_copies",
                self.test_copies,
                "must be at least 1 when holdout_every = 0 (else the test set is empty)",
            ));
        }
        if !(self.test_noise_sd_rad.is_finite() && (0.0..=1.0).contains(&self.test_noise_sd_rad)) {
            return Err(ConfigError::new(
                "test_noise_sd_rad",
                self.test_noise_sd_rad,
                "must be in [0, 1] rad",
            ));
        }
        if !(self.min_input_sd_rad.is_finite()
            && self.min_input_sd_rad > 0.0
            && self.min_input_sd_rad <= 10.0)
        {
            return Err(ConfigError::new(
                "min_input_sd_rad",
                self.min_input_sd_rad,
                "must be in (0, 10] rad",
            ));
        }
        Ok(())
    }
}
