//! `summary.md`: the jobs done and missing, and one table row per group of jobs.

use std::fmt::Write as _;

use super::jobs::Job;
use super::tables::Row;
use crate::analysis::stats::Summary;
use crate::paper::paper_sim_row_text;
use crate::sweep::grid::format_number;
use crate::sweep::jobs::SweepIndex;

/// The text of `summary.md`, the number of jobs done and the jobs without results (id and
/// status).
pub(super) fn summary_md(
    index: &SweepIndex,
    jobs: &[Job],
    gkeys: &[&String],
    pairs: &[(String, String)],
    has_protocol: bool,
    summary_rows: &[Row],
) -> (String, usize, Vec<(String, String)>) {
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
         controller and the observer (p(I) / p(B) after the preroll). Paper Sim row: {}.\n",
        paper_sim_row_text()
    );
    let mut line = String::from("|");
    for k in gkeys {
        let _ = write!(line, " {k} |");
    }
    let _ = write!(line, " w | n | p(I) | p(I) after | latency |");
    for (i, h) in pairs {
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
    for r in summary_rows {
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
    (md, done, missing)
}
