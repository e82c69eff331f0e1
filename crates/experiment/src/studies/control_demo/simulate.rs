//! One condition in closed loop: the reference, the grip and the human torque, sampled.

use std::f64::consts::PI;

use hybrid_ctrl::JointMode;
use torobo_model::nalgebra::Vector3;
use torobo_model::{ExtForce, Plant, PlantConfig};

use super::config::{
    ControlDemoError, Interaction, Sample, DURATION_S, GRIP_RAMP_S, PUSH_OFF_S, PUSH_ON_S,
    REF_AMPLITUDE, REF_FREQUENCY_HZ,
};
use super::setup::DemoSetup;
use crate::paper::NETWORK_HZ;
use crate::sim::control_loop::ControlLoop;
use crate::sim::record::Probe;

/// The held network reference at time t (sampled at [`NETWORK_HZ`]) about `centre`, rad.
pub(super) fn theta_net(centre: f64, t: f64) -> f64 {
    let th = (t * NETWORK_HZ).floor() / NETWORK_HZ;
    centre + REF_AMPLITUDE * (2.0 * PI * REF_FREQUENCY_HZ * th).sin()
}

/// Grip strength 0..1 at time t (ramps on and off).
pub(super) fn grip(t: f64) -> f64 {
    let on = ((t - PUSH_ON_S) / GRIP_RAMP_S).clamp(0.0, 1.0);
    let off = ((PUSH_OFF_S - t) / GRIP_RAMP_S).clamp(0.0, 1.0);
    on.min(off)
}

/// The person's torque on joint `j` at the current state: a clipped spring-damper toward
/// `wanted` with the gains `(stiffness, damping, max)`, scaled by the grip.
fn human_torque(plant: &Plant, j: usize, wanted: f64, grip: f64, gains: (f64, f64, f64)) -> f64 {
    let (k, d, max) = gains;
    let (theta, v) = (plant.q()[j], plant.v()[j]);
    grip * (k * (wanted - theta) - d * v).clamp(-max, max)
}

/// One condition on `setup`'s robot from its home posture, the plant's noise seeded by `seed`.
pub(super) fn simulate(
    setup: &DemoSetup,
    interaction: Interaction,
    seed: u64,
    mut rec: Option<&mut Probe>,
) -> Result<Vec<Sample>, ControlDemoError> {
    let robot = &setup.robot;
    let (j, jl, wrist) = (setup.joint(), setup.learned(), setup.hand());
    let (centre, gains) = (setup.centre(), setup.human_gains());
    let pcfg = PlantConfig {
        seed,
        ..robot.plant().clone()
    };
    let (dt, sub) = (pcfg.dt, pcfg.controller_ticks);
    let period = dt * sub as f64;
    let q0 = robot.home();
    let mut lp = ControlLoop::new(robot, pcfg, setup.ctrl.clone(), q0)?;
    let mut net = vec![0.0; robot.n_learned()];
    robot.gather_learned(q0, &mut net);
    let calib = setup.ctrl.calibration_ticks as usize;
    let n_periods = calib + (DURATION_S / period).round() as usize;
    let mut out = Vec::with_capacity(n_periods - calib);
    for k in 0..n_periods {
        // Time of the plotted trace: 0 when the calibration ends.
        let t0 = (k as f64 - calib as f64) * period;
        let running = k >= calib;
        if running {
            net[jl] = theta_net(centre, t0);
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
            let tau_h = human_torque(plant, j, interaction.wanted(centre, t), g, gains);
            tau_sum += tau_h;
            let jac = plant.frame_jacobian(wrist, &Vector3::zeros());
            let col = Vector3::new(jac[(0, j)], jac[(1, j)], jac[(2, j)]);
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
        let (theta_star, tau_ext_hat, mode) = (o.theta_star[j], o.tau_ext_hat[j], o.mode[j]);
        if let (true, Some(r)) = (running, rec.as_deref_mut()) {
            r.period(lp.plant.time(), lp.ctrl.output())?;
        }
        if running {
            out.push(Sample {
                t: t0,
                theta_net: net[jl],
                theta_hat: lp.input().theta_hat[j],
                theta_star,
                tau_ext_hat,
                tau_human: tau_sum / sub as f64,
                wanted: interaction.wanted(centre, t0),
                grip: grip(t0),
                compliant: mode == JointMode::Compliant,
            });
        }
    }
    Ok(out)
}
