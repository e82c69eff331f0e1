//! `cargo xtask ros`: the ROS 2 nodes of `hri-ros2` (docs/ros2.md). Each node runs until the
//! process is interrupted (the simulated robot: for its simulated duration).

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use clap::Subcommand;
use experiment::data::dataset::Dataset;
use experiment::sim::control_loop::{controller_config, start_posture};
use hri_ros2::config::{from_toml_over, load_model, Robot};
use hri_ros2::setup::{TrialArgs, TrialSetup};
use hri_ros2::sim_robot::SimHumanConfig;
use hri_ros2::trial::{run_dds_trial, run_in_process_recorded, trial_nodes};
use hri_ros2::Model;
use hri_ros2::{
    ControllerNode, ControllerNodeConfig, NetworkNode, NetworkNodeConfig, SimRobotConfig,
    SimRobotNode,
};

use crate::Res;

/// The subcommands of `cargo xtask ros`.
#[derive(Subcommand)]
pub enum RosCmd {
    /// `hri_network`: error regression at 4 Hz on /joint_states, publishing /theta_net and
    /// /hri_network/latent.
    Network {
        /// The trained model (`model.bin`).
        #[arg(long)]
        model: PathBuf,
        /// The robot's intention: a sequence label of the model.
        #[arg(long, default_value = "B")]
        intention: String,
        /// Node parameters (TOML, keys of `NetworkNodeConfig`; docs/ros2.md).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The robot's description file (docs/robots.md); default the bundled Torobo.
        #[arg(long)]
        robot: Option<PathBuf>,
        /// DDS domain id (overrides the file).
        #[arg(long)]
        domain: Option<u16>,
        /// Follow /clock.
        #[arg(long)]
        use_sim_time: bool,
    },
    /// `hri_controller`: the hybrid controller at 100 Hz, publishing
    /// /position_controller/commands.
    Controller {
        /// Node parameters (TOML, keys of `ControllerNodeConfig`, over the robot's values;
        /// docs/ros2.md).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The robot's description file (docs/robots.md); default the bundled Torobo.
        #[arg(long)]
        robot: Option<PathBuf>,
        /// DDS domain id (overrides the file).
        #[arg(long)]
        domain: Option<u16>,
        /// Follow /clock.
        #[arg(long)]
        use_sim_time: bool,
        /// Command topic (overrides the file), e.g. /forward_position_controller/commands.
        #[arg(long)]
        commands: Option<String>,
    },
    /// `hri_sim_robot`: the simulated robot (and optionally the simulated human) behind
    /// /joint_states, /position_controller/commands and /clock.
    SimRobot {
        /// Node parameters (TOML, keys of `SimRobotConfig`, over the robot's plant;
        /// docs/ros2.md).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The robot's description file (docs/robots.md); default the bundled Torobo.
        #[arg(long)]
        robot: Option<PathBuf>,
        /// DDS domain id (overrides the file).
        #[arg(long)]
        domain: Option<u16>,
        /// Start in the first posture of this primitive of the data set.
        #[arg(long, default_value = "B")]
        intention: String,
        /// A simulated human leading toward this primitive (none: nobody touches the robot).
        #[arg(long)]
        human_target: Option<String>,
        /// The human's trial 1..=3.
        #[arg(long, default_value_t = 1)]
        trial: usize,
        /// Seed of the plant's noise and the human's tremor.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Simulated seconds to run.
        #[arg(long)]
        duration: Option<f64>,
        /// Simulated s per wall s (0: as fast as possible).
        #[arg(long)]
        rtf: Option<f64>,
        /// The data set of the primitives.
        #[arg(long, default_value = "datasets/primitives")]
        dataset: PathBuf,
    },
    /// One protocol trial over DDS (the three nodes in this process, lock-step, simulated
    /// time) against the same trial in process; prints the comparison.
    Trial {
        /// The trained model.
        #[arg(
            long,
            default_value = "crates/experiment/tests/fixtures/models/mod.bin"
        )]
        model: PathBuf,
        /// The robot's intention.
        #[arg(long, default_value = "B")]
        intention: String,
        /// The human's target.
        #[arg(long, default_value = "C")]
        target: String,
        /// Trial 1..=3.
        #[arg(long, default_value_t = 1)]
        trial: usize,
        /// Network steps.
        #[arg(long, default_value_t = 300)]
        steps: usize,
        /// DDS domain id.
        #[arg(long, default_value_t = 71)]
        domain: u16,
        /// The robot's description file (docs/robots.md; the protocol config's robot); default
        /// the bundled Torobo.
        #[arg(long)]
        robot: Option<PathBuf>,
        /// A protocol config (TOML, keys of `ProtocolConfig`, e.g. the human's `[human]` gains
        /// for the robot's arm) over the robot's defaults; `--steps` replaces its `steps`.
        #[arg(long)]
        config: Option<PathBuf>,
        /// The data set of the primitives.
        #[arg(long, default_value = "datasets/primitives")]
        dataset: PathBuf,
        /// Recording and live streaming of the trial (its in-process twin, which the DDS
        /// trial equals step for step; it runs first).
        #[command(flatten)]
        rec: crate::record::RecordArgs,
    },
}

fn primitive(ds: &Dataset, label: &str, dataset: &Path) -> Result<Vec<f64>, String> {
    ds.sequence(label)
        .map(|s| s.values().to_vec())
        .ok_or_else(|| format!("{}: no primitive '{label}'", dataset.display()))
}

/// The robot of `--robot`, or the bundled Torobo.
fn robot(path: Option<&Path>) -> Result<Robot, String> {
    path.map_or_else(
        || Ok(Robot::default()),
        |p| Robot::from_file(p).map_err(|e| e.to_string()),
    )
}

fn model_sequence(model: &Model, label: &str, path: &Path) -> Result<usize, String> {
    model.labels.iter().position(|l| l == label).ok_or_else(|| {
        format!(
            "{}: the model has no sequence '{label}' (has {:?})",
            path.display(),
            model.labels
        )
    })
}

/// Runs a `ros` subcommand.
pub fn ros(cmd: RosCmd) -> Res {
    let stop = AtomicBool::new(false);
    match cmd {
        RosCmd::Network {
            model,
            intention,
            config,
            robot: r,
            domain,
            use_sim_time,
        } => {
            let m = load_model(&model)?;
            let base = NetworkNodeConfig {
                robot: robot(r.as_deref())?,
                ..NetworkNodeConfig::default()
            };
            let mut cfg = from_toml_over(&base, config.as_deref())?;
            cfg.regressor.intention = model_sequence(&m, &intention, &model)?;
            cfg.domain_id = domain.unwrap_or(cfg.domain_id);
            cfg.use_sim_time |= use_sim_time;
            let mut node = NetworkNode::new(&m, cfg)?;
            eprintln!("hri_network: running (Ctrl-C stops)");
            node.run(&stop)?;
        }
        RosCmd::Controller {
            config,
            robot: r,
            domain,
            use_sim_time,
            commands,
        } => {
            let base = ControllerNodeConfig::for_robot(robot(r.as_deref())?)?;
            let mut cfg = from_toml_over(&base, config.as_deref())?;
            cfg.domain_id = domain.unwrap_or(cfg.domain_id);
            cfg.use_sim_time |= use_sim_time;
            if let Some(c) = commands {
                cfg.topics.commands = c;
            }
            let mut node = ControllerNode::new(cfg)?;
            eprintln!("hri_controller: running (Ctrl-C stops)");
            node.run(&stop)?;
        }
        RosCmd::SimRobot {
            config,
            robot: r,
            domain,
            intention,
            human_target,
            trial,
            seed,
            duration,
            rtf,
            dataset,
        } => {
            let ds = Dataset::load(&dataset)?;
            let base = SimRobotConfig::for_robot(robot(r.as_deref())?);
            let mut cfg = from_toml_over(&base, config.as_deref())?;
            cfg.domain_id = domain.unwrap_or(cfg.domain_id);
            cfg.plant.seed = seed;
            cfg.duration_s = duration.unwrap_or(cfg.duration_s);
            cfg.real_time_factor = rtf.unwrap_or(cfg.real_time_factor);
            if cfg.q0.is_empty() {
                let first = primitive(&ds, &intention, &dataset)?;
                let nl = cfg.robot.n_learned();
                if first.len() < nl {
                    return Err(format!(
                        "{}: primitive '{intention}' has {} values, fewer than the {nl} learned joints of '{}'",
                        dataset.display(),
                        first.len(),
                        cfg.robot.name()
                    )
                    .into());
                }
                let held = controller_config(&cfg.robot)?.held_reference;
                cfg.q0 = start_posture(&cfg.robot, &first[..nl], &held);
            }
            if let Some(t) = human_target {
                cfg.human = Some(SimHumanConfig {
                    human: Default::default(),
                    target: primitive(&ds, &t, &dataset)?,
                    trial,
                    seed,
                    start_s: 0.5,
                    observe_period_s: 1.0 / experiment::paper::NETWORK_HZ,
                });
            }
            let mut node = SimRobotNode::new(cfg)?;
            let r = node.run(&stop)?;
            println!("{r:#?}");
        }
        RosCmd::Trial {
            model,
            intention,
            target,
            trial,
            steps,
            domain,
            robot: r,
            config,
            dataset,
            rec,
        } => {
            if rec.record_trials.is_some() {
                return Err("ros trial: --record-trials does not apply (one trial)".into());
            }
            let TrialSetup {
                model: m,
                observer,
                primitives: prims,
                spec,
                own,
                cfg,
            } = TrialSetup::load(&TrialArgs {
                model: &model,
                dataset: &dataset,
                intention: &intention,
                target: &target,
                trial,
                steps,
                robot: r.as_deref(),
                config: config.as_deref(),
            })?;
            let t0 = std::time::Instant::now();
            let (plan, _live) = rec.plan()?;
            let probe = match &plan {
                Some(p) => {
                    p.create_dir()?;
                    let robot = cfg.robot()?;
                    let mut meta = std::collections::BTreeMap::new();
                    meta.insert("study".to_string(), "ros trial (in process)".to_string());
                    meta.insert("intention".to_string(), intention.clone());
                    meta.insert("target".to_string(), target.clone());
                    meta.insert("trial".to_string(), trial.to_string());
                    let name = format!("ros_trial_{intention}{target}_{trial}");
                    Some(p.start_on(&robot, &name, robot.n_learned(), meta)?)
                }
                None => None,
            };
            let local = run_in_process_recorded(&m, &observer, &prims, spec, &cfg, probe)?;
            let local_s = t0.elapsed().as_secs_f64();
            let nodes = trial_nodes(&m, &prims, own, spec, &cfg, domain)?;
            let dds = run_dds_trial(&m, nodes, steps, 3600.0)?;
            let (mut same_net, mut same_hat, mut d_net, mut d_eff) = (0, 0, 0.0f64, 0.0f64);
            let (mut pi_local, mut pi_dds) = (0, 0);
            for (a, b) in local.iter().zip(&dds.steps) {
                let (ca, cb) = (
                    observer.classify(&a.theta_net)?,
                    observer.classify(&b.theta_net)?,
                );
                same_net += usize::from(ca == cb);
                same_hat += usize::from(
                    observer.classify(&a.theta_hat)? == observer.classify(&b.theta_hat)?,
                );
                pi_local += usize::from(ca == spec.target);
                pi_dds += usize::from(cb == spec.target);
                for j in 0..a.theta_net.len().min(b.theta_net.len()) {
                    d_net = d_net.max((a.theta_net[j] - b.theta_net[j]).abs());
                }
                d_eff = d_eff.max((a.effort - b.effort).abs());
            }
            let mean = |r: &[hri_ros2::trial::StepRow]| {
                r.iter().map(|s| s.effort).sum::<f64>() / r.len().max(1) as f64
            };
            println!("trial {intention} -> {target}, trial {trial}, {steps} steps");
            println!(
                "in process: {local_s:.1} s wall; over DDS: {:.1} s wall, {} commands",
                dds.wall_s, dds.sim.commands
            );
            println!("classes equal: theta_net {same_net}/{steps}, theta_hat {same_hat}/{steps}");
            println!(
                "p(I): in process {:.3}, DDS {:.3}",
                pi_local as f64 / steps as f64,
                pi_dds as f64 / steps as f64
            );
            println!(
                "mean E_t: in process {:.4} N m, DDS {:.4} N m",
                mean(&local),
                mean(&dds.steps)
            );
            println!("max |d theta_net| {d_net:e} rad, max |d E_t| {d_eff:e} N m");
        }
    }
    Ok(())
}
