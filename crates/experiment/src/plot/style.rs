//! The look shared by every figure: the embedded font and its sizes, the colours of the
//! profiles and primitives, the default palette.

use plotters::style::RGBColor;

use super::PlotError;
use crate::paper::Profile;

/// Font family name the embedded DejaVu Sans is registered under.
pub(super) const FONT: &str = hri_record::draw::FONT;
/// Figure title size, px.
pub(super) const TITLE_PX: f64 = 30.0;
/// Panel title size, px.
pub(super) const PANEL_TITLE_PX: f64 = 22.0;
/// Axis description size, px.
pub(super) const AXIS_DESC_PX: f64 = 19.0;
/// Tick label size, px.
pub(super) const TICK_PX: f64 = 16.0;
/// Legend text size, px.
pub(super) const LEGEND_PX: f64 = 16.0;

/// The colour of a cognitive profile, the same in every figure ([`Profile::rgb`]).
pub fn profile_color(p: Profile) -> RGBColor {
    let (r, g, b) = p.rgb();
    RGBColor(r, g, b)
}

/// Colours of the primitives A, B, C, the same in every figure.
pub const PRIMITIVE_COLORS: [(&str, RGBColor); 3] = [
    ("A", RGBColor(255, 127, 14)),
    ("B", RGBColor(148, 103, 189)),
    ("C", RGBColor(23, 190, 207)),
];

/// The colour of a profile's long name ([`Profile::long_name`], [`profile_color`]) or a
/// primitive's ([`PRIMITIVE_COLORS`]).
pub fn named_color(name: &str) -> Option<RGBColor> {
    Profile::ALL
        .into_iter()
        .find(|p| p.long_name() == name)
        .map(profile_color)
        .or_else(|| {
            PRIMITIVE_COLORS
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, c)| *c)
        })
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

/// Registers the embedded DejaVu Sans as plotters' `sans-serif` once per process: the font setup
/// the robot drawings share ([`hri_record::draw::ensure_font`]).
pub fn ensure_font() -> Result<(), PlotError> {
    hri_record::draw::ensure_font().map_err(|_| PlotError::Font)
}
