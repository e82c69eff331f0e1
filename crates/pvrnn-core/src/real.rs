//! The scalar type of the network: `f32` on the hot path, `f64` for gradient checks.

use faer::{Accum, MatMut, MatRef, Par};
use num_traits::{Float, FromPrimitive};
use std::fmt::{Debug, Display};
use std::iter::Sum;
use std::ops::{AddAssign, DivAssign, MulAssign, SubAssign};

/// A floating-point scalar the network is generic over.
pub trait Real:
    Float
    + FromPrimitive
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Default
    + Debug
    + Display
    + Send
    + Sync
    + Sum
    + 'static
{
    /// Name used in file headers and tensor dtypes ("f32" or "f64").
    const NAME: &'static str;

    /// Converts from `f64` (rounding for `f32`).
    fn of(x: f64) -> Self;

    /// Converts to `f64` exactly.
    fn to_f64_exact(self) -> f64;

    /// `c = alpha * op(a) * op(b) (+ c if accumulate)`, all column-major with the leading
    /// dimension equal to the row count; `op` transposes when the flag is set.
    /// `a` is stored as `a_rows x a_cols` before `op`, likewise `b`.
    #[allow(clippy::too_many_arguments)]
    fn gemm(
        c: &mut [Self],
        c_rows: usize,
        c_cols: usize,
        a: &[Self],
        a_rows: usize,
        a_cols: usize,
        trans_a: bool,
        b: &[Self],
        b_rows: usize,
        b_cols: usize,
        trans_b: bool,
        alpha: Self,
        accumulate: bool,
    );
}

macro_rules! impl_real {
    ($t:ty, $name:literal) => {
        impl Real for $t {
            const NAME: &'static str = $name;
            #[inline(always)]
            fn of(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn to_f64_exact(self) -> f64 {
                self as f64
            }
            fn gemm(
                c: &mut [Self],
                c_rows: usize,
                c_cols: usize,
                a: &[Self],
                a_rows: usize,
                a_cols: usize,
                trans_a: bool,
                b: &[Self],
                b_rows: usize,
                b_cols: usize,
                trans_b: bool,
                alpha: Self,
                accumulate: bool,
            ) {
                let a = MatRef::from_column_major_slice(&a[..a_rows * a_cols], a_rows, a_cols);
                let b = MatRef::from_column_major_slice(&b[..b_rows * b_cols], b_rows, b_cols);
                let a = if trans_a { a.transpose() } else { a };
                let b = if trans_b { b.transpose() } else { b };
                let c =
                    MatMut::from_column_major_slice_mut(&mut c[..c_rows * c_cols], c_rows, c_cols);
                let beta = if accumulate {
                    Accum::Add
                } else {
                    Accum::Replace
                };
                faer::linalg::matmul::matmul(c, beta, a, b, alpha, Par::Seq);
            }
        }
    };
}

impl_real!(f32, "f32");
impl_real!(f64, "f64");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gemm_matches_naive_with_transposes() {
        let (m, n, k) = (5, 3, 4);
        let a: Vec<f64> = (0..m * k).map(|i| (i as f64 * 0.37).sin()).collect();
        let b: Vec<f64> = (0..k * n).map(|i| (i as f64 * 0.91).cos()).collect();
        let mut c = vec![1.0; m * n];
        f64::gemm(&mut c, m, n, &a, m, k, false, &b, k, n, false, 2.0, true);
        for i in 0..m {
            for j in 0..n {
                let s: f64 = (0..k).map(|l| a[i + l * m] * b[l + j * k]).sum();
                assert!((c[i + j * m] - (1.0 + 2.0 * s)).abs() < 1e-12);
            }
        }
        // a^T stored as k x m, b^T stored as n x k
        let at: Vec<f64> = (0..k * m).map(|idx| a[(idx / k) + (idx % k) * m]).collect();
        let bt: Vec<f64> = (0..n * k).map(|idx| b[(idx / n) + (idx % n) * k]).collect();
        let mut c2 = vec![0.0; m * n];
        f64::gemm(&mut c2, m, n, &at, k, m, true, &bt, n, k, true, 1.0, false);
        for i in 0..m * n {
            assert!((2.0 * c2[i] + 1.0 - c[i]).abs() < 1e-12);
        }
    }
}
