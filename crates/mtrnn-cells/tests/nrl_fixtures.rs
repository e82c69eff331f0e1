//! The `free-running` prior with the `nrl` gradient against numbers dumped from NRL itself
//! (oist-cnru/NRL 42395a2, network `pvrnn`, compiled in float64): the forward pass of both
//! chains, the loss terms, NRL's hand-written gradient, one Adam step and ten training epochs.
//! Fixtures: `tests/fixtures/nrl/{small_f64,paper_f64}` (their README is
//! `tests/fixtures/nrl/README.md`).

use mtrnn_cells::{
    AVars, GradMode, GradientMode, LayerConfig, Network, NetworkConfig, PriorMode, Workspace,
};
use pvrnn_core::{Adam, AdamConfig, JointSpec, SoftmaxCode};
use std::path::{Path, PathBuf};

/// A float64, C-order `.npy` array: shape and values.
struct Npy {
    shape: Vec<usize>,
    data: Vec<f64>,
}

fn npy(path: &Path) -> Npy {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&b[..6], b"\x93NUMPY", "{}: not .npy", path.display());
    let (hl, start) = match b[6] {
        1 => (u16::from_le_bytes([b[8], b[9]]) as usize, 10),
        _ => (
            u32::from_le_bytes(b[8..12].try_into().unwrap()) as usize,
            12,
        ),
    };
    let header = std::str::from_utf8(&b[start..start + hl]).unwrap();
    assert!(header.contains("'<f8'"), "{}: {header}", path.display());
    assert!(header.contains("'fortran_order': False"), "{header}");
    let s = header.split("'shape': (").nth(1).unwrap();
    let s = &s[..s.find(')').unwrap()];
    let shape: Vec<usize> = s
        .split(',')
        .filter(|x| !x.trim().is_empty())
        .map(|x| x.trim().parse().unwrap())
        .collect();
    let data: Vec<f64> = b[start + hl..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(data.len(), shape.iter().product::<usize>());
    Npy { shape, data }
}

/// One fixture folder and the NRL configuration it was made with.
struct Fixture {
    dir: PathBuf,
    d: Vec<usize>,
    z: Vec<usize>,
    tau: Vec<f64>,
    /// Meta-priors as NRL parsed them (`stof`: float32-rounded).
    w: Vec<f64>,
    prims: usize,
    steps: usize,
}

/// A number NRL read with `stof`.
fn f32r(x: f64) -> f64 {
    x as f32 as f64
}

fn fixture(name: &str) -> Fixture {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/nrl")
        .join(name);
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("config.json")).unwrap()).unwrap();
    let list = |k: &str| -> Vec<f64> {
        cfg[k]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let y = npy(&dir.join("targets/Y.npy"));
    Fixture {
        d: list("d").iter().map(|&v| v as usize).collect(),
        z: list("z").iter().map(|&v| v as usize).collect(),
        tau: list("tau"),
        w: list("w").into_iter().map(f32r).collect(),
        prims: y.shape[0],
        steps: y.shape[2],
        dir,
    }
}

impl Fixture {
    fn npy(&self, rel: &str) -> Npy {
        npy(&self.dir.join(rel))
    }

    /// The network of the fixture with NRL's variant and the parameters of `set` (`init`,
    /// `adam1`, ...).
    fn network(&self, set: &str, gradient: GradientMode) -> Network<f64> {
        let (lo, hi) = (self.npy("code/jmin_deg.npy"), self.npy("code/jmax_deg.npy"));
        let rad = std::f64::consts::PI / 180.0;
        let joints = lo
            .data
            .iter()
            .zip(&hi.data)
            .enumerate()
            .map(|(j, (&a, &b))| JointSpec {
                name: format!("j{j}"),
                min: a * rad,
                max: b * rad,
            })
            .collect();
        let code = SoftmaxCode::new(joints, 10.0 * rad, 0.2).unwrap();
        let offsets: Vec<usize> = self
            .npy("code/offsets.npy")
            .data
            .iter()
            .map(|&v| v as usize)
            .collect();
        assert_eq!(code.offsets(), offsets.as_slice(), "softmax layout");
        let layers = (0..self.d.len())
            .map(|k| LayerConfig {
                d: self.d[k],
                z: self.z[k],
                tau: self.tau[k],
                w: self.w[k],
            })
            .collect();
        let cfg = NetworkConfig {
            layers,
            prior: PriorMode::FreeRunning,
            gradient,
        };
        let mut net = Network::zeros(cfg, code).unwrap();
        let params = self.params(&net, set);
        net.params_mut().copy_from_slice(&params);
        net
    }

    /// NRL's tensors of `set` in the project's flat parameter layout.
    fn params(&self, net: &Network<f64>, set: &str) -> Vec<f64> {
        let mut p = vec![f64::NAN; net.layout().len];
        let nl = self.d.len();
        for k in 0..nl {
            let ll = &net.layout().layers[k];
            let (d, z) = (self.d[k], self.z[k]);
            // W_in = [W_dd | W_zd | W_bu | W_td], column-major d x in.
            let mut col = 0;
            let mut blocks = vec!["Wdh", "Wzh"];
            if k > 0 {
                blocks.push("Wdh_bottom");
            }
            if k + 1 < nl {
                blocks.push("Wdh_top");
            }
            for name in blocks {
                let m = self.npy(&format!("{set}/L{k}.{name}.npy"));
                let (rows, cols) = (m.shape[0], m.shape[1]);
                assert_eq!(rows, d);
                for i in 0..rows {
                    for j in 0..cols {
                        p[ll.w_in + (col + j) * d + i] = m.data[i * cols + j];
                    }
                }
                col += cols;
            }
            p[ll.b_h..ll.b_h + d].copy_from_slice(&self.npy(&format!("{set}/L{k}.Bh.npy")).data);
            // W_head = [W_mu^p; W_sigma^p; W_mu^q; W_sigma^q], column-major 4z x d.
            for (head, (wn, bn)) in [
                ("Wdup", "Bup"),
                ("Wdlp", "Blp"),
                ("Wduq", "Buq"),
                ("Wdlq", "Blq"),
            ]
            .iter()
            .enumerate()
            {
                let m = self.npy(&format!("{set}/L{k}.{wn}.npy"));
                for i in 0..z {
                    for j in 0..d {
                        p[ll.w_head + j * 4 * z + head * z + i] = m.data[i * d + j];
                    }
                }
                let b = self.npy(&format!("{set}/L{k}.{bn}.npy"));
                p[ll.b_head + head * z..ll.b_head + (head + 1) * z].copy_from_slice(&b.data);
            }
        }
        let (wo, bo) = (
            self.npy(&format!("{set}/out.Wdo.npy")),
            self.npy(&format!("{set}/out.Bo.npy")),
        );
        let (n, d0) = (wo.shape[0], wo.shape[1]);
        for i in 0..n {
            for j in 0..d0 {
                p[net.layout().w_out + j * n + i] = wo.data[i * d0 + j];
            }
        }
        p[net.layout().b_out..net.layout().b_out + n].copy_from_slice(&bo.data);
        assert!(p.iter().all(|v| v.is_finite()), "every parameter mapped");
        p
    }

    /// NRL's a-variables of `set` (`au`, `al` `[P, T, z]`) in the project's layout.
    fn avars(&self, net: &Network<f64>, set: &str) -> AVars<f64> {
        let mut a = AVars::zeros(net.config(), self.prims, self.steps);
        self.avars_into(&mut a.data, net, set);
        a
    }

    fn avars_into(&self, out: &mut [f64], net: &Network<f64>, set: &str) {
        let b_n = self.prims;
        for (k, l) in net.config().layers.iter().enumerate() {
            let z = l.z;
            let off = AVars::<f64>::zeros(net.config(), b_n, self.steps)
                .layout
                .offsets[k];
            for (row, name) in ["au", "al"].iter().enumerate() {
                let m = self.npy(&format!("{set}/L{k}.{name}.npy"));
                for b in 0..b_n {
                    for t in 0..self.steps {
                        for r in 0..z {
                            let col = t * b_n + b;
                            out[off + col * 2 * z + row * z + r] =
                                m.data[(b * self.steps + t) * z + r];
                        }
                    }
                }
            }
        }
    }

    /// A workspace with NRL's targets and the noise of `epoch`.
    fn workspace(&self, net: &Network<f64>, epoch: usize) -> Workspace<f64> {
        let mut ws = Workspace::new(net, self.prims, self.steps);
        let y = self.npy("targets/Y.npy");
        let n = y.shape[3];
        for b in 0..self.prims {
            for t in 0..self.steps {
                let o = (b * self.steps + t) * n;
                ws.set_target(t, b, &y.data[o..o + n]);
            }
        }
        self.set_noise(&mut ws, epoch);
        ws
    }

    /// Noise `[P, T, 2 sum z]`, last axis `[L0 prior, L0 posterior, L1 prior, ...]`.
    fn set_noise(&self, ws: &mut Workspace<f64>, epoch: usize) {
        let e = self.npy(&format!("noise/epoch{epoch}.npy"));
        let width = e.shape[2];
        let b_n = self.prims;
        let mut off = 0;
        for (k, &z) in self.z.iter().enumerate() {
            for t in 0..self.steps {
                for b in 0..b_n {
                    let src = &e.data[(b * self.steps + t) * width..];
                    let col = t * b_n + b;
                    ws.prior_eps_mut(k).unwrap()[col * z..(col + 1) * z]
                        .copy_from_slice(&src[off..off + z]);
                    ws.eps_mut(k)[col * z..(col + 1) * z]
                        .copy_from_slice(&src[off + z..off + 2 * z]);
                }
            }
            off += 2 * z;
        }
    }
}

/// `max |a - b| / max |b|`.
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn forward_matches(name: &str) {
    let fx = fixture(name);
    let net = fx.network("init", GradientMode::Nrl);
    let a = fx.avars(&net, "init");
    let mut ws = fx.workspace(&net, 1);
    let loss = ws.forward(&net, &a);
    let b_n = fx.prims;
    for (k, &z) in fx.z.iter().enumerate() {
        let d = fx.d[k];
        for (name, row, width) in [
            ("mu_p", 0, z),
            ("logsigma_p", 1, z),
            ("mu_q", 2, z),
            ("logsigma_q", 3, z),
        ] {
            let want = fx.npy(&format!("fwd/L{k}.{name}.npy"));
            let mut got = vec![0.0; want.data.len()];
            for b in 0..b_n {
                for t in 0..fx.steps {
                    let h = ws.head(k, t);
                    let src = &h[b * 4 * z + row * width..b * 4 * z + (row + 1) * width];
                    got[(b * fx.steps + t) * z..(b * fx.steps + t + 1) * z].copy_from_slice(src);
                }
            }
            let e = rel_err(&got, &want.data);
            assert!(e < 1e-12, "{name} of layer {k}: relative error {e:e}");
        }
        for (name, prior) in [("d_q", false), ("d_p", true)] {
            let want = fx.npy(&format!("fwd/L{k}.{name}.npy"));
            let mut got = vec![0.0; want.data.len()];
            for b in 0..b_n {
                for t in 0..fx.steps {
                    let s = if prior {
                        ws.prior_d(k, t + 1).unwrap()
                    } else {
                        ws.d(k, t + 1)
                    };
                    got[(b * fx.steps + t) * d..(b * fx.steps + t + 1) * d]
                        .copy_from_slice(&s[b * d..(b + 1) * d]);
                }
            }
            let e = rel_err(&got, &want.data);
            assert!(e < 1e-12, "{name} of layer {k}: relative error {e:e}");
        }
    }
    let want_x = fx.npy("fwd/X.npy");
    let n = want_x.shape[2];
    let mut got = vec![0.0; want_x.data.len()];
    for b in 0..b_n {
        for t in 0..fx.steps {
            let o = (b * fx.steps + t) * n;
            ws.output_into(t, b, &mut got[o..o + n]);
        }
    }
    let e = rel_err(&got, &want_x.data);
    assert!(e < 1e-12, "X: relative error {e:e}");
    let losses = fx.npy("train_losses.npy");
    let (rec, reg, total) = (losses.data[0], losses.data[1], losses.data[2]);
    let terms = ws.terms(&net);
    let w_kl: f64 = terms
        .kl
        .iter()
        .zip(&fx.w)
        .map(|(kl, w)| kl * w)
        .sum::<f64>();
    let rec_sum = terms.recon * net.code().n_joints() as f64;
    assert!(
        (rec_sum - rec).abs() / rec < 1e-12,
        "rec {rec_sum} vs {rec}"
    );
    assert!((w_kl - reg).abs() / reg < 1e-12, "reg {w_kl} vs {reg}");
    assert!(
        (loss - total).abs() / total < 1e-12,
        "loss {loss} vs {total}"
    );
}

#[test]
fn forward_of_both_chains_and_loss_match_nrl_small() {
    forward_matches("small_f64");
}

#[test]
fn forward_of_both_chains_and_loss_match_nrl_paper() {
    forward_matches("paper_f64");
}

/// The gradient of the epoch-1 pass in `gradient` mode, in NRL's tensors' layout.
fn gradient(fx: &Fixture, gradient: GradientMode) -> (Network<f64>, Vec<f64>, Vec<f64>) {
    let net = fx.network("init", gradient);
    let a = fx.avars(&net, "init");
    let mut ws = fx.workspace(&net, 1);
    ws.forward(&net, &a);
    let mut g = vec![0.0; net.layout().len];
    let mut ga = vec![0.0; a.data.len()];
    ws.backward(&net, None, GradMode::All, &mut g, &mut ga);
    (net, g, ga)
}

/// Worst relative error over NRL's gradient tensors (each against its own max-abs), with
/// the name of the worst.
fn grad_error(fx: &Fixture, mode: GradientMode) -> (f64, String) {
    let (net, g, ga) = gradient(fx, mode);
    let want = fx.params(&net, "grad");
    let mut want_a = vec![0.0; ga.len()];
    fx.avars_into(&mut want_a, &net, "grad");
    let mut worst = (0.0, String::new());
    let mut check = |name: String, got: &[f64], want: &[f64]| {
        let e = rel_err(got, want);
        if e > worst.0 {
            worst = (e, name);
        }
    };
    for (k, ll) in net.layout().layers.iter().enumerate() {
        let d = net.config().layers[k].d;
        let z4 = 4 * net.config().layers[k].z;
        let r = ll.w_in..ll.w_in + d * ll.in_dim;
        check(format!("L{k}.W_in"), &g[r.clone()], &want[r]);
        check(
            format!("L{k}.b_h"),
            &g[ll.b_h..ll.b_h + d],
            &want[ll.b_h..ll.b_h + d],
        );
        // Prior and posterior heads separately (each with its own scale).
        for (h, name) in ["W_mu_p", "W_sigma_p", "W_mu_q", "W_sigma_q"]
            .iter()
            .enumerate()
        {
            let z = z4 / 4;
            let pick = |v: &[f64]| -> Vec<f64> {
                (0..d)
                    .flat_map(|c| (0..z).map(move |i| (c, i)))
                    .map(|(c, i)| v[ll.w_head + c * z4 + h * z + i])
                    .collect()
            };
            check(format!("L{k}.{name}"), &pick(&g), &pick(&want));
            let br = ll.b_head + h * z..ll.b_head + (h + 1) * z;
            check(format!("L{k}.b_head[{h}]"), &g[br.clone()], &want[br]);
        }
    }
    let r = net.layout().w_out..net.layout().len;
    check("out".into(), &g[r.clone()], &want[r]);
    check("a".into(), &ga, &want_a);
    worst
}

#[test]
fn nrl_gradient_matches_nrl_small() {
    let (e, name) = grad_error(&fixture("small_f64"), GradientMode::Nrl);
    eprintln!("small_f64: worst {name} {e:e}");
    assert!(e < 1e-9, "worst: {name}, relative error {e:e}");
}

#[test]
fn nrl_gradient_matches_nrl_paper() {
    let (e, name) = grad_error(&fixture("paper_f64"), GradientMode::Nrl);
    eprintln!("paper_f64: worst {name} {e:e}");
    assert!(e < 1e-9, "worst: {name}, relative error {e:e}");
}

#[test]
fn exact_gradient_differs_from_nrl() {
    // The exact gradient of the same loss must not match: the fixture discriminates.
    let (e, name) = grad_error(&fixture("small_f64"), GradientMode::Exact);
    eprintln!("small_f64, exact: worst {name} {e:e}");
    assert!(e > 1e-3, "exact gradient matched NRL's ({name}: {e:e})");
}

/// NRL's Adam: alpha, beta1, beta2 as `stof` read them, eps 1e-20.
fn nrl_adam() -> AdamConfig {
    AdamConfig {
        alpha: f32r(0.001),
        beta1: f32r(0.9),
        beta2: f32r(0.999),
        eps: 1e-20,
    }
}

#[test]
fn ten_epochs_of_nrl_training_match_nrl() {
    for name in ["small_f64", "paper_f64"] {
        let fx = fixture(name);
        let mut net = fx.network("init", GradientMode::Nrl);
        let mut a = fx.avars(&net, "init");
        let mut ws = fx.workspace(&net, 1);
        let mut g = vec![0.0; net.layout().len];
        let mut ga = vec![0.0; a.data.len()];
        let mut adam_w = Adam::new(nrl_adam(), g.len());
        let mut adam_a = Adam::new(nrl_adam(), ga.len());
        let losses = fx.npy("train_losses.npy");
        for epoch in 1..=10 {
            fx.set_noise(&mut ws, epoch);
            let loss = ws.forward(&net, &a);
            let want = losses.data[(epoch - 1) * 3 + 2];
            assert!(
                (loss - want).abs() / want < 1e-10,
                "{name} epoch {epoch}: loss {loss} vs NRL {want}"
            );
            ws.backward(&net, None, GradMode::All, &mut g, &mut ga);
            adam_w.begin_step();
            adam_w.update(0, net.params_mut(), &g);
            adam_a.begin_step();
            adam_a.update(0, &mut a.data, &ga);
            if epoch == 1 || epoch == 10 {
                let set = if epoch == 1 { "adam1" } else { "adam10" };
                let want_p = fx.params(&net, set);
                let mut want_a = vec![0.0; a.data.len()];
                fx.avars_into(&mut want_a, &net, set);
                let (ep, ea) = (rel_err(net.params(), &want_p), rel_err(&a.data, &want_a));
                eprintln!("{name} {set}: params {ep:e}, a {ea:e}");
                assert!(
                    ep < 1e-9 && ea < 1e-9,
                    "{name} {set}: params {ep:e}, a {ea:e}"
                );
            }
        }
    }
}

/// Copies NRL's `[T, z]` rows of an a-variable tensor (one window) into a one-sequence
/// a-variable block of layer `k`, row `row` (0 = a_mu, 1 = a_sigma).
fn window_a_into(a: &mut AVars<f64>, k: usize, row: usize, src: &[f64]) {
    let z = a.layout.offsets.get(k + 1).unwrap_or(&a.layout.len) - a.layout.offsets[k];
    let z = z / (2 * a.layout.steps);
    let off = a.layout.offsets[k];
    for t in 0..a.layout.steps {
        a.data[off + t * 2 * z + row * z..off + t * 2 * z + (row + 1) * z]
            .copy_from_slice(&src[t * z..(t + 1) * z]);
    }
}

#[test]
fn error_regression_window_matches_nrl() {
    // NRL's on-line error regression (paper_f64, after 10 training epochs): 28 iterations of
    // the window's forward, backward and Adam on its a-variables, regression w = 1e-5.
    let fx = fixture("paper_f64");
    let mut net = fx.network("adam10", GradientMode::Nrl);
    net.set_w(1e-5).unwrap();
    let steps = 20;
    let mut ws = Workspace::new(&net, 1, steps);
    let y = fx.npy("er/Y.npy");
    let n = y.shape[1];
    for t in 0..steps {
        ws.set_target(t, 0, &y.data[t * n..(t + 1) * n]);
    }
    for k in 0..fx.d.len() {
        ws.set_initial_state(k, &fx.npy(&format!("er/iter1/L{k}.h0.npy")).data);
    }
    let mut a = AVars::<f64>::zeros(net.config(), 1, steps);
    let mut ga = vec![0.0; a.data.len()];
    let losses = fx.npy("er/iter_loss.npy");
    let eps = fx.npy("er/iter_eps.npy");
    let width = eps.shape[2];
    let layers: Vec<[Npy; 4]> = (0..fx.d.len())
        .map(|k| {
            [
                "iter_a_mu",
                "iter_a_sigma",
                "iter_grad_a_mu",
                "iter_grad_a_sigma",
            ]
            .map(|n| fx.npy(&format!("er/L{k}.{n}.npy")))
        })
        .collect();
    let mut adam = Adam::new(
        AdamConfig {
            alpha: 0.1,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-20,
        },
        a.data.len(),
    );
    let (mut worst_loss, mut worst_grad, mut worst_a) = (0.0f64, 0.0f64, 0.0f64);
    for it in 0..losses.shape[0] {
        // The a-variables NRL used in this iteration, against the ones Adam gave here.
        let mut want_a = AVars::<f64>::zeros(net.config(), 1, steps);
        for (k, l) in layers.iter().enumerate() {
            let z = fx.z[k];
            for (row, m) in l[..2].iter().enumerate() {
                let src = &m.data[it * steps * z..(it + 1) * steps * z];
                window_a_into(&mut want_a, k, row, src);
            }
        }
        worst_a = worst_a.max(rel_err(&a.data, &want_a.data));
        let mut off = 0;
        for (k, &z) in fx.z.iter().enumerate() {
            for t in 0..steps {
                let src = &eps.data[(it * steps + t) * width..];
                ws.prior_eps_mut(k).unwrap()[t * z..(t + 1) * z]
                    .copy_from_slice(&src[off..off + z]);
                ws.eps_mut(k)[t * z..(t + 1) * z].copy_from_slice(&src[off + z..off + 2 * z]);
            }
            off += 2 * z;
        }
        let loss = ws.forward(&net, &want_a);
        let want = losses.data[it * 3];
        worst_loss = worst_loss.max((loss - want).abs() / want);
        ws.backward(&net, None, GradMode::AOnly, &mut [], &mut ga);
        let mut want_g = AVars::<f64>::zeros(net.config(), 1, steps);
        for (k, l) in layers.iter().enumerate() {
            let z = fx.z[k];
            for (row, m) in l[2..].iter().enumerate() {
                let src = &m.data[it * steps * z..(it + 1) * steps * z];
                window_a_into(&mut want_g, k, row, src);
            }
        }
        worst_grad = worst_grad.max(rel_err(&ga, &want_g.data));
        a.data.copy_from_slice(&want_a.data);
        adam.begin_step();
        adam.update(0, &mut a.data, &ga);
    }
    eprintln!(
        "ER window: loss {worst_loss:e}, a-gradient {worst_grad:e}, a after Adam {worst_a:e}"
    );
    assert!(worst_loss < 1e-10, "loss: {worst_loss:e}");
    assert!(worst_grad < 1e-9, "a-gradient: {worst_grad:e}");
    assert!(worst_a < 1e-9, "a after Adam: {worst_a:e}");
}
