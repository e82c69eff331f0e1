//! The simulated plant at 1 kHz (spec section 6): planner -> servo -> physics (ABA,
//! semi-implicit Euler, joint friction, hard joint limits, torque limits, external forces) ->
//! sensors. [`Plant`] bundles it all behind a per-tick API.

pub mod planner;
pub mod sensors;
pub mod servo;

use hri_common::ConfigError;
use nalgebra::Matrix6xX;
use serde::{Deserialize, Serialize};

use crate::data::Data;
use crate::error::PlantError;
use crate::fk::{forward_kinematics, ExtForce};
use crate::model::{FrameId, Model};
use crate::spatial::V3;
use crate::{aba, point_jacobian, rnea};
pub use planner::Planner;
pub use sensors::Sensors;
pub use servo::Servo;

/// Configuration of the plant. Every scalar has a documented default ([`PlantConfig::default`]);
/// the per-joint vectors (q order) are the robot's and come from its description
/// ([`crate::RobotDescription::plant`]): the default has none, so that no robot silently takes
/// another's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    /// Physics and servo period, s (1 ms).
    pub dt: f64,
    /// Servo ticks per controller period (10: controller at 100 Hz).
    pub controller_ticks: usize,
    /// Servo natural frequency, Hz (15).
    pub servo_bandwidth_hz: f64,
    /// Servo damping ratio (1.0).
    pub servo_damping: f64,
    /// Viscous joint friction, N m s/rad.
    pub viscous: Vec<f64>,
    /// Coulomb-like joint friction amplitude, N m (smoothed: `tau = fc tanh(v / v_c)`).
    pub coulomb: Vec<f64>,
    /// Smoothing velocity v_c of the Coulomb term, rad/s (0.05).
    pub coulomb_velocity: f64,
    /// Torque-sensor noise standard deviation, N m.
    pub torque_noise_std: Vec<f64>,
    /// Output encoder counts per revolution (2^19).
    pub encoder_counts_per_rev: f64,
    /// Relative perturbation of the controller model's inertial parameters (0.03).
    pub model_perturbation: f64,
    /// Seed of the sensor noise and of the model perturbation.
    pub seed: u64,
}

/// The coarsest encoder accepted: one count per degree (`PlantConfig::encoder_counts_per_rev`).
pub const MIN_ENCODER_COUNTS: f64 = 360.0;
/// The finest encoder accepted: 2^40 counts per revolution.
pub const MAX_ENCODER_COUNTS: f64 = 1_099_511_627_776.0;

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig {
            dt: 1e-3,
            controller_ticks: 10,
            servo_bandwidth_hz: 15.0,
            servo_damping: 1.0,
            viscous: Vec::new(),
            coulomb: Vec::new(),
            coulomb_velocity: 0.05,
            torque_noise_std: Vec::new(),
            encoder_counts_per_rev: (1u64 << 19) as f64,
            model_perturbation: 0.03,
            seed: 0,
        }
    }
}

impl PlantConfig {
    /// Checks every value for a robot of `n` joints; the error names the key.
    pub fn validate(&self, n: usize) -> Result<(), PlantError> {
        self.check(n, "the robot")
    }

    /// Checks every value for `model`; a per-joint length that does not fit names the robot.
    pub fn validate_for(&self, model: &Model) -> Result<(), PlantError> {
        self.check(model.nq(), &format!("the robot `{}`", model.name()))
    }

    fn check(&self, n: usize, robot: &str) -> Result<(), PlantError> {
        let bad = |key: String, value: String, why| Err(ConfigError::new(key, value, why).into());
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return bad("dt".into(), self.dt.to_string(), "must be finite and > 0");
        }
        if self.controller_ticks == 0 {
            return bad("controller_ticks".into(), "0".into(), "must be >= 1");
        }
        for (name, v) in [
            ("viscous", &self.viscous),
            ("coulomb", &self.coulomb),
            ("torque_noise_std", &self.torque_noise_std),
        ] {
            if v.len() != n {
                return bad(
                    name.into(),
                    format!("{} values, {robot} has {n} joints", v.len()),
                    "must have one value per joint (the robot's description gives them)",
                );
            }
            if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
                return bad(
                    format!("{name}[{i}]"),
                    v[i].to_string(),
                    "must be finite and >= 0",
                );
            }
        }
        for (name, x) in [
            ("servo_bandwidth_hz", self.servo_bandwidth_hz),
            ("servo_damping", self.servo_damping),
            ("coulomb_velocity", self.coulomb_velocity),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return bad(name.into(), x.to_string(), "must be finite and > 0");
            }
        }
        let counts = self.encoder_counts_per_rev;
        if !(counts.fract() == 0.0 && (MIN_ENCODER_COUNTS..=MAX_ENCODER_COUNTS).contains(&counts)) {
            return bad(
                "encoder_counts_per_rev".into(),
                counts.to_string(),
                "must be a whole number in [360, 2^40] (at least 1 degree per count)",
            );
        }
        if !(self.model_perturbation.is_finite() && (0.0..0.5).contains(&self.model_perturbation)) {
            return bad(
                "model_perturbation".into(),
                self.model_perturbation.to_string(),
                "must be finite and in [0, 0.5)",
            );
        }
        Ok(())
    }
}

/// The robot as the controller sees it: physics, driver (planner + servo) and sensors.
#[derive(Clone, Debug)]
pub struct Plant {
    model: Model,
    data: Data,
    ctrl_model: Model,
    ctrl_data: Data,
    cfg: PlantConfig,
    planner: Planner,
    servo: Servo,
    sensors: Sensors,
    q: Vec<f64>,
    v: Vec<f64>,
    q_d: Vec<f64>,
    qd_d: Vec<f64>,
    tau_m: Vec<f64>,
    tau_s: Vec<f64>,
    ticks: u64,
    over_speed: VelocityExcess,
}

/// How far the plant's joints have exceeded their velocity limits (`Model::v_max`) since the
/// last reset: the plant does not cap velocities (that would change the physics), it reports
/// them ([`Plant::velocity_excess`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VelocityExcess {
    /// Ticks in which at least one joint was faster than its limit.
    pub ticks: u64,
    /// The largest `|v| / v_max` seen (0 if never over).
    pub worst_ratio: f64,
    /// The joint (q index) of `worst_ratio`.
    pub worst_joint: usize,
}

impl Plant {
    /// A plant of `model` at rest in the zero posture (clamped into the limits).
    pub fn new(model: Model, cfg: PlantConfig) -> Result<Plant, PlantError> {
        let n = model.nq();
        cfg.validate_for(&model)?;
        crate::loader::check_mass_matrix(&model, model.name())
            .map_err(|e| PlantError::Model(Box::new(e)))?;
        let ctrl_model = model.perturbed(cfg.model_perturbation, cfg.seed ^ 0x005e_ed0f_c0de);
        let q0: Vec<f64> = (0..n)
            .map(|j| 0.0f64.clamp(model.q_min()[j], model.q_max()[j]))
            .collect();
        let mut plant = Plant {
            data: Data::new(&model),
            ctrl_data: Data::new(&ctrl_model),
            planner: Planner::new(&q0, cfg.controller_ticks),
            servo: Servo::new(n, cfg.servo_bandwidth_hz, cfg.servo_damping),
            sensors: Sensors::new(&cfg.torque_noise_std, cfg.encoder_counts_per_rev, cfg.seed),
            q: q0.clone(),
            v: vec![0.0; n],
            q_d: q0.clone(),
            qd_d: vec![0.0; n],
            tau_m: vec![0.0; n],
            tau_s: vec![0.0; n],
            ticks: 0,
            over_speed: VelocityExcess::default(),
            model,
            ctrl_model,
            cfg,
        };
        plant.reset(&q0)?;
        Ok(plant)
    }

    /// The Torobo with its description's configuration.
    pub fn torobo() -> Plant {
        let desc = crate::RobotDescription::torobo();
        Plant::new(desc.model().clone(), desc.plant().clone())
            .expect("the Torobo description's plant configuration is valid")
    }

    fn check(&self, what: &'static str, x: &[f64]) -> Result<(), PlantError> {
        if x.len() != self.model.nq() {
            return Err(PlantError::Length {
                what,
                expected: self.model.nq(),
                got: x.len(),
            });
        }
        if let Some(index) = x.iter().position(|v| !v.is_finite()) {
            return Err(PlantError::NonFinite { what, index });
        }
        Ok(())
    }

    /// Place the robot at `q0` (clamped into the limits) at rest; the driver holds it there and
    /// the sensors read it (torque: the static load). Time restarts at 0.
    pub fn reset(&mut self, q0: &[f64]) -> Result<(), PlantError> {
        self.check("reset q0", q0)?;
        for j in 0..q0.len() {
            self.q[j] = q0[j].clamp(self.model.q_min()[j], self.model.q_max()[j]);
        }
        self.v.fill(0.0);
        self.planner.hold(&self.q);
        self.q_d.copy_from_slice(&self.q);
        self.qd_d.fill(0.0);
        self.servo
            .schedule(&self.ctrl_model, &mut self.ctrl_data, &self.q);
        self.sensors.read_encoders(&self.q);
        self.servo.torque(
            &self.ctrl_model,
            &mut self.ctrl_data,
            &self.q,
            &self.v,
            &self.q_d,
            &self.qd_d,
            &mut self.tau_m,
        );
        self.tau_s.copy_from_slice(&self.tau_m);
        self.sensors.read_torques(&self.tau_s);
        self.ticks = 0;
        self.over_speed = VelocityExcess::default();
        Ok(())
    }

    /// A new target posture theta* from the controller (every controller period). Values are
    /// clamped into the joint limits; the planner interpolates to it from the measured posture
    /// over the next `controller_ticks` ticks.
    pub fn set_target(&mut self, theta_star: &[f64]) -> Result<(), PlantError> {
        self.check("set_target theta*", theta_star)?;
        for j in 0..theta_star.len() {
            self.q_d[j] = theta_star[j].clamp(self.model.q_min()[j], self.model.q_max()[j]);
        }
        self.planner.set_target(&self.sensors.theta_hat, &self.q_d);
        self.servo
            .schedule(&self.ctrl_model, &mut self.ctrl_data, &self.q);
        Ok(())
    }

    /// One tick (dt): planner setpoint, servo torque, physics with the external forces
    /// `wrenches` (held constant over the tick), then the sensors.
    pub fn step(&mut self, wrenches: &[ExtForce]) -> Result<(), PlantError> {
        let nf = self.model.frames().len();
        for w in wrenches {
            if w.frame.0 >= nf {
                return Err(PlantError::UnknownFrame {
                    what: "step wrench",
                    index: w.frame.0,
                });
            }
            if !(w.force.iter().chain(w.torque.iter()).chain(w.point.iter())).all(|x| x.is_finite())
            {
                return Err(PlantError::NonFinite {
                    what: "step wrench",
                    index: w.frame.0,
                });
            }
        }
        let dt = self.cfg.dt;
        self.planner.tick(dt, &mut self.q_d, &mut self.qd_d);
        // the driver reads the motor-side encoders (gear-ratio finer: modelled as exact)
        self.servo.torque(
            &self.ctrl_model,
            &mut self.ctrl_data,
            &self.q,
            &self.v,
            &self.q_d,
            &self.qd_d,
            &mut self.tau_m,
        );
        let vc = self.cfg.coulomb_velocity;
        for j in 0..self.q.len() {
            let v = self.v[j];
            let tau_f = self.cfg.viscous[j] * v + self.cfg.coulomb[j] * (v / vc).tanh();
            self.tau_s[j] = self.tau_m[j] - tau_f;
        }
        let qdd = aba(
            &self.model,
            &mut self.data,
            &self.q,
            &self.v,
            &self.tau_s,
            wrenches,
        );
        let (lo, hi) = (self.model.q_min(), self.model.q_max());
        for j in 0..self.q.len() {
            self.v[j] += dt * qdd[j];
            self.q[j] += dt * self.v[j];
            if self.q[j] < lo[j] {
                self.q[j] = lo[j];
                self.v[j] = self.v[j].max(0.0);
            } else if self.q[j] > hi[j] {
                self.q[j] = hi[j];
                self.v[j] = self.v[j].min(0.0);
            }
        }
        if let Some(index) = self.v.iter().position(|x| !x.is_finite()) {
            return Err(PlantError::NonFinite {
                what: "plant state (diverged)",
                index,
            });
        }
        let mut over = false;
        for (j, (v, vm)) in self.v.iter().zip(self.model.v_max()).enumerate() {
            if *vm > 0.0 && v.abs() > *vm {
                over = true;
                let r = v.abs() / vm;
                if r > self.over_speed.worst_ratio {
                    self.over_speed.worst_ratio = r;
                    self.over_speed.worst_joint = j;
                }
            }
        }
        self.over_speed.ticks += u64::from(over);
        self.sensors.read_encoders(&self.q);
        self.sensors.read_torques(&self.tau_s);
        self.ticks += 1;
        Ok(())
    }

    /// The sensor readings (theta_hat: quantised angles; tau_hat: joint torque, load convention).
    pub fn sensed(&self) -> (&[f64], &[f64]) {
        (&self.sensors.theta_hat, &self.sensors.tau_hat)
    }

    /// The controller's inverse-dynamics prediction of `tau_hat` for the motion (q, v, a):
    /// `-(M~ a + h~)` with the perturbed model, so that `tau_hat - tau_act` estimates the
    /// external torque with the sign of spec 5.1.
    ///
    /// # Panics
    /// If a vector's length differs from the joint count (`model().nq()`).
    pub fn tau_act(&mut self, q: &[f64], v: &[f64], a: &[f64]) -> &[f64] {
        rnea(&self.ctrl_model, &mut self.ctrl_data, q, v, a, &[]);
        self.ctrl_data.tau.neg_mut();
        self.ctrl_data.tau.as_slice()
    }

    /// True joint angles, rad.
    pub fn q(&self) -> &[f64] {
        &self.q
    }
    /// True joint velocities, rad/s.
    pub fn v(&self) -> &[f64] {
        &self.v
    }
    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.ticks as f64 * self.cfg.dt
    }
    /// Ticks since the last reset.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }
    /// Velocity-limit excess since the last reset (see [`VelocityExcess`]).
    pub fn velocity_excess(&self) -> VelocityExcess {
        self.over_speed
    }
    /// Motor torques of the last tick, N m.
    pub fn motor_torque(&self) -> &[f64] {
        &self.tau_m
    }
    /// Torque transmitted to the links in the last tick (motor minus friction), N m.
    pub fn transmitted_torque(&self) -> &[f64] {
        &self.tau_s
    }
    /// Current planner setpoint, rad.
    pub fn setpoint(&self) -> &[f64] {
        &self.q_d
    }
    /// The final target of the planner, rad.
    pub fn target(&self) -> &[f64] {
        self.planner.goal()
    }
    /// The configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.cfg
    }
    /// The true model (physics).
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// The controller's (perturbed) model.
    pub fn controller_model(&self) -> &Model {
        &self.ctrl_model
    }
    /// Servo gains (kp, kd) in force now.
    pub fn servo_gains(&self) -> (&[f64], &[f64]) {
        (&self.servo.kp, &self.servo.kd)
    }
    /// Encoder resolution, rad.
    pub fn encoder_quantum(&self) -> f64 {
        self.sensors.quantum()
    }

    /// World position of a point (in the frame's coordinates) at the true posture.
    pub fn frame_position(&mut self, frame: FrameId, p: &V3) -> V3 {
        forward_kinematics(&self.model, &mut self.data, &self.q);
        self.data.frame_point(&self.model, frame, p)
    }

    /// Jacobian (6 x n, linear rows first, world axes) of a point on a frame at the true posture.
    pub fn frame_jacobian(&mut self, frame: FrameId, p: &V3) -> &Matrix6xX<f64> {
        point_jacobian(&self.model, &mut self.data, &self.q, frame, p)
    }
}
