//! The joint servo of the driver (spec section 6): PD with gravity feed-forward and torque
//! limits, at 1 kHz. Gains are scheduled on each joint's effective inertia
//! `1 / (M^-1)_jj` (the inertia the joint sees when the others yield) of the driver model, so
//! every joint keeps its bandwidth whatever the posture (arm joint 1's inertia changes 40-fold
//! between the T-pose and a hanging arm) and the coupled loop stays stable at 1 kHz (gains on
//! `M_jj` are not: strongly coupled joints, e.g. arm joints 1 and 3 with parallel axes, then
//! get far more damping than their effective inertia tolerates).

use nalgebra::DMatrix;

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
    chol: DMatrix<f64>,
    col: Vec<f64>,
}

impl Servo {
    /// Servo with natural frequency `bandwidth_hz` and damping ratio `zeta`.
    pub fn new(n: usize, bandwidth_hz: f64, zeta: f64) -> Servo {
        Servo {
            omega: 2.0 * std::f64::consts::PI * bandwidth_hz,
            zeta,
            kp: vec![0.0; n],
            kd: vec![0.0; n],
            chol: DMatrix::zeros(n, n),
            col: vec![0.0; n],
        }
    }

    /// Recompute gains at posture q: kp = m_j w^2, kd = 2 zeta m_j w with the effective inertia
    /// m_j = 1 / (M^-1)_jj (in-place Cholesky, no allocation).
    pub fn schedule(&mut self, model: &Model, data: &mut Data, q: &[f64]) {
        let m = crba(model, data, q);
        let n = self.kp.len();
        let l = &mut self.chol;
        l.copy_from(m);
        for j in 0..n {
            let mut d = l[(j, j)];
            for k in 0..j {
                d -= l[(j, k)] * l[(j, k)];
            }
            let d = d.max(1e-12).sqrt();
            l[(j, j)] = d;
            for i in j + 1..n {
                let mut s = l[(i, j)];
                for k in 0..j {
                    s -= l[(i, k)] * l[(j, k)];
                }
                l[(i, j)] = s / d;
            }
        }
        // (M^-1)_jj = |L^-1 e_j|^2: forward substitution of each unit vector
        for j in 0..n {
            let x = &mut self.col;
            let mut sum = 0.0;
            for i in 0..n {
                let mut s = if i == j { 1.0 } else { 0.0 };
                if i > j {
                    for k in j..i {
                        s -= l[(i, k)] * x[k];
                    }
                }
                x[i] = if i < j { 0.0 } else { s / l[(i, i)] };
                sum += x[i] * x[i];
            }
            let meff = 1.0 / sum;
            self.kp[j] = meff * self.omega * self.omega;
            self.kd[j] = 2.0 * self.zeta * meff * self.omega;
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
