//! Closed loop with the simulated Torobo (spec section 6): controller 100 Hz, planner, servo and
//! physics 1 kHz, torque sensing with noise, perturbed controller-side model for tau_act.
//!
//! Run with `--nocapture` to see the measured numbers quoted in docs/hybrid-ctrl.md.

mod common;

use common::{N_JOINTS, N_LEARNED, RIGHT_ELBOW};
use hybrid_ctrl::{Controller, JointMode, RobotMode, TickInput, TorqueAverager};
use torobo_model::nalgebra::Vector3;
use torobo_model::{ExtForce, FrameId, Model, Plant, PlantConfig, RobotDescription};

/// Arms lowered (shoulder flexion 1.2 rad) with the elbows bent (0.8 rad); torso/head at 0.
fn posture() -> [f64; N_JOINTS] {
    let arm = [0.0, 1.2, 0.0, 0.8, 0.0, 0.0];
    let mut q = [0.0; N_JOINTS];
    q[..6].copy_from_slice(&arm);
    q[6..12].copy_from_slice(&arm);
    q
}

/// Controller + plant at the rates of spec section 6.
struct Rig {
    plant: Plant,
    ctrl: Controller,
    avg: TorqueAverager,
    v_prev: [f64; N_JOINTS],
    a: [f64; N_JOINTS],
    input: TickInput,
    wrist: FrameId,
    wrench: Vec<ExtForce>,
    theta: [f64; N_JOINTS],
    tau: [f64; N_JOINTS],
    /// Joint whose sensed angle and torque read NaN in the next period (a sensor dropout).
    dropout: Option<usize>,
}

impl Rig {
    fn new(seed: u64) -> Rig {
        let model = Model::torobo();
        let (lo, hi) = (model.q_min().to_vec(), model.q_max().to_vec());
        let wrist = model.frame("right_arm/flange").unwrap();
        let cfg = PlantConfig {
            seed,
            ..RobotDescription::torobo().plant().clone()
        };
        let mut plant = Plant::new(model, cfg).unwrap();
        plant.reset(&posture()).unwrap();
        let mut ctrl = Controller::new(common::torobo_cfg(), &lo, &hi, &common::learned()).unwrap();
        ctrl.reset(Some(&posture())).unwrap();
        Rig {
            plant,
            ctrl,
            avg: TorqueAverager::new(N_JOINTS),
            v_prev: [0.0; N_JOINTS],
            a: [0.0; N_JOINTS],
            input: common::input(),
            wrist,
            wrench: Vec::with_capacity(1),
            theta: posture(),
            tau: [0.0; N_JOINTS],
            dropout: None,
        }
    }

    /// One controller period: 10 plant ticks under `force` at the right wrist (world axes,
    /// N), then one controller tick on the sensed values; returns the controller's output.
    fn period(&mut self, theta_net: &[f64; N_LEARNED], force: Option<Vector3<f64>>) {
        self.wrench.clear();
        if let Some(f) = force {
            self.wrench.push(ExtForce {
                frame: self.wrist,
                point: Vector3::zeros(),
                force: f,
                torque: Vector3::zeros(),
            });
        }
        let dt = self.plant.config().dt;
        for _ in 0..self.plant.config().controller_ticks {
            // Motion of this servo tick: sensed angle and driver velocity before it, and the
            // acceleration from the driver velocities before and after it.
            self.theta.copy_from_slice(self.plant.sensed().0);
            self.v_prev.copy_from_slice(self.plant.v());
            self.plant.step(&self.wrench).unwrap();
            for j in 0..N_JOINTS {
                self.a[j] = (self.plant.v()[j] - self.v_prev[j]) / dt;
            }
            self.tau.copy_from_slice(self.plant.sensed().1);
            let tau_act = self.plant.tau_act(&self.theta, &self.v_prev, &self.a);
            self.avg.add(&self.tau, tau_act);
        }
        self.theta.copy_from_slice(self.plant.sensed().0);
        self.input.theta_hat.copy_from_slice(&self.theta);
        self.input.theta_net.copy_from_slice(theta_net);
        self.avg
            .take_into(&mut self.input.tau_hat, &mut self.input.tau_act);
        if let Some(j) = self.dropout {
            self.input.theta_hat[j] = f64::NAN;
            self.input.tau_hat[j] = f64::INFINITY;
        }
        let out = self.ctrl.tick(&self.input);
        self.plant.set_target(&out.theta_star).unwrap();
    }

    /// Hold the posture until the offset calibration is over.
    fn calibrate(&mut self) {
        let mut net = [0.0; N_LEARNED];
        net.copy_from_slice(&posture()[..N_LEARNED]);
        while self.ctrl.calibrating() {
            self.period(&net, None);
        }
    }

    /// Joint torques J^T F of a force at the right wrist at the current posture.
    fn wrist_torques(&mut self, f: &Vector3<f64>) -> [f64; N_JOINTS] {
        let jac = self.plant.frame_jacobian(self.wrist, &Vector3::zeros());
        let mut t = [0.0; N_JOINTS];
        for (j, tj) in t.iter_mut().enumerate() {
            *tj = (0..3).map(|r| jac[(r, j)] * f[r]).sum();
        }
        t
    }
}

/// A sinusoidal reference around the posture (0.15 Hz, a different amplitude per joint),
/// sampled and held at the network rate of 4 Hz like theta_net (steps up to 0.1 rad).
fn sine_reference(t: f64) -> [f64; N_LEARNED] {
    const AMP: [f64; 6] = [0.3, 0.25, 0.4, 0.4, 0.4, 0.4];
    let w = 2.0 * std::f64::consts::PI * 0.15;
    let t = (t * 4.0).floor() / 4.0;
    let q0 = posture();
    let mut net = [0.0; N_LEARNED];
    for j in 0..N_LEARNED {
        net[j] = q0[j] + AMP[j % 6] * (w * t).sin();
    }
    net
}

#[test]
fn no_person_tracks_a_sine_and_never_goes_compliant() {
    let mut rig = Rig::new(1);
    rig.calibrate();
    let cfg = rig.ctrl.config().clone();
    let periods = 800; // 8 s: 1.2 cycles
    let mut max_err = [0.0f64; N_LEARNED];
    let mut sq_err = [0.0f64; N_LEARNED];
    let mut max_ratio = [0.0f64; N_LEARNED];
    let mut max_speed = [0.0f64; N_LEARNED];
    let mut max_residual = [0.0f64; N_LEARNED];
    let mut prev = rig.theta;
    let mut n = 0.0;
    for k in 0..periods {
        let t = k as f64 * 0.01;
        let net = sine_reference(t);
        rig.period(&net, None);
        let out = rig.ctrl.output();
        for (j, ratio) in max_ratio.iter_mut().enumerate() {
            assert_ne!(
                out.mode[j],
                JointMode::Compliant,
                "joint {j} compliant at t = {t}"
            );
            *ratio = ratio.max(out.tau_ext_hat[j].abs() / cfg.tau_th[j]);
        }
        assert!(!out.any_fault);
        for j in 0..N_LEARNED {
            max_speed[j] = max_speed[j].max((rig.theta[j] - prev[j]).abs() / 0.01);
        }
        prev = rig.theta;
        if t >= 1.0 {
            for j in 0..N_LEARNED {
                let e = rig.theta[j] - net[j];
                max_err[j] = max_err[j].max(e.abs());
                if k % 25 == 24 {
                    // Last period before the next network step.
                    max_residual[j] = max_residual[j].max(e.abs());
                }
                sq_err[j] += e * e;
            }
            n += 1.0;
        }
    }
    let rms: Vec<f64> = sq_err.iter().map(|s| (s / n).sqrt()).collect();
    eprintln!("(a) max |theta_hat - theta_net| per joint (rad): {max_err:.4?}");
    eprintln!("(a) rms per joint (rad): {rms:.4?}");
    eprintln!("(a) max error just before the next 4 Hz step (rad): {max_residual:.4?}");
    eprintln!("(a) max |tau_ext_hat| / tau_th per joint: {max_ratio:.3?}");
    eprintln!("(a) peak speed per joint (rad/s): {max_speed:.3?}");
    for j in 0..N_LEARNED {
        // Bounded: at most a network step (<= 0.094 rad here) plus a small residual.
        assert!(
            max_err[j] < 0.15,
            "joint {j}: tracking error {}",
            max_err[j]
        );
        assert!(
            max_residual[j] < 0.05,
            "joint {j}: residual {}",
            max_residual[j]
        );
        assert!(
            max_ratio[j] < 1.0,
            "joint {j}: model error reaches the threshold"
        );
        // Smooth: no faster than 3x the reference's peak speed (0.38 rad/s at amplitude 0.4).
        assert!(max_speed[j] < 1.2, "joint {j}: peak speed {}", max_speed[j]);
    }
}

/// Record of the push scenario, one entry per controller period.
struct PushRun {
    /// Periods of the push onset, full push, release start and end of the run.
    t_on: usize,
    t_full: usize,
    t_off: usize,
    /// Measured angles, modes and estimates per period.
    theta: Vec<[f64; N_JOINTS]>,
    mode: Vec<Vec<JointMode>>,
    tau_ext: Vec<Vec<f64>>,
    /// J^T F applied at the wrist, per period (at the posture where the period started).
    tau_applied: Vec<[f64; N_JOINTS]>,
    /// J^T F of the full push at its onset posture.
    tau_push: [f64; N_JOINTS],
    /// The constant reference.
    net: [f64; N_LEARNED],
}

/// Hold a constant reference; push the right wrist along the elbow's Jacobian column so that
/// the elbow feels `elbow_torque` (ramped over 0.1 s), for `push_s`, then release (0.1 s ramp).
fn push_scenario(seed: u64, elbow_torque: f64, push_s: f64, after_s: f64) -> PushRun {
    let mut rig = Rig::new(seed);
    rig.calibrate();
    let mut net = [0.0; N_LEARNED];
    net.copy_from_slice(&posture()[..N_LEARNED]);
    let (t_on, ramp) = (50, 10);
    let t_full = t_on + ramp;
    let t_off = t_full + (push_s * 100.0) as usize;
    let t_end = t_off + ramp + (after_s * 100.0) as usize;
    let mut dir = Vector3::zeros();
    let mut tau_push = [0.0; N_JOINTS];
    let mut run = PushRun {
        t_on,
        t_full,
        t_off,
        theta: Vec::with_capacity(t_end),
        mode: Vec::with_capacity(t_end),
        tau_ext: Vec::with_capacity(t_end),
        tau_applied: Vec::with_capacity(t_end),
        tau_push,
        net,
    };
    for k in 0..t_end {
        if k == t_on {
            // Linear Jacobian column of the elbow at the wrist: the force that loads it most.
            let col = Vector3::new(
                rig.wrist_torques(&Vector3::x())[RIGHT_ELBOW],
                rig.wrist_torques(&Vector3::y())[RIGHT_ELBOW],
                rig.wrist_torques(&Vector3::z())[RIGHT_ELBOW],
            );
            dir = col * (elbow_torque / col.norm_squared());
            tau_push = rig.wrist_torques(&dir);
            run.tau_push = tau_push;
        }
        let s = if k < t_on {
            0.0
        } else if k < t_full {
            (k - t_on) as f64 / ramp as f64
        } else if k < t_off {
            1.0
        } else if k < t_off + ramp {
            1.0 - (k - t_off) as f64 / ramp as f64
        } else {
            0.0
        };
        let force = (s > 0.0).then(|| dir * s);
        run.tau_applied.push(rig.wrist_torques(&(dir * s)));
        rig.period(&net, force);
        let out = rig.ctrl.output();
        assert!(!out.any_fault);
        run.theta.push(rig.theta);
        run.mode.push(out.mode.clone());
        run.tau_ext.push(out.tau_ext_hat.clone());
    }
    run
}

#[test]
fn a_steady_wrist_push_yields_the_pushed_joints_only() {
    let run = push_scenario(2, 1.0, 1.0, 0.0);
    let cfg = common::torobo_cfg();
    eprintln!("(b) J^T F of the push (N m): {:.3?}", &run.tau_push[6..12]);
    let last = run.theta[run.t_off - 1];
    let moved: Vec<f64> = (0..N_LEARNED).map(|j| last[j] - run.net[j]).collect();
    eprintln!(
        "(b) displacement at the end of the push (rad): {:.4?}",
        &moved[6..12]
    );
    let mut compliant_share = [0.0; N_LEARNED];
    for k in run.t_full..run.t_off {
        for (share, mode) in compliant_share.iter_mut().zip(&run.mode[k]) {
            if *mode == JointMode::Compliant {
                *share += 1.0 / (run.t_off - run.t_full) as f64;
            }
        }
    }
    eprintln!(
        "(b) share of the push spent compliant: {:.2?}",
        &compliant_share[6..12]
    );
    for j in 0..N_LEARNED {
        let load = run.tau_push[j].abs() / cfg.tau_th[j];
        if load > 1.5 {
            // Pushed well above threshold: compliant and yields in the push direction.
            assert!(
                compliant_share[j] > 0.9,
                "joint {j}: compliant {:.2}",
                compliant_share[j]
            );
            assert!(
                moved[j] * run.tau_push[j].signum() > 0.1,
                "joint {j} yields: {}",
                moved[j]
            );
        } else if load < 0.5 {
            // Loaded well below threshold: never compliant, keeps tracking.
            assert!(
                run.mode.iter().all(|m| m[j] != JointMode::Compliant),
                "joint {j}"
            );
            let worst = run
                .theta
                .iter()
                .map(|q| (q[j] - run.net[j]).abs())
                .fold(0.0, f64::max);
            assert!(worst < 0.01, "joint {j}: tracking error {worst}");
        }
    }
    assert!(run.tau_push[RIGHT_ELBOW].abs() / cfg.tau_th[RIGHT_ELBOW] > 1.5);
    // The estimate follows the applied torque (filter lag aside).
    let mut worst = 0.0f64;
    for k in run.t_full + 20..run.t_off {
        worst = worst.max((run.tau_ext[k][RIGHT_ELBOW] - run.tau_applied[k][RIGHT_ELBOW]).abs());
    }
    eprintln!("(b) elbow: max |tau_ext_hat - J^T F| during the push: {worst:.3} N m");
    assert!(worst < 0.15, "the estimate sees the push: error {worst}");
}

#[test]
fn after_the_push_the_elbow_returns_without_overshoot() {
    let run = push_scenario(3, 1.0, 0.5, 4.0);
    let j = RIGHT_ELBOW;
    let sign = (run.theta[run.t_off][j] - run.net[j]).signum();
    let start = (run.theta[run.t_off][j] - run.net[j]).abs();
    assert!(start > 0.05, "the push moved the elbow: {start}");
    let after = &run.theta[run.t_off..];
    let overshoot = after
        .iter()
        .map(|q| -(q[j] - run.net[j]) * sign)
        .fold(0.0, f64::max);
    let settle = after
        .iter()
        .position(|q| (q[j] - run.net[j]).abs() < 0.01)
        .map(|k| k as f64 * 0.01);
    let fin = (after.last().unwrap()[j] - run.net[j]).abs();
    eprintln!(
        "(c) elbow: displaced {start:.3} rad, overshoot {overshoot:.4} rad, within 0.01 rad after {settle:?} s, final error {fin:.4} rad"
    );
    assert!(overshoot < 0.02, "overshoot {overshoot}");
    assert!(fin < 0.005, "final error {fin}");
    let back = run.mode[run.t_off..]
        .iter()
        .position(|m| m[j] == JointMode::Active);
    assert!(back.is_some(), "the elbow returns to the active scheme");
    let _ = run.t_on;
}

#[test]
fn teach_mode_follows_a_push_and_holds_the_pose_after_release() {
    let mut rig = Rig::new(4);
    rig.calibrate();
    rig.ctrl.set_robot_mode(RobotMode::Teach);
    let net = [f64::NAN; N_LEARNED];
    let start = rig.theta;
    let col = Vector3::new(
        rig.wrist_torques(&Vector3::x())[RIGHT_ELBOW],
        rig.wrist_torques(&Vector3::y())[RIGHT_ELBOW],
        rig.wrist_torques(&Vector3::z())[RIGHT_ELBOW],
    );
    // 0.6 N m at the elbow for 0.8 s (teaching threshold 0.25 N m), then let go.
    let force = col * (0.6 / col.norm_squared());
    for _ in 0..80 {
        rig.period(&net, Some(force));
    }
    assert_eq!(rig.ctrl.output().mode[RIGHT_ELBOW], JointMode::Compliant);
    for _ in 0..50 {
        rig.period(&net, None);
    }
    let released = rig.theta;
    for _ in 0..200 {
        rig.period(&net, None);
        assert!(
            !rig.ctrl.output().any_fault,
            "theta_net is not read in M_teach"
        );
    }
    let moved = released[RIGHT_ELBOW] - start[RIGHT_ELBOW];
    let drift = (0..N_LEARNED)
        .map(|j| (rig.theta[j] - released[j]).abs())
        .fold(0.0, f64::max);
    let untouched = (0..6)
        .map(|j| (rig.theta[j] - start[j]).abs())
        .fold(0.0, f64::max);
    eprintln!("(teach) elbow moved {moved:.3} rad; drift over 2 s after release {drift:.2e} rad; left arm {untouched:.2e} rad");
    assert!(moved > 0.1, "the push taught a new elbow angle: {moved}");
    assert!(drift < 2e-3, "the released pose is held: drift {drift}");
    assert!(untouched < 2e-3, "the unpushed arm holds: {untouched}");
    assert_eq!(rig.ctrl.output().mode[RIGHT_ELBOW], JointMode::Hold);
}

#[test]
fn a_sensor_dropout_holds_the_joint_and_tracking_resumes() {
    let mut rig = Rig::new(5);
    rig.calibrate();
    let mut worst_after = 0.0f64;
    let mut held = None;
    for k in 0..300 {
        let t = k as f64 * 0.01;
        let net = sine_reference(t);
        rig.dropout = (100..120).contains(&k).then_some(RIGHT_ELBOW);
        rig.period(&net, None);
        let out = rig.ctrl.output();
        assert!(out.theta_star.iter().all(|x| x.is_finite()));
        if rig.dropout.is_some() {
            assert_eq!(out.mode[RIGHT_ELBOW], JointMode::Fault);
            let target = out.theta_star[RIGHT_ELBOW];
            assert_eq!(
                *held.get_or_insert(target),
                target,
                "holds the last safe target"
            );
            let off = (rig.plant.q()[RIGHT_ELBOW] - target).abs();
            if k == 119 {
                eprintln!("(dropout) true elbow 0.2 s into the dropout: {off:.4} rad from the held target");
                assert!(off < 0.01, "the robot holds the joint: {off}");
            }
            for j in (0..N_LEARNED).filter(|&j| j != RIGHT_ELBOW) {
                assert_eq!(out.mode[j], JointMode::Active, "joint {j} unaffected");
            }
        } else if k >= 200 {
            worst_after = worst_after.max((rig.theta[RIGHT_ELBOW] - net[RIGHT_ELBOW]).abs());
            assert_ne!(out.mode[RIGHT_ELBOW], JointMode::Compliant);
        }
    }
    eprintln!("(dropout) elbow error 0.8-2 s after a 0.2 s dropout: max {worst_after:.4} rad");
    assert_eq!(rig.ctrl.fault_ticks()[RIGHT_ELBOW], 20);
    assert!(worst_after < 0.15, "tracking resumes: {worst_after}");
}
