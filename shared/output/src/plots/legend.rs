//! Legends: the in-panel box, placed where it hides the least of the data, and the strip beside
//! the panels that overlays of many runs use instead.

use super::axes::Axis;
use super::frame::{Area, Frame};
use super::panel::{Panel, Stroke};
use super::style::{FONT, LEGEND_FONT, MARGIN, MUTED};
use super::PlotError;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// A legend drawn beside the panels rather than inside them, for overlays with many runs:
/// its entries, then notes on how to read the figure.
#[derive(Clone, Default)]
pub(super) struct SideLegend {
    pub(super) entries: Vec<LegendEntry>,
    pub(super) notes: Vec<String>,
}

/// One row of a [`SideLegend`].
#[derive(Clone)]
pub(super) struct LegendEntry {
    pub(super) label: String,
    pub(super) color: RGBColor,
    pub(super) stroke: Stroke,
}

/// The in-panel legend box as a fraction (width, height) of the plotting area, with
/// plotters' 5 px inset from the corner.
pub(super) fn legend_box(
    area: &Area,
    rows: &[&str],
    (plot_w, plot_h): (u32, u32),
) -> Result<(f64, f64), PlotError> {
    let font = TextStyle::from((FONT, LEGEND_FONT).into_font());
    let mut text_w = 0u32;
    let mut text_h = 0u32;
    for row in rows {
        let (w, h) = area.estimate_text_size(row, &font)?;
        text_w = text_w.max(w);
        text_h += h.max(LEGEND_FONT) + 2;
    }
    Ok((
        f64::from(text_w + 34 + 16 + 5) / f64::from(plot_w.max(1)),
        f64::from(text_h + 16 + 5) / f64::from(plot_h.max(1)),
    ))
}

/// The legend positions, corners first (on a tie they win, being where a reader looks for a
/// legend), each with its box [x0, x1, y0, y1] in unit coordinates.
fn positions((bw, bh): (f64, f64)) -> [(SeriesLabelPosition, [f64; 4]); 8] {
    let (mx, my) = (0.5 - bw / 2.0, 0.5 - bh / 2.0);
    [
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
    ]
}

/// The panel's series and marks in unit coordinates of `frame`.
fn unit_paths<'p>(
    panel: &'p Panel,
    frame: &'p Frame,
) -> impl Iterator<Item = Vec<(f64, f64)>> + 'p {
    let unit = |p: &(f64, f64)| (frame.x.unit(p.0), frame.y.unit(p.1));
    panel
        .series
        .iter()
        .map(move |s| s.points.iter().map(unit).collect())
}

/// Line segments and markers a legend box would cover; a hidden start or end marker costs
/// more than a few hidden segments.
fn covered(panel: &Panel, frame: &Frame, b: &[f64; 4]) -> usize {
    let lines: usize = unit_paths(panel, frame)
        .map(|pts| match pts.len() {
            1 => usize::from(in_box(pts[0], b)),
            _ => pts
                .windows(2)
                .filter(|w| segment_hits_box(w[0], w[1], b))
                .count(),
        })
        .sum();
    let marks = panel
        .marks
        .iter()
        .filter(|m| in_box((frame.x.unit(m.at.0), frame.y.unit(m.at.1)), b))
        .count()
        * 50;
    lines + marks
}

/// The legend position whose box, `size` as from [`legend_box`], would cover the fewest line
/// segments and markers, and how many it covers.
pub(super) fn legend_corner(
    panel: &Panel,
    frame: &Frame,
    size: (f64, f64),
) -> (SeriesLabelPosition, usize) {
    let mut best = (SeriesLabelPosition::UpperRight, usize::MAX);
    for (corner, b) in positions(size) {
        let n = covered(panel, frame, &b);
        if n < best.1 {
            best = (corner, n);
        }
    }
    best
}

/// Room left between the data and a legend raised above it, as a fraction of the height.
const LEGEND_GAP: f64 = 0.02;

/// The y axis with its top raised just enough that a legend box of `size` fits above the data
/// at one of the top positions, for a panel where the legend covers data wherever it goes;
/// `None` when no raise is needed, or the legend is too tall for one to help.
pub(super) fn legend_headroom(panel: &Panel, frame: &Frame, size: (f64, f64)) -> Option<Axis> {
    let (bw, bh) = size;
    let below = 1.0 - bh - LEGEND_GAP;
    if legend_corner(panel, frame, size).1 == 0 || below < 0.5 {
        return None;
    }
    let mx = 0.5 - bw / 2.0;
    let paths: Vec<Vec<(f64, f64)>> = unit_paths(panel, frame).collect();
    // Per top position, the highest data under its box: a segment reaching into the box's
    // columns counts with its higher end.
    let top_under = |x0: f64, x1: f64| {
        let points = paths.iter().flat_map(|p| {
            let single = (p.len() == 1).then(|| p[0].1);
            p.windows(2)
                .filter(move |w| w[0].0.min(w[1].0) <= x1 && w[0].0.max(w[1].0) >= x0)
                .map(|w| w[0].1.max(w[1].1))
                .chain(single.filter(|_| p[0].0 >= x0 && p[0].0 <= x1))
        });
        let marks = panel
            .marks
            .iter()
            .map(|m| (frame.x.unit(m.at.0), frame.y.unit(m.at.1)));
        points
            .chain(marks.filter(|m| m.0 >= x0 && m.0 <= x1).map(|m| m.1))
            .fold(0.0f64, f64::max)
    };
    let top = [(1.0 - bw, 1.0), (0.0, bw), (mx, mx + bw)]
        .into_iter()
        .map(|(x0, x1)| top_under(x0, x1))
        .fold(f64::INFINITY, f64::min);
    (top > below).then(|| frame.y.raised(top.min(1.0) / below))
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

pub(super) fn side_legend_width(area: &Area, legend: &SideLegend) -> u32 {
    let font = TextStyle::from((FONT, LEGEND_FONT).into_font());
    let widest = legend
        .entries
        .iter()
        .filter_map(|e| area.estimate_text_size(&e.label, &font).ok())
        .map(|d| d.0)
        .max();
    (widest.unwrap_or(0) + 70).clamp(150, 340)
}

const ROW_HEIGHT: i32 = 24;
const CONTINUED_ROW_HEIGHT: i32 = 18;
const NOTE_FONT: u32 = 13;
const NOTE_ROW_HEIGHT: i32 = 17;

/// Draws the overlay legend in its own strip, the notes under its entries; labels and notes
/// too long for it are wrapped (a word too long for a line is cut with an ellipsis).
pub(super) fn draw_side_legend(strip: &Area, legend: &SideLegend) -> Result<(), PlotError> {
    let (w, h) = strip.dim_in_pixel();
    let font = TextStyle::from((FONT, LEGEND_FONT).into_font())
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let text_room = w.saturating_sub(64);
    let entries = &legend.entries;
    let mut y = (MARGIN + 16) as i32;
    for (i, entry) in entries.iter().enumerate() {
        if y + ROW_HEIGHT > h as i32 {
            let rest = format!("… {} more", entries.len() - i);
            strip.draw(&Text::new(rest, (12, y), font.clone()))?;
            return Ok(());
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
        // A long label (a run said to be under others) goes on over more lines.
        for (k, line) in wrapped(strip, &entry.label, &font, text_room)?
            .iter()
            .enumerate()
        {
            if k > 0 {
                y += CONTINUED_ROW_HEIGHT;
            }
            let line = shortened(strip, line, &font, text_room)?;
            strip.draw(&Text::new(line, (48, y), font.clone()))?;
        }
        y += ROW_HEIGHT;
    }
    let note_font = TextStyle::from((FONT, NOTE_FONT).into_font())
        .color(&MUTED)
        .pos(Pos::new(HPos::Left, VPos::Center));
    y += NOTE_ROW_HEIGHT / 2;
    for note in &legend.notes {
        for line in wrapped(strip, note, &note_font, w.saturating_sub(20))? {
            if y + NOTE_ROW_HEIGHT > h as i32 {
                return Ok(());
            }
            strip.draw(&Text::new(line, (10, y), note_font.clone()))?;
            y += NOTE_ROW_HEIGHT;
        }
        y += NOTE_ROW_HEIGHT / 2;
    }
    Ok(())
}

/// `label` cut with an ellipsis to fit `room` px.
fn shortened(strip: &Area, label: &str, font: &TextStyle, room: u32) -> Result<String, PlotError> {
    if strip.estimate_text_size(label, font)?.0 <= room {
        return Ok(label.to_string());
    }
    let mut kept: Vec<char> = label.chars().collect();
    loop {
        kept.pop();
        let text = kept.iter().collect::<String>() + "…";
        if kept.is_empty() || strip.estimate_text_size(&text, font)?.0 <= room {
            return Ok(text);
        }
    }
}

/// `text` broken between words into lines of at most `room` px (a word wider than that gets a
/// line of its own).
fn wrapped(
    strip: &Area,
    text: &str,
    font: &TextStyle,
    room: u32,
) -> Result<Vec<String>, PlotError> {
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let longer = if line.is_empty() {
            word.to_string()
        } else {
            format!("{line} {word}")
        };
        if !line.is_empty() && strip.estimate_text_size(&longer, font)?.0 > room {
            lines.push(std::mem::replace(&mut line, word.to_string()));
        } else {
            line = longer;
        }
    }
    if !line.is_empty() {
        lines.push(line);
    }
    Ok(lines)
}
