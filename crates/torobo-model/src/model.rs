//! The immutable robot model (Pinocchio's `Model`): bodies in topological order, their joints,
//! inertias and frames, and the joint limits in q order. Built from URDF by [`crate::loader`].

use std::collections::HashMap;
use std::path::Path;

use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::ModelError;
use crate::kind::JointKind;
use crate::loader::UrdfOptions;
use crate::spatial::{Inertia, Se3, SignedPerm, M3, V3};

/// The bundled Torobo URDF (spec section 1).
pub const TOROBO_URDF: &str = include_str!("../robots/torobo/torobo.urdf");
/// The bundled armature sidecar of the Torobo URDF.
pub const TOROBO_ARMATURE: &str = include_str!("../robots/torobo/torobo.armature.toml");

/// Standard gravity used by the vendor's validation targets, m/s^2.
pub const G0: f64 = 9.81;

/// Index of a frame (one per URDF link).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FrameId(pub usize);

/// A URDF link as a frame rigidly attached to a body (or to the world).
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Link name.
    pub name: String,
    /// The moving body it belongs to (`None`: fixed to the world).
    pub body: Option<usize>,
    /// Pose of the link frame in the body (joint) frame.
    pub placement: Se3,
}

/// Immutable kinematic and inertial description (Pinocchio's `Model`).
#[derive(Clone, Debug)]
pub struct Model {
    pub(crate) name: String,
    pub(crate) joint_names: Vec<String>,
    /// Parent body of each body, `usize::MAX` for the world.
    pub(crate) parent: Vec<usize>,
    /// Index in q of each body's joint.
    pub(crate) qidx: Vec<usize>,
    /// Joint frame at q = 0 in the parent body's joint frame (world for root bodies).
    pub(crate) placement: Vec<Se3>,
    /// Body inertia in its joint frame.
    pub(crate) inertia: Vec<Inertia>,
    /// Armature per body.
    pub(crate) armature_b: Vec<f64>,
    pub(crate) armature: Vec<f64>,
    pub(crate) q_min: Vec<f64>,
    pub(crate) q_max: Vec<f64>,
    pub(crate) tau_max: Vec<f64>,
    pub(crate) v_max: Vec<f64>,
    pub(crate) frames: Vec<Frame>,
    pub(crate) gravity: V3,
    /// Every placement's rotation as a signed permutation, when each is one (axis-aligned
    /// URDF joints, as the Torobo's) and every joint is revolute without mimic: the algorithms
    /// then rotate by `P Rz(q)` without dense 3 x 3 products (crba; docs/performance.md).
    pub(crate) perm: Option<Vec<SignedPerm>>,
    /// Kind of each body's joint.
    pub(crate) kind: Vec<JointKind>,
    /// Each body's joint position is `scale q[qidx] + offset` (1 and 0 except for `<mimic>`
    /// followers).
    pub(crate) scale: Vec<f64>,
    pub(crate) offset: Vec<f64>,
    /// Whether each body's joint mimics another (it has no coordinate of its own).
    pub(crate) follower: Vec<bool>,
    /// The mimic couplings, in document order.
    pub(crate) mimics: Vec<Mimic>,
    /// Some joint is prismatic or a mimic follower: the algorithms take their general path
    /// (revolute-only models keep the fast one).
    pub(crate) general: bool,
}

/// A URDF `<mimic>` coupling kept in the model: `q(joint) = multiplier q(leader) + offset`. The
/// follower has no coordinate of its own (it is not in [`Model::joint_names`]); the algorithms
/// see it through its leader (the Jacobians, torques and mass matrix are reduced accordingly).
#[derive(Clone, Debug, PartialEq)]
pub struct Mimic {
    /// The mimicking joint.
    pub joint: String,
    /// The independent joint it follows (a chain of mimics is resolved to its end).
    pub leader: String,
    /// Multiplier.
    pub multiplier: f64,
    /// Offset (rad or m).
    pub offset: f64,
}

/// `None` for the world in the parent array.
pub(crate) const WORLD: usize = usize::MAX;

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ArmatureFile {
    armature: HashMap<String, f64>,
}

/// The largest relative perturbation [`Model::perturbed`] applies (larger values are clamped
/// to it): factors stay in (0.5, 1.5), so the perturbed model is physical.
pub const MAX_PERTURBATION: f64 = 0.5;

impl Model {
    /// The bundled 16-joint Torobo (URDF and armature compiled in; works from any cwd). Parsed
    /// once per process; later calls clone it.
    pub fn torobo() -> Model {
        static TOROBO: std::sync::OnceLock<Model> = std::sync::OnceLock::new();
        TOROBO
            .get_or_init(|| {
                Model::from_urdf_str(TOROBO_URDF, Some(TOROBO_ARMATURE), "torobo.urdf")
                    .expect("the bundled Torobo URDF is valid (checked by the tests)")
            })
            .clone()
    }

    /// Load a URDF file; `<stem>.armature.toml` beside it is read when present.
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Model, ModelError> {
        Model::from_urdf_file_with(path, &UrdfOptions::default())
    }

    /// [`Model::from_urdf_file`] with loading options (e.g. joints locked at a position).
    pub fn from_urdf_file_with(
        path: impl AsRef<Path>,
        options: &UrdfOptions,
    ) -> Result<Model, ModelError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let urdf = std::fs::read_to_string(path).map_err(|e| ModelError::Io {
            file: file.clone(),
            msg: e.to_string(),
        })?;
        let arm_path = path.with_extension("armature.toml");
        let arm = if arm_path.exists() {
            Some(
                std::fs::read_to_string(&arm_path).map_err(|e| ModelError::Io {
                    file: arm_path.display().to_string(),
                    msg: e.to_string(),
                })?,
            )
        } else {
            None
        };
        Model::from_urdf_str_with(&urdf, arm.as_deref(), &file, options)
    }

    /// Build a model from URDF text and optional armature TOML (`[armature] "joint" = value`).
    /// `file` names the source in error messages.
    pub fn from_urdf_str(
        urdf: &str,
        armature_toml: Option<&str>,
        file: &str,
    ) -> Result<Model, ModelError> {
        Model::from_urdf_str_with(urdf, armature_toml, file, &UrdfOptions::default())
    }

    /// [`Model::from_urdf_str`] with loading options (e.g. joints locked at a position,
    /// [`UrdfOptions::lock`]).
    pub fn from_urdf_str_with(
        urdf: &str,
        armature_toml: Option<&str>,
        file: &str,
        options: &UrdfOptions,
    ) -> Result<Model, ModelError> {
        let robot = crate::loader::parse(urdf, file)?;
        let mut model = crate::loader::build(&robot, file, options)?;
        if let Some(text) = armature_toml {
            let arm_file = format!("{file} (armature)");
            let parsed: ArmatureFile =
                toml::from_str(text).map_err(|e| ModelError::ArmatureParse {
                    file: arm_file.clone(),
                    msg: e.to_string(),
                })?;
            let mut entries: Vec<_> = parsed.armature.into_iter().collect();
            entries.sort_by(|a, b| a.0.cmp(&b.0));
            for (name, value) in entries {
                let j = model
                    .joint_index(&name)
                    .ok_or_else(|| ModelError::UnknownJoint {
                        file: arm_file.clone(),
                        joint: name.clone(),
                    })?;
                if !(value.is_finite() && value >= 0.0) {
                    return Err(ModelError::BadValue {
                        file: arm_file,
                        key: name,
                        msg: format!("armature must be finite and >= 0, got {value}"),
                    });
                }
                model.armature[j] = value;
            }
            for b in 0..model.n_bodies() {
                if !model.follower[b] {
                    model.armature_b[b] = model.armature[model.qidx[b]];
                }
            }
        }
        if options.inertia == crate::loader::InertiaCheck::Physical {
            crate::loader::check_mass_matrix(&model, file)?;
        }
        Ok(model)
    }

    /// Robot name from the URDF.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Number of joints (= length of q, v, tau): the independent movable joints (fixed, locked
    /// and mimicking joints excluded).
    pub fn nq(&self) -> usize {
        self.joint_names.len()
    }
    /// Number of moving bodies (= `nq()` plus the mimic followers).
    pub fn n_bodies(&self) -> usize {
        self.parent.len()
    }
    /// Kind of the joint of q index `j`.
    pub fn joint_kind(&self, j: usize) -> JointKind {
        self.kind[self.body_of_joint(j)]
    }
    /// The `<mimic>` couplings the model keeps (their followers are not in q).
    pub fn mimics(&self) -> &[Mimic] {
        &self.mimics
    }
    /// Joint names in q order.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }
    /// Index in q of a joint.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_names.iter().position(|n| n == name)
    }
    /// Lower joint limits, rad (m for prismatic joints); `-inf` when none.
    pub fn q_min(&self) -> &[f64] {
        &self.q_min
    }
    /// Upper joint limits, rad (m); `+inf` when none.
    pub fn q_max(&self) -> &[f64] {
        &self.q_max
    }
    /// Torque (effort) limits, N m (N for prismatic joints); `+inf` where the URDF gives none
    /// or `effort="0"`.
    pub fn tau_max(&self) -> &[f64] {
        &self.tau_max
    }
    /// Velocity limits, rad/s (m/s); `+inf` where the URDF gives none or `velocity="0"`.
    pub fn v_max(&self) -> &[f64] {
        &self.v_max
    }
    /// Armature (reflected rotor inertia) per joint, kg m^2 (kg for prismatic joints).
    pub fn armature(&self) -> &[f64] {
        &self.armature
    }
    /// Gravity vector in the world frame.
    pub fn gravity(&self) -> V3 {
        self.gravity
    }
    /// A copy with another gravity vector.
    pub fn with_gravity(&self, g: V3) -> Model {
        let mut m = self.clone();
        m.gravity = g;
        m
    }
    /// All frames (one per URDF link).
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }
    /// Frame of a URDF link by name.
    pub fn frame_index(&self, name: &str) -> Option<FrameId> {
        self.frames.iter().position(|f| f.name == name).map(FrameId)
    }
    /// Frame by name, or an error naming it.
    pub fn frame(&self, name: &str) -> Result<FrameId, ModelError> {
        self.frame_index(name)
            .ok_or_else(|| ModelError::UnknownFrame(name.to_string()))
    }
    /// Total mass of the moving bodies, kg.
    pub fn total_mass(&self) -> f64 {
        self.inertia.iter().map(|i| i.m).sum()
    }
    /// Mass of the body that carries the joint of q index `j` (its child link plus merged links).
    pub fn body_mass(&self, j: usize) -> f64 {
        self.inertia[self.body_of_joint(j)].m
    }

    /// Body index of q index `j` (its own joint, not a follower's).
    pub(crate) fn body_of_joint(&self, j: usize) -> usize {
        (0..self.n_bodies())
            .position(|b| self.qidx[b] == j && !self.follower[b])
            .unwrap_or(0)
    }

    /// Kind of body `b`'s joint: a constant `Revolute` on the fast path (`G = false`).
    #[inline(always)]
    pub(crate) fn kind_of<const G: bool>(&self, b: usize) -> JointKind {
        if G {
            self.kind[b]
        } else {
            JointKind::Revolute
        }
    }

    /// Body `b`'s joint position from q (its leader's, for a mimic follower).
    #[inline(always)]
    pub(crate) fn position_of<const G: bool>(&self, b: usize, q: &[f64]) -> f64 {
        let x = q[self.qidx[b]];
        if G {
            self.scale[b] * x + self.offset[b]
        } else {
            x
        }
    }

    /// Body `b`'s joint velocity (or acceleration) from v (or a).
    #[inline(always)]
    pub(crate) fn rate_of<const G: bool>(&self, b: usize, v: &[f64]) -> f64 {
        let x = v[self.qidx[b]];
        if G {
            self.scale[b] * x
        } else {
            x
        }
    }

    /// A copy with a point mass `mass` rigidly attached at `point` (in the frame's coordinates);
    /// the mass must be finite and > 0 and the point finite.
    pub fn with_payload(&self, frame: FrameId, mass: f64, point: V3) -> Result<Model, ModelError> {
        let f = self
            .frames
            .get(frame.0)
            .ok_or_else(|| ModelError::UnknownFrame(format!("#{}", frame.0)))?;
        if !(mass.is_finite() && mass > 0.0) {
            return Err(ModelError::BadMass {
                file: "payload".into(),
                link: f.name.clone(),
                mass,
            });
        }
        if !point.iter().all(|v| v.is_finite()) {
            return Err(ModelError::BadPayloadPoint {
                link: f.name.clone(),
                point: [point.x, point.y, point.z],
            });
        }
        let mut m = self.clone();
        if let Some(b) = f.body {
            let p = f.placement.transform_point(&point);
            m.inertia[b] = m.inertia[b].add(&Inertia::from_com(mass, p, M3::zeros()));
        }
        Ok(m)
    }

    /// A copy whose inertial parameters are perturbed: each body's mass, centre-of-mass offset and
    /// rotational inertia about its centre of mass, and each armature, are scaled by independent
    /// factors `1 + U(-rel, rel)` drawn from a ChaCha8 generator seeded with `seed`
    /// (the controller's imperfect model, spec section 6).
    ///
    /// Never panics and never gives a physically impossible model: `|rel|` is clamped to
    /// [`MAX_PERTURBATION`] (a NaN `rel` counts as 0), so every factor lies in (0.5, 1.5) and
    /// masses, inertias and armatures stay positive.
    pub fn perturbed(&self, rel: f64, seed: u64) -> Model {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut m = self.clone();
        let rel = if rel.is_nan() {
            0.0
        } else {
            rel.abs().min(MAX_PERTURBATION)
        };
        let draw = |rng: &mut ChaCha8Rng| {
            if rel > 0.0 {
                1.0 + rng.random_range(-rel..rel)
            } else {
                1.0
            }
        };
        for b in 0..m.inertia.len() {
            let (sm, sc, si) = (draw(&mut rng), draw(&mut rng), draw(&mut rng));
            m.inertia[b] = m.inertia[b].perturbed(sm, sc, si);
            m.armature_b[b] *= draw(&mut rng);
            if !m.follower[b] {
                m.armature[m.qidx[b]] = m.armature_b[b];
            }
        }
        m
    }

    /// Parent body of each body (topological order), `None` for the world.
    pub fn body_parent(&self, b: usize) -> Option<usize> {
        let p = self.parent[b];
        (p != WORLD).then_some(p)
    }

    /// Frame placement as an isometry (pose of the link frame in its body's joint frame).
    pub fn frame_placement(&self, f: FrameId) -> Isometry3<f64> {
        self.frames[f.0].placement.to_isometry()
    }
}
