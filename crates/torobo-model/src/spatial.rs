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
    #[inline(always)]
    pub fn act(&self, x: &Se3) -> Inertia {
        let r = &x.rot;
        let p = &x.trans;
        let a = r * self.h;
        let rir = r * self.i * r.transpose();
        let pa = p.dot(&a);
        let pp = p.dot(p);
        let mut i = rir - (p * a.transpose() + a * p.transpose()) - p * p.transpose() * self.m;
        let diag = 2.0 * pa + self.m * pp;
        i[(0, 0)] += diag;
        i[(1, 1)] += diag;
        i[(2, 2)] += diag;
        Inertia {
            m: self.m,
            h: a + p * self.m,
            i,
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
    pub fn perturbed(&self, mass_scale: f64, com_scale: f64, inertia_scale: f64) -> Inertia {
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
    #[inline(always)]
    pub fn act(&self, x: &Se3) -> AbInertia {
        let r = &x.rot;
        let rt = r.transpose();
        let a1 = r * self.a * rt;
        let b1 = r * self.b * rt;
        let c1 = r * self.c * rt;
        let px = skew(&x.trans);
        let bpx = b1 * px;
        let c1px = c1 * px;
        let b = b1 + px * c1;
        let a = a1 - bpx - bpx.transpose() - px * c1px;
        AbInertia { a, b, c: c1 }
    }
}
