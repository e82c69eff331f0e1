//! Forward kinematics: the world pose of every body and link frame.

use crate::data::Data;
use crate::model::{FrameId, Model, WORLD};
use crate::spatial::{Force, V3};

pub(crate) use crate::kind::revolute_transform as joint_transform;

/// Compute `li_m_i` and the world poses `o_m_i` of all bodies at `q` (spec order).
///
/// # Panics
/// If `q.len() != model.nq()`.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    assert_eq!(q.len(), model.nq(), "q length");
    if model.general {
        fk_impl::<true>(model, data, q)
    } else {
        fk_impl::<false>(model, data, q)
    }
}

#[inline(always)]
fn fk_impl<const G: bool>(model: &Model, data: &mut Data, q: &[f64]) {
    for b in 0..model.n_bodies() {
        let x = model
            .kind_of::<G>(b)
            .transform(&model.placement[b], model.position_of::<G>(b, q));
        data.li_m_i[b] = x;
        let p = model.parent[b];
        data.o_m_i[b] = if p == WORLD { x } else { data.o_m_i[p].mul(&x) };
    }
}

/// World poses from the already computed `li_m_i` (used by algorithms that need them).
#[inline]
pub(crate) fn world_poses(model: &Model, data: &mut Data) {
    for b in 0..model.n_bodies() {
        let p = model.parent[b];
        data.o_m_i[b] = if p == WORLD {
            data.li_m_i[b]
        } else {
            data.o_m_i[p].mul(&data.li_m_i[b])
        };
    }
}

/// World position of the point `p` (given in frame `frame`'s coordinates) at `q`.
pub fn frame_point_position(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    frame: FrameId,
    p: &V3,
) -> V3 {
    forward_kinematics(model, data, q);
    data.frame_point(model, frame, p)
}

/// An external force and couple on a link, in world axes, with the force applied at `point`
/// (given in the link frame's coordinates). It adds `J(point)^T [force; torque]` to the joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExtForce {
    /// The link (frame) it acts on.
    pub frame: FrameId,
    /// Point of application in the link frame, m.
    pub point: V3,
    /// Force in world axes, N.
    pub force: V3,
    /// Pure couple in world axes, N m.
    pub torque: V3,
}

impl ExtForce {
    /// A pure force at a point of a link.
    pub fn at_point(frame: FrameId, point: V3, force: V3) -> ExtForce {
        ExtForce {
            frame,
            point,
            force,
            torque: V3::zeros(),
        }
    }
}

/// The body and body-frame spatial force of an external force (needs `o_m_i`). `None` when the
/// link is fixed to the world.
#[inline]
pub(crate) fn local_force(model: &Model, data: &Data, e: &ExtForce) -> Option<(usize, Force)> {
    let fr = model.frames.get(e.frame.0)?;
    let b = fr.body?;
    let pb = fr.placement.transform_point(&e.point);
    let rt = data.o_m_i[b].rot.transpose();
    let f = rt * e.force;
    Some((
        b,
        Force {
            n: rt * e.torque + pb.cross(&f),
            f,
        },
    ))
}
