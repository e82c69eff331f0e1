//! The ROS 2 message types a recording carries, as plain serde structs whose field order is the
//! `.msg` field order, so that [`encode_cdr`] produces the bytes a ROS 2 node publishes (CDR,
//! little endian, with the 4-byte encapsulation header), and their `ros2msg` schema texts (the
//! message definition followed by every dependency, as rosbag2 writes them into MCAP).
//!
//! The module depends on nothing but serde and `cdr-encoding`, so a ROS 2 node (`ros2-client`,
//! which serialises with the same crate) can reuse the structs as they are.

use byteorder::LittleEndian;
use serde::{Deserialize, Serialize};

/// The CDR encapsulation header of a little-endian plain-CDR payload (`CDR_LE`).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A ROS 2 message type: its name and its complete `ros2msg` definition.
pub trait RosMessage: Serialize + for<'de> Deserialize<'de> {
    /// The type name as ROS 2 spells it, e.g. `sensor_msgs/msg/JointState`.
    const TYPE_NAME: &'static str;
    /// The complete message definition in `ros2msg` form: this type's fields, then each
    /// dependency after a line of 80 `=` and a `MSG: pkg/Type` line.
    fn definition() -> String;
}

/// Errors of CDR encoding and decoding.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// The serialiser failed (a sequence of unknown length; does not happen with these types).
    #[error("CDR encoding of {type_name}: {msg}")]
    Encode {
        /// The message type.
        type_name: &'static str,
        /// The serialiser's message.
        msg: String,
    },
    /// The payload is not a little-endian CDR message of the type.
    #[error("CDR decoding of {type_name}: {msg}")]
    Decode {
        /// The message type.
        type_name: &'static str,
        /// What is wrong.
        msg: String,
    },
}

/// Encodes `msg` into `out` (cleared first): the `CDR_LE` header, then the CDR body, whose
/// alignment counts from the end of the header as ROS 2's serialiser does. Reusing `out`
/// avoids an allocation per message.
pub fn encode_cdr<T: RosMessage>(msg: &T, out: &mut Vec<u8>) -> Result<(), CdrError> {
    out.clear();
    append_cdr(msg, out)
}

/// [`encode_cdr`] appending to `out` instead of clearing it (the payload's alignment counts
/// from its own start, wherever it lands in `out`).
pub fn append_cdr<T: RosMessage>(msg: &T, out: &mut Vec<u8>) -> Result<(), CdrError> {
    out.extend_from_slice(&CDR_LE_HEADER);
    cdr_encoding::to_writer::<T, LittleEndian, _>(&mut *out, msg).map_err(|e| CdrError::Encode {
        type_name: T::TYPE_NAME,
        msg: e.to_string(),
    })
}

/// A `sensor_msgs/msg/JointState` stream with a fixed frame and joint names, encoded with
/// those cached: [`JointStateCdr::append`] gives the bytes [`append_cdr`] gives for the same
/// message without serialising the names again (a recording at 1 kHz pays for its numbers
/// only).
#[derive(Clone, Debug)]
pub struct JointStateCdr {
    /// The body from `header.frame_id` to the end of `name` (it starts at body offset 8).
    fixed: Vec<u8>,
}

fn pad_to(out: &mut Vec<u8>, body_start: usize, align: usize) {
    let off = (out.len() - body_start) % align;
    if off != 0 {
        out.resize(out.len() + align - off, 0);
    }
}

fn put_string(out: &mut Vec<u8>, body_start: usize, s: &str) {
    pad_to(out, body_start, 4);
    out.extend_from_slice(&(s.len() as u32 + 1).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
    out.push(0);
}

impl JointStateCdr {
    /// The encoder of messages in frame `frame_id` naming `names`.
    pub fn new(frame_id: &str, names: &[String]) -> JointStateCdr {
        // Built at body offset 8 (after the stamp): alignment is relative to the body, so
        // start the scratch with 8 placeholder bytes and drop them.
        let mut b = vec![0u8; 8];
        put_string(&mut b, 0, frame_id);
        pad_to(&mut b, 0, 4);
        b.extend_from_slice(&(names.len() as u32).to_le_bytes());
        for n in names {
            put_string(&mut b, 0, n);
        }
        JointStateCdr {
            fixed: b.split_off(8),
        }
    }

    /// Appends the payload (header and body) of the message stamped `stamp` with these
    /// positions (rad), velocities (rad/s) and efforts (N m); any of them may be empty.
    pub fn append(
        &self,
        stamp: Time,
        position: &[f64],
        velocity: &[f64],
        effort: &[f64],
        out: &mut Vec<u8>,
    ) {
        out.extend_from_slice(&CDR_LE_HEADER);
        let body = out.len();
        out.extend_from_slice(&stamp.sec.to_le_bytes());
        out.extend_from_slice(&stamp.nanosec.to_le_bytes());
        out.extend_from_slice(&self.fixed);
        for v in [position, velocity, effort] {
            pad_to(out, body, 4);
            out.extend_from_slice(&(v.len() as u32).to_le_bytes());
            if !v.is_empty() {
                pad_to(out, body, 8);
                for x in v {
                    out.extend_from_slice(&x.to_le_bytes());
                }
            }
        }
    }
}

/// Decodes a payload written by [`encode_cdr`] (or by any ROS 2 node in little endian).
pub fn decode_cdr<T: RosMessage>(bytes: &[u8]) -> Result<T, CdrError> {
    let err = |msg: String| CdrError::Decode {
        type_name: T::TYPE_NAME,
        msg,
    };
    if bytes.len() < 4 {
        return Err(err(format!(
            "{} bytes, shorter than the encapsulation header",
            bytes.len()
        )));
    }
    if bytes[..2] != CDR_LE_HEADER[..2] {
        return Err(err(format!(
            "encapsulation {:02x}{:02x} is not CDR_LE (0001)",
            bytes[0], bytes[1]
        )));
    }
    cdr_encoding::from_bytes::<T, LittleEndian>(&bytes[4..])
        .map(|(v, _)| v)
        .map_err(|e| err(e.to_string()))
}

const SEP: &str =
    "================================================================================\n";

/// Concatenates a top-level definition and its dependencies in `ros2msg` form.
fn complete(top: &str, deps: &[(&str, &str)]) -> String {
    let mut s = String::from(top);
    for (name, def) in deps {
        s.push('\n');
        s.push_str(SEP);
        s.push_str("MSG: ");
        s.push_str(name);
        s.push('\n');
        s.push_str(def);
    }
    s
}

const TIME_DEF: &str = "int32 sec\nuint32 nanosec\n";
const HEADER_DEF: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const VECTOR3_DEF: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION_DEF: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const WRENCH_DEF: &str = "Vector3  force\nVector3  torque\n";
const TRANSFORM_DEF: &str = "Vector3 translation\nQuaternion rotation\n";
const TRANSFORM_STAMPED_DEF: &str =
    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n";

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds (of the ROS clock). The one
/// definition of the workspace: the ROS 2 nodes (`hri_ros2::msg`) re-export it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds within the second, `0..1e9`.
    pub nanosec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after the epoch (saturating at `i32::MAX` seconds).
    pub fn from_nanos(ns: u64) -> Time {
        Time {
            sec: (ns / 1_000_000_000).min(i32::MAX as u64) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the epoch (negative seconds count as 0).
    pub fn nanos(&self) -> u64 {
        self.sec.max(0) as u64 * 1_000_000_000 + self.nanosec as u64
    }

    /// The time `nanos` ns after the clock's zero, from a signed count (negative values
    /// saturate at zero, seconds at `i32::MAX`).
    pub fn from_signed_nanos(nanos: i64) -> Time {
        Time::from_nanos(nanos.max(0) as u64)
    }

    /// Nanoseconds after the clock's zero, signed (a negative `sec` gives a negative count).
    pub fn to_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// Seconds after the clock's zero (for display; times are compared in nanoseconds).
    pub fn to_secs(self) -> f64 {
        self.to_nanos() as f64 * 1e-9
    }
}

/// `std_msgs/msg/Header`: stamp and frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Time of the data.
    pub stamp: Time,
    /// Coordinate frame of the data.
    pub frame_id: String,
}

/// `sensor_msgs/msg/JointState`: names and, per name, position (rad), velocity (rad/s) and
/// effort (N m); a field may be empty.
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

impl RosMessage for JointState {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/JointState";
    fn definition() -> String {
        complete(
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
            &[
                ("std_msgs/Header", HEADER_DEF),
                ("builtin_interfaces/Time", TIME_DEF),
            ],
        )
    }
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl Vector3 {
    /// From an array `[x, y, z]`.
    pub fn from_array(v: [f64; 3]) -> Vector3 {
        Vector3 {
            x: v[0],
            y: v[1],
            z: v[2],
        }
    }
}

/// `geometry_msgs/msg/Wrench`: force (N) and torque (N m).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3,
    /// Torque, N m.
    pub torque: Vector3,
}

/// `geometry_msgs/msg/WrenchStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WrenchStamped {
    /// Stamp and frame of the axes.
    pub header: Header,
    /// The wrench.
    pub wrench: Wrench,
}

impl RosMessage for WrenchStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/WrenchStamped";
    fn definition() -> String {
        complete(
            "std_msgs/Header header\nWrench wrench\n",
            &[
                ("std_msgs/Header", HEADER_DEF),
                ("builtin_interfaces/Time", TIME_DEF),
                ("geometry_msgs/Wrench", WRENCH_DEF),
                ("geometry_msgs/Vector3", VECTOR3_DEF),
            ],
        )
    }
}

/// `geometry_msgs/msg/Quaternion` (x, y, z, w).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Transform`: translation (m) and rotation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation, m.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: the pose of `child_frame_id` in `header.frame_id`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// The child's pose in the parent.
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`: a batch of transforms.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

impl RosMessage for TFMessage {
    const TYPE_NAME: &'static str = "tf2_msgs/msg/TFMessage";
    fn definition() -> String {
        complete(
            "geometry_msgs/TransformStamped[] transforms\n",
            &[
                ("geometry_msgs/TransformStamped", TRANSFORM_STAMPED_DEF),
                ("std_msgs/Header", HEADER_DEF),
                ("builtin_interfaces/Time", TIME_DEF),
                ("geometry_msgs/Transform", TRANSFORM_DEF),
                ("geometry_msgs/Vector3", VECTOR3_DEF),
                ("geometry_msgs/Quaternion", QUATERNION_DEF),
            ],
        )
    }
}

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}

impl RosMessage for StringMsg {
    const TYPE_NAME: &'static str = "std_msgs/msg/String";
    fn definition() -> String {
        "string data\n".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn string_bytes_are_ros2s() {
        // std_msgs/String "hi": header, u32 length 3 (with the NUL), 'h' 'i' NUL.
        let mut out = Vec::new();
        encode_cdr(&StringMsg { data: "hi".into() }, &mut out).unwrap();
        assert_eq!(out, [0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
    }

    #[test]
    fn f64_alignment_counts_from_the_body() {
        // Header {sec 1, nanosec 2, frame "" } = 4 + 4 + 4 (len 1) + 1 (NUL) = 13 bytes; then
        // name: [] (u32 at 16 after 3 padding bytes), position: [1.0] -> u32 count at 20, the
        // f64 aligned to 24 (body offset), i.e. buffer offset 28.
        let js = JointState {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: String::new(),
            },
            name: vec![],
            position: vec![1.0],
            velocity: vec![],
            effort: vec![],
        };
        let mut out = Vec::new();
        encode_cdr(&js, &mut out).unwrap();
        assert_eq!(&out[4 + 20..4 + 24], &[1, 0, 0, 0]);
        assert_eq!(&out[4 + 24..4 + 32], &1.0f64.to_le_bytes());
        let back: JointState = decode_cdr(&out).unwrap();
        assert_eq!(back, js);
    }

    #[test]
    fn cached_joint_states_equal_serdes_bytes() {
        // Odd and even name lengths, empty and full arrays, an empty frame: every padding case.
        let names: Vec<String> = ["a", "bb", "ccc", "dddd", "joint_5"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        for frame in ["", "w", "base_link"] {
            for k in 0..=names.len() {
                let n = &names[..k];
                let enc = JointStateCdr::new(frame, n);
                let vals: Vec<f64> = (0..k).map(|i| i as f64 * 0.25 - 1.0).collect();
                let arrays: [&[f64]; 3] = [&vals, &[], &vals];
                for shift in 0..3 {
                    let (p, v, e) = (
                        arrays[shift],
                        arrays[(shift + 1) % 3],
                        arrays[(shift + 2) % 3],
                    );
                    let js = JointState {
                        header: Header {
                            stamp: Time {
                                sec: 7,
                                nanosec: 123,
                            },
                            frame_id: frame.to_string(),
                        },
                        name: n.to_vec(),
                        position: p.to_vec(),
                        velocity: v.to_vec(),
                        effort: e.to_vec(),
                    };
                    let mut want = vec![9u8; 3];
                    append_cdr(&js, &mut want).unwrap();
                    let mut got = vec![9u8; 3];
                    enc.append(js.header.stamp, p, v, e, &mut got);
                    assert_eq!(got, want, "frame {frame:?}, {k} names, shift {shift}");
                }
            }
        }
    }

    #[test]
    fn bad_payloads_are_errors() {
        assert!(decode_cdr::<StringMsg>(&[0, 1]).is_err());
        assert!(decode_cdr::<StringMsg>(&[0, 0, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]).is_err());
        assert!(decode_cdr::<JointState>(&[0, 1, 0, 0, 9]).is_err());
    }

    #[test]
    fn definitions_name_every_dependency() {
        let d = TFMessage::definition();
        for t in [
            "MSG: geometry_msgs/TransformStamped",
            "MSG: std_msgs/Header",
            "MSG: builtin_interfaces/Time",
            "MSG: geometry_msgs/Transform\n",
            "MSG: geometry_msgs/Vector3",
            "MSG: geometry_msgs/Quaternion",
        ] {
            assert!(d.contains(t), "{t} missing");
        }
        assert_eq!(Time::from_nanos(1_500_000_000).nanos(), 1_500_000_000);
        for n in [0i64, 1, 999_999_999, 1_000_000_000, 75_250_000_001] {
            assert_eq!(Time::from_signed_nanos(n).to_nanos(), n);
        }
        assert_eq!(Time::from_signed_nanos(-5), Time::default());
        assert_eq!(
            Time::from_signed_nanos(1_500_000_000),
            Time {
                sec: 1,
                nanosec: 500_000_000
            }
        );
    }
}
