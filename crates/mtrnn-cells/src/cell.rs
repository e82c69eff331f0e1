//! One PV-RNN cell: the per-step kernels of one layer at one column (one sequence at one
//! step), forward (Eqs. 2-6 and 9 of the paper) and backward. Training ([`Workspace`]),
//! generation ([`Generator`]) and error regression (the regressor's window pass) all call
//! these kernels; they differ only in their schedule (a batch of columns per product in
//! training, one column with transposed frozen weights in the window, one step in
//! generation) and in where the products `W_head d_{t-1}` and `W_in x_t` are computed.
//!
//! Head layout: `[mu_p; ls_p; mu_q; ls_q]` (`ls` = log sigma), `4z` rows. The cache holds
//! `[sigma of the sampled head; 1/sigma_p^2]`, `2z` rows, for the backward pass.
//!
//! [`Workspace`]: crate::Workspace
//! [`Generator`]: crate::Generator

use pvrnn_core::gaussian::{kl_cached, kl_cached_grad};
use pvrnn_core::Real;

/// Eqs. 4-6, 3 and 9 along the posterior of one layer at one column: the prior heads from
/// the products `pre = W_head d_{t-1}` and biases `b_head` (or taken from `prior`, the
/// free-running prior chain's activated heads), the posterior heads with the a-variables
/// `a = [a_mu; a_sigma]`, `z = mu_q + sigma_q eps` into `z_out`, and the unweighted KL of
/// Eq. 9 summed over the layer's units (returned).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn posterior_forward<T: Real>(
    pre: &[T],
    b_head: &[T],
    a: &[T],
    prior: Option<&[T]>,
    eps: &[T],
    head: &mut [T],
    cache: &mut [T],
    z_out: &mut [T],
) -> T {
    let z = eps.len();
    let mut kl = T::zero();
    for r in 0..z {
        let (mu_p, ls_p) = match prior {
            None => ((pre[r] + b_head[r]).tanh_fast(), pre[z + r] + b_head[z + r]),
            Some(ph) => (ph[r], ph[z + r]),
        };
        let mu_q = (pre[2 * z + r] + b_head[2 * z + r] + a[r]).tanh_fast();
        let ls_q = pre[3 * z + r] + b_head[3 * z + r] + a[z + r];
        head[r] = mu_p;
        head[z + r] = ls_p;
        head[2 * z + r] = mu_q;
        head[3 * z + r] = ls_q;
        let sigma_q = ls_q.exp_fast();
        let inv_var_p = (-(ls_p + ls_p)).exp_fast();
        cache[r] = sigma_q;
        cache[z + r] = inv_var_p;
        z_out[r] = mu_q + sigma_q * eps[r];
        kl += kl_cached(mu_q, ls_q, sigma_q, mu_p, ls_p, inv_var_p);
    }
    kl
}

/// Eqs. 4 and 3 along the prior of one layer at one column: the prior heads from
/// `pre = W_head d_{t-1}` and `b_head`, `z = mu_p + sigma_p eps` into `z_out`; the posterior
/// rows of `head` and the `1/sigma_p^2` rows of `cache` are zero.
#[inline(always)]
pub(crate) fn prior_forward<T: Real>(
    pre: &[T],
    b_head: &[T],
    eps: &[T],
    head: &mut [T],
    cache: &mut [T],
    z_out: &mut [T],
) {
    let z = eps.len();
    for r in 0..z {
        let mu_p = (pre[r] + b_head[r]).tanh_fast();
        let ls_p = pre[z + r] + b_head[z + r];
        head[r] = mu_p;
        head[z + r] = ls_p;
        head[2 * z + r] = T::zero();
        head[3 * z + r] = T::zero();
        let sigma_p = ls_p.exp_fast();
        cache[r] = sigma_p;
        cache[z + r] = T::zero();
        z_out[r] = mu_p + sigma_p * eps[r];
    }
}

/// The layer input of Eq. 2 at one column, `x = [d_{t-1}; z_t; d_{t-1}^{k-1}; d_{t-1}^{k+1}]`
/// (bottom-up from the layer below, top-down from the layer above where they exist). The
/// `z_t` rows (`z` of them) are written by [`posterior_forward`] or [`prior_forward`].
#[inline(always)]
pub(crate) fn gather_input<T: Real>(
    x_in: &mut [T],
    z: usize,
    d_prev: &[T],
    below: Option<&[T]>,
    above: Option<&[T]>,
) {
    let d = d_prev.len();
    x_in[..d].copy_from_slice(d_prev);
    let mut off = d + z;
    if let Some(lo) = below {
        x_in[off..off + lo.len()].copy_from_slice(lo);
        off += lo.len();
    }
    if let Some(up) = above {
        x_in[off..off + up.len()].copy_from_slice(up);
    }
}

/// Eq. 2 at one column: the leaky integration `h_t = (1 - 1/tau) h_{t-1} + (1/tau)(W x_t + b)`
/// from the products `pre = W x_t`, then `d_t = tanh(h_t)`.
#[inline(always)]
pub(crate) fn leaky_forward<T: Real>(
    inv_tau: T,
    h_prev: &[T],
    pre: &[T],
    b_h: &[T],
    h: &mut [T],
    d: &mut [T],
) {
    let keep = T::one() - inv_tau;
    let n = h.len();
    let inputs = pre[..n].iter().zip(&b_h[..n]);
    for (((h, d), &hp), (&x, &b)) in h.iter_mut().zip(&mut d[..n]).zip(&h_prev[..n]).zip(inputs) {
        let v = keep * hp + inv_tau * (x + b);
        *h = v;
        *d = v.tanh_fast();
    }
}

/// Eq. 2 backwards over any number of units: from `dL/dd_t` (`dd`) and `d_t`, the gradient
/// w.r.t. `h_t` carried through the leak (`dh`, which holds `dL/dh_{t+1}` on entry) and
/// `dpre = dL/dh_t / tau`, the gradient w.r.t. the products `W x_t + b`.
#[inline(always)]
pub(crate) fn leaky_backward<T: Real>(inv_tau: T, dd: &[T], d: &[T], dh: &mut [T], dpre: &mut [T]) {
    let keep = T::one() - inv_tau;
    let n = dh.len();
    for ((dh, dp), (&g, &dv)) in dh
        .iter_mut()
        .zip(&mut dpre[..n])
        .zip(dd[..n].iter().zip(&d[..n]))
    {
        let v = g * (T::one() - dv * dv) + keep * *dh;
        *dh = v;
        *dp = v * inv_tau;
    }
}

/// Eqs. 3-6 and 9 backwards along the posterior of one layer at one column: the gradients
/// w.r.t. the head pre-activations (`dhead`, same layout as the head) from `dz = dL/dz_t`
/// and the KL weighted by `ws = w / Z`. The posterior rows are also the a-variables'
/// gradient (`dL/da_mu`, `dL/da_sigma`).
#[inline(always)]
pub(crate) fn posterior_backward<T: Real>(
    ws: T,
    head: &[T],
    cache: &[T],
    eps: &[T],
    dz: &[T],
    dhead: &mut [T],
) {
    let z = eps.len();
    let one = T::one();
    for r in 0..z {
        let (mu_p, mu_q) = (head[r], head[2 * z + r]);
        let g = kl_cached_grad(mu_q, cache[r], mu_p, cache[z + r]);
        let dls_q = dz[r] * cache[r] * eps[r] + ws * g.ls_q;
        dhead[r] = ws * g.mu_p * (one - mu_p * mu_p);
        dhead[z + r] = ws * g.ls_p;
        dhead[2 * z + r] = (dz[r] + ws * g.mu_q) * (one - mu_q * mu_q);
        dhead[3 * z + r] = dls_q;
    }
}

/// Eqs. 3-4 backwards along the free-running prior chain at one column: the KL's gradient
/// w.r.t. the prior heads' pre-activations (`kl`, the posterior chain's `dhead` rows) plus the
/// reparameterised `z = mu_p + sigma_p eps` (`dz`). The posterior rows of `dhead` are zero.
#[inline(always)]
pub(crate) fn prior_backward<T: Real>(
    kl: &[T],
    head: &[T],
    cache: &[T],
    eps: &[T],
    dz: &[T],
    dhead: &mut [T],
) {
    let z = eps.len();
    let one = T::one();
    for r in 0..z {
        let mu_p = head[r];
        dhead[r] = kl[r] + dz[r] * (one - mu_p * mu_p);
        dhead[z + r] = kl[z + r] + dz[r] * cache[r] * eps[r];
        dhead[2 * z + r] = T::zero();
        dhead[3 * z + r] = T::zero();
    }
}
