//! Small dense products for the per-step recurrences (a few columns each), where a general
//! GEMM's packing costs more than the arithmetic. Column-major, caller-owned memory, no
//! allocation. Large products go through [`crate::Real::gemm`] (faer).

use crate::Real;

/// `c (m x n) = a (m x k) * b (k x n)`, or `c += ...` when `accumulate`.
///
/// Register-blocked: a tile of up to 32 rows by up to 4 columns of `c` stays in accumulators
/// while the `k` columns of `a` stream past. Rows go in tiles of 32, 16, 8, 4 and then one at
/// a time; a caller on the hot path pads `m` to a multiple of 4 (zero rows) to avoid the last.
///
/// # Panics
/// If a slice is shorter than its dimensions.
#[inline]
pub fn matmul_nn<T: Real>(
    c: &mut [T],
    a: &[T],
    b: &[T],
    m: usize,
    k: usize,
    n: usize,
    accumulate: bool,
) {
    let (a, b, c) = (&a[..m * k], &b[..k * n], &mut c[..m * n]);
    let mut j0 = 0;
    while j0 < n {
        match n - j0 {
            1 => rows::<T, 1>(c, a, b, m, k, j0, accumulate),
            2 => rows::<T, 2>(c, a, b, m, k, j0, accumulate),
            3 => rows::<T, 3>(c, a, b, m, k, j0, accumulate),
            _ => rows::<T, 4>(c, a, b, m, k, j0, accumulate),
        }
        j0 += (n - j0).min(4);
    }
}

/// All rows of columns `j0..j0+NJ`.
#[inline(always)]
fn rows<T: Real, const NJ: usize>(
    c: &mut [T],
    a: &[T],
    b: &[T],
    m: usize,
    k: usize,
    j0: usize,
    acc: bool,
) {
    debug_assert!(a.len() >= m * k && b.len() >= k * (j0 + NJ) && c.len() >= m * (j0 + NJ));
    let mut i0 = 0;
    while m - i0 >= 32 {
        tile::<T, 32, NJ>(c, a, b, m, k, i0, j0, acc);
        i0 += 32;
    }
    if m - i0 >= 16 {
        tile::<T, 16, NJ>(c, a, b, m, k, i0, j0, acc);
        i0 += 16;
    }
    if m - i0 >= 8 {
        tile::<T, 8, NJ>(c, a, b, m, k, i0, j0, acc);
        i0 += 8;
    }
    if m - i0 >= 4 {
        tile::<T, 4, NJ>(c, a, b, m, k, i0, j0, acc);
        i0 += 4;
    }
    while i0 < m {
        tile::<T, 1, NJ>(c, a, b, m, k, i0, j0, acc);
        i0 += 1;
    }
}

/// `c[i0..i0+R, j0..j0+NJ] (+)= a[i0..i0+R, :] * b[:, j0..j0+NJ]`.
///
/// The caller ([`rows`], from [`matmul_nn`]'s slicing) guarantees `i0 + R <= m`,
/// `a.len() >= m k`, `b.len() >= k (j0 + NJ)` and `c.len() >= m (j0 + NJ)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn tile<T: Real, const R: usize, const NJ: usize>(
    c: &mut [T],
    a: &[T],
    b: &[T],
    m: usize,
    k: usize,
    i0: usize,
    j0: usize,
    acc: bool,
) {
    assert!(i0 + R <= m);
    let mut t = [[T::zero(); R]; NJ];
    let bj: [&[T]; NJ] = std::array::from_fn(|jj| &b[(j0 + jj) * k..(j0 + jj + 1) * k]);
    for (l, acol) in a.chunks_exact(m).take(k).enumerate() {
        let al: &[T; R] = acol[i0..i0 + R].try_into().unwrap();
        for (tj, bcol) in t.iter_mut().zip(&bj) {
            // SAFETY: `l < k` and every `bcol` has length `k`.
            let bv = unsafe { *bcol.get_unchecked(l) };
            for i in 0..R {
                tj[i] = al[i].mul_add(bv, tj[i]);
            }
        }
    }
    for (jj, tj) in t.iter().enumerate() {
        let cj = &mut c[(j0 + jj) * m + i0..(j0 + jj) * m + i0 + R];
        for i in 0..R {
            cj[i] = if acc { cj[i] + tj[i] } else { tj[i] };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_products_match_gemm() {
        for (m, k, n) in [
            (37, 19, 3),
            (16, 5, 1),
            (4, 10, 6),
            (54, 40, 3),
            (71, 9, 5),
            (56, 40, 3),
            (130, 7, 4),
            (120, 3, 2),
            (47, 5, 2),
        ] {
            let a: Vec<f64> = (0..m * k).map(|i| (i as f64 * 0.13).sin()).collect();
            let b: Vec<f64> = (0..k * n).map(|i| (i as f64 * 0.71).cos()).collect();
            let mut c1 = vec![0.5; m * n];
            let mut c2 = c1.clone();
            matmul_nn(&mut c1, &a, &b, m, k, n, true);
            f64::gemm(&mut c2, m, n, &a, m, k, false, &b, k, n, false, 1.0, true);
            assert!(c1.iter().zip(&c2).all(|(x, y)| (x - y).abs() < 1e-12));
        }
    }

    /// Every element, in every tile shape, is its `k` products summed in order with one fused
    /// multiply-add each: equal bit for bit to the scalar loop.
    #[test]
    fn every_element_sums_in_order() {
        for m in [1, 3, 4, 8, 16, 23, 40, 54, 63, 64, 65, 100, 130] {
            for n in 1..=5 {
                let k = 11;
                let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
                let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.53).cos()).collect();
                let c0: Vec<f32> = (0..m * n).map(|i| (i as f32 * 0.11).cos()).collect();
                let mut c = c0.clone();
                matmul_nn(&mut c, &a, &b, m, k, n, true);
                for j in 0..n {
                    for i in 0..m {
                        let mut s = 0.0f32;
                        for l in 0..k {
                            s = a[l * m + i].mul_add(b[j * k + l], s);
                        }
                        let want = c0[j * m + i] + s;
                        assert_eq!(
                            c[j * m + i].to_bits(),
                            want.to_bits(),
                            "m {m} n {n} ({i}, {j})"
                        );
                    }
                }
            }
        }
    }
}
