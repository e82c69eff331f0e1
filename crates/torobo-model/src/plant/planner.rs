//! The open-loop planner of the driver (spec section 6): over each controller period it
//! interpolates linearly from the posture measured when the target arrived to the target.

/// Linear interpolation from `start` to `goal` over `ticks` servo ticks, then hold.
#[derive(Clone, Debug)]
pub struct Planner {
    start: Vec<f64>,
    goal: Vec<f64>,
    ticks: usize,
    k: usize,
}

impl Planner {
    /// A planner holding `q0`, interpolating over `ticks` (>= 1) ticks per target.
    pub fn new(q0: &[f64], ticks: usize) -> Planner {
        Planner {
            start: q0.to_vec(),
            goal: q0.to_vec(),
            ticks: ticks.max(1),
            k: ticks.max(1),
        }
    }

    /// Hold `q` (no motion in progress).
    pub fn hold(&mut self, q: &[f64]) {
        self.start.copy_from_slice(q);
        self.goal.copy_from_slice(q);
        self.k = self.ticks;
    }

    /// A new target: interpolate from `from` (the measured posture) to `goal`.
    pub fn set_target(&mut self, from: &[f64], goal: &[f64]) {
        self.start.copy_from_slice(from);
        self.goal.copy_from_slice(goal);
        self.k = 0;
    }

    /// The final target.
    pub fn goal(&self) -> &[f64] {
        &self.goal
    }

    /// Advance one tick; writes the setpoint position and velocity.
    pub fn tick(&mut self, dt: f64, q_d: &mut [f64], qd_d: &mut [f64]) {
        if self.k < self.ticks {
            self.k += 1;
            let s = self.k as f64 / self.ticks as f64;
            let moving = self.k < self.ticks;
            let inv_t = 1.0 / (self.ticks as f64 * dt);
            for i in 0..q_d.len() {
                let d = self.goal[i] - self.start[i];
                q_d[i] = self.start[i] + s * d;
                qd_d[i] = if moving { d * inv_t } else { 0.0 };
            }
        } else {
            q_d.copy_from_slice(&self.goal);
            qd_d.fill(0.0);
        }
    }
}
