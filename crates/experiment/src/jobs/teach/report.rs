//! The teaching report: per primitive and over the data set, and its helpers.

use serde::Serialize;

/// Numbers of one recorded primitive.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PrimitiveReport {
    /// Primitive label.
    pub label: String,
    /// RMS over steps and joints of recorded - designed (step k against designed step k), rad.
    pub rms_deviation_rad: f64,
    /// Largest |recorded - designed|, rad.
    pub max_deviation_rad: f64,
    /// Shift s (steps) minimising the RMS of recorded(k) - designed(k + s); negative = lag.
    pub best_shift_steps: i64,
    /// The RMS at `best_shift_steps`, rad.
    pub rms_at_best_shift_rad: f64,
    /// Smallest distance of a recorded angle to its joint's limits, rad.
    pub min_limit_margin_rad: f64,
    /// Loop-closure jump: RMS over joints of theta(T-1) -> theta(0), rad.
    pub loop_jump_rad: f64,
    /// Median over t of the RMS over joints of theta(t) -> theta(t+1), rad.
    pub median_step_rad: f64,
    /// The designed primitive's loop-closure jump, rad.
    pub designed_loop_jump_rad: f64,
    /// Mean force of the demonstrator during the recording, both hands summed, N.
    pub mean_force_n: f64,
    /// Largest force of the demonstrator during the recording, both hands summed, N.
    pub max_force_n: f64,
    /// Mean of sum_j |tau_ext_hat_j| over the learned joints during the recording, N m.
    pub mean_effort_nm: f64,
    /// Share of (controller tick, arm joint) pairs in the compliant scheme during the recording.
    pub compliant_share: f64,
}

/// Outcome of [`teach_primitives`](super::teach_primitives).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TeachReport {
    /// Recording seed.
    pub seed: u64,
    /// Recorded steps per primitive.
    pub steps: usize,
    /// Lead-in, s.
    pub lead_in_s: f64,
    /// Per primitive, in the data set's order.
    pub primitives: Vec<PrimitiveReport>,
}

impl TeachReport {
    /// The numbers as a markdown table (angles in degrees).
    pub fn markdown(&self) -> String {
        let mut s = String::from(
            "| primitive | RMS dev. (deg) | max dev. (deg) | best shift (steps) | RMS at shift \
             (deg) | limit margin (deg) | loop jump (deg) | median step (deg) | designed jump \
             (deg) | mean force (N) | max force (N) | mean effort (N m) | compliant |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for p in &self.primitives {
            s.push_str(&format!(
                "| {} | {:.2} | {:.2} | {} | {:.2} | {:.1} | {:.2} | {:.2} | {:.2} | {:.1} | \
                 {:.1} | {:.2} | {:.0} % |\n",
                p.label,
                p.rms_deviation_rad.to_degrees(),
                p.max_deviation_rad.to_degrees(),
                p.best_shift_steps,
                p.rms_at_best_shift_rad.to_degrees(),
                p.min_limit_margin_rad.to_degrees(),
                p.loop_jump_rad.to_degrees(),
                p.median_step_rad.to_degrees(),
                p.designed_loop_jump_rad.to_degrees(),
                p.mean_force_n,
                p.max_force_n,
                p.mean_effort_nm,
                100.0 * p.compliant_share,
            ));
        }
        s
    }
}

/// Seed of stream `k` derived from the recording seed.
pub(super) fn derived_seed(seed: u64, k: u64) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(k.wrapping_mul(0xD1B5_4A32_D192_ED03))
        .rotate_left(17)
}

/// RMS over the joints of `a - b`.
pub(super) fn rms_diff(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().max(1) as f64;
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / n).sqrt()
}

/// Row `k mod T` of a `T x n` primitive.
pub(super) fn row(values: &[f64], n: usize, k: i64) -> &[f64] {
    let t = (values.len() / n) as i64;
    let i = k.rem_euclid(t) as usize;
    &values[i * n..(i + 1) * n]
}
