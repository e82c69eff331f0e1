//! Summaries of a sweep directory: `per_seed.csv` (one row per job), `summary.csv` and
//! `summary.md` (grouped by every grid key except the training seed: mean, sd and Student-t
//! 95 % CI over training seeds, per-transition k/n and switch latency) and the figure
//! `compliance_vs_w.{png,svg}` (p(I) and switch latency against the training `w`, log x axis,
//! CI bands, the paper's three points).

mod figure;
mod jobs;
mod markdown;
mod tables;

use std::path::{Path, PathBuf};

use figure::compliance_figure;
use jobs::{io, load_jobs, present_pairs};
use markdown::summary_md;
use tables::{summary_rows, write_per_seed, write_summary_csv};

use super::grid::SEED_AXIS;
use super::jobs::SweepIndex;
use super::SweepError;

/// What [`summarize`] found and wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct SummaryReport {
    /// Jobs of the grid.
    pub jobs: usize,
    /// Jobs with results.
    pub done: usize,
    /// Jobs without results: id and status (`missing`, `running`, `failed: ...`).
    pub missing: Vec<(String, String)>,
    /// `summary.md`.
    pub markdown: String,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// Summarises the jobs listed in `out/sweep.json` (see the module docs); jobs without results
/// are listed as missing, not an error.
pub fn summarize(out: &Path) -> Result<SummaryReport, SweepError> {
    let index = SweepIndex::load(out)?;
    let jobs = load_jobs(out, &index)?;
    let pairs = present_pairs(&jobs);
    let keys = &index.keys;
    let mut files = Vec::new();
    let has_protocol = jobs
        .iter()
        .any(|j| j.res.as_ref().is_some_and(|r| r.protocol.is_some()));
    files.push(write_per_seed(out, keys, &jobs, &pairs, has_protocol)?);
    let gkeys: Vec<&String> = keys.iter().filter(|k| k.as_str() != SEED_AXIS).collect();
    let summary_rows = summary_rows(&jobs, &gkeys, &pairs);
    files.push(write_summary_csv(
        out,
        &gkeys,
        &pairs,
        has_protocol,
        &summary_rows,
    )?);
    let (md, done, missing) =
        summary_md(&index, &jobs, &gkeys, &pairs, has_protocol, &summary_rows);
    let p = out.join("summary.md");
    crate::io::atomic::write_atomic(&p, md.as_bytes()).map_err(|e| io(&p, e))?;
    files.push(p);
    files.extend(compliance_figure(out, &gkeys, &summary_rows)?);
    Ok(SummaryReport {
        jobs: jobs.len(),
        done,
        missing,
        markdown: md,
        files,
    })
}
