//! The training figures of the paper: Fig. 4 (training curves of the three profiles) and
//! Fig. 5 (per-step generation error against the recorded primitives), with their CSV data.

use crate::data::dataset::Dataset;
use crate::error::Error;
use crate::io::run::write_csv_table;
use crate::jobs::models::{check_model_fits, load_run_model};
use crate::jobs::train::{read_log, LogRow};
use crate::paper::Profile;
use crate::plot::{profile_color, steps, Figure, Legend, LineChart, Panel, Series};
use mtrnn_cells::generate_with_intention;
use mtrnn_cells::model_file::{load_model, Model};
use pvrnn_core::rng::substream;
use std::fmt::Write as _;
use std::path::Path;

/// Per-step MSE (rad^2, mean over joints) of generation with each training sequence's
/// intention against the recorded sequence, for `seeds` noise seeds: one row per
/// (sequence, seed), `steps` values each.
pub fn generation_mse(model: &Model, recorded: &[Vec<f64>], seeds: u64) -> Vec<Vec<f64>> {
    let j = model.net.code().n_joints();
    let steps = model.a.layout.steps;
    let mut rows = Vec::new();
    for (b, rec) in recorded.iter().enumerate() {
        for s in 0..seeds {
            let mut rng = substream(s, b as u64);
            let g = generate_with_intention(&model.net, &model.a, b, steps, 3, &mut rng);
            rows.push(
                (0..steps)
                    .map(|t| {
                        (0..j)
                            .map(|i| (g.theta[t * j + i] - rec[t * j + i]).powi(2))
                            .sum::<f64>()
                            / j as f64
                    })
                    .collect(),
            );
        }
    }
    rows
}

fn mean_sd(rows: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let n = rows.len() as f64;
    let len = rows[0].len();
    let mean: Vec<f64> = (0..len)
        .map(|t| rows.iter().map(|r| r[t]).sum::<f64>() / n)
        .collect();
    let sd = (0..len)
        .map(|t| (rows.iter().map(|r| (r[t] - mean[t]).powi(2)).sum::<f64>() / n).sqrt())
        .collect();
    (mean, sd)
}

/// The `q`-quantile (0..=1) of each step over the runs, linearly interpolated between order
/// statistics (Hyndman and Fan's type 7, numpy's default).
fn quantile(rows: &[Vec<f64>], q: f64) -> Vec<f64> {
    (0..rows[0].len())
        .map(|t| {
            let mut v: Vec<f64> = rows.iter().map(|r| r[t]).collect();
            v.sort_by(f64::total_cmp);
            let h = q * (v.len() - 1) as f64;
            let (i, f) = (h.floor() as usize, h - h.floor());
            if i + 1 < v.len() {
                v[i] + f * (v[i + 1] - v[i])
            } else {
                v[i]
            }
        })
        .collect()
}

fn curve(log: &[LogRow], f: impl Fn(&LogRow) -> f64) -> (Vec<f64>, Vec<f64>) {
    (
        log.iter().map(|r| r.epoch as f64).collect(),
        log.iter().map(f).collect(),
    )
}

/// Writes Fig. 4 and Fig. 5 (PNG, SVG, CSV) from `runs/train-{rigid,mod,flex}` into `out`;
/// returns a plain-text report of the numbers behind them.
pub fn training_figures(runs: &Path, out: &Path, seeds: u64) -> Result<String, Error> {
    if seeds == 0 {
        return Err(Error::from(hri_sim::Error::Argument(
            "figures: --seeds 0: Fig. 5 needs at least one noise seed (the paper: 10)".into(),
        )));
    }
    let mut report = String::new();
    let mut panels: Vec<Vec<Series>> = vec![Vec::new(), Vec::new(), Vec::new()];
    let mut fig5 = Vec::new();
    let mut fig5_rows: Vec<Vec<String>> = Vec::new();
    let mut n_joints = 0;
    for profile in Profile::ALL {
        let dir = runs.join(format!("train-{profile}"));
        let log = read_log(&dir.join("log.csv"))?;
        let (label, color) = (profile.long_name(), profile_color(profile));
        let (x, y) = curve(&log, |r| r.recon);
        panels[0].push(Series::line(label, x, y).with_color(color));
        let (x, y) = curve(&log, |r| r.kl.iter().sum());
        panels[1].push(Series::line(label, x, y).with_color(color));
        let (x, y) = curve(&log, |r| r.kl_weighted.iter().sum());
        panels[2].push(Series::line(label, x, y).with_color(color));
        if let Some(last) = log.last() {
            let _ = writeln!(
                report,
                "{label}: epoch {} recon {:.4e} KL per layer {} weighted {} loss {:.4e} gen MSE {:.3e}",
                last.epoch,
                last.recon,
                crate::io::run::sci_list(&last.kl),
                crate::io::run::sci_list(&last.kl_weighted),
                last.loss,
                last.gen_mse
            );
        }
        let model = load_run_model(&dir)?;
        let mpath = dir.join(crate::io::run::MANIFEST_FILE);
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&mpath).map_err(|source| {
                Error::from(hri_sim::Error::Io {
                    path: mpath.clone(),
                    source,
                })
            })?)
            .map_err(|e| {
                Error::from(hri_sim::Error::Parse {
                    path: mpath.clone(),
                    why: format!("malformed run manifest: {e}"),
                })
            })?;
        let ds_dir = manifest["config"]["dataset"].as_str().ok_or_else(|| {
            Error::from(hri_sim::Error::Parse {
                path: mpath.clone(),
                why: "no `config.dataset` (the data set the model was trained on)".into(),
            })
        })?;
        let ds = Dataset::load(ds_dir)?;
        check_model_fits(&model, &dir.join("model.bin"), &ds, Path::new(ds_dir))?;
        n_joints = ds.n_joints();
        let recorded: Vec<Vec<f64>> = model
            .labels
            .iter()
            .map(|l| {
                ds.sequence(l).map(|s| s.values().to_vec()).ok_or_else(|| {
                    Error::from(hri_sim::Error::Missing {
                        what: ds_dir.into(),
                        item: format!("sequence '{l}' the model was trained on"),
                    })
                })
            })
            .collect::<Result<_, _>>()?;
        crate::io::memory::check(
            || {
                format!(
                    "figures: Fig. 5 of {} primitives x {seeds} seeds x {} steps",
                    recorded.len(),
                    model.a.layout.steps
                )
            },
            recorded.len() as f64 * seeds as f64 * model.a.layout.steps as f64 * 8.0,
        )?;
        let rows = generation_mse(&model, &recorded, seeds);
        let (mean, sd) = mean_sd(&rows);
        let (p10, p90) = (quantile(&rows, 0.1), quantile(&rows, 0.9));
        let overall = rows.iter().flatten().sum::<f64>() / (rows.len() * rows[0].len()) as f64;
        let spread = {
            let per: Vec<f64> = rows
                .iter()
                .map(|r| r.iter().sum::<f64>() / r.len() as f64)
                .collect();
            let m = per.iter().sum::<f64>() / per.len() as f64;
            (per.iter().map(|v| (v - m).powi(2)).sum::<f64>() / per.len() as f64).sqrt()
        };
        let _ = writeln!(
            report,
            "{label}: Fig. 5 mean per-step MSE {overall:.4e} rad^2, sd over runs {spread:.4e}, max step mean {:.4e}",
            mean.iter().cloned().fold(0.0, f64::max)
        );
        for t in 0..mean.len() {
            fig5_rows.push(vec![
                label.to_string(),
                t.to_string(),
                format!("{:e}", mean[t]),
                format!("{:e}", sd[t]),
                format!("{:e}", p10[t]),
                format!("{:e}", p90[t]),
            ]);
        }
        fig5.push(
            Series::line(label, steps(mean.len()), mean)
                .with_range(p10, p90)
                .with_color(color),
        );
    }
    let titles = [
        "reconstruction",
        "KL, unweighted (sum over layers)",
        "KL, weighted (w/Z KL)",
    ];
    let charts: Vec<Panel> = panels
        .into_iter()
        .zip(titles)
        .map(|(series, title)| {
            Panel::Line(LineChart {
                title: title.into(),
                x_label: "epoch".into(),
                y_label: "value".into(),
                series,
                log_y: true,
                legend: Legend::UpperRight,
                ..LineChart::default()
            })
        })
        .collect();
    Figure::grid("Fig. 4: training of the three profiles", 1, 3, charts)
        .save(out.join("fig4_training"))?;
    Figure::single(LineChart {
        title: format!("mean and 10-90 % range over primitives x {seeds} noise seeds"),
        x_label: "generation step".into(),
        y_label: format!("MSE (rad^2, {n_joints} joints)"),
        series: fig5,
        log_y: false,
        legend: Legend::UpperLeft,
        ..LineChart::default()
    })
    .with_title("Fig. 5: generation error of one model per profile")
    .save(out.join("fig5_generation"))?;
    write_csv_table(
        &out.join("fig5_generation.csv"),
        &[
            "profile", "step", "mse_mean", "mse_sd", "mse_p10", "mse_p90",
        ],
        fig5_rows,
    )?;
    Ok(report)
}

/// Generates `steps` postures with the intention `label` and writes them as a data-set CSV.
pub fn generate_csv(
    model: &Path,
    label: &str,
    steps: usize,
    seed: u64,
    out: &Path,
) -> Result<(), Error> {
    if steps == 0 {
        return Err(Error::from(hri_sim::Error::Argument(format!(
            "generate: --steps 0: nothing to generate (give at least 1 step; {} is not written)",
            out.display()
        ))));
    }
    let m = load_model(model)?;
    let b = m.labels.iter().position(|l| l == label).ok_or_else(|| {
        Error::from(hri_sim::Error::Missing {
            what: model.display().to_string(),
            item: format!("intention '{label}' (trained: {:?})", m.labels),
        })
    })?;
    crate::io::memory::check(
        || format!("generate {}: {steps} steps", out.display()),
        crate::io::memory::generation_bytes(m.net.config(), m.net.code().n_joints(), steps),
    )?;
    let mut rng = substream(seed, b as u64);
    let g = generate_with_intention(&m.net, &m.a, b, steps, 3, &mut rng);
    let names: Vec<&str> = m
        .net
        .code()
        .joints()
        .iter()
        .map(|j| j.name.as_str())
        .collect();
    let j = names.len();
    write_csv_table(
        out,
        &names,
        (0..steps).map(|t| {
            g.theta[t * j..(t + 1) * j]
                .iter()
                .map(|v| format!("{v}"))
                .collect::<Vec<_>>()
        }),
    )?;
    Ok(())
}
