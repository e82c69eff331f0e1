//! The forward layer loop of one chain (Eqs. 2-6).

#![allow(clippy::needless_range_loop)] // index loops mirror the equations

use super::products::Forward;
use super::Layer;
use crate::cell;
use crate::network::{AVars, Network};
use pvrnn_core::Real;

/// Where a chain's z comes from in [`run`].
pub(crate) enum ZFrom<'a, T> {
    /// The posterior with adaptive variables (Eqs. 5-6): sequence `b` at step `t` reads the
    /// a-variables of column `(at.0 + t) * seqs_a + at.1 + b`. The KL's prior from this chain's
    /// own `d_{t-1}` (`None`) or from the free-running prior chain's heads.
    Posterior {
        a: &'a AVars<T>,
        at: (usize, usize),
        prior_chain: Option<&'a [Layer<T>]>,
    },
    /// The prior (Eqs. 3-4): the free-running chain.
    Prior,
}

/// Eqs. 2-6 of one chain for `steps` steps of `bsz` sequences: heads from `d_{t-1}` (Eqs. 4,
/// 6), z by reparameterisation (Eqs. 3, 5), the KL of Eq. 9 (posterior chain) summed per layer
/// into `kl_sums`, then the leaky update of `h` (Eq. 2).
#[inline(always)]
pub(crate) fn run<T: Real, P: Forward<T>>(
    layers: &mut [Layer<T>],
    net: &Network<T>,
    prod: &P,
    z_from: ZFrom<'_, T>,
    bsz: usize,
    steps: usize,
    kl_sums: &mut [f64],
) {
    let bsz = P::SEQS.unwrap_or(bsz);
    // One copy of the loop per source, so that each knows at compile time which it is.
    match z_from {
        ZFrom::Posterior {
            prior_chain: Some(_),
            ..
        } => run_from::<T, P, true>(layers, net, prod, &z_from, bsz, steps, kl_sums),
        _ => run_from::<T, P, false>(layers, net, prod, &z_from, bsz, steps, kl_sums),
    }
}

/// The body of [`run`]; `PRIOR_CHAIN`: the posterior's KL reads a prior chain.
#[inline(always)]
fn run_from<T: Real, P: Forward<T>, const PRIOR_CHAIN: bool>(
    layers: &mut [Layer<T>],
    net: &Network<T>,
    prod: &P,
    z_from: &ZFrom<'_, T>,
    bsz: usize,
    steps: usize,
    kl_sums: &mut [f64],
) {
    let p = net.params();
    let nl = layers.len();
    if matches!(z_from, ZFrom::Posterior { .. }) {
        kl_sums.iter_mut().for_each(|s| *s = 0.0);
    }
    for t in 0..steps {
        for k in 0..nl {
            let ll = &net.layout().layers[k];
            let (d, z, in_dim) = {
                let l = &layers[k];
                (l.d, l.z, l.in_dim)
            };
            let (z4, hs) = (4 * z, P::head_rows(4 * z));
            let (lower, rest) = layers.split_at_mut(k);
            let (cur, upper) = rest.split_first_mut().unwrap();
            let prev = &cur.d_out[t * d * bsz..(t + 1) * d * bsz];
            // Heads: [mu_p; ls_p; mu_q; ls_q] pre-activations = W_head d_{t-1}.
            prod.head(net, k, &mut cur.tmp, prev, bsz);
            let bh = &p[ll.b_head..ll.b_head + z4];
            let mut kl_sum = T::zero();
            for b in 0..bsz {
                let col = t * bsz + b;
                let pre = &cur.tmp[b * hs..b * hs + z4];
                let hd = &mut cur.head[col * z4..(col + 1) * z4];
                let eps = &cur.eps[col * z..(col + 1) * z];
                let xin = &mut cur.x_in[col * in_dim..(col + 1) * in_dim];
                let sc = &mut cur.sigma_cache[col * 2 * z..(col + 1) * 2 * z];
                let z_out = &mut xin[d..d + z];
                match z_from {
                    ZFrom::Posterior { a, at, prior_chain } => {
                        let ac = (at.0 + t) * a.layout.seqs + at.1 + b;
                        let aoff = a.layout.offsets[k] + ac * 2 * z;
                        let av = &a.data[aoff..aoff + 2 * z];
                        let pc = match prior_chain {
                            Some(pc) if PRIOR_CHAIN => Some(&pc[k].head[col * z4..(col + 1) * z4]),
                            _ => None,
                        };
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
            if let ZFrom::Posterior { .. } = z_from {
                kl_sums[k] += kl_sum.to_f64_exact();
            }
        }
        for k in 0..nl {
            let ll = &net.layout().layers[k];
            let tau = net.config().layers[k].tau;
            let cur = &mut layers[k];
            let (d, in_dim, rs) = (cur.d, cur.in_dim, P::input_rows(cur.d));
            let x_t = &cur.x_in[t * bsz * in_dim..(t + 1) * bsz * in_dim];
            prod.input(net, k, &mut cur.tmp, x_t, bsz);
            let (bias, inv_tau) = (&p[ll.b_h..ll.b_h + d], T::of(1.0 / tau));
            let n = d * bsz;
            let (h_old, h_new) = cur.h[t * n..(t + 2) * n].split_at_mut(n);
            let d_new = &mut cur.d_out[(t + 1) * n..(t + 2) * n];
            for b in 0..bsz {
                let (ho, hn) = (&h_old[b * d..(b + 1) * d], &mut h_new[b * d..(b + 1) * d]);
                let (dn, pr) = (&mut d_new[b * d..(b + 1) * d], &cur.tmp[b * rs..]);
                cell::leaky_forward(inv_tau, ho, pr, bias, hn, dn);
            }
        }
    }
}
