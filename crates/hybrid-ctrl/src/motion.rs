//! Velocity and acceleration of the measured motion, for the caller's inverse-dynamics
//! prediction tau_act(theta_hat, v, a) (spec 5.1: "the inverse-dynamics prediction of the
//! current motion").

use crate::{N_JOINTS, THETA_SANE};

/// Backward differences of theta_hat, each low-passed (first order):
/// v_k = LPF((q_k - q_{k-1}) / dt), a_k = LPF((v_k - v_{k-1}) / dt).
///
/// A fallback for callers that have angles only. At the controller rate it lags the servo's
/// sharp accelerations and can fake an external torque above threshold; with the 1 kHz plant
/// prefer the driver's velocity per servo tick and a [`TorqueAverager`] (docs/hybrid-ctrl.md).
///
/// Preallocated and allocation-free. A non-finite sample leaves that joint's state unchanged.
#[derive(Debug, Clone)]
pub struct MotionEstimator {
    dt: f64,
    alpha: f64,
    q_prev: [f64; N_JOINTS],
    v: [f64; N_JOINTS],
    a: [f64; N_JOINTS],
    n: [u8; N_JOINTS],
}

impl MotionEstimator {
    /// Estimator for samples every `dt` seconds, with low-pass cut-off `cutoff_hz` on v and a.
    /// Returns `None` unless 0 < cutoff_hz < 1 / (2 dt) and both are finite.
    pub fn new(dt: f64, cutoff_hz: f64) -> Option<Self> {
        let ok = dt.is_finite() && dt > 0.0 && cutoff_hz.is_finite() && cutoff_hz > 0.0;
        if !ok || cutoff_hz >= 0.5 / dt {
            return None;
        }
        Some(Self {
            dt,
            alpha: 1.0 - (-2.0 * std::f64::consts::PI * cutoff_hz * dt).exp(),
            q_prev: [0.0; N_JOINTS],
            v: [0.0; N_JOINTS],
            a: [0.0; N_JOINTS],
            n: [0; N_JOINTS],
        })
    }

    /// Forget the history (velocity and acceleration restart at zero).
    pub fn reset(&mut self) {
        self.n = [0; N_JOINTS];
        self.v = [0.0; N_JOINTS];
        self.a = [0.0; N_JOINTS];
    }

    /// Feed one sample of theta_hat; returns the estimates (v, a).
    pub fn update(&mut self, theta_hat: &[f64; N_JOINTS]) -> (&[f64; N_JOINTS], &[f64; N_JOINTS]) {
        for (j, &q) in theta_hat.iter().enumerate() {
            if !(q.is_finite() && q.abs() <= THETA_SANE) {
                continue;
            }
            if self.n[j] > 0 {
                let v_raw = (q - self.q_prev[j]) / self.dt;
                let v_old = self.v[j];
                self.v[j] += self.alpha * (v_raw - v_old);
                if self.n[j] > 1 {
                    let a_raw = (self.v[j] - v_old) / self.dt;
                    self.a[j] += self.alpha * (a_raw - self.a[j]);
                }
            }
            self.n[j] = self.n[j].saturating_add(1).min(2);
            self.q_prev[j] = q;
        }
        (&self.v, &self.a)
    }

    /// Latest velocity estimate, rad/s.
    pub fn velocity(&self) -> &[f64; N_JOINTS] {
        &self.v
    }

    /// Latest acceleration estimate, rad/s^2.
    pub fn acceleration(&self) -> &[f64; N_JOINTS] {
        &self.a
    }
}

/// Mean of tau_hat and tau_act over one controller period, sampled at the servo rate.
///
/// The driver reads the torque sensors at 1 kHz; averaging the samples of a period (each with
/// its own tau_act from the motion of that servo tick) before the controller tick matches the
/// sensed torque and the dynamics prediction in time, where a single sample at the tick would
/// compare an instantaneous torque with a period-averaged acceleration. Allocation-free.
#[derive(Debug, Clone, Default)]
pub struct TorqueAverager {
    sum_hat: [f64; N_JOINTS],
    sum_act: [f64; N_JOINTS],
    n: u32,
}

impl TorqueAverager {
    /// An empty averager.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add one servo-tick sample of tau_hat and tau_act (16 values each; extra values are
    /// ignored, missing ones count as 0).
    pub fn add(&mut self, tau_hat: &[f64], tau_act: &[f64]) {
        for (s, &x) in self.sum_hat.iter_mut().zip(tau_hat) {
            *s += x;
        }
        for (s, &x) in self.sum_act.iter_mut().zip(tau_act) {
            *s += x;
        }
        self.n += 1;
    }

    /// Samples added since the last [`TorqueAverager::take_into`].
    pub fn len(&self) -> u32 {
        self.n
    }

    /// True when no sample was added since the last [`TorqueAverager::take_into`].
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Write the means into `tau_hat` and `tau_act` and start a new period. With no sample the
    /// outputs are left unchanged and `false` is returned.
    pub fn take_into(
        &mut self,
        tau_hat: &mut [f64; N_JOINTS],
        tau_act: &mut [f64; N_JOINTS],
    ) -> bool {
        if self.n == 0 {
            return false;
        }
        let inv = 1.0 / f64::from(self.n);
        for j in 0..N_JOINTS {
            tau_hat[j] = self.sum_hat[j] * inv;
            tau_act[j] = self.sum_act[j] * inv;
        }
        *self = Self::default();
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn averager_means_and_restarts() {
        let mut avg = TorqueAverager::new();
        let (mut h, mut a) = ([9.0; N_JOINTS], [9.0; N_JOINTS]);
        assert!(!avg.take_into(&mut h, &mut a));
        assert_eq!(h[0], 9.0);
        avg.add(&[1.0; N_JOINTS], &[2.0; N_JOINTS]);
        avg.add(&[3.0; N_JOINTS], &[f64::NAN; N_JOINTS]);
        assert_eq!(avg.len(), 2);
        assert!(avg.take_into(&mut h, &mut a));
        assert_eq!(h[15], 2.0);
        assert!(
            a[3].is_nan(),
            "a NaN sample reaches the controller, which faults the joint"
        );
        assert!(avg.is_empty());
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(MotionEstimator::new(0.0, 5.0).is_none());
        assert!(MotionEstimator::new(0.01, 50.0).is_none());
        assert!(MotionEstimator::new(0.01, f64::NAN).is_none());
        assert!(MotionEstimator::new(0.01, 10.0).is_some());
    }

    #[test]
    fn sine_velocity_and_acceleration_are_recovered() {
        let dt = 0.001;
        let w = 2.0 * std::f64::consts::PI * 0.5;
        let mut m = MotionEstimator::new(dt, 40.0).unwrap();
        let mut q = [0.0; N_JOINTS];
        let (mut ev, mut ea) = (0.0f64, 0.0f64);
        for k in 0..4000 {
            let t = k as f64 * dt;
            q[9] = 0.5 * (w * t).sin();
            q[3] = f64::NAN;
            let (v, a) = m.update(&q);
            if t > 1.0 {
                ev = ev.max((v[9] - 0.5 * w * (w * t).cos()).abs());
                ea = ea.max((a[9] + 0.5 * w * w * (w * t).sin()).abs());
                assert_eq!(v[3], 0.0);
            }
        }
        // Filter lag: |error| ~ amplitude * w / w_c of the 40 Hz low-pass.
        assert!(ev < 0.03 * 0.5 * w, "velocity error {ev}");
        assert!(ea < 0.05 * 0.5 * w * w, "acceleration error {ea}");
    }
}
