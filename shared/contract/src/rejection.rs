//! Why a process refused (or changed) a sample from one of its inputs: the reasons and their
//! tallies, as report.json and the `SamplesRejected` event carry them. Which samples are refused
//! is the wire layer's admission.

use crate::UnknownDiscriminant;
use serde::{Deserialize, Serialize};

/// Why a sample was refused or changed; the discriminant is its code on the wire.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rejection {
    /// Not from the run's peer (another process published on the service).
    Foreign = 0,
    /// A NaN or infinite value.
    NonFinite = 1,
    /// Beyond the scenario's torque limit: clamped to it (the only rejection that still acts).
    BeyondLimits = 2,
    /// Answers a state older than the one waited for.
    StaleState = 3,
    /// Answers a state not yet published.
    FutureState = 4,
    /// A `seq` its publisher has already used (a replay or a duplicate).
    RepeatedSeq = 5,
}

impl Rejection {
    pub const ALL: [Rejection; 6] = [
        Rejection::Foreign,
        Rejection::NonFinite,
        Rejection::BeyondLimits,
        Rejection::StaleState,
        Rejection::FutureState,
        Rejection::RepeatedSeq,
    ];

    /// The name in report.json.
    pub const fn as_str(self) -> &'static str {
        match self {
            Rejection::Foreign => "foreign",
            Rejection::NonFinite => "non_finite",
            Rejection::BeyondLimits => "beyond_limits",
            Rejection::StaleState => "stale_state",
            Rejection::FutureState => "future_state",
            Rejection::RepeatedSeq => "repeated_seq",
        }
    }

    /// What the sample was, for a reader of /events.
    pub const fn describe(self) -> &'static str {
        match self {
            Rejection::Foreign => "from a stranger (not the run's own publisher)",
            Rejection::NonFinite => "non-finite",
            Rejection::BeyondLimits => "beyond the torque limit",
            Rejection::StaleState => "answering an old state",
            Rejection::FutureState => "answering a state not yet sent",
            Rejection::RepeatedSeq => "repeating a seq",
        }
    }

    /// What became of it.
    pub const fn verdict(self) -> &'static str {
        match self {
            Rejection::BeyondLimits => "clamped by the actuators",
            _ => "refused",
        }
    }
}

impl TryFrom<u32> for Rejection {
    type Error = UnknownDiscriminant;

    fn try_from(value: u32) -> Result<Self, Self::Error> {
        Rejection::ALL
            .into_iter()
            .find(|r| *r as u32 == value)
            .ok_or(UnknownDiscriminant {
                type_name: "Rejection",
                value,
            })
    }
}

/// Samples refused (or clamped) by reason: report.json's `rejected.<role>`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RejectionCounts {
    pub foreign: u64,
    pub non_finite: u64,
    pub beyond_limits: u64,
    pub stale_state: u64,
    pub future_state: u64,
    pub repeated_seq: u64,
}

impl RejectionCounts {
    fn slot(&mut self, reason: Rejection) -> &mut u64 {
        match reason {
            Rejection::Foreign => &mut self.foreign,
            Rejection::NonFinite => &mut self.non_finite,
            Rejection::BeyondLimits => &mut self.beyond_limits,
            Rejection::StaleState => &mut self.stale_state,
            Rejection::FutureState => &mut self.future_state,
            Rejection::RepeatedSeq => &mut self.repeated_seq,
        }
    }

    /// The count of `reason`.
    pub fn get(&self, reason: Rejection) -> u64 {
        match reason {
            Rejection::Foreign => self.foreign,
            Rejection::NonFinite => self.non_finite,
            Rejection::BeyondLimits => self.beyond_limits,
            Rejection::StaleState => self.stale_state,
            Rejection::FutureState => self.future_state,
            Rejection::RepeatedSeq => self.repeated_seq,
        }
    }

    /// Sets the count of `reason` (a reader filing a reported tally).
    pub fn set(&mut self, reason: Rejection, count: u64) {
        *self.slot(reason) = count;
    }

    /// Counts one more of `reason`; returns the new count.
    pub fn count(&mut self, reason: Rejection) -> u64 {
        let slot = self.slot(reason);
        *slot += 1;
        *slot
    }

    /// Every sample counted.
    pub fn total(&self) -> u64 {
        Rejection::ALL.iter().map(|r| self.get(*r)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejection_codes_round_trip() {
        for r in Rejection::ALL {
            assert_eq!(Rejection::try_from(r as u32), Ok(r));
        }
        assert!(Rejection::try_from(6).is_err());
    }
}
