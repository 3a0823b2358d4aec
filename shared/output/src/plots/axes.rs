//! Axis ranges, tick choice and tick labels, and the log₁₀ coordinate plotters lacks.

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::types::RangedCoordf64;

/// Far below f64::MAX so that spans, padding and pixel mapping cannot overflow.
pub(super) const LIMIT: f64 = 1e300;
/// The widest log axis, 200 decades; anything below its bottom is drawn on it.
const MAX_LOG_RATIO: f64 = 1e200;

pub(super) fn clamp(v: f64) -> f64 {
    v.clamp(-LIMIT, LIMIT)
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Axis {
    Linear(f64, f64),
    Log(f64, f64),
}

impl Axis {
    pub(super) fn linear(values: impl Iterator<Item = f64>, pad: bool) -> Self {
        let (lo, hi) = finite_bounds(values);
        if lo > hi {
            return Axis::Linear(-1.0, 1.0);
        }
        let (lo, hi) = (clamp(lo), clamp(hi));
        let mag = lo.abs().max(hi.abs());
        if hi - lo <= (mag * 1e-9).max(1e-12) {
            // A constant: centre it in a span small enough to say "nothing moves".
            let mid = 0.5 * (lo + hi);
            let half = if mag > 1e-12 { mag * 0.05 } else { 1.0 };
            return Axis::Linear(mid - half, mid + half);
        }
        let margin = if pad { 0.05 * (hi - lo) } else { 0.0 };
        Axis::Linear(lo - margin, hi + margin)
    }

    pub(super) fn log(values: impl Iterator<Item = f64>, floor: f64, pad: f64) -> Self {
        let floor = floor.max(f64::MIN_POSITIVE);
        let (lo, hi) = finite_bounds(values.filter(|v| *v > 0.0).map(|v| v.clamp(floor, LIMIT)));
        if lo > hi {
            return Axis::Log(1.0, 10.0);
        }
        let hi = (hi * pad).min(LIMIT);
        // plotters counts an axis's decades as a usize and loops over them: an infinite ratio
        // (1e-300..1e300) would never return.
        let lo = (lo / pad).max(floor).max(hi / MAX_LOG_RATIO);
        // At least a decade, so a power of ten (the only labelled ticks) is always in range.
        Axis::Log(lo, hi.max(lo * 10.0))
    }

    /// The axis with its top raised so that the old span is `1 / factor` of the new one, the
    /// bottom kept (a log axis in decades).
    pub(super) fn raised(&self, factor: f64) -> Axis {
        let factor = if factor.is_finite() {
            factor.max(1.0)
        } else {
            1.0
        };
        match *self {
            Axis::Linear(lo, hi) => Axis::Linear(lo, clamp(lo + factor * (hi - lo))),
            Axis::Log(lo, hi) => {
                let decades = (factor * (hi / lo).log10()).min(MAX_LOG_RATIO.log10());
                Axis::Log(lo, (lo * 10f64.powf(decades)).min(LIMIT))
            }
        }
    }

    pub(super) fn clip(&self, v: f64) -> f64 {
        let (lo, hi) = self.bounds();
        v.clamp(lo, hi)
    }

    pub(super) fn bounds(&self) -> (f64, f64) {
        match *self {
            Axis::Linear(lo, hi) | Axis::Log(lo, hi) => (lo, hi),
        }
    }

    pub(super) fn mid(&self) -> f64 {
        match *self {
            Axis::Linear(lo, hi) => 0.5 * (lo + hi),
            Axis::Log(lo, hi) => (0.5 * (lo.ln() + hi.ln())).exp(),
        }
    }

    /// Position in [0, 1] along the axis, for legend placement.
    pub(super) fn unit(&self, v: f64) -> f64 {
        match *self {
            Axis::Linear(lo, hi) => (v - lo) / (hi - lo),
            Axis::Log(lo, hi) => (v.max(lo).ln() - lo.ln()) / (hi.ln() - lo.ln()),
        }
    }

    pub(super) fn formatter(&self, integer: bool, labels: usize) -> Box<dyn Fn(&f64) -> String> {
        match *self {
            Axis::Log(..) => Box::new(|v: &f64| fmt_sig(*v, 3)),
            Axis::Linear(..) if integer => Box::new(|v: &f64| {
                if (v - v.round()).abs() < 1e-9 {
                    format!("{}", v.round())
                } else {
                    String::new()
                }
            }),
            Axis::Linear(lo, hi) => linear_formatter(lo, hi, labels),
        }
    }
}

/// (min, max) of the finite values; min > max when there are none.
fn finite_bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
}

/// Tick labels with just enough digits to tell neighbouring ticks apart (taken from the ticks
/// plotters will place for `labels`), in scientific notation for very large or small magnitudes.
pub(super) fn linear_formatter(lo: f64, hi: f64, labels: usize) -> Box<dyn Fn(&f64) -> String> {
    let span = (hi - lo).abs().max(f64::MIN_POSITIVE);
    let ticks = RangedCoordf64::from(lo..hi).key_points(labels.max(2));
    let step = match ticks.as_slice() {
        [a, b, ..] if b > a => b - a,
        _ => span,
    };
    let step_exp = (step.log10() + 1e-9).floor() as i32;
    let mag = lo.abs().max(hi.abs());
    if !(1e-3..1e5).contains(&mag) {
        let digits = (mag.log10().floor() as i32 - step_exp).clamp(0, 12) as usize;
        Box::new(move |v: &f64| {
            if v.abs() < span * 1e-9 {
                "0".to_string()
            } else {
                trim_scientific(&format!("{v:.digits$e}"))
            }
        })
    } else {
        let decimals = (-step_exp).clamp(0, 12) as usize;
        Box::new(move |v: &f64| {
            let v = if v.abs() < span * 1e-9 { 0.0 } else { *v };
            format!("{v:.decimals$}")
        })
    }
}

/// A log₁₀ axis. plotters' own labels only powers of ten, which leaves a two-decade axis with
/// a single label, and it iterates over its decade count as a usize; this one picks 1-2-5 or
/// 1-3 ticks per decade when they fit and thins whole decades when they do not.
#[derive(Clone)]
pub(super) struct LogScale {
    pub(super) lo: f64,
    pub(super) hi: f64,
}

impl Ranged for LogScale {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let (a, b) = (self.lo.log10(), self.hi.log10());
        let f = (value.max(f64::MIN_POSITIVE).log10() - a) / (b - a);
        (f64::from(limit.0) + f * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        log_ticks(self.lo, self.hi, hint.max_num_points())
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

pub(super) fn log_ticks(lo: f64, hi: f64, max: usize) -> Vec<f64> {
    if max == 0 || !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Vec::new();
    }
    let (first, last) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    // Parsed rather than multiplied, so a tick is exactly the decimal it is labelled with.
    let tick = |m: u32, e: i32| format!("{m}e{e}").parse::<f64>().unwrap_or(f64::NAN);
    let inside = |v: &f64| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9);
    let per_decade: [&[u32]; 4] = [&[1, 2, 3, 4, 5, 6, 7, 8, 9], &[1, 2, 5], &[1, 3], &[1]];
    for mantissas in per_decade {
        let ticks: Vec<f64> = (first..=last)
            .flat_map(|e| mantissas.iter().map(move |&m| tick(m, e)))
            .filter(inside)
            .collect();
        if ticks.len() <= max {
            return ticks;
        }
    }
    for every in [2, 3, 5, 10, 20, 25, 50, 100] {
        let ticks: Vec<f64> = (first..=last)
            .filter(|e| e.rem_euclid(every) == 0)
            .map(|e| tick(1, e))
            .filter(inside)
            .collect();
        if ticks.len() <= max {
            return ticks;
        }
    }
    Vec::new()
}

/// `significant` significant digits, trailing zeros dropped.
pub(super) fn fmt_sig(v: f64, significant: usize) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let exp = v.abs().log10().floor() as i32;
    if (-3..4).contains(&exp) {
        let decimals = (significant as i32 - 1 - exp).max(0) as usize;
        let text = format!("{v:.decimals$}");
        if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            text
        }
    } else {
        trim_scientific(&format!(
            "{v:.prec$e}",
            prec = significant.saturating_sub(1)
        ))
    }
}

/// "1.500e3" → "1.5e3", "2.000e-5" → "2e-5".
fn trim_scientific(text: &str) -> String {
    match text.split_once('e') {
        Some((mantissa, exp)) if mantissa.contains('.') => {
            format!(
                "{}e{exp}",
                mantissa.trim_end_matches('0').trim_end_matches('.')
            )
        }
        _ => text.to_string(),
    }
}

/// Widens whichever axis needs it so both have the same units per pixel.
pub(super) fn equal_aspect(x: Axis, y: Axis, (w, h): (f64, f64)) -> (Axis, Axis) {
    let (Axis::Linear(x0, x1), Axis::Linear(y0, y1)) = (x, y) else {
        return (x, y);
    };
    let per_pixel = ((x1 - x0) / w).max((y1 - y0) / h);
    let (xm, ym) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (half_x, half_y) = (0.5 * per_pixel * w, 0.5 * per_pixel * h);
    (
        Axis::Linear(xm - half_x, xm + half_x),
        Axis::Linear(ym - half_y, ym + half_y),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_are_never_degenerate() {
        for values in [
            vec![],
            vec![0.0],
            vec![5.0, 5.0],
            vec![1e300, 1e300],
            vec![-f64::MAX, f64::MAX],
        ] {
            let (lo, hi) = Axis::linear(values.into_iter(), true).bounds();
            assert!(lo.is_finite() && hi.is_finite() && hi > lo, "{lo}..{hi}");
        }
        for values in [
            vec![],
            vec![1e-16],
            vec![3.0, 4.0],
            vec![0.0, -1.0],
            vec![1e-300, f64::MAX],
        ] {
            let (lo, hi) = Axis::log(values.into_iter(), 1e-16, 1.5).bounds();
            assert!(lo > 0.0 && hi.is_finite() && hi >= lo * 10.0, "{lo}..{hi}");
            assert!(
                lo.log10().ceil() <= hi.log10().floor(),
                "a power of ten is in {lo}..{hi}"
            );
        }
    }

    #[test]
    fn a_raised_axis_keeps_its_bottom() {
        assert_eq!(Axis::Linear(-1.0, 3.0).raised(1.5), Axis::Linear(-1.0, 5.0));
        assert_eq!(Axis::Log(1.0, 100.0).raised(2.0), Axis::Log(1.0, 1e4));
        assert_eq!(Axis::Log(1.0, 100.0).raised(0.5), Axis::Log(1.0, 100.0));
        assert_eq!(Axis::Log(1.0, 1e100).raised(3.0), Axis::Log(1.0, 1e200));
    }

    #[test]
    fn tick_labels_are_short() {
        let f = linear_formatter(0.0, 1.1, 7);
        assert_eq!((f(&0.2), f(&1.0)), ("0.2".to_string(), "1.0".to_string()));
        let f = linear_formatter(-12.0, 480.0, 7);
        assert_eq!(f(&100.0), "100");
        let f = linear_formatter(-2e-5, 2e-5, 7);
        assert_eq!((f(&1e-5), f(&0.0)), ("1e-5".to_string(), "0".to_string()));
        let f = linear_formatter(0.0, 2e300, 7);
        assert_eq!(f(&1e300), "1e300");
        assert_eq!(fmt_sig(1e-16, 3), "1e-16");
        assert_eq!(log_ticks(0.004, 0.15, 7), [0.005, 0.01, 0.02, 0.05, 0.1]);
        assert_eq!(log_ticks(0.5, 2e5, 7), [1.0, 10.0, 100.0, 1e3, 1e4, 1e5]);
        let wide = log_ticks(1e-16, 1e184, 7);
        assert!(!wide.is_empty() && wide.len() <= 7, "{wide:?}");
        assert_eq!(fmt_sig(1000.0, 3), "1000");
        assert_eq!(fmt_sig(0.001, 3), "0.001");
        assert_eq!(fmt_sig(123_456.0, 3), "1.23e5");
    }
}
