//! NRL's models and data in and out (issue 26 section 3; docs/nrl.md): [`import`] reads an NRL
//! properties file, its data set (`primitive_P_S.csv`, degrees) and the model directory NRL's
//! `save` wrote into a data set and a `model.bin` (`free-running`, `nrl`); [`export`] writes the
//! reverse. The file formats are [`mtrnn_cells::nrl_io`]'s.

pub mod export;
pub mod import;

pub use export::{export_nrl, ExportReport};
pub use import::{import_nrl, ImportNrl, ImportReport};

use mtrnn_cells::nrl_io::NrlRobot;

/// Name of the data-set directory inside an import's or export's output directory.
pub const DATASET_DIR: &str = "dataset";
/// Name of the NRL model directory inside an export's output directory.
pub const MODEL_DIR: &str = "model";
/// Name of the model file inside an import's output directory.
pub const MODEL_FILE: &str = "model.bin";
/// Name of the properties file an export writes.
pub const PROPS_FILE: &str = "props.d";

/// The project's names of an NRL robot's joints, in NRL's index order: the Torobo's are the
/// robot model's (`left_arm/joint_1` .. `torso_head/joint_4`, whose softmax limits are NRL's
/// table); NRL's Cartesian and Generic robots exist only in NRL and get `cartesian/joint_<i>`
/// and `generic/joint_<i>` (1-based).
pub fn joint_names(robot: NrlRobot) -> Vec<String> {
    match robot {
        NrlRobot::Torobo => torobo_model::joints::joint_names(),
        other => (1..=other.full_dof())
            .map(|i| format!("{}/joint_{i}", other.name()))
            .collect(),
    }
}

/// The labels of primitives `0..n`: `A`, `B`, ... `Z`, then `P26`, `P27`, ...
pub fn default_labels(n: usize) -> Vec<String> {
    (0..n)
        .map(|i| match u8::try_from(i) {
            Ok(b) if b < 26 => char::from(b'A' + b).to_string(),
            _ => format!("P{i}"),
        })
        .collect()
}
