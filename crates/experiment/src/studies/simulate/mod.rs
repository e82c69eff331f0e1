//! The simulation study of cognitive compliance (spec sections 4 and 9, Fig. 6): error
//! regression with intention B (or every intention, [`Intentions::All`]) while a recorded
//! primitive A, B or C is played back in a loop as the measured posture, for the three profiles
//! and several seeds; the transition table, the Sim row and the PCA of the High layer's `d`.
//! For the first `preroll` calls the evidence is the intention's own recording
//! ([`playback_posture`], [`DEFAULT_PREROLL`]).
//!
//! Documentation: `docs/simulation.md`.

mod config;
mod predictors;
mod results;
mod runs;
mod study;
#[cfg(test)]
mod tests;

pub use crate::analysis::transitions::{
    measure, nearest_primitive, tracking_mse, transition, RunMeasures, Transition, SWITCH_RUN,
    TAIL_STEPS,
};
pub use config::{
    validate_preroll, Intentions, RegressW, SimOptions, DEFAULT_PREROLL, EVIDENCE,
    GENERATION_STEPS, INTENTION, MAX_PREROLL,
};
pub use predictors::{model_predictors, window_predictors, WindowPredictors};
pub use results::{pair_results, recordings, sim_row, PairResult};
pub use runs::{
    playback_posture, run_specs, run_specs_recorded, simulate_run, simulate_run_cfg,
    simulate_run_recorded, RunSpec, SimRun, Trace,
};
pub use study::{
    run_simulation, run_simulation_opts, run_simulation_recorded, run_simulation_with,
};
