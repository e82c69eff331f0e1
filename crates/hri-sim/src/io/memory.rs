//! Memory estimates: a configuration whose sizes come from user input (network widths, the
//! softmax code's spacing and joint limits, sequence lengths, generated steps, data-set files)
//! is checked against a limit *before* anything is allocated, so that it is refused with the
//! estimate in the message instead of aborting the process (docs/reliability.md).
//!
//! The limit ([`memory_limit`]) is the smallest of the process's hard limits (`RLIMIT_AS`,
//! `RLIMIT_DATA`, the cgroup's memory limit) and the soft one ([`MEMORY_LIMIT_ENV`] if set,
//! else three quarters of `MemTotal`); the error says which bound it was.

use mtrnn_cells::NetworkConfig;

mod limit;

pub use limit::{
    cgroup_limit_files, combine, memory_limit, parse_cgroup_limit, parse_meminfo, parse_size,
    parse_status_kib, BadLimit, Bound, Limit, FALLBACK_LIMIT, MEMORY_LIMIT_ENV,
};

/// A job whose estimated memory is above the limit, or a limit that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum MemoryError {
    /// The estimate is above the limit.
    #[error("{what}: needs about {} (estimate), above the memory limit of {} ({}); {}",
            human(*.bytes), human(.limit.bytes as f64), .limit.bound, advice(.limit))]
    TooLarge {
        /// What was being set up, with the sizes that drive the estimate.
        what: String,
        /// The estimate, bytes.
        bytes: f64,
        /// The limit and its bound.
        limit: Limit,
    },
    /// [`MEMORY_LIMIT_ENV`] does not parse.
    #[error(transparent)]
    BadLimit(#[from] BadLimit),
}

fn advice(limit: &Limit) -> String {
    if limit.bound.is_soft() {
        format!("reduce the sizes, or set {MEMORY_LIMIT_ENV} (docs/reliability.md)")
    } else {
        "reduce the sizes, or run with a higher limit (ulimit, the job's memory request; \
         docs/reliability.md)"
            .into()
    }
}

/// `bytes` in the largest binary unit that keeps it >= 1.
pub fn human(bytes: f64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = bytes;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    if v.is_finite() {
        format!("{v:.1} {}", units[u])
    } else {
        "an unbounded amount".into()
    }
}

/// Refuses `bytes` (an estimate) above [`memory_limit`]; `what` names the job and its sizes.
pub fn check(what: impl FnOnce() -> String, bytes: f64) -> Result<(), MemoryError> {
    let limit = memory_limit()?;
    if bytes.is_nan() || bytes > limit.bytes as f64 {
        return Err(MemoryError::TooLarge {
            what: what(),
            bytes,
            limit,
        });
    }
    Ok(())
}

/// Output units of a softmax code with spacing `dsoft` over these limits (rad), as
/// `SoftmaxCode::new` counts them ([`pvrnn_core::softmax::units`]), in `f64` so that no size
/// overflows.
pub fn softmax_units(limits: &[(f64, f64)], dsoft: f64) -> f64 {
    limits
        .iter()
        .map(|(lo, hi)| pvrnn_core::softmax::units(hi - lo, dsoft))
        .sum()
}

/// Estimated bytes of training (or one evaluation pass of) a network of `cfg` with `n_out`
/// output units on `seqs` sequences of `steps` steps and `n_joints` joints: the parameters with
/// their gradient, Adam moments and checkpoint copies, the a-variables likewise, and the
/// workspace of the forward/backward pass (per step and sequence: every layer's states, inputs
/// and heads, and the outputs), in `f32`.
pub fn training_bytes(
    cfg: &NetworkConfig,
    n_out: f64,
    seqs: usize,
    steps: usize,
    n_joints: usize,
) -> f64 {
    let l = &cfg.layers;
    let tb = (seqs as f64) * (steps as f64);
    let mut params = 0.0;
    let mut per_col = 0.0;
    let mut weights_ws = 0.0;
    let mut z_total = 0.0;
    for (k, layer) in l.iter().enumerate() {
        let (d, z) = (layer.d as f64, layer.z as f64);
        let in_dim = d
            + z
            + if k > 0 { l[k - 1].d as f64 } else { 0.0 }
            + l.get(k + 1).map_or(0.0, |n| n.d as f64);
        params += d * in_dim + d + 4.0 * z * d + 4.0 * z;
        per_col += 3.0 * d + in_dim + 13.0 * z;
        weights_ws += 2.0 * d * in_dim + 4.0 * z * d;
        z_total += z;
    }
    let d0 = l.first().map_or(0.0, |f| f.d as f64);
    params += n_out * (d0 + 1.0);
    let avars = 2.0 * z_total * tb;
    let workspace = 2.0 * (tb * per_col + weights_ws) + tb * (4.0 * n_out + d0);
    4.0 * (6.0 * params + 6.0 * avars + workspace) + 8.0 * tb * n_joints as f64
}

/// Estimated bytes of generating `steps` steps with a network of `cfg` and `n_joints` joints
/// and writing them as CSV text.
pub fn generation_bytes(cfg: &NetworkConfig, n_joints: usize, steps: usize) -> f64 {
    let d: f64 = cfg.layers.iter().map(|l| l.d as f64).sum();
    (steps as f64) * (8.0 * (n_joints as f64 + d) + 24.0 * n_joints as f64)
}

/// Estimated bytes of reading a CSV file of `len` bytes (its text, the parsed records and the
/// values).
pub fn csv_bytes(len: u64) -> f64 {
    8.0 * len as f64
}

/// Estimated bytes of the records of one protocol trial of `steps` network steps run in
/// process and over DDS (`hri_ros2::trial`): per step the two step rows (200 B each), the
/// recorder's decoded latent state (about 1 KiB) and its 25 controller periods' efforts in a
/// map (about 64 B each).
pub fn dds_trial_bytes(steps: usize) -> f64 {
    steps as f64 * (2.0 * 200.0 + 1024.0 + 25.0 * 64.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_network_is_small_and_huge_widths_are_not() {
        let paper = NetworkConfig::paper(0.001);
        let units = softmax_units(&[(-1.0, 1.0); 12], 10f64.to_radians());
        let b = training_bytes(&paper, units, 3, 100, 12);
        assert!(b > 1e5 && b < 1e8, "{b}");
        let mut wide = paper.clone();
        wide.layers[0].d = 100_000;
        assert!(training_bytes(&wide, units, 3, 100, 12) > 1e11);
        assert_eq!(human(1536.0), "1.5 KiB");
        assert_eq!(human(3.0 * (1u64 << 30) as f64), "3.0 GiB");
    }
}
