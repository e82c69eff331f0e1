//! The figures of a merge: each headline metric against a swept axis with CI bands, and
//! heat maps of two swept axes.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::metrics::{digits, io, parse_num, slug};
use super::tables::Cell;
use crate::io::atomic::write_atomic;
use crate::plot::{Figure, Legend, LineChart, Panel, Series, PALETTE};
use crate::sweep::SweepError;

/// The figures: metric vs each numeric swept axis (or vs w), heat maps of two swept axes.
pub(super) fn figures(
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
        let tmp = hri_common::AtomicFile::with_suffix(&png, ".png")
            .map_err(|e| io(&png, hri_common::strip_path(e)))?;
        {
            let root = BitMapBackend::new(tmp.temp_path(), size).into_drawing_area();
            self.draw(&root).map_err(|e| io(&png, e))?;
        }
        tmp.commit()
            .map_err(|e| io(&png, hri_common::strip_path(e)))?;
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
            self.draw(&root).map_err(|e| io(&svg, e))?;
        }
        write_atomic(&svg, text.as_bytes()).map_err(|e| io(&svg, e))?;
        Ok(vec![png, svg])
    }
}
