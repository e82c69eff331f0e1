//! The figure `compliance_vs_w`: p(I) and switch latency against the training `w`, one line
//! per group of the keys other than seed, profile and `w`, with the paper's points.

use std::path::{Path, PathBuf};

use super::jobs::io;
use super::tables::Row;
use crate::analysis::stats::Summary;
use crate::paper::{Profile, PAPER_TABLE2};
use crate::plot::{Figure, Legend, LineChart, LineStyle, Panel, Series, PALETTE};
use crate::sweep::SweepError;

/// Draws `compliance_vs_w.{png,svg}` and returns the two paths.
pub(super) fn compliance_figure(
    out: &Path,
    gkeys: &[&String],
    summary_rows: &[Row],
) -> Result<Vec<PathBuf>, SweepError> {
    let line_keys: Vec<usize> = gkeys
        .iter()
        .enumerate()
        .filter(|(_, k)| !matches!(k.as_str(), "profile" | "network.w"))
        .map(|(i, _)| i)
        .collect();
    let mut lines: Vec<(String, Vec<&Row>)> = Vec::new();
    for r in summary_rows {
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
        Profile::ALL.iter().map(|p| p.w()).collect(),
        PAPER_TABLE2[0].iter().map(|p| p.0).collect(),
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
    Ok(vec![saved.png, saved.svg])
}
