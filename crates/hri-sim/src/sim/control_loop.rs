//! The closed control loop of every trial: the hybrid controller at 100 Hz on the 1 kHz plant
//! (planner, servo, sensors), fed with the external-torque estimate of `docs/hybrid-ctrl.md`.
//! Used by the control demo (Fig. 7), kinesthetic teaching and the protocol.

use hybrid_ctrl::{Controller, ControllerConfig, CtrlError, TickInput, TickOutput, TorqueAverager};
use torobo_model::{
    DescriptionError, ExtForce, ModelError, Plant, PlantConfig, PlantError, RobotDescription,
};

/// Errors of the control loop.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// The robot model could not be built.
    #[error("robot model: {0}")]
    Model(#[from] ModelError),
    /// The plant rejected a configuration or diverged.
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    /// The controller rejected its configuration.
    #[error("controller: {0}")]
    Ctrl(#[from] CtrlError),
}

/// The controller in closed loop with the plant at the rates of spec section 6, fed as
/// `docs/hybrid-ctrl.md` ("Estimating tau_ext") prescribes: at every servo tick the sensed torque
/// and the controller-side inverse-dynamics prediction of that tick's motion (driver velocity
/// before the tick, acceleration from the velocities around it) go into a [`TorqueAverager`];
/// once per period the means, the sensed angles and theta_net go to [`Controller::tick`], whose
/// targets go to the planner. Reusable by any trial loop; allocation-free per period.
#[derive(Debug, Clone)]
pub struct ControlLoop {
    /// The simulated robot.
    pub plant: Plant,
    /// The hybrid controller.
    pub ctrl: Controller,
    input: TickInput,
    avg: TorqueAverager,
    wrenches: Vec<ExtForce>,
    q_s: Vec<f64>,
    v_prev: Vec<f64>,
    acc: Vec<f64>,
    tau: Vec<f64>,
}

/// A robot's plant and controller (the values of its description file), the defaults of a
/// config on that robot.
pub fn robot_defaults(
    robot: &RobotDescription,
) -> Result<(PlantConfig, ControllerConfig), CtrlError> {
    Ok((robot.plant().clone(), controller_config(robot)?))
}

/// The robot of a config's `robot` key: the description file `path`, or the bundled Torobo.
pub fn robot_or_torobo(
    path: Option<&std::path::Path>,
) -> Result<RobotDescription, DescriptionError> {
    path.map_or_else(
        || Ok(RobotDescription::torobo()),
        RobotDescription::from_file,
    )
}

/// The controller's configuration of `robot`: hybrid-ctrl's defaults under the description's
/// `[controller]` values, resolved for the robot (one value per learned joint, one
/// `held_reference` per held joint; errors name the description file).
pub fn controller_config(robot: &RobotDescription) -> Result<ControllerConfig, CtrlError> {
    ControllerConfig::default()
        .with_table(robot.controller_table().clone(), robot.file())?
        .resolved(robot.n_learned(), robot.held().len())
        .map_err(|e| e.with_origin(robot.file()))
}

/// The robot's start posture (q order): the intention's first posture on the learned joints,
/// the controller's held references (`held`, resolved: one per held joint) on the others.
pub fn start_posture(
    robot: &torobo_model::RobotDescription,
    first: &[f64],
    held: &[f64],
) -> Vec<f64> {
    let mut q = vec![0.0; robot.n_joints()];
    robot.scatter_learned(first, &mut q);
    for (&j, &r) in robot.held().iter().zip(held) {
        q[j] = r;
    }
    q
}

/// The Torobo's controller configuration ([`controller_config`] of its bundled description).
pub fn torobo_controller() -> ControllerConfig {
    controller_config(&RobotDescription::torobo())
        .expect("the bundled Torobo description's controller values are valid (tested)")
}

impl ControlLoop {
    /// A plant of `robot` at rest in `q0` (q order), and a controller with the model's limits
    /// and the description's learned joints whose first safe target is `q0` (its offset
    /// calibration runs during the first periods).
    pub fn new(
        robot: &RobotDescription,
        plant_cfg: PlantConfig,
        ctrl_cfg: ControllerConfig,
        q0: &[f64],
    ) -> Result<Self, LoopError> {
        let model = robot.model().clone();
        let n = model.nq();
        let (lo, hi) = (model.q_min().to_vec(), model.q_max().to_vec());
        let mut plant = Plant::new(model, plant_cfg)?;
        plant.reset(q0)?;
        let mut ctrl = Controller::new(ctrl_cfg, &lo, &hi, &robot.learned_indices())?;
        ctrl.reset(Some(q0))?;
        let mut input = ctrl.new_input();
        robot.gather_learned(q0, &mut input.theta_net);
        Ok(Self {
            plant,
            ctrl,
            input,
            avg: TorqueAverager::new(n),
            wrenches: Vec::with_capacity(4 + robot.hands().len()),
            q_s: vec![0.0; n],
            v_prev: vec![0.0; n],
            acc: vec![0.0; n],
            tau: vec![0.0; n],
        })
    }

    /// One controller period: `controller_ticks` servo ticks, before each of which `human`
    /// writes the external wrenches of that tick into the (cleared) vector, then one controller
    /// tick on `theta_net` (the learned joints, the network's order). Returns the controller's
    /// output.
    ///
    /// # Panics
    /// If `theta_net` is shorter than the robot's learned joints.
    pub fn period(
        &mut self,
        theta_net: &[f64],
        mut human: impl FnMut(&mut Plant, &mut Vec<ExtForce>),
    ) -> Result<&TickOutput, LoopError> {
        let dt = self.plant.config().dt;
        for _ in 0..self.plant.config().controller_ticks {
            self.wrenches.clear();
            human(&mut self.plant, &mut self.wrenches);
            self.q_s.copy_from_slice(self.plant.sensed().0);
            self.v_prev.copy_from_slice(self.plant.v());
            self.plant.step(&self.wrenches)?;
            for j in 0..self.acc.len() {
                self.acc[j] = (self.plant.v()[j] - self.v_prev[j]) / dt;
            }
            self.tau.copy_from_slice(self.plant.sensed().1);
            let tau_act = self.plant.tau_act(&self.q_s, &self.v_prev, &self.acc);
            self.avg.add(&self.tau, tau_act);
        }
        let nl = self.input.theta_net.len();
        self.input.theta_net.copy_from_slice(&theta_net[..nl]);
        self.input.theta_hat.copy_from_slice(self.plant.sensed().0);
        self.avg
            .take_into(&mut self.input.tau_hat, &mut self.input.tau_act);
        let out = self.ctrl.tick(&self.input);
        self.plant.set_target(&out.theta_star)?;
        Ok(out)
    }

    /// The controller's input of the last period (sensed angles, mean torques, theta_net).
    pub fn input(&self) -> &TickInput {
        &self.input
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Torobo's controller values are the defaults hybrid-ctrl had before the robot
    /// description (lists of 12 and 4), so configs and manifests serialise as before.
    #[test]
    fn torobo_controller_is_the_old_default() {
        let both = |a: [f64; 6]| [a, a].concat();
        let c = torobo_controller();
        assert_eq!(c.tau_th, both([1.2, 1.2, 0.5, 0.5, 0.15, 0.15]));
        assert_eq!(c.tau_th_teach, both([0.6, 0.6, 0.25, 0.25, 0.08, 0.08]));
        assert_eq!(c.eta_p, both([0.0025, 0.0025, 0.006, 0.006, 0.02, 0.02]));
        assert_eq!(
            c.eta_i,
            both([0.000125, 0.000125, 0.0003, 0.0003, 0.001, 0.001])
        );
        for (v, x) in [
            (&c.hysteresis, 0.0),
            (&c.eta_min, 0.01),
            (&c.eta_max, 0.1),
            (&c.e_c, 0.3),
            (&c.u_max, 0.004),
            (&c.eta_n, 0.02),
            (&c.s_max, 0.15),
            (&c.delta, 0.02),
        ] {
            assert_eq!(v, &vec![x; 12]);
        }
        assert_eq!(c.held_reference, vec![0.0; 4]);
        assert_eq!(
            (
                c.tick_rate_hz,
                c.filter_cutoff_hz,
                c.calibration_ticks,
                c.dwell_ticks
            ),
            (100.0, 5.0, 50, 0)
        );
        assert_eq!(c.held_delta, 0.005);
    }

    /// The start posture: the learned joints from the primitive, the held ones from the
    /// references.
    #[test]
    fn start_posture_places_learned_and_held_joints() {
        let robot = RobotDescription::torobo();
        let first: Vec<f64> = (0..12).map(|k| 0.01 * k as f64).collect();
        let q = start_posture(&robot, &first, &[0.1, 0.2, 0.3, 0.4]);
        assert_eq!(&q[..12], &first[..]);
        assert_eq!(&q[12..], &[0.1, 0.2, 0.3, 0.4]);
    }
}
