//! Spatial algebra (Featherstone, angular part first) on fixed-size nalgebra types.
//!
//! Conventions follow Pinocchio: `Se3 { rot, trans }` is the pose of a child frame in its parent,
//! `x_parent = rot * x_child + trans`; `act` maps child-frame quantities to the parent frame and
//! `act_inv` maps parent-frame quantities to the child frame.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// 3-vector of f64.
pub type V3 = Vector3<f64>;
/// 3x3 matrix of f64.
pub type M3 = Matrix3<f64>;

/// Skew-symmetric cross-product matrix, `skew(a) b = a x b`.
#[inline(always)]
pub fn skew(a: &V3) -> M3 {
    M3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// A rigid transform (pose of a child frame in its parent frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Se3 {
    /// Rotation, parent-from-child.
    pub rot: M3,
    /// Position of the child origin in parent coordinates.
    pub trans: V3,
}

impl Default for Se3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl Se3 {
    /// The identity transform.
    pub fn identity() -> Self {
        Se3 {
            rot: M3::identity(),
            trans: V3::zeros(),
        }
    }

    /// From a URDF origin (xyz, roll-pitch-yaw).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        Se3 {
            rot: *r.matrix(),
            trans: V3::new(xyz[0], xyz[1], xyz[2]),
        }
    }

    /// Composition `self * other` (other expressed in self's child frame).
    #[inline(always)]
    pub fn mul(&self, other: &Se3) -> Se3 {
        Se3 {
            rot: self.rot * other.rot,
            trans: self.rot * other.trans + self.trans,
        }
    }

    /// Inverse transform.
    pub fn inverse(&self) -> Se3 {
        let rt = self.rot.transpose();
        Se3 {
            rot: rt,
            trans: -(rt * self.trans),
        }
    }

    /// Transform a point from the child frame to the parent frame.
    #[inline(always)]
    pub fn transform_point(&self, p: &V3) -> V3 {
        self.rot * p + self.trans
    }

    /// Motion vector child -> parent.
    #[inline(always)]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let w = self.rot * m.w;
        Motion {
            w,
            v: self.rot * m.v + self.trans.cross(&w),
        }
    }

    /// Motion vector parent -> child.
    #[inline(always)]
    pub fn act_inv_motion(&self, m: &Motion) -> Motion {
        let rt = self.rot.transpose();
        Motion {
            w: rt * m.w,
            v: rt * (m.v - self.trans.cross(&m.w)),
        }
    }

    /// Force vector child -> parent.
    #[inline(always)]
    pub fn act_force(&self, f: &Force) -> Force {
        let fl = self.rot * f.f;
        Force {
            n: self.rot * f.n + self.trans.cross(&fl),
            f: fl,
        }
    }

    /// As an nalgebra isometry.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let r = Rotation3::from_matrix_unchecked(self.rot);
        Isometry3::from_parts(
            Translation3::from(self.trans),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    }
}

/// Spatial motion vector (angular velocity `w`, linear velocity `v` of the frame origin).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Angular part.
    pub w: V3,
    /// Linear part.
    pub v: V3,
}

impl Motion {
    /// Zero motion.
    #[inline(always)]
    pub fn zero() -> Self {
        Motion {
            w: V3::zeros(),
            v: V3::zeros(),
        }
    }

    /// Motion cross product `self x (0, 0, qd, 0, 0, 0)` (a revolute z joint's velocity).
    #[inline(always)]
    pub fn cross_z(&self, qd: f64) -> Motion {
        Motion {
            w: V3::new(self.w.y * qd, -self.w.x * qd, 0.0),
            v: V3::new(self.v.y * qd, -self.v.x * qd, 0.0),
        }
    }

    /// Force cross product `self x* f`.
    #[inline(always)]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            n: self.w.cross(&f.n) + self.v.cross(&f.f),
            f: self.w.cross(&f.f),
        }
    }
}

impl core::ops::Add for Motion {
    type Output = Motion;
    #[inline(always)]
    fn add(self, o: Motion) -> Motion {
        Motion {
            w: self.w + o.w,
            v: self.v + o.v,
        }
    }
}

/// Spatial force vector (couple `n` about the frame origin, force `f`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    /// Moment about the frame origin.
    pub n: V3,
    /// Force.
    pub f: V3,
}

impl Force {
    /// Zero force.
    #[inline(always)]
    pub fn zero() -> Self {
        Force {
            n: V3::zeros(),
            f: V3::zeros(),
        }
    }
}

impl core::ops::AddAssign for Force {
    #[inline(always)]
    fn add_assign(&mut self, o: Force) {
        self.n += o.n;
        self.f += o.f;
    }
}

impl core::ops::SubAssign for Force {
    #[inline(always)]
    fn sub_assign(&mut self, o: Force) {
        self.n -= o.n;
        self.f -= o.f;
    }
}

/// Rigid-body spatial inertia about the frame origin: mass `m`, first moment `h = m c`,
/// rotational inertia `i` about the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Mass, kg.
    pub m: f64,
    /// First moment of mass, m * com.
    pub h: V3,
    /// Rotational inertia about the frame origin.
    pub i: M3,
}

impl Inertia {
    /// Zero inertia.
    pub fn zero() -> Self {
        Inertia {
            m: 0.0,
            h: V3::zeros(),
            i: M3::zeros(),
        }
    }

    /// From mass, centre of mass and the inertia about the centre of mass (same axes).
    pub fn from_com(m: f64, com: V3, i_com: M3) -> Self {
        let s = skew(&com);
        Inertia {
            m,
            h: com * m,
            i: i_com - s * s * m,
        }
    }

    /// Centre of mass (m > 0).
    pub fn com(&self) -> V3 {
        self.h / self.m
    }

    /// Rotational inertia about the centre of mass.
    pub fn i_com(&self) -> M3 {
        let c = self.com();
        let s = skew(&c);
        self.i + s * s * self.m
    }

    /// Momentum `I m` of a motion.
    #[inline(always)]
    pub fn mul_motion(&self, m: &Motion) -> Force {
        Force {
            n: self.i * m.w + self.h.cross(&m.v),
            f: m.v * self.m - self.h.cross(&m.w),
        }
    }

    /// Express a child-frame inertia in the parent frame of `x`.
    ///
    /// `I' = R I R^T - p h'^T - a p^T + (p . (a + h')) E` with `a = R h`, `h' = a + m p`:
    /// only the six distinct entries of the symmetric results are computed (about 75
    /// multiplications instead of the 110 of the dense products).
    #[inline(always)]
    pub fn act(&self, x: &Se3) -> Inertia {
        let r = &x.rot;
        let p = &x.trans;
        let a = r * self.h;
        let h = a + p * self.m;
        let rir = sym_conj(r, &self.i);
        let diag = p.dot(&(a + h));
        let e = |i: usize, j: usize| rir[(i, j)] - p[i] * h[j] - a[i] * p[j];
        let (xx, yy, zz) = (e(0, 0) + diag, e(1, 1) + diag, e(2, 2) + diag);
        let (xy, xz, yz) = (e(0, 1), e(0, 2), e(1, 2));
        Inertia {
            m: self.m,
            h,
            i: M3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
        }
    }

    /// Sum of two inertias in the same frame.
    #[inline(always)]
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia {
            m: self.m + o.m,
            h: self.h + o.h,
            i: self.i + o.i,
        }
    }

    /// Scale mass, first moment and rotational inertia by the factors given
    /// (used for the controller's perturbed model).
    /// A massless body (rotational inertia only) keeps its zero mass.
    pub fn perturbed(&self, mass_scale: f64, com_scale: f64, inertia_scale: f64) -> Inertia {
        if self.m == 0.0 {
            return Inertia {
                m: 0.0,
                h: V3::zeros(),
                i: self.i * inertia_scale,
            };
        }
        let c = self.com() * com_scale;
        let ic = self.i_com() * inertia_scale;
        Inertia::from_com(self.m * mass_scale, c, ic)
    }
}

/// Articulated-body inertia, 6x6 symmetric in 3x3 blocks: `[n; f] = [a b; b^T c] [w; v]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AbInertia {
    /// Angular-angular block (symmetric).
    pub a: M3,
    /// Angular-linear block.
    pub b: M3,
    /// Linear-linear block (symmetric).
    pub c: M3,
}

impl AbInertia {
    /// From a rigid-body inertia.
    #[inline(always)]
    pub fn from_rigid(i: &Inertia) -> Self {
        AbInertia {
            a: i.i,
            b: skew(&i.h),
            c: M3::from_diagonal_element(i.m),
        }
    }

    /// `I m`.
    #[inline(always)]
    pub fn mul_motion(&self, m: &Motion) -> Force {
        Force {
            n: self.a * m.w + self.b * m.v,
            f: self.b.tr_mul(&m.w) + self.c * m.v,
        }
    }

    /// `self += o`.
    #[inline(always)]
    pub fn add_assign(&mut self, o: &AbInertia) {
        self.a += o.a;
        self.b += o.b;
        self.c += o.c;
    }

    /// Express a child-frame articulated inertia in the parent frame of `x` (X^T I X).
    ///
    /// The symmetric blocks are rotated computing only their six distinct entries, and the
    /// products with the skew matrix of the translation are cross products (6 multiplications
    /// a column instead of 9): about 215 multiplications instead of 270.
    #[inline(always)]
    pub fn act(&self, x: &Se3) -> AbInertia {
        let r = &x.rot;
        let a1 = sym_conj(r, &self.a);
        let b1 = r * self.b * r.transpose();
        let c1 = sym_conj(r, &self.c);
        Self::translated(a1, b1, c1, &x.trans)
    }

    /// The rotated blocks `a1, b1, c1` moved by the translation `p` of the transform.
    #[inline(always)]
    fn translated(a1: M3, b1: M3, c1: M3, p: &V3) -> AbInertia {
        // M [p]x = -([p]x M^T)^T
        let bpx = -skew_mul(p, &b1.transpose()).transpose();
        let c1px = -skew_mul(p, &c1).transpose();
        let b = b1 + skew_mul(p, &c1);
        let a = a1 - bpx - bpx.transpose() - skew_mul(p, &c1px);
        AbInertia { a, b, c: c1 }
    }
}

/// `R M R^T` for a symmetric `M`: the six distinct entries only.
#[inline(always)]
fn sym_conj(r: &M3, m: &M3) -> M3 {
    let t = r * m;
    let e =
        |i: usize, j: usize| t[(i, 0)] * r[(j, 0)] + t[(i, 1)] * r[(j, 1)] + t[(i, 2)] * r[(j, 2)];
    let (xx, yy, zz, xy, xz, yz) = (e(0, 0), e(1, 1), e(2, 2), e(0, 1), e(0, 2), e(1, 2));
    M3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
}

/// `[p]x M`: each column is `p x` that column of `M`.
#[inline(always)]
fn skew_mul(p: &V3, m: &M3) -> M3 {
    M3::from_columns(&[
        p.cross(&m.column(0).into_owned()),
        p.cross(&m.column(1).into_owned()),
        p.cross(&m.column(2).into_owned()),
    ])
}

/// A signed permutation matrix `P`: `(P v)_i = sign_i v_(idx_i)`. Axis-aligned joint
/// placements are one, and so is every rotation between them: rotating by it moves and
/// negates entries, no products.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SignedPerm {
    idx: [usize; 3],
    sign: [f64; 3],
}

impl SignedPerm {
    /// `m` as a signed permutation, if it is exactly one (one entry of +-1 per row and
    /// column, the others exactly 0).
    pub fn of(m: &M3) -> Option<Self> {
        let mut idx = [0; 3];
        let mut sign = [0.0; 3];
        let mut used = [false; 3];
        for i in 0..3 {
            let mut found = None;
            for j in 0..3 {
                let x = m[(i, j)];
                if x == 1.0 || x == -1.0 {
                    if found.is_some() {
                        return None;
                    }
                    found = Some((j, x));
                } else if x != 0.0 {
                    return None;
                }
            }
            let (j, x) = found?;
            if used[j] {
                return None;
            }
            used[j] = true;
            idx[i] = j;
            sign[i] = x;
        }
        Some(SignedPerm { idx, sign })
    }

    /// `P v`.
    #[inline(always)]
    pub fn mul(&self, v: &V3) -> V3 {
        V3::new(
            self.sign[0] * v[self.idx[0]],
            self.sign[1] * v[self.idx[1]],
            self.sign[2] * v[self.idx[2]],
        )
    }

    /// `P^T v`.
    #[inline(always)]
    pub fn mul_t(&self, v: &V3) -> V3 {
        let mut w = V3::zeros();
        for i in 0..3 {
            w[self.idx[i]] = self.sign[i] * v[i];
        }
        w
    }

    /// `P M P^T`.
    #[inline(always)]
    pub fn conj(&self, m: &M3) -> M3 {
        let e = |i: usize, j: usize| self.sign[i] * self.sign[j] * m[(self.idx[i], self.idx[j])];
        M3::new(
            e(0, 0),
            e(0, 1),
            e(0, 2),
            e(1, 0),
            e(1, 1),
            e(1, 2),
            e(2, 0),
            e(2, 1),
            e(2, 2),
        )
    }
}

/// A revolute joint's transform `(P Rz(q), t)` with `P` a signed permutation: the cheap form
/// of [`Se3`] for axis-aligned placements.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PermJoint {
    /// The placement's rotation.
    pub p: SignedPerm,
    /// cos q.
    pub c: f64,
    /// sin q.
    pub s: f64,
    /// The placement's translation.
    pub t: V3,
}

impl PermJoint {
    /// `Rz(q) v`.
    #[inline(always)]
    fn rz(&self, v: &V3) -> V3 {
        V3::new(
            self.c * v.x - self.s * v.y,
            self.s * v.x + self.c * v.y,
            v.z,
        )
    }

    /// `R v` with `R = P Rz(q)`.
    #[inline(always)]
    pub fn rot(&self, v: &V3) -> V3 {
        self.p.mul(&self.rz(v))
    }

    /// `R M R^T` for a symmetric `M`.
    #[inline(always)]
    pub fn conj_sym(&self, m: &M3) -> M3 {
        let (c, s) = (self.c, self.s);
        let (xx, yy, xy) = (m[(0, 0)], m[(1, 1)], m[(0, 1)]);
        let (xz, yz) = (m[(0, 2)], m[(1, 2)]);
        let (cc, ss, cs) = (c * c, s * s, c * s);
        let nxx = cc * xx - 2.0 * cs * xy + ss * yy;
        let nyy = ss * xx + 2.0 * cs * xy + cc * yy;
        let nxy = cs * (xx - yy) + (cc - ss) * xy;
        let nxz = c * xz - s * yz;
        let nyz = s * xz + c * yz;
        let r = M3::new(nxx, nxy, nxz, nxy, nyy, nyz, nxz, nyz, m[(2, 2)]);
        self.p.conj(&r)
    }

    /// `R^T v`.
    #[inline(always)]
    pub fn rot_t(&self, v: &V3) -> V3 {
        let u = self.p.mul_t(v);
        V3::new(
            self.c * u.x + self.s * u.y,
            -self.s * u.x + self.c * u.y,
            u.z,
        )
    }

    /// `R M R^T` for a general `M`.
    #[inline(always)]
    pub fn conj(&self, m: &M3) -> M3 {
        let (c, s) = (self.c, self.s);
        // t = Rz M (rows 0 and 1 mix), then t Rz^T (columns 0 and 1 mix)
        let mut t = *m;
        for k in 0..3 {
            let (m0, m1) = (m[(0, k)], m[(1, k)]);
            t[(0, k)] = c * m0 - s * m1;
            t[(1, k)] = s * m0 + c * m1;
        }
        let mut u = t;
        for i in 0..3 {
            let (t0, t1) = (t[(i, 0)], t[(i, 1)]);
            u[(i, 0)] = c * t0 - s * t1;
            u[(i, 1)] = s * t0 + c * t1;
        }
        self.p.conj(&u)
    }

    /// Motion parent -> child (as [`Se3::act_inv_motion`]).
    #[inline(always)]
    pub fn act_inv_motion(&self, m: &Motion) -> Motion {
        Motion {
            w: self.rot_t(&m.w),
            v: self.rot_t(&(m.v - self.t.cross(&m.w))),
        }
    }

    /// Articulated inertia child -> parent (as [`AbInertia::act`]).
    #[inline(always)]
    pub fn act_ab(&self, i: &AbInertia) -> AbInertia {
        AbInertia::translated(
            self.conj_sym(&i.a),
            self.conj(&i.b),
            self.conj_sym(&i.c),
            &self.t,
        )
    }

    /// Force child -> parent (as [`Se3::act_force`]).
    #[inline(always)]
    pub fn act_force(&self, f: &Force) -> Force {
        let fl = self.rot(&f.f);
        Force {
            n: self.rot(&f.n) + self.t.cross(&fl),
            f: fl,
        }
    }

    /// Inertia child -> parent (as [`Inertia::act`]).
    #[inline(always)]
    pub fn act_inertia(&self, y: &Inertia) -> Inertia {
        let p = &self.t;
        let a = self.rot(&y.h);
        let h = a + p * y.m;
        let rir = self.conj_sym(&y.i);
        let diag = p.dot(&(a + h));
        let e = |i: usize, j: usize| rir[(i, j)] - p[i] * h[j] - a[i] * p[j];
        let (xx, yy, zz) = (e(0, 0) + diag, e(1, 1) + diag, e(2, 2) + diag);
        let (xy, xz, yz) = (e(0, 1), e(0, 2), e(1, 2));
        Inertia {
            m: y.m,
            h,
            i: M3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_permutations_are_recognised_and_act_as_their_matrix() {
        let p = M3::new(0.0, -1.0, 0.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0);
        let sp = SignedPerm::of(&p).expect("a signed permutation");
        let m = M3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.5);
        let v = V3::new(0.3, -1.2, 2.0);
        assert_eq!(sp.mul(&v), p * v);
        assert_eq!(sp.conj(&m), p * m * p.transpose());
        assert!(SignedPerm::of(&M3::identity()).is_some());
        // not one: a general rotation, a repeated column, a scaled entry
        let r = *Rotation3::from_euler_angles(0.1, 0.2, 0.3).matrix();
        assert!(SignedPerm::of(&r).is_none());
        assert!(SignedPerm::of(&M3::new(1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)).is_none());
        assert!(SignedPerm::of(&M3::from_diagonal_element(2.0)).is_none());
        // the joint form equals the dense transform
        let pj = PermJoint {
            p: sp,
            c: 0.3f64.cos(),
            s: 0.3f64.sin(),
            t: V3::new(0.1, -0.2, 0.05),
        };
        let rz = *Rotation3::from_euler_angles(0.0, 0.0, 0.3).matrix();
        let x = Se3 {
            rot: p * rz,
            trans: pj.t,
        };
        let sym = m + m.transpose();
        assert!(
            (pj.conj_sym(&sym) - x.rot * sym * x.rot.transpose())
                .abs()
                .max()
                < 1e-12
        );
        let f = Force {
            n: V3::new(1.0, 2.0, 3.0),
            f: V3::new(-0.5, 0.25, 4.0),
        };
        let (a, b) = (pj.act_force(&f), x.act_force(&f));
        assert!((a.n - b.n).abs().max() < 1e-12 && (a.f - b.f).abs().max() < 1e-12);
        let y = Inertia::from_com(
            2.0,
            V3::new(0.1, 0.2, -0.3),
            M3::from_diagonal(&V3::new(0.1, 0.2, 0.3)),
        );
        let (a, b) = (pj.act_inertia(&y), y.act(&x));
        assert!((a.i - b.i).abs().max() < 1e-12 && (a.h - b.h).abs().max() < 1e-12);
    }
}
