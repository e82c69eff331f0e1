//! Properties of the designed reference primitives (spec section 7, docs/datasets.md).

use experiment::data::dataset::{write_dataset, Dataset, Sequence};
use experiment::data::primitives::{generate_primitives, primitive_designs, DEFAULT_SEED, STEPS};

const SEEDS: std::ops::Range<u64> = 0..40;

/// Spec section 2: encode with sigma = 0.2 over n = ceil(R / 10 deg) references, decode by the
/// expectation. Returns the decoded angle (rad).
fn softmax_round_trip(theta: f64, lo: f64, hi: f64) -> f64 {
    let r = hi - lo;
    let n = (r / 10f64.to_radians()).ceil() as usize;
    let v = (theta - lo) / r;
    let refs: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
    let y: Vec<f64> = refs
        .iter()
        .map(|p| (-(p - v).powi(2) / 0.04).exp())
        .collect();
    let s: f64 = y.iter().sum();
    lo + r * refs.iter().zip(&y).map(|(p, w)| p * w / s).sum::<f64>()
}

fn deg(seq: &Sequence, t: usize, j: usize) -> f64 {
    seq.row(t)[j].to_degrees()
}

fn corr(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let ma = a.iter().sum::<f64>() / n;
    let mb = b.iter().sum::<f64>() / n;
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

#[test]
fn shape_labels_and_provenance() {
    let ds = generate_primitives(5);
    assert_eq!(ds.labels(), vec!["A", "B", "C"]);
    assert_eq!(ds.steps(), STEPS);
    assert_eq!(ds.n_joints(), 12);
    assert_eq!(ds.rate_hz(), 4.0);
    assert_eq!(ds.manifest.name, "primitives");
    assert_eq!(ds.manifest.provenance.seed, 5);
    assert_eq!(
        ds.manifest.provenance.generator,
        "experiment::data::primitives::generate_primitives"
    );
    assert_eq!(ds.manifest.provenance.version, env!("CARGO_PKG_VERSION"));
    assert!(ds.validate().is_ok());
}

#[test]
fn seed_determines_the_data() {
    assert_eq!(generate_primitives(3), generate_primitives(3));
    let a = generate_primitives(3);
    let b = generate_primitives(4);
    for (x, y) in a.sequences.iter().zip(&b.sequences) {
        let max_diff = x
            .values()
            .iter()
            .zip(y.values())
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert!(
            max_diff.to_degrees() > 1.0,
            "{}: seeds 3 and 4 differ by only {max_diff} rad",
            x.label
        );
    }
}

#[test]
fn stays_well_inside_the_limits_where_the_softmax_code_is_accurate() {
    let mut worst_v: f64 = 0.5;
    let mut worst_bias: f64 = 0.0;
    for seed in SEEDS {
        let ds = generate_primitives(seed);
        let limits = ds.joint_limits();
        for seq in &ds.sequences {
            for row in seq.rows() {
                for (&q, &(lo, hi)) in row.iter().zip(&limits) {
                    let v = (q - lo) / (hi - lo);
                    if (v - 0.5).abs() > (worst_v - 0.5).abs() {
                        worst_v = v;
                    }
                    let bias = (softmax_round_trip(q, lo, hi) - q).abs().to_degrees();
                    worst_bias = worst_bias.max(bias);
                }
            }
        }
    }
    println!("most extreme normalised angle v = {worst_v:.3}; worst softmax round-trip bias {worst_bias:.2} deg");
    assert!(
        (0.2..=0.8).contains(&worst_v),
        "normalised angle {worst_v} closer than 20 % to a limit"
    );
    assert!(worst_bias < 3.0, "softmax round-trip bias {worst_bias} deg");
}

#[test]
fn smooth_and_loops_seamlessly() {
    let mut worst_step: f64 = 0.0;
    let mut worst_seam_excess: f64 = f64::NEG_INFINITY;
    for seed in SEEDS {
        let ds = generate_primitives(seed);
        for seq in &ds.sequences {
            for j in 0..12 {
                let x: Vec<f64> = (0..STEPS).map(|t| deg(seq, t, j)).collect();
                let max_step = x
                    .windows(2)
                    .map(|w| (w[1] - w[0]).abs())
                    .fold(0.0, f64::max);
                let seam = (x[0] - x[STEPS - 1]).abs();
                worst_step = worst_step.max(max_step);
                worst_seam_excess = worst_seam_excess.max(seam - max_step);
                // second difference: no kinks beyond the sample noise (0.15 deg sd, clipped 0.5)
                let max_acc = x
                    .windows(3)
                    .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
                    .fold(0.0, f64::max);
                assert!(
                    max_acc < 3.0,
                    "{} joint {j} seed {seed}: second difference {max_acc} deg",
                    seq.label
                );
            }
        }
    }
    println!("largest step-to-step change {worst_step:.2} deg; loop seam exceeds it by at most {worst_seam_excess:.2} deg");
    assert!(worst_step < 10.0, "step change {worst_step} deg at 4 Hz");
    assert!(
        worst_seam_excess < 1.0,
        "loop seam jumps {worst_seam_excess} deg more than any step"
    );
}

#[test]
fn cycle_count_matches_the_design() {
    let ds = generate_primitives(DEFAULT_SEED);
    for (seq, design) in ds.sequences.iter().zip(primitive_designs()) {
        // DFT power summed over joints, bins 1..10
        let power: Vec<f64> = (1..10)
            .map(|k| {
                (0..12)
                    .map(|j| {
                        let (mut re, mut im) = (0.0, 0.0);
                        for t in 0..STEPS {
                            let a = 2.0 * std::f64::consts::PI * (k * t) as f64 / STEPS as f64;
                            re += deg(seq, t, j) * a.cos();
                            im += deg(seq, t, j) * a.sin();
                        }
                        re * re + im * im
                    })
                    .sum()
            })
            .collect();
        let peak = 1 + power
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap()
            .0;
        assert_eq!(
            peak as f64, design.cycles,
            "{}: dominant frequency bin {peak}",
            seq.label
        );
        let rest: f64 = power
            .iter()
            .enumerate()
            .filter(|(i, _)| i + 1 != peak)
            .map(|(_, p)| p)
            .sum();
        assert!(
            power[peak - 1] > 50.0 * rest,
            "{}: not a clean periodic movement",
            seq.label
        );
    }
}

#[test]
fn phase_relations_between_the_arms() {
    for seed in SEEDS {
        let ds = generate_primitives(seed);
        let series = |label: &str, j: usize| -> Vec<f64> {
            let s = ds.sequence(label).unwrap();
            (0..STEPS).map(|t| deg(s, t, j)).collect()
        };
        // A: in phase (joint 2 left vs right)
        let a = corr(&series("A", 1), &series("A", 7));
        assert!(a > 0.97, "seed {seed}: A arms correlate {a}");
        // B: anti-phase swing (joint 1)
        let b = corr(&series("B", 0), &series("B", 6));
        assert!(b < -0.97, "seed {seed}: B arms correlate {b}");
        // C: quadrature (joint 1): uncorrelated at lag 0, right lags the left by a quarter cycle
        let c = corr(&series("C", 0), &series("C", 6));
        assert!(c.abs() < 0.25, "seed {seed}: C arms correlate {c} at lag 0");
        let left = series("C", 0);
        let right = series("C", 6);
        let lag = 30 / 4; // a quarter of the 30-step period, rounded down
        let lagged = corr(&left[..STEPS - lag], &right[lag..]);
        assert!(
            lagged > 0.9,
            "seed {seed}: C right arm lagged {lag} steps correlates {lagged}"
        );
    }
}

#[test]
fn postures_of_different_primitives_are_far_apart() {
    // the regression observer classifies instantaneous postures (spec section 9): the three sets
    // of postures must not overlap
    let mut worst_between = f64::INFINITY;
    for seed in SEEDS {
        let ds = generate_primitives(seed);
        for (i, p) in ds.sequences.iter().enumerate() {
            for q in &ds.sequences[i + 1..] {
                for a in p.rows() {
                    for b in q.rows() {
                        let d = a
                            .iter()
                            .zip(b)
                            .map(|(x, y)| (x - y).to_degrees().powi(2))
                            .sum::<f64>()
                            .sqrt();
                        worst_between = worst_between.min(d);
                    }
                }
            }
        }
    }
    println!(
        "closest postures of two different primitives: {worst_between:.1} deg (12-joint Euclidean)"
    );
    assert!(
        worst_between > 30.0,
        "primitives come within {worst_between} deg of each other"
    );
}

#[test]
fn write_and_load_round_trip_is_exact() {
    let ds = generate_primitives(11);
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), &ds).unwrap();
    let back = Dataset::load(dir.path()).unwrap();
    assert_eq!(back.manifest, ds.manifest);
    assert_eq!(back.sequences, ds.sequences);
}

/// Flange position of one arm (torso frame at q_torso = 0, origin on the torso pitch axis), from
/// the chain of crates/torobo-model/robots/torobo/torobo.urdf: all joint frames parallel at q = 0, left
/// arm axes -y, -x, -y, -x, -y, -x; the right arm is the mirror image through the x-z plane.
fn flange(q: &[f64], right: bool) -> nalgebra::Vector3<f64> {
    use nalgebra::{Rotation3, Unit, Vector3};
    let s = if right { -1.0 } else { 1.0 };
    let offsets = [
        [0.0, 0.1775, 0.285],
        [0.0, 0.02, -0.021],
        [0.0, 0.1, 0.0],
        [0.0, 0.155, 0.0],
        [0.0, 0.12, 0.0],
        [0.0, 0.12, 0.0],
    ];
    let mut p = Vector3::zeros();
    let mut r = Rotation3::identity();
    for (j, o) in offsets.iter().enumerate() {
        p += r * Vector3::new(o[0], s * o[1], o[2]);
        // left: (0,-1,0) for joints 1,3,5 and (-1,0,0) for 2,4,6; mirror maps a to (-ax, ay, -az)
        let axis = if j % 2 == 0 {
            Vector3::new(0.0, -1.0, 0.0)
        } else {
            Vector3::new(-s, 0.0, 0.0)
        };
        r *= Rotation3::from_axis_angle(&Unit::new_normalize(axis), q[j]);
    }
    p + r * Vector3::new(0.0, s * 0.057, 0.0)
}

#[test]
fn hands_stay_apart_and_in_front_of_the_body() {
    // sanity of the chain: T-pose hand far out at the side; joints 1 = 2 = 90 deg points forward
    let t = flange(&[0.0; 6], false);
    assert!((t.y - 0.7495).abs() < 1e-9 && t.x.abs() < 1e-9);
    let f = flange(
        &[90f64.to_radians(), 90f64.to_radians(), 0.0, 0.0, 0.0, 0.0],
        false,
    );
    assert!((f.x - 0.573).abs() < 1e-9, "{f:?}");
    let (mut min_gap, mut min_forward, mut min_lateral) =
        (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for seed in SEEDS {
        let ds = generate_primitives(seed);
        for seq in &ds.sequences {
            for row in seq.rows() {
                let l = flange(&row[..6], false);
                let r = flange(&row[6..], true);
                min_gap = min_gap.min((l - r).norm());
                min_forward = min_forward.min(l.x.min(r.x));
                min_lateral = min_lateral.min(l.y.min(-r.y));
            }
        }
    }
    println!("hands: closest {min_gap:.3} m apart, at least {min_forward:.3} m in front of the torso axis, {min_lateral:.3} m from the midline");
    assert!(min_gap > 0.3, "hands come within {min_gap} m");
    assert!(
        min_forward > 0.15,
        "a hand comes within {min_forward} m of the torso plane"
    );
    assert!(
        min_lateral > 0.05,
        "a hand reaches {min_lateral} m past the midline"
    );
}
