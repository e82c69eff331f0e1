//! The two kinds of one-degree-of-freedom joint and their motion subspace `S` (Featherstone,
//! angular part first). The loader rotates every joint frame so that its axis is the local z
//! axis, so `S` is `(e_z, 0)` for a revolute joint and `(0, e_z)` for a prismatic one.

use crate::spatial::{AbInertia, Force, Inertia, Motion, Se3, V3};

/// How a body moves in its parent: about (revolute, continuous) or along (prismatic) its
/// joint's axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis (URDF `revolute` and `continuous`); q in rad.
    Revolute,
    /// Translation along the axis (URDF `prismatic`); q in m.
    Prismatic,
}

impl JointKind {
    /// Joint frame at `q` in the parent frame: the placement `p`, then the motion about or
    /// along the local z axis.
    #[inline(always)]
    pub(crate) fn transform(self, p: &Se3, q: f64) -> Se3 {
        match self {
            JointKind::Revolute => revolute_transform(p, q),
            JointKind::Prismatic => Se3 {
                rot: p.rot,
                trans: p.trans + p.rot.column(2) * q,
            },
        }
    }

    /// `m += S x`.
    #[inline(always)]
    pub(crate) fn add(self, m: &mut Motion, x: f64) {
        match self {
            JointKind::Revolute => m.w.z += x,
            JointKind::Prismatic => m.v.z += x,
        }
    }

    /// The velocity-product term `v x (S qd)`.
    #[inline(always)]
    pub(crate) fn bias(self, v: &Motion, qd: f64) -> Motion {
        match self {
            JointKind::Revolute => v.cross_z(qd),
            JointKind::Prismatic => Motion {
                w: V3::zeros(),
                v: V3::new(v.w.y * qd, -v.w.x * qd, 0.0),
            },
        }
    }

    /// `S^T f`: the generalised force of a spatial force.
    #[inline(always)]
    pub(crate) fn project(self, f: &Force) -> f64 {
        match self {
            JointKind::Revolute => f.n.z,
            JointKind::Prismatic => f.f.z,
        }
    }

    /// `I S` for a rigid-body inertia.
    #[inline(always)]
    pub(crate) fn rigid_column(self, i: &Inertia) -> Force {
        match self {
            JointKind::Revolute => Force {
                n: i.i.column(2).into_owned(),
                f: V3::new(-i.h.y, i.h.x, 0.0),
            },
            JointKind::Prismatic => Force {
                n: V3::new(i.h.y, -i.h.x, 0.0),
                f: V3::new(0.0, 0.0, i.m),
            },
        }
    }

    /// `U = I^A S` for an articulated-body inertia.
    #[inline(always)]
    pub(crate) fn ab_column(self, i: &AbInertia) -> Force {
        match self {
            JointKind::Revolute => Force {
                n: i.a.column(2).into_owned(),
                f: i.b.row(2).transpose(),
            },
            JointKind::Prismatic => Force {
                n: i.b.column(2).into_owned(),
                f: i.c.column(2).into_owned(),
            },
        }
    }

    /// Jacobian column (linear velocity of the world point `x`, angular velocity) of a joint
    /// whose frame has the world pose `o`.
    #[inline(always)]
    pub(crate) fn jacobian_column(self, o: &Se3, x: &V3) -> (V3, V3) {
        let z = o.rot.column(2).into_owned();
        match self {
            JointKind::Revolute => (z.cross(&(x - o.trans)), z),
            JointKind::Prismatic => (z, V3::zeros()),
        }
    }
}

/// Revolute joint frame at angle `q`: the placement followed by a rotation `q` about the local z
/// axis.
#[inline(always)]
pub(crate) fn revolute_transform(p: &Se3, q: f64) -> Se3 {
    let (s, c) = q.sin_cos();
    let r = &p.rot;
    let c0 = r.column(0);
    let c1 = r.column(1);
    let mut rot = p.rot;
    rot.set_column(0, &(c0 * c + c1 * s));
    rot.set_column(1, &(c1 * c - c0 * s));
    Se3 {
        rot,
        trans: p.trans,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::M3;

    /// Each closed form equals the dense spatial product it stands for.
    #[test]
    fn closed_forms_equal_the_dense_products() {
        let i = Inertia::from_com(
            1.7,
            V3::new(0.1, -0.2, 0.3),
            M3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25),
        );
        let v = Motion {
            w: V3::new(0.4, -1.1, 0.7),
            v: V3::new(-0.3, 0.8, 1.2),
        };
        for (kind, s) in [
            (
                JointKind::Revolute,
                Motion {
                    w: V3::z(),
                    v: V3::zeros(),
                },
            ),
            (
                JointKind::Prismatic,
                Motion {
                    w: V3::zeros(),
                    v: V3::z(),
                },
            ),
        ] {
            let col = kind.rigid_column(&i);
            let dense = i.mul_motion(&s);
            assert!((col.n - dense.n).norm() < 1e-15 && (col.f - dense.f).norm() < 1e-15);
            let ab = AbInertia::from_rigid(&i);
            let u = kind.ab_column(&ab);
            let dense = ab.mul_motion(&s);
            assert!((u.n - dense.n).norm() < 1e-15 && (u.f - dense.f).norm() < 1e-15);
            // v x (S qd) = (w x w_s, w x v_s + v x w_s)
            let qd = 0.9;
            let b = kind.bias(&v, qd);
            let (ws, vs) = (s.w * qd, s.v * qd);
            assert!((b.w - v.w.cross(&ws)).norm() < 1e-15);
            assert!((b.v - (v.w.cross(&vs) + v.v.cross(&ws))).norm() < 1e-15);
            let f = Force {
                n: V3::new(1.0, 2.0, 3.0),
                f: V3::new(4.0, 5.0, 6.0),
            };
            assert_eq!(kind.project(&f), s.w.dot(&f.n) + s.v.dot(&f.f));
        }
        let p = Se3::from_xyz_rpy([0.1, 0.2, 0.3], [0.4, -0.5, 0.6]);
        let x = JointKind::Prismatic.transform(&p, 0.25);
        let want = p.mul(&Se3 {
            rot: M3::identity(),
            trans: V3::new(0.0, 0.0, 0.25),
        });
        assert!((x.trans - want.trans).norm() < 1e-15 && x.rot == want.rot);
    }
}
