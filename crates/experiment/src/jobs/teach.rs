//! Kinesthetic teaching of the primitives (spec section 7; documentation `docs/teaching.md`).
//!
//! For each designed primitive (the output of [`crate::data::primitives::generate_primitives`]) a
//! simulated demonstrator, the [`Human`] of spec section 8 in its `time_locked` teacher mode,
//! holds both wrists and guides the robot, whose controller is in `M_teach` (compliant scheme only
//! on all learned joints), along the designed motion at its own tempo. The robot starts at rest in
//! the designed posture `lead_in_s` before the recording, the controller calibrates its torque
//! offset with nobody touching it, then the demonstrator guides for the lead-in and `steps` more
//! network steps; the sensed arm angles at the start of every recorded network step are the
//! recorded sequence. Recorded step `k` is the designed step `k mod T` in time, so the recording
//! covers whole cycles in steady state and loops as the designed motion does.

use std::path::Path;

use hybrid_ctrl::{ControllerConfig, CtrlError, JointMode, RobotMode, N_JOINTS, N_LEARNED};
use serde::{Deserialize, Serialize};
use torobo_model::{Model, Plant, PlantConfig, PlantError};

use crate::data::dataset::SequenceEntry;
use crate::data::dataset::{write_dataset, Dataset, DatasetError, Manifest, Provenance, Sequence};
use crate::data::primitives;
use crate::io::atomic::write_atomic;
use crate::sim::control_loop::{ControlLoop, LoopError};
use crate::sim::human::{Human, HumanConfig, HumanError};
use crate::sim::record::{Probe, RecordPlan, TrialSelection};

/// Generator name recorded in the manifest.
pub const GENERATOR: &str = "experiment::jobs::teach::teach_primitives";
/// Seed of the committed `datasets/taught`.
pub const DEFAULT_SEED: u64 = 1;
/// Name of the report written next to the data set by [`run_teach`].
pub const REPORT_FILE: &str = "teach_report.json";
/// Recorded angles are rounded to 1 / `PER_RAD` rad (1 micro-rad), as in `datasets/primitives`.
const PER_RAD: f64 = 1e6;
/// Largest phase shift searched for the best alignment of recorded and designed motion, steps.
const MAX_SHIFT: i64 = 6;

/// The demonstrator: the spec-8 human made firmer (the robot is fully compliant in `M_teach`,
/// so a firm grip costs little force) and time-locked (it leads at its own tempo).
pub fn demonstrator_default() -> HumanConfig {
    HumanConfig {
        stiffness: 150.0,
        damping: 10.0,
        max_force: 25.0,
        joint_stiffness: [90.0, 90.0, 37.5, 37.5, 11.25, 11.25],
        joint_damping: [3.0, 3.0, 1.2, 1.2, 0.3, 0.3],
        rot_stiffness: 4.0,
        rot_damping: 0.2,
        max_torque: 4.0,
        phase_lead_steps: [0.5; 3],
        stiffness_gain: [1.0; 3],
        tremor_sd: 0.2,
        time_locked: true,
        ..HumanConfig::default()
    }
}

/// Configuration of the recording. Every key is optional in a file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TeachConfig {
    /// Seed of the recording (plant sensor noise and model perturbation, demonstrator tremor),
    /// one derived seed per primitive; `plant.seed` is replaced by it (1).
    pub seed: u64,
    /// Seed of the designed primitives [`run_teach`] records ([`primitives::DEFAULT_SEED`]).
    pub designed_seed: u64,
    /// Recorded network steps per primitive (90; spec section 7).
    pub steps: usize,
    /// Lead-in: the demonstrator guides this long before the recording starts, s; a whole
    /// number of network steps (11.25 s = 45 steps: one cycle of B, 1.5 of A and C).
    pub lead_in_s: f64,
    /// The demonstrator ([`demonstrator_default`]).
    pub demonstrator: HumanConfig,
    /// The simulated robot.
    pub plant: PlantConfig,
    /// The controller (put in `M_teach`); `held_reference` is the torso/head posture.
    pub controller: ControllerConfig,
}

impl Default for TeachConfig {
    fn default() -> Self {
        TeachConfig {
            seed: DEFAULT_SEED,
            designed_seed: primitives::DEFAULT_SEED,
            steps: primitives::STEPS,
            lead_in_s: 11.25,
            demonstrator: demonstrator_default(),
            plant: PlantConfig::default(),
            controller: ControllerConfig::default(),
        }
    }
}

/// Errors of the recording.
#[derive(Debug, thiserror::Error)]
pub enum TeachError {
    /// A recording could not be written (`docs/recordings.md`).
    #[error("teach: {0}")]
    Record(#[from] hri_record::RecordError),
    /// A configuration value is out of range.
    #[error("teach config: `{key}` = {value} is invalid: expected {expected}")]
    Config {
        /// The key (dotted for nested tables).
        key: String,
        /// The offending value.
        value: String,
        /// The accepted range.
        expected: String,
    },
    /// A configuration file could not be read or parsed.
    #[error("teach config {origin}: {message}")]
    Parse {
        /// File name or other origin.
        origin: String,
        /// The parser's or the file system's message.
        message: String,
    },
    /// The controller configuration is invalid.
    #[error("teach config: controller: {0}")]
    Controller(#[from] CtrlError),
    /// The plant configuration is invalid.
    #[error("teach config: plant: {0}")]
    Plant(#[from] PlantError),
    /// The designed data set cannot be taught.
    #[error("teach: designed data set `{name}`: {reason}")]
    Designed {
        /// Data-set name.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// The demonstrator could not be built.
    #[error("teach: primitive {label}: demonstrator: {source}")]
    Human {
        /// Primitive label.
        label: String,
        /// The cause.
        source: HumanError,
    },
    /// The closed loop failed (plant divergence, bad posture).
    #[error("teach: primitive {label}: {source}")]
    Loop {
        /// Primitive label.
        label: String,
        /// The cause.
        source: LoopError,
    },
    /// The recording is not a valid data set, or could not be written.
    #[error("teach: {0}")]
    Dataset(#[from] DatasetError),
    /// The report could not be written.
    #[error("teach: {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

fn bad(key: impl Into<String>, value: impl ToString, expected: &str) -> TeachError {
    TeachError::Config {
        key: key.into(),
        value: value.to_string(),
        expected: expected.into(),
    }
}

impl TeachConfig {
    /// Check every value; the error names the key (`demonstrator.*` for the demonstrator).
    pub fn validate(&self) -> Result<(), TeachError> {
        if !(2..=100_000).contains(&self.steps) {
            return Err(bad("steps", self.steps, "an integer in [2, 100000]"));
        }
        if !(self.lead_in_s.is_finite() && (0.0..=600.0).contains(&self.lead_in_s)) {
            return Err(bad(
                "lead_in_s",
                self.lead_in_s,
                "a finite value in [0, 600] s",
            ));
        }
        self.demonstrator.validate().map_err(|e| match e {
            HumanError::Config {
                key,
                value,
                expected,
            } => bad(format!("demonstrator.{key}"), value, expected),
            other => bad("demonstrator", other, "a valid human config"),
        })?;
        self.controller.validate()?;
        Plant::new(Model::torobo(), self.plant.clone())?;
        Ok(())
    }

    /// Parse a TOML table (every key optional) and validate it; `origin` names the file.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<TeachConfig, TeachError> {
        let cfg: TeachConfig = toml::from_str(text).map_err(|e| TeachError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Read and parse a TOML file ([`TeachConfig::from_toml_str`]).
    pub fn from_toml_file(path: &Path) -> Result<TeachConfig, TeachError> {
        let text = std::fs::read_to_string(path).map_err(|e| TeachError::Parse {
            origin: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// One-line summary for the manifest.
    fn summary(&self, designed: &Dataset) -> String {
        let d = &self.demonstrator;
        format!(
            "Primitives recorded by kinesthetic teaching in M_teach (spec section 7 [D]): a \
             simulated demonstrator (time-locked {}; wrist K {} N/m, joint K {:?} N m/rad, max \
             force {} N, lead {} steps, tremor {} N) guided the compliant robot along `{}` \
             (seed {}) for a {} s lead-in, then the sensed arm angles were sampled at {} Hz; \
             recording seed {}; docs/teaching.md",
            d.time_locked,
            d.stiffness,
            d.joint_stiffness,
            d.max_force,
            d.phase_lead_steps[0],
            d.tremor_sd,
            designed.manifest.name,
            designed.manifest.provenance.seed,
            self.lead_in_s,
            designed.rate_hz(),
            self.seed,
        )
    }
}

/// Numbers of one recorded primitive.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PrimitiveReport {
    /// Primitive label.
    pub label: String,
    /// RMS over steps and joints of recorded - designed (step k against designed step k), rad.
    pub rms_deviation_rad: f64,
    /// Largest |recorded - designed|, rad.
    pub max_deviation_rad: f64,
    /// Shift s (steps) minimising the RMS of recorded(k) - designed(k + s); negative = lag.
    pub best_shift_steps: i64,
    /// The RMS at `best_shift_steps`, rad.
    pub rms_at_best_shift_rad: f64,
    /// Smallest distance of a recorded angle to its joint's limits, rad.
    pub min_limit_margin_rad: f64,
    /// Loop-closure jump: RMS over joints of theta(T-1) -> theta(0), rad.
    pub loop_jump_rad: f64,
    /// Median over t of the RMS over joints of theta(t) -> theta(t+1), rad.
    pub median_step_rad: f64,
    /// The designed primitive's loop-closure jump, rad.
    pub designed_loop_jump_rad: f64,
    /// Mean force of the demonstrator during the recording, both hands summed, N.
    pub mean_force_n: f64,
    /// Largest force of the demonstrator during the recording, both hands summed, N.
    pub max_force_n: f64,
    /// Mean of sum_j |tau_ext_hat_j| over the 12 arm joints during the recording, N m.
    pub mean_effort_nm: f64,
    /// Share of (controller tick, arm joint) pairs in the compliant scheme during the recording.
    pub compliant_share: f64,
}

/// Outcome of [`teach_primitives`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TeachReport {
    /// Recording seed.
    pub seed: u64,
    /// Recorded steps per primitive.
    pub steps: usize,
    /// Lead-in, s.
    pub lead_in_s: f64,
    /// Per primitive, in the data set's order.
    pub primitives: Vec<PrimitiveReport>,
}

impl TeachReport {
    /// The numbers as a markdown table (angles in degrees).
    pub fn markdown(&self) -> String {
        let mut s = String::from(
            "| primitive | RMS dev. (deg) | max dev. (deg) | best shift (steps) | RMS at shift \
             (deg) | limit margin (deg) | loop jump (deg) | median step (deg) | designed jump \
             (deg) | mean force (N) | max force (N) | mean effort (N m) | compliant |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for p in &self.primitives {
            s.push_str(&format!(
                "| {} | {:.2} | {:.2} | {} | {:.2} | {:.1} | {:.2} | {:.2} | {:.2} | {:.1} | \
                 {:.1} | {:.2} | {:.0} % |\n",
                p.label,
                p.rms_deviation_rad.to_degrees(),
                p.max_deviation_rad.to_degrees(),
                p.best_shift_steps,
                p.rms_at_best_shift_rad.to_degrees(),
                p.min_limit_margin_rad.to_degrees(),
                p.loop_jump_rad.to_degrees(),
                p.median_step_rad.to_degrees(),
                p.designed_loop_jump_rad.to_degrees(),
                p.mean_force_n,
                p.max_force_n,
                p.mean_effort_nm,
                100.0 * p.compliant_share,
            ));
        }
        s
    }
}

/// Seed of stream `k` derived from the recording seed.
fn derived_seed(seed: u64, k: u64) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(k.wrapping_mul(0xD1B5_4A32_D192_ED03))
        .rotate_left(17)
}

/// RMS over the joints of `a - b`.
fn rms_diff(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().max(1) as f64;
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / n).sqrt()
}

/// Row `k mod T` of a `T x 12` primitive.
fn row(values: &[f64], k: i64) -> &[f64] {
    let t = (values.len() / N_LEARNED) as i64;
    let i = k.rem_euclid(t) as usize;
    &values[i * N_LEARNED..(i + 1) * N_LEARNED]
}

/// What the recording loop measured besides the angles.
struct LoopStats {
    force_sum: f64,
    force_max: f64,
    effort_sum: f64,
    compliant: usize,
    periods: usize,
}

/// Guides the robot along one designed primitive and records `steps` rows of sensed arm angles.
fn record_one(
    label: &str,
    designed: &[f64],
    index: usize,
    periods_per_step: usize,
    lead_steps: usize,
    cfg: &TeachConfig,
    mut rec: Option<&mut Probe>,
) -> Result<(Vec<f64>, LoopStats), TeachError> {
    let t_len = designed.len() / N_LEARNED;
    // The demonstrator's step 0 is the designed step `-lead_steps`, so that recorded step k is
    // designed step k.
    let start = (t_len - lead_steps % t_len) % t_len;
    let mut target = Vec::with_capacity(designed.len());
    for i in 0..t_len {
        target.extend_from_slice(row(designed, (start + i) as i64));
    }
    let mut q0 = [0.0; N_JOINTS];
    q0[..N_LEARNED].copy_from_slice(&target[..N_LEARNED]);
    q0[N_LEARNED..].copy_from_slice(&cfg.controller.held_reference);
    let lp_err = |source| TeachError::Loop {
        label: label.to_owned(),
        source,
    };
    let plant_cfg = PlantConfig {
        seed: derived_seed(cfg.seed, 2 * index as u64),
        ..cfg.plant.clone()
    };
    let mut lp = ControlLoop::new(plant_cfg, cfg.controller.clone(), &q0).map_err(lp_err)?;
    lp.ctrl.set_robot_mode(RobotMode::Teach);
    let mut net = [0.0; N_LEARNED];
    net.copy_from_slice(&q0[..N_LEARNED]);
    for _ in 0..cfg.controller.calibration_ticks {
        lp.period(&net, |_, _| {}).map_err(lp_err)?;
    }
    if let Some(r) = rec.as_deref_mut() {
        r.set_start(lp.plant.time());
    }
    let mut human = Human::new(
        &cfg.demonstrator,
        lp.plant.model(),
        &target,
        1,
        derived_seed(cfg.seed, 2 * index as u64 + 1),
    )
    .map_err(|source| TeachError::Human {
        label: label.to_owned(),
        source,
    })?;
    let mut out = Vec::with_capacity(cfg.steps * N_LEARNED);
    let mut stats = LoopStats {
        force_sum: 0.0,
        force_max: 0.0,
        effort_sum: 0.0,
        compliant: 0,
        periods: 0,
    };
    let total = lead_steps + cfg.steps;
    for n in 0..total {
        let theta_hat = &lp.input().theta_hat[..N_LEARNED];
        let recording = n >= lead_steps;
        if recording {
            out.extend(theta_hat.iter().map(|x| (x * PER_RAD).round() / PER_RAD));
        }
        human.observe(theta_hat);
        if n + 1 == total {
            break;
        }
        for _ in 0..periods_per_step {
            let o = lp
                .period(&net, |plant, w| {
                    human.act(plant, w);
                    if let Some(r) = rec.as_deref_mut() {
                        r.tick(plant, Some(&human));
                    }
                })
                .map_err(lp_err)?;
            if recording {
                stats.effort_sum += o.tau_ext_hat[..N_LEARNED]
                    .iter()
                    .map(|v| v.abs())
                    .sum::<f64>();
                stats.compliant += o.mode[..N_LEARNED]
                    .iter()
                    .filter(|&&m| m == JointMode::Compliant)
                    .count();
                let f: f64 = human.last_force().iter().sum();
                stats.force_sum += f;
                stats.force_max = stats.force_max.max(f);
                stats.periods += 1;
            }
            if let Some(r) = rec.as_deref_mut() {
                r.period(lp.plant.time(), lp.ctrl.output())?;
            }
        }
    }
    Ok((out, stats))
}

fn report_one(
    label: &str,
    recorded: &[f64],
    designed: &[f64],
    limits: &[(f64, f64)],
    stats: &LoopStats,
) -> PrimitiveReport {
    let steps = recorded.len() / N_LEARNED;
    let dev_at = |s: i64| {
        let sum: f64 = (0..steps)
            .map(|k| {
                let d = row(designed, k as i64 + s);
                recorded[k * N_LEARNED..(k + 1) * N_LEARNED]
                    .iter()
                    .zip(d)
                    .map(|(x, y)| (x - y).powi(2))
                    .sum::<f64>()
            })
            .sum();
        (sum / recorded.len() as f64).sqrt()
    };
    let (mut best_shift, mut best_rms) = (0, f64::INFINITY);
    for s in -MAX_SHIFT..=MAX_SHIFT {
        let r = dev_at(s);
        if r < best_rms {
            (best_shift, best_rms) = (s, r);
        }
    }
    let max_dev = (0..recorded.len())
        .map(|i| (recorded[i] - row(designed, (i / N_LEARNED) as i64)[i % N_LEARNED]).abs())
        .fold(0.0, f64::max);
    let margin = (0..recorded.len())
        .map(|i| {
            let (lo, hi) = limits[i % N_LEARNED];
            (recorded[i] - lo).min(hi - recorded[i])
        })
        .fold(f64::INFINITY, f64::min);
    let rec_row = |k: usize| &recorded[k * N_LEARNED..(k + 1) * N_LEARNED];
    let mut step_sizes: Vec<f64> = (0..steps - 1)
        .map(|k| rms_diff(rec_row(k), rec_row(k + 1)))
        .collect();
    step_sizes.sort_by(f64::total_cmp);
    let t_des = designed.len() / N_LEARNED;
    let periods = stats.periods.max(1) as f64;
    PrimitiveReport {
        label: label.to_owned(),
        rms_deviation_rad: dev_at(0),
        max_deviation_rad: max_dev,
        best_shift_steps: best_shift,
        rms_at_best_shift_rad: best_rms,
        min_limit_margin_rad: margin,
        loop_jump_rad: rms_diff(rec_row(steps - 1), rec_row(0)),
        median_step_rad: step_sizes[step_sizes.len() / 2],
        designed_loop_jump_rad: rms_diff(row(designed, t_des as i64 - 1), row(designed, 0)),
        mean_force_n: stats.force_sum / periods,
        max_force_n: stats.force_max,
        mean_effort_nm: stats.effort_sum / periods,
        compliant_share: stats.compliant as f64 / (periods * N_LEARNED as f64),
    }
}

/// Records the three primitives by kinesthetic teaching: for each designed primitive of
/// `designed` (the output of [`primitives::generate_primitives`]), a demonstrator guides the robot
/// in `M_teach` along it; the sensed arm angles at the data set's rate (4 Hz), `cfg.steps` steps,
/// are the recorded sequence. Deterministic from `cfg.seed`.
pub fn teach_primitives(
    designed: &Dataset,
    cfg: &TeachConfig,
) -> Result<(Dataset, TeachReport), TeachError> {
    teach_primitives_recorded(designed, cfg, None)
}

/// [`teach_primitives`], recording each demonstration as `<record>/teach_<label>.mcap` when
/// `record` is given (`docs/recordings.md`; no network channels: there is no network).
pub fn teach_primitives_recorded(
    designed: &Dataset,
    cfg: &TeachConfig,
    record: Option<&Path>,
) -> Result<(Dataset, TeachReport), TeachError> {
    cfg.validate()?;
    let plan = record.map(|d| RecordPlan::new(d, TrialSelection::all()));
    if let Some(p) = &plan {
        p.create_dir()?;
    }
    let name = designed.manifest.name.clone();
    let bad_designed = |reason: String| TeachError::Designed {
        name: name.clone(),
        reason,
    };
    if designed.n_joints() != N_LEARNED {
        return Err(bad_designed(format!(
            "{} joints, expected the {N_LEARNED} arm joints",
            designed.n_joints()
        )));
    }
    if designed.sequences.is_empty() || designed.steps() < 2 {
        return Err(bad_designed(
            "needs at least one sequence of at least 2 steps".into(),
        ));
    }
    let rate = designed.rate_hz();
    if (cfg.demonstrator.steps_per_s - rate).abs() > 1e-12 {
        return Err(bad(
            "demonstrator.steps_per_s",
            cfg.demonstrator.steps_per_s,
            &format!("the designed data set's rate, {rate} steps/s"),
        ));
    }
    let ratio = cfg.controller.tick_rate_hz / rate;
    if (ratio - ratio.round()).abs() > 1e-9 || ratio < 1.0 {
        return Err(bad(
            "controller.tick_rate_hz",
            cfg.controller.tick_rate_hz,
            &format!("a whole multiple of the data set's rate, {rate} Hz"),
        ));
    }
    let lead = cfg.lead_in_s * rate;
    if (lead - lead.round()).abs() > 1e-9 {
        return Err(bad(
            "lead_in_s",
            cfg.lead_in_s,
            &format!("a whole number of network steps (1/{rate} s)"),
        ));
    }
    let (periods_per_step, lead_steps) = (ratio.round() as usize, lead.round() as usize);
    let limits = designed.joint_limits();
    let mut sequences = Vec::with_capacity(designed.sequences.len());
    let mut entries = Vec::with_capacity(designed.sequences.len());
    let mut reports = Vec::with_capacity(designed.sequences.len());
    for (i, seq) in designed.sequences.iter().enumerate() {
        let mut probe = match &plan {
            Some(p) => {
                let mut meta = std::collections::BTreeMap::new();
                meta.insert("study".to_string(), "teach".to_string());
                meta.insert("primitive".to_string(), seq.label.clone());
                meta.insert("seed".to_string(), cfg.seed.to_string());
                meta.insert(
                    "manifest".to_string(),
                    serde_json::to_string(cfg).expect("a config serialises"),
                );
                Some(p.start(&format!("teach_{}", seq.label), N_LEARNED, meta)?)
            }
            None => None,
        };
        let (values, stats) = record_one(
            &seq.label,
            seq.values(),
            i,
            periods_per_step,
            lead_steps,
            cfg,
            probe.as_mut(),
        )?;
        if let Some(p) = probe {
            p.finish()?;
        }
        reports.push(report_one(
            &seq.label,
            &values,
            seq.values(),
            &limits,
            &stats,
        ));
        sequences.push(Sequence::new(&seq.label, &seq.file, N_LEARNED, values)?);
        entries.push(SequenceEntry {
            file: seq.file.clone(),
            label: seq.label.clone(),
        });
    }
    let manifest = Manifest {
        name: "taught".into(),
        description: Some(cfg.summary(designed)),
        rate_hz: rate,
        provenance: Provenance {
            generator: GENERATOR.into(),
            seed: cfg.seed,
            version: env!("CARGO_PKG_VERSION").into(),
        },
        joints: designed.manifest.joints.clone(),
        sequences: entries,
    };
    let ds = Dataset::new(manifest, sequences)?;
    let report = TeachReport {
        seed: cfg.seed,
        steps: cfg.steps,
        lead_in_s: cfg.lead_in_s,
        primitives: reports,
    };
    Ok((ds, report))
}

/// The recording command (`cargo xtask teach --out datasets/taught`): teaches
/// `generate_primitives(cfg.designed_seed)`, writes the data set to `out` and the report to
/// `out/teach_report.json`, and returns the report.
pub fn run_teach(out: &Path, cfg: &TeachConfig) -> Result<TeachReport, TeachError> {
    run_teach_recorded(out, cfg, None)
}

/// [`run_teach`], recording each demonstration into `record` ([`teach_primitives_recorded`]).
pub fn run_teach_recorded(
    out: &Path,
    cfg: &TeachConfig,
    record: Option<&Path>,
) -> Result<TeachReport, TeachError> {
    let designed = primitives::generate_primitives(cfg.designed_seed);
    let (ds, report) = teach_primitives_recorded(&designed, cfg, record)?;
    write_dataset(out, &ds)?;
    let path = out.join(REPORT_FILE);
    let json = serde_json::to_string_pretty(&report).expect("the report serialises");
    write_atomic(&path, json.as_bytes()).map_err(|source| TeachError::Io { path, source })?;
    Ok(report)
}
