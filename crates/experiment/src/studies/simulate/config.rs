//! The study's options: the intentions, the preroll and its bounds, the regression's `w`,
//! the primitives' names.

use hri_common::ConfigError;

#[cfg(test)]
pub(super) use hri_sim::trial::playback::MAX_PREROLL_RULE;
pub use hri_sim::trial::playback::{validate_preroll, DEFAULT_PREROLL, MAX_PREROLL};

use crate::error::Error;
use crate::paper::Profile;
use mtrnn_cells::regress::RegressorConfig;
use serde::{Deserialize, Serialize};

/// The intention of every simulated run (spec section 9, Fig. 6).
pub const INTENTION: &str = "B";

/// The evidence primitives played back, in order.
pub const EVIDENCE: [&str; 3] = ["A", "B", "C"];

/// Generation steps of the left column of Fig. 6.
pub const GENERATION_STEPS: usize = 90;

/// The meta-prior `w` of both layers during error regression.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RegressW {
    /// The spec's 1e-5 for every profile (section 4).
    Spec,
    /// Each profile's training `w` ([`Profile::ALL`]), a sensitivity check.
    Training,
    /// One value for every profile.
    Fixed(f64),
}

impl RegressW {
    /// The `w` of profile `p` (index into [`Profile::ALL`]).
    pub fn of_profile(self, p: usize) -> f64 {
        match self {
            RegressW::Spec => RegressorConfig::default().w,
            RegressW::Training => Profile::ALL[p].w(),
            RegressW::Fixed(w) => w,
        }
    }
}

/// Which (intention, evidence) pairs the simulation study runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Intentions {
    /// Intention B against evidence A, B and C (the paper's Fig. 6 and the study so far).
    #[serde(alias = "B")]
    B,
    /// All 6 ordered pairs (i, h), i != h, of A, B, C (the "Sim row" of Table II).
    All,
}

impl Intentions {
    /// The pairs `(intention, evidence)`, indices into [`EVIDENCE`]; for `All` in the
    /// protocol's order (AB, AC, BA, BC, CA, CB).
    pub fn pairs(self) -> Vec<(usize, usize)> {
        match self {
            Intentions::B => (0..EVIDENCE.len()).map(|h| (1, h)).collect(),
            Intentions::All => (0..EVIDENCE.len())
                .flat_map(|i| {
                    (0..EVIDENCE.len())
                        .filter(move |&h| h != i)
                        .map(move |h| (i, h))
                })
                .collect(),
        }
    }
}

impl std::str::FromStr for Intentions {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "B" | "b" => Ok(Intentions::B),
            "all" => Ok(Intentions::All),
            _ => Err(format!("intentions '{s}': expected B or all")),
        }
    }
}

/// Largest accepted burn-in (a typo guard, as the regressor's).
const MAX_BURN_IN: usize = 100_000;

/// Options of the simulation study ([`run_simulation_opts`](super::run_simulation_opts)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    /// Regressor seeds `0..seeds` per (profile, pair).
    pub seeds: u64,
    /// Network steps (regressor calls) per run.
    pub steps: usize,
    /// The regression meta-prior.
    pub regress_w: RegressW,
    /// Calls during which the intention's own recording is played back (see
    /// [`playback_posture`](super::playback_posture)).
    pub preroll: usize,
    /// The pairs run.
    pub intentions: Intentions,
    /// Worker threads.
    pub threads: usize,
    /// Open-loop calls before the first regression window ([`RegressorConfig::burn_in`];
    /// the evidence and the measured steps start after them; docs/fidelity.md, "Why the
    /// preroll is needed").
    ///
    /// [`RegressorConfig::burn_in`]: mtrnn_cells::regress::RegressorConfig::burn_in
    pub burn_in: usize,
    /// The first regressing call leaves the window's first a-slot at its initial value
    /// ([`RegressorConfig::freeze_first_slot`]).
    ///
    /// [`RegressorConfig::freeze_first_slot`]: mtrnn_cells::regress::RegressorConfig::freeze_first_slot
    pub freeze_first_a: bool,
}

impl Default for SimOptions {
    /// 10 seeds, 300 steps, the spec's regression `w`, [`DEFAULT_PREROLL`], intention B, 2 threads.
    fn default() -> Self {
        Self {
            seeds: 10,
            steps: 300,
            regress_w: RegressW::Spec,
            preroll: DEFAULT_PREROLL,
            intentions: Intentions::B,
            threads: 2,
            burn_in: 0,
            freeze_first_a: false,
        }
    }
}

impl SimOptions {
    /// Checks every value; the error names the option.
    pub fn validate(&self) -> Result<(), Error> {
        self.check().map_err(|e| Error::config_in("simulation", e))
    }

    /// The checks of [`SimOptions::validate`], as the workspace's [`ConfigError`].
    pub fn check(&self) -> Result<(), ConfigError> {
        if self.seeds == 0 {
            return Err(ConfigError::new("seeds", self.seeds, "must be >= 1"));
        }
        if self.steps == 0 {
            return Err(ConfigError::new("steps", self.steps, "must be >= 1"));
        }
        if self.threads == 0 || self.threads > 64 {
            return Err(ConfigError::new(
                "threads",
                self.threads,
                "must be in 1..=64",
            ));
        }
        if self.burn_in > MAX_BURN_IN {
            return Err(ConfigError::new(
                "burn_in",
                self.burn_in,
                "must be in 0..=100000",
            ));
        }
        validate_preroll("preroll", self.preroll, self.steps)
    }
}
