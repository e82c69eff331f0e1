//! `cargo xtask import-nrl` and `export-nrl`: NRL's properties, data set and model directory
//! to and from a data set and `model.bin` (`experiment::jobs::nrl`; docs/nrl.md).

use std::path::PathBuf;

use clap::Args;
use experiment::jobs::nrl::{self, ImportNrl};

use crate::Res;

/// Arguments of `cargo xtask import-nrl`.
#[derive(Args)]
pub struct ImportNrlArgs {
    /// NRL's properties file (`*.d`, network `pvrnn`).
    #[arg(long)]
    props: PathBuf,
    /// The data-set directory with `primitive_P_S.csv` (degrees); default the properties'
    /// `datapath`.
    #[arg(long)]
    data: Option<PathBuf>,
    /// The model directory NRL's `save` wrote; default the properties' `modelpath`.
    #[arg(long, conflicts_with = "data_only")]
    model: Option<PathBuf>,
    /// Import the data set only.
    #[arg(long)]
    data_only: bool,
    /// The sample of each primitive to import when `nsamples` has more than one.
    #[arg(long)]
    sample: Option<usize>,
    /// The primitives' labels, comma-separated (default A, B, C, ...).
    #[arg(long, value_delimiter = ',')]
    labels: Option<Vec<String>>,
    /// The rows' rate, Hz (NRL records none).
    #[arg(long, default_value_t = experiment::paper::NETWORK_HZ)]
    rate: f64,
    /// Output directory: `dataset/` and `model.bin`.
    #[arg(long)]
    out: PathBuf,
    /// Overwrite an earlier import in --out.
    #[arg(long)]
    force: bool,
}

/// Arguments of `cargo xtask export-nrl`.
#[derive(Args)]
pub struct ExportNrlArgs {
    /// The model file (`free-running`).
    #[arg(long)]
    model: PathBuf,
    /// The data set the model was trained on.
    #[arg(long)]
    dataset: PathBuf,
    /// Output directory: `props.d`, `dataset/`, `model/`.
    #[arg(long)]
    out: PathBuf,
    /// Overwrite an earlier export in --out.
    #[arg(long)]
    force: bool,
}

/// Runs `cargo xtask import-nrl`.
pub fn import(a: ImportNrlArgs) -> Res {
    let mut cfg = ImportNrl::new(a.props, a.out);
    cfg.data = a.data;
    cfg.model = a.model;
    cfg.data_only = a.data_only;
    cfg.sample = a.sample;
    cfg.labels = a.labels;
    cfg.rate_hz = a.rate;
    cfg.force = a.force;
    print!("{}", nrl::import_nrl(&cfg)?);
    Ok(())
}

/// Runs `cargo xtask export-nrl`.
pub fn export(a: ExportNrlArgs) -> Res {
    print!(
        "{}",
        nrl::export_nrl(&a.model, &a.dataset, &a.out, a.force)?
    );
    Ok(())
}
