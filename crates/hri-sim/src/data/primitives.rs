//! The three designed reference primitives A, B, C (spec section 7, a decision \[D\]; equations and amplitudes
//! in `docs/datasets.md`).
//!
//! Until kinesthetic teaching in the simulator exists, the data set is made from closed-form
//! periodic bimanual movements: joint `j` of arm `s` follows
//!
//! ```text
//! theta_{s,j}(t) = o_j + dO_{s,j} + a_j (1 + dA_{s,j}) sin(2 pi c t / T + phi0 + psi_s + p_j) + n_{s,j,t}
//! ```
//!
//! with `T` = 90 steps, `c` cycles, `psi_left = 0` and `psi_right` the design's arm phase plus a
//! small jitter; `dO`, `dA`, `phi0`, `n` are seeded jitter and noise. An integer `c` makes each
//! primitive loop seamlessly (it is played back in a loop as evidence, spec section 9).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::data::dataset::{
    torobo_arm_joints, Dataset, Manifest, Provenance, Sequence, SequenceEntry,
};

/// Generator name recorded in the manifest: the function's path when the committed data set
/// was made, kept so that a regenerated manifest stays byte-identical.
pub const GENERATOR: &str = "experiment::data::primitives::generate_primitives";
/// Steps per primitive (spec section 7).
pub const STEPS: usize = 90;
/// Seed of the committed `datasets/primitives`.
pub const DEFAULT_SEED: u64 = 1;
/// Primitive labels in file order.
pub const LABELS: [&str; 3] = ["A", "B", "C"];

/// Amplitude jitter: `dA ~ N(0, 0.04)`, clipped to +-0.1.
const AMP_JITTER_SD: f64 = 0.04;
const AMP_JITTER_MAX: f64 = 0.10;
/// Offset jitter `dO ~ N(0, 1 deg)`, clipped to +-2.5 deg.
const OFFSET_JITTER_SD_DEG: f64 = 1.0;
const OFFSET_JITTER_MAX_DEG: f64 = 2.5;
/// Global phase jitter `phi0 ~ U(-0.25, 0.25)` rad.
const PHASE_JITTER_MAX: f64 = 0.25;
/// Extra right-arm phase jitter `~ N(0, 0.05)` rad, clipped to +-0.12.
const ARM_PHASE_JITTER_SD: f64 = 0.05;
const ARM_PHASE_JITTER_MAX: f64 = 0.12;
/// Sample noise `n ~ N(0, 0.15 deg)`, clipped to +-0.5 deg.
const NOISE_SD_DEG: f64 = 0.15;
const NOISE_MAX_DEG: f64 = 0.5;
/// Angles are rounded to 1 / `PER_RAD` rad (1 micro-rad), so the CSV holds short decimals.
const PER_RAD: f64 = 1e6;

/// One joint's wave: `o + a sin(phase + p)`, in degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointWave {
    /// Offset `o_j`, deg.
    pub offset_deg: f64,
    /// Amplitude `a_j`, deg.
    pub amp_deg: f64,
    /// Phase `p_j`, rad.
    pub phase: f64,
}

/// The noise-free design of one primitive.
#[derive(Debug, Clone, PartialEq)]
pub struct PrimitiveDesign {
    /// Label `A`, `B` or `C`.
    pub label: &'static str,
    /// One-line description of the movement.
    pub description: &'static str,
    /// Cycles `c` in 90 steps.
    pub cycles: f64,
    /// Phase of the right arm relative to the left, `psi_right`, rad.
    pub right_phase: f64,
    /// Waves of arm joints 1-6 (the same for both arms, shifted by `right_phase`).
    pub joints: [JointWave; 6],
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

/// The three designs (docs/datasets.md has the table).
pub fn primitive_designs() -> [PrimitiveDesign; 3] {
    [
        PrimitiveDesign {
            label: "A",
            description: "both arms raise and lower in phase (shoulder abduction with a forward \
                          component), elbows nearly straight; 3 cycles",
            cycles: 3.0,
            right_phase: 0.0,
            joints: [
                w(45.0, 15.0, -HALF_PI),
                w(46.0, 20.0, HALF_PI),
                w(0.0, 5.0, 0.0),
                w(25.0, 10.0, -HALF_PI),
                w(0.0, 0.0, 0.0),
                w(0.0, 10.0, HALF_PI),
            ],
        },
        PrimitiveDesign {
            label: "B",
            description: "arms swing forward and back in anti-phase (shoulder pitch), arms low, \
                          elbows flexed and following the swing; 2 cycles",
            cycles: 2.0,
            right_phase: PI,
            joints: [
                w(70.0, 35.0, 0.0),
                w(64.0, 4.0, 0.0),
                w(-25.0, 5.0, 0.0),
                w(55.0, 15.0, 0.0),
                w(20.0, 0.0, 0.0),
                w(-15.0, 10.0, 0.0),
            ],
        },
        PrimitiveDesign {
            label: "C",
            description: "each hand circles in front of the body (shoulder pitch and abduction in \
                          quadrature) with elbow flexion and forearm roll, right arm a quarter \
                          cycle behind the left; 3 cycles",
            cycles: 3.0,
            right_phase: -HALF_PI,
            joints: [
                w(80.0, 20.0, HALF_PI),
                w(45.0, 15.0, 0.0),
                w(0.0, 20.0, 0.0),
                w(58.0, 16.0, HALF_PI),
                w(0.0, 25.0, HALF_PI),
                w(-10.0, 15.0, PI),
            ],
        },
    ]
}

fn clipped_normal(rng: &mut ChaCha8Rng, sd: f64, max: f64) -> f64 {
    let z: f64 = rng.sample(StandardNormal);
    (sd * z).clamp(-max, max)
}

/// One primitive's 90 x 12 angles (rad, row-major), jitter and noise drawn from `rng`.
fn synthesise(design: &PrimitiveDesign, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let phi0 = rng.random_range(-PHASE_JITTER_MAX..=PHASE_JITTER_MAX);
    let right = design.right_phase + clipped_normal(rng, ARM_PHASE_JITTER_SD, ARM_PHASE_JITTER_MAX);
    let mut amp = [[0.0; 6]; 2];
    let mut off = [[0.0; 6]; 2];
    for s in 0..2 {
        for j in 0..6 {
            amp[s][j] = 1.0 + clipped_normal(rng, AMP_JITTER_SD, AMP_JITTER_MAX);
            off[s][j] = clipped_normal(rng, OFFSET_JITTER_SD_DEG, OFFSET_JITTER_MAX_DEG);
        }
    }
    let omega = 2.0 * PI * design.cycles / STEPS as f64;
    // Both arms, the same waves (the right arm phase-shifted by `right`).
    let mut values = Vec::with_capacity(STEPS * 2 * design.joints.len());
    for t in 0..STEPS {
        for (s, psi) in [0.0, right].into_iter().enumerate() {
            for (j, wave) in design.joints.iter().enumerate() {
                let phase = omega * t as f64 + phi0 + psi + wave.phase;
                let deg = wave.offset_deg
                    + off[s][j]
                    + wave.amp_deg * amp[s][j] * phase.sin()
                    + clipped_normal(rng, NOISE_SD_DEG, NOISE_MAX_DEG);
                values.push((deg.to_radians() * PER_RAD).round() / PER_RAD);
            }
        }
    }
    values
}

/// The reference data set `primitives`: sequences A, B, C of 90 steps on the Torobo's learned
/// joints at 4 Hz, made deterministically from `seed` (ChaCha8).
pub fn generate_primitives(seed: u64) -> Dataset {
    let n_learned = torobo_arm_joints().len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let designs = primitive_designs();
    let mut sequences = Vec::with_capacity(3);
    let mut entries = Vec::with_capacity(3);
    for d in &designs {
        let file = format!("{}.csv", d.label);
        let values = synthesise(d, &mut rng);
        sequences.push(
            Sequence::new(d.label, &file, n_learned, values)
                .expect("90 rows of the Torobo's learned joints by construction"),
        );
        entries.push(SequenceEntry {
            file,
            label: d.label.to_owned(),
        });
    }
    let manifest = Manifest {
        name: "primitives".into(),
        description: Some(
            "Designed reference primitives A, B, C (spec section 7 [D]); equations in \
             docs/datasets.md"
                .into(),
        ),
        rate_hz: crate::paper::NETWORK_HZ,
        provenance: Provenance {
            generator: GENERATOR.into(),
            seed,
            version: env!("CARGO_PKG_VERSION").into(),
        },
        joints: torobo_arm_joints(),
        sequences: entries,
    };
    Dataset::new(manifest, sequences)
        .expect("the designs stay inside the joint limits for every seed (tested)")
}
