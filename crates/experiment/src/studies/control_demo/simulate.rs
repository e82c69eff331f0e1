//! One condition in closed loop: the reference, the grip and the human torque, sampled.

use std::f64::consts::PI;

use hybrid_ctrl::{ControllerConfig, JointMode};
use torobo_model::joints::{N_JOINTS, N_LEARNED, RIGHT_ELBOW};
use torobo_model::nalgebra::Vector3;
use torobo_model::{ExtForce, FrameId, Plant, PlantConfig, RobotDescription};

use super::config::{
    ControlDemoError, Interaction, Sample, DURATION_S, GRIP_RAMP_S, HUMAN_DAMPING,
    HUMAN_MAX_TORQUE, HUMAN_STIFFNESS, PUSH_OFF_S, PUSH_ON_S, REF_AMPLITUDE, REF_CENTRE,
    REF_FREQUENCY_HZ,
};
use crate::paper::NETWORK_HZ;
use crate::sim::control_loop::ControlLoop;
use crate::sim::record::Probe;

/// Arms lowered (shoulder flexion 1.2 rad), elbows at the reference centre; torso/head at 0.
fn posture() -> [f64; N_JOINTS] {
    let arm = [0.0, 1.2, 0.0, REF_CENTRE, 0.0, 0.0];
    let mut q = [0.0; N_JOINTS];
    q[..6].copy_from_slice(&arm);
    q[6..N_LEARNED].copy_from_slice(&arm);
    q
}

/// The held network reference at time t (sampled at [`NETWORK_HZ`]), rad.
pub(super) fn theta_net(t: f64) -> f64 {
    let th = (t * NETWORK_HZ).floor() / NETWORK_HZ;
    REF_CENTRE + REF_AMPLITUDE * (2.0 * PI * REF_FREQUENCY_HZ * th).sin()
}

/// Grip strength 0..1 at time t (ramps on and off).
pub(super) fn grip(t: f64) -> f64 {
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

pub(super) fn simulate(
    interaction: Interaction,
    seed: u64,
    cfg: &ControllerConfig,
    mut rec: Option<&mut Probe>,
) -> Result<Vec<Sample>, ControlDemoError> {
    let robot = RobotDescription::torobo();
    let wrist: FrameId = robot.model().frame("right_arm/flange")?;
    let pcfg = PlantConfig {
        seed,
        ..robot.plant().clone()
    };
    let (dt, sub) = (pcfg.dt, pcfg.controller_ticks);
    let period = dt * sub as f64;
    let q0 = posture();
    let mut lp = ControlLoop::new(&robot, pcfg, cfg.clone(), &q0)?;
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
