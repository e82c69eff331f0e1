//! Fig. 7 of the paper: the right elbow follows a sinusoidal limit-cycle reference while a
//! person pushes it congruently (with the motion) or incongruently (against it).
//!
//! Closed loop at the rates of spec section 6 (controller 100 Hz, planner / servo / physics
//! 1 kHz), [`hybrid_ctrl::Controller`] in `M_inter` with its default configuration, the
//! `torobo-model` plant with sensor noise and the perturbed controller-side model. theta_net is
//! the sinusoid sampled and held at the network rate (4 Hz), like a network output. The person
//! holds the right wrist from [`PUSH_ON_S`] to [`PUSH_OFF_S`] and pulls the elbow toward the angle
//! they want with a clipped spring-damper; the force acts along the elbow's Jacobian column at
//! the wrist, so the shoulder feels part of it too. Writes `fig7_<condition>.{png,svg,csv}`.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use hybrid_ctrl::{ControllerConfig, CtrlError, JointMode, N_JOINTS, N_LEARNED, RIGHT_ELBOW};
use torobo_model::nalgebra::Vector3;
use torobo_model::{ExtForce, FrameId, Model, ModelError, Plant, PlantConfig, PlantError};

use crate::io::run::{write_csv_table, RunError};
use crate::plot::{Figure, Legend, LineChart, LineStyle, PlotError, RGBColor, Series, PALETTE};
use crate::sim::control_loop::{ControlLoop, LoopError};
use crate::sim::record::{Probe, RecordPlan, TrialSelection};

/// Elbow reference: centre, rad.
pub const REF_CENTRE: f64 = 0.8;
/// Elbow reference: amplitude, rad.
pub const REF_AMPLITUDE: f64 = 0.4;
/// Elbow reference: frequency, Hz.
pub const REF_FREQUENCY_HZ: f64 = 0.2;
pub use crate::paper::NETWORK_HZ;
/// Plotted duration after the start-up calibration, s.
pub const DURATION_S: f64 = 15.0;
/// The person takes hold of the wrist, s.
pub const PUSH_ON_S: f64 = 5.0;
/// The person lets go, s.
pub const PUSH_OFF_S: f64 = 10.0;
/// Grip ramp (on and off), s.
pub const GRIP_RAMP_S: f64 = 0.3;
/// The person's stiffness toward the angle they want, N m/rad (at the elbow).
pub const HUMAN_STIFFNESS: f64 = 6.0;
/// The person's damping, N m s/rad.
pub const HUMAN_DAMPING: f64 = 0.2;
/// Largest elbow torque the person applies, N m.
pub const HUMAN_MAX_TORQUE: f64 = 1.5;
/// Congruent person: phase lead over the robot's reference, s.
pub const CONGRUENT_LEAD_S: f64 = 0.4;
/// Congruent person: amplitude of the wanted motion, rad.
pub const CONGRUENT_AMPLITUDE: f64 = 0.5;

/// What the person wants relative to the robot's reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interaction {
    /// The same motion, slightly ahead and wider: the push helps.
    Congruent,
    /// The mirrored motion (anti-phase): the push opposes.
    Incongruent,
}

impl Interaction {
    /// File-name tag.
    pub fn name(self) -> &'static str {
        match self {
            Interaction::Congruent => "congruent",
            Interaction::Incongruent => "incongruent",
        }
    }

    /// The elbow angle the person wants at time t, rad.
    pub fn wanted(self, t: f64) -> f64 {
        let w = 2.0 * PI * REF_FREQUENCY_HZ;
        match self {
            Interaction::Congruent => {
                REF_CENTRE + CONGRUENT_AMPLITUDE * (w * (t + CONGRUENT_LEAD_S)).sin()
            }
            Interaction::Incongruent => REF_CENTRE - REF_AMPLITUDE * (w * t).sin(),
        }
    }
}

/// Errors of the demo.
#[derive(Debug, thiserror::Error)]
pub enum ControlDemoError {
    /// The robot model could not be built.
    #[error("control demo: robot model: {0}")]
    Model(#[from] ModelError),
    /// The plant rejected a configuration or diverged.
    #[error("control demo: plant: {0}")]
    Plant(#[from] PlantError),
    /// The controller rejected its configuration.
    #[error("control demo: controller: {0}")]
    Ctrl(#[from] CtrlError),
    /// A figure could not be drawn or written.
    #[error("control demo: {0}")]
    Plot(#[from] PlotError),
    /// A CSV could not be written.
    #[error("control demo: {0}")]
    Csv(#[from] RunError),
    /// The closed loop failed.
    #[error("control demo: {0}")]
    Loop(#[from] LoopError),
    /// A recording could not be written (`docs/recordings.md`).
    #[error("control demo: {0}")]
    Record(#[from] hri_record::RecordError),
}

/// Numbers of one condition (elbow only).
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionSummary {
    /// The interaction.
    pub interaction: Interaction,
    /// The figure (PNG).
    pub png: PathBuf,
    /// The figure (SVG).
    pub svg: PathBuf,
    /// The traces.
    pub csv: PathBuf,
    /// RMS of theta_hat - theta_net without the person (after the first second), rad.
    pub rms_free: f64,
    /// Largest |tau_ext_hat| without the person, N m.
    pub max_tau_ext_free: f64,
    /// Share of the grip time the elbow was compliant.
    pub compliant_share: f64,
    /// Mean |elbow torque| the person applied while holding, N m.
    pub mean_human_torque: f64,
    /// Largest |theta_hat - theta_net| while held, rad.
    pub max_deviation_held: f64,
    /// Active <-> compliant switches of the elbow while held.
    pub switches_held: usize,
    /// RMS of tau_ext_hat - the person's elbow torque while held (after the grip ramp), N m.
    pub estimate_rms_error_held: f64,
}

/// One sample per controller period.
#[derive(Debug, Clone, Copy, Default)]
struct Sample {
    t: f64,
    theta_net: f64,
    theta_hat: f64,
    theta_star: f64,
    tau_ext_hat: f64,
    tau_human: f64,
    wanted: f64,
    grip: f64,
    compliant: bool,
}

/// Arms lowered (shoulder flexion 1.2 rad), elbows at the reference centre; torso/head at 0.
fn posture() -> [f64; N_JOINTS] {
    let arm = [0.0, 1.2, 0.0, REF_CENTRE, 0.0, 0.0];
    let mut q = [0.0; N_JOINTS];
    q[..6].copy_from_slice(&arm);
    q[6..12].copy_from_slice(&arm);
    q
}

/// The held network reference at time t (sampled at [`NETWORK_HZ`]), rad.
fn theta_net(t: f64) -> f64 {
    let th = (t * NETWORK_HZ).floor() / NETWORK_HZ;
    REF_CENTRE + REF_AMPLITUDE * (2.0 * PI * REF_FREQUENCY_HZ * th).sin()
}

/// Grip strength 0..1 at time t (ramps on and off).
fn grip(t: f64) -> f64 {
    let on = ((t - PUSH_ON_S) / GRIP_RAMP_S).clamp(0.0, 1.0);
    let off = ((PUSH_OFF_S - t) / GRIP_RAMP_S).clamp(0.0, 1.0);
    on.min(off)
}

/// The person's elbow torque at the current state: a clipped spring-damper toward `wanted`,
/// scaled by the grip.
fn human_torque(plant: &Plant, wanted: f64, grip: f64) -> f64 {
    let (theta, v) = (plant.q()[RIGHT_ELBOW], plant.v()[RIGHT_ELBOW]);
    grip * (HUMAN_STIFFNESS * (wanted - theta) - HUMAN_DAMPING * v)
        .clamp(-HUMAN_MAX_TORQUE, HUMAN_MAX_TORQUE)
}

fn simulate(
    interaction: Interaction,
    seed: u64,
    cfg: &ControllerConfig,
    mut rec: Option<&mut Probe>,
) -> Result<Vec<Sample>, ControlDemoError> {
    let wrist: FrameId = Model::torobo().frame("right_arm/flange")?;
    let pcfg = PlantConfig {
        seed,
        ..PlantConfig::default()
    };
    let (dt, sub) = (pcfg.dt, pcfg.controller_ticks);
    let period = dt * sub as f64;
    let q0 = posture();
    let mut lp = ControlLoop::new(pcfg, cfg.clone(), &q0)?;
    let mut net = [0.0; N_LEARNED];
    net.copy_from_slice(&q0[..N_LEARNED]);
    let calib = cfg.calibration_ticks as usize;
    let n_periods = calib + (DURATION_S / period).round() as usize;
    let mut out = Vec::with_capacity(n_periods - calib);
    for k in 0..n_periods {
        // Time of the plotted trace: 0 when the calibration ends.
        let t0 = (k as f64 - calib as f64) * period;
        let running = k >= calib;
        if running {
            net[RIGHT_ELBOW] = theta_net(t0);
        }
        // The person acts at the servo rate: spring-damper toward the wanted elbow angle,
        // as a force along the elbow's Jacobian column at the wrist.
        let mut servo_tick = 0usize;
        let mut tau_sum = 0.0;
        if running && k == calib {
            if let Some(r) = rec.as_deref_mut() {
                r.set_start(lp.plant.time());
            }
        }
        let o = lp.period(&net, |plant, wrenches| {
            let t = t0 + servo_tick as f64 * dt;
            servo_tick += 1;
            let g = if running { grip(t) } else { 0.0 };
            if g == 0.0 {
                if let (true, Some(r)) = (running, rec.as_deref_mut()) {
                    r.tick_with(plant, ([0.0; 3], [0.0; 3]), ([0.0; 3], [0.0; 3]));
                }
                return;
            }
            let tau_h = human_torque(plant, interaction.wanted(t), g);
            tau_sum += tau_h;
            let jac = plant.frame_jacobian(wrist, &Vector3::zeros());
            let col = Vector3::new(
                jac[(0, RIGHT_ELBOW)],
                jac[(1, RIGHT_ELBOW)],
                jac[(2, RIGHT_ELBOW)],
            );
            let force = col * (tau_h / col.norm_squared());
            wrenches.push(ExtForce {
                frame: wrist,
                point: Vector3::zeros(),
                force,
                torque: Vector3::zeros(),
            });
            if let (true, Some(r)) = (running, rec.as_deref_mut()) {
                let f = [force.x, force.y, force.z];
                r.tick_with(plant, ([0.0; 3], [0.0; 3]), (f, [0.0; 3]));
            }
        })?;
        let (theta_star, tau_ext_hat, mode) = (
            o.theta_star[RIGHT_ELBOW],
            o.tau_ext_hat[RIGHT_ELBOW],
            o.mode[RIGHT_ELBOW],
        );
        if let (true, Some(r)) = (running, rec.as_deref_mut()) {
            r.period(lp.plant.time(), lp.ctrl.output())?;
        }
        if running {
            out.push(Sample {
                t: t0,
                theta_net: net[RIGHT_ELBOW],
                theta_hat: lp.input().theta_hat[RIGHT_ELBOW],
                theta_star,
                tau_ext_hat,
                tau_human: tau_sum / sub as f64,
                wanted: interaction.wanted(t0),
                grip: grip(t0),
                compliant: mode == JointMode::Compliant,
            });
        }
    }
    Ok(out)
}

fn summarise(
    interaction: Interaction,
    s: &[Sample],
    files: (PathBuf, PathBuf, PathBuf),
) -> ConditionSummary {
    let free: Vec<&Sample> = s.iter().filter(|x| x.grip == 0.0 && x.t >= 1.0).collect();
    let held: Vec<&Sample> = s.iter().filter(|x| x.grip > 0.0).collect();
    let nf = free.len().max(1) as f64;
    let nh = held.len().max(1) as f64;
    ConditionSummary {
        interaction,
        png: files.0,
        svg: files.1,
        csv: files.2,
        rms_free: (free
            .iter()
            .map(|x| (x.theta_hat - x.theta_net).powi(2))
            .sum::<f64>()
            / nf)
            .sqrt(),
        max_tau_ext_free: free.iter().map(|x| x.tau_ext_hat.abs()).fold(0.0, f64::max),
        compliant_share: held.iter().filter(|x| x.compliant).count() as f64 / nh,
        mean_human_torque: held.iter().map(|x| x.tau_human.abs()).sum::<f64>() / nh,
        max_deviation_held: held
            .iter()
            .map(|x| (x.theta_hat - x.theta_net).abs())
            .fold(0.0, f64::max),
        switches_held: held
            .windows(2)
            .filter(|w| w[0].compliant != w[1].compliant)
            .count(),
        estimate_rms_error_held: {
            let full: Vec<&&Sample> = held.iter().filter(|x| x.grip == 1.0).collect();
            let n = full.len().max(1) as f64;
            (full
                .iter()
                .map(|x| (x.tau_ext_hat - x.tau_human).powi(2))
                .sum::<f64>()
                / n)
                .sqrt()
        },
    }
}

fn figure(interaction: Interaction, s: &[Sample], tau_th: f64) -> Figure {
    // Legend columns take their width from the longest label: pad so both panels align.
    const LABEL_WIDTH: usize = 22;
    let lab = |l: &str| format!("{l:<LABEL_WIDTH$}");
    let t: Vec<f64> = s.iter().map(|x| x.t).collect();
    let col = |f: fn(&Sample) -> f64| s.iter().map(f).collect::<Vec<f64>>();
    let grey = RGBColor(110, 110, 110);
    let light = RGBColor(150, 150, 150);
    let wanted: Vec<f64> = s
        .iter()
        .map(|x| if x.grip > 0.0 { x.wanted } else { f64::NAN })
        .collect();
    let bar = 2.6 * tau_th;
    let compliant: Vec<f64> = s
        .iter()
        .map(|x| if x.compliant { bar } else { f64::NAN })
        .collect();
    let angles = LineChart {
        title: "right elbow angle".into(),
        y_label: "angle (rad)".into(),
        series: vec![
            Series::line(
                lab("θ_net (network, 4 Hz)"),
                t.clone(),
                col(|x| x.theta_net),
            )
            .with_color(PALETTE[0]),
            Series::line(lab("measured θ"), t.clone(), col(|x| x.theta_hat)).with_color(PALETTE[3]),
            Series::line(lab("angle the person wants"), t.clone(), wanted)
                .with_color(grey)
                .with_style(LineStyle::Dashed),
        ],
        legend: Legend::OutsideRight,
        ..LineChart::default()
    };
    let torques = LineChart {
        title: "right elbow torque".into(),
        y_label: "torque (N m)".into(),
        series: vec![
            Series::line(lab("person's torque"), t.clone(), col(|x| x.tau_human))
                .with_color(light)
                .with_style(LineStyle::Dashed),
            Series::line(lab("estimated τ_ext"), t.clone(), col(|x| x.tau_ext_hat))
                .with_color(PALETTE[2]),
            Series::line(lab("±τ_th"), t.clone(), vec![tau_th; t.len()])
                .with_color(PALETTE[7])
                .with_style(LineStyle::Dashed)
                .with_width(1),
            Series::line("", t.clone(), vec![-tau_th; t.len()])
                .with_color(PALETTE[7])
                .with_style(LineStyle::Dashed)
                .with_width(1),
            Series::line(lab("compliant"), t, compliant)
                .with_color(PALETTE[1])
                .with_width(6),
        ],
        y_range: Some((-bar - 0.2 * tau_th, bar + 0.4 * tau_th)),
        legend: Legend::OutsideRight,
        ..LineChart::default()
    };
    let title = format!(
        "Fig. 7, {} interaction: the person holds the wrist from {PUSH_ON_S} s to {PUSH_OFF_S} s",
        interaction.name()
    );
    Figure::stacked(title, "time (s)", vec![angles, torques])
}

/// Run both conditions with the default controller configuration, write
/// `fig7_<condition>.png|svg|csv` into `out_dir`, return the numbers.
pub fn run_control_demo(
    out_dir: &Path,
    seed: u64,
) -> Result<Vec<ConditionSummary>, ControlDemoError> {
    run_control_demo_with(out_dir, seed, &ControllerConfig::default())
}

/// [`run_control_demo`] with a given controller configuration (e.g. loaded from TOML).
pub fn run_control_demo_with(
    out_dir: &Path,
    seed: u64,
    cfg: &ControllerConfig,
) -> Result<Vec<ConditionSummary>, ControlDemoError> {
    run_control_demo_recorded(out_dir, seed, cfg, None)
}

/// [`run_control_demo_with`], recording each condition as `<record>/control_demo_<condition>.mcap`
/// when `record` is given (`docs/recordings.md`; no network channels: the reference is fixed).
pub fn run_control_demo_recorded(
    out_dir: &Path,
    seed: u64,
    cfg: &ControllerConfig,
    record: Option<&Path>,
) -> Result<Vec<ConditionSummary>, ControlDemoError> {
    let plan = record.map(|d| RecordPlan::new(d, TrialSelection::all()));
    if let Some(p) = &plan {
        p.create_dir()?;
    }
    std::fs::create_dir_all(out_dir).map_err(|source| RunError::Io {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let tau_th = cfg.tau_th[RIGHT_ELBOW];
    let mut summaries = Vec::with_capacity(2);
    for (i, interaction) in [Interaction::Congruent, Interaction::Incongruent]
        .into_iter()
        .enumerate()
    {
        let mut probe = match &plan {
            Some(p) => {
                let mut meta = std::collections::BTreeMap::new();
                meta.insert("study".to_string(), "control-demo".to_string());
                meta.insert("condition".to_string(), interaction.name().to_string());
                meta.insert("seed".to_string(), seed.wrapping_add(i as u64).to_string());
                meta.insert(
                    "manifest".to_string(),
                    serde_json::to_string(cfg).expect("a config serialises"),
                );
                Some(p.start(
                    &format!("control_demo_{}", interaction.name()),
                    N_LEARNED,
                    meta,
                )?)
            }
            None => None,
        };
        let samples = simulate(
            interaction,
            seed.wrapping_add(i as u64),
            cfg,
            probe.as_mut(),
        )?;
        if let Some(p) = probe {
            p.finish()?;
        }
        let stem = out_dir.join(format!("fig7_{}", interaction.name()));
        let saved = figure(interaction, &samples, tau_th).save(&stem)?;
        let csv = stem.with_extension("csv");
        let headers = [
            "t_s",
            "theta_net_rad",
            "theta_hat_rad",
            "theta_star_rad",
            "tau_ext_hat_nm",
            "tau_human_nm",
            "wanted_rad",
            "grip",
            "compliant",
        ];
        write_csv_table(
            &csv,
            &headers,
            samples.iter().map(|x| {
                [
                    x.t,
                    x.theta_net,
                    x.theta_hat,
                    x.theta_star,
                    x.tau_ext_hat,
                    x.tau_human,
                    x.wanted,
                    x.grip,
                    f64::from(u8::from(x.compliant)),
                ]
            }),
        )?;
        summaries.push(summarise(
            interaction,
            &samples,
            (saved.png, saved.svg, csv),
        ));
    }
    Ok(summaries)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_and_grip_shapes() {
        assert_eq!(theta_net(0.1), REF_CENTRE);
        assert_eq!(theta_net(0.26), theta_net(0.49));
        assert_ne!(theta_net(0.24), theta_net(0.26));
        assert_eq!(grip(PUSH_ON_S - 0.1), 0.0);
        assert_eq!(grip(0.5 * (PUSH_ON_S + PUSH_OFF_S)), 1.0);
        assert!((grip(PUSH_OFF_S - 0.5 * GRIP_RAMP_S) - 0.5).abs() < 1e-12);
        let w = Interaction::Incongruent.wanted(1.0) - REF_CENTRE;
        assert!((w + (theta_net(1.0) - REF_CENTRE)).abs() < 1e-12);
    }

    #[test]
    fn demo_writes_figures_and_the_push_makes_the_elbow_compliant() {
        let dir = tempfile::tempdir().unwrap();
        let s = run_control_demo(dir.path(), 7).unwrap();
        assert_eq!(s.len(), 2);
        for c in &s {
            assert!(c.png.exists() && c.svg.exists() && c.csv.exists());
            let rows = std::fs::read_to_string(&c.csv).unwrap().lines().count();
            assert_eq!(rows, 1 + (DURATION_S * 100.0) as usize);
            // No person: tracks and stays below the threshold.
            assert!(c.rms_free < 0.05, "{:?}: rms {}", c.interaction, c.rms_free);
            assert!(c.max_tau_ext_free < 0.5, "{:?}", c.interaction);
            assert!(
                c.compliant_share > 0.1,
                "{:?}: {}",
                c.interaction,
                c.compliant_share
            );
        }
        for c in &s {
            // The estimate sees the person's torque (filter lag aside).
            assert!(
                c.estimate_rms_error_held < 0.1,
                "{:?}: {}",
                c.interaction,
                c.estimate_rms_error_held
            );
            assert!(c.mean_human_torque > 0.3, "{:?}", c.interaction);
        }
        // Opposing the motion moves the elbow much further off its reference.
        let (con, inc) = (&s[0], &s[1]);
        assert!(inc.max_deviation_held > 2.0 * con.max_deviation_held);
    }
}
