//! Central finite differences in f64 against the analytic gradient of every parameter group,
//! with the noise held fixed between evaluations, in the cases NRL gets wrong: w > 0, two and
//! three layers, several sequences.

use mtrnn_cells::{AVars, GradMode, LayerConfig, Network, NetworkConfig, Workspace};
use pvrnn_core::rng::{fill_uniform, rng_from_seed};
use pvrnn_core::softmax::EncodeStats;
use pvrnn_core::{JointSpec, SoftmaxCode};

/// A named slice of the parameter vector (or of the a-variables, `is_a`).
struct Group {
    name: String,
    start: usize,
    len: usize,
    is_a: bool,
}

fn groups(net: &Network<f64>, a: &AVars<f64>) -> Vec<Group> {
    let mut g = Vec::new();
    let mut push = |name: String, start, len, is_a| {
        g.push(Group {
            name,
            start,
            len,
            is_a,
        })
    };
    let cfg = net.config();
    let nl = cfg.layers.len();
    for (k, l) in cfg.layers.iter().enumerate() {
        let ll = &net.layout().layers[k];
        let mut col = 0;
        let mut blocks = vec![("W_dd", l.d), ("W_zd", l.z)];
        if k > 0 {
            blocks.push(("W_bu", cfg.layers[k - 1].d));
        }
        if k + 1 < nl {
            blocks.push(("W_td", cfg.layers[k + 1].d));
        }
        for (n, w) in blocks {
            push(format!("layer{k}.{n}"), ll.w_in + col * l.d, w * l.d, false);
            col += w;
        }
        push(format!("layer{k}.b_h"), ll.b_h, l.d, false);
        push(format!("layer{k}.W_head"), ll.w_head, 4 * l.z * l.d, false);
        push(format!("layer{k}.b_head"), ll.b_head, 4 * l.z, false);
        // a_mu and a_sigma interleave per column; check the whole layer block.
        let n = 2 * l.z * a.layout.steps * a.layout.seqs;
        push(format!("layer{k}.a"), a.layout.offsets[k], n, true);
    }
    push(
        "out.W_dx".into(),
        net.layout().w_out,
        net.layout().n_out * cfg.layers[0].d,
        false,
    );
    push(
        "out.b_x".into(),
        net.layout().b_out,
        net.layout().n_out,
        false,
    );
    g
}

/// Checks every parameter of every group (or `per_group` evenly spaced ones); returns the
/// worst relative error.
fn check(
    cfg: NetworkConfig,
    code: SoftmaxCode,
    b: usize,
    t: usize,
    per_group: Option<usize>,
    seed: u64,
) -> f64 {
    let mut rng = rng_from_seed(seed);
    let net0 = Network::<f64>::new(cfg, code, &mut rng).unwrap();
    let mut a = AVars::zeros(net0.config(), b, t);
    a.init(net0.config(), &mut rng);
    let mut ws = Workspace::new(&net0, b, t);
    let code = net0.code().clone();
    let mut y = vec![0.0f64; code.n_units()];
    let mut u = vec![0.0f64; code.n_joints()];
    for tt in 0..t {
        for bb in 0..b {
            fill_uniform(&mut rng, 0.45, &mut u);
            let post: Vec<f64> = code
                .joints()
                .iter()
                .zip(&u)
                .map(|(j, u)| j.min + (0.5 + u) * (j.max - j.min))
                .collect();
            code.encode(&post, &mut y, &mut EncodeStats::default())
                .unwrap();
            ws.set_target(tt, bb, &y);
        }
    }
    ws.sample_noise(&mut rng);
    let mut net = net0.clone();
    ws.forward(&net, &a);
    let mut g = vec![0.0; net.layout().len];
    let mut ga = vec![0.0; a.data.len()];
    ws.backward(&net, None, GradMode::All, &mut g, &mut ga);
    // Fourth-order central stencil: truncation O(h^4), round-off O(eps L / h).
    let h = 1e-4;
    let mut worst = 0.0f64;
    for grp in groups(&net0, &a) {
        let idx: Vec<usize> = match per_group {
            None => (0..grp.len).collect(),
            Some(n) => (0..n.min(grp.len))
                .map(|i| i * grp.len / n.min(grp.len))
                .collect(),
        };
        for i in idx {
            let j = grp.start + i;
            let mut eval = |delta: f64| {
                if grp.is_a {
                    let old = a.data[j];
                    a.data[j] = old + delta;
                    let l = ws.forward(&net, &a);
                    a.data[j] = old;
                    l
                } else {
                    let old = net.params()[j];
                    net.params_mut()[j] = old + delta;
                    let l = ws.forward(&net, &a);
                    net.params_mut()[j] = old;
                    l
                }
            };
            let fd = (8.0 * (eval(h) - eval(-h)) - (eval(2.0 * h) - eval(-2.0 * h))) / (12.0 * h);
            let an = if grp.is_a { ga[j] } else { g[j] };
            let rel = (an - fd).abs() / (an.abs().max(fd.abs()).max(1e-4));
            assert!(
                rel < 1e-6,
                "{}[{i}]: analytic {an:e} vs finite difference {fd:e} (rel {rel:e})",
                grp.name
            );
            worst = worst.max(rel);
        }
    }
    worst
}

fn small_code() -> SoftmaxCode {
    let joints = (0..3)
        .map(|j| JointSpec {
            name: format!("j{j}"),
            min: -1.0 - j as f64 * 0.2,
            max: 1.0,
        })
        .collect();
    SoftmaxCode::new(joints, 0.4, 0.2).unwrap()
}

fn layer(d: usize, z: usize, tau: f64, w: f64) -> LayerConfig {
    LayerConfig { d, z, tau, w }
}

#[test]
fn every_parameter_two_layers_several_sequences_w_positive() {
    let cfg = NetworkConfig {
        layers: vec![layer(6, 2, 2.0, 0.3), layer(4, 1, 5.0, 0.7)],
        ..NetworkConfig::paper(0.0)
    };
    let worst = check(cfg, small_code(), 3, 8, None, 11);
    assert!(worst < 1e-6);
}

#[test]
fn every_parameter_three_layers() {
    let cfg = NetworkConfig {
        layers: vec![
            layer(5, 2, 2.0, 0.2),
            layer(4, 1, 4.0, 0.5),
            layer(3, 2, 9.0, 1.0),
        ],
        ..NetworkConfig::paper(0.0)
    };
    let worst = check(cfg, small_code(), 2, 7, None, 12);
    assert!(worst < 1e-6);
}

#[test]
fn one_layer_one_sequence() {
    let cfg = NetworkConfig {
        layers: vec![layer(5, 3, 1.0, 0.05)],
        ..NetworkConfig::paper(0.0)
    };
    check(cfg, small_code(), 1, 6, None, 13);
}

#[test]
fn paper_configuration_sampled_parameters() {
    // The paper's network and code, 3 sequences; 6 parameters per group, all groups.
    let worst = check(
        NetworkConfig::paper(0.01),
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
        3,
        12,
        Some(6),
        14,
    );
    assert!(worst < 1e-6);
}

#[test]
fn free_running_prior_exact_gradient_two_layers() {
    // NRL's model (a second, free-running prior chain) with the exact gradient of its loss:
    // BPTT through both chains.
    let cfg = NetworkConfig {
        layers: vec![layer(6, 2, 2.0, 0.3), layer(4, 1, 5.0, 0.7)],
        prior: mtrnn_cells::PriorMode::FreeRunning,
        gradient: mtrnn_cells::GradientMode::Exact,
    };
    let worst = check(cfg, small_code(), 3, 8, None, 21);
    assert!(worst < 1e-6);
}

#[test]
fn free_running_prior_exact_gradient_three_layers() {
    let cfg = NetworkConfig {
        layers: vec![
            layer(5, 2, 2.0, 0.2),
            layer(4, 1, 4.0, 0.5),
            layer(3, 2, 9.0, 1.0),
        ],
        prior: mtrnn_cells::PriorMode::FreeRunning,
        gradient: mtrnn_cells::GradientMode::Exact,
    };
    let worst = check(cfg, small_code(), 2, 7, None, 22);
    assert!(worst < 1e-6);
}
