//! The whole-robot controller: one [`Controller::tick`] per controller period (100 Hz).

use crate::laws::{active_scheme, clip, compliant_scheme, ext_scheme, safe_target};
use crate::{ControllerConfig, CtrlError};

/// |theta| above this (rad) is treated like a non-finite sensed angle.
pub const THETA_SANE: f64 = 1.0e3;
/// |tau| above this (N m) is treated like a non-finite sensed torque.
pub const TAU_SANE: f64 = 1.0e6;

/// Mode of the whole robot (spec 5.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum RobotMode {
    /// `M_teach`: compliant scheme only on all learned joints, eta_n = 0, theta_net ignored.
    Teach,
    /// `M_inter`: the hybrid scheme (active / compliant per joint).
    #[default]
    Inter,
}

/// What one joint did in one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JointMode {
    /// Start-up offset calibration: the joint holds its first sensed angle.
    #[default]
    Calibrating,
    /// Active scheme, tracking theta_net (spec 5.3).
    Active,
    /// Compliant scheme, following tau_ext_hat (spec 5.4-5.5).
    Compliant,
    /// `M_teach`, not pushed: the joint holds the pose where the last push left it.
    Hold,
    /// Torso / head: held at the constant reference.
    Held,
    /// A sensed value was non-finite: the joint holds its last safe target.
    Fault,
}

impl JointMode {
    /// The mode's name in reports and messages: `calibrating`, `active`, `compliant`,
    /// `hold`, `held`, `fault`.
    pub const fn name(self) -> &'static str {
        match self {
            JointMode::Calibrating => "calibrating",
            JointMode::Active => "active",
            JointMode::Compliant => "compliant",
            JointMode::Hold => "hold",
            JointMode::Held => "held",
            JointMode::Fault => "fault",
        }
    }
}

/// Fault flags of one joint in one tick (bit set; empty = healthy).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Fault(u8);

impl Fault {
    /// No fault.
    pub const NONE: Fault = Fault(0);
    /// theta_hat non-finite or |theta_hat| > [`THETA_SANE`].
    pub const THETA_HAT: Fault = Fault(1);
    /// tau_hat non-finite or |tau_hat| > [`TAU_SANE`].
    pub const TAU_HAT: Fault = Fault(2);
    /// tau_act non-finite or |tau_act| > [`TAU_SANE`].
    pub const TAU_ACT: Fault = Fault(4);
    /// theta_net non-finite or |theta_net| > [`THETA_SANE`] (only read in `M_inter`).
    pub const THETA_NET: Fault = Fault(8);

    /// True when no flag is set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// True when every flag of `other` is set.
    pub fn contains(self, other: Fault) -> bool {
        self.0 & other.0 == other.0
    }
    /// The raw bits.
    pub fn bits(self) -> u8 {
        self.0
    }
}

impl std::ops::BitOr for Fault {
    type Output = Fault;
    fn bitor(self, rhs: Fault) -> Fault {
        Fault(self.0 | rhs.0)
    }
}

/// Inputs of one tick; the caller owns one (from [`Controller::new_input`]) and overwrites it
/// every tick (no allocation).
#[derive(Debug, Clone, PartialEq)]
pub struct TickInput {
    /// Network reference theta_net of the learned joints, rad, in the network's order (ignored
    /// in `M_teach`).
    pub theta_net: Vec<f64>,
    /// Measured joint angles theta_hat, rad (q order, every joint).
    pub theta_hat: Vec<f64>,
    /// Sensed joint torques tau_hat, N m.
    pub tau_hat: Vec<f64>,
    /// Inverse-dynamics prediction tau_act of the current motion, N m.
    pub tau_act: Vec<f64>,
}

impl TickInput {
    /// Zeros for a robot of `n_joints` joints of which `n_learned` are learned.
    pub fn new(n_learned: usize, n_joints: usize) -> Self {
        Self {
            theta_net: vec![0.0; n_learned],
            theta_hat: vec![0.0; n_joints],
            tau_hat: vec![0.0; n_joints],
            tau_act: vec![0.0; n_joints],
        }
    }

    /// Overwrite all four inputs from slices (e.g. `DVector::as_slice()`); checks the lengths
    /// against this input's and leaves `self` unchanged on error. Does not allocate.
    pub fn fill(
        &mut self,
        theta_net: &[f64],
        theta_hat: &[f64],
        tau_hat: &[f64],
        tau_act: &[f64],
    ) -> Result<(), CtrlError> {
        let checks = [
            ("theta_net", theta_net.len(), self.theta_net.len()),
            ("theta_hat", theta_hat.len(), self.theta_hat.len()),
            ("tau_hat", tau_hat.len(), self.tau_hat.len()),
            ("tau_act", tau_act.len(), self.tau_act.len()),
        ];
        if let Some(&(name, got, expected)) = checks.iter().find(|c| c.1 != c.2) {
            return Err(CtrlError::Length {
                name,
                got,
                expected,
            });
        }
        self.theta_net.copy_from_slice(theta_net);
        self.theta_hat.copy_from_slice(theta_hat);
        self.tau_hat.copy_from_slice(tau_hat);
        self.tau_act.copy_from_slice(tau_act);
        Ok(())
    }
}

/// Outputs of one tick, owned by the controller and overwritten by the next tick. Every vector
/// has one entry per joint, in q order.
#[derive(Debug, Clone, PartialEq)]
pub struct TickOutput {
    /// Targets theta*_{t+1}, rad: always finite and inside the joint limits.
    pub theta_star: Vec<f64>,
    /// Mode of each joint in this tick.
    pub mode: Vec<JointMode>,
    /// Filtered, offset-corrected external-torque estimate tau_ext_hat, N m (0 while calibrating).
    pub tau_ext_hat: Vec<f64>,
    /// Clipped integral term f(eta_i sum tau_ext_hat) of the compliant scheme, rad (0 on held
    /// joints).
    pub u_int: Vec<f64>,
    /// Fault flags of each joint in this tick.
    pub faults: Vec<Fault>,
    /// True when any joint has a fault in this tick.
    pub any_fault: bool,
    /// Index of this tick since construction or [`Controller::reset`] (0-based).
    pub tick: u64,
}

impl TickOutput {
    fn new(n: usize) -> Self {
        Self {
            theta_star: vec![0.0; n],
            mode: vec![JointMode::Calibrating; n],
            tau_ext_hat: vec![0.0; n],
            u_int: vec![0.0; n],
            faults: vec![Fault::NONE; n],
            any_fault: false,
            tick: 0,
        }
    }

    fn clear(&mut self) {
        self.theta_star.fill(0.0);
        self.mode.fill(JointMode::Calibrating);
        self.tau_ext_hat.fill(0.0);
        self.u_int.fill(0.0);
        self.faults.fill(Fault::NONE);
        self.any_fault = false;
        self.tick = 0;
    }
}

/// What the controller does with a joint: a learned joint (its index in the network's order)
/// or a held one (its index among the held joints, q order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Learned(usize),
    Held(usize),
}

/// Hybrid intermittent controller of a robot of any joint count (spec section 5).
///
/// The learned joints (the network's, in its order) run the hybrid or teach scheme; the other
/// joints (e.g. torso and head) are held at `held_reference`. All state is sized at
/// construction; `tick` does not allocate and is a deterministic function of the configuration
/// and the sequence of inputs.
#[derive(Debug, Clone)]
pub struct Controller {
    cfg: ControllerConfig,
    lo: Vec<f64>,
    hi: Vec<f64>,
    learned: Vec<usize>,
    role: Vec<Role>,
    alpha: f64,
    mode: RobotMode,
    /// Ticks since reset.
    ticks: u64,
    /// Offset of tau_hat - tau_act measured at start-up, N m.
    offset: Vec<f64>,
    calib_sum: Vec<f64>,
    calib_n: Vec<u32>,
    /// Low-pass state: tau_ext_hat, N m.
    tau_filt: Vec<f64>,
    /// Anti-windup-clamped sum of tau_ext_hat over the compliant ticks, N m tick (learned order).
    integral: Vec<f64>,
    compliant: Vec<bool>,
    dwell: Vec<u32>,
    /// Pose held while calibrating and, in `M_teach`, while not pushed.
    anchor: Vec<f64>,
    anchor_valid: Vec<bool>,
    /// Last target emitted by a fault-free tick (initially the limits-clipped zero).
    last_safe: Vec<f64>,
    has_safe: Vec<bool>,
    fault_ticks: Vec<u64>,
    out: TickOutput,
}

#[inline]
fn sane(x: f64, bound: f64) -> bool {
    x.is_finite() && x.abs() <= bound
}

impl Controller {
    /// Build a controller for joints with limits [limits_lo, limits_hi] (rad, q order) of which
    /// `learned` (q indices, in the network's order) are learned and the others held. Resolves
    /// the configuration for these joint counts ([`ControllerConfig::resolved`]) and validates
    /// it, the limits, the learned list and that the held references lie inside the limits.
    pub fn new(
        config: ControllerConfig,
        limits_lo: &[f64],
        limits_hi: &[f64],
        learned: &[usize],
    ) -> Result<Self, CtrlError> {
        let n = limits_lo.len();
        if limits_hi.len() != n {
            return Err(CtrlError::Length {
                name: "limits_hi",
                got: limits_hi.len(),
                expected: n,
            });
        }
        let mut role: Vec<Option<Role>> = vec![None; n];
        for (index, &joint) in learned.iter().enumerate() {
            let why = match role.get(joint) {
                None => "out of range",
                Some(Some(_)) => "listed twice",
                Some(None) => {
                    role[joint] = Some(Role::Learned(index));
                    continue;
                }
            };
            return Err(CtrlError::LearnedJoint {
                index,
                joint,
                n_joints: n,
                why,
            });
        }
        let mut held = 0;
        let role: Vec<Role> = role
            .into_iter()
            .map(|r| {
                r.unwrap_or_else(|| {
                    held += 1;
                    Role::Held(held - 1)
                })
            })
            .collect();
        let config = config.resolved(learned.len(), held)?;
        for j in 0..n {
            let (lo, hi) = (limits_lo[j], limits_hi[j]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(CtrlError::InvalidLimits { joint: j, lo, hi });
            }
            if let Role::Held(i) = role[j] {
                let r = config.held_reference[i];
                if r < lo || r > hi {
                    return Err(CtrlError::HeldReferenceOutsideLimits {
                        index: i,
                        joint: j,
                        value: r,
                        lo,
                        hi,
                    });
                }
            }
        }
        let alpha = config.filter_alpha();
        let nl = learned.len();
        let mut c = Self {
            cfg: config,
            lo: limits_lo.to_vec(),
            hi: limits_hi.to_vec(),
            learned: learned.to_vec(),
            role,
            alpha,
            mode: RobotMode::Inter,
            ticks: 0,
            offset: vec![0.0; n],
            calib_sum: vec![0.0; n],
            calib_n: vec![0; n],
            tau_filt: vec![0.0; n],
            integral: vec![0.0; nl],
            compliant: vec![false; nl],
            dwell: vec![0; nl],
            anchor: vec![0.0; n],
            anchor_valid: vec![false; n],
            last_safe: vec![0.0; n],
            has_safe: vec![false; n],
            fault_ticks: vec![0; n],
            out: TickOutput::new(n),
        };
        c.reset(None)?;
        Ok(c)
    }

    /// Joints of the robot.
    pub fn n_joints(&self) -> usize {
        self.lo.len()
    }

    /// The learned joints (q indices, in the network's order).
    pub fn learned(&self) -> &[usize] {
        &self.learned
    }

    /// A zero input sized for this controller.
    pub fn new_input(&self) -> TickInput {
        TickInput::new(self.learned.len(), self.n_joints())
    }

    /// Restart from scratch: calibration again, zero filter, integrals and counters.
    ///
    /// `posture` (rad, one per joint), when given, becomes the last safe target of every joint
    /// (clipped into the limits), used if the very first ticks are faulty; otherwise that
    /// fallback is 0 clipped into the limits. Pass the robot's current posture when you have it.
    pub fn reset(&mut self, posture: Option<&[f64]>) -> Result<(), CtrlError> {
        if let Some(p) = posture {
            if p.len() != self.n_joints() {
                return Err(CtrlError::Length {
                    name: "reset posture",
                    got: p.len(),
                    expected: self.n_joints(),
                });
            }
            if let Some(j) = p.iter().position(|v| !sane(*v, THETA_SANE)) {
                return Err(CtrlError::NonFinitePosture {
                    joint: j,
                    value: p[j],
                });
            }
        }
        self.ticks = 0;
        self.offset.fill(0.0);
        self.calib_sum.fill(0.0);
        self.calib_n.fill(0);
        self.tau_filt.fill(0.0);
        self.integral.fill(0.0);
        self.compliant.fill(false);
        self.dwell.fill(0);
        self.anchor_valid.fill(false);
        self.fault_ticks.fill(0);
        for j in 0..self.n_joints() {
            let p = posture.map_or(0.0, |p| p[j]);
            self.last_safe[j] = p.clamp(self.lo[j], self.hi[j]);
            self.has_safe[j] = posture.is_some();
            self.anchor[j] = self.last_safe[j];
        }
        self.out.clear();
        self.out.theta_star.copy_from_slice(&self.last_safe);
        Ok(())
    }

    /// Switch the whole robot between `M_teach` and `M_inter`. Integrals, dwell counters and
    /// compliant flags restart; in `M_teach` every learned joint first holds the pose sensed
    /// next.
    pub fn set_robot_mode(&mut self, mode: RobotMode) {
        if mode == self.mode {
            return;
        }
        self.mode = mode;
        self.integral.fill(0.0);
        self.compliant.fill(false);
        self.dwell.fill(0);
        for &j in &self.learned {
            self.anchor_valid[j] = false;
        }
    }

    /// Current robot mode.
    pub fn robot_mode(&self) -> RobotMode {
        self.mode
    }

    /// The validated configuration, resolved for this robot (one value per joint).
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// Joint limits (lo, hi), rad.
    pub fn limits(&self) -> (&[f64], &[f64]) {
        (&self.lo, &self.hi)
    }

    /// True while the start-up offset calibration runs.
    pub fn calibrating(&self) -> bool {
        self.ticks < u64::from(self.cfg.calibration_ticks)
    }

    /// Offsets of tau_hat - tau_act found by the calibration, N m (zero before it ends).
    pub fn torque_offset(&self) -> &[f64] {
        &self.offset
    }

    /// Ticks with a fault, per joint, since the last reset.
    pub fn fault_ticks(&self) -> &[u64] {
        &self.fault_ticks
    }

    /// The outputs of the last tick.
    pub fn output(&self) -> &TickOutput {
        &self.out
    }

    /// One controller tick: estimate tau_ext_hat, switch each joint, apply its scheme and the
    /// safety saturation, and return the targets theta*_{t+1}.
    ///
    /// # Panics
    /// If `input` is shorter than this controller's joint counts (make it with
    /// [`Controller::new_input`]).
    pub fn tick(&mut self, input: &TickInput) -> &TickOutput {
        let calibrating = self.calibrating();
        let inter = self.mode == RobotMode::Inter;
        self.out.any_fault = false;
        self.out.tick = self.ticks;
        for j in 0..self.n_joints() {
            let role = self.role[j];
            let (th, tau_s, tau_a) = (input.theta_hat[j], input.tau_hat[j], input.tau_act[j]);
            let net = match role {
                Role::Learned(k) => input.theta_net[k],
                Role::Held(_) => 0.0,
            };
            let learned = matches!(role, Role::Learned(_));
            let mut fault = Fault::NONE;
            if !sane(th, THETA_SANE) {
                fault = fault | Fault::THETA_HAT;
            }
            if !sane(tau_s, TAU_SANE) {
                fault = fault | Fault::TAU_HAT;
            }
            if !sane(tau_a, TAU_SANE) {
                fault = fault | Fault::TAU_ACT;
            }
            if learned && inter && !calibrating && !sane(net, THETA_SANE) {
                fault = fault | Fault::THETA_NET;
            }
            if !fault.is_empty() {
                self.hold_on_fault(j, th, fault);
                continue;
            }
            if !self.has_safe[j] {
                self.last_safe[j] = th.clamp(self.lo[j], self.hi[j]);
                self.has_safe[j] = true;
            }
            if !self.anchor_valid[j] {
                self.anchor[j] = th;
                self.anchor_valid[j] = true;
            }
            let raw = tau_s - tau_a;
            let (scheme, mode, delta) = if calibrating {
                self.calib_sum[j] += raw;
                self.calib_n[j] += 1;
                self.out.tau_ext_hat[j] = 0.0;
                (self.anchor[j], JointMode::Calibrating, self.delta(j))
            } else {
                let x = (raw - self.offset[j]).clamp(-TAU_SANE, TAU_SANE);
                self.tau_filt[j] += self.alpha * (x - self.tau_filt[j]);
                self.out.tau_ext_hat[j] = self.tau_filt[j];
                match role {
                    Role::Learned(k) => self.learned_scheme(j, k, th, net, inter),
                    Role::Held(i) => (
                        self.cfg.held_reference[i],
                        JointMode::Held,
                        self.cfg.held_delta,
                    ),
                }
            };
            let target = safe_target(th, scheme, delta, self.lo[j], self.hi[j]);
            if !target.is_finite() {
                self.hold_on_fault(j, th, Fault::THETA_HAT);
                continue;
            }
            self.last_safe[j] = target;
            self.out.theta_star[j] = target;
            self.out.mode[j] = mode;
            self.out.faults[j] = Fault::NONE;
            if let Role::Learned(k) = role {
                self.out.u_int[j] = self.u_int(k);
            }
        }
        self.ticks += 1;
        if self.ticks == u64::from(self.cfg.calibration_ticks) {
            self.finish_calibration();
        }
        &self.out
    }

    fn delta(&self, j: usize) -> f64 {
        match self.role[j] {
            Role::Learned(k) => self.cfg.delta[k],
            Role::Held(_) => self.cfg.held_delta,
        }
    }

    /// Clipped integral term f(eta_i sum tau_ext_hat) of learned joint k (spec 5.4).
    fn u_int(&self, k: usize) -> f64 {
        clip(self.cfg.eta_i[k] * self.integral[k], self.cfg.u_max[k])
    }

    /// Switching (spec 5.2) and the scheme's target (spec 5.3-5.5) of joint j, learned joint k.
    fn learned_scheme(
        &mut self,
        j: usize,
        k: usize,
        th: f64,
        net: f64,
        inter: bool,
    ) -> (f64, JointMode, f64) {
        let c = &self.cfg;
        let tau = self.tau_filt[j];
        let th_switch = if inter {
            c.tau_th[k]
        } else {
            c.tau_th_teach[k]
        };
        let was = self.compliant[k];
        let now = if was {
            tau.abs() > th_switch
        } else if tau.abs() > th_switch + c.hysteresis[k] {
            self.dwell[k] += 1;
            self.dwell[k] > c.dwell_ticks
        } else {
            self.dwell[k] = 0;
            false
        };
        self.compliant[k] = now;
        if !now {
            self.integral[k] = 0.0;
            if was {
                self.dwell[k] = 0;
                self.anchor[j] = th;
            }
        }
        let delta = c.delta[k];
        if now {
            self.dwell[k] = 0;
            let (eta_i, u_max) = (c.eta_i[k], c.u_max[k]);
            let bound = if eta_i > 0.0 { u_max / eta_i } else { 0.0 };
            self.integral[k] = (self.integral[k] + tau).clamp(-bound, bound);
            let theta_ext = ext_scheme(th, tau, c.eta_p[k], self.u_int(k));
            let c = &self.cfg;
            let scheme = if inter {
                compliant_scheme(theta_ext, net, th, c.eta_n[k], c.s_max[k])
            } else {
                theta_ext
            };
            (scheme, JointMode::Compliant, delta)
        } else if inter {
            let scheme = active_scheme(net, th, c.eta_min[k], c.eta_max[k], c.e_c[k]);
            (scheme, JointMode::Active, delta)
        } else {
            (self.anchor[j], JointMode::Hold, delta)
        }
    }

    /// Fault path: hold the last safe target (saturated toward it when theta_hat is usable).
    fn hold_on_fault(&mut self, j: usize, th: f64, fault: Fault) {
        if let Role::Learned(k) = self.role[j] {
            self.integral[k] = 0.0;
            self.compliant[k] = false;
            self.dwell[k] = 0;
        }
        let target = if sane(th, THETA_SANE) {
            let goal = if self.has_safe[j] {
                self.last_safe[j]
            } else {
                th
            };
            safe_target(th, goal, self.delta(j), self.lo[j], self.hi[j])
        } else {
            self.last_safe[j]
        };
        self.out.theta_star[j] = target;
        self.out.mode[j] = JointMode::Fault;
        self.out.faults[j] = fault;
        self.out.u_int[j] = 0.0;
        self.out.any_fault = true;
        self.fault_ticks[j] += 1;
    }

    fn finish_calibration(&mut self) {
        for j in 0..self.n_joints() {
            let n = self.calib_n[j];
            self.offset[j] = if n > 0 {
                self.calib_sum[j] / f64::from(n)
            } else {
                0.0
            };
            self.tau_filt[j] = 0.0;
        }
    }
}
