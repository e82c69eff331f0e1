//! `scaling`: one training epoch (forward + backward + Adam, the paper's equations) as the work
//! grows along one axis at a time from the paper's configuration (Low d = 40, 3 sequences of
//! 90 steps): the Low layer's d 40 -> 160 -> 640, the sequences 3 -> 30 -> 300, the length
//! 90 -> 900. Each point declares its nominal FLOPs as criterion's throughput in elements
//! (six per weight per column: two forward, two for the input gradient, two for the weight
//! gradient; biases and elementwise work uncounted), so `cargo xtask bench` reports GFLOP/s
//! and draws docs/figures/scaling.png (docs/performance.md).
use criterion::{
    criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode, Throughput,
};
use mtrnn_cells::config::Layout;
use mtrnn_cells::{AVars, GradMode, Network, NetworkConfig, Workspace};
use pvrnn_core::{rng_from_seed, Adam, AdamConfig, SoftmaxCode};

/// Nominal FLOPs of one epoch over `cols` columns (the formula of xtask's `train_epoch_flops`).
fn flops(config: &NetworkConfig, n_out: usize, cols: usize) -> u64 {
    let layout = Layout::new(config, n_out);
    let weights: usize = config
        .layers
        .iter()
        .zip(&layout.layers)
        .map(|(l, ll)| l.d * ll.in_dim + 4 * l.z * l.d)
        .sum::<usize>()
        + n_out * config.layers[0].d;
    6 * (weights * cols) as u64
}

/// The paper's configuration with the Low layer's `d` replaced.
fn config(d_low: usize) -> NetworkConfig {
    let mut c = NetworkConfig::paper(0.001);
    c.layers[0].d = d_low;
    c
}

fn point(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    axis: &str,
    value: usize,
    d_low: usize,
    b: usize,
    t: usize,
) {
    let mut rng = rng_from_seed(1);
    let cfg = config(d_low);
    let mut net = Network::<f32>::new(
        cfg,
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
        &mut rng,
    )
    .expect("valid config");
    let mut a = AVars::zeros(net.config(), b, t);
    a.init(net.config(), &mut rng);
    let mut ws = Workspace::new(&net, b, t);
    let mut y = vec![0.0f32; net.code().n_units()];
    let post: Vec<f64> = net
        .code()
        .joints()
        .iter()
        .enumerate()
        .map(|(i, j)| j.min + (0.3 + 0.04 * i as f64) * (j.max - j.min))
        .collect();
    net.code()
        .encode(&post, &mut y, &mut Default::default())
        .expect("posture inside the limits");
    for tt in 0..t {
        for bb in 0..b {
            ws.set_target(tt, bb, &y);
        }
    }
    let mut g = vec![0.0f32; net.layout().len];
    let mut ga = vec![0.0f32; a.data.len()];
    let mut adam_w = Adam::new(AdamConfig::default(), net.params().len());
    let mut adam_a = Adam::new(AdamConfig::default(), a.data.len());
    c.throughput(Throughput::Elements(flops(
        net.config(),
        net.code().n_units(),
        b * t,
    )));
    c.bench_function(BenchmarkId::new(axis, value), |bench| {
        bench.iter(|| {
            ws.sample_noise(&mut rng);
            let l = ws.forward(&net, &a);
            ws.backward(&net, None, GradMode::All, &mut g, &mut ga);
            adam_w.begin_step();
            adam_w.update(0, net.params_mut(), &g);
            adam_a.begin_step();
            adam_a.update(0, &mut a.data, &ga);
            l
        })
    });
}

fn scaling(c: &mut Criterion) {
    let mut g = c.benchmark_group("scaling");
    // The largest points take a quarter second an epoch: ten flat samples of a few
    // iterations each, not criterion's linear ramp.
    g.sampling_mode(SamplingMode::Flat);
    g.sample_size(10);
    for d in [40, 160, 640] {
        point(&mut g, "d_low", d, d, 3, 90);
    }
    for b in [3, 30, 300] {
        point(&mut g, "seqs", b, 40, b, 90);
    }
    for t in [90, 900] {
        point(&mut g, "len", t, 40, 3, t);
    }
    g.finish();
}

criterion_group!(benches, scaling);
criterion_main!(benches);
