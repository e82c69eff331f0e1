//! The backward layer loop of one chain (BPTT of Eqs. 2-6).

#![allow(clippy::needless_range_loop)] // index loops mirror the equations

use super::products::Backward;
use super::Layer;
use crate::cell;
use crate::config::GradientMode;
use crate::network::Network;
use pvrnn_core::Real;

/// What feeds a chain's head gradients in [`run`].
pub(crate) enum HeadGrad<'a, T> {
    /// The posterior chain: the KL with meta-priors `ws_k = w_k / Z` and the reparameterised
    /// z; `push_prior` sends the prior heads' gradient into this chain's `d_{t-1}`.
    Posterior { ws: &'a [f64], push_prior: bool },
    /// The free-running prior chain: the KL's gradient w.r.t. the prior heads (computed by the
    /// posterior chain, in its `dhead`) plus the reparameterised prior z.
    Prior { posterior: &'a [Layer<T>] },
}

/// BPTT through one chain (Eqs. 2-6 backwards), leaving `dpre` and `dhead` of every step for
/// the weight gradients. `dd0` is the output's gradient into the Low layer (posterior chain).
/// [`GradientMode::Nrl`] routes the inter-layer gradient as NRL does: into `d^{k-1}` through
/// layer `k-1`'s own top-down matrix and into `d^{k+1}` through layer `k+1`'s own bottom-up
/// matrix, instead of the transposes of the matrices that read them.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn run<T: Real, P: Backward<T>>(
    layers: &mut [Layer<T>],
    net: &Network<T>,
    prod: &P,
    dd0: Option<&[T]>,
    head_grad: HeadGrad<'_, T>,
    gradient: GradientMode,
    bsz: usize,
    steps: usize,
) {
    let bsz = P::SEQS.unwrap_or(bsz);
    let nl = layers.len();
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
            prod.input_t(k, &mut l.dx, dpre, bsz);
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
                    let (n_cur, n_up) = (cur.d * bsz, up.d * bsz);
                    let dpre_up = &up.dpre[t * n_up..(t + 1) * n_up];
                    prod.nrl_down(net, k, &mut cur.dd_prev, &mut cur.tmp, dpre_up, bsz);
                    let dpre_cur = &cur.dpre[t * n_cur..(t + 1) * n_cur];
                    prod.nrl_up(net, k, &mut up.dd_prev, &mut up.tmp, dpre_cur, bsz);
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
            prod.head_t_add(k, &mut l.dd_prev, &mut l.tmp, dh_t, bsz);
            std::mem::swap(&mut l.dd, &mut l.dd_prev);
        }
    }
}
