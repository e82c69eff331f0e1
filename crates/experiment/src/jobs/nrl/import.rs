//! `cargo xtask import-nrl`: an NRL properties file, its data set and its saved model into the
//! project's data set (radians, `manifest.toml`) and `model.bin` (docs/nrl.md).

use std::fmt;
use std::path::PathBuf;

use mtrnn_cells::model_file::save_model;
use mtrnn_cells::nrl_io::{
    self, network_config, primitive_file, read_model_dir, read_primitive_csv, NrlError, NrlProps,
};

use super::{default_labels, joint_names, DATASET_DIR, MODEL_FILE};
use crate::data::dataset::{
    write_dataset, Dataset, Manifest, Provenance, Sequence, SequenceEntry, MANIFEST_FILE,
};
use crate::error::{Error, Result};

/// The generator named in an imported data set's manifest.
pub const GENERATOR: &str = "experiment::jobs::nrl::import";

/// What to import.
#[derive(Clone, Debug)]
pub struct ImportNrl {
    /// The NRL properties file (`*.d`).
    pub props: PathBuf,
    /// The data-set directory (default: the properties' `datapath`, verbatim as NRL uses it).
    pub data: Option<PathBuf>,
    /// The model directory (default: the properties' `modelpath`).
    pub model: Option<PathBuf>,
    /// Import the data set only (no model directory).
    pub data_only: bool,
    /// The sample of each primitive to import when `nsamples` has more than one (the project's
    /// data set holds one sequence per primitive).
    pub sample: Option<usize>,
    /// The primitives' labels (default `A`, `B`, ...).
    pub labels: Option<Vec<String>>,
    /// The rows' rate, Hz (NRL has none; the paper's network rate is 4).
    pub rate_hz: f64,
    /// The output directory: `dataset/` and `model.bin`.
    pub out: PathBuf,
    /// Overwrite an existing import in `out`.
    pub force: bool,
}

impl ImportNrl {
    /// An import of `props` into `out` with the defaults.
    pub fn new(props: impl Into<PathBuf>, out: impl Into<PathBuf>) -> Self {
        Self {
            props: props.into(),
            data: None,
            model: None,
            data_only: false,
            sample: None,
            labels: None,
            rate_hz: crate::paper::NETWORK_HZ,
            out: out.into(),
            force: false,
        }
    }
}

/// What an import wrote.
#[derive(Clone, Debug)]
pub struct ImportReport {
    /// The data-set directory written.
    pub dataset: PathBuf,
    /// The model file written, if a model was imported.
    pub model: Option<PathBuf>,
    /// Primitives, steps, joints.
    pub shape: (usize, usize, usize),
    /// Extra CSV columns ignored (as NRL ignores them), at most per file.
    pub extra_columns: usize,
    /// Keys of the properties file NRL does not know (ignored), with their lines.
    pub unknown_keys: Vec<(usize, String)>,
}

impl fmt::Display for ImportReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (p, t, j) = self.shape;
        writeln!(
            f,
            "{p} primitives x {t} steps x {j} joints -> {}",
            self.dataset.display()
        )?;
        if let Some(m) = &self.model {
            writeln!(f, "model (free-running, nrl) -> {}", m.display())?;
        }
        if self.extra_columns > 0 {
            writeln!(
                f,
                "note: up to {} extra CSV column(s) ignored (NRL reads only the active joints' columns)",
                self.extra_columns
            )?;
        }
        for (line, key) in &self.unknown_keys {
            writeln!(
                f,
                "note: properties line {line}: unknown key '{key}' ignored (as NRL does)"
            )?;
        }
        Ok(())
    }
}

/// Runs the import; nothing is written unless every file read and checked.
pub fn import_nrl(cfg: &ImportNrl) -> Result<ImportReport> {
    let props = NrlProps::load(&cfg.props)?;
    let prims = props.nsamples.len();
    let labels = match &cfg.labels {
        Some(l) if l.len() != prims => {
            return Err(Error::value(
                "import-nrl --labels",
                format!("{} labels for {prims} primitives (`nsamples`)", l.len()),
            ))
        }
        Some(l) => l.clone(),
        None => default_labels(prims),
    };
    let table = props.robot.limits_deg();
    let active = props.active_indices();
    let all_names = joint_names(props.robot);
    let names: Vec<String> = active.iter().map(|&j| all_names[j].clone()).collect();
    let limits: Vec<(f64, f64)> = active.iter().map(|&j| table[j]).collect();
    let code = nrl_io::softmax_code(&cfg.props, &props, &names)?;

    let data_dir = cfg
        .data
        .clone()
        .unwrap_or_else(|| PathBuf::from(&props.datapath));
    let mut sequences = Vec::with_capacity(prims);
    let mut extra = 0;
    let mut steps: Option<(usize, PathBuf)> = None;
    for (p, (&n, label)) in props.nsamples.iter().zip(&labels).enumerate() {
        let s = match cfg.sample {
            Some(s) if s < n => s,
            Some(s) => {
                return Err(Error::value(
                    "import-nrl --sample",
                    format!("{s}: primitive {p} has {n} sample(s) (`nsamples`)"),
                ))
            }
            None if n == 1 => 0,
            None => {
                return Err(NrlError::Unsupported {
                    path: cfg.props.clone(),
                    key: "nsamples".into(),
                    value: props
                        .nsamples
                        .iter()
                        .map(|n| n.to_string())
                        .collect::<Vec<_>>()
                        .join(","),
                    why: format!(
                        "primitive {p} has {n} samples; the project's data set holds one per \
                         primitive: choose one with --sample S"
                    ),
                }
                .into())
            }
        };
        let path = data_dir.join(primitive_file(p, s));
        let (deg, x) = read_primitive_csv(&path, &limits)?;
        extra = extra.max(x);
        let t = deg.len() / limits.len();
        match &steps {
            Some((t0, first)) if *t0 != t => {
                return Err(NrlError::Mismatch {
                    path,
                    why: format!(
                        "{t} rows, but {} has {t0} (NRL needs equal lengths)",
                        first.display()
                    ),
                }
                .into())
            }
            Some(_) => {}
            None => steps = Some((t, path.clone())),
        }
        let rad = deg.iter().map(|d| d.to_radians()).collect();
        sequences.push(Sequence::new(
            label.clone(),
            format!("{label}.csv"),
            limits.len(),
            rad,
        )?);
    }
    let steps = steps.map_or(0, |s| s.0);
    let name = cfg
        .out
        .file_name()
        .map_or_else(|| "nrl".into(), |n| n.to_string_lossy().into_owned());
    let manifest = Manifest {
        name,
        description: Some(format!(
            "imported from NRL properties {} (robot {}, data {})",
            cfg.props.display(),
            props.robot.name(),
            data_dir.display()
        )),
        rate_hz: cfg.rate_hz,
        provenance: Provenance {
            generator: GENERATOR.into(),
            seed: 0,
            version: env!("CARGO_PKG_VERSION").into(),
        },
        joints: code.joints().to_vec(),
        sequences: sequences
            .iter()
            .map(|s| SequenceEntry {
                file: s.file.clone(),
                label: s.label.clone(),
            })
            .collect(),
    };
    let ds = Dataset::new(manifest, sequences)?;
    let model = if cfg.data_only {
        None
    } else {
        let dir = cfg
            .model
            .clone()
            .unwrap_or_else(|| PathBuf::from(&props.modelpath));
        Some(read_model_dir::<f32>(
            &dir,
            network_config(&props),
            code,
            prims,
            steps,
        )?)
    };
    let ds_dir = cfg.out.join(DATASET_DIR);
    let model_path = cfg.out.join(MODEL_FILE);
    if !cfg.force {
        for p in [ds_dir.join(MANIFEST_FILE), model_path.clone()] {
            if p.exists() {
                return Err(Error::value(
                    "import-nrl --out",
                    format!("{} exists (pass --force to overwrite)", p.display()),
                ));
            }
        }
    }
    write_dataset(&ds_dir, &ds)?;
    let written = match model {
        Some((net, a)) => {
            save_model(&model_path, &net, &a, &labels)?;
            Some(model_path)
        }
        None => None,
    };
    Ok(ImportReport {
        dataset: ds_dir,
        model: written,
        shape: (prims, steps, ds.n_joints()),
        extra_columns: extra,
        unknown_keys: props.unknown,
    })
}
