//! Conversions between Python and Rust: numpy arrays in and out, JSON-shaped dicts, and the
//! mapping of Rust errors to Python exceptions.

use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn};
use pyo3::exceptions::{
    PyException, PyFileNotFoundError, PyOSError, PyPermissionError, PyTypeError, PyValueError,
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
/// `OSError` when an `std::io::Error` is in its source chain; `ValueError` when it is a
/// malformed config or a configuration value out of range (an `hri_common::ConfigError` in
/// the chain, or the `hri_sim::Error` variants of a config file, a config value or an unknown
/// profile), i.e. a bad argument;
/// otherwise [`PvrnnError`]. The message is the Rust error's `Display`, which names the file
/// or key.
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

/// How an argument of the wrong kind is reported: `None`, or its type and value
/// (`float 1.5`).
pub fn describe(obj: &Bound<'_, PyAny>) -> String {
    if obj.is_none() {
        return "None".into();
    }
    let ty = obj
        .get_type()
        .name()
        .map_or_else(|_| "object".into(), |n| n.to_string());
    let repr = obj.repr().map_or_else(|_| "?".into(), |r| r.to_string());
    let repr = if repr.chars().count() > 60 {
        format!("{}...", repr.chars().take(60).collect::<String>())
    } else {
        repr
    };
    format!("{ty} {repr}")
}

/// The largest value of an unsigned integer argument type.
pub trait UInt: TryFrom<u64> {
    /// `Self::MAX`, as `u64`.
    const MAX: u64;
}

impl UInt for u64 {
    const MAX: u64 = u64::MAX;
}

impl UInt for usize {
    const MAX: u64 = usize::MAX as u64;
}

/// A non-negative integer argument `name` that fits `T`: anything `operator.index` accepts
/// (`int`, numpy integers). A negative or too large value raises `ValueError` naming the
/// argument (`seed: must be >= 0, got -1`); a non-integer (a float, a str, `None`) raises
/// `TypeError` naming it (`seed: expected an int, got float 1.5`).
pub fn uint<T: UInt>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<T> {
    let idx = obj
        .py()
        .import("operator")?
        .call_method1("index", (obj,))
        .map_err(|_| {
            PyTypeError::new_err(format!("{name}: expected an int, got {}", describe(obj)))
        })?;
    if idx.lt(0)? {
        return Err(value_err(format!("{name}: must be >= 0, got {idx}")));
    }
    idx.extract::<u64>()
        .ok()
        .and_then(|v| T::try_from(v).ok())
        .ok_or_else(|| {
            value_err(format!(
                "{name}: {idx} is out of range: must be <= {}",
                T::MAX
            ))
        })
}

/// A `TypeError`: argument `name` is not `what` (`frame: expected a str, got int 3`).
pub fn type_err(name: &str, what: &str, obj: &Bound<'_, PyAny>) -> PyErr {
    PyTypeError::new_err(format!("{name}: expected {what}, got {}", describe(obj)))
}

/// The `#[pyo3(from_py_with = ...)]` extractors of the arguments, each named after its
/// argument, so that every error names it: a value of the wrong type raises `TypeError`
/// (`frame: expected a str, got int 3`), a value out of range or not among the choices
/// `ValueError` (`seed: must be >= 0, got -1`, `kind: 'robot': expected 'human' or
/// 'playback'`). (PyO3's own extraction errors name the argument only in a note, on Python >=
/// 3.11.)
pub mod arg {
    use std::path::PathBuf;

    use pyo3::prelude::*;

    use super::{type_err, uint, value_err};
    use crate::network::{PyDataset, PyModel};
    use crate::study::PyObserver;

    macro_rules! uint_args {
        ($($name:ident: $t:ty),* $(,)?) => {$(
            #[doc = concat!("The argument `", stringify!($name), "`, an int >= 0.")]
            pub fn $name(obj: &Bound<'_, PyAny>) -> PyResult<$t> {
                uint(obj, stringify!($name))
            }
        )*};
    }

    macro_rules! typed_args {
        ($($name:ident: $t:ty = $what:literal),* $(,)?) => {$(
            #[doc = concat!("The argument `", stringify!($name), "`, ", $what, ".")]
            pub fn $name(obj: &Bound<'_, PyAny>) -> PyResult<$t> {
                obj.extract::<$t>().map_err(|_| type_err(stringify!($name), $what, obj))
            }
        )*};
    }

    macro_rules! class_args {
        ($($name:ident: $t:ty = $what:literal),* $(,)?) => {$(
            #[doc = concat!("The argument `", stringify!($name), "`, ", $what, ".")]
            pub fn $name<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, $t>> {
                obj.cast::<$t>()
                    .map(|b| b.clone())
                    .map_err(|_| type_err(stringify!($name), $what, obj))
            }
        )*};
    }

    uint_args!(
        seed: u64,
        steps: usize,
        posterior_steps: usize,
        window: usize,
        iterations: usize,
        trial: usize,
        n: usize,
    );

    typed_args!(
        path: PathBuf = "a path (str or os.PathLike)",
        dir: PathBuf = "a directory path (str or os.PathLike)",
        out_dir: PathBuf = "a directory path (str or os.PathLike)",
        label: String = "a str (a sequence label)",
        target: String = "a str (a primitive label)",
        frame: String = "a str (a frame name)",
        w: f64 = "a float",
        alpha: f64 = "a float",
        latent: bool = "a bool",
        resume: bool = "a bool",
    );

    class_args!(
        model: PyModel = "a pvrnn_hri.Model",
        observer: PyObserver = "a pvrnn_hri.Observer",
        dataset: PyDataset = "a pvrnn_hri.Dataset",
    );

    /// The optional argument `steps` (`None`: the config's).
    pub fn steps_or_none(obj: &Bound<'_, PyAny>) -> PyResult<Option<usize>> {
        if obj.is_none() {
            return Ok(None);
        }
        uint(obj, "steps").map(Some)
    }

    /// One of `choices` for the argument `name` (`ValueError` listing them otherwise).
    pub fn choice(
        obj: &Bound<'_, PyAny>,
        name: &str,
        choices: &[&'static str],
    ) -> PyResult<&'static str> {
        let s: String = obj.extract().map_err(|_| type_err(name, "a str", obj))?;
        choices.iter().copied().find(|c| *c == s).ok_or_else(|| {
            let quoted: Vec<String> = choices.iter().map(|c| format!("'{c}'")).collect();
            let (last, first) = quoted.split_last().expect("choices");
            value_err(format!(
                "{name}: '{s}': expected {} or {last}",
                first.join(", ")
            ))
        })
    }

    /// The argument `er_pass`: `"spec"` or `"model"`.
    pub fn er_pass(obj: &Bound<'_, PyAny>) -> PyResult<&'static str> {
        choice(obj, "er_pass", &["spec", "model"])
    }

    /// The argument `kind`: `"human"` or `"playback"`.
    pub fn kind(obj: &Bound<'_, PyAny>) -> PyResult<&'static str> {
        choice(obj, "kind", &["human", "playback"])
    }

    /// The argument `profile`: `None` (the config's own `w`) or a profile name
    /// (`hri_sim::paper::profile_w`'s, or `hri_sim::train::CONFIGURED_W`).
    pub fn profile(obj: &Bound<'_, PyAny>) -> PyResult<Option<String>> {
        if obj.is_none() {
            return Ok(None);
        }
        let p: String = obj
            .extract()
            .map_err(|_| type_err("profile", "a str or None", obj))?;
        if p == hri_sim::train::CONFIGURED_W || hri_sim::paper::profile_w(&p).is_some() {
            return Ok(Some(p));
        }
        Err(value_err(format!(
            "profile: '{p}': expected 'rigid', 'mod' or 'flex' (or None: the config's own w)"
        )))
    }

    /// The argument `progress`: `None` or a callable `(epoch, total)`.
    pub fn progress<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Option<Bound<'py, PyAny>>> {
        if obj.is_none() {
            return Ok(None);
        }
        if !obj.is_callable() {
            return Err(type_err(
                "progress",
                "a callable (epoch, total) or None",
                obj,
            ));
        }
        Ok(Some(obj.clone()))
    }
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
