//! Kinesthetic teaching of the primitives (spec section 7; documentation `docs/teaching.md`).
//!
//! For each designed primitive (the output of [`crate::data::primitives::generate_primitives`]) a
//! simulated demonstrator, the [`Human`](crate::sim::human::Human) of spec section 8 in its
//! `time_locked` teacher mode, holds both wrists and guides the robot, whose controller is in
//! `M_teach` (compliant scheme only on all learned joints), along the designed motion at its own
//! tempo. The robot starts at rest in the designed posture `lead_in_s` before the recording, the
//! controller calibrates its torque offset with nobody touching it, then the demonstrator guides
//! for the lead-in and `steps` more network steps; the sensed arm angles at the start of every
//! recorded network step are the recorded sequence. Recorded step `k` is the designed step
//! `k mod T` in time, so the recording covers whole cycles in steady state and loops as the
//! designed motion does.

mod config;
mod record;
mod report;
mod run;

pub use config::{
    demonstrator_default, TeachConfig, TeachError, DEFAULT_SEED, GENERATOR, REPORT_FILE,
};
pub use report::{PrimitiveReport, TeachReport};
pub use run::{
    run_teach, run_teach_designed, run_teach_recorded, teach_primitives, teach_primitives_recorded,
};
