//! The mutable workspace of a batch of `B` sequences of `T` steps, with the forward pass along
//! the posterior path and exact backpropagation through time (spec section 3).
//!
//! Every buffer is allocated once in [`Workspace::new`]; `forward` and `backward` allocate
//! nothing. Matrices are column-major; the column of sequence `b` at step `t` is `t*B + b`.

#![allow(clippy::needless_range_loop)] // index loops mirror the equations

use crate::network::{AVars, Network};
use pvrnn_core::kernels::matmul_nn;
use pvrnn_core::loss::{neg_entropy, recon_batch, ReconScratch};
use pvrnn_core::reduce;
use pvrnn_core::rng::{fill_normal, SeededRng};
use pvrnn_core::{LossTerms, Real};

/// Buffers of one layer.
#[derive(Clone, Debug)]
struct LayerWs<T> {
    d: usize,
    z: usize,
    in_dim: usize,
    /// `d` rounded up to a multiple of 4: the row stride of the padded products.
    d_p: usize,
    /// `in_dim` rounded up to a multiple of 4.
    in_p: usize,
    /// Internal state `h`, `d x (T+1)B`; block 0 is the initial state.
    h: Vec<T>,
    /// Output `d = tanh(h)`, `d x (T+1)B`.
    dst: Vec<T>,
    /// Layer input `[d_{t-1}; z_t; d_{t-1}^{k-1}; d_{t-1}^{k+1}]`, `in x TB`.
    x_in: Vec<T>,
    /// `[mu_p; ls_p; mu_q; ls_q]` after activation, `4z x TB`.
    head: Vec<T>,
    /// Noise `eps`, `z x TB`.
    eps: Vec<T>,
    /// `[sigma_q; 1/sigma_p^2]`, `2z x TB`, kept for the backward pass.
    aux: Vec<T>,
    /// dL/d(pre-activation of h) divided into the `1/tau` step, `d x TB`.
    dpre: Vec<T>,
    /// dL/d(head pre-activations), `4z x TB`.
    dhead: Vec<T>,
    /// dL/dd at the current step, `d x B`.
    dd: Vec<T>,
    /// dL/dd at the previous step, `d x B`.
    dd_prev: Vec<T>,
    /// dL/dh carried back through the leak, `d x B`.
    dh: Vec<T>,
    /// dL/dx_in at the current step, `in_p x B` (rows past `in` are zero).
    dx: Vec<T>,
    /// Scratch, `max(4z, d_p) x B`.
    tmp: Vec<T>,
    /// `W_in` with rows zero-padded to `d_p`, refreshed at the start of each forward pass.
    w_in_p: Vec<T>,
    /// `W_in^T`, `in_p x d` (zero-padded rows), refreshed at the start of each backward pass.
    w_in_t: Vec<T>,
    /// `W_head^T`, `d_p x 4z` (zero-padded rows), refreshed at the start of each backward pass.
    w_head_t: Vec<T>,
}

/// Preallocated buffers for forward and backward passes of `seqs` sequences of `steps` steps.
#[derive(Clone, Debug)]
pub struct Workspace<T> {
    steps: usize,
    seqs: usize,
    n_out: usize,
    layers: Vec<LayerWs<T>>,
    /// Targets `y`, stored transposed: `TB x n_out`.
    y_t: Vec<T>,
    /// `sum y log y` per column.
    y_log_y: Vec<T>,
    /// Output logits, `TB x n_out`.
    logits_t: Vec<T>,
    /// Network output `x` (per-joint softmax), `TB x n_out`.
    x_t: Vec<T>,
    /// dL/dlogits, `TB x n_out`.
    g_t: Vec<T>,
    recon_scratch: ReconScratch<T>,
    /// dL/dd of the Low layer from the output, `d_0 x TB`.
    dd0: Vec<T>,
    recon_sum: f64,
    kl_sums: Vec<f64>,
}

/// What [`Workspace::backward`] computes besides the a-variable gradient.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GradMode {
    /// Gradients of every weight, bias and a-variable (training).
    All,
    /// Only the a-variables (error regression, weights frozen).
    AOnly,
}

impl<T: Real> Workspace<T> {
    /// Buffers for `net`, `seqs` sequences and `steps` steps; initial state zero.
    pub fn new(net: &Network<T>, seqs: usize, steps: usize) -> Self {
        assert!(seqs > 0 && steps > 0, "empty batch");
        let tb = steps * seqs;
        let z = T::zero();
        let layers = net
            .config
            .layers
            .iter()
            .enumerate()
            .map(|(k, l)| {
                let in_dim = net.config.in_dim(k);
                let (d_p, in_p) = (pad4(l.d), pad4(in_dim));
                LayerWs {
                    d: l.d,
                    z: l.z,
                    in_dim,
                    d_p,
                    in_p,
                    h: vec![z; l.d * (steps + 1) * seqs],
                    dst: vec![z; l.d * (steps + 1) * seqs],
                    x_in: vec![z; in_dim * tb],
                    head: vec![z; 4 * l.z * tb],
                    eps: vec![z; l.z * tb],
                    aux: vec![z; 2 * l.z * tb],
                    dpre: vec![z; l.d * tb],
                    dhead: vec![z; 4 * l.z * tb],
                    dd: vec![z; l.d * seqs],
                    dd_prev: vec![z; l.d * seqs],
                    dh: vec![z; l.d * seqs],
                    dx: vec![z; in_p * seqs],
                    tmp: vec![z; (4 * l.z).max(d_p) * seqs],
                    w_in_p: vec![z; d_p * in_dim],
                    w_in_t: vec![z; in_p * l.d],
                    w_head_t: vec![z; 4 * l.z * d_p],
                }
            })
            .collect();
        let n_out = net.layout.n_out;
        let d0 = net.config.layers[0].d;
        Self {
            steps,
            seqs,
            n_out,
            layers,
            y_t: vec![z; n_out * tb],
            y_log_y: vec![z; tb],
            logits_t: vec![z; n_out * tb],
            x_t: vec![z; n_out * tb],
            g_t: vec![z; n_out * tb],
            recon_scratch: ReconScratch::new(tb),
            dd0: vec![z; d0 * tb],
            recon_sum: 0.0,
            kl_sums: vec![0.0; net.config.layers.len()],
        }
    }

    /// Steps `T`.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Sequences `B`.
    pub fn seqs(&self) -> usize {
        self.seqs
    }

    /// Sets the target of sequence `b` at step `t`: a softmax-coded posture (a distribution
    /// per joint group, as [`pvrnn_core::SoftmaxCode::encode`] makes).
    pub fn set_target(&mut self, t: usize, b: usize, y: &[T]) {
        assert_eq!(y.len(), self.n_out, "target length");
        let tb = self.steps * self.seqs;
        let col = t * self.seqs + b;
        for (r, &v) in y.iter().enumerate() {
            self.y_t[col + r * tb] = v;
        }
        self.y_log_y[col] = neg_entropy(y);
    }

    /// Copies the target of sequence `b` at step `t` into `out`.
    pub fn target_into(&self, t: usize, b: usize, out: &mut [T]) {
        let tb = self.steps * self.seqs;
        let col = t * self.seqs + b;
        for (r, o) in out.iter_mut().enumerate() {
            *o = self.y_t[col + r * tb];
        }
    }

    /// Draws fresh noise `eps ~ N(0, I)` for every layer, step and sequence.
    pub fn sample_noise(&mut self, rng: &mut SeededRng) {
        for l in &mut self.layers {
            fill_normal(rng, &mut l.eps);
        }
    }

    /// Noise of layer `k`, `z x TB` (to hold it fixed, or record it).
    pub fn eps(&self, k: usize) -> &[T] {
        &self.layers[k].eps
    }

    /// Mutable noise of layer `k`.
    pub fn eps_mut(&mut self, k: usize) -> &mut [T] {
        &mut self.layers[k].eps
    }

    /// Sets the initial internal state `h_0` of layer `k` (`d x B`), and `d_0 = tanh(h_0)`.
    pub fn set_initial_state(&mut self, k: usize, h0: &[T]) {
        let l = &mut self.layers[k];
        let n = l.d * self.seqs;
        l.h[..n].copy_from_slice(h0);
        for (d, &h) in l.dst[..n].iter_mut().zip(h0) {
            *d = h.tanh();
        }
    }

    /// Internal state `h` of layer `k` after step `t` (0 = initial), `d x B`.
    pub fn h(&self, k: usize, t: usize) -> &[T] {
        let l = &self.layers[k];
        let n = l.d * self.seqs;
        &l.h[t * n..(t + 1) * n]
    }

    /// Output `d` of layer `k` after step `t` (0 = initial), `d x B`.
    pub fn d(&self, k: usize, t: usize) -> &[T] {
        let l = &self.layers[k];
        let n = l.d * self.seqs;
        &l.dst[t * n..(t + 1) * n]
    }

    /// `[mu_p; ls_p; mu_q; ls_q]` of layer `k` at step `t` (0-based), `4z x B`.
    pub fn head(&self, k: usize, t: usize) -> &[T] {
        let l = &self.layers[k];
        let n = 4 * l.z * self.seqs;
        &l.head[t * n..(t + 1) * n]
    }

    /// Copies the network output `x` (per-joint softmax) of sequence `b` at step `t` into `out`.
    pub fn output_into(&self, t: usize, b: usize, out: &mut [T]) {
        let tb = self.steps * self.seqs;
        let col = t * self.seqs + b;
        for (r, o) in out.iter_mut().enumerate() {
            *o = self.x_t[col + r * tb];
        }
    }

    /// The loss of the last forward pass.
    pub fn loss(&self, net: &Network<T>) -> f64 {
        let z = net.config.z_total() as f64;
        let kl: f64 = self
            .kl_sums
            .iter()
            .zip(&net.config.layers)
            .map(|(s, l)| l.w * s / z)
            .sum();
        self.recon_sum / net.code.n_joints() as f64 + kl
    }

    /// The loss terms of the last forward pass, with the network's meta-priors.
    pub fn terms(&self, net: &Network<T>) -> LossTerms {
        let w: Vec<f64> = net.config.layers.iter().map(|l| l.w).collect();
        self.terms_with(net, &w)
    }

    /// The loss terms of the last forward pass, weighted with `w` (one per layer).
    pub fn terms_with(&self, net: &Network<T>, w: &[f64]) -> LossTerms {
        LossTerms::new(
            self.recon_sum,
            &self.kl_sums,
            w,
            net.code.n_joints(),
            net.config.z_total(),
        )
    }

    /// Forward pass along the posterior path with the stored noise; returns the loss.
    pub fn forward(&mut self, net: &Network<T>, a: &AVars<T>) -> f64 {
        self.forward_w(net, a, None)
    }

    /// Forward pass; `w` overrides the network's meta-priors (error regression uses 1e-5).
    pub fn forward_w(&mut self, net: &Network<T>, a: &AVars<T>, w: Option<&[f64]>) -> f64 {
        assert_eq!(a.layout.steps, self.steps, "a-variables steps");
        assert_eq!(a.layout.seqs, self.seqs, "a-variables sequences");
        let (bsz, steps) = (self.seqs, self.steps);
        let p = &net.params;
        let nl = self.layers.len();
        self.kl_sums.iter_mut().for_each(|s| *s = 0.0);
        for (k, l) in self.layers.iter_mut().enumerate() {
            let w_in = &p[net.layout.layers[k].w_in..];
            pad_rows(w_in, l.d, l.in_dim, l.d_p, &mut l.w_in_p);
        }
        for t in 0..steps {
            for k in 0..nl {
                let ll = &net.layout.layers[k];
                let (d, z, in_dim) = {
                    let l = &self.layers[k];
                    (l.d, l.z, l.in_dim)
                };
                let z4 = 4 * z;
                let (lower, rest) = self.layers.split_at_mut(k);
                let (cur, upper) = rest.split_first_mut().unwrap();
                let prev = &cur.dst[t * d * bsz..(t + 1) * d * bsz];
                // Heads: [mu_p; ls_p; mu_q; ls_q] pre-activations = W_head d_{t-1}.
                matmul_nn(&mut cur.tmp, &p[ll.w_head..], prev, z4, d, bsz, false);
                let bh = &p[ll.b_head..ll.b_head + z4];
                let aoff = a.layout.offsets[k];
                let mut kl_sum = T::zero();
                let (half, one) = (T::of(0.5), T::one());
                for b in 0..bsz {
                    let col = t * bsz + b;
                    let pre = &cur.tmp[b * z4..(b + 1) * z4];
                    let av = &a.data[aoff + col * 2 * z..aoff + (col + 1) * 2 * z];
                    let hd = &mut cur.head[col * z4..(col + 1) * z4];
                    let eps = &cur.eps[col * z..(col + 1) * z];
                    let xin = &mut cur.x_in[col * in_dim..(col + 1) * in_dim];
                    for r in 0..z {
                        let mu_p = (pre[r] + bh[r]).tanh_fast();
                        let ls_p = pre[z + r] + bh[z + r];
                        let mu_q = (pre[2 * z + r] + bh[2 * z + r] + av[r]).tanh_fast();
                        let ls_q = pre[3 * z + r] + bh[3 * z + r] + av[z + r];
                        hd[r] = mu_p;
                        hd[z + r] = ls_p;
                        hd[2 * z + r] = mu_q;
                        hd[3 * z + r] = ls_q;
                        let sq = ls_q.exp_fast();
                        let ivp = (-(ls_p + ls_p)).exp_fast();
                        let ax = &mut cur.aux[col * 2 * z..(col + 1) * 2 * z];
                        ax[r] = sq;
                        ax[z + r] = ivp;
                        xin[d + r] = mu_q + sq * eps[r];
                        // KL(q || p) of spec section 3 (pvrnn_core::gaussian::kl), fused.
                        let dm = mu_p - mu_q;
                        kl_sum += half * ((sq * sq + dm * dm) * ivp - one) - (ls_q - ls_p);
                    }
                    xin[..d].copy_from_slice(&prev[b * d..(b + 1) * d]);
                    let mut off = d + z;
                    if k > 0 {
                        let lo = &lower[k - 1];
                        let src = &lo.dst[(t * bsz + b) * lo.d..(t * bsz + b + 1) * lo.d];
                        xin[off..off + lo.d].copy_from_slice(src);
                        off += lo.d;
                    }
                    if let Some(up) = upper.first() {
                        let src = &up.dst[(t * bsz + b) * up.d..(t * bsz + b + 1) * up.d];
                        xin[off..off + up.d].copy_from_slice(src);
                    }
                }
                self.kl_sums[k] += kl_sum.to_f64_exact();
            }
            for k in 0..nl {
                let ll = &net.layout.layers[k];
                let tau = net.config.layers[k].tau;
                let cur = &mut self.layers[k];
                let (d, d_p, in_dim) = (cur.d, cur.d_p, cur.in_dim);
                let x_t = &cur.x_in[t * bsz * in_dim..(t + 1) * bsz * in_dim];
                matmul_nn(&mut cur.tmp, &cur.w_in_p, x_t, d_p, in_dim, bsz, false);
                let inv_tau = T::of(1.0 / tau);
                let keep = T::one() - inv_tau;
                let bias = &p[ll.b_h..ll.b_h + d];
                let n = d * bsz;
                let (h_old, h_new) = cur.h[t * n..(t + 2) * n].split_at_mut(n);
                let d_new = &mut cur.dst[(t + 1) * n..(t + 2) * n];
                let pre = &cur.tmp[..d_p * bsz];
                for (((hn, dn), ho), pr) in h_new
                    .chunks_exact_mut(d)
                    .zip(d_new.chunks_exact_mut(d))
                    .zip(h_old.chunks_exact(d))
                    .zip(pre.chunks_exact(d_p))
                {
                    for i in 0..d {
                        let h = keep * ho[i] + inv_tau * (pr[i] + bias[i]);
                        hn[i] = h;
                        dn[i] = h.tanh_fast();
                    }
                }
            }
        }
        // Output for all steps at once, transposed: logits^T = D^T W_dx^T (+ b_x).
        let tb = steps * bsz;
        let n_out = self.n_out;
        let d0 = self.layers[0].d;
        T::gemm(
            &mut self.logits_t,
            tb,
            n_out,
            &self.layers[0].dst[d0 * bsz..],
            d0,
            tb,
            true,
            &p[net.layout.w_out..],
            n_out,
            d0,
            true,
            T::one(),
            false,
        );
        let bo = &p[net.layout.b_out..net.layout.b_out + n_out];
        for (r, &b) in bo.iter().enumerate() {
            self.logits_t[r * tb..(r + 1) * tb]
                .iter_mut()
                .for_each(|l| *l += b);
        }
        let scale = T::of(1.0 / net.code.n_joints() as f64);
        let recon = recon_batch(
            net.code.offsets(),
            tb,
            &self.logits_t,
            &self.y_t,
            &self.y_log_y,
            &mut self.x_t,
            &mut self.g_t,
            scale,
            &mut self.recon_scratch,
        );
        self.recon_sum = recon;
        match w {
            None => self.loss(net),
            Some(w) => self.terms_with(net, w).total,
        }
    }

    /// Backpropagation through time of the last forward pass. Overwrites `grad` (parameter
    /// layout; untouched in [`GradMode::AOnly`]) and `a_grad` (a-variable layout).
    /// `w` must be the same meta-priors the forward pass used (`None` for the network's).
    pub fn backward(
        &mut self,
        net: &Network<T>,
        w: Option<&[f64]>,
        mode: GradMode,
        grad: &mut [T],
        a_grad: &mut [T],
    ) {
        let (bsz, steps) = (self.seqs, self.steps);
        let tb = steps * bsz;
        let p = &net.params;
        let nl = self.layers.len();
        let n_out = self.n_out;
        let d0 = self.layers[0].d;
        let z_total = net.config.z_total() as f64;
        // dL/dd^Low from the output, all steps at once: dd0 = W_dx^T G = W_dx^T (G^T)^T.
        T::gemm(
            &mut self.dd0,
            d0,
            tb,
            &p[net.layout.w_out..],
            n_out,
            d0,
            true,
            &self.g_t,
            tb,
            n_out,
            true,
            T::one(),
            false,
        );
        if mode == GradMode::All {
            assert_eq!(grad.len(), net.layout.len, "gradient length");
            T::gemm(
                &mut grad[net.layout.w_out..],
                n_out,
                d0,
                &self.g_t,
                tb,
                n_out,
                true,
                &self.layers[0].dst[d0 * bsz..],
                d0,
                tb,
                true,
                T::one(),
                false,
            );
            let gb = &mut grad[net.layout.b_out..net.layout.b_out + n_out];
            for (r, g) in gb.iter_mut().enumerate() {
                *g = reduce::sum(&self.g_t[r * tb..(r + 1) * tb]);
            }
        }
        for (k, l) in self.layers.iter_mut().enumerate() {
            l.dd.iter_mut().for_each(|v| *v = T::zero());
            l.dh.iter_mut().for_each(|v| *v = T::zero());
            let ll = &net.layout.layers[k];
            transpose(&p[ll.w_in..], l.d, l.in_dim, l.in_p, &mut l.w_in_t);
            transpose(&p[ll.w_head..], 4 * l.z, l.d, l.d_p, &mut l.w_head_t);
        }
        for t in (0..steps).rev() {
            for k in 0..nl {
                let tau = net.config.layers[k].tau;
                let inv_tau = T::of(1.0 / tau);
                let keep = T::one() - inv_tau;
                let l = &mut self.layers[k];
                let n = l.d * bsz;
                if k == 0 {
                    let src = &self.dd0[t * n..(t + 1) * n];
                    l.dd.iter_mut().zip(src).for_each(|(a, &b)| *a += b);
                }
                let d_new = &l.dst[(t + 1) * n..(t + 2) * n];
                let dpre = &mut l.dpre[t * n..(t + 1) * n];
                for ((dh, dp), (&dd, &dn)) in
                    l.dh.iter_mut()
                        .zip(dpre.iter_mut())
                        .zip(l.dd.iter().zip(d_new))
                {
                    *dh = dd * (T::one() - dn * dn) + keep * *dh;
                    *dp = *dh * inv_tau;
                }
                matmul_nn(&mut l.dx, &l.w_in_t, dpre, l.in_p, l.d, bsz, false);
            }
            // Route dL/dx_in back to the states of t-1 that fed it.
            for k in 0..nl {
                let (d, z) = (self.layers[k].d, self.layers[k].z);
                for b in 0..bsz {
                    let (lower, rest) = self.layers.split_at_mut(k);
                    let cur = &mut rest[0];
                    let in_p = cur.in_p;
                    let dx = &cur.dx[b * in_p..(b + 1) * in_p];
                    cur.dd_prev[b * d..(b + 1) * d].copy_from_slice(&dx[..d]);
                    if k > 0 {
                        // Bottom-up input of layer k reads d^{k-1}; its dd_prev is already set.
                        let lo = &mut lower[k - 1];
                        let off = d + z;
                        lo.dd_prev[b * lo.d..(b + 1) * lo.d]
                            .iter_mut()
                            .zip(&dx[off..off + lo.d])
                            .for_each(|(a, &v)| *a += v);
                    }
                }
            }
            // Top-down inputs: layer k's W_td reads d^{k+1}; add after dd_prev^{k+1} is set.
            for k in 0..nl.saturating_sub(1) {
                let (d, z) = (self.layers[k].d, self.layers[k].z);
                let below = if k > 0 { self.layers[k - 1].d } else { 0 };
                let (lo, hi) = self.layers.split_at_mut(k + 1);
                let cur = &lo[k];
                let up = &mut hi[0];
                let off = d + z + below;
                for b in 0..bsz {
                    let dx = &cur.dx[b * cur.in_p..(b + 1) * cur.in_p];
                    up.dd_prev[b * up.d..(b + 1) * up.d]
                        .iter_mut()
                        .zip(&dx[off..off + up.d])
                        .for_each(|(a, &v)| *a += v);
                }
            }
            // Heads: KL terms and the reparameterised z.
            for k in 0..nl {
                let wk = w.map_or(net.config.layers[k].w, |w| w[k]);
                let ws = T::of(wk / z_total);
                let l = &mut self.layers[k];
                let (d, z, in_p) = (l.d, l.z, l.in_p);
                let z4 = 4 * z;
                let one = T::one();
                for b in 0..bsz {
                    let col = t * bsz + b;
                    let hd = &l.head[col * z4..(col + 1) * z4];
                    let eps = &l.eps[col * z..(col + 1) * z];
                    let dz = &l.dx[b * in_p + d..b * in_p + d + z];
                    let dhd = &mut l.dhead[col * z4..(col + 1) * z4];
                    let ax = &l.aux[col * 2 * z..(col + 1) * 2 * z];
                    for r in 0..z {
                        let (mu_p, mu_q) = (hd[r], hd[2 * z + r]);
                        let (sq, ivp) = (ax[r], ax[z + r]);
                        // dKL/d(mu_q, ls_q, mu_p, ls_p), as pvrnn_core::gaussian::kl_grad.
                        let dm = (mu_p - mu_q) * ivp;
                        let ratio = sq * sq * ivp;
                        let dmu_q = dz[r] - ws * dm;
                        let dls_q = dz[r] * sq * eps[r] + ws * (ratio - one);
                        dhd[r] = ws * dm * (one - mu_p * mu_p);
                        dhd[z + r] = ws * (one - ratio - dm * (mu_p - mu_q));
                        dhd[2 * z + r] = dmu_q * (one - mu_q * mu_q);
                        dhd[3 * z + r] = dls_q;
                    }
                }
                let n4 = z4 * bsz;
                let dh_t = &l.dhead[t * n4..(t + 1) * n4];
                if l.d_p == d {
                    matmul_nn(&mut l.dd_prev, &l.w_head_t, dh_t, d, z4, bsz, true);
                } else {
                    matmul_nn(&mut l.tmp, &l.w_head_t, dh_t, l.d_p, z4, bsz, false);
                    for (dp, tp) in l.dd_prev.chunks_exact_mut(d).zip(l.tmp.chunks_exact(l.d_p)) {
                        dp.iter_mut().zip(tp).for_each(|(a, &v)| *a += v);
                    }
                }
                std::mem::swap(&mut l.dd, &mut l.dd_prev);
            }
        }
        // a-variable gradients: dL/da_mu = dL/d(mu_q pre), dL/da_sigma = dL/d(ls_q).
        let mut aoff = 0;
        for l in &self.layers {
            let z = l.z;
            for col in 0..tb {
                let dhd = &l.dhead[col * 4 * z..(col + 1) * 4 * z];
                let o = aoff + col * 2 * z;
                a_grad[o..o + z].copy_from_slice(&dhd[2 * z..3 * z]);
                a_grad[o + z..o + 2 * z].copy_from_slice(&dhd[3 * z..4 * z]);
            }
            aoff += 2 * z * tb;
        }
        if mode == GradMode::All {
            for (k, l) in self.layers.iter().enumerate() {
                let ll = &net.layout.layers[k];
                let (d, z4, in_dim) = (l.d, 4 * l.z, l.in_dim);
                T::gemm(
                    &mut grad[ll.w_in..],
                    d,
                    in_dim,
                    &l.dpre,
                    d,
                    tb,
                    false,
                    &l.x_in,
                    in_dim,
                    tb,
                    true,
                    T::one(),
                    false,
                );
                row_sums(&l.dpre, d, tb, &mut grad[ll.b_h..ll.b_h + d]);
                T::gemm(
                    &mut grad[ll.w_head..],
                    z4,
                    d,
                    &l.dhead,
                    z4,
                    tb,
                    false,
                    &l.dst[..d * tb],
                    d,
                    tb,
                    true,
                    T::one(),
                    false,
                );
                row_sums(&l.dhead, z4, tb, &mut grad[ll.b_head..ll.b_head + z4]);
            }
        }
    }
}

/// `n` rounded up to a multiple of 4, so the small products run without one-row tiles.
fn pad4(n: usize) -> usize {
    n.div_ceil(4) * 4
}

/// `out (cols_p x rows) = m^T` of a column-major `rows x cols` matrix, rows `cols..cols_p`
/// of `out` zero.
fn transpose<T: Real>(m: &[T], rows: usize, cols: usize, cols_p: usize, out: &mut [T]) {
    for r in 0..rows {
        let o = &mut out[r * cols_p..(r + 1) * cols_p];
        for c in 0..cols {
            o[c] = m[r + c * rows];
        }
        o[cols..].iter_mut().for_each(|v| *v = T::zero());
    }
}

/// `out (rows_p x cols)`: a column-major `rows x cols` matrix with zero rows up to `rows_p`.
fn pad_rows<T: Real>(m: &[T], rows: usize, cols: usize, rows_p: usize, out: &mut [T]) {
    for (o, c) in out[..rows_p * cols]
        .chunks_exact_mut(rows_p)
        .zip(m[..rows * cols].chunks_exact(rows))
    {
        o[..rows].copy_from_slice(c);
        o[rows..].iter_mut().for_each(|v| *v = T::zero());
    }
}

/// `out[i] = sum_j m[i, j]` of a column-major `rows x cols` matrix.
fn row_sums<T: Real>(m: &[T], rows: usize, cols: usize, out: &mut [T]) {
    out.iter_mut().for_each(|v| *v = T::zero());
    for c in 0..cols {
        out.iter_mut()
            .zip(&m[c * rows..(c + 1) * rows])
            .for_each(|(o, &v)| *o += v);
    }
}
