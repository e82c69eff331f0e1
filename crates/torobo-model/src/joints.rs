//! The Torobo's joint facts (spec section 1), for the code that is about the Torobo (its tests,
//! the paper's figures): they are its description's ([`RobotDescription::torobo`],
//! `robots/torobo/torobo.toml`), checked below. Code that works for any robot takes a
//! [`RobotDescription`] instead.

use hri_common::JointSpec;

use crate::RobotDescription;

/// The Torobo's joints: left arm 1-6, right arm 1-6, torso 1-2 and head 1-2
/// (`torso_head/joint_1..4`).
pub const N_JOINTS: usize = 16;
/// The Torobo's learned arm joints (indices `0..N_LEARNED`).
pub const N_LEARNED: usize = 12;
/// The Torobo's right elbow (right arm joint 4), the joint of the paper's Fig. 7.
pub const RIGHT_ELBOW: usize = 9;

/// The Torobo's limits for the softmax code (NRL's table), rad, as `(lower, upper)` arrays.
pub fn limits_rad() -> ([f64; N_JOINTS], [f64; N_JOINTS]) {
    let desc = RobotDescription::torobo();
    let (lo, hi) = desc.code_limits();
    (
        std::array::from_fn(|j| lo[j]),
        std::array::from_fn(|j| hi[j]),
    )
}

/// The Torobo's joint names in model order.
pub fn joint_names() -> Vec<String> {
    RobotDescription::torobo().model().joint_names().to_vec()
}

/// The Torobo's learned joints (left arm 1-6, right arm 1-6) with NRL's limits in radians: the
/// joints of the paper's softmax code.
pub fn learned_joints() -> Vec<JointSpec> {
    RobotDescription::torobo().learned_joints()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Model;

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
        assert_eq!(learned[RIGHT_ELBOW].name, "right_arm/joint_4");
        assert_eq!(learned[6].max, 245f64.to_radians());
        let desc = RobotDescription::torobo();
        assert_eq!(desc.learned_indices(), (0..N_LEARNED).collect::<Vec<_>>());
        assert_eq!(desc.held(), (N_LEARNED..N_JOINTS).collect::<Vec<_>>());
    }

    /// NRL's limit table (degrees), as spec section 1 gives it.
    const NRL_DEG: [(f64, f64); N_JOINTS] = [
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

    /// The description's limits are NRL's table exactly; the URDF's are the table to the URDF's
    /// 6 decimals.
    #[test]
    fn limits_are_nrl_table_and_urdf_matches_it() {
        let m = Model::torobo();
        let (lo, hi) = limits_rad();
        for j in 0..N_JOINTS {
            assert_eq!(lo[j], NRL_DEG[j].0.to_radians(), "joint {j} lower");
            assert_eq!(hi[j], NRL_DEG[j].1.to_radians(), "joint {j} upper");
            assert!((m.q_min()[j] - lo[j]).abs() < 1e-6, "joint {j} lower");
            assert!((m.q_max()[j] - hi[j]).abs() < 1e-6, "joint {j} upper");
        }
    }
}
