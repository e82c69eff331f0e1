//! `sweep merge DIR`: one tidy results table of a sweep directory (one row per job and metric),
//! a summary per grid cell over training seeds (mean, sd, Student-t 95 % CI), the jobs that are
//! missing, and figures (each headline metric against a swept axis with CI bands, one line per
//! profile; heat maps where two axes are swept). Written into `DIR/merged/`:
//!
//! ```text
//! results.csv    job_id, train_id, the grid keys, w, metric, value   (one row per job x metric)
//! summary.csv    the grid keys but train.seed, metric, n, missing, mean, sd, ci95_lo, ci95_hi
//! summary.md     the headline metrics per cell, the missing jobs
//! missing.csv    job_id, train_id, stage, status, error, the grid keys
//! vs_<axis>.{png,svg}, heatmap_<a>_x_<b>[_<k>].{png,svg}
//! ```
//!
//! The tables hold no host names, times or paths, so a sharded run merges to the same bytes as
//! the same grid run in one process. Values are Rust's shortest round-trip form; an undefined
//! value (no switch, no training log) is an empty field and is left out of the statistics.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::grid::SEED_AXIS;
use super::jobs::{
    read_manifest, sim_dir, train_dir, IndexEntry, JobStatus, SimResults, SweepIndex, RESULTS,
};
use super::SweepError;
use crate::analysis::stats::{median, Summary};
use crate::io::atomic::write_atomic;
use crate::io::run::write_csv_table;
use crate::plot::{Figure, Legend, LineChart, Panel, Series, PALETTE};

/// The sub-directory of the merged outputs.
pub const MERGED_DIR: &str = "merged";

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

/// A missing job: no results (yet).
#[derive(Clone, Debug, PartialEq)]
pub struct MissingJob {
    /// The job id.
    pub job_id: String,
    /// Its training's id.
    pub train_id: String,
    /// The first stage without results: `train` or `simulate`.
    pub stage: String,
    /// `missing` (never started), `running` (or interrupted) or `failed`.
    pub status: String,
    /// The error of a failed job.
    pub error: String,
    /// The job's grid-key values.
    pub values: BTreeMap<String, String>,
}

/// What [`merge`] found and wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct MergeReport {
    /// Jobs of the grid.
    pub jobs: usize,
    /// Jobs with results.
    pub done: usize,
    /// Jobs without results.
    pub missing: Vec<MissingJob>,
    /// Rows of `results.csv`.
    pub rows: usize,
    /// `summary.md`.
    pub markdown: String,
    /// The files written.
    pub files: Vec<PathBuf>,
}

fn io(p: &Path, e: impl std::fmt::Display) -> SweepError {
    SweepError::Io {
        path: p.to_path_buf(),
        message: e.to_string(),
    }
}

/// A value as a table field: shortest round-trip text, empty when undefined.
fn field(v: f64) -> String {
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

/// A job of the index and what the directory holds for it.
struct Job<'a> {
    entry: &'a IndexEntry,
    metrics: Option<Vec<(String, f64)>>,
}

/// The group (grid cell over training seeds) of a job: its values of every key but the seed.
fn group_of(e: &IndexEntry, keys: &[String]) -> Vec<String> {
    keys.iter()
        .filter(|k| k.as_str() != SEED_AXIS)
        .map(|k| e.values.get(k).cloned().unwrap_or_default())
        .collect()
}

/// One grid cell's statistics.
struct Cell {
    values: Vec<String>,
    /// Jobs of the cell, with results or not.
    jobs: usize,
    /// Jobs without results.
    missing: usize,
    /// w of the cell (the same for all its jobs).
    w: f64,
    stats: BTreeMap<String, Summary>,
}

/// Merges the jobs listed in `out/sweep.json` into `out/merged/` (see the module docs). Jobs
/// without results are listed in the report and `missing.csv`, not an error.
pub fn merge(out: &Path) -> Result<MergeReport, SweepError> {
    let index = SweepIndex::load(out)?;
    let keys = index.keys.clone();
    let dest = out.join(MERGED_DIR);
    std::fs::create_dir_all(&dest).map_err(|e| io(&dest, e))?;
    let mut jobs = Vec::new();
    let mut missing = Vec::new();
    for e in &index.jobs {
        let dir = sim_dir(out, &e.job_id);
        let m = read_manifest(&dir);
        let done = m.as_ref().is_some_and(|m| m.status == JobStatus::Done);
        if done && dir.join(RESULTS).exists() {
            let p = dir.join(RESULTS);
            let text = std::fs::read_to_string(&p).map_err(|x| io(&p, x))?;
            let r: SimResults =
                serde_json::from_str(&text).map_err(|x| io(&p, format!("malformed: {x}")))?;
            jobs.push(Job {
                entry: e,
                metrics: Some(job_metrics(&r)),
            });
            continue;
        }
        // the first stage without results names why
        let tm = read_manifest(&train_dir(out, &e.train_id));
        let (stage, man) = match &tm {
            Some(t) if t.status == JobStatus::Done => ("simulate", m.as_ref()),
            _ => ("train", tm.as_ref()),
        };
        let (status, error) = match man {
            None => ("missing", String::new()),
            Some(x) => match x.status {
                JobStatus::Running => ("running", String::new()),
                JobStatus::Failed => ("failed", x.error.clone().unwrap_or_default()),
                JobStatus::Done => ("missing", "manifest done, results.json absent".into()),
            },
        };
        missing.push(MissingJob {
            job_id: e.job_id.clone(),
            train_id: e.train_id.clone(),
            stage: stage.into(),
            status: status.into(),
            error,
            values: e.values.clone(),
        });
        jobs.push(Job {
            entry: e,
            metrics: None,
        });
    }
    let mut files = Vec::new();

    // results.csv: tidy, one row per job x metric, in the index's job order
    let mut header: Vec<String> = vec!["job_id".into(), "train_id".into()];
    header.extend(keys.iter().cloned());
    header.extend(["w".into(), "metric".into(), "value".into()]);
    let mut rows: Vec<Vec<String>> = Vec::new();
    for j in &jobs {
        let Some(ms) = &j.metrics else { continue };
        for (k, v) in ms {
            let mut row = vec![j.entry.job_id.clone(), j.entry.train_id.clone()];
            row.extend(
                keys.iter()
                    .map(|k| j.entry.values.get(k).cloned().unwrap_or_default()),
            );
            row.extend([field(j.entry.w), k.clone(), field(*v)]);
            rows.push(row);
        }
    }
    let n_rows = rows.len();
    let hdr: Vec<&str> = header.iter().map(String::as_str).collect();
    let p = dest.join("results.csv");
    write_csv_table(&p, &hdr, rows).map_err(|e| io(&p, e))?;
    files.push(p);

    // the cells: groups over the training seed, in order of first appearance
    let mut cells: Vec<Cell> = Vec::new();
    let mut metric_order: Vec<String> = Vec::new();
    {
        let mut by_group: BTreeMap<Vec<String>, usize> = BTreeMap::new();
        let mut samples: Vec<BTreeMap<String, Vec<f64>>> = Vec::new();
        for j in &jobs {
            let g = group_of(j.entry, &keys);
            let ix = *by_group.entry(g.clone()).or_insert_with(|| {
                cells.push(Cell {
                    values: g,
                    jobs: 0,
                    missing: 0,
                    w: j.entry.w,
                    stats: BTreeMap::new(),
                });
                samples.push(BTreeMap::new());
                cells.len() - 1
            });
            cells[ix].jobs += 1;
            match &j.metrics {
                None => cells[ix].missing += 1,
                Some(ms) => {
                    for (k, v) in ms {
                        if !metric_order.contains(k) {
                            metric_order.push(k.clone());
                        }
                        samples[ix].entry(k.clone()).or_default().push(*v);
                    }
                }
            }
        }
        for (c, s) in cells.iter_mut().zip(samples) {
            c.stats = s.into_iter().map(|(k, v)| (k, Summary::of(&v))).collect();
        }
    }
    let group_keys: Vec<String> = keys
        .iter()
        .filter(|k| k.as_str() != SEED_AXIS)
        .cloned()
        .collect();

    // summary.csv: one row per cell x metric
    let mut header: Vec<String> = group_keys.clone();
    header.extend(
        ["metric", "n", "missing", "mean", "sd", "ci95_lo", "ci95_hi"]
            .iter()
            .map(|s| s.to_string()),
    );
    let mut rows: Vec<Vec<String>> = Vec::new();
    for c in &cells {
        for k in &metric_order {
            let Some(s) = c.stats.get(k) else { continue };
            let mut row = c.values.clone();
            row.extend([
                k.clone(),
                s.n.to_string(),
                (c.jobs - s.n).to_string(),
                field(s.mean),
                field(s.sd),
                field(s.ci_lo()),
                field(s.ci_hi()),
            ]);
            rows.push(row);
        }
    }
    let hdr: Vec<&str> = header.iter().map(String::as_str).collect();
    let p = dest.join("summary.csv");
    write_csv_table(&p, &hdr, rows).map_err(|e| io(&p, e))?;
    files.push(p);

    // missing.csv
    let mut header: Vec<String> = ["job_id", "train_id", "stage", "status", "error"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    header.extend(keys.iter().cloned());
    let hdr: Vec<&str> = header.iter().map(String::as_str).collect();
    let p = dest.join("missing.csv");
    write_csv_table(
        &p,
        &hdr,
        missing.iter().map(|m| {
            let mut row = vec![
                m.job_id.clone(),
                m.train_id.clone(),
                m.stage.clone(),
                m.status.clone(),
                m.error.clone(),
            ];
            row.extend(
                keys.iter()
                    .map(|k| m.values.get(k).cloned().unwrap_or_default()),
            );
            row
        }),
    )
    .map_err(|e| io(&p, e))?;
    files.push(p);

    // summary.md
    let headline: Vec<(&str, &str)> = HEADLINE
        .iter()
        .copied()
        .filter(|(k, _)| metric_order.iter().any(|m| m == k))
        .collect();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "Sweep `{}`: {} of {} jobs merged; mean ± 95 % CI half-width (sd) over training seeds.\n",
        // the file name only: the tables hold no path (sharded and unsharded runs match)
        Path::new(&index.grid)
            .file_name()
            .map_or(index.grid.clone(), |f| f.to_string_lossy().into_owned()),
        jobs.len() - missing.len(),
        jobs.len()
    );
    let _ = write!(md, "|");
    for k in &group_keys {
        let _ = write!(md, " {k} |");
    }
    let _ = write!(md, " n |");
    for (_, label) in &headline {
        let _ = write!(md, " {label} |");
    }
    let _ = writeln!(md);
    let _ = writeln!(
        md,
        "|{}",
        "---|".repeat(group_keys.len() + 1 + headline.len())
    );
    for c in &cells {
        let _ = write!(md, "|");
        for v in &c.values {
            let _ = write!(md, " {v} |");
        }
        let _ = write!(md, " {} of {} |", c.jobs - c.missing, c.jobs);
        for (k, _) in &headline {
            let cell = match c.stats.get(*k) {
                Some(s) if s.n > 0 => {
                    let d = digits(s.mean);
                    if s.n >= 2 {
                        format!("{:.d$} ± {:.d$} ({:.d$})", s.mean, s.ci_half, s.sd)
                    } else {
                        format!("{:.d$}", s.mean)
                    }
                }
                _ => "–".into(),
            };
            let _ = write!(md, " {cell} |");
        }
        let _ = writeln!(md);
    }
    if missing.is_empty() {
        let _ = writeln!(md, "\nNo job is missing.");
    } else {
        let _ = writeln!(
            md,
            "\n{} job(s) without results (`missing.csv`):\n\n| job | training | stage | status | values |\n|---|---|---|---|---|",
            missing.len()
        );
        for m in &missing {
            let vals: Vec<String> = m.values.iter().map(|(k, v)| format!("{k}={v}")).collect();
            let st = if m.error.is_empty() {
                m.status.clone()
            } else {
                format!("{}: {}", m.status, m.error.replace('|', "/"))
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} |",
                m.job_id,
                m.train_id,
                m.stage,
                st,
                vals.join(" ")
            );
        }
    }
    let p = dest.join("summary.md");
    write_atomic(&p, md.as_bytes()).map_err(|e| io(&p, e))?;
    files.push(p);

    files.extend(figures(&dest, &group_keys, &cells, &headline)?);
    Ok(MergeReport {
        jobs: jobs.len(),
        done: jobs.len() - missing.len(),
        missing,
        rows: n_rows,
        markdown: md,
        files,
    })
}

/// Decimals for a value in the markdown summary (3 significant digits, at most 6 decimals).
fn digits(v: f64) -> usize {
    if !v.is_finite() || v == 0.0 {
        return 3;
    }
    let mag = v.abs().log10().floor() as i64;
    (2 - mag).clamp(0, 6) as usize
}

fn parse_num(s: &str) -> Option<f64> {
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// A file-name-safe form of a key.
fn slug(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// The figures: metric vs each numeric swept axis (or vs w), heat maps of two swept axes.
fn figures(
    dest: &Path,
    group_keys: &[String],
    cells: &[Cell],
    headline: &[(&str, &str)],
) -> Result<Vec<PathBuf>, SweepError> {
    let mut files = Vec::new();
    if cells.is_empty() || headline.is_empty() {
        return Ok(files);
    }
    let plot_err = |p: &Path, e: crate::plot::PlotError| io(p, e);
    // distinct values per group key, in order of appearance
    let distinct = |k: usize| -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for c in cells {
            if !v.contains(&c.values[k]) {
                v.push(c.values[k].clone());
            }
        }
        v
    };
    let swept: Vec<usize> = (0..group_keys.len())
        .filter(|&k| distinct(k).len() >= 2)
        .collect();
    let profile_ix = group_keys.iter().position(|k| k == "profile");
    // x axes: numeric swept keys other than the profile; else the training w
    let mut x_axes: Vec<(String, Option<usize>)> = swept
        .iter()
        .filter(|&&k| Some(k) != profile_ix && k < group_keys.len())
        .filter(|&&k| {
            cells
                .iter()
                .all(|c| c.values[k].is_empty() || parse_num(&c.values[k]).is_some())
        })
        .map(|&k| (group_keys[k].clone(), Some(k)))
        .collect();
    if x_axes.is_empty() {
        let mut ws: Vec<f64> = cells.iter().map(|c| c.w).collect();
        ws.sort_by(f64::total_cmp);
        ws.dedup();
        if ws.len() >= 2 {
            x_axes.push(("w".into(), None));
        }
    }
    for (name, kx) in &x_axes {
        let x_of = |c: &Cell| match kx {
            Some(k) => parse_num(&c.values[*k]).unwrap_or(f64::NAN),
            None => c.w,
        };
        // lines: the profile if it is a grid key, else the other keys (not the x axis, and
        // not network.w when x is w)
        let line_keys: Vec<usize> = swept
            .iter()
            .copied()
            .filter(|&k| Some(k) != *kx)
            .filter(|&k| kx.is_some() || (group_keys[k] != "network.w" && Some(k) != profile_ix))
            .collect();
        let mut lines: Vec<(String, Vec<&Cell>)> = Vec::new();
        for c in cells {
            let label: Vec<String> = line_keys
                .iter()
                .map(|&k| {
                    if Some(k) == profile_ix {
                        c.values[k].clone()
                    } else {
                        format!("{}={}", group_keys[k], c.values[k])
                    }
                })
                .collect();
            let label = label.join(" ");
            match lines.iter_mut().find(|(l, _)| *l == label) {
                Some((_, v)) => v.push(c),
                None => lines.push((label, vec![c])),
            }
        }
        let xs: Vec<f64> = cells.iter().map(x_of).filter(|v| v.is_finite()).collect();
        let log_x = xs.iter().all(|&v| v > 0.0)
            && xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                / xs.iter().cloned().fold(f64::INFINITY, f64::min)
                >= 20.0;
        let panels: Vec<Panel> = headline
            .iter()
            .map(|(k, label)| {
                let series = lines
                    .iter()
                    .enumerate()
                    .map(|(i, (l, cs))| {
                        let mut pts: Vec<(f64, f64, f64)> = cs
                            .iter()
                            .filter_map(|c| {
                                let s = c.stats.get(*k)?;
                                let x = x_of(c);
                                x.is_finite().then(|| {
                                    (
                                        x,
                                        s.mean,
                                        if s.ci_half.is_finite() {
                                            s.ci_half
                                        } else {
                                            0.0
                                        },
                                    )
                                })
                            })
                            .collect();
                        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                        Series::line(
                            l.clone(),
                            pts.iter().map(|p| p.0).collect(),
                            pts.iter().map(|p| p.1).collect(),
                        )
                        .with_band(pts.iter().map(|p| p.2).collect())
                        .with_color(PALETTE[i % PALETTE.len()])
                        .with_marker(3)
                    })
                    .collect();
                Panel::Line(LineChart {
                    title: label.to_string(),
                    x_label: name.clone(),
                    y_label: String::new(),
                    series,
                    log_x,
                    legend: if lines.len() > 1 {
                        Legend::UpperRight
                    } else {
                        Legend::None
                    },
                    ..LineChart::default()
                })
            })
            .collect();
        let cols = 3.min(panels.len());
        let rows = panels.len().div_ceil(cols);
        let fig = Figure::grid(
            format!("Sweep: headline metrics against {name} (mean, 95 % CI over training seeds)"),
            rows,
            cols,
            panels,
        )
        .with_size(420 * cols as u32, 300 * rows as u32 + 40);
        let stem = dest.join(format!("vs_{}", slug(name)));
        let saved = fig.save(&stem).map_err(|e| plot_err(&stem, e))?;
        files.extend([saved.png, saved.svg]);
    }
    // heat maps: every pair of swept keys; the other swept keys fixed per figure (at most 6)
    for (ia, &a) in swept.iter().enumerate() {
        for &b in &swept[ia + 1..] {
            let others: Vec<usize> = swept
                .iter()
                .copied()
                .filter(|&k| k != a && k != b)
                .collect();
            let mut combos: Vec<Vec<String>> = Vec::new();
            for c in cells {
                let v: Vec<String> = others.iter().map(|&k| c.values[k].clone()).collect();
                if !combos.contains(&v) {
                    combos.push(v);
                }
            }
            for (ci, combo) in combos.iter().enumerate().take(6) {
                let sel: Vec<&Cell> = cells
                    .iter()
                    .filter(|c| others.iter().zip(combo).all(|(&k, v)| &c.values[k] == v))
                    .collect();
                let fixed: Vec<String> = others
                    .iter()
                    .zip(combo)
                    .map(|(&k, v)| format!("{}={v}", group_keys[k]))
                    .collect();
                let mut name = format!(
                    "heatmap_{}_x_{}",
                    slug(&group_keys[a]),
                    slug(&group_keys[b])
                );
                if combos.len() > 1 {
                    let _ = write!(name, "_{ci}");
                }
                let stem = dest.join(name);
                let hm = HeatMap {
                    title: format!(
                        "Sweep: means over training seeds{}",
                        if fixed.is_empty() {
                            String::new()
                        } else {
                            format!(" ({})", fixed.join(", "))
                        }
                    ),
                    x_key: group_keys[a].clone(),
                    y_key: group_keys[b].clone(),
                    xs: distinct(a),
                    ys: distinct(b),
                    panels: headline
                        .iter()
                        .map(|(k, label)| {
                            let v = sel
                                .iter()
                                .filter_map(|c| {
                                    let s = c.stats.get(*k)?;
                                    Some((c.values[a].clone(), c.values[b].clone(), s.mean))
                                })
                                .collect();
                            (label.to_string(), v)
                        })
                        .collect(),
                };
                files.extend(hm.save(&stem)?);
            }
        }
    }
    Ok(files)
}

/// The cells of one heat-map panel: (x value, y value, mean).
type HeatCells = Vec<(String, String, f64)>;

/// A heat map figure: one panel per metric, cells (x value, y value) coloured by the mean.
struct HeatMap {
    title: String,
    x_key: String,
    y_key: String,
    xs: Vec<String>,
    ys: Vec<String>,
    /// (panel title, [(x value, y value, mean)]).
    panels: Vec<(String, HeatCells)>,
}

/// Viridis-like colour of `t` in 0..=1 (five anchor colours, linear between).
fn colour(t: f64) -> RGBColor {
    const ANCHORS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * 4.0;
    let i = (x.floor() as usize).min(3);
    let f = x - i as f64;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    let l = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(l(a.0, b.0), l(a.1, b.1), l(a.2, b.2))
}

impl HeatMap {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        root.fill(&WHITE).map_err(e)?;
        let body = root
            .titled(&self.title, ("sans-serif", 18).into_font())
            .map_err(e)?;
        let cols = 3.min(self.panels.len()).max(1);
        let rows = self.panels.len().div_ceil(cols);
        let areas = body.split_evenly((rows, cols));
        let (nx, ny) = (self.xs.len() as f64, self.ys.len() as f64);
        for (area, (title, vals)) in areas.iter().zip(&self.panels) {
            let finite: Vec<f64> = vals.iter().map(|v| v.2).filter(|v| v.is_finite()).collect();
            let lo = finite.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = finite.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let mut chart = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 14))
                .margin(8)
                .x_label_area_size(34)
                .y_label_area_size(70)
                .build_cartesian_2d(0.0..nx, 0.0..ny)
                .map_err(e)?;
            let xs = self.xs.clone();
            let ys = self.ys.clone();
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(0)
                .y_labels(0)
                .x_desc(self.x_key.as_str())
                .y_desc(self.y_key.as_str())
                .axis_desc_style(("sans-serif", 12))
                .draw()
                .map_err(e)?;
            for (x, y, v) in vals {
                let (Some(ix), Some(iy)) = (
                    xs.iter().position(|a| a == x),
                    ys.iter().position(|a| a == y),
                ) else {
                    continue;
                };
                let t = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
                let (x0, y0) = (ix as f64, iy as f64);
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x0, y0), (x0 + 1.0, y0 + 1.0)],
                        colour(t).filled(),
                    )))
                    .map_err(e)?;
                let text_col = if t > 0.6 { BLACK } else { WHITE };
                let d = digits(*v);
                chart
                    .draw_series(std::iter::once(Text::new(
                        if v.is_finite() {
                            format!("{v:.d$}")
                        } else {
                            "–".into()
                        },
                        (x0 + 0.5, y0 + 0.5),
                        ("sans-serif", 13).into_font().color(&text_col).pos(
                            plotters::style::text_anchor::Pos::new(
                                plotters::style::text_anchor::HPos::Center,
                                plotters::style::text_anchor::VPos::Center,
                            ),
                        ),
                    )))
                    .map_err(e)?;
            }
            // tick labels at the cell centres
            let font = ("sans-serif", 12).into_font();
            for (ix, x) in xs.iter().enumerate() {
                chart
                    .draw_series(std::iter::once(Text::new(
                        x.clone(),
                        (ix as f64 + 0.5, 0.0),
                        font.clone().into_text_style(area).pos(
                            plotters::style::text_anchor::Pos::new(
                                plotters::style::text_anchor::HPos::Center,
                                plotters::style::text_anchor::VPos::Top,
                            ),
                        ),
                    )))
                    .map_err(e)?;
            }
            for (iy, y) in ys.iter().enumerate() {
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("{y} "),
                        (0.0, iy as f64 + 0.5),
                        font.clone().into_text_style(area).pos(
                            plotters::style::text_anchor::Pos::new(
                                plotters::style::text_anchor::HPos::Right,
                                plotters::style::text_anchor::VPos::Center,
                            ),
                        ),
                    )))
                    .map_err(e)?;
            }
        }
        root.present().map_err(e)
    }

    /// Writes `<stem>.png` and `<stem>.svg` atomically.
    fn save(&self, stem: &Path) -> Result<Vec<PathBuf>, SweepError> {
        crate::plot::ensure_font().map_err(|e| io(stem, e))?;
        let cols = 3.min(self.panels.len()).max(1) as u32;
        let rows = self.panels.len().div_ceil(cols as usize).max(1) as u32;
        let size = (360 * cols, 300 * rows + 40);
        let png = stem.with_extension("png");
        let svg = stem.with_extension("svg");
        if let Some(dir) = png.parent() {
            std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        }
        let tmp = crate::io::atomic::temp_beside(&png, ".png").map_err(|e| io(&png, e))?;
        {
            let root = BitMapBackend::new(tmp.path(), size).into_drawing_area();
            self.draw(&root).map_err(|e| io(&png, e))?;
        }
        crate::io::atomic::make_readable(tmp.path()).map_err(|e| io(&png, e))?;
        tmp.persist(&png).map_err(|e| io(&png, e.error))?;
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
            self.draw(&root).map_err(|e| io(&svg, e))?;
        }
        write_atomic(&svg, text.as_bytes()).map_err(|e| io(&svg, e))?;
        Ok(vec![png, svg])
    }
}
