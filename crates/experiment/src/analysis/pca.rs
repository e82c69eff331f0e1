//! Principal component analysis of standardised columns (Figs. 6 and 8, spec section 9).
//!
//! Columns are centred and divided by their sample standard deviation (a constant column is only
//! centred); the components are the leading eigenvectors of the resulting correlation matrix
//! (nalgebra's symmetric eigen-decomposition), sorted by decreasing eigenvalue. Sign convention,
//! for reproducible figures: each component's entry of largest magnitude is positive (the first
//! such entry on a tie).

use nalgebra::{DMatrix, SymmetricEigen};

/// Errors of [`Pca::fit`] and [`Pca::transform`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PcaError {
    /// The data length is not `n_rows * n_cols`.
    #[error("PCA: {len} values do not form {n_rows} rows x {n_cols} columns")]
    Shape {
        /// Number of values given.
        len: usize,
        /// Rows asked for.
        n_rows: usize,
        /// Columns asked for.
        n_cols: usize,
    },
    /// Fewer than two rows, no columns, or more components than columns.
    #[error("PCA: cannot fit {n_components} component(s) to {n_rows} row(s) x {n_cols} column(s)")]
    Size {
        /// Rows.
        n_rows: usize,
        /// Columns.
        n_cols: usize,
        /// Components asked for.
        n_components: usize,
    },
    /// A value is NaN or infinite.
    #[error("PCA: value at row {row}, column {col} is not finite ({value})")]
    NonFinite {
        /// 0-based row.
        row: usize,
        /// 0-based column.
        col: usize,
        /// The value.
        value: f64,
    },
}

/// A fitted standardised PCA.
#[derive(Debug, Clone, PartialEq)]
pub struct Pca {
    /// Column means.
    pub mean: Vec<f64>,
    /// Column sample standard deviations (1 for a constant column).
    pub scale: Vec<f64>,
    /// Components, row-major `n_components x n_cols`, unit length.
    pub components: Vec<f64>,
    /// Variance of the standardised data along each component (eigenvalues), decreasing.
    pub explained_variance: Vec<f64>,
    /// `explained_variance` divided by the total standardised variance.
    pub explained_variance_ratio: Vec<f64>,
    n_cols: usize,
}

fn check_finite(data: &[f64], n_cols: usize) -> Result<(), PcaError> {
    match data.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(PcaError::NonFinite {
            row: i / n_cols,
            col: i % n_cols,
            value: data[i],
        }),
        None => Ok(()),
    }
}

impl Pca {
    /// Fits `n_components` components to row-major `data` (`n_rows x n_cols`).
    pub fn fit(
        data: &[f64],
        n_rows: usize,
        n_cols: usize,
        n_components: usize,
    ) -> Result<Self, PcaError> {
        if n_rows < 2 || n_cols == 0 || n_components == 0 || n_components > n_cols {
            return Err(PcaError::Size {
                n_rows,
                n_cols,
                n_components,
            });
        }
        if data.len() != n_rows * n_cols {
            return Err(PcaError::Shape {
                len: data.len(),
                n_rows,
                n_cols,
            });
        }
        check_finite(data, n_cols)?;
        let mut mean = vec![0.0; n_cols];
        for row in data.chunks_exact(n_cols) {
            for (m, v) in mean.iter_mut().zip(row) {
                *m += v;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n_rows as f64);
        let mut scale = vec![0.0; n_cols];
        for row in data.chunks_exact(n_cols) {
            for ((s, v), m) in scale.iter_mut().zip(row).zip(&mean) {
                *s += (v - m).powi(2);
            }
        }
        for s in &mut scale {
            let sd = (*s / (n_rows - 1) as f64).sqrt();
            *s = if sd > 1e-12 { sd } else { 1.0 };
        }
        let z = DMatrix::from_fn(n_rows, n_cols, |r, c| {
            (data[r * n_cols + c] - mean[c]) / scale[c]
        });
        let cov = (z.transpose() * &z) / (n_rows - 1) as f64;
        let eig = SymmetricEigen::new(cov);
        let mut order: Vec<usize> = (0..n_cols).collect();
        order.sort_by(|&a, &b| {
            eig.eigenvalues[b]
                .total_cmp(&eig.eigenvalues[a])
                .then(a.cmp(&b))
        });
        let total: f64 = eig.eigenvalues.iter().map(|v| v.max(0.0)).sum();
        let mut components = Vec::with_capacity(n_components * n_cols);
        let mut explained_variance = Vec::with_capacity(n_components);
        for &k in order.iter().take(n_components) {
            let v = eig.eigenvectors.column(k);
            let max = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let lead = v
                .iter()
                .position(|x| x.abs() >= max * (1.0 - 1e-9))
                .unwrap_or(0);
            let sign = if v[lead] < 0.0 { -1.0 } else { 1.0 };
            components.extend(v.iter().map(|x| sign * x));
            explained_variance.push(eig.eigenvalues[k].max(0.0));
        }
        let explained_variance_ratio = explained_variance
            .iter()
            .map(|v| if total > 0.0 { v / total } else { 0.0 })
            .collect();
        Ok(Self {
            mean,
            scale,
            components,
            explained_variance,
            explained_variance_ratio,
            n_cols,
        })
    }

    /// Number of components.
    pub fn n_components(&self) -> usize {
        self.explained_variance.len()
    }

    /// Number of input columns.
    pub fn n_cols(&self) -> usize {
        self.n_cols
    }

    /// Component `i` (unit vector over the standardised columns).
    pub fn component(&self, i: usize) -> &[f64] {
        &self.components[i * self.n_cols..(i + 1) * self.n_cols]
    }

    /// Projects row-major `data` (any number of rows of `n_cols`) onto the components: row-major
    /// `rows x n_components` scores.
    pub fn transform(&self, data: &[f64]) -> Result<Vec<f64>, PcaError> {
        if !data.len().is_multiple_of(self.n_cols) {
            return Err(PcaError::Shape {
                len: data.len(),
                n_rows: data.len() / self.n_cols,
                n_cols: self.n_cols,
            });
        }
        check_finite(data, self.n_cols)?;
        let k = self.n_components();
        let mut out = Vec::with_capacity(data.len() / self.n_cols * k);
        for row in data.chunks_exact(self.n_cols) {
            for i in 0..k {
                let c = self.component(i);
                let s: f64 = row
                    .iter()
                    .zip(&self.mean)
                    .zip(&self.scale)
                    .zip(c)
                    .map(|(((x, m), sd), w)| (x - m) / sd * w)
                    .sum();
                out.push(s);
            }
        }
        Ok(out)
    }
}

/// Fits two components and returns them with the (PC1, PC2) score of every row.
pub fn pca2(
    data: &[f64],
    n_rows: usize,
    n_cols: usize,
) -> Result<(Pca, Vec<(f64, f64)>), PcaError> {
    let pca = Pca::fit(data, n_rows, n_cols, 2)?;
    let scores = pca.transform(data)?;
    let pts = scores.chunks_exact(2).map(|s| (s[0], s[1])).collect();
    Ok((pca, pts))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn noise(rng: &mut ChaCha8Rng, sd: f64) -> f64 {
        Normal::new(0.0, sd).unwrap().sample(rng)
    }

    #[test]
    fn recovers_a_known_direction_and_orders_variance() {
        // columns 0, 1 and 2 follow one latent s (column 2 with a minus sign); column 3 is noise
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let n = 500;
        let mut data = Vec::new();
        for _ in 0..n {
            let s = noise(&mut rng, 1.0);
            data.extend([
                3.0 * s + noise(&mut rng, 0.05),
                s + 10.0 + noise(&mut rng, 0.02),
                -0.5 * s + noise(&mut rng, 0.01),
                noise(&mut rng, 2.0),
            ]);
        }
        let pca = Pca::fit(&data, n, 4, 4).unwrap();
        let want = [1.0, 1.0, -1.0, 0.0].map(|x: f64| x / 3f64.sqrt());
        let dot: f64 = pca.component(0).iter().zip(want).map(|(a, b)| a * b).sum();
        assert!(dot.abs() > 0.999, "PC1 {:?}", pca.component(0));
        // PC2 is the noise column
        assert!(
            pca.component(1)[3].abs() > 0.99,
            "PC2 {:?}",
            pca.component(1)
        );
        let ev = &pca.explained_variance;
        assert!(ev.windows(2).all(|w| w[0] >= w[1]), "{ev:?}");
        assert!(
            (ev[0] - 3.0).abs() < 0.05 && (ev[1] - 1.0).abs() < 0.15,
            "{ev:?}"
        );
        let r: f64 = pca.explained_variance_ratio.iter().sum();
        assert!((r - 1.0).abs() < 1e-12);
        // sign convention: the largest-magnitude entry of each component is positive
        for i in 0..4 {
            let c = pca.component(i);
            let lead = c
                .iter()
                .cloned()
                .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
            assert!(lead > 0.0, "component {i} {c:?}");
            let norm: f64 = c.iter().map(|x| x * x).sum();
            assert!((norm - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn scores_are_centred_uncorrelated_and_unit_free() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let n = 200;
        let data: Vec<f64> = (0..n * 3)
            .map(|i| noise(&mut rng, 1.0) + (i % 3) as f64 * 0.5 * ((i / 3) as f64 * 0.1).sin())
            .collect();
        let (pca, pts) = pca2(&data, n, 3).unwrap();
        let m0: f64 = pts.iter().map(|p| p.0).sum::<f64>() / n as f64;
        let m1: f64 = pts.iter().map(|p| p.1).sum::<f64>() / n as f64;
        assert!(m0.abs() < 1e-12 && m1.abs() < 1e-12);
        let c01: f64 = pts.iter().map(|p| p.0 * p.1).sum::<f64>() / (n - 1) as f64;
        assert!(c01.abs() < 1e-10, "scores correlate {c01}");
        let v0: f64 = pts.iter().map(|p| p.0 * p.0).sum::<f64>() / (n - 1) as f64;
        assert!((v0 - pca.explained_variance[0]).abs() < 1e-10);
        // rescaling a column (a change of unit) changes nothing after standardisation
        let scaled: Vec<f64> = data
            .iter()
            .enumerate()
            .map(|(i, v)| if i % 3 == 1 { v * 57.3 } else { *v })
            .collect();
        let (_, pts2) = pca2(&scaled, n, 3).unwrap();
        for (a, b) in pts.iter().zip(&pts2) {
            assert!((a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9);
        }
    }

    #[test]
    fn constant_column_is_harmless() {
        let data: Vec<f64> = (0..20)
            .flat_map(|i| [i as f64, 5.0, (i * i) as f64])
            .collect();
        let pca = Pca::fit(&data, 20, 3, 2).unwrap();
        assert_eq!(pca.scale[1], 1.0);
        assert!(pca.component(0)[1].abs() < 1e-12 && pca.component(1)[1].abs() < 1e-12);
        assert!(pca.transform(&data).unwrap().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn bad_input_is_an_error() {
        assert_eq!(
            Pca::fit(&[1.0; 5], 2, 3, 2).unwrap_err().to_string(),
            "PCA: 5 values do not form 2 rows x 3 columns"
        );
        assert!(matches!(
            Pca::fit(&[1.0; 3], 1, 3, 2),
            Err(PcaError::Size { .. })
        ));
        assert!(matches!(
            Pca::fit(&[1.0; 6], 2, 3, 4),
            Err(PcaError::Size { .. })
        ));
        let mut d = vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        d[4] = f64::NAN;
        let e = Pca::fit(&d, 2, 3, 1).unwrap_err();
        assert!(
            matches!(e, PcaError::NonFinite { row: 1, col: 1, .. }),
            "{e}"
        );
        assert_eq!(
            e.to_string(),
            "PCA: value at row 1, column 1 is not finite (NaN)"
        );
        let pca = Pca::fit(&[1.0, 2.0, 3.0, 5.0, 6.0, 9.0], 2, 3, 1).unwrap();
        assert!(matches!(
            pca.transform(&[1.0; 4]),
            Err(PcaError::Shape { .. })
        ));
    }
}
