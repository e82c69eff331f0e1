//! Declarative figures rendered with plotters to PNG and SVG (docs/figures.md).
//!
//! A [`Figure`] is a grid of [`Panel`]s; a panel is a [`LineChart`] (several [`Series`], optional
//! shaded band per series, optional log-y axis) or a [`ScatterChart`] (coloured [`Trajectory`]s
//! with start and end markers, for PCA plots). [`Figure::stacked`] stacks line charts that share
//! the x axis (time-series traces). [`Figure::save`] writes `<stem>.png` and `<stem>.svg`
//! atomically. Text uses DejaVu Sans embedded in the binary (registered with plotters on first
//! use), so figures render on a machine without system fonts.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use crate::io::atomic::{temp_beside, write_atomic};

pub use plotters::style::RGBColor;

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

/// Font family name the embedded DejaVu Sans is registered under.
const FONT: &str = "sans-serif";
/// Figure title size, px.
const TITLE_PX: f64 = 30.0;
/// Panel title size, px.
const PANEL_TITLE_PX: f64 = 22.0;
/// Axis description size, px.
const AXIS_DESC_PX: f64 = 19.0;
/// Tick label size, px.
const TICK_PX: f64 = 16.0;
/// Legend text size, px.
const LEGEND_PX: f64 = 16.0;

/// Colours of the three cognitive profiles, the same in every figure.
pub const PROFILE_COLORS: [(&str, RGBColor); 3] = [
    ("rigid", RGBColor(31, 119, 180)),
    ("moderate", RGBColor(44, 160, 44)),
    ("flexible", RGBColor(214, 39, 40)),
];

/// Colours of the primitives A, B, C, the same in every figure.
pub const PRIMITIVE_COLORS: [(&str, RGBColor); 3] = [
    ("A", RGBColor(255, 127, 14)),
    ("B", RGBColor(148, 103, 189)),
    ("C", RGBColor(23, 190, 207)),
];

/// The colour of a profile or primitive name from [`PROFILE_COLORS`] / [`PRIMITIVE_COLORS`].
pub fn named_color(name: &str) -> Option<RGBColor> {
    PROFILE_COLORS
        .iter()
        .chain(&PRIMITIVE_COLORS)
        .find(|(n, _)| *n == name)
        .map(|(_, c)| *c)
}

/// The default series colours (Tableau 10), used in order when a series has no colour.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// What can go wrong when making a figure.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The figure description is inconsistent.
    #[error("figure '{figure}': {reason}")]
    Invalid {
        /// The figure's title.
        figure: String,
        /// What is wrong (names the panel and series).
        reason: String,
    },
    /// The embedded font could not be registered.
    #[error("cannot register the embedded DejaVu Sans font with plotters")]
    Font,
    /// plotters failed while drawing.
    #[error("figure '{figure}': drawing failed: {message}")]
    Draw {
        /// The figure's title.
        figure: String,
        /// plotters' message.
        message: String,
    },
    /// A file could not be written.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
}

/// Registers DejaVu Sans (regular and bold) as plotters' `sans-serif` once per process.
pub fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

/// Line pattern of a series.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LineStyle {
    /// Continuous line.
    #[default]
    Solid,
    /// Dashes.
    Dashed,
    /// No line: the markers (and band) only.
    None,
}

/// Where a panel's legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// No legend.
    None,
    /// Inside the plot, upper right.
    #[default]
    UpperRight,
    /// Inside the plot, upper left.
    UpperLeft,
    /// Inside the plot, lower right.
    LowerRight,
    /// Inside the plot, lower left.
    LowerLeft,
    /// In a column to the right of the plot.
    OutsideRight,
}

/// One line of a [`LineChart`].
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text (an empty label is left out of the legend).
    pub label: String,
    /// x values.
    pub x: Vec<f64>,
    /// y values (same length as `x`); non-finite values (and non-positive ones on a log axis)
    /// leave a gap.
    pub y: Vec<f64>,
    /// Half-width of a shaded band `y +- band` (e.g. one standard deviation), same length as `y`.
    pub band: Option<Vec<f64>>,
    /// Colour; `None` takes the next [`PALETTE`] entry.
    pub color: Option<RGBColor>,
    /// Line pattern.
    pub style: LineStyle,
    /// Stroke width, px.
    pub width: u32,
    /// Radius (px) of a filled circle drawn at every point; `None` draws none.
    pub marker: Option<u32>,
}

impl Series {
    /// A solid 2-px line.
    pub fn line(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            label: label.into(),
            x,
            y,
            band: None,
            color: None,
            style: LineStyle::Solid,
            width: 2,
            marker: None,
        }
    }

    /// `y` against its index 0, 1, 2, ...
    pub fn indexed(label: impl Into<String>, y: Vec<f64>) -> Self {
        let x = (0..y.len()).map(|i| i as f64).collect();
        Self::line(label, x, y)
    }

    /// Adds a shaded band `y +- half_width`.
    pub fn with_band(mut self, half_width: Vec<f64>) -> Self {
        self.band = Some(half_width);
        self
    }

    /// Sets the colour.
    pub fn with_color(mut self, color: RGBColor) -> Self {
        self.color = Some(color);
        self
    }

    /// Sets the line pattern.
    pub fn with_style(mut self, style: LineStyle) -> Self {
        self.style = style;
        self
    }

    /// Sets the stroke width, px.
    pub fn with_width(mut self, width: u32) -> Self {
        self.width = width;
        self
    }

    /// Draws a filled circle of radius `r` px at every point.
    pub fn with_marker(mut self, r: u32) -> Self {
        self.marker = Some(r);
        self
    }
}

/// A line chart: several series against a common x axis.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LineChart {
    /// Panel title (may be empty).
    pub title: String,
    /// x axis description.
    pub x_label: String,
    /// y axis description.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Logarithmic x axis (non-positive x values leave a gap).
    pub log_x: bool,
    /// Fixed x range; `None` fits the data.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; `None` fits the data (and bands) with a margin.
    pub y_range: Option<(f64, f64)>,
    /// Legend placement.
    pub legend: Legend,
    /// x intervals shaded light grey behind the data (e.g. the periods of a push).
    pub x_spans: Vec<(f64, f64)>,
}

/// One coloured point set of a [`ScatterChart`], e.g. a PCA trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Legend text (empty: not in the legend).
    pub label: String,
    /// The points in time order; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Colour; `None` takes the next [`PALETTE`] entry.
    pub color: Option<RGBColor>,
    /// Join consecutive points with a thin line.
    pub connect: bool,
    /// Dot radius, px (0: no dots).
    pub point_size: u32,
    /// Mark the first point with a white circle with a black edge.
    pub start_marker: bool,
    /// Mark the last point with a square in the series colour with a black edge.
    pub end_marker: bool,
}

impl Trajectory {
    /// Connected dots with start and end markers.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            color: None,
            connect: true,
            point_size: 3,
            start_marker: true,
            end_marker: true,
        }
    }

    /// Unconnected dots without markers.
    pub fn scatter(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            connect: false,
            start_marker: false,
            end_marker: false,
            ..Self::new(label, points)
        }
    }

    /// Sets the colour.
    pub fn with_color(mut self, color: RGBColor) -> Self {
        self.color = Some(color);
        self
    }
}

/// A 2-D scatter / trajectory chart.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScatterChart {
    /// Panel title (may be empty).
    pub title: String,
    /// x axis description.
    pub x_label: String,
    /// y axis description.
    pub y_label: String,
    /// The point sets.
    pub series: Vec<Trajectory>,
    /// Fixed x range; `None` fits the data with a margin.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; `None` fits the data with a margin.
    pub y_range: Option<(f64, f64)>,
    /// Legend placement.
    pub legend: Legend,
}

/// The content of one grid cell.
#[derive(Debug, Clone, PartialEq)]
pub enum Panel {
    /// A line chart.
    Line(LineChart),
    /// A scatter / trajectory chart.
    Scatter(ScatterChart),
    /// Nothing (a blank cell).
    Empty,
}

impl From<LineChart> for Panel {
    fn from(c: LineChart) -> Self {
        Panel::Line(c)
    }
}

impl From<ScatterChart> for Panel {
    fn from(c: ScatterChart) -> Self {
        Panel::Scatter(c)
    }
}

/// A figure: a title over a `rows x cols` grid of panels (row-major).
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Figure title (may be empty).
    pub title: String,
    /// Grid rows.
    pub rows: usize,
    /// Grid columns.
    pub cols: usize,
    /// Panels, row-major; fewer than `rows * cols` leaves blank cells.
    pub panels: Vec<Panel>,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Line charts share one x range, and only the bottom row shows x tick labels and the x
    /// axis description.
    pub share_x: bool,
}

/// The two files written by [`Figure::save`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SavedFigure {
    /// The PNG.
    pub png: PathBuf,
    /// The SVG.
    pub svg: PathBuf,
}

impl Figure {
    /// One panel, 1000 x 650 px.
    pub fn single(panel: impl Into<Panel>) -> Self {
        Self {
            title: String::new(),
            rows: 1,
            cols: 1,
            panels: vec![panel.into()],
            width: 1000,
            height: 650,
            share_x: false,
        }
    }

    /// A grid of panels, sized 650 x 450 px per cell plus the title.
    pub fn grid(title: impl Into<String>, rows: usize, cols: usize, panels: Vec<Panel>) -> Self {
        Self {
            title: title.into(),
            rows,
            cols,
            panels,
            width: 650 * cols.max(1) as u32,
            height: 450 * rows.max(1) as u32 + 50,
            share_x: false,
        }
    }

    /// Line charts stacked in one column, sharing the x axis (e.g. joint angle and torque traces);
    /// `x_label` goes under the bottom panel.
    pub fn stacked(
        title: impl Into<String>,
        x_label: impl Into<String>,
        charts: Vec<LineChart>,
    ) -> Self {
        let n = charts.len();
        let x_label = x_label.into();
        let panels = charts
            .into_iter()
            .map(|mut c| {
                c.x_label = x_label.clone();
                Panel::Line(c)
            })
            .collect();
        Self {
            title: title.into(),
            rows: n,
            cols: 1,
            panels,
            width: 1100,
            height: 260 * n.max(1) as u32 + 110,
            share_x: true,
        }
    }

    /// Sets the title.
    pub fn with_title(mut self, title: impl Into<String>) -> Self {
        self.title = title.into();
        self
    }

    /// Sets the size in pixels.
    pub fn with_size(mut self, width: u32, height: u32) -> Self {
        self.width = width;
        self.height = height;
        self
    }

    fn invalid(&self, reason: String) -> PlotError {
        PlotError::Invalid {
            figure: self.title.clone(),
            reason,
        }
    }

    /// Checks sizes and series lengths; errors name the panel and series.
    pub fn validate(&self) -> Result<(), PlotError> {
        if self.rows == 0 || self.cols == 0 {
            return Err(self.invalid(format!("grid {} x {} is empty", self.rows, self.cols)));
        }
        if self.panels.len() > self.rows * self.cols {
            return Err(self.invalid(format!(
                "{} panels do not fit a {} x {} grid",
                self.panels.len(),
                self.rows,
                self.cols
            )));
        }
        if self.width < 200 || self.height < 150 || self.width > 20_000 || self.height > 20_000 {
            return Err(self.invalid(format!(
                "size {} x {} px is outside 200 x 150 .. 20000 x 20000",
                self.width, self.height
            )));
        }
        for (p, panel) in self.panels.iter().enumerate() {
            let ranges = match panel {
                Panel::Line(c) => {
                    for s in &c.series {
                        if s.x.len() != s.y.len() {
                            return Err(self.invalid(format!(
                                "panel {p} ('{}'), series '{}': {} x values but {} y values",
                                c.title,
                                s.label,
                                s.x.len(),
                                s.y.len()
                            )));
                        }
                        if let Some(b) = &s.band {
                            if b.len() != s.y.len() {
                                return Err(self.invalid(format!(
                                    "panel {p} ('{}'), series '{}': band has {} values but y has {}",
                                    c.title,
                                    s.label,
                                    b.len(),
                                    s.y.len()
                                )));
                            }
                        }
                    }
                    [c.x_range, c.y_range]
                }
                Panel::Scatter(c) => [c.x_range, c.y_range],
                Panel::Empty => [None, None],
            };
            for r in ranges.into_iter().flatten() {
                if !(r.0.is_finite() && r.1.is_finite() && r.0 < r.1) {
                    return Err(self.invalid(format!(
                        "panel {p}: axis range ({}, {}) must be finite with min < max",
                        r.0, r.1
                    )));
                }
            }
            if let Panel::Line(c) = panel {
                if let (true, Some((lo, _))) = (c.log_y, c.y_range) {
                    if lo <= 0.0 {
                        return Err(self.invalid(format!(
                            "panel {p} ('{}'): log y range must be positive, got min {lo}",
                            c.title
                        )));
                    }
                }
                if let (true, Some((lo, _))) = (c.log_x, c.x_range) {
                    if lo <= 0.0 {
                        return Err(self.invalid(format!(
                            "panel {p} ('{}'): log x range must be positive, got min {lo}",
                            c.title
                        )));
                    }
                }
            }
        }
        Ok(())
    }

    /// Renders the figure as an SVG document.
    pub fn render_svg(&self) -> Result<String, PlotError> {
        self.validate()?;
        ensure_font()?;
        let mut svg = String::new();
        {
            let root =
                SVGBackend::with_string(&mut svg, (self.width, self.height)).into_drawing_area();
            self.draw(&root)?;
            root.present().map_err(|e| self.draw_err(e))?;
        }
        Ok(svg)
    }

    /// Renders to `path` as PNG (written directly; use [`Figure::save`] for atomic writes).
    fn render_png_to(&self, path: &Path) -> Result<(), PlotError> {
        let root = BitMapBackend::new(path, (self.width, self.height)).into_drawing_area();
        self.draw(&root)?;
        root.present().map_err(|e| self.draw_err(e))
    }

    /// Writes `<stem>.png` and `<stem>.svg` atomically (the directory is created if needed).
    pub fn save(&self, stem: impl AsRef<Path>) -> Result<SavedFigure, PlotError> {
        let stem = stem.as_ref();
        self.validate()?;
        ensure_font()?;
        let png = stem.with_extension("png");
        let svg = stem.with_extension("svg");
        let dir = crate::io::atomic::parent_dir(&png);
        std::fs::create_dir_all(&dir).map_err(|source| PlotError::Io {
            path: dir.clone(),
            source,
        })?;
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| PlotError::Io { path, source }
        };
        let tmp = temp_beside(&png, ".png").map_err(io(&png))?;
        self.render_png_to(tmp.path())?;
        crate::io::atomic::make_readable(tmp.path()).map_err(io(&png))?;
        tmp.persist(&png).map_err(|e| PlotError::Io {
            path: png.clone(),
            source: e.error,
        })?;
        let text = self.render_svg()?;
        write_atomic(&svg, text.as_bytes()).map_err(io(&svg))?;
        Ok(SavedFigure { png, svg })
    }

    fn draw_err<E: std::error::Error + Send + Sync>(
        &self,
        e: DrawingAreaErrorKind<E>,
    ) -> PlotError {
        PlotError::Draw {
            figure: self.title.clone(),
            message: e.to_string(),
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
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
            let pts: Vec<(f64, f64, f64)> =
                s.x.iter()
                    .zip(&s.y)
                    .zip(band)
                    .filter(|((x, y), b)| valid_x(**x) && y.is_finite() && b.is_finite())
                    .map(|((&x, &y), &b)| (x, clamp_y(y - b.abs()), clamp_y(y + b.abs())))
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

/// Consecutive runs of points where `x` is finite and `valid(y)`.
fn finite_runs(x: &[f64], y: &[f64], valid: impl Fn(f64) -> bool) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut cur = Vec::new();
    for (&a, &b) in x.iter().zip(y) {
        if a.is_finite() && valid(b) {
            cur.push((a, b));
        } else if !cur.is_empty() {
            runs.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs
}

fn min_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((a, b)) => Some((a.min(v), b.max(v))),
        })
}

/// The data's x extent (exact; on a log axis the positive values with a multiplicative 5 %
/// margin), `(0, 1)` without data.
fn line_x_range(c: &LineChart) -> (f64, f64) {
    let xs = c.series.iter().flat_map(|s| s.x.iter().copied());
    if c.log_x {
        return match min_max(xs.filter(|v| *v > 0.0)) {
            None => (0.1, 10.0),
            Some((a, b)) if a == b => (a / 10.0, b * 10.0),
            Some((a, b)) => {
                let pad = (b / a).log10() * 0.05;
                (a / 10f64.powf(pad), b * 10f64.powf(pad))
            }
        };
    }
    match min_max(xs) {
        None => (0.0, 1.0),
        Some((a, b)) if a == b => (a - 0.5, b + 0.5),
        Some(r) => r,
    }
}

/// The data's y extent including bands, with a 5 % margin (multiplicative on a log axis).
fn line_y_range(c: &LineChart) -> (f64, f64) {
    let vals = c.series.iter().flat_map(|s| {
        let band = s.band.as_deref();
        s.y.iter().enumerate().flat_map(move |(i, &y)| {
            let b = band.map_or(0.0, |b| b[i].abs());
            let b = if b.is_finite() { b } else { 0.0 };
            [y - b, y + b, y]
        })
    });
    if c.log_y {
        // the lower band edge may be <= 0 on a log axis: fit the positive values only
        match min_max(vals.filter(|v| *v > 0.0)) {
            None => (0.1, 10.0),
            Some((a, b)) if a == b => (a / 10.0, b * 10.0),
            Some((a, b)) => {
                let pad = (b / a).log10() * 0.05;
                (a / 10f64.powf(pad), b * 10f64.powf(pad))
            }
        }
    } else {
        match min_max(vals) {
            None => (0.0, 1.0),
            Some((a, b)) if a == b => (a - 0.5, b + 0.5),
            Some((a, b)) => {
                let pad = (b - a) * 0.05;
                (a - pad, b + pad)
            }
        }
    }
}

fn padded(r: Option<(f64, f64)>) -> (f64, f64) {
    match r {
        None => (0.0, 1.0),
        Some((a, b)) if a == b => (a - 0.5, b + 0.5),
        Some((a, b)) => {
            let pad = (b - a) * 0.06;
            (a - pad, b + pad)
        }
    }
}

fn scatter_ranges(c: &ScatterChart) -> ((f64, f64), (f64, f64)) {
    let pts = || {
        c.series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite())
    };
    (
        padded(min_max(pts().map(|p| p.0))),
        padded(min_max(pts().map(|p| p.1))),
    )
}

/// A tick value that is zero up to rounding noise (|v| < 1e-9 of the axis span) becomes 0.
fn snap_zero(v: f64, span: f64) -> f64 {
    if v.abs() < span * 1e-9 {
        0.0
    } else {
        v
    }
}

/// Tick text without floating-point noise: up to 4 significant decimals, no trailing zeros.
pub fn format_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.0e}");
    }
    let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

/// Tick text on a log axis: powers of ten as `1e-3`, others like [`format_tick`].
pub fn format_log_tick(v: f64) -> String {
    let e = v.log10();
    if (e - e.round()).abs() < 1e-9 && !(0.01..=1000.0).contains(&v) {
        format!("1e{}", e.round() as i32)
    } else {
        format_tick(v)
    }
}

/// x range helper for callers: `0..n` as f64 values.
pub fn steps(n: usize) -> Vec<f64> {
    (0..n).map(|i| i as f64).collect()
}
