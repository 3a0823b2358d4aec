//! How a gain set's values over many draws of the model become one number: the risk measures
//! of robust tuning, and the nearest-rank quantile that both they and a sweep's statistics take
//! (so that a robust set's p90 is the p90 a sweep reports).

use serde::{Deserialize, Serialize};

/// The index of the ⌈p·n⌉-th smallest of n sorted values (nearest rank, 1 ≤ rank ≤ n); n ≥ 1.
fn nearest_rank_index(n: usize, p: f64) -> usize {
    ((p * n as f64).ceil() as usize).clamp(1, n) - 1
}

/// The ⌈p·n⌉-th smallest of `sorted` (nearest rank), `None` when empty or not finite.
pub fn nearest_rank(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    Some(sorted[nearest_rank_index(sorted.len(), p)]).filter(|v| v.is_finite())
}

/// How a robust criterion summarises a gain set's values over the draws. `--risk` parses it
/// from its name.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[serde(rename_all = "lowercase")]
#[strum(serialize_all = "lowercase")]
pub enum Risk {
    Mean,
    P90,
    Worst,
}

impl Risk {
    pub fn name(&self) -> &'static str {
        self.into()
    }

    /// The risk of `values` (all finite, one per draw, in draw order).
    pub fn of(&self, values: &[f64]) -> f64 {
        match self {
            Risk::Mean => values.iter().sum::<f64>() / values.len().max(1) as f64,
            Risk::P90 => {
                if values.is_empty() {
                    return 0.0;
                }
                let mut sorted = values.to_vec();
                sorted.sort_by(f64::total_cmp);
                sorted[nearest_rank_index(sorted.len(), 0.9)]
            }
            Risk::Worst => values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }

    /// The first draw whose value the risk of `values` is (p90 and worst take one draw's
    /// value); `None` for the mean, or without values.
    pub fn attained_by(&self, values: &[f64]) -> Option<usize> {
        if *self == Risk::Mean {
            return None;
        }
        let risk = self.of(values);
        values.iter().position(|v| v.total_cmp(&risk).is_eq())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use strum::VariantNames;

    #[test]
    fn nearest_rank_takes_the_ceiling_rank() {
        let sorted: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(nearest_rank(&sorted, 0.5), Some(5.0));
        assert_eq!(nearest_rank(&sorted, 0.9), Some(9.0));
        assert_eq!(nearest_rank(&sorted, 0.99), Some(10.0));
        assert_eq!(nearest_rank(&[], 0.5), None);
    }

    #[test]
    fn risks_summarise_draws() {
        let v = [3.0, 1.0, 2.0, 10.0];
        assert_eq!(Risk::Mean.of(&v), 4.0);
        assert_eq!(Risk::P90.of(&v), 10.0);
        assert_eq!(Risk::Worst.of(&v), 10.0);
        let w: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(Risk::P90.of(&w), 18.0);
    }

    #[test]
    fn p90_and_worst_name_the_draw_they_take() {
        let v = [3.0, 10.0, 2.0, 10.0, 1.0];
        assert_eq!(Risk::P90.attained_by(&v), Some(1));
        assert_eq!(Risk::Worst.attained_by(&v), Some(1));
        let w: Vec<f64> = (1..=20).rev().map(f64::from).collect();
        assert_eq!(Risk::P90.attained_by(&w), Some(2), "18 is draw 2");
        assert_eq!(Risk::Mean.attained_by(&v), None);
        assert_eq!(Risk::Worst.attained_by(&[]), None);
    }

    #[test]
    fn risks_parse_from_the_names_they_print() {
        assert_eq!(Risk::VARIANTS, ["mean", "p90", "worst"]);
        for risk in [Risk::Mean, Risk::P90, Risk::Worst] {
            assert_eq!(risk.name().parse::<Risk>().unwrap(), risk);
            let json = serde_json::to_string(&risk).unwrap();
            assert_eq!(json, format!("\"{}\"", risk.name()));
        }
        assert!("P90".parse::<Risk>().is_err());
    }
}
