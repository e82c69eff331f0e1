//! Reading `sensor_msgs/msg/JointState` messages from an MCAP recording: rosbag2's files
//! (`ros2 bag record -s mcap /joint_states`: schema encoding `ros2msg`, message encoding
//! `cdr`, uncompressed or LZ4 chunks) and the project's own recordings (`hri-record`), through
//! the bounded reader [`hri_record::read::Recording`].

use std::path::Path;
use std::str::FromStr;

use hri_record::msg::JointState;
use hri_record::read::Recording;
use hri_record::RosMessage;

use super::track::{Track, Tracks};
use super::ImportError;

/// Which time of a message is its sample time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TimeBase {
    /// The MCAP log time: when the recorder received the message (rosbag2), or when the
    /// project's recorder wrote it (equal to the stamp there). The default: every message
    /// has one.
    #[default]
    Log,
    /// The message's `header.stamp`: when the driver sampled the joints (stamps that do not
    /// increase, as an unstamped publisher's zeros, are an error).
    Header,
}

impl TimeBase {
    /// `log` or `header`.
    pub fn as_str(self) -> &'static str {
        match self {
            TimeBase::Log => "log",
            TimeBase::Header => "header",
        }
    }
}

impl std::fmt::Display for TimeBase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for TimeBase {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "log" => Ok(TimeBase::Log),
            "header" => Ok(TimeBase::Header),
            other => Err(format!(
                "'{other}' is not a time base (log: the MCAP log time; header: header.stamp)"
            )),
        }
    }
}

/// What [`read_mcap`] found besides the tracks.
#[derive(Clone, Debug, PartialEq)]
pub struct McapInfo {
    /// Messages on the topic.
    pub messages: usize,
    /// The time origin (the first message's time in the chosen base), ns since the epoch.
    pub origin_ns: i128,
}

fn stamp_ns(m: &JointState) -> i128 {
    i128::from(m.header.stamp.sec) * 1_000_000_000 + i128::from(m.header.stamp.nanosec)
}

/// The tracks of the joints `names` on `topic` of the MCAP file `path`, times in seconds from
/// the first message on the topic (in `base`). Each message may name any subset of the joints
/// in any order; a message whose `position` does not match its `name` list, a joint named
/// twice in one message, a NaN angle or a time that does not increase for a joint (header
/// stamps left at zero included) is an error naming the message.
pub fn read_mcap(
    path: &Path,
    topic: &str,
    base: TimeBase,
    names: &[String],
) -> Result<(Vec<Track>, McapInfo), ImportError> {
    let mcap = |e: hri_record::RecordError| ImportError::Mcap {
        path: path.to_path_buf(),
        source: Box::new(e),
    };
    let rec = Recording::open(path).map_err(mcap)?;
    let channels = rec.channels().map_err(mcap)?;
    let on_topic: Vec<_> = channels.iter().filter(|c| c.topic == topic).collect();
    if on_topic.is_empty() {
        return Err(ImportError::NoTopic {
            path: path.to_path_buf(),
            topic: topic.to_owned(),
            available: channels.iter().map(|c| c.topic.clone()).collect(),
        });
    }
    if let Some(c) = on_topic
        .iter()
        .find(|c| c.schema != JointState::TYPE_NAME || c.message_encoding != "cdr")
    {
        return Err(ImportError::WrongType {
            path: path.to_path_buf(),
            topic: topic.to_owned(),
            found: format!(
                "'{}' ({} schema, {} messages)",
                c.schema, c.schema_encoding, c.message_encoding
            ),
        });
    }
    let msgs = rec.messages::<JointState>(topic).map_err(mcap)?;
    if msgs.is_empty() {
        return Err(ImportError::Empty {
            path: path.to_path_buf(),
            what: format!("no message on '{topic}'"),
        });
    }
    let time_ns = |(log, m): &(u64, JointState)| match base {
        TimeBase::Log => i128::from(*log),
        TimeBase::Header => stamp_ns(m),
    };
    let origin = time_ns(&msgs[0]);
    let hint = match base {
        TimeBase::Header => "the header stamps of this file do not increase (a publisher that \
                             does not stamp its messages leaves them all zero); try --time log"
            .to_owned(),
        TimeBase::Log => "the log times of this file do not increase; try --time header".to_owned(),
    };
    let mut tracks = Tracks::new(path, names, &hint);
    for (k, msg) in msgs.iter().enumerate() {
        let at = || format!("message {} on '{topic}'", k + 1);
        let m = &msg.1;
        if m.position.len() != m.name.len() {
            return Err(ImportError::Malformed {
                path: path.to_path_buf(),
                at: at(),
                reason: format!("{} names but {} positions", m.name.len(), m.position.len()),
            });
        }
        for (i, n) in m.name.iter().enumerate() {
            if m.name[..i].contains(n) {
                return Err(ImportError::Malformed {
                    path: path.to_path_buf(),
                    at: at(),
                    reason: format!("joint '{n}' is named twice"),
                });
            }
        }
        // divided, not multiplied by 1e-9: the nearest f64 to the seconds (7.5 s is 7.5)
        let t = (time_ns(msg) - origin) as f64 / 1e9;
        for (n, &v) in m.name.iter().zip(&m.position) {
            let at = || format!("message {} on '{topic}' ({t:.6} s)", k + 1);
            tracks.push(n, t, v, &at)?;
        }
    }
    Ok((
        tracks.finish()?,
        McapInfo {
            messages: msgs.len(),
            origin_ns: origin,
        },
    ))
}
