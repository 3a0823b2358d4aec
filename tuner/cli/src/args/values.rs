//! Parsers of the flag values that several commands share.

use clap::builder::{PossibleValuesParser, TypedValueParser};
use contract::inputs::COMMAND_LINE;
use contract::{ConfigError, Criterion};
use strum::VariantNames;
use tuner_core::benchmark_functions::BenchmarkFunction;
use tuner_core::risk::Risk;

/// `--criterion` values.
pub fn parse_criterion(text: &str) -> Result<Criterion, String> {
    Criterion::ALL
        .into_iter()
        .find(|c| c.name().eq_ignore_ascii_case(text))
        .ok_or_else(|| format!("unknown criterion `{text}`; expected ise, itse, iae or itae"))
}

/// `--function` values.
pub fn parse_function(text: &str) -> Result<BenchmarkFunction, String> {
    BenchmarkFunction::from_name(text)
        .ok_or_else(|| format!("unknown function `{text}`; expected f1 … f7 or f6-step"))
}

/// `--risk` values: the risk names, listed in the help and in the refusal of any other.
pub fn risk_parser() -> impl TypedValueParser<Value = Risk> {
    PossibleValuesParser::new(Risk::VARIANTS.iter().copied())
        .map(|name| name.parse::<Risk>().expect("every listed name is a risk"))
}

/// `lo,hi` of a bounds flag; the range checks are the tuning problem's.
pub fn parse_pair(flag: &str, text: &str) -> Result<[f64; 2], ConfigError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [lo, hi] = parts.as_slice() else {
        return Err(ConfigError::new(
            COMMAND_LINE,
            flag,
            format!("`{text}`: expected two comma-separated numbers lo,hi"),
        ));
    };
    let number = |part: &str| {
        part.parse::<f64>()
            .map_err(|_| ConfigError::new(COMMAND_LINE, flag, format!("`{part}` is not a number")))
    };
    Ok([number(lo)?, number(hi)?])
}

/// Refuses a zero count, naming its flag.
pub fn require_positive(counts: &[(&str, usize)]) -> Result<(), ConfigError> {
    for &(flag, value) in counts {
        if value == 0 {
            return Err(ConfigError::new(COMMAND_LINE, flag, "must be >= 1"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_and_criteria_parse_or_name_the_flag() {
        assert_eq!(parse_pair("--k-bounds", "1, 500").unwrap(), [1.0, 500.0]);
        let err = parse_pair("--k-bounds", "1").unwrap_err();
        assert_eq!(err.field, "--k-bounds");
        let err = parse_pair("--t-bounds", "0.1,x").unwrap_err();
        assert_eq!(err.field, "--t-bounds");
        assert_eq!(parse_criterion("ITAE").unwrap(), Criterion::Itae);
        assert!(parse_criterion("mse").is_err());
    }

    #[test]
    fn zero_counts_name_their_flag() {
        assert!(require_positive(&[("--wolves", 1), ("--iterations", 2)]).is_ok());
        let err = require_positive(&[("--wolves", 1), ("--iterations", 0)]).unwrap_err();
        assert_eq!(err.field, "--iterations");
    }
}
