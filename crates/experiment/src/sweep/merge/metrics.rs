//! The metrics of a job's results (the headline ones, the table of every metric) and the
//! formatting of values in the tables.

use std::path::Path;

use crate::analysis::stats::median;
use crate::sweep::jobs::SimResults;
use crate::sweep::SweepError;

/// The headline metrics: summarised in `summary.md` and drawn in the figures, when present.
pub const HEADLINE: [(&str, &str); 11] = [
    ("train.recon", "final recon"),
    ("train.kl", "final KL (sum over layers)"),
    ("train.gen_mse", "generation MSE (rad^2)"),
    ("sim.p_i_after", "sim p(I) after preroll"),
    ("sim.switch_frac", "sim switch fraction"),
    ("sim.latency", "sim switch latency (steps)"),
    ("protocol.sim.p_i", "Table II Simulation p(I)"),
    ("protocol.sim.p_b", "Table II Simulation p(B)"),
    ("protocol.human.p_i", "Table II trials p(I)"),
    ("protocol.human.p_b", "Table II trials p(B)"),
    ("protocol.human.effort", "Table III effort (N m)"),
];

pub(super) fn io(p: &Path, e: impl std::fmt::Display) -> SweepError {
    SweepError::Io {
        path: p.to_path_buf(),
        message: e.to_string(),
    }
}

/// A value as a table field: shortest round-trip text, empty when undefined.
pub(super) fn field(v: f64) -> String {
    if v.is_finite() {
        v.to_string()
    } else {
        String::new()
    }
}

/// The metrics of one job's results, in a fixed order: `train.*` (the training's last log
/// row), `sim.*` (the simulation study; per transition `sim.XY.*`), `protocol.sim.*` (the
/// Simulation row), `protocol.trialT.*` and `protocol.human.*` (the trials with the simulated
/// human: Table II p(I), p(B); Table III effort). Undefined values are NaN.
pub fn job_metrics(r: &SimResults) -> Vec<(String, f64)> {
    let mut m: Vec<(String, f64)> = Vec::new();
    let mut push = |k: &str, v: f64| m.push((k.to_string(), v));
    if let Some(t) = &r.train_final {
        push("train.epoch", t.epoch as f64);
        push("train.recon", t.recon);
        push("train.kl", t.kl.iter().sum());
        push("train.loss", t.loss);
        push("train.gen_mse", t.gen_mse);
    }
    push("sim.p_i", r.p_i);
    push("sim.p_i_after", r.p_i_after);
    let cross: Vec<_> = r
        .runs
        .iter()
        .filter(|x| x.intention != x.evidence)
        .collect();
    let lat: Vec<f64> = cross
        .iter()
        .filter_map(|x| x.latency.map(|v| v as f64))
        .collect();
    push(
        "sim.switch_frac",
        if cross.is_empty() {
            f64::NAN
        } else {
            lat.len() as f64 / cross.len() as f64
        },
    );
    push("sim.latency", median(&lat));
    push(
        "sim.matched_frac",
        if cross.is_empty() {
            f64::NAN
        } else {
            cross.iter().filter(|x| x.matched).count() as f64 / cross.len() as f64
        },
    );
    for p in &r.pairs {
        let xy = format!("sim.{}{}", p.intention, p.evidence);
        let n = p.seeds.max(1) as f64;
        push(&format!("{xy}.switch_frac"), p.switched as f64 / n);
        push(&format!("{xy}.matched_frac"), p.matched as f64 / n);
        push(
            &format!("{xy}.latency"),
            p.median_latency.unwrap_or(f64::NAN),
        );
        push(&format!("{xy}.p_i_after"), p.p_i_after);
    }
    if let Some(p) = &r.protocol {
        push("protocol.sim.p_i", p.p_i);
        push("protocol.sim.p_b", p.p_b);
        push("protocol.sim.p_i_after", p.p_i_after);
        push("protocol.sim.p_b_after", p.p_b_after);
    }
    if !r.human_trials.is_empty() {
        let mean = |v: Vec<f64>| crate::analysis::stats::mean(&v);
        let trials: std::collections::BTreeSet<usize> =
            r.human_trials.iter().map(|t| t.trial).collect();
        for t in &trials {
            let sel: Vec<_> = r.human_trials.iter().filter(|x| x.trial == *t).collect();
            push(
                &format!("protocol.trial{t}.p_i"),
                mean(sel.iter().map(|x| x.p_i).collect()),
            );
            push(
                &format!("protocol.trial{t}.p_b"),
                mean(sel.iter().map(|x| x.p_b).collect()),
            );
            push(
                &format!("protocol.trial{t}.effort"),
                mean(sel.iter().map(|x| x.effort_mean).collect()),
            );
        }
        let h = &r.human_trials;
        push(
            "protocol.human.p_i",
            mean(h.iter().map(|x| x.p_i).collect()),
        );
        push(
            "protocol.human.p_b",
            mean(h.iter().map(|x| x.p_b).collect()),
        );
        push(
            "protocol.human.effort",
            mean(h.iter().map(|x| x.effort_mean).collect()),
        );
        push(
            "protocol.human.compliant_share",
            mean(h.iter().map(|x| x.compliant_share).collect()),
        );
    }
    m
}

/// Decimals for a value in the markdown summary (3 significant digits, at most 6 decimals).
pub(super) fn digits(v: f64) -> usize {
    if !v.is_finite() || v == 0.0 {
        return 3;
    }
    let mag = v.abs().log10().floor() as i64;
    (2 - mag).clamp(0, 6) as usize
}

pub(super) fn parse_num(s: &str) -> Option<f64> {
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// A file-name-safe form of a key.
pub(super) fn slug(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}
