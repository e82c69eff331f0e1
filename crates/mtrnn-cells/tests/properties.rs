//! Property tests of the network: the loss is a sum over sequences, so reordering the
//! sequences (with their targets, a-variables and noise) leaves it unchanged.

use mtrnn_cells::{AVars, GradMode, LayerConfig, Network, NetworkConfig, Workspace};
use proptest::prelude::*;
use pvrnn_core::rng::{fill_normal, fill_uniform, rng_from_seed};
use pvrnn_core::softmax::EncodeStats;
use pvrnn_core::SoftmaxCode;

/// Network, a-variables, targets (one per column) and noise (one block per layer).
type Case = (Network<f64>, AVars<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>);

fn setup(seed: u64, b: usize, t: usize) -> Case {
    let mut rng = rng_from_seed(seed);
    let cfg = NetworkConfig {
        layers: vec![
            LayerConfig {
                d: 7,
                z: 2,
                tau: 2.0,
                w: 0.05,
            },
            LayerConfig {
                d: 4,
                z: 1,
                tau: 6.0,
                w: 0.02,
            },
        ],
        ..NetworkConfig::paper(0.0)
    };
    let net = Network::<f64>::new(
        cfg,
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
        &mut rng,
    )
    .unwrap();
    let mut a = AVars::zeros(net.config(), b, t);
    a.init(net.config(), &mut rng);
    let mut post = vec![0.0; 12];
    let mut y = vec![0.0; 286];
    let targets = (0..b * t)
        .map(|_| {
            fill_uniform(&mut rng, 0.3, &mut post);
            let p: Vec<f64> = net
                .code()
                .joints()
                .iter()
                .zip(&post)
                .map(|(j, u)| j.min + (0.5 + u) * (j.max - j.min))
                .collect();
            net.code()
                .encode(&p, &mut y, &mut EncodeStats::default())
                .unwrap();
            y.clone()
        })
        .collect();
    let eps = net
        .config()
        .layers
        .iter()
        .map(|l| {
            let mut e = vec![0.0; l.z * b * t];
            fill_normal(&mut rng, &mut e);
            e
        })
        .collect();
    (net, a, targets, eps)
}

/// Loss and gradients with sequences in the order `perm` (perm[new] = old).
fn run(
    net: &Network<f64>,
    a: &AVars<f64>,
    targets: &[Vec<f64>],
    eps: &[Vec<f64>],
    b: usize,
    t: usize,
    perm: &[usize],
) -> (f64, Vec<f64>) {
    let mut ws = Workspace::new(net, b, t);
    let mut ap = a.clone();
    for tt in 0..t {
        for (nb, &ob) in perm.iter().enumerate() {
            ws.set_target(tt, nb, &targets[tt * b + ob]);
            for (k, l) in net.config().layers.iter().enumerate() {
                let z = l.z;
                let (src, dst) = ((tt * b + ob) * z, (tt * b + nb) * z);
                ws.eps_mut(k)[dst..dst + z].copy_from_slice(&eps[k][src..src + z]);
                let off = a.layout.offsets[k];
                let (src, dst) = (off + 2 * src, off + 2 * dst);
                ap.data[dst..dst + 2 * z].copy_from_slice(&a.data[src..src + 2 * z]);
            }
        }
    }
    let loss = ws.forward(net, &ap);
    let mut g = vec![0.0; net.layout().len];
    let mut ga = vec![0.0; ap.data.len()];
    ws.backward(net, None, GradMode::All, &mut g, &mut ga);
    (loss, g)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn loss_is_invariant_under_sequence_order(seed in 0u64..1000, rot in 1usize..3) {
        let (b, t) = (3, 5);
        let (net, a, targets, eps) = setup(seed, b, t);
        let id: Vec<usize> = (0..b).collect();
        let perm: Vec<usize> = (0..b).map(|i| (i + rot) % b).collect();
        let (l0, g0) = run(&net, &a, &targets, &eps, b, t, &id);
        let (l1, g1) = run(&net, &a, &targets, &eps, b, t, &perm);
        prop_assert!((l0 - l1).abs() <= 1e-12 * l0.abs(), "{} vs {}", l0, l1);
        for (x, y) in g0.iter().zip(&g1) {
            prop_assert!((x - y).abs() <= 1e-10 * (1.0 + x.abs()));
        }
    }
}
