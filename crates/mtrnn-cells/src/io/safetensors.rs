//! Safetensors export and import of a network and its adaptive variables, one tensor per
//! parameter block with row-major shapes (docs/model-files.md has the name table).

pub use super::eval_dump::{
    read_eval_dump, write_eval_dump, EvalDump, EvalTensor, TensorData, EVAL_FORMAT,
};
use super::model_file::{check_code, ModelFileError};
use super::names::row_major_index;
pub use super::names::{avar_tensors, locate, param_tensors, TensorSpec, HEADS};
use crate::config::{ALayout, Layout, NetworkConfig};
use crate::network::{AVars, Network};
use pvrnn_core::fileio;
use pvrnn_core::SoftmaxCode;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// Value of the `format` metadata key of a network export.
pub const EXPORT_FORMAT: &str = "pvrnn-hri/network";
/// Version of the tensor names and metadata keys, in the `format_version` key.
pub const EXPORT_VERSION: u32 = 1;

pub(super) fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

pub(super) fn f64_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

pub(super) fn f32_values(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4-byte chunk")))
        .collect()
}

pub(super) fn f64_values(b: &[u8]) -> Vec<f64> {
    b.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8-byte chunk")))
        .collect()
}

pub(super) fn st_err(path: &Path) -> impl Fn(safetensors::SafeTensorError) -> ModelFileError + '_ {
    move |source| ModelFileError::Safetensors {
        path: path.to_path_buf(),
        source,
    }
}

fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("plain data serialises to JSON")
}

/// The metadata this crate writes for `net` (and `a`): format, version, scalar type, the
/// configuration and the softmax code as JSON, `tau`/`w` per layer, `n_out`, a-variable dims.
pub fn export_metadata(net: &Network<f32>, a: Option<&AVars<f32>>) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("format".into(), EXPORT_FORMAT.into());
    m.insert("format_version".into(), EXPORT_VERSION.to_string());
    m.insert("scalar".into(), "f32".into());
    m.insert("config".into(), json(net.config()));
    m.insert("softmax_code".into(), json(net.code()));
    m.insert("n_out".into(), net.code().n_units().to_string());
    for (k, l) in net.config().layers.iter().enumerate() {
        m.insert(format!("layer{k}.tau"), l.tau.to_string());
        m.insert(format!("layer{k}.w"), l.w.to_string());
    }
    if let Some(a) = a {
        m.insert("a.seqs".into(), a.layout.seqs.to_string());
        m.insert("a.steps".into(), a.layout.steps.to_string());
    }
    m
}

pub(super) fn merge_metadata(
    path: &Path,
    mut ours: BTreeMap<String, String>,
    user: &BTreeMap<String, String>,
) -> Result<HashMap<String, String>, ModelFileError> {
    for (k, v) in user {
        if ours.contains_key(k) {
            return Err(ModelFileError::Metadata {
                path: path.to_path_buf(),
                key: k.clone(),
                why: "reserved key, written by the exporter".into(),
            });
        }
        ours.insert(k.clone(), v.clone());
    }
    Ok(ours.into_iter().collect())
}

pub(super) fn write_tensors(
    path: &Path,
    tensors: Vec<(String, Dtype, Vec<usize>, Vec<u8>)>,
    metadata: HashMap<String, String>,
) -> Result<(), ModelFileError> {
    let mut views = Vec::with_capacity(tensors.len());
    for (name, dtype, shape, bytes) in &tensors {
        let v = TensorView::new(*dtype, shape.clone(), bytes).map_err(st_err(path))?;
        views.push((name.as_str(), v));
    }
    let bytes = safetensors::serialize(views, Some(metadata)).map_err(st_err(path))?;
    fileio::write_atomic(path, &bytes)?;
    Ok(())
}

fn check_avars(path: &Path, config: &NetworkConfig, a: &AVars<f32>) -> Result<(), ModelFileError> {
    let want = ALayout::new(config, a.layout.seqs, a.layout.steps);
    if a.layout != want || a.data.len() != want.len {
        return Err(ModelFileError::Length {
            path: path.to_path_buf(),
            what: "a-variables".into(),
            found: a.data.len(),
            expected: want.len,
        });
    }
    Ok(())
}

/// Writes `net` (and optionally `a`) to a safetensors file at `path`, atomically: one f32
/// tensor per parameter block (names and shapes in docs/model-files.md), plus `metadata`
/// (whose keys must not collide with those of [`export_metadata`]).
pub fn export_safetensors(
    path: impl AsRef<Path>,
    net: &Network<f32>,
    a: Option<&AVars<f32>>,
    metadata: &BTreeMap<String, String>,
) -> Result<(), ModelFileError> {
    let path = path.as_ref();
    net.config()
        .validate()
        .map_err(|source| ModelFileError::Config {
            path: path.to_path_buf(),
            source,
        })?;
    let layout = Layout::new(net.config(), net.code().n_units());
    if net.params().len() != layout.len {
        return Err(ModelFileError::Length {
            path: path.to_path_buf(),
            what: "params".into(),
            found: net.params().len(),
            expected: layout.len,
        });
    }
    let mut tensors = Vec::new();
    for s in param_tensors(net.config(), &layout) {
        let bytes = f32_bytes(&s.gather(net.params()));
        tensors.push((s.name, Dtype::F32, s.shape, bytes));
    }
    if let Some(a) = a {
        check_avars(path, net.config(), a)?;
        for s in avar_tensors(net.config(), &a.layout) {
            let bytes = f32_bytes(&s.gather(&a.data));
            tensors.push((s.name, Dtype::F32, s.shape, bytes));
        }
    }
    let meta = merge_metadata(path, export_metadata(net, a), metadata)?;
    write_tensors(path, tensors, meta)
}

struct Reader<'a> {
    path: &'a Path,
    st: SafeTensors<'a>,
    used: BTreeSet<String>,
}

impl Reader<'_> {
    fn err_path(&self) -> PathBuf {
        self.path.to_path_buf()
    }

    fn shape_of(&self, name: &str) -> Option<Vec<usize>> {
        self.st.tensor(name).ok().map(|t| t.shape().to_vec())
    }

    /// Reads tensor `s.name` (f32, shape `s.shape`) into `flat`.
    fn read_into(&mut self, s: &TensorSpec, flat: &mut [f32]) -> Result<(), ModelFileError> {
        let t = self
            .st
            .tensor(&s.name)
            .map_err(|_| ModelFileError::MissingTensor {
                path: self.err_path(),
                tensor: s.name.clone(),
            })?;
        if t.dtype() != Dtype::F32 {
            return Err(ModelFileError::Dtype {
                path: self.err_path(),
                tensor: s.name.clone(),
                found: format!("{:?}", t.dtype()),
                expected: "F32",
            });
        }
        if t.shape() != s.shape.as_slice() {
            return Err(ModelFileError::Shape {
                path: self.err_path(),
                tensor: s.name.clone(),
                found: t.shape().to_vec(),
                expected: s.shape.clone(),
            });
        }
        let values = f32_values(t.data());
        if let Some(pos) = values.iter().position(|v| !v.is_finite()) {
            return Err(ModelFileError::NonFinite {
                path: self.err_path(),
                what: format!("{}[{}]", s.name, row_major_index(&s.shape, pos)),
                value: values[pos],
            });
        }
        s.scatter(&values, flat);
        self.used.insert(s.name.clone());
        Ok(())
    }
}

pub(super) fn meta_err(path: &Path, key: &str, why: impl Into<String>) -> ModelFileError {
    ModelFileError::Metadata {
        path: path.to_path_buf(),
        key: key.into(),
        why: why.into(),
    }
}

fn parse_meta<T: std::str::FromStr>(
    path: &Path,
    meta: &HashMap<String, String>,
    key: &str,
) -> Result<Option<T>, ModelFileError>
where
    T::Err: std::fmt::Display,
{
    meta.get(key)
        .map(|v| {
            v.parse::<T>()
                .map_err(|e| meta_err(path, key, format!("'{v}': {e}")))
        })
        .transpose()
}

/// Reads a file written by [`export_safetensors`] (possibly edited by a user) back into a
/// network and, if the file has them, its a-variables. The `config` and `softmax_code`
/// metadata are authoritative; every tensor of the network must be present with its exact
/// shape, dtype F32 and finite values, and no other tensor may be.
pub fn import_safetensors(
    path: impl AsRef<Path>,
) -> Result<(Network<f32>, Option<AVars<f32>>), ModelFileError> {
    let path = path.as_ref();
    let bytes = fileio::read_file(path)?;
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(st_err(path))?;
    let meta = header.metadata().clone().unwrap_or_default();
    let st = SafeTensors::deserialize(&bytes).map_err(st_err(path))?;
    match meta.get("format") {
        Some(f) if f == EXPORT_FORMAT => {}
        Some(f) => {
            return Err(meta_err(
                path,
                "format",
                format!("'{f}', expected '{EXPORT_FORMAT}'"),
            ))
        }
        None => return Err(meta_err(path, "format", "missing")),
    }
    if let Some(v) = parse_meta::<u32>(path, &meta, "format_version")? {
        if v != EXPORT_VERSION {
            return Err(meta_err(
                path,
                "format_version",
                format!("{v}, this build reads {EXPORT_VERSION}"),
            ));
        }
    }
    let get = |key: &str| meta.get(key).ok_or_else(|| meta_err(path, key, "missing"));
    let config: NetworkConfig = serde_json::from_str(get("config")?)
        .map_err(|e| meta_err(path, "config", e.to_string()))?;
    config.validate().map_err(|source| ModelFileError::Config {
        path: path.to_path_buf(),
        source,
    })?;
    let code: SoftmaxCode = serde_json::from_str(get("softmax_code")?)
        .map_err(|e| meta_err(path, "softmax_code", e.to_string()))?;
    check_code(path, &code)?;
    for (k, l) in config.layers.iter().enumerate() {
        for (key, want) in [
            (format!("layer{k}.tau"), l.tau),
            (format!("layer{k}.w"), l.w),
        ] {
            if let Some(v) = parse_meta::<f64>(path, &meta, &key)? {
                if v.to_bits() != want.to_bits() {
                    return Err(meta_err(
                        path,
                        &key,
                        format!("{v} disagrees with the config's {want}"),
                    ));
                }
            }
        }
    }
    let layout = Layout::new(&config, code.n_units());
    let mut rd = Reader {
        path,
        st,
        used: BTreeSet::new(),
    };
    let mut params = vec![0f32; layout.len];
    for s in param_tensors(&config, &layout) {
        rd.read_into(&s, &mut params)?;
    }
    let has_a = rd.st.names().iter().any(|n| n.starts_with("a."));
    let a = if has_a {
        let first = avar_tensors(&config, &ALayout::new(&config, 0, 0))
            .swap_remove(0)
            .name;
        let shape = rd
            .shape_of(&first)
            .ok_or_else(|| ModelFileError::MissingTensor {
                path: path.to_path_buf(),
                tensor: first.clone(),
            })?;
        if shape.len() != 3 {
            return Err(ModelFileError::Shape {
                path: path.to_path_buf(),
                tensor: first,
                found: shape,
                expected: vec![0, 0, config.layers[0].z],
            });
        }
        let (seqs, steps) = (shape[0], shape[1]);
        for (key, got) in [("a.seqs", seqs), ("a.steps", steps)] {
            if let Some(v) = parse_meta::<usize>(path, &meta, key)? {
                if v != got {
                    return Err(meta_err(
                        path,
                        key,
                        format!("{v} disagrees with tensor '{first}' of shape {shape:?}"),
                    ));
                }
            }
        }
        let al = ALayout::new(&config, seqs, steps);
        let mut data = vec![0f32; al.len];
        for s in avar_tensors(&config, &al) {
            rd.read_into(&s, &mut data)?;
        }
        Some(AVars { layout: al, data })
    } else {
        None
    };
    let mut names: Vec<&str> = rd.st.names();
    names.sort_unstable();
    if let Some(extra) = names.iter().find(|n| !rd.used.contains(**n)) {
        return Err(ModelFileError::UnexpectedTensor {
            path: path.to_path_buf(),
            tensor: extra.to_string(),
        });
    }
    let net =
        Network::from_parts(config, code, params).map_err(|source| ModelFileError::Config {
            path: path.to_path_buf(),
            source,
        })?;
    Ok((net, a))
}
