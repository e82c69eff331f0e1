//! Issue 13: mutation tests of every parser that reads user files. Randomly mutated copies of
//! valid files (byte flips, deletions, duplications, truncations, numeric edge values: NaN, inf,
//! 1e308, -0, huge counts; for binary files with the length and CRC recomputed so that the
//! decoder itself is exercised) must each give a clear error or a valid result: no panic, no
//! abort. Seeded; `PVRNN_MUTATION_CASES=N` runs N cases per parser instead of the default (a
//! longer run, docs/reliability.md), `PVRNN_MUTATION_SEED=S` another seed.

use experiment::data::dataset::Dataset;
use experiment::jobs::train::{run_training, LogRow, TrainFile, TrainJob};
use mtrnn_cells::TrainerState;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use std::fs;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

fn cases(default: usize) -> usize {
    std::env::var("PVRNN_MUTATION_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn seed() -> u64 {
    std::env::var("PVRNN_MUTATION_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(13)
}

const EDGE_TEXT: [&str; 14] = [
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "-0",
    "0",
    "-1",
    "18446744073709551616",
    "99999999999999999999999",
    "4294967296",
    "\"x\"",
];

/// One random mutation of `bytes` (text-aware: numeric tokens may be replaced by edge values).
fn mutate(bytes: &[u8], rng: &mut ChaCha8Rng, text: bool) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let n = b.len().max(1);
    let rounds = rng.random_range(1..=3);
    for _ in 0..rounds {
        let len = b.len();
        match rng.random_range(0..6) {
            0 if len > 0 => {
                let i = rng.random_range(0..len);
                b[i] = rng.random();
            }
            1 if len > 0 => {
                let i = rng.random_range(0..len);
                let k = rng.random_range(1..=(len - i).min(64));
                b.drain(i..i + k);
            }
            2 if len > 0 => {
                let i = rng.random_range(0..len);
                let k = rng.random_range(1..=(len - i).min(256));
                let chunk = b[i..i + k].to_vec();
                let at = rng.random_range(0..=len);
                b.splice(at..at, chunk);
            }
            3 => b.truncate(rng.random_range(0..=len)),
            4 if text => {
                // replace a numeric token by an edge value
                let starts: Vec<usize> = (0..len)
                    .filter(|&i| {
                        b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphanumeric())
                    })
                    .collect();
                if let Some(&s) = starts.get(rng.random_range(0..starts.len().max(1))) {
                    let mut e = s;
                    while e < len && (b[e].is_ascii_digit() || b"._eE+-".contains(&b[e])) {
                        e += 1;
                    }
                    let v = EDGE_TEXT[rng.random_range(0..EDGE_TEXT.len())];
                    b.splice(s..e, v.bytes());
                }
            }
            _ if len >= 8 => {
                // binary edge values: NaN, inf, huge counts
                let i = rng.random_range(0..=len - 8);
                let v: [u8; 8] = match rng.random_range(0..6) {
                    0 => f64::NAN.to_le_bytes(),
                    1 => f64::INFINITY.to_le_bytes(),
                    2 => u64::MAX.to_le_bytes(),
                    3 => (1u64 << 40).to_le_bytes(),
                    4 => [0x00, 0x00, 0xC0, 0x7F, 0x00, 0x00, 0x80, 0x7F], // f32 NaN, inf
                    _ => [0xFF; 8],
                };
                let k = if rng.random_bool(0.5) { 4 } else { 8 };
                b[i..i + k].copy_from_slice(&v[..k]);
            }
            _ => b.push(b'\n'),
        }
    }
    if b.len() > 16 * n {
        b.truncate(16 * n);
    }
    b
}

/// Runs `parse` on `cases` mutations of `valid`, asserting that none panics; returns how many
/// parsed to a valid result.
fn no_panics(
    name: &str,
    valid: &[u8],
    cases: usize,
    text: bool,
    mut parse: impl FnMut(&[u8]) -> bool,
) -> usize {
    assert!(parse(valid), "{name}: the unmutated file must parse");
    let mut rng = ChaCha8Rng::seed_from_u64(seed() ^ name.len() as u64);
    let mut ok = 0;
    for i in 0..cases {
        let m = mutate(valid, &mut rng, text);
        match catch_unwind(AssertUnwindSafe(|| parse(&m))) {
            Ok(true) => ok += 1,
            Ok(false) => {}
            Err(_) => {
                let dump = std::env::temp_dir().join(format!("mutation-{name}-{i}.bin"));
                let _ = fs::write(&dump, &m);
                panic!(
                    "{name}: case {i} (seed {}) panicked; input written to {}",
                    seed(),
                    dump.display()
                );
            }
        }
    }
    ok
}

fn primitives() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/primitives")
}

#[test]
fn data_set_csv_and_manifest() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    for f in ["A.csv", "B.csv", "C.csv", "manifest.toml"] {
        fs::copy(primitives().join(f), dir.join(f)).unwrap();
    }
    for (file, n) in [("A.csv", 600), ("manifest.toml", 600)] {
        let valid = fs::read(primitives().join(file)).unwrap();
        no_panics(file, &valid, cases(n), true, |bytes| {
            fs::write(dir.join(file), bytes).unwrap();
            let r = Dataset::load(dir);
            if let Err(e) = &r {
                let msg = e.to_string();
                assert!(
                    msg.contains(&dir.display().to_string()),
                    "error without the file: {msg}"
                );
                assert!(msg.len() < 2000, "message quotes too much: {}", msg.len());
            }
            r.is_ok()
        });
        fs::copy(primitives().join(file), dir.join(file)).unwrap();
    }
}

#[test]
fn config_files() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("config.toml");
    let train = toml::to_string(&TrainFile::default()).unwrap();
    no_panics("train", train.as_bytes(), cases(300), true, |b| {
        fs::write(&p, b).unwrap();
        TrainFile::load(&p).is_ok()
    });
    let mut protocol =
        toml::Value::try_from(experiment::studies::protocol::ProtocolConfig::default()).unwrap();
    // set per trial by the protocol, refused in a file
    let reg = protocol["regressor"].as_table_mut().unwrap();
    reg.remove("intention");
    reg.remove("seed");
    let protocol = toml::to_string(&protocol).unwrap();
    no_panics("protocol", protocol.as_bytes(), cases(300), true, |b| {
        fs::write(&p, b).unwrap();
        experiment::studies::protocol::ProtocolConfig::from_toml_file(&p).is_ok()
    });
    let teach = toml::to_string(&experiment::jobs::teach::TeachConfig::default()).unwrap();
    no_panics("teach", teach.as_bytes(), cases(200), true, |b| {
        fs::write(&p, b).unwrap();
        experiment::jobs::teach::TeachConfig::from_toml_file(&p).is_ok()
    });
    let ctrl = toml::to_string(&hybrid_ctrl::ControllerConfig::default()).unwrap();
    no_panics("controller", ctrl.as_bytes(), cases(200), true, |b| {
        fs::write(&p, b).unwrap();
        hybrid_ctrl::ControllerConfig::from_toml_file(&p).is_ok()
    });
    let grid_path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../docs/configs");
    let grid = fs::read(grid_path.join("sweep-smoke.toml")).unwrap();
    no_panics("grid", &grid, cases(300), true, |b| {
        fs::write(&p, b).unwrap();
        experiment::sweep::Grid::load(&p).is_ok()
    });
}

/// The checkpoint payload of a training job (the same fields, in order, as
/// `experiment::jobs::train`'s private `Checkpoint`).
#[derive(Deserialize)]
#[allow(dead_code)]
struct Checkpoint {
    profile: String,
    state: TrainerState,
    log: Vec<LogRow>,
    elapsed_s: f64,
    run_id: String,
}

/// `bytes` of a versioned file with its payload replaced by `payload` (length and CRC
/// recomputed).
fn reheader(bytes: &[u8], payload: &[u8]) -> Vec<u8> {
    let mut out = bytes[..8].to_vec();
    out.extend_from_slice(&bytes[8..12]);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

#[test]
fn model_files_and_checkpoints() {
    let tmp = tempfile::tempdir().unwrap();
    let mut config = TrainFile::default();
    config.train.epochs = 2;
    config.train.log_every = 1;
    let out = tmp.path().join("run");
    run_training(TrainJob {
        profile: "mod".into(),
        dataset: primitives(),
        out: out.clone(),
        config,
        resume: false,
        stop_after: None,
        progress: None,
    })
    .unwrap();
    let p = tmp.path().join("m.bin");
    let h = pvrnn_core::fileio::HEADER_LEN;
    let model = fs::read(out.join("model.bin")).unwrap();
    // the whole file (header checks) and the payload with a valid header (the decoder)
    no_panics("model-file", &model, cases(300), false, |b| {
        fs::write(&p, b).unwrap();
        mtrnn_cells::model_file::load_model(&p).is_ok()
    });
    no_panics("model-payload", &model[h..], cases(700), false, |b| {
        fs::write(&p, reheader(&model, b)).unwrap();
        mtrnn_cells::model_file::load_model(&p).is_ok()
    });
    let ck = fs::read(out.join("checkpoint.bin")).unwrap();
    no_panics("checkpoint-payload", &ck[h..], cases(500), false, |b| {
        fs::write(&p, reheader(&ck, b)).unwrap();
        mtrnn_cells::model_file::load_checkpoint::<Checkpoint>(&p).is_ok()
    });
}

#[test]
fn a_mutated_checkpoint_is_refused_or_resumed_by_the_job() {
    // The job's own checks after decoding (sizes against the trainer): a few cases end to end.
    let tmp = tempfile::tempdir().unwrap();
    let mut config = TrainFile::default();
    config.train.epochs = 4;
    config.train.checkpoint_every = 2;
    let job = |out: &Path, resume: bool, stop: Option<u64>| TrainJob {
        profile: "mod".into(),
        dataset: primitives(),
        out: out.to_path_buf(),
        config: config.clone(),
        resume,
        stop_after: stop,
        progress: None,
    };
    let base = tmp.path().join("base");
    run_training(job(&base, false, Some(2))).unwrap();
    let ck = fs::read(base.join("checkpoint.bin")).unwrap();
    let h = pvrnn_core::fileio::HEADER_LEN;
    let mut rng = ChaCha8Rng::seed_from_u64(seed());
    for i in 0..cases(40) {
        let dir = tmp.path().join(format!("c{i}"));
        fs::create_dir_all(&dir).unwrap();
        for f in ["manifest.json", "log.csv"] {
            fs::copy(base.join(f), dir.join(f)).unwrap();
        }
        let payload = mutate(&ck[h..], &mut rng, false);
        fs::write(dir.join("checkpoint.bin"), reheader(&ck, &payload)).unwrap();
        let r = catch_unwind(AssertUnwindSafe(|| run_training(job(&dir, true, None))));
        assert!(
            r.is_ok(),
            "case {i}: the job panicked on a mutated checkpoint"
        );
    }
}
