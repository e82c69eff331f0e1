//! The regression observer of spec section 9: a feed-forward classifier of postures into the
//! primitives A, B, C.
//!
//! Architecture (paper, section on the evaluation): 12 joint angles -> 150 tanh -> 15 tanh ->
//! one sigmoid per class; the class of a posture is the argmax of the outputs \[D\]. Inputs are
//! standardised with the training rows' per-joint mean and standard deviation (floored at
//! [`ObserverConfig::min_input_sd_rad`]). Training is full-batch Adam on the binary
//! cross-entropy of the sigmoid outputs against one-hot targets, on the primitives' rows plus
//! freshly drawn Gaussian-noise copies every epoch; every `holdout_every`-th step of each
//! primitive is held out and tested exactly and with noise. Details and measured numbers:
//! `docs/observer.md`.

use std::path::{Path, PathBuf};

use pvrnn_core::{Adam, AdamConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::data::dataset::Dataset;
use crate::io::atomic::write_atomic;

/// Value of the `format` key of a saved observer.
pub const OBSERVER_FORMAT: &str = "pvrnn-hri observer";

/// Version of the saved-observer format written by [`Observer::save`].
pub const OBSERVER_VERSION: u64 = 1;

/// Largest number of inputs (joints) an observer accepts (bounds the stack buffers of
/// [`Observer::classify`]).
pub const MAX_INPUTS: usize = 256;

/// Largest width of a hidden layer.
pub const MAX_HIDDEN: usize = 1024;

/// Largest number of classes.
pub const MAX_CLASSES: usize = 64;

/// Names of the parameter groups, in the order of [`Observer::parameters`] and of the gradient
/// returned by [`Observer::loss_and_grad`]: `w1` is `hidden1 x inputs` row-major, `w2` is
/// `hidden2 x hidden1`, `w3` is `classes x hidden2`; `b*` are the biases.
pub const PARAMETER_GROUPS: [&str; 6] = ["w1", "b1", "w2", "b2", "w3", "b3"];

/// Everything that can go wrong when training, using, saving or loading an observer.
#[derive(Debug, thiserror::Error)]
pub enum ObserverError {
    /// A configuration value is out of range.
    #[error("observer config: {key} = {value}: {reason}")]
    Config {
        /// The key, as in the config file.
        key: &'static str,
        /// The offending value.
        value: String,
        /// The allowed range.
        reason: &'static str,
    },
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

fn config_err(key: &'static str, value: impl ToString, reason: &'static str) -> ObserverError {
    ObserverError::Config {
        key,
        value: value.to_string(),
        reason,
    }
}

impl ObserverConfig {
    /// Checks every value's range; the error names the key and the value.
    pub fn validate(&self) -> Result<(), ObserverError> {
        if !(1..=MAX_HIDDEN).contains(&self.hidden1) {
            return Err(config_err("hidden1", self.hidden1, "must be in 1..=1024"));
        }
        if !(1..=MAX_HIDDEN).contains(&self.hidden2) {
            return Err(config_err("hidden2", self.hidden2, "must be in 1..=1024"));
        }
        if !(1..=1_000_000).contains(&self.epochs) {
            return Err(config_err("epochs", self.epochs, "must be in 1..=1000000"));
        }
        if !(self.learning_rate.is_finite()
            && self.learning_rate > 0.0
            && self.learning_rate <= 1.0)
        {
            return Err(config_err(
                "learning_rate",
                self.learning_rate,
                "must be in (0, 1]",
            ));
        }
        if self.augment_copies > 100 {
            return Err(config_err(
                "augment_copies",
                self.augment_copies,
                "must be in 0..=100",
            ));
        }
        if !(self.train_noise_sd_rad.is_finite() && (0.0..=1.0).contains(&self.train_noise_sd_rad))
        {
            return Err(config_err(
                "train_noise_sd_rad",
                self.train_noise_sd_rad,
                "must be in [0, 1] rad",
            ));
        }
        if self.holdout_every == 1 || self.holdout_every > 1000 {
            return Err(config_err(
                "holdout_every",
                self.holdout_every,
                "must be 0 (no held-out steps) or in 2..=1000",
            ));
        }
        if self.test_copies > 1000 {
            return Err(config_err(
                "test_copies",
                self.test_copies,
                "must be in 0..=1000",
            ));
        }
        if self.holdout_every == 0 && self.test_copies == 0 {
            return Err(config_err(
                "test_copies",
                self.test_copies,
                "must be at least 1 when holdout_every = 0 (else the test set is empty)",
            ));
        }
        if !(self.test_noise_sd_rad.is_finite() && (0.0..=1.0).contains(&self.test_noise_sd_rad)) {
            return Err(config_err(
                "test_noise_sd_rad",
                self.test_noise_sd_rad,
                "must be in [0, 1] rad",
            ));
        }
        if !(self.min_input_sd_rad.is_finite()
            && self.min_input_sd_rad > 0.0
            && self.min_input_sd_rad <= 10.0)
        {
            return Err(config_err(
                "min_input_sd_rad",
                self.min_input_sd_rad,
                "must be in (0, 10] rad",
            ));
        }
        Ok(())
    }
}

/// Accuracy of a trained observer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObserverReport {
    /// Fraction of the exact (noise-free) training rows classified correctly.
    pub train_accuracy: f64,
    /// Fraction of the test set (held-out exact rows and their noisy copies, or noisy copies
    /// of every row when nothing is held out) classified correctly.
    pub test_accuracy: f64,
    /// Test-set confusion matrix: `confusion[true][predicted]`, classes in label order.
    pub confusion: Vec<Vec<usize>>,
    /// Mean binary cross-entropy (summed over outputs) of the exact training rows after the
    /// last step.
    pub final_loss: f64,
    /// Number of Adam steps taken.
    pub epochs: usize,
    /// Number of exact training rows.
    pub n_train: usize,
    /// Number of test rows.
    pub n_test: usize,
}

/// The trained network: input standardisation, three dense layers, class labels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ObserverRaw")]
pub struct Observer {
    /// Class labels, in output order.
    labels: Vec<String>,
    /// Per-joint mean subtracted from the input, rad.
    input_mean: Vec<f64>,
    /// Per-joint divisor of the centred input (floored standard deviation), rad.
    input_scale: Vec<f64>,
    /// Width of the first tanh layer.
    hidden1: usize,
    /// Width of the second tanh layer.
    hidden2: usize,
    /// Layer 1 weights of `h1 = tanh(w1 x + b1)`, `hidden1 x inputs` row-major.
    w1: Vec<f64>,
    /// Layer 1 biases.
    b1: Vec<f64>,
    /// Layer 2 weights of `h2 = tanh(w2 h1 + b2)`, `hidden2 x hidden1` row-major.
    w2: Vec<f64>,
    /// Layer 2 biases.
    b2: Vec<f64>,
    /// Output weights of `y = sigmoid(w3 h2 + b3)`, `classes x hidden2` row-major.
    w3: Vec<f64>,
    /// Output biases.
    b3: Vec<f64>,
    /// The settings it was trained with.
    config: ObserverConfig,
}

/// The serialised form, checked before it becomes an [`Observer`] (non-finite numbers are
/// written by JSON serialisers as `null`, hence the options).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObserverRaw {
    labels: Vec<String>,
    input_mean: Vec<Option<f64>>,
    input_scale: Vec<Option<f64>>,
    hidden1: usize,
    hidden2: usize,
    w1: Vec<Option<f64>>,
    b1: Vec<Option<f64>>,
    w2: Vec<Option<f64>>,
    b2: Vec<Option<f64>>,
    w3: Vec<Option<f64>>,
    b3: Vec<Option<f64>>,
    config: ObserverConfig,
}

/// Why a deserialised observer is unusable.
enum Invalid {
    Shape(String),
    NonFinite(String),
}

impl std::fmt::Display for Invalid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Invalid::Shape(s) => write!(f, "wrong shape: {s}"),
            Invalid::NonFinite(s) => write!(f, "non-finite value: {s}"),
        }
    }
}

impl ObserverRaw {
    fn check(self) -> Result<Observer, Invalid> {
        let n_in = self.input_mean.len();
        let n_out = self.labels.len();
        let (h1, h2) = (self.hidden1, self.hidden2);
        if !(1..=MAX_INPUTS).contains(&n_in) {
            return Err(Invalid::Shape(format!(
                "input_mean has {n_in} entries, expected 1..={MAX_INPUTS} (one per joint)"
            )));
        }
        if !(2..=MAX_CLASSES).contains(&n_out) {
            return Err(Invalid::Shape(format!(
                "labels has {n_out} entries, expected 2..={MAX_CLASSES}"
            )));
        }
        if !(1..=MAX_HIDDEN).contains(&h1) || !(1..=MAX_HIDDEN).contains(&h2) {
            return Err(Invalid::Shape(format!(
                "hidden1 = {h1}, hidden2 = {h2}, each must be in 1..={MAX_HIDDEN}"
            )));
        }
        let expect = [
            ("input_scale", self.input_scale.len(), n_in),
            ("w1", self.w1.len(), h1 * n_in),
            ("b1", self.b1.len(), h1),
            ("w2", self.w2.len(), h2 * h1),
            ("b2", self.b2.len(), h2),
            ("w3", self.w3.len(), n_out * h2),
            ("b3", self.b3.len(), n_out),
        ];
        for (name, found, want) in expect {
            if found != want {
                return Err(Invalid::Shape(format!(
                    "{name} has {found} entries, expected {want} \
                     ({n_in} inputs, hidden1 {h1}, hidden2 {h2}, {n_out} classes)"
                )));
            }
        }
        fn finite(name: &str, v: Vec<Option<f64>>) -> Result<Vec<f64>, Invalid> {
            v.into_iter()
                .enumerate()
                .map(|(i, x)| match x {
                    Some(x) if x.is_finite() => Ok(x),
                    _ => Err(Invalid::NonFinite(format!(
                        "{name}[{i}] is {} (NaN or infinite)",
                        x.map_or("null".to_owned(), |x| x.to_string())
                    ))),
                })
                .collect()
        }
        let input_scale = finite("input_scale", self.input_scale)?;
        if let Some(i) = input_scale.iter().position(|&s| s <= 0.0) {
            return Err(Invalid::Shape(format!(
                "input_scale[{i}] = {} must be positive",
                input_scale[i]
            )));
        }
        self.config
            .validate()
            .map_err(|e| Invalid::Shape(format!("config: {e}")))?;
        Ok(Observer {
            labels: self.labels,
            input_mean: finite("input_mean", self.input_mean)?,
            input_scale,
            hidden1: h1,
            hidden2: h2,
            w1: finite("w1", self.w1)?,
            b1: finite("b1", self.b1)?,
            w2: finite("w2", self.w2)?,
            b2: finite("b2", self.b2)?,
            w3: finite("w3", self.w3)?,
            b3: finite("b3", self.b3)?,
            config: self.config,
        })
    }
}

impl TryFrom<ObserverRaw> for Observer {
    type Error = String;
    fn try_from(raw: ObserverRaw) -> Result<Self, String> {
        raw.check().map_err(|e| e.to_string())
    }
}

/// The header of a saved observer file.
#[derive(Serialize)]
struct ObserverFileOut<'a> {
    format: &'static str,
    version: u64,
    observer: &'a Observer,
}

/// Training rows in standardised form with their classes.
struct Batch {
    /// `n x n_in`, row-major, standardised.
    x: Vec<f64>,
    /// Class of each row.
    class: Vec<usize>,
}

impl Batch {
    fn len(&self) -> usize {
        self.class.len()
    }
}

/// Activations and gradients of one full batch, allocated once per training run.
struct Workspace {
    /// `rows x hidden1` outputs of layer 1.
    a1: Vec<f64>,
    /// `rows x hidden2` outputs of layer 2.
    a2: Vec<f64>,
    /// `rows x classes` loss gradient at the output logits.
    d3: Vec<f64>,
    /// `rows x hidden2` loss gradient at the layer-2 pre-activations.
    d2: Vec<f64>,
    /// `rows x hidden1` loss gradient at the layer-1 pre-activations.
    d1: Vec<f64>,
    /// Gradient per parameter group, order of [`PARAMETER_GROUPS`].
    grad: [Vec<f64>; 6],
}

impl Workspace {
    fn new(obs: &Observer, rows: usize) -> Self {
        let c = obs.labels.len();
        Self {
            a1: vec![0.0; rows * obs.hidden1],
            a2: vec![0.0; rows * obs.hidden2],
            d3: vec![0.0; rows * c],
            d2: vec![0.0; rows * obs.hidden2],
            d1: vec![0.0; rows * obs.hidden1],
            grad: obs.parameters().map(|p| vec![0.0; p.len()]),
        }
    }
}

/// Binary cross-entropy of `sigmoid(z)` against target `y` in {0, 1}, from the logit (stable).
fn bce_logit(z: f64, y: f64) -> f64 {
    z.max(0.0) - z * y + (-z.abs()).exp().ln_1p()
}

/// The logistic function.
fn sigmoid(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

/// `out[j] = act(b[j] + w[j,:] . x)` for a row-major `out.len() x x.len()` matrix `w`.
fn dense(w: &[f64], b: &[f64], x: &[f64], out: &mut [f64], tanh: bool) {
    for ((o, wr), &bj) in out.iter_mut().zip(w.chunks_exact(x.len())).zip(b) {
        let s = bj + dot(wr, x);
        *o = if tanh { tanh_fast(s) } else { s };
    }
}

/// `tanh(s) = (e^{2s} - 1) / (e^{2s} + 1)` with one `exp` (libm's `tanh` costs about three);
/// absolute error about 1e-16, saturated to +-1 beyond |s| = 20 where tanh rounds to +-1.
fn tanh_fast(s: f64) -> f64 {
    if s.abs() > 20.0 {
        return s.signum();
    }
    let e = (2.0 * s).exp();
    (e - 1.0) / (e + 1.0)
}

/// `y += a x` over equal-length slices (the re-slice lets the bounds checks be hoisted).
#[allow(clippy::needless_range_loop)]
fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    let n = y.len();
    let x = &x[..n];
    for i in 0..n {
        y[i] += a * x[i];
    }
}

/// `a . b` with four independent accumulators (not latency-bound like a single running sum).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// Glorot/Xavier-uniform matrix `rows x cols`.
fn glorot(rng: &mut ChaCha8Rng, rows: usize, cols: usize) -> Vec<f64> {
    let a = (6.0 / (rows + cols) as f64).sqrt();
    (0..rows * cols).map(|_| rng.random_range(-a..a)).collect()
}

impl Observer {
    /// The untrained network [`Observer::train`] starts from: standardisation from the training
    /// rows of `ds`, Glorot-uniform weights and zero biases from `cfg.seed`.
    pub fn initialise(ds: &Dataset, cfg: &ObserverConfig) -> Result<Observer, ObserverError> {
        cfg.validate()?;
        let split = Split::new(ds, cfg)?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        Ok(Self::init_from(&split, cfg, &mut rng))
    }

    fn init_from(split: &Split, cfg: &ObserverConfig, rng: &mut ChaCha8Rng) -> Observer {
        let n_in = split.n_in;
        let n_train = split.train.len() as f64;
        let mut input_mean = vec![0.0; n_in];
        for (_, row) in &split.train {
            for (m, x) in input_mean.iter_mut().zip(*row) {
                *m += x / n_train;
            }
        }
        let mut var = vec![0.0; n_in];
        for (_, row) in &split.train {
            for ((v, x), m) in var.iter_mut().zip(*row).zip(&input_mean) {
                *v += (x - m) * (x - m) / n_train;
            }
        }
        let input_scale = var
            .iter()
            .map(|v| v.sqrt().max(cfg.min_input_sd_rad))
            .collect();
        let (h1, h2, c) = (cfg.hidden1, cfg.hidden2, split.labels.len());
        let w1 = glorot(rng, h1, n_in);
        let w2 = glorot(rng, h2, h1);
        let w3 = glorot(rng, c, h2);
        Observer {
            labels: split.labels.clone(),
            input_mean,
            input_scale,
            hidden1: h1,
            hidden2: h2,
            w1,
            b1: vec![0.0; h1],
            w2,
            b2: vec![0.0; h2],
            w3,
            b3: vec![0.0; c],
            config: cfg.clone(),
        }
    }

    /// Trains an observer on the rows of every sequence of `ds` (class = sequence label) and
    /// reports its accuracy on the held-out test set (see [`ObserverConfig`]).
    pub fn train(
        ds: &Dataset,
        cfg: &ObserverConfig,
    ) -> Result<(Observer, ObserverReport), ObserverError> {
        cfg.validate()?;
        let split = Split::new(ds, cfg)?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let mut obs = Self::init_from(&split, cfg, &mut rng);
        let n_in = split.n_in;
        let n_exact = split.train.len();
        let rows = n_exact * (1 + cfg.augment_copies);
        let mut batch = Batch {
            x: vec![0.0; rows * n_in],
            class: Vec::with_capacity(rows),
        };
        for copy in 0..=cfg.augment_copies {
            for (r, (class, theta)) in split.train.iter().enumerate() {
                batch.class.push(*class);
                let at = (copy * n_exact + r) * n_in;
                obs.standardise(theta, &mut batch.x[at..at + n_in]);
            }
        }
        let exact = Batch {
            x: batch.x[..n_exact * n_in].to_vec(),
            class: batch.class[..n_exact].to_vec(),
        };
        let noise_scaled: Vec<f64> = obs
            .input_scale
            .iter()
            .map(|s| cfg.train_noise_sd_rad / s)
            .collect();
        let mut ws = Workspace::new(&obs, rows);
        let sizes = obs.parameters().map(|p| p.len());
        let mut adam = Adam::<f64>::new(
            AdamConfig {
                alpha: cfg.learning_rate,
                beta1: 0.9,
                beta2: 0.999,
                eps: 1e-8,
            },
            sizes.iter().sum(),
        );
        for epoch in 1..=cfg.epochs {
            let (clean, noisy) = batch.x.split_at_mut(n_exact * n_in);
            for (i, x) in noisy.iter_mut().enumerate() {
                let z: f64 = rng.sample(StandardNormal);
                *x = clean[i % (n_exact * n_in)] + noise_scaled[i % n_in] * z;
            }
            let loss = obs.backprop(&batch, &mut ws, true);
            if !loss.is_finite() {
                return Err(ObserverError::Diverged { epoch, loss });
            }
            adam.begin_step();
            let mut offset = 0;
            for (p, g) in obs.parameters_mut().into_iter().zip(&ws.grad) {
                adam.update(offset, p, g);
                offset += p.len();
            }
        }
        let mut ws_exact = Workspace::new(&obs, n_exact);
        let final_loss = obs.backprop(&exact, &mut ws_exact, false);
        if !final_loss.is_finite() {
            return Err(ObserverError::Diverged {
                epoch: cfg.epochs,
                loss: final_loss,
            });
        }
        let train_correct = split
            .train
            .iter()
            .filter(|(c, theta)| obs.classify_unchecked(theta) == *c)
            .count();
        let n_classes = obs.labels.len();
        let mut confusion = vec![vec![0usize; n_classes]; n_classes];
        let mut test_rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x7e57_0b5e_7e57_0b5e);
        let test_rows: Vec<&(usize, &[f64])> = if cfg.holdout_every > 0 {
            split.test.iter().collect()
        } else {
            split.train.iter().collect()
        };
        let mut noisy = vec![0.0; n_in];
        let mut n_test = 0;
        for (class, theta) in test_rows {
            if cfg.holdout_every > 0 {
                confusion[*class][obs.classify_unchecked(theta)] += 1;
                n_test += 1;
            }
            for _ in 0..cfg.test_copies {
                for (y, x) in noisy.iter_mut().zip(*theta) {
                    let z: f64 = test_rng.sample(StandardNormal);
                    *y = x + cfg.test_noise_sd_rad * z;
                }
                confusion[*class][obs.classify_unchecked(&noisy)] += 1;
                n_test += 1;
            }
        }
        let test_correct: usize = (0..n_classes).map(|k| confusion[k][k]).sum();
        let report = ObserverReport {
            train_accuracy: train_correct as f64 / n_exact as f64,
            test_accuracy: test_correct as f64 / n_test as f64,
            confusion,
            final_loss,
            epochs: cfg.epochs,
            n_train: n_exact,
            n_test,
        };
        Ok((obs, report))
    }

    /// Class labels, in output order (class index `k` of [`Observer::classify`] is `labels()[k]`).
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// Number of joint angles per posture.
    pub fn n_inputs(&self) -> usize {
        self.input_mean.len()
    }

    /// The settings the observer was trained with.
    pub fn config(&self) -> &ObserverConfig {
        &self.config
    }

    /// The parameter groups in the order of [`PARAMETER_GROUPS`].
    pub fn parameters(&self) -> [&[f64]; 6] {
        [&self.w1, &self.b1, &self.w2, &self.b2, &self.w3, &self.b3]
    }

    /// Mutable parameter groups in the order of [`PARAMETER_GROUPS`] (for gradient checks).
    #[doc(hidden)]
    pub fn parameters_mut(&mut self) -> [&mut [f64]; 6] {
        [
            &mut self.w1,
            &mut self.b1,
            &mut self.w2,
            &mut self.b2,
            &mut self.w3,
            &mut self.b3,
        ]
    }

    /// `(theta - mean) / scale` into `x`.
    fn standardise(&self, theta: &[f64], x: &mut [f64]) {
        for (((x, t), m), s) in x
            .iter_mut()
            .zip(theta)
            .zip(&self.input_mean)
            .zip(&self.input_scale)
        {
            *x = (t - m) / s;
        }
    }

    fn check_input(&self, theta: &[f64]) -> Result<(), ObserverError> {
        if theta.len() != self.n_inputs() {
            return Err(ObserverError::InputLength {
                expected: self.n_inputs(),
                found: theta.len(),
            });
        }
        if let Some(index) = theta.iter().position(|v| !v.is_finite()) {
            return Err(ObserverError::NonFiniteInput {
                index,
                value: theta[index],
            });
        }
        Ok(())
    }

    /// Output logits `w3 h2 + b3` of one posture into `z` (length = classes); stack buffers only.
    fn logits(&self, theta: &[f64], z: &mut [f64]) {
        let mut x = [0.0; MAX_INPUTS];
        let mut h1 = [0.0; MAX_HIDDEN];
        let mut h2 = [0.0; MAX_HIDDEN];
        let x = &mut x[..self.n_inputs()];
        let h1 = &mut h1[..self.hidden1];
        let h2 = &mut h2[..self.hidden2];
        self.standardise(theta, x);
        dense(&self.w1, &self.b1, x, h1, true);
        dense(&self.w2, &self.b2, h1, h2, true);
        dense(&self.w3, &self.b3, h2, z, false);
    }

    fn classify_unchecked(&self, theta: &[f64]) -> usize {
        let mut z = [0.0; MAX_CLASSES];
        let z = &mut z[..self.labels.len()];
        self.logits(theta, z);
        argmax(z)
    }

    /// Sigmoid outputs (one per class) of posture `theta` (rad) into `out`.
    pub fn outputs(&self, theta: &[f64], out: &mut [f64]) -> Result<(), ObserverError> {
        self.check_input(theta)?;
        if out.len() != self.labels.len() {
            return Err(ObserverError::OutputLength {
                expected: self.labels.len(),
                found: out.len(),
            });
        }
        self.logits(theta, out);
        for o in out.iter_mut() {
            *o = sigmoid(*o);
        }
        Ok(())
    }

    /// Class of posture `theta` (rad): the argmax of the outputs, an index into
    /// [`Observer::labels`] (ties go to the lower index). Allocation-free.
    pub fn classify(&self, theta: &[f64]) -> Result<usize, ObserverError> {
        self.check_input(theta)?;
        Ok(self.classify_unchecked(theta))
    }

    /// Mean over rows of the binary cross-entropy summed over the outputs, and its gradient per
    /// parameter group (order of [`PARAMETER_GROUPS`]); `thetas` is row-major, `n_inputs()`
    /// angles (rad) per row, `classes[r]` the target class of row `r`.
    pub fn loss_and_grad(
        &self,
        thetas: &[f64],
        classes: &[usize],
    ) -> Result<(f64, Vec<Vec<f64>>), ObserverError> {
        let n_in = self.n_inputs();
        if thetas.len() != classes.len() * n_in {
            return Err(ObserverError::InputLength {
                expected: classes.len() * n_in,
                found: thetas.len(),
            });
        }
        for (r, row) in thetas.chunks_exact(n_in).enumerate() {
            self.check_input(row)?;
            if classes[r] >= self.labels.len() {
                return Err(ObserverError::TargetClass {
                    index: r,
                    class: classes[r],
                    n_classes: self.labels.len(),
                });
            }
        }
        let mut batch = Batch {
            x: vec![0.0; thetas.len()],
            class: classes.to_vec(),
        };
        for (x, t) in batch
            .x
            .chunks_exact_mut(n_in)
            .zip(thetas.chunks_exact(n_in))
        {
            self.standardise(t, x);
        }
        let mut ws = Workspace::new(self, classes.len());
        let loss = self.backprop(&batch, &mut ws, true);
        Ok((loss, ws.grad.to_vec()))
    }

    /// Forward pass of the batch; with `grad`, also the gradient into `ws.grad`. Returns the loss.
    fn backprop(&self, batch: &Batch, ws: &mut Workspace, grad: bool) -> f64 {
        let (n_in, h1, h2, c) = (
            self.n_inputs(),
            self.hidden1,
            self.hidden2,
            self.labels.len(),
        );
        let n = batch.len();
        let inv_n = 1.0 / n as f64;
        let mut loss = 0.0;
        let mut z = [0.0; MAX_CLASSES];
        let z = &mut z[..c];
        for r in 0..n {
            let x = &batch.x[r * n_in..(r + 1) * n_in];
            let a1 = &mut ws.a1[r * h1..(r + 1) * h1];
            dense(&self.w1, &self.b1, x, a1, true);
            let a2 = &mut ws.a2[r * h2..(r + 1) * h2];
            dense(&self.w2, &self.b2, a1, a2, true);
            dense(&self.w3, &self.b3, a2, z, false);
            let d3 = &mut ws.d3[r * c..(r + 1) * c];
            for (k, (&zk, d)) in z.iter().zip(d3.iter_mut()).enumerate() {
                let y = if k == batch.class[r] { 1.0 } else { 0.0 };
                loss += bce_logit(zk, y);
                *d = (sigmoid(zk) - y) * inv_n;
            }
        }
        if !grad {
            return loss * inv_n;
        }
        for g in ws.grad.iter_mut() {
            g.fill(0.0);
        }
        let [gw1, gb1, gw2, gb2, gw3, gb3] = &mut ws.grad;
        for r in 0..n {
            let d3 = &ws.d3[r * c..(r + 1) * c];
            let a2 = &ws.a2[r * h2..(r + 1) * h2];
            let d2 = &mut ws.d2[r * h2..(r + 1) * h2];
            d2.fill(0.0);
            for ((&dk, w3r), (gw3r, gb)) in d3
                .iter()
                .zip(self.w3.chunks_exact(h2))
                .zip(gw3.chunks_exact_mut(h2).zip(gb3.iter_mut()))
            {
                *gb += dk;
                axpy(gw3r, dk, a2);
                axpy(d2, dk, w3r);
            }
            for (d, &a) in d2.iter_mut().zip(a2) {
                *d *= 1.0 - a * a;
            }
            let a1 = &ws.a1[r * h1..(r + 1) * h1];
            let d1 = &mut ws.d1[r * h1..(r + 1) * h1];
            d1.fill(0.0);
            for ((&dk, w2r), (gw2r, gb)) in d2
                .iter()
                .zip(self.w2.chunks_exact(h1))
                .zip(gw2.chunks_exact_mut(h1).zip(gb2.iter_mut()))
            {
                *gb += dk;
                axpy(gw2r, dk, a1);
                axpy(d1, dk, w2r);
            }
            let x = &batch.x[r * n_in..(r + 1) * n_in];
            for ((d, &a), (gw1r, gb)) in d1
                .iter_mut()
                .zip(a1)
                .zip(gw1.chunks_exact_mut(n_in).zip(gb1.iter_mut()))
            {
                *d *= 1.0 - a * a;
                *gb += *d;
                axpy(gw1r, *d, x);
            }
        }
        loss * inv_n
    }

    /// Writes the observer as JSON (`"format": "pvrnn-hri observer"`, `"version": 1`)
    /// atomically.
    pub fn save(&self, path: &Path) -> Result<(), ObserverError> {
        if let Err(e) = self.clone().into_raw().check() {
            return Err(match e {
                Invalid::Shape(reason) => ObserverError::Shape {
                    path: path.to_path_buf(),
                    reason,
                },
                Invalid::NonFinite(what) => ObserverError::NonFiniteWeight {
                    path: path.to_path_buf(),
                    what,
                },
            });
        }
        let file = ObserverFileOut {
            format: OBSERVER_FORMAT,
            version: OBSERVER_VERSION,
            observer: self,
        };
        let mut text = serde_json::to_string_pretty(&file).map_err(|e| ObserverError::Json {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        text.push('\n');
        write_atomic(path, text.as_bytes()).map_err(|source| ObserverError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    fn into_raw(self) -> ObserverRaw {
        let opt = |v: Vec<f64>| v.into_iter().map(Some).collect();
        ObserverRaw {
            labels: self.labels,
            input_mean: opt(self.input_mean),
            input_scale: opt(self.input_scale),
            hidden1: self.hidden1,
            hidden2: self.hidden2,
            w1: opt(self.w1),
            b1: opt(self.b1),
            w2: opt(self.w2),
            b2: opt(self.b2),
            w3: opt(self.w3),
            b3: opt(self.b3),
            config: self.config,
        }
    }

    /// Reads an observer written by [`Observer::save`]; errors name the file and the problem
    /// (missing, not JSON, foreign format, wrong version, wrong shapes, non-finite values).
    pub fn load(path: &Path) -> Result<Observer, ObserverError> {
        let p = || path.to_path_buf();
        let text = std::fs::read_to_string(path)
            .map_err(|source| ObserverError::Io { path: p(), source })?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| ObserverError::Json {
                path: p(),
                message: e.to_string(),
            })?;
        let serde_json::Value::Object(mut top) = value else {
            return Err(ObserverError::Format {
                path: p(),
                found: "missing (the file is not a JSON object)".to_owned(),
            });
        };
        match top.get("format") {
            Some(serde_json::Value::String(s)) if s == OBSERVER_FORMAT => {}
            other => {
                return Err(ObserverError::Format {
                    path: p(),
                    found: other.map_or("missing".to_owned(), |v| v.to_string()),
                })
            }
        }
        match top.get("version") {
            Some(v) if v.as_u64() == Some(OBSERVER_VERSION) => {}
            other => {
                return Err(ObserverError::Version {
                    path: p(),
                    found: other.map_or("missing".to_owned(), |v| v.to_string()),
                })
            }
        }
        if let Some(key) = top
            .keys()
            .find(|k| !matches!(k.as_str(), "format" | "version" | "observer"))
        {
            return Err(ObserverError::Json {
                path: p(),
                message: format!("unknown key '{key}' (expected format, version, observer)"),
            });
        }
        let body = top.remove("observer").ok_or_else(|| ObserverError::Json {
            path: p(),
            message: "missing key 'observer'".to_owned(),
        })?;
        let raw = ObserverRaw::deserialize(body).map_err(|e| ObserverError::Json {
            path: p(),
            message: format!("in 'observer': {e}"),
        })?;
        raw.check().map_err(|e| match e {
            Invalid::Shape(reason) => ObserverError::Shape { path: p(), reason },
            Invalid::NonFinite(what) => ObserverError::NonFiniteWeight { path: p(), what },
        })
    }
}

/// Index of the largest value (first on ties).
fn argmax(z: &[f64]) -> usize {
    let mut best = 0;
    for (k, &v) in z.iter().enumerate() {
        if v > z[best] {
            best = k;
        }
    }
    best
}

/// The data set's rows split into training and test rows, with class indices.
struct Split<'a> {
    labels: Vec<String>,
    n_in: usize,
    train: Vec<(usize, &'a [f64])>,
    test: Vec<(usize, &'a [f64])>,
}

impl<'a> Split<'a> {
    fn new(ds: &'a Dataset, cfg: &ObserverConfig) -> Result<Self, ObserverError> {
        let err = |reason: String| ObserverError::Dataset {
            dataset: ds
                .dir()
                .map_or("(in memory)".to_owned(), |d| d.display().to_string()),
            reason,
        };
        let n_in = ds.n_joints();
        if !(1..=MAX_INPUTS).contains(&n_in) {
            return Err(err(format!("{n_in} joints, expected 1..={MAX_INPUTS}")));
        }
        let mut labels: Vec<String> = Vec::new();
        let mut split = Split {
            labels: Vec::new(),
            n_in,
            train: Vec::new(),
            test: Vec::new(),
        };
        for seq in &ds.sequences {
            let class = match labels.iter().position(|l| *l == seq.label) {
                Some(k) => k,
                None => {
                    labels.push(seq.label.clone());
                    labels.len() - 1
                }
            };
            for (t, row) in seq.rows().enumerate() {
                if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                    return Err(err(format!(
                        "sequence {} step {t} joint {j} is {}",
                        seq.label, row[j]
                    )));
                }
                let held = cfg.holdout_every > 0 && t % cfg.holdout_every == cfg.holdout_every - 1;
                if held {
                    split.test.push((class, row));
                } else {
                    split.train.push((class, row));
                }
            }
        }
        if !(2..=MAX_CLASSES).contains(&labels.len()) {
            return Err(err(format!(
                "{} distinct label(s), expected 2..={MAX_CLASSES}",
                labels.len()
            )));
        }
        for (k, l) in labels.iter().enumerate() {
            if !split.train.iter().any(|(c, _)| *c == k) {
                return Err(err(format!("label {l} has no training rows")));
            }
            if cfg.holdout_every > 0 && !split.test.iter().any(|(c, _)| *c == k) {
                return Err(err(format!(
                    "label {l} has no held-out rows (sequence shorter than holdout_every = {})",
                    cfg.holdout_every
                )));
            }
        }
        split.labels = labels;
        Ok(split)
    }
}
