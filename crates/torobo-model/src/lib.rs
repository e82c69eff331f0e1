//! The robot: URDF model, rigid-body dynamics, the 1 kHz plant (spec sections 1 and 6) and the
//! robot's description (the simulated Torobo is one of them).
//!
//! Pinocchio-style: an immutable [`Model`] (from a URDF; the bundled Torobo's is
//! [`Model::torobo`]) and a reusable [`Data`] workspace; one module per algorithm ([`fk`],
//! [`jacobian`], [`mod@rnea`], [`gravity`], [`mod@crba`], [`mod@aba`]); the [`plant`] (physics,
//! servo, planner, sensors); and the [`description`] of a robot (learned joints, hands, plant and
//! controller values, [`RobotDescription`]). Vectors follow the model's q order (the Torobo's:
//! left arm 1-6, right arm 1-6, torso yaw, torso pitch, head pan, head tilt). See
//! docs/torobo-model.md and docs/robots.md.
//!
//! "spec section N" in these docs is section N of the repository's `docs/spec.md`.

#![warn(missing_docs)]
#![allow(clippy::needless_range_loop)] // index loops read like the equations here

pub mod aba;
pub mod crba;
pub mod data;
pub mod description;
pub mod energy;
pub mod error;
pub mod fk;
pub mod gravity;
pub mod jacobian;
pub mod joints;
pub mod kind;
mod linalg;
pub mod loader;
pub mod model;
pub mod plant;
pub mod rnea;
pub mod spatial;

pub use aba::aba;
pub use crba::crba;
pub use data::Data;
pub use description::{DescriptionError, Hand, LearnedJoint, RobotDescription};
pub use energy::{kinetic_energy, potential_energy};
pub use error::{ModelError, PlantError};
pub use fk::{forward_kinematics, frame_point_position, ExtForce};
pub use gravity::gravity_torque;
pub use jacobian::point_jacobian;
pub use joints::{learned_joints, N_JOINTS, N_LEARNED};
pub use kind::JointKind;
pub use loader::{InertiaCheck, UrdfOptions};
pub use model::{Frame, FrameId, Mimic, Model, G0, TOROBO_ARMATURE, TOROBO_URDF};
pub use nalgebra;
pub use plant::{Plant, PlantConfig};
pub use rnea::rnea;
pub use spatial::{Se3, V3};
