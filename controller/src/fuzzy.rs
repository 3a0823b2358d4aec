//! Interval type-2 fuzzy gain scheduler (paper sec. 5, DESIGN.md §4).
//!
//! Each call maps the velocity errors (e_v, e_ψ̇) to the synergetic gains (k1, k2, T1, T2):
//! the inputs are normalised by a scale and fuzzified by three interval type-2 Gaussian sets
//! (N, Z, P) with uncertain standard deviation; the paper's nine rules fire with the product
//! t-norm; each output is type-reduced (Karnik–Mendel by default, EIASC or Nie–Tan on request)
//! and defuzzified as (y_l + y_r)/2.
//!
//! [`It2FuzzyScheduler::schedule`] allocates nothing and cannot panic: every array in the hot
//! path has a fixed size (3 sets, 9 rules), and the rule order of each output is sorted once,
//! when the scheduler is built. The firing is computed in the log domain and rescaled so that
//! the strongest rule fires at 1, which keeps the result exact for inputs so far out that the
//! products of memberships underflow. Far from every centre the lower memberships vanish faster
//! than the upper ones, so the type-reduced interval widens towards [min c_l, max c_r] and the
//! gains return towards the middle of their range; set `clamp` on an input to hold large errors
//! at the outer sets instead.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Sets per input and per output variable.
pub const SETS: usize = 3;
/// Rules of the paper's rule base.
pub const RULES: usize = 9;

/// A linguistic term of an input: Negative, Zero, Positive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum InputTerm {
    N,
    Z,
    P,
}

impl InputTerm {
    pub const ALL: [Self; SETS] = [Self::N, Self::Z, Self::P];

    pub const fn index(self) -> usize {
        match self {
            Self::N => 0,
            Self::Z => 1,
            Self::P => 2,
        }
    }
}

/// A linguistic term of an output: Small, Mean, Big.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum OutputTerm {
    S,
    M,
    B,
}

impl OutputTerm {
    pub const ALL: [Self; SETS] = [Self::S, Self::M, Self::B];

    pub const fn index(self) -> usize {
        match self {
            Self::S => 0,
            Self::M => 1,
            Self::B => 2,
        }
    }
}

/// One rule: "if e_v is `e_v` and e_ψ̇ is `e_psi_dot` then k1 is `k1`, k2 is `k2`, T1 is `t1`
/// and T2 is `t2`".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Rule {
    pub e_v: InputTerm,
    pub e_psi_dot: InputTerm,
    pub k1: OutputTerm,
    pub k2: OutputTerm,
    pub t1: OutputTerm,
    pub t2: OutputTerm,
}

impl Rule {
    /// The consequent term of output `output` (0 = k1, 1 = k2, 2 = T1, 3 = T2).
    const fn consequent(&self, output: usize) -> OutputTerm {
        match output {
            0 => self.k1,
            1 => self.k2,
            2 => self.t1,
            _ => self.t2,
        }
    }
}

const fn paper_rule(e_v: InputTerm, e_psi_dot: InputTerm, v: OutputTerm, psi: OutputTerm) -> Rule {
    Rule {
        e_v,
        e_psi_dot,
        k1: v,
        k2: psi,
        t1: v,
        t2: psi,
    }
}

/// The nine rules of the paper's sec. 5, in the paper's order: k1 and T1 follow e_v, k2 and T2
/// follow e_ψ̇ (N → S, Z → M, P → B).
pub const PAPER_RULES: [Rule; RULES] = {
    use InputTerm::{N, P, Z};
    use OutputTerm::{B, M, S};
    [
        paper_rule(N, N, S, S),
        paper_rule(N, Z, S, M),
        paper_rule(N, P, S, B),
        paper_rule(Z, N, M, S),
        paper_rule(Z, Z, M, M),
        paper_rule(Z, P, M, B),
        paper_rule(P, N, B, S),
        paper_rule(P, Z, B, M),
        paper_rule(P, P, B, B),
    ]
};

/// Names of the outputs in the order used by the internal arrays.
const OUTPUT_NAMES: [&str; 4] = ["k1", "k2", "t1", "t2"];

/// An interval type-2 Gaussian set with uncertain standard deviation and height 1: the lower
/// membership function has σ_lower, the upper one σ_upper ≥ σ_lower, so lower ≤ upper everywhere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntervalType2Gaussian {
    pub centre: f64,
    pub sigma_lower: f64,
    pub sigma_upper: f64,
}

impl IntervalType2Gaussian {
    /// `[lower, upper]` membership of `x`: exp(−(x − c)²/(2σ²)) with σ_lower and σ_upper.
    pub fn membership(&self, x: f64) -> [f64; 2] {
        let [lower, upper] = self.log_membership(x);
        [lower.exp(), upper.exp()]
    }

    /// Natural logarithm of [`membership`](Self::membership): −(x − c)²/(2σ²). Finite for any
    /// finite `x` whose square does not overflow, where the membership itself may underflow.
    pub fn log_membership(&self, x: f64) -> [f64; 2] {
        let d2 = (x - self.centre) * (x - self.centre);
        [
            -d2 / (2.0 * self.sigma_lower * self.sigma_lower),
            -d2 / (2.0 * self.sigma_upper * self.sigma_upper),
        ]
    }
}

/// The type-reduction method, as written in the config: "km", "eiasc" or "nie-tan".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum TypeReduction {
    /// Karnik–Mendel: exact, iterates the switch point on the sorted centroids.
    #[default]
    #[serde(rename = "km")]
    KarnikMendel,
    /// Enhanced iterative algorithm with stop condition (Wu & Nie 2011): exact, starts from
    /// all-lower weights and moves the switch point one rule at a time.
    #[serde(rename = "eiasc")]
    Eiasc,
    /// Nie–Tan closed form: y = Σ m_i (f_l,i + f_u,i) / Σ (f_l,i + f_u,i) with the centroid
    /// midpoints m_i = (c_l,i + c_r,i)/2. It yields one value, reported as y_l = y_r = y.
    #[serde(rename = "nie-tan")]
    NieTan,
}

/// A type-reduced output: the interval [y_l, y_r] and the crisp value y = (y_l + y_r)/2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TypeReducedOutput {
    pub yl: f64,
    pub yr: f64,
    pub y: f64,
}

impl TypeReducedOutput {
    fn new(yl: f64, yr: f64) -> Self {
        Self {
            yl,
            yr,
            y: 0.5 * (yl + yr),
        }
    }

    /// A crisp value that did not come from type reduction (the fallback).
    fn crisp(y: f64) -> Self {
        Self { yl: y, yr: y, y }
    }
}

/// Below this log weight (relative to the strongest upper firing, and allowing for the smallest
/// centroid magnitude) products x·w could leave the normal f64 range (e^−708) and lose
/// precision, so the type reduction switches to the log domain.
const LINEAR_LOG_FLOOR: f64 = -700.0;

impl TypeReduction {
    /// Type-reduces `N` rules with firing intervals `firing[i] = [f_l, f_u]` and consequent
    /// centroids `centroids[i] = [c_l, c_r]`, in any order.
    ///
    /// `None` if some value is not finite, a firing interval is not `0 ≤ f_l ≤ f_u`, a centroid
    /// is not `c_l ≤ c_r`, or every upper firing is 0 (no rule fires: the output is undefined).
    pub fn reduce<const N: usize>(
        self,
        firing: &[[f64; 2]; N],
        centroids: &[[f64; 2]; N],
    ) -> Option<TypeReducedOutput> {
        let valid_firing = firing
            .iter()
            .all(|&[lo, up]| lo.is_finite() && up.is_finite() && 0.0 <= lo && lo <= up);
        let valid_centroids = centroids
            .iter()
            .all(|&[cl, cr]| cl.is_finite() && cr.is_finite() && cl <= cr);
        if !valid_firing || !valid_centroids {
            return None;
        }
        let left = SortedConsequents::new(&centroids.map(|c| c[0]));
        let right = SortedConsequents::new(&centroids.map(|c| c[1]));
        let midpoints = centroids.map(|[cl, cr]| 0.5 * (cl + cr));
        let firing = PreparedFiring::new(&firing.map(|f| f.map(f64::ln)))?;
        self.reduce_prepared(&firing, &left, &right, &midpoints)
    }

    /// The reduction proper, on consequents already sorted for each end of the interval.
    ///
    /// Where all weights of [`PreparedFiring::scaled`] stay in the normal f64 range, KM and EIASC
    /// run on them as published; far outside the input sets, where some weights would underflow
    /// and the result would hinge on ratios of subnormal numbers, both use KM with each weighted
    /// average evaluated in the log domain, which is exact there too.
    fn reduce_prepared<const N: usize>(
        self,
        firing: &PreparedFiring<N>,
        left: &SortedConsequents<N>,
        right: &SortedConsequents<N>,
        midpoints: &[f64; N],
    ) -> Option<TypeReducedOutput> {
        if self == Self::NieTan {
            // Its denominator is at least the peak upper firing, 1, so underflowing terms
            // change it by less than one part in 1e300: no log-domain variant is needed.
            let y = NieTan::centroid(&firing.scaled, midpoints)?;
            return Some(TypeReducedOutput::crisp(y));
        }
        let magnitude = left.log_magnitude.min(right.log_magnitude).min(0.0);
        let linear = firing.lowest >= LINEAR_LOG_FLOOR - magnitude;
        let (yl, yr) = if !linear {
            let (x, lo, up) = left.gather(&firing.log);
            let yl = LogDomainKarnikMendel::left(&x, &lo, &up)?;
            let (x, lo, up) = right.gather(&firing.log);
            (yl, LogDomainKarnikMendel::right(&x, &lo, &up)?)
        } else if self == Self::Eiasc {
            let (x, lo, up) = left.gather(&firing.scaled);
            let yl = Eiasc::left(&x, &lo, &up)?;
            let (x, lo, up) = right.gather(&firing.scaled);
            (yl, Eiasc::right(&x, &lo, &up)?)
        } else {
            let (x, lo, up) = left.gather(&firing.scaled);
            let yl = KarnikMendel::left(&x, &lo, &up)?;
            let (x, lo, up) = right.gather(&firing.scaled);
            (yl, KarnikMendel::right(&x, &lo, &up)?)
        };
        Some(TypeReducedOutput::new(yl, yr))
    }
}

/// The firing intervals of N rules in the two forms the reducers use, computed once per
/// inference and shared by all outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PreparedFiring<const N: usize> {
    /// ln f_l, ln f_u (`-inf` for 0).
    log: [[f64; 2]; N],
    /// The firing divided by the strongest upper firing, so that the largest weight is 1:
    /// every method is invariant to a common factor, and this keeps far-out inputs, where the
    /// products themselves underflow, computable.
    scaled: [[f64; 2]; N],
    /// The smallest non-zero scaled weight, as a logarithm (0 if all are 0 or 1).
    lowest: f64,
}

impl<const N: usize> PreparedFiring<N> {
    /// `None` if a value is NaN or no rule fires.
    fn new(log: &[[f64; 2]; N]) -> Option<Self> {
        let mut peak = f64::NEG_INFINITY;
        let mut lowest = f64::INFINITY;
        for &[lo, up] in log {
            if lo.is_nan() || up.is_nan() {
                return None;
            }
            peak = peak.max(up);
            for l in [lo, up] {
                if l > f64::NEG_INFINITY {
                    lowest = lowest.min(l);
                }
            }
        }
        if !peak.is_finite() {
            return None;
        }
        Some(Self {
            log: *log,
            scaled: log.map(|f| f.map(|l| (l - peak).exp())),
            lowest: lowest - peak,
        })
    }
}

/// One end (c_l or c_r) of the rule consequents, in ascending order, with the rule index of each.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SortedConsequents<const N: usize> {
    centroid: [f64; N],
    rule: [usize; N],
    /// ln of the smallest non-zero |centroid| (0 if all are 0): how far below 1 a weight may
    /// fall before centroid·weight leaves the normal range.
    log_magnitude: f64,
}

impl<const N: usize> SortedConsequents<N> {
    fn new(centroid: &[f64; N]) -> Self {
        let mut rule: [usize; N] = std::array::from_fn(|i| i);
        // Unstable sort of a fixed array: in place, no allocation; ties keep an arbitrary order,
        // which changes no weighted average.
        rule.sort_unstable_by(|&a, &b| centroid[a].total_cmp(&centroid[b]));
        let smallest = centroid
            .iter()
            .map(|c| c.abs())
            .filter(|&c| c > 0.0)
            .fold(f64::INFINITY, f64::min);
        Self {
            centroid: rule.map(|r| centroid[r]),
            rule,
            log_magnitude: if smallest.is_finite() {
                smallest.ln()
            } else {
                0.0
            },
        }
    }

    /// (sorted centroids, lower firings, upper firings) in sorted order.
    fn gather(&self, firing: &[[f64; 2]; N]) -> ([f64; N], [f64; N], [f64; N]) {
        (
            self.centroid,
            self.rule.map(|r| firing[r][0]),
            self.rule.map(|r| firing[r][1]),
        )
    }
}

/// Running sums that give the weighted average of any KM switch point in O(1): the prefix
/// sums of the weights used left of the switch and the suffix sums of those used right of it.
struct SwitchSums<const N: usize> {
    /// Σ_{j≤i} x_j first_j and Σ_{j≤i} first_j.
    first: [[f64; 2]; N],
    /// Σ_{j≥i} x_j rest_j and Σ_{j≥i} rest_j.
    rest: [[f64; 2]; N],
}

impl<const N: usize> SwitchSums<N> {
    fn new(x: &[f64; N], first: &[f64; N], rest: &[f64; N]) -> Self {
        let mut sums = Self {
            first: [[0.0; 2]; N],
            rest: [[0.0; 2]; N],
        };
        let mut acc = [0.0; 2];
        for i in 0..N {
            acc = [acc[0] + x[i] * first[i], acc[1] + first[i]];
            sums.first[i] = acc;
        }
        let mut acc = [0.0; 2];
        for i in (0..N).rev() {
            acc = [acc[0] + x[i] * rest[i], acc[1] + rest[i]];
            sums.rest[i] = acc;
        }
        sums
    }

    /// (Σ x·w, Σ w) with `first` weights on the first `k` centroids and `rest` on the others.
    fn parts(&self, k: usize) -> [f64; 2] {
        let left = if k == 0 { [0.0; 2] } else { self.first[k - 1] };
        let right = if k >= N { [0.0; 2] } else { self.rest[k] };
        [left[0] + right[0], left[1] + right[1]]
    }

    /// Σ x_i w_i / Σ w_i with `first` weights for i < k and `rest` weights from k on; `None`
    /// when the weights sum to 0.
    fn average(&self, k: usize) -> Option<f64> {
        let [num, den] = self.parts(k);
        (den > 0.0).then(|| num / den)
    }

    /// The average with midpoint weights (first + rest)/2, KM's usual start.
    fn midpoint_average(&self) -> Option<f64> {
        let [num_first, den_first] = self.parts(N);
        let [num_rest, den_rest] = self.parts(0);
        let den = den_first + den_rest;
        (den > 0.0).then(|| (num_first + num_rest) / den)
    }
}

/// [`SwitchSums::average`] with the weights given by their logarithms: shifting them by their
/// maximum keeps the denominator ≥ 1, so no ratio of underflowed numbers is ever taken.
fn log_switched_average<const N: usize>(
    x: &[f64; N],
    first: &[f64; N],
    rest: &[f64; N],
    k: usize,
) -> Option<f64> {
    let log_w: [f64; N] = std::array::from_fn(|i| if i < k { first[i] } else { rest[i] });
    let shift = log_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !shift.is_finite() {
        return None;
    }
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..N {
        let w = (log_w[i] - shift).exp();
        num += x[i] * w;
        den += w;
    }
    Some(num / den)
}

/// Iterates the KM switch point from the average `start` until it stops moving; `average(k)` is
/// the weighted average with the switch after the first `k` sorted centroids, and
/// `better(a, b)` says whether `a` improves on `b` (lower for y_l, higher for y_r).
///
/// In exact arithmetic no step worsens y: the weights chosen for the threshold y make
/// Σ (x_i − y) w_i ≤ 0 (y_l) or ≥ 0 (y_r), so the iteration is monotone and its fixed point is
/// the extremum whatever the start (Mendel & Liu, "Super-exponential convergence of the
/// Karnik–Mendel algorithms", IEEE TFS 15, 2007). In floating point, when one rule's
/// weight dominates by more than 2^53, y rounds onto that rule's centroid and the switch point
/// `x_k ≤ y ≤ x_{k+1}` no longer says on which side of it the exact y lies; picking the wrong
/// side can stop KM far from the extremum. So a centroid within a few ulps of y is tried on
/// both sides and the better average kept, and a step that would worsen y ends the iteration.
fn karnik_mendel_fixed_point<const N: usize>(
    x: &[f64; N],
    start: f64,
    average: impl Fn(usize) -> Option<f64>,
    better: impl Fn(f64, f64) -> bool,
) -> f64 {
    let mut y = start;
    // The switch point whose average is y (none for the start).
    let mut current = usize::MAX;
    // KM reaches its fixed point in at most N steps; the bound only guards against a cycle.
    for _ in 0..N + 2 {
        let tolerance = 8.0 * f64::EPSILON * y.abs();
        // x is sorted, so these counts are switch points; filter rather than take_while
        // compiles to branch-free compares.
        let below = x.iter().filter(|&&xi| xi < y - tolerance).count();
        let at = x.iter().filter(|&&xi| xi <= y + tolerance).count();
        let value = |k: usize| if k == current { Some(y) } else { average(k) };
        let (mut k, mut v) = (below, value(below));
        if at != below {
            let v_at = value(at);
            let take_at = match (v, v_at) {
                (_, None) => false,
                (None, Some(_)) => true,
                (Some(b), Some(a)) => better(a, b) || (a == b && at == current),
            };
            if take_at {
                (k, v) = (at, v_at);
            }
        }
        // With exact arithmetic the weights left of y include a positive one; if rounding left
        // none, the previous average is the best available.
        let Some(v) = v else { break };
        if k == current || better(y, v) {
            break;
        }
        y = v;
        current = k;
    }
    y
}

/// The Karnik–Mendel algorithm (Karnik & Mendel, "Centroid of a type-2 fuzzy set", Inf. Sci.
/// 132, 2001): the exact end points of the centroid of an interval type-2 rule base,
/// y_l = min over w_i ∈ [f_l,i, f_u,i] of Σ c_l,i w_i / Σ w_i and y_r = max of the same with c_r,i.
/// The minimum puts upper firing on the rules left of a switch point and lower firing on the
/// rest; KM moves the switch point to where the current average lies until it stops moving.
/// Each switch point's average comes in O(1) from prefix sums. When one weight dominates by
/// more than 2^53 the average rounds onto a centroid and the usual switch-point test cannot
/// tell on which side of it the exact average lies; such a centroid is tried on both sides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct KarnikMendel;

impl KarnikMendel {
    /// y_l over `x` sorted ascending; `None` if no weights fire.
    pub fn left<const N: usize>(x: &[f64; N], lower: &[f64; N], upper: &[f64; N]) -> Option<f64> {
        Self::iterate(x, upper, lower, |a, b| a < b)
    }

    /// y_r over `x` sorted ascending; `None` if no weights fire.
    pub fn right<const N: usize>(x: &[f64; N], lower: &[f64; N], upper: &[f64; N]) -> Option<f64> {
        Self::iterate(x, lower, upper, |a, b| a > b)
    }

    /// Weights `first` left of the switch point, `rest` right of it; KM's usual start, the
    /// average with midpoint weights.
    fn iterate<const N: usize>(
        x: &[f64; N],
        first: &[f64; N],
        rest: &[f64; N],
        better: impl Fn(f64, f64) -> bool,
    ) -> Option<f64> {
        let sums = SwitchSums::new(x, first, rest);
        let start = sums.midpoint_average()?;
        Some(karnik_mendel_fixed_point(
            x,
            start,
            |k| sums.average(k),
            better,
        ))
    }
}

/// KM on log firing, for inputs so far out that linear weights underflow.
struct LogDomainKarnikMendel;

impl LogDomainKarnikMendel {
    fn left<const N: usize>(
        x: &[f64; N],
        log_lower: &[f64; N],
        log_upper: &[f64; N],
    ) -> Option<f64> {
        Self::iterate(x, log_upper, log_lower, log_upper, |a, b| a < b)
    }

    fn right<const N: usize>(
        x: &[f64; N],
        log_lower: &[f64; N],
        log_upper: &[f64; N],
    ) -> Option<f64> {
        Self::iterate(x, log_lower, log_upper, log_upper, |a, b| a > b)
    }

    /// Starts from the all-upper average, which exists whenever any rule fires.
    fn iterate<const N: usize>(
        x: &[f64; N],
        first: &[f64; N],
        rest: &[f64; N],
        upper: &[f64; N],
        better: impl Fn(f64, f64) -> bool,
    ) -> Option<f64> {
        let start = log_switched_average(x, upper, upper, 0)?;
        let average = |k| log_switched_average(x, first, rest, k);
        Some(karnik_mendel_fixed_point(x, start, average, better))
    }
}

/// The enhanced iterative algorithm with stop condition (Wu & Nie 2011, "Comparison and
/// practical implementation of type-reduction algorithms for type-2 fuzzy sets and systems"):
/// exact like KM, but starts from all-lower weights and moves the switch point one rule at a
/// time, updating the sums incrementally.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Eiasc;

impl Eiasc {
    /// y_l over `x` sorted ascending: raise rules to upper firing from the left while the
    /// average stays above the next centroid.
    pub fn left<const N: usize>(x: &[f64; N], lower: &[f64; N], upper: &[f64; N]) -> Option<f64> {
        let (mut a, mut b) = weighted_sums(x, lower);
        let mut y = None;
        for l in 0..N {
            let dw = upper[l] - lower[l];
            a += x[l] * dw;
            b += dw;
            if b > 0.0 {
                let yl = a / b;
                y = Some(yl);
                if l + 1 == N || yl <= x[l + 1] {
                    break;
                }
            }
        }
        y
    }

    /// y_r over `x` sorted ascending: raise rules to upper firing from the right while the
    /// average stays below the previous centroid.
    pub fn right<const N: usize>(x: &[f64; N], lower: &[f64; N], upper: &[f64; N]) -> Option<f64> {
        let (mut a, mut b) = weighted_sums(x, lower);
        let mut y = None;
        for r in (0..N).rev() {
            let dw = upper[r] - lower[r];
            a += x[r] * dw;
            b += dw;
            if b > 0.0 {
                let yr = a / b;
                y = Some(yr);
                if r == 0 || yr >= x[r - 1] {
                    break;
                }
            }
        }
        y
    }
}

/// (Σ x_i w_i, Σ w_i).
fn weighted_sums<const N: usize>(x: &[f64; N], w: &[f64; N]) -> (f64, f64) {
    x.iter()
        .zip(w)
        .fold((0.0, 0.0), |(a, b), (xi, wi)| (a + xi * wi, b + wi))
}

/// The Nie–Tan closed form (Nie & Tan 2008): the centroid of the midpoints weighted by the sum of
/// lower and upper firing. An approximation of the KM centre, without iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NieTan;

impl NieTan {
    /// Σ m_i (f_l,i + f_u,i) / Σ (f_l,i + f_u,i); `None` if nothing fires.
    pub fn centroid<const N: usize>(firing: &[[f64; 2]; N], midpoints: &[f64; N]) -> Option<f64> {
        let weights = firing.map(|[lo, up]| lo + up);
        let (num, den) = weighted_sums(midpoints, &weights);
        (den > 0.0).then(|| num / den)
    }
}

// ---------------------------------------------------------------------------------------------
// Configuration

/// One input set: centre and the `[σ_lower, σ_upper]` of its lower and upper membership functions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianSetConfig {
    pub centre: f64,
    pub sigma: [f64; 2],
}

/// One input: the scale that normalises it (error / scale), whether to clamp the normalised
/// value to [min centre, max centre], and its sets N, Z, P.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputVariableConfig {
    pub scale: f64,
    /// Off by default: the Gaussians are defined everywhere. Far from every centre, though, the
    /// lower memberships vanish faster than the upper ones, so the type-reduced interval widens
    /// to the whole output range and the gains drift back to its middle; clamping keeps large
    /// errors at the values of the outer sets.
    pub clamp: bool,
    #[serde(rename = "N")]
    pub n: GaussianSetConfig,
    #[serde(rename = "Z")]
    pub z: GaussianSetConfig,
    #[serde(rename = "P")]
    pub p: GaussianSetConfig,
}

impl Default for InputVariableConfig {
    /// Scale 1, centres −1, 0, 1, σ ∈ [0.4, 0.6] (DESIGN.md §4).
    fn default() -> Self {
        let set = |centre| GaussianSetConfig {
            centre,
            sigma: [0.4, 0.6],
        };
        Self {
            scale: 1.0,
            clamp: false,
            n: set(-1.0),
            z: set(0.0),
            p: set(1.0),
        }
    }
}

impl InputVariableConfig {
    fn sets(&self) -> [(&'static str, &GaussianSetConfig); SETS] {
        [("N", &self.n), ("Z", &self.z), ("P", &self.p)]
    }
}

/// Both inputs. The scales default to 1 m/s and 1 rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FuzzyInputsConfig {
    pub e_v: InputVariableConfig,
    pub e_psi_dot: InputVariableConfig,
}

/// One output's sets S, M, B, each an interval centroid `[c_l, c_r]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSetsConfig {
    #[serde(rename = "S")]
    pub s: [f64; 2],
    #[serde(rename = "M")]
    pub m: [f64; 2],
    #[serde(rename = "B")]
    pub b: [f64; 2],
}

impl OutputSetsConfig {
    /// Default sets of k1 and k2: S = [300, 320], M = [390, 410], B = [480, 500].
    pub const K_DEFAULT: Self = Self {
        s: [300.0, 320.0],
        m: [390.0, 410.0],
        b: [480.0, 500.0],
    };

    /// Default sets of T1 and T2 (s): S = [0.002, 0.003], M = [0.0095, 0.0105],
    /// B = [0.018, 0.020].
    pub const T_DEFAULT: Self = Self {
        s: [0.002, 0.003],
        m: [0.0095, 0.0105],
        b: [0.018, 0.020],
    };

    /// `[c_l, c_r]` of S, M, B.
    pub fn centroids(&self) -> [[f64; 2]; SETS] {
        [self.s, self.m, self.b]
    }
}

/// The four outputs' sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FuzzyOutputsConfig {
    pub k1: OutputSetsConfig,
    pub k2: OutputSetsConfig,
    pub t1: OutputSetsConfig,
    pub t2: OutputSetsConfig,
}

impl Default for FuzzyOutputsConfig {
    fn default() -> Self {
        Self {
            k1: OutputSetsConfig::K_DEFAULT,
            k2: OutputSetsConfig::K_DEFAULT,
            t1: OutputSetsConfig::T_DEFAULT,
            t2: OutputSetsConfig::T_DEFAULT,
        }
    }
}

impl FuzzyOutputsConfig {
    fn by_index(&self) -> [&OutputSetsConfig; 4] {
        [&self.k1, &self.k2, &self.t1, &self.t2]
    }
}

/// The scheduler's configuration, loadable from TOML; every table and key is optional and
/// defaults to DESIGN.md §4:
///
/// ```toml
/// type_reduction = "km"            # or "eiasc", "nie-tan"
/// [inputs.e_v]
/// scale = 1.0                      # m/s; the input is e_v / scale
/// clamp = false
/// N = { centre = -1.0, sigma = [0.4, 0.6] }
/// [outputs.t1]
/// S = [0.002, 0.003]
/// M = [0.0095, 0.0105]
/// B = [0.018, 0.020]
/// ```
///
/// A set given at all must be given whole (`centre` and `sigma`; `S`, `M` and `B`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FuzzyConfig {
    pub inputs: FuzzyInputsConfig,
    pub outputs: FuzzyOutputsConfig,
    pub type_reduction: TypeReduction,
}

/// Why a fuzzy configuration was refused.
#[derive(Debug, Error)]
pub enum FuzzyConfigError {
    /// The TOML did not parse or did not match the schema; toml's message names the key.
    #[error(transparent)]
    Toml(#[from] toml::de::Error),
    /// A value is out of range; `field` is its path, e.g. `outputs.t1.S[0]`, and `reason`
    /// says what it is and what it must be.
    #[error("{field}: {reason}")]
    Invalid { field: String, reason: String },
}

impl FuzzyConfigError {
    fn invalid(field: String, reason: impl Into<String>) -> Self {
        Self::Invalid {
            field,
            reason: reason.into(),
        }
    }

    /// The path of the offending field, for a validation error.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Invalid { field, .. } => Some(field),
            Self::Toml(_) => None,
        }
    }
}

impl From<shared::config::FieldError> for FuzzyConfigError {
    fn from(err: shared::config::FieldError) -> Self {
        Self::invalid(err.field, err.reason)
    }
}

impl FuzzyConfig {
    /// Parses and validates a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, FuzzyConfigError> {
        let config: Self = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// Rejects what the scheduler cannot use: non-finite numbers, non-positive scales, sigmas,
    /// or output centroids (gains and time constants must be > 0), σ_lower > σ_upper, c_l > c_r.
    /// A bad number is named to the element (`inputs.e_v.N.sigma[1]`, `outputs.t2.M[0]`) with
    /// its value.
    pub fn validate(&self) -> Result<(), FuzzyConfigError> {
        use shared::config::{require_finite, require_positive};
        let inputs = [
            ("e_v", &self.inputs.e_v),
            ("e_psi_dot", &self.inputs.e_psi_dot),
        ];
        for (name, input) in inputs {
            require_positive(&format!("inputs.{name}.scale"), input.scale)?;
            for (term, set) in input.sets() {
                let field = format!("inputs.{name}.{term}");
                require_finite(&format!("{field}.centre"), set.centre)?;
                let [lower, upper] = set.sigma;
                require_positive(&format!("{field}.sigma[0]"), lower)?;
                require_positive(&format!("{field}.sigma[1]"), upper)?;
                if lower > upper {
                    return Err(FuzzyConfigError::invalid(
                        format!("{field}.sigma"),
                        "the lower-MF sigma (first) must be <= the upper-MF sigma (second)",
                    ));
                }
            }
        }
        for (name, sets) in OUTPUT_NAMES.iter().zip(self.outputs.by_index()) {
            for (term, [cl, cr]) in ["S", "M", "B"].into_iter().zip(sets.centroids()) {
                let field = format!("outputs.{name}.{term}");
                require_positive(&format!("{field}[0]"), cl)?;
                require_positive(&format!("{field}[1]"), cr)?;
                if cl > cr {
                    return Err(FuzzyConfigError::invalid(field, "c_l must be <= c_r"));
                }
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Scheduler

/// The gains chosen for one control cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScheduledGains {
    pub k1: f64,
    pub k2: f64,
    pub t1: f64,
    pub t2: f64,
}

impl ScheduledGains {
    /// `[k1, k2, t1, t2]`.
    pub fn to_array(&self) -> [f64; 4] {
        [self.k1, self.k2, self.t1, self.t2]
    }

    fn from_array([k1, k2, t1, t2]: [f64; 4]) -> Self {
        Self { k1, k2, t1, t2 }
    }
}

/// One value per output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GainOutputs<T> {
    pub k1: T,
    pub k2: T,
    pub t1: T,
    pub t2: T,
}

impl<T: Copy> GainOutputs<T> {
    fn from_array([k1, k2, t1, t2]: [T; 4]) -> Self {
        Self { k1, k2, t1, t2 }
    }
}

/// Everything one inference computed, for inspection (`tuner fuzzy-eval` prints it as JSON).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FuzzyEvaluation {
    /// `[lower, upper]` firing of each rule, in the paper's order ([`PAPER_RULES`]).
    pub firing: [[f64; 2]; RULES],
    /// `[c_l, c_r]` of each output's sets S, M, B.
    pub consequents: GainOutputs<[[f64; 2]; SETS]>,
    /// Each output's type-reduced interval and crisp value.
    pub outputs: GainOutputs<TypeReducedOutput>,
}

/// A normalised input with its three sets.
#[derive(Debug, Clone, Copy, PartialEq)]
struct InputVariable {
    scale: f64,
    clamp: Option<(f64, f64)>,
    centres: [f64; SETS],
    /// −1/(2σ²) of each set's lower and upper membership function, so that the hot path
    /// multiplies instead of dividing.
    log_coefficients: [[f64; 2]; SETS],
}

impl InputVariable {
    fn new(config: &InputVariableConfig) -> Self {
        let sets = [config.n, config.z, config.p].map(|s| IntervalType2Gaussian {
            centre: s.centre,
            sigma_lower: s.sigma[0],
            sigma_upper: s.sigma[1],
        });
        let centres = sets.map(|s| s.centre);
        let lowest = centres.iter().copied().fold(f64::INFINITY, f64::min);
        let highest = centres.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Self {
            scale: config.scale,
            clamp: config.clamp.then_some((lowest, highest)),
            centres,
            log_coefficients: sets
                .map(|s| [s.sigma_lower, s.sigma_upper].map(|sigma| -1.0 / (2.0 * sigma * sigma))),
        }
    }

    fn normalise(&self, error: f64) -> f64 {
        let x = error / self.scale;
        match self.clamp {
            // Comparisons rather than f64::max/min, so that a NaN input stays NaN (and falls
            // back) instead of being clamped to a bound.
            Some((lo, _)) if x < lo => lo,
            Some((_, hi)) if x > hi => hi,
            _ => x,
        }
    }

    /// `[ln lower, ln upper]` membership of `x` in N, Z, P, as
    /// [`IntervalType2Gaussian::log_membership`] computes it.
    fn log_memberships(&self, x: f64) -> [[f64; 2]; SETS] {
        std::array::from_fn(|s| {
            let d2 = (x - self.centres[s]) * (x - self.centres[s]);
            self.log_coefficients[s].map(|c| d2 * c)
        })
    }
}

/// An output's rule consequents, sorted once for type reduction.
#[derive(Debug, Clone, Copy, PartialEq)]
struct OutputVariable {
    sets: [[f64; 2]; SETS],
    left: SortedConsequents<RULES>,
    right: SortedConsequents<RULES>,
    midpoints: [f64; RULES],
    /// The M centroid midpoint, returned when nothing fires or the input is not a number.
    fallback: f64,
}

impl OutputVariable {
    fn new(config: &OutputSetsConfig, output: usize) -> Self {
        let sets = config.centroids();
        // Per rule, not per set: rules that share a set are separate terms of the KM sums,
        // which equals summing their firing onto the set.
        let consequent = PAPER_RULES.map(|rule| sets[rule.consequent(output).index()]);
        let [ml, mr] = sets[OutputTerm::M.index()];
        Self {
            sets,
            left: SortedConsequents::new(&consequent.map(|c| c[0])),
            right: SortedConsequents::new(&consequent.map(|c| c[1])),
            midpoints: consequent.map(|[cl, cr]| 0.5 * (cl + cr)),
            fallback: 0.5 * (ml + mr),
        }
    }
}

/// The interval type-2 fuzzy gain scheduler of paper sec. 5.
#[derive(Debug, Clone, PartialEq)]
pub struct It2FuzzyScheduler {
    config: FuzzyConfig,
    inputs: [InputVariable; 2],
    outputs: [OutputVariable; 4],
}

/// The natural logarithms of the nine rules' firing intervals for one input pair. Kept in the
/// log domain because far outside the sets the products underflow while their ratios, which
/// decide the type-reduced interval, are still well defined.
struct LogFiring([[f64; 2]; RULES]);

impl LogFiring {
    /// The firing as defined, products of memberships (which underflow to 0 far out).
    fn absolute(&self) -> [[f64; 2]; RULES] {
        self.0.map(|[lo, up]| [lo.exp(), up.exp()])
    }
}

impl It2FuzzyScheduler {
    pub fn new(config: FuzzyConfig) -> Result<Self, FuzzyConfigError> {
        config.validate()?;
        let outputs = config.outputs.by_index();
        Ok(Self {
            config,
            inputs: [
                InputVariable::new(&config.inputs.e_v),
                InputVariable::new(&config.inputs.e_psi_dot),
            ],
            outputs: std::array::from_fn(|o| OutputVariable::new(outputs[o], o)),
        })
    }

    pub fn config(&self) -> &FuzzyConfig {
        &self.config
    }

    /// The gains returned when no rule fires: each output's M centroid midpoint.
    pub fn fallback_gains(&self) -> ScheduledGains {
        ScheduledGains::from_array(self.outputs.map(|o| o.fallback))
    }

    /// The gains for errors e_v (m/s) and e_ψ̇ (rad/s). Allocation-free and panic-free; a NaN
    /// input (or ±inf without clamping) yields [`fallback_gains`](Self::fallback_gains).
    pub fn schedule(&self, e_v: f64, e_psi_dot: f64) -> ScheduledGains {
        let reduced = self.reduce_all(&self.log_firing(e_v, e_psi_dot));
        ScheduledGains::from_array(reduced.map(|o| o.y))
    }

    /// [`schedule`](Self::schedule) with its intermediate results.
    pub fn evaluate_detailed(&self, e_v: f64, e_psi_dot: f64) -> FuzzyEvaluation {
        let log_firing = self.log_firing(e_v, e_psi_dot);
        FuzzyEvaluation {
            firing: log_firing.absolute(),
            consequents: GainOutputs::from_array(self.outputs.map(|o| o.sets)),
            outputs: GainOutputs::from_array(self.reduce_all(&log_firing)),
        }
    }

    /// Product t-norm in the log domain: ln f = ln μ_e_v + ln μ_e_ψ̇, for lower and upper.
    fn log_firing(&self, e_v: f64, e_psi_dot: f64) -> LogFiring {
        let v = self.inputs[0].log_memberships(self.inputs[0].normalise(e_v));
        let psi = self.inputs[1].log_memberships(self.inputs[1].normalise(e_psi_dot));
        LogFiring(PAPER_RULES.map(|rule| {
            let (a, b) = (v[rule.e_v.index()], psi[rule.e_psi_dot.index()]);
            [a[0] + b[0], a[1] + b[1]]
        }))
    }

    fn reduce_all(&self, log_firing: &LogFiring) -> [TypeReducedOutput; 4] {
        let firing = PreparedFiring::new(&log_firing.0);
        let method = self.config.type_reduction;
        // A loop over references: mapping the outputs by value would copy them each call.
        let mut reduced = [TypeReducedOutput::crisp(0.0); 4];
        for (slot, o) in reduced.iter_mut().zip(&self.outputs) {
            let y = firing
                .as_ref()
                .and_then(|f| method.reduce_prepared(f, &o.left, &o.right, &o.midpoints));
            *slot = y.unwrap_or(TypeReducedOutput::crisp(o.fallback));
        }
        reduced
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The exact definition, by enumeration: a linear-fractional function of w on the box
    /// Π [f_l,i, f_u,i] attains its extrema at vertices, so y_l and y_r are the min and max of
    /// the weighted average over all 2^N choices of lower/upper firing per rule.
    fn brute_force<const N: usize>(
        firing: &[[f64; 2]; N],
        centroids: &[[f64; 2]; N],
    ) -> Option<(f64, f64)> {
        let mut yl = f64::INFINITY;
        let mut yr = f64::NEG_INFINITY;
        for mask in 0u32..(1 << N) {
            let w: [f64; N] = std::array::from_fn(|i| firing[i][((mask >> i) & 1) as usize]);
            let den: f64 = w.iter().sum();
            if den <= 0.0 {
                continue;
            }
            let l: f64 = (0..N).map(|i| centroids[i][0] * w[i]).sum::<f64>() / den;
            let r: f64 = (0..N).map(|i| centroids[i][1] * w[i]).sum::<f64>() / den;
            yl = yl.min(l);
            yr = yr.max(r);
        }
        yl.is_finite().then_some((yl, yr))
    }

    /// [`brute_force`] from log firing: each vertex's weights are shifted by their maximum, so
    /// the result is exact however small the firing.
    fn brute_force_log<const N: usize>(
        log_firing: &[[f64; 2]; N],
        centroids: &[[f64; 2]; N],
    ) -> Option<(f64, f64)> {
        let mut yl = f64::INFINITY;
        let mut yr = f64::NEG_INFINITY;
        for mask in 0u32..(1 << N) {
            let lw: [f64; N] = std::array::from_fn(|i| log_firing[i][((mask >> i) & 1) as usize]);
            let m = lw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if m == f64::NEG_INFINITY {
                continue;
            }
            let w = lw.map(|l| (l - m).exp());
            let den: f64 = w.iter().sum();
            let l: f64 = (0..N).map(|i| centroids[i][0] * w[i]).sum::<f64>() / den;
            let r: f64 = (0..N).map(|i| centroids[i][1] * w[i]).sum::<f64>() / den;
            yl = yl.min(l);
            yr = yr.max(r);
        }
        yl.is_finite().then_some((yl, yr))
    }

    /// ln(Σ exp(a_i)), for summing firing in the log domain.
    fn log_sum_exp(a: &[f64]) -> f64 {
        let m = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if m == f64::NEG_INFINITY {
            return m;
        }
        m + a.iter().map(|v| (v - m).exp()).sum::<f64>().ln()
    }

    /// Random firing intervals with the corner cases KM implementations get wrong: zero lower
    /// firing, zero upper firing, degenerate intervals, shared centroids.
    fn random_case<const N: usize>(
        rng: &mut ChaCha8Rng,
        scale: f64,
    ) -> ([[f64; 2]; N], [[f64; 2]; N]) {
        let firing = std::array::from_fn(|_| {
            let u: f64 = rng.gen();
            let l: f64 = rng.gen::<f64>() * u;
            match rng.gen_range(0..10) {
                0 => [0.0, u],
                1 => [0.0, 0.0],
                2 => [u, u],
                _ => [l, u],
            }
        });
        let mut centroids: [[f64; 2]; N] = std::array::from_fn(|_| {
            let a = rng.gen::<f64>() * scale;
            let b = a + rng.gen::<f64>() * scale * 0.2;
            [a, b]
        });
        if N > 1 && rng.gen_bool(0.3) {
            centroids[N - 1] = centroids[0];
        }
        (firing, centroids)
    }

    fn assert_close(a: f64, b: f64, tol: f64, what: &str) {
        assert!(
            (a - b).abs() <= tol,
            "{what}: {a} vs {b} (diff {:e})",
            a - b
        );
    }

    fn check_reducers_against_brute_force<const N: usize>(cases: usize, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for case in 0..cases {
            let scale = if case % 2 == 0 { 1.0 } else { 500.0 };
            let tol = 1e-12 * scale;
            let (firing, centroids) = random_case::<N>(&mut rng, scale);
            let exact = brute_force(&firing, &centroids);
            let km = TypeReduction::KarnikMendel.reduce(&firing, &centroids);
            let eiasc = TypeReduction::Eiasc.reduce(&firing, &centroids);
            match exact {
                None => {
                    assert_eq!(km, None, "case {case}");
                    assert_eq!(eiasc, None, "case {case}");
                }
                Some((yl, yr)) => {
                    let (km, eiasc) = (km.unwrap(), eiasc.unwrap());
                    let what = format!("N={N} case {case}");
                    assert_close(km.yl, yl, tol, &format!("{what} KM y_l"));
                    assert_close(km.yr, yr, tol, &format!("{what} KM y_r"));
                    assert_close(eiasc.yl, km.yl, tol, &format!("{what} EIASC y_l"));
                    assert_close(eiasc.yr, km.yr, tol, &format!("{what} EIASC y_r"));
                    assert_eq!(km.y, 0.5 * (km.yl + km.yr));
                }
            }
        }
    }

    #[test]
    fn karnik_mendel_and_eiasc_equal_the_exact_centroid_on_random_rule_bases() {
        check_reducers_against_brute_force::<9>(1000, 1);
        check_reducers_against_brute_force::<1>(200, 2);
        check_reducers_against_brute_force::<2>(200, 3);
        check_reducers_against_brute_force::<3>(200, 4);
        check_reducers_against_brute_force::<6>(200, 5);
    }

    #[test]
    fn nie_tan_is_its_closed_form_and_all_methods_agree_on_type_1_sets() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..200 {
            let (firing, centroids) = random_case::<9>(&mut rng, 10.0);
            let Some(nt) = TypeReduction::NieTan.reduce(&firing, &centroids) else {
                assert!(firing.iter().all(|f| f[1] == 0.0));
                continue;
            };
            let num: f64 = (0..9)
                .map(|i| (centroids[i][0] + centroids[i][1]) / 2.0 * (firing[i][0] + firing[i][1]))
                .sum();
            let den: f64 = firing.iter().map(|f| f[0] + f[1]).sum();
            assert_close(nt.y, num / den, 1e-12, "Nie–Tan");
            assert_eq!((nt.yl, nt.yr), (nt.y, nt.y));

            // Type-1 firing and crisp centroids: every method is the plain weighted average.
            let crisp_firing = firing.map(|f| [f[1], f[1]]);
            let crisp_centroids = centroids.map(|c| [c[0], c[0]]);
            let num: f64 = (0..9)
                .map(|i| crisp_centroids[i][0] * crisp_firing[i][1])
                .sum();
            let den: f64 = crisp_firing.iter().map(|f| f[1]).sum();
            for method in [
                TypeReduction::KarnikMendel,
                TypeReduction::Eiasc,
                TypeReduction::NieTan,
            ] {
                let out = method.reduce(&crisp_firing, &crisp_centroids).unwrap();
                assert_close(out.yl, num / den, 1e-12, "type-1 y_l");
                assert_close(out.yr, num / den, 1e-12, "type-1 y_r");
            }
        }
    }

    #[test]
    fn reducers_refuse_invalid_or_empty_rule_bases() {
        let centroids = [[1.0, 2.0], [3.0, 4.0]];
        for method in [
            TypeReduction::KarnikMendel,
            TypeReduction::Eiasc,
            TypeReduction::NieTan,
        ] {
            assert_eq!(method.reduce(&[[0.0, 0.0], [0.0, 0.0]], &centroids), None);
            assert_eq!(method.reduce(&[[0.5, 0.4], [0.1, 0.2]], &centroids), None);
            assert_eq!(
                method.reduce(&[[f64::NAN, 0.4], [0.1, 0.2]], &centroids),
                None
            );
            assert_eq!(method.reduce(&[[-0.1, 0.4], [0.1, 0.2]], &centroids), None);
            assert_eq!(
                method.reduce(&[[0.1, 0.4], [0.1, 0.2]], &[[2.0, 1.0], [3.0, 4.0]]),
                None
            );
            assert!(method
                .reduce(&[[0.0, 0.0], [0.0, 0.2]], &centroids)
                .is_some());
        }
        // A single firing rule is its own centroid.
        for method in [TypeReduction::KarnikMendel, TypeReduction::Eiasc] {
            let out = method
                .reduce(&[[0.0, 0.0], [0.0, 0.2]], &centroids)
                .unwrap();
            assert_close(out.yl, 3.0, 1e-15, "y_l");
            assert_close(out.yr, 4.0, 1e-15, "y_r");
        }
    }

    #[test]
    fn worked_case_ev_0_3_epsi_minus_0_2_matches_a_hand_computation() {
        let scheduler = It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap();
        let (e_v, e_psi) = (0.3, -0.2);

        // Memberships [lower (σ = 0.4), upper (σ = 0.6)] of e_v = 0.3 and e_ψ̇ = −0.2.
        let v_n = [
            (-(0.3f64 + 1.0).powi(2) / (2.0 * 0.4 * 0.4)).exp(),
            (-(0.3f64 + 1.0).powi(2) / (2.0 * 0.6 * 0.6)).exp(),
        ];
        let v_z = [
            (-(0.3f64).powi(2) / (2.0 * 0.4 * 0.4)).exp(),
            (-(0.3f64).powi(2) / (2.0 * 0.6 * 0.6)).exp(),
        ];
        let v_p = [
            (-(0.3f64 - 1.0).powi(2) / (2.0 * 0.4 * 0.4)).exp(),
            (-(0.3f64 - 1.0).powi(2) / (2.0 * 0.6 * 0.6)).exp(),
        ];
        let p_n = [
            (-(-0.2f64 + 1.0).powi(2) / (2.0 * 0.4 * 0.4)).exp(),
            (-(-0.2f64 + 1.0).powi(2) / (2.0 * 0.6 * 0.6)).exp(),
        ];
        let p_z = [
            (-(-0.2f64).powi(2) / (2.0 * 0.4 * 0.4)).exp(),
            (-(-0.2f64).powi(2) / (2.0 * 0.6 * 0.6)).exp(),
        ];
        let p_p = [
            (-(-0.2f64 - 1.0).powi(2) / (2.0 * 0.4 * 0.4)).exp(),
            (-(-0.2f64 - 1.0).powi(2) / (2.0 * 0.6 * 0.6)).exp(),
        ];
        // Rough magnitudes, to catch a slip in the formulas above.
        assert_close(v_z[0], 0.7548, 1e-4, "lower Z(e_v)");
        assert_close(v_p[1], 0.5063, 1e-4, "upper P(e_v)");
        assert_close(p_n[0], 0.1353, 1e-4, "lower N(e_psi)");

        // Rules in the paper's order: (N,N), (N,Z), (N,P), (Z,N), …, (P,P).
        let f = |a: [f64; 2], b: [f64; 2]| [a[0] * b[0], a[1] * b[1]];
        let firing = [
            f(v_n, p_n),
            f(v_n, p_z),
            f(v_n, p_p),
            f(v_z, p_n),
            f(v_z, p_z),
            f(v_z, p_p),
            f(v_p, p_n),
            f(v_p, p_z),
            f(v_p, p_p),
        ];
        let detailed = scheduler.evaluate_detailed(e_v, e_psi);
        for (rule, (got, want)) in detailed.firing.iter().zip(&firing).enumerate() {
            assert_close(got[0], want[0], 1e-15, &format!("rule {rule} lower firing"));
            assert_close(got[1], want[1], 1e-15, &format!("rule {rule} upper firing"));
        }

        // Consequents: k1 and T1 by the e_v term, k2 and T2 by the e_ψ̇ term.
        let (ks, km, kb) = ([300.0, 320.0], [390.0, 410.0], [480.0, 500.0]);
        let (ts, tm, tb) = ([0.002, 0.003], [0.0095, 0.0105], [0.018, 0.020]);
        let by_v = |s, m, b| [s, s, s, m, m, m, b, b, b];
        let by_psi = |s, m, b| [s, m, b, s, m, b, s, m, b];
        let expected = [
            brute_force(&firing, &by_v(ks, km, kb)).unwrap(),
            brute_force(&firing, &by_psi(ks, km, kb)).unwrap(),
            brute_force(&firing, &by_v(ts, tm, tb)).unwrap(),
            brute_force(&firing, &by_psi(ts, tm, tb)).unwrap(),
        ]
        .map(|(yl, yr)| (yl + yr) / 2.0);

        let gains = scheduler.schedule(e_v, e_psi);
        let names = ["k1", "k2", "t1", "t2"];
        for ((name, got), want) in names.iter().zip(gains.to_array()).zip(expected) {
            assert_close(got, want, 1e-12 * want, name);
        }
        let outputs = [
            detailed.outputs.k1,
            detailed.outputs.k2,
            detailed.outputs.t1,
            detailed.outputs.t2,
        ];
        assert_eq!(outputs.map(|o| o.y), gains.to_array());

        // e_v > 0 pulls k1 and T1 from M towards B; e_ψ̇ < 0 pulls k2 and T2 towards S.
        assert!(400.0 < gains.k1 && gains.k1 < 490.0, "k1 = {}", gains.k1);
        assert!(310.0 < gains.k2 && gains.k2 < 400.0, "k2 = {}", gains.k2);
        assert!(gains.t1 > scheduler.schedule(0.0, e_psi).t1);
        assert!(gains.t2 < scheduler.schedule(e_v, 0.0).t2);
    }

    #[test]
    fn zero_errors_give_the_mean_centroids_of_symmetric_sets() {
        let scheduler = It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap();
        let g = scheduler.schedule(0.0, 0.0);
        // The default k sets are symmetric about M (300/390/480 and 320/410/500).
        assert_close(g.k1, 400.0, 1e-9, "k1");
        assert_close(g.k2, 400.0, 1e-9, "k2");

        // The default T sets are not symmetric about M (B − M ≠ M − S at both ends), so T(0, 0)
        // is not 0.01; with sets mirrored about 0.01 it is.
        let mut config = FuzzyConfig::default();
        let symmetric = OutputSetsConfig {
            s: [0.002, 0.003],
            m: [0.0095, 0.0105],
            b: [0.017, 0.018],
        };
        config.outputs.t1 = symmetric;
        config.outputs.t2 = symmetric;
        for method in [
            TypeReduction::KarnikMendel,
            TypeReduction::Eiasc,
            TypeReduction::NieTan,
        ] {
            config.type_reduction = method;
            let g = It2FuzzyScheduler::new(config).unwrap().schedule(0.0, 0.0);
            assert_close(g.k1, 400.0, 1e-9, "k1");
            assert_close(g.t1, 0.01, 1e-9, "t1");
            assert_close(g.t2, 0.01, 1e-9, "t2");
        }

        // With the default sets B lies farther from M than S does, which lifts T(0, 0) above
        // 0.01 (its exact value is checked against enumeration in the random-config test).
        assert!(g.t1 > 0.01 && g.t1 < 0.0105, "default T(0, 0) = {}", g.t1);
        assert_eq!(g.t1, g.t2);
    }

    #[test]
    fn schedule_equals_the_exact_centroid_for_random_inputs_and_configs() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for case in 0..300 {
            let mut config = FuzzyConfig::default();
            let interval = |rng: &mut ChaCha8Rng, lo: f64, hi: f64| {
                let a = rng.gen_range(lo..hi);
                [a, a + rng.gen_range(0.0..(hi - lo) * 0.1)]
            };
            for sets in [
                &mut config.outputs.k1,
                &mut config.outputs.k2,
                &mut config.outputs.t1,
                &mut config.outputs.t2,
            ] {
                // Unordered and overlapping on purpose: the sort must cope.
                sets.s = interval(&mut rng, 1.0, 500.0);
                sets.m = interval(&mut rng, 1.0, 500.0);
                sets.b = interval(&mut rng, 1.0, 500.0);
            }
            for input in [&mut config.inputs.e_v, &mut config.inputs.e_psi_dot] {
                input.scale = rng.gen_range(0.1..3.0);
                for set in [&mut input.n, &mut input.z, &mut input.p] {
                    set.centre = rng.gen_range(-1.5..1.5);
                    let lower = rng.gen_range(0.1..1.0);
                    set.sigma = [lower, lower * rng.gen_range(1.0..2.0)];
                }
            }
            config.type_reduction = if case % 2 == 0 {
                TypeReduction::KarnikMendel
            } else {
                TypeReduction::Eiasc
            };
            let scheduler = It2FuzzyScheduler::new(config).unwrap();
            let (e_v, e_psi) = (rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0));
            // Narrow sets and small scales put some inputs far out, where only the log-domain
            // reference is exact.
            let log_firing = scheduler.log_firing(e_v, e_psi).0;
            let gains = scheduler.schedule(e_v, e_psi);
            let sets = [
                config.outputs.k1,
                config.outputs.k2,
                config.outputs.t1,
                config.outputs.t2,
            ];
            for (o, sets) in sets.iter().enumerate() {
                let c = sets.centroids();
                let per_rule = PAPER_RULES.map(|r| c[r.consequent(o).index()]);
                let (yl, yr) = brute_force_log(&log_firing, &per_rule).unwrap();
                let got = gains.to_array()[o];
                let what = format!("case {case} output {o}");
                assert_close(got, (yl + yr) / 2.0, 1e-12 * got, &what);

                // The same rule base seen as three sets with summed firing.
                let summed: [[f64; 2]; SETS] = std::array::from_fn(|set| {
                    let of_set = |end: usize| {
                        let logs: Vec<f64> = PAPER_RULES
                            .iter()
                            .zip(&log_firing)
                            .filter(|(rule, _)| rule.consequent(o).index() == set)
                            .map(|(_, f)| f[end])
                            .collect();
                        log_sum_exp(&logs)
                    };
                    [of_set(0), of_set(1)]
                });
                let left = SortedConsequents::new(&c.map(|c| c[0]));
                let right = SortedConsequents::new(&c.map(|c| c[1]));
                let midpoints = c.map(|[cl, cr]| 0.5 * (cl + cr));
                let by_set = config
                    .type_reduction
                    .reduce_prepared(
                        &PreparedFiring::new(&summed).unwrap(),
                        &left,
                        &right,
                        &midpoints,
                    )
                    .unwrap();
                assert_close(got, by_set.y, 1e-12 * got, &format!("{what} per-set view"));
            }
        }
    }

    #[test]
    fn far_out_the_interval_widens_to_all_sets_and_stays_exact() {
        let scheduler = It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap();
        let sets = [
            OutputSetsConfig::K_DEFAULT,
            OutputSetsConfig::K_DEFAULT,
            OutputSetsConfig::T_DEFAULT,
            OutputSetsConfig::T_DEFAULT,
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for case in 0..1000 {
            // Up to 1000 normalised units: beyond about 19 the linear products underflow.
            let spread = [3.0, 30.0, 1000.0][case % 3];
            let e_v = rng.gen_range(-spread..spread);
            let e_psi = rng.gen_range(-spread..spread);
            let g = scheduler.schedule(e_v, e_psi).to_array();
            let log_firing = scheduler.log_firing(e_v, e_psi).0;
            for (o, sets) in sets.iter().enumerate() {
                let c = sets.centroids();
                let per_rule = PAPER_RULES.map(|r| c[r.consequent(o).index()]);
                let (yl, yr) = brute_force_log(&log_firing, &per_rule).unwrap();
                let what = format!("output {o} at ({e_v}, {e_psi})");
                assert_close(g[o], (yl + yr) / 2.0, 1e-12 * g[o], &what);
                assert!(c[0][0] <= g[o] && g[o] <= c[2][1], "{what}: {}", g[o]);
            }
        }
        // The lower memberships decay faster than the upper ones, so far from every centre each
        // rule's lower firing is negligible next to any upper firing: y_l puts all weight on the
        // smallest centroid and y_r on the largest, whatever the direction of the error.
        for (e_v, e_psi) in [(1e3, 0.0), (-1e3, 1e3), (0.0, -500.0)] {
            let g = scheduler.schedule(e_v, e_psi);
            assert_close(g.k1, (300.0 + 500.0) / 2.0, 1e-9, "k1 far out");
            assert_close(g.k2, (300.0 + 500.0) / 2.0, 1e-9, "k2 far out");
            assert_close(g.t1, (0.002 + 0.020) / 2.0, 1e-12, "t1 far out");
            assert_close(g.t2, (0.002 + 0.020) / 2.0, 1e-12, "t2 far out");
        }
    }

    #[test]
    fn reduction_stays_exact_when_firing_spans_hundreds_of_orders_of_magnitude() {
        const CASES: usize = 3000;
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for case in 0..CASES {
            // Spreads of e^60 and e^300 stay on the linear path, where one weight can still
            // dominate by more than 2^53; e^3000 goes to the log domain.
            let spread = [60.0, 300.0, 3000.0][case % 3];
            let log_firing: [[f64; 2]; 9] = std::array::from_fn(|_| {
                let up = -rng.gen_range(0.0..spread);
                match rng.gen_range(0..8) {
                    0 => [f64::NEG_INFINITY, up],
                    1 => [up, up],
                    _ => [up - rng.gen_range(0.0..spread), up],
                }
            });
            let scale = if case % 2 == 0 { 1.0 } else { 500.0 };
            let (_, centroids) = random_case::<9>(&mut rng, scale);
            let left = SortedConsequents::new(&centroids.map(|c| c[0]));
            let right = SortedConsequents::new(&centroids.map(|c| c[1]));
            let midpoints = centroids.map(|[cl, cr]| 0.5 * (cl + cr));
            let (yl, yr) = brute_force_log(&log_firing, &centroids).unwrap();
            for method in [TypeReduction::KarnikMendel, TypeReduction::Eiasc] {
                let out = method
                    .reduce_prepared(
                        &PreparedFiring::new(&log_firing).unwrap(),
                        &left,
                        &right,
                        &midpoints,
                    )
                    .unwrap();
                assert_close(
                    out.yl,
                    yl,
                    1e-12 * scale,
                    &format!("{method:?} y_l case {case}"),
                );
                assert_close(
                    out.yr,
                    yr,
                    1e-12 * scale,
                    &format!("{method:?} y_r case {case}"),
                );
            }
        }
    }

    #[test]
    fn non_numbers_fall_back_to_the_mean_sets_and_clamping_saturates() {
        let scheduler = It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap();
        let fallback = ScheduledGains {
            k1: 400.0,
            k2: 400.0,
            t1: 0.01,
            t2: 0.01,
        };
        assert_eq!(scheduler.fallback_gains(), fallback);
        assert_eq!(scheduler.schedule(f64::NAN, 0.0), fallback);
        assert_eq!(scheduler.schedule(0.0, f64::INFINITY), fallback);
        let detailed = scheduler.evaluate_detailed(f64::NAN, 0.0);
        assert_eq!(detailed.outputs.k1, TypeReducedOutput::crisp(400.0));

        let mut config = FuzzyConfig::default();
        config.inputs.e_v.clamp = true;
        config.inputs.e_v.scale = 2.0;
        let clamped = It2FuzzyScheduler::new(config).unwrap();
        // Normalised e_v = 5/2 clamps to the P centre, 1, as does +inf.
        assert_eq!(clamped.schedule(5.0, 0.3), scheduler.schedule(1.0, 0.3));
        assert_eq!(
            clamped.schedule(f64::INFINITY, 0.3),
            scheduler.schedule(1.0, 0.3)
        );
        assert_eq!(clamped.schedule(1.0, 0.3), scheduler.schedule(0.5, 0.3));
    }

    #[test]
    fn config_defaults_round_trip_and_partial_files_keep_defaults() {
        let default = FuzzyConfig::default();
        let text = toml::to_string(&default).unwrap();
        assert_eq!(FuzzyConfig::from_toml_str(&text).unwrap(), default);
        assert_eq!(FuzzyConfig::from_toml_str("").unwrap(), default);

        let config = FuzzyConfig::from_toml_str(
            r#"
            type_reduction = "nie-tan"
            [inputs.e_psi_dot]
            scale = 2
            P = { centre = 1.2, sigma = [0.3, 0.5] }
            [outputs.t2]
            S = [0.001, 0.002]
            M = [0.01, 0.01]
            B = [0.05, 0.06]
            "#,
        )
        .unwrap();
        assert_eq!(config.type_reduction, TypeReduction::NieTan);
        assert_eq!(config.inputs.e_psi_dot.scale, 2.0);
        assert_eq!(config.inputs.e_psi_dot.p.sigma, [0.3, 0.5]);
        assert_eq!(config.inputs.e_psi_dot.n, default.inputs.e_psi_dot.n);
        assert_eq!(config.inputs.e_v, default.inputs.e_v);
        assert_eq!(config.outputs.t2.m, [0.01, 0.01]);
        assert_eq!(config.outputs.t1, OutputSetsConfig::T_DEFAULT);
        assert_eq!(config.outputs.k1, OutputSetsConfig::K_DEFAULT);
        for (name, method) in [
            ("km", TypeReduction::KarnikMendel),
            ("eiasc", TypeReduction::Eiasc),
            ("nie-tan", TypeReduction::NieTan),
        ] {
            let text = format!("type_reduction = \"{name}\"");
            assert_eq!(
                FuzzyConfig::from_toml_str(&text).unwrap().type_reduction,
                method
            );
        }
    }

    fn invalid_field(text: &str) -> String {
        let err = FuzzyConfig::from_toml_str(text).unwrap_err();
        let field = err.field().unwrap_or_else(|| panic!("{err}")).to_string();
        assert!(err.to_string().starts_with(&format!("{field}: ")));
        field
    }

    #[test]
    fn config_errors_name_the_field() {
        assert_eq!(
            invalid_field("[outputs.t1]\nS = [0.003, 0.002]\nM = [0.01, 0.01]\nB = [0.02, 0.02]"),
            "outputs.t1.S"
        );
        let err = FuzzyConfig::from_toml_str(
            "[outputs.t1]\nS = [0.003, 0.002]\nM = [0.01, 0.01]\nB = [0.02, 0.02]",
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "outputs.t1.S: c_l must be <= c_r");
        assert_eq!(
            invalid_field("[outputs.k2]\nS = [300, 320]\nM = [0, 410]\nB = [480, 500]"),
            "outputs.k2.M[0]"
        );
        assert_eq!(
            invalid_field("[outputs.k1]\nS = [300, 320]\nM = [390, 410]\nB = [480, inf]"),
            "outputs.k1.B[1]"
        );
        assert_eq!(
            invalid_field("[outputs.t2]\nS = [nan, 0.003]\nM = [0.01, 0.01]\nB = [0.02, 0.02]"),
            "outputs.t2.S[0]"
        );
        assert_eq!(invalid_field("[inputs.e_v]\nscale = 0"), "inputs.e_v.scale");
        assert_eq!(
            invalid_field("[inputs.e_psi_dot]\nscale = -1"),
            "inputs.e_psi_dot.scale"
        );
        assert_eq!(
            invalid_field("[inputs.e_v]\nZ = { centre = 0, sigma = [0.0, 0.6] }"),
            "inputs.e_v.Z.sigma[0]"
        );
        assert_eq!(
            invalid_field("[inputs.e_v]\nN = { centre = -1, sigma = [0.4, nan] }"),
            "inputs.e_v.N.sigma[1]"
        );
        assert_eq!(
            invalid_field("[inputs.e_psi_dot]\nP = { centre = 1, sigma = [0.6, 0.4] }"),
            "inputs.e_psi_dot.P.sigma"
        );
        assert_eq!(
            invalid_field("[inputs.e_psi_dot]\nP = { centre = inf, sigma = [0.4, 0.6] }"),
            "inputs.e_psi_dot.P.centre"
        );

        // A bad number is named to the element, with its value.
        let err = FuzzyConfig::from_toml_str(
            "[outputs.t2]\nS = [0.002, 0.003]\nM = [0.0095, nan]\nB = [0.02, 0.02]",
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "outputs.t2.M[1]: is NaN; it must be a finite number > 0"
        );
        let err = FuzzyConfig::from_toml_str("[inputs.e_v]\nscale = -2").unwrap_err();
        assert_eq!(err.to_string(), "inputs.e_v.scale: is -2; it must be > 0");

        // Schema errors come from toml, whose message names the key.
        let err = FuzzyConfig::from_toml_str("[inputs.e_v]\nscael = 1").unwrap_err();
        assert!(matches!(err, FuzzyConfigError::Toml(_)));
        assert!(err.to_string().contains("scael"), "{err}");
        let err = FuzzyConfig::from_toml_str("type_reduction = \"ekm\"").unwrap_err();
        assert!(err.to_string().contains("ekm"), "{err}");
        let err = FuzzyConfig::from_toml_str("[outputs.k1]\nS = [1, 2]").unwrap_err();
        assert!(err.to_string().contains("missing field `M`"), "{err}");

        // The scheduler validates too, for configs built in code.
        let mut config = FuzzyConfig::default();
        config.outputs.k1.s = [-1.0, 2.0];
        let err = It2FuzzyScheduler::new(config).unwrap_err();
        assert_eq!(err.field(), Some("outputs.k1.S[0]"));
    }

    #[test]
    fn evaluation_serialises_with_the_documented_fields() {
        let scheduler = It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap();
        let detailed = scheduler.evaluate_detailed(0.3, -0.2);
        assert_eq!(
            detailed.consequents.t1,
            OutputSetsConfig::T_DEFAULT.centroids()
        );
        let text = toml::to_string(&detailed).unwrap();
        for key in [
            "firing",
            "consequents",
            "outputs",
            "k1",
            "t2",
            "yl",
            "yr",
            "y =",
        ] {
            assert!(text.contains(key), "{key} missing from\n{text}");
        }
    }

    mod allocations {
        use std::alloc::{GlobalAlloc, Layout, System};
        use std::cell::Cell;

        thread_local! {
            static COUNT: Cell<usize> = const { Cell::new(0) };
        }

        /// Counts the allocations of the current thread, so tests running in parallel do not
        /// disturb each other.
        pub struct CountingAllocator;

        // SAFETY: forwards every call to the system allocator unchanged.
        unsafe impl GlobalAlloc for CountingAllocator {
            unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
                COUNT.with(|c| c.set(c.get() + 1));
                System.alloc(layout)
            }
            unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
                COUNT.with(|c| c.set(c.get() + 1));
                System.alloc_zeroed(layout)
            }
            unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
                COUNT.with(|c| c.set(c.get() + 1));
                System.realloc(ptr, layout, new_size)
            }
            unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
                System.dealloc(ptr, layout)
            }
        }

        #[global_allocator]
        static ALLOCATOR: CountingAllocator = CountingAllocator;

        pub fn count() -> usize {
            COUNT.with(Cell::get)
        }
    }

    #[test]
    fn schedule_does_not_allocate() {
        for method in [
            TypeReduction::KarnikMendel,
            TypeReduction::Eiasc,
            TypeReduction::NieTan,
        ] {
            let config = FuzzyConfig {
                type_reduction: method,
                ..FuzzyConfig::default()
            };
            let scheduler = It2FuzzyScheduler::new(config).unwrap();
            let inputs: Vec<(f64, f64)> = (0..200)
                .map(|i| (i as f64 * 0.05 - 5.0, 3.0 - i as f64 * 0.03))
                .chain([(f64::NAN, 0.0), (1e6, -1e6)])
                .collect();
            let before = allocations::count();
            let mut sum = 0.0;
            for &(e_v, e_psi) in &inputs {
                sum += scheduler.schedule(e_v, e_psi).k1;
            }
            assert_eq!(allocations::count(), before, "{method:?} allocated");
            assert!(sum > 0.0);
        }
    }
}
