//! `cargo xtask export-nrl`: a `model.bin` and its data set as NRL's properties file, data set
//! (`primitive_P_0.csv`, degrees) and model directory (docs/nrl.md).

use std::fmt;
use std::path::{Path, PathBuf};

use mtrnn_cells::model_file::load_model;
use mtrnn_cells::nrl_io::{
    self, primitive_file, write_model_dir, write_primitive_csv, NrlError, NrlProps, NrlRobot,
};
use mtrnn_cells::PriorMode;

use super::{joint_names, DATASET_DIR, MODEL_DIR, PROPS_FILE};
use crate::data::dataset::Dataset;
use crate::error::{Error, Result};

/// What an export wrote.
#[derive(Clone, Debug)]
pub struct ExportReport {
    /// The properties file.
    pub props: PathBuf,
    /// The NRL robot whose joints the model has.
    pub robot: NrlRobot,
    /// Primitives, steps, joints.
    pub shape: (usize, usize, usize),
}

impl fmt::Display for ExportReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (p, t, j) = self.shape;
        let dir = self.props.parent().unwrap_or(Path::new("."));
        writeln!(
            f,
            "robot {}, {p} primitives x {t} steps x {j} joints -> {} ({DATASET_DIR}/, {MODEL_DIR}/)",
            self.robot.name(),
            dir.display()
        )
    }
}

fn unsupported(path: &Path, key: &str, value: String, why: &str) -> Error {
    NrlError::Unsupported {
        path: path.to_path_buf(),
        key: key.into(),
        value,
        why: why.into(),
    }
    .into()
}

fn mismatch(path: &Path, why: String) -> Error {
    NrlError::Mismatch {
        path: path.to_path_buf(),
        why,
    }
    .into()
}

/// The NRL robot and its joint indices of the model's joints `names`, in NRL's index order.
fn robot_of(path: &Path, names: &[String]) -> Result<(NrlRobot, Vec<usize>)> {
    for robot in [NrlRobot::Torobo, NrlRobot::Cartesian, NrlRobot::Generic] {
        let all = joint_names(robot);
        let idx: Option<Vec<usize>> = names
            .iter()
            .map(|n| all.iter().position(|a| a == n))
            .collect();
        if let Some(idx) = idx {
            if idx.windows(2).any(|w| w[0] >= w[1]) {
                return Err(unsupported(
                    path,
                    "joints",
                    names.join(","),
                    "NRL's columns are the active joints in the robot's index order; the \
                     model's joints are in another order",
                ));
            }
            return Ok((robot, idx));
        }
    }
    Err(unsupported(
        path,
        "joints",
        names.join(","),
        "NRL knows only its torobo, cartesian and generic robots (the Torobo's joints are \
         left_arm/joint_1 .. torso_head/joint_4)",
    ))
}

/// Writes `out/props.d`, `out/dataset/primitive_P_0.csv` and `out/model/` from the model file
/// `model` and the data set `dataset` it was trained on. The model must be `free-running`
/// (NRL's `pvrnn`) with whole time constants, on an NRL robot's joints with NRL's limits.
pub fn export_nrl(model: &Path, dataset: &Path, out: &Path, force: bool) -> Result<ExportReport> {
    let m = load_model(model)?;
    let ds = Dataset::load(dataset)?;
    let cfg = m.net.config();
    if cfg.prior != PriorMode::FreeRunning {
        return Err(unsupported(
            model,
            "prior",
            "same-path".into(),
            "NRL's pvrnn computes the prior on a second, free-running chain; a same-path model \
             would compute differently there",
        ));
    }
    for (k, l) in cfg.layers.iter().enumerate() {
        if l.tau.fract() != 0.0 {
            return Err(unsupported(
                model,
                &format!("layers[{k}].tau"),
                l.tau.to_string(),
                "NRL reads time constants as whole numbers",
            ));
        }
    }
    let code = m.net.code();
    let names: Vec<String> = code.joints().iter().map(|j| j.name.clone()).collect();
    let (robot, idx) = robot_of(model, &names)?;
    let mut activejoints = vec![false; robot.full_dof()];
    idx.iter().for_each(|&i| activejoints[i] = true);
    let (seqs, steps) = (m.a.layout.seqs, m.a.layout.steps);
    let mut props = NrlProps {
        datapath: String::new(),
        modelpath: String::new(),
        robot,
        activejoints,
        nsamples: vec![1; seqs],
        d: cfg.layers.iter().map(|l| l.d).collect(),
        z: cfg.layers.iter().map(|l| l.z).collect(),
        t: cfg.layers.iter().map(|l| l.tau).collect(),
        w: cfg.layers.iter().map(|l| l.w).collect(),
        epochs: 0,
        adam: [0.001, 0.9, 0.999],
        flags: [false, false, true],
        dsoft: (code.dsoft().to_degrees() * 1e9).round() / 1e9,
        sigma: code.sigma(),
        unknown: Vec::new(),
    };
    let nrl_code = nrl_io::softmax_code(model, &props, &names)?;
    let same_limits = nrl_code
        .joints()
        .iter()
        .zip(code.joints())
        .all(|(a, b)| (a.min - b.min).abs() < 1e-12 && (a.max - b.max).abs() < 1e-12);
    if nrl_code.offsets() != code.offsets() || !same_limits {
        return Err(mismatch(
            model,
            format!(
                "the model's softmax code (limits, dsoft {} deg) is not NRL's table of the {} \
                 robot: NRL would encode the angles otherwise",
                props.dsoft,
                robot.name()
            ),
        ));
    }
    if ds.joint_names() != names.iter().map(String::as_str).collect::<Vec<_>>() {
        return Err(mismatch(
            dataset,
            format!("joints {:?}, the model's are {names:?}", ds.joint_names()),
        ));
    }
    if ds.steps() != steps {
        return Err(mismatch(
            dataset,
            format!(
                "{} steps, the model's a-variables have {steps} (NRL reads both with one length)",
                ds.steps()
            ),
        ));
    }
    let props_path = out.join(PROPS_FILE);
    if props_path.exists() && !force {
        return Err(Error::value(
            "export-nrl --out",
            format!(
                "{} exists (pass --force to overwrite)",
                props_path.display()
            ),
        ));
    }
    let mut rows = Vec::with_capacity(seqs);
    for label in &m.labels {
        let seq = ds.sequence(label).ok_or_else(|| {
            mismatch(
                dataset,
                format!(
                    "no sequence labelled '{label}' (the model's labels: {:?})",
                    m.labels
                ),
            )
        })?;
        rows.push(
            seq.values()
                .iter()
                .map(|r| r.to_degrees())
                .collect::<Vec<_>>(),
        );
    }
    let data_dir = out.join(DATASET_DIR);
    std::fs::create_dir_all(&data_dir).map_err(Error::io(&data_dir))?;
    // NRL resolves its paths from the working directory: write them absolute.
    let abs = out.canonicalize().map_err(Error::io(out))?;
    props.datapath = abs.join(DATASET_DIR).display().to_string();
    props.modelpath = abs.join(MODEL_DIR).display().to_string();
    for (p, deg) in rows.iter().enumerate() {
        write_primitive_csv(&data_dir.join(primitive_file(p, 0)), deg, names.len())?;
    }
    write_model_dir(&out.join(MODEL_DIR), &m.net, &m.a, 0, 0.0)?;
    let legend: Vec<String> = m
        .labels
        .iter()
        .enumerate()
        .map(|(p, l)| format!("{p}={l}"))
        .collect();
    let text = format!(
        "# written by pvrnn-hri export-nrl from {}; primitives {}\n{}",
        model.display(),
        legend.join(" "),
        props.to_text()
    );
    hri_common::write_atomic(&props_path, text.as_bytes()).map_err(Error::io(&props_path))?;
    Ok(ExportReport {
        props: props_path,
        robot,
        shape: (seqs, steps, names.len()),
    })
}
