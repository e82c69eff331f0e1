//! Issue 13: mutation test of the URDF and armature-sidecar parser. Randomly mutated copies of
//! the bundled Torobo files (byte flips, deletions, duplications, truncations, numeric edge
//! values) must each give a clear error or a valid model: no panic. Seeded;
//! `PVRNN_MUTATION_CASES=N` runs N cases per file (docs/reliability.md).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::panic::{catch_unwind, AssertUnwindSafe};
use torobo_model::{Model, TOROBO_ARMATURE, TOROBO_URDF};

const EDGE: [&str; 11] = [
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "-0",
    "0",
    "-1",
    "1e-320",
    "99999999999999999999",
    "x",
];

fn cases(default: usize) -> usize {
    std::env::var("PVRNN_MUTATION_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut b = text.as_bytes().to_vec();
    for _ in 0..rng.random_range(1..=3) {
        let len = b.len();
        if len == 0 {
            break;
        }
        match rng.random_range(0..5) {
            0 => {
                let i = rng.random_range(0..len);
                b[i] = rng.random_range(0x20..0x7f);
            }
            1 => {
                let i = rng.random_range(0..len);
                let k = rng.random_range(1..=(len - i).min(64));
                b.drain(i..i + k);
            }
            2 => {
                let i = rng.random_range(0..len);
                let k = rng.random_range(1..=(len - i).min(512));
                let chunk = b[i..i + k].to_vec();
                let at = rng.random_range(0..=len);
                b.splice(at..at, chunk);
            }
            3 => b.truncate(rng.random_range(0..=len)),
            _ => {
                let starts: Vec<usize> = (0..len)
                    .filter(|&i| {
                        b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphanumeric())
                    })
                    .collect();
                if starts.is_empty() {
                    continue;
                }
                let s = starts[rng.random_range(0..starts.len())];
                let mut e = s;
                while e < len && (b[e].is_ascii_digit() || b"._eE+-".contains(&b[e])) {
                    e += 1;
                }
                b.splice(s..e, EDGE[rng.random_range(0..EDGE.len())].bytes());
            }
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

fn check(name: &str, n: usize, parse: impl Fn(&mut ChaCha8Rng) -> (String, bool)) {
    let mut rng = ChaCha8Rng::seed_from_u64(13 ^ name.len() as u64);
    let mut valid = 0;
    for i in 0..n {
        match catch_unwind(AssertUnwindSafe(|| parse(&mut rng))) {
            Ok((_, ok)) => valid += usize::from(ok),
            Err(_) => panic!("{name}: case {i} panicked"),
        }
    }
    assert!(valid < n, "{name}: no mutation was rejected");
}

/// A model that loaded is physical: positive, finite masses and joint limits in order.
fn physical(m: &Model) {
    for j in 0..m.nq() {
        let mass = m.body_mass(j);
        assert!(
            mass.is_finite() && mass >= 0.0,
            "joint {j}: body mass {mass}"
        );
        assert!(
            m.q_min()[j] <= m.q_max()[j],
            "joint {j}: limits [{}, {}]",
            m.q_min()[j],
            m.q_max()[j]
        );
    }
    assert!(m.total_mass() > 0.0 && m.total_mass().is_finite());
}

#[test]
fn mutated_urdf_and_armature_files_never_panic() {
    check("urdf", cases(300), |rng| {
        let urdf = mutate(TOROBO_URDF, rng);
        let r = Model::from_urdf_str(&urdf, Some(TOROBO_ARMATURE), "torobo.urdf");
        match &r {
            Err(e) => assert!(e.to_string().contains("torobo.urdf"), "{e}"),
            Ok(m) => physical(m),
        }
        (urdf, r.is_ok())
    });
    check("armature", cases(300), |rng| {
        let arm = mutate(TOROBO_ARMATURE, rng);
        let r = Model::from_urdf_str(TOROBO_URDF, Some(&arm), "torobo.urdf");
        if let Ok(m) = &r {
            physical(m);
        }
        (arm, r.is_ok())
    });
}
