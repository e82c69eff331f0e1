//! The immutable robot model, loaded from URDF (urdf-rs) plus an armature sidecar (TOML).
//!
//! Loading merges fixed joints into their parent body, orders bodies parent before child, checks
//! axes, limits, masses and inertias, and rotates every joint frame so that its axis is the local
//! z axis (a revolute joint is then a plain rotation about z, which keeps the algorithms cheap).
//! The q vector follows the document order of the movable joints.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Rotation3, SymmetricEigen, Unit};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::ModelError;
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
    /// URDF joints, as the Torobo's): the algorithms then rotate by `P Rz(q)` without dense
    /// 3 x 3 products (crba; docs/performance.md).
    pub(crate) perm: Option<Vec<SignedPerm>>,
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
        Model::from_urdf_str(&urdf, arm.as_deref(), &file)
    }

    /// Build a model from URDF text and optional armature TOML (`[armature] "joint" = value`).
    /// `file` names the source in error messages.
    pub fn from_urdf_str(
        urdf: &str,
        armature_toml: Option<&str>,
        file: &str,
    ) -> Result<Model, ModelError> {
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| ModelError::Parse {
            file: file.to_string(),
            msg: e.to_string(),
        })?;
        let mut model = build(&robot, file)?;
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
            for b in 0..model.nq() {
                model.armature_b[b] = model.armature[model.qidx[b]];
            }
        }
        Ok(model)
    }

    /// Robot name from the URDF.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Number of joints (= length of q, v, tau).
    pub fn nq(&self) -> usize {
        self.joint_names.len()
    }
    /// Joint names in q order.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }
    /// Index in q of a joint.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_names.iter().position(|n| n == name)
    }
    /// Lower joint limits, rad.
    pub fn q_min(&self) -> &[f64] {
        &self.q_min
    }
    /// Upper joint limits, rad.
    pub fn q_max(&self) -> &[f64] {
        &self.q_max
    }
    /// Torque (effort) limits, N m.
    pub fn tau_max(&self) -> &[f64] {
        &self.tau_max
    }
    /// Velocity limits, rad/s.
    pub fn v_max(&self) -> &[f64] {
        &self.v_max
    }
    /// Armature (reflected rotor inertia) per joint, kg m^2.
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

    /// Body index of q index `j`.
    pub(crate) fn body_of_joint(&self, j: usize) -> usize {
        self.qidx.iter().position(|&q| q == j).unwrap_or(0)
    }

    /// A copy with a point mass `mass` rigidly attached at `point` (in the frame's coordinates).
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
            m.armature[m.qidx[b]] = m.armature_b[b];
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

struct Edge {
    joint: usize,
    child: usize,
}

fn build(robot: &urdf_rs::Robot, file: &str) -> Result<Model, ModelError> {
    use urdf_rs::JointType as JT;
    let f = || file.to_string();
    let mut link_idx: HashMap<&str, usize> = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_idx.insert(l.name.as_str(), i).is_some() {
            return Err(ModelError::Duplicate {
                file: f(),
                kind: "link",
                name: l.name.clone(),
            });
        }
    }
    let mut joint_seen: HashMap<&str, usize> = HashMap::new();
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<Edge>> = (0..robot.links.len()).map(|_| Vec::new()).collect();
    for (ji, j) in robot.joints.iter().enumerate() {
        if joint_seen.insert(j.name.as_str(), ji).is_some() {
            return Err(ModelError::Duplicate {
                file: f(),
                kind: "joint",
                name: j.name.clone(),
            });
        }
        match j.joint_type {
            JT::Revolute | JT::Continuous | JT::Fixed => {}
            ref other => {
                return Err(ModelError::UnsupportedJoint {
                    file: f(),
                    joint: j.name.clone(),
                    kind: format!("{other:?}").to_lowercase(),
                })
            }
        }
        let p = *link_idx
            .get(j.parent.link.as_str())
            .ok_or_else(|| ModelError::MissingLink {
                file: f(),
                joint: j.name.clone(),
                role: "parent",
                link: j.parent.link.clone(),
            })?;
        let c = *link_idx
            .get(j.child.link.as_str())
            .ok_or_else(|| ModelError::MissingLink {
                file: f(),
                joint: j.name.clone(),
                role: "child",
                link: j.child.link.clone(),
            })?;
        if let Some(prev) = parent_joint[c] {
            return Err(ModelError::MultipleParents {
                file: f(),
                link: j.child.link.clone(),
                first: robot.joints[prev].name.clone(),
                second: j.name.clone(),
            });
        }
        parent_joint[c] = Some(ji);
        children[p].push(Edge {
            joint: ji,
            child: c,
        });
        if j.joint_type != JT::Fixed {
            let a = j.axis.xyz.0;
            let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if !(n.is_finite() && n > 1e-9) {
                return Err(ModelError::BadAxis {
                    file: f(),
                    joint: j.name.clone(),
                    axis: a,
                });
            }
            if j.joint_type == JT::Revolute {
                let l = &j.limit;
                let msg = if !(l.lower.is_finite() && l.upper.is_finite()) {
                    Some(format!("non-finite limits {} .. {}", l.lower, l.upper))
                } else if l.lower > l.upper {
                    Some(format!("lower {} > upper {}", l.lower, l.upper))
                } else if l.effort.is_nan() || l.effort <= 0.0 {
                    Some(format!("effort {} must be > 0", l.effort))
                } else if l.velocity.is_nan() || l.velocity <= 0.0 {
                    Some(format!("velocity {} must be > 0", l.velocity))
                } else {
                    None
                };
                if let Some(msg) = msg {
                    return Err(ModelError::BadLimits {
                        file: f(),
                        joint: j.name.clone(),
                        msg,
                    });
                }
            }
        }
    }
    // Root: the one link that is nobody's child.
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    let root = match roots.as_slice() {
        [] => return Err(ModelError::NoRoot { file: f() }),
        [r] => *r,
        [a, b, ..] => {
            return Err(ModelError::MultipleRoots {
                file: f(),
                first: robot.links[*a].name.clone(),
                second: robot.links[*b].name.clone(),
            })
        }
    };
    // Masses and inertias of every link.
    let mut link_inertia: Vec<Inertia> = Vec::with_capacity(robot.links.len());
    for l in &robot.links {
        let m = l.inertial.mass.value;
        if !(m.is_finite() && m >= 0.0) {
            return Err(ModelError::BadMass {
                file: f(),
                link: l.name.clone(),
                mass: m,
            });
        }
        let it = &l.inertial.inertia;
        let i = M3::new(
            it.ixx, it.ixy, it.ixz, it.ixy, it.iyy, it.iyz, it.ixz, it.iyz, it.izz,
        );
        let all_zero = i.iter().all(|&x| x == 0.0);
        if m > 0.0 || !all_zero {
            let eig = SymmetricEigen::new(i).eigenvalues;
            let ev = [eig[0], eig[1], eig[2]];
            if !ev.iter().all(|e| e.is_finite() && *e > 0.0) {
                return Err(ModelError::BadInertia {
                    file: f(),
                    link: l.name.clone(),
                    eigenvalues: ev,
                });
            }
        }
        let o = Se3::from_xyz_rpy(l.inertial.origin.xyz.0, l.inertial.origin.rpy.0);
        let i_link = o.rot * i * o.rot.transpose();
        link_inertia.push(Inertia::from_com(m, o.trans, i_link));
    }

    // Depth-first traversal from the root; parent before child.
    let mut model = Model {
        name: robot.name.clone(),
        joint_names: Vec::new(),
        parent: Vec::new(),
        qidx: Vec::new(),
        placement: Vec::new(),
        inertia: Vec::new(),
        armature_b: Vec::new(),
        armature: Vec::new(),
        q_min: Vec::new(),
        q_max: Vec::new(),
        tau_max: Vec::new(),
        v_max: Vec::new(),
        frames: Vec::new(),
        gravity: V3::new(0.0, 0.0, -G0),
        perm: None,
    };
    // q order: movable joints in document order.
    let movable: Vec<usize> = (0..robot.joints.len())
        .filter(|&ji| robot.joints[ji].joint_type != JT::Fixed)
        .collect();
    let q_of_joint: HashMap<usize, usize> =
        movable.iter().enumerate().map(|(q, &ji)| (ji, q)).collect();
    for &ji in &movable {
        let j = &robot.joints[ji];
        model.joint_names.push(j.name.clone());
        let (lo, hi, eff, vel) = if j.joint_type == JT::Revolute {
            (
                j.limit.lower,
                j.limit.upper,
                j.limit.effort,
                j.limit.velocity,
            )
        } else {
            let pos = |x: f64| if x > 0.0 { x } else { f64::INFINITY };
            (
                f64::NEG_INFINITY,
                f64::INFINITY,
                pos(j.limit.effort),
                pos(j.limit.velocity),
            )
        };
        model.q_min.push(lo);
        model.q_max.push(hi);
        model.tau_max.push(eff);
        model.v_max.push(vel);
        model.armature.push(0.0);
    }
    let n = movable.len();
    model.parent = Vec::with_capacity(n);
    let mut visited = vec![false; robot.links.len()];
    // stack of (link, body it belongs to, placement of the link frame in that body)
    let mut stack: Vec<(usize, usize, Se3)> = vec![(root, WORLD, Se3::identity())];
    let mut frames: Vec<(usize, Frame)> = Vec::new();
    while let Some((link, body, link_in_body)) = stack.pop() {
        visited[link] = true;
        frames.push((
            link,
            Frame {
                name: robot.links[link].name.clone(),
                body: (body != WORLD).then_some(body),
                placement: link_in_body,
            },
        ));
        if body != WORLD {
            let li = link_inertia[link].act(&link_in_body);
            model.inertia[body] = model.inertia[body].add(&li);
        }
        // push children in reverse so that the first child is processed first
        for e in children[link].iter().rev() {
            let j = &robot.joints[e.joint];
            let origin = Se3::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
            let joint_in_body = link_in_body.mul(&origin);
            if j.joint_type == JT::Fixed {
                stack.push((e.child, body, joint_in_body));
            } else {
                let a = j.axis.xyz.0;
                let axis = Unit::new_normalize(V3::new(a[0], a[1], a[2]));
                let ra = align_z(&axis);
                let b = model.parent.len();
                model.parent.push(body);
                model.qidx.push(q_of_joint[&e.joint]);
                model.placement.push(Se3 {
                    rot: joint_in_body.rot * ra,
                    trans: joint_in_body.trans,
                });
                model.inertia.push(Inertia::zero());
                model.armature_b.push(0.0);
                stack.push((
                    e.child,
                    b,
                    Se3 {
                        rot: ra.transpose(),
                        trans: V3::zeros(),
                    },
                ));
            }
        }
    }
    if let Some(l) = (0..robot.links.len()).find(|&l| !visited[l]) {
        return Err(ModelError::Loop {
            file: f(),
            link: robot.links[l].name.clone(),
            root: robot.links[root].name.clone(),
        });
    }
    // Bodies were numbered when pushed; a DFS with a stack numbers a child after its parent.
    for b in 0..model.parent.len() {
        if model.inertia[b].m.is_nan() || model.inertia[b].m <= 0.0 {
            let name = frames
                .iter()
                .find(|(_, fr)| fr.body == Some(b) && fr.placement.trans == V3::zeros())
                .map(|(_, fr)| fr.name.clone())
                .unwrap_or_default();
            return Err(ModelError::BadMass {
                file: f(),
                link: name,
                mass: model.inertia[b].m,
            });
        }
    }
    frames.sort_by_key(|(l, _)| *l);
    model.frames = frames.into_iter().map(|(_, fr)| fr).collect();
    model.perm = model
        .placement
        .iter()
        .map(|p| SignedPerm::of(&p.rot))
        .collect();
    Ok(model)
}

/// A rotation whose z column is `axis` (identity when the axis is +z).
fn align_z(axis: &Unit<V3>) -> M3 {
    let z = V3::z();
    let d = axis.dot(&z);
    if d > 1.0 - 1e-12 {
        M3::identity()
    } else if d < -1.0 + 1e-12 {
        M3::from_diagonal(&V3::new(1.0, -1.0, -1.0))
    } else {
        let r = Rotation3::rotation_between(&z, axis).unwrap_or_else(Rotation3::identity);
        let mut m = *r.matrix();
        // snap round-off of axis-aligned cases to exact values
        for x in m.iter_mut() {
            for t in [-1.0, 0.0, 1.0] {
                if (*x - t).abs() < 1e-15 {
                    *x = t;
                }
            }
        }
        m
    }
}
