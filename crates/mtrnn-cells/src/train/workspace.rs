//! The mutable workspace of a batch of `B` sequences of `T` steps: the forward pass (Eqs. 2-6
//! and 10 of the paper, the loss of Eq. 8 with the KL of Eq. 9) and backpropagation through
//! time, for every model variant of
//! [`PriorMode`] x [`GradientMode`] (docs/fidelity.md).
//!
//! A *chain* is one recurrent rollout of all layers: the posterior chain (z from the posterior,
//! Eqs. 5-6, read out to the joints) and, for [`PriorMode::FreeRunning`], a second prior chain
//! from the zero state with z drawn from the prior (Eqs. 3-4), whose distributions the KL compares
//! with the posterior's. Both chains run through the same per-chain kernels
//! (`chain_forward`, `chain_backward`).
//!
//! Every buffer is allocated once in [`Workspace::new`]; `forward` and `backward` allocate
//! nothing. Matrices are column-major; the column of sequence `b` at step `t` is `t*B + b`.

#![allow(clippy::needless_range_loop)] // index loops mirror the equations

use crate::cell;
use crate::config::{GradientMode, PriorMode, MAX_LAYERS};
use crate::network::{AVars, Network};
use pvrnn_core::kernels::matmul_nn;
use pvrnn_core::loss::{neg_entropy, recon_batch, ReconScratch};
use pvrnn_core::reduce;
use pvrnn_core::rng::{fill_normal, SeededRng};
use pvrnn_core::{LossTerms, Real};

/// Buffers of one layer of one chain.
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
    /// Layer output `d = tanh(h)` (Eq. 2), `d x (T+1)B`.
    d_out: Vec<T>,
    /// Layer input `[d_{t-1}; z_t; d_{t-1}^{k-1}; d_{t-1}^{k+1}]`, `in x TB`.
    x_in: Vec<T>,
    /// `[mu_p; log sigma_p; mu_q; log sigma_q]` after activation, `4z x TB` (Eqs. 4 and 6).
    head: Vec<T>,
    /// Noise `eps`, `z x TB`.
    eps: Vec<T>,
    /// `[sigma of the sampled head; 1/sigma_p^2]`, `2z x TB`, kept for the backward pass.
    sigma_cache: Vec<T>,
    /// dL/d(pre-activation of h) times `1/tau`, `d x TB`.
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
    /// The posterior heads' rows of `dhead` at one step with the prior rows zeroed, `4z x B`
    /// (the exact free-running gradient keeps the prior's gradient out of this chain).
    dhead_q: Vec<T>,
    /// `W_in` with rows zero-padded to `d_p`, refreshed at the start of each forward pass.
    w_in_p: Vec<T>,
    /// `W_in^T`, `in_p x d` (zero-padded rows), refreshed at the start of each backward pass.
    w_in_t: Vec<T>,
    /// `W_head^T`, `d_p x 4z` (zero-padded rows), refreshed at the start of each backward pass.
    w_head_t: Vec<T>,
}

impl<T: Real> LayerWs<T> {
    fn new(d: usize, z: usize, in_dim: usize, steps: usize, seqs: usize) -> Self {
        let tb = steps * seqs;
        let (d_p, in_p) = (pad4(d), pad4(in_dim));
        let o = T::zero();
        Self {
            d,
            z,
            in_dim,
            d_p,
            in_p,
            h: vec![o; d * (steps + 1) * seqs],
            d_out: vec![o; d * (steps + 1) * seqs],
            x_in: vec![o; in_dim * tb],
            head: vec![o; 4 * z * tb],
            eps: vec![o; z * tb],
            sigma_cache: vec![o; 2 * z * tb],
            dpre: vec![o; d * tb],
            dhead: vec![o; 4 * z * tb],
            dd: vec![o; d * seqs],
            dd_prev: vec![o; d * seqs],
            dh: vec![o; d * seqs],
            dx: vec![o; in_p * seqs],
            tmp: vec![o; (4 * z).max(d_p) * seqs],
            dhead_q: vec![o; 4 * z * seqs],
            w_in_p: vec![o; d_p * in_dim],
            w_in_t: vec![o; in_p * d],
            w_head_t: vec![o; 4 * z * d_p],
        }
    }
}

/// Preallocated buffers for forward and backward passes of `seqs` sequences of `steps` steps.
#[derive(Clone, Debug)]
pub struct Workspace<T> {
    steps: usize,
    seqs: usize,
    n_out: usize,
    prior: PriorMode,
    gradient: GradientMode,
    /// The posterior chain.
    layers: Vec<LayerWs<T>>,
    /// The free-running prior chain (empty for [`PriorMode::SamePath`]).
    prior_layers: Vec<LayerWs<T>>,
    /// Targets `y`, stored transposed: `TB x n_out`.
    y_t: Vec<T>,
    /// `sum y log y` per column.
    y_log_y: Vec<T>,
    /// Output logits, `TB x n_out`.
    logits_t: Vec<T>,
    /// Network output `x` (per-joint softmax, Eq. 10), `TB x n_out`.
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

/// Where a chain's z comes from in [`chain_forward`].
enum ZFrom<'a, T> {
    /// The posterior with adaptive variables (Eqs. 5-6); the KL's prior from this chain's own
    /// `d_{t-1}` (`None`) or from the free-running prior chain's heads.
    Posterior {
        a: &'a AVars<T>,
        prior_chain: Option<&'a [LayerWs<T>]>,
    },
    /// The prior (Eqs. 3-4): the free-running chain.
    Prior,
}

/// What feeds a chain's head gradients in [`chain_backward`].
enum HeadGrad<'a, T> {
    /// The posterior chain: the KL with meta-priors `ws_k = w_k / Z` and the reparameterised
    /// z; `push_prior` sends the prior heads' gradient into this chain's `d_{t-1}`.
    Posterior { ws: &'a [f64], push_prior: bool },
    /// The free-running prior chain: the KL's gradient w.r.t. the prior heads (computed by the
    /// posterior chain, in its `dhead`) plus the reparameterised prior z.
    Prior { posterior: &'a [LayerWs<T>] },
}

impl<T: Real> Workspace<T> {
    /// Buffers for `net` (and its model variant), `seqs` sequences and `steps` steps; initial
    /// state zero.
    pub fn new(net: &Network<T>, seqs: usize, steps: usize) -> Self {
        assert!(seqs > 0 && steps > 0, "empty batch");
        let tb = steps * seqs;
        let z = T::zero();
        let cfg = net.config();
        let chain = || -> Vec<LayerWs<T>> {
            cfg.layers
                .iter()
                .enumerate()
                .map(|(k, l)| LayerWs::new(l.d, l.z, cfg.in_dim(k), steps, seqs))
                .collect()
        };
        let layers = chain();
        let prior_layers = match cfg.prior {
            PriorMode::SamePath => Vec::new(),
            PriorMode::FreeRunning => chain(),
        };
        let n_out = net.layout().n_out;
        let d0 = cfg.layers[0].d;
        Self {
            steps,
            seqs,
            n_out,
            prior: cfg.prior,
            gradient: cfg.gradient,
            layers,
            prior_layers,
            y_t: vec![z; n_out * tb],
            y_log_y: vec![z; tb],
            logits_t: vec![z; n_out * tb],
            x_t: vec![z; n_out * tb],
            g_t: vec![z; n_out * tb],
            recon_scratch: ReconScratch::new(tb),
            dd0: vec![z; d0 * tb],
            recon_sum: 0.0,
            kl_sums: vec![0.0; cfg.layers.len()],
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

    /// The model variant this workspace computes.
    pub fn variant(&self) -> (PriorMode, GradientMode) {
        (self.prior, self.gradient)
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

    /// Draws fresh noise `eps ~ N(0, I)` for every layer, step and sequence: the posterior
    /// chain's first, then the prior chain's (free-running models).
    pub fn sample_noise(&mut self, rng: &mut SeededRng) {
        for l in self.layers.iter_mut().chain(self.prior_layers.iter_mut()) {
            fill_normal(rng, &mut l.eps);
        }
    }

    /// Posterior noise of layer `k`, `z x TB` (to hold it fixed, or record it).
    pub fn eps(&self, k: usize) -> &[T] {
        &self.layers[k].eps
    }

    /// Mutable posterior noise of layer `k`.
    pub fn eps_mut(&mut self, k: usize) -> &mut [T] {
        &mut self.layers[k].eps
    }

    /// Mutable prior-chain noise of layer `k`, `z x TB`; `None` for a same-path model.
    pub fn prior_eps_mut(&mut self, k: usize) -> Option<&mut [T]> {
        self.prior_layers.get_mut(k).map(|l| l.eps.as_mut_slice())
    }

    /// Sets the initial internal state `h_0` of layer `k` (`d x B`), and `d_0 = tanh(h_0)`,
    /// in both chains.
    pub fn set_initial_state(&mut self, k: usize, h0: &[T]) {
        let n = self.layers[k].d * self.seqs;
        for l in [Some(&mut self.layers[k]), self.prior_layers.get_mut(k)]
            .into_iter()
            .flatten()
        {
            l.h[..n].copy_from_slice(h0);
            for (d, &h) in l.d_out[..n].iter_mut().zip(h0) {
                *d = h.tanh();
            }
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
        &l.d_out[t * n..(t + 1) * n]
    }

    /// `[mu_p; ls_p; mu_q; ls_q]` of layer `k` at step `t` (0-based), `4z x B`. For a
    /// free-running model the prior rows are the prior chain's.
    pub fn head(&self, k: usize, t: usize) -> &[T] {
        let l = &self.layers[k];
        let n = 4 * l.z * self.seqs;
        &l.head[t * n..(t + 1) * n]
    }

    /// Output `d` of the prior chain's layer `k` after step `t`; `None` for same-path models.
    pub fn prior_d(&self, k: usize, t: usize) -> Option<&[T]> {
        self.prior_layers.get(k).map(|l| {
            let n = l.d * self.seqs;
            &l.d_out[t * n..(t + 1) * n]
        })
    }

    /// Copies the network output `x` (per-joint softmax) of sequence `b` at step `t` into `out`.
    pub fn output_into(&self, t: usize, b: usize, out: &mut [T]) {
        let tb = self.steps * self.seqs;
        let col = t * self.seqs + b;
        for (r, o) in out.iter_mut().enumerate() {
            *o = self.x_t[col + r * tb];
        }
    }

    /// `sum_seq sum_t sum_j KL(y || x)` of the last forward pass (not divided by `J`).
    pub fn recon_sum(&self) -> f64 {
        self.recon_sum
    }

    /// The unweighted KL of each layer summed over sequences and steps, last forward pass.
    pub fn kl_sums(&self) -> &[f64] {
        &self.kl_sums
    }

    /// Eq. 8: the loss (the negative ELBO, normalised as in spec section 3) of the last
    /// forward pass.
    pub fn loss(&self, net: &Network<T>) -> f64 {
        let z = net.config().z_total() as f64;
        let kl: f64 = self
            .kl_sums
            .iter()
            .zip(&net.config().layers)
            .map(|(s, l)| l.w * s / z)
            .sum();
        self.recon_sum / net.code().n_joints() as f64 + kl
    }

    /// Eq. 8 of the last forward pass with the meta-priors `w` (one per layer) in place of the
    /// network's; allocates nothing (error regression calls it every iteration).
    pub fn loss_with(&self, net: &Network<T>, w: &[f64]) -> f64 {
        let z = net.config().z_total() as f64;
        let kl: f64 = self.kl_sums.iter().zip(w).map(|(s, w)| w * s / z).sum();
        self.recon_sum / net.code().n_joints() as f64 + kl
    }

    /// The loss terms of the last forward pass, with the network's meta-priors.
    pub fn terms(&self, net: &Network<T>) -> LossTerms {
        let w: Vec<f64> = net.config().layers.iter().map(|l| l.w).collect();
        self.terms_with(net, &w)
    }

    /// The loss terms of the last forward pass, weighted with `w` (one per layer).
    pub fn terms_with(&self, net: &Network<T>, w: &[f64]) -> LossTerms {
        LossTerms::new(
            self.recon_sum,
            &self.kl_sums,
            w,
            net.code().n_joints(),
            net.config().z_total(),
        )
    }

    /// Eqs. 2-6 and 10: the forward pass with the stored noise; returns the loss of Eq. 8.
    pub fn forward(&mut self, net: &Network<T>, a: &AVars<T>) -> f64 {
        self.forward_w(net, a, None)
    }

    /// Eqs. 2-6 and 10: the forward pass of every chain; `w` overrides the network's
    /// meta-priors (error regression uses 1e-5). Returns the loss of Eq. 8 (KL of Eq. 9).
    pub fn forward_w(&mut self, net: &Network<T>, a: &AVars<T>, w: Option<&[f64]>) -> f64 {
        forward_on_path(self, net, a, w)
    }

    /// The body of [`Workspace::forward_w`].
    #[inline(always)]
    fn forward_impl(&mut self, net: &Network<T>, a: &AVars<T>, w: Option<&[f64]>) -> f64 {
        assert_eq!(a.layout.steps, self.steps, "a-variables steps");
        assert_eq!(a.layout.seqs, self.seqs, "a-variables sequences");
        assert_eq!(
            net.config().prior,
            self.prior,
            "workspace of another prior mode"
        );
        let (bsz, steps) = (self.seqs, self.steps);
        let p = net.params();
        for (k, l) in self
            .layers
            .iter_mut()
            .enumerate()
            .chain(self.prior_layers.iter_mut().enumerate())
        {
            let w_in = &p[net.layout().layers[k].w_in..];
            pad_rows(w_in, l.d, l.in_dim, l.d_p, &mut l.w_in_p);
        }
        if self.prior == PriorMode::FreeRunning {
            chain_forward(
                &mut self.prior_layers,
                net,
                ZFrom::Prior,
                bsz,
                steps,
                &mut self.kl_sums,
            );
        }
        let prior_chain = match self.prior {
            PriorMode::SamePath => None,
            PriorMode::FreeRunning => Some(self.prior_layers.as_slice()),
        };
        chain_forward(
            &mut self.layers,
            net,
            ZFrom::Posterior { a, prior_chain },
            bsz,
            steps,
            &mut self.kl_sums,
        );
        // Eq. 10 for all steps at once, transposed: logits^T = D^T W_dx^T (+ b_x).
        let tb = steps * bsz;
        let n_out = self.n_out;
        let d0 = self.layers[0].d;
        T::gemm(
            &mut self.logits_t,
            tb,
            n_out,
            &self.layers[0].d_out[d0 * bsz..],
            d0,
            tb,
            true,
            &p[net.layout().w_out..],
            n_out,
            d0,
            true,
            T::one(),
            false,
        );
        let bo = &p[net.layout().b_out..net.layout().b_out + n_out];
        for (r, &b) in bo.iter().enumerate() {
            self.logits_t[r * tb..(r + 1) * tb]
                .iter_mut()
                .for_each(|l| *l += b);
        }
        let scale = T::of(1.0 / net.code().n_joints() as f64);
        let recon = recon_batch(
            net.code().offsets(),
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
            Some(w) => self.loss_with(net, w),
        }
    }

    /// Eq. 7's gradient: backpropagation through time of the last forward pass (the gradient
    /// of Eq. 8, or
    /// NRL's computation for [`GradientMode::Nrl`]). Overwrites `grad` (parameter layout;
    /// untouched in [`GradMode::AOnly`]) and `a_grad` (a-variable layout). `w` must be the
    /// same meta-priors the forward pass used (`None` for the network's).
    pub fn backward(
        &mut self,
        net: &Network<T>,
        w: Option<&[f64]>,
        mode: GradMode,
        grad: &mut [T],
        a_grad: &mut [T],
    ) {
        backward_on_path(self, net, w, mode, grad, a_grad)
    }

    /// The body of [`Workspace::backward`].
    #[inline(always)]
    fn backward_impl(
        &mut self,
        net: &Network<T>,
        w: Option<&[f64]>,
        mode: GradMode,
        grad: &mut [T],
        a_grad: &mut [T],
    ) {
        let (bsz, steps) = (self.seqs, self.steps);
        let tb = steps * bsz;
        let p = net.params();
        let n_out = self.n_out;
        let d0 = self.layers[0].d;
        let z_total = net.config().z_total() as f64;
        let mut ws = [0.0f64; MAX_LAYERS];
        assert!(
            self.layers.len() <= MAX_LAYERS,
            "at most {MAX_LAYERS} layers"
        );
        for (k, l) in net.config().layers.iter().enumerate() {
            ws[k] = w.map_or(l.w, |w| w[k]) / z_total;
        }
        let ws = &ws[..self.layers.len()];
        // dL/dd^Low from the output, all steps at once: dd0 = W_dx^T G = W_dx^T (G^T)^T.
        T::gemm(
            &mut self.dd0,
            d0,
            tb,
            &p[net.layout().w_out..],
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
            assert_eq!(grad.len(), net.layout().len, "gradient length");
            T::gemm(
                &mut grad[net.layout().w_out..],
                n_out,
                d0,
                &self.g_t,
                tb,
                n_out,
                true,
                &self.layers[0].d_out[d0 * bsz..],
                d0,
                tb,
                true,
                T::one(),
                false,
            );
            let gb = &mut grad[net.layout().b_out..net.layout().b_out + n_out];
            for (r, g) in gb.iter_mut().enumerate() {
                *g = reduce::sum(&self.g_t[r * tb..(r + 1) * tb]);
            }
        }
        for (k, l) in self
            .layers
            .iter_mut()
            .enumerate()
            .chain(self.prior_layers.iter_mut().enumerate())
        {
            let ll = &net.layout().layers[k];
            transpose(&p[ll.w_in..], l.d, l.in_dim, l.in_p, &mut l.w_in_t);
            transpose(&p[ll.w_head..], 4 * l.z, l.d, l.d_p, &mut l.w_head_t);
        }
        let free = self.prior == PriorMode::FreeRunning;
        let nrl = self.gradient == GradientMode::Nrl;
        // Exact free-running: the prior heads act on the prior chain, so their gradient goes
        // there. NRL pushes it into the posterior chain as if the prior read d^q_{t-1}.
        let push_prior = !free || nrl;
        chain_backward(
            &mut self.layers,
            net,
            Some(&self.dd0),
            HeadGrad::Posterior { ws, push_prior },
            self.gradient,
            bsz,
            steps,
        );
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
        if free {
            if nrl {
                // NRL does not back-propagate the prior chain: its heads' gradient is the KL's
                // alone, taken at the prior chain's states.
                for (pl, ql) in self.prior_layers.iter_mut().zip(&self.layers) {
                    let z2 = 2 * pl.z;
                    let z4 = 2 * z2;
                    for col in 0..tb {
                        let (dst, src) = (&mut pl.dhead[col * z4..], &ql.dhead[col * z4..]);
                        dst[..z2].copy_from_slice(&src[..z2]);
                        dst[z2..z4].iter_mut().for_each(|v| *v = T::zero());
                    }
                }
            } else {
                chain_backward(
                    &mut self.prior_layers,
                    net,
                    None,
                    HeadGrad::Prior {
                        posterior: &self.layers,
                    },
                    GradientMode::Exact,
                    bsz,
                    steps,
                );
            }
            // The prior heads' parameters get their gradient from the prior chain only.
            for l in &mut self.layers {
                let z4 = 4 * l.z;
                for col in 0..tb {
                    l.dhead[col * z4..col * z4 + 2 * l.z]
                        .iter_mut()
                        .for_each(|v| *v = T::zero());
                }
            }
        }
        if mode == GradMode::All {
            for (k, l) in self.layers.iter().enumerate() {
                weight_grads(l, net, k, tb, false, false, grad);
            }
            for (k, l) in self.prior_layers.iter().enumerate() {
                // NRL's prior chain is not back-propagated: only its heads have a gradient.
                weight_grads(l, net, k, tb, true, nrl, grad);
            }
        }
    }
}

hri_common::dispatched! {
    /// [`Workspace::forward_w`] on the active kernel path.
    fn forward_on_path[T: Real](
        ws: &mut Workspace<T>,
        net: &Network<T>,
        a: &AVars<T>,
        w: Option<&[f64]>,
    ) -> f64 = Workspace::forward_impl;
}

hri_common::dispatched! {
    /// [`Workspace::backward`] on the active kernel path.
    fn backward_on_path[T: Real](
        ws: &mut Workspace<T>,
        net: &Network<T>,
        w: Option<&[f64]>,
        mode: GradMode,
        grad: &mut [T],
        a_grad: &mut [T],
    ) = Workspace::backward_impl;
}

hri_common::dispatched! {
    /// Eqs. 2-6 of one chain for all steps: heads from `d_{t-1}` (Eqs. 4, 6), z by
    /// reparameterisation (Eqs. 3, 5), the KL of Eq. 9 (posterior chain) summed per layer into
    /// `kl_sums`, then the leaky update of `h` (Eq. 2).
    fn chain_forward[T: Real](
        layers: &mut [LayerWs<T>],
        net: &Network<T>,
        z_from: ZFrom<'_, T>,
        bsz: usize,
        steps: usize,
        kl_sums: &mut [f64],
    ) = chain_forward_impl;
}

/// The body of [`chain_forward`].
#[inline(always)]
fn chain_forward_impl<T: Real>(
    layers: &mut [LayerWs<T>],
    net: &Network<T>,
    z_from: ZFrom<'_, T>,
    bsz: usize,
    steps: usize,
    kl_sums: &mut [f64],
) {
    let p = net.params();
    let nl = layers.len();
    let posterior = matches!(z_from, ZFrom::Posterior { .. });
    if posterior {
        kl_sums.iter_mut().for_each(|s| *s = 0.0);
    }
    for t in 0..steps {
        for k in 0..nl {
            let ll = &net.layout().layers[k];
            let (d, z, in_dim) = {
                let l = &layers[k];
                (l.d, l.z, l.in_dim)
            };
            let z4 = 4 * z;
            let (lower, rest) = layers.split_at_mut(k);
            let (cur, upper) = rest.split_first_mut().unwrap();
            let prev = &cur.d_out[t * d * bsz..(t + 1) * d * bsz];
            // Heads: [mu_p; ls_p; mu_q; ls_q] pre-activations = W_head d_{t-1}.
            matmul_nn(&mut cur.tmp, &p[ll.w_head..], prev, z4, d, bsz, false);
            let bh = &p[ll.b_head..ll.b_head + z4];
            let mut kl_sum = T::zero();
            for b in 0..bsz {
                let col = t * bsz + b;
                let pre = &cur.tmp[b * z4..(b + 1) * z4];
                let hd = &mut cur.head[col * z4..(col + 1) * z4];
                let eps = &cur.eps[col * z..(col + 1) * z];
                let xin = &mut cur.x_in[col * in_dim..(col + 1) * in_dim];
                let sc = &mut cur.sigma_cache[col * 2 * z..(col + 1) * 2 * z];
                let z_out = &mut xin[d..d + z];
                match &z_from {
                    ZFrom::Posterior { a, prior_chain } => {
                        let aoff = a.layout.offsets[k];
                        let av = &a.data[aoff + col * 2 * z..aoff + (col + 1) * 2 * z];
                        let pc = prior_chain.map(|pc| &pc[k].head[col * z4..(col + 1) * z4]);
                        kl_sum += cell::posterior_forward(pre, bh, av, pc, eps, hd, sc, z_out);
                    }
                    ZFrom::Prior => cell::prior_forward(pre, bh, eps, hd, sc, z_out),
                }
                let below = lower
                    .last()
                    .map(|lo| &lo.d_out[col * lo.d..(col + 1) * lo.d]);
                let above = upper
                    .first()
                    .map(|up| &up.d_out[col * up.d..(col + 1) * up.d]);
                cell::gather_input(xin, z, &prev[b * d..(b + 1) * d], below, above);
            }
            if posterior {
                kl_sums[k] += kl_sum.to_f64_exact();
            }
        }
        for k in 0..nl {
            let ll = &net.layout().layers[k];
            let tau = net.config().layers[k].tau;
            let cur = &mut layers[k];
            let (d, d_p, in_dim) = (cur.d, cur.d_p, cur.in_dim);
            let x_t = &cur.x_in[t * bsz * in_dim..(t + 1) * bsz * in_dim];
            matmul_nn(&mut cur.tmp, &cur.w_in_p, x_t, d_p, in_dim, bsz, false);
            let (bias, inv_tau) = (&p[ll.b_h..ll.b_h + d], T::of(1.0 / tau));
            let n = d * bsz;
            let (h_old, h_new) = cur.h[t * n..(t + 2) * n].split_at_mut(n);
            let d_new = &mut cur.d_out[(t + 1) * n..(t + 2) * n];
            let pre = &cur.tmp[..d_p * bsz];
            for (((hn, dn), ho), pr) in h_new
                .chunks_exact_mut(d)
                .zip(d_new.chunks_exact_mut(d))
                .zip(h_old.chunks_exact(d))
                .zip(pre.chunks_exact(d_p))
            {
                cell::leaky_forward(inv_tau, ho, pr, bias, hn, dn);
            }
        }
    }
}

hri_common::dispatched! {
    /// BPTT through one chain (Eqs. 2-6 backwards), leaving `dpre` and `dhead` of every step for
    /// the weight gradients. `dd0` is the output's gradient into the Low layer (posterior chain).
    /// [`GradientMode::Nrl`] routes the inter-layer gradient as NRL does: into `d^{k-1}` through
    /// layer `k-1`'s own top-down matrix and into `d^{k+1}` through layer `k+1`'s own bottom-up
    /// matrix, instead of the transposes of the matrices that read them.
    fn chain_backward[T: Real](
        layers: &mut [LayerWs<T>],
        net: &Network<T>,
        dd0: Option<&[T]>,
        head_grad: HeadGrad<'_, T>,
        gradient: GradientMode,
        bsz: usize,
        steps: usize,
    ) = chain_backward_impl;
}

/// The body of [`chain_backward`].
#[inline(always)]
fn chain_backward_impl<T: Real>(
    layers: &mut [LayerWs<T>],
    net: &Network<T>,
    dd0: Option<&[T]>,
    head_grad: HeadGrad<'_, T>,
    gradient: GradientMode,
    bsz: usize,
    steps: usize,
) {
    let nl = layers.len();
    let p = net.params();
    for l in layers.iter_mut() {
        l.dd.iter_mut().for_each(|v| *v = T::zero());
        l.dh.iter_mut().for_each(|v| *v = T::zero());
    }
    for t in (0..steps).rev() {
        for k in 0..nl {
            let tau = net.config().layers[k].tau;
            let l = &mut layers[k];
            let n = l.d * bsz;
            if let (0, Some(dd0)) = (k, dd0) {
                let src = &dd0[t * n..(t + 1) * n];
                l.dd.iter_mut().zip(src).for_each(|(a, &b)| *a += b);
            }
            let d_new = &l.d_out[(t + 1) * n..(t + 2) * n];
            let dpre = &mut l.dpre[t * n..(t + 1) * n];
            cell::leaky_backward(T::of(1.0 / tau), &l.dd, d_new, &mut l.dh, dpre);
            matmul_nn(&mut l.dx, &l.w_in_t, dpre, l.in_p, l.d, bsz, false);
        }
        // Route dL/dx_in back to the states of t-1 that fed it.
        for k in 0..nl {
            let (d, z) = (layers[k].d, layers[k].z);
            for b in 0..bsz {
                let (lower, rest) = layers.split_at_mut(k);
                let cur = &mut rest[0];
                let in_p = cur.in_p;
                let dx = &cur.dx[b * in_p..(b + 1) * in_p];
                cur.dd_prev[b * d..(b + 1) * d].copy_from_slice(&dx[..d]);
                if k > 0 && gradient == GradientMode::Exact {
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
        for k in 0..nl.saturating_sub(1) {
            let (lo, hi) = layers.split_at_mut(k + 1);
            let (cur, up) = (&mut lo[k], &mut hi[0]);
            let below = if k > 0 {
                net.config().layers[k - 1].d
            } else {
                0
            };
            let off = cur.d + cur.z + below;
            match gradient {
                GradientMode::Exact => {
                    // Top-down input of layer k reads d^{k+1}.
                    for b in 0..bsz {
                        let dx = &cur.dx[b * cur.in_p..(b + 1) * cur.in_p];
                        up.dd_prev[b * up.d..(b + 1) * up.d]
                            .iter_mut()
                            .zip(&dx[off..off + up.d])
                            .for_each(|(a, &v)| *a += v);
                    }
                }
                GradientMode::Nrl => {
                    let n_cur = cur.d * bsz;
                    let n_up = up.d * bsz;
                    let w_td = &p[net.layout().layers[k].w_in + off * cur.d..];
                    let dpre_up = &up.dpre[t * n_up..(t + 1) * n_up];
                    matmul_nn(&mut cur.dd_prev, w_td, dpre_up, cur.d, up.d, bsz, true);
                    let w_bu = &p[net.layout().layers[k + 1].w_in + (up.d + up.z) * up.d..];
                    let dpre_cur = &cur.dpre[t * n_cur..(t + 1) * n_cur];
                    matmul_nn(&mut up.dd_prev, w_bu, dpre_cur, up.d, cur.d, bsz, true);
                }
            }
        }
        // Heads: the KL terms and the reparameterised z.
        for k in 0..nl {
            let l = &mut layers[k];
            let (d, z, in_p) = (l.d, l.z, l.in_p);
            let z4 = 4 * z;
            let mut push_all = true;
            match &head_grad {
                HeadGrad::Posterior { ws, push_prior } => {
                    let ws = T::of(ws[k]);
                    push_all = *push_prior;
                    for b in 0..bsz {
                        let col = t * bsz + b;
                        let hd = &l.head[col * z4..(col + 1) * z4];
                        let eps = &l.eps[col * z..(col + 1) * z];
                        let dz = &l.dx[b * in_p + d..b * in_p + d + z];
                        let dhd = &mut l.dhead[col * z4..(col + 1) * z4];
                        let sc = &l.sigma_cache[col * 2 * z..(col + 1) * 2 * z];
                        cell::posterior_backward(ws, hd, sc, eps, dz, dhd);
                    }
                }
                HeadGrad::Prior { posterior } => {
                    let q = &posterior[k];
                    for b in 0..bsz {
                        let col = t * bsz + b;
                        let hd = &l.head[col * z4..(col + 1) * z4];
                        let eps = &l.eps[col * z..(col + 1) * z];
                        let dz = &l.dx[b * in_p + d..b * in_p + d + z];
                        let kl = &q.dhead[col * z4..(col + 1) * z4];
                        let dhd = &mut l.dhead[col * z4..(col + 1) * z4];
                        let sc = &l.sigma_cache[col * 2 * z..(col + 1) * 2 * z];
                        cell::prior_backward(kl, hd, sc, eps, dz, dhd);
                    }
                }
            }
            let n4 = z4 * bsz;
            let dh_t: &[T] = if push_all {
                &l.dhead[t * n4..(t + 1) * n4]
            } else {
                l.dhead_q.copy_from_slice(&l.dhead[t * n4..(t + 1) * n4]);
                for c in l.dhead_q.chunks_exact_mut(z4) {
                    c[..2 * z].iter_mut().for_each(|v| *v = T::zero());
                }
                &l.dhead_q
            };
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
}

/// The weight and bias gradients of one layer of one chain from its `dpre` and `dhead`
/// (overwriting `grad`, or adding to it with `accumulate`); `heads_only` skips `W_in` and
/// `b_h` (a chain that is not back-propagated).
#[allow(clippy::too_many_arguments)]
fn weight_grads<T: Real>(
    l: &LayerWs<T>,
    net: &Network<T>,
    k: usize,
    tb: usize,
    accumulate: bool,
    heads_only: bool,
    grad: &mut [T],
) {
    let ll = &net.layout().layers[k];
    let (d, z4, in_dim) = (l.d, 4 * l.z, l.in_dim);
    if !heads_only {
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
            accumulate,
        );
        row_sums(&l.dpre, d, tb, accumulate, &mut grad[ll.b_h..ll.b_h + d]);
    }
    T::gemm(
        &mut grad[ll.w_head..],
        z4,
        d,
        &l.dhead,
        z4,
        tb,
        false,
        &l.d_out[..d * tb],
        d,
        tb,
        true,
        T::one(),
        accumulate,
    );
    row_sums(
        &l.dhead,
        z4,
        tb,
        accumulate,
        &mut grad[ll.b_head..ll.b_head + z4],
    );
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

hri_common::dispatched! {
    /// `out[i] = sum_j m[i, j]` of a column-major `rows x cols` matrix (`out[i] +=` with
    /// `accumulate`).
    fn row_sums[T: Real](m: &[T], rows: usize, cols: usize, accumulate: bool, out: &mut [T]) =
        row_sums_impl;
}

/// The body of [`row_sums`].
#[inline(always)]
fn row_sums_impl<T: Real>(m: &[T], rows: usize, cols: usize, accumulate: bool, out: &mut [T]) {
    if !accumulate {
        out.iter_mut().for_each(|v| *v = T::zero());
    }
    for c in 0..cols {
        out.iter_mut()
            .zip(&m[c * rows..(c + 1) * rows])
            .for_each(|(o, &v)| *o += v);
    }
}
