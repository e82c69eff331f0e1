//! Tick text for linear and log axes, and the x range helper.

/// Tick text without floating-point noise: up to 4 significant decimals, no trailing zeros.
pub fn format_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.0e}");
    }
    let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

/// Tick text on a log axis: powers of ten as `1e-3`, others like [`format_tick`].
pub fn format_log_tick(v: f64) -> String {
    let e = v.log10();
    if (e - e.round()).abs() < 1e-9 && !(0.01..=1000.0).contains(&v) {
        format!("1e{}", e.round() as i32)
    } else {
        format_tick(v)
    }
}

/// x range helper for callers: `0..n` as f64 values.
pub fn steps(n: usize) -> Vec<f64> {
    (0..n).map(|i| i as f64).collect()
}
