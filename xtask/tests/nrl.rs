//! `cargo xtask import-nrl` / `export-nrl` (docs/nrl.md): the model NRL saved
//! (`crates/mtrnn-cells/tests/fixtures/nrl-model/small`) in, out and in again; a `pvrnnbeta`
//! properties file is refused with exit code 1 and a message naming the file and the key.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../crates/mtrnn-cells/tests/fixtures/nrl-model/small")
}

fn xtask(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn import_export_import_of_an_nrl_saved_model() {
    let fx = fixture();
    let tmp = tempfile::tempdir().unwrap();
    let (imp, exp, again) = (
        tmp.path().join("imp"),
        tmp.path().join("exp"),
        tmp.path().join("again"),
    );
    let o = xtask(&[
        "import-nrl",
        "--props",
        s(&fx.join("small.d")),
        "--data",
        s(&fx.join("data")),
        "--model",
        s(&fx.join("model")),
        "--out",
        s(&imp),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("2 primitives x 12 steps x 3 joints"), "{out}");
    let o = xtask(&[
        "export-nrl",
        "--model",
        s(&imp.join("model.bin")),
        "--dataset",
        s(&imp.join("dataset")),
        "--out",
        s(&exp),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("robot cartesian"));
    let o = xtask(&[
        "import-nrl",
        "--props",
        s(&exp.join("props.d")),
        "--out",
        s(&again),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(again.join("model.bin")).unwrap(),
        std::fs::read(imp.join("model.bin")).unwrap()
    );
    // NRL's saved parameter text and the export's hold the same float32 values.
    let nrl = std::fs::read_to_string(fx.join("model/L1_w_p.d")).unwrap();
    let ours = std::fs::read_to_string(exp.join("model/L1_w_p.d")).unwrap();
    let parse = |t: &str| -> Vec<f32> {
        t.lines()
            .flat_map(|l| l.split(',').map(|v| v.parse::<f32>().unwrap()))
            .collect()
    };
    assert_eq!(parse(&nrl), parse(&ours));
}

#[test]
fn pvrnnbeta_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let props = tmp.path().join("beta.d");
    let text = std::fs::read_to_string(fixture().join("small.d"))
        .unwrap()
        .replace("network=pvrnn", "network=pvrnnbeta");
    std::fs::write(&props, text).unwrap();
    let o = xtask(&[
        "import-nrl",
        "--props",
        s(&props),
        "--out",
        s(&tmp.path().join("o")),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!(
            "{}: key 'network' = pvrnnbeta: not supported",
            props.display()
        )),
        "{err}"
    );
}

#[test]
fn export_writes_absolute_paths_for_a_relative_out() {
    let fx = fixture();
    let tmp = tempfile::tempdir().unwrap();
    let imp = tmp.path().join("imp");
    let o = xtask(&[
        "import-nrl",
        "--props",
        s(&fx.join("small.d")),
        "--data",
        s(&fx.join("data")),
        "--model",
        s(&fx.join("model")),
        "--out",
        s(&imp),
    ]);
    assert!(o.status.success());
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .current_dir(tmp.path())
        .args([
            "export-nrl",
            "--model",
            "imp/model.bin",
            "--dataset",
            "imp/dataset",
            "--out",
            "rel",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let props = std::fs::read_to_string(tmp.path().join("rel/props.d")).unwrap();
    let root = tmp.path().canonicalize().unwrap();
    assert!(
        props.contains(&format!(
            "datapath={}\n",
            root.join("rel/dataset").display()
        )),
        "{props}"
    );
}
