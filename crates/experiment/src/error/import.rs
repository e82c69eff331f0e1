//! What can be wrong with a recording to import (room `jobs`, `import`, which re-exports it),
//! each error naming the file and the place.

use std::path::PathBuf;

/// Everything that stops an import; every variant names the input file (or the option) and
/// where in it the problem is (message number, CSV line, time in seconds from the start).
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The input file could not be read.
    #[error("{}: cannot read: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// The input is neither an MCAP file, a CSV file nor a rosbag2 folder holding one MCAP.
    #[error("{}: {reason}", .path.display())]
    Format {
        /// The input.
        path: PathBuf,
        /// Why it is not recognised.
        reason: String,
    },
    /// The MCAP reader refused the file (not an MCAP, truncated, corrupted, unsupported
    /// compression); the message names the file.
    #[error("cannot read the MCAP recording: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The reader's error.
        source: Box<hri_record::RecordError>,
    },
    /// The recording has no channel on the topic.
    #[error("{}: no channel '{topic}' (topics: {}); choose one with --topic", .path.display(),
        if .available.is_empty() { "none".to_owned() } else { .available.join(", ") })]
    NoTopic {
        /// The file.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// The topics the file has.
        available: Vec<String>,
    },
    /// The topic carries another message type (or another encoding) than
    /// `sensor_msgs/msg/JointState` in CDR.
    #[error("{}: topic '{topic}' carries {found}, not sensor_msgs/msg/JointState in CDR", .path.display())]
    WrongType {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its schema and encodings.
        found: String,
    },
    /// The topic or the CSV has no samples.
    #[error("{}: no samples ({what})", .path.display())]
    Empty {
        /// The file.
        path: PathBuf,
        /// The topic or "no data rows".
        what: String,
    },
    /// A message or row does not have the expected structure.
    #[error("{}: {at}: {reason}", .path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// Message number (1-based, on the topic) or CSV line.
        at: String,
        /// What is wrong.
        reason: String,
    },
    /// A selected joint appears in no message (no column of the CSV).
    #[error("{}: missing joint '{joint}': no sample names it (names seen: {}); select joints with --joints or check the robot", .path.display(),
        if .seen.is_empty() { "none".to_owned() } else { .seen.join(", ") })]
    MissingJoint {
        /// The file.
        path: PathBuf,
        /// The joint.
        joint: String,
        /// The joint names the file has, sorted.
        seen: Vec<String>,
    },
    /// A joint's time does not increase from one sample to the next.
    #[error("{}: {at}: non-monotonic time: {what} at {time:.6} s, after a sample at {previous:.6} s (times must increase; {hint})", .path.display())]
    NonMonotonic {
        /// The file.
        path: PathBuf,
        /// The joint (`joint 'name'`) or `the time column`.
        what: String,
        /// Message number or CSV line of the offending sample.
        at: String,
        /// Its time, s from the start.
        time: f64,
        /// The previous sample's time, s from the start.
        previous: f64,
        /// What to try.
        hint: String,
    },
    /// A NaN or infinite value (angle or time).
    #[error("{}: {at}: {what} is {text}, not a finite number", .path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// Message number or CSV line.
        at: String,
        /// The joint or the time.
        what: String,
        /// The value as read.
        text: String,
    },
    /// A CSV cell is not a number.
    #[error("{}: line {line}, column {column} ({what}): '{text}' is not a number", .path.display())]
    NotANumber {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// 1-based column.
        column: usize,
        /// The column's name.
        what: String,
        /// The cell.
        text: String,
    },
    /// Two samples of a joint inside a segment are further apart than `--max-gap`.
    #[error("{}: gap of {gap:.3} s in joint '{joint}' between {from:.6} s and {to:.6} s, inside segment '{segment}' ({start} s to {end} s); the limit is --max-gap {max_gap} s", .path.display())]
    Gap {
        /// The file.
        path: PathBuf,
        /// The joint.
        joint: String,
        /// The segment's name.
        segment: String,
        /// Segment start, s.
        start: f64,
        /// Segment end, s.
        end: f64,
        /// Time of the sample before the gap, s.
        from: f64,
        /// Time of the sample after it, s.
        to: f64,
        /// Its length, s.
        gap: f64,
        /// The limit, s.
        max_gap: f64,
    },
    /// A segment reaches outside the recording (or outside a joint's samples).
    #[error("{}: segment '{segment}' ({start} s to {end} s) is outside the recording: {reason}", .path.display())]
    SegmentOutside {
        /// The file.
        path: PathBuf,
        /// The segment's name.
        segment: String,
        /// Its start, s.
        start: f64,
        /// Its end, s.
        end: f64,
        /// What it misses.
        reason: String,
    },
    /// A segment resamples to fewer steps than a data set needs.
    #[error("{}: segment '{segment}' ({start} s to {end} s) gives {steps} step(s) at {rate_hz} Hz; a sequence needs at least {min}", .path.display())]
    TooFewSamples {
        /// The file.
        path: PathBuf,
        /// The segment's name.
        segment: String,
        /// Its start, s.
        start: f64,
        /// Its end, s.
        end: f64,
        /// The steps it gives.
        steps: usize,
        /// The rate, Hz.
        rate_hz: f64,
        /// The minimum ([`hri_sim::data::dataset::MIN_STEPS`]).
        min: usize,
    },
    /// A resampled angle is outside the robot description's limits (without `--clamp`).
    #[error("{}: joint '{joint}' is {value} rad at {time:.6} s (segment '{segment}'), outside the robot's limits [{min}, {max}] rad; check the joint names and units (radians) or pass --clamp", .path.display())]
    OutOfLimits {
        /// The file.
        path: PathBuf,
        /// The joint.
        joint: String,
        /// The segment's name.
        segment: String,
        /// The time of the step, s from the start.
        time: f64,
        /// The angle, rad.
        value: f64,
        /// Lower limit, rad.
        min: f64,
        /// Upper limit, rad.
        max: f64,
    },
    /// The segments give sequences of different lengths (a data set's are all equal).
    #[error("{}: the segments give sequences of different lengths ({}); give segments of equal duration or pass --trim to cut all to the shortest", .path.display(), .lengths.join(", "))]
    UnequalLengths {
        /// The file.
        path: PathBuf,
        /// `name: steps` per segment.
        lengths: Vec<String>,
    },
    /// A command-line value is out of range or inconsistent (segments, markers, names, rate,
    /// joints).
    #[error("{option} {value}: {why}")]
    Option {
        /// The option, e.g. `--segment`.
        option: String,
        /// Its value.
        value: String,
        /// The rule it breaks.
        why: String,
    },
    /// The output directory holds a data set already (without `--force`).
    #[error("{}: holds a data set already (manifest.toml); choose another --out or pass --force", .dir.display())]
    OutputExists {
        /// The output directory.
        dir: PathBuf,
    },
    /// Reading the file would need more memory than the limit ([`hri_sim::io::memory`]).
    #[error("{}: {source}", .path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// The estimate and the limit.
        source: hri_sim::io::memory::MemoryError,
    },
    /// The data set could not be built or written.
    #[error(transparent)]
    Dataset(Box<hri_sim::data::dataset::DatasetError>),
}

impl From<hri_sim::data::dataset::DatasetError> for ImportError {
    fn from(e: hri_sim::data::dataset::DatasetError) -> Self {
        ImportError::Dataset(Box::new(e))
    }
}

impl ImportError {
    /// An [`ImportError::Option`].
    pub(crate) fn option(option: &str, value: impl ToString, why: impl Into<String>) -> Self {
        ImportError::Option {
            option: option.to_owned(),
            value: value.to_string(),
            why: why.into(),
        }
    }
}
