//! In-place Cholesky factorisation and solve of the (small, dense) joint-space mass matrix.

use nalgebra::{DMatrix, DVector};

/// Factor the symmetric matrix `m` as `L L^T` in place (L in the lower triangle; the upper
/// triangle is left as it was). Fails with the index of the first pivot that is not above
/// `rel_tol` times the largest diagonal entry (a singular or indefinite matrix).
pub(crate) fn cholesky_in_place(m: &mut DMatrix<f64>, rel_tol: f64) -> Result<(), usize> {
    let n = m.nrows();
    let scale = (0..n).map(|i| m[(i, i)].abs()).fold(0.0, f64::max);
    let tol = rel_tol * scale;
    for j in 0..n {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= m[(j, k)] * m[(j, k)];
        }
        if d.is_nan() || d <= tol {
            return Err(j);
        }
        let l = d.sqrt();
        m[(j, j)] = l;
        for i in j + 1..n {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= m[(i, k)] * m[(j, k)];
            }
            m[(i, j)] = s / l;
        }
    }
    Ok(())
}

/// Solve `L L^T x = b` in place with the factor of [`cholesky_in_place`].
pub(crate) fn cholesky_solve_in_place(l: &DMatrix<f64>, b: &mut DVector<f64>) {
    let n = l.nrows();
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_and_reports_the_singular_pivot() {
        let a = DMatrix::from_row_slice(3, 3, &[4.0, 2.0, 0.4, 2.0, 3.0, 0.5, 0.4, 0.5, 2.0]);
        let mut l = a.clone();
        cholesky_in_place(&mut l, 1e-12).expect("positive definite");
        let x = DVector::from_vec(vec![0.3, -1.2, 2.5]);
        let mut b = &a * &x;
        cholesky_solve_in_place(&l, &mut b);
        assert!((b - x).abs().max() < 1e-14);
        // column 2 = column 0 + column 1: the third pivot vanishes
        let s = DMatrix::from_row_slice(3, 3, &[2.0, 1.0, 3.0, 1.0, 2.0, 3.0, 3.0, 3.0, 6.0]);
        assert_eq!(cholesky_in_place(&mut s.clone(), 1e-12), Err(2));
        let z = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
        assert_eq!(cholesky_in_place(&mut z.clone(), 1e-12), Err(1));
    }
}
