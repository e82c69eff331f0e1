//! Axis ranges of line and scatter charts, and the finite runs a line is drawn along.

use super::{LineChart, ScatterChart};

/// Consecutive runs of points where `x` is finite and `valid(y)`.
pub(super) fn finite_runs(
    x: &[f64],
    y: &[f64],
    valid: impl Fn(f64) -> bool,
) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut cur = Vec::new();
    for (&a, &b) in x.iter().zip(y) {
        if a.is_finite() && valid(b) {
            cur.push((a, b));
        } else if !cur.is_empty() {
            runs.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs
}

pub(super) fn min_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((a, b)) => Some((a.min(v), b.max(v))),
        })
}

/// The smallest and largest value a log axis spans. plotters counts a log axis's decades from
/// the ratio of its ends, and a ratio that overflows to infinity (1e-5 to 1e300, say) makes
/// that count endless; within these limits the ratio is at most 1e300.
pub(super) const LOG_AXIS_LIMITS: (f64, f64) = (1e-150, 1e150);

/// A log axis over the positive finite values of `vals` with a multiplicative 5 % margin,
/// within [`LOG_AXIS_LIMITS`]; `(0.1, 10)` without such values.
fn log_range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = LOG_AXIS_LIMITS;
    let r = match min_max(vals.filter(|v| *v > 0.0 && v.is_finite())) {
        None => return (0.1, 10.0),
        Some((a, b)) if a == b => (a / 10.0, b * 10.0),
        Some((a, b)) => {
            let pad = (b / a).log10() * 0.05;
            (a / 10f64.powf(pad), b * 10f64.powf(pad))
        }
    };
    let a = r.0.clamp(lo, hi / 10.0);
    let b = r.1.min(hi);
    (a, if b > a { b } else { a * 10.0 })
}

/// The data's x extent (exact; on a log axis the positive values with a multiplicative 5 %
/// margin), `(0, 1)` without data.
pub(super) fn line_x_range(c: &LineChart) -> (f64, f64) {
    let xs = c.series.iter().flat_map(|s| s.x.iter().copied());
    if c.log_x {
        return log_range(xs);
    }
    match min_max(xs) {
        None => (0.0, 1.0),
        Some((a, b)) if a == b => (a - 0.5, b + 0.5),
        Some(r) => r,
    }
}

/// The data's y extent including bands, with a 5 % margin (multiplicative on a log axis).
pub(super) fn line_y_range(c: &LineChart) -> (f64, f64) {
    let vals = c.series.iter().flat_map(|s| {
        let band = s.band.as_ref();
        s.y.iter().enumerate().flat_map(move |(i, &y)| {
            let (lo, hi) = band.map_or((y, y), |b| b.edges(i, y));
            let lo = if lo.is_finite() { lo } else { y };
            let hi = if hi.is_finite() { hi } else { y };
            [lo, hi, y]
        })
    });
    if c.log_y {
        // the lower band edge may be <= 0 on a log axis: fit the positive values only
        log_range(vals)
    } else {
        match min_max(vals) {
            None => (0.0, 1.0),
            Some((a, b)) if a == b => (a - 0.5, b + 0.5),
            Some((a, b)) => {
                let pad = (b - a) * 0.05;
                (a - pad, b + pad)
            }
        }
    }
}

pub(super) fn padded(r: Option<(f64, f64)>) -> (f64, f64) {
    match r {
        None => (0.0, 1.0),
        Some((a, b)) if a == b => (a - 0.5, b + 0.5),
        Some((a, b)) => {
            let pad = (b - a) * 0.06;
            (a - pad, b + pad)
        }
    }
}

pub(super) fn scatter_ranges(c: &ScatterChart) -> ((f64, f64), (f64, f64)) {
    let pts = || {
        c.series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite())
    };
    (
        padded(min_max(pts().map(|p| p.0))),
        padded(min_max(pts().map(|p| p.1))),
    )
}

/// A tick value that is zero up to rounding noise (|v| < 1e-9 of the axis span) becomes 0.
pub(super) fn snap_zero(v: f64, span: f64) -> f64 {
    if v.abs() < span * 1e-9 {
        0.0
    } else {
        v
    }
}
