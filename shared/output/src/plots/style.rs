//! The look every figure shares: its size, fonts, margins, line width and colours.

use plotters::style::RGBColor;

pub(super) const WIDTH: u32 = 1200;
pub(super) const HEIGHT: u32 = 700;
pub(super) const FONT: &str = "sans-serif";
pub(super) const MARGIN: u32 = 12;
pub(super) const Y_LABEL_AREA: u32 = 80;
pub(super) const X_LABEL_AREA: u32 = 30;
pub(super) const X_LABEL_AREA_WITH_DESC: u32 = 56;
pub(super) const LEGEND_FONT: u32 = 15;
pub(super) const LINE_WIDTH: u32 = 2;

/// Tableau 10: distinguishable, and still readable when printed in grey.
pub(super) const PALETTE: [RGBColor; 10] = [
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
pub(super) const REFERENCE: RGBColor = RGBColor(0, 0, 0);
pub(super) const CHANNEL: [RGBColor; 2] = [PALETTE[0], PALETTE[1]];
pub(super) const MUTED: RGBColor = RGBColor(110, 110, 110);

pub(super) fn color_of(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}
