//! Every constant the paper (Chame & Tani, ICRA 2020) fixes, once: the profiles, the rates, the
//! protocol's pairings and the numbers of its Tables II and III.

pub use hri_sim::paper::{profile_w, Profile, NETWORK_HZ};

/// The training seed of `cargo xtask reproduce`: the study's representative seed, the one
/// whose Sim row over the three profiles is nearest the mean over the ten training seeds of
/// the default study (docs/fidelity.md).
pub const STUDY_SEED: u64 = 10;

/// The pairings (robot intention, human target) in the paper's order.
pub const PAIRINGS: [(&str, &str); 6] = [
    ("A", "B"),
    ("A", "C"),
    ("B", "A"),
    ("B", "C"),
    ("C", "A"),
    ("C", "B"),
];

/// The paper's Table II, p(I) and p(B): rows Simulation, Trial 1-3; columns rigid, moderate,
/// flexible (spec section 9).
pub const PAPER_TABLE2: [[(f64, f64); 3]; 4] = [
    [(0.466, 0.467), (0.761, 0.759), (0.843, 0.841)],
    [(0.122, 0.365), (0.562, 0.588), (0.245, 0.393)],
    [(0.274, 0.476), (0.705, 0.686), (0.394, 0.451)],
    [(0.302, 0.498), (0.590, 0.619), (0.405, 0.501)],
];

/// The paper's Simulation row of Table II, p(I) per profile, as text: `rigid 0.466, moderate
/// 0.761, flexible 0.843` (for the reports that quote it).
pub fn paper_sim_row_text() -> String {
    Profile::ALL
        .iter()
        .zip(&PAPER_TABLE2[0])
        .map(|(p, (p_i, _))| format!("{} {p_i:.3}", p.long_name()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The paper's Table III grand means of the per-trial mean effort, N m (rigid, moderate,
/// flexible).
pub const PAPER_EFFORT: [f64; 3] = [1.84, 1.83, 1.97];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sim_row_text_quotes_table_ii() {
        assert_eq!(
            paper_sim_row_text(),
            "rigid 0.466, moderate 0.761, flexible 0.843"
        );
    }
}
