//! Issue 13: the command-line cases, run on the built binary in temporary directories. Each
//! asserts the exit code (2 usage, 1 error, never 0 on failure, never a panic's 101), that the
//! message names the file and the problem, and that no existing file changed.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn primitives() -> PathBuf {
    repo().join("datasets/primitives")
}

/// Runs `xtask args` in `cwd`.
fn xtask(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run xtask")
}

/// Asserts a failure with exit code `code` whose stderr holds every one of `needles`.
fn fails(out: &Output, code: i32, needles: &[&str]) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    assert!(!err.contains("panicked"), "a panic: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr lacks '{n}': {err}");
    }
    err
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn copy_primitives(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    fs::create_dir_all(dir).unwrap();
    for f in ["A.csv", "B.csv", "C.csv"] {
        fs::copy(primitives().join(f), dir.join(f)).unwrap();
    }
    let m = fs::read_to_string(primitives().join("manifest.toml")).unwrap();
    fs::write(dir.join("manifest.toml"), edit(m)).unwrap();
    dir.to_path_buf()
}

/// Trains a 3-epoch `mod` model into `runs/train-mod` and returns its model path.
fn tiny_model(tmp: &Path) -> PathBuf {
    let runs = tmp.join("runs");
    let p = primitives();
    ok(&xtask(
        tmp,
        &[
            "train",
            "--profile",
            "mod",
            "--epochs",
            "3",
            "--log-every",
            "1",
            "--dataset",
            p.to_str().unwrap(),
            "--runs",
            runs.to_str().unwrap(),
        ],
    ));
    runs.join("train-mod/model.bin")
}

#[test]
fn usage_errors_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    fails(
        &xtask(tmp.path(), &["train", "--profile", "soft"]),
        2,
        &["soft"],
    );
    fails(
        &xtask(tmp.path(), &["generate", "--steps", "1e8"]),
        2,
        &["1e8"],
    );
    fails(&xtask(tmp.path(), &["no-such-command"]), 2, &[]);
    assert_eq!(fs::read_dir(tmp.path()).unwrap().count(), 0, "wrote files");
}

#[test]
fn model_and_data_set_that_do_not_fit() {
    // Items 2 and 10: other order, other joint count; an error naming both, never a panic.
    let tmp = tempfile::tempdir().unwrap();
    let model = tiny_model(tmp.path());
    let m = model.to_str().unwrap();
    let swapped = copy_primitives(&tmp.path().join("swapped"), |m| {
        m.replacen("left_arm/joint_3", "TMP", 1)
            .replacen("left_arm/joint_5", "left_arm/joint_3", 1)
            .replacen("TMP", "left_arm/joint_5", 1)
    });
    let out = tmp.path().join("eval.safetensors");
    let o = xtask(
        tmp.path(),
        &[
            "eval",
            "--model",
            m,
            "--dataset",
            swapped.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    fails(
        &o,
        1,
        &[
            m,
            swapped.to_str().unwrap(),
            "joint 3 is 'left_arm/joint_3' in the model",
        ],
    );
    assert!(!out.exists());
    // a 6-joint data set
    let six = tmp.path().join("six");
    fs::create_dir_all(&six).unwrap();
    for f in ["A.csv", "B.csv", "C.csv"] {
        let t = fs::read_to_string(primitives().join(f)).unwrap();
        let cut: Vec<String> = t
            .lines()
            .map(|l| l.split(',').take(6).collect::<Vec<_>>().join(","))
            .collect();
        fs::write(six.join(f), cut.join("\n") + "\n").unwrap();
    }
    let mani = fs::read_to_string(primitives().join("manifest.toml")).unwrap();
    let cut = mani
        .find("[[joints]]\nname = \"right_arm/joint_1\"")
        .unwrap();
    let seq = mani.find("[[sequences]]").unwrap();
    fs::write(
        six.join("manifest.toml"),
        format!("{}{}", &mani[..cut], &mani[seq..]),
    )
    .unwrap();
    let o = xtask(
        tmp.path(),
        &[
            "eval",
            "--model",
            m,
            "--dataset",
            six.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    fails(&o, 1, &["the model has 12 joints, the data set 6"]);
    assert!(!out.exists());
    // the simulation study on it
    let o = xtask(
        tmp.path(),
        &[
            "simulate",
            "--runs",
            tmp.path().join("runs").to_str().unwrap(),
            "--dataset",
            six.to_str().unwrap(),
            "--out",
            tmp.path().join("sim").to_str().unwrap(),
            "--seeds",
            "1",
        ],
    );
    assert_ne!(o.status.code(), Some(0));
    assert_ne!(o.status.code(), Some(101));
}

#[test]
fn figures_with_zero_seeds_and_generate_with_zero_steps_are_errors() {
    // Items 10 and 14.
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("fig");
    fails(
        &xtask(
            tmp.path(),
            &["figures", "--seeds", "0", "--out", f.to_str().unwrap()],
        ),
        1,
        &["--seeds 0"],
    );
    assert!(!f.exists());
    let model = tiny_model(tmp.path());
    let out = tmp.path().join("gen.csv");
    fails(
        &xtask(
            tmp.path(),
            &[
                "generate",
                "--model",
                model.to_str().unwrap(),
                "--steps",
                "0",
                "--out",
                out.to_str().unwrap(),
            ],
        ),
        1,
        &["--steps 0"],
    );
    assert!(!out.exists());
}

#[test]
fn duplicate_labels_and_a_changed_resume_are_refused() {
    // Items 1 and 4.
    let tmp = tempfile::tempdir().unwrap();
    let dup = copy_primitives(&tmp.path().join("dup"), |m| {
        m.replace("label = \"B\"", "label = \"A\"")
    });
    let runs = tmp.path().join("runs");
    let o = xtask(
        tmp.path(),
        &[
            "train",
            "--profile",
            "mod",
            "--epochs",
            "3",
            "--dataset",
            dup.to_str().unwrap(),
            "--runs",
            runs.to_str().unwrap(),
        ],
    );
    fails(
        &o,
        1,
        &[
            "manifest.toml: invalid manifest: ",
            "`sequences[1].label` = \"A\" (file \"B.csv\"; \"A.csv\" has it too)",
        ],
    );
    assert!(!runs.exists());
    let model = tiny_model(tmp.path());
    let dir = model.parent().unwrap();
    let before = fs::read(dir.join("manifest.json")).unwrap();
    let p = primitives();
    let o = xtask(
        tmp.path(),
        &[
            "train",
            "--profile",
            "mod",
            "--epochs",
            "3",
            "--seed",
            "9",
            "--resume",
            "--dataset",
            p.to_str().unwrap(),
            "--runs",
            runs.to_str().unwrap(),
        ],
    );
    fails(
        &o,
        1,
        &[
            dir.to_str().unwrap(),
            "cannot resume",
            "config.train.seed: 1 -> 9",
        ],
    );
    assert_eq!(fs::read(dir.join("manifest.json")).unwrap(), before);
}

#[test]
fn make_primitives_writes_figures_only_where_asked() {
    // Item 12.
    let tmp = tempfile::tempdir().unwrap();
    ok(&xtask(tmp.path(), &["make-primitives", "--out", "ds"]));
    assert!(tmp.path().join("ds/manifest.toml").exists());
    assert!(!tmp.path().join("docs").exists(), "created ./docs");
    ok(&xtask(
        tmp.path(),
        &["make-primitives", "--out", "ds2", "--figures", "figs"],
    ));
    assert!(tmp.path().join("figs/primitives.png").exists());
    assert!(tmp.path().join("figs/primitives.svg").exists());
}

/// Runs `xtask args` in `cwd` with a 2 GiB memory limit.
fn xtask_limited(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .current_dir(cwd)
        .env("PVRNN_MEMORY_LIMIT", "2G")
        .output()
        .expect("run xtask")
}

#[test]
fn sizes_that_do_not_fit_in_memory_are_refused_with_the_estimate() {
    // Item 9: these aborted the process (exit 134).
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let p = primitives();
    let runs = t.join("runs");
    let train = |config: &Path, dataset: &Path| {
        xtask_limited(
            t,
            &[
                "train",
                "--profile",
                "mod",
                "--epochs",
                "2",
                "--config",
                config.to_str().unwrap(),
                "--dataset",
                dataset.to_str().unwrap(),
                "--runs",
                runs.to_str().unwrap(),
            ],
        )
    };
    let wide = t.join("wide.toml");
    fs::write(
        &wide,
        "[[network.layers]]\nd = 100000\nz = 4\ntau = 2.0\nw = 0.001\n\n\
         [[network.layers]]\nd = 10\nz = 1\ntau = 10.0\nw = 0.001\n",
    )
    .unwrap();
    fails(
        &train(&wide, &p),
        1,
        &[
            "needs about",
            "above the memory limit of 2.0 GiB",
            "PVRNN_MEMORY_LIMIT",
        ],
    );
    let fine = t.join("fine.toml");
    fs::write(&fine, "dsoft_deg = 1e-4\n").unwrap();
    fails(&train(&fine, &p), 1, &["needs about", "dsoft_deg 0.0001"]);
    let wide_limits = copy_primitives(&t.join("limits"), |m| {
        m.replace("min_rad = -1.1344640137963142", "min_rad = -1e7")
            .replace("max_rad = 4.276056667386108", "max_rad = 1e7")
    });
    let empty = t.join("empty.toml");
    fs::write(&empty, "").unwrap();
    fails(
        &train(&empty, &wide_limits),
        1,
        &["needs about", "softmax units"],
    );
    // three long sequences: 200000 rows each
    let long = t.join("long");
    fs::create_dir_all(&long).unwrap();
    fs::copy(p.join("manifest.toml"), long.join("manifest.toml")).unwrap();
    for f in ["A.csv", "B.csv", "C.csv"] {
        let text = fs::read_to_string(p.join(f)).unwrap();
        let mut lines = text.lines();
        let header = lines.next().unwrap();
        let row = lines.next().unwrap();
        let mut out = String::with_capacity(200_000 * (row.len() + 1) + header.len() + 1);
        out.push_str(header);
        out.push('\n');
        for _ in 0..200_000 {
            out.push_str(row);
            out.push('\n');
        }
        fs::write(long.join(f), out).unwrap();
    }
    fails(&train(&empty, &long), 1, &["needs about", "200000 steps"]);
    assert!(!runs.exists(), "a refused job wrote its run directory");
    // generation of 10^8 steps
    let model = tiny_model(t);
    let out = t.join("gen.csv");
    fails(
        &xtask_limited(
            t,
            &[
                "generate",
                "--model",
                model.to_str().unwrap(),
                "--steps",
                "100000000",
                "--out",
                out.to_str().unwrap(),
            ],
        ),
        1,
        &["generate", "needs about"],
    );
    assert!(!out.exists());
}

#[test]
fn huge_seed_counts_are_refused_with_the_estimate() {
    // Item 9: simulate and figures keep per-seed results in memory.
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let p = primitives();
    let runs = t.join("runs");
    ok(&xtask(
        t,
        &[
            "train",
            "--all",
            "--epochs",
            "3",
            "--dataset",
            p.to_str().unwrap(),
            "--runs",
            runs.to_str().unwrap(),
        ],
    ));
    let r = runs.to_str().unwrap();
    let out = t.join("out");
    let o = out.to_str().unwrap();
    fails(
        &xtask_limited(
            t,
            &[
                "simulate",
                "--runs",
                r,
                "--dataset",
                p.to_str().unwrap(),
                "--out",
                o,
                "--seeds",
                "100000000",
            ],
        ),
        1,
        &[
            "simulation: 3 profiles x 3 pairs x 100000000 seeds",
            "needs about",
        ],
    );
    fails(
        &xtask_limited(
            t,
            &["figures", "--runs", r, "--out", o, "--seeds", "1000000000"],
        ),
        1,
        &[
            "figures: Fig. 5 of 3 primitives x 1000000000 seeds",
            "needs about",
        ],
    );
    assert!(!out.exists());
}

#[test]
fn a_layer_w_replaced_by_the_profile_is_reported() {
    // Item 3: the profile's w replaces the config's, with a note on stderr.
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let cfg = t.join("layers.toml");
    fs::write(
        &cfg,
        "[[network.layers]]\nd = 40\nz = 4\ntau = 2.0\nw = 0.005\n\n\
         [[network.layers]]\nd = 10\nz = 1\ntau = 10.0\nw = 0.001\n",
    )
    .unwrap();
    let p = primitives();
    let runs = t.join("runs");
    let o = xtask(
        t,
        &[
            "train",
            "--profile",
            "mod",
            "--epochs",
            "2",
            "--config",
            cfg.to_str().unwrap(),
            "--dataset",
            p.to_str().unwrap(),
            "--runs",
            runs.to_str().unwrap(),
        ],
    );
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("network.layers[0].w = 0.005 is replaced by the profile's w = 0.001"),
        "{err}"
    );
    let m = fs::read_to_string(runs.join("train-mod/manifest.json")).unwrap();
    assert!(m.contains("\"w\": 0.001") && !m.contains("0.005"), "{m}");
}

// ---- Issue 24: runs, sweeps and configs ----

/// `sweep run --dry-run` of a grid with `extra` appended to a valid tiny grid.
fn dry_run(tmp: &Path, name: &str, extra: &str) -> Output {
    let p = tmp.join(name);
    fs::write(
        &p,
        format!(
            "[base]\ndataset = {:?}\n[base.train.train]\nepochs = 4\n[base.simulate]\n\
             steps = 8\npreroll = 0\nseeds = 1\n{extra}",
            primitives().to_str().unwrap()
        ),
    )
    .unwrap();
    let out = tmp.join("out");
    xtask(
        tmp,
        &[
            "sweep",
            "run",
            "--dry-run",
            "--grid",
            p.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    )
}

#[test]
fn the_grid_check_catches_bad_regression_keys_excludes_and_data_sets() {
    // R12: each passed --dry-run and failed after training, or silently did nothing.
    let tmp = tempfile::tempdir().unwrap();
    ok(&dry_run(
        tmp.path(),
        "ok.toml",
        "[axes]\n\"train.seed\" = [1, 2]\n",
    ));
    for (extra, needles) in [
        (
            "[axes]\n\"simulate.regressor.window\" = [0]\n",
            &["simulate.regressor.window", "must be in 1..=100000"][..],
        ),
        (
            "[base.simulate.regressor]\nposterior_steps = 1000\n",
            &["simulate.regressor.posterior_steps", "must be <= window"],
        ),
        (
            "[axes]\n\"simulate.regressor.intention\" = [5]\n",
            &["simulate.regressor.intention", "must not be set"],
        ),
        (
            "[axes]\n\"train.seed\" = [1, 2]\n[[exclude]]\n\"train.seed\" = 3\n",
            &["exclude[0].train.seed", "not a value of the axis ([1, 2])"],
        ),
        (
            "[axes]\ndataset = [\"/nonexistent/data\"]\n",
            &["dataset", "/nonexistent/data", "no such data-set directory"],
        ),
    ] {
        let err = fails(&dry_run(tmp.path(), "bad.toml", extra), 1, needles);
        assert!(err.contains("bad.toml"), "{err}");
    }
}

#[test]
fn a_protocol_config_out_of_range_is_refused_before_the_run_is_touched() {
    // R6: the observer was trained and a finished run's manifest set to running first.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("protocol");
    fs::create_dir_all(&out).unwrap();
    let manifest = "{\"status\": \"finished\"}\n";
    fs::write(out.join("manifest.json"), manifest).unwrap();
    for (body, key) in [
        ("window = 0", "regressor.window"),
        ("iterations = 0", "regressor.iterations"),
        ("adam.alpha = -1.0", "regressor.adam.alpha"),
        ("w = -1.0", "regressor.w"),
        ("posterior_steps = 1000", "regressor.posterior_steps"),
    ] {
        let cfg = tmp.path().join("p.toml");
        fs::write(&cfg, format!("[regressor]\n{body}\n")).unwrap();
        let r = xtask(
            tmp.path(),
            &[
                "protocol",
                "--runs",
                tmp.path().join("no-runs").to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--config",
                cfg.to_str().unwrap(),
            ],
        );
        fails(&r, 1, &[cfg.to_str().unwrap(), &format!("`{key}` = ")]);
        assert_eq!(
            fs::read_to_string(out.join("manifest.json")).unwrap(),
            manifest
        );
        assert!(!out.join("observer.json").exists());
    }
}

#[test]
fn bench_report_only_without_results_and_an_unknown_baseline_are_errors() {
    // R14: an empty table replaced the summary (exit 0); a never-saved baseline was a label.
    let tmp = tempfile::tempdir().unwrap();
    let target = tmp.path().join("target");
    fs::create_dir_all(&target).unwrap();
    let summary = target.join("bench-summary.md");
    fs::write(&summary, "the last summary\n").unwrap();
    let bench = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_xtask"))
            .arg("bench")
            .args(args)
            .current_dir(repo())
            .env("CARGO_TARGET_DIR", &target)
            .output()
            .unwrap()
    };
    fails(
        &bench(&["--report-only"]),
        1,
        &["--report-only: no criterion results", "left as it was"],
    );
    fails(
        &bench(&["--report-only", "--baseline", "never-saved"]),
        1,
        &["--baseline never-saved", "saved: none"],
    );
    assert_eq!(fs::read_to_string(&summary).unwrap(), "the last summary\n");
}

#[test]
fn the_train_hint_names_the_runs_flag() {
    // Leftover: `train` was told to "choose another --out"; its flag is --runs.
    let tmp = tempfile::tempdir().unwrap();
    tiny_model(tmp.path());
    let runs = tmp.path().join("runs");
    let p = primitives();
    let r = xtask(
        tmp.path(),
        &[
            "train",
            "--profile",
            "mod",
            "--epochs",
            "3",
            "--dataset",
            p.to_str().unwrap(),
            "--runs",
            runs.to_str().unwrap(),
        ],
    );
    let err = fails(&r, 1, &["a run is already there", "--resume", "--runs"]);
    assert!(!err.contains("--out"), "{err}");
}

fn robot_toml(name: &str) -> String {
    repo()
        .join(format!("crates/torobo-model/robots/{name}/{name}.toml"))
        .display()
        .to_string()
}

#[test]
fn robot_flags_refuse_what_does_not_fit_the_robot() {
    // Issue 22 section 5: a data set of another robot, designs that do not exist.
    let tmp = tempfile::tempdir().unwrap();
    let (panda, torobo) = (robot_toml("panda"), robot_toml("torobo"));
    let p = primitives().display().to_string();
    fails(
        &xtask(
            tmp.path(),
            &[
                "train",
                "--profile",
                "mod",
                "--epochs",
                "1",
                "--robot",
                &panda,
                "--dataset",
                &p,
            ],
        ),
        1,
        &["datasets/primitives", "12 joints", "learns 7", "panda.toml"],
    );
    assert!(!tmp.path().join("runs").exists(), "a run was started");
    fails(
        &xtask(
            tmp.path(),
            &["make-primitives", "--robot", &torobo, "--out", "ds"],
        ),
        1,
        &["`torobo`", "panda"],
    );
    ok(&xtask(
        tmp.path(),
        &["make-primitives", "--robot", &panda, "--out", "pds"],
    ));
    let m = fs::read_to_string(tmp.path().join("pds/manifest.toml")).unwrap();
    assert!(m.contains("panda_joint7"), "{m}");
}

/// Issue 24: `PVRNN_KERNELS` forces a kernel path. A value naming no path, or a path this CPU
/// lacks, is an error naming the variable; the portable path trains the same model, byte for
/// byte, as the path the CPU chooses.
#[test]
fn the_kernel_path_is_chosen_by_pvrnn_kernels_and_every_path_trains_the_same_model() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let p = primitives();
    let train = |runs: &Path, kernels: &str| {
        Command::new(env!("CARGO_BIN_EXE_xtask"))
            .args(["train", "--profile", "mod", "--epochs", "3", "--dataset"])
            .arg(&p)
            .arg("--runs")
            .arg(runs)
            .env("PVRNN_KERNELS", kernels)
            .current_dir(t)
            .output()
            .expect("run xtask")
    };
    let err = fails(
        &train(&t.join("bad"), "sse9"),
        1,
        &["PVRNN_KERNELS", "sse9"],
    );
    assert!(err.contains("portable, avx2 or avx512"), "{err}");
    assert!(!t.join("bad").exists(), "nothing written");
    if !pvrnn_core::dispatch::Isa::Avx512.supported() {
        fails(
            &train(&t.join("bad"), "avx512"),
            1,
            &["PVRNN_KERNELS", "cannot run the avx512 kernels"],
        );
    }
    let best = pvrnn_core::dispatch::Isa::detect().name();
    let mut models = Vec::new();
    for kernels in ["portable", best, ""] {
        let runs = t.join(format!("runs-{kernels}"));
        ok(&train(&runs, kernels));
        models.push(fs::read(runs.join("train-mod/model.bin")).unwrap());
    }
    assert!(models.iter().all(|m| m == &models[0]), "portable vs {best}");
}

/// `sweep predictors`: a directory that is no sweep and a `--select` that is no pair fail
/// naming the problem, and no CSV is written.
#[test]
fn sweep_predictors_errors_name_the_problem() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("p.csv");
    let o = out.to_str().unwrap();
    let missing = tmp.path().join("no-sweep");
    fails(
        &xtask(
            tmp.path(),
            &["sweep", "predictors", missing.to_str().unwrap(), "--out", o],
        ),
        1,
        &["no-sweep/sim"],
    );
    fs::create_dir_all(tmp.path().join("empty/sim")).unwrap();
    let empty = tmp.path().join("empty");
    let args = ["sweep", "predictors", empty.to_str().unwrap(), "--out", o];
    fails(&xtask(tmp.path(), &args), 1, &["no finished job"]);
    let mut bad = args.to_vec();
    bad.extend(["--select", "network.gradient"]);
    fails(&xtask(tmp.path(), &bad), 1, &["must be KEY=VALUE"]);
    assert!(!out.exists());
}
