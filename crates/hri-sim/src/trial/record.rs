//! Recording a trial as an MCAP file (`hri_record`, `docs/recordings.md`): which trials to
//! record (`--record-trials`), and the probe a trial loop calls at every servo tick, controller
//! period and network step. A loop holds an `Option<Probe>`: with recording off it costs a
//! branch per call and allocates nothing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hri_record::{LatentSample, ObserverSample, RecordConfig, RecordError, TfTree, TrialRecorder};
use hybrid_ctrl::{JointMode, TickOutput};
use mtrnn_cells::regress::StepOutput;
use mtrnn_cells::{Generator, Network};
use torobo_model::{Plant, RobotDescription};

use crate::error::Error;
use crate::sim::human::Human;

/// One entry of a trial selection: `[PROFILE/]PAIR[:TRIAL]`, e.g. `BC:3`, `mod/BC`, `rigid/AB:0`.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Pick {
    /// The entry as given.
    text: String,
    profile: Option<String>,
    pair: Option<(String, String)>,
    trial: Option<usize>,
}

/// Which trials of a study to record: `all`, or a comma-separated list of
/// `[PROFILE/]PAIR[:TRIAL]` (PAIR: the intention then the target, e.g. `BC`; TRIAL: in the
/// protocol 1..=3, or 0 for the playback simulation; in the simulation study the seed; a
/// missing part matches every value).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TrialSelection {
    picks: Vec<Pick>,
}

impl TrialSelection {
    /// Every trial.
    pub fn all() -> TrialSelection {
        TrialSelection {
            picks: vec![Pick {
                text: "all".into(),
                profile: None,
                pair: None,
                trial: None,
            }],
        }
    }

    /// Parses a selection; the error names the bad entry.
    pub fn parse(text: &str) -> Result<TrialSelection, Error> {
        let bad = |e: &str, why: &str| Error::Argument(format!("--record-trials: '{e}': {why}"));
        if text.trim() == "all" {
            return Ok(TrialSelection::all());
        }
        let mut picks = Vec::new();
        for e in text.split(',').map(str::trim).filter(|e| !e.is_empty()) {
            let (profile, rest) = match e.split_once('/') {
                Some((p, r)) => {
                    if crate::paper::Profile::from_name(p).is_none() {
                        return Err(bad(e, "the profile must be rigid, mod or flex"));
                    }
                    (Some(p.to_string()), r)
                }
                None => (None, e),
            };
            let (pair, trial) = match rest.split_once(':') {
                Some((pr, t)) => {
                    let t: usize = t.parse().map_err(|_| {
                        bad(e, "the trial must be a number (0: the playback simulation)")
                    })?;
                    (pr, Some(t))
                }
                None => (rest, None),
            };
            let pair = match pair {
                "" | "*" => None,
                p => {
                    let c: Vec<char> = p.chars().collect();
                    if c.len() != 2 || !c.iter().all(|c| c.is_ascii_uppercase()) || c[0] == c[1] {
                        return Err(bad(
                            e,
                            "the pair must be two different primitive letters, e.g. BC",
                        ));
                    }
                    Some((c[0].to_string(), c[1].to_string()))
                }
            };
            picks.push(Pick {
                text: e.to_string(),
                profile,
                pair,
                trial,
            });
        }
        if picks.is_empty() {
            return Err(bad(text, "no entry"));
        }
        Ok(TrialSelection { picks })
    }

    /// Whether the trial (profile name, intention label, target label, trial index) is selected.
    pub fn contains(&self, profile: &str, intention: &str, target: &str, trial: usize) -> bool {
        self.picks
            .iter()
            .any(|p| p.matches(profile, intention, target, trial))
    }

    /// Refuses an entry that selects none of `trials` (profile, intention, target, trial: every
    /// trial the study will run), before the study runs; `study` names it and `trial_word`
    /// what the number after the colon is (`trial`, `seed`).
    pub fn check_against(
        &self,
        study: &str,
        trial_word: &str,
        trials: &[(&str, &str, &str, usize)],
    ) -> Result<(), Error> {
        for p in &self.picks {
            if trials.iter().any(|&(pr, i, h, t)| p.matches(pr, i, h, t)) {
                continue;
            }
            let mut pairs: Vec<String> = trials.iter().map(|t| format!("{}{}", t.1, t.2)).collect();
            pairs.sort();
            pairs.dedup();
            let lo = trials.iter().map(|t| t.3).min().unwrap_or(0);
            let hi = trials.iter().map(|t| t.3).max().unwrap_or(0);
            return Err(Error::Argument(format!(
                "--record-trials: '{}' matches no trial of the {study}, which runs the pairs {} \
                 with {trial_word}s {lo}..={hi}",
                p.text,
                pairs.join(", ")
            )));
        }
        Ok(())
    }
}

impl Pick {
    fn matches(&self, profile: &str, intention: &str, target: &str, trial: usize) -> bool {
        self.profile.as_deref().is_none_or(|q| q == profile)
            && self
                .pair
                .as_ref()
                .is_none_or(|(i, h)| i == intention && h == target)
            && self.trial.is_none_or(|t| t == trial)
    }
}

/// Where recordings go and which trials are recorded.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordPlan {
    /// The folder of the `.mcap` files (created if missing).
    pub dir: PathBuf,
    /// The trials.
    pub select: TrialSelection,
    /// Channel rates.
    pub config: RecordConfig,
    /// The robot's description file (its `/tf` tree and `/robot_description`); none: the
    /// bundled Torobo. A study on a robot records on its own ([`RecordPlan::start_on`]).
    pub robot: Option<PathBuf>,
}

impl RecordPlan {
    /// `dir` with every trial selected and the default rates.
    pub fn new(dir: &Path, select: TrialSelection) -> RecordPlan {
        RecordPlan {
            dir: dir.to_path_buf(),
            select,
            config: RecordConfig::default(),
            robot: None,
        }
    }

    /// Creates the folder.
    pub fn create_dir(&self) -> Result<(), RecordError> {
        std::fs::create_dir_all(&self.dir).map_err(|e| RecordError::Io {
            path: self.dir.clone(),
            msg: e.to_string(),
        })
    }

    /// The robot of the recordings: [`RecordPlan::robot`]'s description, or the bundled Torobo.
    pub fn robot(&self) -> Result<RobotDescription, RecordError> {
        match &self.robot {
            Some(p) => {
                RobotDescription::from_file(p).map_err(|e| RecordError::Urdf { msg: e.to_string() })
            }
            None => Ok(RobotDescription::torobo()),
        }
    }

    /// Starts the recording `<dir>/<name>.mcap` with the metadata `entries`, on the plan's robot
    /// ([`RecordPlan::robot`]).
    pub fn start(
        &self,
        name: &str,
        n_net: usize,
        entries: BTreeMap<String, String>,
    ) -> Result<Probe, RecordError> {
        self.start_on(&self.robot()?, name, n_net, entries)
    }

    /// [`RecordPlan::start`] on `robot` (a study's own robot): its `/tf` tree
    /// ([`TfTree::for_robot`]) and `/robot_description`.
    pub fn start_on(
        &self,
        robot: &RobotDescription,
        name: &str,
        n_net: usize,
        entries: BTreeMap<String, String>,
    ) -> Result<Probe, RecordError> {
        let path = self.dir.join(format!("{name}.mcap"));
        let rec = TrialRecorder::create(
            &path,
            TfTree::for_robot(robot)?,
            n_net,
            self.config.clone(),
            entries,
        )?;
        Ok(Probe::new(rec, robot.clone()))
    }
}

/// The recorder of one trial as the loops call it; times are the plant's clock minus the
/// trial's start. A write error inside a servo tick (a closure that cannot fail) is kept and
/// returned by the next fallible call.
pub struct Probe {
    rec: TrialRecorder,
    robot: RobotDescription,
    t0: f64,
    err: Option<hri_record::RecordError>,
    /// The prior's values at the window end ([`Generator::prior_at`]), made at the first
    /// network step.
    gen: Option<Generator<f32>>,
    zeros: Vec<f64>,
    ticks: u64,
}

impl std::fmt::Debug for Probe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Probe").field("rec", &self.rec).finish()
    }
}

fn ns(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

/// Entry `i` of per-hand vectors as an array; zero for a hand the robot lacks (no human, or a
/// one-armed robot).
fn arr_at(v: &[nalgebra::Vector3<f64>], i: usize) -> [f64; 3] {
    v.get(i).map_or([0.0; 3], |v| [v.x, v.y, v.z])
}

impl Probe {
    fn new(rec: TrialRecorder, robot: RobotDescription) -> Probe {
        Probe {
            rec,
            robot,
            t0: 0.0,
            err: None,
            gen: None,
            zeros: Vec::new(),
            ticks: 0,
        }
    }

    /// The robot recorded.
    pub fn robot(&self) -> &RobotDescription {
        &self.robot
    }

    /// Sets the trial's start (plant time, s): recording times count from it.
    pub fn set_start(&mut self, t0: f64) {
        self.t0 = t0;
    }

    fn t(&self, plant_time: f64) -> u64 {
        ns(plant_time - self.t0)
    }

    fn keep(&mut self, r: Result<(), hri_record::RecordError>) {
        if let (Err(e), None) = (r, &self.err) {
            self.err = Some(e);
        }
    }

    fn check(&mut self) -> Result<(), RecordError> {
        match self.err.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// A servo tick, before the plant steps: `/joint_states` (sensed angles and torques, the
    /// plant's velocities), `/tf`, and the human's wrenches (zero without a human); every
    /// `servo_every`-th tick of the recording ([`RecordConfig::servo_every`]).
    pub fn tick(&mut self, plant: &Plant, human: Option<&Human>) {
        let (f, m) = match human {
            Some(h) => (h.last_force_vectors(), h.last_torque_vectors()),
            None => (&[][..], &[][..]),
        };
        let hand = |i: usize| (arr_at(f, i), arr_at(m, i));
        self.tick_with(plant, hand(0), hand(1));
    }

    /// [`Probe::tick`] with the wrenches (force N, couple N m, world axes) on the left and
    /// right wrists given. Writes every `servo_every`-th tick ([`RecordConfig::servo_every`]).
    pub fn tick_with(
        &mut self,
        plant: &Plant,
        left: ([f64; 3], [f64; 3]),
        right: ([f64; 3], [f64; 3]),
    ) {
        let tick = self.ticks;
        self.ticks += 1;
        if !tick.is_multiple_of(u64::from(self.rec.config().servo_every)) {
            return;
        }
        let t = self.t(plant.time());
        let (q, tau) = plant.sensed();
        let r = self.rec.sensors(t, q, plant.v(), tau);
        self.keep(r);
        let r = self.rec.wrenches(t, left, right);
        self.keep(r);
    }

    /// `/joint_states` and `/tf` of a posture without a plant (the network's output drawn as
    /// the robot): angles `q` (all joints, rad), zero velocities and torques, at `time` s.
    pub fn posture(&mut self, time: f64, q: &[f64]) -> Result<(), RecordError> {
        self.check()?;
        let t = self.t(time);
        self.zeros.resize(q.len(), 0.0);
        self.rec.sensors(t, q, &self.zeros, &self.zeros)
    }

    /// A controller period: `/target`, `/tau_ext`, `/compliant_joints`.
    pub fn period(&mut self, plant_time: f64, out: &TickOutput) -> Result<(), RecordError> {
        self.check()?;
        let t = self.t(plant_time);
        self.rec.controller(
            t,
            &out.theta_star,
            &out.tau_ext_hat,
            out.mode.iter().map(|m| *m == JointMode::Compliant),
        )?;
        Ok(())
    }

    /// A network step (0-based `step`) at plant time `plant_time`: `/theta_net`, `/observer`,
    /// and `/latent` from the regressor's output and the prior of the generation step (Eq. 4
    /// at the window-end state, [`Generator::prior_at`]).
    pub fn network(
        &mut self,
        plant_time: f64,
        obs: &ObserverSample<'_>,
        out: &StepOutput,
        net: &Network<f32>,
    ) -> Result<(), RecordError> {
        self.network_with(plant_time, Some(obs), obs.step, out, net)
    }

    /// [`Probe::network`] with the observer's classes optional (a study without an observer)
    /// and the 1-based network step given.
    pub fn network_with(
        &mut self,
        plant_time: f64,
        obs: Option<&ObserverSample<'_>>,
        step: usize,
        out: &StepOutput,
        net: &Network<f32>,
    ) -> Result<(), RecordError> {
        self.check()?;
        let t = self.t(plant_time);
        let prior = self
            .gen
            .get_or_insert_with(|| Generator::new(net))
            .prior_at(net, &out.d_window_end);
        let lat = LatentSample {
            step,
            regressed: out.regressed,
            loss: out.regressed.then_some(out.loss),
            d: &out.d_window_end,
            d_generated: &out.d_generated,
            mu: prior.mu,
            sigma: prior.sigma,
        };
        self.rec.network(t, &out.theta_net, obs, Some(&lat))?;
        Ok(())
    }

    /// Waits until everything recorded so far has been taken in by the writer thread.
    pub fn drain(&mut self) -> Result<(), RecordError> {
        self.check()?;
        self.rec.drain()
    }

    /// Writes the summary and moves the file into place.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        self.check()?;
        self.rec.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// States of the committed trained model (`mod.bin`) along a generation, as f64.
    fn trained_states() -> (Network<f32>, Vec<Vec<Vec<f64>>>) {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../experiment/tests/fixtures/models/mod.bin"
        );
        let m = mtrnn_cells::io::model_file::load_model(path).unwrap();
        let mut rng = pvrnn_core::rng_from_seed(7);
        let g = mtrnn_cells::generate_with_intention(&m.net, &m.a, 1, 40, 3, &mut rng);
        let states = (0..40)
            .map(|t| {
                g.d.iter()
                    .map(|dk| dk[t].iter().map(|&v| f64::from(v)).collect())
                    .collect()
            })
            .collect();
        (m.net, states)
    }

    /// The prior recorded in `/latent` is the one the hand copy of Eq. 4 in this file
    /// computed until commit 4ebcd04 (which checked the two equal bit for bit): the bits of
    /// every mu and sigma along a generation of the committed model hash to that copy's value.
    #[test]
    fn the_recorded_prior_is_bit_identical_to_the_former_hand_copy() {
        let (net, states) = trained_states();
        let mut gen = Generator::new(&net);
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        for d in &states {
            let p = gen.prior_at(&net, d);
            assert_eq!((p.mu.len(), p.sigma.len()), (2, 2));
            for v in p.mu.iter().chain(p.sigma).flatten() {
                h = (h ^ v.to_bits()).wrapping_mul(0x100_0000_01b3);
            }
        }
        assert_eq!(h, 0xb036_aab4_5b74_1ea1);
    }

    #[test]
    fn a_tick_without_a_human_records_zero_wrenches() {
        let dir = tempfile::tempdir().unwrap();
        let plan = RecordPlan::new(dir.path(), TrialSelection::all());
        plan.create_dir().unwrap();
        let mut probe = plan.start("playback", 16, BTreeMap::new()).unwrap();
        let plant = Plant::torobo();
        probe.tick(&plant, None);
        let path = probe.finish().unwrap();
        let rec = hri_record::read::Recording::open(&path).unwrap();
        for topic in ["/human/left_wrench", "/human/right_wrench"] {
            let w = rec
                .messages::<hri_record::msg::WrenchStamped>(topic)
                .unwrap();
            assert_eq!(w.len(), 1, "{topic}");
            let (f, m) = (&w[0].1.wrench.force, &w[0].1.wrench.torque);
            assert_eq!([f.x, f.y, f.z, m.x, m.y, m.z], [0.0; 6], "{topic}");
        }
        assert_eq!(
            arr_at(&[nalgebra::Vector3::new(1.0, 2.0, 3.0)], 0),
            [1.0, 2.0, 3.0]
        );
        assert_eq!(
            arr_at(&[nalgebra::Vector3::new(1.0, 2.0, 3.0)], 1),
            [0.0; 3]
        );
    }

    #[test]
    fn servo_every_decimates_the_servo_rate_streams_only() {
        let count = |every: u32| {
            let dir = tempfile::tempdir().unwrap();
            let mut plan = RecordPlan::new(dir.path(), TrialSelection::all());
            plan.config.servo_every = every;
            plan.create_dir().unwrap();
            let mut probe = plan.start("decimated", 12, BTreeMap::new()).unwrap();
            let mut plant = Plant::torobo();
            let wrench = ([1.0, 2.0, 3.0], [0.0; 3]);
            for _ in 0..100 {
                probe.tick_with(&plant, wrench, wrench);
                plant.step(&[]).unwrap();
            }
            let path = probe.finish().unwrap();
            let rec = hri_record::read::Recording::open(&path).unwrap();
            let js: Vec<(u64, hri_record::msg::JointState)> =
                rec.messages("/joint_states").unwrap();
            let w = rec
                .messages::<hri_record::msg::WrenchStamped>("/human/left_wrench")
                .unwrap();
            let tf = rec.messages::<hri_record::msg::TFMessage>("/tf").unwrap();
            (js.len(), w.len(), tf.len(), js[1].0 - js[0].0)
        };
        // 100 ticks of 1 ms: every tick, or every 10th (100 Hz); /tf every 10 written samples.
        assert_eq!(count(1), (100, 100, 10, 1_000_000));
        assert_eq!(count(10), (10, 10, 1, 10_000_000));
        let dir = tempfile::tempdir().unwrap();
        let mut plan = RecordPlan::new(dir.path(), TrialSelection::all());
        plan.config.servo_every = 0;
        plan.create_dir().unwrap();
        let e = plan.start("zero", 12, BTreeMap::new()).unwrap_err();
        assert!(e.to_string().contains("servo_every"), "{e}");
    }

    #[test]
    fn selections_parse_and_match() {
        let s = TrialSelection::parse("BC:3, mod/AB, rigid/CA:0").unwrap();
        assert!(s.contains("flex", "B", "C", 3));
        assert!(!s.contains("flex", "B", "C", 2));
        assert!(s.contains("mod", "A", "B", 1));
        assert!(!s.contains("rigid", "A", "B", 1));
        assert!(s.contains("rigid", "C", "A", 0));
        assert!(TrialSelection::parse("all")
            .unwrap()
            .contains("mod", "A", "C", 2));
        for bad in ["BB:1", "B:1", "BC:-1", "soft/BC", "BC:x", ""] {
            let e = TrialSelection::parse(bad).unwrap_err().to_string();
            assert!(e.contains("--record-trials"), "{bad}: {e}");
        }
    }

    #[test]
    fn entries_that_match_no_trial_of_the_study_are_refused() {
        let trials: Vec<(&str, &str, &str, usize)> = ["rigid", "mod"]
            .into_iter()
            .flat_map(|p| [("B", "C"), ("A", "B")].map(|(i, h)| (p, i, h)))
            .flat_map(|(p, i, h)| (0..=1).map(move |t| (p, i, h, t)))
            .collect();
        for ok in ["all", "BC:1", "mod/AB:0", "BC", "rigid/BC,AB:1"] {
            let s = TrialSelection::parse(ok).unwrap();
            assert!(
                s.check_against("protocol", "trial", &trials).is_ok(),
                "{ok}"
            );
        }
        for bad in ["BC:4", "BD:1", "BC:2", "flex/BC", "BC:1,CA"] {
            let s = TrialSelection::parse(bad).unwrap();
            let e = s
                .check_against("protocol", "trial", &trials)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("--record-trials") && e.contains("matches no trial of the protocol"),
                "{bad}: {e}"
            );
            assert!(e.contains("pairs AB, BC with trials 0..=1"), "{bad}: {e}");
        }
        let e = TrialSelection::parse("BC:1,CA")
            .unwrap()
            .check_against("protocol", "trial", &trials)
            .unwrap_err()
            .to_string();
        assert!(e.contains("'CA'"), "{e}");
    }
}
