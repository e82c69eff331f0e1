//! The window pass of error regression (spec section 4): the forward pass along the posterior
//! path and BPTT to the a-variables of one window (`B = 1`, `T = W`), Eqs. 2-10 of the paper
//! specialised to frozen weights. Generic over [`Real`]: the regressor runs it in `f32`, the
//! finite-difference check below in `f64`.

use crate::cell;
use crate::generate::GenState;
use crate::network::{AVars, Network};
use pvrnn_core::kernels::{matvec_padded as matvec, LANES};
use pvrnn_core::loss::{recon_batch, recon_fixed, ReconScratch};
use pvrnn_core::rng::{fill_normal, SeededRng};
use pvrnn_core::Real;

/// Buffers of one layer of [`WindowPass`].
#[derive(Clone, Debug)]
struct PassLayer<T> {
    d: usize,
    z: usize,
    in_dim: usize,
    /// `h`, `d x (W+1)`; column 0 is `s0`.
    h: Vec<T>,
    /// `d = tanh(h)`, `d x (W+1)`.
    d_out: Vec<T>,
    /// `[d_{t-1}; z_t; d_{t-1}^{k-1}; d_{t-1}^{k+1}]`, `in x W`.
    x_in: Vec<T>,
    /// `[mu_p; ls_p; mu_q; ls_q]`, `4z x W`.
    head: Vec<T>,
    /// `[sigma_q; 1/sigma_p^2]`, `2z x W`.
    cache: Vec<T>,
    /// Noise `eps`, `z x W`.
    eps: Vec<T>,
    /// `W_head`, `4z x d`, rows zero-padded to a multiple of [`LANES`] (as all four below).
    w_head_p: Vec<T>,
    /// `W_in`, `d x in`.
    w_in_p: Vec<T>,
    /// `W_in^T`, `in x d` (weights are frozen: transposed once).
    w_in_t: Vec<T>,
    /// `W_head^T`, `d x 4z`.
    w_head_t: Vec<T>,
    tmp: Vec<T>,
    dd: Vec<T>,
    dd_prev: Vec<T>,
    dh: Vec<T>,
    dpre: Vec<T>,
    dx: Vec<T>,
    dhead: Vec<T>,
}

/// The forward pass along the posterior path and BPTT to the a-variables of one window
/// (`B = 1`, `T = W`), the same equations as [`Workspace`] specialised to frozen weights: the
/// transposed weights are made once, the targets are read from the FIFO ring in place, and the
/// output softmax runs per step on contiguous columns.
#[derive(Clone, Debug)]
pub(crate) struct WindowPass<T> {
    steps: usize,
    n_out: usize,
    layers: Vec<PassLayer<T>>,
    /// Targets of the window in step order, transposed: `W x n_out` column-major (unit `r` of
    /// every step contiguous), and `sum y log y` per step.
    y_t: Vec<T>,
    y_log_y: Vec<T>,
    /// Logits, output `x` and dL/dlogits, transposed like `y_t`.
    logits_t: Vec<T>,
    x_t: Vec<T>,
    g_t: Vec<T>,
    recon_scratch: ReconScratch<T>,
    /// dL/dd^Low from the output, `d_0 x W`.
    dd0: Vec<T>,
    /// `W_out^T`, `d_0 x n_out` (weights are frozen: transposed once).
    w_out_t: Vec<T>,
    /// The reconstruction sum of the last forward pass (before the `1/J`).
    pub(crate) recon_sum: f64,
    /// The unweighted KL sum per layer of the last forward pass.
    pub(crate) kl_sums: Vec<f64>,
}

/// `n` rounded up to a multiple of [`LANES`].
fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// A column-major `rows x cols` matrix with its rows zero-padded to [`padded`]`(rows)`.
fn pad_rows<T: Real>(m: &[T], rows: usize, cols: usize) -> Vec<T> {
    let rp = padded(rows);
    let mut out = vec![T::zero(); rp * cols];
    for c in 0..cols {
        out[c * rp..c * rp + rows].copy_from_slice(&m[c * rows..(c + 1) * rows]);
    }
    out
}

fn transpose<T: Real>(m: &[T], rows: usize, cols: usize, out: &mut [T]) {
    for c in 0..cols {
        for r in 0..rows {
            out[c + r * cols] = m[r + c * rows];
        }
    }
}

impl<T: Real> WindowPass<T> {
    /// Buffers and transposed, row-padded weights of `net` for windows of `steps` steps.
    pub(crate) fn new(net: &Network<T>, steps: usize) -> Self {
        let p = net.params();
        let layers = net
            .config()
            .layers
            .iter()
            .enumerate()
            .map(|(k, l)| {
                let in_dim = net.config().in_dim(k);
                let ll = &net.layout().layers[k];
                let (d, z4) = (l.d, 4 * l.z);
                let mut t_in = vec![T::zero(); in_dim * d];
                transpose(&p[ll.w_in..], d, in_dim, &mut t_in);
                let mut t_head = vec![T::zero(); z4 * d];
                transpose(&p[ll.w_head..], z4, d, &mut t_head);
                let w_head_p = pad_rows(&p[ll.w_head..ll.w_head + z4 * d], z4, d);
                let w_in_p = pad_rows(&p[ll.w_in..ll.w_in + d * in_dim], d, in_dim);
                let w_in_t = pad_rows(&t_in, in_dim, d);
                let w_head_t = pad_rows(&t_head, d, z4);
                PassLayer {
                    d: l.d,
                    z: l.z,
                    in_dim,
                    h: vec![T::zero(); l.d * (steps + 1)],
                    d_out: vec![T::zero(); l.d * (steps + 1)],
                    x_in: vec![T::zero(); in_dim * steps],
                    head: vec![T::zero(); 4 * l.z * steps],
                    cache: vec![T::zero(); 2 * l.z * steps],
                    eps: vec![T::zero(); l.z * steps],
                    w_head_p,
                    w_in_p,
                    w_in_t,
                    w_head_t,
                    tmp: vec![T::zero(); padded(4 * l.z).max(padded(l.d))],
                    dd: vec![T::zero(); l.d],
                    dd_prev: vec![T::zero(); l.d],
                    dh: vec![T::zero(); l.d],
                    dpre: vec![T::zero(); l.d],
                    dx: vec![T::zero(); padded(in_dim)],
                    dhead: vec![T::zero(); 4 * l.z],
                }
            })
            .collect();
        let n_out = net.layout().n_out;
        let d0 = net.config().layers[0].d;
        let mut w_out_t = vec![T::zero(); d0 * n_out];
        transpose(&p[net.layout().w_out..], n_out, d0, &mut w_out_t);
        Self {
            w_out_t,
            steps,
            n_out,
            layers,
            y_t: vec![T::zero(); n_out * steps],
            y_log_y: vec![T::zero(); steps],
            logits_t: vec![T::zero(); n_out * steps],
            x_t: vec![T::zero(); n_out * steps],
            g_t: vec![T::zero(); n_out * steps],
            recon_scratch: ReconScratch::new(steps),
            dd0: vec![T::zero(); net.config().layers[0].d * steps],
            recon_sum: 0.0,
            kl_sums: vec![0.0; net.config().layers.len()],
        }
    }

    /// `s0`: `h` of every layer, `d = tanh(h)` (as `Workspace::set_initial_state`).
    pub(crate) fn set_initial_state(&mut self, s0: &GenState<T>) {
        for (l, h0) in self.layers.iter_mut().zip(&s0.h) {
            l.h[..l.d].copy_from_slice(h0);
            for (d, &h) in l.d_out[..l.d].iter_mut().zip(h0) {
                *d = h.tanh();
            }
        }
    }

    pub(crate) fn sample_noise(&mut self, rng: &mut SeededRng) {
        for l in &mut self.layers {
            fill_normal(rng, &mut l.eps);
        }
    }

    pub(crate) fn h(&self, k: usize, t: usize) -> &[T] {
        let l = &self.layers[k];
        &l.h[t * l.d..(t + 1) * l.d]
    }

    pub(crate) fn d(&self, k: usize, t: usize) -> &[T] {
        let l = &self.layers[k];
        &l.d_out[t * l.d..(t + 1) * l.d]
    }

    /// The window's targets: step `t`'s is FIFO column `(head + t) % W` of `y` (`n_out` each),
    /// with `sum y log y` in `y_log_y`.
    pub(crate) fn set_targets(&mut self, y: &[T], y_log_y: &[T], head: usize) {
        let (steps, n_out) = (self.steps, self.n_out);
        for t in 0..steps {
            let slot = (head + t) % steps;
            let col = &y[slot * n_out..(slot + 1) * n_out];
            for (r, &v) in col.iter().enumerate() {
                self.y_t[t + r * steps] = v;
            }
            self.y_log_y[t] = y_log_y[slot];
        }
    }

    /// Eqs. 2-6, 9 and 10 over the window: the forward pass with a-variables `a` (`1 x W`) on
    /// the targets of [`WindowPass::set_targets`]. Returns Eq. 8's loss with the meta-priors
    /// `w` (one per layer).
    pub(crate) fn forward(&mut self, net: &Network<T>, a: &AVars<T>, w: &[f64]) -> f64 {
        forward_on_path(self, net, a, w)
    }

    /// [`WindowPass::forward`]'s body, compiled into each path.
    #[inline(always)]
    fn forward_impl(&mut self, net: &Network<T>, a: &AVars<T>, w: &[f64]) -> f64 {
        let p = net.params();
        let (steps, nl) = (self.steps, self.layers.len());
        self.kl_sums.iter_mut().for_each(|s| *s = 0.0);
        for t in 0..steps {
            for k in 0..nl {
                let ll = &net.layout().layers[k];
                let (lower, rest) = self.layers.split_at_mut(k);
                let (cur, upper) = rest.split_first_mut().unwrap();
                let (d, z, in_dim) = (cur.d, cur.z, cur.in_dim);
                let z4 = 4 * z;
                let prev = &cur.d_out[t * d..(t + 1) * d];
                matvec(&mut cur.tmp, &cur.w_head_p, prev, padded(z4), d);
                let bh = &p[ll.b_head..ll.b_head + z4];
                let aoff = a.layout.offsets[k] + t * 2 * z;
                let av = &a.data[aoff..aoff + 2 * z];
                let hd = &mut cur.head[t * z4..(t + 1) * z4];
                let cache = &mut cur.cache[t * 2 * z..(t + 1) * 2 * z];
                let eps = &cur.eps[t * z..(t + 1) * z];
                let xin = &mut cur.x_in[t * in_dim..(t + 1) * in_dim];
                let z_out = &mut xin[d..d + z];
                let kl = cell::posterior_forward(&cur.tmp, bh, av, None, eps, hd, cache, z_out);
                self.kl_sums[k] += kl.to_f64_exact();
                let below = lower.last().map(|lo| &lo.d_out[t * lo.d..(t + 1) * lo.d]);
                let above = upper.first().map(|up| &up.d_out[t * up.d..(t + 1) * up.d]);
                cell::gather_input(xin, z, prev, below, above);
            }
            for k in 0..nl {
                let ll = &net.layout().layers[k];
                let inv_tau = T::of(1.0 / net.config().layers[k].tau);
                let cur = &mut self.layers[k];
                let (d, in_dim) = (cur.d, cur.in_dim);
                let xin = &cur.x_in[t * in_dim..(t + 1) * in_dim];
                matvec(&mut cur.tmp, &cur.w_in_p, xin, padded(d), in_dim);
                let bias = &p[ll.b_h..ll.b_h + d];
                let (h_old, h_new) = cur.h[t * d..(t + 2) * d].split_at_mut(d);
                let d_new = &mut cur.d_out[(t + 1) * d..(t + 2) * d];
                cell::leaky_forward(inv_tau, h_old, &cur.tmp, bias, h_new, d_new);
            }
        }
        let n_out = self.n_out;
        let d0 = self.layers[0].d;
        T::gemm(
            &mut self.logits_t,
            steps,
            n_out,
            &self.layers[0].d_out[d0..],
            d0,
            steps,
            true,
            &self.w_out_t,
            d0,
            n_out,
            false,
            T::one(),
            false,
        );
        let bo = &p[net.layout().b_out..net.layout().b_out + n_out];
        for (r, &b) in bo.iter().enumerate() {
            self.logits_t[r * steps..(r + 1) * steps]
                .iter_mut()
                .for_each(|l| *l += b);
        }
        let scale = T::one() / T::of(net.code().n_joints() as f64);
        let (o, l, y, yl) = (
            net.code().offsets(),
            &self.logits_t,
            &self.y_t,
            &self.y_log_y,
        );
        let (x, g) = (&mut self.x_t, &mut self.g_t);
        let recon = match steps {
            20 => recon_fixed::<T, 20>(o, l, y, yl, x, g, scale),
            _ => recon_batch(o, steps, l, y, yl, x, g, scale, &mut self.recon_scratch),
        };
        self.recon_sum = recon;
        let z_total = net.config().z_total() as f64;
        let kl: f64 = self
            .kl_sums
            .iter()
            .zip(w)
            .map(|(s, w)| w * s / z_total)
            .sum();
        recon / net.code().n_joints() as f64 + kl
    }

    /// Eq. 7's gradient: BPTT of the last forward pass to the a-variables (weights frozen) into
    /// `a_grad`, with the same meta-priors `w` as the forward pass.
    pub(crate) fn backward(&mut self, net: &Network<T>, w: &[f64], a_grad: &mut [T]) {
        backward_on_path(self, net, w, a_grad)
    }

    /// [`WindowPass::backward`]'s body, compiled into each path.
    #[inline(always)]
    fn backward_impl(&mut self, net: &Network<T>, w: &[f64], a_grad: &mut [T]) {
        let (steps, nl) = (self.steps, self.layers.len());
        let (n_out, d0) = (self.n_out, self.layers[0].d);
        let z_total = net.config().z_total() as f64;
        T::gemm(
            &mut self.dd0,
            d0,
            steps,
            &self.w_out_t,
            d0,
            n_out,
            false,
            &self.g_t,
            steps,
            n_out,
            true,
            T::one(),
            false,
        );
        for l in &mut self.layers {
            l.dd.iter_mut().for_each(|v| *v = T::zero());
            l.dh.iter_mut().for_each(|v| *v = T::zero());
        }
        for t in (0..steps).rev() {
            for k in 0..nl {
                let inv_tau = T::of(1.0 / net.config().layers[k].tau);
                let l = &mut self.layers[k];
                let d = l.d;
                if k == 0 {
                    let src = &self.dd0[t * d..(t + 1) * d];
                    l.dd.iter_mut().zip(src).for_each(|(a, &b)| *a += b);
                }
                let d_new = &l.d_out[(t + 1) * d..(t + 2) * d];
                cell::leaky_backward(inv_tau, &l.dd, d_new, &mut l.dh, &mut l.dpre);
                matvec(&mut l.dx, &l.w_in_t, &l.dpre, padded(l.in_dim), d);
            }
            for k in 0..nl {
                let (lower, rest) = self.layers.split_at_mut(k);
                let cur = &mut rest[0];
                let (d, z) = (cur.d, cur.z);
                cur.dd_prev.copy_from_slice(&cur.dx[..d]);
                if let Some(lo) = lower.last_mut() {
                    let off = d + z;
                    lo.dd_prev
                        .iter_mut()
                        .zip(&cur.dx[off..off + lo.d])
                        .for_each(|(a, &v)| *a += v);
                }
            }
            for k in 0..nl.saturating_sub(1) {
                let below = if k > 0 { self.layers[k - 1].d } else { 0 };
                let (lo, hi) = self.layers.split_at_mut(k + 1);
                let (cur, up) = (&lo[k], &mut hi[0]);
                let off = cur.d + cur.z + below;
                up.dd_prev
                    .iter_mut()
                    .zip(&cur.dx[off..off + up.d])
                    .for_each(|(a, &v)| *a += v);
            }
            let mut aoff = 0;
            for (l, &wk) in self.layers.iter_mut().zip(w) {
                let ws = T::of(wk / z_total);
                let (d, z) = (l.d, l.z);
                let z4 = 4 * z;
                let hd = &l.head[t * z4..(t + 1) * z4];
                let cache = &l.cache[t * 2 * z..(t + 1) * 2 * z];
                let eps = &l.eps[t * z..(t + 1) * z];
                let dz = &l.dx[d..d + z];
                let ag = &mut a_grad[aoff + t * 2 * z..aoff + (t + 1) * 2 * z];
                cell::posterior_backward(ws, hd, cache, eps, dz, &mut l.dhead);
                ag.copy_from_slice(&l.dhead[2 * z..]);
                matvec(&mut l.tmp, &l.w_head_t, &l.dhead, padded(d), z4);
                l.dd_prev.iter_mut().zip(&l.tmp).for_each(|(a, &v)| *a += v);
                std::mem::swap(&mut l.dd, &mut l.dd_prev);
                aoff += 2 * z * steps;
            }
        }
    }
}

hri_common::dispatched! {
    /// [`WindowPass::forward`] on the active kernel path (through a closure a regression
    /// step ran 15 % slower).
    fn forward_on_path[T: Real](p: &mut WindowPass<T>, net: &Network<T>, a: &AVars<T>, w: &[f64])
        -> f64 = WindowPass::forward_impl;
}

hri_common::dispatched! {
    /// [`WindowPass::backward`] on the active kernel path.
    fn backward_on_path[T: Real](p: &mut WindowPass<T>, net: &Network<T>, w: &[f64], g: &mut [T]) =
        WindowPass::backward_impl;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::workspace::{GradMode, Workspace};
    use crate::NetworkConfig;
    use pvrnn_core::loss::neg_entropy;
    use pvrnn_core::rng::fill_uniform;
    use pvrnn_core::{rng_from_seed, SoftmaxCode};

    /// The specialised window pass equals the workspace (`B = 1`, `T = W`) up to rounding (its
    /// products sum in another order): states, loss terms and the a-variable gradient, with the
    /// same noise, targets and start state.
    #[test]
    fn window_pass_matches_workspace() {
        for w in [7, 20] {
            window_pass_matches_workspace_at(w);
        }
    }

    fn window_pass_matches_workspace_at(w: usize) {
        let mut rng = rng_from_seed(5);
        let mut config = NetworkConfig::paper(0.01);
        config.layers[1].w = 0.3;
        let net = Network::<f32>::new(
            config,
            SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
            &mut rng,
        )
        .unwrap();
        let mut a = AVars::zeros(net.config(), 1, w);
        a.init(net.config(), &mut rng);
        let n_out = net.layout().n_out;
        let mut fifo = vec![0.0f32; w * n_out];
        let mut yly = vec![0.0f32; w];
        let head = 3;
        let mut ws = Workspace::new(&net, 1, w);
        for t in 0..w {
            let post: Vec<f64> = net
                .code()
                .joints()
                .iter()
                .map(|j| j.min + (0.1 + 0.04 * t as f64) * (j.max - j.min))
                .collect();
            let slot = (head + t) % w;
            let col = &mut fifo[slot * n_out..(slot + 1) * n_out];
            net.code()
                .encode(&post, col, &mut Default::default())
                .unwrap();
            yly[slot] = neg_entropy(col);
            ws.set_target(t, 0, col);
        }
        let mut s0 = GenState::zeros(&net);
        for k in 0..net.n_layers() {
            let mut h = vec![0.0f32; net.config().layers[k].d];
            fill_uniform(&mut rng, 0.8, &mut h);
            s0.set_h(k, &h);
            ws.set_initial_state(k, &h);
        }
        let mut pass = WindowPass::new(&net, w);
        pass.set_initial_state(&s0);
        ws.sample_noise(&mut rng);
        for k in 0..net.n_layers() {
            pass.layers[k].eps.copy_from_slice(ws.eps(k));
        }
        let lw = ws.forward(&net, &a);
        pass.set_targets(&fifo, &yly, head);
        let wk: Vec<f64> = net.config().layers.iter().map(|l| l.w).collect();
        let lp = pass.forward(&net, &a, &wk);
        assert!((lw - lp).abs() < 1e-5 * lw.abs(), "loss {lw} vs {lp}");
        let terms = ws.terms(&net);
        for k in 0..net.n_layers() {
            let (x, y) = (terms.kl[k], pass.kl_sums[k]);
            assert!(
                (x - y).abs() < 1e-5 * x.abs().max(1.0),
                "KL {k}: {x} vs {y}"
            );
            for t in 0..=w {
                let close =
                    |x: &[f32], y: &[f32]| x.iter().zip(y).all(|(a, b)| (a - b).abs() < 1e-5);
                assert!(close(ws.h(k, t), pass.h(k, t)), "h layer {k} step {t}");
                assert!(close(ws.d(k, t), pass.d(k, t)), "d layer {k} step {t}");
            }
        }
        let mut gw = vec![0.0f32; a.data.len()];
        let mut gp = vec![0.0f32; a.data.len()];
        ws.backward(&net, None, GradMode::AOnly, &mut [], &mut gw);
        pass.backward(&net, &wk, &mut gp);
        let scale = gw.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(scale > 1e-4);
        for (i, (x, y)) in gw.iter().zip(&gp).enumerate() {
            assert!((x - y).abs() <= 1e-4 * scale, "a_grad[{i}]: {x} vs {y}");
        }
    }

    /// The f64 window pass against central finite differences: every a-variable's gradient
    /// (the regression's own code path, Eq. 7) with meta-priors that differ per layer.
    #[test]
    fn window_pass_gradient_matches_finite_differences() {
        let w = 6;
        let mut rng = rng_from_seed(9);
        let mut cfg = NetworkConfig::paper(0.01);
        cfg.layers[0].d = 8;
        cfg.layers[1].d = 4;
        let net = Network::<f64>::new(
            cfg,
            SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
            &mut rng,
        )
        .unwrap();
        let wk = [0.02, 0.3];
        let mut a = AVars::zeros(net.config(), 1, w);
        a.init(net.config(), &mut rng);
        fill_uniform(&mut rng, 0.5, &mut a.data);
        let n_out = net.layout().n_out;
        let mut fifo = vec![0.0f64; w * n_out];
        let mut yly = vec![0.0f64; w];
        for t in 0..w {
            let post: Vec<f64> = net
                .code()
                .joints()
                .iter()
                .enumerate()
                .map(|(j, s)| s.min + (0.2 + 0.05 * t as f64 + 0.03 * j as f64) * (s.max - s.min))
                .collect();
            let col = &mut fifo[t * n_out..(t + 1) * n_out];
            net.code()
                .encode(&post, col, &mut Default::default())
                .unwrap();
            yly[t] = neg_entropy(col);
        }
        let mut s0 = GenState::zeros(&net);
        for k in 0..net.n_layers() {
            let mut h = vec![0.0f64; net.config().layers[k].d];
            fill_uniform(&mut rng, 0.8, &mut h);
            s0.set_h(k, &h);
        }
        let mut pass = WindowPass::<f64>::new(&net, w);
        pass.set_initial_state(&s0);
        pass.set_targets(&fifo, &yly, 0);
        pass.sample_noise(&mut rng);
        pass.forward(&net, &a, &wk);
        let mut g = vec![0.0f64; a.data.len()];
        pass.backward(&net, &wk, &mut g);
        let scale = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(scale > 1e-3, "gradient too small to test: {scale}");
        let h = 1e-6;
        let mut worst = 0.0f64;
        for (i, &gi) in g.iter().enumerate() {
            let x = a.data[i];
            a.data[i] = x + h;
            let lp = pass.forward(&net, &a, &wk);
            a.data[i] = x - h;
            let lm = pass.forward(&net, &a, &wk);
            a.data[i] = x;
            let fd = (lp - lm) / (2.0 * h);
            let err = (fd - gi).abs() / scale;
            worst = worst.max(err);
            assert!(
                err < 1e-6,
                "a[{i}]: analytic {gi} vs finite difference {fd}"
            );
        }
        eprintln!(
            "window pass, {} a-variables: worst |fd - grad| / max|grad| = {worst:.2e}",
            g.len()
        );
    }
}
