//! The observer's dense kernels and its full-batch workspace.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::Observer;

/// Training rows in standardised form with their classes.
pub(super) struct Batch {
    /// `n x n_in`, row-major, standardised.
    pub(super) x: Vec<f64>,
    /// Class of each row.
    pub(super) class: Vec<usize>,
}

impl Batch {
    pub(super) fn len(&self) -> usize {
        self.class.len()
    }
}

/// Activations and gradients of one full batch, allocated once per training run.
pub(super) struct Workspace {
    /// `rows x hidden1` outputs of layer 1.
    pub(super) a1: Vec<f64>,
    /// `rows x hidden2` outputs of layer 2.
    pub(super) a2: Vec<f64>,
    /// `rows x classes` loss gradient at the output logits.
    pub(super) d3: Vec<f64>,
    /// `rows x hidden2` loss gradient at the layer-2 pre-activations.
    pub(super) d2: Vec<f64>,
    /// `rows x hidden1` loss gradient at the layer-1 pre-activations.
    pub(super) d1: Vec<f64>,
    /// Gradient per parameter group, order of [`PARAMETER_GROUPS`].
    pub(super) grad: [Vec<f64>; 6],
}

impl Workspace {
    pub(super) fn new(obs: &Observer, rows: usize) -> Self {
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
pub(super) fn bce_logit(z: f64, y: f64) -> f64 {
    z.max(0.0) - z * y + (-z.abs()).exp().ln_1p()
}

/// The logistic function.
pub(super) fn sigmoid(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

/// `out[j] = act(b[j] + w[j,:] . x)` for a row-major `out.len() x x.len()` matrix `w`.
pub(super) fn dense(w: &[f64], b: &[f64], x: &[f64], out: &mut [f64], tanh: bool) {
    for ((o, wr), &bj) in out.iter_mut().zip(w.chunks_exact(x.len())).zip(b) {
        let s = bj + dot(wr, x);
        *o = if tanh { tanh_fast(s) } else { s };
    }
}

/// `tanh(s) = (e^{2s} - 1) / (e^{2s} + 1)` with one `exp` (libm's `tanh` costs about three);
/// absolute error about 1e-16, saturated to +-1 beyond |s| = 20 where tanh rounds to +-1.
pub(super) fn tanh_fast(s: f64) -> f64 {
    if s.abs() > 20.0 {
        return s.signum();
    }
    let e = (2.0 * s).exp();
    (e - 1.0) / (e + 1.0)
}

/// `y += a x` over equal-length slices (the re-slice lets the bounds checks be hoisted).
#[allow(clippy::needless_range_loop)]
pub(super) fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    let n = y.len();
    let x = &x[..n];
    for i in 0..n {
        y[i] += a * x[i];
    }
}

/// `a . b` with four independent accumulators (not latency-bound like a single running sum).
pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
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
pub(super) fn glorot(rng: &mut ChaCha8Rng, rows: usize, cols: usize) -> Vec<f64> {
    let a = (6.0 / (rows + cols) as f64).sqrt();
    (0..rows * cols).map(|_| rng.random_range(-a..a)).collect()
}
