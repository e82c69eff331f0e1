//! Safetensors export and import of a network and its adaptive variables, one tensor per
//! parameter block with row-major shapes (docs/model-files.md has the name table), and the
//! evaluation dump of named f32/f64 tensors.

use crate::config::{ALayout, Layout, NetworkConfig};
use crate::model_file::{check_code, ModelFileError};
use crate::network::{AVars, Network};
use pvrnn_core::fileio;
use pvrnn_core::SoftmaxCode;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// Value of the `format` metadata key of a network export.
pub const EXPORT_FORMAT: &str = "pvrnn-hri/network";
/// Value of the `format` metadata key of an evaluation dump.
pub const EVAL_FORMAT: &str = "pvrnn-hri/eval";
/// Version of the tensor names and metadata keys, in the `format_version` key.
pub const EXPORT_VERSION: u32 = 1;

/// Where one exported tensor lives in a flat vector: the element at row-major multi-index
/// `i` is `flat[base + sum_j i_j * strides[j]]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TensorSpec {
    /// Tensor name, e.g. `layer0.W_dd`.
    pub name: String,
    /// Row-major shape.
    pub shape: Vec<usize>,
    /// Flat index of element `[0, ..., 0]`.
    pub base: usize,
    /// Flat stride of each dimension.
    pub strides: Vec<usize>,
}

impl TensorSpec {
    fn new(name: String, shape: Vec<usize>, base: usize, strides: Vec<usize>) -> Self {
        Self {
            name,
            shape,
            base,
            strides,
        }
    }

    /// Number of elements.
    pub fn numel(&self) -> usize {
        self.shape.iter().product()
    }

    /// Flat index of the element at row-major multi-index `idx`.
    pub fn flat_index(&self, idx: &[usize]) -> usize {
        self.base
            + idx
                .iter()
                .zip(&self.strides)
                .map(|(i, s)| i * s)
                .sum::<usize>()
    }

    /// Calls `f(multi_index, flat_index)` for every element in row-major order.
    pub fn for_each(&self, mut f: impl FnMut(&[usize], usize)) {
        if self.numel() == 0 {
            return;
        }
        let rank = self.shape.len();
        let mut idx = vec![0; rank];
        let mut flat = self.base;
        loop {
            f(&idx, flat);
            let mut j = rank;
            loop {
                if j == 0 {
                    return;
                }
                j -= 1;
                idx[j] += 1;
                flat += self.strides[j];
                if idx[j] < self.shape[j] {
                    break;
                }
                flat -= self.strides[j] * self.shape[j];
                idx[j] = 0;
            }
        }
    }

    /// Copies this tensor's elements out of `flat`, row-major.
    pub fn gather<T: Copy>(&self, flat: &[T]) -> Vec<T> {
        let mut out = Vec::with_capacity(self.numel());
        self.for_each(|_, i| out.push(flat[i]));
        out
    }

    /// Writes row-major `values` (of length [`TensorSpec::numel`]) into `flat`.
    pub fn scatter<T: Copy>(&self, values: &[T], flat: &mut [T]) {
        let mut n = 0;
        self.for_each(|_, i| {
            flat[i] = values[n];
            n += 1;
        });
    }
}

/// Names of the four heads of `W_head`/`b_head`, in row-block order (`sigma` heads output
/// `log sigma`, spec section 3).
pub const HEADS: [&str; 4] = ["mu_p", "sigma_p", "mu_q", "sigma_q"];

/// The parameter tensors of a network with `config` laid out by `layout`, in file order.
pub fn param_tensors(config: &NetworkConfig, layout: &Layout) -> Vec<TensorSpec> {
    let nl = config.layers.len();
    let mut out = Vec::new();
    for (k, l) in config.layers.iter().enumerate() {
        let ll = &layout.layers[k];
        let (d, z) = (l.d, l.z);
        // W_in is d x in column-major: element (i, c) at w_in + i + c d.
        let mut blocks = vec![("W_dd", d), ("W_zd", z)];
        if k > 0 {
            blocks.push(("W_bu", config.layers[k - 1].d));
        }
        if k + 1 < nl {
            blocks.push(("W_td", config.layers[k + 1].d));
        }
        let mut col = 0;
        for (name, width) in blocks {
            out.push(TensorSpec::new(
                format!("layer{k}.{name}"),
                vec![d, width],
                ll.w_in + col * d,
                vec![1, d],
            ));
            col += width;
        }
        out.push(TensorSpec::new(
            format!("layer{k}.b_h"),
            vec![d],
            ll.b_h,
            vec![1],
        ));
        // W_head is 4z x d column-major, head h in rows h z .. (h+1) z.
        for (h, head) in HEADS.iter().enumerate() {
            out.push(TensorSpec::new(
                format!("layer{k}.W_{head}"),
                vec![z, d],
                ll.w_head + h * z,
                vec![1, 4 * z],
            ));
        }
        for (h, head) in HEADS.iter().enumerate() {
            out.push(TensorSpec::new(
                format!("layer{k}.b_{head}"),
                vec![z],
                ll.b_head + h * z,
                vec![1],
            ));
        }
    }
    let (n_out, d0) = (layout.n_out, config.layers[0].d);
    out.push(TensorSpec::new(
        "out.W_dx".into(),
        vec![n_out, d0],
        layout.w_out,
        vec![1, n_out],
    ));
    out.push(TensorSpec::new(
        "out.b_x".into(),
        vec![n_out],
        layout.b_out,
        vec![1],
    ));
    out
}

/// The a-variable tensors `a.layer{k}.a_mu`, `a.layer{k}.a_sigma`, shape `[seqs, steps, z_k]`.
pub fn avar_tensors(config: &NetworkConfig, layout: &ALayout) -> Vec<TensorSpec> {
    let (b, t) = (layout.seqs, layout.steps);
    let mut out = Vec::new();
    for (k, l) in config.layers.iter().enumerate() {
        let z = l.z;
        // Layer block is 2z x (T B) column-major, column t B + b, rows [a_mu; a_sigma].
        let strides = vec![2 * z, 2 * z * b, 1];
        let off = layout.offsets[k];
        for (name, base) in [("a_mu", off), ("a_sigma", off + z)] {
            out.push(TensorSpec::new(
                format!("a.layer{k}.{name}"),
                vec![b, t, z],
                base,
                strides.clone(),
            ));
        }
    }
    out
}

/// `name[i, j, ..]` of the element at flat index `flat` among `specs`, if any covers it.
pub fn locate(specs: &[TensorSpec], flat: usize) -> Option<String> {
    for s in specs {
        let mut found = None;
        s.for_each(|idx, i| {
            if i == flat && found.is_none() {
                found = Some(idx.to_vec());
            }
        });
        if let Some(idx) = found {
            let idx: Vec<String> = idx.iter().map(|i: &usize| i.to_string()).collect();
            return Some(format!("{}[{}]", s.name, idx.join(", ")));
        }
    }
    None
}

/// `"i, j, .."` of the `pos`-th element of a row-major tensor of `shape`.
fn row_major_index(shape: &[usize], mut pos: usize) -> String {
    let mut idx = vec![0; shape.len()];
    for (i, &n) in idx.iter_mut().zip(shape).rev() {
        *i = pos % n.max(1);
        pos /= n.max(1);
    }
    let idx: Vec<String> = idx.iter().map(|i| i.to_string()).collect();
    idx.join(", ")
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn f64_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn f32_values(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4-byte chunk")))
        .collect()
}

fn f64_values(b: &[u8]) -> Vec<f64> {
    b.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8-byte chunk")))
        .collect()
}

fn st_err(path: &Path) -> impl Fn(safetensors::SafeTensorError) -> ModelFileError + '_ {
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

fn merge_metadata(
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

fn write_tensors(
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

fn meta_err(path: &Path, key: &str, why: impl Into<String>) -> ModelFileError {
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
