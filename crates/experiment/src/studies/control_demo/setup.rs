//! The robot of the demo: its description, the controller's configuration on it, the joint the
//! reference drives and the hand the person holds. The Torobo's is the paper's (the right elbow,
//! from the description's home posture); any description runs the same demo on one of its
//! learned joints.

use std::path::Path;

use hybrid_ctrl::ControllerConfig;
use torobo_model::{FrameId, RobotDescription};

use super::config::{ControlDemoError, CONGRUENT_AMPLITUDE, REF_AMPLITUDE};
use crate::sim::control_loop;

/// The Torobo's demo joint (Fig. 7: the right elbow).
pub const TOROBO_JOINT: &str = "right_arm/joint_4";

/// The person's stiffness toward the angle they want, per N m of the joint's threshold tau_th
/// (1/rad; the Torobo's elbow, tau_th 0.5 N m: 6 N m/rad).
pub const HUMAN_STIFFNESS_PER_TAU_TH: f64 = 12.0;

/// The person's damping per N m of tau_th (s/rad; the Torobo's elbow: 0.2 N m s/rad).
pub const HUMAN_DAMPING_PER_TAU_TH: f64 = 0.4;

/// The largest torque the person applies, in units of tau_th (the Torobo's elbow: 1.5 N m).
pub const HUMAN_MAX_TORQUE_PER_TAU_TH: f64 = 3.0;

/// A robot, its controller configuration and the demo's joint and hand.
#[derive(Clone, Debug)]
pub struct DemoSetup {
    /// The robot.
    pub robot: RobotDescription,
    /// The controller's configuration (resolved for the robot).
    pub ctrl: ControllerConfig,
    joint: usize,
    learned: usize,
    hand: FrameId,
    label: String,
}

impl DemoSetup {
    /// The paper's demo: the Torobo's right elbow, its description's controller values.
    pub fn torobo() -> DemoSetup {
        Self::with_controller(control_loop::torobo_controller())
    }

    /// The Torobo's right elbow under the controller configuration `ctrl`.
    pub fn with_controller(ctrl: ControllerConfig) -> DemoSetup {
        let mut s = Self::new(RobotDescription::torobo(), ctrl, TOROBO_JOINT)
            .expect("the Torobo's right elbow runs the demo (tested)");
        s.label = "right elbow".into();
        s
    }

    /// The robot of the description file `path` with its controller values, on `joint`.
    pub fn from_file(path: &Path, joint: &str) -> Result<DemoSetup, ControlDemoError> {
        let robot = RobotDescription::from_file(path)?;
        let ctrl = control_loop::controller_config(&robot)?;
        Self::new(robot, ctrl, joint)
    }

    /// `robot` under `ctrl` on the learned joint `joint`: the reference swings about the joint's
    /// home angle, the person holds the first hand the joint moves. Errors name the robot's file
    /// and say what is wrong (not a learned joint, no hand on it, the swing leaves the limits).
    pub fn new(
        robot: RobotDescription,
        ctrl: ControllerConfig,
        joint: &str,
    ) -> Result<DemoSetup, ControlDemoError> {
        let fail = |why: String| ControlDemoError::Setup {
            robot: robot.file().to_string(),
            why,
        };
        let ctrl = ctrl.resolved(robot.n_learned(), robot.held().len())?;
        let Some(learned) = robot.learned().iter().position(|l| l.spec.name == joint) else {
            let names: Vec<&str> = robot
                .learned()
                .iter()
                .map(|l| l.spec.name.as_str())
                .collect();
            return Err(fail(format!(
                "`{joint}` is not a learned joint (the learned joints: {})",
                names.join(", ")
            )));
        };
        let Some(hand) = robot.hands().iter().find(|h| h.arm.contains(&learned)) else {
            return Err(fail(format!(
                "no hand of the description is moved by `{joint}` (the person holds a hand)"
            )));
        };
        let q = robot.learned()[learned].index;
        let centre = robot.home()[q];
        let (lo, hi) = (robot.model().q_min()[q], robot.model().q_max()[q]);
        let swing = REF_AMPLITUDE.max(CONGRUENT_AMPLITUDE);
        if centre - swing < lo || centre + swing > hi {
            return Err(fail(format!(
                "`{joint}` swings {swing} rad about its home angle {centre} rad, outside its \
                 limits [{lo}, {hi}] rad (set its `[home]` angle in the description)"
            )));
        }
        Ok(DemoSetup {
            ctrl,
            joint: q,
            learned,
            hand: hand.frame,
            label: joint.to_string(),
            robot,
        })
    }

    /// The joint's index in q (the plant's and the controller's outputs).
    pub fn joint(&self) -> usize {
        self.joint
    }

    /// The joint's index among the learned joints (theta_net).
    pub fn learned(&self) -> usize {
        self.learned
    }

    /// The frame the person holds.
    pub fn hand(&self) -> FrameId {
        self.hand
    }

    /// The figure's name of the joint.
    pub fn label(&self) -> &str {
        &self.label
    }

    /// The reference's centre: the joint's home angle, rad.
    pub fn centre(&self) -> f64 {
        self.robot.home()[self.joint]
    }

    /// The joint's compliance threshold tau_th, N m.
    pub fn tau_th(&self) -> f64 {
        self.ctrl.tau_th[self.learned]
    }

    /// The person's stiffness, damping and largest torque on the joint.
    pub fn human_gains(&self) -> (f64, f64, f64) {
        let t = self.tau_th();
        (
            HUMAN_STIFFNESS_PER_TAU_TH * t,
            HUMAN_DAMPING_PER_TAU_TH * t,
            HUMAN_MAX_TORQUE_PER_TAU_TH * t,
        )
    }
}

/// Loads the demo's setup for the command line: `robot` (a description file; none: the
/// Torobo) and `joint` (a learned joint; none: the Torobo's right elbow).
pub fn setup_for(robot: Option<&Path>, joint: Option<&str>) -> Result<DemoSetup, ControlDemoError> {
    match (robot, joint) {
        (None, None) => Ok(DemoSetup::torobo()),
        (None, Some(j)) => DemoSetup::new(
            RobotDescription::torobo(),
            control_loop::torobo_controller(),
            j,
        ),
        (Some(p), Some(j)) => DemoSetup::from_file(p, j),
        (Some(p), None) => {
            let robot = RobotDescription::from_file(p)?;
            let names: Vec<&str> = robot
                .learned()
                .iter()
                .map(|l| l.spec.name.as_str())
                .collect();
            Err(ControlDemoError::Setup {
                robot: robot.file().to_string(),
                why: format!(
                    "say which joint the reference drives with --joint (one of: {})",
                    names.join(", ")
                ),
            })
        }
    }
}
