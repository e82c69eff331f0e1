//! NRL's data-set files `primitive_{P}_{S}.csv` (nrl-notes section 3.2): no header, one row per
//! step, comma-separated, degrees, column j = the j-th active joint; extra columns are ignored
//! (as NRL does).

use super::text::{join, read_lines};
use super::NrlError;
use std::path::Path;

/// A data-set file's name for primitive `p`, sample `s`.
pub fn primitive_file(p: usize, s: usize) -> String {
    format!("primitive_{p}_{s}.csv")
}

/// Reads `path`: the first `limits_deg.len()` columns of every row, row-major, degrees, each
/// inside its limits. Returns the rows and the number of extra columns ignored.
pub fn read_primitive_csv(
    path: &Path,
    limits_deg: &[(f64, f64)],
) -> Result<(Vec<f64>, usize), NrlError> {
    let n = limits_deg.len();
    let lines = read_lines(path)?;
    if lines.is_empty() {
        return Err(NrlError::Lines {
            path: path.to_path_buf(),
            found: 0,
            expected: 1,
            what: "at least one row of joint angles".into(),
        });
    }
    let mut values = Vec::with_capacity(lines.len() * n);
    let mut extra = 0;
    for (i, line) in lines.iter().enumerate() {
        let toks: Vec<&str> = line.split(',').collect();
        if toks.len() < n {
            return Err(NrlError::Count {
                path: path.to_path_buf(),
                line: i + 1,
                what: format!("one value per active joint, {n}"),
                found: toks.len(),
                expected: n,
            });
        }
        extra = extra.max(toks.len() - n);
        for (j, (tok, &(min, max))) in toks.iter().zip(limits_deg).enumerate() {
            let t = tok.trim();
            let v = t
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| NrlError::Number {
                    path: path.to_path_buf(),
                    line: i + 1,
                    column: j + 1,
                    token: t.to_owned(),
                })?;
            if !(min..=max).contains(&v) {
                return Err(NrlError::Limits {
                    path: path.to_path_buf(),
                    line: i + 1,
                    column: j + 1,
                    value: v,
                    min,
                    max,
                });
            }
            values.push(v);
        }
    }
    Ok((values, extra))
}

/// Writes row-major `values` (`n` per row, degrees) as an NRL data-set file, atomically, in
/// shortest round-trip form.
pub fn write_primitive_csv(path: &Path, values: &[f64], n: usize) -> Result<(), NrlError> {
    let mut s = String::new();
    for row in values.chunks(n) {
        s.push_str(&join(row, |x: f64| {
            x == 0.0 || (1e-4..1e7).contains(&x.abs())
        }));
        s.push('\n');
    }
    hri_common::write_atomic(path, s.as_bytes()).map_err(|source| NrlError::Io {
        path: path.to_path_buf(),
        source,
    })
}
