//! `cargo xtask ros`: the ROS 2 nodes of `hri-ros2` (docs/ros2.md). Each node runs until the
//! process is interrupted (the simulated robot: for its simulated duration).

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use clap::Subcommand;
use experiment::data::dataset::Dataset;
use experiment::studies::protocol::ProtocolConfig;
use hri_ros2::config::{from_toml_or_default, load_model};
use hri_ros2::setup::{TrialArgs, TrialSetup};
use hri_ros2::sim_robot::SimHumanConfig;
use hri_ros2::trial::{run_dds_trial, run_in_process, trial_nodes};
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
        /// Node parameters (TOML, keys of `ControllerNodeConfig`; docs/ros2.md).
        #[arg(long)]
        config: Option<PathBuf>,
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
    /// `hri_sim_robot`: the simulated Torobo (and optionally the simulated human) behind
    /// /joint_states, /position_controller/commands and /clock.
    SimRobot {
        /// Node parameters (TOML, keys of `SimRobotConfig`; docs/ros2.md).
        #[arg(long)]
        config: Option<PathBuf>,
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
        /// The data set of the primitives.
        #[arg(long, default_value = "datasets/primitives")]
        dataset: PathBuf,
    },
}

fn primitive(ds: &Dataset, label: &str, dataset: &Path) -> Result<Vec<f64>, String> {
    ds.sequence(label)
        .map(|s| s.values().to_vec())
        .ok_or_else(|| format!("{}: no primitive '{label}'", dataset.display()))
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
            domain,
            use_sim_time,
        } => {
            let m = load_model(&model)?;
            let mut cfg: NetworkNodeConfig = from_toml_or_default(config.as_deref())?;
            cfg.regressor.intention = model_sequence(&m, &intention, &model)?;
            cfg.domain_id = domain.unwrap_or(cfg.domain_id);
            cfg.use_sim_time |= use_sim_time;
            let mut node = NetworkNode::new(&m, cfg)?;
            eprintln!("hri_network: running (Ctrl-C stops)");
            node.run(&stop)?;
        }
        RosCmd::Controller {
            config,
            domain,
            use_sim_time,
            commands,
        } => {
            let mut cfg: ControllerNodeConfig = from_toml_or_default(config.as_deref())?;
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
            let mut cfg: SimRobotConfig = from_toml_or_default(config.as_deref())?;
            cfg.domain_id = domain.unwrap_or(cfg.domain_id);
            cfg.plant.seed = seed;
            cfg.duration_s = duration.unwrap_or(cfg.duration_s);
            cfg.real_time_factor = rtf.unwrap_or(cfg.real_time_factor);
            if cfg.q0.is_empty() {
                let first = primitive(&ds, &intention, &dataset)?;
                let ctrl = hybrid_ctrl_defaults();
                let mut q0 = first[..12].to_vec();
                q0.extend_from_slice(&ctrl);
                cfg.q0 = q0;
            }
            if let Some(t) = human_target {
                cfg.human = Some(SimHumanConfig {
                    human: Default::default(),
                    target: primitive(&ds, &t, &dataset)?,
                    trial,
                    seed,
                    start_s: 0.5,
                    observe_period_s: 0.25,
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
            dataset,
        } => {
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
            })?;
            let t0 = std::time::Instant::now();
            let local = run_in_process(&m, &observer, &prims, spec, &cfg)?;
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
                for j in 0..12 {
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

/// The controller's held reference of the torso and head (the default configuration's).
fn hybrid_ctrl_defaults() -> Vec<f64> {
    ProtocolConfig::default().controller.held_reference.to_vec()
}
