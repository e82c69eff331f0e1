//! NRL interop (oist-cnru/NRL 42395a2, network `pvrnn`; docs/nrl.md): its properties file
//! ([`props`]), the model directory its `save` writes ([`model_dir`]) and its data-set CSVs
//! ([`data`]). Every error names the file, and the line and value where there is one.

pub mod data;
pub mod model_dir;
pub mod props;
mod text;

pub use data::{primitive_file, read_primitive_csv, write_primitive_csv};
pub use model_dir::{
    check_units, network_config, nrl_units, read_model_dir, softmax_code, write_model_dir,
    NrlScalar,
};
pub use props::{NrlProps, NrlRobot};

use std::path::PathBuf;

/// Errors of reading or writing NRL's files.
#[derive(Debug, thiserror::Error)]
pub enum NrlError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file NRL writes (or the import needs) is absent.
    #[error("{path}: missing ({why})")]
    MissingFile {
        /// The file.
        path: PathBuf,
        /// What it should hold.
        why: String,
    },
    /// A line of the properties file is malformed or its value is out of range.
    #[error("{path}: line {line}: key '{key}': {why}")]
    Property {
        /// The properties file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The key (trimmed, lower-cased).
        key: String,
        /// What is wrong.
        why: String,
    },
    /// A required key is absent from the properties file.
    #[error("{path}: required key '{key}' is missing")]
    MissingKey {
        /// The properties file.
        path: PathBuf,
        /// The key.
        key: &'static str,
    },
    /// The properties describe something the project cannot represent.
    #[error("{path}: key '{key}' = {value}: not supported: {why} (docs/nrl.md)")]
    Unsupported {
        /// The properties file (or the model/data set being exported).
        path: PathBuf,
        /// The key.
        key: String,
        /// Its value.
        value: String,
        /// Why, and what to do.
        why: String,
    },
    /// A value of a number line is not a number (or not finite).
    #[error("{path}: line {line}, value {column}: '{token}' is not a finite number")]
    Number {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based position of the value in the line.
        column: usize,
        /// The text found.
        token: String,
    },
    /// A line holds the wrong number of values for its matrix or row.
    #[error("{path}: line {line} ({what}): {found} values, expected {expected}")]
    Count {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The matrix or row, e.g. `Wdh (6 x 6, column-major)`.
        what: String,
        /// Values found.
        found: usize,
        /// Values required.
        expected: usize,
    },
    /// A file has the wrong number of lines.
    #[error("{path}: {found} lines, expected {expected} ({what})")]
    Lines {
        /// The file.
        path: PathBuf,
        /// Lines found.
        found: usize,
        /// Lines required.
        expected: usize,
        /// What the lines are.
        what: String,
    },
    /// An angle is outside the robot's joint limits (NRL would train on a NaN target).
    #[error("{path}: line {line}, column {column}: {value} deg is outside the joint limits [{min}, {max}] deg")]
    Limits {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The angle, degrees.
        value: f64,
        /// Lower limit, degrees.
        min: f64,
        /// Upper limit, degrees.
        max: f64,
    },
    /// The model or data disagrees with the configuration (sizes, joints, code).
    #[error("{path}: {why}")]
    Mismatch {
        /// The file or directory.
        path: PathBuf,
        /// What disagrees.
        why: String,
    },
}

impl NrlError {
    fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| {
            if source.kind() == std::io::ErrorKind::NotFound {
                NrlError::MissingFile {
                    path: path.to_path_buf(),
                    why: "no such file".into(),
                }
            } else {
                NrlError::Io {
                    path: path.to_path_buf(),
                    source,
                }
            }
        }
    }
}
