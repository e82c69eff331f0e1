//! Conversions between Python and Rust: numpy arrays in and out, JSON-shaped dicts, and the
//! mapping of Rust errors to Python exceptions.

use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn};
use pyo3::exceptions::{
    PyException, PyFileNotFoundError, PyOSError, PyPermissionError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::PyString;

use crate::arg::describe;

pyo3::create_exception!(
    pvrnn_hri,
    PvrnnError,
    PyException,
    "An error of the pvrnn-hri Rust core that is neither a bad argument (ValueError, \
     TypeError) nor a file-system error (OSError); the message is the Rust error's."
);

/// Maps a Rust error to a Python exception: `FileNotFoundError` / `PermissionError` /
/// `OSError` when an `std::io::Error` is in its source chain; `ValueError` when it is a bad
/// argument, i.e. a malformed config or a configuration value out of range (an
/// `hri_common::ConfigError` in the chain, or the `hri_sim::Error` variants of a config file,
/// a config value or an unknown profile); otherwise [`PvrnnError`]. The message is the Rust
/// error's `Display`, which names the file or key.
pub fn rust_err<E: std::error::Error + 'static>(e: E) -> PyErr {
    let msg = e.to_string();
    let mut src: Option<&(dyn std::error::Error + 'static)> = Some(&e);
    while let Some(s) = src {
        if let Some(io) = s.downcast_ref::<std::io::Error>() {
            return io_err(io.kind(), msg);
        }
        if s.is::<hri_common::ConfigError>()
            || matches!(
                s.downcast_ref::<hri_sim::Error>(),
                Some(
                    hri_sim::Error::Config { .. }
                        | hri_sim::Error::ConfigValue(_)
                        | hri_sim::Error::ConfigValueIn { .. }
                        | hri_sim::Error::Profile(_)
                )
            )
        {
            return value_err(msg);
        }
        src = s.source();
    }
    PvrnnError::new_err(msg)
}

/// The message of a Python exception without its type (`str(e)`; a `PyErr`'s `Display` is
/// `"ValueError: msg"`, which would double the prefix when wrapped in another exception).
pub fn py_msg(py: Python<'_>, e: &PyErr) -> String {
    e.value(py).to_string()
}

/// `e` with `suffix` appended to its message, of the same exception type.
pub fn with_suffix(py: Python<'_>, e: PyErr, suffix: &str) -> PyErr {
    PyErr::from_type(e.get_type(py), format!("{}{suffix}", py_msg(py, &e)))
}

/// The Python exception of an I/O error kind.
pub fn io_err(kind: std::io::ErrorKind, msg: String) -> PyErr {
    match kind {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
        _ => PyOSError::new_err(msg),
    }
}

/// `msg` on one line: a parser's line breaks (toml's "...\nin `key`") become spaces.
pub fn one_line(msg: &str) -> String {
    msg.split_whitespace().collect::<Vec<_>>().join(" ")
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
    if obj.is_none() {
        return Err(value_err(format!(
            "{name}: expected an array of shape {}, got None",
            shape_text(shape)
        )));
    }
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|e| {
        value_err(format!(
            "{name}: expected an array of numbers of shape {}, got {}: {}",
            shape_text(shape),
            describe(obj),
            py_msg(obj.py(), &e)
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
        let got_text = if got.is_empty() {
            format!("a scalar {}", describe(obj))
        } else {
            let dims: Vec<Option<usize>> = got.iter().map(|&g| Some(g)).collect();
            format!("shape {}", shape_text(&dims))
        };
        return Err(value_err(format!(
            "{name}: expected shape {}, got {got_text}",
            shape_text(shape)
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

/// A Python dict (or other JSON-serialisable object) deserialised into `T`; unknown keys and
/// wrong types are a `ValueError` naming `what` and the key (`train config: train.seed: must
/// be >= 0, got -1`). The dict is written as indented JSON (one key per line), so the line of
/// serde's error gives the key ([`json_path_at`]).
pub fn from_py<T: serde::de::DeserializeOwned>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<T> {
    let py = obj.py();
    let kwargs = pyo3::types::PyDict::new(py);
    kwargs.set_item("indent", 1)?;
    let text: String = py
        .import("json")?
        .call_method("dumps", (obj,), Some(&kwargs))
        .map_err(|e| value_err(format!("{what}: not JSON-serialisable: {}", py_msg(py, &e))))?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| value_err(format!("{what}: {}", json_error(&text, &e))))
}

/// serde_json's error `e` on `text` as `key: problem`: the position replaced by the key path,
/// and a negative integer where an unsigned one belongs said as such.
fn json_error(text: &str, e: &serde_json::Error) -> String {
    let full = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    let msg = full.strip_suffix(&suffix).unwrap_or(&full);
    let negative = msg
        .strip_prefix("invalid value: integer `-")
        .and_then(|r| r.split_once('`'))
        .filter(|(_, rest)| rest.starts_with(", expected u"))
        .map(|(digits, _)| format!("must be >= 0, got -{digits}"));
    let msg = negative.as_deref().unwrap_or(msg);
    if e.line() == 0 {
        return msg.to_string();
    }
    match json_path_at(text, e.line()) {
        p if p.is_empty() => msg.to_string(),
        p => format!("{p}: {msg}"),
    }
}

/// The key path (`train.epochs`, `network.layers[0].d`) of line `line` (1-based) of `text`,
/// JSON as `json.dumps(obj, indent=1)` writes it: one key or array element per line, each
/// closing bracket on a line of its own (whose path is its container's).
pub fn json_path_at(text: &str, line: usize) -> String {
    enum Frame {
        Obj(Option<String>),
        Arr(Option<usize>),
    }
    fn render(stack: &[Frame]) -> String {
        let mut out = String::new();
        for f in stack {
            match f {
                Frame::Obj(Some(k)) => {
                    if !out.is_empty() {
                        out.push('.');
                    }
                    out.push_str(k);
                }
                Frame::Arr(Some(i)) => out.push_str(&format!("[{i}]")),
                _ => {}
            }
        }
        out
    }
    let mut stack: Vec<Frame> = Vec::new();
    for (i, raw) in text.lines().enumerate().take(line) {
        let last = i + 1 == line;
        let s = raw.trim();
        if s.starts_with('}') || s.starts_with(']') {
            stack.pop();
            if last {
                return render(&stack);
            }
            continue;
        }
        let rest = match stack.last_mut() {
            Some(Frame::Obj(key)) => match json_key(s) {
                Some((k, rest)) => {
                    *key = Some(k);
                    rest
                }
                None => s,
            },
            Some(Frame::Arr(idx)) => {
                *idx = Some(idx.map_or(0, |i| i + 1));
                s
            }
            None => s,
        };
        if last {
            return render(&stack);
        }
        match rest.trim_end_matches(',') {
            "{" => stack.push(Frame::Obj(None)),
            "[" => stack.push(Frame::Arr(None)),
            _ => {}
        }
    }
    render(&stack)
}

/// The key at the start of the line `s` (`"key": value`) and what follows the colon.
fn json_key(s: &str) -> Option<(String, &str)> {
    let body = s.strip_prefix('"')?;
    let mut escaped = false;
    let end = body.char_indices().find_map(|(i, c)| {
        let close = c == '"' && !escaped;
        escaped = c == '\\' && !escaped;
        close.then_some(i)
    })?;
    let key: String = serde_json::from_str(&s[..end + 2]).ok()?;
    let rest = body[end + 1..].trim_start().strip_prefix(':')?.trim_start();
    Some((key, rest))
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
