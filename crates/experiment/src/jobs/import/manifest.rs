//! `manifest.json`: where an imported data set came from and how it was made (beside the data
//! set's own `manifest.toml`).

use serde::{Deserialize, Serialize};

/// File name of the provenance manifest inside the data-set directory.
pub const MANIFEST_JSON: &str = "manifest.json";

/// The interpolation, as the manifest states it.
pub const INTERPOLATION: &str =
    "linear between the two neighbouring samples of each joint (a sample's own time gives its value)";

/// 64-bit FNV-1a of `bytes` (the input's fingerprint; stable across platforms).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The input file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputInfo {
    /// The path as given (a rosbag2 folder resolves to its MCAP file).
    pub path: String,
    /// `mcap` or `csv`.
    pub format: String,
    /// Size, bytes.
    pub bytes: u64,
    /// FNV-1a 64 of its bytes, 16 hex digits.
    pub fnv1a64: String,
    /// Messages on the topic (MCAP) or data rows (CSV).
    pub samples: usize,
}

/// One segment and the sequence it became.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegmentInfo {
    /// Label of the sequence.
    pub name: String,
    /// Its CSV file.
    pub file: String,
    /// Start, s from the recording's start.
    pub start_s: f64,
    /// End, s from the recording's start.
    pub end_s: f64,
    /// Network steps of the sequence (after `--trim`).
    pub steps: usize,
    /// Steps the segment gave before `--trim`.
    pub steps_before_trim: usize,
    /// Angles clamped to the limits (`--clamp`).
    pub clamped: usize,
}

/// The joints and the robot they come from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointInfo {
    /// Name.
    pub name: String,
    /// Lower limit of the softmax code, rad.
    pub min_rad: f64,
    /// Upper limit, rad.
    pub max_rad: f64,
}

/// The content of `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImportManifest {
    /// `cargo xtask import` (`experiment::jobs::import`).
    pub tool: String,
    /// The crate version.
    pub tool_version: String,
    /// The command line, as given.
    pub command_line: Vec<String>,
    /// The input.
    pub input: InputInfo,
    /// The topic (MCAP) or `null` (CSV).
    pub topic: Option<String>,
    /// The time of a sample: `log` (MCAP log time), `header` (`header.stamp`) or `csv`
    /// (the time column, seconds).
    pub time_base: String,
    /// The origin of the segments' times: the first sample, as an absolute time (ns since the
    /// epoch for MCAP; the time column's value for CSV).
    pub origin: String,
    /// The robot description the joints and limits come from.
    pub robot: String,
    /// Recorded names mapped to the robot's (`recorded=robot`).
    pub rename: Vec<String>,
    /// The joints in column order, with their limits.
    pub joints: Vec<JointInfo>,
    /// Network rate, Hz.
    pub rate_hz: f64,
    /// How the samples are resampled ([`INTERPOLATION`]).
    pub interpolation: String,
    /// The longest gap allowed inside a segment, s.
    pub max_gap_s: f64,
    /// Whether angles outside the limits were clamped (else they are errors).
    pub clamp: bool,
    /// Whether the sequences were cut to the shortest.
    pub trim: bool,
    /// The segmentation as given: `whole`, `ranges` or `markers`.
    pub segmentation: String,
    /// The segments.
    pub segments: Vec<SegmentInfo>,
}

#[cfg(test)]
mod tests {
    use super::fnv1a64;

    #[test]
    fn fnv1a64_known_values() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
    }
}
