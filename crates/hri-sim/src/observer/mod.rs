//! The regression observer of spec section 9: a feed-forward classifier of postures into the
//! primitives A, B, C.
//!
//! Architecture (paper, section on the evaluation): the learned joint angles (the Torobo's 12)
//! -> 150 tanh -> 15 tanh -> one sigmoid per class; the class of a posture is the argmax of the
//! outputs \[D\]. Inputs are standardised with the training rows' per-joint mean and standard
//! deviation (floored at [`ObserverConfig::min_input_sd_rad`]). Training is full-batch Adam on the binary
//! cross-entropy of the sigmoid outputs against one-hot targets, on the primitives' rows plus
//! freshly drawn Gaussian-noise copies every epoch; every `holdout_every`-th step of each
//! primitive is held out and tested exactly and with noise. Details and measured numbers:
//! `docs/observer.md`.

use serde::{Deserialize, Serialize};

mod config;
mod file;
mod kernels;
mod train;

pub use config::{ObserverConfig, ObserverError};
use file::ObserverRaw;
use kernels::{axpy, bce_logit, dense, sigmoid, Batch, Workspace};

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

impl Observer {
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
