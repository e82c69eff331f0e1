//! The scalar type of the network: `f32` on the hot path, `f64` for gradient checks.

use faer::{Accum, MatMut, MatRef, Par};
use hri_common::dispatch::{self, Isa};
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

    /// The slice as `f32` when `Self` is `f32`: lets a generic kernel dispatch to explicit
    /// `f32` code ([`crate::kernels::matvec_padded`]).
    fn as_f32(xs: &[Self]) -> Option<&[f32]>;

    /// [`Real::as_f32`] for a mutable slice.
    fn as_f32_mut(xs: &mut [Self]) -> Option<&mut [f32]>;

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

    /// `x <- exp(x)` element-wise. `f32`: a vectorisable polynomial (relative error below
    /// 3e-7 on [-87, 88], inputs below -87.3 give about 1e-38); `f64`: the correctly rounded libm.
    fn exp_in_place(xs: &mut [Self]);

    /// [`Real::exp_in_place`] compiled into its caller, for a kernel that already runs in a
    /// path's build (`dispatch`): the loop takes the caller's instructions; the AVX-512 kernel is
    /// still chosen at run time. The same bits.
    fn exp_in_place_inline(xs: &mut [Self]);

    /// Scalar `exp` with the same implementation as [`Real::exp_in_place`].
    fn exp_fast(self) -> Self;

    /// `tanh(x)`. `f32`: a branch-free rational approximation (absolute error below 1e-6);
    /// `f64`: libm.
    fn tanh_fast(self) -> Self;
}

/// Constants of [`exp_f32`] (and of its 512-bit copy).
const EXP_LOG2E: f32 = std::f32::consts::LOG2_E;
const EXP_LN2_HI: f32 = 0.693_359_4;
const EXP_LN2_LO: f32 = -2.121_944_4e-4;
const EXP_LO: f32 = -87.336_55;
const EXP_HI: f32 = 88.376_26;
/// 1.5 * 2^23: adding it rounds to an integer held in the low mantissa bits.
const EXP_SHIFT: f32 = 12_582_912.0;
const EXP_P: [f32; 6] = [
    1.987_569_1e-4,
    1.398_199_9e-3,
    8.333_452e-3,
    4.166_579_6e-2,
    1.666_666_5e-1,
    0.5,
];

/// Vectorisable `exp` for `f32` (Cephes polynomial on the reduced argument).
#[inline(always)]
fn exp_f32(x: f32) -> f32 {
    let x = x.clamp(EXP_LO, EXP_HI);
    // Round to nearest with the 1.5 * 2^23 trick (vectorises without a rounding instruction).
    let shifted = x * EXP_LOG2E + EXP_SHIFT;
    let n = shifted - EXP_SHIFT;
    let r = x - n * EXP_LN2_HI - n * EXP_LN2_LO;
    let mut p = EXP_P[0];
    for &c in &EXP_P[1..] {
        p = p.mul_add(r, c);
    }
    let e = (p * r).mul_add(r, r) + 1.0;
    // The integer n sits in the low mantissa bits of the shifted float: no conversion.
    let k = shifted.to_bits().wrapping_sub(EXP_SHIFT.to_bits());
    let scale = f32::from_bits(k.wrapping_add(127) << 23);
    e * scale
}

/// 512-bit copies of the `f32` kernels (run where the active path is [`Isa::Avx512`]): the same
/// operations in the same order, so the same bits.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512 {
    use super::{EXP_HI, EXP_LN2_HI, EXP_LN2_LO, EXP_LO, EXP_LOG2E, EXP_P, EXP_SHIFT};
    use std::arch::x86_64::*;

    /// [`super::exp_f32`] on 16 lanes.
    #[target_feature(enable = "avx512f")]
    #[inline]
    pub(crate) fn exp16(x: __m512) -> __m512 {
        let set = _mm512_set1_ps;
        // `clamp`: below EXP_LO -> EXP_LO, then above EXP_HI -> EXP_HI (NaN passes through).
        let x = _mm512_min_ps(set(EXP_HI), _mm512_max_ps(set(EXP_LO), x));
        let shifted = _mm512_add_ps(_mm512_mul_ps(x, set(EXP_LOG2E)), set(EXP_SHIFT));
        let n = _mm512_sub_ps(shifted, set(EXP_SHIFT));
        let r = _mm512_sub_ps(
            _mm512_sub_ps(x, _mm512_mul_ps(n, set(EXP_LN2_HI))),
            _mm512_mul_ps(n, set(EXP_LN2_LO)),
        );
        let mut p = set(EXP_P[0]);
        for &c in &EXP_P[1..] {
            p = _mm512_fmadd_ps(p, r, set(c));
        }
        let e = _mm512_add_ps(_mm512_fmadd_ps(_mm512_mul_ps(p, r), r, r), set(1.0));
        let k = _mm512_sub_epi32(
            _mm512_castps_si512(shifted),
            _mm512_set1_epi32(EXP_SHIFT.to_bits() as i32),
        );
        let scale = _mm512_castsi512_ps(_mm512_slli_epi32::<23>(_mm512_add_epi32(
            k,
            _mm512_set1_epi32(127),
        )));
        _mm512_mul_ps(e, scale)
    }

    /// The mask of the first `n` (at most 16) lanes.
    #[inline(always)]
    pub(crate) fn tail_mask(n: usize) -> __mmask16 {
        ((1u32 << n) - 1) as __mmask16
    }

    /// `xs <- exp(xs)`, 16 lanes at a time, the tail masked.
    #[target_feature(enable = "avx512f")]
    pub(crate) fn exp_in_place(xs: &mut [f32]) {
        let (n, ptr) = (xs.len(), xs.as_mut_ptr());
        let mut i = 0;
        while i + 16 <= n {
            // SAFETY: elements i .. i + 16 <= n of `xs`.
            unsafe { _mm512_storeu_ps(ptr.add(i), exp16(_mm512_loadu_ps(ptr.add(i)))) };
            i += 16;
        }
        if i < n {
            let mask = tail_mask(n - i);
            // SAFETY: the unmasked lanes are elements i .. n of `xs`; masked-off lanes are not
            // touched.
            unsafe {
                let v = exp16(_mm512_maskz_loadu_ps(mask, ptr.add(i)));
                _mm512_mask_storeu_ps(ptr.add(i), mask, v);
            }
        }
    }
}

hri_common::dispatched! {
    /// [`exp_f32`] over a slice on the active kernel path.
    fn exp_on_path[](xs: &mut [f32]) = exp_slice;
}

/// [`exp_f32`] over a slice.
#[inline(always)]
fn exp_slice(xs: &mut [f32]) {
    xs.iter_mut().for_each(|x| *x = exp_f32(*x));
}

/// Branch-free rational `tanh` for `f32` (odd 13/6 minimax form, clamped where it saturates).
#[inline(always)]
fn tanh_f32(x: f32) -> f32 {
    let x = x.clamp(-7.905_311, 7.905_311);
    let x2 = x * x;
    let mut p = -2.760_768_5e-16f32;
    p = p.mul_add(x2, 2.000_188e-13);
    p = p.mul_add(x2, -8.604_672e-11);
    p = p.mul_add(x2, 5.122_297e-8);
    p = p.mul_add(x2, 1.485_722_4e-5);
    p = p.mul_add(x2, 6.372_619_3e-4);
    p = p.mul_add(x2, 4.893_524_6e-3);
    p *= x;
    let mut q = 1.198_258_4e-6f32;
    q = q.mul_add(x2, 1.185_347_1e-4);
    q = q.mul_add(x2, 2.268_434_6e-3);
    q = q.mul_add(x2, 4.893_525e-3);
    p / q
}

/// [`Real::gemm`] on the portable path: every element sums its `k` products in order with one
/// fused multiply-add each, from zero, as faer does on a CPU with FMA
/// (`gemm_sums_each_element_in_order`), then `c = alpha s` or `c += alpha s`. faer on a CPU
/// without FMA (x86-64 before AVX2) multiplies and adds separately, so without this a model
/// trained there would differ in its bits from one trained on any other host. `a` and `b` are
/// `(data, rows, transposed)` of the stored matrices; `op(a)` is `m x k`, `op(b)` `k x n`.
#[allow(clippy::too_many_arguments)]
fn gemm_in_order<T: Float>(
    c: &mut [T],
    (m, n, k): (usize, usize, usize),
    (a, a_rows, ta): (&[T], usize, bool),
    (b, b_rows, tb): (&[T], usize, bool),
    alpha: T,
    accumulate: bool,
) {
    let av = |i: usize, l: usize| {
        if ta {
            a[l + i * a_rows]
        } else {
            a[i + l * a_rows]
        }
    };
    let bv = |l: usize, j: usize| {
        if tb {
            b[j + l * b_rows]
        } else {
            b[l + j * b_rows]
        }
    };
    for j in 0..n {
        for i in 0..m {
            let s = (0..k).fold(T::zero(), |s, l| av(i, l).mul_add(bv(l, j), s));
            let e = &mut c[i + j * m];
            *e = if accumulate {
                *e + alpha * s
            } else {
                alpha * s
            };
        }
    }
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
            #[inline(always)]
            fn as_f32(xs: &[Self]) -> Option<&[f32]> {
                <$t as Kernels>::as_f32(xs)
            }
            #[inline(always)]
            fn as_f32_mut(xs: &mut [Self]) -> Option<&mut [f32]> {
                <$t as Kernels>::as_f32_mut(xs)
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
                if dispatch::active() == Isa::Portable {
                    // faer on a CPU without FMA multiplies and adds separately (other bits).
                    let k = if trans_a { a_rows } else { a_cols };
                    let (a, b) = ((a, a_rows, trans_a), (b, b_rows, trans_b));
                    gemm_in_order(c, (c_rows, c_cols, k), a, b, alpha, accumulate);
                    return;
                }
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
            #[inline]
            fn exp_in_place(xs: &mut [Self]) {
                Self::exp_impl(xs)
            }
            #[inline(always)]
            fn exp_in_place_inline(xs: &mut [Self]) {
                Self::exp_inline(xs)
            }
            #[inline(always)]
            fn exp_fast(self) -> Self {
                Self::exp_one(self)
            }
            #[inline(always)]
            fn tanh_fast(self) -> Self {
                Self::tanh_impl(self)
            }
        }
    };
}

/// Per-type kernels behind [`Real::exp_in_place`], [`Real::tanh_fast`] and [`Real::as_f32`].
trait Kernels: Sized {
    fn as_f32(xs: &[Self]) -> Option<&[f32]>;
    fn as_f32_mut(xs: &mut [Self]) -> Option<&mut [f32]>;
    fn exp_impl(xs: &mut [Self]);
    fn exp_inline(xs: &mut [Self]);
    fn exp_one(x: Self) -> Self;
    fn tanh_impl(x: Self) -> Self;
}

impl Kernels for f32 {
    #[inline(always)]
    fn as_f32(xs: &[f32]) -> Option<&[f32]> {
        Some(xs)
    }
    #[inline(always)]
    fn as_f32_mut(xs: &mut [f32]) -> Option<&mut [f32]> {
        Some(xs)
    }
    #[inline]
    fn exp_impl(xs: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        if dispatch::active() == Isa::Avx512 {
            // SAFETY: the active path is `Avx512` only on a CPU with AVX-512F (`dispatch`).
            unsafe { avx512::exp_in_place(xs) };
            return;
        }
        exp_on_path(xs);
    }
    #[inline(always)]
    fn exp_inline(xs: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        if dispatch::active() == Isa::Avx512 {
            // SAFETY: the active path is `Avx512` only on a CPU with AVX-512F (`dispatch`).
            unsafe { avx512::exp_in_place(xs) };
            return;
        }
        xs.iter_mut().for_each(|x| *x = exp_f32(*x));
    }
    #[inline(always)]
    fn exp_one(x: f32) -> f32 {
        exp_f32(x)
    }
    #[inline(always)]
    fn tanh_impl(x: f32) -> f32 {
        tanh_f32(x)
    }
}

impl Kernels for f64 {
    #[inline(always)]
    fn as_f32(_: &[f64]) -> Option<&[f32]> {
        None
    }
    #[inline(always)]
    fn as_f32_mut(_: &mut [f64]) -> Option<&mut [f32]> {
        None
    }
    #[inline]
    fn exp_impl(xs: &mut [f64]) {
        xs.iter_mut().for_each(|x| *x = x.exp());
    }
    #[inline(always)]
    fn exp_inline(xs: &mut [f64]) {
        Self::exp_impl(xs)
    }
    #[inline(always)]
    fn exp_one(x: f64) -> f64 {
        x.exp()
    }
    #[inline(always)]
    fn tanh_impl(x: f64) -> f64 {
        x.tanh()
    }
}

impl_real!(f32, "f32");
impl_real!(f64, "f64");

#[cfg(test)]
mod tests {
    use super::*;

    /// faer sums every element of a product in order of `k` with one fused multiply-add each,
    /// on the shapes of the network's output layer (training: 270 columns; the regression
    /// window: 20), both ways round and with either operand transposed. So the hand-written
    /// kernels that also sum in order ([`crate::kernels::matmul_nn`]) agree with it bit for
    /// bit, a caller may store a frozen operand transposed without changing a result, and a
    /// faer upgrade that changed the order (and with it every trained model's bits) fails here.
    #[test]
    fn gemm_sums_each_element_in_order() {
        for (m, n, k) in [(20, 286, 40), (40, 20, 286), (270, 286, 40), (40, 270, 286)] {
            // op(a) is m x k, op(b) k x n; element (i, l) of op(a) is av(i, l), and so on.
            let av = |i: usize, l: usize| ((i * k + l) as f32 * 0.377).sin();
            let bv = |l: usize, j: usize| ((l * n + j) as f32 * 0.913).cos();
            let want: Vec<f32> = (0..m * n)
                .map(|e| (0..k).fold(0f32, |s, l| av(e % m, l).mul_add(bv(l, e / m), s)))
                .collect();
            for (ta, tb) in [(false, false), (true, false), (false, true), (true, true)] {
                let a: Vec<f32> = if ta {
                    (0..k * m).map(|e| av(e / k, e % k)).collect()
                } else {
                    (0..m * k).map(|e| av(e % m, e / m)).collect()
                };
                let b: Vec<f32> = if tb {
                    (0..n * k).map(|e| bv(e / n, e % n)).collect()
                } else {
                    (0..k * n).map(|e| bv(e % k, e / k)).collect()
                };
                let (ar, ac) = if ta { (k, m) } else { (m, k) };
                let (br, bc) = if tb { (n, k) } else { (k, n) };
                let mut c = vec![0f32; m * n];
                f32::gemm(&mut c, m, n, &a, ar, ac, ta, &b, br, bc, tb, 1.0, false);
                for (e, (x, y)) in c.iter().zip(&want).enumerate() {
                    assert_eq!(x.to_bits(), y.to_bits(), "{m}x{n}x{k} {ta} {tb} at {e}");
                }
            }
        }
    }

    /// The portable path's in-order product gives faer's bits (on a CPU with FMA, where faer
    /// sums in order: the test above), every operand transposed or not, replacing or adding to
    /// `c`; on a CPU without FMA the test above fails for faer and this one still holds for
    /// the portable path (checked under `qemu-x86_64 -cpu Nehalem`).
    #[test]
    fn portable_gemm_sums_in_order_like_faer() {
        let (m, n, k) = (23, 17, 40);
        let wave =
            |len: usize, f: f32| -> Vec<f32> { (0..len).map(|e| (e as f32 * f).sin()).collect() };
        for (ta, tb) in [(false, false), (true, false), (false, true), (true, true)] {
            for acc in [false, true] {
                let (a, b) = (wave(m * k, 0.377), wave(k * n, 0.913));
                let (ar, ac) = if ta { (k, m) } else { (m, k) };
                let (br, bc) = if tb { (n, k) } else { (k, n) };
                let c0 = wave(m * n, 0.5);
                let mut portable = c0.clone();
                let ops = ((&a[..], ar, ta), (&b[..], br, tb));
                gemm_in_order(&mut portable, (m, n, k), ops.0, ops.1, 1.0, acc);
                if dispatch::active() == Isa::Portable {
                    continue;
                }
                let mut faer = c0.clone();
                f32::gemm(&mut faer, m, n, &a, ar, ac, ta, &b, br, bc, tb, 1.0, acc);
                for (e, (x, y)) in portable.iter().zip(&faer).enumerate() {
                    assert_eq!(x.to_bits(), y.to_bits(), "{ta} {tb} acc {acc} at {e}");
                }
            }
        }
    }

    /// `exp_in_place` (512-bit code on the AVX-512 path) gives the bits of the scalar
    /// `exp_fast` on every length (tails masked), across the clamp and on NaN and infinities.
    #[test]
    fn exp_in_place_equals_the_scalar_exp() {
        let mut xs: Vec<f32> = (0..4000).map(|i| (i as f32 - 2000.0) * 0.0517).collect();
        xs.extend([
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -87.4,
            88.4,
            0.0,
            -0.0,
        ]);
        for len in [0, 1, 5, 15, 16, 17, 31, 33, 220, xs.len()] {
            let mut v = xs[..len].to_vec();
            f32::exp_in_place(&mut v);
            for (&got, &x) in v.iter().zip(&xs) {
                let want = x.exp_fast();
                assert!(
                    got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                    "exp({x}) = {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn fast_exp_and_tanh_are_accurate() {
        let mut worst_exp = 0.0f64;
        let mut worst_tanh = 0.0f64;
        for i in 0..=200_000 {
            let x = -87.0 + 175.0 * i as f64 / 200_000.0;
            let mut v = [x as f32];
            f32::exp_in_place(&mut v);
            let want = (x as f32 as f64).exp();
            worst_exp = worst_exp.max(((v[0] as f64) - want).abs() / want);
            let t = -10.0 + 20.0 * i as f64 / 200_000.0;
            let got = (t as f32).tanh_fast() as f64;
            worst_tanh = worst_tanh.max((got - (t as f32 as f64).tanh()).abs());
        }
        assert!(worst_exp < 3e-7, "exp relative error {worst_exp:e}");
        assert!(worst_tanh < 1e-6, "tanh absolute error {worst_tanh:e}");
        let mut v = [-200.0f32, 0.0];
        f32::exp_in_place(&mut v);
        assert!(v[0] >= 0.0 && v[0] < 1e-37 && v[1] == 1.0);
        assert_eq!(0.0f32.tanh_fast(), 0.0);
        assert!((20.0f32.tanh_fast() - 1.0).abs() < 1e-6);
    }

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
