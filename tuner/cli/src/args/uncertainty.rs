//! `--uncertainty SPEC|PCT` and `--delay-ms MS`, shared by `tuner sweep` and robust tuning.

use contract::inputs::COMMAND_LINE;
use contract::{ConfigError, Scenario};
use std::path::Path;
use tuner_core::uncertainty::{Quantity, UncertaintySpec};

/// The two flags as one spec, validated against the scenario; errors name the file (or the flag)
/// and the field.
pub fn resolve_uncertainty(
    uncertainty: Option<&str>,
    delay_ms: Option<f64>,
    nominal: &Scenario,
) -> Result<UncertaintySpec, ConfigError> {
    let (mut spec, file) = match uncertainty {
        None => (UncertaintySpec::default(), COMMAND_LINE.to_string()),
        Some(text) => match text.trim().parse::<f64>() {
            Ok(pct) => {
                if !(pct.is_finite() && (0.0..100.0).contains(&pct)) {
                    return Err(ConfigError::new(
                        COMMAND_LINE,
                        "--uncertainty",
                        format!("is {pct} %; a plant parameter's spread must be in [0, 100) %"),
                    ));
                }
                (
                    UncertaintySpec::plant_percent(pct),
                    COMMAND_LINE.to_string(),
                )
            }
            Err(_) => (
                UncertaintySpec::load(Path::new(text))?,
                Path::new(text).display().to_string(),
            ),
        },
    };
    if let Some(ms) = delay_ms {
        if !(ms.is_finite() && ms >= 0.0) {
            return Err(ConfigError::new(
                COMMAND_LINE,
                "--delay-ms",
                format!("is {ms}; it must be a finite number of ms >= 0"),
            ));
        }
        spec.actuator.delay_ms = Some(Quantity::Fixed(ms));
    }
    spec.validate(nominal).map_err(|e| {
        // A shorthand's mistakes belong to its flag, a file's to the file.
        if file == COMMAND_LINE && e.field.starts_with("actuator.delay_ms") {
            ConfigError::new(COMMAND_LINE, "--delay-ms", e.reason)
        } else if file == COMMAND_LINE {
            ConfigError::new(
                COMMAND_LINE,
                "--uncertainty",
                format!("{}: {}", e.field, e.reason),
            )
        } else {
            e.in_file(&file)
        }
    })?;
    Ok(spec)
}
