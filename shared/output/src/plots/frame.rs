//! Where a panel is drawn: its drawing area and the axes of its frame, which the drawing and
//! the legend (placed against the frame's data) both read.

use super::axes::Axis;
use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea};

pub(super) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

pub(super) struct Frame<'s> {
    pub(super) x: Axis,
    pub(super) y: Axis,
    pub(super) x_desc: Option<&'s str>,
    pub(super) integer_x: bool,
}
