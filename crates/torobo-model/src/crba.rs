//! Composite-rigid-body algorithm: the joint-space mass matrix M(q).

use nalgebra::DMatrix;

use crate::data::Data;
use crate::fk::joint_transform;
use crate::model::{Model, WORLD};
use crate::spatial::{Force, V3};

/// M(q), symmetric, armature on the diagonal, rows and columns in q order.
///
/// # Panics
/// If `q.len() != model.nq()`.
pub fn crba<'a>(model: &Model, data: &'a mut Data, q: &[f64]) -> &'a DMatrix<f64> {
    let n = model.nq();
    assert_eq!(q.len(), n, "q length");
    for b in 0..n {
        data.li_m_i[b] = joint_transform(&model.placement[b], q[model.qidx[b]]);
        data.ic[b] = model.inertia[b];
    }
    for b in (0..n).rev() {
        let j = model.qidx[b];
        let ic = &data.ic[b];
        let mut f = Force {
            n: ic.i.column(2).into_owned(),
            f: V3::new(-ic.h.y, ic.h.x, 0.0),
        };
        data.mass[(j, j)] = f.n.z + model.armature_b[b];
        let mut k = b;
        while model.parent[k] != WORLD {
            f = data.li_m_i[k].act_force(&f);
            k = model.parent[k];
            let jk = model.qidx[k];
            data.mass[(jk, j)] = f.n.z;
            data.mass[(j, jk)] = f.n.z;
        }
        let p = model.parent[b];
        if p != WORLD {
            let moved = data.ic[b].act(&data.li_m_i[b]);
            data.ic[p] = data.ic[p].add(&moved);
        }
    }
    &data.mass
}
