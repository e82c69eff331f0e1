//! The simulation study of cognitive compliance (spec sections 4 and 9, Fig. 6): error
//! regression with intention B while a recorded primitive A, B or C is played back in a loop as
//! the measured posture, for the three profiles and several seeds; the transition table and the
//! PCA of the High layer's `d`.
//!
//! Documentation: `docs/simulation.md`.

use crate::dataset::Dataset;
use crate::figures::load_run_model;
use crate::parallel::par_map;
use crate::pca::Pca;
use crate::plot::{
    Figure, Legend, Panel, ScatterChart, Trajectory, PRIMITIVE_COLORS, PROFILE_COLORS,
};
use crate::run::write_csv_table;
use crate::train::{JobError, PROFILES};
use mtrnn_cells::generate_with_intention;
use mtrnn_cells::model_file::Model;
use mtrnn_cells::regressor::{Regressor, RegressorConfig};
use pvrnn_core::rng::substream;
use std::fmt::Write as _;
use std::path::Path;

/// The intention of every simulated run (spec section 9, Fig. 6).
pub const INTENTION: &str = "B";
/// The evidence primitives played back, in order.
pub const EVIDENCE: [&str; 3] = ["A", "B", "C"];
/// Steps at the end of a run over which the posture class is taken (majority vote).
pub const TAIL_STEPS: usize = 20;
/// Consecutive steps of the evidence's class that count as a switch.
pub const SWITCH_RUN: usize = 10;
/// Generation steps of the left column of Fig. 6.
pub const GENERATION_STEPS: usize = 90;

fn other(e: impl std::fmt::Display) -> JobError {
    JobError::Other(e.to_string())
}

/// One simulated run: profile, evidence, seed and per-step outputs of the regressor.
#[derive(Clone, Debug, PartialEq)]
pub struct SimRun {
    /// Index into [`PROFILES`].
    pub profile: usize,
    /// Index into [`EVIDENCE`].
    pub evidence: usize,
    /// Regressor seed.
    pub seed: u64,
    /// What the regressor produced.
    pub trace: Trace,
}

/// Per-step outputs of one regressor run.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// Loss of the best iteration per step (NaN before the window is full).
    pub loss: Vec<f64>,
    /// `theta_net(n)`, row-major `steps x J` (rad).
    pub theta: Vec<f64>,
    /// Window-end posterior `d` of the High layer, row-major `steps x d_high`.
    pub d_high: Vec<f64>,
}

/// Nearest-primitive classifier of a posture: for each primitive (row-major `T x J`), the minimum
/// over its phases of the mean squared distance to `theta`; returns the argmin (first on a tie).
pub fn nearest_primitive(theta: &[f64], primitives: &[&[f64]]) -> usize {
    let j = theta.len();
    let mut best = (0, f64::INFINITY);
    for (p, prim) in primitives.iter().enumerate() {
        let dist = prim
            .chunks_exact(j)
            .map(|row| {
                row.iter()
                    .zip(theta)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    / j as f64
            })
            .fold(f64::INFINITY, f64::min);
        if dist < best.1 {
            best = (p, dist);
        }
    }
    best.0
}

/// The outcome of one run against its evidence `target`, from the per-step classes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Transition {
    /// Whether the class equals the target in the majority of the last [`TAIL_STEPS`] steps.
    pub matched: bool,
    /// The first step (1-based network step `n`) from which the class equals the target for
    /// [`SWITCH_RUN`] consecutive steps; `None` if it never does.
    pub switch_step: Option<usize>,
}

/// Evaluates per-step classes against `target` (see [`Transition`]).
pub fn transition(classes: &[usize], target: usize) -> Transition {
    let tail = &classes[classes.len().saturating_sub(TAIL_STEPS)..];
    let hits = tail.iter().filter(|&&c| c == target).count();
    let mut run = 0;
    let mut switch_step = None;
    for (t, &c) in classes.iter().enumerate() {
        run = if c == target { run + 1 } else { 0 };
        if run == SWITCH_RUN {
            switch_step = Some(t + 2 - SWITCH_RUN);
            break;
        }
    }
    Transition {
        matched: !tail.is_empty() && 2 * hits > tail.len(),
        switch_step,
    }
}

/// Mean over the last `tail` steps and the `j` joints of `(theta_net(n) - P[(n-1) % T])^2`: how
/// well the output predicts the looped evidence `P` (`T x j`) played back as in [`simulate_run`].
pub fn tracking_mse(theta: &[f64], evidence: &[f64], j: usize, tail: usize) -> f64 {
    let steps = theta.len() / j;
    let t_len = evidence.len() / j;
    let from = steps.saturating_sub(tail);
    let sum: f64 = (from..steps)
        .map(|i| {
            let k = i % t_len;
            theta[i * j..(i + 1) * j]
                .iter()
                .zip(&evidence[k * j..(k + 1) * j])
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
        })
        .sum();
    sum / ((steps - from).max(1) * j) as f64
}

fn median(v: &mut [usize]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_unstable();
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2] as f64
    } else {
        (v[n / 2 - 1] + v[n / 2]) as f64 / 2.0
    })
}

/// The meta-prior `w` of both layers during error regression.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RegressW {
    /// The spec's 1e-5 for every profile (section 4).
    Spec,
    /// Each profile's training `w` ([`PROFILES`]), a sensitivity check.
    Training,
    /// One value for every profile.
    Fixed(f64),
}

impl RegressW {
    /// The `w` of profile `p` (index into [`PROFILES`]).
    pub fn of_profile(self, p: usize) -> f64 {
        match self {
            RegressW::Spec => RegressorConfig::default().w,
            RegressW::Training => PROFILES[p].1,
            RegressW::Fixed(w) => w,
        }
    }
}

/// Runs the regressor of `model` with intention `intention` and meta-prior `w` for `steps`
/// network steps, the recorded primitive `evidence` (`T x J`) looped as the measured posture.
pub fn simulate_run(
    model: &Model,
    intention: usize,
    evidence: &[f64],
    seed: u64,
    steps: usize,
    w: f64,
) -> Result<Trace, JobError> {
    let j = model.net.code.n_joints();
    let t_len = evidence.len() / j;
    if t_len == 0 || evidence.len() != t_len * j {
        return Err(other(format!(
            "evidence of {} values is not a whole number of {j}-joint postures",
            evidence.len()
        )));
    }
    let mut reg = Regressor::new(
        &model.net,
        &model.a,
        RegressorConfig {
            intention,
            seed,
            w,
            ..Default::default()
        },
    )
    .map_err(other)?;
    let dh = model.net.config.layers.last().map_or(0, |l| l.d);
    let mut loss = Vec::with_capacity(steps);
    let mut theta = Vec::with_capacity(steps * j);
    let mut d_high = Vec::with_capacity(steps * dh);
    for n in 1..=steps {
        let k = (n + t_len - 2) % t_len;
        let out = reg.step(&evidence[k * j..(k + 1) * j]).map_err(other)?;
        loss.push(out.loss);
        theta.extend_from_slice(&out.theta_net);
        d_high.extend_from_slice(out.d_high());
    }
    Ok(Trace {
        loss,
        theta,
        d_high,
    })
}

fn recorded(model: &Model, ds: &Dataset, dir: &Path, label: &str) -> Result<Vec<f64>, JobError> {
    if !model.labels.iter().any(|l| l == label) {
        return Err(other(format!(
            "model has no primitive '{label}' (trained: {:?})",
            model.labels
        )));
    }
    ds.sequence(label)
        .map(|s| s.values().to_vec())
        .ok_or_else(|| other(format!("{}: no sequence '{label}'", dir.display())))
}

/// The simulation study: for each profile (`runs/train-{rigid,mod,flex}/model.bin`), evidence A,
/// B, C from `dataset` and seeds `0..seeds`, `steps` regressor steps with intention B. Writes
/// `out/simulation.csv`, `out/transitions.csv` and Fig. 6 (`out/fig6_pca.{png,svg}`); returns a
/// report with the transition table in markdown. Regression uses the spec's `w` = 1e-5.
pub fn run_simulation(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    seeds: u64,
    steps: usize,
) -> Result<String, JobError> {
    run_simulation_with(runs, dataset, out, seeds, steps, RegressW::Spec)
}

/// [`run_simulation`] with the regression meta-prior chosen by `regress_w`.
pub fn run_simulation_with(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    seeds: u64,
    steps: usize,
    regress_w: RegressW,
) -> Result<String, JobError> {
    if seeds == 0 || steps == 0 {
        return Err(other(format!(
            "simulation: seeds = {seeds}, steps = {steps}: both must be >= 1"
        )));
    }
    let ds = Dataset::load(dataset)?;
    let models: Vec<Model> = PROFILES
        .iter()
        .map(|(p, _)| load_run_model(&runs.join(format!("train-{p}"))))
        .collect::<Result<_, _>>()?;
    let j = models[0].net.code.n_joints();
    let dh = models[0].net.config.layers.last().map_or(0, |l| l.d);
    for (m, (p, _)) in models.iter().zip(PROFILES) {
        if m.net.code.n_joints() != j || m.net.config.layers.last().map_or(0, |l| l.d) != dh {
            return Err(other(format!(
                "{}: model dimensions differ from the rigid model's",
                runs.join(format!("train-{p}/model.bin")).display()
            )));
        }
    }
    let evidence: Vec<Vec<f64>> = EVIDENCE
        .iter()
        .map(|l| recorded(&models[0], &ds, dataset, l))
        .collect::<Result<_, _>>()?;
    let intentions: Vec<usize> = models
        .iter()
        .map(|m| {
            m.labels
                .iter()
                .position(|l| l == INTENTION)
                .ok_or_else(|| other(format!("model has no intention '{INTENTION}'")))
        })
        .collect::<Result<_, _>>()?;

    let jobs: Vec<(usize, usize, u64)> = (0..PROFILES.len())
        .flat_map(|p| (0..EVIDENCE.len()).flat_map(move |e| (0..seeds).map(move |s| (p, e, s))))
        .collect();
    let sims = par_map(
        &jobs,
        2,
        |&(p, e, s)| {
            Ok(SimRun {
                profile: p,
                evidence: e,
                seed: s,
                trace: simulate_run(
                    &models[p],
                    intentions[p],
                    &evidence[e],
                    s,
                    steps,
                    regress_w.of_profile(p),
                )?,
            })
        },
        || {},
    )?;

    std::fs::create_dir_all(out).map_err(|e| other(format!("{}: {e}", out.display())))?;
    let mut headers: Vec<String> = ["profile", "evidence", "seed", "step", "loss"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    headers.extend((0..j).map(|i| format!("theta_net_{i}")));
    headers.extend((0..dh).map(|i| format!("d_high_{i}")));
    let header_refs: Vec<&str> = headers.iter().map(String::as_str).collect();
    write_csv_table(
        &out.join("simulation.csv"),
        &header_refs,
        sims.iter().flat_map(|r| {
            (0..steps).map(move |t| {
                let mut row = vec![
                    PROFILES[r.profile].0.to_string(),
                    EVIDENCE[r.evidence].to_string(),
                    r.seed.to_string(),
                    (t + 1).to_string(),
                    r.trace.loss[t].to_string(),
                ];
                row.extend(
                    r.trace.theta[t * j..(t + 1) * j]
                        .iter()
                        .map(|v| v.to_string()),
                );
                row.extend(
                    r.trace.d_high[t * dh..(t + 1) * dh]
                        .iter()
                        .map(|v| v.to_string()),
                );
                row
            })
        }),
    )?;

    // transitions
    let prims: Vec<&[f64]> = evidence.iter().map(Vec::as_slice).collect();
    let mut report = String::new();
    let _ = writeln!(
        report,
        "Transitions (intention {INTENTION}, {seeds} seeds x {steps} steps, regression w {:?}): fraction of seeds whose \
         theta_net is classified as the evidence in the majority of the last {TAIL_STEPS} steps; \
         median step n of the switch ({SWITCH_RUN} consecutive steps of the evidence's class) over \
         the seeds that switched; tail MSE: mean over seeds and the last {TAIL_STEPS} steps of the \
         squared error (mean over joints) of theta_net(n) against the evidence's next posture \
         P[(n-1) % T].\n",
        (0..PROFILES.len()).map(|p| regress_w.of_profile(p)).collect::<Vec<_>>()
    );
    let _ = writeln!(
        report,
        "| profile | evidence | matched | fraction | switched | median switch step | tail MSE (rad^2) |"
    );
    let _ = writeln!(report, "|---|---|---|---|---|---|---|");
    let mut rows = Vec::new();
    for p in 0..PROFILES.len() {
        for (e, ev) in EVIDENCE.iter().enumerate() {
            let runs_pe: Vec<&SimRun> = sims
                .iter()
                .filter(|r| r.profile == p && r.evidence == e)
                .collect();
            let tr: Vec<Transition> = runs_pe
                .iter()
                .map(|r| {
                    let classes: Vec<usize> = r
                        .trace
                        .theta
                        .chunks_exact(j)
                        .map(|th| nearest_primitive(th, &prims))
                        .collect();
                    transition(&classes, e)
                })
                .collect();
            let tail_mse = runs_pe
                .iter()
                .map(|r| tracking_mse(&r.trace.theta, &evidence[e], j, TAIL_STEPS))
                .sum::<f64>()
                / runs_pe.len() as f64;
            let matched = tr.iter().filter(|t| t.matched).count();
            let mut sw: Vec<usize> = tr.iter().filter_map(|t| t.switch_step).collect();
            let switched = sw.len();
            let med = median(&mut sw);
            let frac = matched as f64 / tr.len() as f64;
            let med_s = med.map_or("-".to_string(), |m| format!("{m}"));
            let _ = writeln!(
                report,
                "| {} | {INTENTION} to {ev} | {matched}/{} | {frac:.2} | {switched}/{} | {med_s} | {tail_mse:.2e} |",
                PROFILE_COLORS[p].0,
                tr.len(),
                tr.len()
            );
            rows.push(vec![
                PROFILES[p].0.to_string(),
                ev.to_string(),
                tr.len().to_string(),
                matched.to_string(),
                frac.to_string(),
                switched.to_string(),
                med.map_or(String::new(), |m| m.to_string()),
                tail_mse.to_string(),
            ]);
        }
    }
    write_csv_table(
        &out.join("transitions.csv"),
        &[
            "profile",
            "evidence",
            "seeds",
            "matched",
            "fraction",
            "switched",
            "median_switch_step",
            "tail_mse",
        ],
        rows,
    )?;

    // Fig. 6
    let mut panels = Vec::new();
    for (p, model) in models.iter().enumerate() {
        let mut data = Vec::new();
        let mut gen_rows = Vec::new();
        for ev in EVIDENCE {
            let b = model
                .labels
                .iter()
                .position(|l| l == ev)
                .ok_or_else(|| other(format!("model has no intention '{ev}'")))?;
            let mut rng = substream(0, b as u64);
            let g = generate_with_intention(&model.net, &model.a, b, GENERATION_STEPS, 3, &mut rng);
            let high = g.d.last().map_or(&[][..], |v| v.as_slice());
            for d in high {
                data.extend(d.iter().map(|&x| x as f64));
            }
            gen_rows.push(high.len());
        }
        let mut inf_rows = Vec::new();
        for e in 0..EVIDENCE.len() {
            let r = sims
                .iter()
                .find(|r| r.profile == p && r.evidence == e && r.seed == 0)
                .ok_or_else(|| other("no seed-0 run"))?;
            data.extend_from_slice(&r.trace.d_high);
            inf_rows.push(steps);
        }
        let n_rows = data.len() / dh.max(1);
        let pca = Pca::fit(&data, n_rows, dh, 2).map_err(other)?;
        let proj = pca.transform(&data).map_err(other)?;
        let mut offset = 0;
        let mut take = |n: usize| {
            let pts: Vec<(f64, f64)> = (offset..offset + n)
                .map(|i| (proj[2 * i], proj[2 * i + 1]))
                .collect();
            offset += n;
            pts
        };
        let mut chart = |title: String, counts: &[usize], prefix: &str| {
            let series = counts
                .iter()
                .enumerate()
                .map(|(e, &n)| {
                    let mut t = Trajectory::new(format!("{prefix}{}", EVIDENCE[e]), take(n))
                        .with_color(PRIMITIVE_COLORS[e].1);
                    t.point_size = 2;
                    t
                })
                .collect();
            Panel::Scatter(ScatterChart {
                title,
                x_label: format!("PC1 ({:.0} %)", 100.0 * pca.explained_variance_ratio[0]),
                y_label: format!("PC2 ({:.0} %)", 100.0 * pca.explained_variance_ratio[1]),
                series,
                legend: Legend::OutsideRight,
                ..ScatterChart::default()
            })
        };
        let name = PROFILE_COLORS[p].0;
        panels.push(chart(format!("{name}: generation"), &gen_rows, ""));
        panels.push(chart(
            format!("{name}: inference, intention {INTENTION}"),
            &inf_rows,
            "evidence ",
        ));
    }
    Figure::grid(
        "Fig. 6: PCA of the High layer's d (white: start, squares: end)",
        PROFILES.len(),
        2,
        panels,
    )
    .save(out.join("fig6_pca"))
    .map_err(other)?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transition_needs_a_majority_and_a_run() {
        let mut c = vec![0; 30];
        c.extend(vec![2; 25]);
        let t = transition(&c, 2);
        assert!(t.matched);
        assert_eq!(t.switch_step, Some(31));
        let t = transition(&c, 0);
        assert!(!t.matched);
        assert_eq!(t.switch_step, Some(1));
        let alt: Vec<usize> = (0..40).map(|i| i % 2).collect();
        let t = transition(&alt, 1);
        assert!(!t.matched);
        assert_eq!(t.switch_step, None);
    }

    #[test]
    fn tracking_mse_is_zero_on_the_looped_evidence_only() {
        let p: Vec<f64> = (0..10).map(|v| v as f64).collect(); // T = 5, J = 2
        let looped: Vec<f64> = (0..12)
            .flat_map(|i| p[(i % 5) * 2..(i % 5) * 2 + 2].to_vec())
            .collect();
        assert_eq!(tracking_mse(&looped, &p, 2, 7), 0.0);
        let shifted: Vec<f64> = looped.iter().map(|v| v + 0.5).collect();
        assert!((tracking_mse(&shifted, &p, 2, 7) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn median_of_even_and_odd() {
        assert_eq!(median(&mut [5, 1, 3]), Some(3.0));
        assert_eq!(median(&mut [4, 1, 3, 2]), Some(2.5));
        assert_eq!(median(&mut []), None);
    }
}
