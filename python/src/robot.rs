//! The robot (`torobo_model`: URDF model, RNEA, gravity, CRBA, ABA, forward kinematics,
//! point Jacobians) and the hybrid controller (`hybrid_ctrl`).

use std::path::PathBuf;

use hybrid_ctrl::{Controller, RobotMode, TickInput};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use torobo_model::{
    aba, crba, forward_kinematics, gravity_torque, point_jacobian, rnea, Data, FrameId, Model,
    ModelError, RobotDescription, V3,
};

use crate::arg;
use crate::convert::{
    arr1, arr2, array_f64_any, check_readable, from_py, io_err, is_path, one_line, rust_err, to_py,
    value_err, vec_f64, with_suffix,
};

/// A robot model with its workspace (`torobo_model::Model` + `Data`): dynamics and kinematics
/// on numpy vectors of `nq` joint values.
#[pyclass(module = "pvrnn_hri._core", name = "Robot")]
pub struct PyRobot {
    model: Model,
    data: Data,
}

impl PyRobot {
    fn new(model: Model) -> Self {
        let data = Data::new(&model);
        Self { model, data }
    }

    fn q(&self, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
        vec_f64(obj, name, Some(self.model.nq())).map_err(|e| {
            let note = format!(
                " (the robot '{}' has {} joints)",
                self.model.name(),
                self.model.nq()
            );
            with_suffix(obj.py(), e, &note)
        })
    }

    fn frame_id(&self, frame: &str) -> PyResult<FrameId> {
        self.model
            .frame(frame)
            .map_err(|e| value_err(format!("frame: {e} (`frame_names` lists them)")))
    }
}

fn model_err(e: ModelError) -> PyErr {
    match &e {
        ModelError::Io { msg, .. } => {
            let kind = if msg.contains("No such file") {
                std::io::ErrorKind::NotFound
            } else {
                std::io::ErrorKind::Other
            };
            io_err(kind, e.to_string())
        }
        _ => rust_err(e),
    }
}

#[pymethods]
impl PyRobot {
    /// The bundled 16-joint Torobo (left arm 1-6, right arm 1-6, torso 1-2, head 1-2).
    #[staticmethod]
    fn load_default() -> Self {
        Self::new(Model::torobo())
    }

    /// A robot from a URDF file (`<stem>.armature.toml` beside it is read when present).
    #[staticmethod]
    fn from_urdf(#[pyo3(from_py_with = arg::path)] path: PathBuf) -> PyResult<Self> {
        Model::from_urdf_file(&path)
            .map(Self::new)
            .map_err(model_err)
    }

    /// Number of joints.
    #[getter]
    fn nq(&self) -> usize {
        self.model.nq()
    }

    /// Joint names in `q` order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.joint_names().to_vec()
    }

    /// Frame (link) names, usable in `fk` and `jacobian`.
    #[getter]
    fn frame_names(&self) -> Vec<String> {
        self.model.frames().iter().map(|f| f.name.clone()).collect()
    }

    /// Lower joint limits, rad.
    #[getter]
    fn q_min<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, self.model.q_min().to_vec())
    }

    /// Upper joint limits, rad.
    #[getter]
    fn q_max<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, self.model.q_max().to_vec())
    }

    /// Torque limits, N m.
    #[getter]
    fn tau_max<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr1(py, self.model.tau_max().to_vec())
    }

    /// Total mass, kg.
    #[getter]
    fn total_mass(&self) -> f64 {
        self.model.total_mass()
    }

    /// Inverse dynamics: `tau = M(q) a + C(q, v) v + g(q)` (N m), armature included.
    fn rnea<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
        a: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (q, v, a) = (self.q(q, "q")?, self.q(v, "v")?, self.q(a, "a")?);
        let tau = rnea(&self.model, &mut self.data, &q, &v, &a, &[]);
        Ok(arr1(py, tau.as_slice().to_vec()))
    }

    /// Gravity torques `g(q)`, N m.
    fn gravity<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.q(q, "q")?;
        let g = gravity_torque(&self.model, &mut self.data, &q);
        Ok(arr1(py, g.as_slice().to_vec()))
    }

    /// Joint-space mass matrix `M(q)` `(nq, nq)`, armature included.
    fn crba<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.q(q, "q")?;
        let n = self.model.nq();
        let m = crba(&self.model, &mut self.data, &q);
        let v: Vec<f64> = (0..n)
            .flat_map(|r| (0..n).map(move |c| (r, c)))
            .map(|(r, c)| m[(r, c)])
            .collect();
        Ok(arr2(py, v, n, n))
    }

    /// Forward dynamics: joint accelerations under torques `tau` at state `(q, v)`.
    fn aba<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (q, v, tau) = (self.q(q, "q")?, self.q(v, "v")?, self.q(tau, "tau")?);
        let ddq = aba(&self.model, &mut self.data, &q, &v, &tau, &[]);
        Ok(arr1(py, ddq.as_slice().to_vec()))
    }

    /// The world pose of frame `frame` at `q` as a 4x4 homogeneous matrix (m).
    fn fk<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        #[pyo3(from_py_with = arg::frame)] frame: String,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.q(q, "q")?;
        let f = self.frame_id(&frame)?;
        forward_kinematics(&self.model, &mut self.data, &q);
        let m = self.data.frame_pose(&self.model, f).to_homogeneous();
        let v: Vec<f64> = (0..4)
            .flat_map(|r| (0..4).map(move |c| (r, c)))
            .map(|(r, c)| m[(r, c)])
            .collect();
        Ok(arr2(py, v, 4, 4))
    }

    /// The `(6, nq)` Jacobian of the point `point` (frame coordinates, m) of frame `frame` at
    /// `q`: rows 0-2 linear velocity, rows 3-5 angular velocity, world axes.
    #[pyo3(signature = (q, frame, point = None))]
    fn jacobian<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        #[pyo3(from_py_with = arg::frame)] frame: String,
        point: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.q(q, "q")?;
        let f = self.frame_id(&frame)?;
        let p = match point {
            Some(p) => {
                let p = vec_f64(p, "point", Some(3))?;
                V3::new(p[0], p[1], p[2])
            }
            None => V3::zeros(),
        };
        let n = self.model.nq();
        let j = point_jacobian(&self.model, &mut self.data, &q, f, &p);
        let v: Vec<f64> = (0..6)
            .flat_map(|r| (0..n).map(move |c| (r, c)))
            .map(|(r, c)| j[(r, c)])
            .collect();
        Ok(arr2(py, v, 6, n))
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot('{}', nq={}, mass={:.3} kg)",
            self.model.name(),
            self.model.nq(),
            self.model.total_mass()
        )
    }
}

/// The hybrid intermittent controller (`hybrid_ctrl::Controller`, spec section 5) of a robot
/// (default the bundled 16-joint Torobo), one `tick` per control period.
#[pyclass(module = "pvrnn_hri._core", name = "Controller")]
pub struct PyController {
    inner: Controller,
    input: TickInput,
}

#[pymethods]
impl PyController {
    /// A controller of `robot` (the path of a robot description, `robots/<name>/<name>.toml`,
    /// docs/robots.md; `None`: the bundled Torobo) with `config` (a dict of `ControllerConfig`
    /// keys over the robot's values, missing keys keep them; or the path of a TOML file;
    /// `None`: the robot's values) and joint limits `limits_lo`, `limits_hi` (one value per
    /// joint of the robot, rad; default: the description's limits, the URDF's unless it
    /// overrides them: on the Torobo the spec's).
    #[new]
    #[pyo3(signature = (config = None, limits_lo = None, limits_hi = None, robot = None))]
    fn new(
        config: Option<&Bound<'_, PyAny>>,
        limits_lo: Option<&Bound<'_, PyAny>>,
        limits_hi: Option<&Bound<'_, PyAny>>,
        robot: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let robot = match robot {
            None => RobotDescription::torobo(),
            Some(r) => {
                let p = arg::path(r)?;
                check_readable(&p)?;
                RobotDescription::from_file(&p).map_err(|e| value_err(e.to_string()))?
            }
        };
        let base = hri_sim::sim::control_loop::controller_config(&robot)
            .map_err(|e| value_err(e.to_string()))?;
        let cfg = match config {
            None => base,
            Some(c) if is_path(c)? => {
                let p: PathBuf = c.extract()?;
                check_readable(&p)?;
                base.with_toml_file(&p)
                    .map_err(|e| value_err(e.to_string()))?
            }
            Some(c) => base
                .with_table(from_py(c, "controller config")?, "(dict `config`)")
                .map_err(|e| value_err(one_line(&e.to_string())))?,
        };
        let (n, nl) = (robot.n_joints(), robot.n_learned());
        let (lo0, hi0) = robot.code_limits();
        let (mut lo, mut hi) = (lo0.to_vec(), hi0.to_vec());
        if let Some(l) = limits_lo {
            lo = vec_f64(l, "limits_lo", Some(n))?;
        }
        if let Some(h) = limits_hi {
            hi = vec_f64(h, "limits_hi", Some(n))?;
        }
        let inner = Controller::new(cfg, &lo, &hi, &robot.learned_indices())
            .map_err(|e| value_err(e.to_string()))?;
        Ok(Self {
            inner,
            input: TickInput::new(nl, n),
        })
    }

    /// Joints of the robot (the length of `theta_hat`, `tau_hat`, `tau_act`, `theta_star`).
    #[getter]
    fn n_joints(&self) -> usize {
        self.input.theta_hat.len()
    }

    /// Joints the network learns (the length of `theta_net`).
    #[getter]
    fn n_learned(&self) -> usize {
        self.input.theta_net.len()
    }

    /// One tick (non-finite values are passed to the controller, whose fault handling makes
    /// those joints hold their last safe target): the network reference `theta_net`
    /// (`n_learned`, rad; the Torobo's 12), the measured angles `theta_hat` (`n_joints`, rad;
    /// the Torobo's 16), the sensed torques `tau_hat` (`n_joints`, N m) and the
    /// inverse-dynamics prediction `tau_act` (`n_joints`, N m) in; a dict out: `theta_star`
    /// (`n_joints` targets), `mode` (`n_joints` names), `tau_ext_hat`, `u_int`, `faults`
    /// (`n_joints` bit sets), `any_fault`, `tick`.
    fn tick<'py>(
        &mut self,
        py: Python<'py>,
        theta_net: &Bound<'py, PyAny>,
        theta_hat: &Bound<'py, PyAny>,
        tau_hat: &Bound<'py, PyAny>,
        tau_act: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let any = |o, name, n| array_f64_any(o, name, &[Some(n)]).map(|(v, _)| v);
        let (n, nl) = (self.n_joints(), self.n_learned());
        let tn = any(theta_net, "theta_net", nl)?;
        let th = any(theta_hat, "theta_hat", n)?;
        let ts = any(tau_hat, "tau_hat", n)?;
        let ta = any(tau_act, "tau_act", n)?;
        self.input
            .fill(&tn, &th, &ts, &ta)
            .map_err(|e| value_err(e.to_string()))?;
        let o = self.inner.tick(&self.input);
        let d = PyDict::new(py);
        d.set_item("theta_star", arr1(py, o.theta_star.to_vec()))?;
        d.set_item("mode", o.mode.iter().map(|&m| m.name()).collect::<Vec<_>>())?;
        d.set_item("tau_ext_hat", arr1(py, o.tau_ext_hat.to_vec()))?;
        d.set_item("u_int", arr1(py, o.u_int.to_vec()))?;
        d.set_item(
            "faults",
            numpy::IntoPyArray::into_pyarray(
                o.faults.iter().map(|f| f.bits()).collect::<Vec<u8>>(),
                py,
            ),
        )?;
        d.set_item("any_fault", o.any_fault)?;
        d.set_item("tick", o.tick)?;
        Ok(d)
    }

    /// Restarts calibration; with `posture` (`n_joints`, rad) the controller starts from it.
    #[pyo3(signature = (posture = None))]
    fn reset(&mut self, posture: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let p = match posture {
            Some(p) => Some(vec_f64(p, "posture", Some(self.n_joints()))?),
            None => None,
        };
        self.inner
            .reset(p.as_deref())
            .map_err(|e| value_err(e.to_string()))
    }

    /// The robot mode: `"inter"` (hybrid scheme) or `"teach"` (compliant everywhere).
    #[getter]
    fn get_robot_mode(&self) -> &'static str {
        match self.inner.robot_mode() {
            RobotMode::Inter => "inter",
            RobotMode::Teach => "teach",
        }
    }

    /// Sets the robot mode (`"inter"` or `"teach"`).
    #[setter]
    fn set_robot_mode(&mut self, mode: &Bound<'_, PyAny>) -> PyResult<()> {
        let m = match arg::choice(mode, "robot_mode", &["inter", "teach"])? {
            "teach" => RobotMode::Teach,
            _ => RobotMode::Inter,
        };
        self.inner.set_robot_mode(m);
        Ok(())
    }

    /// Whether the start-up torque-offset calibration is still running.
    #[getter]
    fn calibrating(&self) -> bool {
        self.inner.calibrating()
    }

    /// The configuration as a dict.
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, self.inner.config())
    }
}
