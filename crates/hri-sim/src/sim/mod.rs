//! The simulated world of a trial: the closed control loop (network target -> hybrid
//! controller -> 1 kHz plant) and the simulated human.

pub mod control_loop;
pub mod human;
