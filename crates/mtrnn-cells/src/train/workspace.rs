//! The mutable workspace of a batch of `B` sequences of `T` steps: the forward pass (Eqs. 2-6
//! and 10 of the paper, the loss of Eq. 8 with the KL of Eq. 9) and backpropagation through
//! time, for every model variant of
//! [`PriorMode`] x [`GradientMode`] (docs/fidelity.md).
//!
//! The chains (posterior and free-running prior) run through the crate's one layer loop
//! (`crate::chain`) with the batched products of training; this module adds the output layer
//! (Eq. 10), the loss and the weight gradients.
//!
//! Every buffer is allocated once in [`Workspace::new`]; `forward` and `backward` allocate
//! nothing. Matrices are column-major; the column of sequence `b` at step `t` is `t*B + b`.

#![allow(clippy::needless_range_loop)] // index loops mirror the equations

use crate::chain::products::Batched;
use crate::chain::{Chains, Layer};
use crate::config::{GradientMode, PriorMode, MAX_LAYERS};
use crate::network::{AVars, Network};
use pvrnn_core::loss::{neg_entropy, recon_batch, ReconScratch};
use pvrnn_core::reduce;
use pvrnn_core::rng::SeededRng;
use pvrnn_core::{LossTerms, Real};

/// Preallocated buffers for forward and backward passes of `seqs` sequences of `steps` steps.
#[derive(Clone, Debug)]
pub struct Workspace<T> {
    steps: usize,
    seqs: usize,
    n_out: usize,
    /// The posterior chain and the free-running prior chain.
    chains: Chains<T>,
    /// The training products (weights padded and transposed at each pass).
    prod: Batched<T>,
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

impl<T: Real> Workspace<T> {
    /// Buffers for `net` (and its model variant), `seqs` sequences and `steps` steps; initial
    /// state zero.
    pub fn new(net: &Network<T>, seqs: usize, steps: usize) -> Self {
        assert!(seqs > 0 && steps > 0, "empty batch");
        let tb = steps * seqs;
        let z = T::zero();
        let cfg = net.config();
        let chains = Chains::new::<Batched<T>>(net, (cfg.prior, cfg.gradient), seqs, steps);
        let n_out = net.layout().n_out;
        let d0 = cfg.layers[0].d;
        Self {
            steps,
            seqs,
            n_out,
            chains,
            prod: Batched::new(net),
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
        (self.chains.prior_mode, self.chains.gradient)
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
        self.chains.sample_noise(rng);
    }

    /// Posterior noise of layer `k`, `z x TB` (to hold it fixed, or record it).
    pub fn eps(&self, k: usize) -> &[T] {
        &self.chains.post[k].eps
    }

    /// Mutable posterior noise of layer `k`.
    pub fn eps_mut(&mut self, k: usize) -> &mut [T] {
        &mut self.chains.post[k].eps
    }

    /// Mutable prior-chain noise of layer `k`, `z x TB`; `None` for a same-path model.
    pub fn prior_eps_mut(&mut self, k: usize) -> Option<&mut [T]> {
        self.chains.prior.get_mut(k).map(|l| l.eps.as_mut_slice())
    }

    /// Sets the initial internal state `h_0` of layer `k` (`d x B`), and `d_0 = tanh(h_0)`,
    /// in both chains.
    pub fn set_initial_state(&mut self, k: usize, h0: &[T]) {
        self.chains.set_initial_state(k, h0);
    }

    /// Internal state `h` of layer `k` after step `t` (0 = initial), `d x B`.
    pub fn h(&self, k: usize, t: usize) -> &[T] {
        self.chains.h(k, t)
    }

    /// Output `d` of layer `k` after step `t` (0 = initial), `d x B`.
    pub fn d(&self, k: usize, t: usize) -> &[T] {
        self.chains.d(k, t)
    }

    /// `[mu_p; ls_p; mu_q; ls_q]` of layer `k` at step `t` (0-based), `4z x B`. For a
    /// free-running model the prior rows are the prior chain's.
    pub fn head(&self, k: usize, t: usize) -> &[T] {
        let l = &self.chains.post[k];
        let n = 4 * l.z * self.seqs;
        &l.head[t * n..(t + 1) * n]
    }

    /// Output `d` of the prior chain's layer `k` after step `t`; `None` for same-path models.
    pub fn prior_d(&self, k: usize, t: usize) -> Option<&[T]> {
        self.chains.prior.get(k).map(|l| {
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
        assert_eq!(
            net.config().prior,
            self.chains.prior_mode,
            "workspace of another prior mode"
        );
        let (bsz, steps) = (self.seqs, self.steps);
        let p = net.params();
        self.prod.refresh_forward(net);
        self.chains.forward(net, &self.prod, a, &mut self.kl_sums);
        // Eq. 10 for all steps at once, transposed: logits^T = D^T W_dx^T (+ b_x).
        let tb = steps * bsz;
        let n_out = self.n_out;
        let d0 = self.chains.post[0].d;
        T::gemm(
            &mut self.logits_t,
            tb,
            n_out,
            &self.chains.post[0].d_out[d0 * bsz..],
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
        let nl = self.chains.post.len();
        let d0 = self.chains.post[0].d;
        let z_total = net.config().z_total() as f64;
        let mut ws = [0.0f64; MAX_LAYERS];
        assert!(nl <= MAX_LAYERS, "at most {MAX_LAYERS} layers");
        for (k, l) in net.config().layers.iter().enumerate() {
            ws[k] = w.map_or(l.w, |w| w[k]) / z_total;
        }
        let ws = &ws[..nl];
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
                &self.chains.post[0].d_out[d0 * bsz..],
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
        self.prod.refresh_backward(net);
        self.chains.backward(net, &self.prod, &self.dd0, ws, a_grad);
        if mode == GradMode::All {
            let nrl = self.chains.gradient == GradientMode::Nrl;
            for (k, l) in self.chains.post.iter().enumerate() {
                weight_grads(l, net, k, tb, false, false, grad);
            }
            for (k, l) in self.chains.prior.iter().enumerate() {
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

/// The weight and bias gradients of one layer of one chain from its `dpre` and `dhead`
/// (overwriting `grad`, or adding to it with `accumulate`); `heads_only` skips `W_in` and
/// `b_h` (a chain that is not back-propagated).
#[allow(clippy::too_many_arguments)]
fn weight_grads<T: Real>(
    l: &Layer<T>,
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
