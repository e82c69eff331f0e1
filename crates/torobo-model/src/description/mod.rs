//! A robot as the whole workspace sees it, in one place: its model (URDF and armature sidecar)
//! plus a small TOML beside the URDF (`robots/<name>/<name>.toml`) that says which joints the
//! network learns and in which order, their limits for the softmax code, the frames the human
//! holds, the plant's per-joint friction and sensor noise, and the controller's per-joint
//! thresholds and gains. docs/robots.md describes the file; the Torobo's is
//! [`RobotDescription::torobo`].
//!
//! The controller's values are kept as a TOML table in `hybrid-ctrl`'s format (per-joint keys
//! as lists in the network's order, `held_reference` in the held joints' q order): this crate
//! does not depend on the controller, which validates them when it is built.

mod error;

use std::path::Path;

use hri_common::JointSpec;
use serde::Deserialize;

pub use error::DescriptionError;

use crate::loader::UrdfOptions;
use crate::model::{FrameId, Model};
use crate::plant::PlantConfig;

/// The bundled Torobo description.
pub const TOROBO_DESCRIPTION: &str = include_str!("../../robots/torobo/torobo.toml");

/// The plant's per-joint keys (one value per joint of the robot, q order).
const PLANT_PER_JOINT: [&str; 3] = ["viscous", "coulomb", "torque_noise_std"];
/// The controller's per-joint key of the held joints.
const HELD_KEY: &str = "held_reference";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: String,
    urdf: String,
    learned: Vec<String>,
    #[serde(default)]
    hands: Vec<String>,
    #[serde(default)]
    lock: toml::Table,
    #[serde(default)]
    home: toml::Table,
    #[serde(default)]
    human: toml::Table,
    #[serde(default)]
    demonstrator: toml::Table,
    #[serde(default)]
    plant: toml::Table,
    #[serde(default)]
    controller: toml::Table,
    #[serde(default)]
    joints: toml::Table,
}

/// One learned joint: its q index and its limits for the softmax code, rad.
#[derive(Clone, Debug, PartialEq)]
pub struct LearnedJoint {
    /// The joint's name and the softmax code's limits (rad).
    pub spec: JointSpec,
    /// Index in q.
    pub index: usize,
}

/// A frame the simulated human holds (a wrist, a flange, a hand).
#[derive(Clone, Debug, PartialEq)]
pub struct Hand {
    /// The URDF link's name.
    pub name: String,
    /// Its frame in the model.
    pub frame: FrameId,
    /// The learned joints that move it (indices into the learned list, ascending): the
    /// learned joints on its chain from the root.
    pub arm: Vec<usize>,
}

/// One robot: model, learned joints, hands, plant and controller values (module docs).
#[derive(Clone, Debug)]
pub struct RobotDescription {
    name: String,
    file: String,
    urdf: Option<std::sync::Arc<str>>,
    model: Model,
    learned: Vec<LearnedJoint>,
    held: Vec<usize>,
    code_limits: (Vec<f64>, Vec<f64>),
    hands: Vec<Hand>,
    home: Vec<f64>,
    plant: PlantConfig,
    controller: toml::Table,
    human: toml::Table,
    demonstrator: toml::Table,
}

impl RobotDescription {
    /// The bundled Torobo (description and URDF compiled in; works from any cwd). Parsed once
    /// per process; later calls clone it.
    pub fn torobo() -> RobotDescription {
        static TOROBO: std::sync::OnceLock<RobotDescription> = std::sync::OnceLock::new();
        TOROBO
            .get_or_init(|| {
                Self::with_model(
                    TOROBO_DESCRIPTION,
                    Model::torobo(),
                    "robots/torobo/torobo.toml",
                )
                .expect("the bundled Torobo description is valid (checked by the tests)")
                .with_urdf_text(crate::TOROBO_URDF)
            })
            .clone()
    }

    /// Load a description file; its `urdf` is read relative to the file's directory (with the
    /// URDF's `<stem>.armature.toml` sidecar when present), the joints of `[lock]` locked at
    /// their values ([`UrdfOptions::lock`]).
    pub fn from_file(path: impl AsRef<Path>) -> Result<RobotDescription, DescriptionError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| DescriptionError::Io {
            file: file.clone(),
            msg: e.to_string(),
        })?;
        let parsed = parse(&text, &file)?;
        let urdf = path.parent().unwrap_or(Path::new(".")).join(&parsed.urdf);
        let options = lock_options(&parsed.lock, &file)?;
        let model_err = |source| DescriptionError::Model {
            file: file.clone(),
            source: Box::new(source),
        };
        let model = Model::from_urdf_file_with(&urdf, &options).map_err(model_err)?;
        let urdf_text = std::fs::read_to_string(&urdf).map_err(|e| DescriptionError::Io {
            file: urdf.display().to_string(),
            msg: e.to_string(),
        })?;
        Ok(Self::build(parsed, model, file)?.with_urdf_text(&urdf_text))
    }

    /// This description with the text of its URDF (for a recording's `/tf` tree and
    /// `/robot_description`).
    pub fn with_urdf_text(mut self, urdf: &str) -> RobotDescription {
        self.urdf = Some(urdf.into());
        self
    }

    /// A description from its TOML text and the model its `urdf` key names, built by the
    /// caller (with the joints of `[lock]` locked: a joint of `[lock]` that is still movable
    /// in `model` is an error); `file` names the text in errors. No URDF text (see
    /// [`RobotDescription::with_urdf_text`]).
    pub fn with_model(
        text: &str,
        model: Model,
        file: &str,
    ) -> Result<RobotDescription, DescriptionError> {
        Self::build(parse(text, file)?, model, file.to_string())
    }

    fn build(f: File, model: Model, file: String) -> Result<RobotDescription, DescriptionError> {
        let invalid = |key: String, joint: Option<&str>, why: String| DescriptionError::Invalid {
            file: file.clone(),
            key,
            joint: joint.map(str::to_string),
            why,
        };
        for name in f.lock.keys() {
            if model.joint_index(name).is_some() {
                return Err(invalid(
                    format!("lock.\"{name}\""),
                    Some(name),
                    "is still a movable joint of the model (build the model with the lock)".into(),
                ));
            }
        }
        let n = model.nq();
        let names = model.joint_names().to_vec();
        let mut learned_ix = Vec::with_capacity(f.learned.len());
        for (k, name) in f.learned.iter().enumerate() {
            let key = format!("learned[{k}]");
            let Some(j) = model.joint_index(name) else {
                return Err(invalid(
                    key,
                    Some(name),
                    "is not a movable joint of the URDF".into(),
                ));
            };
            if learned_ix.contains(&j) {
                return Err(invalid(key, Some(name), "is listed twice".into()));
            }
            learned_ix.push(j);
        }
        if learned_ix.is_empty() {
            return Err(invalid(
                "learned".into(),
                None,
                "must name at least one joint".into(),
            ));
        }
        let held: Vec<usize> = (0..n).filter(|j| !learned_ix.contains(j)).collect();

        let mut hands = Vec::with_capacity(f.hands.len());
        for (k, name) in f.hands.iter().enumerate() {
            let frame = model.frame_index(name).ok_or_else(|| {
                invalid(
                    format!("hands[{k}]"),
                    None,
                    format!("`{name}` is not a link of the URDF"),
                )
            })?;
            let mut arm = Vec::new();
            let mut body = model.frames()[frame.0].body;
            while let Some(b) = body {
                if let Some(k) = learned_ix.iter().position(|&j| j == model.qidx[b]) {
                    arm.push(k);
                }
                body = model.body_parent(b);
            }
            if arm.is_empty() {
                return Err(invalid(
                    format!("hands[{k}]"),
                    None,
                    format!("`{name}` is not moved by any learned joint"),
                ));
            }
            arm.sort_unstable();
            hands.push(Hand {
                name: name.clone(),
                frame,
                arm,
            });
        }

        // Per-joint sections: each names a joint; its keys are the plant's, `limits_deg`, or
        // the controller's (learned joints; `held_reference` for held joints).
        let mut sections: Vec<Option<&toml::Table>> = vec![None; n];
        for (name, v) in &f.joints {
            let key = format!("joints.\"{name}\"");
            let Some(j) = model.joint_index(name) else {
                return Err(invalid(
                    key,
                    Some(name),
                    "is not a movable joint of the URDF".into(),
                ));
            };
            let Some(t) = v.as_table() else {
                return Err(invalid(
                    key,
                    Some(name),
                    "must be a table of the joint's values".into(),
                ));
            };
            sections[j] = Some(t);
        }
        let number = |key: &str, j: usize, v: &toml::Value| -> Result<f64, DescriptionError> {
            v.as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    invalid(
                        key.to_string(),
                        Some(&names[j]),
                        format!("{v} is not a finite number"),
                    )
                })
        };

        // Limits of the softmax code: the URDF's unless the joint's section overrides them.
        let (mut code_lo, mut code_hi) = (model.q_min().to_vec(), model.q_max().to_vec());
        for j in 0..n {
            let Some(v) = sections[j].and_then(|t| t.get("limits_deg")) else {
                continue;
            };
            let key = format!("joints.\"{}\".limits_deg", names[j]);
            let pair = v.as_array().filter(|a| a.len() == 2).ok_or_else(|| {
                invalid(
                    key.clone(),
                    Some(&names[j]),
                    "must be [lower, upper] in degrees".into(),
                )
            })?;
            let (lo, hi) = (number(&key, j, &pair[0])?, number(&key, j, &pair[1])?);
            if lo >= hi {
                return Err(invalid(
                    key,
                    Some(&names[j]),
                    format!("lower {lo} must be below upper {hi}"),
                ));
            }
            code_lo[j] = lo.to_radians();
            code_hi[j] = hi.to_radians();
        }
        let learned: Vec<LearnedJoint> = learned_ix
            .iter()
            .map(|&j| LearnedJoint {
                spec: JointSpec {
                    name: names[j].clone(),
                    min: code_lo[j],
                    max: code_hi[j],
                },
                index: j,
            })
            .collect();

        // The home posture: `[home]`'s joints (inside the URDF's limits), the others at 0 clamped
        // into their limits.
        let mut home: Vec<f64> = (0..n)
            .map(|j| 0.0f64.clamp(model.q_min()[j], model.q_max()[j]))
            .collect();
        for (name, v) in &f.home {
            let key = format!("home.\"{name}\"");
            let Some(j) = model.joint_index(name) else {
                return Err(invalid(
                    key,
                    Some(name),
                    "is not a movable joint of the URDF".into(),
                ));
            };
            let x = number(&key, j, v)?;
            let (lo, hi) = (model.q_min()[j], model.q_max()[j]);
            if !(lo..=hi).contains(&x) {
                return Err(invalid(
                    key,
                    Some(name),
                    format!("{x} rad is outside the URDF's limits [{lo}, {hi}]"),
                ));
            }
            home[j] = x;
        }

        // The plant: its scalar keys from `[plant]`, each per-joint key from `[plant]` (a
        // number for every joint) and the joints' sections.
        let mut plant_table = f.plant.clone();
        for key in PLANT_PER_JOINT {
            let all = f.plant.get(key);
            let mut vals = Vec::with_capacity(n);
            for j in 0..n {
                let own = sections[j].and_then(|t| t.get(key));
                let v = match (own, all) {
                    (Some(v), _) => number(&format!("joints.\"{}\".{key}", names[j]), j, v)?,
                    (None, Some(v)) => number(&format!("plant.{key}"), j, v)?,
                    (None, None) => {
                        return Err(invalid(
                            format!("joints.\"{}\".{key}", names[j]),
                            Some(&names[j]),
                            format!(
                                "is missing (and `plant.{key}` gives no value for every joint)"
                            ),
                        ))
                    }
                };
                vals.push(toml::Value::Float(v));
            }
            plant_table.insert(key.to_string(), toml::Value::Array(vals));
        }
        let plant: PlantConfig =
            plant_table
                .try_into()
                .map_err(|e: toml::de::Error| DescriptionError::Toml {
                    file: file.clone(),
                    msg: format!("plant: {}", e.message()),
                })?;
        plant
            .validate_for(&model)
            .map_err(|source| DescriptionError::Plant {
                file: file.clone(),
                source,
            })?;

        // The controller: `[controller]` as given, with each per-joint key the joints'
        // sections carry turned into a list in the network's order (held joints: q order).
        let mut controller = f.controller.clone();
        let mut keys: Vec<&String> = Vec::new();
        for t in sections.iter().flatten() {
            for k in t.keys() {
                let skip = PLANT_PER_JOINT.contains(&k.as_str()) || k == "limits_deg";
                if !skip && !keys.contains(&k) {
                    keys.push(k);
                }
            }
        }
        for key in keys {
            let joints = if key == HELD_KEY { &held } else { &learned_ix };
            for j in 0..n {
                let has = sections[j].is_some_and(|t| t.contains_key(key));
                if has && !joints.contains(&j) {
                    let why = if key == HELD_KEY {
                        "is for held joints; this joint is learned"
                    } else {
                        "is a controller value of learned joints; this joint is held"
                    };
                    return Err(invalid(
                        format!("joints.\"{}\".{key}", names[j]),
                        Some(&names[j]),
                        why.into(),
                    ));
                }
            }
            let all = f.controller.get(key.as_str());
            let mut vals = Vec::with_capacity(joints.len());
            for &j in joints {
                let own = sections[j].and_then(|t| t.get(key.as_str()));
                let v = match (own, all) {
                    (Some(v), _) => number(&format!("joints.\"{}\".{key}", names[j]), j, v)?,
                    (None, Some(v)) => number(&format!("controller.{key}"), j, v)?,
                    (None, None) => {
                        return Err(invalid(
                            format!("joints.\"{}\".{key}", names[j]),
                            Some(&names[j]),
                            format!("is missing (other joints set it, and `controller.{key}` gives no value for every joint)"),
                        ))
                    }
                };
                vals.push(toml::Value::Float(v));
            }
            controller.insert(key.clone(), toml::Value::Array(vals));
        }

        Ok(RobotDescription {
            name: f.name,
            file,
            urdf: None,
            model,
            learned,
            held,
            code_limits: (code_lo, code_hi),
            hands,
            home,
            plant,
            controller,
            human: f.human,
            demonstrator: f.demonstrator,
        })
    }

    /// The robot's name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The description file (as given to the loader).
    pub fn file(&self) -> &str {
        &self.file
    }
    /// The URDF's text, when the description was loaded from files or is the bundled Torobo.
    pub fn urdf_text(&self) -> Option<&str> {
        self.urdf.as_deref()
    }
    /// The model (physics; the plant perturbs its own copy for the controller side).
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// Joints of the robot (q length).
    pub fn n_joints(&self) -> usize {
        self.model.nq()
    }
    /// Joints the network learns.
    pub fn n_learned(&self) -> usize {
        self.learned.len()
    }
    /// The learned joints, in the network's order.
    pub fn learned(&self) -> &[LearnedJoint] {
        &self.learned
    }
    /// q indices of the learned joints, in the network's order.
    pub fn learned_indices(&self) -> Vec<usize> {
        self.learned.iter().map(|l| l.index).collect()
    }
    /// The learned joints with the softmax code's limits (the network's joint table).
    pub fn learned_joints(&self) -> Vec<JointSpec> {
        self.learned.iter().map(|l| l.spec.clone()).collect()
    }
    /// Every joint's limits for the softmax code (lower, upper; rad, q order): the URDF's
    /// unless the description overrides them (the Torobo: NRL's table).
    pub fn code_limits(&self) -> (&[f64], &[f64]) {
        (&self.code_limits.0, &self.code_limits.1)
    }
    /// q indices of the joints the controller holds (not learned), ascending.
    pub fn held(&self) -> &[usize] {
        &self.held
    }
    /// The home posture (q order, rad): the `[home]` table's joints, the others at 0 clamped
    /// into the URDF's limits. Where a study starts that has no data to start from.
    pub fn home(&self) -> &[f64] {
        &self.home
    }
    /// The frames the simulated human holds.
    pub fn hands(&self) -> &[Hand] {
        &self.hands
    }
    /// The plant's configuration for this robot (seed 0).
    pub fn plant(&self) -> &PlantConfig {
        &self.plant
    }
    /// The simulated human's values on this robot (`[human]`, its config's format: e.g. the
    /// joint-space skill gains per joint of a hand's arm), validated where a protocol config is
    /// built.
    pub fn human_table(&self) -> &toml::Table {
        &self.human
    }
    /// The kinesthetic teacher's values on this robot (`[demonstrator]`, the simulated human's
    /// format, validated where a teaching config is built).
    pub fn demonstrator_table(&self) -> &toml::Table {
        &self.demonstrator
    }
    /// The controller's values, in `hybrid-ctrl`'s TOML format (module docs).
    pub fn controller_table(&self) -> &toml::Table {
        &self.controller
    }
    /// A learned posture (network order) placed in a full posture `q` (q order).
    pub fn scatter_learned(&self, learned: &[f64], q: &mut [f64]) {
        for (l, &x) in self.learned.iter().zip(learned) {
            q[l.index] = x;
        }
    }
    /// The learned joints' values (network order) of a full posture `q`.
    pub fn gather_learned(&self, q: &[f64], learned: &mut [f64]) {
        for (l, x) in self.learned.iter().zip(learned) {
            *x = q[l.index];
        }
    }
}

/// The loader's options of a `[lock]` table (`"joint" = position`, rad or m).
fn lock_options(lock: &toml::Table, file: &str) -> Result<UrdfOptions, DescriptionError> {
    let mut options = UrdfOptions::default();
    for (name, v) in lock {
        let x = v
            .as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .filter(|x| x.is_finite())
            .ok_or_else(|| DescriptionError::Invalid {
                file: file.to_string(),
                key: format!("lock.\"{name}\""),
                joint: Some(name.clone()),
                why: format!("{v} is not a finite number (the joint's position, rad or m)"),
            })?;
        options = options.lock(name.clone(), x);
    }
    Ok(options)
}

fn parse(text: &str, file: &str) -> Result<File, DescriptionError> {
    toml::from_str(text).map_err(|e| DescriptionError::Toml {
        file: file.to_string(),
        msg: e.to_string(),
    })
}
