//! A recording as a rosbag2 directory: the `metadata.yaml` beside the MCAP file that
//! `ros2 bag info/play` and the `rosbags` library look for (rosbag2's metadata version 5, the
//! newest that ROS 2 Humble reads; later distributions read it too).

use std::fmt::Write;
use std::path::Path;

use crate::writer::{QOS_LATCHED, QOS_VOLATILE};

/// A topic of a bag with its message count.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicCount {
    /// Topic name.
    pub topic: &'static str,
    /// ROS 2 type (`sensor_msgs/msg/JointState`).
    pub ty: &'static str,
    /// Offered with transient-local durability (a latched topic).
    pub latched: bool,
    /// Messages on the topic.
    pub count: u64,
}

/// A YAML double-quoted scalar.
fn quoted(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// The `metadata.yaml` of a bag whose one file is `file` (its name is written, the bag's
/// files are relative to its directory), with log times from `start_ns` to `end_ns` (ns since
/// the Unix epoch) and these topics.
pub fn metadata_yaml(file: &Path, start_ns: u64, end_ns: u64, topics: &[TopicCount]) -> String {
    let name = file
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().to_string());
    let total: u64 = topics.iter().map(|t| t.count).sum();
    let duration = end_ns.saturating_sub(start_ns);
    let mut y = String::new();
    let w = &mut y;
    // Writing to a String cannot fail.
    let _ = writeln!(w, "rosbag2_bagfile_information:");
    let _ = writeln!(w, "  version: 5");
    let _ = writeln!(w, "  storage_identifier: mcap");
    let _ = writeln!(w, "  duration:\n    nanoseconds: {duration}");
    let _ = writeln!(
        w,
        "  starting_time:\n    nanoseconds_since_epoch: {start_ns}"
    );
    let _ = writeln!(w, "  message_count: {total}");
    let _ = writeln!(w, "  topics_with_message_count:");
    for t in topics {
        let qos = if t.latched { QOS_LATCHED } else { QOS_VOLATILE };
        let _ = writeln!(w, "    - topic_metadata:");
        let _ = writeln!(w, "        name: {}", t.topic);
        let _ = writeln!(w, "        type: {}", t.ty);
        let _ = writeln!(w, "        serialization_format: cdr");
        let _ = writeln!(w, "        offered_qos_profiles: {}", quoted(qos));
        let _ = writeln!(w, "      message_count: {}", t.count);
    }
    let _ = writeln!(w, "  compression_format: \"\"");
    let _ = writeln!(w, "  compression_mode: \"\"");
    let _ = writeln!(w, "  relative_file_paths:\n    - {name}");
    let _ = writeln!(w, "  files:\n    - path: {name}");
    let _ = writeln!(
        w,
        "      starting_time:\n        nanoseconds_since_epoch: {start_ns}"
    );
    let _ = writeln!(w, "      duration:\n        nanoseconds: {duration}");
    let _ = writeln!(w, "      message_count: {total}");
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_yaml_lists_the_file_topics_and_counts() {
        let topics = [
            TopicCount {
                topic: "/robot_description",
                ty: "std_msgs/msg/String",
                latched: true,
                count: 1,
            },
            TopicCount {
                topic: "/joint_states",
                ty: "sensor_msgs/msg/JointState",
                latched: false,
                count: 300,
            },
        ];
        let y = metadata_yaml(Path::new("/x/trial/trial_0.mcap"), 5, 1005, &topics);
        assert!(y.starts_with("rosbag2_bagfile_information:\n  version: 5\n"));
        assert!(y.contains("  message_count: 301\n"));
        assert!(y.contains("    nanoseconds: 1000\n"));
        assert!(y.contains("  relative_file_paths:\n    - trial_0.mcap\n"));
        assert!(y.contains("        name: /joint_states\n"));
        assert!(y.contains("durability: 1\\n"), "latched QoS");
        assert_eq!(quoted("a\"b\\c\nd"), "\"a\\\"b\\\\c\\nd\"");
    }
}
