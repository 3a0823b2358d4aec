//! The names of the control laws: what the controller's `--law`, report.json's `law` and a
//! run's `run.json` say. The laws themselves are the controller's; their gain limits are part of
//! the gain-set contract ([`crate::gains::validate_gains`]).

use crate::codes::variant_array;
use std::str::FromStr;
use strum::{EnumCount, VariantArray};

/// Which law turns the errors into torques; the kebab-case name is the one of `--law`,
/// report.json and `run.json`.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    strum::VariantArray,
    strum::EnumCount,
    strum::IntoStaticStr,
    strum::Display,
)]
#[strum(serialize_all = "kebab-case")]
pub enum LawKind {
    /// The paper's law, eq. 27, evaluated once per period.
    Sc,
    /// τ_k chosen on the sampled model so that σ_{k+1} = e^{−h/T}σ_k.
    ScDiscrete,
    /// A model-free PI with the synergetic law's nominal gains (baseline).
    Pi,
    /// Sliding mode with a sign reaching law (baseline, to show chattering).
    Smc,
}

impl LawKind {
    pub const ALL: [LawKind; LawKind::COUNT] = variant_array(LawKind::VARIANTS);

    pub fn name(&self) -> &'static str {
        self.into()
    }
}

/// By name, refusing others with the list of every name (the message `--law` shows).
impl FromStr for LawKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        LawKind::ALL
            .into_iter()
            .find(|l| l.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = LawKind::ALL.iter().map(LawKind::name).collect();
                format!("unknown law `{s}`; expected one of {}", names.join(", "))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn law_names_round_trip() {
        for law in LawKind::ALL {
            assert_eq!(law.name().parse::<LawKind>().unwrap(), law);
        }
        assert_eq!(
            "lqr".parse::<LawKind>().unwrap_err(),
            "unknown law `lqr`; expected one of sc, sc-discrete, pi, smc"
        );
        assert_eq!(LawKind::ScDiscrete.to_string(), "sc-discrete");
    }
}
