//! The figures themselves: one run's seven, the overlays of several runs on one scenario, the
//! latency histogram of a process run and the optimiser's convergence.

use super::axes::{fmt_sig, LIMIT};
use super::decimation::{decimate, thin_path, MAX_POINTS};
use super::drawing::{write_figure, write_time_pair};
use super::legend::{LegendEntry, SideLegend};
use super::magnitude::{magnitude, magnitude_label, BELOW_AXIS_NOTE};
use super::panel::{Layout, Mark, MarkShape, Panel, Series, Stroke};
use super::style::{color_of, CHANNEL, MUTED, PALETTE, REFERENCE};
use super::PlotError;
use crate::summary::micros;
use contract::report::Percentiles;
use contract::TraceRow;
use std::path::{Path, PathBuf};

/// One timing distribution: (bucket upper edge in µs, count), buckets contiguous, each one
/// spanning from the previous upper edge, and the percentiles the run's summary prints for it,
/// which the legend quotes (the buckets' edges only bound them).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LatencySeries {
    pub name: String,
    pub buckets: Vec<(f64, u64)>,
    pub summary: Percentiles,
}

const LYAPUNOV_FLOOR: f64 = 1e-16;
/// Where an empty latency bucket is drawn: below a single count, so 1 stays distinguishable.
const COUNT_FLOOR: f64 = 0.5;

/// Writes the plots of one run into `dir` (created if missing) and returns their paths:
/// velocities, errors, torques, macro variables, Lyapunov function, gains and the x–y path.
pub fn write_run_plots(
    dir: &Path,
    rows: &[TraceRow],
    title: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir)?;
    let mut written = Vec::with_capacity(7);
    let ts = |f: fn(&TraceRow) -> f64| time_series(rows, f);

    let path = dir.join("velocities.png");
    let top = Panel::new("v (m/s)")
        .with(Series::line(ts(|r| r.v[0]), CHANNEL[0]).labelled("v"))
        .with(Series::reference(ts(|r| r.v_d[0])).labelled("v_d (reference)"));
    let bottom = Panel::new("ψ_dot (rad/s)")
        .with(Series::line(ts(|r| r.v[1]), CHANNEL[1]).labelled("ψ_dot"))
        .with(Series::reference(ts(|r| r.v_d[1])).labelled("ψ_dot_d (reference)"));
    write_time_pair(
        &path,
        &figure_title(title, "velocity tracking"),
        &top,
        &bottom,
        None,
    )?;
    written.push(path);

    // One quantity per channel, about zero. σ = k·e + ∫e, so σ carries the unit of ∫e.
    type Channels = fn(&TraceRow) -> [f64; 2];
    let per_channel: [(&str, &str, [&str; 2], Channels); 3] = [
        (
            "errors.png",
            "tracking errors",
            ["e_v (m/s)", "e_ψ_dot (rad/s)"],
            |r| r.e,
        ),
        (
            "torques.png",
            "control torques",
            ["τ₁ (N·m)", "τ₂ (N·m)"],
            |r| r.tau,
        ),
        (
            "macro_variables.png",
            "macro variables",
            ["σ₁ (m)", "σ₂ (rad)"],
            |r| r.sigma,
        ),
    ];
    for (file, what, labels, channels) in per_channel {
        let panel = |i: usize| {
            let points = decimate(rows.iter().map(|r| (r.t, channels(r)[i])), MAX_POINTS);
            Panel::new(labels[i])
                .zero_line()
                .with(Series::line(points, CHANNEL[i]))
        };
        let path = dir.join(file);
        write_time_pair(
            &path,
            &figure_title(title, what),
            &panel(0),
            &panel(1),
            None,
        )?;
        written.push(path);
    }

    let path = dir.join("lyapunov.png");
    let lyapunov = rows
        .iter()
        .filter(|r| r.sigma.iter().all(|s| s.is_finite()))
        .map(|r| {
            let l = 0.5 * (r.sigma[0] * r.sigma[0] + r.sigma[1] * r.sigma[1]);
            // Finite σ can still square to +inf; that is "huge", not "missing".
            (r.t, l.clamp(LYAPUNOV_FLOOR, LIMIT))
        });
    let panel = Panel::new("L = ½(σ₁² + σ₂²)")
        .log_y(LYAPUNOV_FLOOR)
        .with(Series::line(decimate(lyapunov, MAX_POINTS), CHANNEL[0]));
    write_figure(
        &path,
        &figure_title(title, "Lyapunov function"),
        &[&panel],
        &Layout::time(),
        None,
    )?;
    written.push(path);

    let path = dir.join("gains.png");
    let top = Panel::new("k (s)")
        .with(Series::line(ts(|r| r.gains[0]), CHANNEL[0]).labelled("k₁"))
        .with(Series::line(ts(|r| r.gains[1]), CHANNEL[1]).labelled("k₂"));
    let bottom = Panel::new("T (s)")
        .with(Series::line(ts(|r| r.gains[2]), CHANNEL[0]).labelled("T₁"))
        .with(Series::line(ts(|r| r.gains[3]), CHANNEL[1]).labelled("T₂"));
    write_time_pair(
        &path,
        &figure_title(title, "controller gains"),
        &top,
        &bottom,
        None,
    )?;
    written.push(path);

    let path = dir.join("path.png");
    write_path_plot(&path, &figure_title(title, "x–y path"), rows)?;
    written.push(path);

    Ok(written)
}

/// Recorded against replayed torques over time (`tuner replay`): τ₁ and τ₂ in the top two
/// panels, the recorded as solid lines and the replayed dashed on top, so a divergence shows as
/// a split; under them |Δτ| = |replayed − recorded| of both, on a log axis because a difference
/// of 1e-12 and one of 1 N·m both matter, with the tolerance (when above 0) as a line. The
/// legend is beside the panels: inside, it would cover the short |Δτ| panel's data.
/// `cycles` holds (t, recorded τ, replayed τ).
pub fn write_replay_plot(
    path: &Path,
    title: &str,
    cycles: &[(f64, [f64; 2], [f64; 2])],
    tolerance: f64,
) -> Result<(), PlotError> {
    let torque = |i: usize, label: &str| {
        let recorded = decimate(cycles.iter().map(|c| (c.0, c.1[i])), MAX_POINTS);
        let replayed = decimate(cycles.iter().map(|c| (c.0, c.2[i])), MAX_POINTS);
        Panel::new(label)
            .zero_line()
            .with(Series::line(recorded, CHANNEL[i]))
            .with(Series::line(replayed, REFERENCE).stroke(Stroke::Dashed))
    };
    let entry = |label: String, color, stroke| LegendEntry {
        label,
        color,
        stroke,
    };
    let mut entries = vec![
        entry("recorded τ₁".into(), CHANNEL[0], Stroke::Solid),
        entry("recorded τ₂".into(), CHANNEL[1], Stroke::Solid),
        entry("replayed".into(), REFERENCE, Stroke::Dashed),
    ];
    let mut difference = Panel::new(&magnitude_label("Δτ", "N·m")).magnitude_y();
    for (i, name) in ["Δτ₁", "Δτ₂"].into_iter().enumerate() {
        let dtau = |c: &(f64, [f64; 2], [f64; 2])| c.2[i] - c.1[i];
        let points = decimate(cycles.iter().map(|c| (c.0, magnitude(dtau(c)))), MAX_POINTS);
        difference = difference.with(Series::line(points, CHANNEL[i]));
        let max = largest_difference(cycles, dtau);
        entries.push(entry(
            format!("|{name}|, max {max} N·m"),
            CHANNEL[i],
            Stroke::Solid,
        ));
    }
    let tolerance_note = match tolerance_line(cycles, tolerance) {
        Some(line) => {
            difference = difference.with(Series::line(line, MUTED).stroke(Stroke::Dashed));
            entries.push(entry(
                format!("tolerance {tolerance} N·m"),
                MUTED,
                Stroke::Dashed,
            ));
            "Δτ = replayed − recorded."
        }
        None => "Δτ = replayed − recorded; tolerance 0: bit for bit.",
    };
    write_figure(
        path,
        &figure_title(title, "recorded and replayed torques"),
        &[&torque(0, "τ₁ (N·m)"), &torque(1, "τ₂ (N·m)"), &difference],
        &Layout::time(),
        Some(&side_legend(entries, &[tolerance_note, BELOW_AXIS_NOTE])),
    )
}

/// The tolerance across the replay's time span, where there is one above 0.
fn tolerance_line(cycles: &[(f64, [f64; 2], [f64; 2])], tolerance: f64) -> Option<Vec<(f64, f64)>> {
    let times = || cycles.iter().map(|c| c.0).filter(|t| t.is_finite());
    let (t0, t1) = (times().reduce(f64::min)?, times().reduce(f64::max)?);
    (tolerance > 0.0 && tolerance.is_finite()).then(|| vec![(t0, tolerance), (t1, tolerance)])
}

/// max |Δτ| as replay.json has it: a NaN counts as infinitely far, which the file writes as
/// f64::MAX; printed as `tuner replay` prints it.
fn largest_difference(
    cycles: &[(f64, [f64; 2], [f64; 2])],
    dtau: impl Fn(&(f64, [f64; 2], [f64; 2])) -> f64,
) -> String {
    let max = cycles.iter().map(|c| dtau(c).abs()).fold(0.0f64, |m, d| {
        m.max(if d.is_nan() { f64::INFINITY } else { d })
    });
    let max = if max.is_finite() { max } else { f64::MAX };
    format!("{max:e}")
}

/// Draws timing distributions (wake lateness, latency, compute time) as step histograms on
/// log–log axes, one colour per series, each labelled with its summary's numbers.
pub fn write_latency_histogram(
    path: &Path,
    title: &str,
    series: &[LatencySeries],
) -> Result<(), PlotError> {
    let mut panel = Panel::new("cycles per bucket").log_y(COUNT_FLOOR);
    for (i, s) in series.iter().enumerate() {
        panel = panel.with(
            Series::line(histogram_steps(&s.buckets), color_of(i)).labelled(latency_label(s)),
        );
    }
    let layout = Layout {
        x_label: "time per cycle (µs, log scale)".into(),
        log_x: true,
        pad_x: true,
        ..Layout::time()
    };
    write_figure(
        path,
        &figure_title(title, "loop timing"),
        &[&panel],
        &layout,
        None,
    )
}

/// The legend row of one distribution: the figures the run's summary prints, as it prints them.
fn latency_label(s: &LatencySeries) -> String {
    let p = &s.summary;
    if p.count == 0 {
        return format!("{}: no samples", s.name);
    }
    format!(
        "{}: n = {}, p50 {} µs, p99 {} µs, max {} µs",
        s.name,
        p.count,
        micros(p.p50),
        micros(p.p99),
        micros(p.max)
    )
}

/// Writes `{prefix}velocities.png`, `{prefix}errors.png`, `{prefix}torques.png` and
/// `{prefix}gains.png` into `dir`, one colour per run, and returns their paths. The errors are
/// drawn as |e| on a log axis (see [`magnitude_range`](super::magnitude_range)).
pub fn write_overlay_plots(
    dir: &Path,
    runs: &[(String, &[TraceRow])],
    prefix: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir)?;
    let context =
        prefix.trim_matches(|c: char| c == '_' || c == '-' || c == '.' || c.is_whitespace());
    let title = |what: &str| figure_title(context, what);
    let mut written = Vec::with_capacity(4);
    let run_entries: Vec<LegendEntry> = runs
        .iter()
        .enumerate()
        .map(|(i, (name, rows))| LegendEntry {
            label: if rows.is_empty() {
                format!("{name} (no data)")
            } else {
                name.clone()
            },
            color: color_of(i),
            stroke: Stroke::Solid,
        })
        .collect();
    let each_run = |mut panel: Panel, f: fn(&TraceRow) -> f64, stroke: Stroke| {
        let mut series: Vec<Series> = runs
            .iter()
            .enumerate()
            .map(|(i, (_, rows))| {
                Series::line(time_series(rows, f), color_of(i))
                    .stroke(stroke)
                    .of_entry(i)
            })
            .collect();
        // A chattering run paints a solid band; drawn first, the smooth runs stay visible on it.
        series.sort_by(|a, b| b.roughness().total_cmp(&a.roughness()));
        panel.series.extend(series);
        panel
    };

    // The longest run's reference covers every other run's horizon.
    let reference = runs
        .iter()
        .max_by_key(|(_, rows)| rows.len())
        .map(|(_, rows)| *rows)
        .unwrap_or(&[]);
    let path = dir.join(format!("{prefix}velocities.png"));
    let top = each_run(Panel::new("v (m/s)"), |r| r.v[0], Stroke::Solid)
        .with(Series::reference(time_series(reference, |r| r.v_d[0])));
    let bottom = each_run(Panel::new("ψ_dot (rad/s)"), |r| r.v[1], Stroke::Solid)
        .with(Series::reference(time_series(reference, |r| r.v_d[1])));
    let mut entries = run_entries.clone();
    entries.push(LegendEntry {
        label: "reference".into(),
        color: REFERENCE,
        stroke: Stroke::Dashed,
    });
    write_time_pair(
        &path,
        &title("velocity tracking"),
        &top,
        &bottom,
        Some(&side_legend(entries, &[])),
    )?;
    written.push(path);

    // |e| on a log axis: the sources differ by decades once the initial error has gone, which
    // a linear axis set by that initial error of 1 flattens onto its zero line.
    let path = dir.join(format!("{prefix}errors.png"));
    let top = each_run(
        Panel::new(&magnitude_label("e_v", "m/s")).magnitude_y(),
        |r| magnitude(r.e[0]),
        Stroke::Solid,
    );
    let bottom = each_run(
        Panel::new(&magnitude_label("e_ψ_dot", "rad/s")).magnitude_y(),
        |r| magnitude(r.e[1]),
        Stroke::Solid,
    );
    write_time_pair(
        &path,
        &title("tracking errors"),
        &top,
        &bottom,
        Some(&side_legend(run_entries.clone(), &[BELOW_AXIS_NOTE])),
    )?;
    written.push(path);

    let path = dir.join(format!("{prefix}torques.png"));
    let top = each_run(
        Panel::new("τ₁ (N·m)").zero_line(),
        |r| r.tau[0],
        Stroke::Solid,
    );
    let bottom = each_run(
        Panel::new("τ₂ (N·m)").zero_line(),
        |r| r.tau[1],
        Stroke::Solid,
    );
    write_time_pair(
        &path,
        &title("control torques"),
        &top,
        &bottom,
        Some(&side_legend(run_entries.clone(), &[])),
    )?;
    written.push(path);

    // Colour says which run, dash says which channel: twenty legend rows would not fit.
    let path = dir.join(format!("{prefix}gains.png"));
    let top = each_run(Panel::new("k (s)"), |r| r.gains[0], Stroke::Solid);
    let top = each_run(top, |r| r.gains[1], Stroke::Dashed);
    let bottom = each_run(Panel::new("T (s)"), |r| r.gains[2], Stroke::Solid);
    let bottom = each_run(bottom, |r| r.gains[3], Stroke::Dashed);
    let mut entries = run_entries.clone();
    entries.push(LegendEntry {
        label: "k₁, T₁".into(),
        color: MUTED,
        stroke: Stroke::Solid,
    });
    entries.push(LegendEntry {
        label: "k₂, T₂".into(),
        color: MUTED,
        stroke: Stroke::Dashed,
    });
    write_time_pair(
        &path,
        &title("controller gains"),
        &top,
        &bottom,
        Some(&side_legend(entries, &[])),
    )?;
    written.push(path);

    Ok(written)
}

/// Best fitness per optimiser iteration; the y axis is logarithmic when every value is > 0.
pub fn write_convergence_plot(
    path: &Path,
    title: &str,
    curve: &[f64],
    y_label: &str,
) -> Result<(), PlotError> {
    let finite: Vec<(f64, f64)> = curve
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .map(|(i, v)| ((i + 1) as f64, *v))
        .collect();
    let log = !finite.is_empty() && finite.iter().all(|(_, v)| *v > 0.0);
    let mut panel = Panel::new(y_label);
    if log {
        panel = panel.log_y(f64::MIN_POSITIVE);
    }
    if let Some(&(_, best)) = finite.last() {
        let few = finite.len() <= 60;
        let series = Series::line(decimate(finite, MAX_POINTS), CHANNEL[0])
            .labelled(format!("final: {}", fmt_sig(best, 4)));
        panel = panel.with(if few { series.with_markers() } else { series });
    }
    let layout = Layout {
        x_label: "iteration".into(),
        integer_x: true,
        pad_x: true,
        ..Layout::time()
    };
    write_figure(
        path,
        &figure_title(title, "convergence"),
        &[&panel],
        &layout,
        None,
    )
}

fn side_legend(entries: Vec<LegendEntry>, notes: &[&str]) -> SideLegend {
    SideLegend {
        entries,
        notes: notes.iter().map(|n| n.to_string()).collect(),
    }
}

fn time_series(rows: &[TraceRow], f: fn(&TraceRow) -> f64) -> Vec<(f64, f64)> {
    decimate(rows.iter().map(|r| (r.t, f(r))), MAX_POINTS)
}

/// The outline of a step histogram, starting and ending on the floor so it reads as bars.
fn histogram_steps(buckets: &[(f64, u64)]) -> Vec<(f64, f64)> {
    let mut buckets: Vec<(f64, u64)> = buckets
        .iter()
        .copied()
        .filter(|(edge, _)| edge.is_finite() && *edge > 0.0)
        .collect();
    buckets.sort_by(|a, b| a.0.total_cmp(&b.0));
    buckets.dedup_by(|later, earlier| {
        let same = later.0 == earlier.0;
        if same {
            earlier.1 = earlier.1.saturating_add(later.1);
        }
        same
    });
    // Empty buckets before the first and after the last sample would only draw along the floor.
    let used = buckets
        .iter()
        .position(|b| b.1 > 0)
        .zip(buckets.iter().rposition(|b| b.1 > 0));
    let Some((from, to)) = used else {
        return Vec::new();
    };
    // The first used bucket's lower edge is the previous bucket's upper edge when there is one.
    let before = from.checked_sub(1).map(|i| buckets[i].0);
    let buckets = &buckets[from..=to];
    let first = buckets[0].0;
    // Without a previous edge, assume the first bucket is as wide (in ratio) as the next one.
    let first_lower = before.unwrap_or_else(|| match buckets.get(1) {
        Some(&(second, _)) => first * (first / second),
        None => first / 2.0,
    });
    let height = |c: u64| {
        if c == 0 {
            COUNT_FLOOR
        } else {
            (c as f64).min(LIMIT)
        }
    };
    let mut points = vec![(first_lower, COUNT_FLOOR)];
    let mut lower = first_lower;
    for &(upper, count) in buckets {
        points.push((lower, height(count)));
        points.push((upper, height(count)));
        lower = upper;
    }
    points.push((lower, COUNT_FLOOR));
    points
}

fn figure_title(context: &str, what: &str) -> String {
    let context = context.trim();
    if context.is_empty() {
        what.to_string()
    } else {
        format!("{context} — {what}")
    }
}

fn write_path_plot(path: &Path, title: &str, rows: &[TraceRow]) -> Result<(), PlotError> {
    let points = thin_path(rows.iter().map(|r| (r.pose[0], r.pose[1])), MAX_POINTS);
    let mut panel = Panel::new("y (m)");
    if let (Some(&start), Some(&end)) = (points.first(), points.last()) {
        panel = panel
            .with(Series::line(points, CHANNEL[0]).labelled("path"))
            .mark(Mark {
                label: "start".into(),
                at: start,
                color: PALETTE[2],
                shape: MarkShape::Circle,
            })
            .mark(Mark {
                label: "end".into(),
                at: end,
                color: PALETTE[3],
                shape: MarkShape::Square,
            });
    }
    let layout = Layout {
        x_label: "x (m)".into(),
        pad_x: true,
        equal_aspect: true,
        ..Layout::time()
    };
    write_figure(path, title, &[&panel], &layout, None)
}

#[cfg(test)]
mod tests {
    use super::super::style::{HEIGHT, WIDTH};
    use super::*;

    const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

    /// A step response settling with τ = 0.2 s under a torque that chatters every sample, and
    /// a gain change at 5 s, sampled at 1 kHz for 10 s.
    fn synthetic_trace() -> Vec<TraceRow> {
        let h = 1e-3;
        let mut pose = [0.0f64; 4];
        let mut integral = [0.0f64; 2];
        (0..10_000)
            .map(|i| {
                let t = i as f64 * h;
                let v_d = [1.0, 0.5 * (0.5 * t).sin()];
                let decay = (-t / 0.2).exp();
                let v = [v_d[0] * (1.0 - decay), v_d[1] - 0.3 * decay];
                let e = [v_d[0] - v[0], v_d[1] - v[1]];
                let k = if t < 5.0 {
                    [455.0, 497.0]
                } else {
                    [300.0, 350.0]
                };
                let sigma = [
                    k[0] * e[0] * 1e-3 + integral[0],
                    k[1] * e[1] * 1e-3 + integral[1],
                ];
                integral[0] += h * e[0];
                integral[1] += h * e[1];
                let chatter = if i % 2 == 0 { 0.4 } else { -0.4 };
                let tau = [
                    5.0 * decay + chatter,
                    -2.0 * decay - chatter + 0.1 * (3.0 * t).cos(),
                ];
                pose[2] += h * v[0] * pose[3].tan() / 0.5;
                pose[3] = 0.3 * v[1];
                pose[0] += h * v[0] * pose[2].cos();
                pose[1] += h * v[0] * pose[2].sin();
                TraceRow {
                    t,
                    pose,
                    v,
                    v_d,
                    e,
                    tau,
                    sigma,
                    gains: [k[0], k[1], 0.004, 0.003],
                    d: [0.0; 2],
                }
            })
            .collect()
    }

    fn assert_png(path: &Path, min_bytes: u64) {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(bytes[..8], PNG_SIGNATURE, "{} is not a PNG", path.display());
        let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        let height = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        assert_eq!((width, height), (WIDTH, HEIGHT), "{}", path.display());
        assert!(
            bytes.len() as u64 >= min_bytes,
            "{} has only {} bytes",
            path.display(),
            bytes.len()
        );
    }

    /// Copies plots to $TUNER_PLOTS_KEEP, if set, for looking at them after the test.
    fn keep(paths: &[PathBuf], prefix: &str) {
        if let Ok(keep) = std::env::var("TUNER_PLOTS_KEEP") {
            for path in paths {
                let name = format!("{prefix}{}", path.file_name().unwrap().to_string_lossy());
                std::fs::copy(path, Path::new(&keep).join(name)).unwrap();
            }
        }
    }

    fn dir() -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix("tuner-plots-")
            .tempdir()
            .unwrap()
    }

    #[test]
    fn run_plots_are_written_as_pngs() {
        let dir = dir();
        let rows = synthetic_trace();
        let paths = write_run_plots(dir.path(), &rows, "straight line / sc / fixed").unwrap();
        let names: Vec<_> = paths
            .iter()
            .map(|p| p.file_name().unwrap().to_str().unwrap().to_string())
            .collect();
        assert_eq!(
            names,
            [
                "velocities",
                "errors",
                "torques",
                "macro_variables",
                "lyapunov",
                "gains",
                "path"
            ]
            .map(|n| format!("{n}.png"))
        );
        for path in &paths {
            assert_png(path, 15_000);
        }
        keep(&paths, "");
    }

    #[test]
    fn degenerate_traces_do_not_panic() {
        let dir = dir();
        let paths = write_run_plots(&dir.path().join("empty"), &[], "").unwrap();
        for path in &paths {
            assert_png(path, 1_000);
        }
        keep(&paths, "empty_");
        let constant: Vec<TraceRow> = (0..500)
            .map(|i| TraceRow {
                t: i as f64 * 1e-3,
                v: [2.0, 2.0],
                v_d: [2.0, 0.0],
                gains: [455.0, 497.0, 0.004, 0.003],
                ..Default::default()
            })
            .collect();
        let frozen = vec![
            TraceRow {
                t: 1.0,
                v: [2.0, 2.0],
                ..Default::default()
            };
            500
        ];
        write_run_plots(&dir.path().join("frozen"), &frozen, "frozen clock").unwrap();
        let paths = write_run_plots(&dir.path().join("constant"), &constant, "constant").unwrap();
        for path in &paths {
            assert_png(path, 1_000);
        }
        keep(&paths, "constant_");
        let one = [TraceRow {
            t: 0.0,
            pose: [1.0, 2.0, 0.0, 0.0],
            ..Default::default()
        }];
        write_run_plots(&dir.path().join("one"), &one, "one row").unwrap();

        let mut wild = synthetic_trace();
        for (i, row) in wild.iter_mut().enumerate() {
            match i % 7 {
                0 => row.v[0] = f64::NAN,
                1 => row.tau[1] = f64::INFINITY,
                2 => row.sigma = [1e200, -f64::MAX],
                3 => row.e[0] = f64::MAX,
                4 => row.pose[0] = f64::NEG_INFINITY,
                5 => row.t = f64::NAN,
                _ => row.gains[2] = -1e-300,
            }
        }
        let paths = write_run_plots(&dir.path().join("wild"), &wild, "wild").unwrap();
        for path in &paths {
            assert_png(path, 1_000);
        }
        keep(&paths, "wild_");
    }

    #[test]
    fn overlay_plots_are_written_as_pngs() {
        let dir = dir();
        let base = synthetic_trace();
        let smooth: Vec<TraceRow> = base
            .iter()
            .map(|r| TraceRow {
                tau: [r.tau[0] * 0.5, r.tau[1] * 0.5],
                ..*r
            })
            .collect();
        let short: Vec<TraceRow> = base
            .iter()
            .take(4_000)
            .map(|r| TraceRow {
                v: [r.v[0] * 0.9, r.v[1]],
                ..*r
            })
            .collect();
        // A run that tracks exactly: its |e| of 0 must reach the log axis as the floor.
        let exact: Vec<TraceRow> = base
            .iter()
            .map(|r| TraceRow { e: [0.0; 2], ..*r })
            .collect();
        let runs: Vec<(String, &[TraceRow])> = vec![
            ("SC continuous".into(), &base),
            ("SC discrete".into(), &smooth),
            ("exact".into(), &exact),
            (
                "SMC baseline with a deliberately long name that will not fit".into(),
                &short,
            ),
            ("empty".into(), &[]),
        ];
        let paths = write_overlay_plots(dir.path(), &runs, "line_").unwrap();
        let names: Vec<_> = paths
            .iter()
            .map(|p| p.file_name().unwrap().to_str().unwrap().to_string())
            .collect();
        assert_eq!(
            names,
            [
                "line_velocities.png",
                "line_errors.png",
                "line_torques.png",
                "line_gains.png"
            ]
        );
        for path in &paths {
            assert_png(path, 15_000);
        }
        let many: Vec<(String, &[TraceRow])> = (0..14)
            .map(|i| (format!("run {i}"), &base[..1_000]))
            .collect();
        write_overlay_plots(dir.path(), &many, "many_").unwrap();
        for path in write_overlay_plots(&dir.path().join("none"), &[], "").unwrap() {
            assert_png(&path, 1_000);
        }
        keep(&paths, "");
    }

    #[test]
    fn latency_histogram_is_written() {
        let dir = dir();
        // Log-spaced buckets from 1 µs to 100 ms, roughly log-normal around 20 µs / 60 µs.
        let buckets = |centre: f64, total: f64| -> Vec<(f64, u64)> {
            (0..=100)
                .map(|i| {
                    let edge = 10f64.powf(i as f64 * 0.05);
                    let z = (edge.ln() - centre.ln()) / 0.4;
                    (edge, (total * (-0.5 * z * z).exp()) as u64)
                })
                .collect()
        };
        let summary = |p50: f64, count: u64| Percentiles {
            p50,
            p90: 2.0 * p50,
            p99: 3.0 * p50,
            p999: 4.0 * p50,
            max: 10.0 * p50,
            count,
        };
        let series = vec![
            LatencySeries {
                name: "controller step".into(),
                buckets: buckets(20.0, 1e5),
                summary: summary(20.04, 100_000),
            },
            LatencySeries {
                name: "round trip".into(),
                buckets: buckets(60.0, 3e4),
                summary: summary(60.0, 30_000),
            },
            LatencySeries {
                name: "empty".into(),
                buckets: vec![],
                summary: Percentiles::default(),
            },
            LatencySeries {
                name: "garbage".into(),
                buckets: vec![(0.0, 5), (f64::NAN, 3), (-1.0, 1), (5.0, 0)],
                summary: summary(f64::NAN, 9),
            },
        ];
        let path = dir.path().join("latency.png");
        write_latency_histogram(&path, "process run", &series).unwrap();
        assert_png(&path, 15_000);
        keep(std::slice::from_ref(&path), "");
        write_latency_histogram(&path, "", &[]).unwrap();
        assert_png(&path, 1_000);
        let single = [LatencySeries {
            name: "one".into(),
            buckets: vec![(7.0, u64::MAX)],
            summary: summary(7.0, u64::MAX),
        }];
        write_latency_histogram(&path, "single", &single).unwrap();
    }

    /// The legend quotes the run summary's numbers, rounded as the summary prints them.
    #[test]
    fn the_latency_legend_quotes_the_summary() {
        let series = LatencySeries {
            name: "state→torque latency".into(),
            buckets: vec![(20.0, 3), (2465.0, 1)],
            summary: Percentiles {
                p50: 17.43,
                p90: 30.0,
                p99: 1042.86,
                p999: 2000.0,
                max: 2355.04,
                count: 4,
            },
        };
        assert_eq!(
            latency_label(&series),
            "state→torque latency: n = 4, p50 17.4 µs, p99 1042.9 µs, max 2355.0 µs"
        );
        let none = LatencySeries {
            name: "controller compute".into(),
            ..Default::default()
        };
        assert_eq!(latency_label(&none), "controller compute: no samples");
    }

    #[test]
    fn replay_plot_is_written() {
        let dir = dir();
        let cycles: Vec<(f64, [f64; 2], [f64; 2])> = (0..5_000)
            .map(|i| {
                let t = i as f64 * 1e-3;
                let tau = [5.0 * (-t).exp(), 0.1 * (3.0 * t).sin()];
                let drift = if t < 2.0 { 0.0 } else { 1e-6 * (t - 2.0) };
                (t, tau, [tau[0] + drift, tau[1] - 3.0 * drift])
            })
            .collect();
        let path = dir.path().join("replay.png");
        let title = format!("replay of /a/long/path/{}run.mcap", "folder/".repeat(30));
        write_replay_plot(&path, &title, &cycles, 1e-6).unwrap();
        assert_png(&path, 15_000);
        keep(std::slice::from_ref(&path), "");
        write_replay_plot(&path, "", &[], 0.0).unwrap();
        assert_png(&path, 1_000);
        let nan = [(0.0, [1.0, f64::NAN], [1.0, 2.0])];
        write_replay_plot(&path, "nan", &nan, 0.0).unwrap();
    }

    #[test]
    fn the_largest_difference_is_printed_as_the_replay_prints_it() {
        let cycles = [
            (0.0, [1.0, 0.0], [1.5, f64::NAN]),
            (1.0, [1.0, 0.0], [0.25, 0.0]),
        ];
        assert_eq!(largest_difference(&cycles, |c| c.2[0] - c.1[0]), "7.5e-1");
        assert_eq!(
            largest_difference(&cycles, |c| c.2[1] - c.1[1]),
            format!("{:e}", f64::MAX)
        );
        assert_eq!(largest_difference(&[], |c| c.2[0] - c.1[0]), "0e0");
    }

    #[test]
    fn convergence_plot_is_written() {
        let dir = dir();
        let path = dir.path().join("convergence.png");
        let curve: Vec<f64> = (0..200)
            .map(|i| 3.0 * (-0.04 * i as f64).exp() + 1e-3)
            .collect();
        write_convergence_plot(&path, "GWO", &curve, "best ITSE").unwrap();
        assert_png(&path, 10_000);
        keep(std::slice::from_ref(&path), "");
        for curve in [
            vec![],
            vec![1.0],
            vec![2.0, 2.0, 2.0],
            vec![1.0, 0.0, -1.0],
            vec![f64::NAN, 1e300, 1e-300],
        ] {
            write_convergence_plot(&path, "GWO", &curve, "fitness").unwrap();
            assert_png(&path, 1_000);
        }
    }
}
