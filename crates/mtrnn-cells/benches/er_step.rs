//! `er_step`: one full network step of error regression (generation + 28 iterations over a
//! 20-step window) on the paper's configuration, random initialisation.
use criterion::{criterion_group, criterion_main, Criterion};
use mtrnn_cells::{AVars, Network, NetworkConfig, Regressor, RegressorConfig};
use pvrnn_core::{rng_from_seed, SoftmaxCode};

/// A posture inside the limits that moves with step `t`.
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

fn er_step(c: &mut Criterion) {
    let mut rng = rng_from_seed(1);
    let net = Network::<f32>::new(
        NetworkConfig::paper(0.001),
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
        &mut rng,
    )
    .unwrap();
    let mut a = AVars::zeros(net.config(), 3, 90);
    a.init(net.config(), &mut rng);
    let mut reg = Regressor::new(&net, &a, RegressorConfig::default()).unwrap();
    let ev: Vec<Vec<f64>> = (0..90).map(|t| evidence(net.code(), t)).collect();
    let mut t = 0;
    while reg.fifo_len() < reg.config().window {
        reg.step(&ev[t % 90]).unwrap();
        t += 1;
    }
    c.bench_function("er_step", |bench| {
        bench.iter(|| {
            t += 1;
            reg.step(&ev[t % 90]).unwrap().theta_net[0]
        })
    });
}

criterion_group!(benches, er_step);
criterion_main!(benches);
