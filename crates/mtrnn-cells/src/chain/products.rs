//! The product strategies of the layer loop: how `W_head d_{t-1}` (Eqs. 4, 6), `W_in x_t`
//! (Eq. 2) and, backwards, their transposes are computed. The loop in [`super::forward`] and
//! [`super::backward`] is one; only these products differ between training (a batch of
//! sequences, weights that change every step: [`Batched`]), the regression window (one
//! sequence, frozen weights prepared once: [`Column`]) and generation (one column straight
//! from the parameters: [`Single`]).

use crate::network::Network;
use pvrnn_core::kernels::{matmul_nn, matvec_padded, LANES};
use pvrnn_core::Real;

/// The forward products of one layer `k`. Outputs are column-major with the row strides
/// [`Forward::head_rows`] and [`Forward::input_rows`], `bsz` columns.
pub(crate) trait Forward<T: Real> {
    /// The number of sequences the strategy runs, if fixed: the loops then compile for it.
    const SEQS: Option<usize> = None;
    /// Row padding of the layer buffers this strategy writes (`dx`, `tmp`).
    fn pad(n: usize) -> usize;
    /// Row stride of the head products for `4z` rows.
    fn head_rows(z4: usize) -> usize;
    /// Row stride of the input products for `d` rows.
    fn input_rows(d: usize) -> usize;
    /// `out = W_head d_{t-1}` (Eqs. 4 and 6 before the activations), `prev` `d x bsz`.
    fn head(&self, net: &Network<T>, k: usize, out: &mut [T], prev: &[T], bsz: usize);
    /// `out = W_in x_t` (Eq. 2 before the bias), `x` `in x bsz`.
    fn input(&self, net: &Network<T>, k: usize, out: &mut [T], x: &[T], bsz: usize);
}

/// The backward products of one layer `k` (BPTT of Eq. 7's gradient).
pub(crate) trait Backward<T: Real>: Forward<T> {
    /// `dx = W_in^T dpre`, `dx` with row stride `pad(in)`, rows past `in` zero.
    fn input_t(&self, k: usize, dx: &mut [T], dpre: &[T], bsz: usize);
    /// `dd += W_head^T dhead` (`dd` `d x bsz`, `dhead` `4z x bsz`), `tmp` scratch.
    fn head_t_add(&self, k: usize, dd: &mut [T], tmp: &mut [T], dhead: &[T], bsz: usize);
    /// NRL's routing into `d^k` ([`crate::GradientMode::Nrl`]): `dd += W_td^k g`, `g` the
    /// `dpre` of layer `k+1`, with layer `k`'s own top-down block `W_td^k` (`d_k x d_{k+1}`).
    fn nrl_down(
        &self,
        net: &Network<T>,
        k: usize,
        dd: &mut [T],
        tmp: &mut [T],
        g: &[T],
        bsz: usize,
    );
    /// NRL's routing into `d^{k+1}`: `dd += W_bu^{k+1} g`, `g` the `dpre` of layer `k`, with
    /// layer `k+1`'s own bottom-up block `W_bu^{k+1}` (`d_{k+1} x d_k`).
    fn nrl_up(&self, net: &Network<T>, k: usize, dd: &mut [T], tmp: &mut [T], g: &[T], bsz: usize);
}

/// Offsets into the parameters of NRL's routing blocks between layers `k` and `k+1` (each in
/// its layer's column-major `W_in`): layer `k`'s top-down block (input rows from
/// `d_k + z_k + d_{k-1}`) and layer `k+1`'s bottom-up block (input rows from
/// `d_{k+1} + z_{k+1}`).
fn nrl_blocks<T: Real>(net: &Network<T>, k: usize) -> (usize, usize) {
    let cfg = net.config();
    let (cur, up) = (&cfg.layers[k], &cfg.layers[k + 1]);
    let below = if k > 0 { cfg.layers[k - 1].d } else { 0 };
    let td = net.layout().layers[k].w_in + (cur.d + cur.z + below) * cur.d;
    let bu = net.layout().layers[k + 1].w_in + (up.d + up.z) * up.d;
    (td, bu)
}

/// One layer's weights as a strategy holds them.
#[derive(Clone, Debug)]
struct Prepared<T> {
    d: usize,
    z4: usize,
    in_dim: usize,
    /// `W_in`, rows zero-padded to `pad(d)`.
    w_in_p: Vec<T>,
    /// `W_in^T`, `pad(in) x d`.
    w_in_t: Vec<T>,
    /// `W_head^T`, `pad(d) x 4z`.
    w_head_t: Vec<T>,
    /// `W_head`, rows zero-padded to `pad(4z)` ([`Column`] only).
    w_head_p: Vec<T>,
    /// `d_{k+1}` (0 for the top layer).
    d_up: usize,
    /// NRL's blocks ([`nrl_blocks`]) with zero-padded rows: layer `k`'s top-down `W_td^k`
    /// (`pad(d_k) x d_{k+1}`) and layer `k+1`'s bottom-up `W_bu^{k+1}` (`pad(d_{k+1}) x d_k`)
    /// ([`Column`] only; empty for the top layer).
    w_td_p: Vec<T>,
    w_bu_p: Vec<T>,
}

impl<T: Real> Prepared<T> {
    fn new(net: &Network<T>, pad: fn(usize) -> usize, frozen: bool) -> Vec<Self> {
        let cfg = net.config();
        let nl = cfg.layers.len();
        cfg.layers
            .iter()
            .enumerate()
            .map(|(k, l)| {
                let (d, z4, in_dim) = (l.d, 4 * l.z, cfg.in_dim(k));
                let d_up = if k + 1 < nl { cfg.layers[k + 1].d } else { 0 };
                let o = T::zero();
                let frozen_only = |n: usize| vec![o; if frozen { n } else { 0 }];
                Self {
                    d,
                    z4,
                    in_dim,
                    w_in_p: vec![o; pad(d) * in_dim],
                    w_in_t: vec![o; pad(in_dim) * d],
                    w_head_t: vec![o; pad(d) * z4],
                    w_head_p: frozen_only(pad(z4) * d),
                    d_up,
                    w_td_p: frozen_only(pad(d) * d_up),
                    w_bu_p: frozen_only(pad(d_up) * d),
                }
            })
            .collect()
    }

    fn refresh_forward(&mut self, net: &Network<T>, k: usize, pad: fn(usize) -> usize) {
        let ll = &net.layout().layers[k];
        let p = net.params();
        pad_rows(
            &p[ll.w_in..],
            self.d,
            self.in_dim,
            pad(self.d),
            &mut self.w_in_p,
        );
        if !self.w_head_p.is_empty() {
            pad_rows(
                &p[ll.w_head..],
                self.z4,
                self.d,
                pad(self.z4),
                &mut self.w_head_p,
            );
        }
        if !self.w_td_p.is_empty() {
            let (td, bu) = nrl_blocks(net, k);
            let (d, d_up) = (self.d, self.d_up);
            pad_rows(&p[td..], d, d_up, pad(d), &mut self.w_td_p);
            pad_rows(&p[bu..], d_up, d, pad(d_up), &mut self.w_bu_p);
        }
    }

    fn refresh_backward(&mut self, net: &Network<T>, k: usize, pad: fn(usize) -> usize) {
        let ll = &net.layout().layers[k];
        let p = net.params();
        transpose(
            &p[ll.w_in..],
            self.d,
            self.in_dim,
            pad(self.in_dim),
            &mut self.w_in_t,
        );
        transpose(
            &p[ll.w_head..],
            self.z4,
            self.d,
            pad(self.d),
            &mut self.w_head_t,
        );
    }
}

/// Training: `bsz` columns at once with [`matmul_nn`]; `W_in` is re-padded before each forward
/// pass and the transposes re-made before each backward pass (the weights change every step).
#[derive(Clone, Debug)]
pub(crate) struct Batched<T> {
    layers: Vec<Prepared<T>>,
}

impl<T: Real> Batched<T> {
    pub(crate) fn new(net: &Network<T>) -> Self {
        Self {
            layers: Prepared::new(net, pad4, false),
        }
    }

    /// Pads `W_in` of the current parameters (before a forward pass).
    pub(crate) fn refresh_forward(&mut self, net: &Network<T>) {
        for (k, l) in self.layers.iter_mut().enumerate() {
            l.refresh_forward(net, k, pad4);
        }
    }

    /// Transposes `W_in` and `W_head` of the current parameters (before a backward pass).
    pub(crate) fn refresh_backward(&mut self, net: &Network<T>) {
        for (k, l) in self.layers.iter_mut().enumerate() {
            l.refresh_backward(net, k, pad4);
        }
    }
}

impl<T: Real> Forward<T> for Batched<T> {
    fn pad(n: usize) -> usize {
        pad4(n)
    }
    fn head_rows(z4: usize) -> usize {
        z4
    }
    fn input_rows(d: usize) -> usize {
        pad4(d)
    }
    #[inline(always)]
    fn head(&self, net: &Network<T>, k: usize, out: &mut [T], prev: &[T], bsz: usize) {
        let l = &self.layers[k];
        let w = &net.params()[net.layout().layers[k].w_head..];
        matmul_nn(out, w, prev, l.z4, l.d, bsz, false);
    }
    #[inline(always)]
    fn input(&self, _: &Network<T>, k: usize, out: &mut [T], x: &[T], bsz: usize) {
        let l = &self.layers[k];
        matmul_nn(out, &l.w_in_p, x, pad4(l.d), l.in_dim, bsz, false);
    }
}

impl<T: Real> Backward<T> for Batched<T> {
    #[inline(always)]
    fn input_t(&self, k: usize, dx: &mut [T], dpre: &[T], bsz: usize) {
        let l = &self.layers[k];
        matmul_nn(dx, &l.w_in_t, dpre, pad4(l.in_dim), l.d, bsz, false);
    }
    #[inline(always)]
    fn head_t_add(&self, k: usize, dd: &mut [T], tmp: &mut [T], dhead: &[T], bsz: usize) {
        let l = &self.layers[k];
        let (d, d_p) = (l.d, pad4(l.d));
        if d_p == d {
            matmul_nn(dd, &l.w_head_t, dhead, d, l.z4, bsz, true);
        } else {
            matmul_nn(tmp, &l.w_head_t, dhead, d_p, l.z4, bsz, false);
            for (a, t) in dd.chunks_exact_mut(d).zip(tmp.chunks_exact(d_p)) {
                a.iter_mut().zip(t).for_each(|(a, &v)| *a += v);
            }
        }
    }
    #[inline(always)]
    fn nrl_down(&self, net: &Network<T>, k: usize, dd: &mut [T], _: &mut [T], g: &[T], bsz: usize) {
        let (l, (td, _)) = (&self.layers[k], nrl_blocks(net, k));
        matmul_nn(dd, &net.params()[td..], g, l.d, l.d_up, bsz, true);
    }
    #[inline(always)]
    fn nrl_up(&self, net: &Network<T>, k: usize, dd: &mut [T], _: &mut [T], g: &[T], bsz: usize) {
        let (l, (_, bu)) = (&self.layers[k], nrl_blocks(net, k));
        matmul_nn(dd, &net.params()[bu..], g, l.d_up, l.d, bsz, true);
    }
}

/// The regression window: one sequence, one-column products with [`matvec_padded`] on weights
/// padded and transposed once (they are frozen during error regression).
#[derive(Clone, Debug)]
pub(crate) struct Column<T> {
    layers: Vec<Prepared<T>>,
}

impl<T: Real> Column<T> {
    /// The padded and transposed weights of `net`.
    pub(crate) fn new(net: &Network<T>) -> Self {
        let mut layers = Prepared::new(net, padded, true);
        for (k, l) in layers.iter_mut().enumerate() {
            l.refresh_forward(net, k, padded);
            l.refresh_backward(net, k, padded);
        }
        Self { layers }
    }
}

impl<T: Real> Forward<T> for Column<T> {
    const SEQS: Option<usize> = Some(1);
    fn pad(n: usize) -> usize {
        padded(n)
    }
    fn head_rows(z4: usize) -> usize {
        padded(z4)
    }
    fn input_rows(d: usize) -> usize {
        padded(d)
    }
    #[inline(always)]
    fn head(&self, _: &Network<T>, k: usize, out: &mut [T], prev: &[T], bsz: usize) {
        debug_assert_eq!(bsz, 1);
        let l = &self.layers[k];
        matvec_padded(out, &l.w_head_p, prev, padded(l.z4), l.d);
    }
    #[inline(always)]
    fn input(&self, _: &Network<T>, k: usize, out: &mut [T], x: &[T], bsz: usize) {
        debug_assert_eq!(bsz, 1);
        let l = &self.layers[k];
        matvec_padded(out, &l.w_in_p, x, padded(l.d), l.in_dim);
    }
}

/// `dd += y[..dd.len()]` with `y = A g` of a row-padded `A` ([`matvec_padded`]).
#[inline(always)]
fn matvec_add<T: Real>(dd: &mut [T], tmp: &mut [T], a: &[T], g: &[T], rp: usize, k: usize) {
    matvec_padded(tmp, a, g, rp, k);
    dd.iter_mut().zip(&tmp[..]).for_each(|(a, &v)| *a += v);
}

impl<T: Real> Backward<T> for Column<T> {
    #[inline(always)]
    fn input_t(&self, k: usize, dx: &mut [T], dpre: &[T], bsz: usize) {
        debug_assert_eq!(bsz, 1);
        let l = &self.layers[k];
        matvec_padded(dx, &l.w_in_t, dpre, padded(l.in_dim), l.d);
    }
    #[inline(always)]
    fn head_t_add(&self, k: usize, dd: &mut [T], tmp: &mut [T], dhead: &[T], bsz: usize) {
        debug_assert_eq!(bsz, 1);
        let l = &self.layers[k];
        matvec_add(dd, tmp, &l.w_head_t, dhead, padded(l.d), l.z4);
    }
    #[inline(always)]
    fn nrl_down(&self, _: &Network<T>, k: usize, dd: &mut [T], tmp: &mut [T], g: &[T], bsz: usize) {
        debug_assert_eq!(bsz, 1);
        let l = &self.layers[k];
        matvec_add(dd, tmp, &l.w_td_p, g, padded(l.d), l.d_up);
    }
    #[inline(always)]
    fn nrl_up(&self, _: &Network<T>, k: usize, dd: &mut [T], tmp: &mut [T], g: &[T], bsz: usize) {
        debug_assert_eq!(bsz, 1);
        let l = &self.layers[k];
        matvec_add(dd, tmp, &l.w_bu_p, g, padded(l.d_up), l.d);
    }
}

/// Generation: one sequence, one column with [`matmul_nn`] straight from the parameters (nothing to prepare:
/// the same bits as [`Batched`], whose padding does not change a product's sums).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Single;

impl<T: Real> Forward<T> for Single {
    const SEQS: Option<usize> = Some(1);
    fn pad(n: usize) -> usize {
        n
    }
    fn head_rows(z4: usize) -> usize {
        z4
    }
    fn input_rows(d: usize) -> usize {
        d
    }
    #[inline(always)]
    fn head(&self, net: &Network<T>, k: usize, out: &mut [T], prev: &[T], bsz: usize) {
        let (l, ll) = (&net.config().layers[k], &net.layout().layers[k]);
        matmul_nn(
            out,
            &net.params()[ll.w_head..],
            prev,
            4 * l.z,
            l.d,
            bsz,
            false,
        );
    }
    #[inline(always)]
    fn input(&self, net: &Network<T>, k: usize, out: &mut [T], x: &[T], bsz: usize) {
        let (d, ll) = (net.config().layers[k].d, &net.layout().layers[k]);
        let in_dim = net.config().in_dim(k);
        matmul_nn(out, &net.params()[ll.w_in..], x, d, in_dim, bsz, false);
    }
}

/// `n` rounded up to a multiple of 4, so the small products run without one-row tiles.
pub(crate) fn pad4(n: usize) -> usize {
    n.div_ceil(4) * 4
}

/// `n` rounded up to a multiple of [`LANES`] (the rows of [`matvec_padded`]).
pub(crate) fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// `out (cols_p x rows) = m^T` of a column-major `rows x cols` matrix, rows `cols..cols_p`
/// of `out` zero.
pub(crate) fn transpose<T: Real>(m: &[T], rows: usize, cols: usize, cols_p: usize, out: &mut [T]) {
    for r in 0..rows {
        let o = &mut out[r * cols_p..(r + 1) * cols_p];
        for c in 0..cols {
            o[c] = m[r + c * rows];
        }
        o[cols..].iter_mut().for_each(|v| *v = T::zero());
    }
}

/// `out (rows_p x cols)`: a column-major `rows x cols` matrix with zero rows up to `rows_p`.
pub(crate) fn pad_rows<T: Real>(m: &[T], rows: usize, cols: usize, rows_p: usize, out: &mut [T]) {
    for (o, c) in out[..rows_p * cols]
        .chunks_exact_mut(rows_p)
        .zip(m[..rows * cols].chunks_exact(rows))
    {
        o[..rows].copy_from_slice(c);
        o[rows..].iter_mut().for_each(|v| *v = T::zero());
    }
}
