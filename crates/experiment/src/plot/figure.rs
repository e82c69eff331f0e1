//! A [`Figure`]: a grid or stack of panels, saved as PNG and SVG.

use std::path::{Path, PathBuf};

use hri_common::ConfigError;
use plotters::prelude::*;

use super::style::ensure_font;
use crate::io::atomic::write_atomic;
use hri_common::{strip_path, AtomicFile};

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

    /// Checks sizes and series lengths; the error ([`PlotError::Config`]) names the figure and
    /// the key (`panels[0].series[1].y`), with the panel's title and the series' label.
    pub fn validate(&self) -> Result<(), PlotError> {
        self.check().map_err(|source| PlotError::Config {
            figure: self.title.clone(),
            source,
        })
    }

    /// The checks of [`Figure::validate`], as the workspace's [`ConfigError`].
    pub fn check(&self) -> Result<(), ConfigError> {
        for (key, n) in [("rows", self.rows), ("cols", self.cols)] {
            if n == 0 {
                return Err(ConfigError::new(key, n, "must be >= 1"));
            }
        }
        if self.panels.len() > self.rows * self.cols {
            return Err(ConfigError::new(
                "panels",
                format!(
                    "{} panels, the grid is {} x {}",
                    self.panels.len(),
                    self.rows,
                    self.cols
                ),
                "must fit the grid (rows x cols)",
            ));
        }
        if !(200..=20_000).contains(&self.width) {
            return Err(ConfigError::new(
                "width",
                self.width,
                "must be in 200..=20000 px",
            ));
        }
        if !(150..=20_000).contains(&self.height) {
            return Err(ConfigError::new(
                "height",
                self.height,
                "must be in 150..=20000 px",
            ));
        }
        for (p, panel) in self.panels.iter().enumerate() {
            let ranges = match panel {
                Panel::Line(c) => {
                    for (i, s) in c.series.iter().enumerate() {
                        let at = || format!("(panel '{}', series '{}')", c.title, s.label);
                        if s.x.len() != s.y.len() {
                            return Err(ConfigError::new(
                                format!("panels[{p}].series[{i}].y"),
                                format!("{} values, x has {} {}", s.y.len(), s.x.len(), at()),
                                "must have one value per x value",
                            ));
                        }
                        if let Some(b) = &s.band {
                            if b.len() != s.y.len() {
                                return Err(ConfigError::new(
                                    format!("panels[{p}].series[{i}].band"),
                                    format!("{} values, y has {} {}", b.len(), s.y.len(), at()),
                                    "must have one value per y value",
                                ));
                            }
                        }
                    }
                    [c.x_range, c.y_range]
                }
                Panel::Scatter(c) => [c.x_range, c.y_range],
                Panel::Empty => [None, None],
            };
            for (axis, r) in ["x_range", "y_range"].into_iter().zip(ranges) {
                if let Some((lo, hi)) = r {
                    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                        return Err(ConfigError::new(
                            format!("panels[{p}].{axis}"),
                            format!("({lo}, {hi})"),
                            "must be finite with min < max",
                        ));
                    }
                }
            }
            if let Panel::Line(c) = panel {
                for (axis, log, r) in [
                    ("y_range", c.log_y, c.y_range),
                    ("x_range", c.log_x, c.x_range),
                ] {
                    if let (true, Some((lo, hi))) = (log, r) {
                        if lo <= 0.0 {
                            return Err(ConfigError::new(
                                format!("panels[{p}].{axis}"),
                                format!("({lo}, {hi}) (panel '{}')", c.title),
                                "must have min > 0 on a log axis",
                            ));
                        }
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
        // a killed earlier save may have left its temporary files (e.g. an empty PNG)
        for target in [&png, &svg] {
            crate::io::run::remove_temporaries_of(target).map_err(|e| PlotError::Io {
                path: target.clone(),
                source: std::io::Error::other(e.to_string()),
            })?;
        }
        let tmp = AtomicFile::with_suffix(&png, ".png")
            .map_err(strip_path)
            .map_err(io(&png))?;
        self.render_png_to(tmp.temp_path())?;
        tmp.commit().map_err(strip_path).map_err(io(&png))?;
        let text = self.render_svg()?;
        write_atomic(&svg, text.as_bytes()).map_err(io(&svg))?;
        Ok(SavedFigure { png, svg })
    }
}
