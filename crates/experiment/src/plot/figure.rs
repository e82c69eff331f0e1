//! A [`Figure`]: a grid or stack of panels, saved as PNG and SVG.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::style::ensure_font;
use crate::io::atomic::{temp_beside, write_atomic};

use super::chart::{LineChart, Panel};
use super::PlotError;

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
