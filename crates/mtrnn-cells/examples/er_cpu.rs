//! CPU time (user, this thread) per error-regression network step on the paper's
//! configuration, robust to a loaded machine:
//! `cargo run --release -p mtrnn-cells --example er_cpu -- 4000 [spec|model]` (the window pass:
//! the one-column schedule, default, or the batched training schedule on a one-sequence window).
use mtrnn_cells::{AVars, ErPass, Network, NetworkConfig, Regressor, RegressorConfig};
use pvrnn_core::{rng_from_seed, SoftmaxCode};

use test_support::thread_cpu_seconds;

/// Floating-point operations of one network step (multiply and add counted separately): per
/// window step and iteration the forward matrix products (heads, layer inputs, output), the
/// backward ones (their transposes), and one generation step.
fn flops_per_step(net: &Network<f32>, cfg: &RegressorConfig) -> f64 {
    let n_out = net.layout().n_out as f64;
    let mut per_t = 2.0 * 2.0 * n_out * net.config().layers[0].d as f64;
    let mut gen = 2.0 * n_out * net.config().layers[0].d as f64;
    for (k, l) in net.config().layers.iter().enumerate() {
        let (d, z, i) = (l.d as f64, l.z as f64, net.config().in_dim(k) as f64);
        per_t += 2.0 * 2.0 * (4.0 * z * d + d * i);
        gen += 2.0 * (4.0 * z * d + d * i);
    }
    per_t * (cfg.window * cfg.iterations) as f64 + gen
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(4000);
    let mut rng = rng_from_seed(1);
    let net = Network::<f32>::new(
        NetworkConfig::paper(0.001),
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
        &mut rng,
    )
    .unwrap();
    let mut a = AVars::zeros(net.config(), 3, 90);
    a.init(net.config(), &mut rng);
    let pass = match std::env::args().nth(2).as_deref() {
        Some("model") => ErPass::Model,
        _ => ErPass::Spec,
    };
    let cfg = RegressorConfig {
        pass,
        ..RegressorConfig::default()
    };
    let mut reg = Regressor::new(&net, &a, cfg.clone()).unwrap();
    let ev: Vec<Vec<f64>> = (0..90)
        .map(|t| {
            net.code()
                .joints()
                .iter()
                .enumerate()
                .map(|(j, s)| {
                    let u = 0.5 + 0.3 * (0.4 * t as f64 + 0.5 * j as f64).sin();
                    s.min + u * (s.max - s.min)
                })
                .collect()
        })
        .collect();
    let mut t = 0;
    while reg.fifo_len() < cfg.window {
        reg.step(&ev[t % 90]).unwrap();
        t += 1;
    }
    let c0 = thread_cpu_seconds();
    let w0 = std::time::Instant::now();
    let mut loss = 0.0;
    for _ in 0..n {
        t += 1;
        loss = reg.step(&ev[t % 90]).unwrap().loss;
    }
    let cpu = (thread_cpu_seconds() - c0) / n as f64;
    let wall = w0.elapsed().as_secs_f64() / n as f64;
    let fl = flops_per_step(&net, &cfg);
    println!(
        "{n} steps ({pass:?} pass): {:.3} ms cpu/step, {:.3} ms wall/step, {:.1} MFLOP/step, {:.2} GFLOP/s (cpu), last loss {loss:.4}",
        1e3 * cpu,
        1e3 * wall,
        fl / 1e6,
        fl / cpu / 1e9
    );
}
