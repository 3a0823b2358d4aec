//! Box plots of a Monte Carlo sweep: per measure, one box per gain source over the draws.
//!
//! The y axis is logarithmic wherever the values span a decade or more, by the rule of the
//! comparison overlays: the sources' medians lie close together and their tails decades apart,
//! and a linear axis set by the worst tail would draw every box as the same line. Within one
//! decade a log axis has no labelled tick, so the axis is linear there.

use super::style::{
    color_of, FONT, HEIGHT, MARGIN, MUTED, WIDTH, X_LABEL_AREA_WITH_DESC, Y_LABEL_AREA,
};
use super::title::{titled, SUBTITLE_SIZE, TITLE_SIZE};
use super::PlotError;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

/// One figure: a measure's values per source.
#[derive(Debug, Clone)]
pub struct SweepMeasure {
    /// The PNG is `sweep_<file_stem>.png`.
    pub file_stem: String,
    pub title: String,
    /// The line under the title: what the draws vary.
    pub subtitle: String,
    pub y_label: String,
    /// (label, the values of its completed runs).
    pub sources: Vec<(String, Vec<f64>)>,
}

/// The five numbers a box shows: whiskers at p5 and p95, the box from p25 to p75, the median;
/// plus the worst value, drawn as a cross.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxSummary {
    pub p5: f64,
    pub p25: f64,
    pub p50: f64,
    pub p75: f64,
    pub p95: f64,
    pub max: f64,
}

impl BoxSummary {
    /// Nearest-rank percentiles of the positive finite values; `None` without any.
    pub fn of(values: &[f64]) -> Option<Self> {
        let mut v: Vec<f64> = values
            .iter()
            .copied()
            .filter(|x| x.is_finite() && *x > 0.0)
            .collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let q = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Some(Self {
            p5: q(0.05),
            p25: q(0.25),
            p50: q(0.5),
            p75: q(0.75),
            p95: q(0.95),
            max: q(1.0),
        })
    }
}

/// Writes `sweep_<measure>.png` for every measure into `dir`.
pub fn write_sweep_plots(dir: &Path, measures: &[SweepMeasure]) -> Result<(), PlotError> {
    super::fonts::ensure_font()?;
    for m in measures {
        write_box_plot(&dir.join(format!("sweep_{}.png", m.file_stem)), m)?;
    }
    Ok(())
}

fn write_box_plot(path: &Path, m: &SweepMeasure) -> Result<(), PlotError> {
    let boxes: Vec<(String, Option<BoxSummary>)> = m
        .sources
        .iter()
        .map(|(label, v)| (label.clone(), BoxSummary::of(v)))
        .collect();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for b in boxes.iter().filter_map(|(_, b)| b.as_ref()) {
        lo = lo.min(b.p5);
        hi = hi.max(b.max);
    }
    if lo > hi {
        (lo, hi) = (1.0, 10.0);
    }
    let root = BitMapBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE)?;
    let body = titled(
        &root,
        &[
            (&m.title, TITLE_SIZE, FontStyle::Bold),
            (&m.subtitle, SUBTITLE_SIZE, FontStyle::Normal),
        ],
    )?;
    let n = boxes.len().max(1);
    let mut builder = ChartBuilder::on(&body);
    builder
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA_WITH_DESC)
        .y_label_area_size(Y_LABEL_AREA);
    let x = -0.5f64..(n as f64 - 0.5);
    // Log only where the values span a decade: within one, a log axis has no labelled tick.
    if hi >= 10.0 * lo {
        let chart = builder.build_cartesian_2d(x, (lo / 1.5..hi * 1.5).log_scale())?;
        draw_boxes(chart, &boxes, m, "log scale")?;
    } else {
        let pad = 0.08 * (hi - lo).max(1e-9 * hi.abs()).max(f64::MIN_POSITIVE);
        let chart = builder.build_cartesian_2d(x, (lo - pad)..(hi + pad))?;
        draw_boxes(
            chart,
            &boxes,
            m,
            "linear: the values span less than a decade",
        )?;
    }
    root.present()?;
    Ok(())
}

/// Plain decimals where they read well, scientific beyond.
fn tick_label(y: f64) -> String {
    if y == 0.0 || (1e-3..1e5).contains(&y.abs()) {
        let text = format!("{y:.4}");
        let text = text.trim_end_matches('0').trim_end_matches('.');
        text.to_string()
    } else {
        format!("{y:.2e}")
    }
}

type BoxChart<'a, Y> = ChartContext<'a, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, Y>>;

fn draw_boxes<Y>(
    mut chart: BoxChart<'_, Y>,
    boxes: &[(String, Option<BoxSummary>)],
    m: &SweepMeasure,
    scale: &str,
) -> Result<(), PlotError>
where
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let labels: Vec<String> = boxes.iter().map(|(l, _)| l.clone()).collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(labels.len().max(1))
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
                labels[i as usize].clone()
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|y| tick_label(*y))
        .y_desc(format!("{} ({scale})", m.y_label))
        .x_desc("box p25–p75, line p50, whiskers p5–p95, × worst; over completed runs")
        .label_style((FONT, 14))
        .draw()?;
    let y_range = chart.y_range();
    let mid = 0.5 * (y_range.start + y_range.end);
    for (i, (_, b)) in boxes.iter().enumerate() {
        let x = i as f64;
        let Some(b) = b else {
            chart.draw_series(std::iter::once(Text::new(
                "no completed run",
                (x - 0.3, mid),
                (FONT, 14).into_font().color(&MUTED),
            )))?;
            continue;
        };
        let w = 0.3;
        let color = color_of(i);
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x - w, b.p25), (x + w, b.p75)],
            color.mix(0.3).filled(),
        )))?;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x - w, b.p25), (x + w, b.p75)],
            color.stroke_width(2),
        )))?;
        for seg in [
            vec![(x - w, b.p50), (x + w, b.p50)],
            vec![(x, b.p75), (x, b.p95)],
            vec![(x, b.p25), (x, b.p5)],
            vec![(x - w / 2.0, b.p95), (x + w / 2.0, b.p95)],
            vec![(x - w / 2.0, b.p5), (x + w / 2.0, b.p5)],
        ] {
            chart.draw_series(std::iter::once(PathElement::new(
                seg,
                color.stroke_width(2),
            )))?;
        }
        chart.draw_series(std::iter::once(Cross::new(
            (x, b.max),
            6,
            color.stroke_width(2),
        )))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_summary_is_nearest_rank_over_positive_values() {
        let v: Vec<f64> = (1..=100).map(f64::from).chain([0.0, f64::NAN]).collect();
        let b = BoxSummary::of(&v).unwrap();
        assert_eq!(
            (b.p5, b.p25, b.p50, b.p75, b.p95, b.max),
            (5.0, 25.0, 50.0, 75.0, 95.0, 100.0)
        );
        assert!(BoxSummary::of(&[0.0, -1.0]).is_none());
    }

    #[test]
    fn box_plots_are_written_even_without_data() {
        let dir = tempfile::tempdir().unwrap();
        let measures = [SweepMeasure {
            file_stem: "iae".into(),
            title: "IAE".into(),
            subtitle: "uncertainty: none".into(),
            y_label: "IAE".into(),
            sources: vec![("a".into(), vec![1.0, 2.0, 3.0]), ("b".into(), vec![])],
        }];
        write_sweep_plots(dir.path(), &measures).unwrap();
        assert!(
            std::fs::metadata(dir.path().join("sweep_iae.png"))
                .unwrap()
                .len()
                > 1000
        );
    }
}
