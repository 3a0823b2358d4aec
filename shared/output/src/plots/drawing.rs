//! Drawing a described figure into a PNG: panels stacked over one shared x axis.

use super::axes::{equal_aspect, Axis, LogScale};
use super::frame::{Area, Frame};
use super::legend::{
    draw_side_legend, legend_box, legend_corner, legend_headroom, side_legend_width, LegendEntry,
    SideLegend,
};
use super::magnitude::magnitude_range;
use super::overlap::{overlaps, Trace};
use super::panel::{Layout, MarkShape, Panel, Stroke};
use super::style::{
    FONT, HEIGHT, LEGEND_FONT, MARGIN, MUTED, WIDTH, X_LABEL_AREA, X_LABEL_AREA_WITH_DESC,
    Y_LABEL_AREA,
};
use super::title::{titled, TITLE_SIZE};
use super::PlotError;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// The two stacked panels over a shared time axis used by the run and overlay figures.
pub(super) fn write_time_pair(
    path: &Path,
    title: &str,
    top: &Panel,
    bottom: &Panel,
    side_legend: Option<&SideLegend>,
) -> Result<(), PlotError> {
    write_figure(path, title, &[top, bottom], &Layout::time(), side_legend)
}

/// Panels stacked vertically over one shared x axis, labelled only under the bottom panel.
pub(super) fn write_figure(
    path: &Path,
    title: &str,
    panels: &[&Panel],
    layout: &Layout,
    side_legend: Option<&SideLegend>,
) -> Result<(), PlotError> {
    super::fonts::ensure_font()?;
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    draw_figure(path, title, panels, layout, side_legend).map_err(|e| match e {
        PlotError::Drawing(message) => PlotError::Drawing(format!("{}: {message}", path.display())),
        other => other,
    })
}

fn draw_figure(
    path: &Path,
    title: &str,
    panels: &[&Panel],
    layout: &Layout,
    side_legend: Option<&SideLegend>,
) -> Result<(), PlotError> {
    let root = BitMapBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE)?;
    let body = titled(&root, &[(title, TITLE_SIZE, FontStyle::Bold)])?;
    let resolved: Vec<Panel>;
    let (panels, side_legend): (Vec<&Panel>, Option<SideLegend>) = match side_legend {
        Some(legend) => {
            let (drawn, legend) = drawn_once(&body, panels, layout, legend)?;
            resolved = drawn;
            (resolved.iter().collect(), Some(legend))
        }
        None => (panels.to_vec(), None),
    };
    let plots = match &side_legend {
        Some(legend) => {
            let (plots, strip) = body.split_horizontally(WIDTH - side_legend_width(&body, legend));
            draw_side_legend(&strip, legend)?;
            plots
        }
        None => body,
    };
    let areas = plots.split_evenly((panels.len().max(1), 1));
    let axes = panel_axes(&panels, layout, &areas)?;
    for (i, ((panel, area), (x, y))) in panels.iter().zip(&areas).zip(axes).enumerate() {
        let x_desc = (i + 1 == panels.len()).then_some(layout.x_label.as_str());
        draw_panel(area, panel, x, y, x_desc, layout.integer_x)?;
    }
    root.present()?;
    Ok(())
}

/// The panels and side legend with the runs whose lines are the same drawn once, under one
/// label, and the runs mostly hidden under others noted ([`overlaps`]).
fn drawn_once(
    body: &Area,
    panels: &[&Panel],
    layout: &Layout,
    legend: &SideLegend,
) -> Result<(Vec<Panel>, SideLegend), PlotError> {
    let labels: Vec<String> = legend.entries.iter().map(|e| e.label.clone()).collect();
    let found = overlaps(&labels, &pixel_traces(body, panels, layout, legend)?);
    let drawn = panels
        .iter()
        .map(|p| {
            let mut p = (*p).clone();
            p.series.retain(|s| s.entry.is_none_or(|e| found.shown(e)));
            p
        })
        .collect();
    let entries = legend
        .entries
        .iter()
        .zip(&found.labels)
        .enumerate()
        .filter(|(i, _)| found.shown(*i))
        .map(|(_, (e, label))| LegendEntry {
            label: label.clone(),
            ..e.clone()
        })
        .collect();
    let mut notes = legend.notes.clone();
    notes.extend(found.notes());
    Ok((drawn, SideLegend { entries, notes }))
}

/// The series of side-legend entries in the pixels of their panels, as the panels will be
/// drawn beside `legend`, in drawing order.
fn pixel_traces(
    body: &Area,
    panels: &[&Panel],
    layout: &Layout,
    legend: &SideLegend,
) -> Result<Vec<Trace>, PlotError> {
    let (plots, _) = body.split_horizontally(WIDTH - side_legend_width(body, legend));
    let areas = plots.split_evenly((panels.len().max(1), 1));
    let axes = panel_axes(panels, layout, &areas)?;
    let mut traces: Vec<Trace> = Vec::new();
    for (p, ((panel, area), (x, y))) in panels.iter().zip(&areas).zip(&axes).enumerate() {
        let (w, h) = plot_pixels(area, p + 1 == panels.len());
        let pixel = |q: &(f64, f64)| (x.unit(x.clip(q.0)) * w, y.unit(y.clip(q.1)) * h);
        traces.extend(panel.series.iter().filter_map(|s| {
            s.entry.map(|entry| Trace {
                panel: p,
                entry,
                pixels: s.points.iter().map(pixel).collect(),
                dashed: s.stroke == Stroke::Dashed,
            })
        }));
    }
    Ok(traces)
}

/// Per panel, its x and y axes: x shared, y from the panel's own data, both widened for an
/// equal aspect, y raised where the panel's legend would otherwise cover data.
fn panel_axes(
    panels: &[&Panel],
    layout: &Layout,
    areas: &[Area],
) -> Result<Vec<(Axis, Axis)>, PlotError> {
    let xs = || panels.iter().flat_map(|p| p.xs());
    let mut x = if layout.log_x {
        Axis::log(xs(), f64::MIN_POSITIVE, 1.25)
    } else {
        Axis::linear(xs(), layout.pad_x)
    };
    let mut axes = Vec::with_capacity(panels.len());
    for (i, (panel, area)) in panels.iter().zip(areas).enumerate() {
        let pixels = plot_pixels(area, i + 1 == panels.len());
        let mut y = y_axis(panel);
        if layout.equal_aspect {
            (x, y) = equal_aspect(x, y, pixels);
        } else {
            y = with_legend_room(area, panel, x, y, pixels)?;
        }
        axes.push((x, y));
    }
    Ok(axes)
}

fn y_axis(panel: &Panel) -> Axis {
    match panel.log_floor {
        Some(_) if panel.magnitude => {
            let ys: Vec<Vec<f64>> = panel
                .series
                .iter()
                .map(|s| s.points.iter().map(|p| p.1).collect())
                .collect();
            let (lo, hi) = magnitude_range(ys.iter().map(Vec::as_slice));
            Axis::Log(lo, hi)
        }
        Some(floor) => Axis::log(panel.ys(), floor, 1.5),
        None => Axis::linear(panel.ys(), true),
    }
}

/// `y`, raised if the panel's legend covers data wherever it goes ([`legend_headroom`]).
fn with_legend_room(
    area: &Area,
    panel: &Panel,
    x: Axis,
    y: Axis,
    (w, h): (f64, f64),
) -> Result<Axis, PlotError> {
    let rows = panel.legend_rows();
    if rows.is_empty() {
        return Ok(y);
    }
    let size = legend_box(area, &rows, (w as u32, h as u32))?;
    let frame = Frame {
        x,
        y,
        x_desc: None,
        integer_x: false,
    };
    Ok(legend_headroom(panel, &frame, size).unwrap_or(y))
}

/// The plotting area left inside `area` by the margins and label areas of [`draw_in`].
fn plot_pixels(area: &Area, with_x_desc: bool) -> (f64, f64) {
    let (w, h) = area.dim_in_pixel();
    let x_area = if with_x_desc {
        X_LABEL_AREA_WITH_DESC
    } else {
        X_LABEL_AREA
    };
    (
        w.saturating_sub(2 * MARGIN + Y_LABEL_AREA).max(1) as f64,
        h.saturating_sub(2 * MARGIN + x_area).max(1) as f64,
    )
}

fn draw_panel(
    area: &Area,
    panel: &Panel,
    x: Axis,
    y: Axis,
    x_desc: Option<&str>,
    integer_x: bool,
) -> Result<(), PlotError> {
    let linear = |lo: f64, hi: f64| RangedCoordf64::from(lo..hi);
    let log = |lo: f64, hi: f64| LogScale { lo, hi };
    let frame = Frame {
        x,
        y,
        x_desc,
        integer_x,
    };
    match (x, y) {
        (Axis::Linear(a, b), Axis::Linear(c, d)) => {
            draw_in(area, panel, &frame, linear(a, b), linear(c, d))
        }
        (Axis::Linear(a, b), Axis::Log(c, d)) => {
            draw_in(area, panel, &frame, linear(a, b), log(c, d))
        }
        (Axis::Log(a, b), Axis::Linear(c, d)) => {
            draw_in(area, panel, &frame, log(a, b), linear(c, d))
        }
        (Axis::Log(a, b), Axis::Log(c, d)) => draw_in(area, panel, &frame, log(a, b), log(c, d)),
    }
}

fn draw_in<X, Y>(
    area: &Area,
    panel: &Panel,
    frame: &Frame,
    x_coord: X,
    y_coord: Y,
) -> Result<(), PlotError>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let x_area = if frame.x_desc.is_some() {
        X_LABEL_AREA_WITH_DESC
    } else {
        X_LABEL_AREA
    };
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(x_area)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x_coord, y_coord)?;

    let (x_labels, y_labels) = (12, 7);
    let x_fmt = frame.x.formatter(frame.integer_x, x_labels);
    let y_fmt = frame.y.formatter(false, y_labels);
    let mut mesh = chart.configure_mesh();
    mesh.x_labels(x_labels)
        .y_labels(y_labels)
        .max_light_lines(4)
        .x_label_formatter(&*x_fmt)
        .y_label_formatter(&*y_fmt)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 17))
        .bold_line_style(RGBColor(214, 214, 214))
        .light_line_style(RGBColor(240, 240, 240))
        .axis_style(RGBColor(90, 90, 90))
        .y_desc(panel.y_label.as_str());
    if let Some(desc) = frame.x_desc {
        mesh.x_desc(desc);
    }
    mesh.draw()?;

    let (x0, x1) = frame.x.bounds();
    if let (true, Axis::Linear(lo, hi)) = (panel.zero_line, frame.y) {
        if lo < 0.0 && hi > 0.0 {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x0, 0.0), (x1, 0.0)],
                RGBColor(150, 150, 150),
            )))?;
        }
    }

    // plotters does not clip to the plotting area, and a log axis may cut off very small values.
    let inside = |p: &(f64, f64)| (frame.x.clip(p.0), frame.y.clip(p.1));
    for series in &panel.series {
        let style = series.style();
        let points = series.points.iter().map(inside);
        let anno = match series.stroke {
            // plotters fills a wide polyline as one polygon, which a zigzag (chattering) path
            // turns into spikes and holes; separate segments cannot self-intersect.
            Stroke::Solid => {
                let clipped: Vec<(f64, f64)> = points.collect();
                chart.draw_series(
                    clipped
                        .windows(2)
                        .map(|w| PathElement::new(vec![w[0], w[1]], style)),
                )?
            }
            Stroke::Dashed => chart.draw_series(DashedLineSeries::new(points, 9, 6, style))?,
        };
        if let Some(label) = &series.label {
            let anno = anno.label(label.as_str());
            match series.stroke {
                Stroke::Solid => {
                    anno.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 26, y)], style))
                }
                Stroke::Dashed => anno.legend(move |(x, y)| {
                    DashedPathElement::new(vec![(x, y), (x + 26, y)], 6, 4, style)
                }),
            };
        }
        // A series that never leaves one point would otherwise draw nothing at all.
        let single = series
            .points
            .first()
            .filter(|p| series.points.iter().all(|q| q == *p));
        if let Some(p) = single.filter(|_| !series.markers) {
            chart.draw_series(std::iter::once(Circle::new(
                inside(p),
                4,
                series.color.filled(),
            )))?;
        }
        if series.markers {
            let dot = series.color.filled();
            chart.draw_series(series.points.iter().map(|p| Circle::new(inside(p), 3, dot)))?;
        }
    }

    for mark in &panel.marks {
        let style = mark.color.filled();
        let anno = match mark.shape {
            MarkShape::Circle => {
                chart.draw_series(std::iter::once(Circle::new(mark.at, 7, style)))?
            }
            MarkShape::Square => chart.draw_series(std::iter::once(
                EmptyElement::at(mark.at) + Rectangle::new([(-6, -6), (6, 6)], style),
            ))?,
        };
        let anno = anno.label(mark.label.as_str());
        match mark.shape {
            MarkShape::Circle => anno.legend(move |(x, y)| Circle::new((x + 13, y), 6, style)),
            MarkShape::Square => {
                anno.legend(move |(x, y)| Rectangle::new([(x + 8, y - 5), (x + 18, y + 5)], style))
            }
        };
    }

    if panel.is_empty() {
        let note = TextStyle::from((FONT, 22).into_font())
            .color(&MUTED)
            .pos(Pos::new(HPos::Center, VPos::Center));
        chart.draw_series(std::iter::once(Text::new(
            "no data",
            (frame.x.mid(), frame.y.mid()),
            note,
        )))?;
    }

    let rows = panel.legend_rows();
    if !rows.is_empty() {
        let size = legend_box(area, &rows, chart.plotting_area().dim_in_pixel())?;
        let (corner, _) = legend_corner(panel, frame, size);
        chart
            .configure_series_labels()
            .position(corner)
            .margin(8)
            .legend_area_size(34)
            .label_font((FONT, LEGEND_FONT))
            .background_style(WHITE.mix(0.88))
            .border_style(RGBColor(170, 170, 170))
            .draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::overlap::IDENTICAL_NOTE;
    use super::super::panel::Series;
    use super::super::style::color_of;
    use super::*;

    /// Three GWO runs that landed on one gain set are one line and one legend entry.
    #[test]
    fn identical_runs_share_one_legend_entry() {
        super::super::fonts::ensure_font().unwrap();
        let mut buffer = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
        let root = BitMapBackend::with_buffer(&mut buffer, (WIDTH, HEIGHT)).into_drawing_area();
        let decay = |rate: f64| -> Vec<(f64, f64)> {
            (0..1000)
                .map(|i| (f64::from(i) * 1e-2, (-rate * f64::from(i) * 1e-2).exp()))
                .collect()
        };
        let runs = [
            ("manual 1", 0.1),
            ("GWO ITSE", 1.0),
            ("GWO IAE", 1.0),
            ("GWO ITAE", 1.0),
            ("fuzzy", 0.5),
        ];
        let panel = |scale: f64| {
            let mut panel = Panel::new("e");
            for (i, (_, rate)) in runs.iter().enumerate() {
                panel = panel.with(Series::line(decay(rate * scale), color_of(i)).of_entry(i));
            }
            panel
        };
        let (top, bottom) = (panel(1.0), panel(2.0));
        let legend = SideLegend {
            entries: runs
                .iter()
                .enumerate()
                .map(|(i, (label, _))| LegendEntry {
                    label: label.to_string(),
                    color: color_of(i),
                    stroke: Stroke::Solid,
                })
                .collect(),
            notes: vec!["a note of the figure".into()],
        };
        let (panels, legend) =
            drawn_once(&root, &[&top, &bottom], &Layout::time(), &legend).unwrap();
        let labels: Vec<&str> = legend.entries.iter().map(|e| e.label.as_str()).collect();
        assert_eq!(labels, ["manual 1", "GWO ITSE = IAE = ITAE", "fuzzy"]);
        assert_eq!(legend.entries[1].color, color_of(1));
        assert_eq!(legend.notes, ["a note of the figure", IDENTICAL_NOTE]);
        let drawn: Vec<Vec<Option<usize>>> = panels
            .iter()
            .map(|p| p.series.iter().map(|s| s.entry).collect())
            .collect();
        assert_eq!(drawn, [[Some(0), Some(1), Some(4)]; 2]);
    }
}
