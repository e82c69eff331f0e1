//! Joint names and the validation of incoming joint-space messages: every expected joint
//! present once, arrays of matching length, values finite. A message that fails is an error
//! naming the joint and the field; the nodes log it and act on nothing of it.

use torobo_model::RobotDescription;

use crate::msg::JointState;

/// The joint names of `robot`, in the model's (and the controller's and the commands') order.
pub fn joint_names(robot: &RobotDescription) -> Vec<String> {
    robot.model().joint_names().to_vec()
}

/// The names of the joints the network learns, in the network's order.
pub fn learned_joint_names(robot: &RobotDescription) -> Vec<String> {
    let names = robot.model().joint_names();
    robot
        .learned()
        .iter()
        .map(|l| names[l.index].clone())
        .collect()
}

/// Why a joint-space message was rejected.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MessageError {
    /// An expected joint is not in `name`.
    #[error("joint '{0}' is missing from the message")]
    MissingJoint(String),
    /// A name is not one of the expected joints.
    #[error("joint '{0}' is not a joint of this robot")]
    UnknownJoint(String),
    /// A name appears twice.
    #[error("joint '{0}' appears twice")]
    DuplicateJoint(String),
    /// An array's length differs from the number of names.
    #[error("{field} has {len} values for {names} names")]
    Length {
        /// `position`, `velocity` or `effort`.
        field: &'static str,
        /// Its length.
        len: usize,
        /// The number of names.
        names: usize,
    },
    /// A value is NaN or infinite.
    #[error("{field} of joint '{joint}' is {value}")]
    NonFinite {
        /// `position`, `velocity` or `effort`.
        field: &'static str,
        /// The joint.
        joint: String,
        /// The value.
        value: f64,
    },
    /// The stamp is not after the previous message's.
    #[error("stamp {stamp} s is not after the previous message's {previous} s")]
    Stamp {
        /// The message's stamp, s.
        stamp: f64,
        /// The previous stamp, s.
        previous: f64,
    },
}

/// Maps the names of incoming messages onto a fixed joint order (the order of the model, the
/// controller and the commands). Caches the permutation of the last name list, so a driver
/// that always sends the same order costs one comparison per message.
#[derive(Clone, Debug)]
pub struct JointMap {
    expected: Vec<String>,
    /// Names not in `expected` are ignored instead of rejected.
    allow_extra: bool,
    last_names: Vec<String>,
    /// perm[k] = index in the message of expected joint k.
    perm: Vec<usize>,
}

/// Which arrays a message must carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Needs {
    /// `velocity` must have one value per name.
    pub velocity: bool,
    /// `effort` must have one value per name.
    pub effort: bool,
}

impl JointMap {
    /// A map onto `expected` (in that order).
    pub fn new(expected: Vec<String>) -> Self {
        Self {
            expected,
            allow_extra: false,
            last_names: Vec::new(),
            perm: Vec::new(),
        }
    }

    /// A map onto `expected` that ignores the other joints of a message (a node that reads a
    /// subset of the robot, like the network's learned joints of `/joint_states`).
    pub fn subset(expected: Vec<String>) -> Self {
        Self {
            allow_extra: true,
            ..Self::new(expected)
        }
    }

    /// The expected joints.
    pub fn expected(&self) -> &[String] {
        &self.expected
    }

    fn permutation(&mut self, names: &[String]) -> Result<(), MessageError> {
        if names == self.last_names.as_slice() && !self.perm.is_empty() {
            return Ok(());
        }
        for (i, n) in names.iter().enumerate() {
            if !self.allow_extra && !self.expected.contains(n) {
                return Err(MessageError::UnknownJoint(n.clone()));
            }
            if names[..i].contains(n) {
                return Err(MessageError::DuplicateJoint(n.clone()));
            }
        }
        let mut perm = Vec::with_capacity(self.expected.len());
        for e in &self.expected {
            match names.iter().position(|n| n == e) {
                Some(i) => perm.push(i),
                None => return Err(MessageError::MissingJoint(e.clone())),
            }
        }
        self.perm = perm;
        self.last_names = names.to_vec();
        Ok(())
    }

    /// Checks `msg` and writes its arrays in the expected order into `q`, `v`, `tau` (each of
    /// the expected length; `v` and `tau` only when needed, else left as they are).
    pub fn read(
        &mut self,
        msg: &JointState,
        needs: Needs,
        q: &mut [f64],
        v: &mut [f64],
        tau: &mut [f64],
    ) -> Result<(), MessageError> {
        self.permutation(&msg.name)?;
        let n = msg.name.len();
        let fields: [(&'static str, &Vec<f64>, bool); 3] = [
            ("position", &msg.position, true),
            ("velocity", &msg.velocity, needs.velocity),
            ("effort", &msg.effort, needs.effort),
        ];
        for (field, vals, needed) in fields {
            if needed && vals.len() != n {
                return Err(MessageError::Length {
                    field,
                    len: vals.len(),
                    names: n,
                });
            }
            if !needed {
                continue;
            }
            for (k, &i) in self.perm.iter().enumerate() {
                if !vals[i].is_finite() {
                    return Err(MessageError::NonFinite {
                        field,
                        joint: self.expected[k].clone(),
                        value: vals[i],
                    });
                }
            }
        }
        for (k, &i) in self.perm.iter().enumerate() {
            q[k] = msg.position[i];
            if needs.velocity {
                v[k] = msg.velocity[i];
            }
            if needs.effort {
                tau[k] = msg.effort[i];
            }
        }
        Ok(())
    }
}

/// One validated `/joint_states` sample of the whole robot, in model order.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Stamp, ns of the ROS clock.
    pub stamp_ns: i64,
    /// Positions, rad.
    pub q: Vec<f64>,
    /// Velocities, rad/s.
    pub v: Vec<f64>,
    /// Efforts (sensed joint torques), N m.
    pub tau: Vec<f64>,
}

impl Sample {
    /// A zero sample of `n` joints (a buffer to read into).
    pub fn zeros(n: usize) -> Self {
        Self {
            stamp_ns: 0,
            q: vec![0.0; n],
            v: vec![0.0; n],
            tau: vec![0.0; n],
        }
    }
}

impl JointMap {
    /// Reads a whole-robot sample (positions, velocities and efforts of every expected joint)
    /// into `s` (sized for the expected joints; no allocation). On error `s` keeps its values.
    pub fn sample_into(&mut self, msg: &JointState, s: &mut Sample) -> Result<(), MessageError> {
        self.read(
            msg,
            Needs {
                velocity: true,
                effort: true,
            },
            &mut s.q,
            &mut s.v,
            &mut s.tau,
        )?;
        s.stamp_ns = msg.header.stamp.to_nanos();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(names: &[&str], pos: Vec<f64>) -> JointState {
        let n = pos.len();
        JointState {
            name: names.iter().map(|s| s.to_string()).collect(),
            position: pos,
            velocity: vec![0.0; n],
            effort: vec![0.0; n],
            ..JointState::default()
        }
    }

    #[test]
    fn reorders_and_rejects() {
        let mut m = JointMap::new(vec!["a".into(), "b".into()]);
        let mut q = [0.0; 2];
        let (mut v, mut t) = ([0.0; 2], [0.0; 2]);
        let needs = Needs {
            velocity: true,
            effort: true,
        };
        m.read(
            &msg(&["b", "a"], vec![2.0, 1.0]),
            needs,
            &mut q,
            &mut v,
            &mut t,
        )
        .unwrap();
        assert_eq!(q, [1.0, 2.0]);
        let e = m
            .read(&msg(&["a"], vec![1.0]), needs, &mut q, &mut v, &mut t)
            .unwrap_err();
        assert_eq!(e, MessageError::MissingJoint("b".into()));
        let e = m
            .read(
                &msg(&["a", "c"], vec![1.0, 0.0]),
                needs,
                &mut q,
                &mut v,
                &mut t,
            )
            .unwrap_err();
        assert_eq!(e, MessageError::UnknownJoint("c".into()));
        let e = m
            .read(
                &msg(&["a", "a"], vec![1.0, 0.0]),
                needs,
                &mut q,
                &mut v,
                &mut t,
            )
            .unwrap_err();
        assert_eq!(e, MessageError::DuplicateJoint("a".into()));
        let e = m
            .read(
                &msg(&["a", "b"], vec![1.0, f64::NAN]),
                needs,
                &mut q,
                &mut v,
                &mut t,
            )
            .unwrap_err();
        assert!(
            matches!(e, MessageError::NonFinite { field: "position", ref joint, .. } if joint == "b")
        );
        let mut bad = msg(&["a", "b"], vec![1.0, 2.0]);
        bad.effort.pop();
        let e = m.read(&bad, needs, &mut q, &mut v, &mut t).unwrap_err();
        assert_eq!(
            e,
            MessageError::Length {
                field: "effort",
                len: 1,
                names: 2
            }
        );
        // The rejected messages left the last good values.
        assert_eq!(q, [1.0, 2.0]);
        // A subset map ignores other joints but still needs its own.
        let mut sub = JointMap::subset(vec!["b".into()]);
        let mut q1 = [0.0];
        let (mut v1, mut t1) = ([0.0], [0.0]);
        sub.read(
            &msg(&["a", "b"], vec![1.0, 2.0]),
            needs,
            &mut q1,
            &mut v1,
            &mut t1,
        )
        .unwrap();
        assert_eq!(q1, [2.0]);
        let e = sub
            .read(&msg(&["a"], vec![1.0]), needs, &mut q1, &mut v1, &mut t1)
            .unwrap_err();
        assert_eq!(e, MessageError::MissingJoint("b".into()));
    }

    #[test]
    fn torobo_names_are_the_models_with_the_learned_arm_joints() {
        let robot = RobotDescription::torobo();
        let names = joint_names(&robot);
        assert_eq!(names.len(), robot.n_joints());
        let learned = learned_joint_names(&robot);
        assert_eq!(learned.len(), robot.n_learned());
        let specs: Vec<String> = robot.learned_joints().into_iter().map(|j| j.name).collect();
        assert_eq!(learned, specs);
        assert!(learned.iter().all(|n| n.contains("_arm/")));
    }
}
