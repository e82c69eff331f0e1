//! `model.bin`: a trained network, its adaptive variables and the label of each training
//! sequence in one versioned, checksummed, atomically written file; and generic trainer
//! checkpoints in the same container. Byte layout and versioning: docs/model-files.md.

use super::names::{avar_tensors, locate, param_tensors};
use crate::config::{ALayout, ConfigError, Layout, NetworkConfig};
use crate::network::{AVars, Network};
use pvrnn_core::fileio::{self, FileError};
use pvrnn_core::softmax::CodeError;
use pvrnn_core::SoftmaxCode;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Magic bytes of a model file.
pub const MODEL_MAGIC: &[u8; 8] = b"PVRNNMDL";
/// Magic bytes of a trainer checkpoint.
pub const CHECKPOINT_MAGIC: &[u8; 8] = b"PVRNNCKP";
/// Container and payload version of model files and checkpoints; bumped on any change of
/// the payload's fields (docs/model-files.md, "Versioning"). Version 2 added the model
/// variant (`prior`, `gradient`) to the network configuration.
pub const FORMAT_VERSION: u32 = 2;
/// The oldest version [`load_model`] still reads (version 1: same-path, exact models).
pub const OLDEST_MODEL_VERSION: u32 = 1;
/// Scalar type of the stored parameters.
pub const SCALAR: &str = "f32";
/// Cap on the bytes the decoder may claim for strings and byte buffers (1 GiB), so a crafted
/// length cannot request an unbounded allocation.
const DECODE_LIMIT: usize = 1 << 30;
/// Cap on output units per joint and in total accepted from a file.
const MAX_UNITS: f64 = 1e7;

/// Errors of model files, checkpoints and safetensors exports; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    /// Reading, writing, or the header (truncated, foreign, version, checksum).
    #[error(transparent)]
    File(#[from] FileError),
    /// The value could not be encoded.
    #[error("{path}: cannot encode the {kind}: {source}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// What was being read or written (model, checkpoint).
        kind: &'static str,
        /// The cause.
        source: bincode::error::EncodeError,
    },
    /// The payload passed its checksum but is not a valid encoding.
    #[error("{path}: cannot decode the {kind} payload: {source}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// What was being read or written (model, checkpoint).
        kind: &'static str,
        /// The cause.
        source: bincode::error::DecodeError,
    },
    /// The payload decoded but bytes remain after it.
    #[error("{path}: {extra} bytes left over after decoding the {kind} payload")]
    LeftOver {
        /// The file.
        path: PathBuf,
        /// What was being read or written (model, checkpoint).
        kind: &'static str,
        /// Bytes left over.
        extra: usize,
    },
    /// Parameters stored in another scalar type.
    #[error("{path}: scalar type '{found}', this build reads '{SCALAR}'")]
    Scalar {
        /// The file.
        path: PathBuf,
        /// What the file holds.
        found: String,
    },
    /// The network configuration is invalid.
    #[error("{path}: network config: {source}")]
    Config {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: ConfigError,
    },
    /// The softmax code is invalid.
    #[error("{path}: {source}")]
    Code {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: CodeError,
    },
    /// The softmax code's stored layout disagrees with its joints, or is too large.
    #[error("{path}: softmax code: {why}")]
    CodeLayout {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// A vector's length disagrees with the configuration.
    #[error("{path}: {what} has {found} values, the configuration needs {expected}")]
    Length {
        /// The file.
        path: PathBuf,
        /// The quantity.
        what: String,
        /// What the file holds.
        found: usize,
        /// What is required.
        expected: usize,
    },
    /// The a-variable dimensions overflow.
    #[error("{path}: a-variables of {seqs} sequences x {steps} steps are too large")]
    Dims {
        /// The file.
        path: PathBuf,
        /// Sequences.
        seqs: u64,
        /// Steps per sequence.
        steps: u64,
    },
    /// Not one label per sequence.
    #[error("{path}: {found} labels for {expected} sequences")]
    Labels {
        /// The file.
        path: PathBuf,
        /// What the file holds.
        found: usize,
        /// What is required.
        expected: usize,
    },
    /// A parameter or a-variable is NaN or infinite.
    #[error("{path}: {what} = {value} is not finite")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// The quantity.
        what: String,
        /// The value.
        value: f32,
    },
    /// The safetensors container is malformed.
    #[error("{path}: safetensors: {source}")]
    Safetensors {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: safetensors::SafeTensorError,
    },
    /// A tensor the network needs is absent.
    #[error("{path}: tensor '{tensor}' is missing")]
    MissingTensor {
        /// The file.
        path: PathBuf,
        /// The tensor name.
        tensor: String,
    },
    /// A tensor has the wrong shape.
    #[error("{path}: tensor '{tensor}' has shape {found:?}, expected {expected:?}")]
    Shape {
        /// The file.
        path: PathBuf,
        /// The tensor name.
        tensor: String,
        /// What the file holds.
        found: Vec<usize>,
        /// What is required.
        expected: Vec<usize>,
    },
    /// A tensor has the wrong element type.
    #[error("{path}: tensor '{tensor}' has dtype {found}, expected {expected}")]
    Dtype {
        /// The file.
        path: PathBuf,
        /// The tensor name.
        tensor: String,
        /// What the file holds.
        found: String,
        /// What is required.
        expected: &'static str,
    },
    /// A tensor that is not part of the network.
    #[error("{path}: unexpected tensor '{tensor}' (not part of this network's export)")]
    UnexpectedTensor {
        /// The file.
        path: PathBuf,
        /// The tensor name.
        tensor: String,
    },
    /// A tensor given to the evaluation dump is inconsistent.
    #[error("{path}: tensor '{tensor}': {why}")]
    Tensor {
        /// The file.
        path: PathBuf,
        /// The tensor name.
        tensor: String,
        /// What is wrong.
        why: String,
    },
    /// A metadata entry is missing, malformed, inconsistent or reserved.
    #[error("{path}: metadata '{key}': {why}")]
    Metadata {
        /// The file.
        path: PathBuf,
        /// The metadata key.
        key: String,
        /// What is wrong.
        why: String,
    },
}

/// A loaded model: network, adaptive variables and the primitive label of each training
/// sequence, in the a-variables' sequence order.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// The trained network.
    pub net: Network<f32>,
    /// The trained adaptive variables.
    pub a: AVars<f32>,
    /// Label of sequence `b` is `labels[b]`.
    pub labels: Vec<String>,
}

/// The bincode payload of `model.bin`, field by field in file order. Serialisable, so a
/// trainer checkpoint can embed it; [`ModelRecord::into_model`] checks it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelRecord {
    /// Layer configuration.
    pub config: NetworkConfig,
    /// Output code (joints, limits, `dsoft`, `sigma`, group offsets).
    pub code: SoftmaxCode,
    /// Scalar type name of `params` and `a_data`, [`SCALAR`].
    pub scalar: String,
    /// Flat parameters laid out by `Layout::new(&config, code.n_units())`.
    pub params: Vec<f32>,
    /// Sequences `B` of the a-variables.
    pub a_seqs: u64,
    /// Steps `T` of the a-variables.
    pub a_steps: u64,
    /// A-variables laid out by `ALayout::new(&config, a_seqs, a_steps)`.
    pub a_data: Vec<f32>,
    /// One label per sequence.
    pub labels: Vec<String>,
}

/// Checks a deserialised softmax code: valid parameters, bounded size, and offsets that
/// match its joints (rebuilding it with [`SoftmaxCode::new`]).
pub(crate) fn check_code(path: &Path, code: &SoftmaxCode) -> Result<(), ModelFileError> {
    let layout_err = |why: String| ModelFileError::CodeLayout {
        path: path.to_path_buf(),
        why,
    };
    let dsoft = code.dsoft();
    if dsoft.is_finite() && dsoft > 0.0 {
        let mut total = 0.0;
        for j in code.joints() {
            let units = (j.max - j.min) / dsoft;
            if units.is_finite() && units > MAX_UNITS {
                return Err(layout_err(format!(
                    "joint '{}' would need {units:e} units (at most {MAX_UNITS:e})",
                    j.name
                )));
            }
            if units.is_finite() && units > 0.0 {
                total += units;
            }
        }
        if total > MAX_UNITS {
            return Err(layout_err(format!(
                "{total:e} units in total (at most {MAX_UNITS:e})"
            )));
        }
    }
    let rebuilt =
        SoftmaxCode::new(code.joints().to_vec(), dsoft, code.sigma()).map_err(|source| {
            ModelFileError::Code {
                path: path.to_path_buf(),
                source,
            }
        })?;
    if rebuilt.offsets() != code.offsets() {
        return Err(layout_err(format!(
            "stored offsets {:?} disagree with the joints' {:?}",
            code.offsets(),
            rebuilt.offsets()
        )));
    }
    Ok(())
}

impl ModelRecord {
    /// Copies a model into a record.
    pub fn new(net: &Network<f32>, a: &AVars<f32>, labels: &[String]) -> Self {
        Self {
            config: net.config().clone(),
            code: net.code().clone(),
            scalar: SCALAR.into(),
            params: net.params().to_vec(),
            a_seqs: a.layout.seqs as u64,
            a_steps: a.layout.steps as u64,
            a_data: a.data.clone(),
            labels: labels.to_vec(),
        }
    }

    /// Checks every field against the others (`path` is named in the errors) and returns the
    /// parameter and a-variable layouts.
    pub fn check(&self, path: &Path) -> Result<(Layout, ALayout), ModelFileError> {
        let p = || path.to_path_buf();
        if self.scalar != SCALAR {
            return Err(ModelFileError::Scalar {
                path: p(),
                found: self.scalar.clone(),
            });
        }
        self.config
            .validate()
            .map_err(|source| ModelFileError::Config { path: p(), source })?;
        check_code(path, &self.code)?;
        let layout = Layout::new(&self.config, self.code.n_units());
        if self.params.len() != layout.len {
            return Err(ModelFileError::Length {
                path: p(),
                what: "params".into(),
                found: self.params.len(),
                expected: layout.len,
            });
        }
        let dims = || ModelFileError::Dims {
            path: p(),
            seqs: self.a_seqs,
            steps: self.a_steps,
        };
        let seqs = usize::try_from(self.a_seqs).map_err(|_| dims())?;
        let steps = usize::try_from(self.a_steps).map_err(|_| dims())?;
        let a_len = (2 * self.config.z_total())
            .checked_mul(seqs)
            .and_then(|n| n.checked_mul(steps))
            .ok_or_else(dims)?;
        if self.a_data.len() != a_len {
            return Err(ModelFileError::Length {
                path: p(),
                what: format!("a-variables ({seqs} sequences x {steps} steps)"),
                found: self.a_data.len(),
                expected: a_len,
            });
        }
        if self.labels.len() != seqs {
            return Err(ModelFileError::Labels {
                path: p(),
                found: self.labels.len(),
                expected: seqs,
            });
        }
        let a_layout = ALayout::new(&self.config, seqs, steps);
        if let Some(i) = self.params.iter().position(|v| !v.is_finite()) {
            let specs = param_tensors(&self.config, &layout);
            return Err(ModelFileError::NonFinite {
                path: p(),
                what: locate(&specs, i).unwrap_or_else(|| format!("params[{i}]")),
                value: self.params[i],
            });
        }
        if let Some(i) = self.a_data.iter().position(|v| !v.is_finite()) {
            let specs = avar_tensors(&self.config, &a_layout);
            return Err(ModelFileError::NonFinite {
                path: p(),
                what: locate(&specs, i).unwrap_or_else(|| format!("a[{i}]")),
                value: self.a_data[i],
            });
        }
        Ok((layout, a_layout))
    }

    /// Checks the record (see [`ModelRecord::check`]) and builds the model.
    pub fn into_model(self, path: &Path) -> Result<Model, ModelFileError> {
        let (_, a_layout) = self.check(path)?;
        let net = Network::from_parts(self.config, self.code, self.params).map_err(|source| {
            ModelFileError::Config {
                path: path.to_path_buf(),
                source,
            }
        })?;
        Ok(Model {
            net,
            a: AVars {
                layout: a_layout,
                data: self.a_data,
            },
            labels: self.labels,
        })
    }
}

fn bincode_config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<DECODE_LIMIT>()
}

fn encode_file<S: Serialize>(
    path: &Path,
    magic: &[u8; 8],
    kind: &'static str,
    value: &S,
) -> Result<(), ModelFileError> {
    let payload = bincode::serde::encode_to_vec(value, bincode_config()).map_err(|source| {
        ModelFileError::Encode {
            path: path.to_path_buf(),
            kind,
            source,
        }
    })?;
    fileio::write_atomic(path, &fileio::with_header(magic, FORMAT_VERSION, &payload))?;
    Ok(())
}

fn decode_file<S: DeserializeOwned>(
    path: &Path,
    magic: &[u8; 8],
    kind: &'static str,
) -> Result<S, ModelFileError> {
    decode_versioned(path, magic, kind, FORMAT_VERSION)
}

fn decode_versioned<S: DeserializeOwned>(
    path: &Path,
    magic: &[u8; 8],
    kind: &'static str,
    version: u32,
) -> Result<S, ModelFileError> {
    let bytes = fileio::read_file(path)?;
    let payload = fileio::check_header(path, &bytes, magic, kind, version)?;
    let (value, used) =
        bincode::serde::decode_from_slice(payload, bincode_config()).map_err(|source| {
            ModelFileError::Decode {
                path: path.to_path_buf(),
                kind,
                source,
            }
        })?;
    if used != payload.len() {
        return Err(ModelFileError::LeftOver {
            path: path.to_path_buf(),
            kind,
            extra: payload.len() - used,
        });
    }
    Ok(value)
}

/// Saves a model to `path` atomically. Refuses (naming `path`) anything [`load_model`] would
/// reject, e.g. non-finite parameters or a label count other than the sequence count.
pub fn save_model(
    path: impl AsRef<Path>,
    net: &Network<f32>,
    a: &AVars<f32>,
    labels: &[String],
) -> Result<(), ModelFileError> {
    let path = path.as_ref();
    let record = ModelRecord::new(net, a, labels);
    let (_, a_layout) = record.check(path)?;
    if a.layout != a_layout {
        return Err(ModelFileError::Length {
            path: path.to_path_buf(),
            what: "a-variable layout offsets".into(),
            found: a.layout.len,
            expected: a_layout.len,
        });
    }
    encode_file(path, MODEL_MAGIC, "PV-RNN model", &record)
}

/// The payload of a version-1 model file: the configuration had no model variant.
#[derive(Deserialize)]
struct ModelRecordV1 {
    config: NetworkConfigV1,
    code: SoftmaxCode,
    scalar: String,
    params: Vec<f32>,
    a_seqs: u64,
    a_steps: u64,
    a_data: Vec<f32>,
    labels: Vec<String>,
}

#[derive(Deserialize)]
struct NetworkConfigV1 {
    layers: Vec<crate::config::LayerConfig>,
}

impl From<ModelRecordV1> for ModelRecord {
    fn from(r: ModelRecordV1) -> Self {
        Self {
            config: NetworkConfig {
                layers: r.config.layers,
                ..NetworkConfig::paper(0.0)
            },
            code: r.code,
            scalar: r.scalar,
            params: r.params,
            a_seqs: r.a_seqs,
            a_steps: r.a_steps,
            a_data: r.a_data,
            labels: r.labels,
        }
    }
}

/// Loads and checks a model written by [`save_model`] (or a version-1 file, read as a
/// same-path, exact model); every inconsistency is an error naming the file.
pub fn load_model(path: impl AsRef<Path>) -> Result<Model, ModelFileError> {
    let path = path.as_ref();
    let record: ModelRecord = match file_version(path)? {
        Some(v) if v == OLDEST_MODEL_VERSION && v != FORMAT_VERSION => {
            decode_versioned::<ModelRecordV1>(path, MODEL_MAGIC, "PV-RNN model", v)?.into()
        }
        _ => decode_file(path, MODEL_MAGIC, "PV-RNN model")?,
    };
    record.into_model(path)
}

/// The version field of a file's header, `None` when the file is too short to have one (the
/// full check then reports it).
fn file_version(path: &Path) -> Result<Option<u32>, ModelFileError> {
    let bytes = fileio::read_file(path)?;
    Ok(bytes
        .get(8..12)
        .map(|b| u32::from_le_bytes(b.try_into().unwrap())))
}

/// Saves any serialisable trainer state to `path` atomically (magic `PVRNNCKP`).
pub fn save_checkpoint<S: Serialize>(
    path: impl AsRef<Path>,
    state: &S,
) -> Result<(), ModelFileError> {
    encode_file(path.as_ref(), CHECKPOINT_MAGIC, "PV-RNN checkpoint", state)
}

/// Loads a checkpoint written by [`save_checkpoint`]; the caller checks the state's contents.
pub fn load_checkpoint<S: DeserializeOwned>(path: impl AsRef<Path>) -> Result<S, ModelFileError> {
    decode_file(path.as_ref(), CHECKPOINT_MAGIC, "PV-RNN checkpoint")
}
