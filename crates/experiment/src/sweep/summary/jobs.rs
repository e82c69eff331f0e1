//! The jobs of a summary: each job's status and results, the pairs present, and the
//! formatting of values in the tables.

use std::path::Path;

use crate::analysis::stats::median;
use crate::studies::simulate::EVIDENCE;
use crate::sweep::jobs::{
    read_manifest, sim_dir, IndexEntry, JobStatus, SimResults, SweepIndex, RESULTS,
};
use crate::sweep::SweepError;

/// The protocol columns of the tables.
pub(super) const PROTOCOL: [&str; 4] = [
    "protocol_p_i",
    "protocol_p_b",
    "protocol_p_i_after",
    "protocol_p_b_after",
];

/// The label of pair (i, h), e.g. `BC`.
pub(super) fn pair_label(i: &str, h: &str) -> String {
    format!("{i}{h}")
}

/// A job of the index, its status and its results when done.
pub(super) struct Job<'a> {
    pub(super) entry: &'a IndexEntry,
    pub(super) status: String,
    pub(super) res: Option<SimResults>,
}

impl Job<'_> {
    /// Median latency over the job's runs with intention != evidence that switched.
    pub(super) fn latency(&self) -> f64 {
        self.res.as_ref().map_or(f64::NAN, |r| {
            let l: Vec<f64> = r
                .runs
                .iter()
                .filter(|x| x.intention != x.evidence)
                .filter_map(|x| x.latency.map(|v| v as f64))
                .collect();
            median(&l)
        })
    }
}

pub(super) fn f(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        v.to_string()
    }
}

pub(super) fn io(p: &Path, e: impl std::fmt::Display) -> SweepError {
    SweepError::Io {
        path: p.to_path_buf(),
        message: e.to_string(),
    }
}

/// The protocol stage's p(I), p(B), p(I) and p(B) after the preroll (NaN without it).
pub(super) fn protocol_vals(r: &SimResults) -> [f64; 4] {
    r.protocol
        .as_ref()
        .map_or([f64::NAN; 4], |p| [p.p_i, p.p_b, p.p_i_after, p.p_b_after])
}

/// Each job of the index with its status, and its results when its manifest says done.
pub(super) fn load_jobs<'a>(out: &Path, index: &'a SweepIndex) -> Result<Vec<Job<'a>>, SweepError> {
    let mut jobs = Vec::new();
    for e in &index.jobs {
        let dir = sim_dir(out, &e.job_id);
        let m = read_manifest(&dir);
        let (status, res) = match m {
            None => ("missing".to_string(), None),
            Some(m) => match m.status {
                JobStatus::Done => {
                    let p = dir.join(RESULTS);
                    let text = std::fs::read_to_string(&p).map_err(|x| io(&p, x))?;
                    let r: SimResults = serde_json::from_str(&text)
                        .map_err(|x| io(&p, format!("malformed: {x}")))?;
                    ("done".to_string(), Some(r))
                }
                JobStatus::Running => ("running".to_string(), None),
                JobStatus::Failed => (format!("failed: {}", m.error.unwrap_or_default()), None),
            },
        };
        jobs.push(Job {
            entry: e,
            status,
            res,
        });
    }
    Ok(jobs)
}

/// The pairs present, in A/B/C order.
pub(super) fn present_pairs(jobs: &[Job]) -> Vec<(String, String)> {
    let mut pairs: Vec<(String, String)> = Vec::new();
    for i in EVIDENCE {
        for h in EVIDENCE {
            if jobs.iter().any(|j| {
                j.res
                    .as_ref()
                    .is_some_and(|r| r.pairs.iter().any(|p| p.intention == i && p.evidence == h))
            }) {
                pairs.push((i.to_string(), h.to_string()));
            }
        }
    }
    pairs
}
