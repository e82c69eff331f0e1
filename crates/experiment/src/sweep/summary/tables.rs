//! The two tables: `per_seed.csv` (one row per job) and `summary.csv` (one row per group of
//! jobs over training seeds), and the statistics of a group.

use std::path::{Path, PathBuf};

use super::jobs::{f, io, pair_label, protocol_vals, Job, PROTOCOL};
use crate::analysis::stats::{median, Summary};
use crate::io::run::write_csv_table;
use crate::sweep::grid::format_number;
use crate::sweep::jobs::SimResults;
use crate::sweep::SweepError;

/// Writes `per_seed.csv` and returns its path.
pub(super) fn write_per_seed(
    out: &Path,
    keys: &[String],
    jobs: &[Job],
    pairs: &[(String, String)],
    has_protocol: bool,
) -> Result<PathBuf, SweepError> {
    let mut header: Vec<String> = ["job_id", "train_id", "status"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    header.extend(keys.iter().cloned());
    header.extend(
        [
            "w",
            "train_seed",
            "preroll",
            "p_i",
            "p_i_after",
            "switched_runs",
            "runs",
            "median_latency",
            "final_recon",
            "final_loss",
            "final_gen_mse",
        ]
        .iter()
        .map(|s| s.to_string()),
    );
    for (i, h) in pairs {
        let l = pair_label(i, h);
        for s in ["k", "n", "latency", "p_i_after"] {
            header.push(format!("{l}_{s}"));
        }
    }
    if has_protocol {
        header.extend(PROTOCOL.iter().map(|s| s.to_string()));
    }
    let rows: Vec<Vec<String>> = jobs
        .iter()
        .map(|j| {
            let e = j.entry;
            let mut row = vec![e.job_id.clone(), e.train_id.clone(), j.status.clone()];
            row.extend(
                keys.iter()
                    .map(|k| e.values.get(k).cloned().unwrap_or_default()),
            );
            row.push(format_number(e.w));
            row.push(e.train_seed.to_string());
            row.push(e.preroll.to_string());
            match &j.res {
                None => row.extend(std::iter::repeat_n(
                    String::new(),
                    8 + 4 * pairs.len() + if has_protocol { 4 } else { 0 },
                )),
                Some(r) => {
                    let other: Vec<_> = r
                        .runs
                        .iter()
                        .filter(|x| x.intention != x.evidence)
                        .collect();
                    row.push(f(r.p_i));
                    row.push(f(r.p_i_after));
                    row.push(
                        other
                            .iter()
                            .filter(|x| x.latency.is_some())
                            .count()
                            .to_string(),
                    );
                    row.push(other.len().to_string());
                    row.push(f(j.latency()));
                    let fin = r.train_final.as_ref();
                    row.push(fin.map_or(String::new(), |l| l.recon.to_string()));
                    row.push(fin.map_or(String::new(), |l| l.loss.to_string()));
                    row.push(fin.map_or(String::new(), |l| l.gen_mse.to_string()));
                    for (i, h) in pairs {
                        match r
                            .pairs
                            .iter()
                            .find(|p| &p.intention == i && &p.evidence == h)
                        {
                            None => row.extend(std::iter::repeat_n(String::new(), 4)),
                            Some(p) => {
                                row.push(p.matched.to_string());
                                row.push(p.seeds.to_string());
                                row.push(p.median_latency.map_or(String::new(), |v| v.to_string()));
                                row.push(f(p.p_i_after));
                            }
                        }
                    }
                    if has_protocol {
                        row.extend(protocol_vals(r).iter().map(|&v| f(v)));
                    }
                }
            }
            row
        })
        .collect();
    let hr: Vec<&str> = header.iter().map(String::as_str).collect();
    let p = out.join("per_seed.csv");
    write_csv_table(&p, &hr, rows).map_err(|e| io(&p, e))?;
    Ok(p)
}

/// The statistics of one group (a grid cell over training seeds).
pub(super) struct Row {
    pub(super) key: Vec<String>,
    pub(super) w: f64,
    pub(super) n_jobs: usize,
    pub(super) p_i: Summary,
    pub(super) p_i_after: Summary,
    pub(super) latency: Summary,
    pub(super) pairs: Vec<(usize, usize, f64)>,
    pub(super) protocol: [Summary; 4],
}

/// Groups the jobs by every key but the training seed, in the order of first appearance, and
/// summarises each group.
pub(super) fn summary_rows(
    jobs: &[Job],
    gkeys: &[&String],
    pairs: &[(String, String)],
) -> Vec<Row> {
    let mut groups: Vec<(Vec<String>, Vec<&Job>)> = Vec::new();
    for j in jobs {
        let g: Vec<String> = gkeys
            .iter()
            .map(|k| j.entry.values.get(*k).cloned().unwrap_or_default())
            .collect();
        match groups.iter_mut().find(|(k, _)| *k == g) {
            Some((_, v)) => v.push(j),
            None => groups.push((g, vec![j])),
        }
    }
    groups
        .iter()
        .map(|(key, js)| {
            let done: Vec<&&Job> = js.iter().filter(|j| j.res.is_some()).collect();
            let vals = |g: &dyn Fn(&SimResults) -> f64| -> Vec<f64> {
                done.iter().filter_map(|j| j.res.as_ref().map(g)).collect()
            };
            let lat: Vec<f64> = done.iter().map(|j| j.latency()).collect();
            let pair_stats = pairs
                .iter()
                .map(|(i, h)| {
                    let mut k = 0;
                    let mut n = 0;
                    let mut l = Vec::new();
                    for j in &done {
                        let r = j.res.as_ref().expect("done");
                        if let Some(p) = r
                            .pairs
                            .iter()
                            .find(|p| &p.intention == i && &p.evidence == h)
                        {
                            n += 1;
                            if 2 * p.matched > p.seeds {
                                k += 1;
                            }
                        }
                        l.extend(
                            r.runs
                                .iter()
                                .filter(|x| &x.intention == i && &x.evidence == h)
                                .filter_map(|x| x.latency.map(|v| v as f64)),
                        );
                    }
                    (k, n, median(&l))
                })
                .collect();
            Row {
                key: key.clone(),
                w: js[0].entry.w,
                n_jobs: js.len(),
                p_i: Summary::of(&vals(&|r| r.p_i)),
                p_i_after: Summary::of(&vals(&|r| r.p_i_after)),
                latency: Summary::of(&lat),
                pairs: pair_stats,
                protocol: [0, 1, 2, 3].map(|k| Summary::of(&vals(&|r| protocol_vals(r)[k]))),
            }
        })
        .collect()
}

/// Writes `summary.csv` and returns its path.
pub(super) fn write_summary_csv(
    out: &Path,
    gkeys: &[&String],
    pairs: &[(String, String)],
    has_protocol: bool,
    summary_rows: &[Row],
) -> Result<PathBuf, SweepError> {
    let mut header: Vec<String> = gkeys.iter().map(|k| k.to_string()).collect();
    header.extend(["w", "n", "missing"].iter().map(|s| s.to_string()));
    for m in ["p_i", "p_i_after", "latency"] {
        for s in ["mean", "sd", "ci_lo", "ci_hi"] {
            header.push(format!("{m}_{s}"));
        }
    }
    for (i, h) in pairs {
        let l = pair_label(i, h);
        for s in ["k", "n", "median_latency"] {
            header.push(format!("{l}_{s}"));
        }
    }
    if has_protocol {
        for m in PROTOCOL {
            for s in ["mean", "sd", "ci_lo", "ci_hi"] {
                header.push(format!("{m}_{s}"));
            }
        }
    }
    let rows: Vec<Vec<String>> = summary_rows
        .iter()
        .map(|r| {
            let mut row = r.key.clone();
            row.push(format_number(r.w));
            row.push(r.p_i.n.to_string());
            row.push((r.n_jobs - r.p_i.n).to_string());
            for s in [&r.p_i, &r.p_i_after, &r.latency] {
                row.extend([f(s.mean), f(s.sd), f(s.ci_lo()), f(s.ci_hi())]);
            }
            for &(k, n, l) in &r.pairs {
                row.extend([k.to_string(), n.to_string(), f(l)]);
            }
            if has_protocol {
                for s in &r.protocol {
                    row.extend([f(s.mean), f(s.sd), f(s.ci_lo()), f(s.ci_hi())]);
                }
            }
            row
        })
        .collect();
    let hr: Vec<&str> = header.iter().map(String::as_str).collect();
    let p = out.join("summary.csv");
    write_csv_table(&p, &hr, rows).map_err(|e| io(&p, e))?;
    Ok(p)
}
