//! The simulated human of spec section 8 (`experiment::sim::human`).

use experiment::data::dataset::Dataset;
use experiment::sim::human::{Human, HumanConfig, HumanError};
use experiment::studies::human_probe::{probe, ProbeSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use test_support::{count_allocs, CountingAlloc};
use torobo_model::joints::N_LEARNED as N_ARM;
use torobo_model::{ExtForce, Plant, RobotDescription};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

fn primitive(label: &str) -> Vec<f64> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../datasets/primitives");
    let ds = Dataset::load(dir).expect("committed primitives");
    ds.sequence(label).expect("label").values().to_vec()
}

fn row(target: &[f64], k: usize) -> &[f64] {
    &target[k * N_ARM..(k + 1) * N_ARM]
}

/// Full 16-joint posture: arm angles, torso/head at 0.
fn full(arm: &[f64]) -> Vec<f64> {
    let mut q = vec![0.0; 16];
    q[..N_ARM].copy_from_slice(&arm[..N_ARM]);
    q
}

fn quiet() -> HumanConfig {
    HumanConfig {
        tremor_sd: 0.0,
        grip_ramp_s: 0.0,
        ..HumanConfig::default()
    }
}

fn circ_delta(a: f64, b: f64, t: f64) -> f64 {
    (a - b + t / 2.0).rem_euclid(t) - t / 2.0
}

#[test]
fn default_config_is_valid_and_round_trips() {
    let cfg = HumanConfig::default();
    cfg.validate().unwrap();
    let text = toml::to_string(&cfg).unwrap();
    assert_eq!(HumanConfig::from_toml_str(&text, "rt.toml").unwrap(), cfg);
    let partial = HumanConfig::from_toml_str("stiffness = 80.0", "p.toml").unwrap();
    assert_eq!(partial.stiffness, 80.0);
    assert_eq!(partial.damping, cfg.damping);
}

#[test]
fn force_never_exceeds_max_force() {
    // Tremor is added before the clip, so the bound is max_force itself.
    let model = RobotDescription::torobo();
    let target = primitive("B");
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut plant = Plant::torobo();
    let lo = model.model().q_min().to_vec();
    let hi = model.model().q_max().to_vec();
    let mut w: Vec<ExtForce> = Vec::with_capacity(4);
    let mut largest: f64 = 0.0;
    for case in 0..40 {
        let cfg = HumanConfig {
            stiffness: rng.random_range(1.0..2000.0),
            damping: rng.random_range(0.0..50.0),
            max_force: rng.random_range(0.5..10.0),
            tremor_sd: rng.random_range(0.0..3.0),
            grip_ramp_s: 0.0,
            dead_band: 0.0,
            ..HumanConfig::default()
        };
        let mut h = Human::new(&cfg, &model, &target, 1 + case % 3, case as u64).unwrap();
        let q: Vec<f64> = (0..16)
            .map(|j| lo[j] + rng.random::<f64>() * (hi[j] - lo[j]))
            .collect();
        plant.reset(&q).unwrap();
        let goal: Vec<f64> = (0..16)
            .map(|j| (q[j] + rng.random_range(-0.5..0.5)).clamp(lo[j], hi[j]))
            .collect();
        plant.set_target(&goal).unwrap();
        let obs: Vec<f64> = (0..N_ARM)
            .map(|j| lo[j] + rng.random::<f64>() * (hi[j] - lo[j]))
            .collect();
        h.observe(&obs);
        for _ in 0..60 {
            w.clear();
            h.act(&mut plant, &mut w);
            assert_eq!(w.len(), 2);
            for (hand, e) in w.iter().enumerate() {
                let n = e.force.norm();
                assert!(n.is_finite());
                assert!(
                    n <= cfg.max_force * (1.0 + 1e-12),
                    "case {case}: {n} > {}",
                    cfg.max_force
                );
                assert!((h.last_force()[hand] - n).abs() < 1e-12);
                assert!(e.torque.norm() <= cfg.max_torque * (1.0 + 1e-12));
                largest = largest.max(n / cfg.max_force);
            }
            plant.step(&w).unwrap();
        }
    }
    // The clip was actually exercised.
    assert!(largest > 0.999, "largest force / max_force = {largest}");
}

#[test]
fn resting_on_the_wanted_posture_costs_nothing() {
    let model = RobotDescription::torobo();
    let target = primitive("A");
    let mut plant = Plant::torobo();
    let mut w = Vec::with_capacity(4);
    for k in [0usize, 30, 61] {
        let mut h = Human::new(&quiet(), &model, &target, 2, 1).unwrap();
        h.observe(row(&target, k));
        plant.reset(&full(h.wanted())).unwrap();
        w.clear();
        h.act(&mut plant, &mut w);
        let f = h.last_force();
        assert!(f[0] < 1e-9 && f[1] < 1e-9, "k {k}: {f:?}");
    }
}

#[test]
fn dead_band_relaxes_when_the_robot_moves_as_predicted() {
    let model = RobotDescription::torobo();
    let target = primitive("C");
    // The plant rests far from the primitive: the spring alone would push hard.
    let mut plant = Plant::torobo();
    let mut w = Vec::with_capacity(4);
    let run = |h: &mut Human, plant: &mut Plant, w: &mut Vec<ExtForce>, ticks: usize| {
        let mut last = [0.0; 2];
        for _ in 0..ticks {
            w.clear();
            h.act(plant, w);
            last.copy_from_slice(h.last_force());
        }
        last
    };
    for moves in [true, false] {
        plant.reset(&[0.0; 16]).unwrap();
        let mut h = Human::new(&quiet(), &model, &target, 1, 3).unwrap();
        h.observe(row(&target, 10));
        let pushing = run(&mut h, &mut plant, &mut w, 250);
        assert!(pushing[0] > 1.0 && pushing[1] > 1.0, "{pushing:?}");
        // One network period later the robot is at step 11 (as predicted) or still at 10.
        h.observe(row(&target, if moves { 11 } else { 10 }));
        let after = run(&mut h, &mut plant, &mut w, 260);
        if moves {
            assert!(h.mismatch() < 1e-6, "{}", h.mismatch());
            assert_eq!(h.relax(), 0.0);
            assert!(after[0] < 1e-12 && after[1] < 1e-12, "{after:?}");
        } else {
            // Standing still: the mismatch is the whole expected step, outside the dead band.
            assert!(h.mismatch() > 0.9, "{}", h.mismatch());
            assert_eq!(h.relax(), 1.0);
            assert!(after[0] > 1.0 && after[1] > 1.0, "{after:?}");
        }
    }
}

#[test]
fn dead_band_ramps_smoothly() {
    let model = RobotDescription::torobo();
    let target = primitive("C");
    let mut plant = Plant::torobo();
    let mut w = Vec::with_capacity(4);
    let mut h = Human::new(&quiet(), &model, &target, 1, 3).unwrap();
    h.observe(row(&target, 10));
    for _ in 0..250 {
        w.clear();
        h.act(&mut plant, &mut w);
    }
    h.observe(row(&target, 11));
    // The relax factor falls from 1 to 0 over one network period, never in one jump.
    let mut prev = h.relax();
    assert_eq!(prev, 1.0);
    for _ in 0..250 {
        w.clear();
        h.act(&mut plant, &mut w);
        let r = h.relax();
        assert!(r <= prev && prev - r < 0.01, "{prev} -> {r}");
        prev = r;
    }
    assert_eq!(prev, 0.0);
}

#[test]
fn phase_locks_to_the_posture_plus_lead() {
    let model = RobotDescription::torobo();
    for label in ["A", "B", "C"] {
        let target = primitive(label);
        for trial in 1..=3 {
            let lead = HumanConfig::default().phase_lead_steps[trial - 1];
            for k in [0usize, 7, 23, 44, 66, 89] {
                let mut h = Human::new(&quiet(), &model, &target, trial, 0).unwrap();
                h.observe(row(&target, k));
                let want = (k as f64 + lead).rem_euclid(90.0);
                assert!(
                    circ_delta(h.phase(), want, 90.0).abs() < 1e-9,
                    "{label} trial {trial} k {k}: phase {} want {want}",
                    h.phase()
                );
                assert!(circ_delta(h.robot_phase(), k as f64, 90.0).abs() < 1e-9);
            }
        }
    }
    // Fractional lead: the wanted posture interpolates between steps, wrapping 89 -> 0.
    let target = primitive("B");
    let cfg = HumanConfig {
        phase_lead_steps: [1.5, 1.5, 1.5],
        ..quiet()
    };
    let mut h = Human::new(&cfg, &model, &target, 1, 0).unwrap();
    h.observe(row(&target, 88));
    assert!((h.phase() - 89.5).abs() < 1e-9, "{}", h.phase());
    for j in 0..N_ARM {
        let mid = 0.5 * (row(&target, 89)[j] + row(&target, 0)[j]);
        assert!((h.wanted()[j] - mid).abs() < 1e-9);
    }
    // A posture halfway between two steps locks to the half step.
    let mut h = Human::new(&quiet(), &model, &target, 1, 0).unwrap();
    let half: Vec<f64> = (0..N_ARM)
        .map(|j| 0.5 * (row(&target, 40)[j] + row(&target, 41)[j]))
        .collect();
    h.observe(&half);
    assert!((h.robot_phase() - 40.5).abs() < 1e-9, "{}", h.robot_phase());
}

#[test]
fn observe_and_act_do_not_allocate() {
    let model = RobotDescription::torobo();
    let target = primitive("C");
    let mut plant = Plant::torobo();
    plant.reset(&full(row(&target, 3))).unwrap();
    let mut h = Human::new(&HumanConfig::default(), &model, &target, 2, 8).unwrap();
    let mut w = Vec::with_capacity(4);
    let mut theta = [0.0; N_ARM];
    let ((), n) = count_allocs(|| {
        for tick in 0..2000 {
            if tick % 250 == 0 {
                theta.copy_from_slice(&plant.sensed().0[..N_ARM]);
                h.observe(&theta);
            }
            w.clear();
            h.act(&mut plant, &mut w);
            plant.step(&w).unwrap();
        }
    });
    assert!(h.last_force()[0] > 0.0);
    assert_eq!(n, 0, "allocations in 2000 ticks");
}

#[test]
fn phase_advances_at_the_tempo_between_observations() {
    let model = RobotDescription::torobo();
    let target = primitive("A");
    let mut plant = Plant::torobo();
    let mut w = Vec::with_capacity(4);
    let mut h = Human::new(&quiet(), &model, &target, 1, 0).unwrap();
    h.observe(row(&target, 20));
    let p0 = h.phase();
    for _ in 0..500 {
        w.clear();
        h.act(&mut plant, &mut w);
    }
    // 0.5 s at 4 steps/s.
    assert!((h.phase() - p0 - 2.0).abs() < 1e-9, "{} {}", p0, h.phase());
    // Bad observations are ignored.
    let before = h.phase();
    h.observe(&[f64::NAN; 12]);
    h.observe(&[0.0; 5]);
    assert_eq!(h.phase(), before);
}

#[test]
fn same_seed_same_forces_other_seed_other_tremor() {
    let model = RobotDescription::torobo();
    let target = primitive("A");
    let cfg = HumanConfig::default();
    let trace = |seed: u64| {
        let mut plant = Plant::torobo();
        plant.reset(&full(row(&target, 0))).unwrap();
        let mut h = Human::new(&cfg, &model, &target, 2, seed).unwrap();
        let mut w = Vec::with_capacity(4);
        let mut out = Vec::new();
        for tick in 0..1500 {
            if tick % 250 == 0 {
                let theta: Vec<f64> = plant.sensed().0[..N_ARM].to_vec();
                h.observe(&theta);
            }
            w.clear();
            h.act(&mut plant, &mut w);
            out.extend(w.iter().flat_map(|e| [e.force.x, e.force.y, e.force.z]));
            plant.step(&w).unwrap();
        }
        out
    };
    let (a, b, c) = (trace(5), trace(5), trace(6));
    assert_eq!(a, b);
    let diff = a
        .iter()
        .zip(&c)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(diff > 0.05, "seed changes the tremor: max diff {diff}");
}

#[test]
fn tremor_has_the_configured_size() {
    let model = RobotDescription::torobo();
    let target = primitive("A");
    let cfg = HumanConfig {
        grip_ramp_s: 0.0,
        ..HumanConfig::default()
    };
    // Before the first observation the human only holds: the force is the tremor alone.
    let mut h = Human::new(&cfg, &model, &target, 1, 9).unwrap();
    let mut plant = Plant::torobo();
    let mut w = Vec::with_capacity(4);
    let (mut s2, mut n) = (0.0, 0.0);
    for _ in 0..20_000 {
        w.clear();
        h.act(&mut plant, &mut w);
        for e in &w {
            s2 += e.force.norm_squared();
            n += 3.0;
        }
    }
    let sd = (s2 / n).sqrt();
    assert!(
        (sd - cfg.tremor_sd).abs() < 0.1 * cfg.tremor_sd,
        "tremor sd {sd}"
    );
}

#[test]
fn grip_ramps_from_zero() {
    let model = RobotDescription::torobo();
    let target = primitive("A");
    let cfg = HumanConfig {
        tremor_sd: 0.0,
        ..HumanConfig::default()
    };
    let mut h = Human::new(&cfg, &model, &target, 3, 0).unwrap();
    let mut plant = Plant::torobo();
    plant.reset(&full(row(&target, 0))).unwrap();
    h.observe(row(&target, 0));
    let mut w = Vec::with_capacity(4);
    let mut forces = Vec::new();
    for _ in 0..600 {
        w.clear();
        h.act(&mut plant, &mut w);
        forces.push(h.last_force()[1]);
    }
    assert_eq!(forces[0], 0.0);
    // No jump: the force rises by a small fraction of its plateau per tick.
    let top = forces[590];
    assert!(top > 0.5, "{top}");
    for k in 1..forces.len() {
        assert!((forces[k] - forces[k - 1]).abs() < 0.02 * top, "tick {k}");
    }
}

#[test]
fn later_trials_lead_and_push_more() {
    let model = RobotDescription::torobo();
    let target = primitive("B");
    let cfg = HumanConfig {
        max_force: 100.0,
        max_torque: 100.0,
        ..quiet()
    };
    let mut plant = Plant::torobo();
    let mut w = Vec::with_capacity(4);
    let mut per_trial = Vec::new();
    for trial in 1..=3 {
        let h = Human::new(&cfg, &model, &target, trial, 0).unwrap();
        per_trial.push((h.lead(), h.stiffness()));
    }
    for t in 1..3 {
        assert!(per_trial[t].0 > per_trial[t - 1].0, "{per_trial:?}");
        assert!(per_trial[t].1 > per_trial[t - 1].1, "{per_trial:?}");
    }
    // Same robot posture (on step 30 of B), the trial-3 human pushes harder.
    let mut force = Vec::new();
    for trial in [1, 3] {
        let mut h = Human::new(&cfg, &model, &target, trial, 0).unwrap();
        plant.reset(&full(row(&target, 30))).unwrap();
        h.observe(row(&target, 30));
        w.clear();
        h.act(&mut plant, &mut w);
        force.push(h.last_force()[0] + h.last_force()[1]);
    }
    assert!(force[1] > 1.5 * force[0], "{force:?}");
}

#[test]
fn bad_input_is_rejected_with_names() {
    let model = RobotDescription::torobo();
    let target = primitive("A");
    let bad = HumanConfig {
        stiffness: -1.0,
        ..HumanConfig::default()
    };
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("`stiffness`") && e.contains("-1"), "{e}");
    let bad = HumanConfig {
        phase_lead_steps: [1.0, 2.0, f64::NAN],
        ..HumanConfig::default()
    };
    let e = Human::new(&bad, &model, &target, 1, 0)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`phase_lead_steps[2]`") && e.contains("NaN"),
        "{e}"
    );
    let e = HumanConfig::from_toml_str("tremor_sd = -0.5", "h.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("`tremor_sd`") && e.contains("-0.5"), "{e}");
    let e = HumanConfig::from_toml_str("stifness = 3.0", "h.toml").unwrap_err();
    assert!(
        matches!(e, HumanError::Parse { .. }) && e.to_string().contains("h.toml"),
        "{e}"
    );

    let mut nan = target.clone();
    nan[5 * N_ARM + 7] = f64::NAN;
    match Human::new(&HumanConfig::default(), &model, &nan, 1, 0) {
        Err(HumanError::TargetNonFinite { step, joint, .. }) => assert_eq!((step, joint), (5, 7)),
        other => panic!("{other:?}"),
    }
    for len in [0, 12, 13, 12 * 90 - 1] {
        assert!(matches!(
            Human::new(&HumanConfig::default(), &model, &target[..len], 1, 0),
            Err(HumanError::TargetShape { .. })
        ));
    }
    for trial in [0, 4] {
        let e = Human::new(&HumanConfig::default(), &model, &target, trial, 0).unwrap_err();
        assert!(matches!(e, HumanError::Trial(t) if t == trial), "{e}");
    }
}

/// [`probe`] of the primitive `label` for 4 s with theta_net held (`M_inter`).
fn closed_loop(cfg: &HumanConfig, label: &str, push: bool, trial: usize) -> (f64, f64, f64) {
    let spec = ProbeSpec {
        push,
        trial,
        ..ProbeSpec::default()
    };
    let r = probe(cfg, &primitive(label), &spec).unwrap();
    (r.progress, r.effort, r.dist)
}

#[test]
fn closed_loop_the_arm_follows_the_human() {
    let cfg = HumanConfig::default();
    let (p_push, e_push, d_push) = closed_loop(&cfg, "B", true, 2);
    let (p_free, e_free, d_free) = closed_loop(&cfg, "B", false, 2);
    println!(
        "human: progress {p_push:.2} steps, effort {e_push:.3} N m, dist {d_push:.4} rad; \
         no human: progress {p_free:.2}, effort {e_free:.3}, dist {d_free:.4}"
    );
    // theta_net is held at step 0 (M_inter, the robot resists); 4 s at 4 steps/s is 16 steps.
    assert!(
        p_push > 4.0,
        "with the human the robot advances along B: {p_push}"
    );
    assert!(p_free.abs() < 1.0, "without the human it stays: {p_free}");
    assert!(d_push < 0.05, "and stays near B: {d_push}");
    assert!(e_free < 0.5 && e_push > 2.0, "effort {e_free} -> {e_push}");
}

/// The probe on the Panda (its description's plant, controller and `[human]` gains, its
/// designed primitive B): the human moves the 7-joint arm along B, the robot alone stays.
#[test]
fn closed_loop_on_the_panda() {
    use experiment::sim::control_loop::controller_config;
    use experiment::studies::human_probe::probe_on;
    use experiment::studies::protocol::ProtocolConfig;
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let toml = std::path::Path::new(root).join("crates/torobo-model/robots/panda/panda.toml");
    let robot = RobotDescription::from_file(&toml).unwrap();
    let human = ProtocolConfig::for_robot(&toml).unwrap().human;
    let ctrl = controller_config(&robot).unwrap();
    let ds = Dataset::load(std::path::Path::new(root).join("datasets/panda-primitives")).unwrap();
    let b = ds.sequence("B").unwrap().values().to_vec();
    let run = |push| {
        let spec = ProbeSpec {
            push,
            trial: 2,
            ..ProbeSpec::default()
        };
        probe_on(&robot, &ctrl, &human, &b, &spec).unwrap()
    };
    let (with, alone) = (run(true), run(false));
    println!("panda: human {with:?}; alone {alone:?}");
    assert!(
        with.progress > 4.0,
        "the human moves the arm along B: {with:?}"
    );
    assert!(alone.progress.abs() < 1.0, "alone it stays: {alone:?}");
    assert!(
        with.effort > 2.0 * alone.effort,
        "{with:?} against {alone:?}"
    );
    // A Torobo-sized target is refused, naming the robot.
    let e = probe_on(
        &robot,
        &ctrl,
        &human,
        &primitive("B")[..12 * 3],
        &ProbeSpec::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("7-joint postures of panda"), "{e}");
}
