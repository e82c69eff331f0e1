//! The whole-robot controller: one [`Controller::tick`] per controller period (100 Hz).

use crate::laws::{active_scheme, clip, compliant_scheme, ext_scheme, safe_target};
use crate::{ControllerConfig, CtrlError, N_JOINTS, N_LEARNED};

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

/// Inputs of one tick; the caller owns one and overwrites it every tick (no allocation).
#[derive(Debug, Clone, PartialEq)]
pub struct TickInput {
    /// Network reference theta_net of the learned joints, rad (ignored in `M_teach`).
    pub theta_net: [f64; N_LEARNED],
    /// Measured joint angles theta_hat, rad.
    pub theta_hat: [f64; N_JOINTS],
    /// Sensed joint torques tau_hat, N m.
    pub tau_hat: [f64; N_JOINTS],
    /// Inverse-dynamics prediction tau_act of the current motion, N m.
    pub tau_act: [f64; N_JOINTS],
}

impl TickInput {
    /// Overwrite all four inputs from slices (e.g. `DVector::as_slice()`); checks the lengths
    /// (12, 16, 16, 16) and leaves `self` unchanged on error. Does not allocate.
    pub fn fill(
        &mut self,
        theta_net: &[f64],
        theta_hat: &[f64],
        tau_hat: &[f64],
        tau_act: &[f64],
    ) -> Result<(), CtrlError> {
        let checks = [
            ("theta_net", theta_net.len(), N_LEARNED),
            ("theta_hat", theta_hat.len(), N_JOINTS),
            ("tau_hat", tau_hat.len(), N_JOINTS),
            ("tau_act", tau_act.len(), N_JOINTS),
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

impl Default for TickInput {
    fn default() -> Self {
        Self {
            theta_net: [0.0; N_LEARNED],
            theta_hat: [0.0; N_JOINTS],
            tau_hat: [0.0; N_JOINTS],
            tau_act: [0.0; N_JOINTS],
        }
    }
}

/// Outputs of one tick, owned by the controller and overwritten by the next tick.
#[derive(Debug, Clone, PartialEq)]
pub struct TickOutput {
    /// Targets theta*_{t+1}, rad: always finite and inside the joint limits.
    pub theta_star: [f64; N_JOINTS],
    /// Mode of each joint in this tick.
    pub mode: [JointMode; N_JOINTS],
    /// Filtered, offset-corrected external-torque estimate tau_ext_hat, N m (0 while calibrating).
    pub tau_ext_hat: [f64; N_JOINTS],
    /// Clipped integral term f(eta_i sum tau_ext_hat) of the compliant scheme, rad.
    pub u_int: [f64; N_JOINTS],
    /// Fault flags of each joint in this tick.
    pub faults: [Fault; N_JOINTS],
    /// True when any joint has a fault in this tick.
    pub any_fault: bool,
    /// Index of this tick since construction or [`Controller::reset`] (0-based).
    pub tick: u64,
}

impl Default for TickOutput {
    fn default() -> Self {
        Self {
            theta_star: [0.0; N_JOINTS],
            mode: [JointMode::Calibrating; N_JOINTS],
            tau_ext_hat: [0.0; N_JOINTS],
            u_int: [0.0; N_JOINTS],
            faults: [Fault::NONE; N_JOINTS],
            any_fault: false,
            tick: 0,
        }
    }
}

/// Hybrid intermittent controller of the 16-joint robot (spec section 5).
///
/// Joints 0..12 are the learned arm joints (hybrid or teach scheme), joints 12..16 the torso
/// and head (held at `held_reference`). All state is preallocated; `tick` does not allocate and
/// is a deterministic function of the configuration and the sequence of inputs.
#[derive(Debug, Clone)]
pub struct Controller {
    cfg: ControllerConfig,
    lo: [f64; N_JOINTS],
    hi: [f64; N_JOINTS],
    alpha: f64,
    mode: RobotMode,
    /// Ticks since reset.
    ticks: u64,
    /// Offset of tau_hat - tau_act measured at start-up, N m.
    offset: [f64; N_JOINTS],
    calib_sum: [f64; N_JOINTS],
    calib_n: [u32; N_JOINTS],
    /// Low-pass state: tau_ext_hat, N m.
    tau_filt: [f64; N_JOINTS],
    /// Anti-windup-clamped sum of tau_ext_hat over the compliant ticks, N m tick.
    integral: [f64; N_LEARNED],
    compliant: [bool; N_LEARNED],
    dwell: [u32; N_LEARNED],
    /// Pose held while calibrating and, in `M_teach`, while not pushed.
    anchor: [f64; N_JOINTS],
    anchor_valid: [bool; N_JOINTS],
    /// Last target emitted by a fault-free tick (initially the limits-clipped zero).
    last_safe: [f64; N_JOINTS],
    has_safe: [bool; N_JOINTS],
    fault_ticks: [u64; N_JOINTS],
    out: TickOutput,
}

#[inline]
fn sane(x: f64, bound: f64) -> bool {
    x.is_finite() && x.abs() <= bound
}

impl Controller {
    /// Build a controller for joints with limits [limits_lo, limits_hi] (rad); validates the
    /// configuration, the limits and that the held references lie inside them.
    pub fn new(
        config: ControllerConfig,
        limits_lo: [f64; N_JOINTS],
        limits_hi: [f64; N_JOINTS],
    ) -> Result<Self, CtrlError> {
        config.validate()?;
        for j in 0..N_JOINTS {
            let (lo, hi) = (limits_lo[j], limits_hi[j]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(CtrlError::InvalidLimits { joint: j, lo, hi });
            }
        }
        for (i, &r) in config.held_reference.iter().enumerate() {
            let j = N_LEARNED + i;
            if r < limits_lo[j] || r > limits_hi[j] {
                return Err(CtrlError::HeldReferenceOutsideLimits {
                    index: i,
                    joint: j,
                    value: r,
                    lo: limits_lo[j],
                    hi: limits_hi[j],
                });
            }
        }
        let alpha = config.filter_alpha();
        let mut c = Self {
            cfg: config,
            lo: limits_lo,
            hi: limits_hi,
            alpha,
            mode: RobotMode::Inter,
            ticks: 0,
            offset: [0.0; N_JOINTS],
            calib_sum: [0.0; N_JOINTS],
            calib_n: [0; N_JOINTS],
            tau_filt: [0.0; N_JOINTS],
            integral: [0.0; N_LEARNED],
            compliant: [false; N_LEARNED],
            dwell: [0; N_LEARNED],
            anchor: [0.0; N_JOINTS],
            anchor_valid: [false; N_JOINTS],
            last_safe: [0.0; N_JOINTS],
            has_safe: [false; N_JOINTS],
            fault_ticks: [0; N_JOINTS],
            out: TickOutput::default(),
        };
        c.reset(None)?;
        Ok(c)
    }

    /// Restart from scratch: calibration again, zero filter, integrals and counters.
    ///
    /// `posture` (rad), when given, becomes the last safe target of every joint (clipped into
    /// the limits), used if the very first ticks are faulty; otherwise that fallback is 0
    /// clipped into the limits. Pass the robot's current posture when you have it.
    pub fn reset(&mut self, posture: Option<&[f64; N_JOINTS]>) -> Result<(), CtrlError> {
        if let Some(p) = posture {
            if let Some(j) = p.iter().position(|v| !sane(*v, THETA_SANE)) {
                return Err(CtrlError::NonFinitePosture {
                    joint: j,
                    value: p[j],
                });
            }
        }
        self.ticks = 0;
        self.offset = [0.0; N_JOINTS];
        self.calib_sum = [0.0; N_JOINTS];
        self.calib_n = [0; N_JOINTS];
        self.tau_filt = [0.0; N_JOINTS];
        self.integral = [0.0; N_LEARNED];
        self.compliant = [false; N_LEARNED];
        self.dwell = [0; N_LEARNED];
        self.anchor_valid = [false; N_JOINTS];
        self.fault_ticks = [0; N_JOINTS];
        for j in 0..N_JOINTS {
            let p = posture.map_or(0.0, |p| p[j]);
            self.last_safe[j] = p.clamp(self.lo[j], self.hi[j]);
            self.has_safe[j] = posture.is_some();
            self.anchor[j] = self.last_safe[j];
        }
        self.out = TickOutput::default();
        self.out.theta_star = self.last_safe;
        Ok(())
    }

    /// Switch the whole robot between `M_teach` and `M_inter`. Integrals, dwell counters and
    /// compliant flags restart; in `M_teach` every joint first holds the pose sensed next.
    pub fn set_robot_mode(&mut self, mode: RobotMode) {
        if mode == self.mode {
            return;
        }
        self.mode = mode;
        self.integral = [0.0; N_LEARNED];
        self.compliant = [false; N_LEARNED];
        self.dwell = [0; N_LEARNED];
        self.anchor_valid[..N_LEARNED].fill(false);
    }

    /// Current robot mode.
    pub fn robot_mode(&self) -> RobotMode {
        self.mode
    }

    /// The validated configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// Joint limits (lo, hi), rad.
    pub fn limits(&self) -> (&[f64; N_JOINTS], &[f64; N_JOINTS]) {
        (&self.lo, &self.hi)
    }

    /// True while the start-up offset calibration runs.
    pub fn calibrating(&self) -> bool {
        self.ticks < u64::from(self.cfg.calibration_ticks)
    }

    /// Offsets of tau_hat - tau_act found by the calibration, N m (zero before it ends).
    pub fn torque_offset(&self) -> &[f64; N_JOINTS] {
        &self.offset
    }

    /// Ticks with a fault, per joint, since the last reset.
    pub fn fault_ticks(&self) -> &[u64; N_JOINTS] {
        &self.fault_ticks
    }

    /// The outputs of the last tick.
    pub fn output(&self) -> &TickOutput {
        &self.out
    }

    /// One controller tick: estimate tau_ext_hat, switch each joint, apply its scheme and the
    /// safety saturation, and return the targets theta*_{t+1}.
    pub fn tick(&mut self, input: &TickInput) -> &TickOutput {
        let calibrating = self.calibrating();
        let inter = self.mode == RobotMode::Inter;
        self.out.any_fault = false;
        self.out.tick = self.ticks;
        for j in 0..N_JOINTS {
            let learned = j < N_LEARNED;
            let (th, tau_s, tau_a) = (input.theta_hat[j], input.tau_hat[j], input.tau_act[j]);
            let net = if learned { input.theta_net[j] } else { 0.0 };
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
                if learned {
                    self.learned_scheme(j, th, net, inter)
                } else {
                    (
                        self.cfg.held_reference[j - N_LEARNED],
                        JointMode::Held,
                        self.cfg.held_delta,
                    )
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
            if learned {
                self.out.u_int[j] = self.u_int(j);
            }
        }
        self.ticks += 1;
        if self.ticks == u64::from(self.cfg.calibration_ticks) {
            self.finish_calibration();
        }
        &self.out
    }

    fn delta(&self, j: usize) -> f64 {
        if j < N_LEARNED {
            self.cfg.delta[j]
        } else {
            self.cfg.held_delta
        }
    }

    /// Clipped integral term f(eta_i sum tau_ext_hat) of joint j (spec 5.4).
    fn u_int(&self, j: usize) -> f64 {
        clip(self.cfg.eta_i[j] * self.integral[j], self.cfg.u_max[j])
    }

    /// Switching (spec 5.2) and the scheme's target (spec 5.3-5.5) of a learned joint.
    fn learned_scheme(
        &mut self,
        j: usize,
        th: f64,
        net: f64,
        inter: bool,
    ) -> (f64, JointMode, f64) {
        let c = &self.cfg;
        let tau = self.tau_filt[j];
        let th_switch = if inter {
            c.tau_th[j]
        } else {
            c.tau_th_teach[j]
        };
        let was = self.compliant[j];
        let now = if was {
            tau.abs() > th_switch
        } else if tau.abs() > th_switch + c.hysteresis[j] {
            self.dwell[j] += 1;
            self.dwell[j] > c.dwell_ticks
        } else {
            self.dwell[j] = 0;
            false
        };
        self.compliant[j] = now;
        if !now {
            self.integral[j] = 0.0;
            if was {
                self.dwell[j] = 0;
                self.anchor[j] = th;
            }
        }
        let delta = c.delta[j];
        if now {
            self.dwell[j] = 0;
            let (eta_i, u_max) = (c.eta_i[j], c.u_max[j]);
            let bound = if eta_i > 0.0 { u_max / eta_i } else { 0.0 };
            self.integral[j] = (self.integral[j] + tau).clamp(-bound, bound);
            let theta_ext = ext_scheme(th, tau, c.eta_p[j], self.u_int(j));
            let c = &self.cfg;
            let scheme = if inter {
                compliant_scheme(theta_ext, net, th, c.eta_n[j], c.s_max[j])
            } else {
                theta_ext
            };
            (scheme, JointMode::Compliant, delta)
        } else if inter {
            let scheme = active_scheme(net, th, c.eta_min[j], c.eta_max[j], c.e_c[j]);
            (scheme, JointMode::Active, delta)
        } else {
            (self.anchor[j], JointMode::Hold, delta)
        }
    }

    /// Fault path: hold the last safe target (saturated toward it when theta_hat is usable).
    fn hold_on_fault(&mut self, j: usize, th: f64, fault: Fault) {
        if j < N_LEARNED {
            self.integral[j] = 0.0;
            self.compliant[j] = false;
            self.dwell[j] = 0;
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
        for j in 0..N_JOINTS {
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
