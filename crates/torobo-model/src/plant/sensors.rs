//! Joint sensors: output-side encoders with quantisation and joint torque sensors with seeded
//! Gaussian noise (spec section 6).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Encoder and torque-sensor model.
#[derive(Clone, Debug)]
pub struct Sensors {
    rng: ChaCha8Rng,
    noise_std: Vec<f64>,
    quantum: f64,
    /// Measured joint angles (quantised), rad.
    pub theta_hat: Vec<f64>,
    /// Measured joint torques (load convention, see docs), N m.
    pub tau_hat: Vec<f64>,
}

impl Sensors {
    /// Sensors with `counts_per_rev` encoder counts and per-joint torque noise `noise_std`.
    pub fn new(noise_std: &[f64], counts_per_rev: f64, seed: u64) -> Sensors {
        let n = noise_std.len();
        Sensors {
            rng: ChaCha8Rng::seed_from_u64(seed),
            noise_std: noise_std.to_vec(),
            quantum: 2.0 * std::f64::consts::PI / counts_per_rev,
            theta_hat: vec![0.0; n],
            tau_hat: vec![0.0; n],
        }
    }

    /// Encoder resolution, rad.
    pub fn quantum(&self) -> f64 {
        self.quantum
    }

    /// Read the encoders: round each angle to the nearest count.
    pub fn read_encoders(&mut self, q: &[f64]) {
        for (t, &x) in self.theta_hat.iter_mut().zip(q) {
            *t = (x / self.quantum).round() * self.quantum;
        }
    }

    /// Read the torque sensors: `tau_hat = -tau_transmitted + N(0, std^2)`.
    pub fn read_torques(&mut self, tau_transmitted: &[f64]) {
        for j in 0..self.tau_hat.len() {
            let e: f64 = StandardNormal.sample(&mut self.rng);
            self.tau_hat[j] = -tau_transmitted[j] + self.noise_std[j] * e;
        }
    }
}
