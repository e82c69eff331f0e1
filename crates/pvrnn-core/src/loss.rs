//! Loss terms of the negative ELBO with NRL's normalisation (spec section 3):
//! `L = (1/J) sum KL(y || x) + (1/Z) sum_k w_k sum KL^k`.

use crate::Real;
use serde::{Deserialize, Serialize};

/// The terms of one loss evaluation, summed over sequences and steps.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LossTerms {
    /// Reconstruction `(1/J) sum_seq sum_t sum_j KL(y_jt || x_jt)`.
    pub recon: f64,
    /// Unweighted KL per layer, `sum_seq sum_t KL_t^k` (no `1/Z`, no `w`).
    pub kl: Vec<f64>,
    /// Weighted regulation per layer, `(1/Z) w_k sum_seq sum_t KL_t^k`.
    pub kl_weighted: Vec<f64>,
    /// The loss `recon + sum_k kl_weighted[k]`.
    pub total: f64,
}

impl LossTerms {
    /// Assembles the terms from the raw sums, with `J` joints, `Z` total z units and weights `w`.
    pub fn new(
        recon_sum: f64,
        kl_sums: &[f64],
        w: &[f64],
        n_joints: usize,
        z_total: usize,
    ) -> Self {
        let recon = recon_sum / n_joints as f64;
        let kl_weighted: Vec<f64> = kl_sums
            .iter()
            .zip(w)
            .map(|(k, w)| w * k / z_total as f64)
            .collect();
        let total = recon + kl_weighted.iter().sum::<f64>();
        Self {
            recon,
            kl: kl_sums.to_vec(),
            kl_weighted,
            total,
        }
    }
}

/// `sum_r y_r log y_r` of one output column (0 log 0 = 0): the constant part of KL(y || x).
pub fn neg_entropy<T: Real>(y: &[T]) -> T {
    y.iter()
        .filter(|&&v| v > T::zero())
        .map(|&v| v * v.ln())
        .sum()
}

/// One output column: per-joint softmax of `logits` into `x`, the sum over joints of
/// KL(y_j || x_j) (returned), and the logit gradient `g = scale * (x - y)`.
/// `offsets` delimit the joint groups; `y_log_y` is [`neg_entropy`] of `y`.
pub fn recon_column<T: Real>(
    offsets: &[usize],
    logits: &[T],
    y: &[T],
    y_log_y: T,
    x: &mut [T],
    g: &mut [T],
    scale: T,
) -> T {
    let mut cross = T::zero();
    for w in offsets.windows(2) {
        let (a, b) = (w[0], w[1]);
        let l = &logits[a..b];
        let m = l.iter().copied().fold(T::neg_infinity(), T::max);
        let xs = &mut x[a..b];
        let mut s = T::zero();
        for (xi, &li) in xs.iter_mut().zip(l) {
            let e = (li - m).exp();
            *xi = e;
            s += e;
        }
        let inv = s.recip();
        let log_s = s.ln();
        for ((xi, gi), (&yi, &li)) in xs.iter_mut().zip(&mut g[a..b]).zip(y[a..b].iter().zip(l)) {
            *xi *= inv;
            *gi = scale * (*xi - yi);
            cross += yi * (li - m - log_s);
        }
    }
    y_log_y - cross
}

/// Per-joint softmax of one column of logits (generation, no loss).
pub fn softmax_groups<T: Real>(offsets: &[usize], logits: &[T], x: &mut [T]) {
    for w in offsets.windows(2) {
        let (a, b) = (w[0], w[1]);
        let m = logits[a..b].iter().copied().fold(T::neg_infinity(), T::max);
        let mut s = T::zero();
        for (xi, &li) in x[a..b].iter_mut().zip(&logits[a..b]) {
            *xi = (li - m).exp();
            s += *xi;
        }
        let inv = s.recip();
        x[a..b].iter_mut().for_each(|v| *v *= inv);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recon_is_kl_and_gradient_is_x_minus_y() {
        let offsets = [0, 3, 5];
        let logits = [0.3, -1.0, 2.0, 0.5, 0.1];
        let y = [0.2, 0.3, 0.5, 0.9, 0.1];
        let mut x = [0.0; 5];
        let mut g = [0.0; 5];
        let kl = recon_column(&offsets, &logits, &y, neg_entropy(&y), &mut x, &mut g, 0.5);
        let mut want = 0.0;
        for w in offsets.windows(2) {
            let z: f64 = logits[w[0]..w[1]].iter().map(|l: &f64| l.exp()).sum();
            for r in w[0]..w[1] {
                let xr = logits[r].exp() / z;
                assert!((x[r] - xr).abs() < 1e-15);
                assert!((g[r] - 0.5 * (xr - y[r])).abs() < 1e-15);
                want += y[r] * (y[r] / xr).ln();
            }
        }
        assert!((kl - want).abs() < 1e-14);
        // Finite differences of the loss in each logit.
        for r in 0..5 {
            let f = |e: f64| {
                let mut l = logits;
                l[r] += e;
                recon_column(
                    &offsets,
                    &l,
                    &y,
                    neg_entropy(&y),
                    &mut [0.0; 5],
                    &mut [0.0; 5],
                    1.0,
                )
            };
            let fd = (f(1e-6) - f(-1e-6)) / 2e-6;
            assert!((fd - 2.0 * g[r]).abs() < 1e-8, "{fd} vs {}", 2.0 * g[r]);
        }
    }

    #[test]
    fn terms_apply_spec_normalisation() {
        let t = LossTerms::new(24.0, &[10.0, 5.0], &[0.01, 0.01], 12, 5);
        assert_eq!(t.recon, 2.0);
        assert!((t.kl_weighted[0] - 0.02).abs() < 1e-15);
        assert!((t.kl_weighted[1] - 0.01).abs() < 1e-15);
        assert!((t.total - 2.03).abs() < 1e-15);
        assert_eq!(neg_entropy(&[0.0f64, 1.0]), 0.0);
    }
}
