//! Every malformed-input case of the data-set loader: the error names the file, line and column.

use std::fs;
use std::path::{Path, PathBuf};

use experiment::data::dataset::{
    torobo_arm_joints, write_dataset, Dataset, DatasetError, Manifest, Provenance, Sequence,
    SequenceEntry,
};

/// The 12 learned joint names in the network's order (the robot model's).
fn learned_names() -> Vec<String> {
    torobo_arm_joints().into_iter().map(|j| j.name).collect()
}

fn manifest(files: &[(&str, &str)]) -> Manifest {
    Manifest {
        name: "test".into(),
        description: Some("unit-test data".into()),
        rate_hz: 4.0,
        provenance: Provenance {
            generator: "tests/dataset_errors.rs".into(),
            seed: 7,
            version: "0.0.0".into(),
        },
        joints: torobo_arm_joints(),
        sequences: files
            .iter()
            .map(|(f, l)| SequenceEntry {
                file: (*f).into(),
                label: (*l).into(),
            })
            .collect(),
    }
}

/// A valid two-sequence data set of `steps` steps written to a fresh directory.
fn valid(steps: usize) -> (tempfile::TempDir, Dataset) {
    let dir = tempfile::tempdir().unwrap();
    let seqs = ["A", "B"]
        .iter()
        .enumerate()
        .map(|(k, l)| {
            let values = (0..steps * 12)
                .map(|i| 0.01 * ((i + k) % 17) as f64)
                .collect();
            Sequence::new(*l, format!("{l}.csv"), 12, values).unwrap()
        })
        .collect();
    let ds = Dataset::new(manifest(&[("A.csv", "A"), ("B.csv", "B")]), seqs).unwrap();
    write_dataset(dir.path(), &ds).unwrap();
    (dir, ds)
}

fn header() -> String {
    learned_names().join(",")
}

fn row(v: f64) -> String {
    vec![v.to_string(); 12].join(",")
}

/// Overwrites `A.csv` in `dir` and returns the load error's message.
fn load_err_with_a(dir: &Path, text: &str) -> (DatasetError, String) {
    fs::write(dir.join("A.csv"), text).unwrap();
    let e = Dataset::load(dir).unwrap_err();
    let msg = e.to_string();
    (e, msg)
}

fn a_path(dir: &Path) -> String {
    dir.join("A.csv").display().to_string()
}

#[test]
fn round_trip_is_exact() {
    let (dir, ds) = valid(5);
    let back = Dataset::load(dir.path()).unwrap();
    assert_eq!(back.manifest, ds.manifest);
    assert_eq!(back.sequences, ds.sequences);
    assert_eq!(back.dir(), Some(dir.path()));
    assert_eq!(back.steps(), 5);
    assert_eq!(back.labels(), vec!["A", "B"]);
    assert_eq!(back.joint_names(), learned_names());
    assert_eq!(back.rate_hz(), 4.0);
    let (lo, hi) = back.joint_limits()[7];
    assert!((lo - (-40f64).to_radians()).abs() < 1e-15 && (hi - 100f64.to_radians()).abs() < 1e-15);
}

#[test]
fn columns_in_any_order_are_mapped_to_manifest_order() {
    let (dir, _) = valid(3);
    let all = learned_names();
    let mut names: Vec<&str> = all.iter().map(String::as_str).collect();
    names.reverse();
    let vals: Vec<String> = (0..12).map(|i| format!("{}", 0.1 * i as f64)).collect();
    let text = format!(
        "{}\n{}\n{}\n{}\n",
        names.join(","),
        vals.join(","),
        vals.join(","),
        vals.join(",")
    );
    fs::write(dir.path().join("A.csv"), text).unwrap();
    let ds = Dataset::load(dir.path()).unwrap();
    let a = ds.sequence("A").unwrap();
    // file column 0 is right_arm/joint_6 (manifest index 11) holding 0.0
    assert_eq!(a.row(0)[11], 0.0);
    assert!((a.row(0)[0] - 1.1).abs() < 1e-12);
}

#[test]
fn missing_joint_column() {
    let (dir, _) = valid(2);
    let all = learned_names();
    let names = &all[..11];
    let text = format!("{}\n{}\n", names.join(","), ["0"; 11].join(","));
    let (e, msg) = load_err_with_a(dir.path(), &text);
    assert!(matches!(e, DatasetError::MissingColumns { .. }), "{msg}");
    assert_eq!(
        msg,
        format!(
            "{}: line 1: missing joint column(s): right_arm/joint_6",
            a_path(dir.path())
        )
    );
}

#[test]
fn unknown_joint_column() {
    let (dir, _) = valid(2);
    let text = format!("{},torso_head/joint_1\n{},0\n", header(), row(0.0));
    let (_, msg) = load_err_with_a(dir.path(), &text);
    assert_eq!(
        msg,
        format!(
            "{}: line 1, column 13: unknown joint column 'torso_head/joint_1' (not in the manifest's joints)",
            a_path(dir.path())
        )
    );
}

#[test]
fn duplicate_joint_column() {
    let (dir, _) = valid(2);
    let all = learned_names();
    let mut names: Vec<&str> = all.iter().map(String::as_str).collect();
    names[3] = "left_arm/joint_1";
    let text = format!("{}\n{}\n", names.join(","), row(0.0));
    let (_, msg) = load_err_with_a(dir.path(), &text);
    assert!(
        msg.ends_with("line 1, column 4: joint column 'left_arm/joint_1' appears twice"),
        "{msg}"
    );
}

#[test]
fn wrong_column_count_in_a_middle_row() {
    let (dir, _) = valid(2);
    let short = ["0.1"; 11].join(",");
    let text = format!("{}\n{}\n{short}\n{}\n", header(), row(0.0), row(0.0));
    let (e, msg) = load_err_with_a(dir.path(), &text);
    assert!(
        matches!(e, DatasetError::ColumnCount { line: 3, .. }),
        "{msg}"
    );
    assert_eq!(
        msg,
        format!(
            "{}: line 3: 11 field(s), expected 12 (one per header column)",
            a_path(dir.path())
        )
    );
}

#[test]
fn not_a_number() {
    let (dir, _) = valid(2);
    let mut f: Vec<String> = vec!["0.5".into(); 12];
    f[4] = "0.3x".into();
    let text = format!("{}\n{}\n{}\n", header(), f.join(","), row(0.0));
    let (_, msg) = load_err_with_a(dir.path(), &text);
    assert_eq!(
        msg,
        format!(
            "{}: line 2, column 5 (left_arm/joint_5): '0.3x' is not a number",
            a_path(dir.path())
        )
    );
}

#[test]
fn nan_and_infinity_are_rejected() {
    for bad in ["NaN", "inf", "-infinity"] {
        let (dir, _) = valid(2);
        let mut f: Vec<String> = vec!["0.5".into(); 12];
        f[9] = bad.into();
        let text = format!(
            "{}\n{}\n{}\n{}\n",
            header(),
            row(0.0),
            f.join(","),
            row(0.0)
        );
        let (e, msg) = load_err_with_a(dir.path(), &text);
        assert!(
            matches!(
                e,
                DatasetError::NonFinite {
                    line: 3,
                    column: 10,
                    ..
                }
            ),
            "{msg}"
        );
        assert!(
            msg.ends_with(&format!(
                "line 3, column 10 (right_arm/joint_4): '{bad}' is not finite"
            )),
            "{msg}"
        );
    }
}

#[test]
fn angle_outside_limits() {
    let (dir, _) = valid(2);
    // left_arm/joint_2 max is 100 deg = 1.745 rad
    let mut f: Vec<String> = vec!["0.5".into(); 12];
    f[1] = "1.8".into();
    let text = format!("{}\n{}\n{}\n", header(), row(0.0), f.join(","));
    let (e, msg) = load_err_with_a(dir.path(), &text);
    assert!(
        matches!(
            e,
            DatasetError::OutOfLimits {
                line: 3,
                column: 2,
                ..
            }
        ),
        "{msg}"
    );
    assert!(
        msg.contains(
            "line 3, column 2 (left_arm/joint_2): 1.8 rad (103.13 deg) is outside the joint limits"
        ),
        "{msg}"
    );
    assert!(msg.contains("([-40.0, 100.0] deg)"), "{msg}");
}

#[test]
fn unequal_sequence_lengths() {
    let (dir, _) = valid(3);
    let text = format!("{}\n{}\n{}\n", header(), row(0.0), row(0.0));
    fs::write(dir.path().join("B.csv"), text).unwrap();
    let e = Dataset::load(dir.path()).unwrap_err();
    let msg = e.to_string();
    assert_eq!(
        msg,
        format!(
            "{}: 2 steps, but {} has 3 (all sequences must have the same length)",
            dir.path().join("B.csv").display(),
            dir.path().join("A.csv").display()
        )
    );
}

#[test]
fn empty_file_and_header_only() {
    let (dir, _) = valid(2);
    let (e, msg) = load_err_with_a(dir.path(), "");
    assert!(matches!(e, DatasetError::EmptyFile { .. }));
    assert_eq!(
        msg,
        format!(
            "{}: empty file (expected a header row of joint names)",
            a_path(dir.path())
        )
    );
    let (e, _) = load_err_with_a(dir.path(), "  \n\n");
    assert!(matches!(e, DatasetError::EmptyFile { .. }));
    let (e, msg) = load_err_with_a(dir.path(), &format!("{}\n", header()));
    assert!(matches!(e, DatasetError::NoRows { .. }));
    assert_eq!(
        msg,
        format!("{}: header only, no data rows", a_path(dir.path()))
    );
}

#[test]
fn trailing_garbage_line() {
    let (dir, _) = valid(2);
    let text = format!(
        "{}\n{}\n{}\nend of recording\n",
        header(),
        row(0.1),
        row(0.1)
    );
    let (e, msg) = load_err_with_a(dir.path(), &text);
    assert!(
        matches!(e, DatasetError::TrailingGarbage { line: 4, .. }),
        "{msg}"
    );
    assert_eq!(
        msg,
        format!(
            "{}: line 4: trailing garbage after the last data row: 'end of recording' (1 field(s), expected 12)",
            a_path(dir.path())
        )
    );
    let junk = ["x"; 12].join(",");
    let (e, msg) = load_err_with_a(dir.path(), &format!("{}\n{}\n{junk}\n", header(), row(0.1)));
    assert!(
        matches!(e, DatasetError::TrailingGarbage { line: 3, .. }),
        "{msg}"
    );
    assert!(msg.ends_with("(no field is a number)"), "{msg}");
}

#[test]
fn trailing_blank_lines_and_crlf_are_accepted() {
    let (dir, _) = valid(3);
    let text = format!(
        "{}\r\n{}\r\n{}\r\n{}\r\n\r\n\n",
        header(),
        row(0.2),
        row(0.2),
        row(0.2)
    );
    fs::write(dir.path().join("A.csv"), text).unwrap();
    let ds = Dataset::load(dir.path()).unwrap();
    assert_eq!(ds.sequence("A").unwrap().row(1), &[0.2; 12]);
}

#[test]
fn manifest_referencing_a_missing_file() {
    let (dir, _) = valid(2);
    fs::remove_file(dir.path().join("B.csv")).unwrap();
    let e = Dataset::load(dir.path()).unwrap_err();
    assert!(matches!(e, DatasetError::MissingFile { .. }));
    let mpath: PathBuf = dir.path().join("manifest.toml");
    assert_eq!(
        e.to_string(),
        format!(
            "{}: lists sequence file 'B.csv', which does not exist ({})",
            mpath.display(),
            dir.path().join("B.csv").display()
        )
    );
}

#[test]
fn missing_manifest() {
    let dir = tempfile::tempdir().unwrap();
    let e = Dataset::load(dir.path()).unwrap_err();
    assert!(matches!(e, DatasetError::Io { .. }));
    assert!(e
        .to_string()
        .starts_with(&format!("{}: ", dir.path().join("manifest.toml").display())));
}

#[test]
fn malformed_manifest_syntax_names_line() {
    let (dir, _) = valid(2);
    let mpath = dir.path().join("manifest.toml");
    let text = fs::read_to_string(&mpath)
        .unwrap()
        .replace("rate_hz = 4.0", "rate_hz = = 4.0");
    fs::write(&mpath, text).unwrap();
    let e = Dataset::load(dir.path()).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, DatasetError::ManifestParse { .. }));
    assert!(
        msg.starts_with(&format!("{}: malformed manifest: ", mpath.display())),
        "{msg}"
    );
    assert!(msg.contains("line 4"), "{msg}");
}

#[test]
fn malformed_manifest_fields() {
    let (dir, _) = valid(2);
    let mpath = dir.path().join("manifest.toml");
    let orig = fs::read_to_string(&mpath).unwrap();
    // unknown key
    fs::write(
        &mpath,
        orig.replace("rate_hz = 4.0", "rate_hz = 4.0\nrate = 4"),
    )
    .unwrap();
    let msg = Dataset::load(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains("malformed manifest") && msg.contains("unknown field `rate`"),
        "{msg}"
    );
    // missing key
    fs::write(&mpath, orig.replace("rate_hz = 4.0\n", "")).unwrap();
    let msg = Dataset::load(dir.path()).unwrap_err().to_string();
    assert!(msg.contains("missing field `rate_hz`"), "{msg}");
    // wrong type
    fs::write(&mpath, orig.replace("rate_hz = 4.0", "rate_hz = \"fast\"")).unwrap();
    let msg = Dataset::load(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains("line 4, column 11") && msg.contains("expected f64"),
        "{msg}"
    );
}

#[test]
fn invalid_manifest_content() {
    let (dir, _) = valid(2);
    let mpath = dir.path().join("manifest.toml");
    let orig = fs::read_to_string(&mpath).unwrap();
    let cases = [
        (
            orig.replace("rate_hz = 4.0", "rate_hz = -4.0"),
            "`rate_hz` = -4: must be finite and > 0",
        ),
        (
            orig.replace("file = \"B.csv\"", "file = \"../B.csv\""),
            "`sequences[1].file` = \"../B.csv\": must be a relative path",
        ),
        (
            orig.replace("file = \"B.csv\"", "file = \"A.csv\""),
            "`sequences[1].file` = \"A.csv\": must not be listed twice",
        ),
        (
            orig.replace("label = \"B\"", "label = \"\""),
            "`sequences[1].label` = \"\" (file \"B.csv\"): must not be empty",
        ),
        (
            orig.replace("right_arm/joint_6", "left_arm/joint_6"),
            "`joints[11].name` = \"left_arm/joint_6\": must not be listed twice",
        ),
    ];
    for (text, want) in cases {
        fs::write(&mpath, &text).unwrap();
        let e = Dataset::load(dir.path()).unwrap_err();
        assert!(matches!(e, DatasetError::ManifestValue { .. }), "{e}");
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!("{}: invalid manifest: ", mpath.display())),
            "{msg}"
        );
        assert!(msg.contains(want), "{msg} lacks {want}");
    }
}

#[test]
fn writing_rejects_bad_in_memory_data_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut values = vec![0.0; 24];
    values[13] = 5.0; // left_arm/joint_2 at step 1: above 100 deg
    let seq = Sequence::new("A", "A.csv", 12, values).unwrap();
    let e = Dataset::new(manifest(&[("A.csv", "A")]), vec![seq.clone()]).unwrap_err();
    assert!(
        matches!(
            e,
            DatasetError::OutOfLimits {
                line: 3,
                column: 2,
                ..
            }
        ),
        "{e}"
    );
    assert!(Sequence::new("A", "A.csv", 12, vec![0.0; 13]).is_err());
    assert!(!out.exists());
}

#[test]
fn duplicate_labels_are_rejected_naming_both_files() {
    // Issue 13, item 1: two sequences labelled `A` used to train on the first file twice.
    let (dir, _) = valid(3);
    let mpath = dir.path().join("manifest.toml");
    let orig = fs::read_to_string(&mpath).unwrap();
    fs::write(&mpath, orig.replace("label = \"B\"", "label = \"A\"")).unwrap();
    let e = Dataset::load(dir.path()).unwrap_err();
    assert!(matches!(e, DatasetError::ManifestValue { .. }), "{e}");
    let msg = e.to_string();
    assert!(msg.starts_with(&mpath.display().to_string()), "{msg}");
    assert!(
        msg.contains(
            "`sequences[1].label` = \"A\" (file \"B.csv\"; \"A.csv\" has it too): must be unique"
        ),
        "{msg}"
    );
    // The in-memory check refuses it too (nothing is written).
    let seqs = ["A", "A"]
        .iter()
        .zip(["A.csv", "B.csv"])
        .map(|(l, f)| Sequence::new(*l, f, 12, vec![0.1; 36]).unwrap())
        .collect();
    let e = Dataset::new(manifest(&[("A.csv", "A"), ("B.csv", "A")]), seqs).unwrap_err();
    assert!(
        e.to_string()
            .contains("`sequences[1].label` = \"A\" (file \"B.csv\"; \"A.csv\" has it too)"),
        "{e}"
    );
}

#[test]
fn an_unclosed_quote_names_its_line_not_the_rest_of_the_file() {
    // Issue 13, item 15: used to be "trailing garbage" quoting the rest of the file.
    let (dir, _) = valid(3);
    let mut bad = vec!["0.1".to_string(); 12];
    bad[3] = "\"0.1".into();
    let text = format!(
        "{}\n{}\n{}\n{}\n",
        header(),
        row(0.1),
        bad.join(","),
        row(0.1)
    );
    let (e, msg) = load_err_with_a(dir.path(), &text);
    assert!(matches!(e, DatasetError::Csv { line: 3, .. }), "{msg}");
    assert!(
        msg.starts_with(&format!("{}: line 3: unclosed quote", a_path(dir.path()))),
        "{msg}"
    );
    assert!(
        !msg.contains("trailing garbage") && msg.len() < 300,
        "{msg}"
    );
}

#[test]
fn sequences_shorter_than_the_minimum_are_refused_at_load_time() {
    // Issue 13, item 17: sequences of 1 or 2 steps trained but failed later in simulate.
    for steps in [1, 2] {
        let (dir, _) = valid(steps);
        let e = Dataset::load(dir.path()).unwrap_err();
        assert!(matches!(e, DatasetError::TooShort { .. }), "{e}");
        assert_eq!(
            e.to_string(),
            format!(
                "{}: {steps} step(s); a sequence needs at least {} steps",
                a_path(dir.path()),
                experiment::data::dataset::MIN_STEPS
            )
        );
    }
    let (dir, _) = valid(experiment::data::dataset::MIN_STEPS);
    Dataset::load(dir.path()).unwrap();
}
