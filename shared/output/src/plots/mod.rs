//! PNG plots of a run, of several runs on one scenario, of latency histograms and of the
//! optimiser's convergence.
//!
//! Every figure is 1200×700 px on white. Time series are thinned by min/max bucketing rather
//! than by stride: a sliding-mode law switches sign every sample, and once 10,000 samples share
//! about a thousand pixels only the per-bucket envelope keeps that chattering visible.
//!
//! Nothing here panics on data: non-finite values are dropped, magnitudes are clamped to ±1e300
//! so axis spans stay finite, a constant series gets a small nonzero span, and an empty plot is
//! still written (with a "no data" note) so callers always get the same set of files.
//!
//! A title is set as large as fits the canvas and shortened in the middle beyond that. In the
//! overlays, runs whose lines are the same at the figure's resolution are drawn once under a
//! combined label, and a run mostly hidden under later lines says so in its label.
//!
//! The text's font is a file read the first time a figure is drawn ([`FONT_ENV`] overrides the
//! search), so a run that draws nothing reads no font and maps no font library. Magnitudes that
//! sources are compared by go on a log axis by one rule, [`magnitude_range`].

mod axes;
mod decimation;
mod drawing;
mod figures;
mod fonts;
mod frame;
mod legend;
mod magnitude;
mod overlap;
mod panel;
mod style;
mod sweep;
mod title;

pub use figures::{
    write_convergence_plot, write_latency_histogram, write_overlay_plots, write_replay_plot,
    write_run_plots, LatencySeries,
};
pub use fonts::FONT_ENV;
pub use magnitude::{magnitude, magnitude_label, magnitude_range, MAGNITUDE_FLOOR};
pub use sweep::{write_sweep_plots, BoxSummary, SweepMeasure};

use plotters::drawing::DrawingAreaErrorKind;

/// Why a plot could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// plotters' error, kept as text: its type is generic over the backend.
    #[error("cannot draw plot: {0}")]
    Drawing(String),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// No usable font for the text (the figures are not written without their labels).
    #[error("cannot draw plot: {0}")]
    Font(String),
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        PlotError::Drawing(e.to_string())
    }
}
