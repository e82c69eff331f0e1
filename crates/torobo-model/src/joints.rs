//! The robot's joint facts in one place (spec section 1): how many joints, which of them the
//! network learns, and NRL's limit table. Names and order are the bundled URDF's
//! ([`Model::torobo`]); the URDF's limits are this table rounded to 6 decimals of a radian
//! (checked below), and the softmax code uses the table itself, as NRL does.

use hri_common::JointSpec;

use crate::Model;

/// Joints of the robot: left arm 1-6, right arm 1-6, torso 1-2 and head 1-2
/// (`torso_head/joint_1..4`).
pub const N_JOINTS: usize = 16;
/// The arm joints the network learns (indices `0..N_LEARNED`).
pub const N_LEARNED: usize = 12;

/// NRL's limits in degrees, `(lower, upper)`, in model order: the two arms share their table,
/// then torso 1-2 and head 1-2.
pub const LIMITS_DEG: [(f64, f64); N_JOINTS] = [
    (-65.0, 245.0),
    (-40.0, 100.0),
    (-155.0, 155.0),
    (-45.0, 110.0),
    (-155.0, 155.0),
    (-100.0, 100.0),
    (-65.0, 245.0),
    (-40.0, 100.0),
    (-155.0, 155.0),
    (-45.0, 110.0),
    (-155.0, 155.0),
    (-100.0, 100.0),
    (-75.0, 75.0),
    (-20.0, 50.0),
    (-85.0, 85.0),
    (-40.0, 40.0),
];

/// [`LIMITS_DEG`] in radians, as `(lower, upper)` arrays.
pub fn limits_rad() -> ([f64; N_JOINTS], [f64; N_JOINTS]) {
    let mut lo = [0.0; N_JOINTS];
    let mut hi = [0.0; N_JOINTS];
    for (j, &(l, h)) in LIMITS_DEG.iter().enumerate() {
        lo[j] = l.to_radians();
        hi[j] = h.to_radians();
    }
    (lo, hi)
}

/// The 16 joint names in model order.
pub fn joint_names() -> Vec<String> {
    Model::torobo().joint_names().to_vec()
}

/// The network's 12 learned joints (left arm 1-6, right arm 1-6) with NRL's limits in radians:
/// the joints of the paper's softmax code.
pub fn learned_joints() -> Vec<JointSpec> {
    let (lo, hi) = limits_rad();
    joint_names()
        .into_iter()
        .take(N_LEARNED)
        .enumerate()
        .map(|(j, name)| JointSpec {
            name,
            min: lo[j],
            max: hi[j],
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_spec_order() {
        let names = joint_names();
        assert_eq!(names.len(), N_JOINTS);
        for (j, name) in names.iter().enumerate() {
            let want = match j {
                0..6 => format!("left_arm/joint_{}", j + 1),
                6..12 => format!("right_arm/joint_{}", j - 5),
                _ => format!("torso_head/joint_{}", j - 11),
            };
            assert_eq!(name, &want);
        }
        let learned = learned_joints();
        assert_eq!(learned.len(), N_LEARNED);
        assert_eq!(learned[9].name, "right_arm/joint_4");
        assert_eq!(learned[6].max, 245f64.to_radians());
    }

    /// The URDF's limits are the table's, to the URDF's 6 decimals.
    #[test]
    fn urdf_limits_match_the_table() {
        let m = Model::torobo();
        let (lo, hi) = limits_rad();
        for j in 0..N_JOINTS {
            assert!((m.q_min()[j] - lo[j]).abs() < 1e-6, "joint {j} lower");
            assert!((m.q_max()[j] - hi[j]).abs() < 1e-6, "joint {j} upper");
        }
    }
}
