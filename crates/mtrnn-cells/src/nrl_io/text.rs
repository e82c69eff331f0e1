//! NRL's text lines: comma-separated numbers, one matrix or row per line.

use super::NrlError;
use std::path::Path;
use std::str::FromStr;

/// The lines of a text file, without line ends (LF or CRLF); trailing empty lines dropped.
pub(super) fn read_lines(path: &Path) -> Result<Vec<String>, NrlError> {
    let text = std::fs::read_to_string(path).map_err(NrlError::io(path))?;
    let mut lines: Vec<String> = text
        .split('\n')
        .map(|l| l.strip_suffix('\r').unwrap_or(l).to_owned())
        .collect();
    while lines.last().is_some_and(|l| l.trim().is_empty()) {
        lines.pop();
    }
    Ok(lines)
}

/// The finite numbers of line `line` (1-based) of `path`.
pub(super) fn parse_numbers<T: FromStr + Copy>(
    path: &Path,
    line: usize,
    text: &str,
    finite: impl Fn(T) -> bool,
) -> Result<Vec<T>, NrlError> {
    text.split(',')
        .enumerate()
        .map(|(i, tok)| {
            let t = tok.trim();
            match t.parse::<T>() {
                Ok(v) if finite(v) => Ok(v),
                _ => Err(NrlError::Number {
                    path: path.to_path_buf(),
                    line,
                    column: i + 1,
                    token: t.to_owned(),
                }),
            }
        })
        .collect()
}

/// A comma-separated line of `values` in their shortest round-trip form (`stof`/`stod` and
/// Rust read every such token back to the same number).
pub(super) fn join<T: std::fmt::Display + std::fmt::LowerExp + Copy>(
    values: &[T],
    plain: impl Fn(T) -> bool,
) -> String {
    let mut s = String::with_capacity(values.len() * 12);
    for (i, &v) in values.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        if plain(v) {
            s.push_str(&v.to_string());
        } else {
            s.push_str(&format!("{v:e}"));
        }
    }
    s
}
