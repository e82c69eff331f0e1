//! The window pass of error regression (spec section 4): the forward pass and BPTT to the
//! a-variables of one window (`B = 1`, `T = W`), Eqs. 2-10 of the paper with frozen weights.
//! The chains run through the crate's one layer loop (`crate::chain`) with the one-column
//! products on weights padded and transposed once; this module adds the output layer (Eq. 10)
//! with `W_out^T` kept, the targets read from the FIFO ring in place and the loss. Generic
//! over [`Real`]: the regressor runs it in `f32`, the finite-difference check below in `f64`.

use crate::chain::products::{transpose, Column};
use crate::chain::Chains;
use crate::config::{GradientMode, PriorMode, MAX_LAYERS};
use crate::generate::GenState;
use crate::network::{AVars, Network};
use pvrnn_core::loss::{recon_batch, recon_fixed, ReconScratch};
use pvrnn_core::rng::SeededRng;
use pvrnn_core::Real;

/// The forward pass and BPTT to the a-variables of one window (`B = 1`, `T = W`) of one model
/// variant: the same equations as [`crate::Workspace`] with frozen weights.
#[derive(Clone, Debug)]
pub(crate) struct WindowPass<T> {
    steps: usize,
    n_out: usize,
    chains: Chains<T>,
    prod: Column<T>,
    /// Targets of the window in step order, transposed: `W x n_out` column-major (unit `r` of
    /// every step contiguous), and `sum y log y` per step.
    y_t: Vec<T>,
    y_log_y: Vec<T>,
    /// Logits, output `x` and dL/dlogits, transposed like `y_t`.
    logits_t: Vec<T>,
    x_t: Vec<T>,
    g_t: Vec<T>,
    recon_scratch: ReconScratch<T>,
    /// dL/dd^Low from the output, `d_0 x W`.
    dd0: Vec<T>,
    /// `W_out^T`, `d_0 x n_out` (weights are frozen: transposed once).
    w_out_t: Vec<T>,
    /// The reconstruction sum of the last forward pass (before the `1/J`).
    pub(crate) recon_sum: f64,
    /// The unweighted KL sum per layer of the last forward pass.
    pub(crate) kl_sums: Vec<f64>,
}

impl<T: Real> WindowPass<T> {
    /// Buffers and the padded, transposed weights of `net` for windows of `steps` steps of the
    /// model variant `(prior, gradient)`.
    pub(crate) fn new(net: &Network<T>, steps: usize, variant: (PriorMode, GradientMode)) -> Self {
        let p = net.params();
        assert!(net.n_layers() <= MAX_LAYERS, "at most {MAX_LAYERS} layers");
        let n_out = net.layout().n_out;
        let d0 = net.config().layers[0].d;
        let mut w_out_t = vec![T::zero(); d0 * n_out];
        transpose(&p[net.layout().w_out..], n_out, d0, d0, &mut w_out_t);
        Self {
            w_out_t,
            steps,
            n_out,
            chains: Chains::new::<Column<T>>(net, variant, 1, steps),
            prod: Column::new(net),
            y_t: vec![T::zero(); n_out * steps],
            y_log_y: vec![T::zero(); steps],
            logits_t: vec![T::zero(); n_out * steps],
            x_t: vec![T::zero(); n_out * steps],
            g_t: vec![T::zero(); n_out * steps],
            recon_scratch: ReconScratch::new(steps),
            dd0: vec![T::zero(); d0 * steps],
            recon_sum: 0.0,
            kl_sums: vec![0.0; net.config().layers.len()],
        }
    }

    /// `s0`: `h` of every layer, `d = tanh(h)`, in every chain.
    pub(crate) fn set_initial_state(&mut self, s0: &GenState<T>) {
        for (k, h0) in s0.h.iter().enumerate() {
            self.chains.set_initial_state(k, h0);
        }
    }

    /// Fresh noise for every chain (the posterior's first).
    pub(crate) fn sample_noise(&mut self, rng: &mut SeededRng) {
        self.chains.sample_noise(rng);
    }

    /// `h` of layer `k` after window step `t` (0 = the start state).
    pub(crate) fn h(&self, k: usize, t: usize) -> &[T] {
        self.chains.h(k, t)
    }

    /// `d` of layer `k` after window step `t`.
    pub(crate) fn d(&self, k: usize, t: usize) -> &[T] {
        self.chains.d(k, t)
    }

    /// The window's targets: step `t`'s is FIFO column `(head + t) % W` of `y` (`n_out` each),
    /// with `sum y log y` in `y_log_y`.
    pub(crate) fn set_targets(&mut self, y: &[T], y_log_y: &[T], head: usize) {
        let (steps, n_out) = (self.steps, self.n_out);
        for t in 0..steps {
            let slot = (head + t) % steps;
            let col = &y[slot * n_out..(slot + 1) * n_out];
            for (r, &v) in col.iter().enumerate() {
                self.y_t[t + r * steps] = v;
            }
            self.y_log_y[t] = y_log_y[slot];
        }
    }

    /// Eqs. 2-6, 9 and 10 over the window: the forward pass with a-variables `a` (`1 x W`) on
    /// the targets of [`WindowPass::set_targets`]. Returns Eq. 8's loss with the meta-priors
    /// `w` (one per layer).
    pub(crate) fn forward(&mut self, net: &Network<T>, a: &AVars<T>, w: &[f64]) -> f64 {
        forward_on_path(self, net, a, w)
    }

    /// [`WindowPass::forward`]'s body, compiled into each path.
    #[inline(always)]
    fn forward_impl(&mut self, net: &Network<T>, a: &AVars<T>, w: &[f64]) -> f64 {
        let p = net.params();
        let steps = self.steps;
        self.chains.forward(net, &self.prod, a, &mut self.kl_sums);
        let n_out = self.n_out;
        let d0 = self.chains.post[0].d;
        T::gemm(
            &mut self.logits_t,
            steps,
            n_out,
            &self.chains.post[0].d_out[d0..],
            d0,
            steps,
            true,
            &self.w_out_t,
            d0,
            n_out,
            false,
            T::one(),
            false,
        );
        let bo = &p[net.layout().b_out..net.layout().b_out + n_out];
        for (r, &b) in bo.iter().enumerate() {
            self.logits_t[r * steps..(r + 1) * steps]
                .iter_mut()
                .for_each(|l| *l += b);
        }
        let scale = T::one() / T::of(net.code().n_joints() as f64);
        let (o, l, y, yl) = (
            net.code().offsets(),
            &self.logits_t,
            &self.y_t,
            &self.y_log_y,
        );
        let (x, g) = (&mut self.x_t, &mut self.g_t);
        let recon = match steps {
            20 => recon_fixed::<T, 20>(o, l, y, yl, x, g, scale),
            _ => recon_batch(o, steps, l, y, yl, x, g, scale, &mut self.recon_scratch),
        };
        self.recon_sum = recon;
        let z_total = net.config().z_total() as f64;
        let kl: f64 = self
            .kl_sums
            .iter()
            .zip(w)
            .map(|(s, w)| w * s / z_total)
            .sum();
        recon / net.code().n_joints() as f64 + kl
    }

    /// Eq. 7's gradient: BPTT of the last forward pass to the a-variables (weights frozen) into
    /// `a_grad`, with the same meta-priors `w` as the forward pass.
    pub(crate) fn backward(&mut self, net: &Network<T>, w: &[f64], a_grad: &mut [T]) {
        backward_on_path(self, net, w, a_grad)
    }

    /// [`WindowPass::backward`]'s body, compiled into each path.
    #[inline(always)]
    fn backward_impl(&mut self, net: &Network<T>, w: &[f64], a_grad: &mut [T]) {
        let steps = self.steps;
        let (n_out, d0) = (self.n_out, self.chains.post[0].d);
        let z_total = net.config().z_total() as f64;
        T::gemm(
            &mut self.dd0,
            d0,
            steps,
            &self.w_out_t,
            d0,
            n_out,
            false,
            &self.g_t,
            steps,
            n_out,
            true,
            T::one(),
            false,
        );
        let nl = self.chains.post.len();
        let mut ws = [0.0f64; MAX_LAYERS];
        for (s, &wk) in ws.iter_mut().zip(w) {
            *s = wk / z_total;
        }
        self.chains
            .backward(net, &self.prod, &self.dd0, &ws[..nl], a_grad);
    }
}

hri_common::dispatched! {
    /// [`WindowPass::forward`] on the active kernel path (through a closure a regression
    /// step ran 15 % slower).
    fn forward_on_path[T: Real](p: &mut WindowPass<T>, net: &Network<T>, a: &AVars<T>, w: &[f64])
        -> f64 = WindowPass::forward_impl;
}

hri_common::dispatched! {
    /// [`WindowPass::backward`] on the active kernel path.
    fn backward_on_path[T: Real](p: &mut WindowPass<T>, net: &Network<T>, w: &[f64], g: &mut [T]) =
        WindowPass::backward_impl;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::workspace::{GradMode, Workspace};
    use crate::NetworkConfig;
    use pvrnn_core::loss::neg_entropy;
    use pvrnn_core::rng::fill_uniform;
    use pvrnn_core::{rng_from_seed, SoftmaxCode};

    /// The window pass equals the workspace (`B = 1`, `T = W`) up to rounding (its one-column
    /// products sum in another order), in every model variant: states, loss terms and the
    /// a-variable gradient, with the same noise, targets and start state.
    #[test]
    fn window_pass_matches_workspace() {
        for prior in [PriorMode::SamePath, PriorMode::FreeRunning] {
            for gradient in [GradientMode::Exact, GradientMode::Nrl] {
                for w in [7, 20] {
                    window_pass_matches_workspace_at(w, (prior, gradient));
                }
            }
        }
    }

    fn window_pass_matches_workspace_at(w: usize, variant: (PriorMode, GradientMode)) {
        let mut rng = rng_from_seed(5);
        let mut config = NetworkConfig::paper(0.01);
        config.layers[1].w = 0.3;
        (config.prior, config.gradient) = variant;
        let net = Network::<f32>::new(
            config,
            SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
            &mut rng,
        )
        .unwrap();
        let mut a = AVars::zeros(net.config(), 1, w);
        a.init(net.config(), &mut rng);
        let n_out = net.layout().n_out;
        let mut fifo = vec![0.0f32; w * n_out];
        let mut yly = vec![0.0f32; w];
        let head = 3;
        let mut ws = Workspace::new(&net, 1, w);
        for t in 0..w {
            let post: Vec<f64> = net
                .code()
                .joints()
                .iter()
                .map(|j| j.min + (0.1 + 0.04 * t as f64) * (j.max - j.min))
                .collect();
            let slot = (head + t) % w;
            let col = &mut fifo[slot * n_out..(slot + 1) * n_out];
            net.code()
                .encode(&post, col, &mut Default::default())
                .unwrap();
            yly[slot] = neg_entropy(col);
            ws.set_target(t, 0, col);
        }
        let mut s0 = GenState::zeros(&net);
        for k in 0..net.n_layers() {
            let mut h = vec![0.0f32; net.config().layers[k].d];
            fill_uniform(&mut rng, 0.8, &mut h);
            s0.set_h(k, &h);
            ws.set_initial_state(k, &h);
        }
        let mut pass = WindowPass::new(&net, w, variant);
        pass.set_initial_state(&s0);
        ws.sample_noise(&mut rng);
        for k in 0..net.n_layers() {
            pass.chains.post[k].eps.copy_from_slice(ws.eps(k));
            if let Some(e) = ws.prior_eps_mut(k) {
                pass.chains.prior[k].eps.copy_from_slice(e);
            }
        }
        let lw = ws.forward(&net, &a);
        pass.set_targets(&fifo, &yly, head);
        let wk: Vec<f64> = net.config().layers.iter().map(|l| l.w).collect();
        let lp = pass.forward(&net, &a, &wk);
        assert!(
            (lw - lp).abs() < 1e-5 * lw.abs(),
            "{variant:?} W {w}: loss {lw} vs {lp}"
        );
        let terms = ws.terms(&net);
        for k in 0..net.n_layers() {
            let (x, y) = (terms.kl[k], pass.kl_sums[k]);
            assert!(
                (x - y).abs() < 1e-5 * x.abs().max(1.0),
                "KL {k}: {x} vs {y}"
            );
            for t in 0..=w {
                let close =
                    |x: &[f32], y: &[f32]| x.iter().zip(y).all(|(a, b)| (a - b).abs() < 1e-5);
                assert!(
                    close(ws.h(k, t), pass.h(k, t)),
                    "{variant:?}: h layer {k} step {t}"
                );
                assert!(
                    close(ws.d(k, t), pass.d(k, t)),
                    "{variant:?}: d layer {k} step {t}"
                );
            }
        }
        let mut gw = vec![0.0f32; a.data.len()];
        let mut gp = vec![0.0f32; a.data.len()];
        ws.backward(&net, None, GradMode::AOnly, &mut [], &mut gw);
        pass.backward(&net, &wk, &mut gp);
        let scale = gw.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(scale > 1e-4);
        for (i, (x, y)) in gw.iter().zip(&gp).enumerate() {
            assert!(
                (x - y).abs() <= 1e-4 * scale,
                "{variant:?} W {w}: a_grad[{i}]: {x} vs {y}"
            );
        }
    }

    /// The f64 window pass against central finite differences: every a-variable's gradient
    /// (the regression's own code path, Eq. 7) with meta-priors that differ per layer, for both
    /// prior variants with the exact gradient (NRL's is not the loss's gradient).
    #[test]
    fn window_pass_gradient_matches_finite_differences() {
        for prior in [PriorMode::SamePath, PriorMode::FreeRunning] {
            gradient_matches_finite_differences(prior);
        }
    }

    fn gradient_matches_finite_differences(prior: PriorMode) {
        let w = 6;
        let mut rng = rng_from_seed(9);
        let mut cfg = NetworkConfig::paper(0.01);
        cfg.prior = prior;
        cfg.layers[0].d = 8;
        cfg.layers[1].d = 4;
        let net = Network::<f64>::new(
            cfg,
            SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
            &mut rng,
        )
        .unwrap();
        let wk = [0.02, 0.3];
        let mut a = AVars::zeros(net.config(), 1, w);
        a.init(net.config(), &mut rng);
        fill_uniform(&mut rng, 0.5, &mut a.data);
        let n_out = net.layout().n_out;
        let mut fifo = vec![0.0f64; w * n_out];
        let mut yly = vec![0.0f64; w];
        for t in 0..w {
            let post: Vec<f64> = net
                .code()
                .joints()
                .iter()
                .enumerate()
                .map(|(j, s)| s.min + (0.2 + 0.05 * t as f64 + 0.03 * j as f64) * (s.max - s.min))
                .collect();
            let col = &mut fifo[t * n_out..(t + 1) * n_out];
            net.code()
                .encode(&post, col, &mut Default::default())
                .unwrap();
            yly[t] = neg_entropy(col);
        }
        let mut s0 = GenState::zeros(&net);
        for k in 0..net.n_layers() {
            let mut h = vec![0.0f64; net.config().layers[k].d];
            fill_uniform(&mut rng, 0.8, &mut h);
            s0.set_h(k, &h);
        }
        let mut pass = WindowPass::<f64>::new(&net, w, (prior, GradientMode::Exact));
        pass.set_initial_state(&s0);
        pass.set_targets(&fifo, &yly, 0);
        pass.sample_noise(&mut rng);
        pass.forward(&net, &a, &wk);
        let mut g = vec![0.0f64; a.data.len()];
        pass.backward(&net, &wk, &mut g);
        let scale = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(scale > 1e-3, "gradient too small to test: {scale}");
        let h = 1e-6;
        let mut worst = 0.0f64;
        for (i, &gi) in g.iter().enumerate() {
            let x = a.data[i];
            a.data[i] = x + h;
            let lp = pass.forward(&net, &a, &wk);
            a.data[i] = x - h;
            let lm = pass.forward(&net, &a, &wk);
            a.data[i] = x;
            let fd = (lp - lm) / (2.0 * h);
            let err = (fd - gi).abs() / scale;
            worst = worst.max(err);
            assert!(
                err < 1e-6,
                "{prior:?} a[{i}]: analytic {gi} vs finite difference {fd}"
            );
        }
        eprintln!(
            "window pass {prior:?}, {} a-variables: worst |fd - grad| / max|grad| = {worst:.2e}",
            g.len()
        );
    }
}
