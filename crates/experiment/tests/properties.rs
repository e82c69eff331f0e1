//! Property tests: exact CSV round trip of any in-limit data; tick text close to its value.

use experiment::data::dataset::{
    torobo_arm_joints, write_dataset, Dataset, Manifest, Provenance, Sequence, SequenceEntry,
};
use experiment::plot::format_tick;
use proptest::prelude::*;

fn manifest(n: usize) -> Manifest {
    Manifest {
        name: "prop".into(),
        description: None,
        rate_hz: 4.0,
        provenance: Provenance {
            generator: "proptest".into(),
            seed: 0,
            version: "0".into(),
        },
        joints: torobo_arm_joints(),
        sequences: (0..n)
            .map(|i| SequenceEntry {
                file: format!("s{i}.csv"),
                label: format!("L{i}"),
            })
            .collect(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn any_in_limit_data_round_trips_exactly(
        steps in experiment::data::dataset::MIN_STEPS..6,
        n_seq in 1usize..4,
        unit in proptest::collection::vec(0.0f64..=1.0, 12 * 5 * 3),
    ) {
        let limits = torobo_arm_joints();
        let sequences: Vec<Sequence> = (0..n_seq)
            .map(|s| {
                let values = (0..steps * 12)
                    .map(|i| {
                        let j = &limits[i % 12];
                        let u = unit[(s * 60 + i) % unit.len()];
                        (j.min + u * (j.max - j.min)).clamp(j.min, j.max)
                    })
                    .collect();
                Sequence::new(format!("L{s}"), format!("s{s}.csv"), 12, values).unwrap()
            })
            .collect();
        let ds = Dataset::new(manifest(n_seq), sequences).unwrap();
        let dir = tempfile::tempdir().unwrap();
        write_dataset(dir.path(), &ds).unwrap();
        let back = Dataset::load(dir.path()).unwrap();
        prop_assert_eq!(back.sequences, ds.sequences);
        prop_assert_eq!(back.manifest, ds.manifest);
    }

    #[test]
    fn tick_text_is_close_to_the_value(v in -1e4f64..1e4) {
        let t = format_tick(v);
        let back: f64 = t.parse().unwrap();
        let tol = if v.abs() < 1e-3 { 1e-3 } else { v.abs() * 1e-3 };
        prop_assert!((back - v).abs() <= tol, "{} -> {}", v, t);
    }
}
