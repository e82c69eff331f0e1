//! What the confirmatory study (docs/fidelity.md, "The confirmatory study"; 50 training seeds per
//! profile and variant, declared in docs/fidelity-plan.md) established, guarded on committed
//! models (`tests/fixtures/models/`, provenance in their README):
//!
//! - the default model (free-running prior, NRL's gradient): the flexible agent is more
//!   compliant than the rigid one (P1, P2); the place of the moderate agent is not resolved, so
//!   it is not asserted;
//! - the exact-gradient variant: the paper's order rigid < moderate < flexible (P3, P4, S3-S8).
//!
//! A change that erases either effect in error regression, or a default that no longer matches
//! the default models, fails here. One model set per variant is a guard, not evidence.

use experiment::jobs::train::TrainFile;
use experiment::paper::Profile;
use experiment::studies::simulate::{measure, nearest_primitive, simulate_run_cfg, EVIDENCE};
use mtrnn_cells::model_file::{load_model, Model};
use mtrnn_cells::regress::RegressorConfig;
use mtrnn_cells::{GradientMode, PriorMode};
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/models")
}

/// The three profiles' models in `dir` (relative to the fixtures).
fn models_in(dir: &str) -> Vec<Model> {
    Profile::ALL
        .iter()
        .map(|p| load_model(fixtures().join(dir).join(format!("{p}.bin"))).unwrap())
        .collect()
}

fn models() -> Vec<Model> {
    models_in("")
}

fn recordings(m: &Model) -> Vec<Vec<f64>> {
    let ds = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets/primitives");
    experiment::studies::simulate::recordings(m, &ds).unwrap()
}

/// Steps per run, the preroll and the error-regression seeds of the check.
const STEPS: usize = 120;
const PREROLL: usize = 20;
const ER_SEEDS: u64 = 2;

/// Per profile: p(I) after the preroll (mean over the 6 pairs and the seeds) and the mean
/// switch latency (a run that never switches counts as `STEPS - PREROLL`).
fn compliance(models: &[Model]) -> Vec<(f64, f64)> {
    models
        .iter()
        .map(|m| {
            let rec = recordings(m);
            let prims: Vec<&[f64]> = rec.iter().map(|r| r.as_slice()).collect();
            let j = m.net.code().n_joints();
            let (mut p_i, mut lat, mut n) = (0.0, 0.0, 0.0);
            for i in 0..EVIDENCE.len() {
                for h in (0..EVIDENCE.len()).filter(|&h| h != i) {
                    for seed in 0..ER_SEEDS {
                        let cfg = RegressorConfig {
                            intention: i,
                            seed,
                            ..Default::default()
                        };
                        let tr =
                            simulate_run_cfg(m, &rec[i], &rec[h], PREROLL, STEPS, &cfg).unwrap();
                        let classes: Vec<usize> = tr
                            .theta
                            .chunks_exact(j)
                            .map(|th| nearest_primitive(th, &prims))
                            .collect();
                        let r = measure(&classes, h, PREROLL);
                        p_i += r.p_i_after;
                        lat += r.latency.unwrap_or(STEPS - PREROLL) as f64;
                        n += 1.0;
                    }
                }
            }
            (p_i / n, lat / n)
        })
        .collect()
}

/// Each model is its profile's: the variant `(prior, gradient)`, the default's layer count, the
/// profile's `w` in every layer, the study's labels.
fn assert_profiles(models: &[Model], variant: (PriorMode, GradientMode)) {
    let layers = TrainFile::default().network.layers.len();
    for (m, (p, w)) in models.iter().zip(Profile::ALL.map(|p| (p, p.w()))) {
        let c = m.net.config();
        assert_eq!((c.prior, c.gradient), variant, "{p}");
        assert_eq!(c.layers.len(), layers, "{p}");
        assert!(c.layers.iter().all(|l| l.w == w), "{p}: w");
        assert_eq!(m.labels, EVIDENCE, "{p}: labels");
    }
}

#[test]
fn committed_models_are_the_study_default() {
    let want = TrainFile::default().network;
    assert_profiles(&models(), (want.prior, want.gradient));
}

#[test]
fn exact_models_are_the_confirmatory_variant() {
    assert_profiles(
        &models_in("exact"),
        (PriorMode::FreeRunning, GradientMode::Exact),
    );
}

#[test]
fn the_rigid_agent_resists_a_change_of_primitive_more_than_the_flexible_one() {
    let c = compliance(&models());
    let [(rigid, rigid_lat), _, (flex, flex_lat)] = [c[0], c[1], c[2]];
    // Measured: p(I) 0.286 / 0.553 / 0.793, latency 72 / 45 / 22.5 steps.
    eprintln!("default model, p(I) after the preroll and mean latency: {c:?}");
    assert!(
        rigid + 0.2 < flex,
        "p(I): rigid {rigid:.3} is not clearly below flexible {flex:.3}"
    );
    assert!(
        rigid_lat > flex_lat + 10.0,
        "latency: rigid {rigid_lat:.1} steps is not clearly above flexible {flex_lat:.1}"
    );
}

#[test]
fn with_the_exact_gradient_the_three_profiles_are_in_the_paper_order() {
    let c = compliance(&models_in("exact"));
    let [(rigid, _), (moderate, _), (flex, _)] = [c[0], c[1], c[2]];
    // Measured: p(I) 0.138 / 0.456 / 0.718, latency 86 / 55 / 29 steps.
    eprintln!("exact gradient, p(I) after the preroll and mean latency: {c:?}");
    assert!(
        rigid + 0.1 < moderate && moderate + 0.1 < flex,
        "p(I) not in the paper's order: {rigid:.3} / {moderate:.3} / {flex:.3}"
    );
}
