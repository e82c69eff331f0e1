//! Articulated-body algorithm: forward dynamics qdd = M^-1 (tau - h + sum J^T F).

use nalgebra::DVector;

use crate::data::Data;
use crate::fk::{joint_transform, local_force, world_poses, ExtForce};
use crate::model::{Model, WORLD};
use crate::spatial::{AbInertia, Force, Motion, V3};

/// Joint accelerations under the joint torques `tau` and external forces `fext` (armature
/// included), at state (q, v). Result in `data.ddq`.
///
/// # Panics
/// If a vector's length differs from `model.nq()`.
pub fn aba<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
    fext: &[ExtForce],
) -> &'a DVector<f64> {
    let n = model.nq();
    assert!(
        q.len() == n && v.len() == n && tau.len() == n,
        "state length"
    );
    for b in 0..n {
        let j = model.qidx[b];
        let x = joint_transform(&model.placement[b], q[j]);
        data.li_m_i[b] = x;
        let p = model.parent[b];
        let mut vi = if p == WORLD {
            Motion::zero()
        } else {
            x.act_inv_motion(&data.vel[p])
        };
        vi.w.z += v[j];
        data.c[b] = vi.cross_z(v[j]);
        let inertia = &model.inertia[b];
        data.ia[b] = AbInertia::from_rigid(inertia);
        data.pa[b] = vi.cross_force(&inertia.mul_motion(&vi));
        data.vel[b] = vi;
    }
    if !fext.is_empty() {
        world_poses(model, data);
        for e in fext {
            if let Some((b, f)) = local_force(model, data, e) {
                data.pa[b] -= f;
            }
        }
    }
    for b in (0..n).rev() {
        let j = model.qidx[b];
        let ia = data.ia[b];
        let u = Force {
            n: ia.a.column(2).into_owned(),
            f: ia.b.row(2).transpose(),
        };
        let d = u.n.z + model.armature_b[b];
        let dinv = 1.0 / d;
        let uj = tau[j] - data.pa[b].n.z;
        data.u[b] = u;
        data.dinv[b] = dinv;
        data.uu[b] = uj;
        let p = model.parent[b];
        if p != WORLD {
            let un_s = u.n * dinv;
            let uf_s = u.f * dinv;
            let ia_red = AbInertia {
                a: ia.a - un_s * u.n.transpose(),
                b: ia.b - un_s * u.f.transpose(),
                c: ia.c - uf_s * u.f.transpose(),
            };
            let mut pa = data.pa[b];
            pa += ia_red.mul_motion(&data.c[b]);
            pa += Force {
                n: u.n * (uj * dinv),
                f: u.f * (uj * dinv),
            };
            let x = &data.li_m_i[b];
            let moved = ia_red.act(x);
            data.ia[p].add_assign(&moved);
            let pf = x.act_force(&pa);
            data.pa[p] += pf;
        }
    }
    let a0 = Motion {
        w: V3::zeros(),
        v: -model.gravity,
    };
    for b in 0..n {
        let j = model.qidx[b];
        let p = model.parent[b];
        let ap = if p == WORLD { a0 } else { data.acc[p] };
        let mut ai = data.li_m_i[b].act_inv_motion(&ap) + data.c[b];
        let u = &data.u[b];
        let qdd = (data.uu[b] - u.n.dot(&ai.w) - u.f.dot(&ai.v)) * data.dinv[b];
        ai.w.z += qdd;
        data.acc[b] = ai;
        data.ddq[j] = qdd;
    }
    &data.ddq
}
