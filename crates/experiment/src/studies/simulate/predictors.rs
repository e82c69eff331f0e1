//! The two regression-time predictors of compliance of `docs/fidelity-plan.md` section 7
//! (issue 23 section 3), measured on one trained model: the prior's sigma where the evidence
//! changes and the size of the regression's a-updates over the first window after the change.

use super::config::EVIDENCE;
use super::runs::playback_posture;
use crate::error::Error;
use mtrnn_cells::model_file::Model;
use mtrnn_cells::regress::{Regressor, RegressorConfig};
use mtrnn_cells::Generator;

/// What [`window_predictors`] measures on one run.
#[derive(Clone, Debug, PartialEq)]
pub struct WindowPredictors {
    /// Per layer (Low first), the mean over units of the prior's sigma (Eq. 4,
    /// `Generator::prior_at`) at the window-end state of the first call given the new
    /// evidence (call `preroll + 1`).
    pub sigma_p: Vec<f64>,
    /// The mean over the `W` calls `preroll + 1 ..= preroll + W` of the mean absolute change
    /// of the window's a-variables by the call's regression (the best iteration's against the
    /// values the call started from); 0 for a call that did not regress.
    pub a_update: f64,
}

/// Runs the regressor of `model` configured by `cfg` (intention and seed included) for
/// `preroll + W` calls on [`playback_posture`]`(n, own, evidence, preroll)` and measures
/// [`WindowPredictors`]. `preroll` must be at least the window (`W`), so that the window is
/// full when the evidence changes.
pub fn window_predictors(
    model: &Model,
    own: &[f64],
    evidence: &[f64],
    preroll: usize,
    cfg: &RegressorConfig,
) -> Result<WindowPredictors, Error> {
    let w = cfg.window;
    if preroll < w {
        return Err(Error::value(
            "preroll",
            format!("{preroll}: the window ({w}) must be full when the evidence changes"),
        ));
    }
    let j = model.net.code().n_joints();
    let mut reg = Regressor::new(&model.net, &model.a, cfg.clone())?;
    let mut gen = Generator::new(&model.net);
    let mut a0 = vec![0.0f32; reg.window_a().data.len()];
    let mut sigma_p = Vec::new();
    let mut a_update = 0.0;
    for n in 1..=preroll + w {
        a0.copy_from_slice(&reg.window_a().data);
        let (regressed, d) = {
            let out = reg.step(playback_posture(n, own, evidence, preroll, j))?;
            (
                out.regressed,
                (n == preroll + 1).then(|| out.d_window_end.clone()),
            )
        };
        if let Some(d) = d {
            let prior = gen.prior_at(&model.net, &d);
            sigma_p = prior
                .sigma
                .iter()
                .map(|s| s.iter().sum::<f64>() / s.len().max(1) as f64)
                .collect();
        }
        if n > preroll && regressed {
            let best = reg.best_a();
            let sum: f64 = best
                .iter()
                .zip(&a0)
                .map(|(b, a)| f64::from((b - a).abs()))
                .sum();
            a_update += sum / best.len().max(1) as f64;
        }
    }
    Ok(WindowPredictors {
        sigma_p,
        a_update: a_update / w as f64,
    })
}

/// [`window_predictors`] averaged over the (intention, evidence) `pairs` (indices into
/// [`EVIDENCE`], e.g. [`super::Intentions::pairs`]) and the regression seeds `seeds`;
/// `recorded` holds the model's recordings in [`EVIDENCE`] order.
pub fn model_predictors(
    model: &Model,
    recorded: &[Vec<f64>],
    pairs: &[(usize, usize)],
    preroll: usize,
    seeds: std::ops::Range<u64>,
    base: &RegressorConfig,
) -> Result<WindowPredictors, Error> {
    let mut sum = WindowPredictors {
        sigma_p: vec![0.0; model.net.n_layers()],
        a_update: 0.0,
    };
    let mut n = 0usize;
    for &(i, h) in pairs {
        let label = EVIDENCE[i];
        let intention = model
            .labels
            .iter()
            .position(|l| l == label)
            .ok_or_else(|| Error::value("intention", format!("'{label}' not trained")))?;
        for seed in seeds.clone() {
            let cfg = RegressorConfig {
                intention,
                seed,
                ..base.clone()
            };
            let p = window_predictors(model, &recorded[i], &recorded[h], preroll, &cfg)?;
            sum.sigma_p
                .iter_mut()
                .zip(&p.sigma_p)
                .for_each(|(s, v)| *s += v);
            sum.a_update += p.a_update;
            n += 1;
        }
    }
    let n = n.max(1) as f64;
    sum.sigma_p.iter_mut().for_each(|s| *s /= n);
    sum.a_update /= n;
    Ok(sum)
}
