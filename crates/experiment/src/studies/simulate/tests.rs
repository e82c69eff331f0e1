//! Unit tests of the simulation study.

use super::*;

use crate::analysis::transitions::median;
use crate::analysis::transitions::{measure, tracking_mse, transition};

#[test]
fn transition_needs_a_majority_and_a_run() {
    let mut c = vec![0; 30];
    c.extend(vec![2; 25]);
    let t = transition(&c, 2);
    assert!(t.matched);
    assert_eq!(t.switch_step, Some(31));
    let t = transition(&c, 0);
    assert!(!t.matched);
    assert_eq!(t.switch_step, Some(1));
    let alt: Vec<usize> = (0..40).map(|i| i % 2).collect();
    let t = transition(&alt, 1);
    assert!(!t.matched);
    assert_eq!(t.switch_step, None);
}

#[test]
fn tracking_mse_is_zero_on_the_looped_evidence_only() {
    let p: Vec<f64> = (0..10).map(|v| v as f64).collect(); // T = 5, J = 2
    let looped: Vec<f64> = (0..12)
        .flat_map(|i| p[(i % 5) * 2..(i % 5) * 2 + 2].to_vec())
        .collect();
    assert_eq!(tracking_mse(&looped, &p, 2, 7), 0.0);
    let shifted: Vec<f64> = looped.iter().map(|v| v + 0.5).collect();
    assert!((tracking_mse(&shifted, &p, 2, 7) - 0.25).abs() < 1e-12);
}

#[test]
fn preroll_plays_the_intention_then_the_evidence_at_the_same_phase() {
    // T = 4 postures of J = 2 joints; own = 0.., evidence = 100..
    let own: Vec<f64> = (0..8).map(|v| v as f64).collect();
    let ev: Vec<f64> = (100..108).map(|v| v as f64).collect();
    let p = 6;
    for n in 1..=20 {
        let k = (n + 4 - 2) % 4;
        let got = playback_posture(n, &own, &ev, p, 2);
        let want = if n <= p { &own } else { &ev };
        assert_eq!(got, &want[2 * k..2 * k + 2], "call {n}");
    }
    // the first P evidences equal the intention's recording, as played with no preroll
    for n in 1..=p {
        assert_eq!(
            playback_posture(n, &own, &ev, p, 2),
            playback_posture(n, &own, &own, 0, 2)
        );
    }
    // preroll 0 is the former playback P[(n + T - 2) % T]
    assert_eq!(playback_posture(1, &own, &ev, 0, 2), &ev[6..8]);
}

#[test]
fn measures_count_after_the_preroll() {
    // 5 preroll steps of class 1, then 3 of class 0 and 12 of the target 2
    let mut c = vec![1; 5];
    c.extend([0, 0, 0]);
    c.extend(vec![2; 12]);
    let m = measure(&c, 2, 5);
    assert_eq!(m.p_i, 12.0 / 20.0);
    assert_eq!(m.p_i_after, 12.0 / 15.0);
    assert_eq!(m.switch_step, Some(9));
    assert_eq!(m.latency, Some(4));
    assert!(m.matched);
    // a run of the target inside the preroll is not a switch
    let mut c = vec![2; 12];
    c.extend(vec![0; 20]);
    let m = measure(&c, 2, 12);
    assert_eq!((m.switch_step, m.latency, m.matched), (None, None, false));
    assert_eq!(m.p_i_after, 0.0);
    assert_eq!(measure(&c, 2, 0).switch_step, Some(1));
}

#[test]
fn all_intentions_are_the_six_ordered_pairs() {
    let p = Intentions::All.pairs();
    assert_eq!(p, vec![(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]);
    assert_eq!(Intentions::B.pairs(), vec![(1, 0), (1, 1), (1, 2)]);
    assert_eq!("all".parse::<Intentions>(), Ok(Intentions::All));
    assert!("D".parse::<Intentions>().is_err());
}

#[test]
fn a_bad_preroll_is_an_error_naming_the_option() {
    let o = SimOptions {
        preroll: 300,
        ..SimOptions::default()
    };
    let e = o.validate().unwrap_err().to_string();
    assert!(e.starts_with("simulation: `preroll` = 300 "), "{e}");
    assert!(SimOptions::default().validate().is_ok());
    let o = SimOptions {
        burn_in: 100_001,
        ..SimOptions::default()
    };
    let e = o.validate().unwrap_err().to_string();
    assert!(e.starts_with("simulation: `burn_in` = 100001:"), "{e}");
    let e = validate_preroll("p", MAX_PREROLL + 1, usize::MAX).unwrap_err();
    assert_eq!(e.value, (MAX_PREROLL + 1).to_string());
    assert_eq!(e.why, format!("must be <= {MAX_PREROLL}"));
    assert_eq!(e.why, super::config::MAX_PREROLL_RULE);
    assert_eq!(SimOptions::default().preroll, DEFAULT_PREROLL);
}

#[test]
fn sim_row_skips_the_intention_itself() {
    let r = |i: &str, h: &str, p: f64| PairResult {
        profile: 0,
        intention: i.into(),
        evidence: h.into(),
        seeds: 1,
        matched: 0,
        switched: 0,
        median_switch_step: None,
        median_latency: None,
        p_i: p,
        p_i_after: p / 2.0,
        tail_mse: 0.0,
    };
    let rows = [r("B", "A", 0.2), r("B", "B", 1.0), r("B", "C", 0.4)];
    let (a, b) = sim_row(&rows).unwrap();
    assert!((a - 0.3).abs() < 1e-12 && (b - 0.15).abs() < 1e-12);
    assert_eq!(sim_row(&rows[1..2]), None);
}

#[test]
fn median_of_even_and_odd() {
    assert_eq!(median(&mut [5, 1, 3]), Some(3.0));
    assert_eq!(median(&mut [4, 1, 3, 2]), Some(2.5));
    assert_eq!(median(&mut []), None);
}

/// The regression-time predictors on an untrained model: a preroll shorter than the window is
/// refused naming it; sigma_p is one finite positive value per layer; the a-updates are
/// Adam's (about proportional to its step size: 100 times the step gives more than 10 times
/// the update, and a positive one).
#[test]
fn window_predictors_measure_the_first_window_after_the_change() {
    use mtrnn_cells::model_file::Model;
    use mtrnn_cells::regress::RegressorConfig;
    use mtrnn_cells::{AVars, Network, NetworkConfig};
    use pvrnn_core::{rng_from_seed, AdamConfig, SoftmaxCode};
    let mut rng = rng_from_seed(4);
    let code = SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap();
    let net = Network::<f32>::new(NetworkConfig::paper(0.001), code, &mut rng).unwrap();
    let mut a = AVars::zeros(net.config(), 3, 30);
    a.init(net.config(), &mut rng);
    let labels: Vec<String> = EVIDENCE.iter().map(|s| s.to_string()).collect();
    let model = Model {
        net: net.clone(),
        a,
        labels,
    };
    let wave = |phase: f64| -> Vec<f64> {
        (0..30)
            .flat_map(|t| {
                net.code().joints().iter().enumerate().map(move |(j, s)| {
                    let u = 0.5 + 0.3 * (0.3 * t as f64 + phase + 0.2 * j as f64).sin();
                    s.min + u * (s.max - s.min)
                })
            })
            .collect()
    };
    let (own, ev) = (wave(0.0), wave(2.0));
    let cfg = |alpha: f64| RegressorConfig {
        adam: AdamConfig {
            alpha,
            ..RegressorConfig::default().adam
        },
        ..Default::default()
    };
    let err = window_predictors(&model, &own, &ev, 19, &cfg(0.1)).unwrap_err();
    assert!(err.to_string().contains("preroll"), "{err}");
    let big = window_predictors(&model, &own, &ev, 20, &cfg(0.1)).unwrap();
    let small = window_predictors(&model, &own, &ev, 20, &cfg(0.001)).unwrap();
    assert_eq!(big.sigma_p.len(), 2);
    assert!(
        big.sigma_p.iter().all(|s| s.is_finite() && *s > 0.0),
        "{big:?}"
    );
    assert!(small.a_update > 0.0, "{small:?}");
    assert!(big.a_update > 10.0 * small.a_update, "{big:?} vs {small:?}");
    let recorded = [own.clone(), ev.clone(), own];
    let pairs = Intentions::All.pairs();
    let both = model_predictors(&model, &recorded, &pairs, 20, 0..1, &cfg(0.1));
    assert_eq!(both.unwrap().sigma_p.len(), 2);
}
