//! `train_epoch`: one full-batch forward + backward + Adam step on the paper's configuration,
//! with the paper's equations (`train_epoch`) and with NRL's computation, the study's default
//! (`train_epoch_nrl`: two chains).
use criterion::{criterion_group, criterion_main, Criterion};
use mtrnn_cells::{AVars, GradMode, Network, NetworkConfig, Workspace};
use pvrnn_core::{rng_from_seed, Adam, AdamConfig, SoftmaxCode};

fn train_epoch(c: &mut Criterion) {
    epoch(c, "train_epoch", NetworkConfig::paper(0.001));
    epoch(c, "train_epoch_nrl", NetworkConfig::nrl(0.001));
}

fn epoch(c: &mut Criterion, name: &str, config: NetworkConfig) {
    let mut rng = rng_from_seed(1);
    let mut net = Network::<f32>::new(
        config,
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
        &mut rng,
    )
    .unwrap();
    let (b, t) = (3, 90);
    let mut a = AVars::zeros(net.config(), b, t);
    a.init(net.config(), &mut rng);
    let mut ws = Workspace::new(&net, b, t);
    let mut y = vec![0.0f32; net.code().n_units()];
    let post: Vec<f64> = net
        .code()
        .joints()
        .iter()
        .map(|j| 0.5 * (j.min + j.max))
        .collect();
    net.code()
        .encode(&post, &mut y, &mut Default::default())
        .unwrap();
    for tt in 0..t {
        for bb in 0..b {
            ws.set_target(tt, bb, &y);
        }
    }
    let mut g = vec![0.0f32; net.layout().len];
    let mut ga = vec![0.0f32; a.data.len()];
    let mut adam_w = Adam::new(AdamConfig::default(), net.params().len());
    let mut adam_a = Adam::new(AdamConfig::default(), a.data.len());
    c.bench_function(name, |bench| {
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

criterion_group!(benches, train_epoch);
criterion_main!(benches);
