//! CPU time (user, this thread) per training epoch, robust to a loaded machine:
//! `cargo run --release -p mtrnn-cells --example epoch_cpu -- 2000 [paper|nrl]` (the network:
//! the paper's configuration, default, or `NetworkConfig::nrl`, NRL's computation with its two
//! chains, like for like with NRL's own epoch).
use mtrnn_cells::{AVars, GradMode, Network, NetworkConfig, Workspace};
use pvrnn_core::{rng_from_seed, Adam, AdamConfig, SoftmaxCode};

use test_support::thread_cpu_seconds;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    let mut rng = rng_from_seed(1);
    let config = match std::env::args().nth(2).as_deref() {
        Some("nrl") => NetworkConfig::nrl(0.001),
        _ => NetworkConfig::paper(0.001),
    };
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
    for tt in 0..t {
        for bb in 0..b {
            let post: Vec<f64> = net
                .code()
                .joints()
                .iter()
                .map(|j| j.min + (0.3 + 0.004 * (tt + bb) as f64) * (j.max - j.min))
                .collect();
            net.code()
                .encode(&post, &mut y, &mut Default::default())
                .unwrap();
            ws.set_target(tt, bb, &y);
        }
    }
    let mut g = vec![0.0f32; net.layout().len];
    let mut ga = vec![0.0f32; a.data.len()];
    let mut aw = Adam::new(AdamConfig::default(), net.params().len());
    let mut aa = Adam::new(AdamConfig::default(), a.data.len());
    let t0 = thread_cpu_seconds();
    let w0 = std::time::Instant::now();
    let mut l = 0.0;
    for _ in 0..n {
        ws.sample_noise(&mut rng);
        l = ws.forward(&net, &a);
        ws.backward(&net, None, GradMode::All, &mut g, &mut ga);
        aw.begin_step();
        aw.update(0, net.params_mut(), &g);
        aa.begin_step();
        aa.update(0, &mut a.data, &ga);
    }
    let cpu = thread_cpu_seconds() - t0;
    println!(
        "{n} epochs ({:?} prior, {:?} gradient): {:.3} ms cpu/epoch, {:.3} ms wall/epoch, final loss {l:.4}",
        net.config().prior,
        net.config().gradient,
        1e3 * cpu / n as f64,
        1e3 * w0.elapsed().as_secs_f64() / n as f64
    );
}
