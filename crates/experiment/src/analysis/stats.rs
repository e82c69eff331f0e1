//! Small statistics for sweeps over seeds: mean, sample standard deviation, Student-t 95 %
//! confidence intervals and medians.

/// Mean of `v`; NaN when empty.
pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.iter().sum::<f64>() / v.len() as f64
}

/// Sample standard deviation (denominator `n - 1`); NaN for fewer than 2 values.
pub fn sd(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return f64::NAN;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Median of `v` (mean of the two middle values for an even count); NaN when empty. NaN
/// entries are ignored.
pub fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    }
}

/// `ln Gamma(x)` for `x > 0` (Lanczos, g = 7, 9 terms; relative error < 1e-13).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let mut a = C[0];
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Continued fraction of the incomplete beta function (modified Lentz).
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..=300 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// The regularised incomplete beta function `I_x(a, b)`.
fn beta_inc(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    if x < (a + 1.0) / (a + b + 2.0) {
        ln_front.exp() * beta_cf(a, b, x) / a
    } else {
        1.0 - ln_front.exp() * beta_cf(b, a, 1.0 - x) / b
    }
}

/// The CDF of Student's t distribution with `df` degrees of freedom at `t`.
pub fn t_cdf(t: f64, df: f64) -> f64 {
    let tail = 0.5 * beta_inc(df / 2.0, 0.5, df / (df + t * t));
    if t >= 0.0 {
        1.0 - tail
    } else {
        tail
    }
}

/// The quantile `q` (in (0.5, 1)) of Student's t with `df >= 1` degrees of freedom, by
/// bisection of [`t_cdf`] (to about 1e-12).
pub fn t_quantile(q: f64, df: f64) -> f64 {
    if !(q > 0.5 && q < 1.0) || df.is_nan() || df <= 0.0 {
        return f64::NAN;
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    while t_cdf(hi, df) < q {
        hi *= 2.0;
        if hi > 1e12 {
            return f64::INFINITY;
        }
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if t_cdf(mid, df) < q {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-13 * hi.max(1.0) {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Mean, sample sd and the two-sided 95 % Student-t confidence interval of the mean of a
/// sample (NaN entries are dropped).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// Number of (finite) values.
    pub n: usize,
    /// Mean (NaN when `n = 0`).
    pub mean: f64,
    /// Sample standard deviation (NaN when `n < 2`).
    pub sd: f64,
    /// Half-width `t_{0.975, n-1} sd / sqrt(n)` of the interval (NaN when `n < 2`).
    pub ci_half: f64,
}

impl Summary {
    /// The summary of `v`.
    pub fn of(v: &[f64]) -> Self {
        let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        let n = v.len();
        let (m, s) = (mean(&v), sd(&v));
        let ci_half = if n >= 2 {
            t_quantile(0.975, (n - 1) as f64) * s / (n as f64).sqrt()
        } else {
            f64::NAN
        };
        Self {
            n,
            mean: m,
            sd: s,
            ci_half,
        }
    }

    /// Lower end of the 95 % interval.
    pub fn ci_lo(&self) -> f64 {
        self.mean - self.ci_half
    }

    /// Upper end of the 95 % interval.
    pub fn ci_hi(&self) -> f64 {
        self.mean + self.ci_half
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_the_tables() {
        // two-sided 95 % critical values (e.g. NIST/SEMATECH e-Handbook, table 1.4.2.7.3)
        for (df, t) in [
            (1.0, 12.706_204_736),
            (2.0, 4.302_652_730),
            (4.0, 2.776_445_105),
            (9.0, 2.262_157_163),
            (30.0, 2.042_272_456),
            (100.0, 1.983_971_519),
        ] {
            let q = t_quantile(0.975, df);
            assert!((q - t).abs() < 1e-7, "df {df}: {q} vs {t}");
        }
        assert!((t_cdf(0.0, 5.0) - 0.5).abs() < 1e-15);
        assert!((t_cdf(-2.262_157_163, 9.0) - 0.025).abs() < 1e-9);
        assert!(t_quantile(0.4, 3.0).is_nan());
    }

    #[test]
    fn mean_sd_ci_and_median_of_a_known_sample() {
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, sample sd sqrt(32 / 7)
        let v = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        let s = Summary::of(&v);
        assert_eq!(s.n, 8);
        assert!((s.mean - 5.0).abs() < 1e-15);
        assert!((s.sd - (32.0f64 / 7.0).sqrt()).abs() < 1e-14);
        // t_{0.975, 7} = 2.364624252
        let half = 2.364_624_252 * (32.0f64 / 7.0).sqrt() / 8f64.sqrt();
        assert!((s.ci_half - half).abs() < 1e-8, "{} vs {half}", s.ci_half);
        assert!((s.ci_lo() - (5.0 - half)).abs() < 1e-8);
        assert_eq!(median(&v), 4.5);
        assert_eq!(median(&[3.0, f64::NAN, 1.0, 2.0]), 2.0);
        let one = Summary::of(&[0.3, f64::NAN]);
        assert_eq!((one.n, one.mean), (1, 0.3));
        assert!(one.sd.is_nan() && one.ci_half.is_nan());
        assert!(Summary::of(&[]).mean.is_nan());
    }
}
