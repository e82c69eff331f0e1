//! The 6 x n Jacobian of a point on a link.

use nalgebra::Matrix6xX;

use crate::data::Data;
use crate::fk::forward_kinematics;
use crate::model::{FrameId, Model, WORLD};
use crate::spatial::V3;

/// Jacobian of the point `p` (in frame `frame`'s coordinates) at `q`: rows 0-2 map qd to the
/// point's linear velocity, rows 3-5 to the link's angular velocity, both in world axes.
/// Columns follow q. Also leaves the forward kinematics of `q` in `data`.
pub fn point_jacobian<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &[f64],
    frame: FrameId,
    p: &V3,
) -> &'a Matrix6xX<f64> {
    forward_kinematics(model, data, q);
    data.jac.fill(0.0);
    let fr = &model.frames[frame.0];
    if let Some(body) = fr.body {
        let x = data.o_m_i[body].mul(&fr.placement).transform_point(p);
        let mut b = body;
        loop {
            let (lin, ang) = model.kind[b].jacobian_column(&data.o_m_i[b], &x);
            let (j, k) = (model.qidx[b], model.scale[b]);
            if model.general {
                // a mimic follower adds its column, scaled, to its leader's
                for r in 0..3 {
                    data.jac[(r, j)] += k * lin[r];
                    data.jac[(r + 3, j)] += k * ang[r];
                }
            } else {
                for r in 0..3 {
                    data.jac[(r, j)] = lin[r];
                    data.jac[(r + 3, j)] = ang[r];
                }
            }
            b = model.parent[b];
            if b == WORLD {
                break;
            }
        }
    }
    &data.jac
}
