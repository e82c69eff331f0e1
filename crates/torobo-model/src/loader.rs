//! URDF (urdf-rs) to [`Model`]: what a roboticist's file contains, or an error naming the file,
//! the link or joint, and the reason.
//!
//! Steps: visuals, collisions and materials are dropped before parsing (they do not enter the
//! dynamics, and urdf-rs refuses some of them, e.g. a `<texture/>` without a file name); the
//! joints named in [`UrdfOptions::locked`] (and their `<mimic>` followers) become fixed joints at
//! the position given; fixed joints are merged into their parent body; bodies are ordered parent
//! before child; axes, limits, masses and inertias are checked; every joint frame is rotated so
//! that its axis is the local z axis; `<mimic>` followers get their leader's coordinate. The q
//! vector follows the document order of the independent movable joints.

use std::collections::HashMap;

use nalgebra::{Rotation3, SymmetricEigen, Unit};

use crate::data::Data;
use crate::error::ModelError;
use crate::kind::JointKind;
use crate::model::{Frame, Mimic, Model, G0, WORLD};
use crate::spatial::{Inertia, Se3, SignedPerm, M3, V3};

/// Options of [`Model::from_urdf_str_with`] and [`Model::from_urdf_file_with`].
///
/// ```
/// # use torobo_model::{Model, UrdfOptions};
/// let opts = UrdfOptions::default().lock("panda_finger_joint1", 0.0);
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/panda/panda.urdf");
/// let panda = Model::from_urdf_file_with(path, &opts).unwrap();
/// assert_eq!(panda.nq(), 7); // the mimicking finger_joint2 is locked with its leader
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UrdfOptions {
    /// How strictly the inertias of moving links are checked ([`InertiaCheck::Physical`] by
    /// default).
    pub inertia: InertiaCheck,
    /// Joints locked at a position (rad, or m for prismatic joints), as Pinocchio's
    /// `buildReducedModel`: each becomes a fixed joint before any check, so its limits,
    /// inertias and type no longer matter beyond the position being within its limits. A
    /// locked `<mimic>` leader locks its followers at `multiplier value + offset`; locking a
    /// follower alone is refused (lock its leader).
    pub locked: Vec<(String, f64)>,
}

/// How strictly [`Model::from_urdf_str_with`] checks the inertia tensor of each moving link
/// (links welded to the world never enter the dynamics: only their mass is checked, finite and
/// at least 0). Every mode refuses a negative or non-finite mass and a non-finite tensor;
/// [`InertiaCheck::Physical`] also a model whose joint-space inertia is not positive definite.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum InertiaCheck {
    /// Refuse a tensor (about the centre of mass) that is not positive semi-definite or whose
    /// principal moments violate the triangle inequality `I1 + I2 >= I3`, beyond a relative
    /// round-off of 1e-6 of the largest principal moment plus 1e-12 kg m^2: no mass
    /// distribution has it.
    #[default]
    Physical,
    /// Accept any finite symmetric tensor and a joint-space inertia that is singular or
    /// indefinite, as Pinocchio does (many published URDFs carry CAD or placeholder inertias
    /// that violate the triangle inequality, or massless finger links). Kinematics, RNEA,
    /// gravity and CRBA are defined for such a model; ABA is not (it divides by a zero pivot, as
    /// Pinocchio's does), and [`crate::Plant::new`] refuses it (`SingularInertia`).
    Lenient,
}

impl UrdfOptions {
    /// These options with the inertia check `mode`.
    pub fn inertia(mut self, mode: InertiaCheck) -> Self {
        self.inertia = mode;
        self
    }

    /// These options with `joint` locked at `value`.
    pub fn lock(mut self, joint: impl Into<String>, value: f64) -> Self {
        self.locked.push((joint.into(), value));
        self
    }
}

/// Relative tolerance of the inertia checks (URDF inertias are printed with about 6
/// significant digits: a rank-deficient tensor may show eigenvalues of -1e-7 of its largest).
const INERTIA_TOL: f64 = 1e-6;
/// Absolute tolerance, kg m^2: a tensor this small is zero for the dynamics (1 g at 1 mm is
/// 1e-9).
const INERTIA_ABS_TOL: f64 = 1e-12;

/// Relative pivot below which the mass matrix counts as singular (exactly massless subtrees
/// give pivots of round-off size, about 1e-16 of the diagonal).
const SINGULAR_TOL: f64 = 1e-12;

/// Parse URDF text, visuals, collisions and top-level materials removed first.
pub(crate) fn parse(urdf: &str, file: &str) -> Result<urdf_rs::Robot, ModelError> {
    let perr = |msg: String| ModelError::Parse {
        file: file.to_string(),
        msg,
    };
    let mut root: xml::Element = urdf.parse().map_err(|e| perr(format!("{e}")))?;
    if root.name != "robot" {
        return Err(perr(format!(
            "the root element is <{}>, not <robot>",
            root.name
        )));
    }
    let children = std::mem::take(&mut root.children);
    for c in children {
        if let xml::Xml::ElementNode(mut e) = c {
            match e.name.as_str() {
                "link" => {
                    e.children.retain(|k| match k {
                        xml::Xml::ElementNode(k) => k.name != "visual" && k.name != "collision",
                        _ => false,
                    });
                    root.children.push(xml::Xml::ElementNode(e));
                }
                "joint" => root.children.push(xml::Xml::ElementNode(e)),
                _ => {}
            }
        }
    }
    urdf_rs::read_from_string(&root.to_string()).map_err(|e| perr(e.to_string()))
}

/// A URDF joint's kind after locking.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Kind {
    Fixed,
    Revolute,
    Continuous,
    Prismatic,
}

impl Kind {
    fn joint_kind(self) -> JointKind {
        match self {
            Kind::Prismatic => JointKind::Prismatic,
            _ => JointKind::Revolute,
        }
    }
}

/// One URDF joint as the builder sees it.
struct Joint<'a> {
    src: &'a urdf_rs::Joint,
    kind: Kind,
    /// Joint origin in the parent link (a locked joint's motion included).
    origin: Se3,
    /// Unit axis (movable joints).
    axis: V3,
}

struct Edge {
    joint: usize,
    child: usize,
}

/// The kind of a URDF joint, or why it cannot be a joint of this model.
fn kind_of(j: &urdf_rs::Joint) -> Result<Kind, &'static str> {
    use urdf_rs::JointType as JT;
    match j.joint_type {
        JT::Revolute => Ok(Kind::Revolute),
        JT::Continuous => Ok(Kind::Continuous),
        JT::Prismatic => Ok(Kind::Prismatic),
        JT::Fixed => Ok(Kind::Fixed),
        JT::Floating => Err(
            "a floating (6-dof) joint: the models are fixed-base chains of revolute, continuous \
             and prismatic joints (no free-flyer root)",
        ),
        JT::Planar => Err(
            "a planar (3-dof) joint: the models support 1-dof joints only (revolute, continuous, \
             prismatic)",
        ),
        JT::Spherical => Err(
            "a spherical (3-dof) joint: the models support 1-dof joints only (revolute, \
             continuous, prismatic)",
        ),
    }
}

/// Unit axis of a URDF joint.
fn unit_axis(j: &urdf_rs::Joint, file: &str) -> Result<V3, ModelError> {
    let a = j.axis.xyz.0;
    let v = V3::new(a[0], a[1], a[2]);
    let n = v.norm();
    if !(n.is_finite() && n > 1e-9) {
        return Err(ModelError::BadAxis {
            file: file.to_string(),
            joint: j.name.clone(),
            axis: a,
        });
    }
    Ok(v / n)
}

/// The motion of a 1-dof joint at position `x` about or along the unit `axis`.
fn joint_motion(kind: Kind, axis: &V3, x: f64) -> Se3 {
    if kind == Kind::Prismatic {
        Se3 {
            rot: M3::identity(),
            trans: axis * x,
        }
    } else {
        let r = Rotation3::from_axis_angle(&Unit::new_unchecked(*axis), x);
        Se3 {
            rot: *r.matrix(),
            trans: V3::zeros(),
        }
    }
}

/// `(multiplier, offset)` of a URDF mimic (defaults 1 and 0).
fn mimic_coefficients(m: &urdf_rs::Mimic) -> (f64, f64) {
    (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0))
}

/// Turn the locked joints (and their mimic followers) into fixed joints.
fn apply_locks(
    joints: &mut [Joint],
    index: &HashMap<&str, usize>,
    options: &UrdfOptions,
    file: &str,
) -> Result<(), ModelError> {
    let err = |joint: &str, msg: String| ModelError::Lock {
        file: file.to_string(),
        joint: joint.to_string(),
        msg,
    };
    let mut value: Vec<Option<f64>> = vec![None; joints.len()];
    for (name, x) in &options.locked {
        let ji = *index
            .get(name.as_str())
            .ok_or_else(|| ModelError::UnknownJoint {
                file: format!("{file} (locked joints)"),
                joint: name.clone(),
            })?;
        let j = &joints[ji];
        if let Some(m) = &j.src.mimic {
            if j.kind != Kind::Fixed {
                return Err(err(
                    name,
                    format!(
                        "it mimics '{}': lock that joint instead (its followers follow)",
                        m.joint
                    ),
                ));
            }
        }
        let msg = match j.kind {
            Kind::Fixed => Some("it is not a movable 1-dof joint".to_string()),
            _ if !x.is_finite() => Some(format!("the position {x} is not finite")),
            Kind::Revolute | Kind::Prismatic
                if !(j.src.limit.lower <= *x && *x <= j.src.limit.upper) =>
            {
                Some(format!(
                    "the position {x} is outside its limits {} .. {}",
                    j.src.limit.lower, j.src.limit.upper
                ))
            }
            _ => None,
        };
        if let Some(msg) = msg {
            return Err(err(name, msg));
        }
        if value[ji].replace(*x).is_some() {
            return Err(err(name, "it is locked twice".into()));
        }
    }
    // followers of locked joints, transitively (a chain of mimics is at most as long as the
    // joint list)
    for _ in 0..joints.len() {
        let mut changed = false;
        for ji in 0..joints.len() {
            let Some(m) = &joints[ji].src.mimic else {
                continue;
            };
            if value[ji].is_some() || joints[ji].kind == Kind::Fixed {
                continue;
            }
            if let Some(&li) = index.get(m.joint.as_str()) {
                if let Some(xl) = value[li] {
                    let (k, o) = mimic_coefficients(m);
                    value[ji] = Some(k * xl + o);
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    for (j, x) in joints.iter_mut().zip(value) {
        if let Some(x) = x {
            let axis = unit_axis(j.src, file)?;
            j.origin = j.origin.mul(&joint_motion(j.kind, &axis, x));
            j.kind = Kind::Fixed;
        }
    }
    Ok(())
}

/// Limits of a movable joint in q order: `(lower, upper, effort, velocity)`; a zero or absent
/// effort or velocity means "no limit given" (`+inf`).
fn limits(j: &Joint, file: &str) -> Result<(f64, f64, f64, f64), ModelError> {
    let l = &j.src.limit;
    let bad = |msg: String| ModelError::BadLimits {
        file: file.to_string(),
        joint: j.src.name.clone(),
        msg,
    };
    let unlimited = |x: f64| if x == 0.0 { f64::INFINITY } else { x };
    for (what, x) in [("effort", l.effort), ("velocity", l.velocity)] {
        if x.is_nan() || x < 0.0 {
            return Err(bad(format!("{what} {x} must be >= 0 (0: no limit)")));
        }
    }
    let (eff, vel) = (unlimited(l.effort), unlimited(l.velocity));
    if j.kind == Kind::Continuous {
        return Ok((f64::NEG_INFINITY, f64::INFINITY, eff, vel));
    }
    if l.lower.is_nan() || l.upper.is_nan() {
        return Err(bad(format!("limits {} .. {}", l.lower, l.upper)));
    }
    if l.lower > l.upper {
        return Err(bad(format!("lower {} > upper {}", l.lower, l.upper)));
    }
    Ok((l.lower, l.upper, eff, vel))
}

/// A link's mass and inertia tensor (about its centre of mass, in link axes), or why they are
/// refused: a negative or non-finite mass; with a `mode`, a non-finite tensor, and in
/// [`InertiaCheck::Physical`] one that is not positive semi-definite or whose principal
/// moments violate the triangle inequality (both beyond [`INERTIA_TOL`] relative plus
/// [`INERTIA_ABS_TOL`]). `mode = None`
/// (links welded to the world) checks the mass only.
fn check_inertia(
    link: &urdf_rs::Link,
    file: &str,
    mode: Option<InertiaCheck>,
) -> Result<(f64, M3), ModelError> {
    let m = link.inertial.mass.value;
    if !(m.is_finite() && m >= 0.0) {
        return Err(ModelError::BadMass {
            file: file.to_string(),
            link: link.name.clone(),
            mass: m,
        });
    }
    let it = &link.inertial.inertia;
    let i = M3::new(
        it.ixx, it.ixy, it.ixz, it.ixy, it.iyy, it.iyz, it.ixz, it.iyz, it.izz,
    );
    let bad = |reason: &'static str, ev: [f64; 3]| ModelError::BadInertia {
        file: file.to_string(),
        link: link.name.clone(),
        reason,
        eigenvalues: ev,
    };
    if mode.is_none() {
        return Ok((m, i));
    }
    if !i.iter().all(|x| x.is_finite()) {
        return Err(bad("not finite", [f64::NAN; 3]));
    }
    let o = Se3::from_xyz_rpy(link.inertial.origin.xyz.0, link.inertial.origin.rpy.0);
    let i_link = o.rot * i * o.rot.transpose();
    if mode == Some(InertiaCheck::Lenient) {
        return Ok((m, i_link));
    }
    let mut ev: [f64; 3] = SymmetricEigen::new(i).eigenvalues.into();
    ev.sort_by(f64::total_cmp);
    let tol = INERTIA_TOL * ev[2].abs().max(ev[0].abs()) + INERTIA_ABS_TOL;
    if ev[0] < -tol {
        return Err(bad("not positive semi-definite", ev));
    }
    if ev[0] + ev[1] < ev[2] - tol {
        return Err(bad(
            "its principal moments violate the triangle inequality (I1 + I2 >= I3)",
            ev,
        ));
    }
    Ok((m, i_link))
}

/// A follower's leader (joint index) with the composed multiplier and offset.
type Coupling = (usize, f64, f64);

/// The root of each joint's mimic chain with the composed `(multiplier, offset)`; `None` for
/// joints without mimic.
fn resolve_mimics(
    joints: &[Joint],
    index: &HashMap<&str, usize>,
    file: &str,
) -> Result<Vec<Option<Coupling>>, ModelError> {
    let err = |joint: &str, leader: &str, msg: &str| ModelError::Mimic {
        file: file.to_string(),
        joint: joint.to_string(),
        leader: leader.to_string(),
        msg: msg.to_string(),
    };
    let mut out = vec![None; joints.len()];
    for (ji, j) in joints.iter().enumerate() {
        if j.kind == Kind::Fixed {
            continue;
        }
        let (mut k, mut o, mut cur) = (1.0, 0.0, ji);
        let mut steps = 0;
        while let Some(m) = &joints[cur].src.mimic {
            let li = *index
                .get(m.joint.as_str())
                .ok_or_else(|| err(&j.src.name, &m.joint, "the leader does not exist"))?;
            if joints[li].kind == Kind::Fixed {
                return Err(err(
                    &j.src.name,
                    &m.joint,
                    "the leader is not a movable joint",
                ));
            }
            let (km, om) = mimic_coefficients(m);
            if !(km.is_finite() && om.is_finite()) {
                return Err(err(
                    &j.src.name,
                    &m.joint,
                    "multiplier and offset must be finite",
                ));
            }
            // q_cur = km q_li + om, and q_ji = k q_cur + o
            o += k * om;
            k *= km;
            cur = li;
            steps += 1;
            if steps > joints.len() {
                return Err(err(&j.src.name, &m.joint, "the mimic chain is a cycle"));
            }
        }
        if cur != ji {
            out[ji] = Some((cur, k, o));
        }
    }
    Ok(out)
}

/// Build the model of a parsed URDF (armature zero; [`Model::from_urdf_str_with`] adds it).
pub(crate) fn build(
    robot: &urdf_rs::Robot,
    file: &str,
    options: &UrdfOptions,
) -> Result<Model, ModelError> {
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
    let mut joint_idx: HashMap<&str, usize> = HashMap::new();
    let mut joints: Vec<Joint> = Vec::with_capacity(robot.joints.len());
    for (ji, j) in robot.joints.iter().enumerate() {
        if joint_idx.insert(j.name.as_str(), ji).is_some() {
            return Err(ModelError::Duplicate {
                file: f(),
                kind: "joint",
                name: j.name.clone(),
            });
        }
        // an unsupported type is refused after locking (a locked joint must be 1-dof anyway)
        let kind = kind_of(j).unwrap_or(Kind::Fixed);
        joints.push(Joint {
            src: j,
            kind,
            origin: Se3::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0),
            axis: V3::z(),
        });
    }
    for (name, _) in &options.locked {
        if let Some(&ji) = joint_idx.get(name.as_str()) {
            if let Err(reason) = kind_of(joints[ji].src) {
                return Err(ModelError::Lock {
                    file: f(),
                    joint: name.clone(),
                    msg: format!("it is {reason}"),
                });
            }
        }
    }
    apply_locks(&mut joints, &joint_idx, options, file)?;
    for j in &joints {
        if let Err(reason) = kind_of(j.src) {
            return Err(ModelError::UnsupportedJoint {
                file: f(),
                joint: j.src.name.clone(),
                kind: format!("{:?}", j.src.joint_type).to_lowercase(),
                reason,
            });
        }
    }
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<Edge>> = (0..robot.links.len()).map(|_| Vec::new()).collect();
    for ji in 0..joints.len() {
        let j = joints[ji].src;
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
        if joints[ji].kind != Kind::Fixed {
            joints[ji].axis = unit_axis(j, file)?;
        }
    }
    let mimic = resolve_mimics(&joints, &joint_idx, file)?;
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
        kind: Vec::new(),
        scale: Vec::new(),
        offset: Vec::new(),
        follower: Vec::new(),
        mimics: Vec::new(),
        general: false,
    };
    // q order: independent movable joints in document order.
    let mut q_of_joint: HashMap<usize, usize> = HashMap::new();
    for (ji, j) in joints.iter().enumerate() {
        if j.kind == Kind::Fixed {
            continue;
        }
        let (lo, hi, eff, vel) = limits(j, file)?;
        if let Some((leader, k, o)) = mimic[ji] {
            model.mimics.push(Mimic {
                joint: j.src.name.clone(),
                leader: joints[leader].src.name.clone(),
                multiplier: k,
                offset: o,
            });
            continue;
        }
        q_of_joint.insert(ji, model.joint_names.len());
        model.joint_names.push(j.src.name.clone());
        model.q_min.push(lo);
        model.q_max.push(hi);
        model.tau_max.push(eff);
        model.v_max.push(vel);
        model.armature.push(0.0);
    }
    // Depth-first traversal from the root; parent before child. Stack of (link, body it
    // belongs to, placement of the link frame in that body).
    let mut visited = vec![false; robot.links.len()];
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
        let l = &robot.links[link];
        if body == WORLD {
            check_inertia(l, file, None)?;
        } else {
            let (m, i_link) = check_inertia(l, file, Some(options.inertia))?;
            let c = V3::from(l.inertial.origin.xyz.0);
            let li = Inertia::from_com(m, c, i_link).act(&link_in_body);
            model.inertia[body] = model.inertia[body].add(&li);
        }
        // push children in reverse so that the first child is processed first
        for e in children[link].iter().rev() {
            let j = &joints[e.joint];
            let joint_in_body = link_in_body.mul(&j.origin);
            if j.kind == Kind::Fixed {
                stack.push((e.child, body, joint_in_body));
                continue;
            }
            let ra = align_z(&Unit::new_unchecked(j.axis));
            let b = model.parent.len();
            model.parent.push(body);
            let (qi, k, o) = match mimic[e.joint] {
                Some((leader, k, o)) => (q_of_joint[&leader], k, o),
                None => (q_of_joint[&e.joint], 1.0, 0.0),
            };
            model.qidx.push(qi);
            model.scale.push(k);
            model.offset.push(o);
            model.follower.push(mimic[e.joint].is_some());
            model.kind.push(j.kind.joint_kind());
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
    if let Some(l) = (0..robot.links.len()).find(|&l| !visited[l]) {
        return Err(ModelError::Loop {
            file: f(),
            link: robot.links[l].name.clone(),
            root: robot.links[root].name.clone(),
        });
    }
    frames.sort_by_key(|(l, _)| *l);
    model.frames = frames.into_iter().map(|(_, fr)| fr).collect();
    model.general =
        !model.mimics.is_empty() || model.kind.iter().any(|k| *k != JointKind::Revolute);
    if !model.general {
        model.perm = model
            .placement
            .iter()
            .map(|p| SignedPerm::of(&p.rot))
            .collect();
    }
    Ok(model)
}

/// Refuse a model whose joint-space inertia is singular (a massless subtree, or joints that
/// move nothing but each other), naming the first joint (in q order) whose column depends on
/// the previous ones. Checked at one generic configuration within the limits: a mass matrix
/// singular there is singular almost everywhere.
pub(crate) fn check_mass_matrix(model: &Model, file: &str) -> Result<(), ModelError> {
    let n = model.nq();
    if n == 0 {
        return Ok(());
    }
    let q: Vec<f64> = (0..n)
        .map(|j| {
            let u = (0.3 + 0.618_033_988_749_895 * (j as f64 + 1.0)).fract();
            let (lo, hi) = (model.q_min[j], model.q_max[j]);
            if lo.is_finite() && hi.is_finite() {
                lo + (hi - lo) * u
            } else {
                (2.0 * u - 1.0).clamp(lo, hi)
            }
        })
        .collect();
    let mut data = Data::new(model);
    let mut m = crate::crba::crba(model, &mut data, &q).clone();
    if let Err(j) = crate::linalg::cholesky_in_place(&mut m, SINGULAR_TOL) {
        return Err(ModelError::SingularInertia {
            file: file.to_string(),
            joint: model.joint_names[j].clone(),
        });
    }
    Ok(())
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
