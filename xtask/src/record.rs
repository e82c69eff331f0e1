//! The `--record DIR` and `--record-trials SEL` flags of the studies (docs/recordings.md).

use std::path::PathBuf;

use clap::Args;
use experiment::sim::record::{RecordPlan, TrialSelection};

/// Recording flags shared by the studies.
#[derive(Args, Clone, Debug)]
pub struct RecordArgs {
    /// Record every selected trial as an MCAP file (ROS 2 messages) into DIR.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Which trials to record: `all` (default) or a comma-separated list of
    /// `[PROFILE/]PAIR[:TRIAL]`, e.g. `BC:3`, `mod/AB`, `flex/CA:0` (0: the playback simulation).
    #[arg(long, value_name = "SEL", requires = "record")]
    pub record_trials: Option<String>,
    /// Write each recording as a rosbag2 directory (`NAME/NAME_0.mcap` and
    /// `NAME/metadata.yaml`) that `ros2 bag info/play` and `rosbags` open.
    #[arg(long, requires = "record")]
    pub record_bag: bool,
    /// Start of the recordings' clock: `now` (the wall clock when the command starts) or ns
    /// since the Unix epoch (`0`: times from each trial's start, the same bytes on every run).
    #[arg(long, value_name = "NS", default_value = "now", value_parser = parse_start, requires = "record")]
    pub record_start: u64,
    /// Write the servo-rate streams (`/joint_states`, the human's wrenches; 1 kHz) at every
    /// N-th servo tick only (10: 100 Hz), `/tf` every 10 of those; the network- and
    /// controller-rate channels are kept whole.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..), requires = "record")]
    pub record_every: u32,
}

fn parse_start(s: &str) -> Result<u64, String> {
    match s {
        "now" => Ok(hri_record::now_ns()),
        n => n
            .parse()
            .map_err(|_| format!("{n:?}: `now` or whole ns since the Unix epoch")),
    }
}

impl RecordArgs {
    /// The recording plan, if `--record` was given.
    pub fn plan(&self) -> Result<Option<RecordPlan>, Box<dyn std::error::Error>> {
        let Some(dir) = &self.record else {
            return Ok(None);
        };
        let select = match &self.record_trials {
            Some(s) => TrialSelection::parse(s)?,
            None => TrialSelection::all(),
        };
        let mut plan = RecordPlan::new(dir, select);
        plan.config.start_ns = self.record_start;
        plan.config.rosbag2 = self.record_bag;
        plan.config.servo_every = self.record_every;
        Ok(Some(plan))
    }
}
