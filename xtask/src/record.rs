//! The `--record DIR`, `--record-trials SEL` and `--live HOST:PORT` flags of the studies
//! (docs/recordings.md).

use std::path::PathBuf;
use std::sync::Arc;

use clap::Args;
use experiment::sim::record::{RecordPlan, TrialSelection};

/// Recording flags shared by the studies.
#[derive(Args, Clone, Debug)]
pub struct RecordArgs {
    /// Record every selected trial as an MCAP file (ROS 2 messages) into DIR.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Which trials to record (and stream with --live): `all` (default) or a comma-separated
    /// list of `[PROFILE/]PAIR[:TRIAL]`, e.g. `BC:3`, `mod/AB`, `flex/CA:0` (0: the playback
    /// simulation).
    #[arg(long, value_name = "SEL")]
    pub record_trials: Option<String>,
    /// Stream the recorded trials live on HOST:PORT over the Foxglove WebSocket protocol (open
    /// `ws://HOST:PORT` in Foxglove); without --record the recordings go to a temporary folder
    /// removed at the end.
    #[arg(long, value_name = "HOST:PORT")]
    pub live: Option<String>,
    /// With --live: wait up to SECS for a viewer to connect before the first trial.
    #[arg(long, value_name = "SECS", default_value_t = 0.0, requires = "live")]
    pub live_wait: f64,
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
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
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

/// What a live run holds until the study ends: the server (its viewers stay connected) and the
/// temporary folder of recordings made only to be streamed.
#[derive(Debug, Default)]
pub struct LiveGuard {
    _server: Option<Arc<hri_record::LiveServer>>,
    _tmp: Option<tempfile::TempDir>,
}

impl RecordArgs {
    /// The recording plan, if `--record` or `--live` was given, and what `--live` holds (keep
    /// it until the study has finished).
    pub fn plan(&self) -> Result<(Option<RecordPlan>, LiveGuard), Box<dyn std::error::Error>> {
        let mut guard = LiveGuard::default();
        let dir = match (&self.record, &self.live) {
            (Some(d), _) => d.clone(),
            (None, Some(_)) => {
                let tmp = tempfile::Builder::new().prefix("pvrnn-live-").tempdir()?;
                let d = tmp.path().to_path_buf();
                guard._tmp = Some(tmp);
                d
            }
            (None, None) => {
                if self.record_trials.is_some() || self.record_every != 1 {
                    return Err(
                        "--record-trials and --record-every need --record DIR or --live HOST:PORT"
                            .into(),
                    );
                }
                return Ok((None, guard));
            }
        };
        let select = match &self.record_trials {
            Some(s) => TrialSelection::parse(s)?,
            None => TrialSelection::all(),
        };
        let mut plan = RecordPlan::new(&dir, select);
        plan.config.start_ns = self.record_start;
        plan.config.rosbag2 = self.record_bag;
        plan.config.servo_every = self.record_every;
        if let Some(addr) = &self.live {
            let server = start_live(addr, self.live_wait)?;
            plan.config.live = Some(hri_record::live::Live(server.clone()));
            guard._server = Some(server);
        }
        Ok((Some(plan), guard))
    }
}

/// Starts the live server on `addr` and waits up to `wait_s` for a viewer.
pub fn start_live(
    addr: &str,
    wait_s: f64,
) -> Result<Arc<hri_record::LiveServer>, Box<dyn std::error::Error>> {
    if !(wait_s.is_finite() && (0.0..=3600.0).contains(&wait_s)) {
        return Err(format!("--live-wait {wait_s} must be in [0, 3600] s").into());
    }
    let server = hri_record::LiveServer::start(addr)?;
    let host = addr.rsplit_once(':').map_or(addr, |(h, _)| h);
    eprintln!(
        "live: streaming on ws://{host}:{} (Foxglove: open connection, Foxglove WebSocket)",
        server.port()
    );
    if wait_s > 0.0 {
        let seen = server.wait_for_client(std::time::Duration::from_secs_f64(wait_s));
        eprintln!(
            "live: {}",
            if seen {
                "a viewer connected"
            } else {
                "no viewer connected; running anyway"
            }
        );
    }
    Ok(server)
}
