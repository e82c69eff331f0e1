//! Summaries of a sweep directory: `per_seed.csv` (one row per job), `summary.csv` and
//! `summary.md` (grouped by every grid key except the training seed: mean, sd and Student-t
//! 95 % CI over training seeds, per-transition k/n and switch latency) and the figure
//! `compliance_vs_w.{png,svg}` (p(I) and switch latency against the training `w`, log x axis,
//! CI bands, the paper's three points).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::grid::{format_number, SEED_AXIS};
use super::jobs::{read_manifest, sim_dir, JobStatus, SimResults, SweepIndex, RESULTS};
use super::SweepError;
use crate::analysis::stats::{median, Summary};
use crate::io::run::write_csv_table;
use crate::plot::{Figure, Legend, LineChart, LineStyle, Panel, Series, PALETTE};
use crate::studies::simulate::EVIDENCE;

/// The paper's Simulation row: (profile, training `w`, p(I)) (Table II).
pub const PAPER_POINTS: [(&str, f64, f64); 3] = [
    ("rigid", 0.01, 0.466),
    ("moderate", 0.001, 0.761),
    ("flexible", 0.0001, 0.843),
];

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

/// The label of pair (i, h), e.g. `BC`.
fn pair_label(i: &str, h: &str) -> String {
    format!("{i}{h}")
}

struct Job<'a> {
    entry: &'a super::jobs::IndexEntry,
    status: String,
    res: Option<SimResults>,
}

impl Job<'_> {
    /// Median latency over the job's runs with intention != evidence that switched.
    fn latency(&self) -> f64 {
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

fn f(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        v.to_string()
    }
}

fn io(p: &Path, e: impl std::fmt::Display) -> SweepError {
    SweepError::Io {
        path: p.to_path_buf(),
        message: e.to_string(),
    }
}

/// Summarises the jobs listed in `out/sweep.json` (see the module docs); jobs without results
/// are listed as missing, not an error.
pub fn summarize(out: &Path) -> Result<SummaryReport, SweepError> {
    let index = SweepIndex::load(out)?;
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
    // the pairs present, in A/B/C order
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
    let keys = &index.keys;
    let mut files = Vec::new();
    let has_protocol = jobs
        .iter()
        .any(|j| j.res.as_ref().is_some_and(|r| r.protocol.is_some()));
    const PROTOCOL: [&str; 4] = [
        "protocol_p_i",
        "protocol_p_b",
        "protocol_p_i_after",
        "protocol_p_b_after",
    ];
    let protocol_vals = |r: &SimResults| -> [f64; 4] {
        r.protocol
            .as_ref()
            .map_or([f64::NAN; 4], |p| [p.p_i, p.p_b, p.p_i_after, p.p_b_after])
    };

    // per_seed.csv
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
    for (i, h) in &pairs {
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
                    for (i, h) in &pairs {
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
    files.push(p);

    // groups: every key but the training seed, in the order of first appearance
    let gkeys: Vec<&String> = keys.iter().filter(|k| k.as_str() != SEED_AXIS).collect();
    let mut groups: Vec<(Vec<String>, Vec<&Job>)> = Vec::new();
    for j in &jobs {
        let g: Vec<String> = gkeys
            .iter()
            .map(|k| j.entry.values.get(*k).cloned().unwrap_or_default())
            .collect();
        match groups.iter_mut().find(|(k, _)| *k == g) {
            Some((_, v)) => v.push(j),
            None => groups.push((g, vec![j])),
        }
    }
    struct Row {
        key: Vec<String>,
        w: f64,
        n_jobs: usize,
        p_i: Summary,
        p_i_after: Summary,
        latency: Summary,
        pairs: Vec<(usize, usize, f64)>,
        protocol: [Summary; 4],
    }
    let summary_rows: Vec<Row> = groups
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
        .collect();

    // summary.csv
    let mut header: Vec<String> = gkeys.iter().map(|k| k.to_string()).collect();
    header.extend(["w", "n", "missing"].iter().map(|s| s.to_string()));
    for m in ["p_i", "p_i_after", "latency"] {
        for s in ["mean", "sd", "ci_lo", "ci_hi"] {
            header.push(format!("{m}_{s}"));
        }
    }
    for (i, h) in &pairs {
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
    files.push(p);

    // summary.md
    let done = jobs.iter().filter(|j| j.res.is_some()).count();
    let missing: Vec<(String, String)> = jobs
        .iter()
        .filter(|j| j.res.is_none())
        .map(|j| (j.entry.job_id.clone(), j.status.clone()))
        .collect();
    let mut md = String::new();
    let _ = writeln!(md, "# Sweep summary\n");
    let _ = writeln!(
        md,
        "Grid `{}`: {done} of {} jobs done{}.\n",
        index.grid,
        jobs.len(),
        if missing.is_empty() {
            String::new()
        } else {
            format!(
                ", {} without results ({} failed)",
                missing.len(),
                missing.iter().filter(|m| m.1.starts_with("failed")).count()
            )
        }
    );
    let _ = writeln!(
        md,
        "p(I): Sim row, the fraction of steps classified as the evidence, mean over the pairs \
         i != h and the error-regression seeds of a job (all steps / after the preroll); latency: \
         the job's median over its switched runs of the switch step minus the preroll. Mean +- sd \
         [Student-t 95 % CI] over the training seeds (n). Pairs: k/n training seeds whose \
         error-regression seeds matched the evidence in the majority (median latency of the \
         switched runs). Protocol (when run): the protocol's Simulation row with the plant, the \
         controller and the observer (p(I) / p(B) after the preroll). Paper Sim row: rigid \
         0.466, moderate 0.761, flexible 0.843.\n"
    );
    let mut line = String::from("|");
    for k in &gkeys {
        let _ = write!(line, " {k} |");
    }
    let _ = write!(line, " w | n | p(I) | p(I) after | latency |");
    for (i, h) in &pairs {
        let _ = write!(line, " {i}{h} |");
    }
    if has_protocol {
        let _ = write!(line, " protocol p(I) / p(B) after |");
    }
    let _ = writeln!(md, "{line}");
    let _ = writeln!(
        md,
        "|{}",
        "---|".repeat(gkeys.len() + 5 + pairs.len() + usize::from(has_protocol))
    );
    let cell = |s: &Summary, prec: usize| {
        if s.n == 0 {
            "-".to_string()
        } else if s.n == 1 {
            format!("{:.prec$}", s.mean)
        } else {
            format!(
                "{:.prec$} +- {:.prec$} [{:.prec$}, {:.prec$}]",
                s.mean,
                s.sd,
                s.ci_lo(),
                s.ci_hi()
            )
        }
    };
    for r in &summary_rows {
        let mut line = String::from("|");
        for v in &r.key {
            let _ = write!(line, " {v} |");
        }
        let _ = write!(
            line,
            " {} | {}{} | {} | {} | {} |",
            format_number(r.w),
            r.p_i.n,
            if r.n_jobs > r.p_i.n {
                format!(" of {}", r.n_jobs)
            } else {
                String::new()
            },
            cell(&r.p_i, 3),
            cell(&r.p_i_after, 3),
            cell(&r.latency, 1)
        );
        for &(k, n, l) in &r.pairs {
            let lat = if l.is_nan() {
                String::new()
            } else {
                format!(" ({l})")
            };
            let _ = write!(line, " {k}/{n}{lat} |");
        }
        if has_protocol {
            let _ = write!(
                line,
                " {} / {} |",
                cell(&r.protocol[2], 3),
                cell(&r.protocol[3], 3)
            );
        }
        let _ = writeln!(md, "{line}");
    }
    if !missing.is_empty() {
        let _ = writeln!(md, "\nJobs without results:\n");
        for (id, s) in &missing {
            let _ = writeln!(md, "- `{id}`: {s}");
        }
    }
    let p = out.join("summary.md");
    crate::io::atomic::write_atomic(&p, md.as_bytes()).map_err(|e| io(&p, e))?;
    files.push(p);

    // the figure against w: one line per group of the keys other than seed, profile and w
    let line_keys: Vec<usize> = gkeys
        .iter()
        .enumerate()
        .filter(|(_, k)| !matches!(k.as_str(), "profile" | "network.w"))
        .map(|(i, _)| i)
        .collect();
    let mut lines: Vec<(String, Vec<&Row>)> = Vec::new();
    for r in &summary_rows {
        let label = line_keys
            .iter()
            .map(|&i| format!("{} = {}", gkeys[i], r.key[i]))
            .collect::<Vec<_>>()
            .join(", ");
        match lines.iter_mut().find(|(l, _)| *l == label) {
            Some((_, v)) => v.push(r),
            None => lines.push((label, vec![r])),
        }
    }
    let series = |pick: &dyn Fn(&Row) -> Summary| -> Vec<Series> {
        lines
            .iter()
            .enumerate()
            .map(|(k, (label, rows))| {
                let mut rows: Vec<&&Row> = rows.iter().collect();
                rows.sort_by(|a, b| a.w.total_cmp(&b.w));
                let label = if label.is_empty() {
                    "sweep".to_string()
                } else {
                    label.clone()
                };
                Series::line(
                    label,
                    rows.iter().map(|r| r.w).collect(),
                    rows.iter().map(|r| pick(r).mean).collect(),
                )
                .with_band(
                    rows.iter()
                        .map(|r| {
                            let h = pick(r).ci_half;
                            if h.is_finite() {
                                h
                            } else {
                                0.0
                            }
                        })
                        .collect(),
                )
                .with_color(PALETTE[k % PALETTE.len()])
                .with_marker(4)
            })
            .collect()
    };
    let paper = Series::line(
        "paper (Table II)",
        PAPER_POINTS.iter().map(|p| p.1).collect(),
        PAPER_POINTS.iter().map(|p| p.2).collect(),
    )
    .with_style(LineStyle::None)
    .with_marker(7)
    .with_color(plotters::style::RGBColor(0, 0, 0));
    let chart = |title: &str, y: &str, mut s: Vec<Series>, with_paper: bool, range| {
        if with_paper {
            s.push(paper.clone());
        }
        Panel::Line(LineChart {
            title: title.into(),
            x_label: "training meta-prior w".into(),
            y_label: y.into(),
            series: s,
            log_x: true,
            y_range: range,
            legend: Legend::OutsideRight,
            ..LineChart::default()
        })
    };
    // latencies are >= 0: the axis starts at 0 (a CI band below it is clipped)
    let top = summary_rows
        .iter()
        .map(|r| r.latency.mean + r.latency.ci_half.max(0.0))
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let latency_range = (top > 0.0).then_some((0.0, top * 1.05));
    let fig = Figure::grid(
        "Compliance against the training w: mean and 95 % CI over training seeds",
        3,
        1,
        vec![
            chart(
                "Sim row p(I), all steps",
                "p(I)",
                series(&|r| r.p_i),
                true,
                Some((0.0, 1.0)),
            ),
            chart(
                "Sim row p(I), after the preroll",
                "p(I) after preroll",
                series(&|r| r.p_i_after),
                true,
                Some((0.0, 1.0)),
            ),
            chart(
                "Switch latency (median over switched runs)",
                "steps after the preroll",
                series(&|r| r.latency),
                false,
                latency_range,
            ),
        ],
    )
    .with_size(1100, 1300);
    let saved = fig
        .save(out.join("compliance_vs_w"))
        .map_err(|e| io(&out.join("compliance_vs_w"), e))?;
    files.push(saved.png);
    files.push(saved.svg);
    Ok(SummaryReport {
        jobs: jobs.len(),
        done,
        missing,
        markdown: md,
        files,
    })
}
