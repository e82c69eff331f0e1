//! The reusable workspace of the algorithms (Pinocchio's `Data`): allocated once per model,
//! never during a call.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix6xX};

use crate::model::{FrameId, Model};
use crate::spatial::{AbInertia, Force, Inertia, Motion, PermJoint, Se3, SignedPerm, V3};

/// Per-model workspace and outputs of the algorithms (per-body arrays: one entry per moving
/// body; outputs: q order).
#[derive(Clone, Debug)]
pub struct Data {
    /// Joint frame of each body in its parent's joint frame, at the last q.
    pub(crate) li_m_i: Vec<Se3>,
    /// World pose of each body's joint frame (valid after fk, jacobian, and calls with fext).
    pub(crate) o_m_i: Vec<Se3>,
    pub(crate) vel: Vec<Motion>,
    pub(crate) acc: Vec<Motion>,
    pub(crate) f: Vec<Force>,
    pub(crate) ic: Vec<Inertia>,
    pub(crate) ia: Vec<AbInertia>,
    pub(crate) pa: Vec<Force>,
    pub(crate) c: Vec<Motion>,
    pub(crate) u: Vec<Force>,
    pub(crate) dinv: Vec<f64>,
    pub(crate) uu: Vec<f64>,
    /// Joint transforms in the signed-permutation form (models whose placements allow it).
    pub(crate) pj: Vec<PermJoint>,
    /// Joint torques (rnea, gravity_torque), q order.
    pub tau: DVector<f64>,
    /// Joint accelerations (aba), q order.
    pub ddq: DVector<f64>,
    /// Joint-space mass matrix (crba), q order.
    pub mass: DMatrix<f64>,
    /// Point Jacobian (point_jacobian), 6 x n, rows: linear then angular, world axes.
    pub jac: Matrix6xX<f64>,
    /// Cholesky factor of the mass matrix (aba of models with `<mimic>` joints).
    pub(crate) chol: DMatrix<f64>,
    /// Zeros, q length (the zero acceleration of that aba's bias term).
    pub(crate) zeros: Vec<f64>,
}

impl Data {
    /// Workspace sized for `model`.
    pub fn new(model: &Model) -> Data {
        let (n, nv) = (model.n_bodies(), model.nq());
        Data {
            li_m_i: vec![Se3::identity(); n],
            o_m_i: vec![Se3::identity(); n],
            vel: vec![Motion::zero(); n],
            acc: vec![Motion::zero(); n],
            f: vec![Force::zero(); n],
            ic: vec![Inertia::zero(); n],
            ia: vec![AbInertia::from_rigid(&Inertia::zero()); n],
            pa: vec![Force::zero(); n],
            c: vec![Motion::zero(); n],
            u: vec![Force::zero(); n],
            dinv: vec![0.0; n],
            uu: vec![0.0; n],
            pj: vec![
                PermJoint {
                    p: SignedPerm::of(&crate::spatial::M3::identity()).expect("identity"),
                    c: 1.0,
                    s: 0.0,
                    t: V3::zeros(),
                };
                n
            ],
            tau: DVector::zeros(nv),
            ddq: DVector::zeros(nv),
            mass: DMatrix::zeros(nv, nv),
            jac: Matrix6xX::zeros(nv),
            chol: DMatrix::zeros(if model.mimics.is_empty() { 0 } else { nv }, nv),
            zeros: vec![0.0; nv],
        }
    }

    /// World pose of a frame, from the last forward kinematics.
    pub fn frame_pose(&self, model: &Model, frame: FrameId) -> Isometry3<f64> {
        self.frame_se3(model, frame).to_isometry()
    }

    /// World pose of a frame as `Se3`, from the last forward kinematics.
    pub fn frame_se3(&self, model: &Model, frame: FrameId) -> Se3 {
        let fr = &model.frames[frame.0];
        match fr.body {
            Some(b) => self.o_m_i[b].mul(&fr.placement),
            None => fr.placement,
        }
    }

    /// World position of a point given in a frame's coordinates, from the last forward kinematics.
    pub fn frame_point(&self, model: &Model, frame: FrameId, p: &V3) -> V3 {
        self.frame_se3(model, frame).transform_point(p)
    }
}
