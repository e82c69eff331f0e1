//! `cargo xtask import`: a recording's JointState stream (MCAP) or a CSV with a time column
//! into a data set (`experiment::jobs::import`; docs/robots.md, "Importing demonstrations").

use std::path::PathBuf;

use clap::Args;
use experiment::jobs::import::{self, ImportConfig, Segment, Segmentation, TimeBase};
use torobo_model::RobotDescription;

use crate::Res;

/// Arguments of `cargo xtask import`.
#[derive(Args)]
pub struct ImportArgs {
    /// The recording: an `.mcap` file (rosbag2's or the project's), a rosbag2 folder holding
    /// one, or a `.csv` with a header `time,<joint>,...` (time in s, angles in rad).
    #[arg(long)]
    input: PathBuf,
    /// The data-set directory to write (CSVs, manifest.toml, manifest.json).
    #[arg(long)]
    out: PathBuf,
    /// The robot: `torobo` (bundled) or a description TOML (docs/robots.md); its learned
    /// joints and softmax limits are the data set's.
    #[arg(long, default_value = "torobo")]
    robot: String,
    /// Only these joints, in this order (names of the robot's joints; default: its learned
    /// joints).
    #[arg(long, value_delimiter = ',')]
    joints: Option<Vec<String>>,
    /// A joint the recording names otherwise: RECORDED=ROBOT (e.g. `joint1=left_arm/joint_1`);
    /// repeat for more.
    #[arg(long, value_name = "RECORDED=ROBOT", value_parser = parse_rename)]
    rename: Vec<(String, String)>,
    /// The `sensor_msgs/msg/JointState` topic (MCAP).
    #[arg(long, default_value = import::DEFAULT_TOPIC)]
    topic: String,
    /// Sample times: `log` (MCAP log time, when the recorder got the message) or `header`
    /// (header.stamp, when the driver sampled).
    #[arg(long, default_value = "log")]
    time: TimeBase,
    /// A segment START:END, s from the recording's first sample; repeat for more (one
    /// sequence each).
    #[arg(long = "segment", value_name = "START:END", conflicts_with = "markers")]
    segments: Vec<Segment>,
    /// Cut points, s from the start (comma-separated): the segments run between consecutive
    /// markers.
    #[arg(long, value_delimiter = ',', value_name = "T1,T2,...")]
    markers: Option<Vec<f64>>,
    /// The sequences' labels, one per segment (comma-separated; default A, B, C, ...).
    #[arg(long, value_delimiter = ',')]
    names: Option<Vec<String>>,
    /// The data set's name (default: the output directory's name).
    #[arg(long)]
    name: Option<String>,
    /// Network rate, Hz (spec section 6: 4).
    #[arg(long, default_value_t = experiment::paper::NETWORK_HZ)]
    rate: f64,
    /// The longest gap between a joint's samples inside a segment, s (default: two network
    /// periods).
    #[arg(long)]
    max_gap: Option<f64>,
    /// Clamp angles outside the robot's limits (default: they are errors).
    #[arg(long)]
    clamp: bool,
    /// Cut every sequence to the shortest (a data set's sequences have equal lengths).
    #[arg(long)]
    trim: bool,
    /// Overwrite a data set in --out.
    #[arg(long)]
    force: bool,
}

/// `RECORDED=ROBOT`.
fn parse_rename(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((a, b)) if !a.is_empty() && !b.is_empty() => Ok((a.to_owned(), b.to_owned())),
        _ => Err(format!("'{s}': expected RECORDED=ROBOT (two joint names)")),
    }
}

/// The robot of `--robot`: the bundled Torobo or a description file.
fn robot(arg: &str) -> Result<RobotDescription, Box<dyn std::error::Error>> {
    if arg == "torobo" {
        return Ok(RobotDescription::torobo());
    }
    Ok(RobotDescription::from_file(arg)?)
}

/// Runs `cargo xtask import`.
pub fn main(a: ImportArgs) -> Res {
    let robot = robot(&a.robot)?;
    let mut cfg = ImportConfig::new(&a.input, &a.out, &robot);
    cfg.joints = import::select_joints(&robot, a.joints.as_deref())?;
    cfg.rename = a.rename;
    cfg.topic = a.topic;
    cfg.time_base = a.time;
    cfg.segmentation = match (a.segments.is_empty(), a.markers) {
        (false, _) => Segmentation::Ranges(a.segments),
        (true, Some(m)) => Segmentation::Markers(m),
        (true, None) => Segmentation::Whole,
    };
    cfg.names = a.names;
    cfg.name = a.name;
    cfg.rate_hz = a.rate;
    cfg.max_gap_s = a.max_gap;
    cfg.clamp = a.clamp;
    cfg.trim = a.trim;
    cfg.force = a.force;
    cfg.command_line = std::env::args().collect();
    let report = import::import(&cfg)?;
    print!("{report}");
    println!("wrote {}", a.out.display());
    Ok(())
}
