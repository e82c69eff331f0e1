//! Training the observer: the standardisation, Glorot initialisation and full-batch Adam on
//! the primitives' rows plus fresh noisy copies every epoch, and the train/test split.

use pvrnn_core::{Adam, AdamConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::kernels::{glorot, Batch, Workspace};
use super::{Observer, ObserverConfig, ObserverError, ObserverReport, MAX_CLASSES, MAX_INPUTS};
use crate::data::dataset::Dataset;

impl Observer {
    /// The untrained network [`Observer::train`] starts from: standardisation from the training
    /// rows of `ds`, Glorot-uniform weights and zero biases from `cfg.seed`.
    pub fn initialise(ds: &Dataset, cfg: &ObserverConfig) -> Result<Observer, ObserverError> {
        cfg.validate()?;
        let split = Split::new(ds, cfg)?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        Ok(Self::init_from(&split, cfg, &mut rng))
    }

    fn init_from(split: &Split, cfg: &ObserverConfig, rng: &mut ChaCha8Rng) -> Observer {
        let n_in = split.n_in;
        let n_train = split.train.len() as f64;
        let mut input_mean = vec![0.0; n_in];
        for (_, row) in &split.train {
            for (m, x) in input_mean.iter_mut().zip(*row) {
                *m += x / n_train;
            }
        }
        let mut var = vec![0.0; n_in];
        for (_, row) in &split.train {
            for ((v, x), m) in var.iter_mut().zip(*row).zip(&input_mean) {
                *v += (x - m) * (x - m) / n_train;
            }
        }
        let input_scale = var
            .iter()
            .map(|v| v.sqrt().max(cfg.min_input_sd_rad))
            .collect();
        let (h1, h2, c) = (cfg.hidden1, cfg.hidden2, split.labels.len());
        let w1 = glorot(rng, h1, n_in);
        let w2 = glorot(rng, h2, h1);
        let w3 = glorot(rng, c, h2);
        Observer {
            labels: split.labels.clone(),
            input_mean,
            input_scale,
            hidden1: h1,
            hidden2: h2,
            w1,
            b1: vec![0.0; h1],
            w2,
            b2: vec![0.0; h2],
            w3,
            b3: vec![0.0; c],
            config: cfg.clone(),
        }
    }

    /// Trains an observer on the rows of every sequence of `ds` (class = sequence label) and
    /// reports its accuracy on the held-out test set (see [`ObserverConfig`]).
    pub fn train(
        ds: &Dataset,
        cfg: &ObserverConfig,
    ) -> Result<(Observer, ObserverReport), ObserverError> {
        cfg.validate()?;
        let split = Split::new(ds, cfg)?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let mut obs = Self::init_from(&split, cfg, &mut rng);
        let n_in = split.n_in;
        let n_exact = split.train.len();
        let rows = n_exact * (1 + cfg.augment_copies);
        let mut batch = Batch {
            x: vec![0.0; rows * n_in],
            class: Vec::with_capacity(rows),
        };
        for copy in 0..=cfg.augment_copies {
            for (r, (class, theta)) in split.train.iter().enumerate() {
                batch.class.push(*class);
                let at = (copy * n_exact + r) * n_in;
                obs.standardise(theta, &mut batch.x[at..at + n_in]);
            }
        }
        let exact = Batch {
            x: batch.x[..n_exact * n_in].to_vec(),
            class: batch.class[..n_exact].to_vec(),
        };
        let noise_scaled: Vec<f64> = obs
            .input_scale
            .iter()
            .map(|s| cfg.train_noise_sd_rad / s)
            .collect();
        let mut ws = Workspace::new(&obs, rows);
        let sizes = obs.parameters().map(|p| p.len());
        let mut adam = Adam::<f64>::new(
            AdamConfig {
                alpha: cfg.learning_rate,
                beta1: 0.9,
                beta2: 0.999,
                eps: 1e-8,
            },
            sizes.iter().sum(),
        );
        for epoch in 1..=cfg.epochs {
            let (clean, noisy) = batch.x.split_at_mut(n_exact * n_in);
            for (i, x) in noisy.iter_mut().enumerate() {
                let z: f64 = rng.sample(StandardNormal);
                *x = clean[i % (n_exact * n_in)] + noise_scaled[i % n_in] * z;
            }
            let loss = obs.backprop(&batch, &mut ws, true);
            if !loss.is_finite() {
                return Err(ObserverError::Diverged { epoch, loss });
            }
            adam.begin_step();
            let mut offset = 0;
            for (p, g) in obs.parameters_mut().into_iter().zip(&ws.grad) {
                adam.update(offset, p, g);
                offset += p.len();
            }
        }
        let mut ws_exact = Workspace::new(&obs, n_exact);
        let final_loss = obs.backprop(&exact, &mut ws_exact, false);
        if !final_loss.is_finite() {
            return Err(ObserverError::Diverged {
                epoch: cfg.epochs,
                loss: final_loss,
            });
        }
        let train_correct = split
            .train
            .iter()
            .filter(|(c, theta)| obs.classify_unchecked(theta) == *c)
            .count();
        let n_classes = obs.labels.len();
        let mut confusion = vec![vec![0usize; n_classes]; n_classes];
        let mut test_rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x7e57_0b5e_7e57_0b5e);
        let test_rows: Vec<&(usize, &[f64])> = if cfg.holdout_every > 0 {
            split.test.iter().collect()
        } else {
            split.train.iter().collect()
        };
        let mut noisy = vec![0.0; n_in];
        let mut n_test = 0;
        for (class, theta) in test_rows {
            if cfg.holdout_every > 0 {
                confusion[*class][obs.classify_unchecked(theta)] += 1;
                n_test += 1;
            }
            for _ in 0..cfg.test_copies {
                for (y, x) in noisy.iter_mut().zip(*theta) {
                    let z: f64 = test_rng.sample(StandardNormal);
                    *y = x + cfg.test_noise_sd_rad * z;
                }
                confusion[*class][obs.classify_unchecked(&noisy)] += 1;
                n_test += 1;
            }
        }
        let test_correct: usize = (0..n_classes).map(|k| confusion[k][k]).sum();
        let report = ObserverReport {
            train_accuracy: train_correct as f64 / n_exact as f64,
            test_accuracy: test_correct as f64 / n_test as f64,
            confusion,
            final_loss,
            epochs: cfg.epochs,
            n_train: n_exact,
            n_test,
        };
        Ok((obs, report))
    }
}

/// The data set's rows split into training and test rows, with class indices.
pub(super) struct Split<'a> {
    labels: Vec<String>,
    n_in: usize,
    train: Vec<(usize, &'a [f64])>,
    test: Vec<(usize, &'a [f64])>,
}

impl<'a> Split<'a> {
    fn new(ds: &'a Dataset, cfg: &ObserverConfig) -> Result<Self, ObserverError> {
        let err = |reason: String| ObserverError::Dataset {
            dataset: ds
                .dir()
                .map_or("(in memory)".to_owned(), |d| d.display().to_string()),
            reason,
        };
        let n_in = ds.n_joints();
        if !(1..=MAX_INPUTS).contains(&n_in) {
            return Err(err(format!("{n_in} joints, expected 1..={MAX_INPUTS}")));
        }
        let mut labels: Vec<String> = Vec::new();
        let mut split = Split {
            labels: Vec::new(),
            n_in,
            train: Vec::new(),
            test: Vec::new(),
        };
        for seq in &ds.sequences {
            let class = match labels.iter().position(|l| *l == seq.label) {
                Some(k) => k,
                None => {
                    labels.push(seq.label.clone());
                    labels.len() - 1
                }
            };
            for (t, row) in seq.rows().enumerate() {
                if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                    return Err(err(format!(
                        "sequence {} step {t} joint {j} is {}",
                        seq.label, row[j]
                    )));
                }
                let held = cfg.holdout_every > 0 && t % cfg.holdout_every == cfg.holdout_every - 1;
                if held {
                    split.test.push((class, row));
                } else {
                    split.train.push((class, row));
                }
            }
        }
        if !(2..=MAX_CLASSES).contains(&labels.len()) {
            return Err(err(format!(
                "{} distinct label(s), expected 2..={MAX_CLASSES}",
                labels.len()
            )));
        }
        for (k, l) in labels.iter().enumerate() {
            if !split.train.iter().any(|(c, _)| *c == k) {
                return Err(err(format!("label {l} has no training rows")));
            }
            if cfg.holdout_every > 0 && !split.test.iter().any(|(c, _)| *c == k) {
                return Err(err(format!(
                    "label {l} has no held-out rows (sequence shorter than holdout_every = {})",
                    cfg.holdout_every
                )));
            }
        }
        split.labels = labels;
        Ok(split)
    }
}
