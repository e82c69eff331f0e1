//! Error regression, the on-line inference of spec section 4: one [`Regressor::step`] per network
//! step (4 Hz) takes the newest measured posture and returns the next intended posture.
//!
//! Timing (see `docs/error-regression.md`): call `n = 1, 2, ...` returns `theta_net(n)`, the
//! output of network step `n`, and takes `theta_hat(n-1)`, the posture measured after the
//! controller executed `theta_net(n-1)`, i.e. the target of network step `n-1`. The posture of
//! the first call is the start posture; no network step produced it and it is not a target.
//! Once the FIFO holds `W` targets (steps `n-W .. n-1`), every call regresses that window from
//! the posterior state `s0` after step `n-W-1` and generates step `n` with the prior from the
//! window-end state.
//!
//! Everything a step touches is allocated in [`Regressor::new`]; [`Regressor::step`] allocates
//! nothing (the integration test counts allocations).
//!
//! The window's forward and backward pass is the private `WindowPass`, the equations of
//! [`crate::Workspace`] specialised to one sequence and frozen weights (checked against it in
//! the unit test below).

use crate::config::ALayout;
use crate::generate::{GenState, Generator, Source};
use crate::network::{AVars, Network};
use crate::workspace::{GradMode, Workspace};
use pvrnn_core::loss::{neg_entropy, recon_batch, ReconScratch};
use pvrnn_core::rng::{fill_normal, rng_from_seed, SeededRng};
use pvrnn_core::softmax::{CodeError, EncodeStats};
use pvrnn_core::Real;
use pvrnn_core::{Adam, AdamConfig};
use serde::{Deserialize, Serialize};

/// Error-regression settings; the defaults are the spec's (section 4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RegressorConfig {
    /// Window length `W` in network steps (paper: 20).
    pub window: usize,
    /// Adam iterations `E` per network step (paper: 28).
    pub iterations: usize,
    /// Meta-prior `w` of every layer during regression (paper: 1e-5).
    pub w: f64,
    /// Adam on the window's a-variables (alpha 0.1, beta1 0.9, beta2 0.999, eps 1e-8).
    pub adam: AdamConfig,
    /// Index of the training sequence whose a-variables drive the first generation steps.
    pub intention: usize,
    /// Posterior steps of open-loop generation with the intention (spec: 3).
    pub posterior_steps: usize,
    /// Seed of the regressor's noise.
    pub seed: u64,
    /// Which model the window is regressed with.
    pub pass: ErPass,
}

/// The model of the window's forward and backward pass during error regression.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ErPass {
    /// The spec's regression (section 4): the paper's equations (same-path prior) with the
    /// exact gradient, whatever variant the model was trained with.
    #[default]
    Spec,
    /// The model's own variant ([`crate::PriorMode`], [`crate::GradientMode`]): for a model
    /// trained as NRL trains, NRL's regression (the KL against a free-running prior chain that
    /// starts, like the posterior, from the window's start state; NRL's gradient).
    Model,
}

impl Default for RegressorConfig {
    fn default() -> Self {
        Self {
            window: 20,
            iterations: 28,
            w: 1e-5,
            adam: AdamConfig {
                alpha: 0.1,
                beta1: 0.9,
                beta2: 0.999,
                eps: 1e-8,
            },
            intention: 0,
            posterior_steps: 3,
            seed: 1,
            pass: ErPass::Spec,
        }
    }
}

/// Errors of building or stepping a [`Regressor`].
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RegressError {
    /// A configuration value is out of range; names the key.
    #[error("regressor config: {key} = {value}: {why}")]
    Config {
        /// The key, e.g. `window`.
        key: &'static str,
        /// Its value.
        value: String,
        /// What is required.
        why: String,
    },
    /// The intention's a-variables do not belong to the network.
    #[error("regressor: intention a-variables: {0}")]
    AVars(String),
    /// A measured posture was rejected (wrong length or not finite); the state is unchanged.
    #[error("regressor: measured posture rejected: {0}")]
    Posture(#[from] CodeError),
}

impl RegressorConfig {
    /// Checks every value against the intention's a-variables `a`; the error names the key.
    pub fn validate(&self, a: &AVars<f32>) -> Result<(), RegressError> {
        let bad = |key, value: String, why: String| Err(RegressError::Config { key, value, why });
        if self.window == 0 || self.window > 100_000 {
            return bad(
                "window",
                self.window.to_string(),
                "must be in 1..=100000".into(),
            );
        }
        if self.iterations == 0 || self.iterations > 100_000 {
            return bad(
                "iterations",
                self.iterations.to_string(),
                "must be in 1..=100000".into(),
            );
        }
        if !(self.w.is_finite() && self.w >= 0.0) {
            return bad("w", self.w.to_string(), "must be finite and >= 0".into());
        }
        if let Err(e) = self.adam.validate() {
            return bad("adam", format!("{:?}", self.adam), e);
        }
        if self.intention >= a.layout.seqs {
            return bad(
                "intention",
                self.intention.to_string(),
                format!("must be < {} (the training sequences)", a.layout.seqs),
            );
        }
        if self.posterior_steps > a.layout.steps {
            return bad(
                "posterior_steps",
                self.posterior_steps.to_string(),
                format!("must be <= {} (the training steps)", a.layout.steps),
            );
        }
        Ok(())
    }
}

/// What one [`Regressor::step`] produced. Layers are bottom (Low) first; the High layer is last.
#[derive(Clone, Debug, PartialEq)]
pub struct StepOutput {
    /// Network step `n` of `theta_net` (1 for the first call).
    pub step: u64,
    /// The next intended posture `theta_net(n)` (rad, one per coded joint).
    pub theta_net: Vec<f64>,
    /// Whether error regression ran in this call (the FIFO was full).
    pub regressed: bool,
    /// Loss (section 3, `w` of the config) of the best iteration; NaN when not regressed.
    pub loss: f64,
    /// Its reconstruction term `(1/J) sum_t sum_j KL(y || x)`.
    pub recon: f64,
    /// Its unweighted KL per layer, summed over the window.
    pub kl: Vec<f64>,
    /// Its weighted regulation per layer, `(w/Z) KL^k`.
    pub kl_weighted: Vec<f64>,
    /// Iteration (0-based) of the best loss.
    pub best_iteration: usize,
    /// Loss of the first iteration (a-variables as slid in from the previous step).
    pub first_loss: f64,
    /// Loss of the last iteration.
    pub last_loss: f64,
    /// `d^k` of the state `theta_net` was generated from: the best iteration's posterior state
    /// at the window end when regressed, otherwise the open-loop state after step `n-1`.
    pub d_window_end: Vec<Vec<f64>>,
    /// `d^k` after the generation step that produced `theta_net`.
    pub d_generated: Vec<Vec<f64>>,
}

impl StepOutput {
    /// The High (top) layer's `d` at the window end (Fig. 6).
    pub fn d_high(&self) -> &[f64] {
        self.d_window_end.last().map_or(&[], |v| v.as_slice())
    }
}

/// Error regression over a sliding window with a trained model (spec section 4).
///
/// Owns a copy of the network whose meta-priors are set to the config's `w`, the training
/// a-variables of the intention, and every buffer a step needs.
#[derive(Clone, Debug)]
pub struct Regressor {
    config: RegressorConfig,
    net: Network<f32>,
    a_train: AVars<f32>,
    pass: WindowPass,
    /// The window as a one-sequence [`Workspace`] of the model's variant ([`ErPass::Model`]).
    model_pass: Option<Workspace<f32>>,
    /// Targets of one window step, `n_out` (scratch of [`ErPass::Model`]).
    y_step: Vec<f32>,
    /// `sum y log y` of every FIFO slot.
    y_log_y: Vec<f32>,
    /// Window a-variables, `W` slots per layer (column `t` = window step `t`).
    a_win: AVars<f32>,
    a_grad: Vec<f32>,
    a_best: Vec<f32>,
    adam: Adam<f32>,
    gen: Generator<f32>,
    /// Generation state: open-loop until the first regression, then the window end.
    gen_state: GenState<f32>,
    /// Window start state `s0` (posterior path).
    s0: GenState<f32>,
    best_end: GenState<f32>,
    best_first: GenState<f32>,
    /// Encoded targets, a ring of `W` columns of `n_out`.
    fifo: Vec<f32>,
    fifo_head: usize,
    fifo_len: usize,
    /// `z_k` per layer.
    zs: Vec<usize>,
    rng: SeededRng,
    calls: u64,
    encode_stats: EncodeStats,
    out: StepOutput,
}

/// The states of a window pass after step `t` (0 = the window's start state).
trait WindowStates {
    fn h(&self, k: usize, t: usize) -> &[f32];
    fn d(&self, k: usize, t: usize) -> &[f32];
}

impl WindowStates for Workspace<f32> {
    fn h(&self, k: usize, t: usize) -> &[f32] {
        Workspace::h(self, k, t)
    }
    fn d(&self, k: usize, t: usize) -> &[f32] {
        Workspace::d(self, k, t)
    }
}

fn copy_state(dst: &mut GenState<f32>, ws: &impl WindowStates, t: usize) {
    for k in 0..dst.h.len() {
        dst.h[k].copy_from_slice(ws.h(k, t));
        dst.d[k].copy_from_slice(ws.d(k, t));
    }
}

fn zero_state(s: &mut GenState<f32>) {
    for v in s.h.iter_mut().chain(s.d.iter_mut()) {
        v.iter_mut().for_each(|x| *x = 0.0);
    }
}

fn store_d(dst: &mut [Vec<f64>], s: &GenState<f32>) {
    for (o, d) in dst.iter_mut().zip(&s.d) {
        o.iter_mut().zip(d).for_each(|(o, &v)| *o = v as f64);
    }
}

/// Drops the first column of every layer's `2z x W` block of `v`, zeroes the new last column.
fn slide(v: &mut [f32], a: &ALayout, zs: &[usize]) {
    let w = a.steps;
    for (k, &z) in zs.iter().enumerate() {
        let (off, c) = (a.offsets[k], 2 * z);
        v.copy_within(off + c..off + w * c, off);
        v[off + (w - 1) * c..off + w * c]
            .iter_mut()
            .for_each(|x| *x = 0.0);
    }
}

impl Regressor {
    /// A regressor for `net` with the training a-variables `a_train` (the intention is one of
    /// their sequences). Validates `config`.
    pub fn new(
        net: &Network<f32>,
        a_train: &AVars<f32>,
        config: RegressorConfig,
    ) -> Result<Self, RegressError> {
        if a_train.layout != ALayout::new(&net.config, a_train.layout.seqs, a_train.layout.steps)
            || a_train.data.len() != a_train.layout.len
        {
            return Err(RegressError::AVars(
                "layout does not match the network's layers".into(),
            ));
        }
        config.validate(a_train)?;
        let mut net = net.clone();
        net.config.layers.iter_mut().for_each(|l| l.w = config.w);
        let w = config.window;
        let pass = WindowPass::new(&net, w);
        let model_pass = (config.pass == ErPass::Model).then(|| Workspace::new(&net, 1, w));
        let a_win = AVars::zeros(&net.config, 1, w);
        let na = a_win.data.len();
        let gen = Generator::new(&net);
        let zero = GenState::zeros(&net);
        let n_out = net.layout.n_out;
        let nl = net.n_layers();
        let d_like: Vec<Vec<f64>> = net.config.layers.iter().map(|l| vec![0.0; l.d]).collect();
        let out = StepOutput {
            step: 0,
            theta_net: vec![0.0; net.code.n_joints()],
            regressed: false,
            loss: f64::NAN,
            recon: f64::NAN,
            kl: vec![f64::NAN; nl],
            kl_weighted: vec![f64::NAN; nl],
            best_iteration: 0,
            first_loss: f64::NAN,
            last_loss: f64::NAN,
            d_window_end: d_like.clone(),
            d_generated: d_like,
        };
        Ok(Self {
            rng: rng_from_seed(config.seed),
            adam: Adam::new(config.adam, na),
            config,
            a_train: a_train.clone(),
            pass,
            model_pass,
            y_step: vec![0.0; n_out],
            y_log_y: vec![0.0; w],
            a_win,
            a_grad: vec![0.0; na],
            a_best: vec![0.0; na],
            gen,
            gen_state: zero.clone(),
            s0: zero.clone(),
            best_end: zero.clone(),
            best_first: zero,
            fifo: vec![0.0; w * n_out],
            fifo_head: 0,
            fifo_len: 0,
            calls: 0,
            encode_stats: EncodeStats::default(),
            zs: net.config.layers.iter().map(|l| l.z).collect(),
            out,
            net,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &RegressorConfig {
        &self.config
    }

    /// The network used (the trained one with meta-priors set to the config's `w`).
    pub fn network(&self) -> &Network<f32> {
        &self.net
    }

    /// The output of the last successful step.
    pub fn last(&self) -> &StepOutput {
        &self.out
    }

    /// Calls accepted so far (= the network step of the last `theta_net`).
    pub fn steps_taken(&self) -> u64 {
        self.calls
    }

    /// Targets currently in the FIFO (`W` once regression runs).
    pub fn fifo_len(&self) -> usize {
        self.fifo_len
    }

    /// Measured angles clamped into the joint limits while encoding.
    pub fn encode_stats(&self) -> EncodeStats {
        self.encode_stats
    }

    /// The window's current a-variables (after the slide), `W` slots per layer.
    pub fn window_a(&self) -> &AVars<f32> {
        &self.a_win
    }

    /// Starts a new trial: zero states, empty FIFO, zero window a-variables and Adam moments,
    /// noise re-seeded with `seed`. Allocates nothing.
    pub fn reset(&mut self, seed: u64) {
        self.rng = rng_from_seed(seed);
        self.config.seed = seed;
        self.a_win.data.iter_mut().for_each(|x| *x = 0.0);
        self.adam.reset();
        for s in [
            &mut self.gen_state,
            &mut self.s0,
            &mut self.best_end,
            &mut self.best_first,
        ] {
            zero_state(s);
        }
        self.fifo_head = 0;
        self.fifo_len = 0;
        self.calls = 0;
        self.encode_stats = EncodeStats::default();
    }

    /// One network step: takes the newest measured posture `theta_hat` (rad, one per coded
    /// joint), regresses the window once it is full, and returns `theta_net` and diagnostics.
    /// A posture of the wrong length or with a non-finite angle is rejected and changes nothing.
    pub fn step(&mut self, theta_hat: &[f64]) -> Result<&StepOutput, RegressError> {
        self.net.code.check_posture(theta_hat)?;
        self.calls += 1;
        if self.calls > 1 {
            self.push(theta_hat);
        }
        let w = self.config.window;
        self.out.step = self.calls;
        if self.fifo_len == w {
            self.regress();
            std::mem::swap(&mut self.gen_state, &mut self.best_end);
        } else {
            self.out.regressed = false;
            for v in [
                &mut self.out.loss,
                &mut self.out.recon,
                &mut self.out.first_loss,
                &mut self.out.last_loss,
            ] {
                *v = f64::NAN;
            }
            self.out.kl.iter_mut().for_each(|v| *v = f64::NAN);
            self.out.kl_weighted.iter_mut().for_each(|v| *v = f64::NAN);
            self.out.best_iteration = 0;
        }
        store_d(&mut self.out.d_window_end, &self.gen_state);
        let t = (self.calls - 1) as usize;
        let src = if self.out.regressed || t >= self.config.posterior_steps {
            Source::Prior
        } else {
            Source::Posterior {
                a: &self.a_train,
                seq: self.config.intention,
                step: t,
            }
        };
        let th = self
            .gen
            .step(&self.net, &mut self.gen_state, src, &mut self.rng);
        self.out.theta_net.copy_from_slice(th);
        store_d(&mut self.out.d_generated, &self.gen_state);
        Ok(&self.out)
    }

    /// Encodes `theta_hat` (already checked) into the FIFO, dropping the oldest when full.
    fn push(&mut self, theta_hat: &[f64]) {
        let (w, n_out) = (self.config.window, self.net.layout.n_out);
        let slot = if self.fifo_len < w {
            self.fifo_len += 1;
            (self.fifo_head + self.fifo_len - 1) % w
        } else {
            let s = self.fifo_head;
            self.fifo_head = (self.fifo_head + 1) % w;
            s
        };
        let col = &mut self.fifo[slot * n_out..(slot + 1) * n_out];
        self.net
            .code
            .encode(theta_hat, col, &mut self.encode_stats)
            .expect("posture checked before");
        self.y_log_y[slot] = neg_entropy(col);
    }

    /// Steps 3-5 of spec section 4 on the full window; leaves the best window-end state in
    /// `best_end`.
    fn regress(&mut self) {
        if self.model_pass.is_some() {
            self.regress_model_pass();
        } else {
            self.regress_spec_pass();
        }
        self.out.regressed = true;
        // Slide (step 5): s0 <- best state after the first step, a_{1..W-1} <- best a_{2..W},
        // a_W <- 0, Adam moments shift with their slots.
        std::mem::swap(&mut self.s0, &mut self.best_first);
        self.a_win.data.copy_from_slice(&self.a_best);
        let (a, zs) = (&mut self.a_win, &self.zs);
        slide(&mut a.data, &a.layout, zs);
        slide(&mut self.adam.m, &a.layout, zs);
        slide(&mut self.adam.v, &a.layout, zs);
    }

    /// The iterations of step 4 (spec section 4) with the spec's window pass.
    fn regress_spec_pass(&mut self) {
        let w = self.config.window;
        self.pass.set_initial_state(&self.s0);
        self.pass
            .set_targets(&self.fifo, &self.y_log_y, self.fifo_head);
        let mut best = f64::INFINITY;
        let e_max = self.config.iterations;
        for e in 0..e_max {
            self.pass.sample_noise(&mut self.rng);
            let loss = self.pass.forward(&self.net, &self.a_win);
            self.track(e, loss, &mut best);
            if loss < best || e == 0 {
                best = loss;
                self.a_best.copy_from_slice(&self.a_win.data);
                copy_state(&mut self.best_end, &self.pass, w);
                copy_state(&mut self.best_first, &self.pass, 1);
                self.record_terms();
            }
            self.pass.backward(&self.net, &mut self.a_grad);
            self.adam.begin_step();
            self.adam.update(0, &mut self.a_win.data, &self.a_grad);
        }
        self.out.loss = best;
    }

    /// The iterations of step 4 with the model's own variant ([`ErPass::Model`]).
    fn regress_model_pass(&mut self) {
        let (w, n_out) = (self.config.window, self.net.layout.n_out);
        let mut ws = self.model_pass.take().expect("model pass");
        for t in 0..w {
            let slot = (self.fifo_head + t) % w;
            self.y_step
                .copy_from_slice(&self.fifo[slot * n_out..(slot + 1) * n_out]);
            ws.set_target(t, 0, &self.y_step);
        }
        for (k, h0) in self.s0.h.iter().enumerate() {
            ws.set_initial_state(k, h0);
        }
        let mut best = f64::INFINITY;
        let e_max = self.config.iterations;
        for e in 0..e_max {
            ws.sample_noise(&mut self.rng);
            let loss = ws.forward(&self.net, &self.a_win);
            self.track(e, loss, &mut best);
            if loss < best || e == 0 {
                best = loss;
                self.a_best.copy_from_slice(&self.a_win.data);
                copy_state(&mut self.best_end, &ws, w);
                copy_state(&mut self.best_first, &ws, 1);
                self.record_sums(ws.recon_sum(), ws.kl_sums());
            }
            ws.backward(&self.net, None, GradMode::AOnly, &mut [], &mut self.a_grad);
            self.adam.begin_step();
            self.adam.update(0, &mut self.a_win.data, &self.a_grad);
        }
        self.out.loss = best;
        self.model_pass = Some(ws);
    }

    /// First, last and best-iteration bookkeeping of one iteration's loss.
    fn track(&mut self, e: usize, loss: f64, best: &mut f64) {
        if e == 0 {
            self.out.first_loss = loss;
        }
        if e + 1 == self.config.iterations {
            self.out.last_loss = loss;
        }
        if loss < *best || e == 0 {
            self.out.best_iteration = e;
        }
    }

    /// Loss terms of the last forward pass (spec section 3).
    fn record_terms(&mut self) {
        let (recon, kl) = (self.pass.recon_sum, std::mem::take(&mut self.pass.kl_sums));
        self.record_sums(recon, &kl);
        self.pass.kl_sums = kl;
    }

    /// Loss terms from a pass's reconstruction sum and unweighted KL sums per layer.
    fn record_sums(&mut self, recon_sum: f64, kl_sums: &[f64]) {
        let z_total = self.net.config.z_total() as f64;
        for (k, l) in self.net.config.layers.iter().enumerate() {
            self.out.kl[k] = kl_sums[k];
            self.out.kl_weighted[k] = l.w * kl_sums[k] / z_total;
        }
        self.out.recon = recon_sum / self.net.code.n_joints() as f64;
    }
}

/// Buffers of one layer of [`WindowPass`].
#[derive(Clone, Debug)]
struct PassLayer {
    d: usize,
    z: usize,
    in_dim: usize,
    /// `h`, `d x (W+1)`; column 0 is `s0`.
    h: Vec<f32>,
    /// `d = tanh(h)`, `d x (W+1)`.
    dst: Vec<f32>,
    /// `[d_{t-1}; z_t; d_{t-1}^{k-1}; d_{t-1}^{k+1}]`, `in x W`.
    x_in: Vec<f32>,
    /// `[mu_p; ls_p; mu_q; ls_q]`, `4z x W`.
    head: Vec<f32>,
    /// `[sigma_q; 1/sigma_p^2]`, `2z x W`.
    aux: Vec<f32>,
    /// Noise `eps`, `z x W`.
    eps: Vec<f32>,
    /// `W_head`, `4z x d`, rows zero-padded to a multiple of [`LANES`] (as all four below).
    w_head_p: Vec<f32>,
    /// `W_in`, `d x in`.
    w_in_p: Vec<f32>,
    /// `W_in^T`, `in x d` (weights are frozen: transposed once).
    w_in_t: Vec<f32>,
    /// `W_head^T`, `d x 4z`.
    w_head_t: Vec<f32>,
    tmp: Vec<f32>,
    dd: Vec<f32>,
    dd_prev: Vec<f32>,
    dh: Vec<f32>,
    dpre: Vec<f32>,
    dx: Vec<f32>,
    dhead: Vec<f32>,
}

/// The forward pass along the posterior path and BPTT to the a-variables of one window
/// (`B = 1`, `T = W`), the same equations as [`Workspace`] specialised to frozen weights: the
/// transposed weights are made once, the targets are read from the FIFO ring in place, and the
/// output softmax runs per step on contiguous columns.
#[derive(Clone, Debug)]
struct WindowPass {
    steps: usize,
    n_out: usize,
    layers: Vec<PassLayer>,
    /// Targets of the window in step order, transposed: `W x n_out` column-major (unit `r` of
    /// every step contiguous), and `sum y log y` per step.
    y_t: Vec<f32>,
    y_log_y: Vec<f32>,
    /// Logits, output `x` and dL/dlogits, transposed like `y_t`.
    logits_t: Vec<f32>,
    x_t: Vec<f32>,
    g_t: Vec<f32>,
    recon_scratch: ReconScratch<f32>,
    /// dL/dd^Low from the output, `d_0 x W`.
    dd0: Vec<f32>,
    recon_sum: f64,
    kl_sums: Vec<f64>,
}

/// Rows per block of [`matvec`]: one 512-bit vector of `f32`.
const LANES: usize = 16;

/// `n` rounded up to a multiple of [`LANES`].
fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// A column-major `rows x cols` matrix with its rows zero-padded to [`padded`]`(rows)`.
fn pad_rows(m: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let rp = padded(rows);
    let mut out = vec![0.0; rp * cols];
    for c in 0..cols {
        out[c * rp..c * rp + rows].copy_from_slice(&m[c * rows..(c + 1) * rows]);
    }
    out
}

/// `y[..rp] = A x` for a row-padded column-major `rp x k` matrix `a` (`rp` a multiple of
/// [`LANES`]): blocks of 16 rows with two independent accumulators over the columns, so the
/// one-column products of the recurrence are not bound by one FMA chain.
#[inline]
fn matvec(y: &mut [f32], a: &[f32], x: &[f32], rp: usize, k: usize) {
    debug_assert!(rp.is_multiple_of(LANES) && a.len() >= rp * k && x.len() >= k);
    for (blk, out) in y[..rp].chunks_exact_mut(LANES).enumerate() {
        let (mut s0, mut s1) = ([0.0f32; LANES], [0.0f32; LANES]);
        let col = |c: usize| -> &[f32; LANES] {
            a[c * rp + blk * LANES..c * rp + (blk + 1) * LANES]
                .try_into()
                .unwrap()
        };
        let mut c = 0;
        while c + 1 < k {
            let (a0, a1, x0, x1) = (col(c), col(c + 1), x[c], x[c + 1]);
            for i in 0..LANES {
                s0[i] = a0[i].mul_add(x0, s0[i]);
                s1[i] = a1[i].mul_add(x1, s1[i]);
            }
            c += 2;
        }
        if c < k {
            let (a0, x0) = (col(c), x[c]);
            for i in 0..LANES {
                s0[i] = a0[i].mul_add(x0, s0[i]);
            }
        }
        for i in 0..LANES {
            out[i] = s0[i] + s1[i];
        }
    }
}

fn transpose(m: &[f32], rows: usize, cols: usize, out: &mut [f32]) {
    for c in 0..cols {
        for r in 0..rows {
            out[c + r * cols] = m[r + c * rows];
        }
    }
}

impl WindowStates for WindowPass {
    fn h(&self, k: usize, t: usize) -> &[f32] {
        WindowPass::h(self, k, t)
    }
    fn d(&self, k: usize, t: usize) -> &[f32] {
        WindowPass::d(self, k, t)
    }
}

impl WindowPass {
    fn new(net: &Network<f32>, steps: usize) -> Self {
        let p = &net.params;
        let layers = net
            .config
            .layers
            .iter()
            .enumerate()
            .map(|(k, l)| {
                let in_dim = net.config.in_dim(k);
                let ll = &net.layout.layers[k];
                let (d, z4) = (l.d, 4 * l.z);
                let mut t_in = vec![0.0; in_dim * d];
                transpose(&p[ll.w_in..], d, in_dim, &mut t_in);
                let mut t_head = vec![0.0; z4 * d];
                transpose(&p[ll.w_head..], z4, d, &mut t_head);
                let w_head_p = pad_rows(&p[ll.w_head..ll.w_head + z4 * d], z4, d);
                let w_in_p = pad_rows(&p[ll.w_in..ll.w_in + d * in_dim], d, in_dim);
                let w_in_t = pad_rows(&t_in, in_dim, d);
                let w_head_t = pad_rows(&t_head, d, z4);
                PassLayer {
                    d: l.d,
                    z: l.z,
                    in_dim,
                    h: vec![0.0; l.d * (steps + 1)],
                    dst: vec![0.0; l.d * (steps + 1)],
                    x_in: vec![0.0; in_dim * steps],
                    head: vec![0.0; 4 * l.z * steps],
                    aux: vec![0.0; 2 * l.z * steps],
                    eps: vec![0.0; l.z * steps],
                    w_head_p,
                    w_in_p,
                    w_in_t,
                    w_head_t,
                    tmp: vec![0.0; padded(4 * l.z).max(padded(l.d))],
                    dd: vec![0.0; l.d],
                    dd_prev: vec![0.0; l.d],
                    dh: vec![0.0; l.d],
                    dpre: vec![0.0; l.d],
                    dx: vec![0.0; padded(in_dim)],
                    dhead: vec![0.0; 4 * l.z],
                }
            })
            .collect();
        let n_out = net.layout.n_out;
        Self {
            steps,
            n_out,
            layers,
            y_t: vec![0.0; n_out * steps],
            y_log_y: vec![0.0; steps],
            logits_t: vec![0.0; n_out * steps],
            x_t: vec![0.0; n_out * steps],
            g_t: vec![0.0; n_out * steps],
            recon_scratch: ReconScratch::new(steps),
            dd0: vec![0.0; net.config.layers[0].d * steps],
            recon_sum: 0.0,
            kl_sums: vec![0.0; net.config.layers.len()],
        }
    }

    /// `s0`: `h` of every layer, `d = tanh(h)` (as `Workspace::set_initial_state`).
    fn set_initial_state(&mut self, s0: &GenState<f32>) {
        for (l, h0) in self.layers.iter_mut().zip(&s0.h) {
            l.h[..l.d].copy_from_slice(h0);
            for (d, &h) in l.dst[..l.d].iter_mut().zip(h0) {
                *d = h.tanh();
            }
        }
    }

    fn sample_noise(&mut self, rng: &mut SeededRng) {
        for l in &mut self.layers {
            fill_normal(rng, &mut l.eps);
        }
    }

    fn h(&self, k: usize, t: usize) -> &[f32] {
        let l = &self.layers[k];
        &l.h[t * l.d..(t + 1) * l.d]
    }

    fn d(&self, k: usize, t: usize) -> &[f32] {
        let l = &self.layers[k];
        &l.dst[t * l.d..(t + 1) * l.d]
    }

    /// The window's targets: step `t`'s is FIFO column `(head + t) % W` of `y` (`n_out` each),
    /// with `sum y log y` in `y_log_y`.
    fn set_targets(&mut self, y: &[f32], y_log_y: &[f32], head: usize) {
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

    /// Forward pass with a-variables `a` (`1 x W`) on the targets of [`WindowPass::set_targets`].
    /// Returns the loss with the network's meta-priors.
    fn forward(&mut self, net: &Network<f32>, a: &AVars<f32>) -> f64 {
        let p = &net.params;
        let (steps, nl) = (self.steps, self.layers.len());
        self.kl_sums.iter_mut().for_each(|s| *s = 0.0);
        for t in 0..steps {
            for k in 0..nl {
                let ll = &net.layout.layers[k];
                let (lower, rest) = self.layers.split_at_mut(k);
                let (cur, upper) = rest.split_first_mut().unwrap();
                let (d, z, in_dim) = (cur.d, cur.z, cur.in_dim);
                let z4 = 4 * z;
                let prev = &cur.dst[t * d..(t + 1) * d];
                matvec(&mut cur.tmp, &cur.w_head_p, prev, padded(z4), d);
                let bh = &p[ll.b_head..ll.b_head + z4];
                let aoff = a.layout.offsets[k] + t * 2 * z;
                let av = &a.data[aoff..aoff + 2 * z];
                let hd = &mut cur.head[t * z4..(t + 1) * z4];
                let ax = &mut cur.aux[t * 2 * z..(t + 1) * 2 * z];
                let eps = &cur.eps[t * z..(t + 1) * z];
                let xin = &mut cur.x_in[t * in_dim..(t + 1) * in_dim];
                let mut kl = 0.0f32;
                for r in 0..z {
                    let pre = &cur.tmp;
                    let mu_p = (pre[r] + bh[r]).tanh_fast();
                    let ls_p = pre[z + r] + bh[z + r];
                    let mu_q = (pre[2 * z + r] + bh[2 * z + r] + av[r]).tanh_fast();
                    let ls_q = pre[3 * z + r] + bh[3 * z + r] + av[z + r];
                    hd[r] = mu_p;
                    hd[z + r] = ls_p;
                    hd[2 * z + r] = mu_q;
                    hd[3 * z + r] = ls_q;
                    let sq = ls_q.exp_fast();
                    let ivp = (-(ls_p + ls_p)).exp_fast();
                    ax[r] = sq;
                    ax[z + r] = ivp;
                    xin[d + r] = mu_q + sq * eps[r];
                    let dm = mu_p - mu_q;
                    kl += 0.5 * ((sq * sq + dm * dm) * ivp - 1.0) - (ls_q - ls_p);
                }
                self.kl_sums[k] += kl as f64;
                xin[..d].copy_from_slice(prev);
                let mut off = d + z;
                if let Some(lo) = lower.last() {
                    xin[off..off + lo.d].copy_from_slice(&lo.dst[t * lo.d..(t + 1) * lo.d]);
                    off += lo.d;
                }
                if let Some(up) = upper.first() {
                    xin[off..off + up.d].copy_from_slice(&up.dst[t * up.d..(t + 1) * up.d]);
                }
            }
            for k in 0..nl {
                let ll = &net.layout.layers[k];
                let inv_tau = (1.0 / net.config.layers[k].tau) as f32;
                let keep = 1.0 - inv_tau;
                let cur = &mut self.layers[k];
                let (d, in_dim) = (cur.d, cur.in_dim);
                let xin = &cur.x_in[t * in_dim..(t + 1) * in_dim];
                matvec(&mut cur.tmp, &cur.w_in_p, xin, padded(d), in_dim);
                let bias = &p[ll.b_h..ll.b_h + d];
                let (h_old, h_new) = cur.h[t * d..(t + 2) * d].split_at_mut(d);
                let d_new = &mut cur.dst[(t + 1) * d..(t + 2) * d];
                // Zipped slices of one length, so the loop vectorises.
                let pre = cur.tmp[..d].iter().zip(bias);
                for (((hn, dn), &ho), (&x, &b)) in h_new.iter_mut().zip(d_new).zip(&*h_old).zip(pre)
                {
                    let h = keep * ho + inv_tau * (x + b);
                    *hn = h;
                    *dn = h.tanh_fast();
                }
            }
        }
        let n_out = self.n_out;
        let d0 = self.layers[0].d;
        f32::gemm(
            &mut self.logits_t,
            steps,
            n_out,
            &self.layers[0].dst[d0..],
            d0,
            steps,
            true,
            &p[net.layout.w_out..],
            n_out,
            d0,
            true,
            1.0,
            false,
        );
        let bo = &p[net.layout.b_out..net.layout.b_out + n_out];
        for (r, &b) in bo.iter().enumerate() {
            self.logits_t[r * steps..(r + 1) * steps]
                .iter_mut()
                .for_each(|l| *l += b);
        }
        let scale = 1.0 / net.code.n_joints() as f32;
        let (o, l, y, yl) = (net.code.offsets(), &self.logits_t, &self.y_t, &self.y_log_y);
        let (x, g) = (&mut self.x_t, &mut self.g_t);
        let recon = match steps {
            20 => recon_fixed::<20>(o, l, y, yl, x, g, scale),
            _ => recon_batch(o, steps, l, y, yl, x, g, scale, &mut self.recon_scratch),
        };
        self.recon_sum = recon;
        let z_total = net.config.z_total() as f64;
        let kl: f64 = self
            .kl_sums
            .iter()
            .zip(&net.config.layers)
            .map(|(s, l)| l.w * s / z_total)
            .sum();
        recon / net.code.n_joints() as f64 + kl
    }

    /// BPTT of the last forward pass to the a-variables (weights frozen) into `a_grad`.
    fn backward(&mut self, net: &Network<f32>, a_grad: &mut [f32]) {
        let p = &net.params;
        let (steps, nl) = (self.steps, self.layers.len());
        let (n_out, d0) = (self.n_out, self.layers[0].d);
        let z_total = net.config.z_total() as f64;
        f32::gemm(
            &mut self.dd0,
            d0,
            steps,
            &p[net.layout.w_out..],
            n_out,
            d0,
            true,
            &self.g_t,
            steps,
            n_out,
            true,
            1.0,
            false,
        );
        for l in &mut self.layers {
            l.dd.iter_mut().for_each(|v| *v = 0.0);
            l.dh.iter_mut().for_each(|v| *v = 0.0);
        }
        for t in (0..steps).rev() {
            for k in 0..nl {
                let inv_tau = (1.0 / net.config.layers[k].tau) as f32;
                let keep = 1.0 - inv_tau;
                let l = &mut self.layers[k];
                let d = l.d;
                if k == 0 {
                    let src = &self.dd0[t * d..(t + 1) * d];
                    l.dd.iter_mut().zip(src).for_each(|(a, &b)| *a += b);
                }
                let d_new = &l.dst[(t + 1) * d..(t + 2) * d];
                let dd_dn = l.dd.iter().zip(d_new);
                for ((dh, dp), (&dd, &dn)) in l.dh.iter_mut().zip(&mut l.dpre).zip(dd_dn) {
                    let v = dd * (1.0 - dn * dn) + keep * *dh;
                    *dh = v;
                    *dp = v * inv_tau;
                }
                matvec(&mut l.dx, &l.w_in_t, &l.dpre, padded(l.in_dim), d);
            }
            for k in 0..nl {
                let (lower, rest) = self.layers.split_at_mut(k);
                let cur = &mut rest[0];
                let (d, z) = (cur.d, cur.z);
                cur.dd_prev.copy_from_slice(&cur.dx[..d]);
                if let Some(lo) = lower.last_mut() {
                    let off = d + z;
                    lo.dd_prev
                        .iter_mut()
                        .zip(&cur.dx[off..off + lo.d])
                        .for_each(|(a, &v)| *a += v);
                }
            }
            for k in 0..nl.saturating_sub(1) {
                let below = if k > 0 { self.layers[k - 1].d } else { 0 };
                let (lo, hi) = self.layers.split_at_mut(k + 1);
                let (cur, up) = (&lo[k], &mut hi[0]);
                let off = cur.d + cur.z + below;
                up.dd_prev
                    .iter_mut()
                    .zip(&cur.dx[off..off + up.d])
                    .for_each(|(a, &v)| *a += v);
            }
            let mut aoff = 0;
            for k in 0..nl {
                let ws = (net.config.layers[k].w / z_total) as f32;
                let l = &mut self.layers[k];
                let (d, z) = (l.d, l.z);
                let z4 = 4 * z;
                let hd = &l.head[t * z4..(t + 1) * z4];
                let ax = &l.aux[t * 2 * z..(t + 1) * 2 * z];
                let eps = &l.eps[t * z..(t + 1) * z];
                let dz = &l.dx[d..d + z];
                let ag = &mut a_grad[aoff + t * 2 * z..aoff + (t + 1) * 2 * z];
                for r in 0..z {
                    let (mu_p, mu_q) = (hd[r], hd[2 * z + r]);
                    let (sq, ivp) = (ax[r], ax[z + r]);
                    let dm = (mu_p - mu_q) * ivp;
                    let ratio = sq * sq * ivp;
                    let dmu_q = dz[r] - ws * dm;
                    let dls_q = dz[r] * sq * eps[r] + ws * (ratio - 1.0);
                    l.dhead[r] = ws * dm * (1.0 - mu_p * mu_p);
                    l.dhead[z + r] = ws * (1.0 - ratio - dm * (mu_p - mu_q));
                    l.dhead[2 * z + r] = dmu_q * (1.0 - mu_q * mu_q);
                    l.dhead[3 * z + r] = dls_q;
                    ag[r] = l.dhead[2 * z + r];
                    ag[z + r] = dls_q;
                }
                matvec(&mut l.tmp, &l.w_head_t, &l.dhead, padded(d), z4);
                l.dd_prev.iter_mut().zip(&l.tmp).for_each(|(a, &v)| *a += v);
                std::mem::swap(&mut l.dd, &mut l.dd_prev);
                aoff += 2 * z * steps;
            }
        }
    }
}

/// [`recon_batch`] for exactly `N` columns (the default window): the same per-joint softmax,
/// KL(y || x) summed over joints and columns (returned) and gradient `scale (x - y)`, with every
/// row a fixed-width `[f32; N]` so no pass over the 286 rows pays a loop over the columns.
#[allow(clippy::too_many_arguments)]
fn recon_fixed<const N: usize>(
    offsets: &[usize],
    logits_t: &[f32],
    y_t: &[f32],
    y_log_y: &[f32],
    x_t: &mut [f32],
    g_t: &mut [f32],
    scale: f32,
) -> f64 {
    let row = |v: &[f32], r: usize| -> [f32; N] { v[r * N..(r + 1) * N].try_into().unwrap() };
    let mut cross = [0.0f32; N];
    let mut prod = [1.0f64; N];
    for w in offsets.windows(2) {
        let (a, b) = (w[0], w[1]);
        let mut m = row(logits_t, a);
        for r in a + 1..b {
            let l = row(logits_t, r);
            for i in 0..N {
                m[i] = if l[i] > m[i] { l[i] } else { m[i] };
            }
        }
        for r in a..b {
            let (l, y) = (row(logits_t, r), row(y_t, r));
            let x = &mut x_t[r * N..(r + 1) * N];
            for i in 0..N {
                let v = l[i] - m[i];
                x[i] = v;
                cross[i] += y[i] * v;
            }
        }
        f32::exp_in_place(&mut x_t[a * N..b * N]);
        let mut s = [0.0f32; N];
        for r in a..b {
            let x = row(x_t, r);
            for i in 0..N {
                s[i] += x[i];
            }
        }
        let mut inv = [0.0f32; N];
        for i in 0..N {
            prod[i] *= s[i] as f64;
            inv[i] = 1.0 / s[i];
        }
        for r in a..b {
            let y = row(y_t, r);
            let x = &mut x_t[r * N..(r + 1) * N];
            let g = &mut g_t[r * N..(r + 1) * N];
            for i in 0..N {
                x[i] *= inv[i];
                g[i] = scale * (x[i] - y[i]);
            }
        }
    }
    // Per column: KL = sum y log y - sum y (l - m) + sum_j log s_j (targets sum to 1 per joint).
    (0..N)
        .map(|i| y_log_y[i] as f64 - cross[i] as f64 + prod[i].ln())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::workspace::{GradMode, Workspace};
    use crate::NetworkConfig;
    use pvrnn_core::rng::fill_uniform;
    use pvrnn_core::{rng_from_seed, SoftmaxCode};

    /// The specialised window pass equals the workspace (`B = 1`, `T = W`) up to rounding (its
    /// products sum in another order): states, loss terms and the a-variable gradient, with the
    /// same noise, targets and start state.
    #[test]
    fn window_pass_matches_workspace() {
        for w in [7, 20] {
            window_pass_matches_workspace_at(w);
        }
    }

    fn window_pass_matches_workspace_at(w: usize) {
        let mut rng = rng_from_seed(5);
        let mut net =
            Network::<f32>::new(NetworkConfig::paper(0.01), SoftmaxCode::torobo(), &mut rng)
                .unwrap();
        net.config.layers[1].w = 0.3;
        let mut a = AVars::zeros(&net.config, 1, w);
        a.init(&net.config, &mut rng);
        let n_out = net.layout.n_out;
        let mut fifo = vec![0.0f32; w * n_out];
        let mut yly = vec![0.0f32; w];
        let head = 3;
        let mut ws = Workspace::new(&net, 1, w);
        for t in 0..w {
            let post: Vec<f64> = net
                .code
                .joints()
                .iter()
                .map(|j| j.min + (0.1 + 0.04 * t as f64) * (j.max - j.min))
                .collect();
            let slot = (head + t) % w;
            let col = &mut fifo[slot * n_out..(slot + 1) * n_out];
            net.code
                .encode(&post, col, &mut Default::default())
                .unwrap();
            yly[slot] = neg_entropy(col);
            ws.set_target(t, 0, col);
        }
        let mut s0 = GenState::zeros(&net);
        for k in 0..net.n_layers() {
            let mut h = vec![0.0f32; net.config.layers[k].d];
            fill_uniform(&mut rng, 0.8, &mut h);
            s0.set_h(k, &h);
            ws.set_initial_state(k, &h);
        }
        let mut pass = WindowPass::new(&net, w);
        pass.set_initial_state(&s0);
        ws.sample_noise(&mut rng);
        for k in 0..net.n_layers() {
            pass.layers[k].eps.copy_from_slice(ws.eps(k));
        }
        let lw = ws.forward(&net, &a);
        pass.set_targets(&fifo, &yly, head);
        let lp = pass.forward(&net, &a);
        assert!((lw - lp).abs() < 1e-5 * lw.abs(), "loss {lw} vs {lp}");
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
                assert!(close(ws.h(k, t), pass.h(k, t)), "h layer {k} step {t}");
                assert!(close(ws.d(k, t), pass.d(k, t)), "d layer {k} step {t}");
            }
        }
        let mut gw = vec![0.0f32; a.data.len()];
        let mut gp = vec![0.0f32; a.data.len()];
        ws.backward(&net, None, GradMode::AOnly, &mut [], &mut gw);
        pass.backward(&net, &mut gp);
        let scale = gw.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(scale > 1e-4);
        for (i, (x, y)) in gw.iter().zip(&gp).enumerate() {
            assert!((x - y).abs() <= 1e-4 * scale, "a_grad[{i}]: {x} vs {y}");
        }
    }
}
