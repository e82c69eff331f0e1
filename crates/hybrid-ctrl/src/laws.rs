//! The per-joint control laws of spec section 5, as pure functions of one joint's values.

use std::f64::consts::PI;

/// Symmetric clip to [-m, m] (the saturations f, s and sat_delta of spec section 5).
///
/// Never panics: a negative or NaN bound `m` acts as 0 (the most conservative saturation), an
/// infinite `m` does not clip, and a NaN `x` stays NaN.
#[inline]
pub fn clip(x: f64, m: f64) -> f64 {
    let m = if m >= 0.0 { m } else { 0.0 };
    x.clamp(-m, m)
}

/// Cosine-transition gain (spec 5.3): u = min(|e| / e_c, 1),
/// eta_a = eta_min + (eta_max - eta_min) (1 + cos(pi u)) / 2.
#[inline]
pub fn cosine_gain(e_abs: f64, eta_min: f64, eta_max: f64, e_c: f64) -> f64 {
    let u = (e_abs / e_c).min(1.0);
    eta_min + (eta_max - eta_min) * 0.5 * (1.0 + (PI * u).cos())
}

/// Eq. 12 of the paper (`activeScheme`), spec 5.3, before the safety saturation:
/// theta_act = theta_hat + eta_a(|theta_net - theta_hat|) (theta_net - theta_hat).
#[inline]
pub fn active_scheme(theta_net: f64, theta_hat: f64, eta_min: f64, eta_max: f64, e_c: f64) -> f64 {
    let e = theta_net - theta_hat;
    theta_hat + cosine_gain(e.abs(), eta_min, eta_max, e_c) * e
}

/// Eq. 13 of the paper (`extScheme`), spec 5.4: the PI law that follows the human's torque,
/// theta_ext = theta_hat + eta_p tau_ext_hat + u_int, where u_int = f(eta_i sum tau_ext_hat) is
/// the already clipped integral term.
#[inline]
pub fn ext_scheme(theta_hat: f64, tau_ext: f64, eta_p: f64, u_int: f64) -> f64 {
    theta_hat + eta_p * tau_ext + u_int
}

/// Eq. 14 of the paper (`compliantScheme`), spec 5.5: the target of a compliant joint, Eq. 13's
/// theta_ext plus a soft impedance pull toward theta_net, theta_com = theta_ext + eta_n
/// s(theta_net - theta_hat), s = clip to +-s_max. Never panics; a negative or NaN `s_max` acts
/// as 0 ([`clip`]).
#[inline]
pub fn compliant_scheme(
    theta_ext: f64,
    theta_net: f64,
    theta_hat: f64,
    eta_n: f64,
    s_max: f64,
) -> f64 {
    theta_ext + eta_n * clip(theta_net - theta_hat, s_max)
}

/// Safety (spec 5.6): theta* = theta_hat + clip(theta_scheme - theta_hat, +-delta), with the
/// scheme's target first clipped into [lo, hi] and the result clipped into [lo, hi] again.
///
/// With theta_hat inside [lo - delta, hi + delta] the correction is at most delta and the
/// target inside the limits; further outside, the limits win (the target is the nearer limit).
///
/// Never panics: with invalid limits (`lo > hi` or a NaN bound) no target is safe and the result
/// is `theta_hat` (hold the sensed posture); a negative or NaN `delta` acts as 0 ([`clip`]).
#[inline]
pub fn safe_target(theta_hat: f64, theta_scheme: f64, delta: f64, lo: f64, hi: f64) -> f64 {
    // `lo <= hi` is false for lo > hi and for a NaN bound
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return theta_hat;
    }
    let goal = theta_scheme.clamp(lo, hi);
    (theta_hat + clip(goal - theta_hat, delta)).clamp(lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_bounds_never_panic() {
        // Issue 13, item 11: these used to panic inside f64::clamp.
        assert_eq!(clip(1.0, f64::NAN), 0.0);
        assert_eq!(clip(-1.0, -2.0), 0.0);
        assert_eq!(clip(5.0, f64::INFINITY), 5.0);
        assert!(clip(f64::NAN, 1.0).is_nan());
        assert_eq!(compliant_scheme(0.5, 1.0, 0.0, 0.3, -1.0), 0.5);
        assert_eq!(compliant_scheme(0.5, 1.0, 0.0, 0.3, f64::NAN), 0.5);
        assert_eq!(safe_target(0.2, 1.0, 0.1, 1.0, -1.0), 0.2);
        assert_eq!(safe_target(0.2, 1.0, 0.1, f64::NAN, 1.0), 0.2);
        assert_eq!(safe_target(0.2, 1.0, 0.1, -1.0, f64::NAN), 0.2);
        assert_eq!(safe_target(0.2, 1.0, f64::NAN, -1.0, 1.0), 0.2);
        assert_eq!(safe_target(0.2, 1.0, -0.5, -1.0, 1.0), 0.2);
        assert_eq!(safe_target(0.2, 1.0, 0.1, -1.0, 1.0), 0.30000000000000004);
    }

    #[test]
    fn cosine_gain_ends_and_midpoint() {
        assert!((cosine_gain(0.0, 0.1, 0.5, 0.2) - 0.5).abs() < 1e-15);
        assert!((cosine_gain(0.2, 0.1, 0.5, 0.2) - 0.1).abs() < 1e-15);
        assert!((cosine_gain(7.0, 0.1, 0.5, 0.2) - 0.1).abs() < 1e-15);
        assert!((cosine_gain(0.1, 0.1, 0.5, 0.2) - 0.3).abs() < 1e-15);
    }

    #[test]
    fn active_moves_a_fraction_toward_the_reference() {
        let t = active_scheme(1.0, 0.9, 0.1, 0.5, 0.2);
        let g = cosine_gain(0.1, 0.1, 0.5, 0.2);
        assert!((t - (0.9 + g * 0.1)).abs() < 1e-15);
    }

    #[test]
    fn safe_target_saturates_and_limits() {
        assert_eq!(safe_target(0.0, 1.0, 0.02, -1.0, 1.0), 0.02);
        assert_eq!(safe_target(0.0, -1.0, 0.02, -1.0, 1.0), -0.02);
        assert_eq!(safe_target(0.0, 0.01, 0.02, -1.0, 1.0), 0.01);
        assert_eq!(safe_target(0.99, 5.0, 0.02, -1.0, 1.0), 1.0);
        assert_eq!(safe_target(1.01, 5.0, 0.02, -1.0, 1.0), 1.0);
        assert_eq!(safe_target(3.0, 5.0, 0.02, -1.0, 1.0), 1.0);
    }

    #[test]
    fn compliant_scheme_pull_is_saturated() {
        assert_eq!(compliant_scheme(0.0, 10.0, 0.0, 0.5, 0.1), 0.05);
        assert_eq!(compliant_scheme(0.0, -10.0, 0.0, 0.5, 0.1), -0.05);
    }
}
