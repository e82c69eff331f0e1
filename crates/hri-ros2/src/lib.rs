//! The real-robot path of the study: the network, the hybrid controller and the simulated
//! robot as ROS 2 nodes over RustDDS ([`ros2_client`], pure Rust: no ROS installation). Every
//! node runs on the robot of its configuration ([`config::Robot`], a shared
//! [`torobo_model::RobotDescription`]; default the bundled Torobo).
//!
//! - [`network`]: `hri_network`, error regression at 4 Hz: `/joint_states` in, `/theta_net`
//!   and the latent state out;
//! - [`controller`]: `hri_controller`, the hybrid controller at 100 Hz: `/joint_states` and
//!   `/theta_net` in, `/position_controller/commands` (ros2_control's forward command
//!   controller), `tau_ext_hat` and a status out; holds on stale or bad input;
//! - [`sim_robot`]: `hri_sim_robot`, the 1 kHz plant (and the simulated human) behind the same
//!   topics, publishing `/clock`, with a lock-step handshake for deterministic tests;
//! - [`trial`]: one protocol trial over DDS, and the same trial in process; [`setup`]: its
//!   inputs loaded and checked (options, memory, the model against the data set);
//! - [`msg`]: the ROS 2 message types (serde, CDR on the wire); [`joints`]: joint names and
//!   message validation; [`transport`]: nodes, topics, QoS and the ROS clock.
//!
//! Each node is a library type with a `run` loop (xtask: `cargo xtask ros <node>`); the logic
//! of the controller and the network is in middleware-free cores ([`ControllerCore`],
//! [`NetworkCore`]). Documentation: `docs/ros2.md`.

#![warn(missing_docs)]

pub mod config;
pub mod controller;
pub mod error;
pub mod joints;
pub mod msg;
pub mod network;
pub mod setup;
pub mod sim_robot;
pub mod transport;
pub mod trial;

pub use controller::{ControllerCore, ControllerNode, ControllerNodeConfig};
pub use error::Ros2Error;
pub use mtrnn_cells::model_file::Model;
pub use network::{NetworkCore, NetworkNode, NetworkNodeConfig};
pub use sim_robot::{SimRobotConfig, SimRobotNode};
