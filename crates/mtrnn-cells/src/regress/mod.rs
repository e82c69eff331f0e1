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
//! The window's forward and backward pass is `window::WindowPass`: the crate's one layer loop
//! on one sequence with frozen weights (checked against [`crate::Workspace`], and in `f64`
//! against finite differences, in its unit tests), of the spec's variant or the model's own
//! ([`ErPass`]); one Adam loop regresses either.

mod window;

use crate::config::{ALayout, ConfigError, GradientMode, PriorMode};
use crate::generate::{GenState, Generator, Source};
use crate::network::{AVars, Network};
use pvrnn_core::loss::neg_entropy;
use pvrnn_core::rng::{rng_from_seed, SeededRng};
use pvrnn_core::softmax::{CodeError, EncodeStats};
use pvrnn_core::{Adam, AdamConfig};
use serde::{Deserialize, Serialize};
use window::WindowPass;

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
    /// Open-loop burn-in (issue 23 section 4; default 0, none): calls `1..=burn_in` only
    /// generate, as the calls before a full window do (the intention's posterior for the first
    /// `posterior_steps` steps, then the prior); their postures are checked and discarded. Call
    /// `burn_in + 1`'s posture is the start posture, so the first window holds the targets of
    /// network steps `burn_in + 1 ..= burn_in + W` and is regressed from the open-loop state
    /// after step `burn_in` (zero a), instead of from the zero state. Left out of the
    /// serialised config while 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub burn_in: usize,
    /// Freeze the first window's first a-slot (issue 23 section 4; default off): during the
    /// first regressing call (all its iterations) the a-variables of window step 1, every
    /// layer's mean and log-sigma part, get no update and stay at their initial 0. The window
    /// slides at the end of every regressing call, so this is also "the first window until it
    /// first slides"; the slot then leaves the window. Left out of the serialised config while
    /// off.
    #[serde(skip_serializing_if = "is_false")]
    pub freeze_first_slot: bool,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

fn is_false(v: &bool) -> bool {
    !*v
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
            burn_in: 0,
            freeze_first_slot: false,
        }
    }
}

/// Errors of building or stepping a [`Regressor`].
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RegressError {
    /// A configuration value is out of range; names the key and the value.
    #[error("regressor config: {0}")]
    Config(#[from] ConfigError),
    /// The intention's a-variables do not belong to the network.
    #[error("regressor: intention a-variables: {0}")]
    AVars(String),
    /// A measured posture was rejected (wrong length or not finite); the state is unchanged.
    #[error("regressor: measured posture rejected: {0}")]
    Posture(#[from] CodeError),
}

impl RegressorConfig {
    /// Checks the values that do not depend on a model (`window`, `iterations`, `w`, `adam`,
    /// `posterior_steps` <= `window`: from the call that fills the window on, every step is
    /// regressed, so later posterior steps are never used); the error names the key. What a
    /// config file is checked with when it is read.
    pub fn check(&self) -> Result<(), ConfigError> {
        if self.window == 0 || self.window > 100_000 {
            return Err(ConfigError::new(
                "window",
                self.window,
                "must be in 1..=100000",
            ));
        }
        if self.iterations == 0 || self.iterations > 100_000 {
            return Err(ConfigError::new(
                "iterations",
                self.iterations,
                "must be in 1..=100000",
            ));
        }
        if !(self.w.is_finite() && self.w >= 0.0) {
            return Err(ConfigError::new("w", self.w, "must be finite and >= 0"));
        }
        self.adam.check()?;
        if self.burn_in > 100_000 {
            return Err(ConfigError::new(
                "burn_in",
                self.burn_in,
                "must be in 0..=100000",
            ));
        }
        if self.posterior_steps > self.window {
            return Err(ConfigError::new(
                "posterior_steps",
                format!("{} (window = {})", self.posterior_steps, self.window),
                "must be <= window (steps from the full window on are regressed, so later \
                 posterior steps are never used)",
            ));
        }
        Ok(())
    }

    /// Checks every value ([`RegressorConfig::check`]) and those that depend on the model
    /// against the intention's a-variables `a`; the error names the key.
    pub fn validate(&self, a: &AVars<f32>) -> Result<(), RegressError> {
        let bad = |key, value: String, why| Err(ConfigError::new(key, value, why).into());
        self.check()?;
        if self.intention >= a.layout.seqs {
            let value = format!(
                "{} (the model has {} training sequences)",
                self.intention, a.layout.seqs
            );
            return bad(
                "intention",
                value,
                "must be < the number of training sequences",
            );
        }
        if self.posterior_steps > a.layout.steps {
            let value = format!(
                "{} (the training sequences have {} steps)",
                self.posterior_steps, a.layout.steps
            );
            return bad("posterior_steps", value, "must be <= the training steps");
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
    /// The window pass of the variant [`RegressorConfig::pass`] names.
    pass: WindowPass<f32>,
    /// The meta-prior of every layer during regression (`config.w`).
    w_er: Vec<f64>,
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
    /// Regressing calls so far (the first one is the frozen slot's, [`RegressorConfig::freeze_first_slot`]).
    regressions: u64,
    encode_stats: EncodeStats,
    out: StepOutput,
}

/// The states of `pass` after window step `t` (0 = the window's start state) into `dst`.
fn copy_state(dst: &mut GenState<f32>, pass: &WindowPass<f32>, t: usize) {
    for k in 0..dst.h.len() {
        dst.h[k].copy_from_slice(pass.h(k, t));
        dst.d[k].copy_from_slice(pass.d(k, t));
    }
}

fn copy_gen_state(dst: &mut GenState<f32>, src: &GenState<f32>) {
    for (d, s) in dst
        .h
        .iter_mut()
        .zip(&src.h)
        .chain(dst.d.iter_mut().zip(&src.d))
    {
        d.copy_from_slice(s);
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
        if a_train.layout != ALayout::new(net.config(), a_train.layout.seqs, a_train.layout.steps)
            || a_train.data.len() != a_train.layout.len
        {
            return Err(RegressError::AVars(
                "layout does not match the network's layers".into(),
            ));
        }
        config.validate(a_train)?;
        let config_w = config.w;
        let net = net.clone();
        let w = config.window;
        let variant = match config.pass {
            ErPass::Spec => (PriorMode::SamePath, GradientMode::Exact),
            ErPass::Model => (net.config().prior, net.config().gradient),
        };
        let pass = WindowPass::new(&net, w, variant);
        let a_win = AVars::zeros(net.config(), 1, w);
        let na = a_win.data.len();
        let gen = Generator::new(&net);
        let zero = GenState::zeros(&net);
        let n_out = net.layout().n_out;
        let nl = net.n_layers();
        let d_like: Vec<Vec<f64>> = net.config().layers.iter().map(|l| vec![0.0; l.d]).collect();
        let out = StepOutput {
            step: 0,
            theta_net: vec![0.0; net.code().n_joints()],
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
            w_er: vec![config_w; nl],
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
            regressions: 0,
            encode_stats: EncodeStats::default(),
            zs: net.config().layers.iter().map(|l| l.z).collect(),
            out,
            net,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &RegressorConfig {
        &self.config
    }

    /// The trained network, unchanged: the regression's meta-prior [`RegressorConfig::w`] is an
    /// argument of every window pass, not written into the network.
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

    /// The posterior state the next window is regressed from (`s0`): zero until the first
    /// regression, or the open-loop state after the burn-in ([`RegressorConfig::burn_in`]).
    pub fn window_start(&self) -> &GenState<f32> {
        &self.s0
    }

    /// The best iteration's a-variables of the last regressing call, before the slide (the
    /// layout of [`Regressor::window_a`]; zeros before the first regression).
    pub fn best_a(&self) -> &[f32] {
        &self.a_best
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
        self.regressions = 0;
        self.encode_stats = EncodeStats::default();
    }

    /// One network step: takes the newest measured posture `theta_hat` (rad, one per coded
    /// joint), regresses the window once it is full, and returns `theta_net` and diagnostics.
    /// A posture of the wrong length or with a non-finite angle is rejected and changes nothing.
    pub fn step(&mut self, theta_hat: &[f64]) -> Result<&StepOutput, RegressError> {
        self.net.code().check_posture(theta_hat)?;
        self.calls += 1;
        let burn_in = self.config.burn_in as u64;
        if self.calls > burn_in + 1 {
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
        if self.calls == burn_in && burn_in > 0 {
            // the burn-in's end state opens the first window
            copy_gen_state(&mut self.s0, &self.gen_state);
        }
        Ok(&self.out)
    }

    /// Encodes `theta_hat` (already checked) into the FIFO, dropping the oldest when full.
    fn push(&mut self, theta_hat: &[f64]) {
        let (w, n_out) = (self.config.window, self.net.layout().n_out);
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
            .code()
            .encode(theta_hat, col, &mut self.encode_stats)
            .expect("posture checked before");
        self.y_log_y[slot] = neg_entropy(col);
    }

    /// Steps 3-5 of spec section 4 on the full window; leaves the best window-end state in
    /// `best_end`.
    fn regress(&mut self) {
        self.regressions += 1;
        self.iterate();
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

    /// The iterations of step 4 (spec section 4): Adam on the window's a-variables, keeping
    /// the best iteration's.
    fn iterate(&mut self) {
        let w = self.config.window;
        self.pass.set_initial_state(&self.s0);
        self.pass
            .set_targets(&self.fifo, &self.y_log_y, self.fifo_head);
        let mut best = f64::INFINITY;
        let e_max = self.config.iterations;
        for e in 0..e_max {
            self.pass.sample_noise(&mut self.rng);
            let loss = self.pass.forward(&self.net, &self.a_win, &self.w_er);
            self.track(e, loss, &mut best);
            if loss < best || e == 0 {
                best = loss;
                self.a_best.copy_from_slice(&self.a_win.data);
                copy_state(&mut self.best_end, &self.pass, w);
                copy_state(&mut self.best_first, &self.pass, 1);
                self.record_terms();
            }
            self.pass.backward(&self.net, &self.w_er, &mut self.a_grad);
            self.freeze_slot();
            self.adam.begin_step();
            self.adam.update(0, &mut self.a_win.data, &self.a_grad);
        }
        self.out.loss = best;
    }

    /// [`RegressorConfig::freeze_first_slot`]: in the first regressing call, zeroes the gradient
    /// of window slot 1 in every layer, so Adam's moments and the slot's a stay exactly 0.
    fn freeze_slot(&mut self) {
        if !(self.config.freeze_first_slot && self.regressions == 1) {
            return;
        }
        let a = &self.a_win.layout;
        for (k, &z) in self.zs.iter().enumerate() {
            let off = a.offsets[k];
            self.a_grad[off..off + 2 * z]
                .iter_mut()
                .for_each(|g| *g = 0.0);
        }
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
        let z_total = self.net.config().z_total() as f64;
        for (k, w) in self.w_er.iter().enumerate() {
            self.out.kl[k] = kl_sums[k];
            self.out.kl_weighted[k] = w * kl_sums[k] / z_total;
        }
        self.out.recon = recon_sum / self.net.code().n_joints() as f64;
    }
}
