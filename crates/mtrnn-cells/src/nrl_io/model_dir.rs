//! The model directory NRL's `save` writes and `load` reads (nrl-notes section 3.2): per layer
//! `L{k}_{w,b,au,al}_{p,m,v}.d`, per active joint `o{j}_{w,b}_{p,m,v}.d`, `epoch.d`. One line
//! per matrix, values comma-separated in Eigen's column-major order. Parameters are mapped by
//! name onto the project's tensors ([`crate::io::names`]; table in docs/nrl.md); `L0` is the
//! bottom layer (no `Wdh_bottom`), as the project's `layer0`.

use super::text::{join, parse_numbers, read_lines};
use super::{NrlError, NrlProps};
use crate::config::{GradientMode, LayerConfig, NetworkConfig, PriorMode};
use crate::io::names::{avar_tensors, param_tensors, TensorSpec};
use crate::network::{AVars, Network};
use pvrnn_core::{Real, SoftmaxCode};
use std::path::Path;

/// A scalar NRL text is read into and written from: parsed directly (no detour through
/// another type), written in its shortest round-trip form.
pub trait NrlScalar:
    Real + std::str::FromStr + std::fmt::Display + std::fmt::LowerExp + Copy
{
}
impl NrlScalar for f32 {}
impl NrlScalar for f64 {}

/// The lines of `L{k}_w_*.d`: NRL's name and the project's tensor, in NRL's order.
fn weight_lines(k: usize, n_layers: usize) -> Vec<(&'static str, &'static str)> {
    let mut v = vec![
        ("Wdh", "W_dd"),
        ("Wzh", "W_zd"),
        ("Wdup", "W_mu_p"),
        ("Wdlp", "W_sigma_p"),
        ("Wduq", "W_mu_q"),
        ("Wdlq", "W_sigma_q"),
    ];
    if k > 0 {
        v.push(("Wdh_bottom", "W_bu"));
    }
    if k + 1 < n_layers {
        v.push(("Wdh_top", "W_td"));
    }
    v
}

/// The lines of `L{k}_b_*.d`.
const BIAS_LINES: [(&str, &str); 5] = [
    ("Bh", "b_h"),
    ("Bup", "b_mu_p"),
    ("Blp", "b_sigma_p"),
    ("Buq", "b_mu_q"),
    ("Blq", "b_sigma_q"),
];

/// The project's network configuration of NRL properties: the layers of `d, z, t, w` (L0 the
/// bottom), NRL's two chains (`free-running`) and NRL's gradient (`nrl`).
pub fn network_config(props: &NrlProps) -> NetworkConfig {
    NetworkConfig {
        layers: (0..props.d.len())
            .map(|k| LayerConfig {
                d: props.d[k],
                z: props.z[k],
                tau: props.t[k],
                w: props.w[k],
            })
            .collect(),
        prior: PriorMode::FreeRunning,
        gradient: GradientMode::Nrl,
    }
}

/// NRL's unit count of a joint, `(int)ceil(range / dsoft)` in float (`Dataset.cpp`).
pub fn nrl_units(range_deg: f64, dsoft_deg: f64) -> usize {
    ((range_deg as f32) / (dsoft_deg as f32)).ceil() as usize
}

/// Checks that `code` has NRL's unit count for every joint (`ranges_deg`, `dsoft_deg`).
pub fn check_units(
    path: &Path,
    code: &SoftmaxCode,
    ranges_deg: &[f64],
    dsoft_deg: f64,
) -> Result<(), NrlError> {
    for (j, &r) in ranges_deg.iter().enumerate() {
        let (nrl, ours) = (nrl_units(r, dsoft_deg), code.group(j).len());
        if nrl != ours {
            return Err(NrlError::Mismatch {
                path: path.to_path_buf(),
                why: format!(
                    "joint {j} ({}): NRL gives ceil({r}/{dsoft_deg}) = {nrl} softmax units, the \
                     project's code {ours} (NRL needs at least 2; pick another dsoft)",
                    code.joints()[j].name
                ),
            });
        }
    }
    Ok(())
}

fn spec<'a>(specs: &'a [TensorSpec], name: &str) -> &'a TensorSpec {
    specs
        .iter()
        .find(|s| s.name == name)
        .unwrap_or_else(|| panic!("the naming map has no tensor {name}"))
}

/// `(rows, cols)` of a tensor (a vector is `n x 1`).
fn dims(s: &TensorSpec) -> (usize, usize) {
    (s.shape[0], s.shape.get(1).copied().unwrap_or(1))
}

/// Flat index of element `(r, c)` of a matrix or vector tensor.
fn at(s: &TensorSpec, r: usize, c: usize) -> usize {
    if s.shape.len() == 1 {
        s.flat_index(&[r])
    } else {
        s.flat_index(&[r, c])
    }
}

/// Reads the lines of `path`, which must number `expected`.
fn lines_of(path: &Path, expected: usize, what: &str) -> Result<Vec<String>, NrlError> {
    let lines = read_lines(path)?;
    if lines.len() != expected {
        return Err(NrlError::Lines {
            path: path.to_path_buf(),
            found: lines.len(),
            expected,
            what: what.into(),
        });
    }
    Ok(lines)
}

/// The `expected` numbers of line `i` (0-based) of `path`.
fn numbers<T: NrlScalar>(
    path: &Path,
    lines: &[String],
    i: usize,
    expected: usize,
    what: &str,
) -> Result<Vec<T>, NrlError> {
    let v = parse_numbers::<T>(path, i + 1, &lines[i], |x| x.to_f64_exact().is_finite())?;
    if v.len() != expected {
        return Err(NrlError::Count {
            path: path.to_path_buf(),
            line: i + 1,
            what: what.into(),
            found: v.len(),
            expected,
        });
    }
    Ok(v)
}

/// Reads NRL's values (`_p` files) of a model directory into the project's network and
/// adaptive variables: `config` and `code` from the properties ([`network_config`]), `prims`
/// primitives of `steps` steps. NRL's Adam moments (`_m`, `_v`) are not read: the project's
/// model file has no room for them. Every size is checked (NRL's own `load` does not).
pub fn read_model_dir<T: NrlScalar>(
    dir: &Path,
    config: NetworkConfig,
    code: SoftmaxCode,
    prims: usize,
    steps: usize,
) -> Result<(Network<T>, AVars<T>), NrlError> {
    let mut net = Network::<T>::zeros(config.clone(), code).map_err(|e| NrlError::Mismatch {
        path: dir.to_path_buf(),
        why: format!("network config: {e}"),
    })?;
    let specs = param_tensors(&config, net.layout());
    let nl = config.layers.len();
    let mut params = vec![T::zero(); net.layout().len];
    for k in 0..nl {
        for (file, names) in [("w", weight_lines(k, nl)), ("b", BIAS_LINES.to_vec())] {
            let path = dir.join(format!("L{k}_{file}_p.d"));
            let what: Vec<&str> = names.iter().map(|n| n.0).collect();
            let lines = lines_of(&path, names.len(), &what.join(", "))?;
            for (i, (nrl, ours)) in names.iter().enumerate() {
                let s = spec(&specs, &format!("layer{k}.{ours}"));
                let (rows, cols) = dims(s);
                let what = format!("{nrl} ({rows} x {cols}, column-major)");
                let v = numbers::<T>(&path, &lines, i, rows * cols, &what)?;
                for (n, x) in v.into_iter().enumerate() {
                    params[at(s, n % rows, n / rows)] = x;
                }
            }
        }
    }
    let wo = spec(&specs, "out.W_dx").clone();
    let bo = spec(&specs, "out.b_x").clone();
    let d0 = config.layers[0].d;
    for j in 0..net.code().n_joints() {
        let g = net.code().group(j);
        let n = g.len();
        let path = dir.join(format!("o{j}_w_p.d"));
        let lines = lines_of(&path, 1, "Wdo of one joint")?;
        let what = format!("Wdo[{j}] ({n} x {d0}, column-major)");
        for (i, x) in numbers::<T>(&path, &lines, 0, n * d0, &what)?
            .into_iter()
            .enumerate()
        {
            params[wo.flat_index(&[g.start + i % n, i / n])] = x;
        }
        let path = dir.join(format!("o{j}_b_p.d"));
        let lines = lines_of(&path, 1, "Bo of one joint")?;
        for (i, x) in numbers::<T>(&path, &lines, 0, n, &format!("Bo[{j}] ({n})"))?
            .into_iter()
            .enumerate()
        {
            params[bo.flat_index(&[g.start + i])] = x;
        }
    }
    net.params_mut().copy_from_slice(&params);
    let mut a = AVars::<T>::zeros(&config, prims, steps);
    let aspecs = avar_tensors(&config, &a.layout);
    for (k, l) in config.layers.iter().enumerate() {
        for (file, ours) in [("au", "a_mu"), ("al", "a_sigma")] {
            let path = dir.join(format!("L{k}_{file}_p.d"));
            let what = format!("{prims} primitives x {steps} steps, primitive-major");
            let lines = lines_of(&path, prims * steps, &what)?;
            let s = spec(&aspecs, &format!("a.layer{k}.{ours}"));
            for p in 0..prims {
                for t in 0..steps {
                    let i = p * steps + t;
                    let what = format!("{file} of primitive {p}, step {t} ({})", l.z);
                    for (r, x) in numbers::<T>(&path, &lines, i, l.z, &what)?
                        .into_iter()
                        .enumerate()
                    {
                        a.data[s.flat_index(&[p, t, r])] = x;
                    }
                }
            }
        }
    }
    Ok((net, a))
}

fn plain<T: NrlScalar>(x: T) -> bool {
    let a = x.to_f64_exact().abs();
    a == 0.0 || (1e-4..1e7).contains(&a)
}

fn write(path: &Path, lines: &[String]) -> Result<(), NrlError> {
    let mut s = lines.join("\n");
    s.push('\n');
    hri_common::write_atomic(path, s.as_bytes()).map_err(|source| NrlError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `net` and `a` as NRL's model directory `dir` (created if needed; every file atomic).
/// Values in their shortest round-trip form, so both NRL's `stof` and [`read_model_dir`] read
/// back the same numbers (not NRL's 6 digits). The Adam moments (`_m`, `_v`) are zeros (the
/// project keeps none in a model); `epoch.d` holds `epoch,loss`.
pub fn write_model_dir<T: NrlScalar>(
    dir: &Path,
    net: &Network<T>,
    a: &AVars<T>,
    epoch: u64,
    loss: f64,
) -> Result<(), NrlError> {
    std::fs::create_dir_all(dir).map_err(|source| NrlError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let config = net.config();
    let specs = param_tensors(config, net.layout());
    let p = net.params();
    let nl = config.layers.len();
    let colmajor = |s: &TensorSpec, rows: std::ops::Range<usize>, cols: usize| -> Vec<T> {
        let mut v = Vec::with_capacity(rows.len() * cols);
        for c in 0..cols {
            for r in rows.clone() {
                v.push(p[at(s, r, c)]);
            }
        }
        v
    };
    let emit = |name: String, lines: Vec<Vec<T>>| -> Result<(), NrlError> {
        let zeros: Vec<String> = lines
            .iter()
            .map(|l| join(&vec![T::zero(); l.len()], plain))
            .collect();
        let vals: Vec<String> = lines.iter().map(|l| join(l, plain)).collect();
        write(&dir.join(format!("{name}_p.d")), &vals)?;
        write(&dir.join(format!("{name}_m.d")), &zeros)?;
        write(&dir.join(format!("{name}_v.d")), &zeros)
    };
    for k in 0..nl {
        for (file, names) in [("w", weight_lines(k, nl)), ("b", BIAS_LINES.to_vec())] {
            let lines = names
                .iter()
                .map(|(_, ours)| {
                    let s = spec(&specs, &format!("layer{k}.{ours}"));
                    let (rows, cols) = dims(s);
                    colmajor(s, 0..rows, cols)
                })
                .collect();
            emit(format!("L{k}_{file}"), lines)?;
        }
        for (file, ours) in [("au", "a_mu"), ("al", "a_sigma")] {
            let aspecs = avar_tensors(config, &a.layout);
            let s = spec(&aspecs, &format!("a.layer{k}.{ours}"));
            let z = config.layers[k].z;
            let mut lines = Vec::new();
            for b in 0..a.layout.seqs {
                for t in 0..a.layout.steps {
                    lines.push((0..z).map(|r| a.data[s.flat_index(&[b, t, r])]).collect());
                }
            }
            emit(format!("L{k}_{file}"), lines)?;
        }
    }
    let wo = spec(&specs, "out.W_dx");
    let bo = spec(&specs, "out.b_x");
    let d0 = config.layers[0].d;
    for j in 0..net.code().n_joints() {
        let g = net.code().group(j);
        emit(format!("o{j}_w"), vec![colmajor(wo, g.clone(), d0)])?;
        emit(format!("o{j}_b"), vec![colmajor(bo, g, 1)])?;
    }
    hri_common::write_atomic(&dir.join("epoch.d"), format!("{epoch},{loss}").as_bytes()).map_err(
        |source| NrlError::Io {
            path: dir.join("epoch.d"),
            source,
        },
    )
}

/// The softmax code of NRL properties on their active joints, named `names` (one per active
/// joint): NRL's limits and `dsoft` in radians, its `sigma`; checked to give NRL's unit counts.
pub fn softmax_code(
    path: &Path,
    props: &NrlProps,
    names: &[String],
) -> Result<SoftmaxCode, NrlError> {
    let table = props.robot.limits_deg();
    let active = props.active_indices();
    if names.len() != active.len() {
        return Err(NrlError::Mismatch {
            path: path.to_path_buf(),
            why: format!(
                "{} joint names for {} active joints",
                names.len(),
                active.len()
            ),
        });
    }
    let joints = active
        .iter()
        .zip(names)
        .map(|(&j, name)| pvrnn_core::JointSpec {
            name: name.clone(),
            min: table[j].0.to_radians(),
            max: table[j].1.to_radians(),
        })
        .collect();
    let code = SoftmaxCode::new(joints, props.dsoft.to_radians(), props.sigma).map_err(|e| {
        NrlError::Mismatch {
            path: path.to_path_buf(),
            why: format!("softmax code: {e}"),
        }
    })?;
    let ranges: Vec<f64> = active.iter().map(|&j| table[j].1 - table[j].0).collect();
    check_units(path, &code, &ranges, props.dsoft)?;
    Ok(code)
}
