//! The tensor naming map: where each named tensor of a network (`layer0.W_dd`, ...) and of its
//! adaptive variables lives in the flat parameter and a-variable vectors (docs/model-files.md
//! has the table). The model file names bad values by it, the safetensors files are written by it.

use crate::config::{ALayout, Layout, NetworkConfig};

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
pub(super) fn row_major_index(shape: &[usize], mut pos: usize) -> String {
    let mut idx = vec![0; shape.len()];
    for (i, &n) in idx.iter_mut().zip(shape).rev() {
        *i = pos % n.max(1);
        pos /= n.max(1);
    }
    let idx: Vec<String> = idx.iter().map(|i| i.to_string()).collect();
    idx.join(", ")
}
