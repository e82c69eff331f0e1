//! The one layer loop of the crate: the buffers of a *chain* (one recurrent rollout of all
//! layers over `T` steps and `B` sequences), its forward pass ([`forward`], Eqs. 2-6) and its
//! BPTT ([`backward`]), generic over the product strategy ([`products`]). Training
//! ([`crate::Workspace`]), the regression window and generation all run these loops.
//!
//! A model has the posterior chain (z from the posterior, Eqs. 5-6, read out to the joints)
//! and, for [`PriorMode::FreeRunning`], a second prior chain from the same start state with z
//! drawn from the prior (Eqs. 3-4), whose distributions the KL compares with the posterior's
//! ([`Chains`]). Matrices are column-major; the column of sequence `b` at step `t` is `t*B + b`.

mod backward;
pub(crate) mod forward;
pub(crate) mod products;

use crate::config::{GradientMode, PriorMode};
use crate::network::{AVars, Network};
use products::{Backward, Forward};
use pvrnn_core::rng::{fill_normal, SeededRng};
use pvrnn_core::Real;

pub(crate) use backward::HeadGrad;
pub(crate) use forward::ZFrom;

/// Buffers of one layer of one chain.
#[derive(Clone, Debug)]
pub(crate) struct Layer<T> {
    pub(crate) d: usize,
    pub(crate) z: usize,
    pub(crate) in_dim: usize,
    /// The row stride of `dx`: `in_dim` padded as the product strategy needs.
    pub(crate) in_p: usize,
    /// Internal state `h`, `d x (T+1)B`; block 0 is the initial state.
    pub(crate) h: Vec<T>,
    /// Layer output `d = tanh(h)` (Eq. 2), `d x (T+1)B`.
    pub(crate) d_out: Vec<T>,
    /// Layer input `[d_{t-1}; z_t; d_{t-1}^{k-1}; d_{t-1}^{k+1}]`, `in x TB`.
    pub(crate) x_in: Vec<T>,
    /// `[mu_p; log sigma_p; mu_q; log sigma_q]` after activation, `4z x TB` (Eqs. 4 and 6).
    pub(crate) head: Vec<T>,
    /// Noise `eps`, `z x TB`.
    pub(crate) eps: Vec<T>,
    /// `[sigma of the sampled head; 1/sigma_p^2]`, `2z x TB`, kept for the backward pass.
    pub(crate) sigma_cache: Vec<T>,
    /// Scratch of the products, `max(4z, d) x B` padded.
    pub(crate) tmp: Vec<T>,
    /// dL/d(pre-activation of h) times `1/tau`, `d x TB` (empty without a backward pass).
    pub(crate) dpre: Vec<T>,
    /// dL/d(head pre-activations), `4z x TB`.
    pub(crate) dhead: Vec<T>,
    /// dL/dd at the current step, `d x B`.
    pub(crate) dd: Vec<T>,
    /// dL/dd at the previous step, `d x B`.
    pub(crate) dd_prev: Vec<T>,
    /// dL/dh carried back through the leak, `d x B`.
    pub(crate) dh: Vec<T>,
    /// dL/dx_in at the current step, `in_p x B` (rows past `in` are zero).
    pub(crate) dx: Vec<T>,
    /// The posterior heads' rows of `dhead` at one step with the prior rows zeroed, `4z x B`
    /// (the exact free-running gradient keeps the prior's gradient out of this chain).
    pub(crate) dhead_q: Vec<T>,
}

impl<T: Real> Layer<T> {
    /// Buffers for `steps` steps of `seqs` sequences, padded for the strategy `P`; the backward
    /// buffers only if `backward`.
    fn new<P: Forward<T>>(
        d: usize,
        z: usize,
        in_dim: usize,
        steps: usize,
        seqs: usize,
        backward: bool,
    ) -> Self {
        let tb = steps * seqs;
        let o = T::zero();
        let bw = |n: usize| vec![o; if backward { n } else { 0 }];
        let tmp_rows = P::head_rows(4 * z).max(P::input_rows(d)).max(P::pad(d));
        Self {
            d,
            z,
            in_dim,
            in_p: P::pad(in_dim),
            h: vec![o; d * (steps + 1) * seqs],
            d_out: vec![o; d * (steps + 1) * seqs],
            x_in: vec![o; in_dim * tb],
            head: vec![o; 4 * z * tb],
            eps: vec![o; z * tb],
            sigma_cache: vec![o; 2 * z * tb],
            tmp: vec![o; tmp_rows * seqs],
            dpre: bw(d * tb),
            dhead: bw(4 * z * tb),
            dd: bw(d * seqs),
            dd_prev: bw(d * seqs),
            dh: bw(d * seqs),
            dx: bw(P::pad(in_dim) * seqs),
            dhead_q: bw(4 * z * seqs),
        }
    }

    /// Sets the initial state `h_0` (`d x B`) and `d_0 = tanh(h_0)`.
    pub(crate) fn set_initial_state(&mut self, h0: &[T]) {
        let n = h0.len();
        self.h[..n].copy_from_slice(h0);
        for (d, &h) in self.d_out[..n].iter_mut().zip(h0) {
            *d = h.tanh();
        }
    }
}

/// One chain's layers for `net`, padded for the strategy `P`.
pub(crate) fn chain<T: Real, P: Forward<T>>(
    net: &Network<T>,
    steps: usize,
    seqs: usize,
    backward: bool,
) -> Vec<Layer<T>> {
    assert!(
        P::SEQS.is_none_or(|n| n == seqs),
        "the product strategy runs {:?} sequences, not {seqs}",
        P::SEQS
    );
    let cfg = net.config();
    cfg.layers
        .iter()
        .enumerate()
        .map(|(k, l)| Layer::new::<P>(l.d, l.z, cfg.in_dim(k), steps, seqs, backward))
        .collect()
}

/// The chains of one model variant over `steps` steps of `seqs` sequences: the posterior
/// chain, and the free-running prior chain for [`PriorMode::FreeRunning`].
#[derive(Clone, Debug)]
pub(crate) struct Chains<T> {
    pub(crate) steps: usize,
    pub(crate) seqs: usize,
    pub(crate) prior_mode: PriorMode,
    pub(crate) gradient: GradientMode,
    /// The posterior chain.
    pub(crate) post: Vec<Layer<T>>,
    /// The free-running prior chain (empty for [`PriorMode::SamePath`]).
    pub(crate) prior: Vec<Layer<T>>,
}

impl<T: Real> Chains<T> {
    /// The chains of the variant `(prior_mode, gradient)` of `net`, padded for `P`.
    pub(crate) fn new<P: Forward<T>>(
        net: &Network<T>,
        (prior_mode, gradient): (PriorMode, GradientMode),
        seqs: usize,
        steps: usize,
    ) -> Self {
        let prior = match prior_mode {
            PriorMode::SamePath => Vec::new(),
            PriorMode::FreeRunning => chain::<T, P>(net, steps, seqs, true),
        };
        Self {
            steps,
            seqs,
            prior_mode,
            gradient,
            post: chain::<T, P>(net, steps, seqs, true),
            prior,
        }
    }

    /// Draws fresh noise `eps ~ N(0, I)` for every layer, step and sequence: the posterior
    /// chain's first, then the prior chain's.
    pub(crate) fn sample_noise(&mut self, rng: &mut SeededRng) {
        for l in self.post.iter_mut().chain(self.prior.iter_mut()) {
            fill_normal(rng, &mut l.eps);
        }
    }

    /// Sets the initial state of layer `k` (`d x B`) in both chains.
    pub(crate) fn set_initial_state(&mut self, k: usize, h0: &[T]) {
        self.post[k].set_initial_state(h0);
        if let Some(l) = self.prior.get_mut(k) {
            l.set_initial_state(h0);
        }
    }

    /// Internal state `h` of layer `k` after step `t` (0 = initial), `d x B`.
    pub(crate) fn h(&self, k: usize, t: usize) -> &[T] {
        let l = &self.post[k];
        let n = l.d * self.seqs;
        &l.h[t * n..(t + 1) * n]
    }

    /// Output `d` of layer `k` after step `t` (0 = initial), `d x B`.
    pub(crate) fn d(&self, k: usize, t: usize) -> &[T] {
        let l = &self.post[k];
        let n = l.d * self.seqs;
        &l.d_out[t * n..(t + 1) * n]
    }

    /// Eqs. 2-6 of every chain with the stored noise and a-variables `a`: the prior chain
    /// first, then the posterior chain, whose KL of Eq. 9 is summed per layer into `kl_sums`.
    #[inline(always)]
    pub(crate) fn forward<P: Forward<T>>(
        &mut self,
        net: &Network<T>,
        prod: &P,
        a: &AVars<T>,
        kl_sums: &mut [f64],
    ) {
        assert_eq!(a.layout.steps, self.steps, "a-variables steps");
        assert_eq!(a.layout.seqs, self.seqs, "a-variables sequences");
        let (bsz, steps) = (self.seqs, self.steps);
        if self.prior_mode == PriorMode::FreeRunning {
            forward::run(
                &mut self.prior,
                net,
                prod,
                ZFrom::Prior,
                bsz,
                steps,
                kl_sums,
            );
        }
        let prior_chain = match self.prior_mode {
            PriorMode::SamePath => None,
            PriorMode::FreeRunning => Some(self.prior.as_slice()),
        };
        let z_from = ZFrom::Posterior {
            a,
            at: (0, 0),
            prior_chain,
        };
        forward::run(&mut self.post, net, prod, z_from, bsz, steps, kl_sums);
    }

    /// BPTT of every chain (Eq. 7's gradient, or NRL's computation for
    /// [`GradientMode::Nrl`]) from `dd0`, the output's gradient into the Low layer
    /// (`d_0 x TB`), with the meta-priors `ws_k = w_k / Z`: leaves `dpre` and `dhead` of every
    /// step for the weight gradients and writes the a-variable gradient into `a_grad`.
    #[inline(always)]
    pub(crate) fn backward<P: Backward<T>>(
        &mut self,
        net: &Network<T>,
        prod: &P,
        dd0: &[T],
        ws: &[f64],
        a_grad: &mut [T],
    ) {
        let (bsz, steps) = (P::SEQS.unwrap_or(self.seqs), self.steps);
        let tb = steps * bsz;
        let free = self.prior_mode == PriorMode::FreeRunning;
        let nrl = self.gradient == GradientMode::Nrl;
        // Exact free-running: the prior heads act on the prior chain, so their gradient goes
        // there. NRL pushes it into the posterior chain as if the prior read d^q_{t-1}.
        let push_prior = !free || nrl;
        let head_grad = HeadGrad::Posterior { ws, push_prior };
        let post = &mut self.post;
        backward::run(
            post,
            net,
            prod,
            Some(dd0),
            head_grad,
            self.gradient,
            bsz,
            steps,
        );
        // a-variable gradients: dL/da_mu = dL/d(mu_q pre), dL/da_sigma = dL/d(ls_q).
        let mut aoff = 0;
        for l in &self.post {
            let z = l.z;
            for col in 0..tb {
                let dhd = &l.dhead[col * 4 * z..(col + 1) * 4 * z];
                let o = aoff + col * 2 * z;
                a_grad[o..o + 2 * z].copy_from_slice(&dhd[2 * z..4 * z]);
            }
            aoff += 2 * z * tb;
        }
        if !free {
            return;
        }
        if nrl {
            // NRL does not back-propagate the prior chain: its heads' gradient is the KL's
            // alone, taken at the prior chain's states.
            for (pl, ql) in self.prior.iter_mut().zip(&self.post) {
                let z2 = 2 * pl.z;
                let z4 = 2 * z2;
                for col in 0..tb {
                    let (dst, src) = (&mut pl.dhead[col * z4..], &ql.dhead[col * z4..]);
                    dst[..z2].copy_from_slice(&src[..z2]);
                    dst[z2..z4].iter_mut().for_each(|v| *v = T::zero());
                }
            }
        } else {
            let head_grad = HeadGrad::Prior {
                posterior: &self.post,
            };
            let prior = &mut self.prior;
            backward::run(
                prior,
                net,
                prod,
                None,
                head_grad,
                GradientMode::Exact,
                bsz,
                steps,
            );
        }
        // The prior heads' parameters get their gradient from the prior chain only.
        for l in &mut self.post {
            let z4 = 4 * l.z;
            for col in 0..tb {
                l.dhead[col * z4..col * z4 + 2 * l.z]
                    .iter_mut()
                    .for_each(|v| *v = T::zero());
            }
        }
    }
}
