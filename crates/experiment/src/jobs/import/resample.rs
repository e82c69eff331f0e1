//! Resampling a joint's samples to the network rate (spec section 6: 4 Hz) by linear
//! interpolation between the two neighbouring samples, and the checks that make it
//! meaningful: the segment lies within the joint's samples and no gap inside it is longer than
//! the limit.

use super::segment::Segment;
use super::track::Track;

/// Slack on the segment's end, s: a step that lands on the end up to round-off is kept.
pub const END_SLACK_S: f64 = 1e-9;

/// How many network steps [`grid`] gives (as `f64`, so that a huge segment does not overflow;
/// 0 for a segment that is not finite).
pub fn steps(seg: Segment, rate_hz: f64) -> f64 {
    let n = ((seg.end - seg.start) * rate_hz + END_SLACK_S * rate_hz).floor();
    if n.is_finite() && n >= 0.0 {
        n + 1.0
    } else {
        0.0
    }
}

/// The network steps of a segment at `rate_hz`: `start + k / rate_hz` for `k = 0, 1, ...` up
/// to `end` (inclusive, with [`END_SLACK_S`] of slack). The caller bounds their number
/// ([`steps`]).
pub fn grid(seg: Segment, rate_hz: f64) -> Vec<f64> {
    (0..steps(seg, rate_hz) as usize)
        .map(|k| seg.start + k as f64 / rate_hz)
        .collect()
}

/// The angle at `t` by linear interpolation between the neighbouring samples
/// `t_i <= t <= t_{i+1}`: `v_i + (t - t_i) / (t_{i+1} - t_i) * (v_{i+1} - v_i)`; a sample's own
/// time gives its value exactly. `None` outside `[t_0, t_last]` (beyond [`END_SLACK_S`]).
/// `times` strictly increase ([`Track`]).
pub fn interpolate(times: &[f64], values: &[f64], t: f64) -> Option<f64> {
    let (&first, &last) = (times.first()?, times.last()?);
    if t < first - END_SLACK_S || t > last + END_SLACK_S {
        return None;
    }
    let t = t.clamp(first, last);
    // the first sample later than t; t lies in [times[i - 1], times[i])
    let i = times.partition_point(|&x| x <= t);
    if i == times.len() {
        return values.last().copied();
    }
    let (t0, t1, v0, v1) = (times[i - 1], times[i], values[i - 1], values[i]);
    if t == t0 {
        return Some(v0);
    }
    Some(v0 + (t - t0) / (t1 - t0) * (v1 - v0))
}

/// Whether the track covers the segment: `Err` says what it misses.
pub fn cover(track: &Track, seg: Segment) -> Result<(), String> {
    let (first, last) = (track.times[0], track.times[track.times.len() - 1]);
    if seg.start < first - END_SLACK_S {
        return Err(format!(
            "joint '{}' has its first sample at {first:.6} s",
            track.name
        ));
    }
    if seg.end > last + END_SLACK_S {
        return Err(format!(
            "joint '{}' has its last sample at {last:.6} s",
            track.name
        ));
    }
    Ok(())
}

/// The first pair of consecutive samples around or inside the segment that are more than
/// `max_gap` s apart (an interpolated step of the segment could fall between them).
pub fn first_gap(times: &[f64], seg: Segment, max_gap: f64) -> Option<(f64, f64)> {
    times
        .windows(2)
        .filter(|w| w[1] > seg.start && w[0] < seg.end)
        .find(|w| w[1] - w[0] > max_gap)
        .map(|w| (w[0], w[1]))
}

/// The track at the steps `grid` (every step within the track's samples, see [`cover`]).
pub fn resample(track: &Track, grid: &[f64]) -> Vec<f64> {
    grid.iter()
        .map(|&t| interpolate(&track.times, &track.values, t).unwrap_or(f64::NAN))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn track(times: &[f64], values: &[f64]) -> Track {
        Track {
            name: "j".into(),
            times: times.to_vec(),
            values: values.to_vec(),
        }
    }

    #[test]
    fn grid_includes_the_end_on_a_whole_number_of_periods() {
        let g = grid(
            Segment {
                start: 1.0,
                end: 2.0,
            },
            4.0,
        );
        assert_eq!(g, [1.0, 1.25, 1.5, 1.75, 2.0]);
        // 0.1 + 0.2 style round-off at the end still lands on it
        let g = grid(
            Segment {
                start: 0.1,
                end: 0.1 + 0.75,
            },
            4.0,
        );
        assert_eq!(g.len(), 4);
        // not a whole number: the last step is before the end
        let g = grid(
            Segment {
                start: 0.0,
                end: 1.1,
            },
            4.0,
        );
        assert_eq!(g.len(), 5);
        assert_eq!(*g.last().unwrap(), 1.0);
    }

    #[test]
    fn interpolation_edges() {
        let (t, v) = ([0.0, 1.0, 3.0], [0.0, 2.0, -2.0]);
        assert_eq!(interpolate(&t, &v, 0.0), Some(0.0));
        assert_eq!(interpolate(&t, &v, 1.0), Some(2.0));
        assert_eq!(interpolate(&t, &v, 3.0), Some(-2.0));
        assert_eq!(interpolate(&t, &v, 0.5), Some(1.0));
        assert_eq!(interpolate(&t, &v, 2.0), Some(0.0));
        assert_eq!(interpolate(&t, &v, 3.0 + 1e-12), Some(-2.0));
        assert_eq!(interpolate(&t, &v, -1e-3), None);
        assert_eq!(interpolate(&t, &v, 3.001), None);
        assert_eq!(interpolate(&[], &[], 0.0), None);
        assert_eq!(interpolate(&[2.0], &[5.0], 2.0), Some(5.0));
    }

    #[test]
    fn cover_and_gaps() {
        let tr = track(&[0.5, 1.0, 1.2, 2.0, 2.1], &[0.0; 5]);
        let s = |a, b| Segment { start: a, end: b };
        assert!(cover(&tr, s(0.5, 2.1)).is_ok());
        assert!(cover(&tr, s(0.4, 2.0))
            .unwrap_err()
            .contains("first sample at 0.5"));
        assert!(cover(&tr, s(0.5, 2.2))
            .unwrap_err()
            .contains("last sample at 2.1"));
        // the 0.8 s gap from 1.2 to 2.0 is inside 0.5..2.1, not inside 0.5..1.2 nor 2.0..2.1
        assert_eq!(first_gap(&tr.times, s(0.5, 2.1), 0.5), Some((1.2, 2.0)));
        assert_eq!(first_gap(&tr.times, s(0.5, 1.2), 0.5), None);
        assert_eq!(first_gap(&tr.times, s(2.0, 2.1), 0.5), None);
        // a segment starting inside the gap still sees it
        assert_eq!(first_gap(&tr.times, s(1.5, 2.1), 0.5), Some((1.2, 2.0)));
        assert_eq!(first_gap(&tr.times, s(0.5, 2.1), 0.8 + 1e-9), None);
    }

    proptest! {
        /// A linear function sampled at any increasing times resamples exactly (to round-off).
        #[test]
        fn linear_functions_resample_exactly(
            a in -2.0f64..2.0,
            b in -1.0f64..1.0,
            steps in proptest::collection::vec(0.001f64..0.3, 2..60),
            rate in 1.0f64..50.0,
        ) {
            let mut times = vec![0.0];
            for d in &steps {
                times.push(times.last().unwrap() + d);
            }
            let values: Vec<f64> = times.iter().map(|t| a + b * t).collect();
            let tr = track(&times, &values);
            let seg = Segment { start: 0.0, end: *times.last().unwrap() };
            let g = grid(seg, rate);
            prop_assert!(!g.is_empty());
            for (t, v) in g.iter().zip(resample(&tr, &g)) {
                prop_assert!((v - (a + b * t)).abs() < 1e-9, "t {t}: {v} vs {}", a + b * t);
            }
        }

        /// Interpolated values stay between the neighbouring samples.
        #[test]
        fn interpolation_is_bounded_by_neighbours(
            values in proptest::collection::vec(-3.0f64..3.0, 2..30),
            x in 0.0f64..1.0,
        ) {
            let times: Vec<f64> = (0..values.len()).map(|i| i as f64 * 0.1).collect();
            let t = x * times[times.len() - 1];
            let v = interpolate(&times, &values, t).unwrap();
            let i = times.partition_point(|&s| s <= t).saturating_sub(1).min(values.len() - 2);
            let (lo, hi) = (values[i].min(values[i + 1]), values[i].max(values[i + 1]));
            prop_assert!(v >= lo - 1e-12 && v <= hi + 1e-12);
        }
    }
}
