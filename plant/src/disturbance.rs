//! Disturbances d on the velocity dynamics (eq. 14, 42, 43), built from a scenario's list.

use contract::DisturbanceSpec;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The sum of a scenario's disturbances.
#[derive(Debug, Clone, Default)]
pub struct Disturbance {
    terms: Vec<DisturbanceSpec>,
    /// Noise held over the current control period, drawn when the period starts.
    held_noise: [f64; 2],
}

impl Disturbance {
    pub fn new(terms: &[DisturbanceSpec]) -> Self {
        Self {
            terms: terms.to_vec(),
            held_noise: [0.0; 2],
        }
    }

    pub fn none() -> Self {
        Self::default()
    }

    pub fn is_empty(&self) -> bool {
        self.terms.is_empty()
    }

    /// Draws the noise for period `step`: each period has its own ChaCha stream, so the value
    /// depends only on (seed, step), never on how many periods were skipped or repeated.
    pub fn begin_period(&mut self, step: u64) {
        self.held_noise = [0.0; 2];
        for term in &self.terms {
            if let DisturbanceSpec::Noise { std, seed } = *term {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(step);
                for (i, s) in std.iter().enumerate() {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    self.held_noise[i] += s * z;
                }
            }
        }
    }

    /// d(t) within the current period.
    #[inline]
    pub fn at(&self, t: f64) -> [f64; 2] {
        let mut d = self.held_noise;
        for term in &self.terms {
            let add = match *term {
                DisturbanceSpec::Paper { gain, omega } => {
                    let (s, c) = (omega * t).sin_cos();
                    [gain[0] * s, gain[1] * c]
                }
                DisturbanceSpec::Step {
                    at_s,
                    value,
                    until_s,
                } => {
                    if t >= at_s && until_s.is_none_or(|u| t < u) {
                        value
                    } else {
                        [0.0; 2]
                    }
                }
                DisturbanceSpec::Impulse {
                    at_s,
                    duration_s,
                    value,
                } => {
                    if t >= at_s && t < at_s + duration_s {
                        value
                    } else {
                        [0.0; 2]
                    }
                }
                DisturbanceSpec::Ramp {
                    at_s,
                    slope,
                    until_s,
                } => {
                    let end = until_s.unwrap_or(f64::INFINITY);
                    if t >= at_s {
                        let dt = t.min(end) - at_s;
                        if t < end {
                            [slope[0] * dt, slope[1] * dt]
                        } else {
                            [0.0; 2]
                        }
                    } else {
                        [0.0; 2]
                    }
                }
                DisturbanceSpec::Noise { .. } => [0.0; 2],
            };
            d[0] += add[0];
            d[1] += add[1];
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_disturbance_is_eq_43() {
        let d = Disturbance::new(&[DisturbanceSpec::PAPER]);
        let t: f64 = 0.37;
        let pi = std::f64::consts::PI;
        assert_eq!(d.at(t), [(pi * t).sin(), (pi * t).cos()]);
    }

    #[test]
    fn steps_impulses_and_ramps_switch_on_and_off() {
        let d = Disturbance::new(&[
            DisturbanceSpec::Step {
                at_s: 1.0,
                value: [2.0, 0.0],
                until_s: Some(2.0),
            },
            DisturbanceSpec::Impulse {
                at_s: 3.0,
                duration_s: 0.1,
                value: [0.0, 5.0],
            },
            DisturbanceSpec::Ramp {
                at_s: 4.0,
                slope: [1.0, -1.0],
                until_s: None,
            },
        ]);
        assert_eq!(d.at(0.5), [0.0, 0.0]);
        assert_eq!(d.at(1.5), [2.0, 0.0]);
        assert_eq!(d.at(2.0), [0.0, 0.0]);
        assert_eq!(d.at(3.05), [0.0, 5.0]);
        assert_eq!(d.at(3.2), [0.0, 0.0]);
        assert_eq!(d.at(5.0), [1.0, -1.0]);
    }

    #[test]
    fn noise_is_reproducible_and_has_the_right_spread() {
        let spec = [DisturbanceSpec::Noise {
            std: [0.5, 0.0],
            seed: 7,
        }];
        let mut a = Disturbance::new(&spec);
        let mut b = Disturbance::new(&spec);
        let n = 20_000u64;
        let mut sum2 = 0.0;
        for k in 0..n {
            a.begin_period(k);
            b.begin_period(k);
            assert_eq!(a.at(0.0), b.at(0.0));
            assert_eq!(a.at(0.0)[1], 0.0);
            sum2 += a.at(0.0)[0].powi(2);
        }
        let std = (sum2 / n as f64).sqrt();
        assert!((std - 0.5).abs() < 0.02, "{std}");
        a.begin_period(3);
        let x = a.at(0.0);
        a.begin_period(9);
        a.begin_period(3);
        assert_eq!(a.at(0.0), x);
    }
}
