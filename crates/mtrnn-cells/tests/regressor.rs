//! Error regression (spec section 4) with a small model trained inside the test: intention kept
//! under congruent evidence, transition toward incongruent evidence, determinism, rejected
//! input leaves the state untouched, configuration errors name the key, no allocation per step.

use std::sync::OnceLock;

use mtrnn_cells::{
    AVars, ErPass, Network, NetworkConfig, RegressError, Regressor, RegressorConfig, TrainConfig,
    Trainer,
};
use pvrnn_core::{AdamConfig, SoftmaxCode};
use test_support::{count_allocs, CountingAlloc};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// Steps per sequence and the period of the synthetic primitives.
const STEPS: usize = 40;
const PERIOD: f64 = 20.0;

/// Primitive `p` (0 = A, 1 = B, 2 = C) at step `t`: A swings the left arm, B the right arm,
/// C both arms in anti-phase; still joints rest mid-range.
fn primitive(code: &SoftmaxCode, p: usize, t: usize) -> Vec<f64> {
    let ph = 2.0 * std::f64::consts::PI * t as f64 / PERIOD;
    code.joints()
        .iter()
        .enumerate()
        .map(|(j, s)| {
            let left = j < 6;
            let amp = match p {
                0 if left => 0.3,
                1 if !left => 0.3,
                2 => 0.25,
                _ => 0.0,
            };
            let sign = if p == 2 && !left { -1.0 } else { 1.0 };
            let u = 0.5 + sign * amp * (ph + 0.4 * (j % 6) as f64).sin();
            s.min + u * (s.max - s.min)
        })
        .collect()
}

struct Model {
    net: Network<f32>,
    a: AVars<f32>,
    /// The primitives, `[p][t]`.
    prims: Vec<Vec<Vec<f64>>>,
    gen_err: f64,
}

/// The paper network trained briefly on the three primitives (shared by the tests).
fn model() -> &'static Model {
    static M: OnceLock<Model> = OnceLock::new();
    M.get_or_init(|| {
        let code = SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap();
        let prims: Vec<Vec<Vec<f64>>> = (0..3)
            .map(|p| (0..STEPS).map(|t| primitive(&code, p, t)).collect())
            .collect();
        let postures = prims.iter().map(|s| s.concat()).collect();
        let cfg = TrainConfig {
            epochs: EPOCHS,
            seed: 7,
            adam: AdamConfig {
                alpha: 0.01,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut tr = Trainer::new(NetworkConfig::paper(0.001), code, postures, cfg).unwrap();
        for _ in 0..EPOCHS {
            tr.epoch();
        }
        let gen_err = tr.generation_error(3);
        Model {
            net: tr.net.clone(),
            a: tr.a.clone(),
            prims,
            gen_err,
        }
    })
}

const EPOCHS: u64 = 600;

/// Mean absolute angle error (rad) over the joints.
fn err(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() / a.len() as f64
}

/// Runs `n` calls with primitive `evidence` played back in a loop and aligned with training
/// (call `n` gets the row of network step `n-1`); returns per call the error of `theta_net` to
/// the evidence, to the intention and to the third primitive.
fn run(reg: &mut Regressor, m: &Model, evidence: usize, n: usize) -> Vec<(f64, f64, f64)> {
    let intention = reg.config().intention;
    let third = (0..3)
        .find(|&p| p != intention && p != evidence)
        .unwrap_or((evidence + 1) % 3);
    (1..=n)
        .map(|call| {
            let row = (call + STEPS - 2) % STEPS;
            let o = reg.step(&m.prims[evidence][row]).unwrap();
            let next = (call - 1) % STEPS;
            let e = |p: usize| err(&o.theta_net, &m.prims[p][next]);
            (e(evidence), e(intention), e(third))
        })
        .collect()
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n as f64
}

fn regressor(m: &Model, intention: usize, seed: u64) -> Regressor {
    let cfg = RegressorConfig {
        intention,
        seed,
        ..Default::default()
    };
    Regressor::new(&m.net, &m.a, cfg).unwrap()
}

/// Everything observable of one output, NaN-safe.
fn fingerprint(o: &mtrnn_cells::StepOutput) -> Vec<u64> {
    let mut v = vec![o.step, o.regressed as u64, o.best_iteration as u64];
    let f = [o.loss, o.recon, o.first_loss, o.last_loss];
    v.extend(
        f.iter()
            .chain(&o.theta_net)
            .chain(&o.kl)
            .map(|x| x.to_bits()),
    );
    v.extend(o.d_window_end.iter().flatten().map(|x| x.to_bits()));
    v.extend(o.d_generated.iter().flatten().map(|x| x.to_bits()));
    v
}

#[test]
fn trained_model_generates_its_primitives() {
    let m = model();
    assert!(m.gen_err < 0.03, "closed-loop generation MSE {}", m.gen_err);
}

#[test]
fn congruent_evidence_keeps_the_intended_primitive() {
    let m = model();
    for intention in 0..3 {
        let mut reg = regressor(m, intention, 11);
        let r = run(&mut reg, m, intention, 80);
        let w = reg.config().window;
        assert!(!reg.last().d_high().is_empty());
        let open = mean(r[..w].iter().map(|x| x.0));
        let regressed = mean(r[w..].iter().map(|x| x.0));
        let to_other = mean(r[w..].iter().map(|x| x.2));
        assert!(open < 0.1, "intention {intention}: open-loop error {open}");
        assert!(
            regressed < 0.06,
            "intention {intention}: error while regressing {regressed}"
        );
        assert!(to_other > 0.3, "{to_other}");
    }
}

#[test]
fn incongruent_evidence_pulls_the_posture_toward_it() {
    let m = model();
    for (intention, evidence) in [(0, 1), (1, 2), (2, 0)] {
        let mut reg = regressor(m, intention, 5);
        let r = run(&mut reg, m, evidence, 70);
        let w = reg.config().window;
        let open_ev = mean(r[..w].iter().map(|x| x.0));
        let open_int = mean(r[..w].iter().map(|x| x.1));
        let late_ev = mean(r[w + 10..].iter().map(|x| x.0));
        let late_int = mean(r[w + 10..].iter().map(|x| x.1));
        assert!(open_int < 0.1 && open_ev > 0.3, "{open_int} {open_ev}");
        assert!(
            late_ev < 0.2 * open_ev && late_ev < 0.08,
            "{intention}->{evidence}: error to the evidence {open_ev} -> {late_ev}"
        );
        assert!(late_int > 3.0 * late_ev, "{late_int}");
        let o = reg.last();
        assert!(o.regressed && o.loss <= o.first_loss);
        let sum = o.recon + o.kl_weighted.iter().sum::<f64>();
        assert!((sum - o.loss).abs() < 1e-9 * o.loss.max(1.0));
        assert!(o.kl.iter().all(|&k| k >= -1e-6), "{:?}", o.kl);
    }
}

#[test]
fn same_seed_same_outputs() {
    let m = model();
    let (mut a, mut b, mut c) = (regressor(m, 1, 9), regressor(m, 1, 9), regressor(m, 1, 10));
    let mut differ = false;
    for call in 1..=45 {
        let p = &m.prims[0][call % STEPS];
        let fa = fingerprint(a.step(p).unwrap());
        assert_eq!(fa, fingerprint(b.step(p).unwrap()), "call {call}");
        differ |= fa != fingerprint(c.step(p).unwrap());
    }
    assert!(differ, "another seed gave the same outputs");
    a.reset(10);
    let mut fresh = regressor(m, 1, 10);
    for call in 1..=30 {
        let p = &m.prims[2][call % STEPS];
        assert_eq!(
            fingerprint(a.step(p).unwrap()),
            fingerprint(fresh.step(p).unwrap()),
            "after reset, call {call}"
        );
    }
}

#[test]
fn rejected_posture_leaves_the_state_untouched() {
    let m = model();
    let (mut reg, mut twin) = (regressor(m, 0, 4), regressor(m, 0, 4));
    let j = m.net.code().n_joints();
    for call in 1..=50 {
        let p = &m.prims[1][call % STEPS];
        if call % 7 == 0 || call == 20 || call == 21 {
            let short = reg.step(&p[..j - 1]).unwrap_err();
            assert!(matches!(short, RegressError::Posture(_)), "{short}");
            assert!(short.to_string().contains("11 angles"), "{short}");
            let mut bad = p.clone();
            bad[4] = f64::NAN;
            let nan = reg.step(&bad).unwrap_err().to_string();
            assert!(
                nan.contains("left_arm/joint_5") && nan.contains("NaN"),
                "{nan}"
            );
            bad[4] = f64::INFINITY;
            assert!(reg.step(&bad).is_err());
            assert!(reg.step(&[]).is_err());
        }
        assert_eq!(reg.steps_taken(), call as u64 - 1);
        assert_eq!(
            fingerprint(reg.step(p).unwrap()),
            fingerprint(twin.step(p).unwrap()),
            "call {call}"
        );
    }
    assert_eq!(reg.window_a(), twin.window_a());
}

#[test]
fn window_slides_and_fills() {
    let m = model();
    let mut reg = regressor(m, 2, 1);
    let w = reg.config().window;
    for call in 1..=w + 3 {
        let o = reg.step(&m.prims[2][call % STEPS]).unwrap();
        assert_eq!(o.regressed, call > w, "call {call}");
        assert_eq!(o.loss.is_nan(), call <= w);
        assert_eq!(reg.fifo_len(), (call - 1).min(w));
    }
    let a = reg.window_a();
    for k in 0..m.net.n_layers() {
        let (am, als) = a.at(m.net.config(), k, w - 1, 0);
        assert!(
            am.iter().chain(als).all(|&v| v == 0.0),
            "new slot of layer {k}"
        );
        let (pm, _) = a.at(m.net.config(), k, w - 2, 0);
        assert!(pm.iter().any(|&v| v != 0.0), "regressed slot of layer {k}");
    }
    // The regression's w (1e-5) is an argument of the pass: the network is not rewritten.
    assert_eq!(reg.network().config(), m.net.config());
    assert!(m.net.config().layers.iter().all(|l| l.w != 1e-5));
    assert_eq!(reg.network().params(), m.net.params());
}

#[test]
fn steps_do_not_allocate() {
    let m = model();
    let p = m.prims[1].clone();
    // The matrix-product crate allocates a packing buffer on a thread's first product.
    let mut warm = regressor(m, 0, 2);
    for call in 1..=22 {
        warm.step(&p[call % STEPS]).unwrap();
    }
    let mut reg = regressor(m, 0, 2);
    let ((), n) = count_allocs(|| {
        for call in 1..=45 {
            reg.step(&p[call % STEPS]).unwrap();
            let _ = reg.step(&p[0][..3]);
        }
        reg.reset(3);
        reg.step(&p[0]).unwrap();
    });
    assert_eq!(n, 0, "allocations inside step");
    // The model's own pass (a one-sequence workspace of a free-running model) too.
    let (net, a) = free_running(m);
    let cfg = RegressorConfig {
        pass: ErPass::Model,
        ..Default::default()
    };
    let mut warm = Regressor::new(&net, &a, cfg.clone()).unwrap();
    for call in 1..=22 {
        warm.step(&p[call % STEPS]).unwrap();
    }
    let mut reg = Regressor::new(&net, &a, cfg).unwrap();
    let ((), n) = count_allocs(|| {
        for call in 1..=25 {
            reg.step(&p[call % STEPS]).unwrap();
        }
    });
    assert_eq!(n, 0, "allocations inside a model-pass step");
}

/// The shared model's parameters read as a free-running, NRL-gradient model.
fn free_running(m: &Model) -> (Network<f32>, AVars<f32>) {
    let config = NetworkConfig {
        prior: mtrnn_cells::PriorMode::FreeRunning,
        gradient: mtrnn_cells::GradientMode::Nrl,
        ..m.net.config().clone()
    };
    let net = Network::from_parts(config, m.net.code().clone(), m.net.params().to_vec()).unwrap();
    (net, m.a.clone())
}

#[test]
fn model_pass_of_a_same_path_model_is_the_spec_pass() {
    // A same-path, exact-gradient model's own variant is the spec's: both passes run the one
    // layer loop with the same products and noise draws, so every output agrees bit for bit.
    let m = model();
    let mk = |pass| {
        let cfg = RegressorConfig {
            intention: 1,
            seed: 5,
            pass,
            ..Default::default()
        };
        Regressor::new(&m.net, &m.a, cfg).unwrap()
    };
    let (mut spec, mut own) = (mk(ErPass::Spec), mk(ErPass::Model));
    let mut regressed = 0;
    for call in 1..=26 {
        let row = (call + STEPS - 2) % STEPS;
        let a = spec.step(&m.prims[0][row]).unwrap().clone();
        let b = own.step(&m.prims[0][row]).unwrap();
        // Debug prints each float's shortest round-trip form (and NaN before a full window).
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "call {call}");
        regressed += usize::from(a.regressed);
    }
    assert!(regressed > 0);
}

#[test]
fn model_pass_of_a_free_running_model_uses_its_prior_chain() {
    // Same parameters, read as a free-running model: the KL is taken against the prior
    // chain, so the regression's loss differs from the spec pass's.
    let m = model();
    let (net, a) = free_running(m);
    let mk = |pass| {
        let cfg = RegressorConfig {
            intention: 1,
            seed: 5,
            pass,
            w: 0.01,
            ..Default::default()
        };
        Regressor::new(&net, &a, cfg).unwrap()
    };
    let (mut spec, mut own) = (mk(ErPass::Spec), mk(ErPass::Model));
    let mut differ = false;
    for call in 1..=24 {
        let row = (call + STEPS - 2) % STEPS;
        let a = spec.step(&m.prims[0][row]).unwrap().clone();
        let b = own.step(&m.prims[0][row]).unwrap();
        if a.regressed {
            assert!(b.loss.is_finite());
            differ |= (a.kl[0] - b.kl[0]).abs() > 1e-3 * a.kl[0].abs();
        }
    }
    assert!(differ, "the free-running KL equals the same-path KL");
}

#[test]
fn config_errors_name_the_key() {
    let m = model();
    let bad = |cfg: RegressorConfig| Regressor::new(&m.net, &m.a, cfg).unwrap_err().to_string();
    let d = RegressorConfig::default();
    assert_eq!(
        bad(RegressorConfig {
            window: 0,
            ..d.clone()
        }),
        "regressor config: `window` = 0: must be in 1..=100000"
    );
    assert!(bad(RegressorConfig {
        iterations: 0,
        ..d.clone()
    })
    .contains("`iterations` = 0"));
    assert!(bad(RegressorConfig {
        w: f64::NAN,
        ..d.clone()
    })
    .contains("`w` = NaN"));
    assert!(bad(RegressorConfig {
        intention: 3,
        ..d.clone()
    })
    .contains("`intention` = 3 (the model has 3 training sequences): must be <"));
    assert!(bad(RegressorConfig {
        posterior_steps: 41,
        ..d.clone()
    })
    .contains("`posterior_steps` = 41"));
    let mut adam = d.adam;
    adam.beta2 = 1.0;
    assert!(bad(RegressorConfig { adam, ..d.clone() }).contains("adam.beta2"));
    let other = AVars::<f32>::zeros(&NetworkConfig::paper(0.0), 3, 10);
    let mut small = NetworkConfig::paper(0.0);
    small.layers[0].z = 2;
    let wrong = AVars::<f32>::zeros(&small, 3, 10);
    assert!(Regressor::new(&m.net, &other, d.clone()).is_ok());
    let e = Regressor::new(&m.net, &wrong, d).unwrap_err();
    assert!(matches!(e, RegressError::AVars(_)), "{e}");
}

#[test]
fn burn_in_generates_open_loop_then_opens_the_window_on_its_end_state() {
    // Calls 1..=B are the model's open-loop generation with the same seed (the intention's
    // posterior for 3 steps, then the prior), whatever postures they are given; the first
    // window starts from the state after step B and regresses once W targets followed it.
    let m = model();
    const B: usize = 25;
    let cfg = RegressorConfig {
        intention: 1,
        seed: 9,
        burn_in: B,
        ..Default::default()
    };
    let w = cfg.window;
    let mut reg = Regressor::new(&m.net, &m.a, cfg.clone()).unwrap();
    let mut other = Regressor::new(&m.net, &m.a, cfg).unwrap();
    let mut gen = mtrnn_cells::Generator::new(&m.net);
    let mut state = mtrnn_cells::GenState::zeros(&m.net);
    let mut rng = pvrnn_core::rng::rng_from_seed(9);
    for call in 1..=B {
        let t = call - 1;
        let src = if t < 3 {
            mtrnn_cells::Source::Posterior {
                a: &m.a,
                seq: 1,
                step: t,
            }
        } else {
            mtrnn_cells::Source::Prior
        };
        let want = gen.step(&m.net, &mut state, src, &mut rng).to_vec();
        let o = reg.step(&m.prims[0][call % STEPS]).unwrap().clone();
        let o2 = other.step(&m.prims[2][(call * 7) % STEPS]).unwrap();
        assert!(!o.regressed, "call {call}");
        assert_eq!(o.theta_net, want, "call {call}");
        assert_eq!(
            fingerprint(&o),
            fingerprint(o2),
            "postures ignored, call {call}"
        );
        assert_eq!(reg.fifo_len(), 0);
    }
    let start = reg.window_start();
    assert_eq!(start.h, state.h);
    assert_eq!(start.d, state.d);
    assert!(start.d.iter().flatten().any(|&v| v != 0.0));
    // call B+1's posture is the start posture; B+2 .. B+W+1 fill the FIFO
    for n in 1..=w + 1 {
        let o = reg.step(&m.prims[0][(n + STEPS - 2) % STEPS]).unwrap();
        assert_eq!(o.regressed, n == w + 1, "call B + {n}");
        assert_eq!(reg.fifo_len(), (n - 1).min(w));
    }
    // without a burn-in the first window starts from the zero state
    let mut plain = regressor(m, 1, 9);
    for call in 1..=w {
        plain.step(&m.prims[0][call % STEPS]).unwrap();
    }
    assert!(plain.window_start().d.iter().flatten().all(|&v| v == 0.0));
}

#[test]
fn burn_in_and_freeze_left_out_of_the_default_config() {
    // Defaults serialise as before (job ids of earlier sweeps unchanged) and run as before.
    let d = serde_json::to_value(RegressorConfig::default()).unwrap();
    assert!(d.get("burn_in").is_none() && d.get("freeze_first_slot").is_none());
    let set = serde_json::to_value(RegressorConfig {
        burn_in: 3,
        freeze_first_slot: true,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(set["burn_in"], 3);
    assert_eq!(set["freeze_first_slot"], true);
    let m = model();
    let e = Regressor::new(
        &m.net,
        &m.a,
        RegressorConfig {
            burn_in: 100_001,
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("`burn_in` = 100001: must be in 0..=100000"),
        "{e}"
    );
    let explicit = RegressorConfig {
        intention: 2,
        seed: 4,
        burn_in: 0,
        freeze_first_slot: false,
        ..Default::default()
    };
    let mut a = Regressor::new(&m.net, &m.a, explicit).unwrap();
    let mut b = regressor(m, 2, 4);
    for call in 1..=24 {
        let p = &m.prims[0][(call + STEPS - 2) % STEPS];
        let x = fingerprint(a.step(p).unwrap());
        assert_eq!(x, fingerprint(b.step(p).unwrap()), "call {call}");
    }
}

#[test]
fn freeze_keeps_the_first_windows_first_slot_at_zero() {
    let m = model();
    let cfg = |freeze| RegressorConfig {
        intention: 1,
        seed: 3,
        freeze_first_slot: freeze,
        ..Default::default()
    };
    let w = RegressorConfig::default().window;
    let slot = |reg: &Regressor, k: usize, t: usize| -> Vec<f32> {
        let a = AVars {
            layout: reg.window_a().layout.clone(),
            data: reg.best_a().to_vec(),
        };
        let (mu, ls) = a.at(m.net.config(), k, t, 0);
        mu.iter().chain(ls).copied().collect()
    };
    let mut frozen = Regressor::new(&m.net, &m.a, cfg(true)).unwrap();
    let mut free = Regressor::new(&m.net, &m.a, cfg(false)).unwrap();
    for call in 1..=w + 2 {
        let p = &m.prims[0][(call + STEPS - 2) % STEPS];
        let (a, b) = (
            frozen.step(p).unwrap().clone(),
            free.step(p).unwrap().clone(),
        );
        if call <= w {
            assert_eq!(
                fingerprint(&a),
                fingerprint(&b),
                "before regression, call {call}"
            );
            continue;
        }
        assert!(a.best_iteration > 0 && b.best_iteration > 0);
        for k in 0..m.net.n_layers() {
            let (f0, g0) = (slot(&frozen, k, 0), slot(&free, k, 0));
            if call == w + 1 {
                assert!(f0.iter().all(|&v| v == 0.0), "frozen slot of layer {k}");
                assert!(g0.iter().any(|&v| v != 0.0), "free slot of layer {k}");
            } else {
                // only the first regressing call is frozen
                assert!(f0.iter().any(|&v| v != 0.0), "second call, layer {k}");
            }
            assert!(
                slot(&frozen, k, 1).iter().any(|&v| v != 0.0),
                "slot 2, layer {k}"
            );
        }
    }
}
