//! The ROS 2 messages the nodes speak, as serde structs whose CDR encoding (ros2-client's
//! serializer) is the wire format of the ROS 2 interface definitions named on each type.
//!
//! Field order and types follow the `.msg` files of ROS 2 Humble and later exactly (CDR has
//! no field names: the order is the format). The messages the recordings also carry (`Time`,
//! `Header`, `JointState`, `String`) are defined once, in `hri_record::msg`, and re-exported
//! here; the ones only the nodes speak are defined below.

pub use hri_record::msg::{Header, JointState, StringMsg, Time};
use serde::{Deserialize, Serialize};

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label of the dimension.
    pub label: String,
    /// Size of the dimension.
    pub size: u32,
    /// Stride of the dimension.
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// The dimensions (empty: a flat array).
    pub dim: Vec<MultiArrayDimension>,
    /// Padding elements at the front of `data`.
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray`: what ros2_control's `forward_command_controller`
/// (e.g. `position_controllers/JointGroupPositionController`) takes on `~/commands`, one value
/// per joint of its `joints` parameter, in that order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// Layout (the nodes publish a flat array with one labelled dimension).
    pub layout: MultiArrayLayout,
    /// The values.
    pub data: Vec<f64>,
}

impl Float64MultiArray {
    /// A flat array with one dimension labelled `label`.
    pub fn flat(label: &str, data: Vec<f64>) -> Self {
        Self {
            layout: MultiArrayLayout {
                dim: vec![MultiArrayDimension {
                    label: label.to_string(),
                    size: data.len() as u32,
                    stride: data.len() as u32,
                }],
                data_offset: 0,
            },
            data,
        }
    }
}

/// `rosgraph_msgs/msg/Clock`: the simulated time nodes with `use_sim_time` follow.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Clock {
    /// The current simulated time.
    pub clock: Time,
}
