//! The study over the three profiles: the runs, the transition table, the Sim row and the
//! PCA figure (Fig. 6).

use super::config::{Intentions, RegressW, SimOptions, EVIDENCE, GENERATION_STEPS, INTENTION};
use super::results::{pair_results, recorded, sim_row};
use super::runs::{run_specs_recorded, RunSpec};
use crate::analysis::pca::Pca;
use crate::analysis::transitions::{SWITCH_RUN, TAIL_STEPS};
use crate::data::dataset::Dataset;
use crate::error::Error;
use crate::io::run::write_csv_table;
use crate::jobs::models::{check_model_fits, load_run_model};
use crate::paper::{paper_sim_row_text, Profile};
use crate::plot::{Figure, Legend, Panel, ScatterChart, Trajectory, PRIMITIVE_COLORS};
use crate::sim::record::RecordPlan;
use mtrnn_cells::generate_with_intention;
use mtrnn_cells::model_file::Model;
use mtrnn_cells::regress::RegressorConfig;
use pvrnn_core::rng::substream;
use std::fmt::Write as _;
use std::path::Path;

/// The simulation study with the defaults of [`SimOptions`] except `seeds` and `steps`: for each
/// profile (`runs/train-{rigid,mod,flex}/model.bin`), evidence A, B, C from `dataset` and seeds
/// `0..seeds`, `steps` regressor steps with intention B and the default preroll. Writes
/// `out/simulation.csv`, `out/transitions.csv`, `out/sim_row.csv` and Fig. 6
/// (`out/fig6_pca.{png,svg}`); returns a report with the transition table in markdown.
/// Regression uses the spec's `w` = 1e-5.
pub fn run_simulation(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    seeds: u64,
    steps: usize,
) -> Result<String, Error> {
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
) -> Result<String, Error> {
    run_simulation_opts(
        runs,
        dataset,
        out,
        &SimOptions {
            seeds,
            steps,
            regress_w,
            ..SimOptions::default()
        },
    )
}

/// The simulation study with every option ([`SimOptions`]); outputs as [`run_simulation`]
/// (`simulation.csv` and `transitions.csv` gain the intention, the preroll and the p(I)
/// columns; `sim_row.csv` holds the Sim row per profile).
pub fn run_simulation_opts(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    opts: &SimOptions,
) -> Result<String, Error> {
    run_simulation_recorded(runs, dataset, out, opts, None)
}

/// [`run_simulation_opts`], recording the runs `plan` selects ([`run_specs_recorded`]).
pub fn run_simulation_recorded(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    opts: &SimOptions,
    plan: Option<&RecordPlan>,
) -> Result<String, Error> {
    opts.validate()?;
    let SimOptions {
        seeds,
        steps,
        regress_w,
        preroll,
        intentions,
        threads,
        burn_in,
        freeze_first_a,
    } = *opts;
    if let Some(p) = plan {
        let pairs = intentions.pairs();
        let trials: Vec<(&str, &str, &str, usize)> = Profile::ALL
            .iter()
            .flat_map(|p| {
                let name = p.name();
                pairs.iter().flat_map(move |&(i, h)| {
                    (0..seeds).map(move |s| (name, EVIDENCE[i], EVIDENCE[h], s as usize))
                })
            })
            .collect();
        p.select.check_against("simulation", "seed", &trials)?;
    }
    let ds = Dataset::load(dataset)?;
    let models: Vec<Model> = Profile::ALL
        .iter()
        .map(|p| load_run_model(&runs.join(format!("train-{p}"))))
        .collect::<Result<_, _>>()?;
    for (m, p) in models.iter().zip(Profile::ALL) {
        check_model_fits(m, &runs.join(format!("train-{p}/model.bin")), &ds, dataset)?;
    }
    let j = models[0].net.code().n_joints();
    let dh = models[0].net.config().layers.last().map_or(0, |l| l.d);
    for (m, p) in models.iter().zip(Profile::ALL) {
        if m.net.code().n_joints() != j || m.net.config().layers.last().map_or(0, |l| l.d) != dh {
            return Err(Error::value(
                &runs
                    .join(format!("train-{p}/model.bin"))
                    .display()
                    .to_string(),
                "model dimensions differ from the rigid model's".into(),
            ));
        }
    }
    let evidence: Vec<Vec<f64>> = EVIDENCE
        .iter()
        .map(|l| recorded(&models[0], &ds, dataset, l))
        .collect::<Result<_, _>>()?;
    let pairs = intentions.pairs();
    crate::io::memory::check(
        || {
            format!(
                "simulation: {} profiles x {} pairs x {seeds} seeds x {steps} steps",
                Profile::ALL.len(),
                pairs.len()
            )
        },
        (Profile::ALL.len() * pairs.len()) as f64
            * seeds as f64
            * steps as f64
            * (j + dh + 2) as f64
            * 16.0,
    )?;
    let specs: Vec<RunSpec> = (0..Profile::ALL.len())
        .flat_map(|p| {
            pairs.iter().flat_map(move |&(i, h)| {
                (0..seeds).map(move |s| RunSpec {
                    profile: p,
                    intention: i,
                    evidence: h,
                    seed: s,
                })
            })
        })
        .collect();
    let regressors: Vec<RegressorConfig> = (0..Profile::ALL.len())
        .map(|p| RegressorConfig {
            w: regress_w.of_profile(p),
            burn_in,
            freeze_first_slot: freeze_first_a,
            ..Default::default()
        })
        .collect();
    let model_refs: Vec<&Model> = models.iter().collect();
    let sims = run_specs_recorded(
        &model_refs,
        &regressors,
        &evidence,
        &specs,
        steps,
        preroll,
        threads,
        || {},
        plan,
    )?;

    std::fs::create_dir_all(out).map_err(|source| {
        Error::from(hri_sim::Error::Io {
            path: out.to_path_buf(),
            source,
        })
    })?;
    let mut headers: Vec<String> = ["profile", "evidence", "seed", "step", "loss"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    headers.extend((0..j).map(|i| format!("theta_net_{i}")));
    headers.extend((0..dh).map(|i| format!("d_high_{i}")));
    headers.push("intention".into());
    let header_refs: Vec<&str> = headers.iter().map(String::as_str).collect();
    write_csv_table(
        &out.join("simulation.csv"),
        &header_refs,
        sims.iter().flat_map(|r| {
            (0..steps).map(move |t| {
                let mut row = vec![
                    Profile::ALL[r.profile].name().to_string(),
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
                row.push(EVIDENCE[r.intention].to_string());
                row
            })
        }),
    )?;

    // transitions
    let mut report = String::new();
    let _ = writeln!(
        report,
        "Transitions ({} pairs, {seeds} seeds x {steps} steps, preroll {preroll}, regression w {:?}): \
         for the first {preroll} calls the evidence is the intention's own recording, then the \
         target's (same phase index). matched: seeds whose theta_net is classified as the evidence \
         in the majority of the last {TAIL_STEPS} steps; switch: the first step n after the \
         preroll from which the class is the evidence for {SWITCH_RUN} consecutive steps (median \
         over the seeds that switched; latency = step - preroll); p(I): fraction of steps \
         classified as the evidence (all steps / after the preroll), mean over seeds; tail MSE: \
         mean over seeds and the last {TAIL_STEPS} steps of the squared error (mean over joints) \
         of theta_net(n) against the evidence's next posture P[(n-1) % T].\n",
        match intentions {
            Intentions::B => "intention B",
            Intentions::All => "all 6 i != h",
        },
        (0..Profile::ALL.len()).map(|p| regress_w.of_profile(p)).collect::<Vec<_>>()
    );
    let _ = writeln!(
        report,
        "| profile | pair | matched | fraction | switched | median switch step | median latency | p(I) | p(I) after | tail MSE (rad^2) |"
    );
    let _ = writeln!(report, "|---|---|---|---|---|---|---|---|---|---|");
    let mut rows = Vec::new();
    let mut row_rows = Vec::new();
    let mut row_md = String::new();
    for p in 0..Profile::ALL.len() {
        let res = pair_results(&sims, p, &pairs, &evidence, preroll);
        for r in &res {
            let frac = r.matched as f64 / r.seeds.max(1) as f64;
            let fmt = |m: Option<f64>| m.map_or("-".to_string(), |m| format!("{m}"));
            let _ = writeln!(
                report,
                "| {} | {} to {} | {}/{} | {frac:.2} | {}/{} | {} | {} | {:.3} | {:.3} | {:.2e} |",
                Profile::ALL[p].long_name(),
                r.intention,
                r.evidence,
                r.matched,
                r.seeds,
                r.switched,
                r.seeds,
                fmt(r.median_switch_step),
                fmt(r.median_latency),
                r.p_i,
                r.p_i_after,
                r.tail_mse
            );
            let opt = |m: Option<f64>| m.map_or(String::new(), |m| m.to_string());
            rows.push(vec![
                Profile::ALL[p].name().to_string(),
                r.evidence.clone(),
                r.seeds.to_string(),
                r.matched.to_string(),
                frac.to_string(),
                r.switched.to_string(),
                opt(r.median_switch_step),
                r.tail_mse.to_string(),
                r.intention.clone(),
                preroll.to_string(),
                r.p_i.to_string(),
                r.p_i_after.to_string(),
                opt(r.median_latency),
            ]);
        }
        if let Some((pi, pia)) = sim_row(&res) {
            let n_pairs = res.iter().filter(|r| r.intention != r.evidence).count();
            let _ = writeln!(
                row_md,
                "| {} | {n_pairs} | {pi:.3} | {pia:.3} |",
                Profile::ALL[p].long_name()
            );
            row_rows.push(vec![
                Profile::ALL[p].name().to_string(),
                n_pairs.to_string(),
                seeds.to_string(),
                preroll.to_string(),
                pi.to_string(),
                pia.to_string(),
            ]);
        }
    }
    let _ = writeln!(
        report,
        "\nSim row: p(I) (fraction of steps classified as the evidence), mean over the pairs \
         i != h and the seeds (paper: {}, over all 6 pairs).\n\n| profile | pairs | p(I) | p(I) \
         after the preroll |\n|---|---|---|---|\n{row_md}",
        paper_sim_row_text()
    );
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
            "intention",
            "preroll",
            "p_i",
            "p_i_after",
            "median_switch_latency",
        ],
        rows,
    )?;
    write_csv_table(
        &out.join("sim_row.csv"),
        &["profile", "pairs", "seeds", "preroll", "p_i", "p_i_after"],
        row_rows,
    )?;

    // Fig. 6: generation of A, B, C and the seed-0 inference runs of intention B.
    let mut panels = Vec::new();
    for (p, model) in models.iter().enumerate() {
        let mut data = Vec::new();
        let mut gen_rows = Vec::new();
        for ev in EVIDENCE {
            let b = model.labels.iter().position(|l| l == ev).ok_or_else(|| {
                Error::from(hri_sim::Error::Missing {
                    what: "the model".into(),
                    item: format!("intention '{ev}'"),
                })
            })?;
            let mut rng = substream(0, b as u64);
            let g = generate_with_intention(&model.net, &model.a, b, GENERATION_STEPS, 3, &mut rng);
            let high = g.d.last().map_or(&[][..], |v| v.as_slice());
            for d in high {
                data.extend(d.iter().map(|&x| x as f64));
            }
            gen_rows.push((ev, high.len()));
        }
        let mut inf_rows = Vec::new();
        for (e, ev) in EVIDENCE.iter().enumerate() {
            if let Some(r) = sims
                .iter()
                .find(|r| r.profile == p && r.intention == 1 && r.evidence == e && r.seed == 0)
            {
                data.extend_from_slice(&r.trace.d_high);
                inf_rows.push((*ev, steps));
            }
        }
        let n_rows = data.len() / dh.max(1);
        let pca = Pca::fit(&data, n_rows, dh, 2)?;
        let proj = pca.transform(&data)?;
        let mut offset = 0;
        let mut take = |n: usize| {
            let pts: Vec<(f64, f64)> = (offset..offset + n)
                .map(|i| (proj[2 * i], proj[2 * i + 1]))
                .collect();
            offset += n;
            pts
        };
        let mut chart = |title: String, counts: &[(&str, usize)], prefix: &str| {
            let series = counts
                .iter()
                .map(|&(ev, n)| {
                    let e = EVIDENCE.iter().position(|x| *x == ev).unwrap_or(0);
                    let mut t = Trajectory::new(format!("{prefix}{ev}"), take(n))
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
        let name = Profile::ALL[p].long_name();
        panels.push(chart(format!("{name}: generation"), &gen_rows, ""));
        panels.push(chart(
            format!("{name}: inference, intention {INTENTION}, preroll {preroll}"),
            &inf_rows,
            "evidence ",
        ));
    }
    Figure::grid(
        "Fig. 6: PCA of the High layer's d (white: start, squares: end)",
        Profile::ALL.len(),
        2,
        panels,
    )
    .save(out.join("fig6_pca"))?;
    Ok(report)
}
