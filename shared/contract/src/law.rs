//! The names of the control laws: what the controller's `--law`, report.json's `law` and a
//! run's `run.json` say. The laws themselves are the controller's; their gain limits are part of
//! the gain-set contract ([`crate::gains::validate_gains`]).

use std::fmt;
use std::str::FromStr;

/// Which law turns the errors into torques.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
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
    pub const ALL: [LawKind; 4] = [LawKind::Sc, LawKind::ScDiscrete, LawKind::Pi, LawKind::Smc];

    pub fn name(&self) -> &'static str {
        match self {
            LawKind::Sc => "sc",
            LawKind::ScDiscrete => "sc-discrete",
            LawKind::Pi => "pi",
            LawKind::Smc => "smc",
        }
    }
}

impl fmt::Display for LawKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for LawKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        LawKind::ALL
            .into_iter()
            .find(|l| l.name() == s)
            .ok_or_else(|| format!("unknown law `{s}`; expected one of sc, sc-discrete, pi, smc"))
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
        assert!("lqr".parse::<LawKind>().is_err());
    }
}
