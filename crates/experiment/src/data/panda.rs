//! The Franka Panda's designed primitives A, B, C (docs/datasets.md, "The Panda's primitives";
//! issue 22 section 5), and the generator of single-arm designs on any robot description.
//!
//! Every learned joint `j` follows one sinusoid, as the Torobo's ([`super::primitives`]) with
//! one arm:
//!
//! ```text
//! theta_j(t) = o_j + dO_j + a_j (1 + dA_j) sin(2 pi c t / T + phi0 + p_j) + n_{j,t}
//! ```
//!
//! with `T` = 90 steps at 4 Hz and an integer number of cycles `c` (each primitive loops
//! seamlessly); the jitters `dO`, `dA`, `phi0` and the sample noise `n` have the Torobo's
//! distributions. The designs stay inside the Panda's URDF limits by at least 10 degrees.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use torobo_model::RobotDescription;

use crate::data::dataset::{Dataset, DatasetError, Manifest, Provenance, Sequence, SequenceEntry};
use crate::data::primitives::{JointWave, LABELS, STEPS};
use crate::paper::NETWORK_HZ;

/// Generator name recorded in the manifest.
pub const GENERATOR: &str = "experiment::data::panda::generate_panda_primitives";
/// Seed of the committed `datasets/panda-primitives`.
pub const DEFAULT_SEED: u64 = 1;

/// The same jitter and noise as the Torobo's primitives (docs/datasets.md).
const AMP_JITTER_SD: f64 = 0.04;
const AMP_JITTER_MAX: f64 = 0.10;
const OFFSET_JITTER_SD_DEG: f64 = 1.0;
const OFFSET_JITTER_MAX_DEG: f64 = 2.5;
const PHASE_JITTER_MAX: f64 = 0.25;
const NOISE_SD_DEG: f64 = 0.15;
const NOISE_MAX_DEG: f64 = 0.5;
const PER_RAD: f64 = 1e6;

/// The noise-free design of one single-arm primitive: one wave per learned joint.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmDesign {
    /// Label (`A`, `B`, `C`).
    pub label: &'static str,
    /// One-line description of the movement.
    pub description: &'static str,
    /// Cycles `c` in 90 steps.
    pub cycles: f64,
    /// One wave per learned joint, in the description's order.
    pub joints: Vec<JointWave>,
}

const fn w(offset_deg: f64, amp_deg: f64, phase: f64) -> JointWave {
    JointWave {
        offset_deg,
        amp_deg,
        phase,
    }
}

const HALF_PI: f64 = std::f64::consts::FRAC_PI_2;
const PI: f64 = std::f64::consts::PI;

/// The Panda's three designs, near its home posture (0, -45, 0, -135, 0, 90, 45) deg, each in
/// its own region of the joint space (docs/datasets.md).
pub fn panda_designs() -> [ArmDesign; 3] {
    [
        ArmDesign {
            label: LABELS[0],
            description: "reach forward and back on the robot's right: shoulder and elbow extend \
                          together, the wrist keeps the hand level; 3 cycles",
            cycles: 3.0,
            joints: vec![
                w(-45.0, 5.0, 0.0),
                w(-20.0, 25.0, -HALF_PI),
                w(0.0, 5.0, 0.0),
                w(-115.0, 30.0, -HALF_PI),
                w(0.0, 0.0, 0.0),
                w(100.0, 15.0, HALF_PI),
                w(45.0, 0.0, 0.0),
            ],
        },
        ArmDesign {
            label: LABELS[1],
            description: "sweep on the robot's left: base yaw with the hand turning against it, \
                          elbow bent; 2 cycles",
            cycles: 2.0,
            joints: vec![
                w(45.0, 30.0, 0.0),
                w(-30.0, 10.0, HALF_PI),
                w(0.0, 0.0, 0.0),
                w(-130.0, 10.0, HALF_PI),
                w(0.0, 10.0, 0.0),
                w(110.0, 10.0, 0.0),
                w(90.0, 35.0, PI),
            ],
        },
        ArmDesign {
            label: LABELS[2],
            description: "circle the hand in front of the robot: base yaw and shoulder pitch in \
                          quadrature, with upper-arm and forearm roll, the hand turned; 3 cycles",
            cycles: 3.0,
            joints: vec![
                w(0.0, 20.0, 0.0),
                w(-25.0, 20.0, HALF_PI),
                w(0.0, 15.0, 0.0),
                w(-120.0, 15.0, HALF_PI),
                w(0.0, 20.0, PI),
                w(95.0, 15.0, -HALF_PI),
                w(-10.0, 20.0, 0.0),
            ],
        },
    ]
}

fn clipped_normal(rng: &mut ChaCha8Rng, sd: f64, max: f64) -> f64 {
    let z: f64 = rng.sample(StandardNormal);
    (sd * z).clamp(-max, max)
}

/// One primitive's 90 x n angles (rad, row-major), jitter and noise drawn from `rng`.
fn synthesise(design: &ArmDesign, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let n = design.joints.len();
    let phi0 = rng.random_range(-PHASE_JITTER_MAX..=PHASE_JITTER_MAX);
    let amp: Vec<f64> = (0..n)
        .map(|_| 1.0 + clipped_normal(rng, AMP_JITTER_SD, AMP_JITTER_MAX))
        .collect();
    let off: Vec<f64> = (0..n)
        .map(|_| clipped_normal(rng, OFFSET_JITTER_SD_DEG, OFFSET_JITTER_MAX_DEG))
        .collect();
    let omega = 2.0 * PI * design.cycles / STEPS as f64;
    let mut values = Vec::with_capacity(STEPS * n);
    for t in 0..STEPS {
        for (j, wave) in design.joints.iter().enumerate() {
            let phase = omega * t as f64 + phi0 + wave.phase;
            let deg = wave.offset_deg
                + off[j]
                + wave.amp_deg * amp[j] * phase.sin()
                + clipped_normal(rng, NOISE_SD_DEG, NOISE_MAX_DEG);
            values.push((deg.to_radians() * PER_RAD).round() / PER_RAD);
        }
    }
    values
}

/// A data set `name` of single-arm `designs` on `robot` (one wave per learned joint; the
/// manifest's joints and limits are the description's), made deterministically from `seed`
/// (ChaCha8). A design of the wrong joint count, or one that leaves the limits, is an error.
pub fn generate_designed(
    robot: &RobotDescription,
    designs: &[ArmDesign],
    name: &str,
    description: &str,
    generator: &str,
    seed: u64,
) -> Result<Dataset, DatasetError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = robot.n_learned();
    let mut sequences = Vec::with_capacity(designs.len());
    let mut entries = Vec::with_capacity(designs.len());
    for d in designs {
        let file = format!("{}.csv", d.label);
        if d.joints.len() != n {
            return Err(DatasetError::Invalid {
                path: file.into(),
                reason: format!(
                    "design {} has {} joint waves, the robot `{}` learns {n} joints",
                    d.label,
                    d.joints.len(),
                    robot.name()
                ),
            });
        }
        sequences.push(Sequence::new(d.label, &file, n, synthesise(d, &mut rng))?);
        entries.push(SequenceEntry {
            file,
            label: d.label.to_owned(),
        });
    }
    let manifest = Manifest {
        name: name.into(),
        description: Some(description.into()),
        rate_hz: NETWORK_HZ,
        provenance: Provenance {
            generator: generator.into(),
            seed,
            version: env!("CARGO_PKG_VERSION").into(),
        },
        joints: robot.learned_joints(),
        sequences: entries,
    };
    Dataset::new(manifest, sequences)
}

/// The data set `panda-primitives`: the Panda's A, B, C ([`panda_designs`]), 90 steps x 7
/// joints at 4 Hz, from `seed`. `robot` is the Panda's description
/// (`crates/torobo-model/robots/panda/panda.toml`).
pub fn generate_panda_primitives(
    robot: &RobotDescription,
    seed: u64,
) -> Result<Dataset, DatasetError> {
    generate_designed(
        robot,
        &panda_designs(),
        "panda-primitives",
        "Designed primitives A, B, C of the Franka Panda (issue 22 section 5); equations in \
         docs/datasets.md",
        GENERATOR,
        seed,
    )
}

/// Checks that the data set in `dir` is on `robot`: its columns are the description's learned
/// joints, in its order, with its softmax limits. The error names the first difference.
pub fn check_dataset_robot(
    ds: &Dataset,
    dir: &std::path::Path,
    robot: &RobotDescription,
) -> Result<(), DatasetError> {
    let want = robot.learned_joints();
    let have = &ds.manifest.joints;
    let bad = |reason: String| DatasetError::Invalid {
        path: dir.to_path_buf(),
        reason: format!("{reason} (the robot description {})", robot.file()),
    };
    if have.len() != want.len() {
        return Err(bad(format!(
            "{} joints, the robot `{}` learns {}",
            have.len(),
            robot.name(),
            want.len()
        )));
    }
    for (k, (h, w)) in have.iter().zip(&want).enumerate() {
        if h.name != w.name {
            return Err(bad(format!(
                "column {k} is `{}`, the robot's learned joint {k} is `{}`",
                h.name, w.name
            )));
        }
        if (h.min, h.max) != (w.min, w.max) {
            return Err(bad(format!(
                "joint `{}` has limits [{}, {}] rad, the robot's are [{}, {}]",
                h.name, h.min, h.max, w.min, w.max
            )));
        }
    }
    Ok(())
}
