//! Trial recordings a roboticist can open, and the robot drawn (`docs/recordings.md`).
//!
//! - [`msg`]: the ROS 2 message types of a recording (JointState, WrenchStamped, TFMessage,
//!   String) as serde structs, their CDR encoding and their `ros2msg` schema texts;
//! - [`writer`]: an MCAP file with ROS 2 channels and metadata, written atomically;
//! - [`bag`]: the `metadata.yaml` that makes a recording a rosbag2 directory;
//! - [`tf`]: the link tree's transforms from `torobo_model`'s forward kinematics;
//! - [`trial`]: one trial's channels (`/joint_states`, `/tf`, `/target`, `/tau_ext`, the
//!   human's wrenches, `/theta_net`, `/observer`, `/compliant_joints`, `/latent`,
//!   `/robot_description`);
//! - [`scan`]: a bounded MCAP reader (every size read from a file checked before it is used);
//! - [`read`]: reading a recording back (through [`scan`], CDR decoding);
//! - [`traj`]: trajectories to draw, from a recording or a CSV;
//! - [`draw`]: postures drawn as line segments in two views (PNG/SVG strips, animated GIF);
//! - [`live`]: the recordings streamed to Foxglove over its WebSocket protocol (`--live`).

#![warn(missing_docs)]

use std::path::PathBuf;

pub mod bag;
pub mod draw;
pub mod live;
pub mod msg;
pub mod read;
pub mod scan;
pub mod tf;
pub mod traj;
pub mod trial;
pub mod writer;

pub use live::LiveServer;
pub use msg::{append_cdr, decode_cdr, encode_cdr, JointStateCdr, RosMessage};
pub use tf::TfTree;
pub use trial::{now_ns, LatentSample, ObserverSample, RecordConfig, TrialRecorder};
pub use writer::McapFile;

/// Errors of recording, reading back and drawing; each names the file or the problem.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A file could not be created, written, read or renamed.
    #[error("{}: {msg}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The system's message.
        msg: String,
    },
    /// The MCAP library refused or failed.
    #[error("{}: MCAP: {msg}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The library's message.
        msg: String,
    },
    /// A message could not be encoded or decoded.
    #[error(transparent)]
    Cdr(#[from] msg::CdrError),
    /// A JSON payload could not be encoded.
    #[error("{topic}: JSON: {msg}")]
    Encode {
        /// Topic or channel.
        topic: String,
        /// What failed.
        msg: String,
    },
    /// The URDF does not parse or does not match the model.
    #[error("URDF: {msg}")]
    Urdf {
        /// What is wrong.
        msg: String,
    },
    /// A posture of the wrong length or with a non-finite angle.
    #[error("posture: {msg}")]
    Posture {
        /// What is wrong.
        msg: String,
    },
    /// Bad settings or inputs of the wrong shape.
    #[error("{msg}")]
    Config {
        /// What is wrong.
        msg: String,
    },
    /// A recording lacks what was asked of it, or has something malformed.
    #[error("{}: {msg}", path.display())]
    Content {
        /// The file.
        path: PathBuf,
        /// What is missing or malformed.
        msg: String,
    },
    /// The live server could not start, or a channel could not be advertised.
    #[error("live server {addr}: {msg}")]
    Live {
        /// The address asked for.
        addr: String,
        /// What failed.
        msg: String,
    },
    /// A figure or animation could not be rendered.
    #[error("{}: drawing: {msg}", path.display())]
    Draw {
        /// The output file.
        path: PathBuf,
        /// What failed.
        msg: String,
    },
}
