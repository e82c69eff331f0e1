//! The regression observer (spec section 9): gradient, accuracy on the primitives, determinism,
//! persistence and input/config errors.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

use experiment::data::dataset::Dataset;
use experiment::observer::{
    Observer, ObserverConfig, ObserverError, ObserverReport, PARAMETER_GROUPS,
};

const PRIMITIVES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../datasets/primitives");

fn primitives() -> &'static Dataset {
    static DS: OnceLock<Dataset> = OnceLock::new();
    DS.get_or_init(|| Dataset::load(PRIMITIVES).expect("datasets/primitives loads"))
}

/// The observer trained with the default settings, trained once per test binary.
fn trained() -> &'static (Observer, ObserverReport) {
    static OBS: OnceLock<(Observer, ObserverReport)> = OnceLock::new();
    OBS.get_or_init(|| {
        let start = Instant::now();
        let out = Observer::train(primitives(), &ObserverConfig::default()).expect("trains");
        println!(
            "observer trained in {:.3} s: {}",
            start.elapsed().as_secs_f64(),
            serde_json::to_string(&out.1).unwrap()
        );
        out
    })
}

/// Every row of the primitives with its class index in `obs.labels()`.
fn all_rows(obs: &Observer) -> Vec<(usize, &'static [f64])> {
    let ds = primitives();
    let mut rows = Vec::new();
    for label in ds.labels() {
        let k = obs.labels().iter().position(|l| l == label).unwrap();
        for row in ds.sequence(label).unwrap().rows() {
            rows.push((k, row));
        }
    }
    rows
}

#[test]
fn gradient_matches_central_differences_for_every_group() {
    let cfg = ObserverConfig::default();
    let mut obs = Observer::initialise(primitives(), &cfg).unwrap();
    // A few rows of each class, moved off the exact primitives so no output is saturated.
    let rows = all_rows(&obs);
    let mut thetas = Vec::new();
    let mut classes = Vec::new();
    for (i, (k, row)) in rows.iter().enumerate().step_by(37) {
        classes.push(*k);
        thetas.extend(
            row.iter()
                .enumerate()
                .map(|(j, x)| x + 0.01 * ((i + j) % 5) as f64),
        );
    }
    assert!(classes.len() >= 7);
    let (loss, grad) = obs.loss_and_grad(&thetas, &classes).unwrap();
    assert!(loss.is_finite() && loss > 0.0);
    let h = 1e-5;
    for (g, name) in PARAMETER_GROUPS.iter().enumerate() {
        let n = obs.parameters()[g].len();
        assert_eq!(grad[g].len(), n, "{name}");
        let fd: Vec<f64> = (0..n)
            .map(|i| {
                let orig = obs.parameters()[g][i];
                obs.parameters_mut()[g][i] = orig + h;
                let lp = obs.loss_and_grad(&thetas, &classes).unwrap().0;
                obs.parameters_mut()[g][i] = orig - h;
                let lm = obs.loss_and_grad(&thetas, &classes).unwrap().0;
                obs.parameters_mut()[g][i] = orig;
                (lp - lm) / (2.0 * h)
            })
            .collect();
        let diff: f64 = grad[g]
            .iter()
            .zip(&fd)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        let norm: f64 = grad[g].iter().map(|a| a * a).sum::<f64>().sqrt()
            + fd.iter().map(|a| a * a).sum::<f64>().sqrt();
        assert!(norm > 1e-8, "{name}: gradient is zero");
        let rel = diff / norm;
        assert!(rel < 1e-6, "{name}: relative error {rel:e}");
    }
}

#[test]
fn loss_and_grad_rejects_bad_batches() {
    let obs = &trained().0;
    let row = primitives().sequences[0].row(0).to_vec();
    assert!(matches!(
        obs.loss_and_grad(&row[..11], &[0]),
        Err(ObserverError::InputLength {
            expected: 12,
            found: 11
        })
    ));
    let err = obs.loss_and_grad(&row, &[3]).unwrap_err();
    assert!(err.to_string().contains("class 3 out of range"), "{err}");
}

#[test]
fn trained_observer_classifies_every_primitive_row_and_the_test_set() {
    let (obs, report) = trained();
    assert_eq!(obs.labels(), ["A", "B", "C"]);
    assert_eq!(obs.n_inputs(), 12);
    let rows = all_rows(obs);
    assert_eq!(rows.len(), 270);
    let wrong: Vec<_> = rows
        .iter()
        .enumerate()
        .filter(|(_, (k, row))| obs.classify(row).unwrap() != *k)
        .map(|(i, _)| i)
        .collect();
    assert!(wrong.is_empty(), "misclassified primitive rows {wrong:?}");
    assert_eq!(report.train_accuracy, 1.0);
    assert_eq!(report.n_train, 216);
    assert_eq!(report.n_test, 54 * 11);
    assert!(report.test_accuracy >= 0.99, "{report:?}");
    let total: usize = report.confusion.iter().flatten().sum();
    assert_eq!(total, report.n_test);
    let diag: usize = (0..3).map(|k| report.confusion[k][k]).sum();
    assert_eq!(diag as f64 / total as f64, report.test_accuracy);
    assert!(report.final_loss < 0.05, "{report:?}");
    assert_eq!(report.epochs, ObserverConfig::default().epochs);
    // Outputs are sigmoids and classify is their argmax.
    let mut out = [0.0; 3];
    for (k, row) in rows.iter().step_by(13) {
        obs.outputs(row, &mut out).unwrap();
        assert!(out.iter().all(|&p| (0.0..=1.0).contains(&p)));
        assert!(out[*k] > 0.5, "{out:?}");
    }
}

#[test]
fn noisy_test_set_without_held_out_steps() {
    let cfg = ObserverConfig {
        holdout_every: 0,
        test_copies: 5,
        ..ObserverConfig::default()
    };
    let (_, report) = Observer::train(primitives(), &cfg).unwrap();
    println!(
        "holdout_every = 0: {}",
        serde_json::to_string(&report).unwrap()
    );
    assert_eq!(report.n_train, 270);
    assert_eq!(report.n_test, 270 * 5);
    assert_eq!(report.train_accuracy, 1.0);
    assert!(report.test_accuracy >= 0.99, "{report:?}");
}

#[test]
fn same_seed_same_weights_other_seed_other_weights() {
    let cfg = ObserverConfig {
        epochs: 20,
        ..ObserverConfig::default()
    };
    let (a, ra) = Observer::train(primitives(), &cfg).unwrap();
    let (b, rb) = Observer::train(primitives(), &cfg).unwrap();
    for (g, name) in PARAMETER_GROUPS.iter().enumerate() {
        let bits = |o: &Observer| {
            o.parameters()[g]
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b), "{name}");
    }
    assert_eq!(ra.final_loss.to_bits(), rb.final_loss.to_bits());
    let (c, _) = Observer::train(primitives(), &ObserverConfig { seed: 2, ..cfg }).unwrap();
    for g in [0, 2, 4] {
        assert_ne!(
            a.parameters()[g],
            c.parameters()[g],
            "{}",
            PARAMETER_GROUPS[g]
        );
    }
}

#[test]
fn classify_rejects_wrong_length_and_non_finite_angles() {
    let obs = &trained().0;
    let mut row = primitives().sequences[0].row(0).to_vec();
    let err = obs.classify(&row[..11]).unwrap_err();
    assert!(matches!(
        err,
        ObserverError::InputLength {
            expected: 12,
            found: 11
        }
    ));
    assert!(
        err.to_string().contains("11 joint angle(s), expected 12"),
        "{err}"
    );
    row.push(0.0);
    assert!(obs.classify(&row).is_err());
    row.pop();
    row[4] = f64::NAN;
    let err = obs.classify(&row).unwrap_err();
    assert!(
        matches!(err, ObserverError::NonFiniteInput { index: 4, .. }),
        "{err}"
    );
    row[4] = f64::INFINITY;
    let mut out = [0.0; 3];
    assert!(obs.outputs(&row, &mut out).is_err());
    row[4] = 0.0;
    let err = obs.outputs(&row, &mut [0.0; 2]).unwrap_err();
    assert!(err.to_string().contains("length 2, expected 3"), "{err}");
}

#[test]
fn config_validation_names_the_key_and_value() {
    ObserverConfig::default().validate().unwrap();
    let d = ObserverConfig::default;
    let cases: Vec<(ObserverConfig, &str)> = vec![
        (ObserverConfig { hidden1: 0, ..d() }, "`hidden1` = 0"),
        (
            ObserverConfig {
                hidden2: 5000,
                ..d()
            },
            "`hidden2` = 5000",
        ),
        (ObserverConfig { epochs: 0, ..d() }, "`epochs` = 0"),
        (
            ObserverConfig {
                learning_rate: -0.1,
                ..d()
            },
            "`learning_rate` = -0.1",
        ),
        (
            ObserverConfig {
                learning_rate: f64::NAN,
                ..d()
            },
            "`learning_rate` = NaN",
        ),
        (
            ObserverConfig {
                augment_copies: 101,
                ..d()
            },
            "`augment_copies` = 101",
        ),
        (
            ObserverConfig {
                train_noise_sd_rad: -1.0,
                ..d()
            },
            "`train_noise_sd_rad` = -1",
        ),
        (
            ObserverConfig {
                holdout_every: 1,
                ..d()
            },
            "`holdout_every` = 1",
        ),
        (
            ObserverConfig {
                holdout_every: 0,
                test_copies: 0,
                ..d()
            },
            "`test_copies` = 0",
        ),
        (
            ObserverConfig {
                test_noise_sd_rad: 2.0,
                ..d()
            },
            "`test_noise_sd_rad` = 2",
        ),
        (
            ObserverConfig {
                min_input_sd_rad: 0.0,
                ..d()
            },
            "`min_input_sd_rad` = 0",
        ),
    ];
    for (cfg, want) in cases {
        let err = cfg.validate().unwrap_err();
        assert!(err.to_string().contains(want), "{err} lacks {want}");
        assert!(Observer::train(primitives(), &cfg).is_err());
    }
    // Unknown keys are rejected, missing keys take the defaults.
    assert!(serde_json::from_str::<ObserverConfig>(r#"{"epoch": 3}"#).is_err());
    let c: ObserverConfig = serde_json::from_str(r#"{"epochs": 3}"#).unwrap();
    assert_eq!(c, ObserverConfig { epochs: 3, ..d() });
}

fn saved(dir: &Path) -> (PathBuf, serde_json::Value) {
    let path = dir.join("observer.json");
    trained().0.save(&path).unwrap();
    let v = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    (path, v)
}

#[test]
fn save_load_round_trip_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    let (path, v) = saved(dir.path());
    assert_eq!(v["format"], "pvrnn-hri observer");
    assert_eq!(v["version"], 1);
    let back = Observer::load(&path).unwrap();
    assert_eq!(&back, &trained().0);
    for (g, name) in PARAMETER_GROUPS.iter().enumerate() {
        let bits = |o: &Observer| {
            o.parameters()[g]
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&back), bits(&trained().0), "{name}");
    }
    let row = primitives().sequences[1].row(7);
    assert_eq!(
        back.classify(row).unwrap(),
        trained().0.classify(row).unwrap()
    );
}

#[test]
fn load_errors_name_the_file_and_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let (path, v) = saved(dir.path());
    let text = std::fs::read_to_string(&path).unwrap();
    let file = path.display().to_string();
    let check = |content: &str, want: &str| {
        std::fs::write(&path, content).unwrap();
        let err = Observer::load(&path).unwrap_err().to_string();
        assert!(err.contains(&file), "{err} does not name the file");
        assert!(err.contains(want), "{err} does not say {want}");
    };
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut w = v.clone();
        f(&mut w);
        serde_json::to_string(&w).unwrap()
    };
    check(&text[..text.len() / 2], "not a valid observer JSON file");
    check(
        r#"{"format": "pvrnn-hri run", "version": 1}"#,
        "foreign format",
    );
    check("[1, 2]", "foreign format");
    check(
        &edit(&|w| w["version"] = 2.into()),
        "unsupported observer version 2",
    );
    check(
        &edit(&|w| w["observer"]["w2"].as_array_mut().unwrap().truncate(100)),
        "w2 has 100 entries, expected 2250",
    );
    check(
        &edit(&|w| w["observer"]["b1"].as_array_mut().unwrap().push(0.0.into())),
        "b1 has 151 entries, expected 150",
    );
    check(
        &edit(&|w| w["observer"]["w3"][5] = serde_json::Value::Null),
        "w3[5] is null",
    );
    check(
        &edit(&|w| w["observer"]["input_scale"][0] = (-1.0).into()),
        "input_scale[0]",
    );
    check(
        &edit(&|w| w["observer"]["config"]["epochs"] = 0.into()),
        "config: observer config: `epochs` = 0: ",
    );
    std::fs::remove_file(&path).unwrap();
    let err = Observer::load(&path).unwrap_err().to_string();
    assert!(err.contains(&file) && err.contains("No such file"), "{err}");
    // A NaN weight cannot be saved either.
    let mut bad = trained().0.clone();
    bad.parameters_mut()[0][3] = f64::NAN;
    let err = bad.save(&path).unwrap_err().to_string();
    assert!(err.contains("w1[3]") && err.contains(&file), "{err}");
    assert!(!path.exists());
}

#[test]
fn serde_deserialize_checks_shapes() {
    let obs = &trained().0;
    let mut v = serde_json::to_value(obs).unwrap();
    let back: Observer = serde_json::from_value(v.clone()).unwrap();
    assert_eq!(&back, obs);
    v["b3"].as_array_mut().unwrap().pop();
    let err = serde_json::from_value::<Observer>(v)
        .unwrap_err()
        .to_string();
    assert!(err.contains("b3 has 2 entries, expected 3"), "{err}");
}
