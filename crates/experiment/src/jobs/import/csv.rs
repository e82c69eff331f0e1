//! Reading joint angles from a CSV with a time column: a header row `time,<joint>,<joint>,...`
//! (the joints in any order; columns of other joints are ignored), one row per sample, the
//! time in seconds (any origin: the first row is the start) and the angles in radians.
//! Lines starting with `#` are comments.

use std::path::Path;

use super::track::{Track, Tracks};
use super::ImportError;

/// The name of the time column (the first column).
pub const TIME_COLUMN: &str = "time";

/// What [`read_csv`] found besides the tracks.
#[derive(Clone, Debug, PartialEq)]
pub struct CsvInfo {
    /// Data rows.
    pub rows: usize,
    /// The first row's time, s (the origin).
    pub origin_s: f64,
}

/// The tracks of the joints `names` of the CSV `bytes` read from `path`, times in seconds from
/// the first row. A header without `time` first, a row with another number of fields, a cell
/// that is not a number, a NaN or a time that does not increase is an error naming the line.
pub fn read_csv(
    path: &Path,
    bytes: &[u8],
    names: &[String],
) -> Result<(Vec<Track>, CsvInfo), ImportError> {
    let malformed = |line: u64, reason: String| ImportError::Malformed {
        path: path.to_path_buf(),
        at: format!("line {line}"),
        reason,
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(bytes);
    let mut records = reader.records();
    let header = match records.next() {
        None => {
            return Err(ImportError::Empty {
                path: path.to_path_buf(),
                what: "no header row".into(),
            })
        }
        Some(r) => {
            r.map_err(|e| malformed(e.position().map_or(1, |p| p.line()), format!("CSV: {e}")))?
        }
    };
    let hline = header.position().map_or(1, |p| p.line());
    if header.get(0) != Some(TIME_COLUMN) {
        return Err(malformed(
            hline,
            format!(
                "the first column is '{}', not '{TIME_COLUMN}' (header: time in seconds, then \
                 joint names; angles in radians)",
                header.get(0).unwrap_or("")
            ),
        ));
    }
    let columns: Vec<String> = header.iter().map(str::to_owned).collect();
    for (c, n) in columns.iter().enumerate() {
        if columns[..c].contains(n) {
            return Err(malformed(
                hline,
                format!("column {} '{n}' appears twice", c + 1),
            ));
        }
    }
    let mut tracks = Tracks::new(
        path,
        names,
        "sort the rows by time, or remove the repeated rows",
    );
    let (mut rows, mut origin, mut previous) = (0usize, None::<f64>, None::<f64>);
    for r in records {
        let rec =
            r.map_err(|e| malformed(e.position().map_or(0, |p| p.line()), format!("CSV: {e}")))?;
        let line = rec.position().map_or(0, |p| p.line());
        if rec.len() != columns.len() {
            return Err(malformed(
                line,
                format!("{} field(s), the header has {}", rec.len(), columns.len()),
            ));
        }
        let number = |c: usize| -> Result<f64, ImportError> {
            let text = &rec[c];
            let v: f64 = text.parse().map_err(|_| ImportError::NotANumber {
                path: path.to_path_buf(),
                line,
                column: c + 1,
                what: columns[c].clone(),
                text: text.to_owned(),
            })?;
            if !v.is_finite() {
                return Err(ImportError::NonFinite {
                    path: path.to_path_buf(),
                    at: format!("line {line}, column {}", c + 1),
                    what: columns[c].clone(),
                    text: text.to_owned(),
                });
            }
            Ok(v)
        };
        let abs = number(0)?;
        let t0 = *origin.get_or_insert(abs);
        let t = abs - t0;
        if let Some(p) = previous.filter(|&p| t <= p) {
            return Err(ImportError::NonMonotonic {
                path: path.to_path_buf(),
                what: "the time column".into(),
                at: format!("line {line}"),
                time: t,
                previous: p,
                hint: "sort the rows by time, or remove the repeated rows".into(),
            });
        }
        previous = Some(t);
        for (c, name) in columns.iter().enumerate().skip(1) {
            // an unselected column is only remembered, not parsed
            let v = if names.contains(name) {
                number(c)?
            } else {
                0.0
            };
            tracks.push(name, t, v, &|| format!("line {line}"))?;
        }
        rows += 1;
    }
    if rows == 0 {
        return Err(ImportError::Empty {
            path: path.to_path_buf(),
            what: "a header but no data rows".into(),
        });
    }
    Ok((
        tracks.finish()?,
        CsvInfo {
            rows,
            origin_s: origin.unwrap_or(0.0),
        },
    ))
}
