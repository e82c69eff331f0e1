//! Recording one primitive in closed loop and measuring it against the reference.

use hybrid_ctrl::{JointMode, RobotMode};
use torobo_model::{PlantConfig, RobotDescription};

use super::config::{TeachConfig, TeachError, MAX_SHIFT, PER_RAD};
use super::report::{derived_seed, rms_diff, row, PrimitiveReport};
use crate::sim::control_loop::ControlLoop;
use crate::sim::human::Human;
use crate::sim::record::Probe;

/// What the recording loop measured besides the angles.
pub(super) struct LoopStats {
    force_sum: f64,
    force_max: f64,
    effort_sum: f64,
    compliant: usize,
    periods: usize,
}

/// Guides `robot` along one designed primitive and records `steps` rows of the sensed angles of
/// its learned joints.
#[allow(clippy::too_many_arguments)]
pub(super) fn record_one(
    robot: &RobotDescription,
    label: &str,
    designed: &[f64],
    index: usize,
    periods_per_step: usize,
    lead_steps: usize,
    cfg: &TeachConfig,
    mut rec: Option<&mut Probe>,
) -> Result<(Vec<f64>, LoopStats), TeachError> {
    let n = robot.n_learned();
    let t_len = designed.len() / n;
    // The demonstrator's step 0 is the designed step `-lead_steps`, so that recorded step k is
    // designed step k.
    let start = (t_len - lead_steps % t_len) % t_len;
    let mut target = Vec::with_capacity(designed.len());
    for i in 0..t_len {
        target.extend_from_slice(row(designed, n, (start + i) as i64));
    }
    let lp_err = |source| TeachError::Loop {
        label: label.to_owned(),
        source: Box::new(source),
    };
    let plant_cfg = PlantConfig {
        seed: derived_seed(cfg.seed, 2 * index as u64),
        ..cfg.plant.clone()
    };
    let held = cfg
        .controller
        .resolved(robot.n_learned(), robot.held().len())
        .map_err(|e| lp_err(e.into()))?
        .held_reference;
    let q0 = crate::sim::control_loop::start_posture(robot, &target[..n], &held);
    let mut lp = ControlLoop::new(robot, plant_cfg, cfg.controller.clone(), &q0).map_err(lp_err)?;
    lp.ctrl.set_robot_mode(RobotMode::Teach);
    let net = target[..n].to_vec();
    for _ in 0..cfg.controller.calibration_ticks {
        lp.period(&net, |_, _| {}).map_err(lp_err)?;
    }
    if let Some(r) = rec.as_deref_mut() {
        r.set_start(lp.plant.time());
    }
    let mut human = Human::new(
        &cfg.demonstrator,
        robot,
        &target,
        1,
        derived_seed(cfg.seed, 2 * index as u64 + 1),
    )
    .map_err(|source| TeachError::Human {
        label: label.to_owned(),
        source,
    })?;
    let mut out = Vec::with_capacity(cfg.steps * n);
    let mut stats = LoopStats {
        force_sum: 0.0,
        force_max: 0.0,
        effort_sum: 0.0,
        compliant: 0,
        periods: 0,
    };
    let total = lead_steps + cfg.steps;
    for step in 0..total {
        let theta_hat = &lp.input().theta_hat[..n];
        let recording = step >= lead_steps;
        if recording {
            out.extend(theta_hat.iter().map(|x| (x * PER_RAD).round() / PER_RAD));
        }
        human.observe(theta_hat);
        if step + 1 == total {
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
                stats.effort_sum += o.tau_ext_hat[..n].iter().map(|v| v.abs()).sum::<f64>();
                stats.compliant += o.mode[..n]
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

/// Measures the recording of `n` learned joints against the designed primitive.
pub(super) fn report_one(
    n: usize,
    label: &str,
    recorded: &[f64],
    designed: &[f64],
    limits: &[(f64, f64)],
    stats: &LoopStats,
) -> PrimitiveReport {
    let steps = recorded.len() / n;
    let dev_at = |s: i64| {
        let sum: f64 = (0..steps)
            .map(|k| {
                let d = row(designed, n, k as i64 + s);
                recorded[k * n..(k + 1) * n]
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
        .map(|i| (recorded[i] - row(designed, n, (i / n) as i64)[i % n]).abs())
        .fold(0.0, f64::max);
    let margin = (0..recorded.len())
        .map(|i| {
            let (lo, hi) = limits[i % n];
            (recorded[i] - lo).min(hi - recorded[i])
        })
        .fold(f64::INFINITY, f64::min);
    let rec_row = |k: usize| &recorded[k * n..(k + 1) * n];
    let mut step_sizes: Vec<f64> = (0..steps - 1)
        .map(|k| rms_diff(rec_row(k), rec_row(k + 1)))
        .collect();
    step_sizes.sort_by(f64::total_cmp);
    let t_des = designed.len() / n;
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
        designed_loop_jump_rad: rms_diff(row(designed, n, t_des as i64 - 1), row(designed, n, 0)),
        mean_force_n: stats.force_sum / periods,
        max_force_n: stats.force_max,
        mean_effort_nm: stats.effort_sum / periods,
        compliant_share: stats.compliant as f64 / (periods * n as f64),
    }
}
