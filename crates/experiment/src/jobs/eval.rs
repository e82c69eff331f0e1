//! The evaluation dump: for a model, a data set and a seed, one forward/backward pass in f32
//! whose noise, loss terms and every gradient are written to a safetensors file, so another
//! implementation (NumPy, PyTorch) can be checked against this one number for number.

use crate::data::dataset::Dataset;
use crate::error::Error;
use mtrnn_cells::export::{avar_tensors, param_tensors, write_eval_dump, EvalTensor, TensorSpec};
use mtrnn_cells::model_file::load_model;
use mtrnn_cells::{GradMode, Workspace};
use pvrnn_core::rng::rng_from_seed;
use pvrnn_core::softmax::EncodeStats;
use std::collections::BTreeMap;
use std::path::Path;

fn gather(spec: &TensorSpec, flat: &[f32]) -> Vec<f32> {
    let mut v = Vec::with_capacity(spec.numel());
    spec.for_each(|_, i| v.push(flat[i]));
    v
}

/// Writes `out` (safetensors): `noise.layer{k}.eps` `[T, B, z_k]`, `loss.*` scalars (f64),
/// `grad.<parameter tensor>` and `grad.a.layer{k}.a_mu|a_sigma` (names as in the model export).
/// Returns the loss.
pub fn eval_dump(model: &Path, dataset: &Path, seed: u64, out: &Path) -> Result<f64, Error> {
    let m = load_model(model)?;
    let ds = Dataset::load(dataset)?;
    crate::jobs::models::check_model_fits(&m, model, &ds, dataset)?;
    let (net, a) = (&m.net, &m.a);
    let (seqs, steps) = (a.layout.seqs, a.layout.steps);
    if ds.steps() != steps {
        return Err(Error::from(hri_sim::Error::Value {
            what: dataset.display().to_string(),
            why: format!(
                "{} steps per sequence, the model was trained on {steps}",
                ds.steps()
            ),
        }));
    }
    crate::io::memory::check(
        || {
            format!(
                "eval {}: {seqs} sequences x {steps} steps, {} output units",
                model.display(),
                net.code().n_units()
            )
        },
        crate::io::memory::training_bytes(
            net.config(),
            net.code().n_units() as f64,
            seqs,
            steps,
            net.code().n_joints(),
        ),
    )?;
    let mut ws = Workspace::new(net, seqs, steps);
    let j = net.code().n_joints();
    let mut y = vec![0.0f32; net.code().n_units()];
    let mut stats = EncodeStats::default();
    for (b, label) in m.labels.iter().enumerate() {
        let s = ds.sequence(label).ok_or_else(|| {
            Error::from(hri_sim::Error::Missing {
                what: dataset.display().to_string(),
                item: format!("sequence '{label}' the model was trained on"),
            })
        })?;
        for t in 0..steps {
            net.code()
                .encode(&s.values()[t * j..(t + 1) * j], &mut y, &mut stats)
                .map_err(|e| {
                    Error::from(hri_sim::Error::Value {
                        what: format!("{}: {label}, step {t}", dataset.display()),
                        why: e.to_string(),
                    })
                })?;
            ws.set_target(t, b, &y);
        }
    }
    let mut rng = rng_from_seed(seed);
    ws.sample_noise(&mut rng);
    let loss = ws.forward(net, a);
    let mut g = vec![0.0f32; net.layout().len];
    let mut ga = vec![0.0f32; a.data.len()];
    ws.backward(net, None, GradMode::All, &mut g, &mut ga);
    let terms = ws.terms(net);
    let mut tensors: Vec<EvalTensor> = Vec::new();
    for (k, l) in net.config().layers.iter().enumerate() {
        tensors.push((
            format!("noise.layer{k}.eps"),
            vec![steps, seqs, l.z],
            ws.eps(k).to_vec().into(),
        ));
        tensors.push((
            format!("loss.kl.layer{k}"),
            vec![],
            vec![terms.kl[k]].into(),
        ));
        tensors.push((
            format!("loss.kl_weighted.layer{k}"),
            vec![],
            vec![terms.kl_weighted[k]].into(),
        ));
    }
    tensors.push(("loss.recon".into(), vec![], vec![terms.recon].into()));
    tensors.push(("loss.total".into(), vec![], vec![terms.total].into()));
    for s in param_tensors(net.config(), net.layout()) {
        tensors.push((
            format!("grad.{}", s.name),
            s.shape.clone(),
            gather(&s, &g).into(),
        ));
    }
    for s in avar_tensors(net.config(), &a.layout) {
        tensors.push((
            format!("grad.{}", s.name),
            s.shape.clone(),
            gather(&s, &ga).into(),
        ));
    }
    let mut meta = BTreeMap::new();
    meta.insert("model".into(), model.display().to_string());
    meta.insert("dataset".into(), dataset.display().to_string());
    meta.insert("seed".into(), seed.to_string());
    meta.insert("rng".into(), "ChaCha8Rng::seed_from_u64(seed); StandardNormal per layer, layer order, column-major z x TB".into());
    meta.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    write_eval_dump(out, &tensors, &meta)?;
    Ok(loss)
}
