//! Training on the ELBO (spec section 3): every epoch one full-batch forward/backward over all
//! sequences and one Adam step on all weights, biases and a-variables, on the batched
//! [`Workspace`].

pub mod workspace;

use crate::config::{ConfigError, NetworkConfig};
use crate::generate::generate_with_intention;
use crate::network::{AVars, Network};
use pvrnn_core::rng::{rng_from_seed, substream, SeededRng};
use pvrnn_core::softmax::{CodeError, EncodeStats};
use pvrnn_core::{Adam, AdamConfig, LossTerms, SoftmaxCode};
use serde::{Deserialize, Serialize};
use workspace::{GradMode, Workspace};

/// Training settings; the defaults are the paper's (spec section 3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Epochs to train (paper: 50,000).
    pub epochs: u64,
    /// Seed of initialisation and noise.
    pub seed: u64,
    /// Adam settings (NRL's: alpha 0.001, beta1 0.9, beta2 0.999, eps 1e-20).
    pub adam: AdamConfig,
    /// A log row every this many epochs (NRL: 100).
    pub log_every: u64,
    /// A checkpoint every this many epochs.
    pub checkpoint_every: u64,
    /// Posterior steps at the start of generation with an intention (spec: 3).
    pub posterior_steps: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            epochs: 50_000,
            seed: 1,
            adam: AdamConfig::default(),
            log_every: 100,
            checkpoint_every: 5_000,
            posterior_steps: 3,
        }
    }
}

impl TrainConfig {
    /// Checks every value; the error names the key as a training config file spells it
    /// (`train.epochs`, `train.adam.alpha`).
    pub fn check(&self) -> Result<(), ConfigError> {
        self.adam.check().map_err(|e| e.within("train"))?;
        for (key, v) in [
            ("train.epochs", self.epochs),
            ("train.log_every", self.log_every),
            ("train.checkpoint_every", self.checkpoint_every),
        ] {
            if v == 0 {
                return Err(ConfigError::new(key, v, "must be >= 1"));
            }
        }
        Ok(())
    }
}

/// Errors setting up training.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// No sequences or sequences of different lengths or joint counts.
    #[error("training data: {0}")]
    Data(String),
    /// A posture could not be encoded.
    #[error("training data, sequence {seq}, step {step}: {source}")]
    Encode {
        /// The sequence (0-based).
        seq: usize,
        /// The step (0-based).
        step: usize,
        /// The cause.
        source: CodeError,
    },
    /// A configuration value is out of range: a `train.*` or `network.*` key.
    #[error("{0}")]
    ConfigValue(#[from] ConfigError),
    /// A checkpoint does not fit this trainer.
    #[error("checkpoint does not match: {0}")]
    Checkpoint(String),
}

/// Everything needed to resume training exactly where it stopped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainerState {
    /// Epochs done.
    pub epoch: u64,
    /// Weights and biases.
    pub params: Vec<f32>,
    /// a-variables.
    pub a: Vec<f32>,
    /// Adam state of the weights.
    pub adam_w: Adam<f32>,
    /// Adam state of the a-variables.
    pub adam_a: Adam<f32>,
    /// The noise generator, mid-stream.
    pub rng: SeededRng,
}

/// A training run in memory: the model, its a-variables, optimiser state and workspace.
pub struct Trainer {
    /// The network being trained.
    pub net: Network<f32>,
    /// a-variables of the training sequences.
    pub a: AVars<f32>,
    /// Training settings.
    pub config: TrainConfig,
    /// Epochs done.
    pub epoch: u64,
    /// The recorded postures, per sequence row-major `steps x J` (rad).
    pub postures: Vec<Vec<f64>>,
    ws: Workspace<f32>,
    grad: Vec<f32>,
    a_grad: Vec<f32>,
    adam_w: Adam<f32>,
    adam_a: Adam<f32>,
    rng: SeededRng,
    /// Clamped angles seen while encoding the data.
    pub encode_stats: EncodeStats,
}

impl Trainer {
    /// Sets up training of a fresh network on `postures` (each `steps x J` row-major, radians).
    pub fn new(
        net_config: NetworkConfig,
        code: SoftmaxCode,
        postures: Vec<Vec<f64>>,
        config: TrainConfig,
    ) -> Result<Self, TrainError> {
        config.check()?;
        net_config.validate().map_err(|e| e.within("network"))?;
        let j = code.n_joints();
        if postures.is_empty() {
            return Err(TrainError::Data("no sequences".into()));
        }
        if let Some((i, p)) = postures
            .iter()
            .enumerate()
            .find(|(_, p)| p.is_empty() || p.len() % j != 0)
        {
            return Err(TrainError::Data(format!(
                "sequence {i} has {} values, not a positive multiple of {j} joints",
                p.len()
            )));
        }
        let steps = postures[0].len() / j;
        if let Some((i, p)) = postures
            .iter()
            .enumerate()
            .find(|(_, p)| p.len() != steps * j)
        {
            return Err(TrainError::Data(format!(
                "sequence {i} has {} steps, sequence 0 has {steps}",
                p.len() / j
            )));
        }
        let seqs = postures.len();
        let mut rng = rng_from_seed(config.seed);
        let net = Network::new(net_config, code, &mut rng).map_err(|e| e.within("network"))?;
        let mut a = AVars::zeros(net.config(), seqs, steps);
        a.init(net.config(), &mut rng);
        let mut ws = Workspace::new(&net, seqs, steps);
        let mut y = vec![0.0f32; net.code().n_units()];
        let mut encode_stats = EncodeStats::default();
        for (b, p) in postures.iter().enumerate() {
            for t in 0..steps {
                net.code()
                    .encode(&p[t * j..(t + 1) * j], &mut y, &mut encode_stats)
                    .map_err(|source| TrainError::Encode {
                        seq: b,
                        step: t,
                        source,
                    })?;
                ws.set_target(t, b, &y);
            }
        }
        let grad = vec![0.0; net.layout().len];
        let a_grad = vec![0.0; a.data.len()];
        let adam_w = Adam::new(config.adam, net.params().len());
        let adam_a = Adam::new(config.adam, a.data.len());
        Ok(Self {
            net,
            a,
            config,
            epoch: 0,
            postures,
            ws,
            grad,
            a_grad,
            adam_w,
            adam_a,
            rng,
            encode_stats,
        })
    }

    /// One epoch: fresh noise, forward, backward, one Adam step. Returns the loss before the step.
    pub fn epoch(&mut self) -> f64 {
        self.ws.sample_noise(&mut self.rng);
        let loss = self.ws.forward(&self.net, &self.a);
        self.ws.backward(
            &self.net,
            None,
            GradMode::All,
            &mut self.grad,
            &mut self.a_grad,
        );
        self.adam_w.begin_step();
        self.adam_w.update(0, self.net.params_mut(), &self.grad);
        self.adam_a.begin_step();
        self.adam_a.update(0, &mut self.a.data, &self.a_grad);
        self.epoch += 1;
        loss
    }

    /// Loss terms of the last epoch's forward pass.
    pub fn terms(&self) -> LossTerms {
        self.ws.terms(&self.net)
    }

    /// Closed-loop generation error: the mean over sequences and steps of the per-step MSE
    /// (rad^2, mean over joints) between the posture generated with each sequence's intention
    /// and the recorded one. The noise comes from `seed`, not from the training stream.
    pub fn generation_error(&self, seed: u64) -> f64 {
        let j = self.net.code().n_joints();
        let steps = self.a.layout.steps;
        let mut total = 0.0;
        for (b, rec) in self.postures.iter().enumerate() {
            let mut rng = substream(seed, b as u64);
            let g = generate_with_intention(
                &self.net,
                &self.a,
                b,
                steps,
                self.config.posterior_steps,
                &mut rng,
            );
            total += g
                .theta
                .iter()
                .zip(rec)
                .map(|(x, y)| (x - y) * (x - y))
                .sum::<f64>()
                / (steps * j) as f64;
        }
        total / self.postures.len() as f64
    }

    /// A snapshot to resume from.
    pub fn state(&self) -> TrainerState {
        TrainerState {
            epoch: self.epoch,
            params: self.net.params().to_vec(),
            a: self.a.data.clone(),
            adam_w: self.adam_w.clone(),
            adam_a: self.adam_a.clone(),
            rng: self.rng.clone(),
        }
    }

    /// Restores a snapshot taken from a trainer with the same configuration and data.
    pub fn restore(&mut self, s: TrainerState) -> Result<(), TrainError> {
        let check = |what: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(TrainError::Checkpoint(format!(
                    "{what}: {got} values, this run has {want}"
                )))
            }
        };
        check("parameters", s.params.len(), self.net.params().len())?;
        check("a-variables", s.a.len(), self.a.data.len())?;
        check(
            "Adam moments (weights)",
            s.adam_w.m.len(),
            self.net.params().len(),
        )?;
        check(
            "Adam moments (a-variables)",
            s.adam_a.m.len(),
            self.a.data.len(),
        )?;
        if s.epoch > self.config.epochs {
            return Err(TrainError::Checkpoint(format!(
                "checkpoint is at epoch {}, past the configured {}",
                s.epoch, self.config.epochs
            )));
        }
        self.epoch = s.epoch;
        self.net.params_mut().copy_from_slice(&s.params);
        self.a.data = s.a;
        self.adam_w = s.adam_w;
        self.adam_a = s.adam_a;
        self.rng = s.rng;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_errors_name_the_key() {
        let c = TrainConfig {
            log_every: 0,
            ..TrainConfig::default()
        };
        assert_eq!(
            c.check().unwrap_err(),
            ConfigError::new("train.log_every", 0, "must be >= 1")
        );
        assert_eq!(
            c.check().unwrap_err().to_string(),
            "`train.log_every` = 0: must be >= 1"
        );
        let mut c = TrainConfig::default();
        c.adam.alpha = -1.0;
        assert_eq!(
            c.check().unwrap_err(),
            ConfigError::new("train.adam.alpha", -1, "must be > 0")
        );
        assert_eq!(
            c.check().unwrap_err().to_string(),
            "`train.adam.alpha` = -1: must be > 0"
        );
        assert!(TrainConfig::default().check().is_ok());
        let mut net = NetworkConfig::paper(0.01);
        net.layers[0].d = 0;
        let code = SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap();
        let e = Trainer::new(net, code, data(12, 4), TrainConfig::default())
            .err()
            .unwrap();
        assert!(matches!(e, TrainError::ConfigValue(_)), "{e:?}");
        assert_eq!(
            e.to_string(),
            "`network.layers[0].d` = 0: must be in 1..=100000"
        );
    }

    fn data(j: usize, steps: usize) -> Vec<Vec<f64>> {
        (0..2)
            .map(|s| {
                (0..steps * j)
                    .map(|i| {
                        let (t, jj) = ((i / j) as f64, (i % j) as f64);
                        0.3 * (0.4 * t + jj + s as f64 * 1.7).sin() + 0.5
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn loss_falls_and_resume_is_exact() {
        let code = SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap();
        let cfg = TrainConfig {
            epochs: 60,
            ..Default::default()
        };
        let mut a = Trainer::new(
            NetworkConfig::paper(0.01),
            code.clone(),
            data(12, 10),
            cfg.clone(),
        )
        .unwrap();
        let first_loss = a.epoch();
        let first_recon = a.terms().recon;
        for _ in 0..29 {
            a.epoch();
        }
        let snap = a.state();
        for _ in 0..30 {
            a.epoch();
        }
        let (last_loss, last_recon) = (a.terms().total, a.terms().recon);
        eprintln!("epoch 1: loss {first_loss}, recon {first_recon}; epoch 60: loss {last_loss}, recon {last_recon}");
        assert!(
            last_recon < 0.9 * first_recon,
            "recon did not fall: {first_recon} -> {last_recon}"
        );
        assert!(
            last_loss < first_loss,
            "loss did not fall: {first_loss} -> {last_loss}"
        );
        let mut b = Trainer::new(NetworkConfig::paper(0.01), code, data(12, 10), cfg).unwrap();
        b.restore(snap).unwrap();
        for _ in 0..30 {
            b.epoch();
        }
        assert_eq!(a.net.params(), b.net.params());
        assert_eq!(a.a.data, b.a.data);
        assert_eq!(a.epoch, 60);
        assert!(a.generation_error(5).is_finite());
    }

    #[test]
    fn bad_data_is_rejected() {
        let code = SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap();
        let cfg = TrainConfig::default();
        let e = Trainer::new(
            NetworkConfig::paper(0.01),
            code.clone(),
            vec![],
            cfg.clone(),
        );
        assert_eq!(e.err().unwrap().to_string(), "training data: no sequences");
        let mut d = data(12, 10);
        d[1].truncate(12 * 9);
        let e = Trainer::new(NetworkConfig::paper(0.01), code.clone(), d, cfg.clone());
        assert_eq!(
            e.err().unwrap().to_string(),
            "training data: sequence 1 has 9 steps, sequence 0 has 10"
        );
        let mut d = data(12, 10);
        d[0][12 * 3 + 2] = f64::NAN;
        let e = Trainer::new(NetworkConfig::paper(0.01), code, d, cfg);
        assert_eq!(
            e.err().unwrap().to_string(),
            "training data, sequence 0, step 3: joint 'left_arm/joint_3': angle NaN is not finite"
        );
    }
}
