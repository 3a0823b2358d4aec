//! Thinning long traces for drawing: a figure is 1200 px wide, so a series of tens of thousands
//! of samples is cut down to [`MAX_POINTS`] before plotters sees it.

use super::axes::clamp;

/// Per series; about three points per horizontal pixel, so thinning is invisible.
pub(super) const MAX_POINTS: usize = 4000;

/// Keeps the minimum and maximum of each index bucket, in time order, so the drawn envelope is
/// exactly the data's; the first and last points are kept too, so a time axis still spans the
/// whole run. Non-finite points are dropped first.
pub(super) fn decimate(
    points: impl IntoIterator<Item = (f64, f64)>,
    max_points: usize,
) -> Vec<(f64, f64)> {
    let finite: Vec<(f64, f64)> = points
        .into_iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| (clamp(x), clamp(y)))
        .collect();
    if finite.len() <= max_points {
        return finite;
    }
    let (first, inner, last) = match finite.as_slice() {
        [first, inner @ .., last] => (*first, inner, *last),
        _ => return finite,
    };
    let buckets = (max_points.saturating_sub(2) / 2).max(1);
    let size = inner.len().div_ceil(buckets).max(1);
    let mut out = Vec::with_capacity(2 * buckets + 2);
    out.push(first);
    for chunk in inner.chunks(size) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        let (a, b) = (lo.min(hi), lo.max(hi));
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out.push(last);
    out
}

/// Stride thinning for the x–y path: position is an integral of velocity and cannot chatter at
/// plot scale, and min/max along one coordinate would distort a 2-D curve.
pub(super) fn thin_path(
    points: impl IntoIterator<Item = (f64, f64)>,
    max_points: usize,
) -> Vec<(f64, f64)> {
    let finite: Vec<(f64, f64)> = points
        .into_iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| (clamp(x), clamp(y)))
        .collect();
    if finite.len() <= max_points {
        return finite;
    }
    let stride = finite.len().div_ceil(max_points - 1);
    let mut out: Vec<(f64, f64)> = finite.iter().step_by(stride).copied().collect();
    if let (Some(last), Some(kept)) = (finite.last(), out.last()) {
        if last != kept {
            out.push(*last);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_the_chattering_envelope() {
        let chatter: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (i as f64 * 1e-3, if i % 2 == 0 { 1.0 } else { -1.0 }))
            .collect();
        let thinned = decimate(chatter.iter().copied(), MAX_POINTS);
        assert!(thinned.len() <= MAX_POINTS);
        // Every bucket still swings the full ±1, so the band is drawn, not a flat line.
        assert_eq!(
            (thinned[0], thinned[thinned.len() - 1]),
            (chatter[0], chatter[9_999])
        );
        assert!(thinned[1..thinned.len() - 1]
            .chunks(2)
            .all(|pair| pair.len() == 2 && pair[0].1 * pair[1].1 < 0.0));
        assert!(
            thinned.windows(2).all(|w| w[0].0 < w[1].0),
            "time order is kept"
        );

        let short: Vec<(f64, f64)> = vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0)];
        assert_eq!(decimate(short, MAX_POINTS), vec![(0.0, 1.0), (2.0, 3.0)]);
        assert!(decimate(std::iter::empty(), MAX_POINTS).is_empty());

        let path = thin_path((0..10_001).map(|i| (i as f64, 0.0)), MAX_POINTS);
        assert!(path.len() <= MAX_POINTS);
        assert_eq!(path.last(), Some(&(10_000.0, 0.0)));
    }
}
