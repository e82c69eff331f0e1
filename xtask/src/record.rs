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
        Ok(Some(RecordPlan::new(dir, select)))
    }
}
