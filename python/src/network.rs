//! The network side: `Model` (mtrnn_cells model files, safetensors names, generation),
//! `Dataset` (hri-sim data sets), `train` (hri-sim training jobs) and `Regressor`
//! (mtrnn_cells error regression).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use hri_sim::data::dataset::Dataset;
use hri_sim::paper::profile_w;
use hri_sim::train::{run_training, TrainFile, TrainJob, CONFIGURED_W};
use indicatif::ProgressBar;
use mtrnn_cells::export::{avar_tensors, export_safetensors, param_tensors};
use mtrnn_cells::model_file::{load_model, save_model, Model};
use mtrnn_cells::{ErPass, GenState, Generator, Regressor, RegressorConfig, Source};
use numpy::ndarray::ArrayD;
use numpy::{IntoPyArray, PyArray1};
use pvrnn_core::rng::substream;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arg::{self, describe, uint};
use crate::convert::{
    arr1, arr2, check_readable, from_py, is_path, rust_err, to_py, value_err, vec_f64, with_suffix,
};

/// Index of a sequence given by label (`str`) or index (`int`); `what` names the argument in
/// the error (an unknown label or an index out of range: `ValueError`; another type:
/// `TypeError`).
pub fn sequence_index(labels: &[String], which: &Bound<'_, PyAny>, what: &str) -> PyResult<usize> {
    if let Ok(label) = which.extract::<String>() {
        return labels.iter().position(|l| *l == label).ok_or_else(|| {
            value_err(format!(
                "{what}: no sequence '{label}' (trained: {labels:?})"
            ))
        });
    }
    let i: u64 = uint(which, what).map_err(|e| {
        if e.is_instance_of::<pyo3::exceptions::PyTypeError>(which.py()) {
            PyTypeError::new_err(format!(
                "{what}: expected a label (str) or an index (int), got {}",
                describe(which)
            ))
        } else {
            with_suffix(
                which.py(),
                e,
                &format!(" (an index of the {} sequences {labels:?})", labels.len()),
            )
        }
    })?;
    match usize::try_from(i) {
        Ok(i) if i < labels.len() => Ok(i),
        _ => Err(value_err(format!(
            "{what}: index {i} out of range: the model has {} sequences {:?}",
            labels.len(),
            labels
        ))),
    }
}

/// A trained PV-RNN: network, adaptive variables and sequence labels (an
/// `mtrnn_cells::model_file::Model`, the contents of a `model.bin`).
#[pyclass(module = "pvrnn_hri._core", name = "Model", frozen)]
pub struct PyModel {
    /// The model, shared with regressors and trials built from it.
    pub inner: Arc<Model>,
}

#[pymethods]
impl PyModel {
    /// Loads a model file (`model.bin` of a training run); every inconsistency raises with the
    /// file named.
    #[staticmethod]
    fn load(py: Python<'_>, #[pyo3(from_py_with = arg::path)] path: PathBuf) -> PyResult<Self> {
        let m = py.detach(|| load_model(&path)).map_err(rust_err)?;
        Ok(Self { inner: Arc::new(m) })
    }

    /// Saves the model to `path` atomically (the format of `model.bin`).
    fn save(
        &self,
        py: Python<'_>,
        #[pyo3(from_py_with = arg::path)] path: PathBuf,
    ) -> PyResult<()> {
        let m = &self.inner;
        py.detach(|| save_model(&path, &m.net, &m.a, &m.labels))
            .map_err(rust_err)
    }

    /// Writes the network and its adaptive variables as a safetensors file (the tensor names
    /// of `parameters()`, docs/model-files.md).
    fn export_safetensors(
        &self,
        py: Python<'_>,
        #[pyo3(from_py_with = arg::path)] path: PathBuf,
    ) -> PyResult<()> {
        let m = &self.inner;
        py.detach(|| export_safetensors(&path, &m.net, Some(&m.a), &Default::default()))
            .map_err(rust_err)
    }

    /// The primitive label of each training sequence, in sequence order.
    #[getter]
    fn labels(&self) -> Vec<String> {
        self.inner.labels.clone()
    }

    /// Names of the coded joints, in output order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner
            .net
            .code()
            .joints()
            .iter()
            .map(|j| j.name.clone())
            .collect()
    }

    /// Number of coded joints `J`.
    #[getter]
    fn n_joints(&self) -> usize {
        self.inner.net.code().n_joints()
    }

    /// Number of layers (bottom first).
    #[getter]
    fn n_layers(&self) -> usize {
        self.inner.net.n_layers()
    }

    /// Training steps `T` of the adaptive variables.
    #[getter]
    fn steps(&self) -> usize {
        self.inner.a.layout.steps
    }

    /// The configuration as a dict: `network` (layers d, z, tau, w; prior and gradient
    /// variant) and `code` (the softmax code: joints with limits, dsoft, sigma).
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("network", to_py(py, self.inner.net.config())?)?;
        d.set_item("code", to_py(py, self.inner.net.code())?)?;
        Ok(d)
    }

    /// Every parameter and adaptive-variable tensor as float32 arrays, keyed by their
    /// safetensors names (`layer0.W_dd`, ..., `out.b_x`, `a.layer0.a_mu`, ...). float32:
    /// the model's own precision, so the values equal the file's bit for bit.
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.inner;
        let d = PyDict::new(py);
        let specs = param_tensors(m.net.config(), m.net.layout());
        for s in specs {
            let v = s.gather(m.net.params());
            let a = ArrayD::from_shape_vec(s.shape.clone(), v).expect("spec shape");
            d.set_item(&s.name, a.into_pyarray(py))?;
        }
        for s in avar_tensors(m.net.config(), &m.a.layout) {
            let v = s.gather(&m.a.data);
            let a = ArrayD::from_shape_vec(s.shape.clone(), v).expect("spec shape");
            d.set_item(&s.name, a.into_pyarray(py))?;
        }
        Ok(d)
    }

    /// Generates `steps` postures with the intention `intention` (label or index): the
    /// posterior with its trained adaptive variables for `posterior_steps` steps, then the
    /// prior, with noise seed `seed`; the same computation and noise as `cargo xtask generate`.
    /// Returns a `(steps, joints)` float64 array, or with `latent=True` the pair
    /// `(theta, latent)` where `latent` maps `d`, `h`, `z`, `mu`, `sigma` to one
    /// `(steps, units)` array per layer (bottom first) and `posterior` to a bool array.
    #[pyo3(signature = (intention, steps, seed = 1, latent = false, posterior_steps = 3))]
    fn generate<'py>(
        &self,
        py: Python<'py>,
        intention: &Bound<'py, PyAny>,
        #[pyo3(from_py_with = arg::steps)] steps: usize,
        #[pyo3(from_py_with = arg::seed)] seed: u64,
        #[pyo3(from_py_with = arg::latent)] latent: bool,
        #[pyo3(from_py_with = arg::posterior_steps)] posterior_steps: usize,
    ) -> PyResult<Bound<'py, PyAny>> {
        let m = Arc::clone(&self.inner);
        let b = sequence_index(&m.labels, intention, "intention")?;
        if steps == 0 {
            return Err(value_err("steps: 0: nothing to generate (give at least 1)"));
        }
        if steps > 10_000_000 {
            return Err(value_err(format!("steps: {steps} is more than 10^7")));
        }
        let g = py.detach(move || generate_latent(&m, b, steps, seed, posterior_steps));
        let j = self.inner.net.code().n_joints();
        let theta = arr2(py, g.theta, steps, j);
        if !latent {
            return Ok(theta.into_any());
        }
        let d = PyDict::new(py);
        for (name, per_layer) in [
            ("d", g.d),
            ("h", g.h),
            ("z", g.z),
            ("mu", g.mu),
            ("sigma", g.sigma),
        ] {
            let list = PyList::empty(py);
            for v in per_layer {
                let width = v.len() / steps;
                list.append(arr2(py, v, steps, width))?;
            }
            d.set_item(name, list)?;
        }
        d.set_item("posterior", g.posterior.into_pyarray(py))?;
        Ok((theta, d).into_pyobject(py)?.into_any())
    }

    fn __repr__(&self) -> String {
        let layers: Vec<String> = self
            .inner
            .net
            .config()
            .layers
            .iter()
            .map(|l| format!("(d={}, z={}, tau={}, w={})", l.d, l.z, l.tau, l.w))
            .collect();
        format!(
            "Model(labels={:?}, joints={}, layers=[{}])",
            self.inner.labels,
            self.inner.net.code().n_joints(),
            layers.join(", ")
        )
    }
}

/// What [`generate_latent`] returns: row-major `(steps, width)` blocks per layer.
struct Latent {
    theta: Vec<f64>,
    d: Vec<Vec<f64>>,
    h: Vec<Vec<f64>>,
    z: Vec<Vec<f64>>,
    mu: Vec<Vec<f64>>,
    sigma: Vec<Vec<f64>>,
    posterior: Vec<bool>,
}

/// Generation as `mtrnn_cells::generate_with_intention` does it (same noise stream
/// `substream(seed, b)`, same order of draws), recording the latent variables of every step
/// (`Generator::latent`).
fn generate_latent(m: &Model, b: usize, steps: usize, seed: u64, posterior_steps: usize) -> Latent {
    let net = &m.net;
    let nl = net.n_layers();
    let mut rng = substream(seed, b as u64);
    let mut gen = Generator::new(net);
    let mut s = GenState::zeros(net);
    let mut out = Latent {
        theta: Vec::with_capacity(steps * net.code().n_joints()),
        d: vec![Vec::new(); nl],
        h: vec![Vec::new(); nl],
        z: vec![Vec::new(); nl],
        mu: vec![Vec::new(); nl],
        sigma: vec![Vec::new(); nl],
        posterior: Vec::with_capacity(steps),
    };
    for t in 0..steps {
        let post = t < posterior_steps.min(m.a.layout.steps);
        let src = if post {
            Source::Posterior {
                a: &m.a,
                seq: b,
                step: t,
            }
        } else {
            Source::Prior
        };
        gen.step(net, &mut s, src, &mut rng);
        for k in 0..nl {
            let lat = gen.latent(k);
            out.mu[k].extend(lat.mu.iter().map(|&v| f64::from(v)));
            out.sigma[k].extend(lat.sigma.iter().map(|&v| f64::from(v)));
            out.z[k].extend(lat.z.iter().map(|&v| f64::from(v)));
        }
        out.theta.extend_from_slice(gen.theta());
        for k in 0..nl {
            out.d[k].extend(s.d[k].iter().map(|&v| f64::from(v)));
            out.h[k].extend(s.h[k].iter().map(|&v| f64::from(v)));
        }
        out.posterior.push(post);
    }
    out
}

/// A data set of primitives (`hri_sim::data::dataset::Dataset`): a directory with
/// `manifest.toml` and one CSV per sequence.
#[pyclass(module = "pvrnn_hri._core", name = "Dataset", frozen)]
pub struct PyDataset {
    /// The loaded data set.
    pub inner: Arc<Dataset>,
    /// The directory it was loaded from.
    pub dir: PathBuf,
}

#[pymethods]
impl PyDataset {
    /// Loads and validates the data set in `dir`.
    #[staticmethod]
    fn load(py: Python<'_>, #[pyo3(from_py_with = arg::dir)] dir: PathBuf) -> PyResult<Self> {
        let ds = py.detach(|| Dataset::load(&dir)).map_err(rust_err)?;
        Ok(Self {
            inner: Arc::new(ds),
            dir,
        })
    }

    /// The directory the data set was loaded from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.dir.clone()
    }

    /// Sequence labels in manifest order.
    #[getter]
    fn labels(&self) -> Vec<String> {
        self.inner.labels().iter().map(|s| s.to_string()).collect()
    }

    /// Joint names, in column order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner
            .joint_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    /// Steps per sequence.
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps()
    }

    /// Sampling rate, Hz.
    #[getter]
    fn rate_hz(&self) -> f64 {
        self.inner.rate_hz()
    }

    /// Joint limits `(joints, 2)` (rad, lower and upper).
    fn joint_limits<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        let l = self.inner.joint_limits();
        let n = l.len();
        arr2(py, l.into_iter().flat_map(|(a, b)| [a, b]).collect(), n, 2)
    }

    /// The postures of sequence `label`, `(steps, joints)` rad.
    fn sequence<'py>(
        &self,
        py: Python<'py>,
        #[pyo3(from_py_with = arg::label)] label: String,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let s = self.inner.sequence(&label).ok_or_else(|| {
            value_err(format!(
                "label: no sequence '{label}' in {} (labels: {:?})",
                self.dir.display(),
                self.inner.labels()
            ))
        })?;
        Ok(arr2(py, s.values().to_vec(), s.steps(), s.n_joints()))
    }

    fn __len__(&self) -> usize {
        self.inner.sequences.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Dataset('{}', labels={:?}, steps={}, joints={})",
            self.dir.display(),
            self.inner.labels(),
            self.inner.steps(),
            self.inner.n_joints()
        )
    }
}

/// Trains (or resumes) a model: an `hri-sim` training job writing the run directory
/// `out_dir` (manifest.json, log.csv, checkpoint.bin, model.bin). `config` is a dict of the
/// TOML config's keys or the path of a TOML file. `progress(epoch, epochs)` is called about
/// every 50 ms (an exception it raises stops the job); Ctrl-C raises `KeyboardInterrupt`
/// after the job stopped at its next checkpoint, so `resume=True` continues it to the result
/// an uninterrupted job gives. An unknown `profile` or a config value out of range raises
/// `ValueError` naming the key before any file is written; a run that cannot continue
/// (finished, another configuration, diverged) raises `PvrnnError`.
#[pyfunction]
#[pyo3(signature = (config, dataset, out_dir, progress = None, resume = false, profile = None))]
pub fn train<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    dataset: &Bound<'py, PyAny>,
    #[pyo3(from_py_with = arg::out_dir)] out_dir: PathBuf,
    #[pyo3(from_py_with = arg::progress)] progress: Option<Bound<'py, PyAny>>,
    #[pyo3(from_py_with = arg::resume)] resume: bool,
    #[pyo3(from_py_with = arg::profile)] profile: Option<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg: TrainFile = if is_path(config)? {
        let p: PathBuf = config.extract()?;
        check_readable(&p)?;
        TrainFile::load(&p).map_err(rust_err)?
    } else {
        from_py(config, "train config")?
    };
    let ds_dir: PathBuf = if let Ok(d) = dataset.cast::<PyDataset>() {
        d.get().dir.clone()
    } else if is_path(dataset)? {
        dataset.extract()?
    } else {
        return Err(value_err("dataset: expected a Dataset or a directory path"));
    };
    let profile = profile.unwrap_or_else(|| CONFIGURED_W.to_string());
    // The checks run_training makes first, here so that a bad value is a ValueError naming
    // its key before any file is touched.
    cfg.train
        .check()
        .map_err(|e| value_err(format!("train config: {e}")))?;
    let mut network = cfg.network.clone();
    if let Some(w) = profile_w(&profile) {
        for l in &mut network.layers {
            l.w = w;
        }
    }
    network
        .validate()
        .map_err(|e| value_err(format!("train config: {}", e.within("network"))))?;
    let total = cfg.train.epochs;
    let every = cfg.train.checkpoint_every.max(1);
    let mut epoch: Option<u64> = None;
    let mut resume_next = resume;
    loop {
        // Each call runs to the next multiple of checkpoint_every, where a checkpoint is
        // written: an interruption between calls loses nothing.
        let stop_after = match epoch {
            Some(e) => every - e % every,
            None => every,
        };
        let pb = ProgressBar::hidden();
        let job = TrainJob {
            profile: profile.clone(),
            dataset: ds_dir.clone(),
            out: out_dir.clone(),
            config: cfg.clone(),
            resume: resume_next,
            stop_after: Some(stop_after),
            progress: Some(pb.clone()),
        };
        let (result, stop) = std::thread::scope(|s| {
            let worker = s.spawn(move || run_training(job));
            let mut stop: Option<PyErr> = None;
            while !worker.is_finished() {
                py.detach(|| std::thread::sleep(Duration::from_millis(50)));
                if stop.is_some() {
                    continue;
                }
                if let Err(e) = py.check_signals() {
                    stop = Some(e);
                } else if let Some(cb) = &progress {
                    if let Err(e) = cb.call1((pb.position(), total)) {
                        stop = Some(e);
                    }
                }
            }
            // A chunk shorter than one sleep ends before the loop above looked: look once more,
            // so a Ctrl-C is never left pending across chunks.
            if stop.is_none() {
                stop = py.check_signals().err();
            }
            (worker.join(), stop)
        });
        let summary = match result {
            // The softmax code is built from the config's `dsoft_deg` and `sigma`.
            Ok(Err(hri_sim::Error::Code(e))) => {
                return Err(value_err(format!("train config: {e}")))
            }
            Ok(r) => r.map_err(rust_err)?,
            Err(_) => {
                return Err(crate::convert::PvrnnError::new_err(
                    "the training thread panicked",
                ))
            }
        };
        if let Some(cb) = &progress {
            cb.call1((summary.epoch, total))?;
        }
        if let Some(e) = stop {
            return Err(e);
        }
        resume_next = true;
        epoch = Some(summary.epoch);
        if summary.finished || summary.epoch >= total {
            let d = PyDict::new(py);
            d.set_item("dir", summary.dir.clone())?;
            d.set_item("epoch", summary.epoch)?;
            d.set_item("finished", summary.finished)?;
            let log = PyDict::new(py);
            let col = |f: &dyn Fn(&hri_sim::train::LogRow) -> f64| {
                summary.log.iter().map(f).collect::<Vec<f64>>()
            };
            log.set_item("epoch", col(&|r| r.epoch as f64))?;
            log.set_item("loss", arr1(py, col(&|r| r.loss)))?;
            log.set_item("recon", arr1(py, col(&|r| r.recon)))?;
            log.set_item("gen_mse", arr1(py, col(&|r| r.gen_mse)))?;
            let nl = cfg.network.layers.len();
            let kl: Vec<f64> = summary.log.iter().flat_map(|r| r.kl.clone()).collect();
            log.set_item("kl", arr2(py, kl, summary.log.len(), nl))?;
            d.set_item("log", log)?;
            return Ok(d);
        }
    }
}

/// Error regression with a trained model (`mtrnn_cells::Regressor`, spec section 4): one
/// `step(theta_hat)` per network step takes the newest measured posture and returns the next
/// intended posture `theta_net`.
#[pyclass(module = "pvrnn_hri._core", name = "Regressor")]
pub struct PyRegressor {
    inner: Regressor,
    labels: Vec<String>,
}

#[pymethods]
impl PyRegressor {
    /// A regressor for `model` with intention `intention` (label or index); window `window`
    /// steps, `iterations` Adam iterations per step, meta-prior `w`, noise seed `seed`;
    /// `er_pass` is `"spec"` (the paper's equations) or `"model"` (the model's variant).
    #[new]
    #[pyo3(signature = (model, intention, window = 20, iterations = 28, w = 1e-5, seed = 1,
                        posterior_steps = 3, er_pass = "spec", alpha = 0.1))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        #[pyo3(from_py_with = arg::model)] model: Bound<'_, PyModel>,
        intention: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = arg::window)] window: usize,
        #[pyo3(from_py_with = arg::iterations)] iterations: usize,
        #[pyo3(from_py_with = arg::w)] w: f64,
        #[pyo3(from_py_with = arg::seed)] seed: u64,
        #[pyo3(from_py_with = arg::posterior_steps)] posterior_steps: usize,
        #[pyo3(from_py_with = arg::er_pass)] er_pass: &'static str,
        #[pyo3(from_py_with = arg::alpha)] alpha: f64,
    ) -> PyResult<Self> {
        let m = &model.get().inner;
        let b = sequence_index(&m.labels, intention, "intention")?;
        let pass = if er_pass == "model" {
            ErPass::Model
        } else {
            ErPass::Spec
        };
        let mut cfg = RegressorConfig {
            window,
            iterations,
            w,
            intention: b,
            posterior_steps,
            seed,
            pass,
            ..RegressorConfig::default()
        };
        cfg.adam.alpha = alpha;
        let inner = Regressor::new(&m.net, &m.a, cfg).map_err(|e| value_err(e.to_string()))?;
        Ok(Self {
            inner,
            labels: m.labels.clone(),
        })
    }

    /// One network step: the measured posture `theta_hat` (rad, one per coded joint) in, the
    /// next intended posture `theta_net` out (float64 array). A wrong length or a non-finite
    /// angle raises `ValueError` and changes nothing.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        theta_hat: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.inner.network().code().n_joints();
        let th = vec_f64(theta_hat, "theta_hat", Some(n))?;
        let reg = &mut self.inner;
        let out = py
            .detach(move || reg.step(&th).map(|o| o.theta_net.clone()))
            .map_err(|e| value_err(e.to_string()))?;
        Ok(arr1(py, out))
    }

    /// Starts a new trial: zero states, empty window, noise re-seeded with `seed`.
    fn reset(&mut self, #[pyo3(from_py_with = arg::seed)] seed: u64) {
        self.inner.reset(seed);
    }

    /// Calls accepted so far (the network step of the last `theta_net`).
    #[getter]
    fn steps_taken(&self) -> u64 {
        self.inner.steps_taken()
    }

    /// Targets in the window FIFO (`window` once regression runs).
    #[getter]
    fn fifo_len(&self) -> usize {
        self.inner.fifo_len()
    }

    /// The intention's label.
    #[getter]
    fn intention(&self) -> String {
        self.labels[self.inner.config().intention].clone()
    }

    /// The configuration as a dict (window, iterations, w, adam, intention, seed, ...).
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, self.inner.config())
    }

    /// The state after the last step: `step`, `theta_net`, `regressed`, `loss`, `recon`, `kl`
    /// and `kl_weighted` per layer, `best_iteration`, `first_loss`, `last_loss`, and per layer
    /// the `d` at the window end (`d_window_end`) and after generation (`d_generated`).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let o = self.inner.last();
        let d = PyDict::new(py);
        d.set_item("step", o.step)?;
        d.set_item("theta_net", arr1(py, o.theta_net.clone()))?;
        d.set_item("regressed", o.regressed)?;
        d.set_item("loss", o.loss)?;
        d.set_item("recon", o.recon)?;
        d.set_item("kl", arr1(py, o.kl.clone()))?;
        d.set_item("kl_weighted", arr1(py, o.kl_weighted.clone()))?;
        d.set_item("best_iteration", o.best_iteration)?;
        d.set_item("first_loss", o.first_loss)?;
        d.set_item("last_loss", o.last_loss)?;
        let we = PyList::empty(py);
        for v in &o.d_window_end {
            we.append(arr1(py, v.clone()))?;
        }
        d.set_item("d_window_end", we)?;
        let dg = PyList::empty(py);
        for v in &o.d_generated {
            dg.append(arr1(py, v.clone()))?;
        }
        d.set_item("d_generated", dg)?;
        d.set_item("clamped_angles", self.inner.encode_stats().clamped)?;
        Ok(d)
    }

    /// The window's adaptive variables: `a_mu` and `a_sigma`, one `(window, z_k)` array per
    /// layer (bottom first).
    fn window_a<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let a = self.inner.window_a();
        let cfg = self.inner.network().config();
        let (mus, sigmas) = (PyList::empty(py), PyList::empty(py));
        for (k, l) in cfg.layers.iter().enumerate() {
            let (mut mu, mut sg) = (Vec::new(), Vec::new());
            for t in 0..a.layout.steps {
                let (am, asg) = a.at(cfg, k, t, 0);
                mu.extend(am.iter().map(|&v| f64::from(v)));
                sg.extend(asg.iter().map(|&v| f64::from(v)));
            }
            mus.append(arr2(py, mu, a.layout.steps, l.z))?;
            sigmas.append(arr2(py, sg, a.layout.steps, l.z))?;
        }
        let d = PyDict::new(py);
        d.set_item("a_mu", mus)?;
        d.set_item("a_sigma", sigmas)?;
        Ok(d)
    }
}
