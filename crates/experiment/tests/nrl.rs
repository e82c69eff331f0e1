//! `jobs::nrl` (docs/nrl.md): NRL's properties, data set and model directory into a data set
//! and `model.bin`, and back; the committed trained model exported and imported again is the
//! same file byte for byte.

use experiment::data::dataset::Dataset;
use experiment::jobs::nrl::{export_nrl, import_nrl, ImportNrl, MODEL_FILE};
use mtrnn_cells::model_file::{load_model, save_model};
use mtrnn_cells::nrl_io::{self, NrlProps};
use mtrnn_cells::{AVars, Network, NetworkConfig};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const SMALL: &str = "robot=cartesian\nactivejoints=1,1,1\nnsamples=1,1\nd=6,4\nz=2,1\nt=2,4\n\
                     w=0.3,0.3\nnetwork=pvrnn\nepochs=10\nalpha=0.001\nbeta1=0.9\nbeta2=0.999\n\
                     shuffle=false\nretrain=false\ngreedy=true\ndsoft=10\nsigma=0.2\n";

/// An NRL run directory of the `small` configuration: properties, two 12-step primitives in
/// degrees (with one extra column, as NRL's shipped data have), and a model directory of a
/// randomly initialised network.
fn small_nrl(dir: &Path) -> (PathBuf, Network<f32>, AVars<f32>) {
    let props_path = dir.join("small.d");
    let text = format!(
        "datapath={}\nmodelpath={}\n{SMALL}",
        dir.join("data").display(),
        dir.join("model").display()
    );
    std::fs::write(&props_path, text).unwrap();
    let props = NrlProps::load(&props_path).unwrap();
    std::fs::create_dir_all(dir.join("data")).unwrap();
    for p in 0..2 {
        let rows: Vec<String> = (0..12)
            .map(|t| {
                let x = t as f64 * 0.5 + p as f64;
                format!(
                    "{},{},{},7",
                    40.0 * x.sin(),
                    30.0 * x.cos(),
                    -12.25 + t as f64
                )
            })
            .collect();
        std::fs::write(
            dir.join(format!("data/primitive_{p}_0.csv")),
            rows.join("\n"),
        )
        .unwrap();
    }
    let names: Vec<String> = (1..=3).map(|i| format!("cartesian/joint_{i}")).collect();
    let code = nrl_io::softmax_code(&props_path, &props, &names).unwrap();
    let mut rng = pvrnn_core::rng_from_seed(3);
    let cfg = nrl_io::network_config(&props);
    let net = Network::<f32>::new(cfg.clone(), code, &mut rng).unwrap();
    let mut a = AVars::<f32>::zeros(&cfg, 2, 12);
    a.init(&cfg, &mut rng);
    nrl_io::write_model_dir(&dir.join("model"), &net, &a, 10, 123.0).unwrap();
    (props_path, net, a)
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn an_nrl_run_imports_and_exports_back() {
    let tmp = tempfile::tempdir().unwrap();
    let (props, net, a) = small_nrl(tmp.path());
    let out = tmp.path().join("imported");
    let report = import_nrl(&ImportNrl::new(&props, &out)).unwrap();
    assert_eq!(report.shape, (2, 12, 3));
    assert_eq!(report.extra_columns, 1);
    let m = load_model(out.join(MODEL_FILE)).unwrap();
    assert_eq!(bits(m.net.params()), bits(net.params()));
    assert_eq!(bits(&m.a.data), bits(&a.data));
    assert_eq!(m.labels, ["A", "B"]);
    assert_eq!(m.net.config(), net.config());
    let ds = Dataset::load(out.join("dataset")).unwrap();
    assert_eq!(
        ds.joint_names(),
        [
            "cartesian/joint_1",
            "cartesian/joint_2",
            "cartesian/joint_3"
        ]
    );
    assert_eq!(ds.sequences[1].row(3)[2], (-12.25f64 + 3.0).to_radians());
    assert_eq!(ds.manifest.joints[0].max, 50f64.to_radians());

    // Export, then import the export: the same model file, byte for byte.
    let back = tmp.path().join("exported");
    let r = export_nrl(&out.join(MODEL_FILE), &out.join("dataset"), &back, false).unwrap();
    assert_eq!(r.shape, (2, 12, 3));
    let again = tmp.path().join("again");
    import_nrl(&ImportNrl::new(back.join("props.d"), &again)).unwrap();
    assert_eq!(
        std::fs::read(again.join(MODEL_FILE)).unwrap(),
        std::fs::read(out.join(MODEL_FILE)).unwrap()
    );
    let ds2 = Dataset::load(again.join("dataset")).unwrap();
    for (s, s2) in ds.sequences.iter().zip(&ds2.sequences) {
        for (x, y) in s.values().iter().zip(s2.values()) {
            assert!((x - y).abs() <= 1e-15, "{x} vs {y}");
        }
    }
    // A second export into the same place needs --force.
    let e = export_nrl(&out.join(MODEL_FILE), &out.join("dataset"), &back, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("props.d exists (pass --force"), "{e}");
}

#[test]
fn the_committed_trained_model_round_trips_through_nrl_bit_for_bit() {
    let model = repo().join("crates/experiment/tests/fixtures/models/mod.bin");
    let dataset = repo().join("datasets/primitives");
    let m = load_model(&model).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    // The committed model may be same-path; the round trip is of its free-running form.
    let mut cfg = m.net.config().clone();
    cfg.prior = mtrnn_cells::PriorMode::FreeRunning;
    cfg.gradient = mtrnn_cells::GradientMode::Nrl;
    let (_, code, params) = m.net.clone().into_parts();
    let net = Network::from_parts(cfg, code, params).unwrap();
    let src = tmp.path().join("src.bin");
    save_model(&src, &net, &m.a, &m.labels).unwrap();
    let nrl = tmp.path().join("nrl");
    let r = export_nrl(&src, &dataset, &nrl, false).unwrap();
    assert_eq!(r.shape, (3, 90, 12));
    let props = std::fs::read_to_string(nrl.join("props.d")).unwrap();
    assert!(props.contains("robot=torobo\nactivejoints=1,1,1,1,1,1,1,1,1,1,1,1,0,0,0,0\n"));
    assert!(props.starts_with("# written by pvrnn-hri export-nrl"));
    let back = tmp.path().join("back");
    import_nrl(&ImportNrl::new(nrl.join("props.d"), &back)).unwrap();
    assert_eq!(
        std::fs::read(back.join(MODEL_FILE)).unwrap(),
        std::fs::read(&src).unwrap(),
        "model.bin -> NRL -> model.bin"
    );
    // NRL's 122-file layout for 16 joints has 6 per joint; 12 active joints: 24 + 72 + 1.
    assert_eq!(std::fs::read_dir(nrl.join("model")).unwrap().count(), 97);
    // A same-path model has no NRL counterpart.
    let mut same = net.config().clone();
    same.prior = mtrnn_cells::PriorMode::SamePath;
    let (_, code, params) = net.into_parts();
    let sp = tmp.path().join("same.bin");
    save_model(
        &sp,
        &Network::from_parts(same, code, params).unwrap(),
        &m.a,
        &m.labels,
    )
    .unwrap();
    let e = export_nrl(&sp, &dataset, &tmp.path().join("x"), false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("key 'prior' = same-path: not supported"), "{e}");
}

#[test]
fn import_errors_name_the_file_and_the_problem() {
    let tmp = tempfile::tempdir().unwrap();
    let (props, _, _) = small_nrl(tmp.path());
    let out = tmp.path().join("o");
    // Several samples of a primitive need a choice.
    let text = std::fs::read_to_string(&props).unwrap();
    std::fs::write(&props, text.replace("nsamples=1,1", "nsamples=1,2")).unwrap();
    let e = import_nrl(&ImportNrl::new(&props, &out))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("key 'nsamples' = 1,2: not supported: primitive 1 has 2 samples"),
        "{e}"
    );
    let mut cfg = ImportNrl::new(&props, &out);
    cfg.sample = Some(1);
    let e = import_nrl(&cfg).unwrap_err().to_string();
    assert!(
        e.contains("--sample") && e.contains("primitive 0 has 1 sample"),
        "{e}"
    );
    std::fs::write(&props, &text).unwrap();
    // Unequal lengths.
    let f1 = tmp.path().join("data/primitive_1_0.csv");
    let rows = std::fs::read_to_string(&f1).unwrap();
    std::fs::write(&f1, rows.lines().take(10).collect::<Vec<_>>().join("\n")).unwrap();
    let e = import_nrl(&ImportNrl::new(&props, &out))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("primitive_1_0.csv: 10 rows, but") && e.contains("has 12"),
        "{e}"
    );
    std::fs::remove_file(&f1).unwrap();
    let e = import_nrl(&ImportNrl::new(&props, &out))
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("primitive_1_0.csv: missing (no such file)"),
        "{e}"
    );
    // The data set alone needs no model; nothing was written by the failures above.
    assert!(!out.exists());
    std::fs::write(&f1, rows).unwrap();
    std::fs::remove_dir_all(tmp.path().join("model")).unwrap();
    let e = import_nrl(&ImportNrl::new(&props, &out))
        .unwrap_err()
        .to_string();
    assert!(e.ends_with("model/L0_w_p.d: missing (no such file)"), "{e}");
    let mut cfg = ImportNrl::new(&props, &out);
    cfg.data_only = true;
    let r = import_nrl(&cfg).unwrap();
    assert!(r.model.is_none() && !out.join(MODEL_FILE).exists());
    let e = import_nrl(&cfg).unwrap_err().to_string();
    assert!(e.contains("exists (pass --force"), "{e}");
}

#[test]
fn the_paper_network_default_is_nrls_pvrnn() {
    // What import-nrl builds for the paper's properties is the project's `nrl` network.
    let text = format!(
        "datapath=d\nmodelpath=m\n{}",
        SMALL
            .replace(
                "robot=cartesian\nactivejoints=1,1,1",
                "robot=torobo\nactivejoints=1,1,1,1,1,1,1,1,1,1,1,1,0,0,0,0"
            )
            .replace(
                "d=6,4\nz=2,1\nt=2,4\nw=0.3,0.3",
                "d=40,10\nz=4,1\nt=2,10\nw=0.001,0.001"
            )
    );
    let p = NrlProps::parse(&text, Path::new("p.d")).unwrap();
    assert_eq!(nrl_io::network_config(&p), NetworkConfig::nrl(0.001));
}

#[test]
fn the_model_nrl_saved_imports() {
    // `crates/mtrnn-cells/tests/fixtures/nrl-model/small` (its README): NRL's own save.
    let fx = repo().join("crates/mtrnn-cells/tests/fixtures/nrl-model/small");
    let tmp = tempfile::tempdir().unwrap();
    let mut cfg = ImportNrl::new(fx.join("small.d"), tmp.path());
    cfg.data = Some(fx.join("data"));
    cfg.model = Some(fx.join("model"));
    let r = import_nrl(&cfg).unwrap();
    assert_eq!(r.shape, (2, 12, 3));
    let m = load_model(tmp.path().join(MODEL_FILE)).unwrap();
    assert_eq!(m.net.params()[0], 0.465511f32);
    assert_eq!(m.net.code().n_units(), 30);
    let ds = Dataset::load(tmp.path().join("dataset")).unwrap();
    assert_eq!(
        ds.sequences[0].row(1)[1],
        17.320507049560547f64.to_radians()
    );
}
