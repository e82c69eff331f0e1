//! Fig. 7 of the paper: the right elbow follows a sinusoidal limit-cycle reference while a
//! person pushes it congruently (with the motion) or incongruently (against it). Any robot
//! description runs it on one of its learned joints ([`DemoSetup`]): the reference swings about
//! the joint's home angle, the person holds a hand the joint moves, with gains in units of the
//! joint's threshold tau_th.
//!
//! Closed loop at the rates of spec section 6 (controller 100 Hz, planner / servo / physics
//! 1 kHz), [`hybrid_ctrl::Controller`] in `M_inter` with its default configuration, the
//! `torobo-model` plant with sensor noise and the perturbed controller-side model. theta_net is
//! the sinusoid sampled and held at the network rate (4 Hz), like a network output. The person
//! holds the right wrist from [`PUSH_ON_S`] to [`PUSH_OFF_S`] and pulls the elbow toward the angle
//! they want with a clipped spring-damper; the force acts along the elbow's Jacobian column at
//! the wrist, so the shoulder feels part of it too. Writes `fig7_<condition>.{png,svg,csv}`.

mod config;
mod output;
mod run;
mod setup;
mod simulate;
#[cfg(test)]
mod tests;

pub use crate::paper::NETWORK_HZ;
pub use config::{
    ConditionSummary, ControlDemoError, Interaction, CONGRUENT_AMPLITUDE, CONGRUENT_LEAD_S,
    DURATION_S, GRIP_RAMP_S, PUSH_OFF_S, PUSH_ON_S, REF_AMPLITUDE, REF_FREQUENCY_HZ,
};
pub use run::{run_control_demo, run_control_demo_recorded, run_control_demo_with};
pub use setup::{
    setup_for, DemoSetup, HUMAN_DAMPING_PER_TAU_TH, HUMAN_MAX_TORQUE_PER_TAU_TH,
    HUMAN_STIFFNESS_PER_TAU_TH, TOROBO_JOINT,
};
