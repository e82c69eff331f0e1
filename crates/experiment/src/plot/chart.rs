//! The panels of a figure: line charts of [`Series`], scatter charts of [`Trajectory`]s.

use super::{Legend, LineStyle};
use plotters::style::RGBColor;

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
    /// A shaded band around the line, one value (or pair) per `y` value.
    pub band: Option<Band>,
    /// Colour; `None` takes the next [`PALETTE`](super::PALETTE) entry.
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

    /// Adds a shaded band `y +- half_width` (e.g. a 95 % CI's half-width).
    pub fn with_band(mut self, half_width: Vec<f64>) -> Self {
        self.band = Some(Band::HalfWidth(half_width));
        self
    }

    /// Adds a shaded band from `lo` to `hi` (e.g. percentiles of a non-negative measure).
    pub fn with_range(mut self, lo: Vec<f64>, hi: Vec<f64>) -> Self {
        self.band = Some(Band::Range { lo, hi });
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

/// The shaded band of a [`Series`].
#[derive(Debug, Clone, PartialEq)]
pub enum Band {
    /// `y +- half_width` (the sign of a half-width is ignored).
    HalfWidth(Vec<f64>),
    /// From `lo` to `hi`, independent of `y`.
    Range {
        /// Lower edge.
        lo: Vec<f64>,
        /// Upper edge.
        hi: Vec<f64>,
    },
}

impl Band {
    /// The number of values (the shorter edge's for a range).
    pub fn len(&self) -> usize {
        match self {
            Band::HalfWidth(h) => h.len(),
            Band::Range { lo, hi } => lo.len().min(hi.len()),
        }
    }

    /// Whether the band has no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The band's lower and upper edge at index `i` around the value `y`.
    pub fn edges(&self, i: usize, y: f64) -> (f64, f64) {
        match self {
            Band::HalfWidth(h) => (y - h[i].abs(), y + h[i].abs()),
            Band::Range { lo, hi } => (lo[i].min(hi[i]), lo[i].max(hi[i])),
        }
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
    /// Colour; `None` takes the next [`PALETTE`](super::PALETTE) entry.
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
