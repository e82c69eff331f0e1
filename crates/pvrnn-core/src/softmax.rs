//! Softmax population code for joint angles (spec section 2).

use crate::Real;
use serde::{Deserialize, Serialize};
use std::ops::Range;

pub use hri_common::JointSpec;

/// Errors of building or using the code.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CodeError {
    /// A joint's limits are not finite or not increasing.
    #[error("joint '{name}': limits [{min}, {max}] must be finite with min < max")]
    BadLimits {
        /// The joint.
        name: String,
        /// Its lower limit, rad.
        min: f64,
        /// Its upper limit, rad.
        max: f64,
    },
    /// `dsoft` or `sigma` is not a positive finite number.
    #[error("softmax code: {what} = {value} must be positive and finite")]
    BadParameter {
        /// `dsoft` or `sigma`.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// No joint given.
    #[error("softmax code: at least one joint is needed")]
    NoJoints,
    /// A posture has the wrong number of angles.
    #[error("posture has {got} angles, the code has {expected} joints")]
    WrongLength {
        /// Angles given.
        got: usize,
        /// Joints of the code.
        expected: usize,
    },
    /// An angle is NaN or infinite.
    #[error("joint '{name}': angle {value} is not finite")]
    NonFinite {
        /// The joint.
        name: String,
        /// The angle.
        value: f64,
    },
}

/// Per-joint layout of the 286-unit output of the paper (spec section 2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SoftmaxCode {
    joints: Vec<JointSpec>,
    /// Spacing of the reference points `dsoft` (rad).
    dsoft: f64,
    /// Width `sigma` in normalised units (note `sigma^2`, not `2 sigma^2`).
    sigma: f64,
    offsets: Vec<usize>,
}

/// Counts of clamped angles seen by [`SoftmaxCode::encode`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EncodeStats {
    /// Number of angles outside their limits that were clamped to them.
    pub clamped: u64,
}

/// The number of output units of one joint of range `range` (rad) with spacing `dsoft`:
/// `ceil(range / dsoft)`, at least 2 (spec section 3; a range that is an exact multiple of
/// `dsoft` up to rounding gets no extra unit). In `f64` so that a caller summing many joints
/// cannot overflow; [`SoftmaxCode::new`] lays its groups out with it.
pub fn units(range: f64, dsoft: f64) -> f64 {
    ((range / dsoft) - 1e-9).ceil().max(2.0)
}

impl SoftmaxCode {
    /// The spec's code: `dsoft` = 10 deg, `sigma` = 0.2, on the given joints.
    pub fn with_defaults(joints: Vec<JointSpec>) -> Result<Self, CodeError> {
        Self::new(joints, 10f64.to_radians(), 0.2)
    }

    /// Builds the layout: `n_j = ceil(R_j / dsoft)` units per joint.
    pub fn new(joints: Vec<JointSpec>, dsoft: f64, sigma: f64) -> Result<Self, CodeError> {
        if joints.is_empty() {
            return Err(CodeError::NoJoints);
        }
        for (what, value) in [("dsoft", dsoft), ("sigma", sigma)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(CodeError::BadParameter { what, value });
            }
        }
        let mut offsets = vec![0];
        for j in &joints {
            if !(j.min.is_finite() && j.max.is_finite() && j.min < j.max) {
                return Err(CodeError::BadLimits {
                    name: j.name.clone(),
                    min: j.min,
                    max: j.max,
                });
            }
            let n = units(j.max - j.min, dsoft) as usize;
            offsets.push(offsets.last().unwrap() + n);
        }
        Ok(Self {
            joints,
            dsoft,
            sigma,
            offsets,
        })
    }

    /// The coded joints.
    pub fn joints(&self) -> &[JointSpec] {
        &self.joints
    }

    /// Number of joints `J`.
    pub fn n_joints(&self) -> usize {
        self.joints.len()
    }

    /// Total number of output units.
    pub fn n_units(&self) -> usize {
        *self.offsets.last().unwrap()
    }

    /// Unit range of joint `j` in the output vector.
    pub fn group(&self, j: usize) -> Range<usize> {
        self.offsets[j]..self.offsets[j + 1]
    }

    /// Offsets of the joint groups (`n_joints + 1` entries).
    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }

    /// `dsoft` in radians.
    pub fn dsoft(&self) -> f64 {
        self.dsoft
    }

    /// `sigma` in normalised units.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// Encodes a posture: `y_r = exp(-(ref_r - v)^2 / sigma^2)`, normalised per joint.
    /// Rejects non-finite angles; clamps `v` into [0, 1] and counts it in `stats`.
    pub fn encode<T: Real>(
        &self,
        theta: &[f64],
        out: &mut [T],
        stats: &mut EncodeStats,
    ) -> Result<(), CodeError> {
        self.check_posture(theta)?;
        assert_eq!(out.len(), self.n_units(), "output buffer length");
        for (j, (spec, &th)) in self.joints.iter().zip(theta).enumerate() {
            let mut v = (th - spec.min) / (spec.max - spec.min);
            if !(0.0..=1.0).contains(&v) {
                stats.clamped += 1;
                v = v.clamp(0.0, 1.0);
            }
            let g = self.group(j);
            let n = g.len();
            let s2 = self.sigma * self.sigma;
            let mut sum = 0.0;
            for r in 0..n {
                let d = r as f64 / (n - 1) as f64 - v;
                sum += (-d * d / s2).exp();
            }
            for (r, o) in out[g].iter_mut().enumerate() {
                let d = r as f64 / (n - 1) as f64 - v;
                *o = T::of((-d * d / s2).exp() / sum);
            }
        }
        Ok(())
    }

    /// Decodes by expectation: `theta = min_j + R_j * sum_r ref_r x_r`.
    pub fn decode<T: Real>(&self, x: &[T], theta: &mut [f64]) {
        assert_eq!(x.len(), self.n_units(), "input length");
        assert_eq!(theta.len(), self.n_joints(), "posture length");
        for (j, spec) in self.joints.iter().enumerate() {
            let g = self.group(j);
            let n = g.len();
            let e: f64 = x[g]
                .iter()
                .enumerate()
                .map(|(r, &p)| p.to_f64_exact() * r as f64 / (n - 1) as f64)
                .sum();
            theta[j] = spec.min + (spec.max - spec.min) * e;
        }
    }

    /// Checks length and finiteness of a posture.
    pub fn check_posture(&self, theta: &[f64]) -> Result<(), CodeError> {
        if theta.len() != self.n_joints() {
            return Err(CodeError::WrongLength {
                got: theta.len(),
                expected: self.n_joints(),
            });
        }
        if let Some((spec, &value)) = self.joints.iter().zip(theta).find(|(_, v)| !v.is_finite()) {
            return Err(CodeError::NonFinite {
                name: spec.name.clone(),
                value,
            });
        }
        Ok(())
    }

    /// Round-trip error `decode(encode(theta)) - theta` (rad) of joint `j` at angle `theta`.
    pub fn round_trip_error(&self, j: usize, theta: f64) -> f64 {
        let mut post: Vec<f64> = self.joints.iter().map(|s| 0.5 * (s.min + s.max)).collect();
        post[j] = theta;
        let mut y = vec![0.0f64; self.n_units()];
        self.encode(&post, &mut y, &mut EncodeStats::default())
            .expect("finite posture");
        let mut back = vec![0.0; self.n_joints()];
        self.decode(&y, &mut back);
        back[j] - theta
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The paper's 12-joint, 286-unit code on the robot's learned joints.
    fn torobo() -> SoftmaxCode {
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap()
    }

    #[test]
    fn torobo_layout_has_286_units() {
        let c = torobo();
        let per_arm: Vec<usize> = (0..6).map(|j| c.group(j).len()).collect();
        assert_eq!(per_arm, vec![31, 14, 31, 16, 31, 20]);
        assert_eq!(c.n_units(), 286);
        assert_eq!(c.joints()[6].name, "right_arm/joint_1");
    }

    #[test]
    fn encode_rejects_nan_and_wrong_length() {
        let c = torobo();
        let mut y = vec![0.0f32; 286];
        let mut st = EncodeStats::default();
        let mut p = vec![0.0; 12];
        p[3] = f64::NAN;
        let e = c.encode(&p, &mut y, &mut st).unwrap_err();
        assert_eq!(
            e.to_string(),
            "joint 'left_arm/joint_4': angle NaN is not finite"
        );
        let e = c.encode(&[0.0; 11], &mut y, &mut st).unwrap_err();
        assert_eq!(
            e.to_string(),
            "posture has 11 angles, the code has 12 joints"
        );
    }

    #[test]
    fn encode_clamps_and_counts() {
        let c = torobo();
        let mut y = vec![0.0f64; 286];
        let mut st = EncodeStats::default();
        let mut p = vec![0.5; 12];
        p[0] = 100.0;
        p[7] = -100.0;
        c.encode(&p, &mut y, &mut st).unwrap();
        assert_eq!(st.clamped, 2);
        let mut y2 = vec![0.0f64; 286];
        let joints = torobo_model::learned_joints();
        p[0] = joints[0].max;
        p[7] = joints[7].min;
        c.encode(&p, &mut y2, &mut st).unwrap();
        assert_eq!(y, y2);
    }

    #[test]
    fn bad_code_parameters_are_rejected() {
        let j = vec![JointSpec {
            name: "a".into(),
            min: 1.0,
            max: 0.5,
        }];
        assert_eq!(
            SoftmaxCode::with_defaults(j).unwrap_err().to_string(),
            "joint 'a': limits [1, 0.5] must be finite with min < max"
        );
        let e = SoftmaxCode::new(torobo_model::learned_joints(), 0.1, f64::NAN).unwrap_err();
        assert!(e.to_string().contains("sigma = NaN"));
        assert_eq!(SoftmaxCode::new(vec![], 0.1, 0.2), Err(CodeError::NoJoints));
    }

    #[test]
    fn near_limit_bias_matches_nrl() {
        // NRL: -65 deg decodes to about -33 deg.
        let c = torobo();
        let lo = -65f64.to_radians();
        let back = (lo + c.round_trip_error(0, lo)).to_degrees();
        assert!((back - -33.0).abs() < 3.0, "decoded {back}");
    }

    proptest! {
        #[test]
        fn round_trip_inside_limits(j in 0usize..12, u in 0.0f64..=1.0, du in 1e-3f64..0.1) {
            let c = torobo();
            let s = &c.joints()[j];
            let range = s.max - s.min;
            let th = s.min + u * range;
            let err = c.round_trip_error(j, th);
            // The truncated code pulls toward the centre: at most 11 % of the range at a
            // limit, under 0.2 % in the central 30 % (spec section 2, docs/pvrnn-core.md).
            prop_assert!(err.abs() <= 0.11 * range, "err {} rad", err);
            if (0.35..=0.65).contains(&u) {
                prop_assert!(err.abs() <= 0.002 * range, "central err {} rad", err);
            }
            prop_assert!(err * (u - 0.5) <= 1e-12, "bias points away from the centre");
            // The decoded angle is strictly increasing in the true angle.
            let th2 = (th + du * range).min(s.max);
            if th2 > th {
                prop_assert!(th2 + c.round_trip_error(j, th2) > th + err);
            }
        }

        #[test]
        fn encoding_is_a_distribution(u in proptest::collection::vec(-0.2f64..1.2, 12)) {
            let c = torobo();
            let p: Vec<f64> = c.joints().iter().zip(&u).map(|(s, u)| s.min + u * (s.max - s.min)).collect();
            let mut y = vec![0.0f64; 286];
            c.encode(&p, &mut y, &mut EncodeStats::default()).unwrap();
            for j in 0..12 {
                let s: f64 = y[c.group(j)].iter().sum();
                prop_assert!((s - 1.0).abs() < 1e-12);
                prop_assert!(y[c.group(j)].iter().all(|&v| v > 0.0));
            }
        }
    }
}
