//! Diagonal Gaussians: reparameterised sampling and KL(q || p) with its derivatives
//! (spec section 3). Distributions are given by mean `mu` and log standard deviation `ls`.

use crate::Real;

/// `z = mu + exp(ls) * eps` (reparameterisation trick).
#[inline(always)]
pub fn sample<T: Real>(mu: T, ls: T, eps: T) -> T {
    mu + ls.exp() * eps
}

/// KL(q || p) of one unit: `log(sigma_p/sigma_q) + ((mu_p - mu_q)^2 + sigma_q^2) / (2 sigma_p^2) - 1/2`.
/// Evaluated as `-delta + (e^{2 delta} - 1)/2 + (mu_p - mu_q)^2 / (2 sigma_p^2)` with
/// `delta = ls_q - ls_p`, which is exactly 0 when q = p and accurate when they are close.
#[inline(always)]
pub fn kl<T: Real>(mu_q: T, ls_q: T, mu_p: T, ls_p: T) -> T {
    let dm = mu_p - mu_q;
    let delta = ls_q - ls_p;
    let half = T::of(0.5);
    half * ((delta + delta).exp_m1() + dm * dm * (-(ls_p + ls_p)).exp()) - delta
}

/// Partial derivatives of [`kl`] with respect to its four arguments.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KlGrad<T> {
    /// dKL/dmu_q.
    pub mu_q: T,
    /// dKL/dls_q.
    pub ls_q: T,
    /// dKL/dmu_p.
    pub mu_p: T,
    /// dKL/dls_p.
    pub ls_p: T,
}

/// Value and gradient of [`kl`].
#[inline(always)]
pub fn kl_grad<T: Real>(mu_q: T, ls_q: T, mu_p: T, ls_p: T) -> (T, KlGrad<T>) {
    let dm = mu_p - mu_q;
    let delta = ls_q - ls_p;
    let inv_vp = (-(ls_p + ls_p)).exp();
    let rm1 = (delta + delta).exp_m1();
    let half = T::of(0.5);
    let dm2 = dm * dm * inv_vp;
    let val = half * (rm1 + dm2) - delta;
    let g = KlGrad {
        mu_q: -dm * inv_vp,
        ls_q: rm1,
        mu_p: dm * inv_vp,
        ls_p: -rm1 - dm2,
    };
    (val, g)
}

/// Eq. 9's KL(q || p) of one unit in the hot paths' form, from the exponentials the cell
/// computes anyway (`sigma_q = exp(ls_q)` to sample z, `inv_var_p = exp(-2 ls_p)` for the
/// backward pass): `((sigma_q^2 + (mu_p - mu_q)^2) inv_var_p - 1)/2 - (ls_q - ls_p)`.
/// Equal to [`kl`] up to rounding; [`kl`] is the accurate form when q is close to p.
#[inline(always)]
pub fn kl_cached<T: Real>(mu_q: T, ls_q: T, sigma_q: T, mu_p: T, ls_p: T, inv_var_p: T) -> T {
    let dm = mu_p - mu_q;
    T::of(0.5) * ((sigma_q * sigma_q + dm * dm) * inv_var_p - T::one()) - (ls_q - ls_p)
}

/// The gradient of [`kl_cached`] (the same partial derivatives as [`kl_grad`]) from the cached
/// `sigma_q` and `inv_var_p`.
#[inline(always)]
pub fn kl_cached_grad<T: Real>(mu_q: T, sigma_q: T, mu_p: T, inv_var_p: T) -> KlGrad<T> {
    let dm = (mu_p - mu_q) * inv_var_p;
    let ratio = sigma_q * sigma_q * inv_var_p;
    KlGrad {
        mu_q: -dm,
        ls_q: ratio - T::one(),
        mu_p: dm,
        ls_p: T::one() - ratio - dm * (mu_p - mu_q),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn kl_is_nonnegative_and_zero_iff_equal(
            mq in -2.0f64..2.0, lq in -3.0f64..1.0, mp in -2.0f64..2.0, lp in -3.0f64..1.0
        ) {
            prop_assert!(kl(mq, lq, mp, lp) >= -1e-12);
            prop_assert_eq!(kl(mq, lq, mq, lq), 0.0);
            if (mq - mp).abs() > 1e-3 || (lq - lp).abs() > 1e-3 {
                prop_assert!(kl(mq, lq, mp, lp) > 0.0);
            }
        }

        #[test]
        fn kl_gradient_matches_finite_differences(
            mq in -2.0f64..2.0, lq in -2.0f64..1.0, mp in -2.0f64..2.0, lp in -2.0f64..1.0
        ) {
            let (v, g) = kl_grad(mq, lq, mp, lp);
            prop_assert_eq!(v, kl(mq, lq, mp, lp));
            let h = 1e-6;
            let fd = |f: &dyn Fn(f64) -> f64| (f(h) - f(-h)) / (2.0 * h);
            let checks = [
                (g.mu_q, fd(&|e| kl(mq + e, lq, mp, lp))),
                (g.ls_q, fd(&|e| kl(mq, lq + e, mp, lp))),
                (g.mu_p, fd(&|e| kl(mq, lq, mp + e, lp))),
                (g.ls_p, fd(&|e| kl(mq, lq, mp, lp + e))),
            ];
            for (a, n) in checks {
                prop_assert!((a - n).abs() <= 1e-6 * (1.0 + a.abs()), "{} vs {}", a, n);
            }
        }
    }

    proptest! {
        #[test]
        fn kl_cached_agrees_with_kl_and_kl_grad(
            mq in -2.0f64..2.0, lq in -2.0f64..1.0, mp in -2.0f64..2.0, lp in -2.0f64..1.0
        ) {
            let (sq, ivp) = (lq.exp(), (-2.0 * lp).exp());
            let v = kl_cached(mq, lq, sq, mp, lp, ivp);
            prop_assert!((v - kl(mq, lq, mp, lp)).abs() <= 1e-12 * (1.0 + v.abs()));
            let (_, g) = kl_grad(mq, lq, mp, lp);
            let c = kl_cached_grad(mq, sq, mp, ivp);
            for (a, b) in [(g.mu_q, c.mu_q), (g.ls_q, c.ls_q), (g.mu_p, c.mu_p), (g.ls_p, c.ls_p)] {
                prop_assert!((a - b).abs() <= 1e-12 * (1.0 + a.abs()), "{} vs {}", a, b);
            }
        }
    }

    #[test]
    fn kl_matches_closed_form_example() {
        // q = N(0, 1), p = N(1, e^2): log e + (1 + 1) / (2 e^2) - 1/2.
        let e = std::f64::consts::E;
        let want = 1.0 + 2.0 / (2.0 * e * e) - 0.5;
        assert!((kl(0.0, 0.0, 1.0, 1.0) - want).abs() < 1e-14);
        assert_eq!(sample(1.0, 0.0, 2.0), 3.0);
    }
}
