//! The playback of the Simulation row and of the simulation study: the intention's own
//! recording for a preroll, then the evidence (\[D\], `docs/decisions.md`).

use hri_common::ConfigError;

/// The default preroll of the simulation study and of the protocol's Simulation row \[D\]
/// (`docs/decisions.md`): the evidence is the intention's own recording for the first 20
/// regressor calls, so the first regression window holds the intention's postures and the
/// evidence changes as regression starts.
pub const DEFAULT_PREROLL: usize = 20;

/// Largest accepted preroll (a typo guard; runs are 300 steps in the paper).
pub const MAX_PREROLL: usize = 100_000;

/// The posture played back at regressor call `n` (1-based): the intention's own recording
/// `own` for `n <= preroll`, then the evidence `evidence` (both `T x j`, row-major, looped),
/// phase-aligned as `P[(n + T - 2) % T]` (the FIFO alignment of `docs/error-regression.md`), so
/// the switch continues from the same phase index.
pub fn playback_posture<'a>(
    n: usize,
    own: &'a [f64],
    evidence: &'a [f64],
    preroll: usize,
    j: usize,
) -> &'a [f64] {
    let src = if n <= preroll { own } else { evidence };
    let t_len = src.len() / j;
    let k = (n + t_len - 2) % t_len;
    &src[k * j..(k + 1) * j]
}

/// Checks a preroll against the run length; the error names `key`.
pub fn validate_preroll(key: &str, preroll: usize, steps: usize) -> Result<(), ConfigError> {
    if preroll > MAX_PREROLL {
        return Err(ConfigError::new(key, preroll, MAX_PREROLL_RULE));
    }
    if preroll >= steps {
        return Err(ConfigError::new(
            key,
            format!("{preroll} (a run has {steps} steps)"),
            "must be smaller than the steps of a run (steps after the preroll are measured)",
        ));
    }
    Ok(())
}

/// The rule of [`MAX_PREROLL`] (a test checks that the two agree).
pub const MAX_PREROLL_RULE: &str = "must be <= 100000";
