//! Drawing a [`Figure`] with plotters: the panels, line bodies with bands, scatter
//! trajectories with start and end marks, and legends inside or outside the plot.

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::ranges::*;
use super::*;

/// White circle with a black edge at a point: the start of a trajectory.
macro_rules! start_mark {
    ($p:expr) => {
        EmptyElement::at($p)
            + Circle::new((0, 0), 6, WHITE.filled())
            + Circle::new((0, 0), 6, BLACK.stroke_width(2))
    };
}

/// Square in the series colour with a black edge at a point: the end of a trajectory.
macro_rules! end_mark {
    ($p:expr, $c:expr) => {
        EmptyElement::at($p)
            + Rectangle::new([(-5, -5), (5, 5)], $c.filled())
            + Rectangle::new([(-5, -5), (5, 5)], BLACK.stroke_width(1))
    };
}

impl Figure {
    pub(super) fn draw_err<E: std::error::Error + Send + Sync>(
        &self,
        e: DrawingAreaErrorKind<E>,
    ) -> PlotError {
        PlotError::Draw {
            figure: self.title.clone(),
            message: e.to_string(),
        }
    }

    pub(super) fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), PlotError> {
        root.fill(&WHITE).map_err(|e| self.draw_err(e))?;
        let body = if self.title.is_empty() {
            root.clone()
        } else {
            root.titled(
                &self.title,
                (FONT, TITLE_PX).into_font().style(FontStyle::Bold),
            )
            .map_err(|e| self.draw_err(e))?
        };
        let shared_x = if self.share_x {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for p in &self.panels {
                if let Panel::Line(c) = p {
                    let (a, b) = line_x_range(c);
                    lo = lo.min(a);
                    hi = hi.max(b);
                }
            }
            (lo < hi).then_some((lo, hi))
        } else {
            None
        };
        let cells = body.split_evenly((self.rows, self.cols));
        for (i, (cell, panel)) in cells.iter().zip(&self.panels).enumerate() {
            let bottom = i / self.cols == self.rows - 1 || i + self.cols >= self.panels.len();
            let show_x = !self.share_x || bottom;
            match panel {
                Panel::Line(c) => self.draw_line(cell, c, shared_x, show_x)?,
                Panel::Scatter(c) => self.draw_scatter(cell, c)?,
                Panel::Empty => {}
            }
        }
        Ok(())
    }

    fn draw_line<DB: DrawingBackend>(
        &self,
        cell: &DrawingArea<DB, Shift>,
        c: &LineChart,
        shared_x: Option<(f64, f64)>,
        show_x: bool,
    ) -> Result<(), PlotError> {
        let (area, legend_area) =
            split_legend(cell, c.legend, c.series.iter().map(|s| s.label.as_str()));
        let (x0, x1) = c.x_range.or(shared_x).unwrap_or_else(|| line_x_range(c));
        let (y0, y1) = c.y_range.unwrap_or_else(|| line_y_range(c));
        let mut b = ChartBuilder::on(&area);
        if !c.title.is_empty() {
            b.caption(&c.title, (FONT, PANEL_TITLE_PX));
        }
        b.margin(8)
            .margin_right(18)
            .x_label_area_size(if show_x { 52 } else { 8 })
            .y_label_area_size(78);
        match (c.log_x, c.log_y) {
            (false, true) => {
                let chart = b
                    .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                    .map_err(|e| self.draw_err(e))?;
                self.line_body(chart, c, show_x, (y0, y1), legend_area)
            }
            (false, false) => {
                let chart = b
                    .build_cartesian_2d(x0..x1, y0..y1)
                    .map_err(|e| self.draw_err(e))?;
                self.line_body(chart, c, show_x, (y0, y1), legend_area)
            }
            (true, true) => {
                let chart = b
                    .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
                    .map_err(|e| self.draw_err(e))?;
                self.line_body(chart, c, show_x, (y0, y1), legend_area)
            }
            (true, false) => {
                let chart = b
                    .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                    .map_err(|e| self.draw_err(e))?;
                self.line_body(chart, c, show_x, (y0, y1), legend_area)
            }
        }
    }

    fn line_body<'a, DB: DrawingBackend + 'a, X, Y>(
        &self,
        mut chart: ChartContext<'a, DB, Cartesian2d<X, Y>>,
        c: &LineChart,
        show_x: bool,
        (y0, y1): (f64, f64),
        legend_area: Option<DrawingArea<DB, Shift>>,
    ) -> Result<(), PlotError>
    where
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
        Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let blank = |_: &f64| String::new();
        let xr = chart.x_range();
        let x_span = (xr.end - xr.start).abs();
        let y_span = (y1 - y0).abs();
        let x_fmt = move |v: &f64| format_tick(snap_zero(*v, x_span));
        let y_fmt = move |v: &f64| format_tick(snap_zero(*v, y_span));
        let log_fmt = |v: &f64| format_log_tick(*v);
        {
            let mut mesh = chart.configure_mesh();
            mesh.label_style((FONT, TICK_PX))
                .axis_desc_style((FONT, AXIS_DESC_PX))
                .y_desc(&c.y_label)
                .light_line_style(BLACK.mix(0.04))
                .bold_line_style(BLACK.mix(0.12));
            if c.log_x {
                mesh.x_label_formatter(&log_fmt);
            } else {
                mesh.x_label_formatter(&x_fmt);
            }
            if c.log_y {
                mesh.y_label_formatter(&log_fmt);
            } else {
                mesh.y_label_formatter(&y_fmt);
            }
            if show_x {
                mesh.x_desc(&c.x_label);
            } else {
                mesh.x_label_formatter(&blank);
            }
            mesh.draw().map_err(|e| self.draw_err(e))?;
        }
        let valid = |v: f64| v.is_finite() && (!c.log_y || v > 0.0);
        let valid_x = |v: f64| v.is_finite() && (!c.log_x || v > 0.0);
        let clamp_y = |v: f64| v.clamp(y0, y1);
        for &(a, b) in &c.x_spans {
            if a.is_finite() && b.is_finite() {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a.min(b), y0), (a.max(b), y1)],
                        BLACK.mix(0.08).filled(),
                    )))
                    .map_err(|e| self.draw_err(e))?;
            }
        }
        // bands first, so every line is drawn over every band
        for (k, s) in c.series.iter().enumerate() {
            let Some(band) = &s.band else { continue };
            let color = s.color.unwrap_or(PALETTE[k % PALETTE.len()]);
            let pts: Vec<(f64, f64, f64)> = (0..band.len().min(s.x.len()).min(s.y.len()))
                .map(|i| (s.x[i], band.edges(i, s.y[i])))
                .filter(|(x, (lo, hi))| valid_x(*x) && lo.is_finite() && hi.is_finite())
                .map(|(x, (lo, hi))| (x, clamp_y(lo), clamp_y(hi)))
                .collect();
            if pts.len() < 2 {
                continue;
            }
            let poly: Vec<(f64, f64)> = pts
                .iter()
                .map(|p| (p.0, p.2))
                .chain(pts.iter().rev().map(|p| (p.0, p.1)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    poly,
                    color.mix(0.18).filled(),
                )))
                .map_err(|e| self.draw_err(e))?;
        }
        for (k, s) in c.series.iter().enumerate() {
            let color = s.color.unwrap_or(PALETTE[k % PALETTE.len()]);
            let style = color.stroke_width(s.width.max(1));
            let xs: Vec<f64> =
                s.x.iter()
                    .map(|&x| if valid_x(x) { x } else { f64::NAN })
                    .collect();
            let runs = finite_runs(&xs, &s.y, valid);
            let mut first = true;
            for run in runs {
                if let Some(r) = s.marker {
                    let anno = chart
                        .draw_series(
                            run.iter()
                                .map(|&p| Circle::new(p, r.max(1), color.filled())),
                        )
                        .map_err(|e| self.draw_err(e))?;
                    if first
                        && s.style == LineStyle::None
                        && !s.label.is_empty()
                        && legend_area.is_none()
                    {
                        anno.label(&s.label).legend(move |(x, y)| {
                            Circle::new((x + 11, y), r.max(1), color.filled())
                        });
                    }
                }
                let anno = match s.style {
                    LineStyle::Solid => chart
                        .draw_series(LineSeries::new(run, style))
                        .map_err(|e| self.draw_err(e))?,
                    LineStyle::Dashed => chart
                        .draw_series(DashedLineSeries::new(run, 10, 6, style))
                        .map_err(|e| self.draw_err(e))?,
                    LineStyle::None => {
                        first = false;
                        continue;
                    }
                };
                if first && !s.label.is_empty() && legend_area.is_none() {
                    let dashed = s.style == LineStyle::Dashed;
                    anno.label(&s.label).legend(move |(x, y)| {
                        let end = if dashed { x + 8 } else { x + 22 };
                        PathElement::new(vec![(x, y), (end, y)], style)
                    });
                }
                first = false;
            }
        }
        if let Some(pos) = label_position(c.legend) {
            if c.series.iter().any(|s| !s.label.is_empty()) {
                chart
                    .configure_series_labels()
                    .position(pos)
                    .label_font((FONT, LEGEND_PX))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK.mix(0.5))
                    .draw()
                    .map_err(|e| self.draw_err(e))?;
            }
        }
        if let Some(la) = legend_area {
            let items: Vec<(String, LegendMark)> = c
                .series
                .iter()
                .enumerate()
                .filter(|(_, s)| !s.label.is_empty())
                .map(|(k, s)| {
                    let color = s.color.unwrap_or(PALETTE[k % PALETTE.len()]);
                    let mark = if s.style == LineStyle::None {
                        LegendMark::Dot(color)
                    } else {
                        LegendMark::Line(color, s.width.max(1))
                    };
                    (s.label.clone(), mark)
                })
                .collect();
            self.draw_outside_legend(&la, &items)?;
        }
        Ok(())
    }

    fn draw_scatter<DB: DrawingBackend>(
        &self,
        cell: &DrawingArea<DB, Shift>,
        c: &ScatterChart,
    ) -> Result<(), PlotError> {
        let (area, legend_area) = split_legend(
            cell,
            c.legend,
            c.series
                .iter()
                .map(|s| s.label.as_str())
                .chain(["start", "end"]),
        );
        let ((x0, x1), (y0, y1)) = scatter_ranges(c);
        let mut b = ChartBuilder::on(&area);
        if !c.title.is_empty() {
            b.caption(&c.title, (FONT, PANEL_TITLE_PX));
        }
        let mut chart = b
            .margin(8)
            .margin_right(18)
            .x_label_area_size(52)
            .y_label_area_size(78)
            .build_cartesian_2d(
                c.x_range.map_or(x0..x1, |r| r.0..r.1),
                c.y_range.map_or(y0..y1, |r| r.0..r.1),
            )
            .map_err(|e| self.draw_err(e))?;
        let (xa, xb) = {
            let r = chart.x_range();
            (r.start, r.end)
        };
        let (ya, yb) = {
            let r = chart.y_range();
            (r.start, r.end)
        };
        let x_fmt = move |v: &f64| format_tick(snap_zero(*v, (xb - xa).abs()));
        let y_fmt = move |v: &f64| format_tick(snap_zero(*v, (yb - ya).abs()));
        chart
            .configure_mesh()
            .label_style((FONT, TICK_PX))
            .axis_desc_style((FONT, AXIS_DESC_PX))
            .x_desc(&c.x_label)
            .y_desc(&c.y_label)
            .light_line_style(BLACK.mix(0.04))
            .bold_line_style(BLACK.mix(0.12))
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .draw()
            .map_err(|e| self.draw_err(e))?;
        let inside_legend = legend_area.is_none() && label_position(c.legend).is_some();
        let mut any_start = false;
        let mut any_end = false;
        for (k, s) in c.series.iter().enumerate() {
            let color = s.color.unwrap_or(PALETTE[k % PALETTE.len()]);
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            if s.connect && pts.len() > 1 {
                chart
                    .draw_series(LineSeries::new(
                        pts.iter().copied(),
                        color.mix(0.55).stroke_width(1),
                    ))
                    .map_err(|e| self.draw_err(e))?;
            }
            let r = s.point_size;
            let anno = chart
                .draw_series(
                    pts.iter()
                        .filter(|_| r > 0)
                        .map(|&p| Circle::new(p, r, color.filled())),
                )
                .map_err(|e| self.draw_err(e))?;
            if inside_legend && !s.label.is_empty() {
                anno.label(&s.label)
                    .legend(move |(x, y)| Circle::new((x + 8, y), 5, color.filled()));
            }
            if let (true, Some(&p)) = (s.start_marker, pts.first()) {
                any_start = true;
                chart
                    .draw_series(std::iter::once(start_mark!(p)))
                    .map_err(|e| self.draw_err(e))?;
            }
            if let (true, Some(&p)) = (s.end_marker, pts.last()) {
                any_end = true;
                chart
                    .draw_series(std::iter::once(end_mark!(p, color)))
                    .map_err(|e| self.draw_err(e))?;
            }
        }
        if inside_legend {
            if any_start {
                chart
                    .draw_series(std::iter::empty::<Circle<(f64, f64), u32>>())
                    .map_err(|e| self.draw_err(e))?
                    .label("start")
                    .legend(|(x, y)| start_mark!((x + 8, y)));
            }
            if any_end {
                chart
                    .draw_series(std::iter::empty::<Circle<(f64, f64), u32>>())
                    .map_err(|e| self.draw_err(e))?
                    .label("end")
                    .legend(|(x, y)| end_mark!((x + 8, y), RGBColor(128, 128, 128)));
            }
            if let Some(pos) = label_position(c.legend) {
                chart
                    .configure_series_labels()
                    .position(pos)
                    .label_font((FONT, LEGEND_PX))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK.mix(0.5))
                    .draw()
                    .map_err(|e| self.draw_err(e))?;
            }
        }
        if let Some(la) = legend_area {
            let mut items: Vec<(String, LegendMark)> = c
                .series
                .iter()
                .enumerate()
                .filter(|(_, s)| !s.label.is_empty())
                .map(|(k, s)| {
                    let color = s.color.unwrap_or(PALETTE[k % PALETTE.len()]);
                    (s.label.clone(), LegendMark::Dot(color))
                })
                .collect();
            if any_start {
                items.push(("start".into(), LegendMark::Start));
            }
            if any_end {
                items.push(("end".into(), LegendMark::End));
            }
            self.draw_outside_legend(&la, &items)?;
        }
        Ok(())
    }

    fn draw_outside_legend<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        items: &[(String, LegendMark)],
    ) -> Result<(), PlotError> {
        let font = (FONT, LEGEND_PX).into_font();
        for (i, (label, mark)) in items.iter().enumerate() {
            let y = 48 + 26 * i as i32;
            let res = match *mark {
                LegendMark::Line(color, w) => area.draw(&PathElement::new(
                    vec![(6, y), (32, y)],
                    color.stroke_width(w.max(2)),
                )),
                LegendMark::Dot(color) => area.draw(&Circle::new((19, y), 5, color.filled())),
                LegendMark::Start => area.draw(&start_mark!((19, y))),
                LegendMark::End => area.draw(&end_mark!((19, y), RGBColor(128, 128, 128))),
            };
            res.map_err(|e| self.draw_err(e))?;
            area.draw(&Text::new(label.clone(), (40, y - 9), font.clone()))
                .map_err(|e| self.draw_err(e))?;
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Copy)]
enum LegendMark {
    Line(RGBColor, u32),
    Dot(RGBColor),
    Start,
    End,
}

fn label_position(l: Legend) -> Option<SeriesLabelPosition> {
    match l {
        Legend::UpperRight => Some(SeriesLabelPosition::UpperRight),
        Legend::UpperLeft => Some(SeriesLabelPosition::UpperLeft),
        Legend::LowerRight => Some(SeriesLabelPosition::LowerRight),
        Legend::LowerLeft => Some(SeriesLabelPosition::LowerLeft),
        Legend::None | Legend::OutsideRight => None,
    }
}

/// Splits off a legend column on the right when the legend goes outside.
fn split_legend<'a, DB: DrawingBackend>(
    cell: &DrawingArea<DB, Shift>,
    legend: Legend,
    labels: impl Iterator<Item = &'a str>,
) -> (DrawingArea<DB, Shift>, Option<DrawingArea<DB, Shift>>) {
    if legend != Legend::OutsideRight {
        return (cell.clone(), None);
    }
    let longest = labels.map(|l| l.chars().count()).max().unwrap_or(0) as u32;
    let w = (48 + longest * 10).min(cell.dim_in_pixel().0 / 3);
    let (a, b) = cell.split_horizontally(cell.dim_in_pixel().0.saturating_sub(w));
    (a, Some(b))
}
