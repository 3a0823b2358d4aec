//! The fuzzification of the inputs (paper sec. 5): the linguistic terms, the interval type-2
//! Gaussian sets with uncertain standard deviation, and each input normalised and fuzzified by
//! its sets N, Z, P.

use serde::{Deserialize, Serialize};

/// Sets per input and per output variable.
pub const SETS: usize = 3;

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

/// An interval type-2 Gaussian set with uncertain standard deviation and height 1: the lower
/// membership function has σ_lower, the upper one σ_upper ≥ σ_lower, so lower ≤ upper everywhere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntervalType2Gaussian {
    pub centre: f64,
    pub sigma_lower: f64,
    pub sigma_upper: f64,
}

impl IntervalType2Gaussian {
    /// `[ln lower, ln upper]` membership of `x`, where the membership is exp(−(x − c)²/(2σ²))
    /// with σ_lower and σ_upper: −(x − c)²/(2σ²). Finite for any finite `x` whose square does
    /// not overflow, where the membership itself may underflow.
    pub fn log_membership(&self, x: f64) -> [f64; 2] {
        let d2 = (x - self.centre) * (x - self.centre);
        [
            -d2 / (2.0 * self.sigma_lower * self.sigma_lower),
            -d2 / (2.0 * self.sigma_upper * self.sigma_upper),
        ]
    }
}

/// A normalised input with its three sets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct InputVariable {
    scale: f64,
    clamp: Option<(f64, f64)>,
    centres: [f64; SETS],
    /// −1/(2σ²) of each set's lower and upper membership function, so that the hot path
    /// multiplies instead of dividing.
    log_coefficients: [[f64; 2]; SETS],
}

impl InputVariable {
    /// An error divided by `scale` and judged by the sets N, Z, P; with `clamp`, the
    /// normalised error is held within the outer centres.
    pub(super) fn new(scale: f64, clamp: bool, sets: [IntervalType2Gaussian; SETS]) -> Self {
        let centres = sets.map(|s| s.centre);
        let lowest = centres.iter().copied().fold(f64::INFINITY, f64::min);
        let highest = centres.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Self {
            scale,
            clamp: clamp.then_some((lowest, highest)),
            centres,
            log_coefficients: sets
                .map(|s| [s.sigma_lower, s.sigma_upper].map(|sigma| -1.0 / (2.0 * sigma * sigma))),
        }
    }

    pub(super) fn normalise(&self, error: f64) -> f64 {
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
    pub(super) fn log_memberships(&self, x: f64) -> [[f64; 2]; SETS] {
        std::array::from_fn(|s| {
            let d2 = (x - self.centres[s]) * (x - self.centres[s]);
            self.log_coefficients[s].map(|c| d2 * c)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::config::InputVariableConfig;

    #[test]
    fn memberships_are_the_gaussians_with_the_lower_inside_the_upper() {
        let config = InputVariableConfig::default();
        let input = config.input_variable();
        for i in 0..=80 {
            let x = -4.0 + 0.1 * f64::from(i);
            let got = input.log_memberships(x);
            for (term, set) in InputTerm::ALL
                .into_iter()
                .zip([config.n, config.z, config.p])
            {
                let gaussian = IntervalType2Gaussian {
                    centre: set.centre,
                    sigma_lower: set.sigma[0],
                    sigma_upper: set.sigma[1],
                };
                let [lower, upper] = got[term.index()];
                let want = gaussian.log_membership(x);
                let what = format!("{term:?} at {x}");
                assert!(
                    (lower - want[0]).abs() <= 1e-15 * want[0].abs(),
                    "{what} lower"
                );
                assert!(
                    (upper - want[1]).abs() <= 1e-15 * want[1].abs(),
                    "{what} upper"
                );
                assert!(lower <= upper, "{what}: {lower} > {upper}");
                let by_hand = (-(x - set.centre).powi(2) / (2.0 * 0.6 * 0.6)).exp();
                assert!((upper.exp() - by_hand).abs() <= 1e-15, "{what} exp");
            }
        }
        // Height 1 at the centre.
        assert_eq!(input.log_memberships(1.0)[InputTerm::P.index()], [0.0, 0.0]);
    }

    #[test]
    fn inputs_are_divided_by_the_scale_and_clamped_only_on_request() {
        let mut config = InputVariableConfig {
            scale: 2.0,
            ..InputVariableConfig::default()
        };
        let free = config.input_variable();
        assert_eq!(free.normalise(5.0), 2.5);
        assert_eq!(free.normalise(-5.0), -2.5);
        assert_eq!(free.normalise(f64::INFINITY), f64::INFINITY);
        config.clamp = true;
        let clamped = config.input_variable();
        assert_eq!(clamped.normalise(5.0), 1.0);
        assert_eq!(clamped.normalise(f64::NEG_INFINITY), -1.0);
        assert_eq!(clamped.normalise(1.0), 0.5);
        assert!(clamped.normalise(f64::NAN).is_nan());
    }
}
