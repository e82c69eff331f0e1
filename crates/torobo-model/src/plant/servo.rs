//! The joint servo of the driver (spec section 6): PD with gravity feed-forward and torque
//! limits, at 1 kHz. Gains are scheduled on the diagonal of the driver model's mass matrix so that
//! every joint has the same bandwidth whatever the posture (arm joint 1's inertia changes 40-fold
//! between the T-pose and a hanging arm).

use crate::data::Data;
use crate::model::Model;
use crate::{crba, gravity_torque};

/// PD servo state and gains.
#[derive(Clone, Debug)]
pub struct Servo {
    omega: f64,
    zeta: f64,
    /// Proportional gains, N m/rad.
    pub kp: Vec<f64>,
    /// Derivative gains, N m s/rad.
    pub kd: Vec<f64>,
}

impl Servo {
    /// Servo with natural frequency `bandwidth_hz` and damping ratio `zeta`.
    pub fn new(n: usize, bandwidth_hz: f64, zeta: f64) -> Servo {
        Servo {
            omega: 2.0 * std::f64::consts::PI * bandwidth_hz,
            zeta,
            kp: vec![0.0; n],
            kd: vec![0.0; n],
        }
    }

    /// Recompute gains from M(q)'s diagonal: kp = M_jj w^2, kd = 2 zeta M_jj w.
    pub fn schedule(&mut self, model: &Model, data: &mut Data, q: &[f64]) {
        let m = crba(model, data, q);
        for j in 0..self.kp.len() {
            let mjj = m[(j, j)];
            self.kp[j] = mjj * self.omega * self.omega;
            self.kd[j] = 2.0 * self.zeta * mjj * self.omega;
        }
    }

    /// Motor torque tau_m = clip(g(q) + kp (q_d - q) + kd (qd_d - qd), +-tau_max).
    #[allow(clippy::too_many_arguments)]
    pub fn torque(
        &self,
        model: &Model,
        data: &mut Data,
        q: &[f64],
        qd: &[f64],
        q_d: &[f64],
        qd_d: &[f64],
        out: &mut [f64],
    ) {
        let g = gravity_torque(model, data, q);
        let tmax = model.tau_max();
        for j in 0..out.len() {
            let t = g[j] + self.kp[j] * (q_d[j] - q[j]) + self.kd[j] * (qd_d[j] - qd[j]);
            out[j] = t.clamp(-tmax[j], tmax[j]);
        }
    }
}
