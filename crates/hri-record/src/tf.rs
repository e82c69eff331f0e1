//! The robot's transform tree: for every URDF joint (movable or fixed), the pose of its child
//! link in its parent link at a posture, from `torobo_model`'s forward kinematics, as a
//! `tf2_msgs/msg/TFMessage` (what `robot_state_publisher` publishes from `/joint_states`), and
//! the world positions of the link origins for drawing.

use std::path::Path;

use torobo_model::{forward_kinematics, Data, FrameId, Model};

use crate::msg::{Header, Quaternion, TFMessage, Time, Transform, TransformStamped, Vector3};
use crate::RecordError;

/// One URDF joint as an edge of the link tree.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Edge {
    /// Parent link name.
    pub parent: String,
    /// Child link name.
    pub child: String,
    /// Parent link frame in the model.
    pub parent_frame: FrameId,
    /// Child link frame in the model.
    pub child_frame: FrameId,
}

/// Forward kinematics of a model with its link tree; see the module docs. Built once, then
/// [`TfTree::update`] refills a preallocated message without allocating.
#[derive(Clone, Debug)]
pub struct TfTree {
    model: Model,
    data: Data,
    edges: Vec<Edge>,
    root: String,
    msg: TFMessage,
    urdf: String,
}

impl TfTree {
    /// The bundled Torobo and its URDF.
    pub fn torobo() -> Result<TfTree, RecordError> {
        TfTree::new(Model::torobo(), torobo_model::TOROBO_URDF)
    }

    /// The tree of a robot's description: its model and URDF text (the description must have
    /// been loaded from files, or be the bundled Torobo: one built on a caller's model has no
    /// URDF text, an error).
    pub fn for_robot(robot: &torobo_model::RobotDescription) -> Result<TfTree, RecordError> {
        let urdf = robot.urdf_text().ok_or_else(|| RecordError::Urdf {
            msg: format!(
                "the robot description {} has no URDF text (load it from its file)",
                robot.file()
            ),
        })?;
        TfTree::new(robot.model().clone(), urdf)
    }

    /// The tree of the robot a recording carries: its `/robot_description` URDF, the joints its
    /// first `/joint_states` message names kept movable and every other movable joint locked at 0
    /// (clamped into its limits; a `<mimic>` follower with its leader), inertias checked
    /// leniently (only the kinematics is used). `None` when the recording has no
    /// `/robot_description`. Errors name the file.
    pub fn from_recording(path: &Path, read_limit: u64) -> Result<Option<TfTree>, RecordError> {
        let r = crate::read::Recording::open_with_limit(path, read_limit)?;
        if !r
            .channels()?
            .iter()
            .any(|c| c.topic == "/robot_description")
        {
            return Ok(None);
        }
        let desc: Vec<(u64, crate::msg::StringMsg)> = r.messages("/robot_description")?;
        let Some((_, urdf)) = desc.into_iter().next() else {
            return Ok(None);
        };
        let states: Vec<(u64, crate::msg::JointState)> = r.messages("/joint_states")?;
        let named: Vec<String> = states
            .into_iter()
            .next()
            .map(|(_, m)| m.name)
            .unwrap_or_default();
        let err = |msg: String| RecordError::Content {
            path: path.to_path_buf(),
            msg,
        };
        let robot = urdf_rs::read_from_string(&urdf.data)
            .map_err(|e| err(format!("/robot_description: {e}")))?;
        let mut options =
            torobo_model::UrdfOptions::default().inertia(torobo_model::InertiaCheck::Lenient);
        for j in &robot.joints {
            let movable = !matches!(j.joint_type, urdf_rs::JointType::Fixed);
            if movable && j.mimic.is_none() && !named.contains(&j.name) {
                let (lo, hi) = (j.limit.lower, j.limit.upper);
                let at = if lo < hi { 0.0f64.clamp(lo, hi) } else { 0.0 };
                options = options.lock(j.name.clone(), at);
            }
        }
        let file = format!("{} (/robot_description)", path.display());
        let model = Model::from_urdf_str_with(&urdf.data, None, &file, &options)
            .map_err(|e| err(e.to_string()))?;
        TfTree::new(model, &urdf.data).map(Some)
    }

    /// The tree of `urdf` on `model` (which must have been built from the same URDF: every
    /// link of a joint must be a frame of the model).
    pub fn new(model: Model, urdf: &str) -> Result<TfTree, RecordError> {
        let robot = urdf_rs::read_from_string(urdf)
            .map_err(|e| RecordError::Urdf { msg: e.to_string() })?;
        let frame = |name: &str| {
            model.frame_index(name).ok_or_else(|| RecordError::Urdf {
                msg: format!("link '{name}' of the URDF is not a frame of the model"),
            })
        };
        let mut edges = Vec::with_capacity(robot.joints.len());
        for j in &robot.joints {
            edges.push(Edge {
                parent: j.parent.link.clone(),
                child: j.child.link.clone(),
                parent_frame: frame(&j.parent.link)?,
                child_frame: frame(&j.child.link)?,
            });
        }
        let root = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .find(|l| !edges.iter().any(|e| e.child == *l))
            .ok_or_else(|| RecordError::Urdf {
                msg: "the URDF's links have no root".into(),
            })?
            .to_string();
        let msg = TFMessage {
            transforms: edges
                .iter()
                .map(|e| TransformStamped {
                    header: Header {
                        stamp: Time::default(),
                        frame_id: e.parent.clone(),
                    },
                    child_frame_id: e.child.clone(),
                    transform: Transform::default(),
                })
                .collect(),
        };
        let data = Data::new(&model);
        Ok(TfTree {
            model,
            data,
            edges,
            root,
            msg,
            urdf: urdf.to_string(),
        })
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The URDF text (for `/robot_description`).
    pub fn urdf(&self) -> &str {
        &self.urdf
    }

    /// The root link (the frame every transform hangs from).
    pub fn root(&self) -> &str {
        &self.root
    }

    /// The edges, in URDF joint order.
    pub fn edges(&self) -> &[Edge] {
        &self.edges
    }

    fn check(&self, q: &[f64]) -> Result<(), RecordError> {
        if q.len() != self.model.nq() {
            return Err(RecordError::Posture {
                msg: format!(
                    "{} angles, the model has {} joints",
                    q.len(),
                    self.model.nq()
                ),
            });
        }
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(RecordError::Posture {
                msg: format!("angle {i} is {}", q[i]),
            });
        }
        Ok(())
    }

    /// The transforms at posture `q` (spec joint order, rad), stamped `stamp`.
    pub fn update(&mut self, q: &[f64], stamp: Time) -> Result<&TFMessage, RecordError> {
        self.check(q)?;
        forward_kinematics(&self.model, &mut self.data, q);
        for (e, t) in self.edges.iter().zip(self.msg.transforms.iter_mut()) {
            let p = self.data.frame_pose(&self.model, e.parent_frame);
            let c = self.data.frame_pose(&self.model, e.child_frame);
            let rel = p.inverse() * c;
            let tr = rel.translation.vector;
            let r = rel.rotation;
            t.header.stamp = stamp;
            t.transform = Transform {
                translation: Vector3 {
                    x: tr.x,
                    y: tr.y,
                    z: tr.z,
                },
                rotation: Quaternion {
                    x: r.i,
                    y: r.j,
                    z: r.k,
                    w: r.w,
                },
            };
        }
        Ok(&self.msg)
    }

    /// World positions (m) of the parent and child link origins of every edge at `q`, in
    /// edge order, appended to `out` (cleared first).
    pub fn segments(
        &mut self,
        q: &[f64],
        out: &mut Vec<([f64; 3], [f64; 3])>,
    ) -> Result<(), RecordError> {
        self.check(q)?;
        forward_kinematics(&self.model, &mut self.data, q);
        out.clear();
        for e in &self.edges {
            let p = self
                .data
                .frame_pose(&self.model, e.parent_frame)
                .translation;
            let c = self.data.frame_pose(&self.model, e.child_frame).translation;
            out.push(([p.x, p.y, p.z], [c.x, c.y, c.z]));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Quaternion as NQ, Translation3, UnitQuaternion};

    fn iso(t: &Transform) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(t.translation.x, t.translation.y, t.translation.z),
            UnitQuaternion::from_quaternion(NQ::new(
                t.rotation.w,
                t.rotation.x,
                t.rotation.y,
                t.rotation.z,
            )),
        )
    }

    #[test]
    fn a_robots_tree_is_its_description_s() {
        let torobo = TfTree::for_robot(&torobo_model::RobotDescription::torobo()).unwrap();
        assert_eq!(torobo.edges(), TfTree::torobo().unwrap().edges());
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../torobo-model/robots/panda/panda.toml"
        );
        let panda = torobo_model::RobotDescription::from_file(path).unwrap();
        let tf = TfTree::for_robot(&panda).unwrap();
        assert_eq!(tf.root(), "panda_link0");
        assert_eq!(tf.model().nq(), 7);
        assert!(tf.edges().iter().any(|e| e.child == "panda_hand"));
        // A description built on a caller's model carries no URDF text: a clear error.
        let bare = torobo_model::RobotDescription::with_model(
            torobo_model::description::TOROBO_DESCRIPTION,
            torobo_model::Model::torobo(),
            "t.toml",
        )
        .unwrap();
        let e = TfTree::for_robot(&bare).unwrap_err().to_string();
        assert!(e.contains("t.toml") && e.contains("no URDF text"), "{e}");
    }

    #[test]
    fn chained_transforms_give_the_fk_pose() {
        let mut tf = TfTree::torobo().unwrap();
        assert_eq!(tf.root(), "base_link");
        let q: Vec<f64> = (0..16).map(|i| 0.1 * i as f64 - 0.5).collect();
        let msg = tf.update(&q, Time::from_nanos(5)).unwrap().clone();
        // Walk from the left flange up to the root, composing parent <- child.
        let mut pose = Isometry3::identity();
        let mut link = "left_arm/flange".to_string();
        while link != tf.root() {
            let t = msg
                .transforms
                .iter()
                .find(|t| t.child_frame_id == link)
                .unwrap();
            pose = iso(&t.transform) * pose;
            link = t.header.frame_id.clone();
        }
        let mut data = Data::new(tf.model());
        forward_kinematics(tf.model(), &mut data, &q);
        let f = tf.model().frame_index("left_arm/flange").unwrap();
        let want = data.frame_pose(tf.model(), f);
        assert!((pose.translation.vector - want.translation.vector).norm() < 1e-12);
        assert!(pose.rotation.angle_to(&want.rotation) < 1e-9);
        assert!(msg.transforms.iter().all(|t| t.header.stamp.nanosec == 5));
    }

    #[test]
    fn bad_postures_are_errors() {
        let mut tf = TfTree::torobo().unwrap();
        assert!(tf.update(&[0.0; 12], Time::default()).is_err());
        let mut q = [0.0; 16];
        q[3] = f64::NAN;
        let e = tf.update(&q, Time::default()).unwrap_err().to_string();
        assert!(e.contains("angle 3"), "{e}");
    }
}
