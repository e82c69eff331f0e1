//! Instruction counts (gungraun: callgrind) of the network's two hot paths, stable on a noisy
//! machine where the criterion benches are not: one training epoch on the paper's
//! configuration (`train_epoch`, as benches/train_epoch.rs) and one step of error regression
//! (`er_step`, W = 20, 28 iterations, as benches/er_step.rs). The setup (network, filled
//! window) is not counted.
//!
//! Needs valgrind and `gungraun-runner` of the library's version:
//! `cargo install gungraun-runner --version 0.20.0`, then
//! `cargo bench -p mtrnn-cells --bench hot_paths_ic` (docs/performance.md).
use std::hint::black_box;

use gungraun::{library_benchmark, library_benchmark_group, main};
use mtrnn_cells::{AVars, GradMode, Network, NetworkConfig, Regressor, RegressorConfig, Workspace};
use pvrnn_core::{rng_from_seed, Adam, AdamConfig, SeededRng, SoftmaxCode};

/// Everything one epoch touches, built outside the measurement.
struct Epoch {
    net: Network<f32>,
    a: AVars<f32>,
    ws: Workspace<f32>,
    g: Vec<f32>,
    ga: Vec<f32>,
    adam_w: Adam<f32>,
    adam_a: Adam<f32>,
    rng: SeededRng,
}

fn epoch_setup() -> Epoch {
    let mut rng = rng_from_seed(1);
    let net = Network::<f32>::new(
        NetworkConfig::paper(0.001),
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
        &mut rng,
    )
    .expect("paper config");
    let (b, t) = (3, 90);
    let mut a = AVars::zeros(net.config(), b, t);
    a.init(net.config(), &mut rng);
    let mut ws = Workspace::new(&net, b, t);
    let mut y = vec![0.0f32; net.code().n_units()];
    let mid: Vec<f64> = net
        .code()
        .joints()
        .iter()
        .map(|j| 0.5 * (j.min + j.max))
        .collect();
    net.code()
        .encode(&mid, &mut y, &mut Default::default())
        .expect("mid posture");
    for tt in 0..t {
        for bb in 0..b {
            ws.set_target(tt, bb, &y);
        }
    }
    let g = vec![0.0f32; net.layout().len];
    let ga = vec![0.0f32; a.data.len()];
    let adam_w = Adam::new(AdamConfig::default(), net.params().len());
    let adam_a = Adam::new(AdamConfig::default(), a.data.len());
    Epoch {
        net,
        a,
        ws,
        g,
        ga,
        adam_w,
        adam_a,
        rng,
    }
}

#[library_benchmark]
#[bench::paper(epoch_setup())]
fn train_epoch(epoch: Epoch) -> f64 {
    let mut e = epoch;
    e.ws.sample_noise(&mut e.rng);
    let l = e.ws.forward(&e.net, &e.a);
    e.ws.backward(&e.net, None, GradMode::All, &mut e.g, &mut e.ga);
    e.adam_w.begin_step();
    e.adam_w.update(0, e.net.params_mut(), &e.g);
    e.adam_a.begin_step();
    e.adam_a.update(0, &mut e.a.data, &e.ga);
    black_box(l)
}

/// A posture inside the limits that moves with step `t` (as benches/er_step.rs).
fn evidence(code: &SoftmaxCode, t: usize) -> Vec<f64> {
    code.joints()
        .iter()
        .enumerate()
        .map(|(j, s)| {
            let u = 0.5 + 0.3 * (0.4 * t as f64 + 0.5 * j as f64).sin();
            s.min + u * (s.max - s.min)
        })
        .collect()
}

/// A regressor with a full window and the next evidence.
fn regressor_setup() -> (Regressor, Vec<f64>) {
    let mut rng = rng_from_seed(1);
    let net = Network::<f32>::new(
        NetworkConfig::paper(0.001),
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
        &mut rng,
    )
    .expect("paper config");
    let mut a = AVars::zeros(net.config(), 3, 90);
    a.init(net.config(), &mut rng);
    let mut reg = Regressor::new(&net, &a, RegressorConfig::default()).expect("regressor");
    let mut t = 0;
    while reg.fifo_len() < reg.config().window {
        reg.step(&evidence(net.code(), t)).expect("step");
        t += 1;
    }
    let next = evidence(net.code(), t);
    (reg, next)
}

#[library_benchmark]
#[bench::paper(regressor_setup())]
fn er_step(input: (Regressor, Vec<f64>)) -> f64 {
    let (mut reg, ev) = input;
    black_box(reg.step(black_box(&ev)).expect("step").theta_net[0])
}

library_benchmark_group!(name = hot_paths, benchmarks = [train_epoch, er_step]);
main!(library_benchmark_groups = hot_paths);
