//! The evaluation dump of `cargo xtask eval`: named f32/f64 tensors (noise, loss terms,
//! gradients) and metadata in a safetensors file, through the export's writer.

use super::model_file::ModelFileError;
use super::safetensors::{
    f32_bytes, f32_values, f64_bytes, f64_values, merge_metadata, meta_err, st_err, write_tensors,
};
use pvrnn_core::fileio;
use safetensors::tensor::{Dtype, SafeTensors};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Value of the `format` metadata key of an evaluation dump.
pub const EVAL_FORMAT: &str = "pvrnn-hri/eval";

/// Values of one evaluation tensor.
#[derive(Clone, Debug, PartialEq)]
pub enum TensorData {
    /// Single precision.
    F32(Vec<f32>),
    /// Double precision.
    F64(Vec<f64>),
}

impl TensorData {
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            Self::F32(v) => v.len(),
            Self::F64(v) => v.len(),
        }
    }

    /// True when there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl From<Vec<f32>> for TensorData {
    fn from(v: Vec<f32>) -> Self {
        Self::F32(v)
    }
}

impl From<Vec<f64>> for TensorData {
    fn from(v: Vec<f64>) -> Self {
        Self::F64(v)
    }
}

/// One named, shaped (row-major) tensor of an evaluation dump.
pub type EvalTensor = (String, Vec<usize>, TensorData);

/// Writes named tensors and `metadata` to a safetensors file at `path`, atomically, for
/// `cargo xtask eval` (noise, loss terms, gradients). Each shape's product must equal its
/// tensor's length, names must be unique, and the `format` key is reserved.
pub fn write_eval_dump(
    path: impl AsRef<Path>,
    tensors: &[EvalTensor],
    metadata: &BTreeMap<String, String>,
) -> Result<(), ModelFileError> {
    let path = path.as_ref();
    let tensor_err = |name: &str, why: String| ModelFileError::Tensor {
        path: path.to_path_buf(),
        tensor: name.to_string(),
        why,
    };
    let mut seen = BTreeSet::new();
    let mut out = Vec::with_capacity(tensors.len());
    for (name, shape, data) in tensors {
        if !seen.insert(name.as_str()) {
            return Err(tensor_err(name, "duplicate name".into()));
        }
        let n = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
        if n != Some(data.len()) {
            return Err(tensor_err(
                name,
                format!("shape {shape:?} does not hold {} values", data.len()),
            ));
        }
        let (dtype, bytes) = match data {
            TensorData::F32(v) => (Dtype::F32, f32_bytes(v)),
            TensorData::F64(v) => (Dtype::F64, f64_bytes(v)),
        };
        out.push((name.clone(), dtype, shape.clone(), bytes));
    }
    let mut ours = BTreeMap::new();
    ours.insert("format".to_string(), EVAL_FORMAT.to_string());
    let meta = merge_metadata(path, ours, metadata)?;
    write_tensors(path, out, meta)
}

/// An evaluation dump read back: tensors sorted by name, and the metadata without `format`.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalDump {
    /// Named tensors, sorted by name.
    pub tensors: Vec<EvalTensor>,
    /// The caller's metadata.
    pub metadata: BTreeMap<String, String>,
}

/// Reads a file written by [`write_eval_dump`].
pub fn read_eval_dump(path: impl AsRef<Path>) -> Result<EvalDump, ModelFileError> {
    let path = path.as_ref();
    let bytes = fileio::read_file(path)?;
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(st_err(path))?;
    let mut metadata: BTreeMap<String, String> = header
        .metadata()
        .clone()
        .unwrap_or_default()
        .into_iter()
        .collect();
    match metadata.remove("format") {
        Some(f) if f == EVAL_FORMAT => {}
        Some(f) => {
            return Err(meta_err(
                path,
                "format",
                format!("'{f}', expected '{EVAL_FORMAT}'"),
            ))
        }
        None => return Err(meta_err(path, "format", "missing")),
    }
    let st = SafeTensors::deserialize(&bytes).map_err(st_err(path))?;
    let mut tensors = Vec::with_capacity(st.len());
    for (name, t) in st.tensors() {
        let data = match t.dtype() {
            Dtype::F32 => TensorData::F32(f32_values(t.data())),
            Dtype::F64 => TensorData::F64(f64_values(t.data())),
            other => {
                return Err(ModelFileError::Dtype {
                    path: path.to_path_buf(),
                    tensor: name,
                    found: format!("{other:?}"),
                    expected: "F32 or F64",
                })
            }
        };
        tensors.push((name, t.shape().to_vec(), data));
    }
    tensors.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(EvalDump { tensors, metadata })
}
