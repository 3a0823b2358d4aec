//! Gain sets (k1, k2, T1, T2) of the synergetic law and their TOML files.

use crate::codes::variant_array;
use crate::config::{load_toml, parse_toml, ConfigError, FieldError};
use crate::law::LawKind;
use serde::{Deserialize, Serialize};
use std::path::Path;
use strum::{EnumCount, VariantArray};

/// The four parameters of the macro variables (eq. 19) and their time constants (eq. 18).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GainSet {
    pub k1: f64,
    pub k2: f64,
    pub t1: f64,
    pub t2: f64,
}

impl GainSet {
    /// The GWO/TISE column of the paper's Tab. 3: the default before the fuzzy scheduler.
    pub const PAPER_DEFAULT: GainSet = GainSet::new(455.0, 497.0, 0.004, 0.003);

    pub const fn new(k1: f64, k2: f64, t1: f64, t2: f64) -> Self {
        Self { k1, k2, t1, t2 }
    }

    pub fn k(&self) -> [f64; 2] {
        [self.k1, self.k2]
    }

    pub fn t(&self) -> [f64; 2] {
        [self.t1, self.t2]
    }

    pub fn to_array(&self) -> [f64; 4] {
        [self.k1, self.k2, self.t1, self.t2]
    }

    pub fn from_array(a: [f64; 4]) -> Self {
        Self::new(a[0], a[1], a[2], a[3])
    }

    /// The value of one gain.
    pub fn get(&self, field: GainField) -> f64 {
        self.to_array()[field as usize]
    }

    /// All four finite and > 0 (docs/DESIGN.md §4); law-specific limits are the controller's.
    pub fn validate(&self) -> Result<(), GainRefusal> {
        for field in GainField::ALL {
            let value = self.get(field);
            let reason = if !value.is_finite() {
                RefusalReason::NotFinite
            } else if value <= 0.0 {
                RefusalReason::NotPositive
            } else {
                continue;
            };
            return Err(GainRefusal {
                field,
                value,
                reason,
            });
        }
        Ok(())
    }

    /// `k1,k2,t1,t2` as [`parse_list`](Self::parse_list) reads it, to the last bit (`{}` of
    /// an f64 is the shortest text that reads back to the same value).
    pub fn to_list(&self) -> String {
        format!("{},{},{},{}", self.k1, self.k2, self.t1, self.t2)
    }

    /// Parses `k1,k2,t1,t2` as given on a command line.
    pub fn parse_list(text: &str) -> Result<Self, FieldError> {
        let parts: Vec<&str> = text.split(',').map(str::trim).collect();
        if parts.len() != 4 {
            return Err(FieldError::new(
                "gains",
                format!(
                    "expected four comma-separated numbers k1,k2,t1,t2, got {}",
                    parts.len()
                ),
            ));
        }
        let mut values = [0.0; 4];
        for ((value, part), field) in values.iter_mut().zip(&parts).zip(GainField::ALL) {
            *value = part
                .parse::<f64>()
                .map_err(|_| FieldError::new(field.name(), format!("`{part}` is not a number")))?;
        }
        let gains = Self::from_array(values);
        gains.validate()?;
        Ok(gains)
    }
}

impl Default for GainSet {
    fn default() -> Self {
        Self::PAPER_DEFAULT
    }
}

impl std::fmt::Display for GainSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "k1={} k2={} T1={} T2={}",
            self.k1, self.k2, self.t1, self.t2
        )
    }
}

/// One of the four gains; the discriminant indexes [`GainSet::to_array`] and is the field's
/// code in a `GainSetRefused` event, the lower-case name is the one in gain files and on
/// command lines.
#[repr(u32)]
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    num_enum::TryFromPrimitive,
    num_enum::IntoPrimitive,
    strum::VariantArray,
    strum::EnumCount,
    strum::IntoStaticStr,
    strum::Display,
)]
#[strum(serialize_all = "lowercase")]
pub enum GainField {
    K1 = 0,
    K2 = 1,
    T1 = 2,
    T2 = 3,
}

impl GainField {
    /// In the order of [`GainSet::to_array`].
    pub const ALL: [GainField; GainField::COUNT] = variant_array(GainField::VARIANTS);

    /// The name in gain files and on command lines.
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// Why a gain cannot be used (docs/DESIGN.md §4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RefusalReason {
    /// NaN or ±inf.
    NotFinite,
    /// Zero or negative.
    NotPositive,
    /// Below h/2 for the law `sc` sampled at `h_s`: it acts like explicit Euler past its
    /// stability limit there.
    BelowHalfPeriod { h_s: f64 },
}

/// A gain set refused: which gain, its value, and why. Plain data, so the controller can send
/// it on the wire without allocating and the receiver can say it in full.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub struct GainRefusal {
    pub field: GainField,
    pub value: f64,
    pub reason: RefusalReason,
}

/// The reason alone, worded as [`crate::config::require_positive`] words every other input.
impl std::fmt::Display for GainRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let value = self.value;
        match self.reason {
            RefusalReason::NotFinite if value.is_nan() => {
                f.write_str("is NaN; it must be a finite number > 0")
            }
            RefusalReason::NotFinite => write!(f, "is {value}; it must be finite and > 0"),
            RefusalReason::NotPositive => write!(f, "is {value}; it must be > 0"),
            RefusalReason::BelowHalfPeriod { h_s } => write!(
                f,
                "is {value}, below h/2 = {half} s: law `sc` sampled at h = {h_s} s is unstable there \
                 (it acts like explicit Euler with step h/{field}); use --law sc-discrete, which is stable for every value > 0",
                half = 0.5 * h_s,
                // The variant's own name is the upper-case symbol, formatted without allocating:
                // the controller formats this in its loop.
                field = format_args!("{:?}", self.field),
            ),
        }
    }
}

impl From<GainRefusal> for FieldError {
    fn from(refusal: GainRefusal) -> Self {
        FieldError::new(refusal.field.name(), refusal.to_string())
    }
}

/// The controller's answer to a handover it refused, as `supervisor gains` prints it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefusedGainSet {
    /// The gain-set id.
    pub id: u64,
    pub refusal: GainRefusal,
}

impl std::fmt::Display for RefusedGainSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "gain set {} refused: {}: {}",
            self.id, self.refusal.field, self.refusal
        )
    }
}

/// A gain file: the four gains and where they came from (`manual`, `gwo-ise`, ...).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainFile {
    pub k1: f64,
    pub k2: f64,
    pub t1: f64,
    pub t2: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// For sets tuned over sampled models (`tuner gwo --robust`): how many, from which seed,
    /// the risk and the uncertainty spec. Kept as a table: its readers are in the tuner.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust: Option<toml::Table>,
}

impl GainFile {
    pub fn gains(&self) -> GainSet {
        GainSet::new(self.k1, self.k2, self.t1, self.t2)
    }

    pub fn parse(file: &str, text: &str) -> Result<Self, ConfigError> {
        let parsed: GainFile = parse_toml(file, text)?;
        parsed
            .gains()
            .validate()
            .map_err(|e| FieldError::from(e).in_file(file))?;
        Ok(parsed)
    }

    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let parsed: GainFile = load_toml(path)?;
        parsed
            .gains()
            .validate()
            .map_err(|e| FieldError::from(e).in_file(path.display().to_string()))?;
        Ok(parsed)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a gain file always serialises")
    }
}

/// Refuses a gain set the law cannot use (docs/DESIGN.md §4): NaN, inf, ≤ 0 for every law, and for
/// the sampled `sc` any k or T below h/2, where it behaves like explicit Euler past its limit.
pub fn validate_gains(law: LawKind, gains: &GainSet, dt: f64) -> Result<(), GainRefusal> {
    gains.validate()?;
    if law == LawKind::Sc {
        let half = 0.5 * dt;
        for field in GainField::ALL {
            let value = gains.get(field);
            if value < half {
                return Err(GainRefusal {
                    field,
                    value,
                    reason: RefusalReason::BelowHalfPeriod { h_s: dt },
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_gain_file_with_integers_and_source() {
        let file = GainFile::parse(
            "g.toml",
            "k1 = 455\nk2 = 497\nt1 = 0.004\nt2 = 0.003\nsource = \"gwo-ise\"\n",
        )
        .unwrap();
        assert_eq!(file.gains(), GainSet::PAPER_DEFAULT);
        assert_eq!(file.source.as_deref(), Some("gwo-ise"));
    }

    #[test]
    fn refuses_bad_values_naming_the_field() {
        for (text, field) in [
            ("k1 = -1.0\nk2 = 1.0\nt1 = 0.1\nt2 = 0.1\n", "k1"),
            ("k1 = 1.0\nk2 = 0.0\nt1 = 0.1\nt2 = 0.1\n", "k2"),
            ("k1 = 1.0\nk2 = 1.0\nt1 = nan\nt2 = 0.1\n", "t1"),
            ("k1 = 1.0\nk2 = 1.0\nt1 = 0.1\nt2 = inf\n", "t2"),
            ("k1 = 1.0\nk2 = 1.0\nt1 = 0.1\nt2 = 0.1\nkp = 3.0\n", "kp"),
            ("k1 = \"a\"\nk2 = 1.0\nt1 = 0.1\nt2 = 0.1\n", "k1"),
        ] {
            let err = GainFile::parse("g.toml", text).unwrap_err();
            assert_eq!(err.file, "g.toml");
            assert_eq!(err.field, field, "{err}");
        }
        let err = GainFile::parse(
            "g.toml",
            "k1 = 1.0\nk2 = 1.0\nt1 = 0.1\nt2 = 0.1\nkp = 3.0\n",
        )
        .unwrap_err();
        assert!(err.reason.contains("kp"), "{err}");
    }

    #[test]
    fn parses_a_command_line_list() {
        assert_eq!(
            GainSet::parse_list("455, 497,0.004,0.003").unwrap(),
            GainSet::PAPER_DEFAULT
        );
        assert_eq!(GainSet::parse_list("1,2,3").unwrap_err().field, "gains");
        assert_eq!(GainSet::parse_list("1,2,x,4").unwrap_err().field, "t1");
        assert_eq!(GainSet::parse_list("1,2,3,-4").unwrap_err().field, "t2");
    }

    /// A refused gain reads exactly as any other refused input of the same kind.
    #[test]
    fn refusals_word_the_reason_as_every_other_input() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, -1.5] {
            for field in GainField::ALL {
                let mut gains = GainSet::PAPER_DEFAULT.to_array();
                gains[field as usize] = bad;
                let refusal = GainSet::from_array(gains).validate().unwrap_err();
                assert_eq!(refusal.field, field);
                assert_eq!(
                    Some(FieldError::from(refusal)),
                    crate::config::require_positive(field.name(), bad).err()
                );
            }
        }
        let refused = RefusedGainSet {
            id: 3,
            refusal: GainSet::new(1.0, f64::NAN, 1.0, 1.0)
                .validate()
                .unwrap_err(),
        };
        assert_eq!(
            refused.to_string(),
            "gain set 3 refused: k2: is NaN; it must be a finite number > 0"
        );
    }

    #[test]
    fn below_half_period_says_which_law_to_use_instead() {
        let refusal = GainRefusal {
            field: GainField::K2,
            value: 0.0001,
            reason: RefusalReason::BelowHalfPeriod { h_s: 0.001 },
        };
        assert_eq!(
            refusal.to_string(),
            "is 0.0001, below h/2 = 0.0005 s: law `sc` sampled at h = 0.001 s is unstable there \
             (it acts like explicit Euler with step h/K2); use --law sc-discrete, which is stable \
             for every value > 0"
        );
    }

    #[test]
    fn round_trips_through_toml() {
        let file = GainFile {
            k1: 1.5,
            k2: 2.0,
            t1: 0.01,
            t2: 0.02,
            source: Some("gwo-iae".into()),
            robust: None,
        };
        assert_eq!(GainFile::parse("x", &file.to_toml()).unwrap(), file);
    }
}
