//! Velocity and acceleration of the measured motion, for the caller's inverse-dynamics
//! prediction tau_act(theta_hat, v, a) (spec 5.1: "the inverse-dynamics prediction of the
//! current motion").

use crate::THETA_SANE;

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
    q_prev: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    n: Vec<u8>,
}

impl MotionEstimator {
    /// Estimator of `n_joints` joints for samples every `dt` seconds, with low-pass cut-off
    /// `cutoff_hz` on v and a. Returns `None` unless 0 < cutoff_hz < 1 / (2 dt) and both are
    /// finite.
    pub fn new(n_joints: usize, dt: f64, cutoff_hz: f64) -> Option<Self> {
        let ok = dt.is_finite() && dt > 0.0 && cutoff_hz.is_finite() && cutoff_hz > 0.0;
        if !ok || cutoff_hz >= 0.5 / dt {
            return None;
        }
        Some(Self {
            dt,
            alpha: 1.0 - (-2.0 * std::f64::consts::PI * cutoff_hz * dt).exp(),
            q_prev: vec![0.0; n_joints],
            v: vec![0.0; n_joints],
            a: vec![0.0; n_joints],
            n: vec![0; n_joints],
        })
    }

    /// Forget the history (velocity and acceleration restart at zero).
    pub fn reset(&mut self) {
        self.n.fill(0);
        self.v.fill(0.0);
        self.a.fill(0.0);
    }

    /// Feed one sample of theta_hat; returns the estimates (v, a). Values past the joint
    /// count are ignored.
    pub fn update(&mut self, theta_hat: &[f64]) -> (&[f64], &[f64]) {
        for (j, &q) in theta_hat.iter().take(self.v.len()).enumerate() {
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
    pub fn velocity(&self) -> &[f64] {
        &self.v
    }

    /// Latest acceleration estimate, rad/s^2.
    pub fn acceleration(&self) -> &[f64] {
        &self.a
    }
}

/// Mean of tau_hat and tau_act over one controller period, sampled at the servo rate.
///
/// The driver reads the torque sensors at 1 kHz; averaging the samples of a period (each with
/// its own tau_act from the motion of that servo tick) before the controller tick matches the
/// sensed torque and the dynamics prediction in time, where a single sample at the tick would
/// compare an instantaneous torque with a period-averaged acceleration. Allocation-free.
#[derive(Debug, Clone)]
pub struct TorqueAverager {
    sum_hat: Vec<f64>,
    sum_act: Vec<f64>,
    n: u32,
}

impl TorqueAverager {
    /// An empty averager of `n_joints` joints.
    pub fn new(n_joints: usize) -> Self {
        Self {
            sum_hat: vec![0.0; n_joints],
            sum_act: vec![0.0; n_joints],
            n: 0,
        }
    }

    /// Add one servo-tick sample of tau_hat and tau_act (one value per joint each; extra
    /// values are ignored, missing ones count as 0).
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

    /// Write the means into `tau_hat` and `tau_act` (as many joints as the shortest of them and
    /// the averager has) and start a new period. With no sample the outputs are left unchanged
    /// and `false` is returned.
    pub fn take_into(&mut self, tau_hat: &mut [f64], tau_act: &mut [f64]) -> bool {
        if self.n == 0 {
            return false;
        }
        let inv = 1.0 / f64::from(self.n);
        for (t, s) in tau_hat.iter_mut().zip(&self.sum_hat) {
            *t = s * inv;
        }
        for (t, s) in tau_act.iter_mut().zip(&self.sum_act) {
            *t = s * inv;
        }
        self.sum_hat.fill(0.0);
        self.sum_act.fill(0.0);
        self.n = 0;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn averager_means_and_restarts() {
        const N: usize = 7;
        let mut avg = TorqueAverager::new(N);
        let (mut h, mut a) = ([9.0; N], [9.0; N]);
        assert!(!avg.take_into(&mut h, &mut a));
        assert_eq!(h[0], 9.0);
        avg.add(&[1.0; N], &[2.0; N]);
        avg.add(&[3.0; N], &[f64::NAN; N]);
        assert_eq!(avg.len(), 2);
        assert!(avg.take_into(&mut h, &mut a));
        assert_eq!(h[N - 1], 2.0);
        assert!(
            a[3].is_nan(),
            "a NaN sample reaches the controller, which faults the joint"
        );
        assert!(avg.is_empty());
        avg.add(&[5.0; N], &[1.0; N]);
        assert!(avg.take_into(&mut h, &mut a));
        assert_eq!(
            (h[0], a[3]),
            (5.0, 1.0),
            "a new period starts from zero sums"
        );
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(MotionEstimator::new(4, 0.0, 5.0).is_none());
        assert!(MotionEstimator::new(4, 0.01, 50.0).is_none());
        assert!(MotionEstimator::new(4, 0.01, f64::NAN).is_none());
        assert!(MotionEstimator::new(4, 0.01, 10.0).is_some());
    }

    #[test]
    fn sine_velocity_and_acceleration_are_recovered() {
        let dt = 0.001;
        let w = 2.0 * std::f64::consts::PI * 0.5;
        let mut m = MotionEstimator::new(10, dt, 40.0).unwrap();
        let mut q = [0.0; 10];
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
