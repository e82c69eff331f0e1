//! The closed control loop of every trial: the hybrid controller at 100 Hz on the 1 kHz plant
//! (planner, servo, sensors), fed with the external-torque estimate of `docs/hybrid-ctrl.md`.
//! Used by the control demo (Fig. 7), kinesthetic teaching and the protocol.

use hybrid_ctrl::{
    Controller, ControllerConfig, CtrlError, TickInput, TickOutput, TorqueAverager, N_JOINTS,
    N_LEARNED,
};
use torobo_model::{ExtForce, Model, ModelError, Plant, PlantConfig, PlantError};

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
    q_s: [f64; N_JOINTS],
    v_prev: [f64; N_JOINTS],
    acc: [f64; N_JOINTS],
    tau: [f64; N_JOINTS],
}

impl ControlLoop {
    /// A plant of the bundled Torobo at rest in `q0`, and a controller with the model's limits
    /// whose first safe target is `q0` (its offset calibration runs during the first periods).
    pub fn new(
        plant_cfg: PlantConfig,
        ctrl_cfg: ControllerConfig,
        q0: &[f64; N_JOINTS],
    ) -> Result<Self, LoopError> {
        let model = Model::torobo();
        let lo: [f64; N_JOINTS] = std::array::from_fn(|j| model.q_min()[j]);
        let hi: [f64; N_JOINTS] = std::array::from_fn(|j| model.q_max()[j]);
        let mut plant = Plant::new(model, plant_cfg)?;
        plant.reset(q0)?;
        let mut ctrl = Controller::new(ctrl_cfg, lo, hi)?;
        ctrl.reset(Some(q0))?;
        let mut input = TickInput::default();
        input.theta_net.copy_from_slice(&q0[..N_LEARNED]);
        Ok(Self {
            plant,
            ctrl,
            input,
            avg: TorqueAverager::new(),
            wrenches: Vec::with_capacity(4),
            q_s: [0.0; N_JOINTS],
            v_prev: [0.0; N_JOINTS],
            acc: [0.0; N_JOINTS],
            tau: [0.0; N_JOINTS],
        })
    }

    /// One controller period: `controller_ticks` servo ticks, before each of which `human`
    /// writes the external wrenches of that tick into the (cleared) vector, then one controller
    /// tick on `theta_net`. Returns the controller's output.
    pub fn period(
        &mut self,
        theta_net: &[f64; N_LEARNED],
        mut human: impl FnMut(&mut Plant, &mut Vec<ExtForce>),
    ) -> Result<&TickOutput, LoopError> {
        let dt = self.plant.config().dt;
        for _ in 0..self.plant.config().controller_ticks {
            self.wrenches.clear();
            human(&mut self.plant, &mut self.wrenches);
            self.q_s.copy_from_slice(self.plant.sensed().0);
            self.v_prev.copy_from_slice(self.plant.v());
            self.plant.step(&self.wrenches)?;
            for j in 0..N_JOINTS {
                self.acc[j] = (self.plant.v()[j] - self.v_prev[j]) / dt;
            }
            self.tau.copy_from_slice(self.plant.sensed().1);
            let tau_act = self.plant.tau_act(&self.q_s, &self.v_prev, &self.acc);
            self.avg.add(&self.tau, tau_act);
        }
        self.input.theta_net = *theta_net;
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
