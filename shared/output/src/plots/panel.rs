//! What a figure holds, before anything is drawn: panels of series and marks over a layout.

use super::style::{LINE_WIDTH, REFERENCE};
use plotters::style::{Color, RGBColor, ShapeStyle};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Stroke {
    Solid,
    Dashed,
}

#[derive(Clone)]
pub(super) struct Series {
    pub(super) label: Option<String>,
    /// The side-legend entry (a run of an overlay) the series belongs to.
    pub(super) entry: Option<usize>,
    pub(super) color: RGBColor,
    pub(super) stroke: Stroke,
    pub(super) markers: bool,
    pub(super) points: Vec<(f64, f64)>,
}

impl Series {
    pub(super) fn line(points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Self {
            label: None,
            entry: None,
            color,
            stroke: Stroke::Solid,
            markers: false,
            points,
        }
    }

    pub(super) fn reference(points: Vec<(f64, f64)>) -> Self {
        Self::line(points, REFERENCE).stroke(Stroke::Dashed)
    }

    pub(super) fn labelled(mut self, label: impl Into<String>) -> Self {
        self.label = Some(label.into());
        self
    }

    /// Belongs to side-legend entry `entry`, so that lines of one entry are told from others'.
    pub(super) fn of_entry(mut self, entry: usize) -> Self {
        self.entry = Some(entry);
        self
    }

    pub(super) fn stroke(mut self, stroke: Stroke) -> Self {
        self.stroke = stroke;
        self
    }

    /// Mean step between points: large for a series that switches sign every sample.
    pub(super) fn roughness(&self) -> f64 {
        let total: f64 = self
            .points
            .windows(2)
            .map(|w| (w[1].1 - w[0].1).abs())
            .sum();
        total / self.points.len().max(1) as f64
    }

    pub(super) fn with_markers(mut self) -> Self {
        self.markers = true;
        self
    }

    pub(super) fn style(&self) -> ShapeStyle {
        ShapeStyle {
            color: self.color.to_rgba(),
            filled: false,
            stroke_width: LINE_WIDTH,
        }
    }
}

#[derive(Clone, Copy)]
pub(super) enum MarkShape {
    Circle,
    Square,
}

#[derive(Clone)]
pub(super) struct Mark {
    pub(super) label: String,
    pub(super) at: (f64, f64),
    pub(super) color: RGBColor,
    pub(super) shape: MarkShape,
}

#[derive(Clone)]
pub(super) struct Panel {
    pub(super) y_label: String,
    pub(super) series: Vec<Series>,
    pub(super) marks: Vec<Mark>,
    pub(super) zero_line: bool,
    /// Lower clamp of a logarithmic y axis; `None` for a linear one.
    pub(super) log_floor: Option<f64>,
    /// The y axis follows [`magnitude_range`](super::magnitude::magnitude_range).
    pub(super) magnitude: bool,
}

impl Panel {
    pub(super) fn new(y_label: &str) -> Self {
        Self {
            y_label: y_label.to_string(),
            series: Vec::new(),
            marks: Vec::new(),
            zero_line: false,
            log_floor: None,
            magnitude: false,
        }
    }

    pub(super) fn with(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    pub(super) fn mark(mut self, mark: Mark) -> Self {
        self.marks.push(mark);
        self
    }

    pub(super) fn zero_line(mut self) -> Self {
        self.zero_line = true;
        self
    }

    pub(super) fn log_y(mut self, floor: f64) -> Self {
        self.log_floor = Some(floor);
        self
    }

    /// A log y axis of magnitudes; the series must already hold
    /// [`magnitude`](super::magnitude::magnitude)s.
    pub(super) fn magnitude_y(mut self) -> Self {
        self.log_floor = Some(super::magnitude::MAGNITUDE_FLOOR);
        self.magnitude = true;
        self
    }

    pub(super) fn xs(&self) -> impl Iterator<Item = f64> + '_ {
        self.series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .chain(self.marks.iter().map(|m| m.at.0))
    }

    pub(super) fn ys(&self) -> impl Iterator<Item = f64> + '_ {
        self.series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .chain(self.marks.iter().map(|m| m.at.1))
    }

    pub(super) fn is_empty(&self) -> bool {
        self.series.iter().all(|s| s.points.is_empty()) && self.marks.is_empty()
    }

    pub(super) fn legend_rows(&self) -> Vec<&str> {
        let series = self.series.iter().filter_map(|s| s.label.as_deref());
        series
            .chain(self.marks.iter().map(|m| m.label.as_str()))
            .collect()
    }
}

/// How the shared x axis of a figure is built.
pub(super) struct Layout {
    pub(super) x_label: String,
    pub(super) log_x: bool,
    /// Time axes are tight; others get breathing room.
    pub(super) pad_x: bool,
    /// Labels only on whole numbers (iterations).
    pub(super) integer_x: bool,
    /// One metre is as long across as up (x–y path).
    pub(super) equal_aspect: bool,
}

impl Layout {
    pub(super) fn time() -> Self {
        Self {
            x_label: "time (s)".into(),
            log_x: false,
            pad_x: false,
            integer_x: false,
            equal_aspect: false,
        }
    }
}
