//! The ROS 2 messages the nodes speak, as serde structs whose CDR encoding (ros2-client's
//! serializer) is the wire format of the ROS 2 interface definitions named on each type.
//!
//! Field order and types follow the `.msg` files of ROS 2 Humble and later exactly (CDR has
//! no field names: the order is the format).

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds (of the ROS clock).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, `0..1_000_000_000`.
    pub nanosec: u32,
}

impl Time {
    /// The time `nanos` ns after the clock's zero (negative values saturate at zero).
    pub fn from_nanos(nanos: i64) -> Self {
        let n = nanos.max(0);
        Self {
            sec: (n / 1_000_000_000).min(i64::from(i32::MAX)) as i32,
            nanosec: (n % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds after the clock's zero.
    pub fn to_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// Seconds after the clock's zero (for display; times are compared in nanoseconds).
    pub fn to_secs(self) -> f64 {
        self.to_nanos() as f64 * 1e-9
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Time of the data.
    pub stamp: Time,
    /// Coordinate frame (empty for joint-space data).
    pub frame_id: String,
}

/// `sensor_msgs/msg/JointState`: per named joint, position (rad), velocity (rad/s) and effort
/// (N m). Any of the three arrays may be empty; a non-empty one has one value per name.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp and frame.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, rad.
    pub position: Vec<f64>,
    /// Velocities, rad/s.
    pub velocity: Vec<f64>,
    /// Efforts, N m.
    pub effort: Vec<f64>,
}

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

/// `std_msgs/msg/String`: the nodes' JSON status and latent-state messages.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text (JSON for the nodes' diagnostics).
    pub data: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_round_trips_nanoseconds() {
        for n in [0i64, 1, 999_999_999, 1_000_000_000, 75_250_000_001] {
            assert_eq!(Time::from_nanos(n).to_nanos(), n);
        }
        assert_eq!(Time::from_nanos(-5), Time::default());
        assert_eq!(
            Time::from_nanos(1_500_000_000),
            Time {
                sec: 1,
                nanosec: 500_000_000
            }
        );
    }
}
