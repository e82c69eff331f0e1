//! Memory estimates: a configuration whose sizes come from user input (network widths, the
//! softmax code's spacing and joint limits, sequence lengths, generated steps, data-set files)
//! is checked against a limit *before* anything is allocated, so that it is refused with the
//! estimate in the message instead of aborting the process (docs/reliability.md).
//!
//! The limit is [`MEMORY_LIMIT_ENV`] if set (bytes, or with a `K`, `M`, `G` or `T` suffix,
//! powers of 1024), else three quarters of the physical memory (`MemTotal` in
//! `/proc/meminfo`), else [`FALLBACK_LIMIT`].

use mtrnn_cells::NetworkConfig;

/// Environment variable overriding the memory limit, e.g. `PVRNN_MEMORY_LIMIT=4G`.
pub const MEMORY_LIMIT_ENV: &str = "PVRNN_MEMORY_LIMIT";

/// The limit where the physical memory is unknown: 8 GiB.
pub const FALLBACK_LIMIT: u64 = 8 << 30;

/// A job whose estimated memory is above the limit.
#[derive(Debug, thiserror::Error)]
#[error("{what}: needs about {} (estimate), above the memory limit of {}; reduce the sizes, or \
         set {MEMORY_LIMIT_ENV} (docs/reliability.md)", human(*.bytes), human(*.limit))]
pub struct MemoryError {
    /// What was being set up, with the sizes that drive the estimate.
    pub what: String,
    /// The estimate, bytes.
    pub bytes: f64,
    /// The limit, bytes.
    pub limit: f64,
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

/// Parses a size: a number of bytes with an optional `K`, `M`, `G` or `T` suffix (powers of
/// 1024, an optional trailing `B` or `iB`).
pub fn parse_size(text: &str) -> Option<u64> {
    let t = text.trim().to_ascii_uppercase();
    let t = t
        .strip_suffix("IB")
        .or_else(|| t.strip_suffix('B'))
        .unwrap_or(&t);
    let (num, shift) = match t.chars().last()? {
        'K' => (&t[..t.len() - 1], 10),
        'M' => (&t[..t.len() - 1], 20),
        'G' => (&t[..t.len() - 1], 30),
        'T' => (&t[..t.len() - 1], 40),
        _ => (t, 0),
    };
    let v: f64 = num.trim().parse().ok()?;
    (v.is_finite() && v > 0.0).then(|| (v * (1u64 << shift) as f64).min(u64::MAX as f64) as u64)
}

fn physical_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// The memory limit in bytes (see the module documentation).
pub fn memory_limit() -> u64 {
    if let Some(v) = std::env::var(MEMORY_LIMIT_ENV)
        .ok()
        .and_then(|v| parse_size(&v))
    {
        return v;
    }
    physical_memory().map_or(FALLBACK_LIMIT, |m| m / 4 * 3)
}

/// Refuses `bytes` (an estimate) above [`memory_limit`]; `what` names the job and its sizes.
pub fn check(what: impl FnOnce() -> String, bytes: f64) -> Result<(), MemoryError> {
    let limit = memory_limit() as f64;
    if bytes.is_nan() || bytes > limit {
        return Err(MemoryError {
            what: what(),
            bytes,
            limit,
        });
    }
    Ok(())
}

/// Output units of a softmax code with spacing `dsoft` over these limits (rad), as
/// `SoftmaxCode::new` counts them, in `f64` so that no size overflows.
pub fn softmax_units(limits: &[(f64, f64)], dsoft: f64) -> f64 {
    limits
        .iter()
        .map(|(lo, hi)| (((hi - lo) / dsoft) - 1e-9).ceil().max(2.0))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_suffixes() {
        assert_eq!(parse_size("1024"), Some(1024));
        assert_eq!(parse_size("4G"), Some(4 << 30));
        assert_eq!(parse_size("512 MiB"), Some(512 << 20));
        assert_eq!(parse_size("1.5k"), Some(1536));
        assert_eq!(parse_size("0"), None);
        assert_eq!(parse_size("lots"), None);
        assert_eq!(parse_size("-3G"), None);
    }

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
