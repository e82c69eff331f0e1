//! model.bin and checkpoints: bit-exact round trips, and one test per way a file can be bad,
//! each asserting the error message (which names the file and the mismatch).

use mtrnn_cells::config::Layout;
use mtrnn_cells::model_file::{
    load_checkpoint, load_model, save_checkpoint, save_model, ModelRecord, CHECKPOINT_MAGIC,
    FORMAT_VERSION, MODEL_MAGIC,
};
use mtrnn_cells::{AVars, LayerConfig, Network, NetworkConfig};
use pvrnn_core::fileio::{with_header, HEADER_LEN};
use pvrnn_core::{rng_from_seed, JointSpec, SoftmaxCode};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

fn small_config() -> NetworkConfig {
    NetworkConfig {
        layers: vec![
            LayerConfig {
                d: 5,
                z: 2,
                tau: 2.0,
                w: 0.001,
            },
            LayerConfig {
                d: 3,
                z: 1,
                tau: 10.0,
                w: 0.000_123_4,
            },
        ],
        ..NetworkConfig::paper(0.0)
    }
}

fn small_code() -> SoftmaxCode {
    let joints = vec![
        JointSpec {
            name: "a".into(),
            min: -65f64.to_radians(),
            max: 245f64.to_radians(),
        },
        JointSpec {
            name: "b".into(),
            min: -0.3,
            max: 1.1,
        },
    ];
    SoftmaxCode::new(joints, 0.4, 0.2).unwrap()
}

fn small_model(seqs: usize, steps: usize) -> (Network<f32>, AVars<f32>, Vec<String>) {
    let mut rng = rng_from_seed(7);
    let net = Network::<f32>::new(small_config(), small_code(), &mut rng).unwrap();
    let mut a = AVars::<f32>::zeros(net.config(), seqs, steps);
    a.init(net.config(), &mut rng);
    let labels = (0..seqs).map(|b| format!("primitive_{b}")).collect();
    (net, a, labels)
}

fn record() -> ModelRecord {
    let (net, a, labels) = small_model(3, 4);
    ModelRecord::new(&net, &a, &labels)
}

/// Writes `payload` behind a correct header (magic, version, length, CRC).
fn write_raw(path: &Path, magic: &[u8; 8], version: u32, payload: &[u8]) {
    std::fs::write(path, with_header(magic, version, payload)).unwrap();
}

/// Writes a record by hand: bincode 2, standard config, behind a correct header.
fn write_record(path: &Path, r: &ModelRecord) {
    let payload = bincode::serde::encode_to_vec(r, bincode::config::standard()).unwrap();
    write_raw(path, MODEL_MAGIC, FORMAT_VERSION, &payload);
}

fn load_err(path: &Path) -> String {
    let e = load_model(path).unwrap_err().to_string();
    assert!(
        e.starts_with(&path.display().to_string()),
        "error does not name the file: {e}"
    );
    e
}

fn tmp() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("model.bin");
    (dir, p)
}

#[test]
fn round_trip_is_bit_exact_and_layout_is_documented() {
    let (dir, p) = tmp();
    let (net, a, labels) = small_model(3, 4);
    save_model(&p, &net, &a, &labels).unwrap();
    let m = load_model(&p).unwrap();
    assert_eq!(m.net.config(), net.config());
    assert_eq!(m.net.code(), net.code());
    assert_eq!(m.net.layout(), net.layout());
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(m.net.params()), bits(net.params()));
    assert_eq!(m.a.layout, a.layout);
    assert_eq!(bits(&m.a.data), bits(&a.data));
    assert_eq!(m.labels, labels);
    // Header: magic, version 2 (LE), payload length (LE), then a bincode payload of the record.
    let bytes = std::fs::read(&p).unwrap();
    assert_eq!(&bytes[..8], b"PVRNNMDL");
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()), 2);
    let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap()) as usize;
    assert_eq!(len, bytes.len() - HEADER_LEN);
    let (r, used): (ModelRecord, usize) =
        bincode::serde::decode_from_slice(&bytes[HEADER_LEN..], bincode::config::standard())
            .unwrap();
    assert_eq!(used, len);
    assert_eq!(r, ModelRecord::new(&net, &a, &labels));
    assert_eq!(r.scalar, "f32");
    // Atomic write: no temporary file is left beside the model, and overwriting works.
    save_model(&p, &net, &a, &labels).unwrap();
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names, vec!["model.bin".to_string()]);
}

#[test]
fn paper_model_round_trips() {
    let (_dir, p) = tmp();
    let mut rng = rng_from_seed(3);
    let cfg = NetworkConfig::paper(0.001);
    let net = Network::<f32>::new(
        cfg.clone(),
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
        &mut rng,
    )
    .unwrap();
    let mut a = AVars::<f32>::zeros(&cfg, 2, 5);
    a.init(&cfg, &mut rng);
    let labels = vec!["wave".to_string(), "reach".to_string()];
    save_model(&p, &net, &a, &labels).unwrap();
    let m = load_model(&p).unwrap();
    assert_eq!(m.net, net);
    assert_eq!(m.a, a);
    assert_eq!(m.labels, labels);
    assert_eq!(m.net.code().n_units(), 286);
}

#[test]
fn missing_file_is_named() {
    let (_dir, p) = tmp();
    let e = load_err(&p);
    assert!(e.contains("No such file"), "{e}");
}

#[test]
fn truncated_file_is_rejected() {
    let (_dir, p) = tmp();
    let (net, a, labels) = small_model(3, 4);
    save_model(&p, &net, &a, &labels).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let n = bytes.len();
    std::fs::write(&p, &bytes[..n - 10]).unwrap();
    let e = load_err(&p);
    assert!(
        e.ends_with(&format!("truncated file ({} bytes, expected {n})", n - 10)),
        "{e}"
    );
    std::fs::write(&p, &bytes[..16]).unwrap();
    let e = load_err(&p);
    assert!(e.ends_with("truncated file (16 bytes, expected 24)"), "{e}");
}

#[test]
fn corrupted_payload_fails_the_checksum() {
    let (_dir, p) = tmp();
    let (net, a, labels) = small_model(3, 4);
    save_model(&p, &net, &a, &labels).unwrap();
    let mut bytes = std::fs::read(&p).unwrap();
    let mid = HEADER_LEN + (bytes.len() - HEADER_LEN) / 2;
    bytes[mid] ^= 0x10;
    std::fs::write(&p, &bytes).unwrap();
    let e = load_err(&p);
    assert!(e.contains("checksum mismatch"), "{e}");
    assert!(e.ends_with("the file is corrupted"), "{e}");
}

#[test]
fn foreign_file_is_rejected() {
    let (dir, p) = tmp();
    std::fs::write(&p, b"PK\x03\x04 this is a zip archive").unwrap();
    let e = load_err(&p);
    assert!(e.contains("not a PV-RNN model file"), "{e}");
    assert!(e.ends_with(r#"(magic bytes "PK\u{3}\u{4} thi")"#), "{e}");
    // A checkpoint is not a model, and a model is not a checkpoint.
    let c = dir.path().join("ckpt.bin");
    save_checkpoint(&c, &vec![1u32, 2, 3]).unwrap();
    let e = load_err(&c);
    assert!(e.contains("not a PV-RNN model file"), "{e}");
    let (net, a, labels) = small_model(3, 4);
    save_model(&p, &net, &a, &labels).unwrap();
    let e = load_checkpoint::<Vec<u32>>(&p).unwrap_err().to_string();
    assert!(e.contains("not a PV-RNN checkpoint file"), "{e}");
}

#[test]
fn wrong_version_is_rejected() {
    let (_dir, p) = tmp();
    let (net, a, labels) = small_model(3, 4);
    save_model(&p, &net, &a, &labels).unwrap();
    let mut bytes = std::fs::read(&p).unwrap();
    bytes[8..12].copy_from_slice(&3u32.to_le_bytes());
    std::fs::write(&p, &bytes).unwrap();
    let e = load_err(&p);
    assert!(
        e.ends_with("format version 3, this build reads version 2"),
        "{e}"
    );
}

#[test]
fn version_1_files_load_as_same_path_exact_models() {
    let (_dir, p) = tmp();
    let (net, a, labels) = small_model(3, 4);
    save_model(&p, &net, &a, &labels).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    // A version-1 payload is the version-2 one without the two variant fields (one byte each,
    // the enum tags, after the layers of the configuration).
    let cfg_len = bincode::serde::encode_to_vec(&net.config().layers, bincode::config::standard())
        .unwrap()
        .len();
    let mut v1 = bytes[HEADER_LEN..HEADER_LEN + cfg_len].to_vec();
    assert_eq!(
        &bytes[HEADER_LEN + cfg_len..HEADER_LEN + cfg_len + 2],
        &[0, 0]
    );
    v1.extend_from_slice(&bytes[HEADER_LEN + cfg_len + 2..]);
    write_raw(&p, MODEL_MAGIC, 1, &v1);
    let m = load_model(&p).unwrap();
    assert_eq!(m.net, net);
    assert_eq!(m.net.config().prior, mtrnn_cells::PriorMode::SamePath);
    assert_eq!(m.net.config().gradient, mtrnn_cells::GradientMode::Exact);
}

#[test]
fn undecodable_payload_is_rejected() {
    let (_dir, p) = tmp();
    write_raw(&p, MODEL_MAGIC, FORMAT_VERSION, &[0xff; 12]);
    let e = load_err(&p);
    assert!(e.contains("cannot decode the PV-RNN model payload"), "{e}");
    // A valid record cut short, behind a header whose length and CRC match the cut bytes.
    let full = bincode::serde::encode_to_vec(record(), bincode::config::standard()).unwrap();
    write_raw(&p, MODEL_MAGIC, FORMAT_VERSION, &full[..full.len() - 3]);
    let e = load_err(&p);
    assert!(e.contains("cannot decode the PV-RNN model payload"), "{e}");
}

#[test]
fn bytes_after_the_record_are_rejected() {
    let (_dir, p) = tmp();
    let mut payload = bincode::serde::encode_to_vec(record(), bincode::config::standard()).unwrap();
    payload.extend_from_slice(&[0, 0]);
    write_raw(&p, MODEL_MAGIC, FORMAT_VERSION, &payload);
    let e = load_err(&p);
    assert!(
        e.ends_with("2 bytes left over after decoding the PV-RNN model payload"),
        "{e}"
    );
}

#[test]
fn invalid_config_is_rejected() {
    let (_dir, p) = tmp();
    let mut r = record();
    r.config.layers[1].tau = 0.5;
    write_record(&p, &r);
    let e = load_err(&p);
    assert!(
        e.ends_with(": network config: `layers[1].tau` = 0.5: must be finite and >= 1"),
        "{e}"
    );
}

#[test]
fn params_length_mismatch_is_rejected() {
    let (_dir, p) = tmp();
    let mut r = record();
    let want = Layout::new(&r.config, r.code.n_units()).len;
    r.params.pop();
    write_record(&p, &r);
    let e = load_err(&p);
    assert!(
        e.ends_with(&format!(
            "params has {} values, the configuration needs {want}",
            want - 1
        )),
        "{e}"
    );
    // A config edited without its parameters: one more deterministic unit in High.
    let mut r = record();
    r.config.layers[1].d = 4;
    write_record(&p, &r);
    let e = load_err(&p);
    assert!(e.contains(&format!("params has {want} values")), "{e}");
}

#[test]
fn a_variable_length_mismatch_is_rejected() {
    let (_dir, p) = tmp();
    let mut r = record();
    // 3 sequences x 4 steps x 2 (z = 2 + 1) = 72 values.
    assert_eq!(r.a_data.len(), 72);
    r.a_steps = 5;
    write_record(&p, &r);
    let e = load_err(&p);
    assert!(
        e.ends_with(
            "a-variables (3 sequences x 5 steps) has 72 values, the configuration needs 90"
        ),
        "{e}"
    );
    let mut r = record();
    r.a_seqs = u64::MAX / 2;
    write_record(&p, &r);
    let e = load_err(&p);
    assert!(e.contains("are too large"), "{e}");
}

#[test]
fn label_count_mismatch_is_rejected() {
    let (_dir, p) = tmp();
    let mut r = record();
    r.labels.pop();
    write_record(&p, &r);
    let e = load_err(&p);
    assert!(e.ends_with("2 labels for 3 sequences"), "{e}");
    let (net, a, labels) = small_model(3, 4);
    let e = save_model(&p, &net, &a, &labels[..1])
        .unwrap_err()
        .to_string();
    assert!(e.ends_with("1 labels for 3 sequences"), "{e}");
}

#[test]
fn non_finite_values_are_rejected_and_located() {
    let (_dir, p) = tmp();
    let (net, a, labels) = small_model(3, 4);
    let d0 = net.config().layers[0].d;
    // W_dd of Low, row 1, column 2: column-major inside W_in.
    let mut bad = net.clone();
    bad.params_mut()[net.layout().layers[0].w_in + 1 + 2 * d0] = f32::NAN;
    write_record(&p, &ModelRecord::new(&bad, &a, &labels));
    let e = load_err(&p);
    assert!(e.ends_with("layer0.W_dd[1, 2] = NaN is not finite"), "{e}");
    // Saving refuses what loading would reject, and does not touch the target.
    let before = std::fs::read(&p).unwrap();
    let e = save_model(&p, &bad, &a, &labels).unwrap_err().to_string();
    assert!(e.ends_with("layer0.W_dd[1, 2] = NaN is not finite"), "{e}");
    assert_eq!(std::fs::read(&p).unwrap(), before);
    // Output bias of unit 3.
    let mut bad = net.clone();
    bad.params_mut()[net.layout().b_out + 3] = f32::INFINITY;
    write_record(&p, &ModelRecord::new(&bad, &a, &labels));
    assert!(load_err(&p).ends_with("out.b_x[3] = inf is not finite"));
    // a_sigma of High for sequence 2, step 1: column t B + b of the 2z x (T B) block.
    let mut bad_a = a.clone();
    let z1 = net.config().layers[1].z;
    bad_a.data[a.layout.offsets[1] + (3 + 2) * 2 * z1 + z1] = f32::NEG_INFINITY;
    write_record(&p, &ModelRecord::new(&net, &bad_a, &labels));
    let e = load_err(&p);
    assert!(
        e.ends_with("a.layer1.a_sigma[2, 1, 0] = -inf is not finite"),
        "{e}"
    );
}

#[test]
fn wrong_scalar_type_is_rejected() {
    let (_dir, p) = tmp();
    let mut r = record();
    r.scalar = "f64".into();
    write_record(&p, &r);
    assert!(load_err(&p).ends_with("scalar type 'f64', this build reads 'f32'"));
}

#[test]
fn inconsistent_softmax_code_is_rejected() {
    let (_dir, p) = tmp();
    // The code's fields are private: edit them through its serde form.
    let r = record();
    let mut v = serde_json::to_value(&r).unwrap();
    v["code"]["offsets"][1] = serde_json::json!(3);
    let bad: ModelRecord = serde_json::from_value(v.clone()).unwrap();
    write_record(&p, &bad);
    let e = load_err(&p);
    assert!(e.contains("softmax code: stored offsets [0, 3, "), "{e}");
    assert!(e.contains("disagree with the joints'"), "{e}");
    v["code"]["offsets"][1] = serde_json::json!(14);
    v["code"]["sigma"] = serde_json::json!(-1.0);
    let bad: ModelRecord = serde_json::from_value(v.clone()).unwrap();
    write_record(&p, &bad);
    assert!(load_err(&p).ends_with("softmax code: sigma = -1 must be positive and finite"));
    v["code"]["sigma"] = serde_json::json!(0.2);
    v["code"]["dsoft"] = serde_json::json!(1e-300);
    let bad: ModelRecord = serde_json::from_value(v).unwrap();
    write_record(&p, &bad);
    let e = load_err(&p);
    assert!(e.contains("joint 'a' would need"), "{e}");
}

#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct TrainerState {
    epoch: u64,
    adam_m: Vec<f32>,
    model: ModelRecord,
}

#[test]
fn checkpoint_round_trips_and_is_checked() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("ckpt.bin");
    let s = TrainerState {
        epoch: 1200,
        adam_m: vec![0.5, -1e-30, f32::MIN_POSITIVE],
        model: record(),
    };
    save_checkpoint(&p, &s).unwrap();
    let back: TrainerState = load_checkpoint(&p).unwrap();
    assert_eq!(back, s);
    let m = back.model.into_model(&p).unwrap();
    assert_eq!(m.labels.len(), 3);
    let bytes = std::fs::read(&p).unwrap();
    assert_eq!(&bytes[..8], CHECKPOINT_MAGIC);
    let err = |bytes: &[u8]| {
        std::fs::write(&p, bytes).unwrap();
        let e = load_checkpoint::<TrainerState>(&p).unwrap_err().to_string();
        assert!(e.starts_with(&p.display().to_string()), "{e}");
        e
    };
    assert!(err(&bytes[..bytes.len() - 1]).contains("truncated file"));
    let mut c = bytes.clone();
    c[HEADER_LEN + 3] ^= 1;
    assert!(err(&c).contains("checksum mismatch"));
    let mut c = bytes.clone();
    c[8] = 9;
    assert!(err(&c).ends_with("format version 9, this build reads version 2"));
    // Another type behind a valid header.
    save_checkpoint(&p, &"just a string").unwrap();
    let e = load_checkpoint::<TrainerState>(&p).unwrap_err().to_string();
    assert!(
        e.contains("cannot decode the PV-RNN checkpoint payload"),
        "{e}"
    );
}

#[test]
fn huge_string_length_does_not_allocate_unboundedly() {
    let (_dir, p) = tmp();
    // A label count of 1 followed by a string claiming 2^40 bytes (varint 0xFD + u64).
    let mut r = record();
    r.labels.clear();
    r.a_seqs = 0;
    r.a_data.clear();
    let mut payload = bincode::serde::encode_to_vec(&r, bincode::config::standard()).unwrap();
    payload.pop();
    payload.push(1);
    payload.push(0xfd);
    payload.extend_from_slice(&(1u64 << 40).to_le_bytes());
    write_raw(&p, MODEL_MAGIC, FORMAT_VERSION, &payload);
    let e = load_err(&p);
    assert!(e.contains("cannot decode the PV-RNN model payload"), "{e}");
    assert!(e.contains("LimitExceeded"), "{e}");
}

#[test]
fn trainer_resumes_exactly_from_a_checkpoint_file() {
    use mtrnn_cells::{TrainConfig, Trainer, TrainerState};
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("ckpt.bin");
    let code = small_code();
    let postures: Vec<Vec<f64>> = (0..2)
        .map(|b| {
            (0..6 * 2)
                .map(|i| 0.1 * (i as f64 + b as f64).sin())
                .collect()
        })
        .collect();
    let tc = TrainConfig {
        epochs: 6,
        ..TrainConfig::default()
    };
    let new = || Trainer::new(small_config(), code.clone(), postures.clone(), tc.clone()).unwrap();
    let mut straight = new();
    let want: Vec<f64> = (0..6).map(|_| straight.epoch()).collect();
    let mut first = new();
    let mut got: Vec<f64> = (0..3).map(|_| first.epoch()).collect();
    save_checkpoint(&p, &first.state()).unwrap();
    let state: TrainerState = load_checkpoint(&p).unwrap();
    // Adam's cached step size is not serialised (serde skip), so compare the rest.
    let now = first.state();
    assert_eq!(
        (state.epoch, &state.params, &state.a),
        (now.epoch, &now.params, &now.a)
    );
    assert_eq!(
        (&state.adam_w.m, &state.adam_a.v),
        (&now.adam_w.m, &now.adam_a.v)
    );
    let mut resumed = new();
    resumed.restore(state).unwrap();
    got.extend((0..3).map(|_| resumed.epoch()));
    let f64_bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(f64_bits(&got), f64_bits(&want));
    // The trained model goes through model.bin unchanged.
    let m = dir.path().join("model.bin");
    let labels = vec!["wave".to_string(), "reach".to_string()];
    save_model(&m, &resumed.net, &resumed.a, &labels).unwrap();
    let back = load_model(&m).unwrap();
    assert_eq!(back.net, straight.net);
    assert_eq!(back.a, straight.a);
}
