//! Step-by-step generation of one sequence (spec section 3, "Generation with an intention"):
//! the posterior with given a-variables for the first steps, then the prior.

use crate::chain::forward::{self, ZFrom};
use crate::chain::products::Single;
use crate::chain::{self, Layer};
use crate::network::{AVars, Network};
use pvrnn_core::kernels::matmul_nn;
use pvrnn_core::loss::softmax_groups;
use pvrnn_core::rng::{fill_normal, SeededRng};
use pvrnn_core::Real;

/// The recurrent state of one sequence: `h` and `d = tanh(h)` of every layer.
#[derive(Clone, Debug, PartialEq)]
pub struct GenState<T> {
    /// Internal states `h^k`, bottom first.
    pub h: Vec<Vec<T>>,
    /// Outputs `d^k = tanh(h^k)`.
    pub d: Vec<Vec<T>>,
}

impl<T: Real> GenState<T> {
    /// The zero initial state `h_0 = d_0 = 0`.
    pub fn zeros(net: &Network<T>) -> Self {
        let h: Vec<Vec<T>> = net
            .config()
            .layers
            .iter()
            .map(|l| vec![T::zero(); l.d])
            .collect();
        Self { d: h.clone(), h }
    }

    /// Sets `h` and recomputes `d = tanh(h)`.
    pub fn set_h(&mut self, k: usize, h: &[T]) {
        self.h[k].copy_from_slice(h);
        for (d, &v) in self.d[k].iter_mut().zip(h) {
            *d = v.tanh();
        }
    }
}

/// Where z comes from at one step.
#[derive(Clone, Copy, Debug)]
pub enum Source<'a, T> {
    /// The prior `p(z_t | d_{t-1})`.
    Prior,
    /// The posterior with adaptive variables `a` of sequence `seq` at step `step`.
    Posterior {
        /// The adaptive variables.
        a: &'a AVars<T>,
        /// Sequence index into `a`.
        seq: usize,
        /// Step index into `a`.
        step: usize,
    },
}

/// Preallocated scratch for generation; one step allocates nothing. The step runs the crate's
/// one layer loop (`crate::chain`) for one step of one sequence, as training and error
/// regression run it for their windows.
#[derive(Clone, Debug)]
pub struct Generator<T> {
    /// One step of one sequence: block 0 the state before the step, block 1 after it.
    layers: Vec<Layer<T>>,
    /// The KL sums the loop returns (unused).
    kl: Vec<f64>,
    logits: Vec<T>,
    x: Vec<T>,
    theta: Vec<f64>,
    posterior: bool,
    /// [`Generator::prior_at`]: the states rounded to `T`, the products, the values.
    prior_d: Vec<T>,
    prior_pre: Vec<T>,
    prior_mu: Vec<Vec<f64>>,
    prior_sigma: Vec<Vec<f64>>,
}

impl<T: Real> Generator<T> {
    /// Scratch for `net`.
    pub fn new(net: &Network<T>) -> Self {
        let cfg = net.config();
        let per_layer_f64 = |f: &dyn Fn(usize) -> usize| -> Vec<Vec<f64>> {
            cfg.layers.iter().map(|l| vec![0.0; f(l.z)]).collect()
        };
        Self {
            layers: chain::chain::<T, Single>(net, 1, 1, false),
            kl: vec![0.0; cfg.layers.len()],
            logits: vec![T::zero(); net.layout().n_out],
            x: vec![T::zero(); net.layout().n_out],
            theta: vec![0.0; net.code().n_joints()],
            posterior: false,
            prior_d: Vec::new(),
            prior_pre: Vec::new(),
            prior_mu: per_layer_f64(&|z| z),
            prior_sigma: per_layer_f64(&|z| z),
        }
    }

    /// One step: samples z from `source` with fresh noise from `rng`, updates `state`, and
    /// returns the decoded posture `theta_net` (rad).
    pub fn step(
        &mut self,
        net: &Network<T>,
        state: &mut GenState<T>,
        source: Source<'_, T>,
        rng: &mut SeededRng,
    ) -> &[f64] {
        for l in &mut self.layers {
            fill_normal(rng, &mut l.eps);
        }
        self.step_with_noise(net, state, source);
        &self.theta
    }

    /// One step with the noise already in [`Generator::eps_mut`] (for reproducing a pass):
    /// Eqs. 3-6 (z from `source`), Eq. 2 and the output of Eq. 10 decoded to a posture.
    pub fn step_with_noise(
        &mut self,
        net: &Network<T>,
        state: &mut GenState<T>,
        source: Source<'_, T>,
    ) {
        step_on_path(self, net, state, source)
    }

    /// The body of [`Generator::step_with_noise`].
    #[inline(always)]
    fn step_impl(&mut self, net: &Network<T>, state: &mut GenState<T>, source: Source<'_, T>) {
        let cfg = net.config();
        let p = net.params();
        self.posterior = matches!(source, Source::Posterior { .. });
        for ((l, h), d) in self.layers.iter_mut().zip(&state.h).zip(&state.d) {
            l.h[..l.d].copy_from_slice(h);
            l.d_out[..l.d].copy_from_slice(d);
        }
        let z_from = match source {
            Source::Prior => ZFrom::Prior,
            Source::Posterior { a, seq, step } => ZFrom::Posterior {
                a,
                at: (step, seq),
                prior_chain: None,
            },
        };
        forward::run(&mut self.layers, net, &Single, z_from, 1, 1, &mut self.kl);
        for ((l, h), d) in self.layers.iter().zip(&mut state.h).zip(&mut state.d) {
            h.copy_from_slice(&l.h[l.d..2 * l.d]);
            d.copy_from_slice(&l.d_out[l.d..2 * l.d]);
        }
        let d0 = cfg.layers[0].d;
        let n_out = net.layout().n_out;
        matmul_nn(
            &mut self.logits,
            &p[net.layout().w_out..],
            &state.d[0],
            n_out,
            d0,
            1,
            false,
        );
        for (l, &b) in self
            .logits
            .iter_mut()
            .zip(&p[net.layout().b_out..net.layout().b_out + n_out])
        {
            *l += b;
        }
        softmax_groups(net.code().offsets(), &self.logits, &mut self.x);
        net.code().decode(&self.x, &mut self.theta);
    }

    /// Layer `k`'s latent variables of the last step: the mean and standard deviation of the
    /// distribution z was drawn from (the posterior's or the prior's, by the step's source),
    /// and z itself.
    pub fn latent(&self, k: usize) -> Latent<'_, T> {
        let l = &self.layers[k];
        let (d, z) = (l.d, l.z);
        let mu = if self.posterior {
            &l.head[2 * z..3 * z]
        } else {
            &l.head[..z]
        };
        Latent {
            mu,
            sigma: &l.sigma_cache[..z],
            z: &l.x_in[d..d + z],
        }
    }

    /// Eq. 4 at the states `d` (`d^k_{t-1}` of every layer, e.g. a regression window's end):
    /// each layer's prior mean `tanh(W_mu^p d + b_mu^p)` and standard deviation
    /// `exp(W_sigma^p d + b_sigma^p)`, for reporting (the recordings' `/latent`). The states
    /// are rounded to `T` and the products summed in `T` column by column with separate
    /// multiplies and adds, the activations taken in `f64`: the values do not depend on the
    /// host's vector units. Only the first `d.len()` layers are computed.
    pub fn prior_at(&mut self, net: &Network<T>, d: &[Vec<f64>]) -> PriorValues<'_> {
        let cfg = net.config();
        let p = net.params();
        let nl = cfg.layers.len().min(d.len());
        for (k, dk_state) in d.iter().enumerate().take(nl) {
            let (dk, z) = (cfg.layers[k].d, cfg.layers[k].z);
            let ll = &net.layout().layers[k];
            self.prior_d.clear();
            self.prior_d
                .extend(dk_state.iter().take(dk).map(|&v| T::of(v)));
            self.prior_pre.clear();
            self.prior_pre.resize(2 * z, T::zero());
            // W_head is 4z x d, column-major: rows 0..z are W_mu^p, z..2z are W_sigma^p.
            for (c, &dc) in self.prior_d.iter().enumerate() {
                let col = &p[ll.w_head + c * 4 * z..ll.w_head + c * 4 * z + 2 * z];
                for (h, &w) in self.prior_pre.iter_mut().zip(col) {
                    *h += w * dc;
                }
            }
            let b = &p[ll.b_head..ll.b_head + 2 * z];
            let (mu, sigma) = (&mut self.prior_mu[k], &mut self.prior_sigma[k]);
            for r in 0..z {
                mu[r] = (self.prior_pre[r] + b[r]).to_f64_exact().tanh();
                sigma[r] = (self.prior_pre[z + r] + b[z + r]).to_f64_exact().exp();
            }
        }
        PriorValues {
            mu: &self.prior_mu[..nl],
            sigma: &self.prior_sigma[..nl],
        }
    }

    /// The noise of the next [`Generator::step_with_noise`], per layer.
    pub fn eps_mut(&mut self, k: usize) -> &mut [T] {
        &mut self.layers[k].eps
    }

    /// The softmax output `x` of the last step.
    pub fn output(&self) -> &[T] {
        &self.x
    }

    /// The decoded posture of the last step.
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }
}

hri_common::dispatched! {
    /// [`Generator::step_with_noise`] on the active kernel path.
    fn step_on_path[T: Real](
        g: &mut Generator<T>,
        net: &Network<T>,
        state: &mut GenState<T>,
        source: Source<'_, T>,
    ) = Generator::step_impl;
}

/// Generates `steps` postures with an intention: the posterior with sequence `seq`'s trained
/// a-variables for the first `posterior_steps` steps (the spec: 3), then the prior. Returns
/// the postures row by row (`steps x J`) and every layer's `d` per step.
pub fn generate_with_intention<T: Real>(
    net: &Network<T>,
    a: &AVars<T>,
    seq: usize,
    steps: usize,
    posterior_steps: usize,
    rng: &mut SeededRng,
) -> Generated<T> {
    let mut g = Generator::new(net);
    let mut s = GenState::zeros(net);
    let mut out = Generated {
        theta: Vec::with_capacity(steps * net.code().n_joints()),
        d: vec![Vec::with_capacity(steps); net.n_layers()],
    };
    for t in 0..steps {
        let src = if t < posterior_steps.min(a.layout.steps) {
            Source::Posterior { a, seq, step: t }
        } else {
            Source::Prior
        };
        let th = g.step(net, &mut s, src, rng);
        out.theta.extend_from_slice(th);
        for (k, d) in s.d.iter().enumerate() {
            out.d[k].push(d.clone());
        }
    }
    out
}

/// One layer's latent variables of the last generation step ([`Generator::latent`]).
#[derive(Clone, Copy, Debug)]
pub struct Latent<'a, T> {
    /// Mean of the distribution z was drawn from.
    pub mu: &'a [T],
    /// Its standard deviation.
    pub sigma: &'a [T],
    /// The sample `z = mu + sigma eps`.
    pub z: &'a [T],
}

/// The prior of every layer at given states ([`Generator::prior_at`]), in `f64`.
#[derive(Clone, Copy, Debug)]
pub struct PriorValues<'a> {
    /// Mean `mu^p` per layer, bottom first.
    pub mu: &'a [Vec<f64>],
    /// Standard deviation `sigma^p` per layer.
    pub sigma: &'a [Vec<f64>],
}

/// The result of [`generate_with_intention`].
#[derive(Clone, Debug, PartialEq)]
pub struct Generated<T> {
    /// Decoded postures, row-major `steps x J` (rad).
    pub theta: Vec<f64>,
    /// `d^k` after each step, per layer.
    pub d: Vec<Vec<Vec<T>>>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{NetworkConfig, Workspace};
    use pvrnn_core::{rng_from_seed, SoftmaxCode};

    /// With a-variables everywhere and the same noise, step-by-step generation along the
    /// posterior equals the batched forward pass: outputs, states and latent variables.
    #[test]
    fn posterior_generation_matches_forward_pass() {
        let mut rng = rng_from_seed(3);
        let net = Network::<f64>::new(
            NetworkConfig::paper(0.01),
            SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
            &mut rng,
        )
        .unwrap();
        let (b, t) = (2, 6);
        let mut a = AVars::zeros(net.config(), b, t);
        a.init(net.config(), &mut rng);
        let mut ws = Workspace::new(&net, b, t);
        ws.sample_noise(&mut rng);
        ws.forward(&net, &a);
        let seq = 1;
        let mut g = Generator::new(&net);
        let mut s = GenState::zeros(&net);
        let mut out = vec![0.0; net.layout().n_out];
        for step in 0..t {
            for k in 0..net.n_layers() {
                let z = net.config().layers[k].z;
                let col = step * b + seq;
                let e = ws.eps(k)[col * z..(col + 1) * z].to_vec();
                g.eps_mut(k).copy_from_slice(&e);
            }
            g.step_with_noise(&net, &mut s, Source::Posterior { a: &a, seq, step });
            ws.output_into(step, seq, &mut out);
            for (x, y) in g.output().iter().zip(&out) {
                assert!((x - y).abs() < 1e-12, "step {step}: {x} vs {y}");
            }
            let dd = &ws.d(1, step + 1)[seq * 10..(seq + 1) * 10];
            assert!(s.d[1].iter().zip(dd).all(|(x, y)| (x - y).abs() < 1e-12));
            for k in 0..net.n_layers() {
                let z = net.config().layers[k].z;
                let hd = &ws.head(k, step)[seq * 4 * z..(seq + 1) * 4 * z];
                let lat = g.latent(k);
                let eps = &ws.eps(k)[(step * b + seq) * z..(step * b + seq + 1) * z];
                for r in 0..z {
                    let sigma = hd[3 * z + r].exp();
                    assert!((lat.mu[r] - hd[2 * z + r]).abs() < 1e-12, "mu layer {k}");
                    assert!((lat.sigma[r] - sigma).abs() < 1e-12, "sigma layer {k}");
                    let want = hd[2 * z + r] + sigma * eps[r];
                    assert!((lat.z[r] - want).abs() < 1e-12, "z layer {k}");
                }
            }
        }
    }
}
