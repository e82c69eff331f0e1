//! Declarative figures rendered with plotters to PNG and SVG (docs/figures.md).
//!
//! A [`Figure`] is a grid of [`Panel`]s; a panel is a [`LineChart`] (several [`Series`], optional
//! shaded band per series, optional log-y axis) or a [`ScatterChart`] (coloured [`Trajectory`]s
//! with start and end markers, for PCA plots). [`Figure::stacked`] stacks line charts that share
//! the x axis (time-series traces). [`Figure::save`] writes `<stem>.png` and `<stem>.svg`
//! atomically. Text uses DejaVu Sans embedded in the binary (registered with plotters on first
//! use), so figures render on a machine without system fonts.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::io::atomic::{temp_beside, write_atomic};

pub use plotters::style::RGBColor;

mod draw;
mod ranges;
mod style;

pub use style::{ensure_font, named_color, PALETTE, PRIMITIVE_COLORS, PROFILE_COLORS};
use style::{AXIS_DESC_PX, FONT, LEGEND_PX, PANEL_TITLE_PX, TICK_PX, TITLE_PX};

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
