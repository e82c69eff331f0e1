//! Merging a sweep directory: the jobs grouped into grid cells, `results.csv`,
//! `summary.csv`, `summary.md` and `missing.csv`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::figures::figures;
use super::metrics::{digits, field, io, job_metrics, HEADLINE};
use crate::analysis::stats::Summary;
use crate::io::atomic::write_atomic;
use crate::io::run::write_csv_table;
use crate::sweep::grid::SEED_AXIS;
use crate::sweep::jobs::{
    read_manifest, sim_dir, train_dir, IndexEntry, JobStatus, SimResults, SweepIndex, RESULTS,
};
use crate::sweep::SweepError;

/// The sub-directory of the merged outputs.
pub const MERGED_DIR: &str = "merged";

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
pub(super) struct Cell {
    pub(super) values: Vec<String>,
    /// Jobs of the cell, with results or not.
    pub(super) jobs: usize,
    /// Jobs without results.
    pub(super) missing: usize,
    /// w of the cell (the same for all its jobs).
    pub(super) w: f64,
    pub(super) stats: BTreeMap<String, Summary>,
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
