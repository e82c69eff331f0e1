//! Kinesthetic teaching of the primitives (spec section 7, `experiment::jobs::teach`).

use std::path::PathBuf;

use experiment::data::dataset::{Dataset, Manifest};
use experiment::data::primitives::generate_primitives;
use experiment::jobs::teach::{
    teach_primitives, TeachConfig, TeachError, TeachReport, DEFAULT_SEED, GENERATOR, REPORT_FILE,
};

fn committed_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/taught")
}

/// The designed data set reduced to the one primitive `label`.
fn one(label: &str) -> Dataset {
    let ds = generate_primitives(1);
    let seq = ds.sequence(label).expect("label").clone();
    let manifest = Manifest {
        sequences: ds
            .manifest
            .sequences
            .iter()
            .filter(|e| e.label == label)
            .cloned()
            .collect(),
        ..ds.manifest.clone()
    };
    Dataset::new(manifest, vec![seq]).unwrap()
}

/// A short recording: 1 s lead-in, 12 steps (3 s).
fn quick(seed: u64) -> TeachConfig {
    TeachConfig {
        seed,
        steps: 12,
        lead_in_s: 1.0,
        ..TeachConfig::default()
    }
}

fn bits(ds: &Dataset) -> Vec<u64> {
    ds.sequences
        .iter()
        .flat_map(|s| s.values().iter().map(|x| x.to_bits()))
        .collect()
}

#[test]
fn same_seed_is_bit_identical_and_another_seed_differs() {
    let designed = one("B");
    let (a, ra) = teach_primitives(&designed, &quick(3)).unwrap();
    let (b, rb) = teach_primitives(&designed, &quick(3)).unwrap();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(ra, rb);
    let (c, _) = teach_primitives(&designed, &quick(4)).unwrap();
    assert_eq!(bits(&a).len(), bits(&c).len());
    assert_ne!(bits(&a), bits(&c));
}

fn follow(designed: &Dataset, cfg: &TeachConfig) -> (Dataset, TeachReport) {
    let (ds, report) = teach_primitives(designed, cfg).unwrap();
    assert_eq!((ds.steps(), ds.n_joints(), ds.rate_hz()), (12, 12, 4.0));
    for seq in &ds.sequences {
        for (i, x) in seq.values().iter().enumerate() {
            let (lo, hi) = ds.joint_limits()[i % 12];
            assert!(
                x.is_finite() && *x > lo && *x < hi,
                "{}: {i}: {x}",
                seq.label
            );
        }
    }
    (ds, report)
}

#[test]
fn the_robot_follows_the_demonstrator_and_a_limp_one_fails() {
    let designed = one("C");
    let (_, firm) = follow(&designed, &quick(5));
    let p = &firm.primitives[0];
    assert!(p.rms_deviation_rad < 0.03, "{p:?}");
    assert!(p.min_limit_margin_rad > 0.1, "{p:?}");
    assert!(p.mean_force_n > 0.5 && p.compliant_share > 0.2, "{p:?}");
    // A demonstrator that holds on without pushing: the robot stays put in M_teach.
    let mut limp = quick(5);
    let d = &mut limp.demonstrator;
    d.stiffness = 1e-9;
    d.damping = 0.0;
    d.joint_stiffness = vec![0.0; 6];
    d.joint_damping = vec![0.0; 6];
    d.rot_stiffness = 0.0;
    d.rot_damping = 0.0;
    d.tremor_sd = 0.0;
    let (_, lr) = follow(&designed, &limp);
    let l = &lr.primitives[0];
    assert!(l.mean_force_n < 1e-3, "{l:?}");
    assert!(
        l.rms_deviation_rad > 3.0 * p.rms_deviation_rad && l.rms_deviation_rad > 0.05,
        "limp {l:?} vs firm {p:?}"
    );
}

#[test]
fn config_validation_names_the_key() {
    let key = |cfg: TeachConfig| match cfg.validate() {
        Err(TeachError::Config { source, .. }) => source.key,
        other => panic!("{other:?}"),
    };
    assert_eq!(
        key(TeachConfig {
            steps: 1,
            ..TeachConfig::default()
        }),
        "steps"
    );
    assert_eq!(
        key(TeachConfig {
            lead_in_s: f64::NAN,
            ..TeachConfig::default()
        }),
        "lead_in_s"
    );
    let mut cfg = TeachConfig::default();
    cfg.demonstrator.max_force = -1.0;
    assert_eq!(key(cfg), "demonstrator.max_force");
    // Only the data set's rate says whether the lead-in is a whole number of steps.
    let designed = one("A");
    let cfg = TeachConfig {
        lead_in_s: 0.3,
        ..quick(1)
    };
    match teach_primitives(&designed, &cfg) {
        Err(TeachError::Config { source, .. }) => {
            assert_eq!(source.key, "lead_in_s");
            assert!(source.value.starts_with("0.3"), "{source}");
        }
        other => panic!("{other:?}"),
    }
    let mut cfg = quick(1);
    cfg.demonstrator.steps_per_s = 5.0;
    match teach_primitives(&designed, &cfg) {
        Err(e @ TeachError::Config { .. }) => {
            assert!(e.to_string().contains("demonstrator.steps_per_s"), "{e}")
        }
        other => panic!("{other:?}"),
    }
    let mut cfg = TeachConfig::default();
    cfg.controller.delta[0] = -1.0;
    // a controller value is a config error with its table (so a file's error names the file)
    match cfg.validate() {
        Err(TeachError::Config { source, .. }) => assert_eq!(source.key, "controller.delta[0]"),
        other => panic!("{other:?}"),
    }
    // TOML: defaults round-trip, unknown keys and nested errors are reported.
    let text = toml::to_string(&TeachConfig::default()).unwrap();
    assert_eq!(
        TeachConfig::from_toml_str(&text, "rt.toml").unwrap(),
        TeachConfig::default()
    );
    let e = TeachConfig::from_toml_str("stepz = 3", "t.toml").unwrap_err();
    assert!(
        e.to_string().contains("t.toml") && e.to_string().contains("stepz"),
        "{e}"
    );
    let e = TeachConfig::from_toml_str("[demonstrator]\ndamping = -2.0", "t.toml").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("teach config t.toml: `demonstrator.damping` = -2: must be"),
        "{e}"
    );
}

#[test]
fn committed_taught_dataset_loads_with_its_provenance() {
    let ds = Dataset::load(committed_dir()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(ds.labels(), vec!["A", "B", "C"]);
    assert_eq!((ds.steps(), ds.n_joints(), ds.rate_hz()), (90, 12, 4.0));
    let m = &ds.manifest;
    assert_eq!(m.name, "taught");
    assert_eq!(m.provenance.generator, GENERATOR);
    assert_eq!(m.provenance.seed, DEFAULT_SEED);
    assert!(m
        .description
        .as_deref()
        .is_some_and(|d| d.contains("kinesthetic teaching")));
    let designed = generate_primitives(1);
    assert_eq!(m.joints, designed.manifest.joints);
    // Close to the designed motion, and the loop closes like an ordinary step.
    for (rec, des) in ds.sequences.iter().zip(&designed.sequences) {
        let n = rec.values().len() as f64;
        let rms = (rec
            .values()
            .iter()
            .zip(des.values())
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        assert!(rms < 0.05, "{}: rms {rms}", rec.label);
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(committed_dir().join(REPORT_FILE)).unwrap())
            .unwrap();
    for p in report["primitives"].as_array().unwrap() {
        let jump = p["loop_jump_rad"].as_f64().unwrap();
        let step = p["median_step_rad"].as_f64().unwrap();
        let designed = p["designed_loop_jump_rad"].as_f64().unwrap();
        assert!(jump < 2.0 * step, "{p}");
        assert!((jump - designed).abs() < 1f64.to_radians(), "{p}");
    }
}

#[test]
fn committed_taught_dataset_is_what_the_recording_makes() {
    let ds = Dataset::load(committed_dir()).unwrap_or_else(|e| panic!("{e}"));
    let cfg = TeachConfig::default();
    let (rec, _) = teach_primitives(&generate_primitives(cfg.designed_seed), &cfg).unwrap();
    // Equal up to the CSV's 1 micro-rad rounding (a rounding tie may fall either way).
    assert_eq!(ds.sequences.len(), rec.sequences.len());
    for (a, b) in ds.sequences.iter().zip(&rec.sequences) {
        assert_eq!(a.label, b.label);
        let worst = a
            .values()
            .iter()
            .zip(b.values())
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= 2e-6,
            "datasets/taught/{}.csv is stale by {worst} rad: regenerate it (docs/teaching.md)",
            a.label
        );
    }
    assert_eq!(ds.manifest, rec.manifest);
}
