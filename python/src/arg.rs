//! Arguments from Python: the `#[pyo3(from_py_with = ...)]` extractors, each named after its
//! argument, so that every error names it: a value of the wrong type raises `TypeError`
//! (`frame: expected a str, got int 3`), a value out of range or not among the choices
//! `ValueError` (`seed: must be >= 0, got -1`, `kind: 'robot': expected 'human' or
//! 'playback'`). (PyO3's own extraction errors name the argument only in a note, on Python >=
//! 3.11.)

use std::path::PathBuf;

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;

use crate::convert::value_err;
use crate::network::{PyDataset, PyModel};
use crate::study::PyObserver;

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
        .map_err(|_| type_err(name, "an int", obj))?;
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
