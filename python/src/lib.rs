//! `pvrnn_hri._core`: the Python extension module of pvrnn-hri (PyO3, abi3 >= 3.9). It wraps
//! the public APIs of the workspace crates, numpy arrays in and out, the GIL released during
//! long Rust work; the pure-Python package `pvrnn_hri` re-exports it (`docs/python.md`).

#![warn(missing_docs)]

mod arg;
mod convert;
mod network;
mod robot;
mod study;

use pyo3::prelude::*;

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("PvrnnError", m.py().get_type::<convert::PvrnnError>())?;
    m.add_class::<network::PyModel>()?;
    m.add_class::<network::PyDataset>()?;
    m.add_class::<network::PyRegressor>()?;
    m.add_function(wrap_pyfunction!(network::train, m)?)?;
    m.add_class::<robot::PyRobot>()?;
    m.add_class::<robot::PyController>()?;
    m.add_class::<study::PyObserver>()?;
    m.add_class::<study::PyTrial>()?;
    m.add_function(wrap_pyfunction!(study::run_trial_py, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    let [rigid, moderate, flexible] =
        hri_sim::paper::Profile::ALL.map(hri_sim::paper::Profile::name);
    m.add("PROFILES", (rigid, moderate, flexible))?;
    Ok(())
}
