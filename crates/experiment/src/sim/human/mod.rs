//! The simulated human of spec section 8: holds both wrists and leads the robot toward a
//! target primitive.
//!
//! Two clocks (documentation: `docs/human.md`):
//!
//! - **network rate** ([`Human::observe`], 4 Hz): the human locks its phase to the robot. The
//!   measured arm posture is projected onto primitive h (a closed polyline of T steps): the
//!   nearest step, favouring continuity with the phase the human predicted, refined to a
//!   fractional phase on the two adjacent segments. Before re-locking, the human compares the
//!   posture with the one it predicted (previous lock advanced at `steps_per_s`): a small
//!   mismatch means the robot already moves as wanted, and the human relaxes (dead band).
//! - **servo rate** ([`Human::act`], 1 kHz): the wanted phase is the lock plus the trial's phase
//!   lead, advancing at `steps_per_s`; the wanted wrist positions are the forward kinematics of
//!   h at that phase (torso/head from the plant). Per wrist a spring-damper force
//!   `F = K (p_wanted - p) - D v`, scaled by the grip ramp and the relax factor, plus tremor,
//!   clipped to `max_force`, is pushed as an [`ExtForce`] (tau_human = J^T F).

mod config;
mod error;

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use torobo_model::nalgebra::{Matrix6, Rotation3, Vector3, Vector6};
use torobo_model::{forward_kinematics, point_jacobian, Data, ExtForce, FrameId, Model, Plant};

use config::DLS_LAMBDA2;
use config::MIN_EXPECTED_MOTION;
pub use config::{HumanConfig, N_ARM, N_TRIALS, WRIST_FRAMES};
pub use error::HumanError;

/// Smooth step 0 -> 1 over x in [0, 1] (3x^2 - 2x^3), clamped outside.
fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The simulated human holding both wrists (spec section 8). Allocation-free after [`Human::new`].
#[derive(Clone, Debug)]
pub struct Human {
    cfg: HumanConfig,
    /// Primitive h, T x 12 row-major, rad.
    target: Vec<f64>,
    steps: usize,
    /// Trial index, 1..=3.
    trial: usize,
    /// Phase lead of this trial, steps.
    lead: f64,
    /// Wrist stiffness of this trial, N/m.
    k: f64,
    frames: [FrameId; 2],
    data: Data,
    /// Wanted full posture (arm from h, torso/head from the plant), rad.
    q_w: Vec<f64>,
    /// Wanted arm posture at the current phase, rad.
    wanted: [f64; N_ARM],
    rng: ChaCha8Rng,
    /// Tremor state per hand, N.
    tremor: [Vector3<f64>; 2],
    /// AR(1) coefficient of the tremor filter at the last dt.
    tremor_a: f64,
    tremor_dt: f64,
    /// Human clock, s.
    clock: f64,
    locked: bool,
    /// Robot phase at the last lock, steps.
    lock: f64,
    /// Clock at the last lock, s.
    t_lock: f64,
    /// Relax factor ramp (from, to) over one network period after the last lock.
    relax_from: f64,
    relax_to: f64,
    /// Last RMS joint mismatch at an observation, rad.
    mismatch: f64,
    last_force: [f64; 2],
    last_vec: [Vector3<f64>; 2],
    last_torque: [Vector3<f64>; 2],
}

impl Human {
    /// `target`: primitive h, T x 12 row-major (rad); `trial`: 1..=3; `seed`: tremor.
    pub fn new(
        cfg: &HumanConfig,
        model: &Model,
        target: &[f64],
        trial: usize,
        seed: u64,
    ) -> Result<Human, HumanError> {
        cfg.validate()?;
        if !(1..=N_TRIALS).contains(&trial) {
            return Err(HumanError::Trial(trial));
        }
        if !target.len().is_multiple_of(N_ARM) || target.len() < 2 * N_ARM {
            return Err(HumanError::TargetShape { len: target.len() });
        }
        if let Some(i) = target.iter().position(|x| !x.is_finite()) {
            return Err(HumanError::TargetNonFinite {
                step: i / N_ARM,
                joint: i % N_ARM,
                value: target[i],
            });
        }
        if model.nq() < N_ARM {
            return Err(HumanError::Joints(model.nq()));
        }
        let frames = [model.frame(WRIST_FRAMES[0])?, model.frame(WRIST_FRAMES[1])?];
        let mut h = Human {
            cfg: cfg.clone(),
            target: target.to_vec(),
            steps: target.len() / N_ARM,
            trial,
            lead: cfg.phase_lead_steps[trial - 1],
            k: cfg.stiffness * cfg.stiffness_gain[trial - 1],
            frames,
            data: Data::new(model),
            q_w: vec![0.0; model.nq()],
            wanted: [0.0; N_ARM],
            rng: ChaCha8Rng::seed_from_u64(seed),
            tremor: [Vector3::zeros(); 2],
            tremor_a: 0.0,
            tremor_dt: f64::NAN,
            clock: 0.0,
            locked: false,
            lock: 0.0,
            t_lock: 0.0,
            relax_from: 0.0,
            relax_to: 0.0,
            mismatch: f64::NAN,
            last_force: [0.0; 2],
            last_vec: [Vector3::zeros(); 2],
            last_torque: [Vector3::zeros(); 2],
        };
        h.wanted.copy_from_slice(&h.target[..N_ARM]);
        // Start the tremor in its stationary distribution.
        let sd = h.cfg.tremor_sd;
        for hand in 0..2 {
            for a in 0..3 {
                let z: f64 = h.rng.sample(StandardNormal);
                h.tremor[hand][a] = sd * z;
            }
        }
        Ok(h)
    }

    /// Steps of the primitive (T).
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Phase lead of this trial, steps.
    pub fn lead(&self) -> f64 {
        self.lead
    }

    /// Wrist stiffness of this trial (stiffness x stiffness_gain), N/m.
    pub fn stiffness(&self) -> f64 {
        self.k
    }

    /// The configuration.
    pub fn config(&self) -> &HumanConfig {
        &self.cfg
    }

    /// The human's clock, s (advanced by [`Human::act`]).
    pub fn time(&self) -> f64 {
        self.clock
    }

    /// The robot's phase as the human estimates it now (last lock advanced at the tempo), steps.
    pub fn robot_phase(&self) -> f64 {
        self.wrap(self.lock + (self.clock - self.t_lock) * self.cfg.steps_per_s)
    }

    /// Current wanted phase (robot phase + lead, in [0, T)), steps.
    pub fn phase(&self) -> f64 {
        self.wrap(self.robot_phase() + self.lead)
    }

    /// Wanted arm posture (12, rad) at the phase of the last [`Human::observe`] or [`Human::act`].
    pub fn wanted(&self) -> &[f64] {
        &self.wanted
    }

    /// Magnitudes of the last forces applied (left, right), N.
    pub fn last_force(&self) -> [f64; 2] {
        self.last_force
    }

    /// The last forces applied (left, right), world axes, N.
    pub fn last_force_vectors(&self) -> [Vector3<f64>; 2] {
        self.last_vec
    }

    /// The last couples applied (left, right), world axes, N m.
    pub fn last_torque_vectors(&self) -> [Vector3<f64>; 2] {
        self.last_torque
    }

    /// Grip strength now, 0..1 (raised-cosine ramp over `grip_ramp_s`).
    pub fn grip(&self) -> f64 {
        if self.cfg.grip_ramp_s <= 0.0 {
            return 1.0;
        }
        let u = (self.clock / self.cfg.grip_ramp_s).clamp(0.0, 1.0);
        0.5 * (1.0 - (PI * u).cos())
    }

    /// Effort factor now, 0..1 (0 inside the dead band); 0 before the first observation.
    pub fn relax(&self) -> f64 {
        if self.cfg.time_locked {
            return 1.0;
        }
        let period = 1.0 / self.cfg.steps_per_s;
        let u = ((self.clock - self.t_lock) / period).clamp(0.0, 1.0);
        self.relax_from + (self.relax_to - self.relax_from) * u
    }

    /// RMS joint mismatch between the last observation and the posture predicted for it, as a
    /// fraction of the motion h was expected to make (NaN before the second observation).
    pub fn mismatch(&self) -> f64 {
        self.mismatch
    }

    fn wrap(&self, x: f64) -> f64 {
        let t = self.steps as f64;
        let y = x.rem_euclid(t);
        if y >= t {
            0.0
        } else {
            y
        }
    }

    /// Row `i` (mod T) of the target.
    fn row(&self, i: usize) -> &[f64] {
        let i = i % self.steps;
        &self.target[i * N_ARM..(i + 1) * N_ARM]
    }

    /// Mean squared joint error between `theta` and primitive h at fractional `phase`.
    fn mse_at(&self, theta: &[f64], phase: f64) -> f64 {
        let p = self.wrap(phase);
        let i = p.floor() as usize;
        let f = p - i as f64;
        let (a, b) = (self.row(i), self.row(i + 1));
        (0..N_ARM)
            .map(|j| (theta[j] - (a[j] + f * (b[j] - a[j]))).powi(2))
            .sum::<f64>()
            / N_ARM as f64
    }

    /// Joint `j` of primitive h at fractional `phase`.
    fn sample(&self, phase: f64, j: usize) -> f64 {
        let p = self.wrap(phase);
        let i = p.floor() as usize;
        let f = p - i as f64;
        let (a, b) = (self.row(i)[j], self.row(i + 1)[j]);
        a + f * (b - a)
    }

    /// Writes primitive h at `phase` into `self.wanted`.
    fn set_wanted(&mut self, phase: f64) {
        let p = self.wrap(phase);
        let i = p.floor() as usize;
        let f = p - i as f64;
        let (i0, i1) = (i % self.steps, (i + 1) % self.steps);
        for j in 0..N_ARM {
            let a = self.target[i0 * N_ARM + j];
            let b = self.target[i1 * N_ARM + j];
            self.wanted[j] = a + f * (b - a);
        }
    }

    /// Circular distance between two phases, steps.
    fn circ(&self, a: f64, b: f64) -> f64 {
        let t = self.steps as f64;
        let d = (a - b).rem_euclid(t);
        d.min(t - d)
    }

    /// Once per network step (4 Hz), with the 12 measured arm angles: locks the phase.
    ///
    /// An observation with fewer than 12 values or a non-finite one is ignored (the human keeps
    /// its phase), and so is every observation of a `time_locked` human.
    pub fn observe(&mut self, theta_hat: &[f64]) {
        if self.cfg.time_locked
            || theta_hat.len() < N_ARM
            || theta_hat[..N_ARM].iter().any(|x| !x.is_finite())
        {
            return;
        }
        let theta = &theta_hat[..N_ARM];
        let predicted = if self.locked {
            let p = self.robot_phase();
            // Mismatch relative to the motion h was expected to make since the last lock.
            let step = (0..N_ARM)
                .map(|j| (self.sample(p, j) - self.sample(self.lock, j)).powi(2))
                .sum::<f64>()
                / N_ARM as f64;
            let expected = step.sqrt().max(MIN_EXPECTED_MOTION);
            self.mismatch = self.mse_at(theta, p).sqrt() / expected;
            self.relax_from = self.relax();
            self.relax_to =
                smoothstep((self.mismatch - self.cfg.dead_band) / self.cfg.dead_band_width);
            Some(p)
        } else {
            // First contact: the human does not know yet whether the robot cooperates; the
            // grip ramp makes the start smooth.
            self.relax_from = 1.0;
            self.relax_to = 1.0;
            None
        };
        // Projection of theta onto every segment (k, k+1) of the closed polyline h; cost =
        // mean squared joint error + continuity penalty to the predicted phase.
        let w = self.cfg.continuity_weight;
        let (mut best_c, mut phase) = (f64::INFINITY, 0.0);
        for k in 0..self.steps {
            let (a, b) = (self.row(k), self.row(k + 1));
            let (mut num, mut den) = (0.0, 0.0);
            for j in 0..N_ARM {
                let d = b[j] - a[j];
                num += (theta[j] - a[j]) * d;
                den += d * d;
            }
            let s = if den > 0.0 {
                (num / den).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let cand = self.wrap(k as f64 + s);
            let c = self.mse_at(theta, cand)
                + predicted.map_or(0.0, |p| w * self.circ(cand, p).powi(2));
            if c < best_c {
                best_c = c;
                phase = cand;
            }
        }
        self.lock = phase;
        self.t_lock = self.clock;
        self.locked = true;
        self.set_wanted(phase + self.lead);
    }

    /// Before every servo tick: pushes this tick's wrist wrenches (advances the human's clock by
    /// `plant.config().dt`).
    ///
    /// The plant must be built on the model given to [`Human::new`]. Before the first
    /// [`Human::observe`] the human only holds on (tremor, no spring), unless `time_locked`.
    pub fn act(&mut self, plant: &mut Plant, wrenches: &mut Vec<ExtForce>) {
        let dt = plant.config().dt;
        self.advance_tremor(dt);
        let phase = self.phase();
        self.set_wanted(phase);
        let gain = self.grip();
        let relax = if self.locked || self.cfg.time_locked {
            self.relax()
        } else {
            0.0
        };
        let q = plant.q();
        if q.len() == self.q_w.len() {
            let model = plant.model();
            self.q_w[..N_ARM].copy_from_slice(&self.wanted);
            self.q_w[N_ARM..].copy_from_slice(&q[N_ARM..]);
            forward_kinematics(model, &mut self.data, &self.q_w);
            let zero = Vector3::zeros();
            let pose_w = [
                self.data.frame_se3(model, self.frames[0]),
                self.data.frame_se3(model, self.frames[1]),
            ];
            let v = plant.v();
            let k_rot = self.cfg.rot_stiffness * self.cfg.stiffness_gain[self.trial - 1];
            for (hand, pose_want) in pose_w.iter().enumerate() {
                let frame = self.frames[hand];
                let jac = point_jacobian(model, &mut self.data, q, frame, &zero);
                let (mut vel, mut omega) = (Vector3::zeros(), Vector3::zeros());
                for (c, &vc) in v.iter().enumerate() {
                    for r in 0..3 {
                        vel[r] += jac[(r, c)] * vc;
                        omega[r] += jac[(r + 3, c)] * vc;
                    }
                }
                let gk = self.cfg.stiffness_gain[self.trial - 1];
                // Skill: the wrench W with J_arm^T W = K_q (theta_w - theta) - D_q v (damped
                // least squares over the arm's 6 x 6 Jacobian).
                let mut jm = Matrix6::zeros();
                let mut tau = Vector6::zeros();
                for c in 0..6 {
                    let j = hand * 6 + c;
                    for r in 0..6 {
                        jm[(r, c)] = jac[(r, j)];
                    }
                    tau[c] = gk * self.cfg.joint_stiffness[c] * (self.wanted[j] - q[j])
                        - self.cfg.joint_damping[c] * v[j];
                }
                let pose = self.data.frame_se3(model, frame);
                let a = jm * jm.transpose() + Matrix6::identity() * DLS_LAMBDA2;
                let w_skill = a
                    .cholesky()
                    .map_or(Vector6::zeros(), |ch| ch.solve(&(jm * tau)));
                // Spring-damper toward the wanted wrist position (tau_human = J^T F).
                let spring = (pose_want.trans - pose.trans) * self.k - vel * self.cfg.damping;
                // Grip couple toward the wanted orientation: log(R_w R^T) as a rotation vector.
                let r_err = Rotation3::from_matrix_unchecked(pose_want.rot * pose.rot.transpose());
                let couple = r_err.scaled_axis() * k_rot - omega * self.cfg.rot_damping;
                let mut f = (spring + w_skill.fixed_rows::<3>(0)) * relax + self.tremor[hand];
                let mut t = (couple + w_skill.fixed_rows::<3>(3)) * relax;
                f *= gain;
                t *= gain;
                // One factor for both parts keeps the direction of J^T W.
                let (nf, nt) = (f.norm(), t.norm());
                let mut scale: f64 = 1.0;
                if nf > self.cfg.max_force {
                    scale = scale.min(self.cfg.max_force / nf);
                }
                if nt > self.cfg.max_torque {
                    scale = scale.min(self.cfg.max_torque / nt);
                }
                f *= scale;
                t *= scale;
                self.last_vec[hand] = f;
                self.last_torque[hand] = t;
                self.last_force[hand] = f.norm();
                wrenches.push(ExtForce {
                    frame,
                    point: zero,
                    force: f,
                    torque: t,
                });
            }
        } else {
            self.last_vec = [Vector3::zeros(); 2];
            self.last_torque = [Vector3::zeros(); 2];
            self.last_force = [0.0; 2];
        }
        self.clock += dt;
    }

    /// One step of the first-order (AR(1)) tremor filter; stationary sd = `tremor_sd`.
    fn advance_tremor(&mut self, dt: f64) {
        if dt != self.tremor_dt {
            self.tremor_dt = dt;
            self.tremor_a = (-2.0 * PI * self.cfg.tremor_cutoff_hz * dt).exp();
        }
        let a = self.tremor_a;
        let b = self.cfg.tremor_sd * (1.0 - a * a).sqrt();
        for hand in 0..2 {
            for ax in 0..3 {
                let z: f64 = self.rng.sample(StandardNormal);
                self.tremor[hand][ax] = a * self.tremor[hand][ax] + b * z;
            }
        }
    }
}
