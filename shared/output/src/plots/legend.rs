//! Legends: the in-panel box, placed where it hides the least of the data, and the strip beside
//! the panels that overlays of many runs use instead.

use super::frame::{Area, Frame};
use super::panel::{Panel, Stroke};
use super::style::{FONT, LEGEND_FONT, MARGIN};
use super::PlotError;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// A legend drawn beside the panels rather than inside them, for overlays with many runs.
#[derive(Clone)]
pub(super) struct LegendEntry {
    pub(super) label: String,
    pub(super) color: RGBColor,
    pub(super) stroke: Stroke,
}

/// The legend position (corners preferred) whose box would cover the fewest line segments and
/// markers.
pub(super) fn legend_corner(
    area: &Area,
    panel: &Panel,
    frame: &Frame,
    rows: &[&str],
    (plot_w, plot_h): (u32, u32),
) -> Result<SeriesLabelPosition, PlotError> {
    let font = TextStyle::from((FONT, LEGEND_FONT).into_font());
    let mut text_w = 0u32;
    let mut text_h = 0u32;
    for row in rows {
        let (w, h) = area.estimate_text_size(row, &font)?;
        text_w = text_w.max(w);
        text_h += h.max(LEGEND_FONT) + 2;
    }
    // Box plus plotters' 5 px inset from the corner, as a fraction of the plotting area.
    let bw = f64::from(text_w + 34 + 16 + 5) / f64::from(plot_w.max(1));
    let bh = f64::from(text_h + 16 + 5) / f64::from(plot_h.max(1));
    let (mx, my) = (0.5 - bw / 2.0, 0.5 - bh / 2.0);
    // Corners first: on a tie they win, being where a reader looks for a legend.
    let corners = [
        (
            SeriesLabelPosition::UpperRight,
            [1.0 - bw, 1.0, 1.0 - bh, 1.0],
        ),
        (SeriesLabelPosition::UpperLeft, [0.0, bw, 1.0 - bh, 1.0]),
        (SeriesLabelPosition::LowerRight, [1.0 - bw, 1.0, 0.0, bh]),
        (SeriesLabelPosition::LowerLeft, [0.0, bw, 0.0, bh]),
        (
            SeriesLabelPosition::MiddleRight,
            [1.0 - bw, 1.0, my, my + bh],
        ),
        (SeriesLabelPosition::MiddleLeft, [0.0, bw, my, my + bh]),
        (
            SeriesLabelPosition::UpperMiddle,
            [mx, mx + bw, 1.0 - bh, 1.0],
        ),
        (SeriesLabelPosition::LowerMiddle, [mx, mx + bw, 0.0, bh]),
    ];
    let unit = |p: &(f64, f64)| (frame.x.unit(p.0), frame.y.unit(p.1));
    let covered = |b: &[f64; 4]| {
        let lines: usize = panel
            .series
            .iter()
            .map(|s| {
                let pts: Vec<(f64, f64)> = s.points.iter().map(unit).collect();
                match pts.len() {
                    1 => usize::from(in_box(pts[0], b)),
                    _ => pts
                        .windows(2)
                        .filter(|w| segment_hits_box(w[0], w[1], b))
                        .count(),
                }
            })
            .sum();
        // A hidden start or end marker costs more than a few hidden segments.
        let marks = panel
            .marks
            .iter()
            .filter(|m| in_box(unit(&m.at), b))
            .count()
            * 50;
        lines + marks
    };
    let mut best = (SeriesLabelPosition::UpperRight, usize::MAX);
    for (corner, b) in corners {
        let n = covered(&b);
        if n < best.1 {
            best = (corner, n);
        }
    }
    Ok(best.0)
}

fn in_box(p: (f64, f64), b: &[f64; 4]) -> bool {
    p.0 >= b[0] && p.0 <= b[1] && p.1 >= b[2] && p.1 <= b[3]
}

/// Liang–Barsky clipping: does the segment pq cross the box [x0, x1] × [y0, y1]?
fn segment_hits_box(p: (f64, f64), q: (f64, f64), b: &[f64; 4]) -> bool {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (pk, qk) in [
        (-dx, p.0 - b[0]),
        (dx, b[1] - p.0),
        (-dy, p.1 - b[2]),
        (dy, b[3] - p.1),
    ] {
        if pk == 0.0 {
            if qk < 0.0 {
                return false;
            }
        } else {
            let r = qk / pk;
            if pk < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

pub(super) fn side_legend_width(area: &Area, entries: &[LegendEntry]) -> u32 {
    let font = TextStyle::from((FONT, LEGEND_FONT).into_font());
    let widest = entries
        .iter()
        .filter_map(|e| area.estimate_text_size(&e.label, &font).ok())
        .map(|d| d.0)
        .max();
    (widest.unwrap_or(0) + 70).clamp(150, 340)
}

/// Draws the overlay legend in its own strip; labels too long for it are cut with an ellipsis.
pub(super) fn draw_side_legend(strip: &Area, entries: &[LegendEntry]) -> Result<(), PlotError> {
    let (w, h) = strip.dim_in_pixel();
    let font = TextStyle::from((FONT, LEGEND_FONT).into_font())
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let text_room = w.saturating_sub(64);
    let row_h = 24i32;
    let mut y = (MARGIN + 16) as i32;
    for (i, entry) in entries.iter().enumerate() {
        if y + row_h > h as i32 {
            let rest = format!("… {} more", entries.len() - i);
            strip.draw(&Text::new(rest, (12, y), font.clone()))?;
            break;
        }
        let style = ShapeStyle {
            color: entry.color.to_rgba(),
            filled: false,
            stroke_width: 3,
        };
        match entry.stroke {
            Stroke::Solid => strip.draw(&PathElement::new(vec![(10, y), (40, y)], style))?,
            Stroke::Dashed => {
                strip.draw(&DashedPathElement::new(vec![(10, y), (40, y)], 7, 4, style))?
            }
        }
        let mut label = entry.label.clone();
        if strip.estimate_text_size(&label, &font)?.0 > text_room {
            let mut kept: Vec<char> = label.chars().collect();
            loop {
                kept.pop();
                label = kept.iter().collect::<String>() + "…";
                if kept.is_empty() || strip.estimate_text_size(&label, &font)?.0 <= text_room {
                    break;
                }
            }
        }
        strip.draw(&Text::new(label, (48, y), font.clone()))?;
        y += row_h;
    }
    Ok(())
}
