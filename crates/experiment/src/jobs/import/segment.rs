//! Cutting a recording into primitives: time ranges, or cut points (markers), in seconds from
//! the recording's start (its first sample); each segment becomes one sequence of the data set.

use std::str::FromStr;

use super::ImportError;

/// One time range, s from the recording's start; `start < end`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Start, s.
    pub start: f64,
    /// End, s (inclusive: a step falls on it when the range is a whole number of periods).
    pub end: f64,
}

impl FromStr for Segment {
    type Err = String;
    /// `START:END` in seconds, e.g. `1.0:9.5`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |why: &str| format!("'{s}': {why} (expected START:END in seconds, e.g. 1.0:9.5)");
        let (a, b) = s.split_once(':').ok_or_else(|| bad("no ':'"))?;
        let num = |x: &str| {
            x.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(&format!("'{x}' is not a finite number")))
        };
        let seg = Segment {
            start: num(a)?,
            end: num(b)?,
        };
        if seg.start < 0.0 {
            return Err(bad("the start is negative"));
        }
        if seg.end <= seg.start {
            return Err(bad("the end is not after the start"));
        }
        Ok(seg)
    }
}

impl std::fmt::Display for Segment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.start, self.end)
    }
}

/// How the recording is cut.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Segmentation {
    /// One segment: the first sample to the last.
    #[default]
    Whole,
    /// The given ranges, in order (they may overlap).
    Ranges(Vec<Segment>),
    /// Cut points: the segments run between consecutive markers (n markers give n - 1
    /// segments; the recording before the first and after the last marker is left out).
    Markers(Vec<f64>),
}

impl Segmentation {
    /// The segments of a recording whose samples span `0..=duration` s; the values are checked
    /// here ([`ImportError::Option`]), whether every joint covers them when resampling
    /// ([`super::resample::cover`]).
    pub fn segments(&self, duration: f64) -> Result<Vec<Segment>, ImportError> {
        let segs = match self {
            Segmentation::Whole => vec![Segment {
                start: 0.0,
                end: duration,
            }],
            Segmentation::Ranges(r) => {
                if r.is_empty() {
                    return Err(ImportError::option("--segment", "", "no range given"));
                }
                for s in r {
                    if !(s.start.is_finite()
                        && s.end.is_finite()
                        && 0.0 <= s.start
                        && s.start < s.end)
                    {
                        return Err(ImportError::option(
                            "--segment",
                            s,
                            "must be START:END with 0 <= START < END (seconds)",
                        ));
                    }
                }
                r.clone()
            }
            Segmentation::Markers(m) => {
                if m.len() < 2 {
                    return Err(ImportError::option(
                        "--markers",
                        join(m),
                        "needs at least two cut points (the segments run between consecutive \
                         markers)",
                    ));
                }
                if let Some(w) = m
                    .windows(2)
                    .find(|w| !(w[0].is_finite() && w[1].is_finite() && 0.0 <= w[0] && w[0] < w[1]))
                {
                    return Err(ImportError::option(
                        "--markers",
                        join(m),
                        format!(
                            "must be finite, >= 0 and increasing ({} then {})",
                            w[0], w[1]
                        ),
                    ));
                }
                m.windows(2)
                    .map(|w| Segment {
                        start: w[0],
                        end: w[1],
                    })
                    .collect()
            }
        };
        Ok(segs)
    }
}

fn join(m: &[f64]) -> String {
    m.iter().map(f64::to_string).collect::<Vec<_>>().join(",")
}

/// The default name of segment `i` (0-based): `A`..`Z`, then `S27`, `S28`, ...
pub fn default_name(i: usize) -> String {
    match u8::try_from(i) {
        Ok(k) if k < 26 => char::from(b'A' + k).to_string(),
        _ => format!("S{}", i + 1),
    }
}

/// The names of `n` segments: `given` (one per segment, unique, usable as a file name and a
/// CSV-free label) or the defaults ([`default_name`]).
pub fn names(given: Option<&[String]>, n: usize) -> Result<Vec<String>, ImportError> {
    let Some(given) = given else {
        return Ok((0..n).map(default_name).collect());
    };
    let all = given.join(",");
    if given.len() != n {
        return Err(ImportError::option(
            "--names",
            &all,
            format!("{} name(s) for {n} segment(s)", given.len()),
        ));
    }
    for (i, g) in given.iter().enumerate() {
        let plain = !g.is_empty()
            && g.chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
            && !g.starts_with('.');
        if !plain {
            return Err(ImportError::option(
                "--names",
                &all,
                format!("'{g}' is not a plain name (letters, digits, '_', '-', '.'; it names the CSV file)"),
            ));
        }
        if given[..i].contains(g) {
            return Err(ImportError::option(
                "--names",
                &all,
                format!("'{g}' is given twice (labels are unique)"),
            ));
        }
    }
    Ok(given.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_parse_and_bad_ranges_are_refused() {
        assert_eq!(
            "1.0:9.5".parse::<Segment>().unwrap(),
            Segment {
                start: 1.0,
                end: 9.5
            }
        );
        assert_eq!("12:20".parse::<Segment>().unwrap().end, 20.0);
        for bad in ["5", "5:5", "6:5", "-1:2", "a:2", "1:inf", "1:NaN"] {
            let e = bad.parse::<Segment>().unwrap_err();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn markers_cut_between_consecutive_points() {
        let s = Segmentation::Markers(vec![3.2, 7.9, 12.0])
            .segments(20.0)
            .unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(
            (s[0].start, s[0].end, s[1].start, s[1].end),
            (3.2, 7.9, 7.9, 12.0)
        );
        for bad in [
            vec![1.0],
            vec![2.0, 1.0],
            vec![1.0, 1.0],
            vec![-1.0, 2.0],
            vec![0.0, f64::NAN],
        ] {
            let e = Segmentation::Markers(bad)
                .segments(20.0)
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("--markers"), "{e}");
        }
    }

    #[test]
    fn whole_recording_is_one_segment() {
        let s = Segmentation::Whole.segments(7.5).unwrap();
        assert_eq!(
            s,
            vec![Segment {
                start: 0.0,
                end: 7.5
            }]
        );
    }

    #[test]
    fn names_default_and_given() {
        assert_eq!(names(None, 3).unwrap(), ["A", "B", "C"]);
        assert_eq!(default_name(25), "Z");
        assert_eq!(default_name(26), "S27");
        let given = vec!["wave".to_string(), "reach".to_string()];
        assert_eq!(names(Some(&given), 2).unwrap(), given);
        for (bad, n, why) in [
            (vec!["a"], 2, "1 name(s) for 2"),
            (vec!["a", "a"], 2, "twice"),
            (vec!["a/b"], 1, "not a plain name"),
            (vec![".."], 1, "not a plain name"),
            (vec![""], 1, "not a plain name"),
        ] {
            let bad: Vec<String> = bad.into_iter().map(String::from).collect();
            let e = names(Some(&bad), n).unwrap_err().to_string();
            assert!(e.contains(why), "{e}");
        }
    }
}
