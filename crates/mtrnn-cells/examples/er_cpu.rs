//! CPU time (user, this thread) per error-regression network step on the paper's
//! configuration, robust to a loaded machine:
//! `cargo run --release -p mtrnn-cells --example er_cpu -- 4000 [spec|model] [paper|nrl]` (the
//! pass: the spec's, default, or the model's own variant; the network: the paper's
//! configuration, default, or `NetworkConfig::nrl`, the free-running prior with NRL's gradient,
//! whose own pass is NRL's regression).
use mtrnn_cells::{
    AVars, ErPass, GradientMode, Network, NetworkConfig, PriorMode, Regressor, RegressorConfig,
};
use pvrnn_core::{rng_from_seed, SoftmaxCode};

use test_support::thread_cpu_seconds;

/// Floating-point operations of one network step (multiply and add counted separately): per
/// window step and iteration the forward matrix products (heads, layer inputs, output), the
/// backward ones (their transposes), those of the prior chain of a free-running model's own
/// pass (forward; backward too with the exact gradient) and NRL's inter-layer products; and one
/// generation step.
fn flops_per_step(net: &Network<f32>, cfg: &RegressorConfig) -> f64 {
    let n_out = net.layout().n_out as f64;
    let layers = &net.config().layers;
    let mut chain = 0.0;
    for (k, l) in layers.iter().enumerate() {
        let (d, z, i) = (l.d as f64, l.z as f64, net.config().in_dim(k) as f64);
        chain += 2.0 * (4.0 * z * d + d * i);
    }
    let out = 2.0 * n_out * layers[0].d as f64;
    let own = cfg.pass == ErPass::Model;
    let free = own && net.config().prior == PriorMode::FreeRunning;
    let nrl = own && net.config().gradient == GradientMode::Nrl;
    let mut per_t = 2.0 * out + 2.0 * chain;
    if free {
        per_t += if nrl { chain } else { 2.0 * chain };
    }
    if nrl {
        per_t += layers
            .windows(2)
            .map(|p| 2.0 * 2.0 * (p[0].d * p[1].d) as f64)
            .sum::<f64>();
    }
    per_t * (cfg.window * cfg.iterations) as f64 + out + chain
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(4000);
    let mut rng = rng_from_seed(1);
    let config = match std::env::args().nth(3).as_deref() {
        Some("nrl") => NetworkConfig::nrl(0.001),
        _ => NetworkConfig::paper(0.001),
    };
    let net = Network::<f32>::new(
        config,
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
        "{n} steps ({pass:?} pass, {:?} prior, {:?} gradient): {:.3} ms cpu/step, {:.3} ms wall/step, {:.1} MFLOP/step, {:.2} GFLOP/s (cpu), last loss {loss:.4}",
        net.config().prior,
        net.config().gradient,
        1e3 * cpu,
        1e3 * wall,
        fl / 1e6,
        fl / cpu / 1e9
    );
}
