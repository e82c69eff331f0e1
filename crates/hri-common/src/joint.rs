//! One joint as the network codes it and the robot names it.

use serde::{Deserialize, Serialize};

/// A joint: its name as the robot's driver spells it (e.g. `left_arm/joint_1`) and its limits in
/// radians. The one joint type of the workspace: the softmax code (`pvrnn-core`), the robot's
/// learned joints (`torobo-model`) and the data-set manifests (`experiment`) share it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointSpec {
    /// Joint name, e.g. `left_arm/joint_1`.
    pub name: String,
    /// Lower limit (rad).
    pub min: f64,
    /// Upper limit (rad).
    pub max: f64,
}
