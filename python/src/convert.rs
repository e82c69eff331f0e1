//! Conversions between Python and Rust: numpy arrays in and out, JSON-shaped dicts, and the
//! mapping of Rust errors to Python exceptions.

use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn};
use pyo3::exceptions::{
    PyException, PyFileNotFoundError, PyOSError, PyPermissionError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::PyString;

pyo3::create_exception!(
    pvrnn_hri,
    PvrnnError,
    PyException,
    "An error of the pvrnn-hri Rust core that is neither a bad argument (ValueError) nor a \
     file-system error (OSError); the message is the Rust error's."
);

/// Maps a Rust error to a Python exception: `FileNotFoundError` / `PermissionError` /
/// `OSError` when an `std::io::Error` is in its source chain, otherwise [`PvrnnError`]. The
/// message is the Rust error's `Display`, which names the file or key.
pub fn rust_err<E: std::error::Error + 'static>(e: E) -> PyErr {
    let msg = e.to_string();
    let mut src: Option<&(dyn std::error::Error + 'static)> = Some(&e);
    while let Some(s) = src {
        if let Some(io) = s.downcast_ref::<std::io::Error>() {
            return io_err(io.kind(), msg);
        }
        src = s.source();
    }
    PvrnnError::new_err(msg)
}

/// The Python exception of an I/O error kind.
pub fn io_err(kind: std::io::ErrorKind, msg: String) -> PyErr {
    match kind {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
        _ => PyOSError::new_err(msg),
    }
}

/// A `ValueError` with `msg`.
pub fn value_err(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// Reads `obj` (anything `numpy.asarray(obj, dtype=float64)` accepts) as an array of shape
/// `shape` (`None` = any size in that dimension), rejecting other shapes and non-finite values
/// with a `ValueError` naming `name`. Returns the values in row-major order and the shape.
pub fn array_f64(
    obj: &Bound<'_, PyAny>,
    name: &str,
    shape: &[Option<usize>],
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let (values, got) = array_f64_any(obj, name, shape)?;
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(value_err(format!(
            "{name}: element {i} (row-major) is {}: every value must be finite",
            values[i]
        )));
    }
    Ok((values, got))
}

/// [`array_f64`] without the finiteness check (for inputs whose non-finite values the Rust
/// side handles itself, e.g. the controller's fault detection).
pub fn array_f64_any(
    obj: &Bound<'_, PyAny>,
    name: &str,
    shape: &[Option<usize>],
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|e| {
        value_err(format!(
            "{name}: expected an array of numbers of shape {}: {e}",
            shape_text(shape)
        ))
    })?;
    let view = arr.as_array();
    let got = view.shape().to_vec();
    let ok = got.len() == shape.len()
        && got
            .iter()
            .zip(shape)
            .all(|(g, s)| s.is_none_or(|s| s == *g));
    if !ok {
        return Err(value_err(format!(
            "{name}: expected shape {}, got {:?}",
            shape_text(shape),
            got
        )));
    }
    Ok((view.iter().copied().collect(), got))
}

/// [`array_f64`] for a vector of `len` values (any length when `None`).
pub fn vec_f64(obj: &Bound<'_, PyAny>, name: &str, len: Option<usize>) -> PyResult<Vec<f64>> {
    Ok(array_f64(obj, name, &[len])?.0)
}

fn shape_text(shape: &[Option<usize>]) -> String {
    let parts: Vec<String> = shape
        .iter()
        .map(|s| s.map_or("n".to_string(), |v| v.to_string()))
        .collect();
    if parts.len() == 1 {
        format!("({},)", parts[0])
    } else {
        format!("({})", parts.join(", "))
    }
}

/// A 1-d float64 array.
pub fn arr1<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    v.into_pyarray(py)
}

/// A 2-d float64 array of `rows x cols`, row-major `v`.
pub fn arr2<'py>(
    py: Python<'py>,
    v: Vec<f64>,
    rows: usize,
    cols: usize,
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_vec((rows, cols), v)
        .expect("rows x cols values")
        .into_pyarray(py)
}

/// A JSON value as a Python object (dicts, lists, floats, ints, strings) via `json.loads`.
pub fn json_to_py<'py>(py: Python<'py>, value: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(rust_err)?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Any serialisable Rust value as a Python object.
pub fn to_py<'py, T: serde::Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    json_to_py(py, &serde_json::to_value(value).map_err(rust_err)?)
}

/// A Python dict (or other JSON-serialisable object) deserialised into `T`; `what` names it in
/// the `ValueError` (unknown keys and wrong types are errors).
pub fn from_py<T: serde::de::DeserializeOwned>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<T> {
    let py = obj.py();
    let text: String = py
        .import("json")?
        .call_method1("dumps", (obj,))
        .map_err(|e| value_err(format!("{what}: not JSON-serialisable: {e}")))?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| value_err(format!("{what}: {e}")))
}

/// Whether `obj` is a `str` or an `os.PathLike`.
pub fn is_path(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    if obj.is_instance_of::<PyString>() {
        return Ok(true);
    }
    let os = obj.py().import("os")?;
    obj.is_instance(&os.getattr("PathLike")?)
}

/// Checks that the file `path` can be opened, raising `FileNotFoundError` / `OSError` naming it
/// (the config loaders of the crates report a missing file as a config error).
pub fn check_readable(path: &std::path::Path) -> PyResult<()> {
    std::fs::File::open(path)
        .map(|_| ())
        .map_err(|e| io_err(e.kind(), format!("{}: {e}", path.display())))
}
