//! The unimodal reference functions F1–F7 of the GWO paper (Mirjalili et al. 2014, Table 1),
//! used to check the optimiser: 30 dimensions, minimum 0 (F7: 0 plus noise in [0, 1)).
//!
//! F6 follows the authors' code (`Get_Functions_details.m`), because that is what the paper's
//! Table 2 results come from; the floored step function that Table 1 prints is `f6-step`.

use crate::gwo::{Bounds, Objective};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The dimension of the GWO paper's experiments.
pub const DIMENSION: usize = 30;

/// F1: sphere, Σ x_i².
pub fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

/// F2: Schwefel 2.22, Σ |x_i| + Π |x_i|.
pub fn schwefel_2_22(x: &[f64]) -> f64 {
    x.iter().map(|v| v.abs()).sum::<f64>() + x.iter().map(|v| v.abs()).product::<f64>()
}

/// F3: Schwefel 1.2, Σ_i (Σ_{j≤i} x_j)².
pub fn schwefel_1_2(x: &[f64]) -> f64 {
    x.iter()
        .scan(0.0, |partial, &v| {
            *partial += v;
            Some(*partial * *partial)
        })
        .sum()
}

/// F4: Schwefel 2.21, max_i |x_i|.
pub fn schwefel_2_21(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// F5: Rosenbrock, Σ_{i<n} [100 (x_{i+1} − x_i²)² + (x_i − 1)²]; minimum at x = 1.
pub fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (w[0] - 1.0).powi(2))
        .sum()
}

/// F6 as the authors' `Get_Functions_details.m` computes it: Σ (x_i + 0.5)², a sphere shifted to
/// x = −0.5. GWO's update pulls the pack towards the origin, so it never quite reaches the
/// shifted minimum; that is why the paper reports 0.82 for F6 and not 0.
pub fn shifted_sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| (v + 0.5).powi(2)).sum()
}

/// The step function Σ ⌊x_i + 0.5⌋² that the paper's Table 1 prints as F6 (minimum 0 on
/// [−0.5, 0.5)ⁿ). Its plateaus are easy for GWO: it reaches exactly 0, so results on it cannot
/// be set beside the paper's Table 2.
pub fn step(x: &[f64]) -> f64 {
    x.iter().map(|v| (v + 0.5).floor().powi(2)).sum()
}

/// The noise-free part of F7: Σ i·x_i⁴ with i counted from 1.
pub fn quartic(x: &[f64]) -> f64 {
    x.iter()
        .enumerate()
        .map(|(i, v)| (i + 1) as f64 * v.powi(4))
        .sum()
}

/// F7: quartic with noise, Σ i·x_i⁴ + random[0, 1), the noise drawn from `rng`.
pub fn quartic_with_noise<R: Rng + ?Sized>(x: &[f64], rng: &mut R) -> f64 {
    quartic(x) + rng.gen::<f64>()
}

/// F7 with noise derived from `noise_seed` and the bits of `x`: the same point always gets the
/// same noise, so parallel evaluation stays reproducible whatever the evaluation order.
pub fn quartic_with_deterministic_noise(x: &[f64], noise_seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(hash_point(x, noise_seed));
    quartic_with_noise(x, &mut rng)
}

/// splitmix64 finaliser folded over the coordinates: cheap and well mixed, so nearby points get
/// unrelated seeds.
fn hash_point(x: &[f64], seed: u64) -> u64 {
    fn mix(mut z: u64) -> u64 {
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    x.iter().fold(mix(seed), |h, v| {
        mix(h ^ v.to_bits().wrapping_add(0x9e37_79b9_7f4a_7c15))
    })
}

/// One of the GWO paper's unimodal reference functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BenchmarkFunction {
    F1,
    F2,
    F3,
    F4,
    F5,
    /// The shifted sphere of the authors' code, [`shifted_sphere`].
    F6,
    /// The floored step function of the paper's Table 1, [`step`].
    F6Step,
    F7,
}

impl BenchmarkFunction {
    /// F1–F7 as the paper's Table 2 results were computed (F6 the shifted sphere).
    pub const ALL: [Self; 7] = [
        Self::F1,
        Self::F2,
        Self::F3,
        Self::F4,
        Self::F5,
        Self::F6,
        Self::F7,
    ];

    /// Every function `--function` accepts: [`ALL`](Self::ALL) and the step variant of F6.
    pub const SELECTABLE: [Self; 8] = [
        Self::F1,
        Self::F2,
        Self::F3,
        Self::F4,
        Self::F5,
        Self::F6,
        Self::F6Step,
        Self::F7,
    ];

    /// "F1" … "F7", and "F6-step".
    pub fn name(self) -> &'static str {
        match self {
            Self::F1 => "F1",
            Self::F2 => "F2",
            Self::F3 => "F3",
            Self::F4 => "F4",
            Self::F5 => "F5",
            Self::F6 => "F6",
            Self::F6Step => "F6-step",
            Self::F7 => "F7",
        }
    }

    pub fn description(self) -> &'static str {
        match self {
            Self::F1 => "sphere",
            Self::F2 => "Schwefel 2.22",
            Self::F3 => "Schwefel 1.2",
            Self::F4 => "Schwefel 2.21",
            Self::F5 => "Rosenbrock",
            Self::F6 => "shifted sphere",
            Self::F6Step => "step",
            Self::F7 => "quartic with noise",
        }
    }

    /// Parses "F1" … "F7" and "F6-step" (case-insensitive).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::SELECTABLE
            .into_iter()
            .find(|f| f.name().eq_ignore_ascii_case(name))
    }

    /// The search range `(lower, upper)` of every coordinate, as in the GWO paper.
    pub fn range(self) -> (f64, f64) {
        match self {
            Self::F1 | Self::F3 | Self::F4 | Self::F6 | Self::F6Step => (-100.0, 100.0),
            Self::F2 => (-10.0, 10.0),
            Self::F5 => (-30.0, 30.0),
            Self::F7 => (-1.28, 1.28),
        }
    }

    /// [`range`](Self::range) in each of `dimension` dimensions.
    ///
    /// # Panics
    /// If `dimension` is 0.
    pub fn bounds(self, dimension: usize) -> Bounds {
        let (lower, upper) = self.range();
        Bounds::uniform(dimension, lower, upper).expect("dimension must be >= 1")
    }

    /// The global minimum (F7: of its noise-free part).
    pub fn minimum(self) -> f64 {
        0.0
    }

    /// The value at `x`; F7 draws its noise as [`quartic_with_deterministic_noise`].
    pub fn evaluate(self, x: &[f64], noise_seed: u64) -> f64 {
        match self {
            Self::F1 => sphere(x),
            Self::F2 => schwefel_2_22(x),
            Self::F3 => schwefel_1_2(x),
            Self::F4 => schwefel_2_21(x),
            Self::F5 => rosenbrock(x),
            Self::F6 => shifted_sphere(x),
            Self::F6Step => step(x),
            Self::F7 => quartic_with_deterministic_noise(x, noise_seed),
        }
    }

    /// This function as an [`Objective`] for the optimiser.
    pub fn objective(self, noise_seed: u64) -> BenchmarkObjective {
        BenchmarkObjective {
            function: self,
            noise_seed,
        }
    }
}

/// A [`BenchmarkFunction`] with the seed of its F7 noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BenchmarkObjective {
    pub function: BenchmarkFunction,
    pub noise_seed: u64,
}

impl Objective for BenchmarkObjective {
    fn evaluate(&self, x: &[f64]) -> f64 {
        self.function.evaluate(x, self.noise_seed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gwo::{GreyWolfOptimiser, GwoConfig};

    #[test]
    fn values_at_hand_computed_points() {
        let x = [1.0, -2.0, 3.0];
        assert_eq!(sphere(&x), 14.0);
        assert_eq!(schwefel_2_22(&x), 6.0 + 6.0);
        // partial sums 1, -1, 2
        assert_eq!(schwefel_1_2(&x), 1.0 + 1.0 + 4.0);
        assert_eq!(schwefel_2_21(&x), 3.0);
        // 100(−2 − 1)² + 0² + 100(3 − 4)² + (−3)²
        assert_eq!(rosenbrock(&x), 900.0 + 100.0 + 9.0);
        // ⌊0.9⌋ = 0, ⌊0⌋ = 0, ⌊2.1⌋ = 2, ⌊−2.2⌋ = −3
        assert_eq!(step(&[0.4, -0.5, 1.6, -2.7]), 0.0 + 0.0 + 4.0 + 9.0);
        // (0.4 + 0.5)², 0², (1.5 + 0.5)², (−2.5 + 0.5)²: no floor
        assert_eq!(
            shifted_sphere(&[0.4, -0.5, 1.5, -2.5]),
            0.9f64.powi(2) + 0.0 + 4.0 + 4.0
        );
        assert_eq!(quartic(&x), 1.0 + 2.0 * 16.0 + 3.0 * 81.0);
    }

    #[test]
    fn minima_are_where_the_paper_puts_them() {
        let zero = [0.0; DIMENSION];
        for f in [
            BenchmarkFunction::F1,
            BenchmarkFunction::F2,
            BenchmarkFunction::F3,
            BenchmarkFunction::F4,
            BenchmarkFunction::F6Step,
        ] {
            assert_eq!(f.evaluate(&zero, 0), f.minimum(), "{}", f.name());
        }
        let f6 = BenchmarkFunction::F6;
        assert_eq!(f6.evaluate(&[-0.5; DIMENSION], 0), f6.minimum());
        // The origin, where step is already at its minimum, is 30 × 0.25 off on the sphere.
        assert_eq!(f6.evaluate(&zero, 0), 7.5);
        assert_eq!(BenchmarkFunction::F5.evaluate(&[1.0; DIMENSION], 0), 0.0);
        let noise = BenchmarkFunction::F7.evaluate(&zero, 0);
        assert!((0.0..1.0).contains(&noise));
    }

    #[test]
    fn f7_noise_is_deterministic_per_point_and_seed() {
        let x = [0.1; DIMENSION];
        let f7 = BenchmarkFunction::F7;
        assert_eq!(f7.evaluate(&x, 5).to_bits(), f7.evaluate(&x, 5).to_bits());
        assert_ne!(f7.evaluate(&x, 5), f7.evaluate(&x, 6));
        let mut y = x;
        y[29] = f64::from_bits(y[29].to_bits() + 1);
        assert_ne!(f7.evaluate(&x, 5), f7.evaluate(&y, 5));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let noisy = quartic_with_noise(&x, &mut rng);
        assert!(noisy >= quartic(&x) && noisy < quartic(&x) + 1.0);
    }

    #[test]
    fn ranges_and_names_match_the_gwo_paper() {
        let expected = [
            (-100.0, 100.0),
            (-10.0, 10.0),
            (-100.0, 100.0),
            (-100.0, 100.0),
            (-30.0, 30.0),
            (-100.0, 100.0),
            (-1.28, 1.28),
        ];
        for (f, range) in BenchmarkFunction::ALL.into_iter().zip(expected) {
            assert_eq!(f.range(), range);
            assert_eq!(BenchmarkFunction::from_name(f.name()), Some(f));
            let bounds = f.bounds(DIMENSION);
            assert_eq!(bounds.dimension(), DIMENSION);
        }
        assert_eq!(
            BenchmarkFunction::from_name("f5"),
            Some(BenchmarkFunction::F5)
        );
        assert_eq!(BenchmarkFunction::from_name("F8"), None);
        assert_eq!(
            BenchmarkFunction::from_name("f6-step"),
            Some(BenchmarkFunction::F6Step)
        );
        assert_eq!(BenchmarkFunction::F6Step.range(), (-100.0, 100.0));
        for f in BenchmarkFunction::SELECTABLE {
            assert_eq!(BenchmarkFunction::from_name(f.name()), Some(f));
        }
    }

    #[test]
    fn gwo_solves_every_function_near_its_minimum() {
        // Loose thresholds: this checks the wiring, the optimiser's precision is tested in gwo.
        // F6 (shifted sphere): the paper's mean is 0.82, GWO stops short of x = −0.5.
        let limits = [1e-20, 1e-10, 1e-3, 1e-3, 29.0, 2.0, 0.02];
        for (f, limit) in BenchmarkFunction::ALL.into_iter().zip(limits) {
            let config = GwoConfig {
                wolves: 30,
                iterations: 500,
                seed: 1,
                threads: 0,
            };
            let result = GreyWolfOptimiser::new(config, f.bounds(DIMENSION))
                .unwrap()
                .optimise(&f.objective(1))
                .unwrap();
            // F7's noise is in [0, 1); judge its noise-free part.
            let value = match f {
                BenchmarkFunction::F7 => quartic(&result.best_position),
                _ => result.best_fitness,
            };
            assert!(value < limit, "{}: {value:e}", f.name());
        }
    }

    #[test]
    fn f6_is_not_solved_exactly_and_f6_step_is() {
        // What the issue reported: the step variant reaches exactly 0, which is why the paper's
        // 0.82 could not come from it; the shifted sphere stays strictly above 0.
        let run = |f: BenchmarkFunction| {
            let config = GwoConfig {
                wolves: 30,
                iterations: 500,
                seed: 2,
                threads: 0,
            };
            GreyWolfOptimiser::new(config, f.bounds(DIMENSION))
                .unwrap()
                .optimise(&f.objective(2))
                .unwrap()
                .best_fitness
        };
        assert_eq!(run(BenchmarkFunction::F6Step), 0.0);
        let f6 = run(BenchmarkFunction::F6);
        assert!(f6 > 1e-3 && f6 < 2.0, "{f6:e}");
    }
}
