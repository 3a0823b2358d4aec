//! The rule for plotting a magnitude such as |e| on a log axis. The comparison overlays use it,
//! and so can any figure that compares sources by their size, a sweep's box plots among them.
//!
//! Compared by their signed values, sources a decade apart look the same: the initial error of
//! 1 sets a linear axis, and errors near 1e-3 all lie on its zero line. On a log axis of |e|, a
//! decade is the same height everywhere. Where |e| is 0 (or below [`MAGNITUDE_FLOOR`]) it is
//! drawn at the floor, because a log axis has no 0.

use super::axes::LIMIT;

/// |v| below this is drawn at it. It is far below anything the loop resolves (the errors of
/// interest sit near 1e-3), so only exact zeros and zero crossings reach it.
pub const MAGNITUDE_FLOOR: f64 = 1e-9;

/// Which share of a series' points may sit below the axis. A zero crossing dips towards the
/// floor for a sample or two. Letting the dips set the axis would spend most of it on decades
/// that no source holds.
const BELOW_AXIS: f64 = 0.05;
/// Headroom above the largest value and below the lower quantile, as a factor.
const PAD: f64 = 1.5;
/// The widest axis in decades (plotters iterates over its decades).
const MAX_RATIO: f64 = 1e200;

/// |v| as it is plotted: clamped to [`MAGNITUDE_FLOOR`], 1e300; NaN stays NaN, so it is dropped.
pub fn magnitude(v: f64) -> f64 {
    v.abs().clamp(MAGNITUDE_FLOOR, LIMIT)
}

/// An axis label that says the axis is log |·|, e.g. `|e_v| (m/s), log scale`. Where the
/// values below the axis went is the figure's note, [`BELOW_AXIS_NOTE`]: said once for both
/// panels, and the label stays short enough for its panel's height.
pub fn magnitude_label(quantity: &str, unit: &str) -> String {
    format!("|{quantity}| ({unit}), log scale")
}

/// Where a magnitude below the axis is drawn: zero crossings and exact zeros land there.
pub(super) const BELOW_AXIS_NOTE: &str =
    "|·| below an axis (a zero crossing, or 0) is drawn on its bottom edge.";

/// The y range `(lo, hi)` of a log axis of magnitudes, one slice per source. The top is the
/// largest value, padded. The bottom is the lowest of the sources' 5th percentiles, padded, so
/// every source's low level is on the axis, while isolated dips below it are drawn at its bottom
/// edge. The range spans at least one decade. It is never below [`MAGNITUDE_FLOOR`].
pub fn magnitude_range<'a>(series: impl IntoIterator<Item = &'a [f64]>) -> (f64, f64) {
    let mut hi = f64::NEG_INFINITY;
    let mut lo = f64::INFINITY;
    for values in series {
        let mut m: Vec<f64> = values
            .iter()
            .map(|v| magnitude(*v))
            .filter(|v| v.is_finite())
            .collect();
        if m.is_empty() {
            continue;
        }
        m.sort_by(f64::total_cmp);
        hi = hi.max(m[m.len() - 1]);
        let k = ((m.len() - 1) as f64 * BELOW_AXIS).floor() as usize;
        lo = lo.min(m[k]);
    }
    if lo > hi {
        return (MAGNITUDE_FLOOR, 1.0);
    }
    let hi = (hi * PAD).min(LIMIT);
    let lo = (lo / PAD).max(MAGNITUDE_FLOOR).max(hi / MAX_RATIO);
    // At least a decade, so a power of ten (the only labelled tick on a narrow axis) is in range.
    if hi >= lo * 10.0 {
        (lo, hi)
    } else if hi / 10.0 >= MAGNITUDE_FLOOR {
        (hi / 10.0, hi)
    } else {
        (MAGNITUDE_FLOOR, MAGNITUDE_FLOOR * 10.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_range_follows_the_data_not_the_initial_error() {
        // Two sources: an initial error of 1 decaying to 1e-3 and to 1e-5.
        let series = |level: f64| -> Vec<f64> {
            (0..1000)
                .map(|i| if i < 10 { 1.0 } else { level })
                .collect()
        };
        let (a, b) = (series(1e-3), series(1e-5));
        let (lo, hi) = magnitude_range([a.as_slice(), b.as_slice()]);
        assert_eq!(hi, 1.5);
        assert!((lo - 1e-5 / 1.5).abs() < 1e-18, "{lo}");
        // Both levels are several decades apart on the axis, not on one line.
        assert!(lo < 1e-5 && 1e-3 / lo > 100.0);
    }

    #[test]
    fn zero_crossings_and_zeros_do_not_set_the_bottom() {
        let mut e: Vec<f64> = (0..1000).map(|i| 1e-3 * (1.0 + (i % 7) as f64)).collect();
        for i in (0..1000).step_by(50) {
            e[i] = 0.0; // 2 % of the points cross zero
        }
        let (lo, _) = magnitude_range([e.as_slice()]);
        assert!((lo - 1e-3 / 1.5).abs() < 1e-15, "{lo}");
        let zeros = vec![0.0; 100];
        assert_eq!(
            magnitude_range([zeros.as_slice()]),
            (MAGNITUDE_FLOOR, MAGNITUDE_FLOOR * 10.0)
        );
    }

    #[test]
    fn degenerate_input_gives_a_usable_axis() {
        let cases: [&[f64]; 5] = [&[], &[f64::NAN], &[3.0], &[-2.0, 2.0], &[1e-300, f64::MAX]];
        for values in cases {
            let (lo, hi) = magnitude_range([values]);
            assert!(
                lo >= MAGNITUDE_FLOOR && hi.is_finite() && hi >= lo * 10.0,
                "{values:?}"
            );
        }
        assert_eq!(magnitude(-0.0), MAGNITUDE_FLOOR);
        assert_eq!(magnitude(-2.0), 2.0);
        assert!(magnitude(f64::NAN).is_nan());
        assert_eq!(magnitude_label("e_v", "m/s"), "|e_v| (m/s), log scale");
    }
}
