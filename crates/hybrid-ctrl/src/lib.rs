//! Hybrid intermittent joint controller (motor compliance, spec section 5).
//!
//! Per joint and per controller tick (100 Hz):
//!
//! 1. tau_ext_hat = LPF(tau_hat - tau_act - offset): the sensed torque minus the caller's
//!    inverse-dynamics prediction, minus a start-up offset, low-passed (first order).
//! 2. Compliant while |tau_ext_hat| > tau_th, active otherwise, each joint on its own.
//! 3. Active: theta_act = theta_hat + eta_a(|e|) e, e = theta_net - theta_hat, cosine gain.
//! 4. Compliant: theta_ext = theta_hat + eta_p tau_ext_hat + f(eta_i sum tau_ext_hat), then
//!    theta_com = theta_ext + eta_n s(theta_net - theta_hat).
//! 5. theta* = theta_hat + clip(theta_scheme - theta_hat, +-delta), inside the joint limits.
//!
//! The library does not depend on a robot model: the caller computes tau_act (e.g. with
//! `torobo-model`'s RNEA on the controller-side model) and passes it in a [`TickInput`]; with a
//! 1 kHz plant, average tau_hat and tau_act of each servo tick over the period with a
//! [`TorqueAverager`] (see docs/hybrid-ctrl.md, "Estimating tau_ext").
//!
//! "spec section N" and "spec N.M" (item M of section N) in these docs refer to the
//! repository's `docs/spec.md`.
//!
//! The controller is sized at construction for any robot: the joint limits (one pair per
//! joint, q order) and the learned joints (q indices, in the network's order) are arguments;
//! the other joints are held. A robot's values (limits, learned joints, thresholds and gains)
//! come from its description (`torobo_model::RobotDescription`); the example is a 7-joint arm
//! with symmetric limits.
//!
//! ```
//! use hybrid_ctrl::{Controller, ControllerConfig};
//! let (lo, hi) = ([-2.5; 7], [2.5; 7]);
//! let learned: Vec<usize> = (0..7).collect();
//! let mut ctrl = Controller::new(ControllerConfig::default(), &lo, &hi, &learned).unwrap();
//! let mut input = ctrl.new_input();
//! input.theta_net[3] = 0.3; // elbow reference
//! for _ in 0..300 {
//!     let out = ctrl.tick(&input);
//!     input.theta_hat.copy_from_slice(&out.theta_star); // an ideal plant
//! }
//! assert!((input.theta_hat[3] - 0.3).abs() < 1e-3);
//! ```

#![warn(missing_docs)]

mod config;
mod controller;
mod error;
pub mod laws;
mod motion;

pub use config::{ControllerConfig, PerJoint};
pub use controller::{
    Controller, Fault, JointMode, RobotMode, TickInput, TickOutput, TAU_SANE, THETA_SANE,
};
pub use error::CtrlError;
pub use motion::{MotionEstimator, TorqueAverager};
