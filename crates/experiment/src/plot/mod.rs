//! Declarative figures rendered with plotters to PNG and SVG (docs/figures.md).
//!
//! A [`Figure`] is a grid of [`Panel`]s; a panel is a [`LineChart`] (several [`Series`], optional
//! shaded band per series, optional log-y axis) or a [`ScatterChart`] (coloured [`Trajectory`]s
//! with start and end markers, for PCA plots). [`Figure::stacked`] stacks line charts that share
//! the x axis (time-series traces). [`Figure::save`] writes `<stem>.png` and `<stem>.svg`
//! atomically. Text uses DejaVu Sans embedded in the binary (registered with plotters on first
//! use), so figures render on a machine without system fonts.

mod chart;
mod draw;
mod figure;
mod ranges;
mod style;
mod ticks;

use std::path::PathBuf;

pub use chart::{Band, LineChart, Panel, ScatterChart, Series, Trajectory};
pub use figure::{Figure, SavedFigure};
pub use plotters::style::RGBColor;
pub use style::{ensure_font, named_color, profile_color, PALETTE, PRIMITIVE_COLORS};
use style::{AXIS_DESC_PX, FONT, LEGEND_PX, PANEL_TITLE_PX, TICK_PX, TITLE_PX};
pub use ticks::{format_log_tick, format_tick, steps};

/// What can go wrong when making a figure.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The figure description is inconsistent: the key (`panels[0].series[1].y`), its value
    /// (with the panel's title and the series' label) and the rule.
    #[error("figure '{figure}': {source}")]
    Config {
        /// The figure's title.
        figure: String,
        /// The key, its value and the rule it breaks.
        source: hri_common::ConfigError,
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
