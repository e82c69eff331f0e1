//! The project's main job (`cargo xtask reproduce`): trains the three profiles, then runs every
//! study of the paper in turn: the training figures (Figs. 4-5), the simulation study
//! (Fig. 6), the control demo (Fig. 7) and the 54-trial protocol (Tables II-III, Fig. 8).

use std::fmt::Write as _;
use std::path::PathBuf;

use crate::error::Error;
use crate::io::{DEFAULT_DATASET, DEFAULT_FIGURES, DEFAULT_RUNS};
use crate::jobs::train::{train_profiles, TrainFile, TrainSummary};
use crate::paper::{Profile, STUDY_SEED};
use crate::studies::control_demo::{run_control_demo, ConditionSummary};
use crate::studies::figures::training_figures;
use crate::studies::protocol::{run_protocol, ProtocolConfig, ProtocolReport};
use crate::studies::simulate::{run_simulation_opts, SimOptions};

/// What `reproduce` runs; [`Default`] is the paper's study on the built-in data set.
#[derive(Clone, Debug)]
pub struct ReproduceConfig {
    /// The data set (default `datasets/primitives`).
    pub dataset: PathBuf,
    /// Where the run directories go (`train-<profile>`, `protocol`; default `runs`).
    pub runs: PathBuf,
    /// Where figures and tables go (default `docs/figures`).
    pub figures: PathBuf,
    /// The training config of the three profiles (default: [`TrainFile::default`] with the
    /// training seed [`STUDY_SEED`]).
    pub train: TrainFile,
    /// Noise seeds of the generation error of Fig. 5.
    pub generation_seeds: u64,
    /// The simulation study (Fig. 6).
    pub simulate: SimOptions,
    /// The sensor-noise seed of the control demo (Fig. 7).
    pub control_demo_seed: u64,
    /// The protocol (Tables II-III, Fig. 8).
    pub protocol: ProtocolConfig,
}

impl Default for ReproduceConfig {
    fn default() -> Self {
        let mut train = TrainFile::default();
        train.train.seed = STUDY_SEED;
        Self {
            dataset: DEFAULT_DATASET.into(),
            runs: DEFAULT_RUNS.into(),
            figures: DEFAULT_FIGURES.into(),
            train,
            generation_seeds: 10,
            simulate: SimOptions::default(),
            control_demo_seed: 1,
            protocol: ProtocolConfig::default(),
        }
    }
}

/// What `reproduce` made: the trainings and each study's tables.
#[derive(Debug)]
pub struct ReproduceReport {
    /// The three trainings, in the order of [`Profile::ALL`].
    pub trainings: Vec<TrainSummary>,
    /// Figs. 4-5: the training figures' table (markdown).
    pub training_figures: String,
    /// Fig. 6: the simulation study's tables (markdown).
    pub simulation: String,
    /// Fig. 7: the two conditions of the control demo.
    pub control_demo: Vec<ConditionSummary>,
    /// Tables II-III and Fig. 8.
    pub protocol: ProtocolReport,
    /// Wall time of each phase in seconds, in the order run (trainings, training figures,
    /// simulation, control demo, protocol).
    pub phase_seconds: Vec<(&'static str, f64)>,
}

impl ReproduceReport {
    /// Every table of the report, in markdown, in the paper's order.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        for t in &self.trainings {
            let _ = match t.log.last() {
                Some(r) => writeln!(
                    s,
                    "{}: {} epochs; final recon {:.4e}, loss {:.4e}, generation MSE {:.3e} rad^2",
                    t.dir.display(),
                    t.epoch,
                    r.recon,
                    r.loss,
                    r.gen_mse
                ),
                None => writeln!(s, "{}: {} epochs", t.dir.display(), t.epoch),
            };
        }
        let _ = writeln!(s, "\n{}", self.training_figures);
        let _ = writeln!(s, "{}", self.simulation);
        s.push_str(&control_demo_table(&self.control_demo));
        let _ = writeln!(s, "\n{}", self.protocol.markdown);
        let phases: Vec<String> = self
            .phase_seconds
            .iter()
            .map(|(name, t)| format!("{name} {t:.1} s"))
            .collect();
        let _ = writeln!(s, "Wall time per phase: {}.", phases.join(", "));
        s
    }
}

/// Fig. 7's summary as a markdown table.
pub fn control_demo_table(c: &[ConditionSummary]) -> String {
    let mut s = String::from(
        "Fig. 7 (the right elbow under the hybrid controller):\n\n\
         | push | compliant share | max deviation held (rad) | switches | torque estimate RMS \
         (N m) | figure |\n|---|---|---|---|---|---|\n",
    );
    for c in c {
        let _ = writeln!(
            s,
            "| {:?} | {:.2} | {:.3} | {} | {:.3} | {} |",
            c.interaction,
            c.compliant_share,
            c.max_deviation_held,
            c.switches_held,
            c.estimate_rms_error_held,
            c.png.display()
        );
    }
    s
}

/// Runs the whole study: trains (or resumes) the three profiles in parallel, then the studies in
/// the paper's order. With `progress`, the trainings show their bars on it.
pub fn reproduce(
    cfg: &ReproduceConfig,
    progress: Option<&indicatif::MultiProgress>,
) -> Result<ReproduceReport, Error> {
    let mut phase_seconds = Vec::new();
    let mut clock = std::time::Instant::now();
    let mut lap = |name: &'static str| {
        phase_seconds.push((name, clock.elapsed().as_secs_f64()));
        clock = std::time::Instant::now();
    };
    let profiles: Vec<String> = Profile::ALL.iter().map(|p| p.name().to_string()).collect();
    let results = train_profiles(
        &profiles,
        &cfg.dataset,
        &cfg.runs,
        &cfg.train,
        true,
        progress,
    )?;
    let trainings = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    lap("trainings");
    let training_figures = training_figures(&cfg.runs, &cfg.figures, cfg.generation_seeds)?;
    lap("training figures");
    let simulation = run_simulation_opts(&cfg.runs, &cfg.dataset, &cfg.figures, &cfg.simulate)?;
    lap("simulation");
    let control_demo = run_control_demo(&cfg.figures, cfg.control_demo_seed)?;
    lap("control demo");
    let protocol = run_protocol(
        &cfg.runs,
        &cfg.dataset,
        &cfg.runs.join("protocol"),
        &cfg.figures,
        &cfg.protocol,
    )?;
    lap("protocol");
    Ok(ReproduceReport {
        trainings,
        training_figures,
        simulation,
        control_demo,
        protocol,
        phase_seconds,
    })
}
