//! The simulated world (`hri-sim`): the regression observer and one protocol trial, steppable.

use std::path::PathBuf;
use std::sync::Arc;

use hri_sim::observer::{Observer, ObserverConfig};
use hri_sim::trial::{run_trial, ProtocolConfig, StepRecord, Trial, TrialKind, TrialSpec};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arg;
use crate::convert::{
    arr1, arr2, check_readable, from_py, is_path, rust_err, to_py, value_err, vec_f64,
};
use crate::network::{sequence_index, PyDataset, PyModel};

/// The regression observer (`hri_sim::observer::Observer`): a small MLP classifying a
/// posture (12 arm angles, rad) as one of the primitives.
#[pyclass(module = "pvrnn_hri._core", name = "Observer", frozen)]
pub struct PyObserver {
    inner: Arc<Observer>,
}

#[pymethods]
impl PyObserver {
    /// Trains an observer on the rows of every sequence of `dataset` (class = label) with
    /// `config` (a dict of `ObserverConfig` keys; `None`: the defaults, seeded). Returns
    /// `(observer, report)`, the report holding the held-out accuracy.
    #[staticmethod]
    #[pyo3(signature = (dataset, config = None))]
    fn train<'py>(
        py: Python<'py>,
        #[pyo3(from_py_with = arg::dataset)] dataset: Bound<'py, PyDataset>,
        config: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Self, Bound<'py, PyAny>)> {
        let cfg: ObserverConfig = match config {
            Some(c) => from_py(c, "observer config")?,
            None => ObserverConfig::default(),
        };
        let ds = Arc::clone(&dataset.get().inner);
        let (obs, report) = py
            .detach(move || Observer::train(&ds, &cfg))
            .map_err(|e| value_err(e.to_string()))?;
        Ok((
            Self {
                inner: Arc::new(obs),
            },
            to_py(py, &report)?,
        ))
    }

    /// Loads an observer saved by `save` or by `cargo xtask protocol` (`observer.json`).
    #[staticmethod]
    fn load(#[pyo3(from_py_with = arg::path)] path: PathBuf) -> PyResult<Self> {
        let obs = Observer::load(&path).map_err(rust_err)?;
        Ok(Self {
            inner: Arc::new(obs),
        })
    }

    /// Saves the observer as JSON, atomically.
    fn save(&self, #[pyo3(from_py_with = arg::path)] path: PathBuf) -> PyResult<()> {
        self.inner.save(&path).map_err(rust_err)
    }

    /// Class labels, in output order.
    #[getter]
    fn labels(&self) -> Vec<String> {
        self.inner.labels().to_vec()
    }

    /// Number of input angles.
    #[getter]
    fn n_inputs(&self) -> usize {
        self.inner.n_inputs()
    }

    /// The class index of posture `theta` (rad), an index into `labels`.
    fn classify(&self, theta: &Bound<'_, PyAny>) -> PyResult<usize> {
        let th = vec_f64(theta, "theta", Some(self.inner.n_inputs()))?;
        self.inner
            .classify(&th)
            .map_err(|e| value_err(e.to_string()))
    }

    /// The class of every row of `thetas` `(n, inputs)`: an int array of `n` indices.
    fn classify_rows<'py>(
        &self,
        py: Python<'py>,
        thetas: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let n_in = self.inner.n_inputs();
        let (v, shape) = crate::convert::array_f64(thetas, "thetas", &[None, Some(n_in)])?;
        let classes = v
            .chunks_exact(n_in.max(1))
            .take(shape[0])
            .map(|row| {
                self.inner
                    .classify(row)
                    .map(|c| c as i64)
                    .map_err(|e| value_err(e.to_string()))
            })
            .collect::<PyResult<Vec<i64>>>()?;
        Ok(numpy::IntoPyArray::into_pyarray(classes, py))
    }

    /// The sigmoid output of every class for posture `theta`.
    fn outputs<'py>(
        &self,
        py: Python<'py>,
        theta: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let th = vec_f64(theta, "theta", Some(self.inner.n_inputs()))?;
        let mut out = vec![0.0; self.inner.labels().len()];
        self.inner
            .outputs(&th, &mut out)
            .map_err(|e| value_err(e.to_string()))?;
        Ok(arr1(py, out))
    }
}

/// Everything a trial needs, parsed from the Python arguments.
struct TrialArgs {
    spec: TrialSpec,
    cfg: ProtocolConfig,
    primitives: Vec<Vec<f64>>,
}

#[allow(clippy::too_many_arguments)]
fn trial_args(
    model: &PyModel,
    observer: &PyObserver,
    dataset: &PyDataset,
    intention: &Bound<'_, PyAny>,
    target: &str,
    kind: &str,
    trial: usize,
    seed: u64,
    config: Option<&Bound<'_, PyAny>>,
) -> PyResult<TrialArgs> {
    let cfg: ProtocolConfig = match config {
        None => ProtocolConfig::default(),
        Some(c) if is_path(c)? => {
            let p: PathBuf = c.extract()?;
            check_readable(&p)?;
            ProtocolConfig::from_toml_file(&p).map_err(|e| value_err(e.to_string()))?
        }
        Some(c) => from_py(c, "protocol config")?,
    };
    cfg.validate().map_err(|e| value_err(e.to_string()))?;
    let labels = observer.inner.labels();
    let primitives: Vec<Vec<f64>> = labels
        .iter()
        .map(|l| {
            dataset
                .inner
                .sequence(l)
                .map(|s| s.values().to_vec())
                .ok_or_else(|| {
                    value_err(format!(
                        "{}: no sequence '{l}' (the observer's class)",
                        dataset.dir.display()
                    ))
                })
        })
        .collect::<PyResult<_>>()?;
    let intention = sequence_index(&model.inner.labels, intention, "intention")?;
    let target = labels.iter().position(|l| l == target).ok_or_else(|| {
        value_err(format!(
            "target: no primitive '{target}' (observer classes: {labels:?})"
        ))
    })?;
    let kind = if kind == "playback" {
        TrialKind::Playback
    } else {
        TrialKind::Human
    };
    if kind == TrialKind::Human && !(1..=3).contains(&trial) {
        return Err(value_err(format!(
            "trial: {trial}: a human trial is 1, 2 or 3 (the human's learning schedule)"
        )));
    }
    Ok(TrialArgs {
        spec: TrialSpec {
            intention,
            target,
            kind,
            trial,
            seed,
        },
        cfg,
        primitives,
    })
}

fn record_dict<'py>(py: Python<'py>, r: &StepRecord) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("theta_net", arr1(py, r.theta_net.to_vec()))?;
    d.set_item("theta_hat", arr1(py, r.theta_hat.to_vec()))?;
    d.set_item("class_net", r.class_net)?;
    d.set_item("class_hat", r.class_hat)?;
    d.set_item("effort", r.effort)?;
    d.set_item("compliant", r.compliant)?;
    d.set_item("human_force", r.human_force)?;
    d.set_item("regressed", r.regressed)?;
    Ok(d)
}

/// Stacks step records into arrays: `theta_net`, `theta_hat` `(steps, 12)`, the rest `(steps,)`.
pub fn records_dict<'py>(py: Python<'py>, rs: &[StepRecord]) -> PyResult<Bound<'py, PyDict>> {
    let n = rs.len();
    let d = PyDict::new(py);
    let j = rs.first().map_or(0, |r| r.theta_net.len());
    d.set_item(
        "theta_net",
        arr2(
            py,
            rs.iter()
                .flat_map(|r| r.theta_net.iter().copied())
                .collect(),
            n,
            j,
        ),
    )?;
    d.set_item(
        "theta_hat",
        arr2(
            py,
            rs.iter()
                .flat_map(|r| r.theta_hat.iter().copied())
                .collect(),
            n,
            j,
        ),
    )?;
    let ints = |f: &dyn Fn(&StepRecord) -> i64| {
        numpy::IntoPyArray::into_pyarray(rs.iter().map(f).collect::<Vec<i64>>(), py)
    };
    d.set_item("class_net", ints(&|r| r.class_net as i64))?;
    d.set_item("class_hat", ints(&|r| r.class_hat as i64))?;
    d.set_item("compliant", ints(&|r| r.compliant as i64))?;
    d.set_item("effort", arr1(py, rs.iter().map(|r| r.effort).collect()))?;
    d.set_item(
        "human_force",
        arr1(py, rs.iter().map(|r| r.human_force).collect()),
    )?;
    d.set_item(
        "regressed",
        numpy::IntoPyArray::into_pyarray(rs.iter().map(|r| r.regressed).collect::<Vec<bool>>(), py),
    )?;
    Ok(d)
}

/// One protocol trial in progress (`hri_sim::trial::Trial`): the robot with its
/// hybrid controller on the 1 kHz plant, error regression with `model`'s intention, and the
/// simulated human leading toward `target` (or the target's recording played back). One
/// `step()` is one network step (4 Hz, 250 controller ticks).
#[pyclass(unsendable, module = "pvrnn_hri._core", name = "Trial")]
pub struct PyTrial {
    trial: Trial,
    observer: Arc<Observer>,
    labels: Vec<String>,
}

#[pymethods]
impl PyTrial {
    /// A trial at its start. `intention`: the model's sequence (label or index); `target`: the
    /// human's (or playback's) primitive label; `kind`: `"human"` or `"playback"`; `trial`:
    /// 1..3 for a human trial (its learning schedule), 0 for playback; `seed`: plant, regressor
    /// and human noise; `config`: a dict of `ProtocolConfig` keys or a TOML path.
    #[new]
    #[pyo3(signature = (model, observer, dataset, intention, target, kind = "human", trial = 1, seed = 1, config = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        #[pyo3(from_py_with = arg::model)] model: Bound<'_, PyModel>,
        #[pyo3(from_py_with = arg::observer)] observer: Bound<'_, PyObserver>,
        #[pyo3(from_py_with = arg::dataset)] dataset: Bound<'_, PyDataset>,
        intention: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = arg::target)] target: String,
        #[pyo3(from_py_with = arg::kind)] kind: &'static str,
        #[pyo3(from_py_with = arg::trial)] trial: usize,
        #[pyo3(from_py_with = arg::seed)] seed: u64,
        config: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let (model, observer) = (model.get(), observer.get());
        let args = trial_args(
            model,
            observer,
            dataset.get(),
            intention,
            &target,
            kind,
            trial,
            seed,
            config,
        )?;
        let obs = Arc::clone(&observer.inner);
        let trial_obs = Arc::clone(&obs);
        let m = Arc::clone(&model.inner);
        let t = py
            .detach(move || Trial::new(&m, trial_obs, &args.primitives, args.spec, &args.cfg))
            .map_err(|e| value_err(e.to_string()))?;
        Ok(Self {
            trial: t,
            observer: obs,
            labels: model.inner.labels.clone(),
        })
    }

    /// One network step; a dict: `theta_net`, `theta_hat` (12 each, rad), `class_net`,
    /// `class_hat` (observer classes), `effort` (N m), `compliant` (arm joints in the compliant
    /// scheme), `human_force` (N), `regressed`.
    fn step<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = &mut self.trial;
        let r = py.detach(move || t.step()).map_err(rust_err)?;
        record_dict(py, &r)
    }

    /// `n` network steps, stacked into arrays (as `run_trial` returns them).
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        #[pyo3(from_py_with = arg::n)] n: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let t = &mut self.trial;
        let rs = py
            .detach(move || (0..n).map(|_| t.step()).collect::<Result<Vec<_>, _>>())
            .map_err(rust_err)?;
        records_dict(py, &rs)
    }

    /// Network steps taken.
    #[getter]
    fn steps_taken(&self) -> usize {
        self.trial.steps_taken()
    }

    /// The observer's class labels (the meaning of `class_net`, `class_hat`).
    #[getter]
    fn class_labels(&self) -> Vec<String> {
        self.observer.labels().to_vec()
    }

    /// The model's sequence labels.
    #[getter]
    fn model_labels(&self) -> Vec<String> {
        self.labels.clone()
    }
}

/// Runs one whole trial of `steps` network steps (default: the config's, 300) as
/// `cargo xtask protocol` runs each of its trials; returns the stacked records.
#[pyfunction(name = "run_trial")]
#[pyo3(signature = (model, observer, dataset, intention, target, kind = "human", trial = 1, seed = 1, config = None, steps = None))]
#[allow(clippy::too_many_arguments)]
pub fn run_trial_py<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = arg::model)] model: Bound<'py, PyModel>,
    #[pyo3(from_py_with = arg::observer)] observer: Bound<'py, PyObserver>,
    #[pyo3(from_py_with = arg::dataset)] dataset: Bound<'py, PyDataset>,
    intention: &Bound<'py, PyAny>,
    #[pyo3(from_py_with = arg::target)] target: String,
    #[pyo3(from_py_with = arg::kind)] kind: &'static str,
    #[pyo3(from_py_with = arg::trial)] trial: usize,
    #[pyo3(from_py_with = arg::seed)] seed: u64,
    config: Option<&Bound<'py, PyAny>>,
    #[pyo3(from_py_with = arg::steps_or_none)] steps: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let (model, observer) = (model.get(), observer.get());
    let mut args = trial_args(
        model,
        observer,
        dataset.get(),
        intention,
        &target,
        kind,
        trial,
        seed,
        config,
    )?;
    if let Some(s) = steps {
        args.cfg.steps = s;
        args.cfg.validate().map_err(|e| value_err(e.to_string()))?;
    }
    let m = Arc::clone(&model.inner);
    let obs = Arc::clone(&observer.inner);
    let rs = py
        .detach(move || run_trial(&m, &obs, &args.primitives, args.spec, &args.cfg))
        .map_err(rust_err)?;
    records_dict(py, &rs)
}
